"""``reduce --rotations int16`` (the default): glTF rotations as normalized int16.

* The rotations ``reduce`` writes are SHORT normalized output accessors (values and CUBICSPLINE
  tangents alike), and three.js plays them within the tolerance at every original key.
* A cubic rotation key is 28 bytes (a float32 time, 12 int16 numbers), not 52; the byte counts
  in the report are the file's.
* A rotation whose tangents leave [-1, 1] (faster than 2 rad/s) stays float32 when cubic.
* ``--rotations float`` writes float32, as before.
* A second run keeps int16 rotations as they are (their bytes are counted as the file's).
* A looser tolerance never gives more bytes, with int16 rotations (hypothesis).
"""

from __future__ import annotations

import math

import numpy as np
from conftest import CESIUM_GLB, FOX_GLB
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import gltf_decode as dec
from support import reduce_play as rp
from test_reduce_budget import baked_tracks

import retime
from retime.operations import reduce
from retime.options import ReduceOptions
from retime.track import CUBIC, LINEAR, Track

SHORT = 5122


def _rotation_outputs(path) -> list[dict]:
    g = dec.load(path)
    accessors = g.json["accessors"]
    return [accessors[ch.output] for ch in dec.channels(g).values() if ch.path == "rotation"]


def _animation_bytes(path) -> int:
    """Every sampler accessor's bytes, tightly packed, each counted once."""
    g = dec.load(path)
    seen = {
        i for a in g.json["animations"] for s in a["samplers"] for i in (s["input"], s["output"])
    }
    size = {5126: 4, SHORT: 2}
    return sum(
        g.json["accessors"][i]["count"]
        * size[g.json["accessors"][i]["componentType"]]
        * dec.WIDTHS[g.json["accessors"][i]["type"]]
        for i in seen
    )


def test_rotations_are_normalized_int16_and_play_within_tolerance(tmp_path):
    out = tmp_path / "cm.glb"
    result = retime.reduce_file(CESIUM_GLB, out, error="local")  # per channel, as checked
    assert result.error is None
    outputs = _rotation_outputs(out)
    assert outputs and all(a["componentType"] == SHORT and a["normalized"] for a in outputs)
    for ch in dec.channels(dec.load(out)).values():
        if ch.path == "rotation":
            assert ch.raw.dtype == np.int16 and np.abs(ch.raw).max() <= 32767
    assert rp.over_tolerance(rp.play(CESIUM_GLB, out)) == []
    # the report's bytes are the file's, 2 a rotation component
    reported = sum(
        t.outcome.bytes_after if t.changed else 0 for t in result.tracks if t.outcome is not None
    )
    written = _animation_bytes(out)
    kept = sum(
        4 * t.keys * (1 + {"rotation": 4}.get(t.path, 3)) for t in result.tracks if not t.changed
    )
    # no more than reported: equal new key times are stored once
    assert written <= reported + kept


def test_float_rotations_stay_float32_and_are_larger(tmp_path):
    compact, wide = tmp_path / "int16.glb", tmp_path / "float.glb"
    retime.reduce_file(CESIUM_GLB, compact)
    retime.reduce_file(CESIUM_GLB, wide, rotations="float")
    assert all(a["componentType"] == 5126 for a in _rotation_outputs(wide))
    assert _animation_bytes(compact) < 0.75 * _animation_bytes(wide)


def _turn(seconds: float, degrees_per_second: float) -> Track:
    """A smooth turn about a tilted axis keyed at 24 Hz, as the glTF reader gives it."""
    t = np.arange(int(seconds * 24) + 1) / 24.0
    angle = np.radians(degrees_per_second) * (t + 0.3 * np.sin(2 * t))
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    q = np.c_[np.sin(angle / 2)[:, None] * axis, np.cos(angle / 2)]
    return Track(
        "N",
        "rotation",
        t,
        q,
        LINEAR,
        stored_as="float32",
        slopes_written_as="float32",
        owner=(0, 0),
    )


def test_a_cubic_rotation_key_is_28_bytes():
    plan = reduce.plan([_turn(4.0, 40.0)], ReduceOptions())
    (outcome,) = plan.outcomes
    (track,) = plan.changed
    assert outcome.interpolation_after == CUBIC and track.stored_as == "int16"
    assert outcome.bytes_after == 28 * outcome.keys_after
    assert outcome.max_error <= 0.05
    # the values and tangents are whole int16 steps
    for part in (track.values, track.in_slopes, track.out_slopes):
        steps = part * 32767
        assert np.array_equal(steps, np.rint(steps)) and np.abs(part).max() <= 1


def test_tangents_beyond_one_stay_float():
    """A quaternion's slope is half the angular speed: at 400 deg/s (7 rad/s) it is beyond
    what int16 can hold, so a cubic fit stays float32 (or LINEAR int16 keys, if smaller)."""
    plan = reduce.plan([_turn(2.0, 400.0)], ReduceOptions())
    (outcome,) = plan.outcomes
    (track,) = plan.changed
    if track.stored_as == "int16":
        assert outcome.interpolation_after != CUBIC
        assert outcome.bytes_after == 12 * outcome.keys_after
    else:
        per = 3 if outcome.interpolation_after == CUBIC else 1
        assert outcome.bytes_after == outcome.keys_after * (4 + 16 * per)


def test_a_second_run_keeps_int16_rotations(tmp_path):
    once, twice = tmp_path / "once.glb", tmp_path / "twice.glb"
    retime.reduce_file(FOX_GLB, once, error="local")
    result = retime.reduce_file(once, twice, error="local")
    assert [(t.target, t.path) for t in result.tracks if t.changed] == []
    for t in result.tracks:
        if t.path == "rotation" and t.outcome is not None:
            per = 3 if t.interpolation == CUBIC else 1
            assert t.outcome.bytes_before == t.keys * (4 + 2 * 4 * per)


def _glb_tracks(tracks: list[Track]) -> list[Track]:
    """The tracks as the glTF reader gives them (the writer stores float32 slopes)."""
    return [
        Track(
            t.target,
            t.path,
            t.times,
            t.values,
            t.interpolation,
            stored_as="float32",
            slopes_written_as="float32",
        )
        for t in tracks
    ]


def _bytes_per_track(tracks: list[Track], tolerance: float, angle: float) -> list[int]:
    plan = reduce.plan(tracks, ReduceOptions(tolerance=tolerance, angle_tolerance=angle))
    return [
        outcome.bytes_after if verdict.changed else reduce._bytes(track)
        for track, verdict, outcome in zip(tracks, plan.verdicts, plan.outcomes, strict=True)
    ]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tracks=baked_tracks(),
    tight_angle=st.floats(0.005, 1.0),
    looser_angle=st.floats(1.0, 20.0),
)
def test_a_looser_tolerance_never_gives_more_bytes_with_int16(tracks, tight_angle, looser_angle):
    tracks = _glb_tracks(tracks)
    before = _bytes_per_track(tracks, 1e-4, tight_angle)
    after = _bytes_per_track(tracks, 1e-4, tight_angle * looser_angle)
    assert all(a <= b for a, b in zip(after, before, strict=True)), (before, after)


def test_the_margin_covers_int16_rounding():
    """INT16_MARGIN is at least the rotation that rounding a unit quaternion to int16 steps
    makes (here on 100,000 random ones), with room for the tangents' rounding."""
    rng = np.random.default_rng(7)
    q = rng.normal(size=(100_000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rounded = np.rint(q * 32767) / 32767
    worst = rp.rotation_angle_deg(q, rounded).max()
    assert 0 < math.radians(worst) < 0.8 * reduce.INT16_MARGIN
