"""``bake`` of rotations keyed in alternating hemispheres: every track LINEAR, within tolerance
where the played curve swings.

Blender exported the leg roots of the 32-bone rig (``fixtures/blender/make_rig.py``) with
neighbouring keys in opposite quaternion hemispheres. glTF's CUBICSPLINE plays a quaternion
component-wise and then normalises it, so between two such keys the curve passes near zero
length and the played rotation swings round within a few hundredths of a second. ``bake``
must follow that swing with LINEAR keys, for a player that slerps (three.js) and for one that
blends the components of neighbouring keys and normalises (Blender).

The reference is the input as three.js plays it, at every quarter frame, a thousand random
times and, around each point where the curve is shortest, every twenty microseconds: the swing
is far narrower than a frame. The output is played by three.js and, as Blender does, by numpy
from the file's own keys. Nothing of retime's Hermite code judges it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES
from support import gltf_decode as dec
from support import node_tools
from support.cli import retime
from support.reduce_play import SLACK, TOLERANCE, deviation

RIG = BLENDER_FIXTURES / "rig32_sparse.glb"
#: The bones whose rotation keys alternate hemispheres.
LEG_ROOTS = {"LegL0", "LegR0"}


def _bake(src: Path, dst: Path, *args: str) -> dict:
    proc = retime("bake", src, "-o", dst, "--json", *args)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)["files"][0]


def _shortest(ch: dec.Channel) -> list[float]:
    """Per segment of a CUBICSPLINE quaternion channel whose component-wise curve dips below
    half length, the time it is shortest, found on a fine grid (the glTF formula written
    out here)."""
    out = []
    a_in, v, b_out = (x.astype(np.float64) for x in (ch.in_tangents, ch.values, ch.out_tangents))
    t = ch.times.astype(np.float64)
    for i in range(ch.keys - 1):
        d = t[i + 1] - t[i]
        u = np.linspace(0.0, 1.0, 20001)[:, None]
        c = (
            (2 * u**3 - 3 * u**2 + 1) * v[i]
            + (u**3 - 2 * u**2 + u) * d * b_out[i]
            + (-2 * u**3 + 3 * u**2) * v[i + 1]
            + (u**3 - u**2) * d * a_in[i + 1]
        )
        length = np.linalg.norm(c, axis=1)
        if length.min() < 0.5:
            out.append(float(t[i] + d * u[np.argmin(length), 0]))
    return out


def _times(channels: list[dec.Channel]) -> np.ndarray:
    """Every quarter frame and a thousand random times over the channels' keys (which span
    one range), and every twenty microseconds around each channel's dips."""
    first, last = float(channels[0].times[0]), float(channels[0].times[-1])
    assert all(float(c.times[0]) == first and float(c.times[-1]) == last for c in channels)
    rng = np.random.default_rng(5)
    dense = [np.arange(t - 0.03, t + 0.03, 2e-5) for ch in channels for t in _shortest(ch)]
    at = np.concatenate([np.arange(first, last, 1 / 96), rng.uniform(first, last, 1000), *dense])
    return np.unique(np.clip(np.append(at, last), first, last))


def _nlerp(times: np.ndarray, keys: np.ndarray, at: np.ndarray) -> np.ndarray:
    """LINEAR quaternion keys as Blender plays them: each component linearly, normalised."""
    out = np.stack([np.interp(at, times, keys[:, c]) for c in range(4)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def test_every_track_of_the_rig_is_baked(tmp_path: Path) -> None:
    """No track is left cubic: the leg roots are baked with the rest."""
    result = _bake(RIG, tmp_path / "out.glb")
    assert not result["skipped"], result["skipped"]
    assert {t["target"] for t in result["changed"]} >= LEG_ROOTS
    assert set(dec.interpolations(dec.raw_json(tmp_path / "out.glb"))) == {"LINEAR"}


@pytest.fixture(scope="module")
def baked(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dst = tmp_path_factory.mktemp("dips") / "rig.glb"
    _bake(RIG, dst)
    return dst


def _leg_channels(path: Path) -> dict[tuple[int, int], dec.Channel]:
    gltf = dec.load(path)
    names = {i: n.get("name") for i, n in enumerate(dec.raw_json(path)["nodes"])}
    return {
        key: ch
        for key, ch in dec.channels(gltf).items()
        if ch.path == "rotation" and names[ch.node] in LEG_ROOTS
    }


def test_the_swing_plays_within_tolerance_slerped_and_blended(baked: Path) -> None:
    """Around the dips, every twenty microseconds: three.js playing the baked keys, and the
    keys blended component-wise as Blender does, are both within the angle tolerance of the
    CUBICSPLINE curve as three.js plays it."""
    before, after = _leg_channels(RIG), _leg_channels(baked)
    assert len(before) == 2
    times = _times(list(before.values()))
    references, played = _played(RIG, times), _played(baked, times)
    for key in before:
        reference, slerped, out = references[key], played[key], after[key]
        assert out.interpolation == "LINEAR"
        blended = _nlerp(out.times.astype(np.float64), out.values.astype(np.float64), times)
        bar = TOLERANCE["rotation"] * (1 + SLACK)
        assert deviation("rotation", slerped, reference).max() <= bar, key
        assert deviation("rotation", blended, reference).max() <= bar, key
        # the swing is real: the played curve turns by far more than the tolerance there
        assert deviation("rotation", reference[1:], reference[:-1]).max() > 1.0


def test_neighbouring_keys_share_a_hemisphere(baked: Path) -> None:
    """So that blending components and slerping follow the same arc."""
    for ch in _leg_channels(baked).values():
        q = ch.values.astype(np.float64)
        assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()


def _played(path: Path, times: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """Every rotation channel as three.js plays it at ``times`` (six thousand a run, which
    the command line holds)."""
    parts: dict[tuple[int, int], list[np.ndarray]] = {}
    for chunk in np.array_split(times, -(-times.size // 6000)):
        sample = node_tools.three_sample(path, chunk.tolist(), paths={"rotation"})
        for c in sample["clips"]:
            for t in c["tracks"]:
                parts.setdefault((c["index"], t["channel"]), []).append(np.asarray(t["values"]))
    return {key: np.concatenate(v).astype(np.float64) for key, v in parts.items()}


def test_even_writes_the_warped_leg_roots_as_linear_keys(tmp_path: Path) -> None:
    """``even --interpolation linear`` moves the leg roots in time with the hips (a warped
    cubic curve, dipping as the input does): they are LINEAR keys too, within the angle
    tolerance of even's own cubic curve, slerped and blended, around the dips."""
    cubic, linear = tmp_path / "cubic.glb", tmp_path / "linear.glb"
    for dst, args in ((cubic, ()), (linear, ("--interpolation", "linear"))):
        proc = retime("even", RIG, "-o", dst, "--json", *args)
        assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)["files"][0]
    left_cubic = [t for t in result["changed"] if "written as cubic" in (t["reason"] or "")]
    assert not left_cubic, left_cubic
    assert set(dec.interpolations(dec.raw_json(linear))) == {"LINEAR"}
    before, after = _leg_channels(cubic), _leg_channels(linear)
    assert len(before) == 2 and all(ch.interpolation == "CUBICSPLINE" for ch in before.values())
    bar = TOLERANCE["rotation"] * (1 + SLACK)
    times = _times(list(before.values()))
    references, played = _played(cubic, times), _played(linear, times)
    for key in before:
        reference, out = references[key], after[key]
        blended = _nlerp(out.times.astype(np.float64), out.values.astype(np.float64), times)
        assert deviation("rotation", played[key], reference).max() <= bar
        assert deviation("rotation", blended, reference).max() <= bar
