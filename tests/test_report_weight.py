"""The report page's weight: plotly.js and the figures stored deflated, a byte budget per
figure for a big fixture rig, no plotly.js on a page with nothing to draw, and the
decimation of a long curve that keeps its extremes (a spike at one key of thousands)."""

from __future__ import annotations

import base64
import re
import zlib

import numpy as np
from conftest import MODELS

from retime.options import SmoothOptions
from retime.report import report_file, report_tracks
from retime.report.drawing import drawn_samples
from retime.report.html import render_html
from retime.track import LINEAR, Track

#: plotly.js (4.8 MB of text in plotly 6-7) as the page stores it, deflated in base64
#: (2.0 MB): the part of a page that does not grow with the file.
PLOTLY_BUDGET = 2_100_000
#: A figure (8 curves of at most 600 points each, their speeds, keys, 61 slider steps) as
#: stored: 40 to 105 kB on CesiumMan; and a track's metrics table.
FIGURE_BUDGET = 110_000
TABLE_BUDGET = 5_000


def _stored(page: str, name: str) -> list[str]:
    return re.findall(rf'<script type="application/octet-stream" id="{name}">(.*?)</script>', page)


def test_big_rig_page_stays_within_its_budget() -> None:
    # include_baked: CesiumMan is keyed at every frame, and the report draws its 19 tracks only
    # when asked to
    report = report_file(
        MODELS / "CesiumMan/glTF-Binary/CesiumMan.glb", options=SmoothOptions(include_baked=True)
    )
    page = render_html(report)
    figures = _stored(page, r"retime-figure-\d+")
    assert len(figures) == len(report.tracks) == 19
    budget = PLOTLY_BUDGET + FIGURE_BUDGET * len(figures) + TABLE_BUDGET * len(report.tracks)
    assert len(page.encode("utf-8")) <= budget
    # what is stored unpacks to plotly.js and to each figure's JSON
    (plotly,) = _stored(page, "retime-plotly")
    assert b"Plotly" in zlib.decompress(base64.b64decode(plotly))
    assert b'"data"' in zlib.decompress(base64.b64decode(figures[0]))


def test_page_with_nothing_to_draw_has_no_plotly() -> None:
    page = render_html(report_tracks([], source_name="still"))
    assert "No track that smooth would change" in page
    assert len(page.encode("utf-8")) < 50_000
    assert "retime-plotly" not in page


def _spiky(keys: int, spike: int) -> Track:
    t = np.arange(keys) / 24.0
    values = np.column_stack([np.sin(t), np.cos(t), 0.1 * t])
    values[spike] += [5.0, 0.0, 0.0]  # one key out of line: a glitch the plot must show
    return Track("spiky", "translation", t, values, LINEAR)


def test_long_curve_keeps_its_spike_when_decimated() -> None:
    track = _spiky(5000, 3217)
    curve = report_tracks([track], source_name="x").tracks[0].curves[0].curve  # the file's
    assert curve.segments == 4999
    t, p, speed = drawn_samples(curve, 600)
    assert t.size <= 600 and np.all(
        np.diff(t) >= 0
    )  # a key: the end of one segment, the next's start
    assert p[:, 0].max() == track.values[:, 0].max()  # the spike's key itself is drawn
    assert p[:, 0].min() == track.values[:, 0].min()
    # the fastest sample: the segments either side of the spike, 5 / (1/24) = 120 per second
    assert speed.max() > 100
    assert t[0] == track.times[0] and t[-1] == track.times[-1]


def test_decimated_keeps_every_columns_extremes() -> None:
    from retime.report.drawing import decimated

    rng = np.random.default_rng(7)
    series = rng.normal(size=(20_000, 4)).cumsum(axis=0)
    series[12_345, 2] = 1e6
    keep = decimated(series, 600)
    assert keep.size <= 600 and np.all(np.diff(keep) > 0)
    assert keep[0] == 0 and keep[-1] == len(series) - 1
    for column in series.T:
        assert column[keep].max() == column.max() and column[keep].min() == column.min()
    assert np.array_equal(decimated(series[:500], 600), np.arange(500))  # fits: all kept
