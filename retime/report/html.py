"""The report as one self-contained HTML page, drawn by Plotly (plotly.js inlined, no server).

One track is shown at a time (a page with many 3-D plots would run out of WebGL contexts):
a selector picks the track; its figure has the 3-D path of every curve with the keys
(rotatable), the speed of every curve over time, and a time slider that moves one marker per
curve along the paths and the speed plot, so the motion before and after can be compared
frame by frame. Below it is the track's metrics table. The page needs nothing but itself:
plotly.js is inlined and nothing is fetched.

plotly.js and every figure are stored deflated (zlib, RFC 1950) in base64 and unpacked by
the browser's ``DecompressionStream`` when first drawn: the page weighs about a third of
the plain text (plotly.js alone is 4.8 MB, 2 MB so stored), shows its tables before any
figure is unpacked, and parses one figure at a time, the one shown.

The page's style sheet and script are package data, ``retime/report/static/report.css`` and
``report.js``, inlined into every page.

Caps keep big files usable: each curve is drawn with at most :data:`MAX_POINTS` points (a
long curve decimated keeping each bucket's extremes:
:func:`retime.report.drawing.drawn_samples`), key markers are thinned to
:data:`MAX_KEY_MARKERS`, and only the first :data:`MAX_TRACKS_DRAWN` tracks get a figure
(every track keeps its table).
"""

from __future__ import annotations

import base64
import functools
import html
import json
import os
import zlib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_paths
from .._lazy import module
from .._version import __version__
from ..measures.curve import FILE, SMOOTH, Curve
from ..measures.metrics import METRICS
from ..track import Track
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
subplots = module("plotly.subplots", extra="report")
go = module("plotly.graph_objects", extra="report")
pio = module("plotly.io", extra="report")
offline = module("plotly.offline", extra="report")

#: Per figure: at most this many points per curve and this many key markers, and the
#: number of the time slider's steps.
MAX_POINTS = 600
MAX_KEY_MARKERS = 300
SLIDER_STEPS = 61


def _xyz(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first three components of ``(..., k)`` values, zeros where ``k < 3``."""
    cols = [p[..., j] if j < p.shape[-1] else np.zeros(p.shape[:-1]) for j in range(3)]
    return cols[0], cols[1], cols[2]


def _round(x: float) -> float:
    return float(f"{x:.6g}")


def _aspect(extent: np.ndarray, floor: float = 0.05) -> list[float]:
    """Scene proportions: the extents scaled to a largest of 1, none below ``floor``."""
    top = float(extent.max())
    if not top > 0:
        return [1.0, 1.0, 1.0]
    return [max(float(e) / top, floor) for e in extent]


def track_figure(tm: TrackMotion, *, max_points: int = MAX_POINTS) -> Any:
    """The Plotly figure of one track: 3-D paths, speeds, keys and the time slider.

    ``layout.meta`` records the indices of the moving markers (``markers3d``,
    ``markers2d``) and the curve names, in the order of ``curves``.
    """
    track = tm.track
    curves = [c.curve for c in tm.curves]
    colors = [curve_color(c, i) for i, c in enumerate(curves)]
    fig = _subplots()
    extent = _add_curves(fig, curves, colors, max_points)
    _add_keys(fig, track)
    step_t = np.linspace(track.times[0], track.times[-1], SLIDER_STEPS)
    positions, speeds = _slider_samples(curves, step_t)
    markers3d, markers2d = _add_markers(fig, curves, colors, step_t, positions, speeds)
    steps = _slider_steps(step_t, positions, speeds, markers3d + markers2d)
    fig.update_layout(
        title={"text": html.escape(tm.title), "x": 0.01},
        height=640,
        margin={"l": 10, "r": 10, "t": 60, "b": 10},
        legend={"orientation": "h", "y": -0.02, "yanchor": "top"},
        scene=_scene(track.values, track.components, extent),
        xaxis={"title": {"text": "time"}},
        yaxis={"title": {"text": "speed (value / time)"}, "rangemode": "tozero"},
        shapes=[_time_line(float(step_t[0]))],
        sliders=[_slider(steps)],
        meta={
            "markers3d": markers3d,
            "markers2d": markers2d,
            "curves": [c.name for c in curves],
            "slider_times": [float(t) for t in step_t],
        },
    )
    return fig


def _subplots() -> Any:
    """An empty figure: a 3-D scene for the paths beside an xy plot for the speeds."""
    return subplots.make_subplots(
        rows=1,
        cols=2,
        column_widths=[0.56, 0.44],
        horizontal_spacing=0.06,
        specs=[[{"type": "scene"}, {"type": "xy"}]],
        subplot_titles=("path (drag to rotate)", "speed over time"),
    )


def _add_curves(fig: Any, curves: list[Curve], colors: list[str], max_points: int) -> np.ndarray:
    """Draw each curve's path and its speed over time; return the extent of all the paths.

    The file's own motion is dashed and the curve ``smooth`` writes is drawn wider.
    """
    extent = np.zeros(3)
    for c, color in zip(curves, colors, strict=True):
        t, p, speed = drawn_samples(c, max_points)
        extent = np.maximum(extent, np.ptp(np.stack(_xyz(p), axis=-1), axis=0))
        x, y, z = _xyz(p.astype(np.float32))
        dash = "dash" if c.role == FILE else "solid"
        width = 6 if c.role == SMOOTH else 3
        fig.add_trace(
            go.Scatter3d(
                x=x,
                y=y,
                z=z,
                mode="lines",
                name=c.label,
                legendgroup=c.name,
                line={"color": color, "width": width, "dash": dash},
                hovertemplate=f"{html.escape(c.label)}<extra></extra>",
            ),
            row=1,
            col=1,
        )
        fig.add_trace(
            go.Scatter(
                x=t.astype(np.float32),
                y=speed.astype(np.float32),
                mode="lines",
                name=c.label,
                legendgroup=c.name,
                showlegend=False,
                line={"color": color, "width": 3 if c.role == SMOOTH else 1.5, "dash": dash},
                hovertemplate="t=%{x:.4g}<br>speed=%{y:.4g}<extra>"
                + html.escape(c.label)
                + "</extra>",
            ),
            row=1,
            col=2,
        )
    return extent


def _add_keys(fig: Any, track: Track) -> None:
    """Mark the keys, thinned to :data:`MAX_KEY_MARKERS`, on the paths and on the time axis."""
    keep = thinned_keys(track.keys, MAX_KEY_MARKERS)
    kx, ky, kz = _xyz(track.values[keep])
    fig.add_trace(
        go.Scatter3d(
            x=kx,
            y=ky,
            z=kz,
            mode="markers",
            name="keys",
            legendgroup="keys",
            marker={"color": "black", "size": 4, "symbol": "diamond"},
            customdata=track.times[keep],
            hovertemplate="key t=%{customdata:.4g}<extra></extra>",
        ),
        row=1,
        col=1,
    )
    fig.add_trace(
        go.Scatter(
            x=track.times[keep],
            y=np.zeros(keep.size),
            mode="markers",
            name="keys",
            legendgroup="keys",
            showlegend=False,
            marker={"color": "black", "size": 7, "symbol": "diamond"},
            hovertemplate="key t=%{x:.4g}<extra></extra>",
        ),
        row=1,
        col=2,
    )


def _slider_samples(
    curves: list[Curve], step_t: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each curve's positions and speeds at the slider's times (speed 0 where it jumps)."""
    positions, speeds = [], []
    for c in curves:
        p, v = c.at(step_t)
        positions.append(p)
        speeds.append(np.zeros(step_t.size) if c.jumps else np.linalg.norm(v, axis=-1))
    return positions, speeds


def _add_markers(
    fig: Any,
    curves: list[Curve],
    colors: list[str],
    step_t: np.ndarray,
    positions: list[np.ndarray],
    speeds: list[np.ndarray],
) -> tuple[list[int], list[int]]:
    """Add one moving marker per curve on the paths and on the speeds, at the slider's first
    time; return the trace indices of the path markers and of the speed markers."""
    first = len(fig.data)
    for c, color, p in zip(curves, colors, positions, strict=True):
        x, y, z = _xyz(p[:1])
        fig.add_trace(
            go.Scatter3d(
                x=x.tolist(),
                y=y.tolist(),
                z=z.tolist(),
                mode="markers",
                legendgroup=c.name,
                showlegend=False,
                name=c.label,
                marker={"color": color, "size": 7, "line": {"color": "white", "width": 1}},
            ),
            row=1,
            col=1,
        )
    for c, color, s in zip(curves, colors, speeds, strict=True):
        fig.add_trace(
            go.Scatter(
                x=[float(step_t[0])],
                y=[float(s[0])],
                mode="markers",
                legendgroup=c.name,
                showlegend=False,
                name=c.label,
                marker={"color": color, "size": 9},
            ),
            row=1,
            col=2,
        )
    n = len(curves)
    return list(range(first, first + n)), list(range(first + n, first + 2 * n))


def _slider_steps(
    step_t: np.ndarray, positions: list[np.ndarray], speeds: list[np.ndarray], markers: list[int]
) -> list[dict[str, Any]]:
    """One slider step per time: it moves the ``markers`` (path markers, then speed markers,
    one per curve each) and the time line of the speed plot to that time."""
    steps = []
    for j, t in enumerate(step_t):
        xs, ys, zs = [], [], []
        for p in positions:
            x, y, z = (_round(float(a)) for a in _xyz(p[j]))
            xs.append([x])
            ys.append([y])
            zs.append([z])
        for s in speeds:
            xs.append([_round(float(t))])
            ys.append([_round(float(s[j]))])
        steps.append(
            {
                "method": "update",
                "label": f"{t:.4g}",
                "args": [
                    {"x": xs, "y": ys, "z": zs + [None] * len(speeds)},
                    {"shapes[0].x0": float(t), "shapes[0].x1": float(t)},
                    markers,
                ],
            }
        )
    return steps


def _camera(values: np.ndarray) -> dict[str, Any]:
    """Where the 3-D view looks from: straight at the plane of a planar path, else obliquely."""
    axes = plane_axes(np.stack(_xyz(values), axis=-1))
    if len(axes) != 2:
        return {"eye": {"x": 1.4, "y": -1.4, "z": 1.0}}
    flat = 3 - sum(axes)
    eye = [0.0, 0.0, 0.0]
    eye[flat] = 1.2
    up = [0.0, 0.0, 0.0]
    up[2 if flat != 2 else 1] = 1.0
    return {"eye": dict(zip("xyz", eye, strict=True)), "up": dict(zip("xyz", up, strict=True))}


def _scene(values: np.ndarray, components: int, extent: np.ndarray) -> dict[str, Any]:
    """The 3-D scene of the paths: proportions, camera and axis titles."""
    titles = axis_names(components)
    return {
        # True proportions, but a (nearly) flat axis keeps some depth: Plotly's "data"
        # mode breaks down when one axis has no extent.
        "aspectmode": "manual",
        "aspectratio": dict(zip("xyz", _aspect(extent), strict=True)),
        "camera": _camera(values),
        "xaxis": {"title": {"text": titles[0]}},
        "yaxis": {"title": {"text": titles[1]}},
        "zaxis": {"title": {"text": titles[2]}},
    }


def _time_line(t: float) -> dict[str, Any]:
    """The dotted vertical line at the slider's time on the speed plot (``shapes[0]``)."""
    return {
        "type": "line",
        "xref": "x",
        "yref": "y domain",
        "x0": t,
        "x1": t,
        "y0": 0,
        "y1": 1,
        "line": {"color": "#888", "width": 1, "dash": "dot"},
    }


def _slider(steps: list[dict[str, Any]]) -> dict[str, Any]:
    """The time slider under the plots; its tick labels are hidden, the current time shown."""
    return {
        "active": 0,
        "steps": steps,
        "currentvalue": {"prefix": "t = ", "font": {"size": 14, "color": "#222"}},
        "font": {"color": "rgba(0,0,0,0)"},
        "tickcolor": "rgba(0,0,0,0)",
        "pad": {"t": 40, "b": 10},
        "len": 1.0,
    }


def _table_html(report: FileReport, tm: TrackMotion) -> str:
    head = "".join(
        f'<th title="{html.escape(m.criterion + ": " + m.definition)}">{html.escape(m.header)}'
        + (f"<br><small>{html.escape(m.criterion)}</small>" if m.criterion else "")
        + "</th>"
        for m in METRICS
    )
    rows = []
    for c, cells in zip(tm.curves, report.track_table(tm)[1:], strict=True):
        fig = PAPER_FIGURE.get(c.name)
        cls = c.role
        label = html.escape(c.label) + (f" <small>(paper fig. {fig})</small>" if fig else "")
        color = curve_color(c.curve, tm.curves.index(c))
        swatch = f'<span class="swatch" style="background:{color}"></span>'
        tds = "".join(f"<td>{html.escape(x)}</td>" for x in cells[1:])
        rows.append(f'<tr class="{cls}"><th scope="row">{swatch}{label}</th>{tds}</tr>')
    t = tm.track
    caption = (
        f"{html.escape(tm.title)}: {html.escape(t.interpolation)}, {t.keys} keys, "
        f"t = {t.times[0]:g} .. {t.times[-1]:g}"
    )
    return (
        f'<table class="metrics"><caption>{caption}</caption>'
        f"<thead><tr><th>curve</th>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _script_json(text: str) -> str:
    """JSON text that is safe inside a ``<script>`` element."""
    return text.replace("<", "\\u003c").replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def _packed(text: str, level: int = 6) -> str:
    """``text`` as the page stores plotly.js and the figures: UTF-8, deflated with a zlib
    header (what ``DecompressionStream("deflate")`` reads), in base64 (no ``<`` in it, so
    it is safe inside a ``<script>`` element)."""
    return base64.b64encode(zlib.compress(text.encode("utf-8"), level)).decode("ascii")


@functools.cache
def _packed_plotly() -> str:
    """plotly.js packed once per process: deflating its 4.8 MB takes a fraction of a second."""
    return _packed(offline.get_plotlyjs(), 9)


def _static(name: str) -> str:
    """The text of the page's file ``name`` in ``retime/report/static/`` (package data)."""
    folder = resources.files(__package__).joinpath("static")
    return folder.joinpath(name).read_text(encoding="utf-8")


def render_html(report: FileReport, *, max_points: int = MAX_POINTS) -> str:
    """The whole page as a string."""

    template = json.dumps(pio.templates["plotly_white"].to_plotly_json())
    o = report.options
    options = f"method={o.method}, ends={o.ends}, continuity={o.continuity}"
    options_html = html.escape(options)
    source = html.escape(report.source)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>retime report: {source}</title>",
        f"<style>\n{_static('report.css')}</style>",
        "</head><body>",
        "<h1>retime motion-quality report</h1>",
        f'<p class="meta">{source} · {len(report.tracks)} track(s) that smooth would change'
        f" · {options_html} · retime {__version__}</p>",
    ]
    if not report.tracks:
        parts.append("<p>No track that smooth would change.</p>")
    else:
        options_list = "".join(
            f'<option value="{i}">{i + 1}. {html.escape(tm.title)}</option>'
            for i, tm in enumerate(report.tracks)
        )
        parts += [
            '<p><label>track <select id="retime-track">' + options_list + "</select></label>"
            " — move the slider under the plots to compare where each curve is at one time.</p>",
            '<div id="retime-plot"></div>',
            f'<p id="retime-not-drawn" class="note" hidden>This track is not drawn: the page '
            f"draws the first {MAX_TRACKS_DRAWN} tracks only. Its table is below.</p>",
            '<p id="retime-cannot-unpack" class="note" hidden>This browser cannot unpack the '
            "figures (they need DecompressionStream: Chrome 80, Firefox 113, Safari 16.4 or "
            "later). The tables are below.</p>",
        ]
        for i, tm in enumerate(report.tracks):
            hidden = "" if i == 0 else " hidden"
            parts.append(
                f'<section class="retime-track" data-track="{i}"{hidden}>'
                f"{_table_html(report, tm)}</section>"
            )
    defs = "".join(
        f"<dt>{html.escape(m.header)} ({html.escape(m.criterion)})</dt>"
        f"<dd>{html.escape(m.definition)}"
        + (f"; unit: {html.escape(m.unit)}" if m.unit else "")
        + "</dd>"
        for m in METRICS
    )
    parts.append(
        '<details><summary>How the metrics are computed</summary><dl class="defs">'
        f"{defs}</dl><p>Each curve is sampled segment by segment, so both sides of every key "
        "are measured; integrals use Simpson's rule on each segment. STEP motion jumps at "
        "keys, so its velocity metrics are undefined (—).</p></details>"
    )
    if report.skipped:
        items = "".join(f"<li>{html.escape(line)}</li>" for line in report.skipped_lines())
        n = len(report.skipped)
        parts.append(
            f"<details><summary>{n} track{'' if n == 1 else 's'} not reported</summary>"
            f"<ul>{items}</ul></details>"
        )
    if report.tracks:  # what draws the figures; a page with none needs no plotly.js
        parts += [
            f'<script type="application/json" id="retime-template">{_script_json(template)}'
            "</script>",
            f'<script type="application/octet-stream" id="retime-plotly">{_packed_plotly()}'
            "</script>",
        ]
    for i, tm in enumerate(report.tracks[:MAX_TRACKS_DRAWN]):
        fig = track_figure(tm, max_points=max_points)
        fig.layout.template = None
        text = pio.to_json(fig, validate=False)
        parts.append(
            f'<script type="application/octet-stream" id="retime-figure-{i}">{_packed(text)}'
            "</script>"
        )
    if report.tracks:
        parts.append(f"<script>\n{_static('report.js')}</script>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_html(report: FileReport, path: str | os.PathLike[str]) -> Path:
    """Write the report page to ``path`` (atomically: no partial file is left there)."""
    out = Path(path)
    page = render_html(report)
    with atomic_paths(out) as (tmp,):
        tmp.write_text(page, encoding="utf-8")
    return out
