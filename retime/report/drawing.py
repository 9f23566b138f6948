"""What the HTML page (:mod:`retime.report.html`) and the PNG figures (:mod:`retime.report.png`)
draw alike: the curve colours, the components a path is drawn in, the samples of a curve to
draw, the thinning of key markers and the cap on the tracks that get a figure.

Pure numpy: neither Plotly nor matplotlib is imported here.
"""

from __future__ import annotations

import itertools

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


#: A curve of more segments than a drawing has points is sampled at this many points per
#: segment (both ends and the middle), to at most :data:`DENSE_SAMPLES` samples, before
#: :func:`decimated` brings them down to what is drawn.
DENSE_PER_SEGMENT = 3
DENSE_SAMPLES = 300_000


def drawn_samples(curve: Curve, max_points: int) -> tuple[np.ndarray, ...]:
    """Times, positions and speeds to draw, at most ``max_points`` of them.

    Each segment is sampled on its own while that leaves at least 3 points per segment, so
    speed jumps at keys are drawn as vertical steps. A curve of more segments is sampled
    densely (:data:`DENSE_PER_SEGMENT` a segment) and decimated to ``max_points`` by
    :func:`decimated`, which keeps every bucket's extremes: a spike at one key of thousands
    stays on the plot, where evenly spaced samples would step over it.
    """
    per = min(33, max_points // max(curve.segments, 1))
    if per >= 3:
        smp = curve.sample(per)
    elif curve.segments * DENSE_PER_SEGMENT <= DENSE_SAMPLES:
        smp = curve.sample(DENSE_PER_SEGMENT)
    else:  # too many segments to sample each: evenly in time, as densely as allowed
        t = np.linspace(curve.times[0], curve.times[-1], DENSE_SAMPLES)
        p, v = curve.at(t)
        return _decimated_samples(curve, t, p, v, max_points)
    t = smp.times.reshape(-1)
    p = smp.position.reshape(-1, smp.position.shape[-1])
    v = smp.velocity.reshape(-1, smp.velocity.shape[-1])
    return _decimated_samples(curve, t, p, v, max_points)


def _decimated_samples(
    curve: Curve, t: np.ndarray, p: np.ndarray, v: np.ndarray, max_points: int
) -> tuple[np.ndarray, ...]:
    speed = np.zeros(t.size) if curve.jumps else np.linalg.norm(v, axis=-1)
    keep = decimated(np.column_stack([speed, p[:, :3]]), max_points)
    return t[keep], p[keep], speed[keep]


def decimated(series: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` of the rows of ``series`` (samples by columns of
    values), in order, that keep its shape on a plot: all of them if they fit; otherwise
    the rows are cut into buckets of consecutive samples, and of each bucket the rows of
    the least and the greatest value of every column are kept (the min/max decimation of
    plotting: each column's extremes survive, within a bucket and overall), and the first
    and last row."""
    n, columns = series.shape
    if n <= max_points:
        return np.arange(n)
    buckets = max(1, (max_points - 2) // (2 * columns))
    edges = np.linspace(0, n, buckets + 1).astype(int)
    keep = [np.array([0, n - 1])]
    for lo, hi in itertools.pairwise(edges):
        if hi > lo:
            chunk = series[lo:hi]
            keep += [lo + chunk.argmin(axis=0), lo + chunk.argmax(axis=0)]
    return np.unique(np.concatenate(keep))


def thinned_keys(keys: int, at_most: int) -> np.ndarray:
    """Indices of at most ``at_most`` of ``keys`` keys, evenly spread, first and last kept."""
    return np.unique(np.linspace(0, keys - 1, min(keys, at_most)).astype(int))
