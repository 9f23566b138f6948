"""Point every changed channel at new sampler data, sharing nothing with what stays.

A changed track keeps its key times (``smooth``: a CUBICSPLINE sampler with new tangents) or
has new ones (``reduce``: fewer keys, CUBICSPLINE, LINEAR or STEP). Accessors and samplers can
be shared (one input by many samplers, one sampler by many channels, one output accessor by
samplers of different animations), so nothing shared is rewritten in place: each changed
sampler gets a new output accessor (and a new input accessor where its times changed, one
per distinct set of times), and a sampler that also drives channels left alone, or channels
that change differently (``even``: a translation evened, a scale warped), is cloned. The
accessors replaced are handed to :mod:`.prune`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from typing import Any

import numpy as np

from ...track import Track
from . import jsontree
from .builder import Builder
from .reader import ChannelSource
from .stream import make_outputs


def retarget(
    builder: Builder,
    changed: Sequence[Track],
    originals: Sequence[Track],
    warped: AbstractSet[int] = frozenset(),
) -> set[int]:
    """Point every changed channel at new data in the track's interpolation (and at new key
    times where they changed); return the accessors replaced. ``warped`` holds the ``id`` of
    each changed track that a time warp moved (:attr:`retime.plan.Plan.warps`)."""
    gltf = builder.gltf
    keys_of = {(t.source.animation, t.source.channel): t.key_times for t in originals}
    new_outputs: dict[tuple[int, int, bool, str, str, int | None, str], tuple[int, int]] = {}
    by_sampler: dict[tuple[int, int], list[Track]] = defaultdict(list)
    for track in changed:
        src: ChannelSource = track.source
        by_sampler[src.animation, src.sampler].append(track)

    def output_key(
        a: int, s: int, track: Track
    ) -> tuple[int, int, bool, str, str, int | None, str]:
        # STEP and LINEAR samplers read an output accessor alike (one value per key), so two
        # such samplers sharing input and output that become the same kind of track get the
        # same new accessors. A warped track's data depends on its warp and on its part in it
        # (``even``: the lead evened, the others moved), so it shares with no other sampler.
        sampler = gltf["animations"][a]["samplers"][s]
        cubic = sampler.get("interpolation", "LINEAR") == "CUBICSPLINE"
        own = id(track) if id(track) in warped else None
        return (
            sampler["input"],
            sampler["output"],
            cubic,
            track.interpolation,
            track.path,
            own,
            track.stored_as,
        )

    # The first track of each new output accessor gives its data, all made at once.
    first: dict[tuple[int, int, bool, str, str, int | None, str], Track] = {}
    for (a, s), tracks in by_sampler.items():
        for alike in _alike(tracks):
            first.setdefault(output_key(a, s, alike[0]), alike[0])
    outputs = dict(zip(first, make_outputs(builder.doc, list(first.values())), strict=True))
    replaced: set[int] = set()
    # Channels of each sampler, per animation: the channels that move to a copy below leave
    # the sampler to the others, so one look at each animation is enough.
    users_of: dict[int, dict[Any, set[int]]] = {}
    for (a, s), tracks in by_sampler.items():
        anim = gltf["animations"][a]
        if a not in users_of:
            users_of[a] = defaultdict(set)
            for c, ch in enumerate(anim["channels"]):
                users_of[a][ch.get("sampler")].add(c)
        sampler = anim["samplers"][s]
        for alike in _alike(tracks):
            track = alike[0]
            key = output_key(a, s, track)
            if key not in new_outputs:
                template = gltf["accessors"][sampler["output"]]
                payload = outputs[key]
                size = 1 if template["type"] == "SCALAR" else track.components
                old_times = keys_of[a, track.source.channel]
                same_times = old_times is track.key_times or np.array_equal(
                    old_times, track.key_times
                )
                times = (
                    sampler["input"]
                    if same_times
                    else builder.add_times(track.key_times, gltf["accessors"][sampler["input"]])
                )
                group = payload.outputs
                count = len(payload) // group.dtype.itemsize // size
                new_outputs[key] = (
                    times,
                    builder.add_accessor(
                        payload, template, count, group.component_type, group.normalized
                    ),
                )
            replaced.update((sampler["input"], sampler["output"]))
            channels = {t.source.channel for t in alike}
            users = users_of[a].setdefault(s, set())
            if users <= channels:
                target = sampler
            else:  # the sampler also drives other channels: give ours a copy
                target = jsontree.copy_tree(sampler)
                anim["samplers"].append(target)
                for c in channels:
                    builder.writable(("animations", a, "channels", c))["sampler"] = (
                        len(anim["samplers"]) - 1
                    )
                users -= channels
            target["interpolation"] = track.interpolation
            target["input"], target["output"] = new_outputs[key]
    return replaced


def _alike(tracks: list[Track]) -> list[list[Track]]:
    """The changed tracks of one sampler, grouped by their new keys: channels that shared a
    sampler may change differently (``even`` evens a translation and warps a scale that
    shared its sampler), and each different result needs a sampler of its own."""
    if len(tracks) == 1:
        return [tracks]
    groups: list[list[Track]] = []
    for track in tracks:
        for group in groups:
            if _same_keys(group[0], track):
                group.append(track)
                break
        else:
            groups.append([track])
    return groups


def _same_keys(a: Track, b: Track) -> bool:
    """Whether two changed tracks would be written as the same sampler data."""
    return (
        a.interpolation == b.interpolation
        and np.array_equal(a.key_times, b.key_times)
        and all(
            (x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y))
            for x, y in (
                (a.key_values, b.key_values),
                (a.in_slopes, b.in_slopes),
                (a.out_slopes, b.out_slopes),
            )
        )
    )
