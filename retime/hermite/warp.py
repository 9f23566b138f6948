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

One interpolation does not commute: a CUBICSPLINE rotation plays ``n = H / |H|``, the Hermite
``H`` of the quaternion components normalised (glTF 2.0, Appendix C; three.js), and a key must
be a unit quaternion. Between two unit keys ``|H|`` may dip well below 1 (to 0.47 on a
Blender export), and ``H / |H|`` split at a unit key is no longer two cubics' normalised
curves: a unit key with the slope ``n'`` of the normalised curve leaves degrees of error
between keys. So the segments next to such a key are halved, each new key on ``n`` with slope
``n'``, until the played rotation is within the tolerance of the original at
:data:`CHECK_SAMPLES` times a segment (:func:`warp_keys` with ``tolerance``); the halves of a
segment converge to ``n`` like any Hermite interpolation of a smooth curve with exact slopes.
:func:`deviation` measures what any moved track plays against the original, as a player does.

Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

from .._lazy import module
from .curve import evaluate
from .interpolation import CUBIC, LINEAR, STEP
from .playback import norm, rotation_angle_of_units, slerp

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


#: Times at which each segment of a moved track is compared with the original (evenly spaced
#: inside it): sub-frame times for a sparse export's keys. The error is a smooth bump
#: between two keys; sampled this densely, its largest sample is its peak to well under 1 %
#: (three.js at 1,200 other times on Blender's exports finds at most the reported figure).
CHECK_SAMPLES = 64

#: At most this many rounds of halving a cubic rotation's segments (:func:`warp_keys`): each
#: round halves every segment still out of tolerance, so the shortest is ``2⁻⁴⁰`` of its
#: first length; the key spacing stops it long before.
MAX_ROUNDS = 40


def played(keys: Keys, interpolation: str, at: Array, *, rotation: bool = False) -> Array:
    """What a player shows of a track at times ``at`` inside its span, ``(m, k)``: the glTF
    CUBICSPLINE Hermite, the straight line (the slerp for a rotation) or the held value; a
    rotation normalised, as players show it (``nan`` at a zero quaternion)."""
    cubic = interpolation == CUBIC
    value = _values_at(keys, interpolation, at, rotation and not cubic).values
    if rotation and cubic:
        with np.errstate(invalid="ignore", divide="ignore"):  # a zero quaternion: nan
            return value / norm(value)[:, None]
    return value


def _values_at(keys: Keys, interpolation: str, at: Array, rotation: bool) -> Keys:
    """Values (and slopes) of a track at times ``at`` inside its span, for keys added there.

    A cubic rotation's key is the curve as players show it, ``n = H / |H|``, a unit
    quaternion as glTF requires of a key, with that curve's slope
    ``n' = (H' - n (n · H')) / |H|`` (the derivative of ``H / |H|``: the part of ``H'`` across
    the direction, shrunk by the length). A zero ``H`` has no direction; it stays as it is.
    """
    t, v = keys.times, keys.values
    seg = np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 2)
    if interpolation == CUBIC:
        value, slope = evaluate(t, v, keys.in_slopes, keys.out_slopes, at)
        if rotation:
            length = norm(value)[:, None]
            length = np.where(length > 0, length, 1.0)
            value = value / length
            slope = (slope - value * np.einsum("ij,ij->i", value, slope)[:, None]) / length
        return Keys(at, value, slope, slope.copy())
    u = (at - t[seg]) / (t[seg + 1] - t[seg])
    if rotation and interpolation == LINEAR:
        return Keys(at, slerp(v[seg], v[seg + 1], u))
    if interpolation == LINEAR:
        return Keys(at, v[seg] + u[:, None] * (v[seg + 1] - v[seg]))
    return Keys(at, v[seg].copy())


def _merged(keys: Keys, extra: Keys) -> Keys:
    """``keys`` and ``extra`` in one track, in time order."""
    order = np.argsort(np.concatenate([keys.times, extra.times]), kind="stable")

    def merged(a: Array | None, b: Array | None) -> Array | None:
        return None if a is None or b is None else np.concatenate([a, b])[order]

    return Keys(
        merged(keys.times, extra.times),  # type: ignore[arg-type]
        merged(keys.values, extra.values),  # type: ignore[arg-type]
        merged(keys.in_slopes, extra.in_slopes),
        merged(keys.out_slopes, extra.out_slopes),
    )


def _difference(a: Array, b: Array, rotation: bool) -> Array:
    """Per row: the rotation angle between unit quaternions (radians), else the distance."""
    if rotation:
        return rotation_angle_of_units(a, b)
    return norm(a - b)


def segment_errors(
    original: Keys, keys: Keys, interpolation: str, *, rotation: bool, samples: int
) -> Array:
    """The largest difference between the track ``keys`` and the ``original`` on each segment
    of ``keys`` (same span, same times), at ``samples`` evenly spaced times inside it, as a
    player shows both: ``(n - 1,)``, ``nan`` where a rotation has no direction."""
    t = keys.times
    u = (np.arange(samples) + 0.5) / samples
    at = (t[:-1, None] + np.diff(t)[:, None] * u).ravel()
    at = np.clip(at, original.times[0], original.times[-1])
    a = played(keys, interpolation, at, rotation=rotation)
    b = played(original, interpolation, at, rotation=rotation)
    with np.errstate(invalid="ignore"):
        return _difference(a, b, rotation).reshape(t.size - 1, samples).max(axis=1)


def _refined(warp: TimeWarp, original: Keys, keys: Keys, tolerance: float, gap: float) -> Keys:
    """A cubic rotation's keys (``original`` with keys added where the warp bends) with more
    keys on the original's normalised curve, until each segment plays within ``tolerance``
    (radians) of the original at :data:`CHECK_SAMPLES` times: every segment out of it is
    halved, round after round, unless its halves would be shorter than ``gap`` once moved
    through ``warp`` (the closest keys may be there). The original's own segments between
    two of its keys are its curve already; only those next to an added key can stray."""
    for _ in range(MAX_ROUNDS):
        t = keys.times
        errors = segment_errors(original, keys, CUBIC, rotation=True, samples=CHECK_SAMPLES)
        with np.errstate(invalid="ignore"):  # nan: no direction to keep, nothing to refine
            halve = (errors > tolerance) & (np.diff(warp(t)) / 2 >= gap)
        if not halve.any():
            break
        middle = (t[:-1][halve] + t[1:][halve]) / 2
        keys = _merged(keys, _values_at(original, CUBIC, middle, rotation=True))
    return keys


def warp_keys(
    warp: TimeWarp,
    keys: Keys,
    interpolation: str,
    *,
    rotation: bool = False,
    tolerance: float | None = None,
    gap: float = 0.0,
) -> Keys:
    """``keys`` moved through ``warp`` so that the track plays ``x(W⁻¹(t))`` (module docstring).

    Keys are added where the warp bends inside a segment (:meth:`TimeWarp.added_times`; not
    for STEP keys, which hold their value anyway), then every time becomes ``W(s)`` and every
    cubic slope is divided by the rate of the warp on its side of the key. ``rotation``: values
    are quaternions, and LINEAR keys are added on the slerp. The added keys are exact: on each
    segment of the result the warp is linear, and a linear change of time is what every
    interpolation commutes with. One case is not: a cubic rotation ``H`` is played normalised,
    ``H / |H|``, and its added key must be a unit quaternion, which no pair of cubics through
    it plays exactly; its added keys are on ``H / |H|`` with that curve's slope
    (:func:`_values_at`), and with a ``tolerance`` (radians) more are added, halving the
    segments next to them until they play within it of the original (:func:`_refined`), no
    two closer than ``gap`` in the new times. :func:`deviation` measures the result.
    """
    t = np.asarray(keys.times, dtype=np.float64)
    cubic = interpolation == CUBIC
    if interpolation != STEP and t.size >= 2:
        added = warp.added_times(t)
        if added.size:
            original = keys
            keys = _merged(keys, _values_at(keys, interpolation, added, rotation))
            if cubic and rotation and tolerance is not None:
                keys = _refined(warp, original, keys, tolerance, gap)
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


def deviation(
    warp: TimeWarp,
    old: Keys,
    new: Keys,
    interpolation: str,
    *,
    rotation: bool = False,
    samples: int = CHECK_SAMPLES,
) -> float:
    """The largest difference between a track as it was at ``s`` and moved through ``warp``
    (:func:`warp_keys`) at ``W(s)``, as a player shows both, at ``samples`` times inside each
    segment of the moved track ``new`` and at its keys: for a rotation the angle in radians
    (both normalised), else the distance between the values in the track's own units. ``nan``
    where a cubic rotation passes through a zero quaternion (no rotation at all). STEP keys
    hold the same values over the moved intervals: 0."""
    if interpolation == STEP or new.times.size < 2:
        return 0.0
    u = np.arange(samples) / samples
    at = np.append((new.times[:-1, None] + np.diff(new.times)[:, None] * u).ravel(), new.times[-1])
    was = np.clip(warp.inverse(at), old.times[0], old.times[-1])
    a = played(new, interpolation, at, rotation=rotation)
    b = played(old, interpolation, was, rotation=rotation)
    with np.errstate(invalid="ignore"):
        return float(np.max(_difference(a, b, rotation)))
