"""``smooth`` leaves a track keyed at every frame unchanged, in glTF as in USD: every key is
an exporter's sample of a curve, and new tangents would only bend the motion between frames
(and make a glTF file larger). ``include_baked`` smooths such tracks all the same; a track
with a gap, or keyed at scattered times, is smoothed as before."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURES, MODELS
from support.cli import retime as run_cli

import retime
from retime.operations import smooth
from retime.options import SmoothOptions
from retime.track import LINEAR, Track

BLENDER = FIXTURES / "blender"
CESIUM = MODELS / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
#: The reason as the API words it (options by their API names).
WHY = "unchanged: " + smooth.BAKED.replace("{opt:include_baked}", "include_baked")


def _translations(result: retime.FileResult) -> list:
    return [t for t in result.tracks if t.path == "translation"]


@pytest.mark.parametrize("src", [BLENDER / "object_sampled.glb", CESIUM], ids=["object", "cesium"])
def test_baked_gltf_is_unchanged_with_the_reason_and_written_as_it_was(
    tmp_path: Path, src: Path
) -> None:
    out = tmp_path / src.name
    result = retime.smooth_file(src, out)
    moved = _translations(result)
    assert moved and all(t.unchanged and not t.changed and t.reason == WHY for t in moved)
    assert result.changed == 0
    assert out.read_bytes() == src.read_bytes()


def test_include_baked_smooths_them(tmp_path: Path) -> None:
    src = BLENDER / "object_sampled.glb"
    out = tmp_path / "out.glb"
    proc = run_cli("smooth", str(src), "-o", str(out), "--include-baked", "--json")
    assert proc.returncode == 0, proc.stderr
    (track,) = _translations(retime.inspect_file(out))
    assert track.interpolation == "CUBICSPLINE"
    assert out.stat().st_size > src.stat().st_size


def test_the_command_line_names_the_flag() -> None:
    """inspect and report both say what to type."""
    src = BLENDER / "object_sampled.glb"
    for command in ("inspect", "report"):
        proc = run_cli(command, str(src))
        assert proc.returncode == 0, proc.stderr
        assert "(--include-baked smooths it anyway)" in proc.stdout, command


def test_a_sparse_export_is_still_smoothed(tmp_path: Path) -> None:
    result = retime.smooth_file(BLENDER / "object_sparse.glb", tmp_path / "out.glb")
    (track,) = _translations(result)
    assert track.changed


def _track(times: np.ndarray) -> Track:
    u = times - times[0]
    values = np.stack([np.sin(1.3 * u), np.cos(0.7 * u), 0.2 * u], axis=1)
    return Track("n", "translation", times, values, interpolation=LINEAR)


@pytest.mark.parametrize("start", [0.0, 1200.0, 20000.0])
def test_float32_times_at_37_5_hz_count_as_baked(start: float) -> None:
    """A capture cut from a long take: float32 times off their 37.5 Hz grid (from 1024 s
    their intervals differ by 0.46 %) are still a key at every frame."""
    times = (start + np.arange(300) / 37.5).astype(np.float32).astype(np.float64)
    plan = smooth.plan([_track(times)], SmoothOptions())
    assert plan.reasons == ["unchanged: " + smooth.BAKED] and not plan.changed
    asked = smooth.plan([_track(times)], SmoothOptions(include_baked=True))
    assert asked.reasons == [None] and len(asked.changed) == 1


def test_most_frames_is_not_every_frame() -> None:
    """One missing frame among 40 (what reduce still calls baked) is smoothed: the rule is a
    key at every frame; too few keys are smoothed too."""
    frames = np.delete(np.arange(40), 20) / 24.0
    short = np.arange(7) / 24.0
    for times in (frames, short):
        assert smooth.plan([_track(times)], SmoothOptions()).reasons == [None]


def test_hand_keys_spaced_evenly_are_keys_not_samples() -> None:
    """Keys every 10 frames (glTF: 24 fps seconds; USD: the stage's frames) are an
    animator's keys, evenly spaced: smoothed. Keys every frame of a 24 fps stage are
    samples, and so are glTF keys 12 or more a second."""
    every_tenth = np.arange(12) * 10 / 24.0
    assert smooth.plan([_track(every_tenth)], SmoothOptions()).reasons == [None]
    frames = np.arange(12) * 10.0  # time codes, a frame each: 10 frames apart
    assert smooth.plan([_track(frames)], SmoothOptions(), frame=1.0).reasons == [None]
    assert smooth.plan([_track(frames)], SmoothOptions(), frame=10.0).reasons == [
        "unchanged: " + smooth.BAKED
    ]
    twelve_a_second = np.arange(24) / 12.0
    assert smooth.plan([_track(twelve_a_second)], SmoothOptions()).reasons == [
        "unchanged: " + smooth.BAKED
    ]


def test_usd_keyed_at_every_frame_is_unchanged_as_splines_too(tmp_path: Path) -> None:
    """USD's samples output already said so (baked at its own keys a curve is its keys);
    a spline output gives the same reason now, rather than splines through the samples."""
    src = BLENDER / "object.usda"
    for extra in ({}, {"usd_output": "spline"}):
        out = tmp_path / f"out{len(extra)}.usda"
        (track,) = _translations(retime.smooth_file(src, out, **extra))
        assert track.unchanged and track.reason == WHY
