"""Animated properties retime keeps as they are still show their keys.

A rotation, orient or scale op, a SkelAnimation's joint rotations, a camera's focal length: the
reader lists each with why it is left alone, and with its key times (composed: offsets applied)
but no values, so ``inspect`` shows how many keys it has, when, and how far apart, while no
operation has anything of it to change.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
from support.cli import assert_no_traceback, retime

from retime.formats.usd import read

TRANSLATE = (0.0, 10.0, 15.0, 40.0)
ROTATE = (0.0, 5.0, 20.0, 30.0, 60.0)
ORIENT = (0.0, 20.0, 60.0)


def build_stage(path: Path) -> Path:
    """A translate op beside an animated rotateXYZ and orient op, a camera's focal length,
    and a SkelAnimation whose joint rotations move; the rotations are referenced into
    ``/Ref`` with a time offset of 100."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    xform = UsdGeom.Xform.Define(stage, "/Mover")
    translate = xform.AddTranslateOp()
    rotate = xform.AddRotateXYZOp()
    orient = xform.AddOrientOp()
    for i, t in enumerate(TRANSLATE):
        translate.Set(Gf.Vec3d(i, i * i, 0), t)
    for i, t in enumerate(ROTATE):
        rotate.Set(Gf.Vec3f(10 * i, 0, 5 * i), t)
    for angle, t in zip((0.0, 90.0, 200.0), ORIENT, strict=True):
        orient.Set(Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), angle).GetQuat()), t)
    camera = UsdGeom.Camera.Define(stage, "/Cam")
    for t, focal in ((1.0, 35.0), (12.0, 50.0)):
        camera.GetFocalLengthAttr().Set(focal, t)
    anim = UsdSkel.Animation.Define(stage, "/Anim")
    anim.GetJointsAttr().Set(["Hip"])
    for t in (0.0, 4.0, 8.0):
        anim.GetTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(0, 1, 0)]), t)
        quat = Gf.Quatf(Gf.Rotation(Gf.Vec3d(1, 0, 0), 10 * t).GetQuat())
        anim.GetRotationsAttr().Set(Vt.QuatfArray([quat]), t)
    ref = stage.DefinePrim("/Ref")
    ref.GetReferences().AddInternalReference("/Mover", Sdf.LayerOffset(100))
    stage.Save()
    return path


def inspect(src: Path) -> dict[tuple[str, str], dict]:
    proc = retime("inspect", src, "--json")
    assert proc.returncode == 0, proc.stderr
    assert_no_traceback(proc)
    (result,) = json.loads(proc.stdout)["files"]
    return {(t["target"], t["label"]): t for t in result["tracks"]}


def test_inspect_shows_the_keys_of_kept_ops(tmp_path):
    tracks = inspect(build_stage(tmp_path / "kept.usda"))
    expected = {
        ("/Mover", "xformOp:rotateXYZ"): (ROTATE, "euler"),
        ("/Mover", "xformOp:orient"): (ORIENT, "rotation"),
        ("/Ref", "xformOp:rotateXYZ"): (tuple(t + 100 for t in ROTATE), "euler"),
        ("/Ref", "xformOp:orient"): (tuple(t + 100 for t in ORIENT), "rotation"),
        ("/Cam", "focalLength"): ((1.0, 12.0), "property"),
    }
    for key, (times, path) in expected.items():
        track = tracks[key]
        gaps = np.diff(times)
        assert track["path"] == path
        assert track["keys"] == len(times), key
        assert (track["start"], track["end"]) == (times[0], times[-1]), key
        assert (track["min_interval"], track["max_interval"]) == (gaps.min(), gaps.max()), key
        assert track["changed"] is False and "kept as" in track["reason"], key
    # joint rotations are read (tests/test_usd_skel_reduce.py): the joint's track shows the
    # keys, the array's own (which even's warp moves) none
    hip = tracks["/Anim[Hip]", "rotations"]
    assert (hip["keys"], hip["start"], hip["end"]) == (3, 0.0, 8.0)
    assert hip["path"] == "rotation" and hip["changed"] is False
    assert tracks["/Anim", "rotations"]["keys"] == 0


def test_inspect_table_shows_counts_and_spans(tmp_path):
    proc = retime("inspect", build_stage(tmp_path / "kept.usda"))
    assert proc.returncode == 0, proc.stderr
    (rotate,) = [
        line for line in proc.stdout.splitlines() if "/Mover" in line and "rotateXYZ" in line
    ]
    cells = rotate.split()
    assert cells[4:7] == ["5", "0..60", "5..30"], rotate
    (orient,) = [line for line in proc.stdout.splitlines() if "/Mover" in line and "orient" in line]
    assert orient.split()[4:7] == ["3", "0..60", "20..40"], orient


def test_kept_ops_have_times_but_no_values(tmp_path):
    tracks = {(t.target, t.label): t for t in read(build_stage(tmp_path / "kept.usda")).tracks}
    focal = tracks[("/Cam", "focalLength")]
    assert focal.unsupported and focal.follows
    assert focal.times.tolist() == [1.0, 12.0]
    assert focal.values.shape == (2, 0)
    # a rotation op is kept by every operation but reduce, which reads its values
    rotate = tracks[("/Mover", "xformOp:rotateXYZ")]
    assert rotate.unsupported and rotate.follows and rotate.reduce_only
    assert rotate.times.tolist() == list(ROTATE)
    assert rotate.values.shape == (len(ROTATE), 3)


def test_smooth_and_even_leave_the_kept_ops_as_they_were(tmp_path):
    src = build_stage(tmp_path / "kept.usda")
    for op in ("smooth", "reduce"):
        out = tmp_path / f"{op}.usda"
        proc = retime(op, src, "-o", out, "--json")
        assert proc.returncode == 0, proc.stderr
        (result,) = json.loads(proc.stdout)["files"]
        changed = {(t["target"], t["label"]) for t in result["changed"]}
        # reduce gives the joint's rotation, turning evenly, its two end samples
        joint = {("/Anim[Hip]", "rotations")} if op == "reduce" else set()
        assert changed - joint <= {("/Mover", "xformOp:translate"), ("/Ref", "xformOp:translate")}
        assert joint <= changed
        before, after = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
        for attr in ("xformOp:rotateXYZ", "xformOp:orient"):
            old = before.GetPrimAtPath("/Mover").GetAttribute(attr)
            new = after.GetPrimAtPath("/Mover").GetAttribute(attr)
            assert new.GetTimeSamples() == old.GetTimeSamples()
            assert [new.Get(t) for t in ROTATE] == [old.Get(t) for t in ROTATE]
    # even moves them with their prim's warp, as before (tests/test_usd_even.py)
    out = tmp_path / "even.usda"
    proc = retime("even", src, "-o", out, "--json")
    assert proc.returncode == 0, proc.stderr
    (result,) = json.loads(proc.stdout)["files"]
    warped = {(t["target"], t["label"]) for t in result["changed"]}
    assert ("/Mover", "xformOp:rotateXYZ") in warped and ("/Mover", "xformOp:orient") in warped
    evened = Usd.Stage.Open(str(out))
    rotate = evened.GetPrimAtPath("/Mover").GetAttribute("xformOp:rotateXYZ")
    assert len(rotate.GetTimeSamples()) >= len(ROTATE)


def test_more_keys_than_the_limit_are_not_listed_nor_refused(tmp_path):
    """A kept op's times are not read past --max-samples; the file is not refused for it
    (only ``even``, which would move the op's samples, refuses it)."""
    src = build_stage(tmp_path / "kept.usda")
    out = tmp_path / "out.usda"
    proc = retime("smooth", src, "-o", out, "--dry-run", "--json", "--max-samples", "4")
    assert proc.returncode == 0, proc.stderr
    (result,) = json.loads(proc.stdout)["files"]
    tracks = {(t["target"], t["label"]): t for t in result["skipped"]}
    assert tracks[("/Mover", "xformOp:rotateXYZ")]["keys"] == 0  # 5 keys: beyond the limit
    assert tracks[("/Mover", "xformOp:orient")]["keys"] == 3
