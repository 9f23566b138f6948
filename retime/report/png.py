"""The report's pictures as PNG files, for documents (matplotlib, Agg, no pyplot state).

Per track two files:

- ``NN-<track>-paths.png``: one panel per curve (the paper's figures 2-5 redone, plus the
  other rules and the file's own motion) and one with all of them overlaid. Keys are black
  diamonds; the dots are equally spaced in **time**, so their spacing along the path shows the
  speed (even spacing = uniform velocity). A path that lies in a coordinate plane is drawn in
  that plane, any other path in 3-D.
- ``NN-<track>-speed.png``: the speed of every curve over time, keys marked.

Only the first :data:`retime.report.drawing.MAX_TRACKS_DRAWN` tracks are drawn. The
colours and the choice of plane are those of the HTML page (:mod:`retime.report.drawing`).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from .._lazy import module
from ..measures.curve import FILE, SMOOTH, Curve
from .curves import PAPER_FIGURE
from .drawing import (
    MAX_TRACKS_DRAWN,
    axis_names,
    curve_color,
    drawn_samples,
    plane_axes,
    thinned_keys,
)
from .model import FileReport, TrackMotion

# The report extra's libraries, imported when first drawn with.
mpl_figure = module("matplotlib.figure", extra="report")
backend_agg = module("matplotlib.backends.backend_agg", extra="report")

DPI = 110


def slug(text: str) -> str:
    """A file-name-safe version of ``text``."""
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()[:60] or "track"


def _title(curve: Curve) -> str:
    fig = PAPER_FIGURE.get(curve.name)
    return curve.label + (f"\n(paper fig. {fig})" if fig else "")


def _dots(curve: Curve) -> np.ndarray:
    count = int(np.clip(8 * curve.segments, 24, 160))
    return curve.at(np.linspace(curve.times[0], curve.times[-1], count))[0]


def _draw_path(ax, curve: Curve, color: str, axes: tuple[int, ...], *, dots: bool) -> None:
    _, p, _ = drawn_samples(curve, 1500)
    style = "--" if curve.role == FILE else "-"
    width = 2.4 if curve.role == SMOOTH else 1.4
    if len(axes) == 1:  # one component: value over time
        t, _, _ = drawn_samples(curve, 1500)
        ax.plot(t, p[:, 0], style, color=color, lw=width, label=curve.label)
        return
    z = 4 if curve.role == SMOOTH else 2
    cols = [p[:, j] for j in axes]
    ax.plot(*cols, style, color=color, lw=width, label=curve.label, zorder=z)
    if dots:
        d = _dots(curve)
        ax.plot(*[d[:, j] for j in axes], "o", color=color, ms=2.6, alpha=0.8)


def _draw_keys(ax, values: np.ndarray, times: np.ndarray, axes: tuple[int, ...]) -> None:
    keep = thinned_keys(len(values), 300)
    if len(axes) == 1:
        ax.plot(times[keep], values[keep, 0], "D", color="black", ms=4, zorder=5)
    else:
        ax.plot(*[values[keep, j] for j in axes], "D", color="black", ms=4, zorder=5)


def _box_aspect(ax, values: np.ndarray, axes: tuple[int, ...]) -> None:
    """True proportions for 3-D panels (very thin boxes are thickened to stay readable)."""
    if len(axes) == 3:
        extent = np.ptp(values[:, :3], axis=0)
        top = max(float(extent.max()), 1e-300)
        ax.set_box_aspect(tuple(np.maximum(extent / top, 0.15)))


def _label_axes(ax, axes: tuple[int, ...], k: int) -> None:
    names = axis_names(k)
    if len(axes) == 1:
        ax.set_xlabel("time")
        ax.set_ylabel(names[axes[0]])
        return
    ax.set_xlabel(names[axes[0]])
    ax.set_ylabel(names[axes[1]])
    if len(axes) == 3:
        ax.set_zlabel(names[axes[2]])
    else:
        ax.set_aspect("equal", adjustable="datalim")


def paths_figure(tm: TrackMotion):
    """The small-multiples figure of one track's paths."""

    track = tm.track
    axes = plane_axes(track.values)
    projection = "3d" if len(axes) == 3 else None
    curves = [c.curve for c in tm.curves]
    colors = [curve_color(c, i) for i, c in enumerate(curves)]
    panels = len(curves) + 1
    cols = min(4, panels)
    rows = math.ceil(panels / cols)
    fig = mpl_figure.Figure(figsize=(3.6 * cols, 3.3 * rows + 0.5), dpi=DPI, layout="constrained")
    fig.suptitle(f"{tm.title} — paths (dots equally spaced in time)", fontsize=11)
    for i, (curve, color) in enumerate(zip(curves, colors, strict=True)):
        ax = fig.add_subplot(rows, cols, i + 1, projection=projection)
        _box_aspect(ax, track.values, axes)
        _draw_path(ax, curve, color, axes, dots=True)
        _draw_keys(ax, track.values, track.times, axes)
        ax.set_title(_title(curve), fontsize=9)
        _label_axes(ax, axes, track.components)
        ax.tick_params(labelsize=7)
    ax = fig.add_subplot(rows, cols, len(curves) + 1, projection=projection)
    _box_aspect(ax, track.values, axes)
    for curve, color in zip(curves, colors, strict=True):
        _draw_path(ax, curve, color, axes, dots=False)
    _draw_keys(ax, track.values, track.times, axes)
    ax.set_title("all curves", fontsize=9)
    _label_axes(ax, axes, track.components)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc="best")
    return fig


def speed_figure(tm: TrackMotion):
    """Speed over time of every curve of one track."""

    track = tm.track
    fig = mpl_figure.Figure(figsize=(9, 4.2), dpi=DPI, layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    for i, c in enumerate(tm.curves):
        curve = c.curve
        t, _, speed = drawn_samples(curve, 3000)
        style = "--" if curve.role == FILE else "-"
        width = 2.4 if curve.role == SMOOTH else 1.2
        z = 4 if curve.role == SMOOTH else 2
        color = curve_color(curve, i)
        ax.plot(t, speed, style, color=color, lw=width, label=curve.label, zorder=z)
    keep = thinned_keys(track.keys, 100)
    for x in track.times[keep]:
        ax.axvline(x, color="#bbb", lw=0.6, zorder=0)
    ax.set_xlabel("time (keys: grey lines)")
    ax.set_ylabel("speed |P'(t)| (value / time)")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{tm.title} — speed over time", fontsize=11)
    ax.legend(fontsize=7, ncol=2)
    return fig


def write_png(report: FileReport, directory: str | os.PathLike[str]) -> list[Path]:
    """Write the paths and speed figures of each track into ``directory``; return the paths."""

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for i, tm in enumerate(report.tracks[:MAX_TRACKS_DRAWN], 1):
        stem = f"{i:02d}-{slug(tm.title)}"
        for kind, fig in (("paths", paths_figure(tm)), ("speed", speed_figure(tm))):
            path = out / f"{stem}-{kind}.png"
            backend_agg.FigureCanvasAgg(fig).print_png(str(path))
            written.append(path)
    return written
