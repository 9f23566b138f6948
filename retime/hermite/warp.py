"""A time warp, and keyed tracks moved through it so that they play the same motion later or
sooner: what ``even`` does to every other animated property of an object it retimes.

When ``even`` moves a translation's key times from ``s_j`` to ``t_j``, the object's rotation,
scale and weights must follow, or its orientation would no longer be where it was at each
point of the path. The warp is the piecewise linear map through those pairs::

    W(s) = t_j + (s - s_j) (t_{j+1} - t_j) / (s_{j+1} - s_j)     for s_j <= s <= s_{j+1}

with slope 1 before ``s_0`` and after ``s_n`` (``even`` keeps both ends, so ``W`` is the
identity there). A track ``x(s)`` moved through it is ``y(t) = x(W⁻¹(t))``: the same value at
the corresponding time. :func:`warp_keys` makes that exact for a player's interpolation: it
first adds a key wherever ``W`` bends inside a segment of the track (a knot ``s_j`` with a
different rate on either side), with the value and slope the track has there, so that ``W`` is
linear on every segment; then each key moves to ``W(s)`` and each cubic slope is divided by
the rate ``W'`` on its side (a segment played faster has steeper slopes). LINEAR and STEP keys
need no slopes; a LINEAR rotation's added key is on the slerp between its neighbours, as glTF
players interpolate rotations.

Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

from .._lazy import module
from .curve import evaluate
from .interpolation import CUBIC, LINEAR, STEP
from .playback import rotation_angle_of_units, slerp

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

    Array = NDArray[np.float64]

#: A bend of the warp closer than this share of a track's time span to one of its keys adds
#: no key: the two would be the same time once stored (float32 times in glTF), and the
#: motion between them too short to tell.
SEPARATION = 1e-6


@dataclass(frozen=True, eq=False)
class TimeWarp:
    """The piecewise linear time warp ``W`` through ``(old[j], new[j])`` (module docstring).

    Attributes:
        old, new: ``(m,)`` strictly increasing times, ``W(old[j]) = new[j]``.
    """

    old: Array
    new: Array

    def __call__(self, s: ArrayLike) -> Array:
        """``W(s)``, any shape."""
        x = np.asarray(s, dtype=np.float64)
        inside = np.interp(x, self.old, self.new)
        before = x + (self.new[0] - self.old[0])
        after = x + (self.new[-1] - self.old[-1])
        return np.where(x < self.old[0], before, np.where(x > self.old[-1], after, inside))

    def inverse(self, t: ArrayLike) -> Array:
        """``W⁻¹(t)``: the original time of the new time ``t``."""
        return TimeWarp(self.new, self.old)(t)

    @property
    def rates(self) -> Array:
        """``W'`` on each interval ``(old[j], old[j+1])``, ``(m - 1,)``."""
        return np.diff(self.new) / np.diff(self.old)

    @property
    def identity(self) -> bool:
        """Whether ``W(s) = s`` everywhere."""
        return bool(np.array_equal(self.old, self.new))

    def bends(self) -> Array:
        """The old times where ``W'`` changes: knots with another rate on either side (the
        ends included, where the rate outside is 1)."""
        rates = np.concatenate([[1.0], self.rates, [1.0]])
        return self.old[rates[:-1] != rates[1:]]

    def rate(self, s: ArrayLike, *, after: bool) -> Array:
        """``W'`` just after (or just before) the old times ``s``: 1 outside the knots."""
        rates = np.concatenate([[1.0], self.rates, [1.0]])
        return rates[np.searchsorted(self.old, s, side="right" if after else "left")]

    def added_times(self, times: ArrayLike) -> Array:
        """The bends strictly inside the span of keys at ``times``, not at (or, by
        :data:`SEPARATION` of the span, next to) one of them: where a track moved through
        the warp needs a key of its own for the warp to be linear on each of its segments."""
        t = np.asarray(times, dtype=np.float64)
        if t.size < 2:
            return np.empty(0)
        bends = self.bends()
        bends = bends[(bends > t[0]) & (bends < t[-1])]
        if not bends.size:
            return bends
        near = np.clip(np.searchsorted(t, bends), 1, t.size - 1)
        gap = np.minimum(bends - t[near - 1], t[near] - bends)
        return bends[gap > SEPARATION * (t[-1] - t[0])]


class Keys(NamedTuple):
    """Keys of one track: times ``(n,)``, values ``(n, k)``, and cubic slopes or ``None``."""

    times: Array
    values: Array
    in_slopes: Array | None = None
    out_slopes: Array | None = None


def _values_at(keys: Keys, interpolation: str, at: Array, rotation: bool) -> Keys:
    """Values (and slopes) of a track at times ``at`` inside its span, as a player has them."""
    t, v = keys.times, keys.values
    seg = np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 2)
    if interpolation == CUBIC:
        value, slope = evaluate(t, v, keys.in_slopes, keys.out_slopes, at)
        if rotation:  # a key must be a unit quaternion; players normalise between keys
            norm = np.linalg.norm(value, axis=1, keepdims=True)
            norm = np.where(norm > 0, norm, 1.0)  # a zero quaternion has no direction to keep
            value, slope = value / norm, slope / norm
        return Keys(at, value, slope, slope.copy())
    u = (at - t[seg]) / (t[seg + 1] - t[seg])
    if rotation and interpolation == LINEAR:
        return Keys(at, slerp(v[seg], v[seg + 1], u))
    if interpolation == LINEAR:
        return Keys(at, v[seg] + u[:, None] * (v[seg + 1] - v[seg]))
    return Keys(at, v[seg].copy())


def warp_keys(warp: TimeWarp, keys: Keys, interpolation: str, *, rotation: bool = False) -> Keys:
    """``keys`` moved through ``warp`` so that the track plays ``x(W⁻¹(t))`` (module docstring).

    Keys are added where the warp bends inside a segment (:meth:`TimeWarp.added_times`; not
    for STEP keys, which hold their value anyway), then every time becomes ``W(s)`` and every
    cubic slope is divided by the rate of the warp on its side of the key. ``rotation``: values
    are quaternions, and LINEAR keys are added on the slerp. The added keys are exact: on each
    segment of the result the warp is linear, and a linear change of time is what every
    interpolation commutes with. One case is not: a cubic rotation is played normalised, and
    its added key must be a unit quaternion, so it is the curve's value and slope divided by
    the value's length (the direction and its rate of change are the curve's, but not the
    segments on either side); :func:`rotation_deviation` measures what that costs.
    """
    t = np.asarray(keys.times, dtype=np.float64)
    cubic = interpolation == CUBIC
    if interpolation != STEP and t.size >= 2:
        added = warp.added_times(t)
        if added.size:
            extra = _values_at(keys, interpolation, added, rotation)
            order = np.argsort(np.concatenate([t, added]), kind="stable")

            def merged(a: Array | None, b: Array | None) -> Array | None:
                return None if a is None or b is None else np.concatenate([a, b])[order]

            keys = Keys(
                merged(keys.times, extra.times),
                merged(keys.values, extra.values),
                merged(keys.in_slopes, extra.in_slopes),
                merged(keys.out_slopes, extra.out_slopes),
            )
            t = keys.times
    new = warp(t)
    if not cubic or t.size < 2:
        return Keys(new, keys.values, keys.in_slopes, keys.out_slopes)
    return Keys(
        new,
        keys.values,
        keys.in_slopes / warp.rate(t, after=False)[:, None],
        keys.out_slopes / warp.rate(t, after=True)[:, None],
    )


def rotation_deviation(warp: TimeWarp, old: Keys, new: Keys, samples: int = 16) -> float:
    """The largest angle, in radians, between a cubic rotation track as it was at ``s`` and
    moved through ``warp`` at ``W(s)``, both normalised as players show them; ``samples``
    times on each segment of the moved track. ``nan`` where the track passes through a zero
    quaternion (no rotation at all)."""
    u = np.linspace(0.0, 1.0, samples + 1)[:-1]
    at = np.append((new.times[:-1, None] + np.diff(new.times)[:, None] * u).ravel(), new.times[-1])
    played, _ = evaluate(new.times, new.values, new.in_slopes, new.out_slopes, at)
    was, _ = evaluate(old.times, old.values, old.in_slopes, old.out_slopes, warp.inverse(at))
    with np.errstate(invalid="ignore", divide="ignore"):  # zero quaternions: nan, no angle
        a = played / np.linalg.norm(played, axis=1, keepdims=True)
        b = was / np.linalg.norm(was, axis=1, keepdims=True)
    return float(np.max(rotation_angle_of_units(a, b)))
