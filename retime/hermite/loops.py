"""Loops: tracks whose last key is also their first, played again and again.

A player that repeats a clip goes from the last key ``P_n`` straight on into the first,
``P_0 = P_n``, so the seam is an interior key like any other: its neighbours are ``P_{n-1}``
(before the seam) and ``P_1`` (after it), its intervals ``Δ_{n-1}`` and ``Δ_0``. The cyclic
tangent is the rule's (eq. 4) with the indices taken modulo ``n``::

    T_0 = T_n = w d_{n-1} + (1 - w) d_0,   w = rule(d_{n-1}, d_0, Δ_{n-1}, Δ_0)

A loop may also leave its closing key implied (CesiumMan's walk): its last key is the pose
one interval *before* the first, and the clip's period is the key span plus that interval,
``Δ_s``. Its seam is then an interval, not a key: the chord ``d_s = P_0 - P_n`` over ``Δ_s``
joins the last key to the first. :func:`closed` makes such keys an ordinary loop by adding
the key they imply, ``P_{n+1} = P_0`` at ``t_n + Δ_s``: the last real key becomes an interior
key (neighbours ``P_{n-1}`` and ``P_0``), the first the seam (``P_n`` and ``P_1``).

Everything here is pure numpy on keys ``(..., n)`` and ``(..., n, k)``, as in ``curve``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .._lazy import module

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

    Array = NDArray[np.float64]


def seam_gap(first: Array, last: Array, metric: str) -> float:
    """How far the last value of a track is from its first: the seam a loop jumps over.

    ``metric`` ``distance``: the Euclidean distance. ``angle``: the rotation between two
    quaternions, ``2 acos |q_0 · q_n|`` in radians, after normalising them; ``q`` and ``-q``
    are one rotation, so the sign of either does not matter.
    """
    a = np.asarray(first, dtype=np.float64)
    b = np.asarray(last, dtype=np.float64)
    if metric == "angle":
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if not (na > 0 and nb > 0):
            return float("inf")
        cos = min(1.0, abs(float(np.dot(a, b))) / (na * nb))
        return 2.0 * float(np.arccos(cos))
    return float(np.linalg.norm(b - a))


def seam_tangent(d: Array, dt: Array, rule_func: Callable[..., Array]) -> Array:
    """The cyclic tangent ``T_0 = T_n`` of tracks with chords ``d`` ``(..., n-1, k)`` and
    intervals ``dt`` ``(..., n-1)``: the rule across the seam, ``d_{n-1}`` before it and
    ``d_0`` after it (module docstring). The rules blend vectors; quaternion keys are not
    given to them."""
    before, after = d[..., -1, :], d[..., 0, :]
    w = rule_func(before[..., None, :], after[..., None, :], dt[..., -1:], dt[..., :1])
    w = np.asarray(w)[..., 0, None]
    return w * before + (1.0 - w) * after


def closed(times: Array, values: Array, interval: ArrayLike) -> tuple[Array, Array]:
    """Keys ``(..., n)``, ``(..., n, k)`` of loops whose closing key is implied, with that key
    added: ``P_{n+1} = P_0`` at ``t_n + interval`` (module docstring). ``interval`` is each
    track's ``Δ_s``, a number or ``(...)``. The keys come back as float64 (exact for float32)."""
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    end = t[..., -1:] + np.asarray(interval, dtype=np.float64)[..., None]
    return np.concatenate([t, end], axis=-1), np.concatenate([v, v[..., :1, :]], axis=-2)
