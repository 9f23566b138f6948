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

A clip may also leave its closing key implied (CesiumMan's walk): its last keys are the
pose one interval *before* the first, and the period is the span plus that interval
(:mod:`retime.hermite.loops`). Such a clip is a loop when it does not close but every moving
channel flows on from its last key into its first as it does between keys
(:func:`flows_on`), all over one span; the seam interval ``Δ_s`` is then each channel's last
interval (:func:`seam_intervals`). A clip whose channels close is a loop of the first kind,
whatever its steps.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from collections.abc import Hashable, Sequence
from typing import Any

from .._lazy import module
from ..hermite.loops import seam_gap
from ..options import Tolerances
from ..track import Track
from .baked import evenly_keyed

np = module("numpy")


def clip_of(track: Track) -> Hashable:
    """The clip a track belongs to: its glTF animation, ``None`` for a USD stage."""
    return None if track.owner is None else track.owner[0]


def closes(track: Track, tolerances: Tolerances, meters_per_unit: float = 1.0) -> bool:
    """Whether ``track``'s last value is its first within the tolerance of its property."""
    metric, tolerance = tolerances.of(track.path, meters_per_unit)
    values = track.key_values
    return seam_gap(values[0], values[-1], metric) <= tolerance


def _aligned(values: Any, metric: str) -> Any:
    """``values`` as float64, quaternions each made to the sign nearer its predecessor's
    (``q`` and ``-q`` one rotation), so that differences between keys are steps of motion."""
    v = np.array(values, dtype=np.float64)
    if metric == "angle" and len(v) > 1:
        flips = np.cumsum(np.einsum("ij,ij->i", v[1:], v[:-1]) < 0) % 2
        v[1:] *= np.where(flips == 1, -1.0, 1.0)[:, None]
    return v


#: How much more sharply than anywhere between keys a motion may turn at an implied seam:
#: CesiumMan's walk turns there up to 1.7 times as sharply as at any of its keys (its cycle
#: was not authored to the last decimal); a track that runs a frame past its start turns
#: there by two steps' worth, many times more than a smooth motion turns between keys.
SEAM_TURN = 2.0


def flows_on(track: Track, tolerances: Tolerances, meters_per_unit: float = 1.0) -> bool:
    """Whether ``track``'s implied closing step, from its last value on to its first, is a
    step like the track's others: no longer than its longest, and turning at most
    :data:`SEAM_TURN` times as sharply as it ever turns between keys (the change of step
    into it and out of it, ``d_s - d_{n-1}`` and ``d_0 - d_s`` with ``d_s = P_0 - P_n``,
    against the largest ``d_i - d_{i-1}``; both tests within the tolerance of its
    property). A motion that ends elsewhere (a move from A to B) has a closing step as long
    as all its steps together; one that runs on past its start would have to turn about to
    close. Only a bake's samples can: keys at one interval all along
    (:func:`retime.measures.baked.evenly_keyed`, every interval, 8 keys or more), where
    "one interval on" is one time; a few keys placed by hand have no such interval, and
    pass the step tests by chance."""
    if not evenly_keyed(track, 1.0):
        return False
    metric, tolerance = tolerances.of(track.path, meters_per_unit)
    if not np.isfinite(track.key_values).all():
        return False  # no steps to compare (the reader's checks say what is wrong)
    with np.errstate(all="ignore"):  # keys of 1e300 overflow into steps of inf: not a loop
        return _flows_on(_aligned(track.key_values, metric), metric, tolerance)


def _flows_on(v: Any, metric: str, tolerance: float) -> bool:
    """:func:`flows_on` of finite keys ``v``, quaternions aligned (:func:`_aligned`)."""
    norms = np.linalg.norm(v, axis=1)
    if metric == "angle" and not (norms > 0).all():
        return False
    first = v[0] if metric != "angle" or float(v[0] @ v[-1]) >= 0 else -v[0]
    if metric == "angle":  # steps as angles; turns on the quaternions, in half-angle units
        v = v / norms[:, None]
        first = first / norms[0]
        steps = [seam_gap(a, b, metric) for a, b in itertools.pairwise(v)]
        scale = 0.5
    else:
        steps = np.linalg.norm(np.diff(v, axis=0), axis=1).tolist()
        scale = 1.0
    if not np.isfinite(steps).all() or seam_gap(v[-1], first, metric) > max(steps) + tolerance:
        return False
    d = np.diff(v, axis=0)
    closing = first - v[-1]
    turns = np.linalg.norm(np.diff(d, axis=0), axis=1)
    most = SEAM_TURN * float(turns.max()) + scale * tolerance
    return bool(np.linalg.norm(closing - d[-1]) <= most and np.linalg.norm(d[0] - closing) <= most)


def _holds(track: Track) -> bool:
    """Whether a track is one value all along (a single key, or every key equal)."""
    values = track.key_values
    return track.keys < 2 or bool(np.all(values == values[:1]))


def _holding(tracks: Sequence[Track]) -> list[bool]:
    """:func:`_holds` of every track, the same answers: the values of the tracks of one
    shape stacked and compared with their first key at once (one call a track was about
    10 us of numpy overhead, 0.1 s of a 10,000-prim stage)."""
    holds = [False] * len(tracks)
    by_shape: dict[tuple[tuple[int, ...], str], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        if track.keys < 2:
            holds[i] = True
        else:
            by_shape[(track.key_values.shape, track.key_values.dtype.str)].append(i)
    for shape, members in by_shape.items():
        values = np.stack([tracks[i].key_values for i in members])
        equal = np.all(values == values[:, :1], axis=tuple(range(1, len(shape[0]) + 1)))
        for i, same in zip(members, equal.tolist(), strict=True):
            holds[i] = same
    return holds


def clip_loops(
    tracks: Sequence[Track], tolerances: Tolerances, meters_per_unit: float = 1.0
) -> dict[Hashable, bool]:
    """Per clip of ``tracks`` (:func:`clip_of`), whether it is a loop (module docstring),
    whether it closes or leaves its closing key implied (:func:`clip_kinds`).

    A clip without any channel that moves is not one: there is no motion to repeat.
    """
    return {
        clip: kind is not None
        for clip, kind in clip_kinds(tracks, tolerances, meters_per_unit).items()
    }


#: :func:`clip_kinds` of a loop whose last keys are its first again.
CLOSED = "closed"
#: :func:`clip_kinds` of a loop whose closing key is implied, one interval after its last.
IMPLIED = "implied"


def clip_kinds(
    tracks: Sequence[Track], tolerances: Tolerances, meters_per_unit: float = 1.0
) -> dict[Hashable, str | None]:
    """Per clip of ``tracks``, what kind of loop it is: :data:`CLOSED` (its channels close,
    or its file says they repeat), :data:`IMPLIED` (they flow on from the last key into the
    first, :func:`flows_on`), or ``None`` (open)."""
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
        moving = [t for t, holds in zip(group, _holding(group), strict=True) if not holds]
        spans = {(float(t.key_times[0]), float(t.key_times[-1])) for t in moving}
        said = bool(moving) and all(t.loop for t in moving)
        spanned = (
            clip not in unknown and len(spans) == 1 and next(iter(spans))[1] > next(iter(spans))[0]
        )
        if said:
            found[clip] = CLOSED
            continue
        if not spanned:  # open whether its channels close or not: they are not compared
            found[clip] = None
            continue
        shut = [closes(t, tolerances, meters_per_unit) for t in moving]
        if all(shut):
            found[clip] = CLOSED
        elif all(
            s or flows_on(t, tolerances, meters_per_unit) for t, s in zip(moving, shut, strict=True)
        ):
            found[clip] = IMPLIED
        else:
            found[clip] = None
    for track in tracks:  # a clip of channels retime cannot read: not a loop
        found.setdefault(clip_of(track), None)
    return found


def loop_seams(
    tracks: Sequence[Track], mode: str, tolerances: Tolerances, meters_per_unit: float = 1.0
) -> tuple[list[bool], list[float | None]]:
    """Per track, :func:`looping` and :func:`seam_intervals` at once, from one look at the
    clips (what the operations ask for together)."""
    if mode == "off":
        return [False] * len(tracks), [None] * len(tracks)
    kinds = clip_kinds(tracks, tolerances, meters_per_unit)
    found = [kinds[clip_of(t)] for t in tracks]
    cyclic = [True] * len(tracks) if mode == "on" else [k is not None for k in found]
    seams = [
        float(t.key_times[-1] - t.key_times[-2])
        if kind == IMPLIED and t.keys >= 2 and not t.unsupported
        else None
        for t, kind in zip(tracks, found, strict=True)
    ]
    return cyclic, seams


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


def seam_intervals(
    tracks: Sequence[Track], mode: str, tolerances: Tolerances, meters_per_unit: float = 1.0
) -> list[float | None]:
    """Per track, the seam interval ``Δ_s`` of a loop whose closing key is implied (its last
    interval, :mod:`retime.hermite.loops`), treated as a loop under ``mode`` (as
    :func:`looping`); ``None`` for any other track: open, a loop that closes, or too short
    to have an interval. Under ``on`` a clip that does not close is a loop of this kind
    where it is one under ``auto``, else one that closes."""
    return loop_seams(tracks, mode, tolerances, meters_per_unit)[1]
