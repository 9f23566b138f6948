"""Running the ``retime`` console script from the command-line tests, and what they share.

Everything goes through ``shutil.which("retime")`` (a test fails, not skips, if it is
missing). :class:`Mixed` is one ``smooth`` run over a mixed folder of real fixtures (glTF
sample models, the hand-made files, the USD stages) with corrupt files among them; the
``mixed`` fixture in ``tests/conftest.py`` makes it once per session.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import pty
import re
import shutil
import struct
import subprocess
import termios
import threading
import zipfile
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import pytest
from conftest import BOX_GLB, MADE, MODELS, OPENUSD_TESTENV, USD_MADE, USD_WG

from support import gltf_decode as dec

RETIME = shutil.which("retime")
SUFFIXES = (".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz")
GLTF_SUFFIXES = (".gltf", ".glb")
# Must not be imported by --help: retime's heavy dependencies and the independent decoder
# (numpy, pxr, pygltflib), the report command's libraries and the cluster's (dask).
HEAVY = ("numpy", "pxr", "pygltflib", "scipy", "plotly", "matplotlib", "dask", "distributed")
ERROR_PREFIX = "retime: error: "
# tqdm's bar: "n/total [elapsed<remaining, rate...]".
BAR = re.compile(r"\d+/\d+ \[\d\d:\d\d<")


def retime(
    *args: object, cwd: Path | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run the installed console script; never raises on a non-zero exit."""
    if RETIME is None:
        pytest.fail("the 'retime' console script is not on PATH (pip install -e '.[test]')")
    return subprocess.run(
        [RETIME, *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith(ERROR_PREFIX)]


def assert_no_traceback(proc: subprocess.CompletedProcess[str]) -> None:
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stdout, proc.stdout


def snapshot(root: Path) -> dict[str, tuple[int, int, str] | None]:
    """Every file (size, mtime, sha256) and folder (None) under ``root``, by relative path."""
    state: dict[str, tuple[int, int, str] | None] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_dir():
            state[rel] = None
        else:
            st = p.stat()
            state[rel] = (st.st_size, st.st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
    return state


def files_under(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}


def temp_leftovers(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if ".retime-tmp" in p.name or p.name.endswith(".tmp")]


def check_gltf_structure(path: Path) -> None:
    """A written glTF parses, and every external buffer and image it names exists."""
    doc = dec.raw_json(path)
    assert doc["asset"]["version"] == "2.0"
    for i, buf in enumerate(doc.get("buffers", [])):
        uri = buf.get("uri")
        if uri is None:
            assert path.suffix == ".glb", f"{path}: buffers[{i}] has no uri"
            continue
        if uri.startswith("data:"):
            continue
        target = path.parent / unquote(uri)
        assert target.is_file(), f"{path}: buffers[{i}] names {uri}, which is not there"
        assert target.stat().st_size >= buf["byteLength"]
    for i, image in enumerate(doc.get("images", [])):
        uri = image.get("uri")
        if uri and not uri.startswith("data:"):
            assert (path.parent / unquote(uri)).is_file(), f"{path}: images[{i}] {uri} missing"


def relative_tracks(doc: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """An inspect --json document's tracks by input file name."""
    return {Path(f["input"]).resolve().as_posix(): f["tracks"] for f in doc["files"]}


def without_seconds(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: without_seconds(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [without_seconds(v) for v in value]
    return value


def run_in_pty(
    args: list[str],
    cwd: Path,
    *,
    stdout_is_tty: bool = True,
    columns: int = 120,
    env: dict[str, str] | None = None,
) -> tuple[int, str, str]:
    """Run retime with stderr (and stdout unless told) on a pseudo-terminal ``columns``
    wide, in the environment ``env`` (``None``: this one).

    Returns (exit code, what the terminal received, what a stdout pipe received).
    """
    if RETIME is None:
        pytest.fail("the 'retime' console script is not on PATH")
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, columns, 0, 0))
    chunks: list[bytes] = []

    def drain() -> None:
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: every holder of the slave side has closed it
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        proc = subprocess.Popen(
            [RETIME, *args],
            cwd=cwd,
            stdin=slave,
            stdout=slave if stdout_is_tty else subprocess.PIPE,
            stderr=slave,
            close_fds=True,
            env=env,
        )
    finally:
        os.close(slave)
    out, _ = proc.communicate(timeout=120)
    reader.join(timeout=30)
    os.close(master)
    terminal = b"".join(chunks).decode("utf-8", "replace")
    return proc.returncode, terminal, (out or b"").decode("utf-8", "replace")


# ---- a mixed folder of real fixtures with a corrupt file among them -------------------------

CORRUPT_GLB = "broken/BoxAnimated_truncated.glb"
CORRUPT_USD = "usd/broken/unparseable.usda"
CORRUPT = (CORRUPT_GLB, CORRUPT_USD)  # in input (sorted) order


def build_mixed_inputs(root: Path) -> Path:
    """Real glTF models (external .bin, images, GLB, skins) and real USD stages (usda, usdc,
    usdz, a text .usd, sublayers and references resolved relatively), the made files in
    nested folders, a truncated GLB, an unparseable USD layer, and a file that folder search
    must ignore."""
    inputs = root / "inputs"
    shutil.copytree(MODELS / "BoxAnimated" / "glTF", inputs / "box" / "glTF")
    shutil.copy(MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb", inputs / "box")
    shutil.copytree(MODELS / "InterpolationTest" / "glTF", inputs / "interp")
    (inputs / "skins" / "deep" / "er").mkdir(parents=True)
    shutil.copy(MODELS / "CesiumMan/glTF-Binary/CesiumMan.glb", inputs / "skins/deep/er")
    (inputs / "made" / "nested" / "deeper").mkdir(parents=True)
    shutil.copy(MADE / "paper_experiment.gltf", inputs / "made")
    shutil.copy(MADE / "every_channel.gltf", inputs / "made" / "nested")
    shutil.copy(MADE / "paper_uneven.gltf", inputs / "made" / "nested" / "deeper")
    (inputs / "broken").mkdir()
    glb = BOX_GLB.read_bytes()
    (inputs / CORRUPT_GLB).write_bytes(glb[:700])  # header says more bytes than there are
    (inputs / "broken" / "notes.txt").write_text("not an asset; folder search ignores it\n")

    usd = inputs / "usd"
    (usd / "openusd").mkdir(parents=True)
    cubes = OPENUSD_TESTENV / "testUsdImagingGLComposite" / "moving_cubes.usda"
    shutil.copy(cubes, usd / "openusd")
    shutil.copy(
        OPENUSD_TESTENV / "testUsdImagingGLAnimatedCamera/cameraMoving.usda", usd / "openusd"
    )
    from pxr import Sdf

    # The same real stage as binary crate, so .usdc is among the inputs.
    assert Sdf.Layer.FindOrOpen(str(cubes)).Export(str(usd / "openusd" / "moving_cubes.usdc"))
    wg = USD_WG / "test_assets"
    for rel in (
        "USDZ/BoxAnimated/BoxAnimated.usdz",
        "_common/animated_cube_translation.usda",
        "_common/axis.usda",  # no animation at all
        "foundation/stage_configuration/framesPerSecond_timeCodesPerSecond_mixed/48_24.usda",
    ):
        (usd / "wg" / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(wg / rel, usd / "wg" / rel)
    shutil.copytree(USD_MADE / "referenced", usd / "made" / "referenced")
    shutil.copy(USD_MADE / "ops.usda", usd / "made")
    (usd / "broken").mkdir()
    shutil.copy(USD_MADE / "bad" / "unparseable.usda", inputs / CORRUPT_USD)
    return inputs


def good_inputs(inputs: Path) -> list[str]:
    return sorted(
        rel
        for rel in files_under(inputs)
        if Path(rel).suffix.lower() in SUFFIXES and rel not in CORRUPT
    )


def check_usd_output(src: Path, dst: Path, tracks: list[dict[str, Any]]) -> None:
    """The written stage opens with pxr, keeps every key of every translate op exactly where it
    was, and bakes the smoothed ones between their keys."""
    if dst.suffix == ".usdc":
        assert dst.read_bytes()[:8] == b"PXR-USDC", dst
    if dst.suffix == ".usdz":
        assert zipfile.is_zipfile(dst), dst
    from support.usd_support import translate_samples

    before, after = translate_samples(src), translate_samples(dst)
    for key, samples in before.items():
        assert key in after, f"{dst}: {key} lost its animation"
        for t, value in samples.items():
            assert t in after[key], f"{dst}: {key} lost its key at t={t}"
            assert after[key][t] == pytest.approx(value, rel=1e-5, abs=1e-5), (dst, key, t)
    for t in tracks:
        if t["changed"] and "/" not in t["label"] and t["max_interval"] > 1:
            assert len(after[(t["target"], t["label"])]) > t["keys"], (dst, t)


class Mixed:
    """One ``smooth --json -j 2`` run over the mixed folder, shared by several tests."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.inputs = build_mixed_inputs(base)
        self.before = snapshot(self.inputs)
        self.out = base / "out"
        # 48_24.usda sublayers usd-wg-assets' _common, a sibling folder of its own
        trusted = "--allow-outside-paths"
        self.proc = retime("smooth", self.inputs, "-o", self.out, "--json", "-j", "2", trusted)
        self.inspect_in = retime("inspect", self.inputs, "--json", trusted)
        self.inspect_out = retime("inspect", self.out, "--json", trusted)

    def doc(self) -> dict[str, Any]:
        return json.loads(self.proc.stdout)


def assert_smoothed(
    before: list[dict[str, Any]], after: list[dict[str, Any]], output: Path
) -> None:
    """What inspect says of a written file, against what it said of its input.

    The same tracks over the same time range. glTF: the changed ones are now CUBICSPLINE with
    the same keys, and smoothing them again would change nothing. USD (default --usd-output
    samples): the changed ones are baked at every frame, so they have at least their keys.
    Tracks that were skipped are as they were.
    """
    ident = [(t["target"], t["path"], t["label"], t["start"], t["end"]) for t in before]
    assert [(t["target"], t["path"], t["label"], t["start"], t["end"]) for t in after] == ident
    for old, new in zip(before, after, strict=True):
        if not old["changed"]:
            assert (new["interpolation"], new["keys"]) == (old["interpolation"], old["keys"])
        elif output.suffix in GLTF_SUFFIXES:
            assert (new["interpolation"], new["keys"]) == ("CUBICSPLINE", old["keys"])
            assert not new["changed"], (output, new)
        else:
            assert new["keys"] >= old["keys"], (output, new)
