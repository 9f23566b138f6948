"""The ``retime`` command line, run as the installed console script in a subprocess.

Everything here goes through ``shutil.which("retime")`` (the test fails, not skips, if it is
missing): exit codes, what is on stdout and stderr, and what is written to disk. Inputs are
copies of the real fixtures (glTF sample models, the hand-made files, the USD stages) in a
temporary folder, with corrupt files among them.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata
import json
import os
import pty
import re
import shutil
import struct
import subprocess
import sys
import termios
import threading
import zipfile
from pathlib import Path
from typing import Any
from urllib.parse import unquote



import pytest
from support import gltf_factory, node_tools

ROOT = Path(__file__).resolve().parents[1]
MADE = ROOT / "fixtures" / "made"
MODELS = ROOT / "fixtures" / "gltf-sample-assets" / "Models"
USD = ROOT / "fixtures" / "usd"
OPENUSD_TESTENV = USD / "OpenUSD" / "pxr" / "usdImaging" / "usdImagingGL" / "testenv"
WG = USD / "usd-wg-assets"
RETIME = shutil.which("retime")
SUFFIXES = (".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz")
GLTF_SUFFIXES = (".gltf", ".glb")
# Must not be imported by --help: the three, and the report command's libraries.
HEAVY = ("numpy", "pxr", "pygltflib", "scipy", "plotly", "matplotlib")
ERROR_PREFIX = "retime: error: "
# tqdm's bar: "n/total [elapsed<remaining, rate...]".
BAR = re.compile(r"\d+/\d+ \[\d\d:\d\d<")


# ---- helpers --------------------------------------------------------------------------------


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


def gltf_json(path: Path) -> dict[str, Any]:
    """The JSON of a .gltf, or of a .glb's JSON chunk, read without retime."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        length, kind = struct.unpack_from("<II", data, 12)
        assert kind == 0x4E4F534A, f"{path}: first GLB chunk is not JSON"
        return json.loads(data[20 : 20 + length])
    return json.loads(data)


def channel_interpolations(doc: dict[str, Any]) -> list[str]:
    """Each animation channel's sampler interpolation, in file order (the order of tracks)."""
    return [
        anim["samplers"][ch["sampler"]].get("interpolation", "LINEAR")
        for anim in doc.get("animations", [])
        for ch in anim.get("channels", [])
    ]


def check_gltf_structure(path: Path) -> None:
    """A written glTF parses, and every external buffer and image it names exists."""
    doc = gltf_json(path)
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


def run_in_pty(args: list[str], cwd: Path, *, stdout_is_tty: bool = True) -> tuple[int, str, str]:
    """Run retime with stderr (and stdout unless told) on a 120-column pseudo-terminal.

    Returns (exit code, what the terminal received, what a stdout pipe received).
    """
    if RETIME is None:
        pytest.fail("the 'retime' console script is not on PATH")
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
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
    glb = (MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb").read_bytes()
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
    wg = WG / "test_assets"
    for rel in (
        "USDZ/BoxAnimated/BoxAnimated.usdz",
        "_common/animated_cube_translation.usda",
        "_common/axis.usda",  # no animation at all
        "foundation/stage_configuration/framesPerSecond_timeCodesPerSecond_mixed/48_24.usda",
    ):
        (usd / "wg" / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(wg / rel, usd / "wg" / rel)
    shutil.copytree(USD / "made" / "referenced", usd / "made" / "referenced")
    shutil.copy(USD / "made" / "ops.usda", usd / "made")
    (usd / "broken").mkdir()
    shutil.copy(USD / "made" / "bad" / "unparseable.usda", inputs / CORRUPT_USD)
    return inputs


def good_inputs(inputs: Path) -> list[str]:
    return sorted(
        rel
        for rel in files_under(inputs)
        if Path(rel).suffix.lower() in SUFFIXES and rel not in CORRUPT
    )


def usd_samples(path: Path) -> dict[tuple[str, str], dict[float, tuple[float, ...]]]:
    """Every composed, time-sampled ``xformOp:translate*`` attribute of a stage, read with pxr:
    ``{(prim path, attribute): {time: value}}``."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    assert stage, f"pxr cannot open {path}"
    found = {}
    for prim in stage.TraverseAll():
        for attr in prim.GetAttributes():
            if attr.GetName().startswith("xformOp:translate") and attr.GetNumTimeSamples():
                values = {}
                for t in attr.GetTimeSamples():
                    v = attr.Get(t)
                    values[t] = tuple(map(float, v)) if hasattr(v, "__len__") else (float(v),)
                found[(str(prim.GetPath()), attr.GetName())] = values
    return found


def check_usd_output(src: Path, dst: Path, tracks: list[dict[str, Any]]) -> None:
    """The written stage opens with pxr, keeps every key of every translate op exactly where it
    was, and bakes the smoothed ones between their keys."""
    if dst.suffix == ".usdc":
        assert dst.read_bytes()[:8] == b"PXR-USDC", dst
    if dst.suffix == ".usdz":
        assert zipfile.is_zipfile(dst), dst
    before, after = usd_samples(src), usd_samples(dst)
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
        self.proc = retime("smooth", self.inputs, "-o", self.out, "--json", "-j", "2")
        self.inspect_in = retime("inspect", self.inputs, "--json")
        self.inspect_out = retime("inspect", self.out, "--json")

    def doc(self) -> dict[str, Any]:
        return json.loads(self.proc.stdout)


@pytest.fixture(scope="module")
def mixed(tmp_path_factory: pytest.TempPathFactory) -> Mixed:
    return Mixed(tmp_path_factory.mktemp("mixed"))


def test_mixed_folder_bad_file_does_not_stop_the_batch(mixed: Mixed) -> None:
    proc = mixed.proc
    assert proc.returncode == 1, proc.stderr
    assert_no_traceback(proc)
    errors = error_lines(proc.stderr)
    assert len(errors) == len(CORRUPT), proc.stderr
    for line, rel in zip(errors, CORRUPT, strict=True):
        prefix = f"{ERROR_PREFIX}{mixed.inputs / rel}: "
        assert line.startswith(prefix), line
        assert len(line) > len(prefix) + 5  # says what is wrong
    summary = mixed.doc()["summary"]
    good = good_inputs(mixed.inputs)
    assert any(rel.endswith(GLTF_SUFFIXES) for rel in good)
    assert {Path(rel).suffix for rel in good} >= {".usda", ".usdc", ".usdz"}
    assert summary["files"] == len(good) + len(CORRUPT)
    assert summary["failed"] == len(CORRUPT)
    assert summary["succeeded"] == len(good)
    # The inputs are untouched.
    assert snapshot(mixed.inputs) == mixed.before


def test_mixed_folder_output_tree_mirrors_input_tree(mixed: Mixed) -> None:
    good = good_inputs(mixed.inputs)
    written = files_under(mixed.out)
    # Every good input at the same relative path; nothing for the corrupt files or the .txt.
    assert {rel for rel in written if not rel.endswith(".bin")} == set(good)
    assert not temp_leftovers(mixed.out)
    # .gltf outputs whose input had external buffers get a .bin beside them, and only they do.
    bins = set()
    for rel in good:
        if not rel.endswith(".gltf"):
            continue
        uris = [b.get("uri", "") for b in gltf_json(mixed.inputs / rel).get("buffers", [])]
        if any(not u.startswith("data:") for u in uris):
            out_doc = gltf_json(mixed.out / rel)
            for buf in out_doc["buffers"]:
                assert "/" not in buf["uri"], f"{rel}: buffer not beside the .gltf: {buf['uri']}"
                bins.add((Path(rel).parent / unquote(buf["uri"])).as_posix())
    assert bins, "the mixed folder has no .gltf with an external buffer"
    assert {rel for rel in written if rel.endswith(".bin")} == bins
    assert "box/glTF/BoxAnimated.gltf" in written
    assert "made/nested/deeper/paper_uneven.gltf" in written
    assert "usd/wg/USDZ/BoxAnimated/BoxAnimated.usdz" in written


def test_mixed_folder_good_outputs_are_valid(mixed: Mixed) -> None:
    inspected = relative_tracks(json.loads(mixed.inspect_in.stdout))
    good = good_inputs(mixed.inputs)
    for rel in good:
        if rel.endswith(GLTF_SUFFIXES):
            check_gltf_structure(mixed.out / rel)
        else:
            tracks = inspected[(mixed.inputs / rel).resolve().as_posix()]
            check_usd_output(mixed.inputs / rel, mixed.out / rel, tracks)
    # What retime itself reads back: every output opens (inspect exit 0, no error line).
    assert mixed.inspect_out.returncode == 0, mixed.inspect_out.stderr
    assert not error_lines(mixed.inspect_out.stderr)


@pytest.mark.skipif(not node_tools.node_available(), reason="node is not installed")
def test_mixed_folder_gltf_outputs_pass_the_khronos_validator(mixed: Mixed) -> None:
    outputs = [mixed.out / rel for rel in good_inputs(mixed.inputs) if rel.endswith(GLTF_SUFFIXES)]
    reports = node_tools.validate_many(outputs)
    for path, report in reports.items():
        errors = node_tools.messages(report, node_tools.ERROR)
        assert report["issues"]["numErrors"] == 0, (path, errors)


def test_json_is_one_document_and_nothing_else(mixed: Mixed) -> None:
    stdout = mixed.proc.stdout
    doc = json.loads(stdout)  # raises on anything after the document
    assert stdout.lstrip().startswith("{")
    assert doc["command"] == "smooth"
    assert doc["dry_run"] is False
    # The error went to stderr and into its file's entry, not onto stdout as text.
    assert ERROR_PREFIX not in stdout
    bad = [f for f in doc["files"] if not f["ok"]]
    assert [Path(f["input"]) for f in bad] == [mixed.inputs / rel for rel in CORRUPT]
    assert [f"{ERROR_PREFIX}{f['error']}" for f in bad] == error_lines(mixed.proc.stderr)
    for entry in bad:
        assert entry["error"].startswith(entry["input"])
        assert entry["changed"] == [] and entry["skipped"] == []
        assert not Path(entry["output"]).exists()
    for entry in doc["files"]:
        assert isinstance(entry["seconds"], float) and entry["seconds"] >= 0


def test_json_results_in_input_order_with_outputs_that_exist(mixed: Mixed) -> None:
    doc = mixed.doc()
    inputs = [Path(f["input"]) for f in doc["files"]]
    expected = sorted(p for p in mixed.inputs.rglob("*") if p.suffix in SUFFIXES)
    assert inputs == expected
    for entry in doc["files"]:
        if entry["ok"]:
            src = Path(entry["input"]).relative_to(mixed.inputs)
            assert Path(entry["output"]) == mixed.out / src
            assert Path(entry["output"]).is_file()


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


def test_json_tracks_match_inspect_and_the_written_files(mixed: Mixed) -> None:
    doc = mixed.doc()
    assert mixed.inspect_in.returncode == 1  # the corrupt files
    inspected = relative_tracks(json.loads(mixed.inspect_in.stdout))
    reinspected = relative_tracks(json.loads(mixed.inspect_out.stdout))
    total_changed = 0
    for entry in (f for f in doc["files"] if f["ok"]):
        tracks = inspected[Path(entry["input"]).resolve().as_posix()]
        # smooth's changed/skipped lists are exactly what inspect predicts, with reasons.
        assert entry["changed"] == [t for t in tracks if t["changed"]], entry["input"]
        assert entry["skipped"] == [t for t in tracks if not t["changed"]], entry["input"]
        assert all(t["reason"] for t in entry["skipped"])
        assert all(t["reason"] is None for t in entry["changed"])
        total_changed += len(entry["changed"])
        output = Path(entry["output"])
        after = reinspected[output.resolve().as_posix()]
        assert_smoothed(tracks, after, output)
        if output.suffix in GLTF_SUFFIXES:
            # Read the written file without retime: each channel's sampler interpolation.
            expected = ["CUBICSPLINE" if t["changed"] else t["interpolation"] for t in tracks]
            assert channel_interpolations(gltf_json(output)) == expected, output
    assert total_changed >= 10


def test_j2_and_j1_give_identical_bytes_and_order(mixed: Mixed) -> None:
    out1 = mixed.base / "out_j1"
    proc = retime("smooth", mixed.inputs, "-o", out1, "--json", "-j", "1")
    assert proc.returncode == 1
    assert files_under(out1) == files_under(mixed.out)
    for rel in sorted(files_under(out1)):
        assert (out1 / rel).read_bytes() == (mixed.out / rel).read_bytes(), rel
    one, two = json.loads(proc.stdout), mixed.doc()
    assert [f["input"] for f in one["files"]] == [f["input"] for f in two["files"]]
    for a, b in zip(one["files"], two["files"], strict=True):
        a = without_seconds(a)
        b = without_seconds(b)
        a["output"] = b["output"] = None
        if a["error"]:
            a["error"] = b["error"] = a["error"] == b["error"]
        assert a == b
    assert error_lines(proc.stderr) == error_lines(mixed.proc.stderr)


def test_text_report_in_input_order_whatever_finishes_first(tmp_path: Path) -> None:
    """A slow file first, fast ones after, two workers: lines still come in input order."""
    big = gltf_factory.big_file(tmp_path / "in" / "z_big.gltf", channels=60, keys=4000)
    small = shutil.copy(MADE / "paper_uneven.gltf", tmp_path / "in")
    box = shutil.copy(MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb", tmp_path / "in")
    order = [big, Path(small), Path(box), MADE / "every_channel.gltf"]
    runs = {}
    for jobs in ("1", "2"):
        cwd = tmp_path / f"j{jobs}"
        cwd.mkdir()
        proc = retime("smooth", *order, "-o", "out", "-j", jobs, cwd=cwd)
        assert proc.returncode == 0, proc.stderr
        runs[jobs] = [re.sub(r"\d+\.\d+ s\b", "T s", line) for line in proc.stdout.splitlines()]
        named = [line for line in runs[jobs] if " -> " in line]
        assert [line.split(" -> ")[0] for line in named] == [str(p) for p in order]
    assert runs["1"] == runs["2"]
    for name in ("z_big.gltf", "paper_uneven.gltf", "BoxAnimated.glb", "every_channel.gltf"):
        one = (tmp_path / "j1" / "out" / name).read_bytes()
        assert one == (tmp_path / "j2" / "out" / name).read_bytes(), name


# ---- dry run --------------------------------------------------------------------------------


def test_dry_run_writes_nothing_and_lists_tracks_with_reasons(tmp_path: Path) -> None:
    inputs = build_mixed_inputs(tmp_path)
    one_key = gltf_factory.one_key_file(inputs / "made" / "one_key.gltf")
    before = snapshot(tmp_path)
    proc = retime("smooth", inputs, "-o", tmp_path / "out", "--dry-run", "-j", "2")
    assert snapshot(tmp_path) == before
    assert not (tmp_path / "out").exists()
    assert proc.returncode == 1  # the corrupt files are still reported
    assert len(error_lines(proc.stderr)) == len(CORRUPT)
    lines = proc.stdout.splitlines()
    inspected = retime("inspect", inputs / "made", inputs / "usd" / "made", "--json")
    assert inspected.returncode == 0, inspected.stderr
    tracks = relative_tracks(json.loads(inspected.stdout))
    every = tracks[(inputs / "made/nested/every_channel.gltf").resolve().as_posix()]
    single = tracks[one_key.resolve().as_posix()]
    ops = tracks[(inputs / "usd/made/ops.usda").resolve().as_posix()]
    reasons = {t["reason"] for t in every + single + ops if t["reason"]}
    assert any("STEP" in r for r in reasons)
    assert any("rotation" in r for r in reasons)
    assert any("single key" in r for r in reasons)
    assert any("single key" in (t["reason"] or "") for t in ops)  # a USD op with one sample
    for t in every + single + ops:
        matching = [ln for ln in lines if t["target"] in ln and t["path"] in ln]
        assert matching, f"no line for {t['target']} {t['path']} in:\n{proc.stdout}"
        if t["changed"]:
            assert any("skip" not in ln.lower() for ln in matching), matching
        else:
            assert any(t["reason"] in ln for ln in matching), (t["reason"], matching)
    assert snapshot(tmp_path) == before


def test_dry_run_json_reports_the_same_changes_and_writes_nothing(mixed: Mixed) -> None:
    out = mixed.base / "dry_out"
    before = snapshot(mixed.base)
    proc = retime("smooth", mixed.inputs, "-o", out, "--dry-run", "--json", "-j", "2")
    assert snapshot(mixed.base) == before
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    real = mixed.doc()
    assert doc["dry_run"] is True
    assert all(f["dry_run"] for f in doc["files"])
    for dry, wet in zip(doc["files"], real["files"], strict=True):
        assert dry["input"] == wet["input"]
        assert dry["changed"] == wet["changed"]
        assert dry["skipped"] == wet["skipped"]
        assert not Path(dry["output"]).exists()


# ---- in place -------------------------------------------------------------------------------


def test_in_place_on_a_copy_changes_the_animation_atomically(mixed: Mixed, tmp_path: Path) -> None:
    tree = tmp_path / "tree"
    shutil.copytree(mixed.inputs, tree)
    before_files = files_under(tree)
    before = snapshot(tree)
    inspected = retime("inspect", tree, "--json")
    proc = retime("smooth", tree, "--in-place", "--json", "-j", "2")
    assert proc.returncode == 1, proc.stderr  # the corrupt files
    assert len(error_lines(proc.stderr)) == len(CORRUPT)
    assert_no_traceback(proc)
    assert not temp_leftovers(tree), temp_leftovers(tree)
    after = snapshot(tree)
    after_files = files_under(tree)
    # Only .bin files may be added (beside a .gltf); nothing is removed.
    assert before_files <= after_files
    assert all(
        rel.endswith(".bin") and (tree / rel).with_suffix(".gltf").is_file()
        for rel in after_files - before_files
    )
    # The corrupt files are left exactly as they were.
    for rel in CORRUPT:
        assert after[rel] == before[rel]
    doc = json.loads(proc.stdout)
    old_tracks = relative_tracks(json.loads(inspected.stdout))
    new = retime("inspect", tree, "--json")
    new_tracks = relative_tracks(json.loads(new.stdout))
    rewritten = set()
    for entry in doc["files"]:
        if not entry["ok"]:
            continue
        assert entry["output"] == entry["input"]
        key = Path(entry["input"]).resolve().as_posix()
        rel = Path(entry["input"]).relative_to(tree).as_posix()
        assert_smoothed(old_tracks[key], new_tracks[key], Path(rel))
        if rel.endswith(GLTF_SUFFIXES) and entry["changed"]:
            assert after[rel] != before[rel], f"{rel} was not rewritten"
            rewritten.add(Path(rel).suffix)
        if not rel.endswith(GLTF_SUFFIXES):
            check_usd_output(mixed.inputs / rel, tree / rel, old_tracks[key])
            if any(t["changed"] and t["max_interval"] > 1 for t in old_tracks[key]):
                assert after[rel] != before[rel], f"{rel} was not rewritten"
                rewritten.add(Path(rel).suffix)
    assert rewritten >= {".gltf", ".glb", ".usda", ".usdz"}
    # In place and -o write the same bytes where no path in the file depends on its folder.
    for rel in good_inputs(mixed.inputs):
        if rel.endswith((".glb", ".usdc", ".usdz")):
            assert (tree / rel).read_bytes() == (mixed.out / rel).read_bytes(), rel
    # A second run finds nothing more to change in the glTF files (now cubic).
    again = json.loads(retime("smooth", tree, "--in-place", "--json", "-j", "2").stdout)
    gltf = [f for f in again["files"] if f["ok"] and f["input"].endswith(GLTF_SUFFIXES)]
    assert gltf and all(f["changed"] == [] for f in gltf)


def test_options_work_the_same_for_one_file_or_many(tmp_path: Path) -> None:
    gltf = MADE / "every_channel.gltf"
    usd = OPENUSD_TESTENV / "testUsdImagingGLComposite" / "moving_cubes.usda"
    options = [
        "--include-step",
        "--paths",
        "translation,scale",
        "--samples-per-frame",
        "2",
        "--method",
        "centripetal",
        "--ends",
        "one-sided",
        "--continuity",
        "velocity",
    ]
    many = retime("smooth", gltf, usd, "-o", tmp_path / "many", *options, "--json", "-j", "2")
    assert many.returncode == 0, many.stderr
    for src, one in ((gltf, "one.gltf"), (usd, "one.usda")):
        proc = retime("smooth", src, "-o", tmp_path / one, *options)
        assert proc.returncode == 0, proc.stderr
        assert (tmp_path / one).read_bytes() == (tmp_path / "many" / src.name).read_bytes()
    # The options took effect: the same verdicts as inspect with them, unlike the defaults.
    inspected = json.loads(retime("inspect", gltf, usd, *options, "--json").stdout)
    for entry, predicted in zip(json.loads(many.stdout)["files"], inspected["files"], strict=True):
        assert entry["changed"] == [t for t in predicted["tracks"] if t["changed"]]
    changed = {(t["target"], t["path"]) for t in json.loads(many.stdout)["files"][0]["changed"]}
    assert {("Stepper", "translation"), ("TwoKeys", "scale")} <= changed
    baked = json.loads(retime("inspect", tmp_path / "one.usda", "--json").stdout)
    assert [t["keys"] for t in baked["files"][0]["tracks"]] == [5, 5]  # 0..2, 2 per frame
    retime("smooth", gltf, "-o", tmp_path / "default.gltf")
    assert (tmp_path / "default.gltf").read_bytes() != (tmp_path / "one.gltf").read_bytes()


def test_usd_spline_override_for_many_files(tmp_path: Path) -> None:
    cubes = OPENUSD_TESTENV / "testUsdImagingGLComposite" / "moving_cubes.usda"
    ops = USD / "made" / "ops.usda"
    out = tmp_path / "out"
    proc = retime("smooth", cubes, ops, "-o", out, "--usd-output", "spline", "--override")
    assert proc.returncode == 0, proc.stderr
    from pxr import Sdf

    for src in (cubes, ops):
        layer = Sdf.Layer.FindOrOpen(str(out / src.name))
        (sub,) = layer.subLayerPaths  # a small layer over the input
        assert (out / sub).resolve() == src.resolve()
        assert ".spline" in (out / src.name).read_text()
    doc = json.loads(retime("inspect", out / cubes.name, "--json").stdout)
    tracks = doc["files"][0]["tracks"]
    assert [(t["target"], t["interpolation"]) for t in tracks] == [
        ("/MyCube1", "CUBICSPLINE"),
        ("/MyCube2", "CUBICSPLINE"),
    ]
    assert not any(t["changed"] for t in tracks)


# ---- bad files ------------------------------------------------------------------------------


def test_corrupt_file_is_one_error_line_and_nothing_at_the_output(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes((MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb").read_bytes()[:700])
    existing = tmp_path / "existing.glb"
    existing.write_bytes(b"previous content")
    for dst in (tmp_path / "new.glb", existing):
        proc = retime("smooth", bad, "-o", dst)
        assert proc.returncode == 1
        assert_no_traceback(proc)
        assert error_lines(proc.stderr) == proc.stderr.splitlines()
        assert len(error_lines(proc.stderr)) == 1
        assert error_lines(proc.stderr)[0].startswith(f"{ERROR_PREFIX}{bad}: ")
    assert not (tmp_path / "new.glb").exists()
    assert existing.read_bytes() == b"previous content"
    assert not temp_leftovers(tmp_path)


def test_a_failed_write_leaves_nothing_at_the_output(tmp_path: Path) -> None:
    """The .bin of a .gltf cannot be put in place (a folder has its name): neither file is."""
    src = MODELS / "BoxAnimated" / "glTF" / "BoxAnimated.gltf"
    (tmp_path / "out" / "scene.bin").mkdir(parents=True)
    proc = retime("smooth", src, "-o", tmp_path / "out" / "scene.gltf")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert line.startswith(f"{ERROR_PREFIX}{src}: ")
    assert files_under(tmp_path) == set()
    assert (tmp_path / "out" / "scene.bin").is_dir()


def test_output_folder_that_is_a_file(tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("keep me")
    inputs = [MADE / "paper_experiment.gltf", MADE / "paper_uneven.gltf"]
    proc = retime("smooth", *inputs, "-o", blocker)
    assert proc.returncode == 2  # a usage error, said once, not a failure per file
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert "need an output folder" in line
    assert blocker.read_text() == "keep me"
    assert not temp_leftovers(tmp_path)


def _truncated_glb(path: Path) -> Path:
    """A real GLB cut short: its header promises more bytes than the file has."""
    path.write_bytes((MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb").read_bytes()[:700])
    return path


def _odd(change: Any) -> Any:
    def make(path: Path) -> Path:
        doc = gltf_factory.load_base()
        change(doc)
        return gltf_factory.write(doc, path)

    return make


# glTF files whose JSON has the wrong shape somewhere: each must be one error line naming the
# file, whether the reader foresaw the problem or it surfaced as an unexpected exception.
ODD_FILES = {
    "sampler without input": _odd(lambda d: d["animations"][0]["samplers"][0].pop("input")),
    "animation is a string": _odd(lambda d: d.__setitem__("animations", ["x"])),
    "channel target is a string": _odd(
        lambda d: d["animations"][0]["channels"][0].__setitem__("target", "x")
    ),
    "node index is a string": _odd(
        lambda d: d["animations"][0]["channels"][0]["target"].__setitem__("node", "x")
    ),
    "negative accessor count": _odd(lambda d: d["accessors"][2].__setitem__("count", -1)),
    "buffers is a string": _odd(lambda d: d.__setitem__("buffers", "x")),
    "unknown interpolation": _odd(
        lambda d: d["animations"][0]["samplers"][0].__setitem__("interpolation", "SMOOTH")
    ),
    "missing buffer view": _odd(lambda d: d["accessors"][2].__setitem__("bufferView", 42)),
    "truncated GLB": _truncated_glb,
    "not JSON": lambda p: (p.write_bytes(b"{ not json"), p)[1],
}


@pytest.mark.parametrize("make", ODD_FILES.values(), ids=ODD_FILES.keys())
def test_odd_file_is_one_error_line_in_smooth_and_inspect(tmp_path: Path, make: Any) -> None:
    odd = make(tmp_path / "a_odd.glb" if make is _truncated_glb else tmp_path / "a_odd.gltf")
    good = Path(shutil.copy(MADE / "paper_uneven.gltf", tmp_path / "b_good.gltf"))
    for proc in (
        retime("smooth", odd, good, "-o", tmp_path / "out", "-j", "1"),
        retime("inspect", odd, good),
    ):
        assert proc.returncode == 1
        assert_no_traceback(proc)
        assert proc.stderr.splitlines() == error_lines(proc.stderr), proc.stderr
        (line,) = error_lines(proc.stderr)
        assert line.startswith(f"{ERROR_PREFIX}{odd}: "), line
        assert len(line) > len(f"{ERROR_PREFIX}{odd}: ") + 5  # says what is wrong
        assert str(good) in proc.stdout  # the next file was still done
    assert files_under(tmp_path / "out") == {"b_good.gltf"}


def test_traceback_only_with_debug(tmp_path: Path) -> None:
    bad = _truncated_glb(tmp_path / "a_bad.glb")
    odd = ODD_FILES["animation is a string"](tmp_path / "b_odd.gltf")
    good = shutil.copy(MADE / "paper_uneven.gltf", tmp_path / "c_good.gltf")
    for jobs in ("1", "2"):
        plain = retime("smooth", bad, odd, good, "-o", tmp_path / f"out{jobs}", "-j", jobs)
        assert plain.returncode == 1
        assert_no_traceback(plain)
        assert len(error_lines(plain.stderr)) == 2
        debug = retime(
            "smooth", bad, odd, good, "-o", tmp_path / f"dbg{jobs}", "-j", jobs, "--debug"
        )
        assert debug.returncode == 1
        assert debug.stderr.count("Traceback") == 2, debug.stderr
        assert len(error_lines(debug.stderr)) == 2
        assert (tmp_path / f"dbg{jobs}" / "c_good.gltf").is_file()
    plain = retime("inspect", bad, odd, good)
    assert_no_traceback(plain)
    debug = retime("inspect", bad, odd, good, "--debug")
    assert debug.returncode == 1
    assert debug.stderr.count("Traceback") == 2, debug.stderr
    assert len(error_lines(debug.stderr)) == 2
    assert str(good) in debug.stdout


def test_unsupported_file_type_is_one_error_line(tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("hello\n")
    good = shutil.copy(MADE / "paper_experiment.gltf", tmp_path)
    proc = retime("smooth", notes, good, "-o", tmp_path / "out")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    errors = error_lines(proc.stderr)
    assert len(errors) == 1, proc.stderr
    assert errors[0].startswith(f"{ERROR_PREFIX}{notes}: ")
    assert ".txt" in errors[0]
    assert files_under(tmp_path / "out") == {"paper_experiment.gltf"}
    inspect = retime("inspect", notes)
    assert inspect.returncode == 1
    assert error_lines(inspect.stderr) == inspect.stderr.splitlines()
    assert len(error_lines(inspect.stderr)) == 1 and str(notes) in inspect.stderr


def test_missing_input_is_one_error_line(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.glb"
    proc = retime("smooth", missing, "-o", tmp_path / "out.glb")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    assert len(error_lines(proc.stderr)) == 1 and str(missing) in proc.stderr
    assert not (tmp_path / "out.glb").exists()


# ---- usage errors ---------------------------------------------------------------------------


USAGE_ERRORS = {
    "no command": [],
    "unknown command": ["frobnicate"],
    "smooth without inputs": ["smooth"],
    "smooth -o without inputs": ["smooth", "-o", "out"],
    "-o with --in-place": ["smooth", "IN", "-o", "out.gltf", "--in-place"],
    "neither -o nor --in-place": ["smooth", "IN"],
    "unknown --method": ["smooth", "IN", "-o", "out.gltf", "--method", "bogus"],
    "unknown --method with --json": ["smooth", "IN", "-o", "out.gltf", "--method", "x", "--json"],
    "unknown --ends": ["smooth", "IN", "-o", "out.gltf", "--ends", "bogus"],
    "unknown --continuity": ["smooth", "IN", "-o", "out.gltf", "--continuity", "bogus"],
    "--paths rotation": ["smooth", "IN", "-o", "out.gltf", "--paths", "rotation"],
    "--paths with rotation": ["smooth", "IN", "-o", "out.gltf", "--paths", "translation,rotation"],
    "unknown --paths": ["smooth", "IN", "-o", "out.gltf", "--paths", "colour"],
    "--samples-per-frame 0": ["smooth", "IN", "-o", "out.gltf", "--samples-per-frame", "0"],
    "--samples-per-frame text": ["smooth", "IN", "-o", "out.gltf", "--samples-per-frame", "x"],
    "unknown --usd-output": ["smooth", "IN", "-o", "out.gltf", "--usd-output", "bogus"],
    "-j text": ["smooth", "IN", "-o", "out.gltf", "-j", "many"],
    "-j 0": ["smooth", "IN", "-o", "out.gltf", "-j", "0"],
    "-j negative": ["smooth", "IN", "-o", "out.gltf", "-j", "-2"],
    "inspect without files": ["inspect"],
    "inspect unknown --method": ["inspect", "IN", "--method", "bogus"],
    "inspect --paths rotation": ["inspect", "IN", "--paths", "rotation"],
    "two inputs to one output": ["smooth", "IN", "OTHER/paper_experiment.gltf", "-o", "out"],
    "unknown option": ["smooth", "IN", "-o", "out.gltf", "--frobnicate"],
}


@pytest.mark.parametrize("args", USAGE_ERRORS.values(), ids=USAGE_ERRORS.keys())
def test_usage_errors_exit_2(tmp_path: Path, args: list[str]) -> None:
    src = shutil.copy(MADE / "paper_experiment.gltf", tmp_path)
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(MADE / "paper_experiment.gltf", other)
    before = snapshot(tmp_path)
    argv = [str(src) if a == "IN" else a.replace("OTHER", str(other)) for a in args]
    proc = retime(*argv, cwd=tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stdout == ""
    assert_no_traceback(proc)
    assert "error" in proc.stderr
    assert snapshot(tmp_path) == before


# ---- version, help, imports -----------------------------------------------------------------


def test_version() -> None:
    proc = retime("--version")
    assert proc.returncode == 0
    version = importlib.metadata.version("retime")
    assert proc.stdout.strip() == f"retime {version}"
    import retime as package

    assert package.__version__ == version


@pytest.mark.parametrize(
    ("command", "example"),
    [
        ("smooth", r"^\s+retime smooth \S+.* (-o \S+|--in-place)"),
        ("inspect", r"^\s+retime inspect \S+"),
    ],
)
def test_command_help_has_a_worked_example(command: str, example: str) -> None:
    proc = retime(command, "--help")
    assert proc.returncode == 0
    assert proc.stdout.startswith("usage: retime " + command)
    assert re.search(example, proc.stdout, re.MULTILINE), proc.stdout


def commands() -> list[str]:
    import argparse

    from retime.cli import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return list(sub.choices)


def test_top_level_help_lists_the_commands() -> None:
    proc = retime("--help")
    assert proc.returncode == 0
    assert {"smooth", "inspect"} <= set(commands())
    for command in commands():
        assert command in proc.stdout
    assert "--version" in proc.stdout


def test_every_command_help_has_an_example_and_imports_nothing_heavy() -> None:
    env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
    for command in commands():
        proc = retime(command, "--help", env=env)
        assert proc.returncode == 0, command
        assert re.search(rf"^\s+retime {command} \S+", proc.stdout, re.MULTILINE), proc.stdout
        imported = {
            line.rsplit("|", 1)[-1].strip()
            for line in proc.stderr.splitlines()
            if line.startswith("import time:")
        }
        assert "retime.cli" in imported
        assert sorted(m for m in imported if m.split(".")[0] in HEAVY) == [], command


@pytest.mark.parametrize("args", [["--help"], ["smooth", "--help"], ["inspect", "--help"]])
def test_help_does_not_import_numpy_pxr_or_pygltflib(args: list[str]) -> None:
    # The console script itself, with Python's import profiler (the same as -X importtime).
    proc = retime(*args, env={**os.environ, "PYTHONPROFILEIMPORTTIME": "1"})
    assert proc.returncode == 0
    imported = {
        line.rsplit("|", 1)[-1].strip()
        for line in proc.stderr.splitlines()
        if line.startswith("import time:")
    }
    assert "retime.cli" in imported  # the profile is really there
    assert sorted(m for m in imported if m.split(".")[0] in HEAVY) == []


def test_build_parser_imports_nothing_heavy() -> None:
    code = (
        "import sys, retime.cli; retime.cli.build_parser(); "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert proc.stdout.strip() == "[]"


# ---- inspect --------------------------------------------------------------------------------

COLUMNS = {
    "target": r"target",
    "channel": r"channel|path",
    "interpolation": r"interp",
    "keys": r"keys",
    "time": r"^time",
    "interval": r"interval",
    "changes": r"smooth|change",
}


def parse_tables(stdout: str, files: list[Path]) -> dict[str, list[dict[str, str]]]:
    """The inspect text output as rows of {column: cell} per file (columns by header offset)."""
    names = {str(f) for f in files}
    tables: dict[str, list[dict[str, str]]] = {}
    lines = stdout.splitlines()
    i = 0
    while i < len(lines):
        assert lines[i] in names, f"expected a file name, got {lines[i]!r}"
        name, header = lines[i], lines[i + 1]
        spans = [(m.start(), m.group()) for m in re.finditer(r"\S+(?: \S+)*", header)]
        columns = {}
        for key, pattern in COLUMNS.items():
            found = [(start, title) for start, title in spans if re.search(pattern, title)]
            assert found, f"no {key} column in {header!r}"
            columns[key] = found[0][0]
        starts = sorted(s for s, _ in spans)
        rows = []
        i += 2
        while i < len(lines) and lines[i] not in names:
            line = lines[i]
            row = {}
            for key, start in columns.items():
                nxt = next((s for s in starts if s > start), None)
                row[key] = line[start:nxt].strip()
            rows.append(row)
            i += 1
        tables[name] = rows
    return tables


def numbers(cell: str) -> list[float]:
    return [float(x) for x in re.findall(r"\d+(?:\.\d+)?", cell)]


def test_inspect_table_columns_and_reasons(tmp_path: Path) -> None:
    one_key = gltf_factory.one_key_file(tmp_path / "one_key.gltf")
    files = [one_key, MADE / "every_channel.gltf", MADE / "paper_uneven.gltf"]
    proc = retime("inspect", *files)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    tables = parse_tables(proc.stdout, files)

    rows = {(r["target"], r["channel"]): r for r in tables[str(one_key)]}
    mover = rows[("Mover", "translation")]
    assert mover["interpolation"] == "LINEAR"
    assert mover["keys"] == "6"
    assert numbers(mover["time"]) == [1, 6]
    assert numbers(mover["interval"]) == [1, 1]
    assert mover["changes"].startswith("yes")
    still = rows[("Still", "translation")]
    assert still["keys"] == "1"
    assert numbers(still["interval"]) == []  # no interval between one key
    assert still["changes"].startswith("no") and "single key" in still["changes"]

    rows = {(r["target"], r["channel"]): r for r in tables[str(MADE / "every_channel.gltf")]}
    assert rows[("Stepper", "translation")]["interpolation"] == "STEP"
    assert rows[("Stepper", "translation")]["changes"].startswith("no")
    assert "STEP" in rows[("Stepper", "translation")]["changes"]
    assert rows[("Cubic", "rotation")]["changes"].startswith("no")
    assert "rotation" in rows[("Cubic", "rotation")]["changes"]
    assert rows[("TwoKeys", "scale")]["changes"].startswith("no")
    assert rows[("TwoKeys", "translation")]["keys"] == "2"
    assert rows[("Cubic", "translation")]["interpolation"] == "CUBICSPLINE"
    assert rows[("Cubic", "translation")]["changes"].startswith("yes")

    (uneven,) = tables[str(MADE / "paper_uneven.gltf")]
    assert numbers(uneven["time"]) == [0, 60]  # frames 0, 10, 15, 40, 45, 60
    assert numbers(uneven["interval"]) == [5, 25]


def test_inspect_options_change_the_verdict() -> None:
    every = MADE / "every_channel.gltf"
    default = json.loads(retime("inspect", every, "--json").stdout)["files"][0]["tracks"]
    wide = retime("inspect", every, "--json", "--include-step", "--paths", "translation,scale")
    tracks = json.loads(wide.stdout)["files"][0]["tracks"]
    verdict = {(t["target"], t["path"]): t["changed"] for t in tracks}
    assert not {(t["target"], t["path"]): t["changed"] for t in default}[("Stepper", "translation")]
    assert verdict[("Stepper", "translation")] and verdict[("TwoKeys", "scale")]
    assert not verdict[("Cubic", "rotation")]


def test_inspect_json_is_one_document(tmp_path: Path) -> None:
    one_key = gltf_factory.one_key_file(tmp_path / "one_key.gltf")
    proc = retime("inspect", one_key, MADE / "every_channel.gltf", "--json")
    assert proc.returncode == 0
    doc = json.loads(proc.stdout)
    assert doc["command"] == "inspect"
    assert [Path(f["input"]) for f in doc["files"]] == [one_key, MADE / "every_channel.gltf"]
    still = next(t for t in doc["files"][0]["tracks"] if t["target"] == "Still")
    assert still["keys"] == 1 and not still["changed"] and "single key" in still["reason"]
    assert still["min_interval"] is None and still["max_interval"] is None


def test_inspect_corrupt_file_is_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes((MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb").read_bytes()[:700])
    proc = retime("inspect", bad)
    assert proc.returncode == 1
    assert_no_traceback(proc)
    assert proc.stderr.splitlines() == error_lines(proc.stderr)
    assert len(error_lines(proc.stderr)) == 1
    assert error_lines(proc.stderr)[0].startswith(f"{ERROR_PREFIX}{bad}: ")
    assert str(bad) not in proc.stdout


def test_inspect_json_has_an_entry_for_a_failed_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF not really")
    proc = retime("inspect", bad, MADE / "paper_uneven.gltf", "--json")
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    assert [Path(f["input"]) for f in doc["files"]] == [bad, MADE / "paper_uneven.gltf"]
    failed, good = doc["files"]
    assert failed["ok"] is False and failed["tracks"] == []
    assert f"{ERROR_PREFIX}{failed['error']}" in error_lines(proc.stderr)
    assert failed["error"].startswith(f"{bad}: ")
    assert good["ok"] is True and good["error"] is None and len(good["tracks"]) == 1
    assert (doc["summary"]["files"], doc["summary"]["failed"]) == (2, 1)


# ---- progress bar ---------------------------------------------------------------------------


def test_no_progress_bar_when_stdout_is_a_pipe(tmp_path: Path) -> None:
    # Both streams piped.
    proc = retime("smooth", MODELS, "-o", tmp_path / "a", "-j", "2")
    assert proc.returncode == 0
    assert not BAR.search(proc.stderr) and "%|" not in proc.stderr, proc.stderr
    assert proc.stderr == ""
    # stderr on a terminal, stdout piped (retime ... > log): still no bar.
    code, terminal, out = run_in_pty(
        ["smooth", str(MODELS), "-o", "b", "-j", "2"], tmp_path, stdout_is_tty=False
    )
    assert code == 0
    assert not BAR.search(terminal) and "%|" not in terminal, terminal
    assert " -> " in out


def test_progress_bar_on_a_terminal(tmp_path: Path) -> None:
    n = len([p for p in MODELS.rglob("*") if p.suffix in SUFFIXES])
    code, terminal, _ = run_in_pty(["smooth", str(MODELS), "-o", "out", "-j", "2"], tmp_path)
    assert code == 0, terminal
    assert BAR.search(terminal), terminal
    assert f"{n}/{n} [" in terminal  # files done out of the total
    assert "tracks=" in terminal  # tracks smoothed so far
    assert re.search(r"\[\d\d:\d\d<\d\d:\d\d", terminal)  # elapsed < remaining (ETA)
    assert len(files_under(tmp_path / "out")) >= n


@pytest.mark.parametrize("flag", ["--quiet", "--json"])
def test_no_progress_bar_with_quiet_or_json_on_a_terminal(tmp_path: Path, flag: str) -> None:
    code, terminal, _ = run_in_pty(["smooth", str(MODELS), "-o", "out", "-j", "2", flag], tmp_path)
    assert code == 0, terminal
    assert not BAR.search(terminal) and "%|" not in terminal, terminal
    if flag == "--quiet":
        assert terminal.strip() == ""
    else:
        json.loads(terminal)


def test_in_place_gltf_rewrites_its_own_buffer_file(tmp_path: Path) -> None:
    """In place, a .gltf whose buffer is not named after it keeps that buffer file."""
    src_dir = MODELS / "BoxAnimated" / "glTF"
    for name in ("BoxAnimated.gltf", "BoxAnimated0.bin"):
        shutil.copy(src_dir / name, tmp_path)
    before = (tmp_path / "BoxAnimated0.bin").read_bytes()
    proc = retime("smooth", tmp_path / "BoxAnimated.gltf", "--in-place")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["BoxAnimated.gltf", "BoxAnimated0.bin"]
    doc = json.loads((tmp_path / "BoxAnimated.gltf").read_text())
    assert [b["uri"] for b in doc["buffers"]] == ["BoxAnimated0.bin"]
    assert (tmp_path / "BoxAnimated0.bin").read_bytes() != before
    assert channel_interpolations(doc).count("CUBICSPLINE") == 1


def test_report_and_view_from_the_console_script(tmp_path: Path) -> None:
    """report prints the table and writes the HTML; view writes it and hands it to the
    browser (here a command that records the page it was given)."""
    page = tmp_path / "report.html"
    proc = retime("report", MADE / "paper_uneven.gltf", "-o", page)
    assert proc.returncode == 0, proc.stderr
    assert "frame-aware (smooth)" in proc.stdout and page.is_file()
    opened = tmp_path / "opened.txt"
    browser = tmp_path / "browser.sh"
    browser.write_text(f'#!/bin/sh\necho "$1" > {opened}\n')
    browser.chmod(0o755)
    env = {**os.environ, "BROWSER": str(browser)}
    proc = retime("view", MADE / "paper_uneven.gltf", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    written = Path(json.loads(proc.stdout)["report"])
    assert written.is_file() and written.suffix == ".html"
    assert opened.read_text().strip() == written.as_uri()
