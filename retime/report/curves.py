"""The candidate curves of one track, as piecewise cubics over time.

Every curve the report compares goes through the same keys (all but ``even`` at the same
times, and from the same first to the same last time), and every one is a cubic polynomial on
each key interval, so one representation serves all of them: on segment ``i``
(``t_i <= t <= t_{i+1}``, ``s = t - t_i``)::

    P(t) = c[0, i] s³ + c[1, i] s² + c[2, i] s + c[3, i]

(the layout of :class:`scipy.interpolate.PPoly`). Positions, velocities and accelerations are
then exact, and each segment is sampled on its own so that both sides of every key are seen.

The curves (:func:`candidate_curves`):

- ``file``: the motion as the file plays it now (:func:`evaluate_track`): STEP holds each key,
  LINEAR interpolates straight, CUBICSPLINE is the glTF / USD Hermite of the stored slopes;
- one curve per tangent rule of :data:`retime.hermite.RULES` (frame-aware, centripetal,
  catmull-rom) with the options' end condition and continuity: what ``smooth`` would write;
- the default rule with the other continuity (``frame-aware/velocity``: one slope per key);
- ``even``: what ``retime even`` writes, the options' rule with one slope per key and one-sided
  ends through the same keys at the times that make its speed even
  (:func:`retime.hermite.even.even_times`): what retiming gains over tangents alone;
- ``natural-spline``: the C² natural cubic spline through the keys over time (paper fig. 2);
- ``pchip``: the shape-preserving piecewise cubic Hermite interpolant (paper fig. 3).

scipy is imported only when the last two are built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import module
from ..hermite import RULES, hermite_slopes
from ..hermite.even import EVEN_CONTINUITY, EVEN_ENDS, even_times
from ..hermite.playback import power_coefficients
from ..options import SmoothOptions
from ..track import CUBIC, LINEAR, STEP, Track

# The report extra's libraries, imported when first drawn with.
interpolate = module("scipy.interpolate", extra="report")

Array = NDArray[np.float64]

#: Roles of a curve in the report.
FILE, SMOOTH, RULE, EVEN, REFERENCE = "file", "smooth", "rule", "even", "reference"

#: The figure of Chen & Li (2016) that shows each curve.
PAPER_FIGURE = {"natural-spline": 2, "pchip": 3, "centripetal": 4, "frame-aware": 5}


@dataclass(frozen=True)
class Samples:
    """A curve sampled segment by segment (see :mod:`retime.report.metrics`).

    ``times`` is ``(s, m)``; ``position``, ``velocity`` and ``acceleration`` are ``(s, m, k)``.
    """

    times: Array
    position: Array
    velocity: Array
    acceleration: Array


@dataclass(frozen=True, eq=False)
class Curve:
    """One candidate motion through a track's keys.

    Attributes:
        name: a short id (``file``, ``frame-aware``, ``pchip``, ...).
        label: what people read in tables and legends.
        role: :data:`FILE`, :data:`SMOOTH` (what ``smooth`` writes with the options),
            :data:`RULE` (another tangent rule), :data:`EVEN` (what ``even`` writes: other key
            times) or :data:`REFERENCE` (the paper's comparison curves, from scipy).
        times: ``(n,)`` key times; values: ``(n, k)`` keys.
        coeffs: ``(4, n - 1, k)`` cubic coefficients per segment, highest power first.
        jumps: the position jumps at keys (STEP): velocity metrics are undefined.
    """

    name: str
    label: str
    role: str
    times: Array
    values: Array
    coeffs: Array
    jumps: bool = False

    @property
    def segments(self) -> int:
        """Number of key intervals."""
        return int(self.coeffs.shape[1])

    def sample(self, per_segment: int) -> Samples:
        """``per_segment`` equally spaced samples on each segment, both ends included."""
        if per_segment < 2:
            raise ValueError(f"`per_segment` must be >= 2, got {per_segment}")
        dt = np.diff(self.times)
        u = np.linspace(0.0, 1.0, per_segment)
        s = dt[:, None] * u[None, :]  # (segments, m)
        c3, c2, c1, c0 = (c[:, None, :] for c in self.coeffs)
        x = s[..., None]
        position = ((c3 * x + c2) * x + c1) * x + c0
        velocity = (3.0 * c3 * x + 2.0 * c2) * x + c1
        acceleration = 6.0 * c3 * x + 2.0 * c2
        return Samples(self.times[:-1, None] + s, position, velocity, acceleration)

    def at(self, at: ArrayLike) -> tuple[Array, Array]:
        """Value and time-derivative at times ``at`` (any shape) -> ``at.shape + (k,)``.

        At a key the segment that starts there is used (the right-hand limit; at ``t_n`` the
        left-hand one). Outside ``[t_0, t_n]`` the value is the end key and the derivative
        0, as in :func:`retime.hermite.evaluate`; from ``t_n`` on the value is the last key
        (a STEP track reaches it there).
        """
        t = self.times
        x = np.asarray(at, dtype=np.float64)
        seg = np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2)
        s = np.clip(x - t[seg], 0.0, (t[seg + 1] - t[seg]))[..., None]
        c3, c2, c1, c0 = (c[seg] for c in self.coeffs)
        value = ((c3 * s + c2) * s + c1) * s + c0
        deriv = (3.0 * c3 * s + 2.0 * c2) * s + c1
        before, after = (x < t[0])[..., None], (x >= t[-1])[..., None]
        value = np.where(before, self.values[0], np.where(after, self.values[-1], value))
        outside = before | (x > t[-1])[..., None]
        deriv = np.where(outside, 0.0, deriv)
        return value, deriv


def hermite_coeffs(times: Array, values: Array, in_slopes: Array, out_slopes: Array) -> Array:
    """Cubic coefficients ``(4, n - 1, k)`` of a keyed Hermite track with per-side slopes.

    Segment ``i`` is the glTF CUBICSPLINE / Chen & Li eq. 8 curve with per-``u`` tangents
    ``m0 = Δ_i b_i`` (``b = out_slopes``) and ``m1 = Δ_i a_{i+1}`` (``a = in_slopes``)::

        P(u) = P_i + m0 u + (3 d_i - 2 m0 - m1) u² + (-2 d_i + m0 + m1) u³,   u = s / Δ_i
    """
    dt = np.diff(times)[:, None]
    d = np.diff(values, axis=0)
    return power_coefficients(dt, d, out_slopes[:-1], in_slopes[1:], values[:-1])


def file_coeffs(track: Track) -> Array:
    """Cubic coefficients of the motion as the file plays ``track`` now."""
    t, v = track.times, track.values
    zeros = np.zeros((t.size - 1, v.shape[1]))
    if track.interpolation == STEP:
        return np.stack([zeros, zeros, zeros, v[:-1].copy()])
    if track.interpolation == LINEAR:
        return np.stack([zeros, zeros, np.diff(v, axis=0) / np.diff(t)[:, None], v[:-1].copy()])
    if track.interpolation == CUBIC:
        if track.in_slopes is None or track.out_slopes is None:
            raise ValueError(f"{track.target} {track.path}: CUBICSPLINE track without slopes")
        return hermite_coeffs(t, v, track.in_slopes, track.out_slopes)
    raise ValueError(f"{track.target} {track.path}: unknown interpolation {track.interpolation!r}")


def file_curve(track: Track) -> Curve:
    """The motion as the file plays it now, as a :class:`Curve`."""
    return Curve(
        "file",
        f"as file ({track.interpolation})",
        FILE,
        track.times,
        track.values,
        file_coeffs(track),
        jumps=track.interpolation == STEP,
    )


def evaluate_track(track: Track, at: ArrayLike) -> tuple[Array, Array]:
    """Value and time-derivative of ``track`` as the file plays it, at times ``at``.

    STEP holds ``P_i`` on ``[t_i, t_{i+1})``; LINEAR is ``P_i + (t - t_i) d_i / Δ_i``;
    CUBICSPLINE is the Hermite of the stored slopes (the same as
    :func:`retime.hermite.evaluate`). A single-key track is constant. Results have shape
    ``at.shape + (k,)``; outside the keys the value is clamped and the derivative 0.
    """
    x = np.asarray(at, dtype=np.float64)
    if track.keys < 2:
        value = np.broadcast_to(track.values[0], (*x.shape, track.components)).copy()
        return value, np.zeros_like(value)
    return file_curve(track).at(x)


def _hermite_curve(
    track: Track, name: str, label: str, role: str, rule: str, ends: str, continuity: str
) -> Curve:
    in_s, out_s = hermite_slopes(
        track.times, track.values, rule=rule, ends=ends, continuity=continuity
    )
    coeffs = hermite_coeffs(track.times, track.values, in_s, out_s)
    return Curve(name, label, role, track.times, track.values, coeffs)


def _even_curve(track: Track, rule: str) -> Curve | None:
    """The curve ``retime even`` writes with ``rule``: the same keys at evened times, with one
    slope per key and one-sided ends; ``None`` for keys too close to be evened."""
    tangents = {"rule": rule, "ends": EVEN_ENDS, "continuity": EVEN_CONTINUITY}
    try:
        times = even_times(track.times, track.values, **tangents).times
    except ValueError:
        return None
    in_s, out_s = hermite_slopes(times, track.values, **tangents)
    coeffs = hermite_coeffs(times, track.values, in_s, out_s)
    return Curve("even", f"even ({rule}, retimed)", EVEN, times, track.values, coeffs)


def _scipy_curve(track: Track, name: str, label: str, kind: str) -> Curve:
    CubicSpline, PchipInterpolator = interpolate.CubicSpline, interpolate.PchipInterpolator
    if kind == "natural":
        poly = CubicSpline(track.times, track.values, axis=0, bc_type="natural")
    else:
        poly = PchipInterpolator(track.times, track.values, axis=0)
    return Curve(name, label, REFERENCE, track.times, track.values, np.asarray(poly.c))


def candidate_curves(track: Track, options: SmoothOptions | None = None) -> list[Curve]:
    """The curves the report compares for ``track`` (see the module docstring), in order.

    The Hermite curves use ``options.ends`` and ``options.continuity``; the one for
    ``options.method`` has role :data:`SMOOTH`. The extra variant is ``options.method``
    with the other continuity, and ``even`` is ``options.method`` with ``even``'s own
    tangents at evened times. Needs at least 2 keys.
    """
    if track.keys < 2:
        raise ValueError(f"{track.target} {track.path}: a curve needs at least 2 keys")
    opts = options or SmoothOptions()
    curves = [file_curve(track)]
    suffix = "" if opts.continuity == "shape" else f"/{opts.continuity}"
    for rule in RULES:
        role = SMOOTH if rule == opts.method else RULE
        name = f"{rule}{suffix}"
        label = name + (" (smooth)" if role == SMOOTH else "")
        curves.append(_hermite_curve(track, name, label, role, rule, opts.ends, opts.continuity))
    other = "velocity" if opts.continuity == "shape" else "shape"
    name = f"{opts.method}/{other}"
    curves.append(_hermite_curve(track, name, name, RULE, opts.method, opts.ends, other))
    even = _even_curve(track, opts.method)
    if even is not None:
        curves.append(even)
    curves.append(_scipy_curve(track, "natural-spline", "natural spline", "natural"))
    curves.append(_scipy_curve(track, "pchip", "PCHIP", "pchip"))
    return curves
