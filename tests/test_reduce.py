"""``retime reduce`` from Python: the guarantee proved by real clients.

* three.js (``tests/node/sample.mjs``) plays every reduced output within the tolerance of the
  input at every original key time (and, for cubic inputs, between keys): the Blender
  sampled exports, CesiumMan, Fox, AnimatedMorphCube (weights), InterpolationTest, and
  files built here (a frame-aware curve baked at every frame, STEP holds, constants).
* The Khronos validator: no errors and no new warning codes on every reduced output.
* The Blender exports come back to the authored key counts (``fixtures/blender/authored.json``).
* A second run leaves translation, scale, weights and STEP tracks as they are.
* USD: the reduced stages play (``ComputeLocalToWorldTransform``) within tolerance at every
  original time code, ``UsdValidation`` finds no new errors, and a centimetre stage uses a
  tolerance in its own units.
* Sparse inputs are left alone with a reason; STEP holds collapse; a constant is one key.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from conftest import CESIUM_GLB, FIXTURES, FOX_GLB, MODELS
from support import gltf_decode as dec
from support import node_tools
from support import reduce_play as rp

import retime
from retime.hermite import hermite_slopes

pytestmark = pytest.mark.skipif(
    not node_tools.node_available(), reason="node is not installed (needed for three.js)"
)

BLENDER = FIXTURES / "blender"
SCENES = ("object", "camera", "armature")
MORPH_GLB = MODELS / "AnimatedMorphCube" / "glTF-Binary" / "AnimatedMorphCube.glb"
INTERP_GLB = MODELS / "InterpolationTest" / "glTF-Binary" / "InterpolationTest.glb"
GENERATOR = "retime tests/test_reduce.py"

#: Real inputs, by id.
REAL = {
    **{f"{s}_sampled": BLENDER / f"{s}_sampled.glb" for s in SCENES},
    "cesium_man": CESIUM_GLB,
    "fox": FOX_GLB,
    "morph_cube": MORPH_GLB,
    "interpolation_test": INTERP_GLB,
}


# ---- inputs built here ----------------------------------------------------------------------


def build_rule_baked(path: Path) -> Path:
    """The frame-aware curve through 6 keys at uneven frames, baked at every frame (LINEAR),
    with a rotation about a tilted axis baked the same way."""
    key_frames = np.array([1, 11, 16, 41, 46, 61])
    key_times = key_frames / 24.0
    keys = np.array([[1, 1, 0], [2, 1, 0.5], [3, 2, 0.2], [4, 2, 1], [5, 3, 0.4], [6, 3, 0]])
    ins, outs = hermite_slopes(key_times, keys)
    times = rp.frames(1, 61)
    baked = rp.hermite_bake(key_times, keys, ins, outs, times)
    angles = rp.hermite_bake(
        key_times,
        np.array([[0], [40], [90], [200], [210], [250.0]]),
        *hermite_slopes(key_times, np.array([[0], [40], [90], [200], [210], [250.0]])),
        times,
    )[:, 0]
    quats = rp.quaternion_about(np.array([0.3, 1.0, 0.2]), angles)
    return rp.write_glb(
        path,
        [("translation", "LINEAR", times, baked), ("rotation", "LINEAR", times, quats)],
        GENERATOR,
    )


def build_holds(path: Path) -> Path:
    """A STEP translation with held runs, a constant LINEAR scale, a constant LINEAR rotation
    (stored as ``q`` and ``-q`` alternately) and a STEP scale that never changes."""
    times = rp.frames(1, 30)
    runs = np.repeat([[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 0, 3.5]], [7, 9, 1, 13], axis=0)
    q = rp.quaternion_about(np.array([0, 0, 1.0]), np.full(times.size, 30.0))
    q[1::2] *= -1
    return rp.write_glb(
        path,
        [
            ("translation", "STEP", times, runs),
            ("scale", "LINEAR", times, np.tile([1.0, 2.0, 0.5], (times.size, 1))),
            ("rotation", "LINEAR", times, q),
            ("scale", "STEP", times, np.ones((times.size, 3))),
        ],
        GENERATOR,
    )


BUILT = {"rule_baked": build_rule_baked, "holds": build_holds}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every glTF input by id: the real files and the ones built here."""
    folder = tmp_path_factory.mktemp("reduce_inputs")
    built = {name: make(folder / f"{name}.glb") for name, make in BUILT.items()}
    return {**REAL, **built}


@pytest.fixture(scope="module")
def reduced(
    inputs: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, tuple[Path, retime.FileResult]]:
    """Every input reduced with the default options but ``error="local"`` (each channel
    within its own tolerance, which these tests check; the default object-space budget is
    tests/test_reduce_budget.py's): ``(output, result)`` by id."""
    folder = tmp_path_factory.mktemp("reduce_outputs")
    done = {}
    for name, src in inputs.items():
        dst = folder / f"{name}.glb"
        done[name] = (dst, retime.reduce_file(src, dst, error="local"))
    return done


CASES = [*REAL, *BUILT]


# ---- three.js: the guarantee ------------------------------------------------------------------


@pytest.mark.parametrize("name", CASES)
def test_three_plays_every_output_within_tolerance(inputs, reduced, name):
    dst, result = reduced[name]
    played = rp.play(inputs[name], dst)
    assert len(played) == len(dec.channels(dec.load(inputs[name])))
    assert rp.over_tolerance(played) == []
    keys_before = sum(p.keys_before for p in played)
    keys_after = sum(p.keys_after for p in played)
    if name == "interpolation_test":  # five keys per channel: nothing to take away
        assert result.changed == 0 and keys_after == keys_before
    else:
        assert result.changed > 0 and keys_after < keys_before / 2, (keys_before, keys_after)


@pytest.mark.parametrize("name", CASES)
def test_reported_outcome_matches_the_written_file(reduced, name):
    """keys_after and the interpolation in each outcome are what the file holds, and the
    reported worst error is within the tolerance."""
    dst, result = reduced[name]
    written = Counter(
        (ch.path, ch.interpolation, ch.keys) for ch in dec.channels(dec.load(dst)).values()
    )
    claimed = Counter()
    for t in result.tracks:
        if t.changed:
            o = t.outcome
            assert o["max_error"] <= rp.TOLERANCE[t.path] * (1 + rp.SLACK), t
            assert o["bytes_after"] < o["bytes_before"], t
            claimed[(t.path, o["interpolation_after"], o["keys_after"])] += 1
        else:
            assert t.reason, t
    assert claimed - written == Counter()


def test_the_player_check_can_fail(inputs, tmp_path):
    """Reduced at looser tolerances, CesiumMan plays outside the default ones: the three.js
    comparison notices a curve that strays."""
    dst = tmp_path / "loose.glb"
    retime.reduce_file(
        inputs["cesium_man"],
        dst,
        tolerance=1e-2,
        angle_tolerance=2.0,
        scale_tolerance=1e-2,
        error="local",
    )
    bad = rp.over_tolerance(rp.play(inputs["cesium_man"], dst))
    assert {p.path for p in bad} == {"translation", "rotation"}


def test_rule_tangents_within_tolerance(inputs, tmp_path):
    """``tangents="frame-aware"``: every output plays within tolerance and no animation of
    it is larger.

    On these inputs the rule's cubic never beats LINEAR keys at 0.1 mm (a rule's tangents on
    unevenly kept keys are too far from the motion's slopes, so nearly every key stays), so
    what the rule mode writes here is LINEAR; the guarantee holds all the same.
    """
    for name in ("rule_baked", "object_sampled", "camera_sampled", "armature_sampled"):
        dst = tmp_path / f"{name}.glb"
        result = retime.reduce_file(inputs[name], dst, tangents="frame-aware", error="local")
        assert result.failure is None
        played = rp.play(inputs[name], dst)
        assert rp.over_tolerance(played) == [], name
        assert all(p.keys_after <= p.keys_before for p in played), name
        before, after = rp.animation_bytes(inputs[name]), rp.animation_bytes(dst)
        assert all(after[a] <= before[a] for a in before), name


# ---- the Khronos validator ------------------------------------------------------------------


def _codes(report: dict, severity: int) -> Counter:
    return Counter(m["code"] for m in report["issues"]["messages"] if m["severity"] == severity)


def test_validator_no_errors_no_new_warnings(inputs, reduced):
    reports = node_tools.validate_many([*inputs.values(), *(d for d, _ in reduced.values())])
    for name, src in inputs.items():
        before = reports[str(src.resolve())]
        after = reports[str(reduced[name][0].resolve())]
        assert after["issues"]["truncated"] is False
        assert _codes(after, node_tools.ERROR) == Counter(), (name, node_tools.messages(after))
        new = set(_codes(after, node_tools.WARNING)) - set(_codes(before, node_tools.WARNING))
        assert new == set(), (name, node_tools.messages(after, node_tools.WARNING))
        assert after["info"]["animationCount"] == before["info"]["animationCount"]


# ---- the authored key counts of the Blender exports -----------------------------------------


def _authored() -> dict[tuple[str, str, str], int]:
    doc = json.loads((BLENDER / "authored.json").read_text())
    return {
        (c["scene"], c["target"], c["channel"]): c["authored_key_count"]
        for c in doc["channels"]
        if c["exported_keys"].get(f"{c['scene']}_sampled.glb", 0) > 0
    }


def _keys_by_target(path: Path) -> dict[tuple[str, str], tuple[int, str]]:
    g = dec.load(path)
    names = [n.get("name") for n in g.json["nodes"]]
    return {
        (names[ch.node], ch.path): (ch.keys, ch.interpolation) for ch in dec.channels(g).values()
    }


#: Measured on these fixtures at the default tolerance: translation comes back exactly.
TRANSLATION_KEYS = {
    ("object", "Cube"): 6,
    ("camera", "Camera"): 6,
    ("camera", "Target"): 5,
    ("armature", "Root"): 5,
}


def test_blender_authored_key_counts_recovered(reduced, record_property):
    authored = _authored()
    rotation = {}
    seen = set()
    for scene in SCENES:
        counts = _keys_by_target(reduced[f"{scene}_sampled"][0])
        for (s, target, channel), n in authored.items():
            if s != scene:
                continue
            keys, interp = counts[(target, channel)]
            seen.add((s, target, channel))
            if channel in ("translation", "scale"):
                assert keys <= 1.5 * n + 1, (s, target, channel, n, keys)
                if n > 0 and channel == "translation":
                    assert keys == n, (s, target, n, keys)
            elif channel == "rotation":
                rotation[f"{s}/{target}"] = {"authored": n, "reduced": keys, "as": interp}
    assert {(s, t) for s, t, c in seen if c == "translation" and authored[s, t, c]} == set(
        TRANSLATION_KEYS
    )
    for (s, t), n in TRANSLATION_KEYS.items():
        assert authored[s, t, "translation"] == n
    record_property("rotation_keys", json.dumps(rotation))
    print("rotation keys (authored -> reduced):", rotation)
    # Within tolerance (test_three_plays...) and far fewer than the 60-61 baked keys; or, for
    # a rotation too fast for int16 tangents (|slope| > 1 per second), its LINEAR keys as
    # int16, fewer bytes than 20 float cubic keys (tests/test_reduce_int16.py)
    assert all(r["reduced"] <= 20 or r["as"] == "LINEAR" for r in rotation.values()), rotation


# ---- a second run -----------------------------------------------------------------------------


def _track_data(path: Path) -> dict[tuple[int, int], tuple[str, str, bytes, bytes]]:
    return {
        k: (ch.path, ch.interpolation, ch.times.tobytes(), ch.raw.tobytes())
        for k, ch in dec.channels(dec.load(path)).items()
    }


@pytest.mark.parametrize("name", CASES)
def test_second_run_within_tolerance_of_the_first(reduced, tmp_path, name):
    """Reducing a reduced file again is within tolerance of what it reduces (the first
    run's output), as three.js plays it."""
    once, _ = reduced[name]
    twice = tmp_path / "twice.glb"
    retime.reduce_file(once, twice, error="local")
    assert rp.over_tolerance(rp.play(once, twice)) == []


@pytest.mark.parametrize("name", list(REAL))
def test_second_run_leaves_vector_and_step_tracks_alone(reduced, tmp_path, name):
    """On the real files, a second run reports every translation, scale, weights and STEP
    track unchanged and its data stays byte for byte what the first run wrote."""
    once, _ = reduced[name]
    twice = tmp_path / "twice.glb"
    result = retime.reduce_file(once, twice)
    first, second = _track_data(once), _track_data(twice)
    assert first.keys() == second.keys()
    for t in result.tracks:
        if t.path != "rotation" or t.interpolation == "STEP":
            assert not t.changed, t
    for k, data in first.items():
        if data[0] != "rotation" or data[1] == "STEP":
            assert second[k] == data, k


def test_second_run_changes_nothing(reduced, tmp_path):
    changed = {}
    for name in ("object_sampled", "armature_sampled", "cesium_man", "fox", "rule_baked"):
        result = retime.reduce_file(reduced[name][0], tmp_path / f"{name}.glb", error="local")
        changed[name] = [(t.target, t.path) for t in result.tracks if t.changed]
    assert changed == {name: [] for name in changed}


# ---- sparse inputs, holds, constants -----------------------------------------------------------


@pytest.mark.parametrize("scene", SCENES)
def test_sparse_exports_left_alone_with_a_reason(tmp_path, scene):
    src = BLENDER / f"{scene}_sparse.glb"
    dst = tmp_path / "out.glb"
    result = retime.reduce_file(src, dst)
    assert result.tracks and result.changed == 0
    for t in result.tracks:
        assert t.reason, t
    assert _track_data(dst) == _track_data(src)


def test_step_holds_collapse_and_constants_become_one_key(reduced):
    dst, result = reduced["holds"]
    by_node = {ch.node: ch for ch in dec.channels(dec.load(dst)).values()}
    step = by_node[0]
    assert step.interpolation == "STEP"
    # The first key of each of the 4 runs, and the last key (it keeps the duration).
    assert step.keys == 5
    np.testing.assert_array_equal(
        step.values, [[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 0, 3.5], [0, 0, 3.5]]
    )
    assert np.isclose(step.times[[0, 1, 2, 3]], rp.frames(1, 30)[[0, 7, 16, 17]]).all()
    for node in (1, 2, 3):  # the constants
        assert by_node[node].keys == 1, (node, by_node[node].keys)
    assert [t.changed for t in result.tracks] == [True] * 4


# ---- USD ---------------------------------------------------------------------------------------


def _xform_times(stage, path: str) -> list[float]:
    from pxr import UsdGeom

    x = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    return sorted({t for op in x.GetOrderedXformOps() for t in op.GetAttr().GetTimeSamples()})


def _usd_deviation(src: Path, dst: Path) -> dict[str, tuple[float, float, int]]:
    """Per animated xformable prim of ``src``: the worst translation distance and the worst
    change of the matrix' linear part at every original time code, and the time codes."""
    from pxr import Usd, UsdGeom
    from support.usd_support import local_to_world

    a, b = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(dst))
    found = {}
    for prim in a.Traverse():
        if not prim.IsA(UsdGeom.Xformable):
            continue
        path = str(prim.GetPath())
        times = _xform_times(a, path)
        if not times:
            continue
        move, linear = 0.0, 0.0
        for t in times:
            m1, m2 = local_to_world(a, path, t), local_to_world(b, path, t)
            move = max(move, float(np.linalg.norm(m1[3, :3] - m2[3, :3])))
            linear = max(linear, float(np.abs(m1[:3, :3] - m2[:3, :3]).max()))
        found[path] = (move, linear, len(times))
    return found


@pytest.mark.parametrize("scene", ["object", "camera", "object_tos"])
def test_usd_reduced_stage_plays_within_tolerance(tmp_path, scene):
    from pxr import Usd
    from support.usd_support import validation_errors

    src = BLENDER / f"{scene}.usda"
    dst = tmp_path / f"{scene}.usda"
    result = retime.reduce_file(src, dst, usd_output="spline")
    changed = [t for t in result.tracks if t.changed and t.path == "translation"]
    assert changed and all(t.outcome["keys_after"] <= 6 for t in changed), changed
    deviation = _usd_deviation(src, dst)
    assert deviation
    for path, (move, linear, count) in deviation.items():
        assert move <= 1e-4 * (1 + rp.SLACK), (path, move)
        # rotation and scale ops are reduced within 0.05 degrees and their scale tolerance
        # (tests/test_usd_rotate_ops.py measures the angle): a unit matrix moves by less
        assert linear <= 1e-3, (path, linear)
        assert count >= 60
    before = validation_errors(Usd.Stage.Open(str(src)))
    assert validation_errors(Usd.Stage.Open(str(dst))) - before == set()


def _centimetre_stage(path: Path, noise: float) -> Path:
    """A stage in centimetres (metersPerUnit 0.01): a 3-key curve baked at every frame, plus
    deterministic wobble of ``noise`` stage units."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(24)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(49)
    x = UsdGeom.Xform.Define(stage, "/Mover")
    op = x.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    key_t = np.array([1.0, 20.0, 49.0])
    keys = np.array([[0, 0, 0], [150.0, 40, -20], [300, 0, 10]])
    frames = np.arange(1, 50, dtype=np.float64)
    ins, outs = hermite_slopes(key_t, keys)
    baked = rp.hermite_bake(key_t, keys, ins, outs, frames)
    baked[:, 0] += noise * np.sin(frames * 2.3)
    for f, v in zip(frames, baked, strict=True):
        op.Set(Gf.Vec3d(*map(float, v)), Usd.TimeCode(f))
    stage.GetRootLayer().Save()
    assert Sdf.Layer.FindOrOpen(str(path))
    return path


def test_usd_centimetre_stage_uses_tolerance_in_stage_units(tmp_path):
    """metersPerUnit 0.01: the 0.1 mm tolerance is 0.01 stage units. A wobble of 0.004 units
    (0.04 mm) is inside it, so the baked curve comes back to a few keys; a tolerance of
    1e-4 stage units (what no conversion would give) keeps every frame."""
    src = _centimetre_stage(tmp_path / "cm.usda", noise=0.004)
    dst = tmp_path / "cm_reduced.usda"
    result = retime.reduce_file(src, dst, usd_output="spline")
    (track,) = [t for t in result.tracks if t.changed]
    assert track.outcome["keys_after"] <= 12, track.outcome
    assert track.outcome["max_error"] <= 1e-4 * (1 + rp.SLACK)  # reported in metres
    ((move, _, count),) = _usd_deviation(src, dst).values()
    assert count == 49
    assert 1e-4 < move <= 0.01 * (1 + rp.SLACK), move  # stage units
    # 1e-6 m is 1e-4 stage units, below the wobble: every frame stays a key.
    strict = retime.reduce_file(src, tmp_path / "strict.usda", tolerance=1e-6, usd_output="spline")
    assert [t.outcome["keys_after"] for t in strict.tracks] == [49]
