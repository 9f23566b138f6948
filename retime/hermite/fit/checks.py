"""The player-precision check: keys as a player plays them, against the samples.

Key times, values and slopes are rounded to the stored type (:func:`..playback.as_stored`),
then played in float64 (:mod:`..playback`: the Hermite basis, slerp); the error is a distance,
or the rotation angle between normalised quaternions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..._lazy import module
from ..interpolation import CUBIC, LINEAR, STEP
from ..playback import (
    hermite_basis,
    hermite_rows,
    norm,
    rotation_angle_of_units,
    slerp,
    unit,
)
from .inputs import check_quaternions, choose, float_dtype, one_track
from .model import METRICS, Fit, Keys, ToleranceError, Tracks, stored

np = module("numpy")

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, DTypeLike

    from .model import Array, Index, Mask


def rotation_angle(a: ArrayLike, b: ArrayLike) -> Array:
    """Rotation angle in radians between quaternions ``a`` and ``b`` ``(..., 4)``.

    Both are normalised; then ``θ = 4 atan2(min(|a-b|, |a+b|), max(|a-b|, |a+b|))``. For unit
    4-vectors ``atan2(|a-b|, |a+b|)`` is half the angle ``φ`` between them, and the rotation
    angle is ``2φ = 2 arccos|a·b|`` (the min/max picks the nearer of ``±b``, the same
    rotation). Unlike ``arccos`` of a dot product this is accurate near 0: two equal
    quaternions read exactly 0.
    """
    p = unit(np.asarray(a, dtype=np.float64))
    q = unit(np.asarray(b, dtype=np.float64))
    return rotation_angle_of_units(p, q)


def player_error(
    times: ArrayLike,
    values: ArrayLike,
    fit: Fit,
    *,
    metric: str = "distance",
    stored_as: DTypeLike = "float32",
) -> Array:
    """Deviation ``(n,)`` of ``fit`` as a player plays it from the samples ``(times, values)``.

    The keys' times, values and slopes are rounded to ``stored_as`` and evaluated in float64
    at ``times``: STEP holds the key at or before ``t``; LINEAR interpolates (slerp for
    ``angle``); CUBICSPLINE is the Hermite formula of the module docstring; outside the keys
    the end key is held, and one key is a constant. ``distance``: ``|played - value|``;
    ``angle``: :func:`rotation_angle` of the normalised played quaternion and the value.
    """
    choose("metric", metric, METRICS)
    dtype = float_dtype(stored_as)
    t, v = one_track(times, values, "values")
    if v.shape[1] != fit.values.shape[1]:
        raise ValueError(
            f"`values` has {v.shape[1]} components but `fit` has {fit.values.shape[1]}"
        )
    if metric == "angle":
        check_quaternions(v)
    tk = stored(fit.times, dtype, "fit.times")
    vk = stored(fit.values, dtype, "fit.values")
    if fit.keys == 1:
        played = np.broadcast_to(vk[0], v.shape)
    elif fit.interpolation == STEP:
        played = vk[np.clip(np.searchsorted(tk, t, side="right") - 1, 0, fit.keys - 1)]
    else:
        j = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, fit.keys - 2)
        dt = tk[j + 1] - tk[j]
        u = np.clip((t - tk[j]) / dt, 0.0, 1.0)
        if fit.interpolation == LINEAR:
            played = interpolate_linear(vk[j], vk[j + 1], u, metric)
        elif fit.interpolation == CUBIC:
            if fit.in_slopes is None or fit.out_slopes is None:
                raise ValueError("`fit` is CUBICSPLINE but has no slopes")
            a = stored(fit.in_slopes, dtype, "fit.in_slopes")
            b = stored(fit.out_slopes, dtype, "fit.out_slopes")
            played = hermite_rows(vk[j], vk[j + 1], b[j], a[j + 1], u, dt)
        else:
            raise ValueError(f"`fit.interpolation` {fit.interpolation!r} is not known")
    return error_of(played, reference(v, metric), metric)


def reference(v: Array, metric: str) -> Array:
    return unit(v) if metric == "angle" else v


def error_of(played: Array, ref: Array, metric: str) -> Array:
    """Per-sample error of ``played`` against ``ref`` (already unit for ``angle``)."""
    if metric == "angle":
        return rotation_angle_of_units(unit(played), ref)
    return norm(played - ref)


def dot4(x: Sequence[Array], y: Sequence[Array]) -> Array:
    """The dot product of rows of four given one component at a time, summed as
    ``(x0 y0 + x2 y2) + (x1 y1 + x3 y3)``: the order in which numpy's ``einsum`` sums a row
    of four (in two interleaved lanes), so that the numbers are those of the row form
    (``einsum("ij,ij->i")``, :func:`..playback.norm`) to the last bit, as
    ``tests/test_reduce_speed.py`` checks."""
    a = x[0] * y[0]
    a += x[2] * y[2]
    b = x[1] * y[1]
    b += x[3] * y[3]
    a += b
    return a


def norm4(x0: Array, x1: Array, x2: Array, x3: Array) -> Array:
    """:func:`..playback.norm` of rows ``(x0, x1, x2, x3)`` given one component at a time
    (the sum of squares in :func:`dot4`'s order)."""
    x = (x0, x1, x2, x3)
    a = dot4(x, x)
    return np.sqrt(a, out=a)


def angle_error_columns(played: Sequence[Array], refc: Array, rows: Index | None = None) -> Array:
    """:func:`error_of` for ``angle`` with the played quaternions as four 1-D components and
    the reference component-major (``refc`` ``(4, N)``, the samples ``rows`` of it, or all).

    The same arithmetic (normalise, then ``4 atan2(min(|p-q|, |p+q|), max(...))``) without
    the ``(n, 4)`` gathers and temporaries, which cost several times the arithmetic in numpy.
    """
    p0, p1, p2, p3 = played
    length = norm4(p0, p1, p2, p3)
    p = [c / length for c in played]
    q = [c if rows is None else c.take(rows) for c in refc]
    minus = norm4(*(a - b for a, b in zip(p, q, strict=True)))
    plus = norm4(*(a + b for a, b in zip(p, q, strict=True)))
    error = np.arctan2(np.minimum(minus, plus), np.maximum(minus, plus))
    error *= 4.0
    return error


def interpolate_linear(q0: Array, q1: Array, u: Array, metric: str) -> Array:
    """Straight interpolation, or glTF slerp (shorter way) for ``angle``."""
    if metric != "angle":
        return q0 + u[:, None] * (q1 - q0)
    return slerp(unit(q0), unit(q1), u)


def play(tr: Tracks, keys: Keys, in_s: Array | None, out_s: Array | None, linear: bool) -> Array:
    """Error at every sample of the keys as the player evaluates them (``(N,)``).

    Each sample is looked up among the rounded key times of its track, as a player does: the
    rounding can move a sample that sits on a key into the neighbouring segment.
    """
    tk = tr.tr[keys.idx]
    gap = np.diff(tk)
    inside = np.ones(gap.shape, dtype=bool)
    inside[keys.last[:-1]] = False  # from a track's last key to the next track's first
    if not (gap[inside] > 0).all():
        raise ToleranceError(f"two kept key times are equal once stored as {tr.dtype.name}")
    kf, kl = keys.first[tr.track], keys.last[tr.track]
    j = np.minimum(keys.num, kl - 1)
    j = np.where((tr.t < tk[j]) & (j > kf), j - 1, j)
    j = np.where((tr.t >= tk[j + 1]) & (j + 1 < kl), j + 1, j)
    dt = tk[j + 1] - tk[j]
    u = np.clip((tr.t - tk[j]) / dt, 0.0, 1.0)
    if not linear:
        assert in_s is not None and out_s is not None
        a = tr.rounded(in_s, "in_slopes")
        b = tr.rounded(out_s, "out_slopes")
    if tr.metric == "distance" or not linear:
        # one component at a time on 1-D arrays: the same arithmetic as the (N, k) form
        # below (hermite_rows, error_of), without its (N, k) gathers and temporaries
        if not linear:
            basis = hermite_basis(u)
            c0, c1 = basis[2] * dt, basis[3] * dt
        total = np.zeros(u.shape)
        played = []
        for c in range(tr.vrc.shape[0]):
            kc = tr.vrc[c].take(keys.idx)
            p0, p1 = kc.take(j), kc.take(j + 1)
            if linear:
                p1 -= p0
                p1 *= u
                p1 += p0
            else:
                p1 *= basis[1]
                p1 += basis[0] * p0
                p1 += c0 * b[:, c].take(j)
                p1 += c1 * a[:, c].take(j + 1)
            if tr.metric != "distance":
                played.append(p1)
                continue
            p1 -= tr.vc[c]
            p1 *= p1
            total += p1
        if played:
            return angle_error_columns(played, tr.ref_columns())
        return np.sqrt(total, out=total)
    vk = tr.vr[keys.idx]
    played = interpolate_linear(vk[j], vk[j + 1], u, tr.metric)
    return error_of(played, tr.ref, tr.metric)


def constant_tracks(tr: Tracks, interpolation: str) -> tuple[Mask, Array]:
    """Which tracks are one key, and that key's player error.

    Cubic: within the tolerance of the first sample at player precision. LINEAR and STEP:
    every sample exactly equal to the first.
    """
    if tr.metric == "distance":
        # 1-D per component (the arithmetic of error_of) and, for LINEAR and STEP, the error
        # only of the tracks that are constant
        if interpolation == CUBIC:
            rows = np.arange(tr.t.shape[0])
        else:
            same = np.ones(tr.t.shape[0], dtype=bool)
            for vc in tr.vc:
                same &= vc == vc.take(tr.first).take(tr.track)
            constant = np.logical_and.reduceat(same, tr.first)
            rows = np.flatnonzero(constant[tr.track])
        track = tr.track.take(rows)
        total = np.zeros(rows.shape)
        for vrc, vc in zip(tr.vrc, tr.vc, strict=True):
            d = vrc.take(tr.first).take(track)
            d -= vc.take(rows)
            d *= d
            total += d
        error = np.sqrt(total, out=total)
        if interpolation == CUBIC:
            worst = np.maximum.reduceat(error, tr.first)
            return worst <= tr.tol, worst
        worst = np.zeros(tr.first.shape)
        if rows.size:
            lengths = (tr.last - tr.first + 1)[constant]
            worst[constant] = np.maximum.reduceat(error, np.cumsum(lengths) - lengths)
        return constant, worst
    played = tr.vr[tr.first[tr.track]]
    error = error_of(played, tr.ref, tr.metric)
    worst = np.maximum.reduceat(error, tr.first)
    if interpolation == CUBIC:
        return worst <= tr.tol, worst
    same = (tr.v == tr.v[tr.first[tr.track]]).all(axis=1)
    return np.logical_and.reduceat(same, tr.first), worst
