"""Tangent rules: how much of each neighbouring chord goes into an interior key's tangent.

Every rule here is an instance of the general form of Chen & Li (2016), eq. 4::

    T_i = w_i d_{i-1} + (1 - w_i) d_i,      d_i = P_{i+1} - P_i,   Δ_i = t_{i+1} - t_i

so a rule only computes the blend weight ``w_i``. A rule is a function::

    rule(d_prev, d_next, dt_prev, dt_next) -> w

of the chords ``(..., m, k)`` and intervals ``(..., m)`` on either side of ``m`` interior keys,
returning weights ``(..., m)`` in ``[0, 1]``. Add one by decorating it with
``@tangent_rule("name")``; nothing else needs to change.

A rule whose weight shares one number per chord, ``w_i = g_i / (g_i + g_{i-1})`` (1/2 where
both are zero), may also carry ``rule.chordwise(d, dt) -> g`` over all chords ``(..., n-1, k)``
and intervals ``(..., n-1)``: the Hermite functions then compute ``g`` once per chord instead
of once on each side of every key. It must give exactly the rule's weights.

Reference: L. Chen and L. Li, "Optimization of Animation Curve Generation Based on Hermite
Spline Interpolation", Int. J. of Multimedia and Ubiquitous Engineering 11(5), 2016.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .._lazy import module
from .registry import Registry

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import NDArray

    Array = NDArray[np.float64]
    Rule = Callable[[Array, Array, Array, Array], Array]

#: Every tangent rule by name (the ``method`` option).
RULES: Registry[Rule] = Registry("rule")

#: ``@tangent_rule("name", "summary")`` registers a blend-weight function.
tangent_rule = RULES.register


def _share(a: Array, b: Array) -> Array:
    """``a / (a + b)``, with ``1/2`` where both are zero.

    Both zero means the key repeats both neighbours; the tangent is then zero whatever the
    weight, and 1/2 keeps the weight symmetric (docs/method.md, "Degenerate keys").
    """
    total = a + b
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, a / total, 0.5)


#: Beyond these, a sum of squared components may have under- or overflowed (|d| past about
#: 1e±154): such chords are measured again, scaled.
_SQUARES_SAFE = (1e-280, 1e280)


def chord_length(d: Array) -> Array:
    """``|d|`` over the last axis, without under- or overflow for tiny or huge chords.

    The plain ``sqrt(Σ d_k²)`` serves almost every chord; where the sum of squares is out of
    the safe range (zero chords included) the length is recomputed as ``s sqrt(Σ (d_k/s)²)``
    with ``s = max |d_k|``: squaring alone would read a chord shorter than about 1e-162 as
    zero, and a held key beside it would get a non-zero tangent.
    """
    squares = np.einsum("...k,...k->...", d, d)
    length = np.sqrt(squares)
    risky = (squares < _SQUARES_SAFE[0]) | ~(squares < _SQUARES_SAFE[1])
    if risky.any():
        length[risky] = scaled_length(d[risky])
    return length


def scaled_length(few: Array) -> Array:
    """``|d|`` over the last axis as ``s sqrt(Σ (d_k/s)²)`` with ``s = max |d_k|`` (0 for a
    zero chord): the length of chords whose plain sum of squares is out of the safe range
    (:func:`chord_length`)."""
    scale = np.max(np.abs(few), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = few / scale[..., None]
        scaled = scale * np.sqrt(np.einsum("...k,...k->...", unit, unit))
    return np.where(scale > 0, scaled, 0.0)


@tangent_rule("frame-aware", "Chen & Li 2016 eq. 6-7")
def frame_aware(d_prev: Array, d_next: Array, dt_prev: Array, dt_next: Array) -> Array:
    """Chen & Li eq. 6, the chord length weighted by the key interval::

        S_i = sqrt(|d_i| Δ_i) / (sqrt(|d_i| Δ_i) + sqrt(|d_{i-1}| Δ_{i-1}))

    The weight on the incoming chord grows with the length and duration of the outgoing one.
    """
    ahead = np.sqrt(chord_length(d_next) * dt_next)
    behind = np.sqrt(chord_length(d_prev) * dt_prev)
    return _share(ahead, behind)


def _frame_aware_chords(d: Array, dt: Array) -> Array:
    """``sqrt(|d_i| Δ_i)`` for every chord; :func:`frame_aware` shares it between neighbours."""
    return np.sqrt(chord_length(d) * dt)


frame_aware.chordwise = _frame_aware_chords  # type: ignore[attr-defined]


@tangent_rule("centripetal", "eq. 5")
def centripetal(d_prev: Array, d_next: Array, dt_prev: Array, dt_next: Array) -> Array:
    """Chen & Li eq. 5, as the paper defines it (chord lengths only, no key times)::

    a_i = |d_i| / (|d_i| + |d_{i-1}|)
    """
    return _share(chord_length(d_next), chord_length(d_prev))


centripetal.chordwise = lambda d, dt: chord_length(d)  # type: ignore[attr-defined]


@tangent_rule("catmull-rom")
def catmull_rom(d_prev: Array, d_next: Array, dt_prev: Array, dt_next: Array) -> Array:
    """Uniform Catmull-Rom: ``T_i = (P_{i+1} - P_{i-1}) / 2``, i.e. ``w_i = 1/2``."""
    return np.full(dt_prev.shape, 0.5)
