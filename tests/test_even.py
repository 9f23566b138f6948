"""``retime even`` on glTF files, checked by independent readers and by three.js.

* The paper's uneven keys: the speed CV (the report's definition) falls from about 0.9 to at
  most 0.1; the values are the same, in order, and so are the first and last key times;
  three.js plays the file as the Hermite curve (eq. 8) of its new keys and slopes; the
  Khronos validator finds nothing.
* A camera whose rotation keys are on other times than its translation's: after ``even`` its
  orientation at each new time ``W(s)`` is the original orientation at ``s`` (within 1e-6),
  with ``W`` read from the two files' translation key times.
* A path with a 150° turn: the CV improves by at least 25 %, and the output says it cannot be
  even because of the turn.
* An even file stays as it is; held keys keep their times; frames are whole with
  ``--snap-frames``; ``--warp animation --lead`` moves a whole rig with one warp; a channel
  that shared its sampler with the evened translation keeps its own interpolation; an input
  accessor shared with a channel left alone is never rewritten.

Files are read back with the independent decoder (``support.gltf_decode``), never retime.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES, CESIUM_GLB, MADE
from support import gltf_decode as dec
from support import node_tools
from support.cli import ERROR_PREFIX, assert_no_traceback, error_lines, retime
from support.gltf_builder import Builder, glb_bytes
from support.reduce_play import hermite_bake, quaternion_about, rotation_angle_deg

import retime as api
from retime.errors import UsageError
from retime.report.curves import Curve, hermite_coeffs
from retime.report.model import measure

needs_node = pytest.mark.skipif(
    not node_tools.node_available(), reason="node is not installed (needed for three.js)"
)

GENERATOR = "retime tests/test_even.py"
PAPER_UNEVEN = MADE / "paper_uneven.gltf"


def cv_of(ch: dec.Channel) -> float:
    """The report's speed CV of a decoded channel as the file plays it (LINEAR or cubic)."""
    t = ch.times.astype(np.float64)
    v = ch.values.astype(np.float64)
    if ch.interpolation == dec.CUBIC:
        a, b = ch.in_tangents.astype(np.float64), ch.out_tangents.astype(np.float64)
    else:
        chord = np.diff(v, axis=0) / np.diff(t)[:, None]
        a = np.concatenate([chord[:1], chord])
        b = np.concatenate([chord, chord[-1:]])
    return measure(Curve("c", "c", "file", t, v, hermite_coeffs(t, v, a, b))).values["speed_cv"]


def only(path: Path, prop: str = "translation") -> dec.Channel:
    (ch,) = [c for c in dec.channels(dec.load(path)).values() if c.path == prop]
    return ch


def write_glb(path: Path, nodes: list[str], channels: list[tuple[int, str, str, list, list]]):
    """A GLB with the named nodes and one sampler per channel ``(node, path, interpolation,
    times, values)``, all in one animation."""
    b = Builder()
    samplers = []
    chans = []
    for i, (node, prop, interp, times, values) in enumerate(channels):
        samplers.append(
            {
                "input": b.times(times),
                "output": b.add(np.asarray(values, "<f4")),
                "interpolation": interp,
            }
        )
        chans.append({"sampler": i, "target": {"node": node, "path": prop}})
    body = {
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": [{"name": n} for n in nodes],
        "animations": [{"name": "Take", "samplers": samplers, "channels": chans}],
    }
    path.write_bytes(glb_bytes(b.document(body, GENERATOR), b.binary()))
    return path


# ---- the paper's uneven keys -------------------------------------------------------------------


@needs_node
def test_paper_uneven_becomes_even_and_plays_as_its_curve(tmp_path: Path) -> None:
    out = tmp_path / "even.gltf"
    result = api.even_file(PAPER_UNEVEN, out)
    (track,) = result.tracks
    assert track.changed
    before, after = only(PAPER_UNEVEN), only(out)
    assert 0.85 < cv_of(before) < 0.95
    assert cv_of(after) <= 0.1
    assert track.outcome["speed_cv_after"] == pytest.approx(cv_of(after), abs=1e-3)
    assert 0.85 < track.outcome["speed_cv_tangents"] < 0.95
    # the same path: every value, in order; the same start and end
    assert np.array_equal(after.values, before.values)
    assert after.times[0] == before.times[0] and after.times[-1] == before.times[-1]
    assert (np.diff(after.times) > 0).all()
    assert not np.array_equal(after.times, before.times)
    assert after.interpolation == dec.CUBIC
    # three.js plays eq. 8 of the new keys (the glTF Hermite of the stored slopes)
    t = after.times.astype(np.float64)
    at = np.sort(
        np.concatenate([t, (t[:-1, None] + np.diff(t)[:, None] * [0.25, 0.5, 0.75]).ravel()])
    )
    played = node_tools.three_sample(out, at.tolist())["clips"][0]["tracks"][0]["values"]
    expected = hermite_bake(
        t,
        after.values.astype(np.float64),
        after.in_tangents.astype(np.float64),
        after.out_tangents.astype(np.float64),
        at,
    )
    assert np.abs(np.asarray(played) - expected).max() < 1e-5
    assert node_tools.validator_codes(out, node_tools.WARNING) == set()


def test_evening_an_even_file_changes_nothing(tmp_path: Path) -> None:
    once = tmp_path / "once.glb"
    api.even_file(PAPER_UNEVEN, once)
    again = api.even_file(once, tmp_path / "twice.glb")
    (track,) = again.tracks
    assert not track.changed and track.unchanged and track.reason == "unchanged: already even"
    assert track.outcome["speed_cv_after"] <= 0.1


# ---- a camera: translation and rotation keys at other times ------------------------------------


CAMERA_PATH = [[0, 0, 0], [1, 0, 0.2], [2, 0.5, 0.4], [2.5, 1.5, 0.4], [2.4, 3, 0.2], [1, 4, 0]]
CAMERA_TIMES = [0.0, 0.5, 0.8, 2.5, 3.0, 4.0]
TURN_TIMES = [0.0, 1.3, 2.1, 3.7]  # the rotation's own keys
TURN_DEGREES = np.array([0.0, 70.0, 160.0, 250.0])


def camera(path: Path) -> Path:
    quats = quaternion_about(np.array([0.2, 1.0, 0.1]), TURN_DEGREES)
    return write_glb(
        path,
        ["Camera"],
        [
            (0, "translation", "LINEAR", CAMERA_TIMES, CAMERA_PATH),
            (0, "rotation", "LINEAR", TURN_TIMES, quats),
        ],
    )


@needs_node
def test_the_camera_keeps_its_orientation_at_each_point_of_the_path(tmp_path: Path) -> None:
    src = camera(tmp_path / "camera.glb")
    out = tmp_path / "camera_even.glb"
    result = api.even_file(src, out)
    assert [t.changed for t in result.tracks] == [True, True]
    old, new = only(src).times.astype(np.float64), only(out).times.astype(np.float64)
    rotation = only(out, "rotation")
    assert rotation.interpolation == "LINEAR"
    assert rotation.keys > len(TURN_TIMES)  # keys added where the warp bends inside a segment
    s = np.linspace(0.0, 4.0, 161)
    w = np.interp(s, old, new)  # the warp, from the files alone
    before = node_tools.three_sample(src, s.tolist(), paths={"rotation"})
    after = node_tools.three_sample(out, w.tolist(), paths={"rotation"})
    q0 = np.asarray(before["clips"][0]["tracks"][0]["values"])
    q1 = np.asarray(after["clips"][0]["tracks"][0]["values"])
    q1 = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0, -q1, q1)
    assert np.abs(q1 - q0).max() < 1e-6
    # without the warp (the original rotation keys at the new times) it would be far off
    q_stale = node_tools.three_sample(src, w.tolist(), paths={"rotation"})
    stale = np.asarray(q_stale["clips"][0]["tracks"][0]["values"])
    assert np.abs(np.abs(np.sum(q0 * stale, axis=1)) - 1).max() > 1e-3
    assert node_tools.validator_codes(out, node_tools.WARNING) == set()


# ---- a path that turns 150 degrees -------------------------------------------------------------


def turning_path(path: Path) -> Path:
    a = np.radians(150)
    back = np.array([np.cos(a), np.sin(a), 0.0])
    points = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]
    points += [list(np.array([3.0, 0, 0]) + k * back) for k in (1, 2, 3)]
    return write_glb(
        path, ["Car"], [(0, "translation", "LINEAR", [0, 1, 1.5, 4, 5, 5.5, 8], points)]
    )


def test_a_sharp_turn_improves_and_says_why_it_cannot_be_even(tmp_path: Path) -> None:
    src = turning_path(tmp_path / "turn.glb")
    out = tmp_path / "turn_even.glb"
    (track,) = api.even_file(src, out).tracks
    o = track.outcome
    assert cv_of(only(out)) <= 0.75 * cv_of(only(src))
    assert o["speed_cv_after"] <= 0.75 * o["speed_cv_before"]
    assert o["speed_cv_after"] > 0.1
    assert o["turn_deg"] == pytest.approx(150, abs=1e-3) and o["turn_key"] == 3
    assert "turns 150°" in o["limit"] and "slow down" in o["limit"]

    proc = retime("even", src, "-o", tmp_path / "dry.glb", "--dry-run", "-v")
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "Car translation" in x)
    assert "cannot be even" in line and "150°" in line and "speed CV" in line
    assert not (tmp_path / "dry.glb").exists()

    proc = retime("even", src, "-o", tmp_path / "real.glb")  # said without -v too
    (line,) = proc.stdout.splitlines()
    assert "1 cannot be even (why: --dry-run -v)" in line

    proc = retime("even", src, "-o", tmp_path / "json.glb", "--json")
    doc = json.loads(proc.stdout)
    (changed,) = doc["files"][0]["changed"]
    assert "turns 150°" in changed["outcome"]["limit"]
    assert changed["outcome"]["turn_deg"] == pytest.approx(150, abs=1e-3)

    proc = retime("inspect", src)
    assert "cannot be even" in proc.stdout and "150°" in proc.stdout


# ---- options -----------------------------------------------------------------------------------


def test_held_keys_keep_their_times(tmp_path: Path) -> None:
    out = tmp_path / "held.glb"
    api.even_file(PAPER_UNEVEN, out, hold=[2])
    before, after = only(PAPER_UNEVEN).times, only(out).times
    assert after[2] == before[2] == 15
    assert not np.array_equal(after, before)


def test_snap_frames_puts_keys_on_frames_and_reports_the_cost(tmp_path: Path) -> None:
    out = tmp_path / "snapped.glb"
    (track,) = api.even_file(PAPER_UNEVEN, out, snap_frames=True, fps=2).tracks
    frames = only(out).times.astype(np.float64) * 2
    assert np.array_equal(frames, np.round(frames))
    o = track.outcome
    assert o["speed_cv_unsnapped"] == pytest.approx(0.0627, abs=1e-3)
    assert o["speed_cv_unsnapped"] <= o["speed_cv_after"] <= 0.1


def test_one_warp_for_a_rig(tmp_path: Path) -> None:
    """``--warp animation --lead Root``: the arm's rotation and the prop's translation (its own
    keys, not evened) move with the root's warp."""
    quats = quaternion_about(np.array([0, 0, 1.0]), np.array([0.0, 90, 180]))
    src = write_glb(
        tmp_path / "rig.glb",
        ["Root", "Arm", "Prop"],
        [
            (0, "translation", "LINEAR", CAMERA_TIMES, CAMERA_PATH),
            (1, "rotation", "LINEAR", [0, 2, 4], quats),
            (2, "translation", "LINEAR", [0, 1, 4], [[0, 0, 0], [0, 5, 0], [0, 6, 0]]),
        ],
    )
    out = tmp_path / "rig_even.glb"
    result = api.even_file(src, out, warp="animation", lead="Root")
    assert [t.changed for t in result.tracks] == [True, True, True]
    assert [t.outcome.get("warped_by") for t in result.tracks[1:]] == ["Root translation"] * 2
    chans = {c.node: c for c in dec.channels(dec.load(out)).values()}
    w = chans[0].times.astype(np.float64)
    old = np.asarray(CAMERA_TIMES, np.float32).astype(np.float64)
    assert chans[2].interpolation == "LINEAR"
    assert chans[2].times == pytest.approx(
        np.unique(np.interp(np.r_[[0, 1, 4], old[1:-1]], old, w)), abs=1e-6
    )
    # per node instead, the arm and the prop have no evened translation of their own to follow
    per_node = api.even_file(src, tmp_path / "nodes.glb")
    assert [t.changed for t in per_node.tracks] == [True, False, True]

    proc = retime("even", src, "-o", tmp_path / "x.glb", "--warp", "animation")
    assert proc.returncode == 2
    (line,) = error_lines(proc.stderr)
    assert "--lead" in line
    proc = retime("even", src, "-o", tmp_path / "x.glb", "--warp", "animation", "--lead", "Nope")
    assert proc.returncode == 1
    (line,) = error_lines(proc.stderr)
    assert "'Nope'" in line and "--lead" in line
    assert_no_traceback(proc)


def test_a_channel_sharing_the_evened_sampler_keeps_its_interpolation(tmp_path: Path) -> None:
    """Translation and scale read one sampler: the translation is evened (cubic), the scale
    is warped (LINEAR at the new times); each gets its own sampler, and both play."""
    uneven = only(PAPER_UNEVEN)
    keys = (uneven.times.tolist(), uneven.values.tolist())
    src = write_glb(tmp_path / "shared.glb", ["N"], [(0, "translation", "LINEAR", *keys)])
    doc = dec.raw_json(src)
    doc["animations"][0]["channels"].append({"sampler": 0, "target": {"node": 0, "path": "scale"}})
    binary = dict(dec.glb_chunks(src.read_bytes()))[dec.GLB_BIN]
    src.write_bytes(glb_bytes(doc, binary))
    out = tmp_path / "shared_even.glb"
    api.even_file(src, out)
    move, scale = only(out), only(out, "scale")
    assert move.interpolation == dec.CUBIC and scale.interpolation == "LINEAR"
    assert np.array_equal(scale.times, move.times)
    assert np.array_equal(scale.values, only(src, "scale").values)


def test_shared_input_accessors_are_never_rewritten(tmp_path: Path) -> None:
    """every_channel.gltf: one input accessor for most samplers; the STEP channel left alone
    keeps the original times and data."""
    src = MADE / "every_channel.gltf"
    out = tmp_path / "every.gltf"
    api.even_file(src, out)
    before, after = dec.channels(dec.load(src)), dec.channels(dec.load(out))
    step = next(k for k, c in before.items() if c.interpolation == "STEP")
    assert np.array_equal(after[step].times, before[step].times)
    assert np.array_equal(after[step].raw, before[step].raw)


def test_bad_options_are_one_error_line(tmp_path: Path) -> None:
    for args, flag in ((["--hold", "two"], "--hold"), (["--fps", "0"], "--fps")):
        proc = retime("even", PAPER_UNEVEN, "-o", tmp_path / "x.gltf", *args)
        assert proc.returncode == 2, proc.stderr
        (line,) = error_lines(proc.stderr)
        assert line.startswith(ERROR_PREFIX) and flag in line


def test_a_held_key_beyond_every_key_is_a_usage_error(tmp_path: Path) -> None:
    """``--hold 99`` on a file of 6 keys: exit 2, one line naming the option and the range,
    nothing written; the API raises the same :class:`retime.UsageError`, naming ``hold``."""
    out = tmp_path / "x.gltf"
    proc = retime("even", PAPER_UNEVEN, "-o", out, "--hold", "99")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert line.startswith(ERROR_PREFIX)
    assert "--hold takes key numbers 0..5" in line and "got 99" in line
    assert "paper_uneven.gltf" in line and not out.exists()
    with pytest.raises(UsageError, match=r"^hold takes key numbers 0\.\.5 .*got 99$"):
        api.even_file(PAPER_UNEVEN, out, hold=[99])
    assert not out.exists()


def test_a_held_key_beyond_a_shorter_track_leaves_that_one_alone(tmp_path: Path) -> None:
    """Where one translation has the key and another has not, the short one is left alone
    with the reason, and the run succeeds."""
    points = only(PAPER_UNEVEN).values.tolist()
    src = write_glb(
        tmp_path / "two.glb",
        ["Long", "Short"],
        [
            (0, "translation", "LINEAR", [0, 10, 15, 40, 45, 60], points),
            (1, "translation", "LINEAR", [0, 10, 15, 40], points[:4]),
        ],
    )
    proc = retime("even", src, "-o", tmp_path / "out.glb", "--hold", "4", "--dry-run", "-v")
    assert proc.returncode == 0, proc.stderr
    assert "--hold names key 4, but the track has keys 0..3" in proc.stdout


def test_the_limit_names_options_as_each_front_end_does(tmp_path: Path) -> None:
    """A held key that keeps the speed uneven: the outcome's ``limit`` says ``hold`` in the
    API (attribute, mapping and JSON form) and ``--hold`` in the command line's JSON, never
    the placeholder."""
    out = tmp_path / "held.gltf"
    (track,) = api.even_file(PAPER_UNEVEN, out, hold=[4]).tracks
    texts = [track.outcome.limit, track.outcome["limit"], track.to_json()["outcome"]["limit"]]
    for text in texts:
        assert "held keys keep their times (hold)" in text and "{opt:" not in text
    proc = retime("even", PAPER_UNEVEN, "-o", tmp_path / "cli.gltf", "--hold", "4", "--json")
    assert proc.returncode == 0, proc.stderr
    assert "{opt:" not in proc.stdout
    (changed,) = json.loads(proc.stdout)["files"][0]["changed"]
    assert "held keys keep their times (--hold)" in changed["outcome"]["limit"]


@pytest.mark.parametrize("name", ["object_sparse.glb", "object_sampled.glb", "camera_sampled.glb"])
def test_a_second_run_counts_its_unchanged_tracks(tmp_path: Path, name: str) -> None:
    """Evening an evened file again changes nothing, and its line says how many tracks are
    unchanged (as smooth and reduce say it): none is left alone for it. A dense export read
    back has times rounded to float32: it is already even too, not "no gain"."""
    once = tmp_path / "once.glb"
    assert retime("even", BLENDER_FIXTURES / name, "-o", once).returncode == 0
    again = api.even_file(once, tmp_path / "twice.glb", dry_run=True)
    assert again.changed == 0 and again.skipped == 0 and again.unchanged == len(again.tracks)
    proc = retime("even", once, "-o", tmp_path / "twice.glb", "--dry-run")
    (line,) = proc.stdout.splitlines()
    assert f"would even 0 tracks, {len(again.tracks)} unchanged, left 0 alone" in line


def test_a_skinned_character_moves_every_joint_with_its_own_warp(tmp_path: Path) -> None:
    """CesiumMan: each joint's rotation and scale keys move through the warp of that joint's
    translation, and the output validates as the input does."""
    out = tmp_path / "cesium.glb"
    result = api.even_file(CESIUM_GLB, out)
    assert sum(t.changed for t in result.tracks) > 40
    before, after = dec.channels(dec.load(CESIUM_GLB)), dec.channels(dec.load(out))
    moves = {c.node: k for k, c in before.items() if c.path == "translation"}
    checked = 0
    for key, ch in before.items():
        if ch.path == "translation" or ch.interpolation == "STEP":
            continue
        lead = moves[ch.node]
        old, new = before[lead].times.astype(np.float64), after[lead].times.astype(np.float64)
        if np.array_equal(old, new):
            continue  # that joint's translation is left alone, and so is the rest of it
        expected = np.interp(ch.times.astype(np.float64), old, new)
        assert after[key].times == pytest.approx(expected, abs=2e-6)
        assert np.array_equal(after[key].raw, ch.raw)  # same keys: the warp bends only there
        checked += 1
    assert checked > 30
    if node_tools.node_available():
        assert node_tools.validator_codes(out, node_tools.WARNING) == node_tools.validator_codes(
            CESIUM_GLB, node_tools.WARNING
        )


def test_inspect_forecasts_even(tmp_path: Path) -> None:
    """inspect's JSON has an ``even`` entry per track: the lead's speed before and after, a
    follower ``warped``, the reason for a track left alone."""
    src = camera(tmp_path / "camera.glb")
    proc = retime("inspect", src, "--json")
    assert proc.returncode == 0, proc.stderr
    (file,) = json.loads(proc.stdout)["files"]
    lead, follower = file["even"]
    assert lead["changes"] and lead["speed_cv_after"] <= 0.1 < lead["speed_cv_before"]
    assert follower["changes"] and follower["warped_by"] == "Camera translation"
    table = retime("inspect", src).stdout
    assert "even: speed CV" in table and "warped" in table
    # even with the API, in one process, as the command line says
    result = api.inspect_file(src)
    assert result.tracks[0].forecasts["even"]["speed_cv_after"] == pytest.approx(
        lead["speed_cv_after"]
    )


@needs_node
def test_a_cubic_rotation_stays_valid_and_says_how_close_it_is(tmp_path: Path) -> None:
    """A CUBICSPLINE rotation keyed at other times: its added keys are unit quaternions (the
    validator's rule), which a normalised cubic cannot split exactly: keys are added until it
    is within ``--angle-tolerance``; the outcome's ``max_error`` is what three.js shows."""
    turn_times = np.array([0, 0.6, 1.3, 1.9, 2.1, 2.9, 3.7])
    quats = quaternion_about(np.array([0.2, 1, 0.1]), np.array([0.0, 30, 70, 110, 160, 200, 250]))
    ins, outs = hermite_slopes_of(turn_times, quats)
    cubic = np.stack([ins, quats, outs], 1).reshape(-1, 4)
    src = write_glb(
        tmp_path / "cubic.glb",
        ["Camera"],
        [
            (0, "translation", "LINEAR", CAMERA_TIMES, CAMERA_PATH),
            (0, "rotation", "CUBICSPLINE", turn_times, cubic),
        ],
    )
    out = tmp_path / "cubic_even.glb"
    moved = api.even_file(src, out).tracks[1]
    assert moved.changed and 0 < moved.outcome["max_error"] <= moved.outcome["tolerance"] == 0.05
    assert node_tools.validator_codes(out, node_tools.WARNING) == set()
    old, new = only(src).times.astype(np.float64), only(out).times.astype(np.float64)
    s = np.linspace(0.0, 4.0, 401)
    seen = rotation_angle_deg(rotations(src, s), rotations(out, np.interp(s, old, new)))
    assert seen.max() <= moved.outcome["max_error"] * 1.05 + 1e-4


def rotations(path: Path, times: np.ndarray) -> np.ndarray:
    """The rotation three.js plays at ``times`` (the file's only rotation channel)."""
    sample = node_tools.three_sample(path, times.tolist(), paths={"rotation"})
    return np.asarray(sample["clips"][0]["tracks"][0]["values"])


def hermite_slopes_of(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Catmull-Rom slopes per unit of time, written out: ``(P_{i+1} - P_{i-1}) / 2`` per
    segment, divided by the interval on each side; zero at the ends."""
    tangent = np.zeros_like(values)
    tangent[1:-1] = (values[2:] - values[:-2]) / 2
    dt = np.diff(times)[:, None]
    ins, outs = np.zeros_like(values), np.zeros_like(values)
    ins[1:] = tangent[1:] / dt
    outs[:-1] = tangent[:-1] / dt
    return ins, outs


# ---- key spacing -------------------------------------------------------------------------------


def dense_with_a_pause(path: Path) -> Path:
    """A cube keyed at every frame of 24 fps for 61 frames that rests for 7 frames (the same
    value at frames 25..32), with an uneven speed elsewhere: evened, the pause shrinks to a
    trace, which left its keys 0.01 frame apart (Blender's importer merged them: 61 -> 58)."""
    frames = np.arange(61.0)
    u = np.where(frames < 25, frames / 25 * 0.4, 0.4 + np.maximum(frames - 32, 0) / 28 * 0.6)
    u = u**1.5
    points = np.stack([2 * np.cos(3 * u), 1.5 * u, 2 * np.sin(3 * u)], axis=1)
    return write_glb(path, ["Cube"], [(0, "translation", "LINEAR", frames / 24, points)])


#: The documented minimum key spacing (docs/even.md), in frames: written out, so that the
#: tests run on code without :data:`retime.operations.even.MIN_KEY_SPACING`.
MIN_KEY_SPACING = 0.1


def closest(times: np.ndarray) -> float:
    return float(np.diff(np.asarray(times, dtype=np.float64)).min())


@pytest.mark.parametrize(
    "name", ["object_sampled.glb", "camera_sampled.glb", "armature_sampled.glb", "pause"]
)
def test_no_two_gltf_keys_are_closer_than_a_tenth_of_a_frame(tmp_path: Path, name: str) -> None:
    """Blender's exports sampled at every frame (24 fps), and one with a pause: every channel
    of the output (the evened translation and what moved with it) keeps its keys at least
    :data:`MIN_KEY_SPACING` of a frame apart, a frame being the lead's mean key interval
    (glTF has no frame rate). The float32 times may round the spacing by an ulp."""
    src = dense_with_a_pause(tmp_path / "pause.glb") if name == "pause" else BLENDER_FIXTURES / name
    out = tmp_path / "even.glb"
    result = api.even_file(src, out)
    assert result.changed
    checked = 0
    for ch in dec.channels(dec.load(out)).values():
        if ch.times.size < 2:
            continue
        ulp = 2 * float(np.spacing(ch.times.max()))
        assert closest(ch.times) >= MIN_KEY_SPACING / 24 - ulp, (ch.node, ch.path)
        checked += 1
    assert checked >= 2 if name != "pause" else checked == 1


def test_an_evened_pause_keeps_its_keys_apart_and_says_it_stops(tmp_path: Path) -> None:
    """The pause lasts a tenth of a frame per segment at least: the curve rests there, so the
    speed cannot be even, and the outcome says why. Its keys and values all stay."""
    src = dense_with_a_pause(tmp_path / "pause.glb")
    (track,) = api.even_file(src, tmp_path / "even.glb").tracks
    times = np.asarray(track.outcome["times_after"])
    assert closest(times) == pytest.approx(MIN_KEY_SPACING / 24, rel=1e-6)
    assert track.outcome["speed_cv_after"] < 0.25 * track.outcome["speed_cv_before"]
    assert "it stops between keys 25 and 26" in track.outcome["limit"]
    assert np.array_equal(only(tmp_path / "even.glb").values, only(src).values)


def usd_with_a_pause(path: Path) -> Path:
    """:func:`dense_with_a_pause` as a USD stage: a translate op sampled at every time code
    (24 per second, one per frame), frames 0..60."""
    pxr = pytest.importorskip("pxr")
    stage = pxr.Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(60)
    op = pxr.UsdGeom.Xform.Define(stage, "/Cube").AddTranslateOp()
    frames = np.arange(61.0)
    u = np.where(frames < 25, frames / 25 * 0.4, 0.4 + np.maximum(frames - 32, 0) / 28 * 0.6)
    u = u**1.5
    points = np.stack([2 * np.cos(3 * u), 1.5 * u, 2 * np.sin(3 * u)], axis=1)
    for f, x in zip(frames, points, strict=True):
        op.Set(pxr.Gf.Vec3d(*x), float(f))
    stage.Save()
    return path


def usd_keys(path: Path) -> dict[str, np.ndarray]:
    """Every animated attribute's key times, read with pxr: a spline's knots; of time samples,
    those off the frame grid (the new key times a bake adds to its samples at every frame)
    with the first and last."""
    pxr = pytest.importorskip("pxr")
    stage = pxr.Usd.Stage.Open(str(path))
    frame = stage.GetTimeCodesPerSecond() / stage.GetFramesPerSecond()
    found = {}
    for prim in stage.Traverse():
        for attr in prim.GetAttributes():
            if attr.HasSpline():
                knots = attr.GetSpline().GetKnots().values()
                times = np.array([k.GetTime() for k in knots]) / frame
            else:
                times = np.asarray(attr.GetTimeSamples(), dtype=np.float64) / frame
                off = np.abs(times - np.round(times)) > 1e-9
                off[[0, -1] if times.size else []] = True
                times = times[off]
            if times.size > 1:
                found[str(attr.GetPath())] = times
    return found


@pytest.mark.parametrize("usd_output", ["samples", "spline"])
@pytest.mark.parametrize("name", ["object.usda", "camera.usda", "pause"])
def test_no_two_usd_keys_are_closer_than_a_tenth_of_a_frame(
    tmp_path: Path, name: str, usd_output: str
) -> None:
    """Blender's USD exports sampled at every frame, and a stage with a pause: the keys of
    every animated attribute of the output (:func:`usd_keys`, in frames) are a tenth of the
    stage's frame apart at least. A bake also keeps its sample at every frame, exact there,
    which may lie closer to a key: a USD reader plays samples as they are."""
    src = usd_with_a_pause(tmp_path / "pause.usda") if name == "pause" else BLENDER_FIXTURES / name
    out = tmp_path / "even.usda"
    assert api.even_file(src, out, usd_output=usd_output).changed
    keys = usd_keys(out)
    assert keys
    for attr, times in keys.items():
        assert closest(times) >= MIN_KEY_SPACING * (1 - 1e-9), attr
