"""What shares one clock under ``even``: a skinned rig's joints, a scene's animations, and the
animated USD properties that are no xform ops.

Every check reads the output independently (pygltflib via ``support.gltf_decode``, three.js,
pxr), never through retime's reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURES
from pxr import Gf, Usd, UsdGeom
from support import gltf_decode as dec
from support import gltf_factory
from support.cli import retime as cli
from support.node_tools import find_tracks, three_sample

import retime

CESIUM_MAN = FIXTURES / "gltf-sample-assets/Models/CesiumMan/glTF-Binary/CesiumMan.glb"
CAMERA = FIXTURES / "blender/camera_sparse.glb"


def _node_names(g: dec.Gltf) -> list[str]:
    return [n.name for n in g.doc.nodes]


def _lead_warp(before: dict, after: dict, names: list[str], lead: str):
    """W, the piecewise linear map from the lead translation's old key times to its new ones."""
    (key,) = [k for k, c in before.items() if names[c.node] == lead and c.path == "translation"]
    old, new = before[key].times.astype(np.float64), after[key].times.astype(np.float64)
    return lambda s: np.interp(s, old, new)


def test_a_skinned_rig_is_evened_on_one_clock_by_default(tmp_path: Path) -> None:
    """CesiumMan's 19 joints are one body: one warp, led by the skin's top joint, moves every
    joint's channels, so every joint's old key time goes to the same new time (within 1e-6 s,
    float32 seconds of a 2 s clip). Each joint on its own clock (``--warp joint``) does not."""
    out, apart = tmp_path / "rig.glb", tmp_path / "joints.glb"
    result = retime.even_file(CESIUM_MAN, out)
    evened = [t for t in result.tracks if t.changed and "times_after" in (t.outcome or {})]
    assert [(t.target, t.path) for t in evened] == [("Skeleton_torso_joint_1", "translation")]
    assert {t.outcome["warped_by"] for t in result.tracks if t.changed and t not in evened} == {
        "Skeleton_torso_joint_1 translation"
    }
    before = dec.channels(dec.load(CESIUM_MAN))
    names = _node_names(dec.load(CESIUM_MAN))
    worst = {}
    for path in (out, apart):
        if path == apart:
            retime.even_file(CESIUM_MAN, apart, warp="joint")
        after = dec.channels(dec.load(path))
        warp = _lead_warp(before, after, names, "Skeleton_torso_joint_1")
        gaps = []
        for key, old in before.items():
            moved = warp(old.times.astype(np.float64))
            new = after[key].times.astype(np.float64)
            # each old key lands on a key of the output (the warp may add keys at its bends)
            gaps.append(np.abs(new[None, :] - moved[:, None]).min(axis=1).max())
        worst[path] = float(max(gaps))
    assert worst[out] <= 1e-6
    assert worst[apart] > 0.05  # per joint, the clocks drift apart by tenths of a second


def test_the_rig_lead_is_its_topmost_joint_that_can_be_evened(tmp_path: Path) -> None:
    """A skin whose top joint has a single translation key (nothing to even) is led by the
    joint below it that moves."""
    doc = gltf_factory.load_base()
    times = [0.0, 0.1, 0.5, 0.6, 1.0]
    path = [[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0], [4, 0, 0]]
    gltf_factory.add_channels(
        doc,
        [
            dict(node="Root", path="translation", times=[0.0], values=[[0, 0, 0]]),
            dict(node="Hip", path="translation", times=times, values=path),
            dict(node="Knee", path="rotation", times=times, values=[[0, 0, 0, 1]] * 5),
        ],
    )
    names = [n.get("name") for n in doc["nodes"]]
    root, hip, knee = (names.index(n) for n in ("Root", "Hip", "Knee"))
    doc["scenes"][0]["nodes"] = [i for i in doc["scenes"][0]["nodes"] if i not in (hip, knee)]
    doc["nodes"][root]["children"] = [hip]
    doc["nodes"][hip]["children"] = [knee]
    doc["skins"] = [{"joints": [knee, hip, root]}]
    src = gltf_factory.write(doc, tmp_path / "rig.gltf")
    result = retime.even_file(src, tmp_path / "out.gltf")
    by = {(t.target, t.path): t for t in result.tracks}
    assert "times_after" in by["Hip", "translation"].outcome
    assert by["Knee", "rotation"].outcome["warped_by"] == "Hip translation"
    # the mover of the base file is no joint: on its own clock, as before
    assert (
        by["Mover", "translation"].changed and "times_after" in by["Mover", "translation"].outcome
    )


@pytest.mark.parametrize(
    "skins",
    [
        [{"joints": [0, 1]}],  # a joint twice its own ancestor, through a cycle of children
        [{"joints": "all"}, {"joints": [True, -1, 99, 0.5]}, 7],  # not what the spec says
    ],
)
def test_hostile_skins_are_read_without_a_rig(tmp_path: Path, skins) -> None:
    """Skins and children that are not what the spec says never hang the reader or refuse
    the file: a rig is an extra, and nothing that is no valid joint gets one."""
    doc = gltf_factory.load_base()
    gltf_factory.add_channels(
        doc,
        [dict(node="Other", path="translation", times=[0, 1, 2], values=[[0, 0, 0]] * 3)],
    )
    doc["nodes"][0]["children"] = [1]
    doc["nodes"][1]["children"] = [0]  # a cycle: the spec forbids it, a hostile file has it
    doc["skins"] = skins
    src = gltf_factory.write(doc, tmp_path / "hostile.gltf")
    run = cli("even", str(src), "-o", str(tmp_path / "out.gltf"))  # 120 s at most
    assert run.returncode == 0, run.stderr
    result = retime.even_file(src, tmp_path / "again.gltf")
    by = {t.target: t for t in result.tracks}
    assert by.keys() == {"Mover", "Other"}
    # one rig only where the skin lists both as valid joints (Other, which does not move,
    # cannot lead it: the mover does), else each on its own clock
    rigged = skins == [{"joints": [0, 1]}]
    assert "times_after" in by["Mover"].outcome
    assert (by["Other"].outcome or {}).get("warped_by") == ("Mover translation" if rigged else None)
    if not rigged:
        assert by["Other"].reason == "it does not move: there is no speed to even"


def test_one_clock_spans_the_animations_of_a_scene(tmp_path: Path) -> None:
    """Blender writes one animation per object: with ``--warp scene --lead Camera`` the
    target (in another animation) follows the camera's warp, and plays at W(s) what it played
    at s, within 1e-4 m at 1,000+ times in three.js. ``--warp animation`` cannot reach it."""
    out = tmp_path / "scene.glb"
    run = cli("even", str(CAMERA), "-o", str(out), "--warp", "scene", "--lead", "Camera", "--json")
    assert run.returncode == 0, run.stderr
    alone = retime.even_file(
        CAMERA, tmp_path / "per_animation.glb", warp="animation", lead="Camera"
    )
    (target,) = [t for t in alone.tracks if t.target == "Target"]
    assert not target.changed and "in its animation" in target.reason
    before, after = dec.channels(dec.load(CAMERA)), dec.channels(dec.load(out))
    warp = _lead_warp(before, after, _node_names(dec.load(CAMERA)), "Camera")
    (key,) = [k for k, c in before.items() if _node_names(dec.load(CAMERA))[c.node] == "Target"]
    node = before[key].node
    s = np.linspace(before[key].times[0], before[key].times[-1], 1_200)
    original = find_tracks(three_sample(CAMERA, s.tolist()), node=node, path="translation")
    moved = find_tracks(three_sample(out, warp(s).tolist()), node=node, path="translation")
    error = np.abs(np.asarray(moved[0]["values"]) - np.asarray(original[0]["values"])).max()
    assert error <= 1e-4
    assert not np.array_equal(after[key].times, before[key].times)


def test_scene_warps_need_one_lead(tmp_path: Path) -> None:
    """``--warp scene`` needs ``--lead`` (a usage error), and ``--lead`` applies only to a warp
    it leads."""
    run = cli("even", str(CAMERA), "-o", str(tmp_path / "x.glb"), "--warp", "scene")
    assert run.returncode == 2 and "--warp scene needs --lead" in run.stderr
    run = cli("even", str(CAMERA), "-o", str(tmp_path / "x.glb"), "--lead", "Camera")
    assert run.returncode == 2 and "--lead applies only to --warp animation or scene" in run.stderr
    assert not (tmp_path / "x.glb").exists()


def _camera_with_focal_length(path: Path) -> Path:
    """/Cam: a translate op keyed unevenly in time, and a focal length animated at its own
    times (a property that is no xform op)."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    op = cam.AddTranslateOp()
    for t, x in zip([0, 4, 30, 36, 60], [0, 1, 2, 6, 7], strict=True):
        op.Set(Gf.Vec3d(x, 0.1 * x * x, 0), t)
    focal = cam.GetFocalLengthAttr()
    for t, f in zip([0, 10, 25, 50, 60], [35, 50, 24, 80, 35], strict=True):
        focal.Set(float(f), t)
    stage.GetRootLayer().Save()
    return path


def test_a_cameras_focal_length_moves_with_its_warp(tmp_path: Path) -> None:
    """The focal length plays at W(s) what it played at s (pxr, 600 times): the lens stays in
    step with the move it was animated for, and the run says the property moved with it."""
    src = _camera_with_focal_length(tmp_path / "cam.usda")
    out = tmp_path / "out.usda"
    result = retime.even_file(src, out)
    by = {(t.target, t.label): t for t in result.tracks}
    lead = by["/Cam", "xformOp:translate"]
    assert by["/Cam", "focalLength"].changed
    assert by["/Cam", "focalLength"].outcome == {"warped_by": "/Cam translation"}
    old = np.array([0, 4, 30, 36, 60], dtype=float)
    new = np.asarray(lead.outcome["times_after"])
    s = np.linspace(0, 60, 600)
    before, after = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    was = [before.GetAttributeAtPath("/Cam.focalLength").Get(float(t)) for t in s]
    now = [
        after.GetAttributeAtPath("/Cam.focalLength").Get(float(t)) for t in np.interp(s, old, new)
    ]
    np.testing.assert_allclose(now, was, rtol=0, atol=1e-4)
    assert not np.allclose(
        [after.GetAttributeAtPath("/Cam.focalLength").Get(float(t)) for t in s], was, atol=0.1
    )


def test_a_warped_linear_translate_op_is_baked_at_its_new_key_times(tmp_path: Path) -> None:
    """A prim's second translate op (LINEAR samples) moves with the warp of its first: baked,
    every one of its keys is at W(s) with its value, and between keys it plays what it
    played at W⁻¹(t) (pxr, at sub-frames)."""
    src = FIXTURES / "usd/made/ops.usda"
    out = tmp_path / "ops.usda"
    result = retime.even_file(src, out)
    by = {(t.target, t.label): t for t in result.tracks}
    lead = [t for t in result.tracks if t.target == "/Ops/Axes" and "times_after" in t.outcome]
    (lead,) = lead
    assert by["/Ops/Axes", "xformOp:translateX:lift"].outcome["warped_by"].startswith("/Ops/Axes")
    before, after = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    old_lift = before.GetAttributeAtPath("/Ops/Axes.xformOp:translateX:lift")
    new_lift = after.GetAttributeAtPath("/Ops/Axes.xformOp:translateX:lift")
    # the lead is the run of single-axis translate ops, keyed at the same times
    old = np.array(before.GetAttributeAtPath("/Ops/Axes.xformOp:translateX").GetTimeSamples())
    new = np.asarray(lead.outcome["times_after"])
    keys = np.array(old_lift.GetTimeSamples())

    def warp(t: np.ndarray) -> np.ndarray:  # the lead's ends keep their times: W(s) = s beyond
        return np.where((t < old[0]) | (t > old[-1]), t, np.interp(t, old, new))

    moved = warp(keys)
    assert set(np.round(moved, 9)) <= set(np.round(new_lift.GetTimeSamples(), 9))
    s = np.linspace(keys[0], keys[-1], 400)
    was = np.array([old_lift.Get(float(t)) for t in s])
    now = np.array([new_lift.Get(float(t)) for t in warp(s)])
    np.testing.assert_allclose(now, was, rtol=0, atol=1e-5)
