"""``retime smooth --dry-run`` and ``--in-place``.

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from conftest import MADE, MODELS
from support import gltf_decode as dec
from support import gltf_factory
from support.cli import (
    CORRUPT,
    GLTF_SUFFIXES,
    Mixed,
    assert_no_traceback,
    assert_smoothed,
    build_mixed_inputs,
    check_usd_output,
    error_lines,
    files_under,
    good_inputs,
    relative_tracks,
    retime,
    snapshot,
    temp_leftovers,
)

#: The mixed tree holds usd-wg-assets' 48_24.usda, which sublayers their _common folder
#: beside its own: read only when allowed.
TRUSTED = "--allow-outside-paths"

# ---- dry run --------------------------------------------------------------------------------


def test_dry_run_writes_nothing_and_lists_tracks_with_reasons(tmp_path: Path) -> None:
    inputs = build_mixed_inputs(tmp_path)
    one_key = gltf_factory.one_key_file(inputs / "made" / "one_key.gltf")
    before = snapshot(tmp_path)
    proc = retime("smooth", inputs, "-o", tmp_path / "out", "--dry-run", "-v", "-j", "2", TRUSTED)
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


def test_dry_run_prints_one_line_per_file_without_verbose(tmp_path: Path) -> None:
    """Without -v a dry run says one line per file (no per-track lines, no skips); -v adds
    one line per track under its file's line."""
    inputs = tmp_path / "in"
    (inputs / "deep").mkdir(parents=True)
    shutil.copy(MADE / "every_channel.gltf", inputs)
    shutil.copy(MADE / "paper_uneven.gltf", inputs / "deep")
    for command in ("smooth", "reduce", "even"):
        proc = retime(command, inputs, "-o", tmp_path / "out", "--dry-run", "-j", "1")
        assert proc.returncode == 0, proc.stderr
        lines = proc.stdout.splitlines()
        assert len(lines) == 3, proc.stdout  # two files and the summary
        assert not any("skip" in ln for ln in lines), proc.stdout
        assert all(f"would {command}" in ln for ln in lines[:2]), proc.stdout
        verbose = retime(command, inputs, "-o", tmp_path / "out", "--dry-run", "--verbose")
        assert verbose.returncode == 0, verbose.stderr
        detail = verbose.stdout.splitlines()
        # every track left alone says why: skipped, or unchanged (reduce: already sparse)
        alone = [ln for ln in detail if ln.startswith("  ") and f": {command}" not in ln]
        assert alone and all(("]: skip: " in ln) or ("]: unchanged: " in ln) for ln in alone)
        untimed = [re.sub(r"[\d.]+ s\b", "", ln) for ln in detail if not ln.startswith("  ")]
        assert untimed == [re.sub(r"[\d.]+ s\b", "", ln) for ln in lines]
    assert not (tmp_path / "out").exists()


def test_dry_run_json_reports_the_same_changes_and_writes_nothing(mixed: Mixed) -> None:
    out = mixed.base / "dry_out"
    before = snapshot(mixed.base)
    proc = retime("smooth", mixed.inputs, "-o", out, "--dry-run", "--json", "-j", "2", TRUSTED)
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
    inspected = retime("inspect", tree, "--json", TRUSTED)
    proc = retime("smooth", tree, "--in-place", "--json", "-j", "2", TRUSTED)
    assert proc.returncode == 1, proc.stderr  # the corrupt files
    assert len(error_lines(proc.stderr)) == len(CORRUPT)
    assert_no_traceback(proc)
    assert not temp_leftovers(tree), temp_leftovers(tree)
    after = snapshot(tree)
    after_files = files_under(tree)
    # Only buffer files may be added, STEM.<hash>.bin beside STEM.gltf; nothing is removed.
    assert before_files <= after_files
    added = [re.fullmatch(r"(.*)\.[0-9a-f]{16}\.bin", rel) for rel in after_files - before_files]
    assert all(m and (tree / (m.group(1) + ".gltf")).is_file() for m in added), added
    # The corrupt files are left exactly as they were.
    for rel in CORRUPT:
        assert after[rel] == before[rel]
    doc = json.loads(proc.stdout)
    old_tracks = relative_tracks(json.loads(inspected.stdout))
    new = retime("inspect", tree, "--json", TRUSTED)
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
            # entry["changed"], not what inspect said before the run: a stage read after the
            # layer it references was smoothed in place (-j 2 decides the order) finds that
            # layer's tracks baked at every frame, which smooth leaves as they are.
            if entry["changed"] and any(t["max_interval"] > 1 for t in old_tracks[key]):
                assert after[rel] != before[rel], f"{rel} was not rewritten"
                rewritten.add(Path(rel).suffix)
    assert rewritten >= {".gltf", ".glb", ".usda", ".usdz"}
    # In place and -o write the same bytes where no path in the file depends on its folder.
    for rel in good_inputs(mixed.inputs):
        if rel.endswith((".glb", ".usdc", ".usdz")):
            assert (tree / rel).read_bytes() == (mixed.out / rel).read_bytes(), rel
    # A second run finds nothing more to change in the glTF files (now cubic).
    again = json.loads(retime("smooth", tree, "--in-place", "--json", "-j", "2", TRUSTED).stdout)
    gltf = [f for f in again["files"] if f["ok"] and f["input"].endswith(GLTF_SUFFIXES)]
    assert gltf and all(f["changed"] == [] for f in gltf)


def test_in_place_gltf_gets_a_buffer_file_of_its_own(tmp_path: Path) -> None:
    """In place, a .gltf gets a new buffer file named by its content; the input's buffer file
    (which another asset may share) is left exactly as it was."""
    src_dir = MODELS / "BoxAnimated" / "glTF"
    for name in ("BoxAnimated.gltf", "BoxAnimated0.bin"):
        shutil.copy(src_dir / name, tmp_path)
    before = (tmp_path / "BoxAnimated0.bin").read_bytes()
    proc = retime("smooth", tmp_path / "BoxAnimated.gltf", "--in-place")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "BoxAnimated.gltf").read_text())
    (uri,) = [b["uri"] for b in doc["buffers"]]
    assert re.fullmatch(r"BoxAnimated\.[0-9a-f]{16}\.bin", uri), uri
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["BoxAnimated.gltf", "BoxAnimated0.bin", uri])
    assert (tmp_path / "BoxAnimated0.bin").read_bytes() == before
    assert dec.interpolations(doc).count("CUBICSPLINE") == 1
