"""The report's views: JSON, the text table, real files, PNG figures and the HTML page."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from conftest import MADE, MODELS

from retime.operations.smooth import BAKED
from retime.options import SmoothOptions
from retime.report import (
    METRICS,
    PAPER_FRAMES,
    paper_experiment_tracks,
    report_file,
    report_tracks,
    write_html,
    write_png,
)
from retime.report import html as report_html
from retime.track import LINEAR, STEP, Track

KEYS = [m.key for m in METRICS]


@pytest.fixture(scope="module")
def paper():
    return report_tracks(paper_experiment_tracks(PAPER_FRAMES), source_name="paper")


def test_json_is_plain_and_complete(paper):
    data = paper.to_json()
    text = json.dumps(data, allow_nan=False)  # raises on numpy types or NaN
    assert json.loads(text) == data
    assert list(data["metrics"]) == KEYS
    assert data["options"]["method"] == "frame-aware"
    assert [t["label"] for t in data["tracks"]] == ["frames 1,2,3,4,5,6", "frames 0,10,15,40,45,60"]
    for track in data["tracks"]:
        assert track["keys"] == 6
        names = [c["name"] for c in track["curves"]]
        assert names[0] == "file" and "pchip" in names and "natural-spline" in names
        for c in track["curves"]:
            assert list(c["metrics"]) == KEYS
            assert all(isinstance(v, float) for v in c["metrics"].values())
            assert len(c["per_key"]["overshoot"]) == 5
            assert len(c["per_key"]["speed_jump"]) == len(c["per_key"]["turn_deg"]) == 4
    fig = {c["name"]: c["paper_figure"] for c in data["tracks"][0]["curves"]}
    assert fig == {
        "file": None, "frame-aware": 5, "centripetal": 4, "catmull-rom": None,
        "frame-aware/velocity": None, "even": None, "natural-spline": 2, "pchip": 3,
    }  # fmt: skip


def test_json_numbers_are_the_metrics(paper):
    data = paper.to_json()
    linear = data["tracks"][0]["curves"][0]["metrics"]
    # The LINEAR path of the paper: speeds 1, √2, 1, √2, 1; four 45° corners.
    assert linear["speed_jump_max"] == pytest.approx(1 - 1 / math.sqrt(2))
    assert linear["turning_deg"] == pytest.approx(180.0)
    assert linear["key_turn_max_deg"] == pytest.approx(45.0)
    mu = (3 + 2 * math.sqrt(2)) / 5
    sd = math.sqrt((3 * (1 - mu) ** 2 + 2 * (math.sqrt(2) - mu) ** 2) / 5)
    assert linear["speed_cv"] == pytest.approx(sd / mu, rel=1e-9)


def test_text_table_is_aligned_and_labelled(paper):
    text = paper.to_text()
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.lstrip().startswith("curve"))
    block = lines[header : header + 8]
    assert all(h.header in block[0] for h in METRICS)
    # Right-aligned numeric columns: every row ends each column at the header's right edge.
    ends = [m.end() for m in re.finditer(r"\S+(?= {2}|$)", block[0])][1:]
    for row in block[1:]:
        assert len(row) == len(block[0]), row
        for end in ends:
            assert row[end - 1] != " " and (end == len(row) or row[end] == " "), row
    assert "frame-aware (smooth) [fig. 5]" in text and "PCHIP [fig. 3]" in text
    assert "as file (LINEAR)" in text
    cp = next(c for c in paper.tracks[0].curves if c.name == "centripetal")
    row = next(line for line in block if "centripetal" in line)
    assert f"{cp.values['bending_energy']:.5g}" in row.split()


def test_step_track_has_undefined_velocity_metrics():
    track = Track(
        "n", "translation", np.array([0.0, 1, 2]), np.array([[0.0] * 3, [1] * 3, [0] * 3]), STEP
    )
    report = report_tracks([track], source_name="mem")
    file_row = report.to_json()["tracks"][0]["curves"][0]
    assert file_row["label"] == "as file (STEP)"
    assert file_row["metrics"]["speed_cv"] is None
    assert file_row["metrics"]["overshoot"] == 0.0
    assert "—" in report.to_text()


def test_single_key_tracks_are_listed_as_skipped():
    one = Track("lone", "translation", np.array([0.0]), np.array([[1.0, 2, 3]]), LINEAR)
    report = report_tracks([one, *paper_experiment_tracks()], source_name="mem")
    assert len(report.tracks) == 1
    assert report.skipped == [
        {"target": "lone", "path": "translation", "label": "", "reason": "single key"}
    ]
    assert "lone translation: single key" in report.to_text()


# -- real files ---------------------------------------------------------------------------


def test_file_report_of_the_paper_gltf_equals_the_in_memory_one(paper):
    report = report_file(MADE / "paper_experiment.gltf")
    assert len(report.tracks) == 1
    got = {c.name: c.values for c in report.tracks[0].curves}
    want = {c.name: c.values for c in paper.tracks[0].curves}
    assert got.keys() == want.keys()
    for name in want:
        for key in KEYS:
            assert got[name][key] == pytest.approx(want[name][key], rel=1e-6, abs=1e-9), (name, key)


def test_box_animated_reports_its_translation_and_skips_its_rotation():
    report = report_file(MODELS / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb")
    assert [(t.track.path, t.track.keys) for t in report.tracks] == [("translation", 4)]
    assert [s["path"] for s in report.skipped] == ["rotation"]
    values = {c.name: c.values for c in report.tracks[0].curves}
    # Up 2.52, hold, down again: the frame-aware tangent of a held key is 0, so its curve
    # stays inside the keys and stops at them; Catmull-Rom overshoots the hold and its speed
    # jumps by 1 - 1.2083/1.25 at the last key (intervals 1.25 s and 1.2083 s).
    assert values["frame-aware"]["overshoot"] == 0.0
    assert values["frame-aware"]["speed_jump_max"] == 0.0
    assert values["catmull-rom"]["overshoot"] > 0.3
    assert values["catmull-rom"]["speed_jump_max"] == pytest.approx(1 - 1.2083299 / 1.25, rel=1e-5)


def test_interpolation_test_reports_linear_and_cubic_and_step_on_request():
    path = MODELS / "InterpolationTest" / "glTF-Binary" / "InterpolationTest.glb"
    default = report_file(path)
    assert sorted(t.track.interpolation for t in default.tracks) == ["CUBICSPLINE", "LINEAR"]
    assert any("STEP" in s["reason"] for s in default.skipped)
    cubic = next(t for t in default.tracks if t.track.interpolation == "CUBICSPLINE")
    # The file's tangents are all zero: its own motion stops at every key.
    assert cubic.curves[0].values["speed_jump_max"] == 0.0
    assert max(cubic.curves[0].per_key["turn_deg"]) == pytest.approx(180.0)
    with_step = report_file(path, options=SmoothOptions(include_step=True))
    step = next(t for t in with_step.tracks if t.track.interpolation == "STEP")
    assert step.curves[0].values["turning_deg"] != step.curves[0].values["turning_deg"]  # nan


# -- PNG and HTML -------------------------------------------------------------------------


def test_png_figures_are_written(paper, tmp_path):
    paths = write_png(paper, tmp_path / "png")
    assert [p.name for p in paths] == [
        "01-paper-translation-frames-1-2-3-4-5-6-paths.png",
        "01-paper-translation-frames-1-2-3-4-5-6-speed.png",
        "02-paper-translation-frames-0-10-15-40-45-60-paths.png",
        "02-paper-translation-frames-0-10-15-40-45-60-speed.png",
    ]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def _unpacked(text: str) -> str:
    """A script element's text as the page stores plotly.js and the figures: deflated, in
    base64 (what the page's script unpacks with DecompressionStream("deflate"))."""
    import base64
    import zlib

    return zlib.decompress(base64.b64decode(text)).decode("utf-8")


def _figures(page: str) -> list[dict]:
    found = re.findall(
        r'<script type="application/octet-stream" id="retime-figure-\d+">(.*?)</script>',
        page,
        re.S,
    )
    return [json.loads(_unpacked(f)) for f in found]


def test_html_is_one_self_contained_file(paper, tmp_path):
    out = write_html(paper, tmp_path / "report.html")
    page = out.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=", page)
    (plotly,) = re.findall(
        r'<script type="application/octet-stream" id="retime-plotly">(.*?)<', page
    )
    assert "Plotly" in _unpacked(plotly) and len(_unpacked(plotly)) > 3_000_000  # inlined
    figs = _figures(page)
    assert len(figs) == 2
    meta = figs[0]["layout"]["meta"]
    assert meta["curves"][0] == "file" and len(meta["markers3d"]) == 8
    assert len(figs[0]["data"]) == 4 * 8 + 2
    assert len(figs[0]["layout"]["sliders"][0]["steps"]) == len(meta["slider_times"])
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]  # no temporary left


def test_html_escapes_names_from_the_file(tmp_path):
    track = paper_experiment_tracks()[0]
    evil = Track("</script><b>x", "translation", track.times, track.values, LINEAR)
    page = write_html(report_tracks([evil], source_name="<i>"), tmp_path / "r.html").read_text()
    assert "</script><b>" not in page and "<i>" not in page.split("<body>")[1]
    assert len(_figures(page)) == 1


def test_html_caps_what_it_draws(tmp_path, monkeypatch):
    rng = np.random.default_rng(0)
    n = 5000
    long = Track(
        "long", "translation", np.arange(n) / 24.0, np.cumsum(rng.normal(size=(n, 3)), 0), LINEAR
    )
    short = paper_experiment_tracks()[0]
    monkeypatch.setattr(report_html, "MAX_TRACKS_DRAWN", 1)
    report = report_tracks([long, short], source_name="big")
    page = write_html(report, tmp_path / "big.html").read_text()
    figs = _figures(page)
    assert len(figs) == 1  # the second track is tabled, not drawn
    assert page.count('class="retime-track"') == 2
    lines = [t for t in figs[0]["data"] if t.get("mode") == "lines"]
    for trace in lines:
        count = trace["x"]["bdata"] and len(np.frombuffer(_b64(trace["x"]["bdata"]), np.float32))
        assert count <= report_html.MAX_POINTS
    keys = next(t for t in figs[0]["data"] if t.get("name") == "keys")
    assert len(_decode(keys["x"])) <= report_html.MAX_KEY_MARKERS


def _b64(text: str) -> bytes:
    import base64

    return base64.b64decode(text)


def _decode(arr) -> np.ndarray:
    if isinstance(arr, dict):
        return np.frombuffer(_b64(arr["bdata"]), np.dtype(arr["dtype"]))
    return np.asarray(arr)


def test_a_missing_report_dependency_says_how_to_install_it(tmp_path, monkeypatch):
    import sys

    from retime.errors import UsageError

    report = report_tracks(paper_experiment_tracks(), source_name="m")
    calls = {
        "scipy.interpolate": lambda: report_tracks(paper_experiment_tracks(), source_name="m"),
        "plotly.io": lambda: write_html(report, tmp_path / "r.html"),
        "matplotlib.figure": lambda: write_png(report, tmp_path),
    }
    for module, call in calls.items():
        with monkeypatch.context() as patch:
            patch.setitem(sys.modules, module, None)  # importing it now fails
            top = module.split(".")[0]
            with pytest.raises(
                UsageError, match=rf'needs {top}: pip install "retime\[report\]"'
            ) as e:
                call()
            # a user who installed from a checkout is told the form that works there
            assert 'from a checkout of retime: pip install ".[report]"' in str(e.value)
    assert not (tmp_path / "r.html").exists()


def test_not_reported_tracks_are_grouped_and_counted_by_animation():
    """The Fox's 60 rotation tracks left alone are one counted line per animation and reason,
    naming the animation, not 60 identical lines; one track is "1 track". Two of its three
    hip translations are keyed at every frame: one line each, saying why."""
    text = report_file(MODELS / "Fox" / "glTF-Binary" / "Fox.glb").to_text()
    _, _, rest = text.partition("not reported (")
    section = rest.split("\n\n")[0].splitlines()
    assert section[0] == "62 tracks that smooth leaves alone):"
    lines = section[1:]
    assert len(lines) == len(set(lines)) < 10, lines
    baked = [ln for ln in lines if " translation of animation " in ln]
    assert [ln.split(":")[0] for ln in baked] == [
        "  b_Hip_01 translation of animation Survey",
        "  b_Hip_01 translation of animation Walk",
    ]
    assert all(
        ln.endswith(f": unchanged: {BAKED}".replace("{opt:include_baked}", "include_baked"))
        for ln in baked
    )
    counted = [
        re.fullmatch(r"  (\d+) rotation tracks of animation (\w+): (.*)", ln)
        for ln in lines
        if ln not in baked
    ]
    assert all(counted), lines
    assert sum(int(m[1]) for m in counted) == 60
    assert {m[2] for m in counted} == {"Survey", "Walk", "Run"}
    assert {m[3] for m in counted} == {"rotation: quaternion keys are not smoothed by this rule"}
    box = report_file(MODELS / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb").to_text()
    assert "not reported (1 track that smooth leaves alone):" in box


def test_report_of_a_baked_file_says_why_and_shows_its_curves_on_request():
    """CesiumMan is keyed at every frame: smooth leaves its translations as they are, so the
    report draws none of them and says why; ``include_baked`` reports them as smooth would
    then change them."""
    src = MODELS / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    default = report_file(src)
    assert default.tracks == []
    assert "no track that smooth would change" in default.to_text()
    why = "unchanged: " + BAKED.replace("{opt:include_baked}", "include_baked")
    assert [s["path"] for s in default.skipped if s["reason"] == why] == ["translation"] * 19
    asked = report_file(src, options=SmoothOptions(include_baked=True))
    assert len(asked.tracks) == 19 and all(tm.curves for tm in asked.tracks)
    assert asked.to_json()["options"]["include_baked"] is True
