"""What a new user met first on real glTF assets: a compressed file, a channel kept as it is."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import BENCHMARKS, FIXTURES
from support import node_tools
from support.cli import ERROR_PREFIX, assert_no_traceback, error_lines, retime
from support.gltf_builder import Builder

#: BoxAnimated.glb through ``gltfpack -c`` (fixtures/README.md).
MESHOPT_GLB = FIXTURES / "meshopt" / "BoxAnimated.meshopt.glb"
MESHOPT_REFUSAL = (
    "EXT_meshopt_compression is not supported (decompress it first: gltf-transform copy "
    "IN OUT, from the npm package @gltf-transform/cli)"
)


@pytest.mark.parametrize("command", ["inspect", "smooth", "reduce", "even"])
def test_a_meshopt_compressed_file_is_refused_before_it_is_read(
    tmp_path: Path, command: str
) -> None:
    """Unfixed, the reader read the compressed bytes as they were: "buffer holds 3108 bytes
    but byteLength is 8076" here, "key times are not strictly increasing" elsewhere."""
    src = tmp_path / MESHOPT_GLB.name
    shutil.copyfile(MESHOPT_GLB, src)
    args = [command, src] + ([] if command == "inspect" else ["-o", tmp_path / "out.glb"])
    proc = retime(*args)
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    assert_no_traceback(proc)
    assert error_lines(proc.stderr) == [f"{ERROR_PREFIX}{src}: {MESHOPT_REFUSAL}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [src.name]


def _npx() -> str | None:
    tool = BENCHMARKS / "node_modules" / ".bin" / "gltf-transform"
    return shutil.which("npx") if node_tools.node_available() and tool.exists() else None


@pytest.mark.skipif(_npx() is None, reason="node or benchmarks/node_modules is missing")
def test_the_command_the_refusal_names_decompresses_the_file(tmp_path: Path) -> None:
    """``gltf-transform copy`` decodes the meshopt buffers, and retime reads what it writes."""
    plain = tmp_path / "plain.glb"
    npx = _npx()
    assert npx is not None
    copy = subprocess.run(
        [npx, "--prefix", str(BENCHMARKS), "gltf-transform", "copy", str(MESHOPT_GLB), str(plain)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert copy.returncode == 0, copy.stderr
    proc = retime("smooth", plain, "-o", tmp_path / "out.glb")
    assert proc.returncode == 0, proc.stderr


def _pointer_scene(folder: Path) -> Path:
    """A .gltf with a node translation channel and a KHR_animation_pointer channel that
    animates a material's base colour factor."""
    folder.mkdir(parents=True, exist_ok=True)
    b = Builder()
    t = b.add(np.asarray([0, 1, 2, 3], "<f4"), "SCALAR", bounds=True)
    v = b.add(np.asarray([[0, 0, 0], [1, 0, 0], [1, 1, 0], [3, 1, 0]], "<f4"))
    c = b.add(np.asarray([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1], [1, 1, 1, 1]], "<f4"))
    pointer = "/materials/0/pbrMetallicRoughness/baseColorFactor"
    body = {
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "Mover"}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}],
        "extensionsUsed": ["KHR_animation_pointer"],
        "animations": [
            {
                "samplers": [{"input": t, "output": v}, {"input": t, "output": c}],
                "channels": [
                    {"sampler": 0, "target": {"node": 0, "path": "translation"}},
                    {
                        "sampler": 1,
                        "target": {
                            "path": "pointer",
                            "extensions": {"KHR_animation_pointer": {"pointer": pointer}},
                        },
                    },
                ],
            }
        ],
    }
    (folder / "scene.bin").write_bytes(b.binary())
    path = folder / "scene.gltf"
    path.write_text(json.dumps(b.document(body, "pointer", "scene.bin"), indent=1))
    return path


@pytest.mark.parametrize("command", ["smooth", "reduce"])
def test_an_animation_pointer_channel_is_said_to_be_kept_as_it_is(
    tmp_path: Path, command: str
) -> None:
    """Unfixed, the reason was "pointer not selected (--paths)", while ``--paths pointer`` is
    refused: no choice of the user keeps the channel, retime does."""
    src = _pointer_scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    plan = retime(command, src, "-o", out, "--dry-run", "-v")
    assert plan.returncode == 0, plan.stderr
    reasons = [line for line in plan.stdout.splitlines() if " pointer [" in line]
    assert reasons == [
        "  (no node) pointer [animation 0]: skip: KHR_animation_pointer channels are kept as "
        "they are"
    ]
    proc = retime(command, src, "-o", out)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    kept = doc["animations"][0]["channels"][1]["target"]
    assert kept["path"] == "pointer" and "KHR_animation_pointer" in kept["extensions"]


def test_an_animation_pointer_channel_is_warped_with_its_animation(tmp_path: Path) -> None:
    """``even --warp animation`` moves every channel of the animation, a pointer channel
    too: kept as it is, it would play out of step with the node it animates beside."""
    src = _pointer_scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    args = ("even", src, "-o", out, "--warp", "animation", "--lead", "Mover")
    plan = retime(*args, "--dry-run", "-v")
    assert plan.returncode == 0, plan.stderr
    assert "  (no node) pointer [animation 0]: even (warped with Mover translation" in plan.stdout
