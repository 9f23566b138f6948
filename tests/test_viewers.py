"""Which viewers play what retime writes: Blender 4.5 (its glTF and USD importers), three.js
and usd-core, each checked against retime's own curve. docs/viewers.md states what these
tests measure.

Inputs are Blender's own exports (``fixtures/blender/``): ``object.usda`` (TRS ops),
``object_tos.usda`` (translate/orient/scale), ``camera.usda`` (two animated objects),
``object.usda`` reduced to its 6 keys by ``retime reduce`` (splines: few keys, so sub-frames
are far from straight lines), and ``object_sparse.glb``, ``camera_sparse.glb`` (CUBICSPLINE
keys) and ``object_sampled.glb`` (a LINEAR key at every frame). The ``retime`` console script
smooths the folder three times: USD baked at 4 samples a frame, at 1 (the default), and as
splines; glTF is CUBICSPLINE each time. It also evens ``armature.usda`` by its root joint,
with one warp for the stage, at 4 samples a frame.

The expected motion is computed here: the tracks ``smooth`` plans for the input (retime's USD
reader and the smooth operation; for glTF, the CUBICSPLINE track read back from the output)
evaluated with ``retime.hermite.evaluate``, put in world space with pxr (USD) or turned into
Blender's axes (glTF). Blender plays every file in one process for the module
(``fixtures/blender/import_check.py`` through ``tests/support/blender.py``), at every quarter
frame from 1 to 61; its positions are float32, so they are compared within
``support.blender.float32_tolerance`` (8 float32 steps of the largest coordinate: 9.5e-7 m
for the cube, 3.8e-6 m for the camera 6 m away).

The Blender tests are skipped, saying how to enable them, when no Blender interpreter is found
(``$RETIME_BLENDER_PYTHON``, else ``.venv-bpy/bin/python``); ``.ci/run`` installs one. A new
check of what Blender plays is one test calling ``support.blender.assert_plays``.
"""

from __future__ import annotations

import re
import shutil
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES
from pxr import UsdGeom
from support import gltf_decode as dec
from support import node_tools
from support.blender import (
    Blender,
    Imported,
    assert_plays,
    deviation,
    float32_tolerance,
    gltf_to_blender,
)
from support.cli import retime
from support.usd_support import open_stage, smoothed_tracks, world_positions

from retime.formats import gltf, usd
from retime.hermite import evaluate
from retime.operations import even
from retime.operations.smooth import smooth_tracks
from retime.options import EvenOptions, SmoothOptions
from retime.track import Track

#: Every quarter frame of the scenes (Blender frames; USD time code = frame, glTF s = frame/24).
FRAMES = np.arange(4, 4 * 61 + 1) / 4.0
WHOLE = np.round(FRAMES) == FRAMES
FPS = 24.0
#: USD inputs (the reduced one is made by the module) and glTF inputs.
USD_CASES = {
    "object": "object.usda",
    "object_tos": "object_tos.usda",
    "camera": "camera.usda",
    "object_reduced": "object_reduced.usda",
}
#: Made and imported with the cases, for checks of other animation than translate ops (a
#: ``matrix4d xformOp:transform``; UsdSkel joint translations): such a check is one test
#: giving ``assert_plays`` the expected positions of ``made.output(RUN, NAME)``.
MORE_USD = {"object_mat": "object_mat.usda", "armature": "armature.usda"}
GLTF_CASES = {
    "object_sparse": "object_sparse.glb",
    "camera_sparse": "camera_sparse.glb",
    "object_sampled": "object_sampled.glb",
}
ALL_CASES = {**USD_CASES, **MORE_USD, **GLTF_CASES}
#: The three ``smooth`` runs over the inputs, by output folder (--include-baked: most inputs
#: are keyed at every frame, which smooth otherwise leaves as they are).
RUNS = {
    "s4": ("--samples-per-frame", "4", "--include-baked"),
    "s1": ("--include-baked",),
    "spline": ("--usd-output", "spline", "--include-baked"),
}
#: The armature evened by its root joint, one warp for the stage, baked at 4 samples a frame.
EVEN_ROOT = "/root/Rig/Rig/RigAction[Root]"
EVEN_ARGS = ("--warp", "animation", "--lead", EVEN_ROOT, "--samples-per-frame", "4")
#: A difference of curves that is not float rounding: 100 float32 steps at 1-2 m.
DISTINCT = 1.2e-5


@dataclass(frozen=True)
class Made:
    """The module's inputs (``root/in``) and ``smooth`` outputs (``root/RUN``)."""

    root: Path

    def input(self, case: str) -> Path:
        return self.root / "in" / ALL_CASES[case]

    def output(self, run: str, case: str) -> Path:
        return self.root / run / ALL_CASES[case]


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> Made:
    root = tmp_path_factory.mktemp("viewers")
    inputs = root / "in"
    inputs.mkdir()
    for name in ALL_CASES.values():
        if name != USD_CASES["object_reduced"]:
            shutil.copy(BLENDER_FIXTURES / name, inputs / name)
    runs = [("reduce", BLENDER_FIXTURES / "object.usda", "-o", inputs / "object_reduced.usda")]
    runs += [("smooth", inputs, "-o", root / run, *args) for run, args in RUNS.items()]
    runs += [("even", inputs / MORE_USD["armature"], "-o", root / "even" / "armature.usda")]
    runs[-1] += EVEN_ARGS
    for args in runs:
        proc = retime(*args)
        assert proc.returncode == 0, proc.stderr
    return Made(root)


@pytest.fixture(scope="module")
def played(blender: Blender, made: Made) -> dict[Path, Imported]:
    """Every file the Blender tests look at, imported in one Blender process (the tests'
    ``assert_plays`` calls then find them imported)."""
    files = [made.output(run, case) for run in RUNS for case in [*USD_CASES, *MORE_USD]]
    files += [made.output("s4", case) for case in GLTF_CASES]
    files += [made.input(case) for case in GLTF_CASES]
    files += [made.output("even", "armature")]
    return blender.imports(files, FRAMES)


# ---- retime's curves ---------------------------------------------------------------------------


def usd_curve(src: Path, frames: np.ndarray) -> dict[str, np.ndarray]:
    """retime's curve of every prim whose translation ``smooth`` changes in ``src``: world
    positions at ``frames``, by Blender's object name (the prim's name).

    The Blender exports are Z up in metres with a time code per frame, which Blender's USD
    importer takes as they are; the animated values are the prim's origin in its parent's
    space (translate ops lead ``xformOpOrder``, or one matrix op): both checked here.
    """
    stage = open_stage(src)
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == FPS
    by_prim = defaultdict(list)
    for track in smoothed_tracks(src):
        by_prim[track.target].append(track)
    assert by_prim, f"{src}: nothing to smooth"
    curves = {}
    for prim, tracks in by_prim.items():
        assert sum(t.components for t in tracks) == 3, prim
        keys = np.unique(np.concatenate([t.times for t in tracks]))
        xformable = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
        origin = [np.array(xformable.GetLocalTransformation(float(k)))[3, :3] for k in keys]
        scale = max(1.0, max(float(np.abs(t.values).max()) for t in tracks))
        np.testing.assert_allclose(origin, _local(tracks, keys), rtol=0, atol=1e-9 * scale)
        curves[prim.rsplit("/", 1)[-1]] = world_positions(src, prim, _local(tracks, frames), frames)
    return curves


def _local(tracks: list[Track], at: np.ndarray) -> np.ndarray:
    """The smoothed translation of one prim at ``at``, from its tracks (one vector op, or
    single-axis ops each holding some of the axes)."""
    local = np.zeros((at.size, 3))
    for t in tracks:
        value, _ = evaluate(t.times, t.values, t.in_slopes, t.out_slopes, at)
        local[:, list(getattr(t.source, "axes", None) or (0, 1, 2))] = value
    return local


def gltf_tracks(path: Path) -> dict[str, Track]:
    """The translation tracks of a glTF file, by node name, read with retime's reader (the
    Blender fixtures' nodes are scene roots: their local position is their world position)."""
    doc = dec.raw_json(path)
    assert not any(node.get("children") for node in doc["nodes"])
    tracks = {t.target: t for t in gltf.read(path).tracks if t.path == "translation"}
    assert tracks
    return tracks


def gltf_curve(path: Path, frames: np.ndarray) -> dict[str, np.ndarray]:
    """The file's own curve of every translation (CUBICSPLINE or LINEAR) at ``frames``, in
    Blender's axes, by node name."""
    curves = {}
    for name, t in gltf_tracks(path).items():
        if t.interpolation == "CUBICSPLINE":
            value, _ = evaluate(t.times, t.values, t.in_slopes, t.out_slopes, frames / FPS)
        else:
            value = np.stack([np.interp(frames / FPS, t.times, c) for c in t.values.T], axis=1)
        curves[name] = gltf_to_blender(value)
    return curves


def key_frames(path: Path) -> dict[str, np.ndarray]:
    """Which of :data:`FRAMES` are key frames, per translation of a glTF file (by node name).

    The keys lie on whole frames (t = frame / 24, rounded to float32: within 1e-6 frames of
    the frame, a shift below 1e-7 m at these speeds)."""
    masks = {}
    for name, t in gltf_tracks(path).items():
        keys = t.times * FPS
        assert np.abs(keys - np.round(keys)).max() < 1e-5
        masks[name] = np.isin(FRAMES, np.round(keys))
    return masks


def lerp_of_frames(curve: np.ndarray) -> np.ndarray:
    """The curve's values at the whole frames, linearly interpolated at every frame of
    :data:`FRAMES`: what a file baked at one sample a frame holds between its samples."""
    return np.stack([np.interp(FRAMES, FRAMES[WHOLE], c[WHOLE]) for c in curve.T], axis=1)


# ---- Blender's USD importer --------------------------------------------------------------------


@pytest.mark.parametrize("case", USD_CASES)
def test_blender_plays_usd_samples_at_sub_frames(blender, played, made, case):
    """Baked at 4 samples a frame, Blender plays retime's curve at every quarter frame, where
    the straight lines between whole frames are off by more than float rounding."""
    want = usd_curve(made.input(case), FRAMES)
    assert_plays(blender, made.output("s4", case), FRAMES, want)
    lines = max(float(np.linalg.norm(lerp_of_frames(c) - c, axis=1).max()) for c in want.values())
    assert lines > DISTINCT


@pytest.mark.parametrize("case", USD_CASES)
def test_blender_plays_usd_samples_at_frames(blender, played, made, case):
    """Baked at 1 sample a frame (the default), Blender plays retime's curve at whole frames
    and interpolates the samples linearly in between, away from the curve."""
    want = usd_curve(made.input(case), FRAMES)
    out = made.output("s1", case)
    assert_plays(blender, out, FRAMES, want, at=WHOLE)
    assert_plays(blender, out, FRAMES, {k: lerp_of_frames(c) for k, c in want.items()})
    off = max(d.max() for d in deviation(played[out], want, ~WHOLE).values())
    assert off > DISTINCT


def test_blender_plays_matrix_op_samples_at_sub_frames(blender, played, made):
    """Blender's "MAT" export (one ``matrix4d xformOp:transform``) baked at 4 samples a frame:
    Blender plays the curve in the translation row at every quarter frame."""
    want = usd_curve(made.input("object_mat"), FRAMES)
    assert_plays(blender, made.output("s4", "object_mat"), FRAMES, want)


def test_blender_plays_root_joint_samples_at_sub_frames(blender, played, made):
    """The armature's root joint (a ``SkelAnimation`` translation) baked at 4 samples a frame:
    the pose bone's head follows the curve at every quarter frame, in the skeleton's space."""
    src = made.input("armature")
    (root,) = [t for t in smoothed_tracks(src) if t.target.endswith("[Root]")]
    want = world_positions(src, "/root/Rig/Rig", _local([root], FRAMES), FRAMES, space="local")
    assert_plays(blender, made.output("s4", "armature"), FRAMES, {"Rig/Root": want})


def test_blender_plays_an_evened_root_joint(blender, played, made):
    """The armature evened by its root joint (``even --warp animation``: its joints and
    rotations move with one warp): the pose bone's head follows the evened curve, the one
    ``even`` plans for the input, at every quarter frame, and not the input's timing."""
    src = made.input("armature")
    asset = usd.read(src)
    plan = even.plan(asset.tracks, EvenOptions(warp="animation", lead=EVEN_ROOT), frame=asset.frame)
    (lead,) = [t for t in plan.changed if t.target == EVEN_ROOT]
    want = world_positions(src, "/root/Rig/Rig", _local([lead], FRAMES), FRAMES, space="local")
    assert_plays(blender, made.output("even", "armature"), FRAMES, {"Rig/Root": want})
    (root,) = [t for t in smoothed_tracks(src) if t.target == EVEN_ROOT]
    before = world_positions(src, "/root/Rig/Rig", _local([root], FRAMES), FRAMES, space="local")
    assert np.abs(want - before).max() > 100 * DISTINCT  # the timing moved


@pytest.mark.parametrize("case", USD_CASES)
def test_blender_45_drops_usd_splines(blender, played, made, case):
    """Blender 4.5's USD importer ignores ``translateX/Y/Z`` splines: every smoothed object
    stays at the origin (the ops' fallback value), while its rotation plays as in the baked
    file (the rest of the stage is read)."""
    want = usd_curve(made.input(case), FRAMES)
    assert max(float(np.abs(c).max()) for c in want.values()) > 0.1  # the curve moves
    out = made.output("spline", case)
    origin = {name: np.zeros((FRAMES.size, 3)) for name in want}
    assert_plays(blender, out, FRAMES, origin, tolerance=float32_tolerance(1.0))
    baked = played[made.output("s1", case)]
    for name in want:
        np.testing.assert_allclose(
            np.abs((played[out].rotations[name] * baked.rotations[name]).sum(axis=1)), 1, atol=1e-6
        )


# ---- Blender's glTF importer -------------------------------------------------------------------


@pytest.mark.parametrize("case", GLTF_CASES)
def test_blender_plays_gltf_key_values(blender, played, made, case):
    """Blender's glTF importer keeps CUBICSPLINE key values at their key times."""
    out = made.output("s4", case)
    assert {t.interpolation for t in gltf_tracks(out).values()} == {"CUBICSPLINE"}
    curve = gltf_curve(out, FRAMES)
    for name, keys in key_frames(out).items():
        assert_plays(blender, out, FRAMES, {name: curve[name]}, at=keys)


@pytest.mark.parametrize("case", GLTF_CASES)
def test_blender_discards_gltf_tangents(blender, played, made, case):
    """Between the keys Blender does not play the file's tangents: it is off retime's curve,
    and for an input that already had CUBICSPLINE keys it plays the smoothed output exactly
    as it played the input, whose tangents were Blender's own."""
    out = made.output("s4", case)
    curve = gltf_curve(out, FRAMES)
    off = max(
        deviation(played[out], {name: curve[name]}, ~keys)[name].max()
        for name, keys in key_frames(out).items()
    )
    assert off > DISTINCT
    src = made.input(case)
    if {t.interpolation for t in gltf_tracks(src).values()} == {"CUBICSPLINE"}:
        before = gltf_curve(src, FRAMES)
        after = gltf_curve(out, FRAMES)
        assert max(float(np.linalg.norm(after[k] - before[k], axis=1).max()) for k in after) > (
            DISTINCT
        )  # the files' curves differ...
        assert_plays(blender, out, FRAMES, played[src].positions)  # ...Blender's do not


# ---- three.js and usd-core ---------------------------------------------------------------------

#: three.js and pxr evaluate the same stored keys and slopes in float64: they agree with retime's
#: curve to float64 rounding of a cubic, relative to the values (~1e-15); this leaves room.
FLOAT64_TOL = 1e-12


@pytest.mark.skipif(not node_tools.node_available(), reason="node is not installed")
@pytest.mark.parametrize("case", GLTF_CASES)
def test_three_plays_gltf_cubicspline(made, case):
    """three.js (GLTFLoader, interpolant and AnimationMixer) plays the file's tangents,
    which are the ones ``smooth`` plans for the input (rounded to float32 as glTF stores them)."""
    out = made.output("s4", case)
    tracks = gltf_tracks(out)
    planned = smooth_tracks(list(gltf_tracks(made.input(case)).values()), SmoothOptions())
    assert {plan.target for plan in planned} == set(tracks)
    for plan in planned:
        for side in ("in_slopes", "out_slopes"):
            f32 = getattr(plan, side).astype(np.float32).astype(np.float64)
            np.testing.assert_array_equal(getattr(tracks[plan.target], side), f32)
    sample = node_tools.three_sample(out, (FRAMES / FPS).tolist(), "both", paths={"translation"})
    found = node_tools.find_tracks(sample, path="translation")
    assert {t["nodeName"] for t in found} == set(tracks)
    for played in found:
        t = tracks[played["nodeName"]]
        assert played["interpolation"] == "CUBICSPLINE"
        want, _ = evaluate(t.times, t.values, t.in_slopes, t.out_slopes, played["times"])
        for mode in ("values", "mixerValues"):
            np.testing.assert_allclose(played[mode], want, rtol=0, atol=FLOAT64_TOL)


def usd_core_positions(path: Path, names: list[str], frames: np.ndarray) -> dict[str, np.ndarray]:
    """World origins of the named prims as pxr composes them (``ComputeLocalToWorldTransform``)."""
    stage = open_stage(path)
    prims = {p.GetName(): p for p in stage.Traverse() if p.GetName() in names}
    found = {}
    for name in names:
        xformable = UsdGeom.Xformable(prims[name])
        found[name] = np.array(
            [np.array(xformable.ComputeLocalToWorldTransform(float(f)))[3, :3] for f in frames]
        )
    return found


@pytest.mark.parametrize("case", USD_CASES)
def test_usd_core_plays_splines(made, case):
    """pxr evaluates the spline output as retime's curve, at twentieths of a frame."""
    frames = np.arange(20, 20 * 61 + 1) / 20.0
    want = usd_curve(made.input(case), frames)
    got = usd_core_positions(made.output("spline", case), list(want), frames)
    for name in want:
        np.testing.assert_allclose(got[name], want[name], rtol=0, atol=FLOAT64_TOL)


@pytest.mark.parametrize("case", USD_CASES)
def test_usd_core_plays_samples(made, case):
    """pxr plays the baked samples as retime's curve at every sample (quarter frames) and
    interpolates linearly between them."""
    want = usd_curve(made.input(case), FRAMES)
    got = usd_core_positions(made.output("s4", case), list(want), FRAMES)
    eighths = (FRAMES[:-1] + FRAMES[1:]) / 2
    between = usd_core_positions(made.output("s4", case), list(want), eighths)
    for name in want:
        np.testing.assert_allclose(got[name], want[name], rtol=0, atol=FLOAT64_TOL)
        np.testing.assert_allclose(
            between[name], (want[name][:-1] + want[name][1:]) / 2, rtol=0, atol=FLOAT64_TOL
        )


def test_viewers_page_names_these_tests():
    """Every test that docs/viewers.md ("Which viewers play it") cites is one of this module."""
    from conftest import ROOT

    page = (ROOT / "docs" / "viewers.md").read_text(encoding="utf-8")
    section = page.split("# Which viewers play it", 1)[1].split("\n## ", 1)[0]
    cited = set(re.findall(r"`(test_\w+)`", section))
    assert len(cited) >= 7
    assert cited <= {name for name in globals() if name.startswith("test_")}
