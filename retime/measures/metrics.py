"""Motion-quality metrics of a sampled curve: the paper's Table 1 criteria as numbers.

Pure numpy, no I/O. Every function takes a curve sampled **segment by segment**: segment
``i`` spans the key interval ``[t_i, t_{i+1}]`` and holds ``m`` samples from ``t_i`` to
``t_{i+1}`` inclusive, equally spaced in time, so that both one-sided limits at every interior
key are present (the last sample of segment ``i - 1`` is ``t_i⁻``, the first of segment ``i``
is ``t_i⁺``). Arrays:

- ``times``: ``(s, m)`` sample times, ``s = n - 1`` segments of ``n`` keys, ``m >= 3`` odd;
- ``position``, ``velocity``, ``acceleration``: ``(s, m, k)`` the curve ``P(t)``, ``P'(t)``,
  ``P''(t)`` at those times (exact derivatives, not finite differences);
- ``key_values``: ``(n, k)`` the keys ``P_i``.

Notation: speed ``σ(t) = |P'(t)|``, duration ``T = t_n - t_0``, unit direction
``e(t) = P'(t) / |P'(t)|`` wherever ``σ(t) > ε`` with ``ε = 1e-9 · max σ`` (elsewhere the
direction is undefined and the sample is skipped).

Integrals over time use the composite Simpson rule on each segment; it is exact for the
bending energy of a piecewise cubic (whose ``|P''|²`` is quadratic on each segment) and has an
``O(h⁴)`` error for the speed integrals. Maxima over a segment are taken over its samples.

Criteria of L. Chen and L. Li (2016), Table 1: *velocity uniformity* → :func:`speed_cv` and
:func:`speed_jumps`; *direction uniformity* → :func:`total_turning` and :func:`velocity_turns`;
*fairness* → :func:`bending_energy`; plus :func:`overshoot`, which the paper shows but does
not name.

The report's columns are :data:`METRICS`, at the end of this module (``inspect`` compares
authored tangents on two of them, :mod:`retime.measures.tangents`): each :class:`Metric`
holds its key, table header, unit, format, criterion, definition and the function that
computes it from a sampled curve. Adding a metric touches this file only: write its formula,
then its :class:`Metric` entry; the report's measurement, its text and JSON views and its HTML
page read every column from :data:`METRICS`. ``even`` measures its speed with
:func:`speed_cv` on :func:`samples_per_segment` samples, so that it and the report agree on
what an even speed is.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .curve import Samples

Array = NDArray[np.float64]

#: Speeds below this fraction of the largest speed are rounding: no direction, zero speed.
DIRECTION_EPS = 1e-9
#: Overshoots below this fraction of the keys' extent are rounding.
ROUNDING = 1e-12


def _check(times: Array, *arrays: Array) -> None:
    if times.ndim != 2 or times.shape[1] < 3 or times.shape[1] % 2 == 0:
        raise ValueError(
            f"`times` must have shape (segments, m) with m odd and >= 3, got {times.shape}"
        )
    for a in arrays:
        if a.shape[:2] != times.shape or a.ndim != 3:
            raise ValueError(f"sampled arrays must have shape {times.shape} + (k,), got {a.shape}")


def samples_per_segment(segments: int, budget: int = 200_000) -> int:
    """Odd sample count per segment for the metrics: 65, fewer for long tracks (>= 9).

    Odd for Simpson's rule; ``budget`` bounds the samples of a whole track.
    """
    per = max(9, min(65, budget // max(segments, 1)))
    return per if per % 2 else per - 1


def simpson_weights(m: int) -> Array:
    """The composite Simpson weights ``1, 4, 2, 4, ..., 2, 4, 1`` of ``m`` (odd) samples."""
    w = np.ones(m)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return w


#: Numbers per matrix-vector product of :func:`_row_sums` (rows times samples): in cache, and
#: below OpenBLAS's threshold for a second thread (9,216), which would spin between calls and
#: double the CPU time.
PRODUCT = 1 << 13


def _rows(m: int) -> int:
    """Rows per product of :func:`_row_sums` for ``m`` samples a row: a power of two (at least
    64), so that every product starts at a whole multiple of the BLAS kernel's row grouping
    and gives the numbers of one product over all rows."""
    return max(64, 1 << max(0, (PRODUCT // m).bit_length() - 1))


def _row_sums(f: Array, w: Array, shift: float | None = None) -> Array:
    """``f @ w`` (or ``(f - shift)² @ w``) for ``f`` ``(s, m)``, :func:`_rows` rows at a time."""
    out = np.empty(f.shape[0])
    step = _rows(f.shape[1])
    for start in range(0, f.shape[0], step):
        rows = f[start : start + step]
        if shift is not None:
            rows = (rows - shift) ** 2
        np.matmul(rows, w, out=out[start : start + step])
    return out


def integrate(times: Array, f: Array) -> float:
    """``∫ f dt`` over all segments, composite Simpson per segment.

    ``times`` and ``f`` are ``(s, m)`` with ``m`` odd; each row is equally spaced. With
    ``h = (t_{i+1} - t_i) / (m - 1)`` on each segment::

        ∫ ≈ h/3 (f_0 + 4 f_1 + 2 f_2 + ... + 2 f_{m-3} + 4 f_{m-2} + f_{m-1})
    """
    m = times.shape[1]
    h = (times[:, -1] - times[:, 0]) / (m - 1)
    return float(np.sum(h / 3.0 * _row_sums(f, simpson_weights(m))))


def speed_cv(times: Array, velocity: Array) -> float:
    """Velocity uniformity: the coefficient of variation of speed over time.

    ``μ = (1/T) ∫ σ dt``, ``CV = sqrt((1/T) ∫ (σ - μ)² dt) / μ`` over ``[t_0, t_n]``.
    0 means constant speed. ``nan`` if the curve never moves (``μ = 0``).
    """
    _check(times, velocity)
    speed = np.linalg.norm(velocity, axis=-1)
    return speed_cv_of(times[:, -1] - times[:, 0], float(times[-1, -1] - times[0, 0]), speed)


def speed_cv_of(spans: Array, duration: float, speed: Array) -> float:
    """:func:`speed_cv` from the speeds ``σ`` ``(s, m)`` sampled as it samples them, each
    segment's time span ``(s,)`` (its last sample's time less its first's) and the
    duration ``T``: for a caller that makes the speeds a block of segments at a time
    (``even``) and never holds the velocities of a whole track. The same numbers."""
    m = speed.shape[1]
    w = simpson_weights(m)
    step = spans / (m - 1) / 3.0  # Simpson's h / 3, as :func:`integrate` weighs each segment
    mean = float(np.sum(step * _row_sums(speed, w))) / duration
    if not mean > 0:
        return float("nan")
    var = float(np.sum(step * _row_sums(speed, w, mean))) / duration
    return float(np.sqrt(max(var, 0.0)) / mean)


def speed_jumps(velocity: Array) -> Array:
    """Speed jump at each interior key: the relative change of speed across the key.

    ``J_i = |σ(t_i⁺) - σ(t_i⁻)| / max(σ(t_i⁻), σ(t_i⁺))`` for ``i = 1..n-1``; ``J_i = 0``
    where both speeds are 0 (below ``ε``, as a rounded zero tangent is). ``J_i ∈ [0, 1]``:
    0 is a speed-continuous key, 0.5 a key where the speed halves or doubles, 1 a key where
    the motion stops dead or starts from rest on one side only. Returns ``(s - 1,)``; the
    direction change is :func:`velocity_turns`.
    """
    speed = np.linalg.norm(velocity, axis=-1)
    still = DIRECTION_EPS * speed.max(initial=0.0)
    speed = np.where(speed > still, speed, 0.0)
    before, after = speed[:-1, -1], speed[1:, 0]
    top = np.maximum(before, after)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(top > 0, np.abs(after - before) / top, 0.0)


def _directions(velocity: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Unit directions of all samples, flattened in time order, and where they are defined."""
    v = velocity.reshape(-1, velocity.shape[-1])
    speed = np.linalg.norm(v, axis=-1)
    top = speed.max(initial=0.0)
    ok = speed > DIRECTION_EPS * top if top > 0 else np.zeros(speed.shape, bool)
    e = np.zeros_like(v)
    e[ok] = v[ok] / speed[ok, None]
    return e, ok


def _angle(a: Array, b: Array) -> Array:
    """Angle between unit vectors, in radians, stable for small and near-π angles."""
    return 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def total_turning(velocity: Array) -> float:
    """Direction uniformity: the total turning of the velocity direction, in radians.

    ``Θ = ∫ |de/dt| dt`` (in 3-D, the total curvature ``∫ κ ds`` of the path), computed as the
    sum of the angles between consecutive defined directions ``e`` in time order. It includes
    the turn at each key (``t_i⁻`` to ``t_i⁺``) and a reversal through a stop (``π``).
    A straight path has ``Θ = 0``, a full circle ``2π``.
    """
    e, ok = _directions(velocity)
    e = e[ok]
    if e.shape[0] < 2:
        return 0.0
    return float(np.sum(_angle(e[:-1], e[1:])))


def velocity_turns(velocity: Array) -> Array:
    """Direction change at each interior key, in radians: ``θ_i = ∠(e(t_i⁻), e(t_i⁺))``.

    Each side's direction is the nearest defined direction on that side of the key (its limit
    where the speed at the key is 0). 0 where either side never moves. Returns ``(s - 1,)``.
    """
    s, m = velocity.shape[:2]
    e, ok = _directions(velocity)
    idx = np.arange(ok.size)
    last_before = np.maximum.accumulate(np.where(ok, idx, -1))
    first_after = np.minimum.accumulate(np.where(ok, idx, ok.size)[::-1])[::-1]
    keys = np.arange(1, s)
    before = last_before[keys * m - 1]
    after = first_after[keys * m]
    good = (before >= 0) & (after < ok.size)
    out = np.zeros(keys.shape)
    out[good] = _angle(e[before[good]], e[after[good]])
    return out


def bending_energy(times: Array, acceleration: Array) -> float:
    """Fairness: the bending energy ``E = Σ_i ∫_{t_i}^{t_{i+1}} |P''(t)|² dt``.

    The integral is taken inside the segments. A jump of velocity at a key (a corner of a
    LINEAR path, the speed change of a shape-continuous Hermite key) would put a Dirac delta
    into ``P''`` and make ``∫|P''|²`` infinite; those jumps are measured by
    :func:`speed_jumps` and :func:`velocity_turns` instead. Units: value² / time³ (the report
    passes times in seconds: value² / s³). Lower is fairer;
    the natural cubic spline has the lowest ``E`` of all C² curves through the keys.
    """
    _check(times, acceleration)
    return integrate(times, np.sum(acceleration * acceleration, axis=-1))


def segment_overshoot(position: Array, key_values: Array) -> Array:
    """How far each segment leaves the box of its two keys: ``(s,)``.

    ``O_i = max_{t ∈ [t_i, t_{i+1}]} |P(t) - clamp(P(t), lo_i, hi_i)|`` with
    ``lo_i = min(P_i, P_{i+1})`` and ``hi_i = max(P_i, P_{i+1})`` per component: the Euclidean
    distance from the curve to the axis-aligned box spanned by the segment's keys. Distances
    below ``1e-12`` of the keys' largest extent are rounding and count as 0.
    """
    if key_values.shape[0] != position.shape[0] + 1:
        raise ValueError(
            f"`key_values` must have one more row than segments ({position.shape[0] + 1}), "
            f"got {key_values.shape[0]}"
        )
    lo = np.minimum(key_values[:-1], key_values[1:])[:, None, :]
    hi = np.maximum(key_values[:-1], key_values[1:])[:, None, :]
    outside = position - np.clip(position, lo, hi)
    dist = np.linalg.norm(outside, axis=-1).max(axis=1)
    extent = float(np.ptp(key_values, axis=0).max(initial=0.0)) if key_values.size else 0.0
    return np.where(dist > ROUNDING * extent, dist, 0.0)


def overshoot(position: Array, key_values: Array) -> float:
    """Overshoot: the largest :func:`segment_overshoot`, ``O = max_i O_i``, in value units.

    0 means every segment stays inside the box of its keys (PCHIP and LINEAR always do).
    """
    return float(segment_overshoot(position, key_values).max(initial=0.0))


# -- the report's columns --------------------------------------------------------------------------


class Measured(NamedTuple):
    """What a :class:`Metric` computes for one curve: its value, and the per-key array behind
    it for a metric with :attr:`Metric.per_key` (``None`` otherwise)."""

    value: float
    per_key: Array | None = None


@dataclass(frozen=True)
class Metric:
    """One column of the report: how it is named and shown, and how it is computed.

    Attributes:
        key: its key in the JSON (``metrics`` and each curve's ``metrics``).
        header: the column header of the tables.
        unit: the unit of its values ("" for a ratio).
        criterion: the paper's criterion it measures.
        definition: the formula in words, shown under the tables and in the HTML page.
        fmt: the :func:`format` spec of a table cell.
        compute: ``compute(samples, key_values) -> Measured`` on a curve sampled segment by
            segment (:class:`retime.measures.curve.Samples`; ``key_values`` is ``(n, k)``).
        per_key: the name of the per-key array in the JSON (``per_key``), "" if none.
        needs_velocity: undefined (``nan``) for a curve that jumps at its keys (STEP), whose
            velocity does not exist; False for metrics of the positions alone.
    """

    key: str
    header: str
    unit: str
    criterion: str
    definition: str
    fmt: str
    compute: Callable[[Samples, Array], Measured]
    per_key: str = ""
    needs_velocity: bool = True


def _speed_cv(smp: Samples, key_values: Array) -> Measured:
    return Measured(speed_cv(smp.times, smp.velocity))


SPEED_CV = Metric(
    "speed_cv",
    "speed CV",
    "",
    "velocity uniformity",
    "coefficient of variation of speed over time: sqrt((1/T)∫(σ-μ)²dt)/μ, "
    "σ = |P'(t)|, μ = (1/T)∫σ dt; 0 = constant speed",
    ".4f",
    _speed_cv,
)


def _speed_jump_max(smp: Samples, key_values: Array) -> Measured:
    jumps = speed_jumps(smp.velocity)
    return Measured(float(jumps.max(initial=0.0)), jumps)


SPEED_JUMP_MAX = Metric(
    "speed_jump_max",
    "speed jump",
    "",
    "velocity uniformity",
    "largest relative change of speed across an interior key: "
    "max_i |σ(t_i+) - σ(t_i-)| / max(σ(t_i-), σ(t_i+)); 0 = speed-continuous",
    ".4f",
    _speed_jump_max,
    per_key="speed_jump",
)


def _turning_deg(smp: Samples, key_values: Array) -> Measured:
    return Measured(math.degrees(total_turning(smp.velocity)))


TURNING_DEG = Metric(
    "turning_deg",
    "turning°",
    "degrees",
    "direction uniformity",
    "total turning of the velocity direction ∫|de/dt|dt, e = P'/|P'|, "
    "including the turns at keys; 0 = straight",
    ".2f",
    _turning_deg,
)


def _key_turn_max_deg(smp: Samples, key_values: Array) -> Measured:
    turns = np.degrees(velocity_turns(smp.velocity))
    return Measured(float(turns.max(initial=0.0)), turns)


KEY_TURN_MAX_DEG = Metric(
    "key_turn_max_deg",
    "key turn°",
    "degrees",
    "direction uniformity",
    "largest direction change at an interior key: max_i ∠(e(t_i-), e(t_i+)); "
    "0 = direction-continuous",
    ".2f",
    _key_turn_max_deg,
    per_key="turn_deg",
)


def _bending_energy(smp: Samples, key_values: Array) -> Measured:
    return Measured(bending_energy(smp.times, smp.acceleration))


BENDING_ENERGY = Metric(
    "bending_energy",
    "bending (value²/s³)",
    "value²/s³",
    "fairness",
    "bending energy Σ_i ∫ over [t_i, t_i+1] of |P''(t)|² dt (inside segments); lower = fairer",
    ".5g",
    _bending_energy,
)


def _overshoot(smp: Samples, key_values: Array) -> Measured:
    per_segment = segment_overshoot(smp.position, key_values)
    return Measured(float(per_segment.max(initial=0.0)), per_segment)


OVERSHOOT = Metric(
    "overshoot",
    "overshoot",
    "value units",
    "path bounds",
    "largest distance from the curve to the axis-aligned box of the two keys of "
    "its segment; 0 = stays between its keys",
    ".4g",
    _overshoot,
    per_key="overshoot",
    needs_velocity=False,
)

#: The report's columns, in table order.
METRICS: tuple[Metric, ...] = (
    SPEED_CV,
    SPEED_JUMP_MAX,
    TURNING_DEG,
    KEY_TURN_MAX_DEG,
    BENDING_ENERGY,
    OVERSHOOT,
)
