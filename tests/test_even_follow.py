"""The channels ``even`` moves through a warp play their original motion between keys too.

Each lead translation's old and new key times define the warp ``W`` (piecewise linear); every
other channel of its node must show at ``W(s)`` what it showed at ``s``. Checked on Blender
4.5's own exports (fixtures/blender: the sparse CUBICSPLINE ones, whose rotations are played
as the normalised Hermite of their components, and the sampled ones), by three.js at 1,200
sub-frame times, within the default ``--angle-tolerance`` (0.05°) and ``--tolerance``
(1e-4 m); and on the USD exports through pxr (``UsdGeom.Xformable`` local transforms at the
same kind of times). The reported ``max_error`` is the figure three.js shows, and the file's
summary line gives the worst of them.

Files are read back with the independent decoder (``support.gltf_decode``) and three.js,
never with retime.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES
from pxr import Usd, UsdGeom
from support import gltf_decode as dec
from support import node_tools
from support.cli import retime
from support.reduce_play import rotation_angle_deg

import retime as api

needs_node = pytest.mark.skipif(
    not node_tools.node_available(), reason="node is not installed (needed for three.js)"
)

#: The default tolerances of ``even`` (docs/usage.md), written out.
ANGLE_TOLERANCE_DEG = 0.05
TOLERANCE_M = 1e-4
#: three.js plays float32 keys in float64; the check samples of retime lie elsewhere.
SLACK = 1.05

SAMPLES = 1200

#: Blender's glTF exports with a channel that follows its node's evened translation.
FOLLOWING = ["object_sparse.glb", "armature_sparse.glb", "object_sampled.glb", "camera_sampled.glb"]


def _played(path: Path, node: int, clip: int, prop: str, times: np.ndarray) -> np.ndarray:
    """What three.js plays of ``node``'s ``prop`` in animation ``clip`` at ``times``."""
    sample = node_tools.three_sample(path, times.tolist(), paths={prop})
    (track,) = node_tools.find_tracks(sample, node=node, path=prop, clip=clip)
    return np.asarray(track["values"], dtype=np.float64)


def _difference(prop: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if prop == "rotation":
        return rotation_angle_deg(a, b)
    return np.linalg.norm(a - b, axis=1)


def _groups(path: Path, lead: str | None) -> list[tuple[dec.Channel, list[dec.Channel]]]:
    """Each lead translation with the channels that follow it: per node (``lead`` None) the
    node's other channels in its animation, else every other channel of the lead's."""
    g = dec.load(path)
    chans = list(dec.channels(g).values())
    if lead is None:
        found = []
        for ch in chans:
            if ch.path == "translation":
                rest = [c for c in chans if (c.animation, c.node) == (ch.animation, ch.node)]
                found.append((ch, [c for c in rest if c is not ch]))
        return [(ch, rest) for ch, rest in found if rest]
    (ch,) = [c for c in chans if c.path == "translation" and g.doc.nodes[c.node].name == lead]
    return [(ch, [c for c in chans if c.animation == ch.animation and c is not ch])]


@needs_node
@pytest.mark.parametrize(
    ("name", "lead"),
    [(name, None) for name in FOLLOWING] + [("armature_sparse.glb", "Root")],
)
def test_every_following_channel_plays_its_original_through_the_warp(
    tmp_path: Path, name: str, lead: str | None
) -> None:
    """three.js at 1,200 times ``s`` over each lead's span: the output at ``W(s)`` against the
    input at ``s``, every channel that follows the lead (its node's, or with ``--warp
    animation`` its animation's). Before keys were added until the tolerance held, the
    sparse cube's CUBICSPLINE rotation was 5.6° off."""
    src = BLENDER_FIXTURES / name
    out = tmp_path / name
    options = {} if lead is None else {"warp": "animation", "lead": lead}
    result = api.even_file(src, out, **options)
    after = {(c.animation, c.node, c.path): c for c in dec.channels(dec.load(out)).values()}
    reported = {(t.target, t.path): t.outcome for t in result.tracks if t.changed}
    names = [n.name for n in dec.load(src).doc.nodes]
    checked = 0
    for evened, followers in _groups(src, lead):
        old = evened.times.astype(np.float64)
        new = after[(evened.animation, evened.node, "translation")].times.astype(np.float64)
        s = np.linspace(old[0], old[-1], SAMPLES)
        w = np.interp(s, old, new)  # the warp, from the two files alone
        for ch in followers:
            prop, node, clip = ch.path, ch.node, ch.animation
            seen = _difference(
                prop, _played(src, node, clip, prop, s), _played(out, node, clip, prop, w)
            )
            limit = ANGLE_TOLERANCE_DEG if prop == "rotation" else TOLERANCE_M
            assert seen.max() <= limit, (name, node, prop, seen.max(), int(seen.argmax()))
            outcome = reported[(names[node], prop)]
            assert outcome["max_error"] <= outcome["tolerance"]
            assert seen.max() <= outcome["max_error"] * SLACK + 1e-6, (prop, outcome)
            checked += 1
    assert checked  # each of these files has a channel that follows


@needs_node
def test_the_sparse_cube_rotation_gets_keys_until_it_is_within_a_tighter_tolerance(
    tmp_path: Path,
) -> None:
    """``--angle-tolerance`` is what the keys are added for: a tenth of the default gives
    more keys and a tenth of the error, which three.js shows."""
    src = BLENDER_FIXTURES / "object_sparse.glb"
    loose, tight = tmp_path / "loose.glb", tmp_path / "tight.glb"
    a = api.even_file(src, loose).tracks
    b = api.even_file(src, tight, angle_tolerance=ANGLE_TOLERANCE_DEG / 10).tracks
    (ra,) = [t.outcome for t in a if t.path == "rotation"]
    (rb,) = [t.outcome for t in b if t.path == "rotation"]
    assert rb["keys_after"] > ra["keys_after"]
    assert rb["max_error"] <= ANGLE_TOLERANCE_DEG / 10 < ra["max_error"]
    old = dec.channels(dec.load(src))
    lead = next(c for c in old.values() if c.path == "translation")
    rot = next(c for c in old.values() if c.path == "rotation")
    s = np.linspace(lead.times[0], lead.times[-1], SAMPLES)
    new = next(c for c in dec.channels(dec.load(tight)).values() if c.path == "translation")
    w = np.interp(s, lead.times.astype(np.float64), new.times.astype(np.float64))
    seen = rotation_angle_deg(
        _played(src, rot.node, rot.animation, "rotation", s),
        _played(tight, rot.node, rot.animation, "rotation", w),
    )
    assert seen.max() <= ANGLE_TOLERANCE_DEG / 10


def test_the_summary_line_and_json_give_the_worst_deviation(tmp_path: Path) -> None:
    """Not only under ``-v``: the summary line says how far the warped channels are from
    their original, and each one's JSON outcome has its ``max_error`` and ``tolerance``."""
    src = BLENDER_FIXTURES / "object_sparse.glb"
    line = retime("even", str(src), "-o", str(tmp_path / "a.glb"))
    assert line.returncode == 0, line.stderr
    assert "warped 2 with it (within " in line.stdout and "° and " in line.stdout
    doc = json.loads(retime("even", str(src), "-o", str(tmp_path / "b.glb"), "--json").stdout)
    outcomes = {t["path"]: t["outcome"] for t in doc["files"][0]["changed"]}
    assert 0 < outcomes["rotation"]["max_error"] <= outcomes["rotation"]["tolerance"] == 0.05
    assert outcomes["scale"]["max_error"] < 1e-6
    shown = line.stdout.split("within ")[1].split("°")[0]
    assert float(shown) == pytest.approx(outcomes["rotation"]["max_error"], rel=0.05)


# ---- USD, through pxr --------------------------------------------------------------------------


def _local(stage: Usd.Stage, prim: str, times: np.ndarray) -> np.ndarray:
    """The prim's local transform at each time, ``(m, 4, 4)`` (USD: row vectors, the
    translation in the last row)."""
    xform = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.array([np.array(xform.GetLocalTransformation(float(t))) for t in times])


def _rotation_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation angle between the rotation parts of 3x3 matrices (their rows scaled to
    unit length: TRS and translate/orient/scale ops have no shear)."""
    ra = a / np.linalg.norm(a, axis=2, keepdims=True)
    rb = b / np.linalg.norm(b, axis=2, keepdims=True)
    cos = (np.einsum("mij,mij->m", ra, rb) - 1) / 2
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize(
    ("name", "options", "followers"),
    [
        ("object.usda", {}, {"/root/Cube": "/root/Cube"}),
        ("object_tos.usda", {}, {"/root/Cube": "/root/Cube"}),
        ("camera.usda", {}, {"/root/Camera": "/root/Camera"}),
        (
            "camera.usda",
            {"warp": "animation", "lead": "/root/Camera"},
            {"/root/Camera": "/root/Camera", "/root/Target": "/root/Camera"},
        ),
    ],
)
def test_every_following_op_plays_its_original_through_the_warp_in_usd(
    tmp_path: Path, name: str, options: dict, followers: dict[str, str]
) -> None:
    """pxr at 1,200 times ``s``: each prim's rotation and scale (and, where it is not the
    lead, its translation) in the output at ``W(s)`` against the input at ``s``, with ``W``
    from the lead's translate samples and the new times ``even`` reports."""
    src = BLENDER_FIXTURES / name
    out = tmp_path / name
    result = api.even_file(src, out, **options)
    before, after = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    for prim, lead in followers.items():
        (evened,) = [t for t in result.tracks if t.target == lead and t.path == "translation"]
        op = before.GetPrimAtPath(lead).GetAttribute("xformOp:translate")
        old = np.asarray(op.GetTimeSamples(), dtype=np.float64)
        new = np.asarray(evened.outcome["times_after"])
        s = np.linspace(old[0], old[-1], SAMPLES)
        w = np.interp(s, old, new)
        a, b = _local(before, prim, s), _local(after, prim, w)
        stale = _local(before, prim, w)  # not moved: the original at the new times
        moves = np.linalg.norm(a[:, 3, :3] - stale[:, 3, :3], axis=1).max() > 0.01
        turns = _rotation_deg(a[:, :3, :3], stale[:, :3, :3]).max() > 1.0
        assert turns or (moves and prim != lead)  # what is checked moves with the warp
        assert _rotation_deg(a[:, :3, :3], b[:, :3, :3]).max() <= ANGLE_TOLERANCE_DEG
        scale = np.abs(np.linalg.norm(a[:, :3, :3], axis=2) - np.linalg.norm(b[:, :3, :3], axis=2))
        assert scale.max() <= 1e-4
        if prim != lead:
            assert np.linalg.norm(a[:, 3, :3] - b[:, 3, :3], axis=1).max() <= TOLERANCE_M


def test_a_tolerance_the_key_spacing_cannot_meet_is_said(tmp_path: Path) -> None:
    """A tolerance that would need keys closer than a tenth of a frame: the keys stop there,
    the summary line counts the track as beyond its tolerance and its line says why."""
    src = BLENDER_FIXTURES / "object_sparse.glb"
    out = tmp_path / "out.glb"
    run = retime("even", src, "-o", out, "--angle-tolerance", "0.0001", "--dry-run", "-v")
    assert run.returncode == 0, run.stderr
    summary, *lines = run.stdout.splitlines()
    assert "1 beyond tolerance (why: --dry-run -v)" in summary
    (rotation,) = [line for line in lines if "Cube rotation" in line]
    assert "beyond its tolerance 0.0001°" in rotation
    assert "keys closer than a tenth of a frame" in rotation
