"""``retime bake``: cubic curves written as LINEAR keys, checked where they play.

The reference is the input as an independent player plays it: three.js (GLTFLoader's
CUBICSPLINE interpolant) for glTF, pxr's own spline evaluation for USD. The output is played
by the same player, at every quarter frame of 24 fps and at a thousand random times, not only
at the times retime checked; nothing of retime's Hermite code is used to judge it.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES, CESIUM_GLB
from support import gltf_decode as dec
from support import node_tools
from support.cli import retime
from support.reduce_play import SLACK, TOLERANCE, deviation

SPARSE = ["object_sparse.glb", "camera_sparse.glb", "armature_sparse.glb"]


def _times(first: float, last: float, seed: int = 7) -> np.ndarray:
    """Every quarter frame of 24 fps from ``first`` to ``last`` and a thousand random times."""
    quarter = np.arange(first, last, 1.0 / 96.0)
    rng = np.random.default_rng(seed)
    return np.unique(np.concatenate([quarter, rng.uniform(first, last, 1000), [last]]))


def _played(path: Path, times: np.ndarray) -> dict[tuple[int, int], dict]:
    sample = node_tools.three_sample(path, times.tolist())
    return {(c["index"], t["channel"]): t for c in sample["clips"] for t in c["tracks"]}


def _worst(src: Path, dst: Path) -> dict[tuple[int, int], tuple[str, float]]:
    """Per channel of ``src``: its path and the worst deviation of ``dst`` from it, both as
    three.js plays them, over :func:`_times` of the channel's own key range."""
    worst = {}
    for key, ch in dec.channels(dec.load(src)).items():
        times = _times(float(ch.times[0]), float(ch.times[-1]))
        before = np.asarray(_played(src, times)[key]["values"], dtype=np.float64)
        after = np.asarray(_played(dst, times)[key]["values"], dtype=np.float64)
        worst[key] = (ch.path, float(deviation(ch.path, after, before).max()))
    return worst


def _bake(src: Path, dst: Path, *args: str) -> dict:
    proc = retime("bake", src, "-o", dst, "--json", *args)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    return json.loads(proc.stdout)


@pytest.mark.parametrize("name", SPARSE)
def test_cubic_exports_play_within_tolerance_at_sub_frames(name: str, tmp_path: Path) -> None:
    """Blender's sparse (CUBICSPLINE) exports: every channel becomes LINEAR and plays within
    the default tolerance of the file's own curve between the checked times too."""
    src = BLENDER_FIXTURES / name
    dst = tmp_path / name
    doc = _bake(src, dst)
    assert doc["files"][0]["error"] is None
    assert set(dec.interpolations(dec.raw_json(dst))) == {"LINEAR"}
    for key, (path, worst) in _worst(src, dst).items():
        assert worst <= TOLERANCE[path] * (1 + SLACK), (name, key, path, worst)


def test_a_reduced_rig_plays_within_a_looser_tolerance(tmp_path: Path) -> None:
    """CesiumMan reduced to CUBICSPLINE, then baked at 1 mm and 0.5°: its 19 joints play
    within those tolerances of the reduced file's curves."""
    reduced = tmp_path / "reduced.glb"
    assert retime("reduce", CESIUM_GLB, "-o", reduced).returncode == 0
    assert "CUBICSPLINE" in dec.interpolations(dec.raw_json(reduced))
    dst = tmp_path / "baked.glb"
    _bake(reduced, dst, "--tolerance", "0.001", "--angle-tolerance", "0.5")
    tolerance = {"translation": 1e-3, "rotation": 0.5, "scale": 1e-4, "weights": 1e-3}
    worst = _worst(reduced, dst)
    assert worst
    for key, (path, err) in worst.items():
        assert err <= tolerance[path] * (1 + SLACK), (key, path, err)


def test_linear_keys_at_every_frame_are_unchanged(tmp_path: Path) -> None:
    """A file that is LINEAR already plays the same everywhere: every track is unchanged and
    the output is the input's bytes."""
    src = BLENDER_FIXTURES / "object_sampled.glb"
    dst = tmp_path / "out.glb"
    result = _bake(src, dst)["files"][0]
    assert not result["changed"] and not result["skipped"] and len(result["unchanged"]) == 3
    assert dst.read_bytes() == src.read_bytes()


def test_baking_a_baked_file_again_changes_nothing(tmp_path: Path) -> None:
    once = tmp_path / "once.glb"
    _bake(BLENDER_FIXTURES / "object_sparse.glb", once)
    twice = tmp_path / "twice.glb"
    result = _bake(once, twice)["files"][0]
    assert not result["changed"] and len(result["unchanged"]) == 3
    assert twice.read_bytes() == once.read_bytes()


def test_a_looser_tolerance_gives_fewer_keys(tmp_path: Path) -> None:
    src = BLENDER_FIXTURES / "object_sparse.glb"
    counts = []
    for tolerance in ("0.0001", "0.001", "0.01"):
        dst = tmp_path / f"{tolerance}.glb"
        _bake(src, dst, "--tolerance", tolerance, "--paths", "translation")
        keys = [c.keys for c in dec.channels(dec.load(dst)).values() if c.path == "translation"]
        counts.append(sum(keys))
    assert counts[0] > counts[1] > counts[2], counts


def test_usd_splines_become_samples_that_pxr_plays_within_tolerance(tmp_path: Path) -> None:
    """A USD stage whose translation is a Hermite spline (``reduce``'s output) becomes time
    samples; pxr plays them within the tolerance of the spline at quarter frames and random
    times."""
    from pxr import Usd, UsdGeom

    shutil.copy(BLENDER_FIXTURES / "object.usda", tmp_path / "object.usda")
    splines = tmp_path / "splines.usda"
    proc = retime("reduce", tmp_path / "object.usda", "-o", splines, "--usd-output", "spline")
    assert proc.returncode == 0, proc.stderr
    baked = tmp_path / "baked.usda"
    result = _bake(splines, baked, "--samples-per-frame", "2")["files"][0]
    assert [t["path"] for t in result["changed"]] == ["translation"]

    def positions(path: Path, times: np.ndarray) -> np.ndarray:
        stage = Usd.Stage.Open(str(path))
        prim = stage.GetPrimAtPath("/root/Cube")
        xf = UsdGeom.Xformable(prim)
        out = []
        for t in times:
            m = xf.ComputeLocalToWorldTransform(Usd.TimeCode(float(t)))
            out.append(list(m.ExtractTranslation()))
        return np.asarray(out)

    stage = Usd.Stage.Open(str(splines))
    first, last = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    times = np.unique(np.concatenate([np.arange(first, last, 0.25), _times(first, last)]))
    meters = UsdGeom.GetStageMetersPerUnit(stage)
    err = np.linalg.norm(positions(baked, times) - positions(splines, times), axis=1) * meters
    assert err.max() <= TOLERANCE["translation"] * (1 + SLACK), err.max()
    # reduce wrote single-axis spline ops; bake leaves time samples on them, no spline
    out = Usd.Stage.Open(str(baked))
    for axis in "XYZ":
        attr = out.GetPrimAtPath("/root/Cube").GetAttribute(f"xformOp:translate{axis}")
        assert attr.GetNumTimeSamples() > 0 and not attr.HasSpline(), axis


def test_a_tolerance_too_fine_for_the_curve_is_refused_before_sampling(tmp_path: Path) -> None:
    """A curve that would need more samples than a bake may hold is left alone, saying so,
    before anything of that size is made."""
    import retime

    result = retime.run_file(
        "bake",
        BLENDER_FIXTURES / "object_sparse.glb",
        tmp_path / "out.glb",
        tolerance=1e-14,
        paths=("translation",),
        dry_run=True,
    )
    (track,) = [t for t in result.tracks if t.path == "translation"]
    assert not track.changed
    assert "bends too sharply for the tolerance" in track.reason
