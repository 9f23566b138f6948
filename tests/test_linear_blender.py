"""LINEAR output in Blender's own glTF importer: ``reduce --interpolation linear``, ``smooth
--interpolation linear``, ``even --interpolation linear`` and ``bake``, on Blender's exports
and a 32-bone rig.

Blender's importer keeps LINEAR keys as LINEAR F-curve keys, so such a file plays in Blender
as written. Checked here per Blender release (4.5 and 5.0; a missing release is skipped,
saying how to install it): each output, imported without retime's add-on, plays at every
quarter frame within :data:`METRES` and :data:`DEGREES` of three.js playing the same file
(world transforms, as ``tests/test_blender_addon.py`` compares them): float32 precision, plus
for each rotation a node's transform composes, the share of the angle tolerance that LINEAR
rotation keys leave to players that blend quaternion components, as Blender does (Blender
blends the components and normalises, glTF players slerp; ``retime.hermite.fit.blending``).
The CUBICSPLINE input of ``bake`` plays farther off than that. That the LINEAR file stays within the
tolerance of retime's curve (the cubic output, the input of ``reduce``) at sub-frames is
checked with three.js in ``tests/test_linear_output.py``, on the same files; together: Blender
plays the outputs within the tolerance of retime's curve, to float32 precision.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import BLENDER_FIXTURES, ROOT
from support import blender as bl
from support.node_tools import require_node_modules
from test_blender_addon import DEGREES, FRAMES, METRES, deviations

#: (operation, input, arguments): the outputs played in Blender.
CASES = {
    "reduce_object": ("reduce", "object_sampled.glb", ()),
    "reduce_camera": ("reduce", "camera_sampled.glb", ()),
    # per channel (--error local): the angle tolerance checked below
    "reduce_armature": ("reduce", "armature_sampled.glb", ("--error", "local")),
    "reduce_rig32": ("reduce", "rig32_sampled.glb", ("--error", "local")),
    "smooth_object": ("smooth", "object_sampled.glb", ("--include-baked",)),
    "smooth_camera": ("smooth", "camera_sampled.glb", ("--include-baked",)),
    "smooth_rig32": ("smooth", "rig32_sampled.glb", ("--include-baked",)),
    "bake_object": ("bake", "object_sparse.glb", ()),
    "bake_armature": ("bake", "armature_sparse.glb", ()),
    "bake_rig32": ("bake", "rig32_sparse.glb", ()),
    "even_rig32": ("even", "rig32_sparse.glb", ()),
}


#: The default angle tolerance, and the share of it LINEAR rotation keys leave to a player
#: that blends quaternion components (``retime.hermite.fit.BLEND_SHARE``), restated.
ANGLE_TOLERANCE = 0.05
BLEND_SHARE = 0.1
#: Every node of these scenes is within this distance of each of its ancestors, in metres.
REACH = 3.0


def _depths(path: Path) -> dict[str, int]:
    """Per node name, how many nodes its world transform composes (itself and ancestors)."""
    gltf = pygltflib.GLTF2().load(str(path))
    parent = {c: i for i, node in enumerate(gltf.nodes) for c in node.children or []}

    def depth(i: int) -> int:
        return 1 + depth(parent[i]) if i in parent else 1

    return {node.name: depth(i) for i, node in enumerate(gltf.nodes)}


def _bars(depth: int) -> tuple[float, float]:
    """How far Blender may play a node of ``depth`` from three.js (metres, degrees): float32
    (the add-on tier's bar) plus, per rotation it composes, the blending share of the angle
    tolerance, which moves the node by at most that angle times :data:`REACH`."""
    blend = depth * BLEND_SHARE * ANGLE_TOLERANCE
    return METRES + math.radians(blend) * REACH, DEGREES + blend


@pytest.fixture(scope="module", params=sorted(bl.RELEASES))
def blender(request: pytest.FixtureRequest) -> bl.Blender:
    """Blender of one supported release (skipped, saying how to get it, when absent)."""
    try:
        found = bl.find_release(request.param)
    except bl.BlenderUnusable as exc:
        pytest.fail(str(exc), pytrace=False)
    if found is None:
        pytest.skip(f"Blender (bpy {request.param}) is not installed: {bl.enable(request.param)}")
    return found


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every case's LINEAR output, and the rig's CUBICSPLINE input as it is."""
    out = tmp_path_factory.mktemp("linear")
    found = {}
    for name, (op, src, args) in CASES.items():
        dst = out / f"{name}.glb"
        extra = () if op == "bake" else ("--interpolation", "linear")
        command = [sys.executable, "-m", "retime", op, str(BLENDER_FIXTURES / src)]
        run = subprocess.run(
            [*command, "-o", str(dst), *extra, *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=False,
        )
        assert run.returncode == 0, run.stderr
        found[name] = dst
    found["rig32_cubic"] = BLENDER_FIXTURES / "rig32_sparse.glb"
    return found


@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return bl.build_addon(tmp_path_factory.mktemp("addon") / "retime_blender.zip", ROOT)


_PLAYED: dict[str, dict[Path, dict]] = {}


def played(blender: bl.Blender, addon_zip: Path, outputs: dict[str, Path], tmp: Path) -> dict:
    """Every file imported by Blender's importer alone, in one Blender process per release."""
    if blender.python not in _PLAYED:
        require_node_modules()
        run = bl.addon_play(
            blender, addon_zip, list(outputs.values()), FRAMES, tmp / "user", without=True
        )
        _PLAYED[blender.python] = run.files
    return _PLAYED[blender.python]


@pytest.mark.parametrize("case", sorted(CASES))
def test_blender_plays_linear_output_as_written(
    blender, addon_zip, outputs, tmp_path_factory, case
):
    docs = played(blender, addon_zip, outputs, tmp_path_factory.mktemp("u"))
    found = deviations(outputs[case], docs[outputs[case]])
    # every channel is LINEAR (the rig's leg roots too, keyed in alternating hemispheres),
    # so every node is compared: all 32 bones of the rig
    gltf = pygltflib.GLTF2().load(str(outputs[case]))
    assert {s.interpolation for a in gltf.animations for s in a.samplers} <= {"LINEAR", "STEP"}
    if case.endswith("rig32"):
        assert len([n for n in found if "/" in n]) >= 32
    depth = _depths(outputs[case])
    for name, (metres, angle) in found.items():
        metres_bar, degrees_bar = _bars(depth[name.rsplit("/", 1)[-1]])
        assert metres <= metres_bar, f"{case} in {blender.version}: {name} {metres:.3g} m off"
        assert angle <= degrees_bar, f"{case} in {blender.version}: {name} {angle:.3g}° off"


def test_blender_plays_the_cubic_rig_off_its_curve(blender, addon_zip, outputs, tmp_path_factory):
    """The rig's CUBICSPLINE input, by the same comparison, is farther off than the bar: the
    check can fail, and LINEAR output is what makes the difference."""
    docs = played(blender, addon_zip, outputs, tmp_path_factory.mktemp("u"))
    found = deviations(outputs["rig32_cubic"], docs[outputs["rig32_cubic"]])
    depth = _depths(outputs["rig32_cubic"])
    assert any(
        m > _bars(depth[n.rsplit("/", 1)[-1]])[0] or a > _bars(depth[n.rsplit("/", 1)[-1]])[1]
        for n, (m, a) in found.items()
    ), found


@pytest.mark.blender
@pytest.mark.parametrize("scene", ["object", "camera"])
def test_blender_45_plays_reduced_usd_samples_within_tolerance(tmp_path: Path, scene: str) -> None:
    """``reduce`` on a USD stage (time samples, its default; 1 cm so that few remain): Blender
    4.5's USD importer plays every prim, at every quarter frame, within the tolerance of the
    input as pxr plays it (the samples of Blender's export, linearly interpolated)."""
    from pxr import Usd, UsdGeom

    found = bl.find_release("4.5")
    if found is None:
        pytest.skip(f"Blender (bpy 4.5) is not installed: {bl.enable('4.5')}")
    src = tmp_path / f"{scene}.usda"
    src.write_bytes((BLENDER_FIXTURES / f"{scene}.usda").read_bytes())
    dst = tmp_path / f"{scene}_reduced.usda"
    run = subprocess.run(
        [sys.executable, "-m", "retime", "reduce", str(src), "-o", str(dst), "--tolerance", "0.01"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert run.returncode == 0 and "reduced 0 tracks" not in run.stdout, run.stdout + run.stderr
    frames = np.arange(4, 4 * 61 + 1) / 4.0
    stage = Usd.Stage.Open(str(src))
    expected = {}
    for prim in stage.Traverse():
        if prim.GetName() in ("Cube", "Camera", "Target"):
            expected[prim.GetName()] = np.asarray(
                [
                    list(
                        UsdGeom.Xformable(prim)
                        .ComputeLocalToWorldTransform(Usd.TimeCode(float(f)))
                        .ExtractTranslation()
                    )
                    for f in frames
                ]
            )
    assert expected
    out = Usd.Stage.Open(str(dst))
    counts = [
        out.GetPrimAtPath(p.GetPath()).GetAttribute("xformOp:translate").GetNumTimeSamples()
        for p in stage.Traverse()
        if p.GetName() in expected
    ]
    assert min(counts) < 61, counts
    bl.assert_plays(found, dst, frames, expected, tolerance=0.01 * (1 + 1e-6) + 1e-6)
