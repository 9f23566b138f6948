"""``--interpolation linear`` (glTF) and ``reduce --usd-output samples``: output as LINEAR
keys, checked where it plays.

The reference is retime's curve as an independent player plays it: the same operation's
cubic output (``--interpolation cubic``) for ``smooth`` and ``even``, the input itself for
``reduce``, played by three.js (GLTFLoader's interpolants) or pxr. The LINEAR output is
played by the same player at every quarter frame of 24 fps and at a thousand random times,
not only at the times retime checked; nothing of retime's Hermite code judges it.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES
from support import gltf_decode as dec
from support import node_tools
from support.cli import retime
from support.reduce_play import SLACK, TOLERANCE, deviation

SPARSE = ["object_sparse.glb", "camera_sparse.glb", "armature_sparse.glb", "rig32_sparse.glb"]
SAMPLED = [
    "object_sampled.glb",
    "camera_sampled.glb",
    "armature_sampled.glb",
    "rig32_sampled.glb",
]


def _times(first: float, last: float, seed: int = 11) -> np.ndarray:
    """Every quarter frame of 24 fps from ``first`` to ``last`` and a thousand random times."""
    quarter = np.arange(first, last, 1.0 / 96.0)
    rng = np.random.default_rng(seed)
    return np.unique(np.concatenate([quarter, rng.uniform(first, last, 1000), [last]]))


def _played(path: Path, times: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    sample = node_tools.three_sample(path, times.tolist())
    return {
        (c["index"], t["channel"]): np.asarray(t["values"], dtype=np.float64)
        for c in sample["clips"]
        for t in c["tracks"]
    }


def _worst(reference: Path, out: Path) -> dict[tuple[int, int], tuple[str, float]]:
    """Per channel of ``reference``: its path and the worst deviation of ``out`` from it,
    both as three.js plays them, over :func:`_times` of the channel's key range (one
    three.js run per file and range)."""
    worst = {}
    ranges: dict[tuple[float, float], list] = {}
    for key, ch in dec.channels(dec.load(reference)).items():
        ranges.setdefault((float(ch.times[0]), float(ch.times[-1])), []).append((key, ch))
    for (first, last), members in ranges.items():
        times = _times(first, last)
        before, after = _played(reference, times), _played(out, times)
        for key, ch in members:
            worst[key] = (ch.path, float(deviation(ch.path, after[key], before[key]).max()))
    return worst


def _run(op: str, src: Path, dst: Path, *args: str) -> dict:
    proc = retime(op, src, "-o", dst, "--json", *args)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    return json.loads(proc.stdout)["files"][0]


def _changed_interpolations(src: Path, dst: Path) -> set[str]:
    """The interpolations of the channels of ``dst`` whose data differ from ``src``'s."""
    before, after = dec.channels(dec.load(src)), dec.channels(dec.load(dst))
    return {
        ch.interpolation
        for key, ch in after.items()
        if ch.interpolation != before[key].interpolation
        or ch.raw.shape != before[key].raw.shape
        or not np.array_equal(ch.raw, before[key].raw)
        or not np.array_equal(ch.times, before[key].times)
    }


@pytest.mark.parametrize("op", ["smooth", "even"])
@pytest.mark.parametrize("name", SPARSE)
def test_smooth_and_even_as_linear_play_within_tolerance_of_their_curve(
    op: str, name: str, tmp_path: Path
) -> None:
    """The operation's new curve (its cubic output) and its LINEAR output, both as three.js
    plays them: every channel the operation changed is LINEAR, within the default tolerance
    of the curve at sub-frames."""
    src = BLENDER_FIXTURES / name
    cubic, linear = tmp_path / "cubic.glb", tmp_path / "linear.glb"
    args = ("--paths", "translation,scale") if op == "smooth" else ()
    first = _run(op, src, cubic, *args)
    result = _run(op, src, linear, "--interpolation", "linear", *args)
    if not first["changed"]:
        pytest.skip(f"{op} changes nothing in {name}")
    assert [t["path"] for t in result["changed"]] == [t["path"] for t in first["changed"]]
    # a track even moved with its object whose curve LINEAR keys cannot follow (one through
    # zero length) stays cubic, and says so
    kept = [t for t in result["changed"] if t["reason"]]
    assert all(t["reason"].startswith("written as cubic keys, moved with") for t in kept)
    assert _changed_interpolations(src, linear) == (
        {"LINEAR", "CUBICSPLINE"} if kept else {"LINEAR"}
    )
    assert "CUBICSPLINE" in _changed_interpolations(src, cubic)
    for key, (path, worst) in _worst(cubic, linear).items():
        assert worst <= TOLERANCE[path] * (1 + SLACK), (op, name, key, path, worst)


def test_a_looser_tolerance_gives_fewer_linear_keys(tmp_path: Path) -> None:
    """smooth's tolerances are the glTF output's: a looser one, fewer keys."""
    src = BLENDER_FIXTURES / "object_sparse.glb"
    counts = []
    for tolerance in ("0.0001", "0.001", "0.01"):
        dst = tmp_path / f"{tolerance}.glb"
        _run("smooth", src, dst, "--interpolation", "linear", "--tolerance", tolerance)
        counts.append(sum(c.keys for c in dec.channels(dec.load(dst)).values()))
    assert counts[0] > counts[1] > counts[2], counts


@pytest.mark.parametrize("name", SAMPLED + SPARSE[:3])
def test_reduce_as_linear_plays_within_tolerance_of_the_input(name: str, tmp_path: Path) -> None:
    """reduce's fitter restricted to LINEAR and STEP keys, measured against the input
    itself: every channel it writes is LINEAR or STEP, within the tolerance of the input at
    sub-frames (a CUBICSPLINE input becomes LINEAR keys of its own curve)."""
    src = BLENDER_FIXTURES / name
    dst = tmp_path / name
    # per channel (--error local): the tolerances checked here
    result = _run("reduce", src, dst, "--interpolation", "linear", "--error", "local")
    # the camera's motion needs its key at every frame within 0.05° as LINEAR keys
    assert result["changed"] or name == "camera_sampled.glb", result
    assert set(dec.interpolations(dec.raw_json(dst))) <= {"LINEAR", "STEP"}
    for key, (path, worst) in _worst(src, dst).items():
        assert worst <= TOLERANCE[path] * (1 + SLACK), (name, key, path, worst)
    if name in SAMPLED:
        keys = [c.keys for c in dec.channels(dec.load(dst)).values()]
        assert sum(keys) <= sum(c.keys for c in dec.channels(dec.load(src)).values())


def test_reduce_linear_keeps_fewer_keys_than_reducing_then_baking(tmp_path: Path) -> None:
    """The direct route (LINEAR keys against the original) needs no more keys than cubic
    keys baked to LINEAR afterwards, whose error adds up too."""
    src = BLENDER_FIXTURES / "armature_sampled.glb"
    direct, cubic, baked = tmp_path / "direct.glb", tmp_path / "cubic.glb", tmp_path / "baked.glb"
    tol = ("--tolerance", "0.001", "--angle-tolerance", "0.5")
    per_channel = ("--error", "local")  # as bake measures
    _run("reduce", src, direct, "--interpolation", "linear", *tol, *per_channel)
    _run("reduce", src, cubic, *tol, *per_channel)
    _run("bake", cubic, baked, *tol)

    def total(path: Path) -> int:
        return sum(c.keys for c in dec.channels(dec.load(path)).values())

    assert total(direct) <= total(baked), (total(direct), total(baked))


def test_cubic_is_the_default_and_bake_takes_no_interpolation(tmp_path: Path) -> None:
    src = BLENDER_FIXTURES / "object_sparse.glb"
    default, cubic = tmp_path / "default.glb", tmp_path / "cubic.glb"
    _run("smooth", src, default)
    _run("smooth", src, cubic, "--interpolation", "cubic")
    assert default.read_bytes() == cubic.read_bytes()
    proc = retime("bake", src, "-o", tmp_path / "b.glb", "--interpolation", "cubic")
    assert proc.returncode == 2 and "--interpolation" in proc.stderr


def test_a_bad_interpolation_is_one_error_line(tmp_path: Path) -> None:
    src = BLENDER_FIXTURES / "object_sparse.glb"
    dst = tmp_path / "out.glb"
    proc = retime("smooth", src, "-o", dst, "--interpolation", "bezier")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "interpolation" in proc.stderr and "cubic, linear" in proc.stderr
    assert not dst.exists()


def test_the_api_takes_interpolation_and_tolerances(tmp_path: Path) -> None:
    import retime as api

    src = BLENDER_FIXTURES / "object_sparse.glb"
    dst = tmp_path / "out.glb"
    result = api.smooth_file(src, dst, interpolation="linear", tolerance=0.001)
    assert result.changed
    assert "CUBICSPLINE" not in _changed_interpolations(src, dst)


def _usd_positions(path: Path, prim: str, times: np.ndarray) -> np.ndarray:
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.asarray(
        [
            list(xf.ComputeLocalToWorldTransform(Usd.TimeCode(float(t))).ExtractTranslation())
            for t in times
        ]
    )


@pytest.mark.parametrize("scene", ["object", "camera", "object_tos"])
def test_usd_reduce_writes_the_fewest_samples_that_pxr_plays_within_tolerance(
    scene: str, tmp_path: Path
) -> None:
    """``reduce`` on a USD stage writes time samples by default: the fewest within the
    tolerance (no frame grid), which pxr interpolates linearly, within the tolerance of
    the input at quarter frames and random times."""
    from pxr import Usd, UsdGeom

    shutil.copy(BLENDER_FIXTURES / f"{scene}.usda", tmp_path / "in.usda")
    src, dst = tmp_path / "in.usda", tmp_path / "out.usda"
    result = _run("reduce", src, dst, "--tolerance", "0.01")
    assert result["changed"], result
    stage = Usd.Stage.Open(str(src))
    first, last = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    meters = UsdGeom.GetStageMetersPerUnit(stage)
    times = np.unique(np.concatenate([np.arange(first, last, 0.25), _times(first, last)]))
    out = Usd.Stage.Open(str(dst))
    for track in result["changed"]:
        prim = track["target"]
        err = np.linalg.norm(
            _usd_positions(dst, prim, times) - _usd_positions(src, prim, times), axis=1
        )
        assert err.max() * meters <= 1e-2 * (1 + SLACK), (prim, err.max())
        op = out.GetPrimAtPath(prim).GetAttribute(track["label"])
        assert not op.HasSpline()
        assert op.GetNumTimeSamples() == track["outcome"]["keys_after"]
        assert op.GetNumTimeSamples() < track["keys"]


def test_usd_reduce_still_writes_splines_when_asked(tmp_path: Path) -> None:
    from pxr import Usd

    shutil.copy(BLENDER_FIXTURES / "object.usda", tmp_path / "in.usda")
    dst = tmp_path / "out.usda"
    result = _run("reduce", tmp_path / "in.usda", dst, "--usd-output", "spline")
    assert result["changed"]
    stage = Usd.Stage.Open(str(dst))
    assert stage.GetPrimAtPath("/root/Cube").GetAttribute("xformOp:translateX").HasSpline()


def _nlerp(times: np.ndarray, keys: np.ndarray, at: np.ndarray) -> np.ndarray:
    """LINEAR quaternion keys as Blender plays them: each component linearly, normalised."""
    out = np.stack([np.interp(at, times, keys[:, c]) for c in range(4)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@pytest.mark.parametrize(
    ("op", "name"),
    [
        ("bake", "rig32_sparse.glb"),
        ("bake", "armature_sparse.glb"),
        ("reduce", "rig32_sampled.glb"),
        ("reduce", "armature_sampled.glb"),
    ],
)
def test_linear_rotations_blended_as_blender_does_stay_within_tolerance(
    op: str, name: str, tmp_path: Path
) -> None:
    """Blender blends the components of LINEAR quaternion keys instead of slerping: played
    that way (numpy here), every rotation channel is still within the angle tolerance of the
    curve as three.js plays the input, at sub-frames."""
    src = BLENDER_FIXTURES / name
    dst = tmp_path / name
    _run(op, src, dst, *(() if op == "bake" else ("--interpolation", "linear", "--error", "local")))
    before, after = dec.channels(dec.load(src)), dec.channels(dec.load(dst))
    checked = 0
    references: dict[tuple[float, float], dict] = {}
    for key, ch in after.items():
        if ch.path != "rotation" or ch.interpolation != "LINEAR" or ch.keys < 2:
            continue
        span = (float(ch.times[0]), float(ch.times[-1]))
        times = _times(*span)
        if span not in references:
            references[span] = _played(src, times)
        reference = references[span][key]
        keys = ch.values.astype(np.float64)  # as the file holds them: Blender aligns none
        worst = float(deviation("rotation", _nlerp(ch.times, keys, times), reference).max())
        assert worst <= TOLERANCE["rotation"] * (1 + SLACK), (op, name, key, worst)
        assert before[key].path == "rotation"
        checked += 1
    assert checked


def test_inspect_says_which_players_read_cubic_tracks() -> None:
    """Under the table of a file with CUBICSPLINE tracks, one line: who drops the tangents
    and what plays everywhere; none under a file that is LINEAR only."""
    cubic = retime("inspect", BLENDER_FIXTURES / "armature_sparse.glb")
    assert cubic.returncode == 0, cubic.stderr
    note = cubic.stdout.splitlines()[-1]
    assert "Blender's importer drops them" in note
    assert "--interpolation linear" in note and "retime bake" in note and "add-on" in note
    linear = retime("inspect", BLENDER_FIXTURES / "object_sampled.glb")
    assert "drops" not in linear.stdout


@pytest.mark.parametrize("command", ["smooth", "reduce", "even"])
def test_help_of_commands_that_write_cubicspline_points_to_linear_output(command: str) -> None:
    proc = retime(command, "--help")
    text = " ".join(proc.stdout.split())
    assert "--interpolation" in text and "retime bake" in text and "add-on" in text


def test_a_turn_at_constant_speed_gets_keys_that_blending_plays_within_tolerance(
    tmp_path: Path,
) -> None:
    """A 120° turn about one axis at constant speed, keyed at every frame: slerp plays it
    exactly from its two end keys, but a player that blends quaternion components (Blender)
    would cut the arc by about 2°. The LINEAR keys keep every segment short enough that
    blending stays within the angle tolerance too; slerped they still play the turn."""
    from support.reduce_play import write_glb

    frames = np.arange(0, 61) / 24.0
    half = np.radians(120.0) * (frames / frames[-1]) / 2.0
    turn = np.stack([np.zeros_like(half), np.sin(half), np.zeros_like(half), np.cos(half)], 1)
    src = write_glb(tmp_path / "turn.glb", [("rotation", "LINEAR", frames, turn)], "test")
    dst = tmp_path / "out.glb"
    _run("reduce", src, dst, "--interpolation", "linear")
    (ch,) = dec.channels(dec.load(dst)).values()
    assert ch.interpolation == "LINEAR" and 2 < ch.keys < 61, ch.keys
    times = _times(0.0, float(frames[-1]))
    reference = _played(src, times)[0, 0]
    blended = _nlerp(ch.times, ch.values.astype(np.float64), times)
    assert deviation("rotation", blended, reference).max() <= TOLERANCE["rotation"]
    slerped = _played(dst, times)[0, 0]
    assert deviation("rotation", slerped, reference).max() <= TOLERANCE["rotation"]
