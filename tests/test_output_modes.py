"""The permission bits of what retime writes, for every format (:mod:`retime._atomic`).

A new output gets what any new file gets under the user's umask (``0o666 & ~umask``); an
output that replaces a file (``--in-place``, or a rerun over an earlier output) keeps that
file's permission bits; a ``.gltf``'s buffer file gets the ``.gltf``'s, so a private asset's
buffer is as private as its JSON.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
from pathlib import Path

import pytest
from conftest import BOX_GLB, BOX_GLTF, USD_MADE
from support.cli import RETIME

OPS_USDA = USD_MADE / "ops.usda"


def run(*args: object, umask: int = 0o022) -> subprocess.CompletedProcess[str]:
    """``retime ARGS`` under ``umask``."""
    assert RETIME, "the retime console script is not on PATH"
    return subprocess.run(
        [RETIME, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: os.umask(umask),
        check=False,
    )


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def buffers(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.bin"))


@pytest.mark.parametrize(
    ("src", "suffix"),
    [
        (BOX_GLTF, ".gltf"),
        (BOX_GLB, ".glb"),
        (OPS_USDA, ".usda"),
        (OPS_USDA, ".usdc"),
    ],
)
def test_a_new_output_follows_the_umask(tmp_path: Path, src: Path, suffix: str) -> None:
    """Unfixed, every output was 0644 whatever the umask."""
    out = tmp_path / "out" / f"result{suffix}"
    proc = run("smooth", src, "-o", out, umask=0o027)
    assert proc.returncode == 0, proc.stderr
    assert mode(out) == 0o640
    for buffer in buffers(out.parent):
        assert mode(buffer) == 0o640


@pytest.mark.parametrize("src", [BOX_GLTF, BOX_GLB, OPS_USDA], ids=lambda p: p.suffix)
def test_in_place_keeps_the_input_s_mode(tmp_path: Path, src: Path) -> None:
    """Unfixed, ``--in-place`` turned a 0600 file into 0644 (and its new buffer too)."""
    shutil.copytree(src.parent, tmp_path / "in")
    path = tmp_path / "in" / src.name
    path.chmod(0o600)
    before = path.read_bytes()
    proc = run("smooth", path, "--in-place")
    assert proc.returncode == 0, proc.stderr
    assert path.read_bytes() != before  # replaced
    assert mode(path) == 0o600
    if src.suffix == ".gltf":
        (new,) = [b for b in buffers(path.parent) if b.name != "BoxAnimated0.bin"]
        assert mode(new) == 0o600


def test_a_rerun_keeps_the_mode_of_the_output_it_replaces(tmp_path: Path) -> None:
    """The file a rerun replaces gave its mode: a user's ``chmod`` of an output holds."""
    out = tmp_path / "out.glb"
    assert run("smooth", BOX_GLB, "-o", out).returncode == 0
    out.chmod(0o664)
    proc = run("smooth", BOX_GLB, "-o", out, "--method", "catmull-rom", umask=0o077)
    assert proc.returncode == 0, proc.stderr
    assert mode(out) == 0o664
