"""Samples just off whole frames: exporters write frame times with float noise.

One SkelAnimation of the usd-wg assets has 3,023 samples at 1.0000000522 ... 3023.00016 (frame
times scaled by about 1 + 5.2e-8). Baking must take such a sample for its frame, not add the
frame beside it: a track keyed at every frame, noise or not, bakes to its own keys and is
reported unchanged. The stages are built here with that property, for a SkelAnimation (the
same scale) and a translate op (random noise of ~1e-7 relative), long enough that the noise of
the last frames (3e-5 frames) is far above the float error of the arithmetic.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt
from support.cli import assert_no_traceback, retime

from retime.formats.usd.baking import bake_times, snap_distance

#: Samples of the stages built here (frames 1 ... N, each just off its frame).
N = 300
#: The usd-wg SkelAnimation's drift: 3023 * (1 + 5.2e-8) = 3023.000157.
SCALE = 1 + 5.2e-8
JOINTS = ["Hip", "Hip/Knee", "Hip/Knee/Foot"]


def noisy_frames(n: int = N, seed: int = 3) -> np.ndarray:
    """Frames 1 ... n with random relative noise of ~1e-7 (strictly increasing)."""
    frames = np.arange(1, n + 1, dtype=np.float64)
    return frames * (1 + np.random.default_rng(seed).normal(0, 1e-7, n))


def build_stage(path: Path) -> Path:
    """A SkelAnimation (two moving joints, rotations) at ``k * SCALE`` and a translate op
    at noisy frames, both keyed at every frame 1 ... N."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    UsdSkel.Root.Define(stage, "/Rig")
    anim = UsdSkel.Animation.Define(stage, "/Rig/Anim")
    anim.GetJointsAttr().Set(JOINTS)
    for k in range(1, N + 1):
        moves = [Gf.Vec3f(np.sin(0.05 * k), 0, 0), Gf.Vec3f(0, np.cos(0.03 * k), 0)]
        anim.GetTranslationsAttr().Set(Vt.Vec3fArray([*moves, Gf.Vec3f(0, 1, 0)]), k * SCALE)
        anim.GetRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0)] * 3), k * SCALE)
    op = UsdGeom.Xform.Define(stage, "/Rig/Mover").AddTranslateOp()
    for k, t in enumerate(noisy_frames().tolist(), start=1):
        op.Set(Gf.Vec3d(np.sin(0.02 * k), 0.5 * k, 0), t)
    stage.Save()
    return path


def sample_times(path: Path, prim: str, attr: str) -> np.ndarray:
    stage = Usd.Stage.Open(str(path))
    return np.array(stage.GetPrimAtPath(prim).GetAttribute(attr).GetTimeSamples())


def run(*args) -> dict:
    proc = retime(*args, "--json")
    assert proc.returncode == 0, proc.stderr
    assert_no_traceback(proc)
    (result,) = json.loads(proc.stdout)["files"]
    return result


# ------------------------------------------------------------------------- bake_times


@pytest.mark.parametrize("keys", [np.arange(1, 3024) * SCALE, noisy_frames(3023)])
def test_keys_just_off_every_frame_bake_to_themselves(keys):
    times, at_keys = bake_times(keys, 1.0)
    assert np.array_equal(times, keys)
    assert np.array_equal(at_keys, np.arange(keys.size))


def test_sub_frames_are_added_between_noisy_keys_not_beside_them():
    keys = np.arange(1, 3024) * SCALE
    times, at_keys = bake_times(keys, 1.0, samples_per_frame=2)
    assert times.size == 2 * keys.size - 1  # one half-frame between each two keys
    assert np.array_equal(times[at_keys], keys)
    assert np.array_equal(times[1::2], np.arange(1, 3023) + 0.5)


def test_sparse_keys_just_off_frames_get_the_frames_between():
    keys = np.array([1.0000001, 10.0000005, 20.00002])
    times, at_keys = bake_times(keys, 1.0)
    grid = [*range(2, 10), *range(11, 20)]
    assert np.array_equal(times, np.sort([*keys, *grid]))
    assert np.array_equal(times[at_keys], keys)


def test_a_key_farther_off_than_the_tolerance_keeps_its_frame():
    """Off by more than its time's float noise (:func:`snap_distance`), a key is a sub-frame
    key: the frame stays."""
    off = 2 * float(snap_distance(np.array([5.0]), 1.0)[0])
    keys = np.array([0.0, 5.0 + off, 10.0])
    times, _ = bake_times(keys, 1.0)
    assert 5.0 in times and keys[1] in times


def test_a_key_near_a_sub_frame_does_not_take_its_place():
    """A key 0.002 frames after a quarter frame (where ``even`` may put one) leaves the
    quarter frame's sample on the curve: a hundredth of a step is far more than float noise."""
    keys = np.array([40.0, 44.752, 50.0])
    times, _ = bake_times(keys, 1.0, samples_per_frame=4)
    assert 44.75 in times and 44.752 in times
    assert snap_distance(np.array([44.75]), 0.25)[0] < 0.002 / 10


# ------------------------------------------------------------------- smooth, end to end


def test_noisy_skeleton_and_op_are_unchanged_and_copied(tmp_path):
    src = build_stage(tmp_path / "noisy.usdc")
    out = tmp_path / "out.usdc"
    result = run("smooth", src, "-o", out)
    assert result["changed"] == []
    unchanged = {(t["target"], t["label"]) for t in result["unchanged"]}
    assert unchanged == {
        ("/Rig/Anim[Hip]", "translations"),
        ("/Rig/Anim[Hip/Knee]", "translations"),
        ("/Rig/Mover", "xformOp:translate"),
    }
    for track in result["unchanged"]:
        assert track["reason"].startswith("unchanged: every key is a baked sample")
    assert out.read_bytes() == src.read_bytes()


def test_inspect_says_the_noisy_tracks_are_unchanged(tmp_path):
    src = build_stage(tmp_path / "noisy.usdc")
    result = run("inspect", src)
    reasons = {(t["target"], t["label"]): t["reason"] for t in result["tracks"]}
    assert reasons[("/Rig/Mover", "xformOp:translate")].startswith("unchanged:")
    assert reasons[("/Rig/Anim[Hip]", "translations")].startswith("unchanged:")


def test_noisy_stage_at_sub_frames_keeps_its_key_times(tmp_path):
    src = build_stage(tmp_path / "noisy.usdc")
    out = tmp_path / "out.usdc"
    result = run("smooth", src, "-o", out, "--samples-per-frame", "2", "--include-baked")
    assert len(result["changed"]) == 3
    for prim, attr in (("/Rig/Anim", "translations"), ("/Rig/Mover", "xformOp:translate")):
        before, after = sample_times(src, prim, attr), sample_times(out, prim, attr)
        assert after.size == 2 * N - 1, (prim, after.size)
        assert np.array_equal(after[::2], before)
