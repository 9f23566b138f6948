"""The last pass of LINEAR output: drop every key the played curve does not need.

The fitter (:func:`retime.hermite.fit.fit_linear_many`) searches keys that reach as far as
they can and then refines; its result can still hold keys whose removal would keep every
sample within the tolerance (on an exact straight line, say, where a search that checks a
reach from each key stops early). gltf-transform's ``resample`` is one greedy pass that
drops such keys. :func:`prune` is that pass done until nothing more can go, so LINEAR
output never keeps a key that a greedy pass could drop:

* a round looks at every inner key ``k`` with its kept neighbours ``p`` and ``q`` and
  plays ``p`` to ``q`` as one LINEAR segment (the keys as stored, float32 for glTF; slerp
  for rotations, as glTF players play it), against every sample in ``(t_p, t_q)``;
* the keys whose segment stays within the tolerance may go, but not two neighbours in one
  round (each was checked with the other kept): of each run of such keys every other one
  goes, from the first;
* rounds repeat until no key may go (a run of ``n`` collinear keys is gone in about
  ``log₂ n`` rounds).

The samples are those the operation checks its keys against (``bake``: the file's curve at
its samples; ``reduce``: the original keys, and for rotations the midpoints between them),
so the pass keeps the operation's guarantee: every sample within the tolerance, the
between-sample bounds unchanged.

Rotation keys are hemisphere-aligned (each in its predecessor's), so a player that blends
the components of neighbouring keys (Blender) interpolates the same way round as one that
slerps; ``max_angle`` keeps merged segments short enough for such a player
(:func:`blend_budget`, :mod:`retime.hermite.fit.blending`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from ._lazy import module
from .hermite.interpolation import LINEAR
from .hermite.playback import as_stored, norm, rotation_angle_of_units, slerp, unit

np = module("numpy")

if TYPE_CHECKING:
    from .track import Track

#: The finest angle tolerance a LINEAR fit is asked for, in radians. A kept key is checked
#: against itself through two normalisations in float64, which read up to about 5e-16 rad
#: apart; a tolerance below that rejects every key, keeping all of them, even on an exact
#: straight line. This floor is 20 times that rounding and far below what float32 keys
#: resolve (about 1e-7 rad), so no motion a file can hold is judged differently.
ANGLE_FLOOR = 1e-14

#: The most rounds of :func:`prune` (each drops about half of every run of droppable keys).
MAX_ROUNDS = 64


def prune(
    times: Any,
    values: Any,
    at: Any,
    reference: Any,
    tolerance: float,
    metric: str,
    stored_as: Any = "float32",
    max_angle: float | None = None,
) -> tuple[Any, float]:
    """Which of the LINEAR keys ``(times (m,), values (m, k))`` stay, as a boolean mask
    ``(m,)``, and the largest deviation of the kept keys from ``reference (n, k)`` at
    ``at (n,)`` (in the metric's unit: radians for ``angle``, where ``values`` are
    hemisphere-aligned quaternions and ``reference`` unit ones).

    The first and last keys always stay. A key goes only if the segment of its kept
    neighbours, as a player plays it (keys rounded to ``stored_as``), is within
    ``tolerance`` of every sample strictly between them, and for ``angle`` spans at most
    ``max_angle`` radians of rotation (when given). Samples must be increasing and cover the
    keys' span."""
    t = np.asarray(times, dtype=np.float64)
    keep = np.ones(t.size, dtype=bool)
    tk = as_stored(t, np.dtype(stored_as))
    vk = as_stored(values, np.dtype(stored_as))
    if metric == "angle":
        vk = unit(vk)
    at = np.asarray(at, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    # whether each key may go, known until one of its kept neighbours changes
    may_go = np.zeros(t.size, dtype=bool)
    stale = np.ones(t.size, dtype=bool)
    for _ in range(MAX_ROUNDS):
        idx = np.flatnonzero(keep)
        if idx.size < 3:
            break
        inner = idx[1:-1]
        need = stale[inner]
        worst = _merged_errors(tk[idx], vk[idx], at, reference, metric, need)
        ok = worst <= tolerance
        if metric == "angle" and max_angle is not None:
            ok &= rotation_angle_of_units(vk[idx[:-2]], vk[idx[2:]]) <= max_angle
        may_go[inner[need]] = ok[need]
        stale[inner] = False
        drop = _every_other(may_go[inner])
        if not drop.any():
            break
        at_idx = np.flatnonzero(drop) + 1  # positions in idx of the keys that go
        stale[idx[at_idx - 1]] = stale[idx[at_idx + 1]] = True
        keep[inner[drop]] = False
    idx = np.flatnonzero(keep)
    return keep, float(_errors(tk[idx], vk[idx], at, reference, metric).max(initial=0.0))


def _played(tk: Any, vk: Any, left: Any, right: Any, at: Any, metric: str) -> Any:
    """Keys ``left``, ``right`` (indices into ``tk``, ``vk``) played as one LINEAR segment
    at ``at`` (each sample its own segment), clamped to the segment."""
    u = np.clip((at - tk[left]) / (tk[right] - tk[left]), 0.0, 1.0)
    if metric == "angle":
        return unit(slerp(vk[left], vk[right], u))
    return vk[left] + u[:, None] * (vk[right] - vk[left])


def _deviation(played: Any, reference: Any, metric: str) -> Any:
    if metric == "angle":
        return rotation_angle_of_units(played, reference)
    return norm(played - reference)


def _errors(tk: Any, vk: Any, at: Any, reference: Any, metric: str) -> Any:
    """Per sample, the deviation of the keys ``tk``, ``vk`` as played from ``reference``."""
    if tk.size == 1:
        return _deviation(np.broadcast_to(vk[0], reference.shape), reference, metric)
    seg = np.clip(np.searchsorted(tk, at, side="right") - 1, 0, tk.size - 2)
    return _deviation(_played(tk, vk, seg, seg + 1, at, metric), reference, metric)


def _merged_errors(tk: Any, vk: Any, at: Any, reference: Any, metric: str, need: Any) -> Any:
    """Per inner key ``j`` of ``tk``, ``vk`` (``m - 2`` of them), the largest deviation from
    ``reference`` of the segment from key ``j - 1`` to key ``j + 1``, over the samples
    between those keys: each sample lies in one segment ``s`` (a sample at key ``s``'s own
    time in segment ``s``) and is checked for the merges of keys ``s`` (segment
    ``s - 1..s + 1``) and ``s + 1`` (``s..s + 2``, where a sample at key ``s`` is that kept
    key's own, unchanged). Only the keys where ``need`` (``m - 2``) is true are checked;
    the others read 0."""
    m = tk.size
    seg = np.searchsorted(tk, at, side="right") - 1
    inside = (seg >= 0) & (seg <= m - 2)
    worst = np.zeros(m - 2)
    s, a, r = seg[inside], at[inside], reference[inside]
    for merged in (s, s + 1):  # the key merged away: s (its right half), s + 1 (its left)
        valid = (merged >= 1) & (merged <= m - 2)
        valid[valid] = need[merged[valid] - 1]
        k = merged[valid]
        err = _deviation(_played(tk, vk, k - 1, k + 1, a[valid], metric), r[valid], metric)
        np.maximum.at(worst, k - 1, err)
    return worst


def _every_other(ok: Any) -> Any:
    """Of each run of ``True`` in ``ok``, its first, third, fifth... entries: no two
    neighbours."""
    ok = np.asarray(ok, dtype=bool)
    if not ok.any():
        return ok
    starts = ok & ~np.concatenate([[False], ok[:-1]])
    run_start = np.maximum.accumulate(np.where(starts, np.arange(ok.size), 0))
    return ok & ((np.arange(ok.size) - run_start) % 2 == 0)


def prune_fit(fit: Any, track: Track, metric: str, tolerance: float) -> Any:
    """A LINEAR :class:`retime.hermite.fit.Fit` of the LINEAR ``track``'s keys, with every
    key dropped that :func:`prune` can drop within ``tolerance`` of the track as a player
    plays it; or, where fewer, what :func:`prune` leaves of all the track's keys (not for a
    fit whose values are not the track's: a loop's closed ends).

    The samples are the track's keys; for rotations also the midpoints between them. Kept
    keys are some of the track's, so between two of the track's keys both the track and the
    fit are straight, and their distance is largest at one of those keys; slerp bends the
    difference of two rotations a little, which the midpoints see."""
    from .hermite.fit import Fit, align_hemispheres

    t, v = track.times, track.values
    at, reference = t, v
    if metric == "angle":
        v = unit(v)
        mid = (t[:-1] + t[1:]) / 2.0
        between = unit(slerp(v[:-1], v[1:], np.full(mid.size, 0.5)))
        order = np.argsort(np.concatenate([t, mid]), kind="stable")
        at = np.concatenate([t, mid])[order]
        reference = np.concatenate([v, between])[order]
    keep, error = prune(fit.times, fit.values, at, reference, tolerance, metric, track.stored_as)
    indices = fit.indices[keep]
    every = align_hemispheres(track.values) if metric == "angle" else track.values
    if (
        track.interpolation == LINEAR
        and fit.indices.size < t.size  # else the pass above started from every key
        and np.array_equal(fit.values, every[fit.indices])
    ):
        # the same pass from every key, as a greedy pass over the input runs: where rounding
        # decides which of two near keys goes, its choice may leave fewer
        kept, worst = prune(t, every, at, reference, tolerance, metric, track.stored_as)
        if kept.sum() < indices.size:
            indices, error = np.flatnonzero(kept), worst
    if indices.size == fit.indices.size:
        return fit
    values = align_hemispheres(every[indices]) if metric == "angle" else every[indices]
    return Fit(indices, t[indices], values, None, None, fit.interpolation, error)


def blend_budget(track: Track, budget: float) -> float:
    """The largest deviation, in radians, a player that blends the components of LINEAR
    rotation keys (Blender) may add to slerp: ``budget`` (the share of the angle tolerance
    left to it), or, for a LINEAR track whose own keys blend farther from their slerp, that
    (``K θ³`` of its widest segment, :data:`retime.hermite.fit.blending.BLEND_BOUND`):
    such a player already plays the input that far off, and keys added to do better than
    the input would be keys a slerping player does not need (at a tolerance near
    :data:`ANGLE_FLOOR`, a share of it would cut every segment into thousands)."""
    from .hermite.fit.blending import BLEND_BOUND

    if track.path != "rotation" or track.interpolation != LINEAR or track.keys < 2:
        return budget
    q = unit(track.values)
    theta = float(rotation_angle_of_units(q[:-1], q[1:]).max())
    return max(budget, BLEND_BOUND * theta**3)


def blend_angle(budget: float) -> float:
    """The widest rotation (radians) of a LINEAR segment that a blending player plays within
    ``budget`` of slerp: ``K θ³ <= budget``."""
    from .hermite.fit.blending import BLEND_BOUND

    return math.inf if budget <= 0.0 else float(np.cbrt(budget / BLEND_BOUND))


__all__ = ["ANGLE_FLOOR", "blend_angle", "blend_budget", "prune", "prune_fit"]
