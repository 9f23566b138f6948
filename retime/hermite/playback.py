"""How a player plays keys: the cubic Hermite basis, slerp, the rotation angle, stored rounding.

Every part of retime that evaluates keys as a player does (the key reduction's player check,
the evaluator, the time warp, ``even``'s arc lengths, the report's curves) takes these pieces
from here, so that there is one definition of each:

* the cubic Hermite basis and its derivative (:func:`hermite_basis`,
  :func:`hermite_basis_derivative`): glTF 2.0, Appendix C "Animation sampler interpolation
  modes", cubic spline interpolation, which plays a segment ``[t_k, t_{k+1}]`` with
  ``t_d = t_{k+1} - t_k`` and ``u = (t - t_k) / t_d`` as::

      v(u) = (2u³ - 3u² + 1) v_k + t_d (u³ - 2u² + u) b_k + (-2u³ + 3u²) v_{k+1}
             + t_d (u³ - u²) a_{k+1}

  (``b_k`` the out-tangent of key ``k``, ``a_{k+1}`` the in-tangent of the next; USD's Ts
  Hermite segments are the same curve), and its power form (:func:`power_coefficients`);
* spherical linear interpolation of LINEAR rotations (:func:`slerp`; the same appendix);
* the angle between unit vectors and the rotation angle between unit quaternions
  (:func:`vector_angle`, :func:`rotation_angle_of_units`);
* a value as the file stores it (:func:`as_stored`).

Pure numpy, no I/O.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .._lazy import module

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import NDArray

    Array = NDArray[np.float64]

#: Below this ``sin φ`` (``φ`` the angle between two unit quaternions, in radians) :func:`slerp`
#: interpolates straight. ``sin x = x (1 - x²/6 + ...)``, so for ``x < 1e-9`` the sines agree
#: with their arguments to a relative ``2e-19``, far below float64's ``1.1e-16``: the slerp
#: weights ``sin((1-u)φ) / sin φ`` and ``sin(uφ) / sin φ`` *are* ``1 - u`` and ``u`` there,
#: and the straight form avoids ``0 / 0`` for equal keys. (A threshold on ``1 - q₀·q₁``
#: instead, as some players use, cannot resolve angles below ``1e-8``: the dot product of
#: nearly equal unit quaternions is 1 to float64 precision; ``φ`` here is computed without
#: that loss, see :func:`half_angle`.)
SLERP_STRAIGHT = 1e-9


def hermite_basis(u: Array) -> tuple[Array, Array, Array, Array]:
    """The cubic Hermite basis ``h00, h01, h10, h11`` at ``u`` (any shape)::

        h00 = 2u³ - 3u² + 1 = 1 - h01,   h01 = -2u³ + 3u²,
        h10 = u³ - 2u² + u,              h11 = u³ - u²

    (``h00`` is computed as ``1 - h01``: the same float64 number as the expanded form, since
    negating a rounded difference is exact). A segment plays
    ``h00 v_k + h01 v_{k+1} + h10 Δ b_k + h11 Δ a_{k+1}``.
    """
    u2 = u * u
    u3 = u2 * u
    h01 = 3.0 * u2 - 2.0 * u3
    return 1.0 - h01, h01, u3 - 2.0 * u2 + u, u3 - u2


def hermite_basis_derivative(u: Array) -> tuple[Array, Array, Array, Array]:
    """``d/du`` of :func:`hermite_basis` at ``u``: ``g00, g01, g10, g11``::

        g00 = 6u² - 6u,   g01 = -g00 = 6u - 6u²,   g10 = 3u² - 4u + 1,   g11 = 3u² - 2u

    The velocity in time of a segment is
    ``(g00 v_k + g01 v_{k+1} + g10 Δ b_k + g11 Δ a_{k+1}) / Δ``
    ``= (g01 d_k + g10 Δ b_k + g11 Δ a_{k+1}) / Δ`` with the chord ``d_k = v_{k+1} - v_k``.
    """
    u2 = u * u
    g00 = 6 * u2 - 6 * u
    return g00, -g00, 3 * u2 - 4 * u + 1, 3 * u2 - 2 * u


def hermite_segment(u: Array, p0: Array, p1: Array, m0: Array, m1: Array) -> tuple[Array, Array]:
    """Value and ``d/du`` of Hermite segments at ``u``, with ``m0 = Δ b_k``, ``m1 = Δ a_{k+1}``
    the tangents per unit of ``u`` (arrays broadcast together)::

        v  = h00 p0 + h10 m0 + h01 p1 + h11 m1
        v' = g00 p0 + g10 m0 + g01 p1 + g11 m1

    The velocity in time is ``v' / Δ``.
    """
    h00, h01, h10, h11 = hermite_basis(u)
    g00, g01, g10, g11 = hermite_basis_derivative(u)
    value = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
    deriv = g00 * p0 + g10 * m0 + g01 * p1 + g11 * m1
    return value, deriv


def hermite_rows(p0: Array, p1: Array, b0: Array, a1: Array, u: Array, dt: Array) -> Array:
    """The value of one Hermite segment per row: ``p0, p1, b0, a1`` are ``(m, k)`` (end values,
    out-slope of the first key, in-slope of the second, per time unit), ``u``, ``dt`` ``(m,)``::

        v = h00 p0 + h01 p1 + (h10 Δ) b0 + (h11 Δ) a1
    """
    h00, h01, h10, h11 = hermite_basis(u)
    return (
        h00[:, None] * p0 + h01[:, None] * p1 + (h10 * dt)[:, None] * b0 + (h11 * dt)[:, None] * a1
    )


def power_coefficients(dt: Array, d: Array, b0: Array, a1: Array, p0: Array) -> Array:
    """The Hermite segments in power form ``(4, ...)``: ``c3, c2, c1, c0`` with
    ``v(s) = ((c3 s + c2) s + c1) s + c0`` in the time ``s = t - t_k`` since the segment's
    start. From the basis with ``m0 = Δ b0``, ``m1 = Δ a1`` and the chord ``d = p1 - p0``::

        v(u) = p0 + m0 u + (3d - 2 m0 - m1) u² + (-2d + m0 + m1) u³,   u = s / Δ

    so ``c3 = (-2d + m0 + m1) / Δ³``, ``c2 = (3d - 2 m0 - m1) / Δ²``, ``c1 = b0``, ``c0 = p0``.
    ``dt`` broadcasts against the others (``(m, 1)`` for ``(m, k)`` values).
    """
    m0 = b0 * dt
    m1 = a1 * dt
    return np.stack([(-2.0 * d + m0 + m1) / dt**3, (3.0 * d - 2.0 * m0 - m1) / dt**2, b0, p0])


def norm(x: Array) -> Array:
    """Euclidean length over the last axis, ``sqrt(Σ x_i²)``."""
    return np.sqrt(np.einsum("...i,...i->...", x, x))


def unit(q: Array) -> Array:
    """``q / |q|`` over the last axis."""
    return q / norm(q)[..., None]


def half_angle(a: Array, b: Array) -> Array:
    """``atan2(|a - b|, |a + b|)``: for unit vectors, half the angle between them.

    ``|a - b| = 2 sin(φ/2)`` and ``|a + b| = 2 cos(φ/2)``; unlike ``arccos(a · b)`` this is
    accurate near 0 (two equal vectors read exactly 0) and near π.
    """
    return np.arctan2(norm(a - b), norm(a + b))


def vector_angle(a: Array, b: Array) -> Array:
    """The angle ``φ ∈ [0, π]`` between unit vectors ``a`` and ``b`` (last axis), in radians:
    ``2 atan2(|a - b|, |a + b|)`` (:func:`half_angle`)."""
    return 2.0 * half_angle(a, b)


def rotation_angle_of_units(p: Array, q: Array) -> Array:
    """The rotation angle, in radians, between unit quaternions ``p`` and ``q`` ``(..., 4)``.

    ``θ = 4 atan2(min(|p-q|, |p+q|), max(|p-q|, |p+q|))``: ``q`` and ``-q`` are the same
    rotation, the min/max takes the nearer of them, and the rotation angle is twice the angle
    between the unit 4-vectors (``2 arccos|p·q|``), four times the half angle.
    """
    minus = norm(p - q)
    plus = norm(p + q)
    return 4.0 * np.arctan2(np.minimum(minus, plus), np.maximum(minus, plus))


def slerp(p0: Array, p1: Array, u: Array) -> Array:
    """Spherical linear interpolation of unit quaternions ``p0``, ``p1`` ``(m, 4)`` at ``u``
    ``(m,)``, the shorter way round, as glTF 2.0 (Appendix C, spherical linear interpolation)
    plays LINEAR rotations::

        p1' = sign(p0 · p1) p1,   φ = 2 atan2(|p0 - p1'|, |p0 + p1'|)
        q(u) = (sin((1 - u) φ) p0 + sin(u φ) p1') / sin φ

    and ``(1 - u) p0 + u p1'`` where ``sin φ <`` :data:`SLERP_STRAIGHT` (the same numbers
    there). The result is unit to rounding; players normalise it.
    """
    sign = np.where(np.einsum("ij,ij->i", p0, p1) < 0, -1.0, 1.0)[:, None]
    p1 = p1 * sign
    phi = 2.0 * half_angle(p0, p1)
    s = np.sin(phi)
    straight = s < SLERP_STRAIGHT
    safe = np.where(straight, 1.0, s)
    w0 = np.where(straight, 1.0 - u, np.sin((1.0 - u) * phi) / safe)
    w1 = np.where(straight, u, np.sin(u * phi) / safe)
    return w0[:, None] * p0 + w1[:, None] * p1


def as_stored(x: Array, dtype: np.dtype[Any]) -> Array:
    """``x`` as a file of ``dtype`` stores it, back in float64 (``inf`` where it overflows):
    what a player reads. glTF stores float32 (its accessors' ``FLOAT``), USD float or double
    per attribute type."""
    with np.errstate(over="ignore"):
        return np.asarray(x, dtype=np.float64).astype(dtype).astype(np.float64)
