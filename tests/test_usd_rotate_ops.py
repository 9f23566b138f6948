"""USD Euler rotation and scale ops reduced by ``retime reduce``, measured by pxr.

Every check evaluates the written stage with OpenUSD itself
(``UsdGeom.Xformable.ComputeLocalToWorldTransform``), an implementation independent of
retime's, and measures a rotation's error as the angle of the rotation between the input's
and the output's matrices (geodesic), not per Euler channel.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES
from pxr import Gf, Usd, UsdGeom

import retime
from retime.formats.usd.model import EULER_OPS, split_ops
from retime.formats.usd.reader import read

ORDERS = sorted(k[len("rotate") :] for k in EULER_OPS if len(k) == 9)


def world(path: Path, prim: str, times: np.ndarray) -> np.ndarray:
    """``(n, 4, 4)`` local-to-world matrices of ``prim`` at ``times``, as pxr computes them."""
    stage = Usd.Stage.Open(str(path))
    xformable = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.array([np.array(xformable.ComputeLocalToWorldTransform(float(t))) for t in times])


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees of the rotation between the rotation parts of ``a`` and ``b`` (scale divided
    out of each row: USD's row-vector matrices)."""
    ra = a[:, :3, :3] / np.linalg.norm(a[:, :3, :3], axis=2, keepdims=True)
    rb = b[:, :3, :3] / np.linalg.norm(b[:, :3, :3], axis=2, keepdims=True)
    cos = (np.einsum("nij,nij->n", ra, rb) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def scales(m: np.ndarray) -> np.ndarray:
    return np.linalg.norm(m[:, :3, :3], axis=2)


def attribute(path: Path, prim: str, name: str) -> tuple[Usd.Stage, Usd.Attribute]:
    """The stage (which must outlive its attributes) and ``prim.name`` on it."""
    stage = Usd.Stage.Open(str(path))
    return stage, stage.GetPrimAtPath(prim).GetAttribute(name)


def sample_times(path: Path, prim: str, op: str) -> np.ndarray:
    _, attr = attribute(path, prim, op)
    return np.array(attr.GetTimeSamples())


@pytest.mark.parametrize("kind", ORDERS)
def test_split_ops_are_the_op_at_subframes(kind: str) -> None:
    """A multi-axis Euler op and the single-axis ops :func:`split_ops` names for it give
    pxr's same matrix at every time, sub-frames included (each channel is interpolated on
    its own either way)."""
    stage = Usd.Stage.CreateInMemory()
    whole = UsdGeom.Xformable(stage.DefinePrim("/Whole", "Xform"))
    split = UsdGeom.Xformable(stage.DefinePrim("/Split", "Xform"))
    op = whole.AddXformOp(getattr(UsdGeom.XformOp, f"TypeRotate{kind}"))
    keys = {0.0: (10.0, 170.0, -35.0), 4.0: (95.0, -60.0, 220.0), 9.0: (-40.0, 15.0, 5.0)}
    for time, value in keys.items():
        op.Set(Gf.Vec3f(*value), time)
    names, order = split_ops(f"xformOp:rotate{kind}", f"rotate{kind}")
    axis_ops = {}
    for name in order:
        axis = name[len("xformOp:rotate")]
        axis_ops[axis] = split.AddXformOp(getattr(UsdGeom.XformOp, f"TypeRotate{axis}"))
    for time, value in keys.items():
        for column, name in enumerate(names):
            axis_ops[name[-1]].Set(value[column], time)
    for time in np.linspace(-1.0, 10.0, 45):
        a = np.array(whole.ComputeLocalToWorldTransform(float(time)))
        b = np.array(split.ComputeLocalToWorldTransform(float(time)))
        assert np.abs(a - b).max() < 1e-6, (kind, time)


def test_blender_cube_spline_near_authored_keys(tmp_path: Path) -> None:
    """Blender's cube (rotation keyed at frames 6, 31, 56, scale at 21, 51; exported as 52
    and 32 samples) comes back as splines of about its authored keys (and one for the hold
    before them), within the tolerances at every sample of the input."""
    src = BLENDER_FIXTURES / "object.usda"
    dst = tmp_path / "cube.usda"
    result = retime.reduce_file(src, dst, usd_output="spline")
    assert result.error is None, result.error
    stage = Usd.Stage.Open(str(dst))
    cube = stage.GetPrimAtPath("/root/Cube")
    order = list(cube.GetAttribute("xformOpOrder").Get())
    rotations = ["xformOp:rotateZ", "xformOp:rotateY", "xformOp:rotateX"]
    assert order[order.index(rotations[0]) :][:3] == rotations
    knots = {n: len(cube.GetAttribute(n).GetSpline().GetKnots()) for n in order}
    assert max(knots[n] for n in rotations) <= 5  # authored 3, plus the hold from frame 1
    # authored 2, plus the hold's start and a knot that keeps the spline flat through it
    assert max(knots[f"xformOp:scale{a}"] for a in "XYZ") <= 5
    # at every frame, also those of a hold that USD stores as its two ends (the cube's
    # rotation: samples at 1 and 6; its scale: 1 and 21)
    times = np.arange(1.0, 62.0)
    a, b = world(src, "/root/Cube", times), world(dst, "/root/Cube", times)
    assert angles(a, b).max() <= 0.05
    assert np.abs(scales(a) - scales(b)).max() <= 1e-4 * 1.001
    assert np.abs(a[:, 3, :3] - b[:, 3, :3]).max() <= 1e-4 * 1.001


@pytest.mark.parametrize("scene, prim", [("object", "/root/Cube"), ("camera", "/root/Camera")])
def test_blender_samples_within_tolerance_at_subframes(tmp_path: Path, scene, prim) -> None:
    """Reduced to the fewest time samples (the default), the rotation's geodesic error stays
    within ``--angle-tolerance`` at every quarter frame, not only at the samples; but where
    the input's angles wrap from +180 to -180 degrees between two frames, which pxr plays as
    a spin of nearly a whole turn: the output turns the short way there."""
    src = BLENDER_FIXTURES / f"{scene}.usda"
    dst = tmp_path / f"{scene}.usda"
    result = retime.reduce_file(src, dst, angle_tolerance=1.0, tolerance=0.01, scale_tolerance=0.01)
    assert result.error is None, result.error
    before = sample_times(src, prim, "xformOp:rotateXYZ")
    after = sample_times(dst, prim, "xformOp:rotateXYZ")
    assert after.size < before.size
    times = np.arange(1.0, 60.01, 0.25)
    a, b = world(src, prim, times), world(dst, prim, times)
    angle = angles(a, b)
    values = _values(src, prim, before)
    jumps = before[:-1][(np.abs(np.diff(values, axis=0)) > 180).any(axis=1)]
    assert jumps.size  # the fixture has a wrap, so this checks something
    wrap = np.zeros(times.size, dtype=bool)
    for start in jumps:
        wrap |= (times > start) & (times < start + 1)
    assert angle[~wrap].max() <= 1.0
    assert np.abs(a[:, 3, :3] - b[:, 3, :3]).max() <= 0.01
    # across the wrap the output stays near the two frames' rotations (no spin)
    ends = world(dst, prim, np.array([jumps[0], jumps[0] + 1]))
    middle = world(dst, prim, np.array([jumps[0] + 0.5]))
    assert angles(middle, ends[:1])[0] <= angles(ends[:1], ends[1:])[0] + 1.0


def _values(path: Path, prim: str, times: np.ndarray) -> np.ndarray:
    _, attr = attribute(path, prim, "xformOp:rotateXYZ")
    return np.array([tuple(attr.Get(float(t))) for t in times])


def _euler_stage(path: Path, kind: str, frames: int = 97) -> None:
    """A prim whose ``rotate{kind}`` op swings through large angles on all three axes, sampled
    at every frame, beside a translate op."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    xformable = UsdGeom.Xformable(stage.DefinePrim("/Thing", "Xform"))
    move = xformable.AddTranslateOp()
    op = xformable.AddXformOp(getattr(UsdGeom.XformOp, f"TypeRotate{kind}"))
    for frame in range(frames):
        u = frame / (frames - 1)
        op.Set(
            Gf.Vec3f(
                80 * math.sin(2 * math.pi * u),
                70 * math.sin(3 * math.pi * u + 0.4),
                120 * math.cos(math.pi * u),
            ),
            frame,
        )
        move.Set(Gf.Vec3d(u, 0.0, 0.0), frame)
    stage.Save()


@pytest.mark.parametrize("kind", ["XYZ", "ZXY"])
@pytest.mark.parametrize("tolerance", [0.2, 0.5, 2.0])
def test_geodesic_error_within_angle_tolerance(tmp_path: Path, kind: str, tolerance) -> None:
    """The angle tolerance bounds the rotation's own angle (pxr's matrices), at every quarter
    frame, on a large three-axis Euler motion, for samples and (at the input's samples) for
    splines; and fewer keys are kept."""
    src = tmp_path / "in.usda"
    _euler_stage(src, kind)
    op = f"xformOp:rotate{kind}"
    samples = tmp_path / "samples.usda"
    spline = tmp_path / "spline.usda"
    assert retime.reduce_file(src, samples, angle_tolerance=tolerance).error is None
    assert (
        retime.reduce_file(src, spline, angle_tolerance=tolerance, usd_output="spline").error
        is None
    )
    assert sample_times(samples, "/Thing", op).size < 97
    quarter = np.arange(0.0, 96.01, 0.25)
    error = angles(world(src, "/Thing", quarter), world(samples, "/Thing", quarter))
    assert error.max() <= tolerance
    frames = np.arange(0.0, 97.0)
    error = angles(world(src, "/Thing", frames), world(spline, "/Thing", frames))
    assert error.max() <= tolerance
    _, knots = attribute(spline, "/Thing", "xformOp:rotateX")
    assert len(knots.GetSpline().GetKnots()) < 97


def test_other_operations_keep_rotation_and_scale_ops(tmp_path: Path) -> None:
    """``smooth`` and ``bake`` list the rotation and scale ops as reduce-only, with their
    key counts; ``reduce`` alone makes tracks of them."""
    asset = read(BLENDER_FIXTURES / "object.usda")
    ops = {t.label: t for t in asset.tracks}
    rotation, scale = ops["xformOp:rotateXYZ"], ops["xformOp:scale"]
    assert rotation.path == "euler" and rotation.components == 3 and rotation.keys == 52
    assert scale.path == "scale" and scale.keys == 32
    for track in (rotation, scale):
        assert track.reduce_only and track.follows
        assert "only retime reduce changes it" in track.unsupported
    dst = tmp_path / "smoothed.usda"
    result = retime.smooth_file(BLENDER_FIXTURES / "object.usda", dst, include_baked=True)
    assert result.error is None, result.error
    stage = Usd.Stage.Open(str(dst))
    source = Usd.Stage.Open(str(BLENDER_FIXTURES / "object.usda"))
    for name in ("xformOp:rotateXYZ", "xformOp:scale"):
        old = source.GetPrimAtPath("/root/Cube").GetAttribute(name)
        new = stage.GetPrimAtPath("/root/Cube").GetAttribute(name)
        assert old.GetTimeSamples() == new.GetTimeSamples()
        assert [old.Get(t) for t in old.GetTimeSamples()] == [
            new.Get(t) for t in new.GetTimeSamples()
        ]


def test_unwrapped_angles_are_the_same_rotation() -> None:
    """The reader's unwrapped Euler keys (a whole turn added where Blender wraps at 180
    degrees) are the file's rotation at every key."""
    src = BLENDER_FIXTURES / "object.usda"
    (track,) = [t for t in read(src).tracks if t.label == "xformOp:rotateXYZ"]
    raw = _values(src, "/root/Cube", track.times)
    assert not np.allclose(raw, track.values)  # some were unwrapped
    assert np.abs(np.diff(track.values, axis=0)).max() < 180
    turns = (track.values - raw) / 360.0
    assert np.allclose(turns, np.round(turns), atol=1e-6)


def test_single_axis_rotate_and_scale_ops(tmp_path: Path) -> None:
    """``rotateY`` and ``scaleX`` ops are tracks of one column each, reduced in place."""
    src = tmp_path / "in.usda"
    stage = Usd.Stage.CreateNew(str(src))
    xformable = UsdGeom.Xformable(stage.DefinePrim("/Thing", "Xform"))
    turn = xformable.AddXformOp(UsdGeom.XformOp.TypeRotateY, UsdGeom.XformOp.PrecisionFloat)
    grow = xformable.AddXformOp(UsdGeom.XformOp.TypeScaleX, UsdGeom.XformOp.PrecisionFloat)
    for frame in range(49):
        turn.Set(3.0 * frame, frame)  # a straight line: two samples are enough
        grow.Set(1.0 + 0.01 * frame, frame)
    stage.Save()
    dst = tmp_path / "out.usda"
    assert retime.reduce_file(src, dst).error is None
    stage = Usd.Stage.Open(str(dst))
    out = stage.GetPrimAtPath("/Thing")
    assert len(out.GetAttribute("xformOp:rotateY").GetTimeSamples()) == 2
    assert len(out.GetAttribute("xformOp:scaleX").GetTimeSamples()) == 2
    times = np.arange(0.0, 48.01, 0.5)
    a, b = world(src, "/Thing", times), world(dst, "/Thing", times)
    assert angles(a, b).max() <= 0.05
    assert np.abs(a - b).max() < 1e-5


def test_orient_samples_within_angle_tolerance_at_subframes(tmp_path: Path) -> None:
    """Blender's orient export (52 quaternion samples) as fewer samples, which pxr slerps:
    within ``--angle-tolerance`` of the input at every eighth of a frame; with splines it is
    left alone with the reason (USD has no quaternion splines)."""
    src = BLENDER_FIXTURES / "object_tos.usda"
    dst = tmp_path / "tos.usda"
    assert retime.reduce_file(src, dst, angle_tolerance=1.0).error is None
    before = sample_times(src, "/root/Cube", "xformOp:orient")
    after = sample_times(dst, "/root/Cube", "xformOp:orient")
    assert after.size < before.size / 2
    times = np.arange(1.0, 61.01, 0.125)
    error = angles(world(src, "/root/Cube", times), world(dst, "/root/Cube", times))
    assert error.max() <= 1.0
    _, attr = attribute(dst, "/root/Cube", "xformOp:orient")
    assert attr.GetTypeName() == "quatf"
    result = retime.reduce_file(src, tmp_path / "spline.usda", usd_output="spline")
    (orient,) = [t for t in result.tracks if t.label == "xformOp:orient"]
    assert not orient.changed and "not quaternions" in orient.note


def _parts(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translation rows, rotations and singular values (scales) of ``(n, 4, 4)`` matrices."""
    u, s, vt = np.linalg.svd(m[:, :3, :3])
    return m[:, 3, :3], u @ vt, s


@pytest.mark.parametrize("tolerances", [(1.0, 0.01, 0.01), (3.0, 0.03, 0.03)])
def test_matrix_op_fewest_samples_within_every_tolerance(tmp_path: Path, tolerances) -> None:
    """Blender's MAT export (one ``xformOp:transform``, 61 samples) as fewer samples whose
    rotation, scale and translation all stay within their tolerances at every quarter frame
    (pxr interpolates matrix samples component-wise, and so does the fit)."""
    angle, distance, scale = tolerances
    src = BLENDER_FIXTURES / "object_mat.usda"
    dst = tmp_path / "mat.usda"
    result = retime.reduce_file(
        src, dst, angle_tolerance=angle, tolerance=distance, scale_tolerance=scale
    )
    assert result.error is None, result.error
    notes = {t.path: t for t in result.tracks}
    assert notes["transform"].changed
    assert "reduced as a whole" in notes["translation"].note
    before = sample_times(src, "/root/Cube", "xformOp:transform")
    after = sample_times(dst, "/root/Cube", "xformOp:transform")
    assert after.size < 0.8 * before.size
    times = np.arange(1.0, 61.01, 0.25)
    (ta, ra, sa), (tb, rb, sb) = (_parts(world(p, "/root/Cube", times)) for p in (src, dst))
    cos = (np.einsum("nij,nij->n", ra, rb) - 1.0) / 2.0
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() <= angle
    assert np.abs(sa - sb).max() <= scale
    assert np.linalg.norm(ta - tb, axis=1).max() <= distance


def test_matrix_op_kept_by_the_other_operations(tmp_path: Path) -> None:
    """``smooth`` keeps changing only the matrix's translation row; its whole-matrix track is
    listed as reduce's."""
    src = BLENDER_FIXTURES / "object_mat.usda"
    result = retime.smooth_file(src, tmp_path / "out.usda", include_baked=True, samples_per_frame=2)
    assert result.error is None, result.error
    (whole,) = [t for t in result.tracks if t.path == "transform"]
    assert not whole.changed and "only retime reduce changes it" in whole.note
    assert [t.path for t in result.tracks if t.changed] == ["translation"]


def test_rotation_op_no_track_can_hold_stays_listed(tmp_path: Path) -> None:
    """A rotation op with a NaN sample or more samples than ``--max-samples`` is listed as
    kept, as before, and the file is not refused: every operation keeps it as it is."""
    src = tmp_path / "bad.usda"
    stage = Usd.Stage.CreateNew(str(src))
    xformable = UsdGeom.Xformable(stage.DefinePrim("/Thing", "Xform"))
    bad = xformable.AddRotateXYZOp()
    many = xformable.AddXformOp(UsdGeom.XformOp.TypeRotateZ, opSuffix="many")
    for frame in range(10):
        bad.Set(Gf.Vec3f(float("nan") if frame == 4 else frame, 0, 0), frame)
        many.Set(float(frame), frame)
    stage.Save()
    tracks = {t.label: t for t in read(src).tracks}
    assert not tracks["xformOp:rotateXYZ"].reduce_only
    assert tracks["xformOp:rotateXYZ"].values.shape == (10, 0)
    result = retime.reduce_file(src, tmp_path / "out.usda", max_samples=5)
    assert result.error is None, result.error
    assert not any(t.changed for t in result.tracks)
