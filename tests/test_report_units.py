"""The report measures time in seconds for every format.

The same motion as glTF (key times in seconds) and as USD (time codes at
``timeCodesPerSecond``) must measure the same: before, the USD bending energy came out in
value²/timecode³, 24³ times smaller at 24 time codes per second.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ROOT
from support import gltf_factory

from retime.formats import read
from retime.options import SmoothOptions
from retime.report import METRICS, report_file, report_tracks
from retime.track import LINEAR, Track

GLB = ROOT / "fixtures" / "blender" / "object_sampled.glb"
USDA = ROOT / "fixtures" / "blender" / "object.usda"


def _values(report) -> dict[str, dict[str, float]]:
    (tm,) = report.tracks
    return {c.name: c.values for c in tm.curves}


def test_the_readers_say_how_long_a_time_unit_is() -> None:
    assert read(GLB)[1].seconds_per_unit == 1.0
    assert read(USDA)[1].seconds_per_unit == pytest.approx(1 / 24)


#: One motion: key times in seconds, and in time codes at 24 per second (both exact in
#: float32, as glTF stores them), with values exact in float32.
SECONDS = [0.0, 0.5, 0.75, 2.0, 2.25]
VALUES = [[0, 0, 0], [1, 2, 0], [2, 2, 1], [4, 0, 0], [4.5, 0.25, 0]]


def _usda(path):
    samples = ", ".join(
        f"{t * 24:g}: ({', '.join(f'{x:g}' for x in v)})"
        for t, v in zip(SECONDS, VALUES, strict=True)
    )
    path.write_text(
        "#usda 1.0\n(\n    timeCodesPerSecond = 24\n    framesPerSecond = 24\n"
        '    metersPerUnit = 1\n)\n\ndef Xform "Box"\n{\n'
        f"    double3 xformOp:translate.timeSamples = {{ {samples} }}\n"
        '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n',
        encoding="utf-8",
    )
    return path


def _gltf(path):
    doc = gltf_factory.load_base()
    channel = dict(node="Box", path="translation", times=SECONDS, values=VALUES)
    gltf_factory.add_channels(doc, [channel])
    return gltf_factory.write(doc, path)


def _box(report) -> dict[str, dict[str, float]]:
    tm = next(t for t in report.tracks if "Box" in t.track.target)
    return {c.name: c.values for c in tm.curves}


def test_same_motion_written_as_gltf_and_usd_measures_the_same(tmp_path) -> None:
    gltf = _box(report_file(_gltf(tmp_path / "box.gltf")))
    usd = _box(report_file(_usda(tmp_path / "box.usda")))
    assert gltf.keys() == usd.keys()
    for name in gltf:
        for key, a in gltf[name].items():
            b = usd[name][key]
            if math.isnan(a):
                assert math.isnan(b), (name, key)
            else:
                assert b == pytest.approx(a, rel=1e-6, abs=1e-12), (name, key)


def test_blender_fixtures_measure_the_same_up_to_float32_key_times() -> None:
    # glTF keeps key times as float32 (1/24 s is not exact); USD keeps exact time codes.
    # Before the conversion, bending differed by a factor of 24³.
    baked = SmoothOptions(include_baked=True)  # both are keyed at every frame
    gltf = _values(report_file(GLB, options=baked))
    usd = _values(report_file(USDA, options=baked))
    assert gltf.keys() == usd.keys()
    for name in gltf:
        for key in ("speed_cv", "turning_deg", "bending_energy", "overshoot"):
            a, b = gltf[name][key], usd[name][key]
            assert b == pytest.approx(a, rel=1e-5, abs=1e-12), (name, key)


def test_time_codes_are_converted_to_seconds() -> None:
    # One motion in seconds, and in time codes at 24 per second.
    times = np.array([0.0, 0.5, 0.75, 2.0])
    values = np.array([[0, 0, 0], [1, 2, 0], [2, 2, 1], [4, 0, 0.0]])

    def one(t: np.ndarray, spu: float) -> dict[str, dict[str, float]]:
        track = Track("x", "translation", t, values.copy(), LINEAR)
        return _values(report_tracks([track], source_name="x", seconds_per_unit=spu))

    seconds, codes = one(times, 1.0), one(times * 24, 1 / 24)
    for name in seconds:
        for key, a in seconds[name].items():
            assert codes[name][key] == pytest.approx(a, rel=1e-9, abs=1e-12), (name, key)


def test_headers_say_the_unit() -> None:
    bending = next(m for m in METRICS if m.key == "bending_energy")
    assert "s³" in bending.header and "s³" in bending.unit
