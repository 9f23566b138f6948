"""``retime reduce`` on the command line: batches, ``-j``, ``--dry-run``, ``--json``,
``--in-place``, exit codes and usage errors, and the tangents rule mode."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import BOX_GLB, CESIUM_GLB, FIXTURES, FOX_GLB
from support import gltf_decode as dec
from support import node_tools
from support import reduce_play as rp
from support.cli import (
    ERROR_PREFIX,
    assert_no_traceback,
    error_lines,
    files_under,
    retime,
    snapshot,
    temp_leftovers,
)

BLENDER = FIXTURES / "blender"


def build_tree(root: Path) -> Path:
    """A folder of baked inputs in nested folders, a sparse one, and a USD stage."""
    inputs = root / "inputs"
    (inputs / "blender" / "deep").mkdir(parents=True)
    for scene in ("object", "camera"):
        shutil.copy(BLENDER / f"{scene}_sampled.glb", inputs / "blender")
    shutil.copy(BLENDER / "armature_sampled.glb", inputs / "blender" / "deep")
    shutil.copy(BLENDER / "object_sparse.glb", inputs / "blender" / "deep")
    shutil.copy(BLENDER / "object.usda", inputs)
    (inputs / "rigs").mkdir()
    shutil.copy(CESIUM_GLB, inputs / "rigs")
    shutil.copy(FOX_GLB, inputs / "rigs")
    return inputs


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tree(tmp_path_factory.mktemp("reduce_cli"))


@pytest.fixture(scope="module")
def batch(tree: Path) -> dict[str, object]:
    """The tree reduced with ``-j 1`` and ``-j 2 --json``."""
    base = tree.parent
    before = snapshot(tree)
    # per channel (--error local): what these tests check against the tolerances
    one = retime("reduce", tree, "-o", base / "j1", "-j", "1", "-q", "--error", "local")
    two = retime("reduce", tree, "-o", base / "j2", "-j", "2", "--json", "--error", "local")
    return {"before": before, "one": one, "two": two, "j1": base / "j1", "j2": base / "j2"}


def test_batch_mirrors_the_tree_and_leaves_inputs_alone(tree, batch):
    for proc in (batch["one"], batch["two"]):
        assert proc.returncode == 0, proc.stderr
        assert_no_traceback(proc)
    assert batch["one"].stdout == "" and batch["one"].stderr == ""  # -q: errors only
    assert files_under(batch["j1"]) == files_under(tree)
    assert snapshot(tree) == batch["before"]
    assert temp_leftovers(batch["j1"]) == [] and temp_leftovers(batch["j2"]) == []


def test_jobs_2_writes_the_same_bytes_as_jobs_1(batch):
    files = sorted(files_under(batch["j1"]))
    assert files == sorted(files_under(batch["j2"]))
    for rel in files:
        a, b = (batch["j1"] / rel).read_bytes(), (batch["j2"] / rel).read_bytes()
        assert a == b, rel


def test_batch_outputs_play_within_tolerance(tree, batch):
    for rel in sorted(files_under(tree)):
        if rel.endswith(".glb"):
            played = rp.play(tree / rel, batch["j1"] / rel)
            assert rp.over_tolerance(played) == [], rel


def test_json_is_one_document_with_an_outcome_per_track(tree, batch):
    doc = json.loads(batch["two"].stdout)  # the whole of stdout is one document
    assert doc["command"] == "reduce" and doc["dry_run"] is False
    assert doc["summary"]["files"] == len(files_under(tree))
    assert doc["summary"]["failed"] == 0
    for f in doc["files"]:
        assert f["ok"], f
        out = Path(f["output"])
        written = (
            {(ch.path, ch.keys) for ch in dec.channels(dec.load(out)).values()}
            if out.suffix == ".glb"
            else None
        )
        for t in f["changed"]:
            o = t["outcome"]
            assert set(o) >= {"keys_after", "max_error", "bytes_before", "bytes_after"}, o
            # as many keys can be fewer bytes: a rotation's keys as int16 (--rotations)
            assert o["keys_after"] <= t["keys"] and o["bytes_after"] < o["bytes_before"], t
            assert 0 <= o["max_error"] <= rp.TOLERANCE[t["path"]] * (1 + rp.SLACK), t
            if written is not None:
                assert (t["path"], o["keys_after"]) in written, (out, t)
        for t in f["skipped"]:
            assert t["reason"] and not t["reason"].startswith("unchanged"), t
        for t in f["unchanged"]:
            assert t["reason"].startswith("unchanged: already sparse"), t
    sparse = next(f for f in doc["files"] if f["input"].endswith("object_sparse.glb"))
    assert sparse["changed"] == [] and len(sparse["unchanged"]) == 3


def test_dry_run_writes_nothing(tree, tmp_path):
    out = tmp_path / "out"
    before = snapshot(tree)
    proc = retime("reduce", tree, "-o", out, "--dry-run", "--json")
    assert proc.returncode == 0, proc.stderr
    assert not out.exists()
    assert snapshot(tree) == before
    doc = json.loads(proc.stdout)
    assert doc["dry_run"] is True
    assert sum(len(f["changed"]) for f in doc["files"]) > 0  # it says what it would do
    assert temp_leftovers(tmp_path) == []


def test_in_place_on_a_copy(tmp_path, batch, tree):
    copy = tmp_path / "object_sampled.glb"
    shutil.copy(BLENDER / "object_sampled.glb", copy)
    proc = retime("reduce", copy, "--in-place")
    assert proc.returncode == 0, proc.stderr
    assert copy.read_bytes() == (batch["j1"] / "blender" / "object_sampled.glb").read_bytes()
    assert rp.over_tolerance(rp.play(BLENDER / "object_sampled.glb", copy)) == []
    assert files_under(tmp_path) == {"object_sampled.glb"}


def test_exit_1_when_a_file_fails_and_the_others_are_written(tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    shutil.copy(BLENDER / "camera_sampled.glb", inputs)
    (inputs / "broken.glb").write_bytes(BOX_GLB.read_bytes()[:700])
    proc = retime("reduce", inputs, "-o", tmp_path / "out")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and "broken.glb" in lines[0], proc.stderr
    assert files_under(tmp_path / "out") == {"camera_sampled.glb"}
    assert temp_leftovers(tmp_path) == []


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tolerance", "0"], "--tolerance must be a number > 0"),
        (["--tolerance=-1e-4"], "--tolerance must be a number > 0"),
        (["--angle-tolerance", "nan"], "--angle-tolerance must be a number > 0"),
        (["--tangents", "bogus"], "unknown --tangents value 'bogus'"),
        (["--paths", "colour"], "unknown --paths value 'colour'"),
        (["--paths", "translation,colour"], "unknown --paths value 'colour'"),
    ],
)
def test_usage_errors_exit_2(tmp_path, args, message):
    out = tmp_path / "out.glb"
    proc = retime("reduce", BLENDER / "object_sampled.glb", "-o", out, *args)
    assert proc.returncode == 2, proc.stderr
    assert_no_traceback(proc)
    assert proc.stderr.startswith(ERROR_PREFIX + message), proc.stderr
    assert not out.exists()


def test_usage_error_needs_an_output(tmp_path):
    proc = retime("reduce", BLENDER / "object_sampled.glb")
    assert proc.returncode == 2
    assert_no_traceback(proc)


@pytest.mark.skipif(not node_tools.node_available(), reason="node is not installed")
def test_tangents_rule_mode_within_tolerance(tmp_path):
    out = tmp_path / "out"
    proc = retime(
        "reduce",
        BLENDER,
        "-o",
        out,
        "--tangents",
        "frame-aware",
        "--ends",
        "one-sided",
        "--json",
        "--error",
        "local",
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert sum(len(f["changed"]) for f in doc["files"]) > 0
    for src in sorted(BLENDER.glob("*.glb")):
        assert rp.over_tolerance(rp.play(src, out / src.name)) == [], src.name


def test_summary_key_totals_describe_the_output(tmp_path):
    """The summary's key totals count every track of the output: the unchanged and skipped
    tracks keep their keys there, so they are in both totals, not left out of them."""
    src = CESIUM_GLB  # reduced tracks, and tracks kept (whose fit would not save bytes)
    out = tmp_path / "out.glb"
    # float rotations, per channel: as int16 every track of CesiumMan is worth writing
    kept_some = ("--rotations", "float", "--error", "local")
    doc = json.loads(retime("reduce", src, "-o", out, "--dry-run", "--json", *kept_some).stdout)
    (file,) = doc["files"]
    assert file["changed"] and file["unchanged"]  # both kinds, or the test shows nothing
    kept = file["unchanged"] + file["skipped"]
    before = sum(t["keys"] for t in file["changed"] + kept)
    after = sum(t["outcome"]["keys_after"] for t in file["changed"]) + sum(t["keys"] for t in kept)
    line = retime("reduce", src, "-o", out, "--dry-run", *kept_some).stdout
    assert f"({before} -> {after} keys)" in line, line
