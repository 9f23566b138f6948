"""Authored cubic tangents against the tangent rule's: what ``inspect`` shows per cubic track.

A track that already has cubic tangents (glTF CUBICSPLINE, a USD Hermite spline) is compared
on two of the report's metrics (:mod:`retime.measures.metrics`): the largest speed jump at a
key and the largest overshoot, of the curve as the file plays it and of the curve ``smooth``
would write under the given options. Both metrics need numpy only (no report extra), and
neither depends on the time unit, so the file's own times serve.
"""

from __future__ import annotations

import math

from .._lazy import module
from ..hermite import hermite_slopes
from ..options import VECTOR_PATHS, SmoothOptions
from ..track import CUBIC, Track
from .curve import SMOOTH, Curve, file_curve, hermite_coeffs
from .metrics import OVERSHOOT, SPEED_JUMP_MAX, Metric, samples_per_segment

np = module("numpy")

#: The metrics compared, by the key they have in the comparison.
COMPARED: dict[str, Metric] = {"speed_jump": SPEED_JUMP_MAX, "overshoot": OVERSHOOT}


def _measure(curve: Curve) -> dict[str, float | None]:
    """The compared metrics of ``curve``; ``None`` for one that overflows (keys of 1e300
    make a curve whose overshoot is beyond float64): not a number to report."""
    smp = curve.sample(samples_per_segment(curve.segments))
    with np.errstate(over="ignore", invalid="ignore"):
        values = {key: metric.compute(smp, curve.values).value for key, metric in COMPARED.items()}
    return {key: value if math.isfinite(value) else None for key, value in values.items()}


def compare_tangents(
    track: Track, options: SmoothOptions, *, cyclic: bool = False, closing: float | None = None
) -> dict[str, dict[str, float | None]] | None:
    """``{"authored": {...}, "rule": {...}}``, each with ``speed_jump`` and ``overshoot``,
    for a cubic track of a property the rules can smooth; ``None`` for any other track.
    ``cyclic`` and ``closing``: the track is a loop's, whose rule curve is ``smooth``'s for
    a loop (:func:`retime.hermite.hermite_slopes`), not ``options.ends``'."""
    if (
        track.unsupported
        or track.interpolation != CUBIC
        or track.path not in VECTOR_PATHS
        or track.keys < 2
    ):
        return None
    in_s, out_s = hermite_slopes(
        track.times,
        track.values,
        rule=options.method,
        ends=options.ends,
        continuity=options.continuity,
        cyclic=cyclic,
        closing=closing,
    )
    rule = Curve(
        options.method,
        options.method,
        SMOOTH,
        track.times,
        track.values,
        hermite_coeffs(track.times, track.values, in_s, out_s),
    )
    return {"authored": _measure(file_curve(track)), "rule": _measure(rule)}


def describe(comparison: dict[str, dict[str, float | None]]) -> str:
    """The comparison in one line: ``authored: speed jump 0.00, overshoot 0; rule: ...``."""

    def number(value: float | None, spec: str) -> str:
        return "beyond float64" if value is None else format(value, spec)

    return "; ".join(
        f"{side}: speed jump {number(m['speed_jump'], '.2f')}, "
        f"overshoot {number(m['overshoot'], '.3g')}"
        for side, m in comparison.items()
    )
