"""A motion through a track's keys as a piecewise cubic over time, and how the measures sample it.

Every curve that retime measures (the motion as a file plays it, the curve of a tangent rule,
``even``'s retimed curve, the report's reference curves) is a cubic polynomial on each key
interval, so one representation serves all of them: on segment ``i`` (``t_i <= t <= t_{i+1}``,
``s = t - t_i``)::

    P(t) = c[0, i] s³ + c[1, i] s² + c[2, i] s + c[3, i]

(the layout of :class:`scipy.interpolate.PPoly`). Positions, velocities and accelerations are
then exact, and each segment is sampled on its own (:meth:`Curve.sample`) so that both sides of
every key are seen, as :mod:`retime.measures.metrics` needs.

Pure numpy, no I/O: the report builds the curves that need scipy on top of these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..hermite.playback import power_coefficients
from ..track import CUBIC, LINEAR, STEP, Track

Array = NDArray[np.float64]

#: Roles of a curve in a comparison (the report's legend groups curves by them).
FILE, SMOOTH, RULE, EVEN, REFERENCE = "file", "smooth", "rule", "even", "reference"


@dataclass(frozen=True)
class Samples:
    """A curve sampled segment by segment (see :mod:`retime.measures.metrics`).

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
