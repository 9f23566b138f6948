"""Fewest shared sample times: ``reduce`` for channels that a file stores together.

A UsdSkel ``SkelAnimation`` stores one array per time sample for all its joints: its
``translations``, ``rotations``, ``scales`` and ``blendShapeWeights`` each hold every joint's
value at each of one set of times. Fewer keys of one joint are no fewer samples; only
fewer times for all of them are. So the channels of one animation are reduced together, to
the fewest of their sample times from which every one of them plays within its tolerance.

How a player plays the kept samples: between two samples, each element is interpolated on
its own, vectors (translations, scales, weights) linearly and quaternions by slerp the
shorter way round. That is what pxr does: ``UsdAttribute::Get`` at a time between two
samples of a ``quatf[]`` gives ``GfSlerp`` of each element (measured at sub-frames against
``UsdSkel.AnimQuery.ComputeJointLocalTransforms``, tests/test_usd_skel_reduce.py), and a
``float3[]`` or ``half3[]`` the component-wise lerp.

The kept samples are original samples, bit for bit (no new values: nothing to round). Between
two original samples both the original playback and the reduced one are straight (lerp), so
their difference is largest at an original sample, where :func:`fewest_times` checks it: the
tolerance holds at every moment, not only at the samples. For rotations (two slerp arcs at
their own rates) that holds to second order in the angle between samples.

The search (:func:`fewest_times`) is greedy: from each kept sample, the farthest later one
whose segment keeps every channel within tolerance at every sample between. It is found by
doubling the span until a segment fails, then bisecting between the last span that held and
the first that failed: ``O(n log n)`` segment checks instead of ``O(n^2)``. Every kept
segment is checked, so the result is within tolerance whatever the shape of the motion.

:func:`plan_shared` is the part ``reduce`` calls: the tracks whose ``source`` names the
samples they share (``source.shared_samples``), their tolerances (per channel, or with
``error="object"`` split down the skeleton, :mod:`retime.measures.hierarchy`, and measured
on the result), and what to write. Pure numpy, no I/O.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._lazy import module
from ..hermite.playback import half_angle, slerp
from ..options import ReduceOptions
from ..plan import Verdict, unchanged
from ..track import LINEAR, Track

np = module("numpy")
tree = module("retime.measures.hierarchy")

if TYPE_CHECKING:
    from ..measures.hierarchy import Hierarchy


@dataclass(frozen=True)
class Channel:
    """Elements stored at one set of times: ``values`` ``(n, m, k)`` (``n`` times, ``m``
    elements of ``k`` components), each element held to its ``tolerances[j]`` (``(m,)``):
    a Euclidean distance, or with ``rotation`` an angle in radians between unit quaternions
    (``q`` and ``-q`` one rotation), played by slerp."""

    values: Any
    tolerances: Any
    rotation: bool = False


def play(times: Any, kept: Any, values: Any, rotation: bool) -> Any:
    """``values`` ``(n, m, k)`` as a player plays them from the samples ``kept`` alone, at
    every one of the ``n`` ``times``: lerp, or slerp the shorter way for rotations."""
    t = np.asarray(times, dtype=np.float64)
    kt = t[kept]
    i = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, max(kt.size - 2, 0))
    if kt.size < 2:
        return np.broadcast_to(values[kept[0]], values.shape).copy()
    u = (t - kt[i]) / (kt[i + 1] - kt[i])
    a, b = values[kept[i]], values[kept[i + 1]]
    if not rotation:
        return a + u[:, None, None] * (b - a)
    n, m, k = values.shape
    flat = slerp(a.reshape(-1, k), b.reshape(-1, k), np.repeat(u, m))
    return flat.reshape(n, m, k)


def deviation(played: Any, values: Any, rotation: bool) -> Any:
    """Per time and element, how far ``played`` is from ``values`` ``(n, m, k)``: the
    distance, or the angle of the rotation between the two, ``2 acos |p · v|`` (after
    normalising both), here as twice the angle between ``p`` and ``±v`` on the unit sphere,
    ``4 atan2(|p - v|, |p + v|)``, exact near 0."""
    if not rotation:
        return np.linalg.norm(played - values, axis=-1)
    p = played / np.linalg.norm(played, axis=-1, keepdims=True)
    v = values / np.linalg.norm(values, axis=-1, keepdims=True)
    sign = np.where(np.einsum("...k,...k->...", p, v) < 0, -1.0, 1.0)[..., None]
    return 4.0 * half_angle(p, sign * v)


def _holds(times: Any, channels: Sequence[Channel], i: int, j: int) -> bool:
    """Whether the segment from sample ``i`` to sample ``j`` plays every sample between them
    within tolerance, for every channel."""
    if j - i < 2:
        return True
    t = times[i : j + 1]
    u = (t[1:-1] - t[0]) / (t[-1] - t[0])
    for channel in channels:
        v = channel.values
        a, b, inner = v[i], v[j], v[i + 1 : j]
        if channel.rotation:
            m, k = a.shape
            played = slerp(
                np.broadcast_to(a, inner.shape).reshape(-1, k),
                np.broadcast_to(b, inner.shape).reshape(-1, k),
                np.repeat(u, m),
            ).reshape(inner.shape)
        else:
            played = a + u[:, None, None] * (b - a)
        # not ``> tolerance``: a deviation that is nan (a zero quaternion) fails too
        if not (deviation(played, inner, channel.rotation) <= channel.tolerances).all():
            return False
    return True


def fewest_times(times: Any, channels: Sequence[Channel]) -> Any:
    """The indices of the fewest samples (the first and the last among them) from which
    every channel plays within its tolerances at every one of ``times`` (module docstring:
    greedy, the farthest next sample found by doubling then bisecting)."""
    t = np.asarray(times, dtype=np.float64)
    n = t.size
    if n <= 2:
        return np.arange(n)
    kept = [0]
    i = 0
    while i < n - 1:
        good, span = i + 1, 2
        while i + span < n and _holds(t, channels, i, i + span):
            good, span = i + span, span * 2
        bad = min(i + span, n)  # n: no sample beyond the last
        if bad == n and good < n - 1 and _holds(t, channels, i, n - 1):
            good = n - 1
        while bad - good > 1:
            mid = (good + bad) // 2
            if _holds(t, channels, i, mid):
                good = mid
            else:
                bad = mid
        kept.append(good)
        i = good
    return np.asarray(kept)


# ------------------------------------------------------------------------ reduce's part


#: Why the tracks of an animation are kept when some of them are not to be reduced.
NOT_ALL = (
    "kept as it is: its SkelAnimation's arrays share their sample times, which are reduced "
    "for all of its tracks together or not at all (--paths, or a track another reason keeps)"
)
#: Why held samples are kept.
HELD = "kept as it is: held (STEP) samples of a SkelAnimation are not reduced"
#: Why the tracks of an animation are kept when their times differ.
UNEQUAL = "kept as it is: its SkelAnimation's tracks have different sample times"
#: The most times the object-space budget is halved in search of a result within it.
OBJECT_TRIES = 12


@dataclass(frozen=True)
class SharedFit:
    """What :func:`plan_shared` gives a track: its new keys (``None``: kept, ``reason``), its
    worst deviation (in the track's units) and, with ``error="object"``, the worst world
    displacement (metres) of the points near its joint and below it."""

    track: Track | None
    max_error: float = 0.0
    object_error: float | None = None
    reason: str | Verdict | None = None


def shared_key(track: Track) -> Hashable | None:
    """What the tracks whose samples a file stores together have in common (the
    SkelAnimation prim), or ``None`` for a track with samples of its own."""
    return getattr(track.source, "shared_samples", None)


def plan_shared(
    tracks: Sequence[Track],
    reasons: Sequence[str | Verdict | None],
    options: ReduceOptions,
    meters_per_unit: float = 1.0,
    hierarchy: Callable[[], Hierarchy | None] | None = None,
) -> dict[int, SharedFit]:
    """Per track that shares its samples with others (:func:`shared_key`), what ``reduce``
    does with it: the fewest shared times of its group within the tolerances, every moving
    track of the group written at them, or why the group is kept.

    A group is reduced only as a whole: when one of its tracks is not to be reduced
    (``reasons``), or the source says why it cannot be (``shared_problem``: an array that
    could not be read), every one is kept. With ``error="object"`` and a ``hierarchy``
    whose nodes are the tracks' targets, the tolerance is the world-space budget split down
    the skeleton (:func:`retime.measures.hierarchy.budget`); the result is measured
    (:func:`retime.measures.hierarchy.object_errors`) and the split tightened by halves
    until it is within the budget."""
    groups: dict[Hashable, list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        key = shared_key(track)
        if key is not None:
            groups[key].append(i)
    out: dict[int, SharedFit] = {}
    for members in groups.values():
        group = [tracks[i] for i in members]
        why = _group_reason(group, [reasons[i] for i in members])
        if why is not None:
            for i in members:
                out[i] = SharedFit(None, reason=reasons[i] or why)
            continue
        for i, fit in zip(
            members, _reduce_group(group, options, meters_per_unit, hierarchy), strict=True
        ):
            out[i] = fit
    return out


def _group_reason(group: Sequence[Track], reasons: Sequence[str | Verdict | None]) -> str | None:
    problem = next((getattr(t.source, "shared_problem", None) for t in group), None)
    if problem:
        return problem
    if any(r is not None for r in reasons):
        return NOT_ALL
    if any(t.interpolation != LINEAR for t in group):
        return HELD
    first = group[0].times
    if any(not np.array_equal(t.times, first) for t in group):
        return UNEQUAL
    return None


def _kinds(group: Sequence[Track]) -> list[list[int]]:
    """The tracks of ``group`` by kind (rotation or not) and width: one channel each."""
    kinds: dict[tuple[bool, int], list[int]] = defaultdict(list)
    for k, track in enumerate(group):
        kinds[track.path == "rotation", track.components].append(k)
    return list(kinds.values())


def _channels(group: Sequence[Track], tolerances: Sequence[float]) -> list[Channel]:
    """The tracks as channels, each track an element with its tolerance: one channel for the
    tracks of each kind (:func:`_kinds`), so that a segment is checked for all of them in one
    go."""
    return [
        Channel(
            np.stack([group[k].values for k in members], axis=1),
            np.array([tolerances[k] for k in members]),
            group[members[0]].path == "rotation",
        )
        for members in _kinds(group)
    ]


def _reduce_group(
    group: Sequence[Track],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
) -> list[SharedFit]:
    times = group[0].times
    local = [options.of(t.path, meters_per_unit)[1] for t in group]
    tolerances = list(local)
    measure = _object_measure(group, options, meters_per_unit, hierarchy)
    object_errors: list[float] | None = None
    if measure is not None:
        split, errors_of = measure
        for _ in range(OBJECT_TRIES):
            tolerances = [local[k] if s is None else s for k, s in enumerate(split)]
            kept = fewest_times(times, _channels(group, tolerances))
            object_errors = errors_of(kept)
            if max(object_errors, default=0.0) <= options.tolerance:
                break
            split = [None if s is None else s / 2 for s in split]
        else:
            reason = (
                "cannot be reduced: no fewer shared samples keep the object-space error "
                "within the tolerance (error=object)"
            )
            return [SharedFit(None, reason=reason) for _ in group]
    else:
        kept = fewest_times(times, _channels(group, tolerances))
    if kept.size == times.size:
        why = unchanged("already sparse: no fewer shared samples within the tolerance")
        return [SharedFit(None, reason=why) for _ in group]
    errors = [0.0] * len(group)
    for members, channel in zip(_kinds(group), _channels(group, tolerances), strict=True):
        played = play(times, kept, channel.values, channel.rotation)
        worst = deviation(played, channel.values, channel.rotation).max(axis=0)
        for k, error in zip(members, worst.tolist(), strict=True):
            errors[k] = error
    return [
        SharedFit(
            track.with_keys(times[kept], track.values[kept], LINEAR),
            errors[k],
            None if object_errors is None else object_errors[k],
        )
        for k, track in enumerate(group)
    ]


def _object_measure(
    group: Sequence[Track],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
) -> tuple[list[float | None], Callable[[Any], list[float]]] | None:
    """With ``error="object"``: per track its tolerance from the world budget split down the
    hierarchy (``None`` for one that is no node's: a blend shape weight keeps its own), and
    a function that measures kept samples: per track the worst world displacement (metres)
    of the points within ``shell`` of its node or of any node below it."""
    if options.error != "object" or hierarchy is None:
        return None
    h = hierarchy()
    if h is None:
        return None
    index = h.index()
    nodes = [index.get(t.target) if t.path in tree.CHANNELS else None for t in group]
    if all(n is None for n in nodes):
        return None
    times = group[0].times
    local = {(n, t.path): t.values for n, t in zip(nodes, group, strict=True) if n is not None}
    shell = options.shell / meters_per_unit
    budget = tree.budget(h, local, times.size, options.tolerance / meters_per_unit, shell)
    if budget is None:  # world transforms that overflow: measured per channel
        return None
    split = [
        None if n is None else budget.tolerances.get((n, t.path), _exact(t))
        for n, t in zip(nodes, group, strict=True)
    ]

    def errors_of(kept: Any) -> list[float]:
        after = {
            key: play(times, kept, v[:, None, :], key[1] == "rotation")[:, 0, :]
            for key, v in local.items()
        }
        error = tree.object_errors(h, local, after, times.size, shell) * meters_per_unit
        carried = error.copy()
        for k in range(h.size):
            for j in tree.ancestors(h, k):
                carried[j] = max(carried[j], error[k])
        return [0.0 if n is None else float(carried[n]) for n in nodes]

    return split, errors_of


def _exact(track: Track) -> float:
    """The tolerance of a channel the budget gives none (it stays put): its values' own
    rounding, a millionth of their size."""
    return 1e-6 * max(1.0, float(np.abs(track.values).max()))


__all__ = ["Channel", "SharedFit", "deviation", "fewest_times", "plan_shared", "play", "shared_key"]
