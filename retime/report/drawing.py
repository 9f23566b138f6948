"""What the HTML page (:mod:`retime.report.html`) and the PNG figures (:mod:`retime.report.png`)
draw alike: the curve colours, the components a path is drawn in, the samples of a curve to
draw, the thinning of key markers and the cap on the tracks that get a figure.

Pure numpy: neither Plotly nor matplotlib is imported here.
"""

from __future__ import annotations

import numpy as np

from ..measures.curve import Curve

#: Only the first this many tracks get a figure (every track keeps its table).
MAX_TRACKS_DRAWN = 60

#: Curve colours, the same on the page and in the PNG figures (matplotlib's tab10).
COLORS = {
    "file": "#333333",
    "frame-aware": "#d62728",
    "centripetal": "#1f77b4",
    "catmull-rom": "#2ca02c",
    "natural-spline": "#9467bd",
    "pchip": "#ff7f0e",
    "even": "#e377c2",
}
SPARE_COLORS = ("#8c564b", "#17becf", "#bcbd22", "#7f7f7f")


def curve_color(curve: Curve, index: int) -> str:
    """The colour of a curve: by rule name, variants in a spare colour."""
    return COLORS.get(curve.name) or SPARE_COLORS[index % len(SPARE_COLORS)]


#: A path whose extent along one axis is below this fraction of its largest extent is drawn
#: as planar (float32 files leave ~1e-8 of noise in a constant coordinate).
PLANAR = 1e-5


def plane_axes(values: np.ndarray) -> tuple[int, ...]:
    """The components to draw: the two that vary when the path lies in a coordinate plane
    (or the only ones there are), otherwise the first three."""
    k = values.shape[1]
    if k <= 2:
        return tuple(range(k))
    extent = np.ptp(values[:, :3], axis=0)
    if extent.min() <= PLANAR * max(float(extent.max()), 1e-300):
        flat = int(np.argmin(extent))
        return tuple(j for j in range(3) if j != flat)
    return (0, 1, 2)


def axis_names(components: int) -> tuple[str, str, str]:
    """The names of the first three components: x, y, z, or c0, c1, c2 beyond 3-D."""
    return ("x", "y", "z") if components <= 3 else ("c0", "c1", "c2")


def drawn_samples(curve: Curve, max_points: int) -> tuple[np.ndarray, ...]:
    """Times, positions and speeds to draw, at most ``max_points`` of them.

    Each segment is sampled on its own while that leaves at least 3 points per segment, so
    speed jumps at keys are drawn as vertical steps; beyond that the curve is sampled evenly
    in time over its whole range.
    """
    per = min(33, max_points // max(curve.segments, 1))
    if per >= 3:
        smp = curve.sample(per)
        t = smp.times.reshape(-1)
        p = smp.position.reshape(-1, smp.position.shape[-1])
        speed = np.linalg.norm(smp.velocity, axis=-1).reshape(-1)
    else:
        t = np.linspace(curve.times[0], curve.times[-1], max_points)
        p, v = curve.at(t)
        speed = np.linalg.norm(v, axis=-1)
    if curve.jumps:
        speed = np.zeros_like(speed)
    return t, p, speed


def thinned_keys(keys: int, at_most: int) -> np.ndarray:
    """Indices of at most ``at_most`` of ``keys`` keys, evenly spread, first and last kept."""
    return np.unique(np.linspace(0, keys - 1, min(keys, at_most)).astype(int))
