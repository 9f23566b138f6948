"""The Hermite module: frame-aware cubic Hermite tangents, pure numpy, no file I/O.

Implements the tangent rule of L. Chen and L. Li, "Optimization of Animation Curve Generation
Based on Hermite Spline Interpolation" (2016), alongside the rules it is compared with, the end
conditions, the conversion to per-side file slopes and evaluation. See ``curve`` for the
formulas, ``rules`` and ``ends`` for how to add a rule or an end condition.
"""

from .curve import (
    CONTINUITY,
    DEFAULT_CONTINUITY,
    DEFAULT_ENDS,
    DEFAULT_RULE,
    blend_weights,
    evaluate,
    hermite_slopes,
    slopes,
    tangents,
)
from .ends import ENDS, end_condition
from .rules import RULES, tangent_rule

__all__ = [
    "CONTINUITY",
    "DEFAULT_CONTINUITY",
    "DEFAULT_ENDS",
    "DEFAULT_RULE",
    "ENDS",
    "RULES",
    "blend_weights",
    "end_condition",
    "evaluate",
    "hermite_slopes",
    "slopes",
    "tangent_rule",
    "tangents",
]
