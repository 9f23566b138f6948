"""``retime smooth`` over many files: a mixed folder of real fixtures with corrupt files among
them (the session's ``mixed`` run), results in input order, the same bytes with any ``-j``,
and options that work the same for one file or many.

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from urllib.parse import unquote

import pytest
from conftest import BOX_GLB, MADE, OPENUSD_TESTENV, USD_MADE
from support import gltf_decode as dec
from support import gltf_factory, node_tools
from support.cli import (
    CORRUPT,
    ERROR_PREFIX,
    GLTF_SUFFIXES,
    SUFFIXES,
    Mixed,
    assert_no_traceback,
    assert_smoothed,
    check_gltf_structure,
    check_usd_output,
    error_lines,
    files_under,
    good_inputs,
    relative_tracks,
    retime,
    snapshot,
    temp_leftovers,
    without_seconds,
)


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
        uris = [b.get("uri", "") for b in dec.raw_json(mixed.inputs / rel).get("buffers", [])]
        if any(not u.startswith("data:") for u in uris):
            out_doc = dec.raw_json(mixed.out / rel)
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


def test_json_tracks_match_inspect_and_the_written_files(mixed: Mixed) -> None:
    doc = mixed.doc()
    assert mixed.inspect_in.returncode == 1  # the corrupt files
    inspected = relative_tracks(json.loads(mixed.inspect_in.stdout))
    reinspected = relative_tracks(json.loads(mixed.inspect_out.stdout))
    total_changed = 0
    for entry in (f for f in doc["files"] if f["ok"]):
        tracks = inspected[Path(entry["input"]).resolve().as_posix()]
        # smooth's changed/unchanged/skipped lists are exactly what inspect predicts, with
        # reasons; an unchanged track's reason says so.
        same = [t for t in tracks if (t["reason"] or "").startswith("unchanged:")]
        assert entry["changed"] == [t for t in tracks if t["changed"]], entry["input"]
        assert entry["unchanged"] == same, entry["input"]
        assert entry["skipped"] == [t for t in tracks if not t["changed"] and t not in same], entry[
            "input"
        ]
        assert all(t["reason"] for t in entry["skipped"])
        assert all(t["reason"] is None for t in entry["changed"])
        total_changed += len(entry["changed"])
        output = Path(entry["output"])
        after = reinspected[output.resolve().as_posix()]
        assert_smoothed(tracks, after, output)
        if output.suffix in GLTF_SUFFIXES:
            # Read the written file without retime: each channel's sampler interpolation.
            expected = ["CUBICSPLINE" if t["changed"] else t["interpolation"] for t in tracks]
            assert dec.interpolations(dec.raw_json(output)) == expected, output
    assert total_changed >= 10


def test_j2_and_j1_give_identical_bytes_and_order(mixed: Mixed) -> None:
    out1 = mixed.base / "out_j1"
    proc = retime("smooth", mixed.inputs, "-o", out1, "--json", "-j", "1", "--allow-outside-paths")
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
    box = shutil.copy(BOX_GLB, tmp_path / "in")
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
    # The options took effect: the same verdicts as inspect with them, unlike the defaults
    # (the USD writer's options decide verdicts too: baked at its own keys, a track is
    # unchanged).
    inspected = json.loads(retime("inspect", gltf, usd, *options, "--json").stdout)
    default = json.loads(retime("inspect", usd, "--json").stdout)
    for entry, predicted in zip(json.loads(many.stdout)["files"], inspected["files"], strict=True):
        assert entry["changed"] == [t for t in predicted["tracks"] if t["changed"]]
    assert all(t["reason"].startswith("unchanged:") for t in default["files"][0]["tracks"])
    changed = {(t["target"], t["path"]) for t in json.loads(many.stdout)["files"][0]["changed"]}
    assert {("Stepper", "translation"), ("TwoKeys", "scale")} <= changed
    baked = json.loads(retime("inspect", tmp_path / "one.usda", "--json").stdout)
    assert [t["keys"] for t in baked["files"][0]["tracks"]] == [5, 5]  # 0..2, 2 per frame
    retime("smooth", gltf, "-o", tmp_path / "default.gltf")
    assert (tmp_path / "default.gltf").read_bytes() != (tmp_path / "one.gltf").read_bytes()


def test_usd_spline_override_for_many_files(tmp_path: Path) -> None:
    cubes = OPENUSD_TESTENV / "testUsdImagingGLComposite" / "moving_cubes.usda"
    ops = USD_MADE / "ops.usda"
    out = tmp_path / "out"
    proc = retime("smooth", cubes, ops, "-o", out, "--usd-output", "spline", "--override")
    assert proc.returncode == 0, proc.stderr
    from pxr import Sdf

    for src in (cubes, ops):
        layer = Sdf.Layer.FindOrOpen(str(out / src.name))
        (sub,) = layer.subLayerPaths  # a small layer over the input
        assert (out / sub).resolve() == src.resolve()
        assert ".spline" in (out / src.name).read_text()
    # an override layer sublayers its input, here in another folder
    inspected = retime("inspect", out / cubes.name, "--json", "--allow-outside-paths")
    doc = json.loads(inspected.stdout)
    tracks = doc["files"][0]["tracks"]
    # (a property kept as it is lists its keys too: the reason tells it from a curve)
    listed = [t for t in tracks if "not in xformOpOrder" in (t["reason"] or "")]
    curves = [t for t in tracks if t not in listed]
    assert [(t["target"], t["interpolation"]) for t in curves] == [
        ("/MyCube1", "CUBICSPLINE"),
        ("/MyCube2", "CUBICSPLINE"),
    ]
    # an override cannot remove the vector op the splines replace: it stays, out of the order
    assert sorted((t["target"], t["label"]) for t in listed) == [
        ("/MyCube1", "xformOp:translate"),
        ("/MyCube2", "xformOp:translate"),
    ]
    assert not any(t["changed"] for t in tracks)
