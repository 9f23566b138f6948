"""Bad glTF files through the command line, option refusals, atomic writing, and the CLI on
good files (whose outputs must be the corpus outputs, byte for byte)."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from conftest import MADE, MODELS
from support import gltf_builder as builder
from support import gltf_corpus
from support import gltf_decode as dec
from support import gltf_synthetic as syn

import retime
from retime.formats.gltf import writer

BOX = MODELS / "BoxAnimated"


def run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "retime", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def small(path: Path, times, values, *, path_name: str = "translation", count: int | None = None):
    """A one-channel file whose keys are exactly ``times`` and ``values``."""
    b = builder.Builder()
    t = b.add(np.asarray(times, "<f4"), "SCALAR")
    finite = [x for x in times if np.isfinite(x)]
    b.accessors[t].update(min=[min(finite)], max=[max(finite)])
    v = b.add(np.asarray(values, "<f4"), "VEC3")
    if count is not None:
        b.accessors[v]["count"] = count
    channel = {"sampler": 0, "target": {"node": 0, "path": path_name}}
    body = syn.animated_scene(b, [{"input": t, "output": v}], [channel], 1)
    return syn.write(b, path, body, embedded=True)


KEYS = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 1]]


def truncated_glb(tmp: Path) -> Path:
    data = (BOX / "glTF-Binary/BoxAnimated.glb").read_bytes()
    (tmp / "cut.glb").write_bytes(data[: len(data) // 2])
    return tmp / "cut.glb"


def glb_header_only(tmp: Path) -> Path:
    (tmp / "header.glb").write_bytes((BOX / "glTF-Binary/BoxAnimated.glb").read_bytes()[:10])
    return tmp / "header.glb"


def invalid_json(tmp: Path) -> Path:
    (tmp / "broken.gltf").write_text('{"asset": {"version": "2.0"}, "nodes": [')
    return tmp / "broken.gltf"


def missing_bin(tmp: Path) -> Path:
    shutil.copy(BOX / "glTF/BoxAnimated.gltf", tmp / "BoxAnimated.gltf")
    return tmp / "BoxAnimated.gltf"


def repeated_time(tmp: Path) -> Path:
    return small(tmp / "repeat.gltf", [0, 1, 1, 2], KEYS)


def decreasing_time_in_rotation(tmp: Path) -> Path:
    quat = [[0, 0, 0, 1]] * 4
    b = builder.Builder()
    t = b.add(np.asarray([0, 2, 1, 3], "<f4"), "SCALAR", bounds=True)
    v = b.add(np.asarray(quat, "<f4"), "VEC4")
    channel = {"sampler": 0, "target": {"node": 0, "path": "rotation"}}
    return syn.write(
        b,
        tmp / "backwards.gltf",
        syn.animated_scene(b, [{"input": t, "output": v}], [channel], 1),
        embedded=True,
    )


def nan_value(tmp: Path) -> Path:
    keys = [row[:] for row in KEYS]
    keys[2][1] = float("nan")
    return small(tmp / "nan.gltf", [0, 1, 2, 3], keys)


def nan_time(tmp: Path) -> Path:
    return small(tmp / "nan_time.gltf", [0, 1, float("nan"), 3], KEYS)


def count_short(tmp: Path) -> Path:
    return small(tmp / "short.gltf", [0, 1, 2, 3], KEYS, count=3)


def count_double(tmp: Path) -> Path:
    return small(tmp / "double.gltf", [0, 1, 2, 3], KEYS * 2)


def cubic_count(tmp: Path) -> Path:
    path = small(tmp / "cubic.gltf", [0, 1, 2, 3], KEYS * 2)
    doc = json.loads(path.read_text())
    doc["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"
    path.write_text(json.dumps(doc))
    return path


def missing_node(tmp: Path) -> Path:
    path = small(tmp / "ghost.gltf", [0, 1, 2, 3], KEYS)
    doc = json.loads(path.read_text())
    doc["animations"][0]["channels"][0]["target"]["node"] = 7
    path.write_text(json.dumps(doc))
    return path


def malformed_sampler(tmp: Path) -> Path:
    path = small(tmp / "odd.gltf", [0, 1, 2, 3], KEYS)
    doc = json.loads(path.read_text())
    doc["animations"][0]["samplers"] = ["not an object"]
    path.write_text(json.dumps(doc))
    return path


BAD = {
    "truncated GLB": (truncated_glb, ".glb", "truncated glb"),
    "GLB shorter than its header": (glb_header_only, ".glb", "truncated glb"),
    "invalid JSON": (invalid_json, ".gltf", "invalid gltf json"),
    "missing .bin": (missing_bin, ".gltf", "boxanimated0.bin' not found"),
    "repeated key time": (repeated_time, ".glb", "not strictly increasing"),
    "decreasing key time": (decreasing_time_in_rotation, ".glb", "not strictly increasing"),
    "NaN value": (nan_value, ".glb", "non-finite value"),
    "NaN time": (nan_time, ".glb", "key time 2 is nan"),
    "output count too small": (count_short, ".glb", "does not match 4 linear keys"),
    "output count twice the keys": (count_double, ".glb", "does not match 4 linear keys"),
    "CUBICSPLINE output not 3 per key": (cubic_count, ".gltf", "3 per key"),
    "channel targets a missing node": (missing_node, ".glb", "target node 7 does not exist"),
    "malformed sampler JSON": (malformed_sampler, ".glb", "samplers must be a list of objects"),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """Every BAD file through ``retime smooth`` (in parallel: each run is a new Python)."""
    root = tmp_path_factory.mktemp("bad")
    jobs = {}
    for i, (problem, (make, _, _)) in enumerate(sorted(BAD.items())):
        src_dir, out_dir = root / f"{i}" / "in", root / f"{i}" / "out"
        src_dir.mkdir(parents=True)
        out_dir.mkdir()
        src = make(src_dir)
        jobs[problem] = (src, out_dir, hashlib.sha256(src.read_bytes()).hexdigest())
    with ThreadPoolExecutor(max_workers=4) as pool:
        procs = {
            p: pool.submit(run, "smooth", src, "-o", out / f"result{BAD[p][1]}")
            for p, (src, out, _) in jobs.items()
        }
        return {p: (*jobs[p], f.result()) for p, f in procs.items()}


@pytest.mark.parametrize("problem", sorted(BAD))
def test_bad_file_is_one_error_line_and_no_output(bad_runs, problem):
    words = BAD[problem][2]
    src, out_dir, before, proc = bad_runs[problem]
    assert proc.returncode == 1, proc
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    (line,) = lines
    assert line.startswith("retime: error: "), line
    assert str(src) in line, line
    assert words in line.lower(), line
    assert "Traceback" not in proc.stderr + proc.stdout
    assert list(out_dir.iterdir()) == []  # no output, no temporary file
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before


def test_bad_file_leaves_an_existing_output_alone(tmp_path):
    src = nan_value(tmp_path)
    dst = tmp_path / "result.glb"
    dst.write_bytes(b"previous output")
    proc = run("smooth", src, "-o", dst)
    assert proc.returncode == 1
    assert dst.read_bytes() == b"previous output"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nan.gltf", "result.glb"]


def test_output_bin_never_overwrites_a_buffer_of_the_input(tmp_path):
    """Output BoxAnimated0.gltf once meant BoxAnimated0.bin, the input's own buffer (refused
    then); its buffer is now named by its content, so the input's files stay as they were."""
    for f in (BOX / "glTF").iterdir():
        shutil.copy(f, tmp_path / f.name)
    src = tmp_path / "BoxAnimated.gltf"
    before = dec.file_hashes(sorted(tmp_path.iterdir()))
    out = tmp_path / "BoxAnimated0.gltf"
    proc = run("smooth", src, "-o", out)
    assert proc.returncode == 0, proc.stderr
    (uri,) = [b["uri"] for b in dec.raw_json(out)["buffers"]]
    assert re.fullmatch(r"BoxAnimated0\.[0-9a-f]{16}\.bin", uri), uri
    kept = sorted(p for p in tmp_path.iterdir() if str(p) in before)
    assert dec.file_hashes(kept) == before  # same files, same bytes


def test_debug_shows_more(tmp_path):
    src = missing_bin(tmp_path)
    plain = run("smooth", src, "-o", tmp_path / "out.gltf")
    debug = run("smooth", src, "-o", tmp_path / "out.gltf", "--debug")
    assert plain.returncode == debug.returncode == 1
    assert "Traceback" in debug.stderr
    assert len(debug.stderr.splitlines()) > len(plain.stderr.splitlines())


@pytest.mark.parametrize("paths", ["rotation", "translation,rotation"])
def test_rotation_is_refused(tmp_path, paths):
    src = MADE / "every_channel.gltf"
    proc = run("smooth", src, "-o", tmp_path / "out.glb", "--paths", paths)
    assert proc.returncode == 2
    (line,) = proc.stderr.splitlines()
    assert line.startswith("retime: error: ")
    assert "rotation" in line and "cannot be smoothed" in line
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_rotation_is_refused_by_the_api():
    with pytest.raises(retime.errors.UsageError, match="rotation"):
        retime.smooth_file(MADE / "every_channel.gltf", "unused.glb", paths=("rotation",))


# ---- atomic writing ---------------------------------------------------------------------------


def _fail(*args, **kwargs):
    raise OSError("disk full (simulated)")


@pytest.mark.parametrize(
    ("src", "dst", "patched"),
    [
        (BOX / "glTF/BoxAnimated.gltf", "out.gltf", "gltf_bytes"),  # after the .bin is written
        (BOX / "glTF/BoxAnimated.gltf", "out.glb", "glb_parts"),
        (BOX / "glTF-Embedded/BoxAnimated.gltf", "out.gltf", "gltf_bytes"),
    ],
)
def test_a_failed_write_leaves_nothing(tmp_path, monkeypatch, src, dst, patched):
    monkeypatch.setattr(writer, patched, _fail)
    with pytest.raises(OSError, match="simulated"):
        retime.smooth_file(src, tmp_path / dst)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_keeps_the_previous_output(tmp_path, monkeypatch):
    (tmp_path / "out.gltf").write_text("old gltf")
    (tmp_path / "out.bin").write_bytes(b"old bin")
    monkeypatch.setattr(writer, "gltf_bytes", _fail)
    with pytest.raises(OSError):
        retime.smooth_file(BOX / "glTF/BoxAnimated.gltf", tmp_path / "out.gltf")
    assert (tmp_path / "out.gltf").read_text() == "old gltf"
    assert (tmp_path / "out.bin").read_bytes() == b"old bin"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin", "out.gltf"]


# ---- the command line on good files ----------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("box_glb", []),  # .glb -> .glb
        ("rigged_simple", ["--include-baked"]),  # .gltf + external .bin -> .gltf + .bin
        ("box_embedded", []),  # data URI -> data URI
        ("every_all", ["--paths", "translation,scale", "--include-step"]),
        ("morph_quantized", ["--paths", "weights", "--include-baked"]),
    ],
)
def test_cli_writes_what_the_api_writes(tmp_path, name, options):
    corpus = gltf_corpus.corpus()
    src, expected = corpus.inputs[name], corpus.outputs[name]
    dst = tmp_path / expected.name
    inputs = dec.file_hashes(dec.files_of(src))
    proc = run("smooth", src, "-o", dst, *options)
    assert dec.file_hashes(dec.files_of(src)) == inputs
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    written = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert written == {p.name: p.read_bytes() for p in expected.parent.iterdir()}
    assert f"smoothed {gltf_corpus.corpus().results[name].changed} track" in proc.stdout
