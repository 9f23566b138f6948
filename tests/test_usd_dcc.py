"""USD as DCCs export it: skeleton animation, matrix ops, other ops beside a translate, and
truthful results on stages keyed at every frame.

The sub-frame values of every output are checked against independent references: the
Hermite module's own curve (Chen & Li eq. 8) through the keys the reader found, and pxr's
own interpolation of the input for everything retime keeps (a matrix's 3x3 part, joints
that are not tracks, orient ops). Fixtures are Blender 4.5's own exports
(``fixtures/blender/``) and stages built here.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
from support.cli import assert_no_traceback, error_lines, retime
from support.usd_support import open_stage, validation_errors

import retime as api
from retime.formats.usd import read
from retime.formats.usd.model import JointSource, MatrixSource
from retime.hermite import evaluate
from retime.operations.smooth import smooth_tracks
from retime.options import SmoothOptions

BLENDER = Path(__file__).resolve().parent.parent / "fixtures" / "blender"


def curve_of(track, times):
    """The frame-aware curve (default options) through ``track``'s keys, at ``times``."""
    (smooth,) = smooth_tracks([track], SmoothOptions())
    values, _ = evaluate(smooth.times, smooth.values, smooth.in_slopes, smooth.out_slopes, times)
    return values


def tracks_of(path):
    return {(t.target, t.label): t for t in read(path).tracks}


def sample_times(attr):
    return np.array(attr.GetTimeSamples(), dtype=np.float64)


def smooth(src, dst, *args):
    proc = retime("smooth", src, "-o", dst, *args)
    assert proc.returncode == 0, proc.stderr
    assert_no_traceback(proc)
    return proc


def smooth_json(src, dst, *args):
    doc = json.loads(smooth(src, dst, "--json", *args).stdout)
    (result,) = doc["files"]
    return result


# ------------------------------------------------------------------- stages built here


def _matrix(angle: float, scale: tuple[float, float, float], shear: float, move) -> Gf.Matrix4d:
    """Rotation about Z, non-uniform scale and an XY shear, then a translation (row vectors)."""
    c, s = np.cos(angle), np.sin(angle)
    rotate = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    shape = np.diag(scale) @ np.array([[1, shear, 0], [0, 1, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = shape @ rotate
    m[3, :3] = move
    return Gf.Matrix4d(m.tolist())


#: Uneven key times, as in the paper's experiment, and a path with curvature.
TIMES = (0.0, 10.0, 15.0, 40.0, 45.0, 60.0)
PATH = ((0, 0, 0), (1, 2, 0), (2, 2.5, 0.5), (4, 1, 1), (5, 1.5, 0.5), (6, 3, 0))


def build_matrix_stage(path: Path) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    xform = UsdGeom.Xform.Define(stage, "/M")
    op = xform.AddTransformOp()
    for i, (t, p) in enumerate(zip(TIMES, PATH, strict=True)):
        op.Set(_matrix(0.4 * i, (1 + 0.3 * i, 0.5 + 0.1 * i, 2 - 0.2 * i), 0.15 * i, p), t)
    stage.Save()


def build_orient_stage(path: Path) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    xform = UsdGeom.Xform.Define(stage, "/O")
    translate = xform.AddTranslateOp()
    orient = xform.AddOrientOp()
    for t, p in zip(TIMES, PATH, strict=True):
        translate.Set(Gf.Vec3d(*p), t)
    for t, angle in ((0.0, 0.0), (20.0, 90.0), (60.0, 200.0)):
        rotation = Gf.Rotation(Gf.Vec3d(0, 0, 1), angle).GetQuat()
        orient.Set(Gf.Quatf(rotation), t)
    stage.Save()


JOINTS = ["Hip", "Hip/Knee", "Hip/Knee/Foot"]


def build_skeleton_stages(folder: Path, offset: float = 5.0, scale: float = 2.0) -> Path:
    """``anim.usda`` with a SkelAnimation (joint Hip moves, Knee and Foot stay, rotations move)
    and ``scene.usda`` that references it with a time offset and scale, bound by two
    skeletons through ``skel:animationSource``. Returns the scene."""
    anim_stage = Usd.Stage.CreateNew(str(folder / "anim.usda"))
    anim = UsdSkel.Animation.Define(anim_stage, "/Anim")
    anim.GetJointsAttr().Set(JOINTS)
    for t, p in zip(TIMES, PATH, strict=True):
        anim.GetTranslationsAttr().Set(Vt.Vec3fArray([p, (0, 1, 0), (0, 1, 0)]), t)
        angle = Gf.Rotation(Gf.Vec3d(1, 0, 0), t).GetQuat()
        anim.GetRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(angle)] * 3), t)
    anim_stage.GetRootLayer().defaultPrim = "Anim"
    anim_stage.Save()

    scene = Usd.Stage.CreateNew(str(folder / "scene.usda"))
    scene.SetTimeCodesPerSecond(24)
    scene.SetFramesPerSecond(24)
    UsdSkel.Root.Define(scene, "/Rig")
    animation = scene.DefinePrim("/Rig/Anim")
    animation.GetReferences().AddReference("./anim.usda", Sdf.LayerOffset(offset, scale))
    for name in ("SkelA", "SkelB"):
        skel = UsdSkel.Skeleton.Define(scene, f"/Rig/{name}")
        skel.GetJointsAttr().Set(JOINTS)
        rest = Vt.Matrix4dArray([Gf.Matrix4d(1)] * 3)
        skel.GetRestTransformsAttr().Set(rest)
        skel.GetBindTransformsAttr().Set(rest)
        binding = UsdSkel.BindingAPI.Apply(skel.GetPrim())
        binding.CreateAnimationSourceRel().SetTargets(["/Rig/Anim"])
    scene.Save()
    return folder / "scene.usda"


# ------------------------------------------------------------------------ skeletons


def test_skeleton_through_a_reference_with_a_time_offset(tmp_path):
    src = build_skeleton_stages(tmp_path)
    tracks = [t for t in read(src).tracks if isinstance(t.source, JointSource)]
    # found once although two skeletons bind it; only the joint that moves is a track
    assert [t.target for t in tracks] == ["/Rig/Anim[Hip]"]
    (hip,) = tracks
    np.testing.assert_array_equal(hip.times, [2 * t + 5 for t in TIMES])  # stage time
    out = tmp_path / "out" / "scene.usda"
    result = smooth_json(src, out, "--samples-per-frame", "2")
    assert [t["target"] for t in result["changed"]] == ["/Rig/Anim[Hip]"]
    stage = open_stage(out)
    attr = UsdSkel.Animation(stage.GetPrimAtPath("/Rig/Anim")).GetTranslationsAttr()
    times = sample_times(attr)
    assert times[0] == hip.times[0] and times[-1] == hip.times[-1]
    np.testing.assert_allclose(np.diff(times).max(), 0.5)  # two samples a frame
    values = np.array([np.asarray(attr.Get(t)) for t in times])
    np.testing.assert_allclose(values[:, 0], curve_of(hip, times), rtol=0, atol=3e-6)
    np.testing.assert_array_equal(values[:, 1:], np.tile([0.0, 1.0, 0.0], (len(times), 2, 1)))
    # keys are bit-exact; rotations are the input's
    at_keys = np.array([np.asarray(attr.Get(t))[0] for t in hip.times])
    np.testing.assert_array_equal(at_keys, hip.values.astype(np.float32))
    source = open_stage(src)
    before = source.GetPrimAtPath("/Rig/Anim").GetAttribute("rotations")
    after = stage.GetPrimAtPath("/Rig/Anim").GetAttribute("rotations")
    assert before.GetTimeSamples() == after.GetTimeSamples()
    for t in (5.0, 17.5, 33.25):
        assert before.Get(t) == after.Get(t)
    assert validation_errors(stage) <= validation_errors(source)


def test_skeleton_listing_names_what_is_kept(tmp_path):
    src = build_skeleton_stages(tmp_path)
    stage = Usd.Stage.Open(str(tmp_path / "anim.usda"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Anim"))
    anim.GetBlendShapesAttr().Set(["smile"])
    for t, weight in ((0.0, 0.0), (30.0, 1.0)):
        anim.GetBlendShapeWeightsAttr().Set(Vt.FloatArray([weight]), t)
    stage.Save()
    result = smooth_json(src, tmp_path / "o.usda", "--dry-run")
    kept = {(t["target"], t["label"]): (t["path"], t["reason"]) for t in result["skipped"]}
    path, reason = kept[("/Rig/Anim", "rotations")]
    assert path == "rotation" and reason.startswith("joint rotations: kept as they are")
    path, reason = kept[("/Rig/Anim", "blendShapeWeights")]
    assert path == "weights" and reason.startswith("blend shape weights: kept")


def test_blender_armature_joints_at_sub_frames(tmp_path):
    src = BLENDER / "armature.usda"
    out = tmp_path / "armature.usda"
    result = smooth_json(src, out, "--samples-per-frame", "4", "--include-baked")
    joints = {k: t for k, t in tracks_of(src).items() if isinstance(t.source, JointSource)}
    assert {t["target"] for t in result["changed"]} == {k[0] for k in joints}
    assert "/root/Rig/Rig/RigAction[Root]" in {k[0] for k in joints}
    stage = open_stage(out)
    anim = stage.GetPrimAtPath("/root/Rig/Rig/RigAction")
    attr = anim.GetAttribute("translations")
    times = sample_times(attr)
    np.testing.assert_allclose(np.diff(times), 0.25)
    values = np.array([np.asarray(attr.Get(t)) for t in times])
    for track in joints.values():
        index = track.source.index
        np.testing.assert_allclose(values[:, index], curve_of(track, times), rtol=0, atol=2e-6)
    source = open_stage(src)
    original = source.GetPrimAtPath("/root/Rig/Rig/RigAction")
    for name in ("rotations", "joints"):
        kept = original.GetAttribute(name)
        assert kept.GetTimeSamples() == anim.GetAttribute(name).GetTimeSamples()
    assert validation_errors(stage) <= validation_errors(source)


# ------------------------------------------------------------------------ matrix ops


def quaternions(attr, times):
    """``(len(times), joints, 4)``: the rotations the stage gives at each time (real part first)."""
    return np.array([[[q.GetReal(), *q.GetImaginary()] for q in attr.Get(float(t))] for t in times])


def test_one_warp_for_the_stage_moves_the_whole_skeleton_animation(tmp_path):
    """``even --warp animation`` with a joint as the lead: the joint's keys move to their new
    times, the joints that are no tracks stay as they were, and the rotations (no track) are
    at each new time W(s) what they were at s, through the reference's offset and scale. The
    default (the rig as one body, led by its top joint) moves it alike; each joint by its own
    warp (``--warp joint``) is left alone, with the reason."""
    src = build_skeleton_stages(tmp_path)
    out = tmp_path / "out" / "scene.usda"
    result = api.even_file(src, out, warp="animation", lead="/Rig/Anim[Hip]")
    by = {(t.target, t.label): t for t in result.tracks}
    hip, rotations = by["/Rig/Anim[Hip]", "translations"], by["/Rig/Anim", "rotations"]
    assert hip.changed and rotations.changed
    assert rotations.outcome == {"warped_by": "/Rig/Anim[Hip] translation"}
    old = np.array([2 * t + 5 for t in TIMES])  # stage times: the reference's offset and scale
    new = np.asarray(hip.outcome["times_after"])
    assert new[0] == old[0] and new[-1] == old[-1] and not np.allclose(new, old)
    source, stage = open_stage(src), open_stage(out)
    before, after = (st.GetPrimAtPath("/Rig/Anim") for st in (source, stage))
    translations = after.GetAttribute("translations")
    at_keys = np.array([np.asarray(translations.Get(float(t))) for t in new])
    np.testing.assert_array_equal(at_keys[:, 0], np.asarray(PATH, dtype=np.float32))
    np.testing.assert_array_equal(at_keys[:, 1:], np.tile([0.0, 1.0, 0.0], (len(new), 2, 1)))
    s = np.linspace(old[0], old[-1], 241)
    moved = quaternions(after.GetAttribute("rotations"), np.interp(s, old, new))
    original = quaternions(before.GetAttribute("rotations"), s)
    np.testing.assert_allclose(moved, original, rtol=0, atol=2e-6)
    assert np.abs(quaternions(after.GetAttribute("rotations"), s) - original).max() > 0.05
    assert validation_errors(stage) <= validation_errors(source)
    # the default: the SkelAnimation is one rig, on one clock led by its top joint (Hip, the
    # only joint that moves), so the file is the one the stage's warp gives
    result = api.even_file(src, tmp_path / "rig.usda")
    by = {(t.target, t.label): t for t in result.tracks}
    assert by["/Rig/Anim[Hip]", "translations"].changed
    assert by["/Rig/Anim", "rotations"].outcome == {"warped_by": "/Rig/Anim[Hip] translation"}
    rig_stage = open_stage(tmp_path / "rig.usda")
    rig = rig_stage.GetPrimAtPath("/Rig/Anim")
    for name in ("translations", "rotations"):
        assert rig.GetAttribute(name).GetTimeSamples() == after.GetAttribute(name).GetTimeSamples()
    np.testing.assert_array_equal(
        quaternions(rig.GetAttribute("rotations"), s),
        quaternions(after.GetAttribute("rotations"), s),
    )
    # a warp per joint: the joints share their times, so none is retimed
    result = api.even_file(src, tmp_path / "per_joint.usda", warp="joint")
    (hip,) = [t for t in result.tracks if t.target == "/Rig/Anim[Hip]" and t.path == "translation"]
    assert not hip.changed and "only one warp for all of them" in hip.reason
    kept = open_stage(tmp_path / "per_joint.usda")
    assert kept.GetPrimAtPath("/Rig/Anim").GetAttribute("rotations").GetTimeSamples() == list(old)
    # as splines the joints stay (USD has no array splines), and so do the rotations with them
    out = tmp_path / "splines.usda"
    result = api.even_file(src, out, warp="animation", lead="/Rig/Anim[Hip]", usd_output="spline")
    by = {(t.target, t.label): t for t in result.tracks}
    hip, rotations = by["/Rig/Anim[Hip]", "translations"], by["/Rig/Anim", "rotations"]
    assert not hip.changed and hip.reason.startswith("USD splines hold single numbers")
    assert not rotations.changed and "joint translations are not retimed" in rotations.reason
    kept = open_stage(out)
    assert kept.GetPrimAtPath("/Rig/Anim").GetAttribute("rotations").GetTimeSamples() == list(old)


def test_joint_translations_left_alone_keep_the_rest_of_the_animation(tmp_path):
    """A value block among the joint translations keeps them as they are: with a prim as
    the lead of a stage-wide warp, the prim moves, and the animation's rotations, whose
    times are the translations' too, stay with them."""
    src = build_skeleton_stages(tmp_path)
    anim = Usd.Stage.Open(str(tmp_path / "anim.usda"))
    UsdSkel.Animation(anim.GetPrimAtPath("/Anim")).GetTranslationsAttr().Set(Sdf.ValueBlock(), 12.0)
    anim.Save()
    scene = Usd.Stage.Open(str(src))
    mover = UsdGeom.Xform.Define(scene, "/Mover").AddTranslateOp()
    for t, p in zip(TIMES, PATH, strict=True):
        mover.Set(Gf.Vec3d(*p), t)
    scene.Save()
    out = tmp_path / "out.usda"
    result = api.even_file(src, out, warp="animation", lead="/Mover")
    by = {(t.target, t.label): t for t in result.tracks}
    assert by["/Mover", "xformOp:translate"].changed
    translations, rotations = by["/Rig/Anim", "translations"], by["/Rig/Anim", "rotations"]
    assert not translations.changed and "value block" in translations.reason
    assert not rotations.changed and "joint translations are not retimed" in rotations.reason
    written, source = open_stage(out), open_stage(src)
    before, after = (
        st.GetPrimAtPath("/Rig/Anim").GetAttribute("rotations") for st in (source, written)
    )
    assert after.GetTimeSamples() == before.GetTimeSamples()


def test_blender_armature_evened_by_its_root_joint(tmp_path):
    """Blender's armature (three joints keyed at every frame, rotations too) with its root
    joint as the lead: every joint's key values are at the new times, bit for bit, and the
    rotations play as before through the warp."""
    src = BLENDER / "armature.usda"
    out = tmp_path / "armature_even.usda"
    root = "/root/Rig/Rig/RigAction[Root]"
    result = api.even_file(src, out, warp="animation", lead=root)
    joints = {t.target: t for t in read(src).tracks if isinstance(t.source, JointSource)}
    changed = {t.target for t in result.tracks if t.changed}
    assert set(joints) <= changed and "/root/Rig/Rig/RigAction" in changed
    (lead,) = [t for t in result.tracks if t.target == root and t.path == "translation"]
    old, new = joints[root].times, np.asarray(lead.outcome["times_after"])
    stage = open_stage(out)
    anim = stage.GetPrimAtPath("/root/Rig/Rig/RigAction")
    translations = anim.GetAttribute("translations")
    at_keys = np.array([np.asarray(translations.Get(float(t))) for t in new])
    for track in joints.values():
        index = track.source.index
        np.testing.assert_array_equal(at_keys[:, index], track.values.astype(np.float32))
    s = np.linspace(old[0], old[-1], 481)
    source = open_stage(src)
    before = source.GetPrimAtPath("/root/Rig/Rig/RigAction").GetAttribute("rotations")
    moved = quaternions(anim.GetAttribute("rotations"), np.interp(s, old, new))
    np.testing.assert_allclose(moved, quaternions(before, s), rtol=0, atol=2e-6)


def test_matrix_op_with_shear_and_non_uniform_scale(tmp_path):
    src = tmp_path / "matrix.usda"
    build_matrix_stage(src)
    # the translation row (the whole matrix is a reduce-only track: test_usd_rotate_ops.py)
    (track,) = [t for t in read(src).tracks if t.path == "translation"]
    assert isinstance(track.source, MatrixSource) and track.label == "xformOp:transform"
    np.testing.assert_array_equal(track.values, np.array(PATH, dtype=float))
    out = tmp_path / "out.usda"
    smooth(src, out, "--samples-per-frame", "4")
    before, after = open_stage(src), open_stage(out)
    attr = after.GetAttributeAtPath("/M.xformOp:transform")
    times = sample_times(attr)
    assert len(times) == 4 * 60 + 1
    written = np.array([np.array(attr.Get(t)) for t in times])
    kept = np.array(
        [np.array(before.GetAttributeAtPath("/M.xformOp:transform").Get(t)) for t in times]
    )
    # rotation, scale and shear play exactly as USD interpolated them before
    np.testing.assert_allclose(written[:, :3, :], kept[:, :3, :], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(written[:, :, 3], kept[:, :, 3])
    np.testing.assert_allclose(written[:, 3, :3], curve_of(track, times), rtol=0, atol=1e-12)
    # at the keys: the input's matrices, bit for bit
    at_keys = np.isin(times, track.times)
    np.testing.assert_array_equal(written[at_keys], kept[at_keys])
    assert validation_errors(after) <= validation_errors(before)


def test_blender_matrix_export_at_sub_frames(tmp_path):
    src = BLENDER / "object_mat.usda"
    out = tmp_path / "object_mat.usda"
    result = smooth_json(src, out, "--samples-per-frame", "4", "--include-baked")
    assert [t["label"] for t in result["changed"]] == ["xformOp:transform"]
    (track,) = [
        t for t in read(src).tracks if isinstance(t.source, MatrixSource) and not t.source.whole
    ]
    before, after = open_stage(src), open_stage(out)
    attr = after.GetAttributeAtPath("/root/Cube.xformOp:transform")
    times = sample_times(attr)
    written = np.array([np.array(attr.Get(t)) for t in times])
    source = before.GetAttributeAtPath("/root/Cube.xformOp:transform")
    kept = np.array([np.array(source.Get(t)) for t in times])
    np.testing.assert_allclose(written[:, :3], kept[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(written[:, 3, :3], curve_of(track, times), rtol=0, atol=1e-12)
    assert validation_errors(after) <= validation_errors(before)


def test_an_inverted_matrix_op_is_listed_not_read(tmp_path):
    src = tmp_path / "inverted.usda"
    stage = Usd.Stage.CreateNew(str(src))
    xform = UsdGeom.Xform.Define(stage, "/I")
    attr = xform.AddTransformOp(isInverseOp=True).GetAttr()
    for t, p in zip(TIMES, PATH, strict=True):
        attr.Set(_matrix(0.0, (1, 1, 1), 0.0, p), t)
    stage.Save()
    (track,) = read(src).tracks
    assert track.unsupported and "inverted matrix op" in track.unsupported


# -------------------------------------------------------------- ops beside a translate


def test_orient_beside_translate_keeps_its_samples(tmp_path):
    src = tmp_path / "orient.usda"
    build_orient_stage(src)
    found = tracks_of(src)
    reason = found[("/O", "xformOp:orient")].unsupported
    assert reason.startswith("rotation op: only retime reduce changes it (kept as it is")
    out = tmp_path / "out.usda"
    result = smooth_json(src, out, "--samples-per-frame", "2")
    assert [t["label"] for t in result["changed"]] == ["xformOp:translate"]
    assert [t["label"] for t in result["skipped"]] == ["xformOp:orient"]
    before, after = open_stage(src), open_stage(out)
    orient_before = before.GetAttributeAtPath("/O.xformOp:orient")
    orient_after = after.GetAttributeAtPath("/O.xformOp:orient")
    assert orient_before.GetTimeSamples() == orient_after.GetTimeSamples()
    for t in (3.5, 12.0, 30.5, 59.5):
        assert orient_before.Get(t) == orient_after.Get(t)
    translate = after.GetAttributeAtPath("/O.xformOp:translate")
    times = sample_times(translate)
    values = np.array([list(translate.Get(t)) for t in times])
    expected = curve_of(found[("/O", "xformOp:translate")], times)
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12)
    assert validation_errors(after) <= validation_errors(before)


def test_blender_trs_and_tos_exports_list_rotation_and_scale_ops():
    for name, rotation in (
        ("object.usda", "xformOp:rotateXYZ"),
        ("object_tos.usda", "xformOp:orient"),
    ):
        found = tracks_of(BLENDER / name)
        # Euler angles are path euler; reduce alone changes them (test_usd_rotate_ops.py)
        euler = rotation == "xformOp:rotateXYZ"
        assert found[("/root/Cube", rotation)].path == ("euler" if euler else "rotation")
        assert found[("/root/Cube", rotation)].unsupported
        assert found[("/root/Cube", rotation)].reduce_only
        assert found[("/root/Cube", "xformOp:scale")].path == "scale"
        assert found[("/root/Cube", "xformOp:translate")].keys == 61


# ------------------------------------------------------------- truthful: unchanged


@pytest.mark.parametrize(
    "name", ["object.usda", "object_tos.usda", "object_mat.usda", "armature.usda", "camera.usda"]
)
def test_keyed_at_every_frame_is_unchanged_and_copied(tmp_path, name):
    src = BLENDER / name
    out = tmp_path / name
    proc = smooth(src, out)
    assert "smoothed 0 tracks" in proc.stdout and " unchanged" in proc.stdout
    assert out.read_bytes() == src.read_bytes()
    result = smooth_json(src, tmp_path / "again" / name)
    assert result["changed"] == []
    assert result["unchanged"], "every translation track is reported unchanged"
    for track in result["unchanged"]:
        assert track["changed"] is False
        assert track["reason"].startswith("unchanged: every key is a baked sample")
        assert "--include-baked" in track["reason"] and "retime reduce" in track["reason"]
    assert all(not t["reason"].startswith("unchanged") for t in result["skipped"])


def test_inspect_says_unchanged_before(tmp_path):
    proc = retime("inspect", BLENDER / "object.usda", "--json")
    assert proc.returncode == 0, proc.stderr
    (result,) = json.loads(proc.stdout)["files"]
    by_label = {t["label"]: t for t in result["tracks"]}
    assert by_label["xformOp:translate"]["reason"].startswith("unchanged:")
    text = retime("inspect", BLENDER / "object.usda").stdout
    assert "unchanged: every key is a baked sample" in text
    # asked to smooth it, at sub-frames the curve matters: inspect says smooth changes it
    args = ("--samples-per-frame", "2", "--include-baked")
    proc = retime("inspect", BLENDER / "object.usda", "--json", *args)
    (result,) = json.loads(proc.stdout)["files"]
    by_label = {t["label"]: t for t in result["tracks"]}
    assert by_label["xformOp:translate"]["reason"] is None


def test_nothing_changed_in_place_writes_nothing(tmp_path):
    src = tmp_path / "object.usda"
    shutil.copy(BLENDER / "object.usda", src)
    before = src.stat().st_mtime_ns, src.read_bytes()
    proc = retime("smooth", src, "--in-place")
    assert proc.returncode == 0, proc.stderr
    assert (src.stat().st_mtime_ns, src.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["object.usda"]


def test_nothing_changed_elsewhere_re_anchors_a_reference(tmp_path):
    """A copy would break a relative reference in another folder: the stage is re-exported
    with the path re-anchored, and composes to the same animation."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "child.usda"))
    op = UsdGeom.Xform.Define(stage, "/C").AddTranslateOp()
    for frame in range(5):
        op.Set(Gf.Vec3d(frame, frame * frame, 0), float(frame))
    stage.GetRootLayer().defaultPrim = "C"
    stage.Save()
    scene = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    scene.DefinePrim("/Scene").GetReferences().AddReference("./child.usda")
    scene.Save()
    out = tmp_path / "elsewhere" / "deeper" / "scene.usda"
    result = smooth_json(tmp_path / "scene.usda", out)
    assert [t["target"] for t in result["unchanged"]] == ["/Scene"]
    assert out.read_bytes() != (tmp_path / "scene.usda").read_bytes()
    written = open_stage(out)
    attr = written.GetAttributeAtPath("/Scene.xformOp:translate")
    assert attr.GetTimeSamples() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert attr.Get(2.0) == Gf.Vec3d(2, 4, 0)


# ------------------------------------------------------------- splines and reduce


def test_spline_output_leaves_matrix_and_joint_tracks_alone(tmp_path):
    for name in ("object_mat.usda", "armature.usda"):
        src = BLENDER / name
        result = smooth_json(src, tmp_path / name, "--usd-output", "spline", "--include-baked")
        assert result["changed"] == []
        reasons = {t["reason"] for t in result["skipped"] if t["label"] != "rotations"}
        assert any(r.startswith("USD splines hold single numbers") for r in reasons), reasons
        assert (tmp_path / name).read_bytes() == src.read_bytes()


@pytest.mark.parametrize(
    ("output", "why"),
    [
        ("spline", "USD splines hold single numbers"),
        ("samples", "no fewer shared samples within the tolerance"),
    ],
)
def test_reduce_leaves_joints_alone_and_reduces_translate_ops(tmp_path, output, why):
    """Joints share their array's sample times: no splines, and no fewer samples of their
    own (tests/test_usd_skel_reduce.py: fewer for all of them, within a looser tolerance:
    Blender's Bezier curves need every frame's linear sample at 0.1 mm and 0.05°); a
    translate op (and a scale op) is reduced either way."""
    looser = ("--tolerance", "0.01", "--angle-tolerance", "1") if output == "spline" else ()
    looser = ("--error", "local", *looser)
    proc = retime(
        "reduce",
        BLENDER / "armature.usda",
        "-o",
        tmp_path / "a.usda",
        "--json",
        "--usd-output",
        output,
        *looser,
    )
    assert proc.returncode == 0, proc.stderr
    (result,) = json.loads(proc.stdout)["files"]
    kept = result["skipped"] + result.get("unchanged", [])
    joints = [t for t in kept if t["label"] in ("translations", "rotations")]
    joints = [t for t in joints if "[" in t["target"]]
    assert len(joints) == 6 and all(why in t["reason"] for t in joints), joints
    assert not result["changed"]
    proc = retime(
        "reduce",
        BLENDER / "object_tos.usda",
        "-o",
        tmp_path / "o.usda",
        "--json",
        "--usd-output",
        output,
        "--tolerance",
        "0.01",
    )
    (result,) = json.loads(proc.stdout)["files"]
    # the scale op too (and the orient op as samples: test_usd_rotate_ops.py)
    changed = [t["label"] for t in result["changed"]]
    assert changed[0] == "xformOp:translate" and "xformOp:scale" in changed
    assert result["changed"][0]["outcome"]["keys_after"] < 61


# --------------------------------------------------------------------------- hostile


def test_joint_arrays_of_changing_length_are_one_error(tmp_path):
    src = tmp_path / "ragged.usda"
    stage = Usd.Stage.CreateNew(str(src))
    anim = UsdSkel.Animation.Define(stage, "/Anim")
    anim.GetJointsAttr().Set(["A", "B"])
    anim.GetTranslationsAttr().Set(Vt.Vec3fArray([(0, 0, 0), (1, 1, 1)]), 0)
    anim.GetTranslationsAttr().Set(Vt.Vec3fArray([(0, 0, 0)]), 1)
    stage.Save()
    before = src.read_bytes()
    proc = retime("smooth", src, "-o", tmp_path / "out.usda")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert str(src) in line and "/Anim.translations" in line and "1 to 2 elements" in line
    assert not (tmp_path / "out.usda").exists() and src.read_bytes() == before


def test_joint_arrays_beyond_the_sample_limit_are_refused(tmp_path):
    src = build_skeleton_stages(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.usda", "--max-samples", "10")
    assert proc.returncode == 1
    (line,) = error_lines(proc.stderr)
    assert "18 values, more than --max-samples (10)" in line


def test_dry_run_detail_says_unchanged_not_skip(tmp_path):
    proc = retime("smooth", BLENDER / "object.usda", "-o", tmp_path / "o.usda", "--dry-run", "-v")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "would smooth 0 tracks, 1 unchanged, left 2 alone" in lines[0]
    (translate,) = [line for line in lines if "[xformOp:translate]" in line]
    assert "[xformOp:translate]: unchanged: every key is a baked sample" in translate
    assert "skip:" not in translate
    assert not (tmp_path / "o.usda").exists()
