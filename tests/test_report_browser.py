"""The HTML report in a real browser: Playwright driving Debian's Chromium, headless, offline.

The page must load with no console error and no request for anything outside itself, draw
the 3-D paths (WebGL) and the speed plot, and move every curve's marker to the right place
when the time slider moves. A screenshot is kept under ``artifacts/`` (or ``$RETIME_ARTIFACTS``).

Skipped, with the reason, only where Chromium or Playwright is missing and ``CI`` is not set;
in CI a missing browser fails the test.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from retime.report import PAPER_FRAMES, paper_experiment_tracks, report_tracks, write_html

pytestmark = pytest.mark.browser  # a tier of its own: python -m pytest -m browser

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: How long a step of the page may take before the test gives up: long enough for a
#: loaded machine (what is tested is that the page works, not how fast).
LOAD_TIMEOUT_MS = 600_000


def _missing(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (required in CI)")
    pytest.skip(reason)


def artifacts_dir() -> Path:
    out = Path(os.environ.get("RETIME_ARTIFACTS") or ROOT / "artifacts")
    out.mkdir(parents=True, exist_ok=True)
    return out


@pytest.fixture(scope="module")
def report():
    return report_tracks(paper_experiment_tracks(PAPER_FRAMES), source_name="paper experiment")


@pytest.fixture(scope="module")
def page(report, tmp_path_factory):
    if not CHROMIUM.exists():
        _missing(f"{CHROMIUM} not found: apt-get install chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright (Python) is not installed: pip install playwright")
    html = write_html(report, tmp_path_factory.mktemp("html") / "report.html")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        try:
            pg = browser.new_page(viewport={"width": 1400, "height": 1000})
            # Playwright's 30 s default measures the machine's load, not the page: parsing the
            # inlined plotly.js took longer than that on a 2-core machine running other work.
            pg.set_default_timeout(LOAD_TIMEOUT_MS)
            pg.errors, pg.requests = [], []
            pg.on("console", lambda m: m.type == "error" and pg.errors.append(m.text))
            pg.on("pageerror", lambda e: pg.errors.append(f"pageerror: {e}"))
            pg.on("request", lambda r: pg.requests.append(r.url))
            # Offline: anything but the file itself is refused (and recorded above).
            pg.route("**/*", lambda route: route.continue_()
                     if route.request.url.startswith("file:") else route.abort())  # fmt: skip
            pg.goto(html.as_uri())
            pg.wait_for_function("window.retimeReport !== undefined")
            pg.evaluate("window.retimeReport.ready")
            yield pg
        finally:
            browser.close()


STATE = """() => {
  const gd = document.getElementById("retime-plot");
  const m = gd.layout.meta;
  return {
    title: gd.layout.title.text,
    active: gd.layout.sliders[0].active,
    times: m.slider_times,
    curves: m.curves,
    m3: m.markers3d.map(i => [gd._fullData[i].x[0], gd._fullData[i].y[0], gd._fullData[i].z[0]]),
    m2: m.markers2d.map(i => [gd._fullData[i].x[0], gd._fullData[i].y[0]]),
    cursor: gd.layout.shapes[0].x0,
  };
}"""


MOVED = """() => {
  const gd = document.getElementById("retime-plot");
  const active = gd.layout.sliders[0].active;
  const t = gd.layout.meta.slider_times[active];
  const marker = gd._fullData[gd.layout.meta.markers2d[0]];
  return active > 0 && gd.layout.shapes[0].x0 === t && marker.x[0] === Number(t.toPrecision(6));
}"""


def test_loads_offline_with_no_console_error(page):
    assert page.errors == []
    assert page.requests and all(u.startswith("file:") for u in page.requests), page.requests


def test_plots_are_drawn(page, report):
    curves = len(report.tracks[0].curves)
    n = page.evaluate("document.getElementById('retime-plot')._fullData.length")
    assert n == 4 * curves + 2
    assert "WebGL is not supported" not in page.inner_text("#retime-plot")
    canvas = page.locator("#retime-plot .gl-container canvas").first
    box = canvas.bounding_box()
    assert box and box["width"] > 300 and box["height"] > 300
    # The 3-D scene really rendered: its pixels are not one flat colour.
    from io import BytesIO

    from PIL import Image

    scene = page.screenshot(clip=box)
    colours = Image.open(BytesIO(scene)).convert("RGB").getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 50
    # The speed plot: one drawn line per curve.
    lines = page.eval_on_selector_all(
        "#retime-plot .cartesianlayer .scatterlayer .trace path.js-line",
        "els => els.map(e => e.getAttribute('d') || '')",
    )
    assert sum(len(d) > 100 for d in lines) == curves
    # The metrics table of the shown track.
    rows = page.locator(".retime-track:not([hidden]) table.metrics tbody tr")
    assert rows.count() == curves


def _expected_markers(report, track: int, t: float) -> tuple[np.ndarray, np.ndarray]:
    pos, speed = [], []
    for c in report.tracks[track].curves:
        p, v = c.curve.at(t)
        pos.append(p)
        speed.append(np.linalg.norm(v))
    return np.array(pos), np.array(speed)


def test_slider_moves_the_markers(page, report):
    before = page.evaluate(STATE)
    assert before["active"] == 0
    rail = page.locator("#retime-plot .slider-rail-rect").first.bounding_box()
    page.mouse.click(rail["x"] + 0.7 * rail["width"], rail["y"] + rail["height"] / 2)
    # Plotly marks the step active first, then applies its update: wait for both.
    page.wait_for_function(MOVED)
    after = page.evaluate(STATE)
    t = after["times"][after["active"]]
    assert 0.6 < (t - after["times"][0]) / (after["times"][-1] - after["times"][0]) < 0.8
    assert after["m3"] != before["m3"] and after["cursor"] == pytest.approx(t)
    pos, speed = _expected_markers(report, 0, t)
    np.testing.assert_allclose(np.array(after["m3"]), pos, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.array(after["m2"])[:, 0], t, rtol=1e-5)
    np.testing.assert_allclose(np.array(after["m2"])[:, 1], speed, rtol=1e-5, atol=1e-5)
    page.screenshot(path=str(artifacts_dir() / "report-browser.png"), full_page=True)


def test_track_selector_shows_the_other_track(page, report):
    page.select_option("#retime-track", "1")
    page.evaluate("window.retimeReport.ready")
    state = page.evaluate(STATE)
    assert "frames 0,10,15,40,45,60" in state["title"]
    assert state["times"][-1] == 60 and state["active"] == 0
    visible = page.locator(".retime-track:not([hidden]) caption").inner_text()
    assert "frames 0,10,15,40,45,60" in visible
    page.screenshot(path=str(artifacts_dir() / "report-browser-track2.png"), full_page=True)
    assert page.errors == []
