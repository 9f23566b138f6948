"""``retime even`` on USD stages, read back with pxr.

* The paper's uneven keys as a translate op: the speed CV of the written curve (the report's
  definition, from the spline's own knots) falls to at most 0.1; baked samples keep every key
  value at its new time, and the first and last time.
* A camera whose rotate op is keyed at other times than its translate op: at each new time
  ``W(s)`` its rotation and scale (the upper 3x3 of the local transform) equal the
  original's at ``s``, baked or as splines, and through an override layer.
* ``--warp animation --lead``: a child prim's spline rotation (Bezier, with tangent widths)
  follows the lead's warp and keeps its shape; per prim it is left alone.
* ``--snap-frames`` uses the stage's frame: 2 time codes at 48 time codes and 24 frames per
  second. ``UsdValidation`` finds no new errors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Ts, Usd, UsdGeom
from support.cli import retime as cli
from support.usd_support import open_stage, validation_errors

import retime
from retime.report.curves import Curve, hermite_coeffs
from retime.report.model import measure

PAPER = [[1, 1, 0], [2, 1, 0], [3, 2, 0], [4, 2, 0], [5, 3, 0], [6, 3, 0]]
UNEVEN = [0, 10, 15, 40, 45, 60]
CAMERA_PATH = [[0, 0, 0], [1, 0, 0.2], [2, 0.5, 0.4], [2.5, 1.5, 0.4], [2.4, 3, 0.2], [1, 4, 0]]
CAMERA_FRAMES = [0, 12, 19, 60, 72, 96]
TURN_FRAMES = [0, 31, 50, 89]  # the rotate op's own keys
ARM_KNOTS = [(0, 0.0), (40, 90.0), (96, 30.0)]


def stage_with(path: Path, keys: list, values: list, *, tcps: float = 24, fps: float = 24):
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(tcps)
    stage.SetFramesPerSecond(fps)
    xform = UsdGeom.Xform.Define(stage, "/Cam")
    op = xform.AddTranslateOp()
    for t, v in zip(keys, values, strict=True):
        op.Set(Gf.Vec3d(*v), t)
    return stage, xform


def camera(path: Path) -> Path:
    """/Cam: translate at CAMERA_FRAMES, rotateXYZ at TURN_FRAMES, a constant scale; its child
    /Cam/Arm: a Bezier spline rotateZ."""
    stage, cam = stage_with(path, CAMERA_FRAMES, CAMERA_PATH)
    rotate = cam.AddRotateXYZOp()
    for t, angle in zip(TURN_FRAMES, [0, 70, 160, 250], strict=True):
        rotate.Set(Gf.Vec3f(10, angle, 0.5 * angle), t)
    cam.AddScaleOp().Set(Gf.Vec3f(1, 2, 1), 0)
    arm = UsdGeom.Xform.Define(stage, "/Cam/Arm")
    spline = Ts.Spline("double")
    for t, v in ARM_KNOTS:
        knot = Ts.Knot("double", time=t, value=v, nextInterp=Ts.InterpCurve)
        for set_width in (knot.SetPreTanWidth, knot.SetPostTanWidth):
            set_width(8.0)
        knot.SetPreTanSlope(1.0)
        knot.SetPostTanSlope(1.0)
        spline.SetKnot(knot)
    arm.AddRotateZOp(precision=UsdGeom.XformOp.PrecisionDouble).GetAttr().SetSpline(spline)
    stage.GetRootLayer().Save()
    return path


def blocked_camera(path: Path) -> Path:
    """/Cam on CAMERA_PATH with a rotateZ op whose samples hold a value block at 30."""
    stage, cam = stage_with(path, CAMERA_FRAMES, CAMERA_PATH)
    rotate = cam.AddRotateZOp()
    rotate.Set(10.0, 0)
    rotate.GetAttr().Set(Sdf.ValueBlock(), 30)
    rotate.Set(40.0, 60)
    stage.GetRootLayer().Save()
    return path


def linear3x3(stage: Usd.Stage, prim: str, times: np.ndarray) -> np.ndarray:
    """The rotation and scale part of the prim's local transform at each time."""
    xform = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.array([np.array(xform.GetLocalTransformation(float(t)))[:3, :3] for t in times])


def warp_of(result: retime.FileResult, old: list[float]):
    """W from the evened track's old and new key times (what ``even`` says it did)."""
    (lead,) = [t for t in result.tracks if t.changed and "times_after" in t.outcome]
    new = np.asarray(lead.outcome["times_after"])
    return lambda s: np.interp(s, np.asarray(old, float), new), new


# ---- the paper's keys --------------------------------------------------------------------------


def test_paper_keys_become_even_as_a_spline(tmp_path: Path) -> None:
    stage, _ = stage_with(tmp_path / "paper.usda", UNEVEN, PAPER)
    stage.GetRootLayer().Save()
    out = tmp_path / "paper_even.usda"
    (track,) = retime.even_file(tmp_path / "paper.usda", out, usd_output="spline").tracks
    assert track.changed
    written = open_stage(out)
    prim = written.GetPrimAtPath("/Cam")
    axes = []
    for axis in "XYZ":
        knots = list(prim.GetAttribute(f"xformOp:translate{axis}").GetSpline().GetKnots().values())
        axes.append(knots)
    times = np.array([k.GetTime() for k in axes[0]])
    values = np.array([[k.GetValue() for k in a] for a in axes]).T
    ins = np.array([[k.GetPreTanSlope() for k in a] for a in axes]).T
    outs = np.array([[k.GetPostTanSlope() for k in a] for a in axes]).T
    assert np.array_equal(values, np.asarray(PAPER, float))
    assert times[0] == 0 and times[-1] == 60 and (np.diff(times) > 0).all()
    curve = Curve("even", "even", "file", times, values, hermite_coeffs(times, values, ins, outs))
    assert measure(curve).values["speed_cv"] <= 0.1


def test_baked_samples_keep_every_key_at_its_new_time(tmp_path: Path) -> None:
    stage, _ = stage_with(tmp_path / "paper.usda", UNEVEN, PAPER)
    stage.GetRootLayer().Save()
    out = tmp_path / "baked.usda"
    result = retime.even_file(tmp_path / "paper.usda", out)
    _, new = warp_of(result, UNEVEN)
    written = open_stage(out)
    attr = written.GetPrimAtPath("/Cam").GetAttribute("xformOp:translate")
    samples = attr.GetTimeSamples()
    assert samples[0] == 0 and samples[-1] == 60
    for t, value in zip(new, PAPER, strict=True):
        assert t in samples
        assert list(attr.Get(float(t))) == value
    assert set(range(61)) <= set(samples)  # and every frame between


# ---- the camera: other ops follow the warp -----------------------------------------------------


@pytest.mark.parametrize(
    "output", [{}, {"usd_output": "spline"}, {"override": True}], ids=["samples", "spline", "over"]
)
def test_the_camera_keeps_its_orientation_at_each_point_of_the_path(
    tmp_path: Path, output: dict
) -> None:
    src = camera(tmp_path / "camera.usda")
    out = tmp_path / "camera_even.usda"
    result = retime.even_file(src, out, **output)
    warp, _ = warp_of(result, CAMERA_FRAMES)
    s = np.linspace(0, 96, 385)
    before = linear3x3(open_stage(src), "/Cam", s)
    stage = open_stage(out)
    after = linear3x3(stage, "/Cam", warp(s))
    assert np.abs(after - before).max() < 1e-5  # float3 rotate values
    # the original rotation at the new times would be far off
    assert np.abs(linear3x3(open_stage(src), "/Cam", warp(s)) - before).max() > 0.1
    # per prim, the child (no translation of its own) keeps its spline
    arm = stage.GetPrimAtPath("/Cam/Arm").GetAttribute("xformOp:rotateZ").GetSpline()
    assert [k.GetTime() for k in arm.GetKnots().values()] == [t for t, _ in ARM_KNOTS]
    assert validation_errors(stage) <= validation_errors(open_stage(src))


def test_one_warp_moves_the_whole_stage(tmp_path: Path) -> None:
    src = camera(tmp_path / "camera.usda")
    out = tmp_path / "rig.usda"
    result = retime.even_file(src, out, warp="animation", lead="/Cam")
    warp, _ = warp_of(result, CAMERA_FRAMES)
    s = np.linspace(0, 96, 385)
    stages = open_stage(src), open_stage(out)
    before, after = (st.GetPrimAtPath("/Cam/Arm").GetAttribute("xformOp:rotateZ") for st in stages)
    assert after.GetSpline().GetCurveType() == Ts.CurveTypeBezier
    moved = np.array([after.Get(float(t)) for t in warp(s)])
    original = np.array([before.Get(float(t)) for t in s])
    assert np.abs(moved - original).max() < 1e-9
    with pytest.raises(retime.RetimeError, match="no animated translation of '/Nope'"):
        retime.even_file(src, tmp_path / "x.usda", warp="animation", lead="/Nope")


def test_snap_frames_uses_the_stage_frame(tmp_path: Path) -> None:
    stage, _ = stage_with(tmp_path / "tc48.usda", [2 * t for t in UNEVEN], PAPER, tcps=48)
    stage.GetRootLayer().Save()
    out = tmp_path / "tc48_even.usda"
    (track,) = retime.even_file(
        tmp_path / "tc48.usda", out, snap_frames=True, usd_output="spline"
    ).tracks
    times = np.asarray(track.outcome["times_after"])
    assert np.array_equal(times % 2, np.zeros(6))  # a frame is 48 / 24 = 2 time codes
    assert track.outcome["speed_cv_after"] <= 0.1


def test_a_held_spline_moves_with_the_warp(tmp_path: Path) -> None:
    """A prim's second translate op, a held spline, is warped with the first; its keys stay
    held (baking them into linearly interpolated samples is refused, in one line)."""
    stage, cam = stage_with(tmp_path / "held.usda", UNEVEN, PAPER)
    spline = Ts.Spline("double")
    for t, v in ((0, 0.0), (12, 1.0), (50, 2.0)):
        spline.SetKnot(Ts.Knot("double", time=t, value=v, nextInterp=Ts.InterpHeld))
    attr = cam.AddTranslateXOp(opSuffix="pivot", precision=UsdGeom.XformOp.PrecisionDouble)
    attr.GetAttr().SetSpline(spline)
    stage.GetRootLayer().Save()
    out = tmp_path / "held_even.usda"
    result = retime.even_file(tmp_path / "held.usda", out, usd_output="spline")
    assert [(t.interpolation, t.changed) for t in result.tracks] == [
        ("LINEAR", True),
        ("STEP", True),
    ]
    warp, _ = warp_of(result, UNEVEN)
    written = open_stage(out)
    moved = written.GetPrimAtPath("/Cam").GetAttribute("xformOp:translateX:pivot")
    knots = list(moved.GetSpline().GetKnots().values())
    assert [k.GetTime() for k in knots] == pytest.approx(warp(np.array([0, 12, 50.0])))
    assert {k.GetNextInterpolation() for k in knots} == {Ts.InterpHeld}
    with pytest.raises(retime.RetimeError, match=r"held \(STEP\) keys cannot be baked"):
        retime.even_file(tmp_path / "held.usda", tmp_path / "baked.usda")


def test_an_op_with_a_value_block_stays_as_it_is(tmp_path: Path) -> None:
    """A rotate op whose samples hold a value block cannot be moved exactly: it is left as it
    is, and the rest of the stage is written."""
    blocked_camera(tmp_path / "blocked.usda")
    out = tmp_path / "blocked_even.usda"
    result = retime.even_file(tmp_path / "blocked.usda", out)
    assert next(t for t in result.tracks if t.path == "translation").changed
    written = open_stage(out)
    attr = written.GetPrimAtPath("/Cam").GetAttribute("xformOp:rotateZ")
    assert attr.GetTimeSamples() == [0, 30, 60]


def test_the_ops_that_follow_the_warp_are_reported_with_it(tmp_path: Path) -> None:
    """The camera's rotate op is no track of its own (retime keeps rotations as they are) but
    moves with the warp: even reports it changed, warped by the lead; an op whose value block
    keeps it from moving stays listed as kept, and says why."""
    src = camera(tmp_path / "camera.usda")
    result = retime.even_file(src, tmp_path / "camera_even.usda")
    (rotate,) = [t for t in result.tracks if t.label == "xformOp:rotateXYZ"]
    assert rotate.changed and rotate.outcome == {"warped_by": "/Cam translation"}
    blocked_camera(tmp_path / "blocked.usda")
    result = retime.even_file(tmp_path / "blocked.usda", tmp_path / "blocked_even.usda")
    (kept,) = [t for t in result.tracks if t.label == "xformOp:rotateZ"]
    assert not kept.changed and kept.reason.startswith("kept as it is: a value block")
    # the smooth command, which moves no key times, still keeps it as it is
    (smoothed,) = [
        t
        for t in retime.inspect_file(tmp_path / "blocked.usda").tracks
        if t.label == "xformOp:rotateZ"
    ]
    assert smoothed.reason.startswith("rotation op: kept as it is")


def test_the_detail_lines_name_what_follows_the_warp(tmp_path: Path) -> None:
    """``even --dry-run -v`` gives one line per track; an op that only follows the warp has
    no keys of its own to count, and says by which track it is moved."""
    src = camera(tmp_path / "camera.usda")
    proc = cli("even", src, "-o", tmp_path / "o.usda", "--dry-run", "-v")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "  /Cam euler [xformOp:rotateXYZ]: even (warped with /Cam translation)" in lines
    assert len(lines) == 4 and not proc.stderr


def test_an_op_that_follows_is_bounded_by_max_samples(tmp_path: Path) -> None:
    """The warp reads a kept op's every sample: more than ``--max-samples`` of them is one
    error line, before they are read, and nothing is written."""
    stage, cam = stage_with(tmp_path / "dense.usda", UNEVEN, PAPER)
    rotate = cam.AddRotateZOp()
    for t in range(61):
        rotate.Set(float(t), t)
    stage.GetRootLayer().Save()
    out = tmp_path / "out" / "dense_even.usda"
    proc = cli("even", tmp_path / "dense.usda", "-o", out, "--max-samples", "50")
    assert proc.returncode == 1
    (line,) = proc.stderr.splitlines()
    assert "61 samples, more than --max-samples (50)" in line and "/Cam.xformOp:rotateZ" in line
    assert not out.exists()
    proc = cli("even", tmp_path / "dense.usda", "-o", out, "--max-samples", "100")
    assert proc.returncode == 0, proc.stderr
