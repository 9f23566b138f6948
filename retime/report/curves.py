"""The candidate curves of one track, as piecewise cubics over time.

Every curve the report compares goes through the same keys (all but ``even`` at the same
times, and from the same first to the same last time), and every one is a
:class:`retime.measures.curve.Curve`: a cubic polynomial on each key interval, with exact
positions, velocities and accelerations, sampled segment by segment for the metrics.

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

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._lazy import module
from ..hermite import RULES, hermite_slopes
from ..hermite.even import EVEN_CONTINUITY, EVEN_ENDS, even_closed, even_times
from ..measures.curve import EVEN, REFERENCE, RULE, SMOOTH, Array, Curve, file_curve, hermite_coeffs
from ..options import SmoothOptions
from ..track import Track

# The report extra's libraries, imported when first drawn with.
interpolate = module("scipy.interpolate", extra="report")

#: The figure of Chen & Li (2016) that shows each curve.
PAPER_FIGURE = {"natural-spline": 2, "pchip": 3, "centripetal": 4, "frame-aware": 5}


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
    track: Track,
    name: str,
    label: str,
    role: str,
    rule: str,
    ends: str,
    continuity: str,
    loop: dict[str, Any] | None = None,
) -> Curve:
    """The curve of ``rule``'s tangents through the keys; ``loop`` (``cyclic``, ``closing``
    of :func:`retime.hermite.hermite_slopes`) for a loop's track, whose ends are the seam's."""
    in_s, out_s = hermite_slopes(
        track.times, track.values, rule=rule, ends=ends, continuity=continuity, **(loop or {})
    )
    coeffs = hermite_coeffs(track.times, track.values, in_s, out_s)
    return Curve(name, label, role, track.times, track.values, coeffs)


def _even_curve(track: Track, rule: str, loop: dict[str, Any] | None = None) -> Curve | None:
    """The curve ``retime even`` writes with ``rule``: the same keys at evened times, with one
    slope per key and one-sided ends (a loop's: the seam's, ``loop`` as in
    :func:`_hermite_curve`, its seam interval kept as ``even`` keeps it); ``None`` for keys
    too close to be evened."""
    tangents = {"rule": rule, "ends": EVEN_ENDS, "continuity": EVEN_CONTINUITY}
    loop = loop or {}
    try:
        if "closing" in loop:
            times = even_closed(track.times, track.values, loop["closing"], **tangents).times
        else:
            times = even_times(track.times, track.values, cyclic=bool(loop), **tangents).times
    except ValueError:
        return None
    in_s, out_s = hermite_slopes(times, track.values, **tangents, **loop)
    coeffs = hermite_coeffs(times, track.values, in_s, out_s)
    return Curve("even", f"even ({rule}, retimed)", EVEN, times, track.values, coeffs)


def _scipy_curve(track: Track, name: str, label: str, kind: str) -> Curve:
    CubicSpline, PchipInterpolator = interpolate.CubicSpline, interpolate.PchipInterpolator
    if kind == "natural":
        poly = CubicSpline(track.times, track.values, axis=0, bc_type="natural")
    else:
        poly = PchipInterpolator(track.times, track.values, axis=0)
    return Curve(name, label, REFERENCE, track.times, track.values, np.asarray(poly.c))


def candidate_curves(
    track: Track,
    options: SmoothOptions | None = None,
    *,
    cyclic: bool = False,
    closing: float | None = None,
) -> list[Curve]:
    """The curves the report compares for ``track`` (see the module docstring), in order.

    The Hermite curves use ``options.ends`` and ``options.continuity``; the one for
    ``options.method`` has role :data:`SMOOTH`. The extra variant is ``options.method``
    with the other continuity, and ``even`` is ``options.method`` with ``even``'s own
    tangents at evened times. Needs at least 2 keys. ``cyclic``: the track is a loop's,
    whose Hermite curves get the rule across the seam instead of ``ends``, as ``smooth``
    and ``even`` write them (``closing``: its seam interval, where its closing key is
    implied: :func:`retime.measures.loops.seam_intervals`).
    """
    if track.keys < 2:
        raise ValueError(f"{track.target} {track.path}: a curve needs at least 2 keys")
    opts = options or SmoothOptions()
    loop: dict[str, Any] = {"cyclic": True} if cyclic else {}
    if cyclic and closing is not None:
        loop["closing"] = closing
    curves = [file_curve(track)]
    suffix = "" if opts.continuity == "shape" else f"/{opts.continuity}"
    for rule in RULES:
        role = SMOOTH if rule == opts.method else RULE
        name = f"{rule}{suffix}"
        label = name + (" (smooth)" if role == SMOOTH else "")
        curves.append(
            _hermite_curve(track, name, label, role, rule, opts.ends, opts.continuity, loop)
        )
    other = "velocity" if opts.continuity == "shape" else "shape"
    name = f"{opts.method}/{other}"
    curves.append(_hermite_curve(track, name, name, RULE, opts.method, opts.ends, other, loop))
    even = _even_curve(track, opts.method, loop)
    if even is not None:
        curves.append(even)
    curves.append(_scipy_curve(track, "natural-spline", "natural spline", "natural"))
    curves.append(_scipy_curve(track, "pchip", "PCHIP", "pchip"))
    return curves
