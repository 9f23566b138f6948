"""Which clips of an asset are loops: the detection every operation shares.

A clip is a glTF animation (a track's ``owner[0]``), or a whole USD stage (``owner`` is
``None``: the stage's time range is its one clip). It is a loop when every animated channel
of it closes, its last value equal to its first within the tolerance of its property
(:meth:`retime.options.Tolerances.of`: metres for translation, degrees for rotation, with
``q`` and ``-q`` one rotation), and all of them span the same time, the first key of each at
one time and the last at another: a player repeating the clip then goes from the last keys
straight on into the first. Channels that hold one value (a single key, or keys all equal)
close whatever they span. A channel the reader could not make a curve of (a USD rotation
op, kept as it is) has no values to compare: a clip with one that has two keys or
more is not known to close, and is open (``--loop on`` makes it a loop), unless the file
says that it repeats. A clip
whose file says that every moving channel repeats (:attr:`retime.track.Track.loop`: USD
splines with loop extrapolation) is a loop whether its channels close or not: a
``repeat`` loop may move on by the same offset every time.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Hashable, Sequence

from .._lazy import module
from ..hermite.loops import seam_gap
from ..options import Tolerances
from ..track import Track

np = module("numpy")


def clip_of(track: Track) -> Hashable:
    """The clip a track belongs to: its glTF animation, ``None`` for a USD stage."""
    return None if track.owner is None else track.owner[0]


def closes(track: Track, tolerances: Tolerances, meters_per_unit: float = 1.0) -> bool:
    """Whether ``track``'s last value is its first within the tolerance of its property."""
    metric, tolerance = tolerances.of(track.path, meters_per_unit)
    values = track.key_values
    return seam_gap(values[0], values[-1], metric) <= tolerance


def _holds(track: Track) -> bool:
    """Whether a track is one value all along (a single key, or every key equal)."""
    values = track.key_values
    return track.keys < 2 or bool(np.all(values == values[:1]))


def clip_loops(
    tracks: Sequence[Track], tolerances: Tolerances, meters_per_unit: float = 1.0
) -> dict[Hashable, bool]:
    """Per clip of ``tracks`` (:func:`clip_of`), whether it is a loop (module docstring).

    A clip without any channel that moves is not one: there is no motion to repeat.
    """
    members: dict[Hashable, list[Track]] = defaultdict(list)
    unknown = set()
    for track in tracks:
        if track.unsupported:
            if track.keys > 1:
                unknown.add(clip_of(track))
        elif track.keys:
            members[clip_of(track)].append(track)
    found = {}
    for clip, group in members.items():
        moving = [t for t in group if not _holds(t)]
        spans = {(float(t.key_times[0]), float(t.key_times[-1])) for t in moving}
        said = bool(moving) and all(t.loop for t in moving)
        found[clip] = said or (
            clip not in unknown
            and len(spans) == 1
            and next(iter(spans))[1] > next(iter(spans))[0]
            and all(closes(t, tolerances, meters_per_unit) for t in moving)
        )
    for track in tracks:  # a clip of channels retime cannot read: not a loop
        found.setdefault(clip_of(track), False)
    return found


def looping(
    tracks: Sequence[Track], mode: str, tolerances: Tolerances, meters_per_unit: float = 1.0
) -> list[bool]:
    """Per track, whether its clip is treated as a loop under the ``loop`` option ``mode``:
    ``on`` every clip, ``off`` none, ``auto`` those :func:`clip_loops` finds."""
    if mode == "off":
        return [False] * len(tracks)
    if mode == "on":
        return [True] * len(tracks)
    loops = clip_loops(tracks, tolerances, meters_per_unit)
    return [loops[clip_of(t)] for t in tracks]
