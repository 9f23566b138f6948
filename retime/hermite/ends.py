"""End conditions: the tangents of the first and last key, which have one neighbour only.

An end condition is a function ``end(d_first, d_last) -> (T_0, T_n)`` of the first and last
chords ``(..., k)``. Register one with ``@end_condition("name", "summary")``.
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
    EndCondition = Callable[[Array, Array], tuple[Array, Array]]

#: Every end condition by name (the ``ends`` option).
ENDS: Registry[EndCondition] = Registry("ends")

#: ``@end_condition("name", "summary")`` registers an end condition.
end_condition = ENDS.register


@end_condition("zero", "ease in and out")
def zero(d_first: Array, d_last: Array) -> tuple[Array, Array]:
    """The paper's ``S_0 = S_n = 0``, read as ``T_0 = T_n = 0``: the motion eases in and out."""
    return np.zeros_like(d_first), np.zeros_like(d_last)


@end_condition("one-sided", "keep the end chords' speed")
def one_sided(d_first: Array, d_last: Array) -> tuple[Array, Array]:
    """``T_0 = d_0`` and ``T_n = d_{n-1}``: the motion keeps its speed through the ends."""
    return d_first, d_last
