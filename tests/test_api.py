"""The Python API behind the command line: ``smooth_files`` (the batch entry point),
``find_inputs``, ``smooth_file`` and ``inspect_file``, and their plain result objects."""

from __future__ import annotations

import dataclasses
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import BOX_GLB, MADE
from support import gltf_factory

import retime
from retime.api import TrackReport, find_inputs
from retime.errors import RetimeError, UsageError
from retime.track import Track


def tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    """A small tree: two made files (one nested), a GLB, a truncated GLB."""
    root = tmp_path / "in"
    (root / "nested").mkdir(parents=True)
    shutil.copy(MADE / "paper_experiment.gltf", root)
    shutil.copy(MADE / "every_channel.gltf", root / "nested")
    shutil.copy(BOX_GLB, root / "nested")
    (root / "nested" / "truncated.glb").write_bytes(BOX_GLB.read_bytes()[:700])
    return root


def test_the_api_is_exported_from_the_package() -> None:
    names = ("smooth_file", "inspect_file", "smooth_files", "inspect_files", "FileResult")
    for name in (*names, "TrackReport"):
        assert getattr(retime, name) is getattr(retime.api, name)
    assert retime.BatchResult is retime.api.BatchResult


def test_smooth_files_reports_every_file_in_input_order(inputs: Path, tmp_path: Path) -> None:
    seen = []
    batch = retime.smooth_files([inputs], tmp_path / "out", jobs=2, on_result=seen.append)
    assert isinstance(batch, retime.BatchResult)
    expected = sorted(p for p in inputs.rglob("*") if p.is_file())
    assert [Path(f.input) for f in batch.files] == expected
    assert sorted(f.input for f in seen) == sorted(f.input for f in batch.files)
    assert (batch.succeeded, batch.failed) == (3, 1)
    bad = next(f for f in batch.files if f.error)
    assert bad.input == str(inputs / "nested" / "truncated.glb")
    assert bad.error.startswith(f"{bad.input}: ")
    assert bad.tracks == [] and not Path(bad.output).exists()
    for f in batch.files:
        if not f.error:
            assert Path(f.output) == tmp_path / "out" / Path(f.input).relative_to(inputs)
            assert Path(f.output).is_file()
            assert f.seconds >= 0
    every = next(f for f in batch.files if f.input.endswith("every_channel.gltf"))
    assert every.changed == 4 and every.skipped == 3
    assert {t.target for t in every.tracks if not t.changed} == {"Stepper", "Cubic", "TwoKeys"}
    assert all(t.reason for t in every.tracks if not t.changed)


def test_results_in_input_order_whatever_finishes_first(tmp_path: Path) -> None:
    big = gltf_factory.big_file(tmp_path / "big.gltf", channels=60, keys=4000)
    small = [MADE / "paper_uneven.gltf", MADE / "paper_experiment.gltf", BOX_GLB]
    finished = []
    batch = retime.smooth_files(
        [big, *small],
        tmp_path / "out",
        jobs=2,
        on_result=lambda r: finished.append(r.input),
        include_baked=True,  # big.gltf is keyed at every frame: smooth it all the same
    )
    assert [f.input for f in batch.files] == [str(p) for p in [big, *small]]
    assert batch.failed == 0
    assert sorted(finished) == sorted(f.input for f in batch.files)
    assert batch.files[0].changed == 61


def test_jobs_2_and_jobs_1_give_the_same_results_and_bytes(inputs: Path, tmp_path: Path) -> None:
    one = retime.smooth_files([inputs], tmp_path / "one", jobs=1)
    two = retime.smooth_files([inputs], tmp_path / "two", jobs=2)
    assert tree(tmp_path / "one") == tree(tmp_path / "two")
    for a, b in zip(one.files, two.files, strict=True):
        assert (a.input, a.tracks, a.error is None) == (b.input, b.tracks, b.error is None)


def test_on_result_in_order_with_one_job(inputs: Path, tmp_path: Path) -> None:
    seen = []
    batch = retime.smooth_files([inputs], tmp_path / "out", jobs=1, on_result=seen.append)
    assert seen == batch.files


def test_dry_run_writes_nothing(inputs: Path, tmp_path: Path) -> None:
    before = tree(tmp_path)
    batch = retime.smooth_files([inputs], tmp_path / "out", dry_run=True, jobs=2)
    assert tree(tmp_path) == before
    assert not (tmp_path / "out").exists()
    assert all(f.dry_run for f in batch.files)
    wet = retime.smooth_files([inputs], tmp_path / "out", jobs=1)
    for dry, real in zip(batch.files, wet.files, strict=True):
        assert dry.tracks == real.tracks


def test_in_place(inputs: Path) -> None:
    box = inputs / "nested" / "BoxAnimated.glb"
    before = box.read_bytes()
    batch = retime.smooth_files([inputs], in_place=True, jobs=2)
    assert all(f.output == f.input for f in batch.files)
    assert box.read_bytes() != before
    assert not [p for p in inputs.rglob("*") if ".retime-tmp" in p.name]
    assert retime.inspect_file(box).changed == 0  # already smoothed


def test_options_by_keyword_or_object(tmp_path: Path) -> None:
    src = [MADE / "paper_uneven.gltf"]
    options = retime.SmoothOptions(method="centripetal")
    for name, kwargs in (
        ("kw", {"method": "centripetal"}),
        ("obj", {"options": options}),
        ("default", {}),
    ):
        batch = retime.smooth_files(src, tmp_path / f"{name}.gltf", jobs=1, **kwargs)
        assert batch.failed == 0, batch.files[0].error
    kw, obj, default = (tmp_path / f"{n}.gltf" for n in ("kw", "obj", "default"))
    assert kw.read_bytes() == obj.read_bytes()
    assert kw.read_bytes() != default.read_bytes()
    with pytest.raises(TypeError):
        retime.smooth_files(src, tmp_path / "both.gltf", options=options, method="centripetal")
    with pytest.raises(UsageError, match="colour"):
        retime.smooth_files(src, tmp_path / "unknown.gltf", colour="red")
    with pytest.raises(UsageError, match="rotation"):
        retime.smooth_files(src, tmp_path / "rotation.gltf", paths=("rotation",))
    assert not any((tmp_path / f"{n}.gltf").exists() for n in ("both", "unknown", "rotation"))


def test_inspect_files_reports_every_file_with_errors_as_results(inputs: Path) -> None:
    batch = retime.inspect_files([inputs], include_step=True)
    assert [Path(f.input) for f in batch.files] == sorted(
        p for p in inputs.rglob("*") if p.is_file()
    )
    assert (batch.succeeded, batch.failed) == (3, 1)
    bad = next(f for f in batch.files if f.error)
    assert bad.input.endswith("truncated.glb") and bad.error.startswith(f"{bad.input}: ")
    assert bad.output is None and bad.tracks == []
    every = next(f for f in batch.files if f.input.endswith("every_channel.gltf"))
    assert every.tracks == retime.inspect_file(every.input, include_step=True).tracks
    assert next(t for t in every.tracks if t.target == "Stepper").changed  # include_step
    smoothed = retime.smooth_files([inputs], inputs.parent / "out", include_step=True, jobs=1)
    for inspected, done in zip(batch.files, smoothed.files, strict=True):
        assert inspected.tracks == done.tracks
    with pytest.raises(UsageError):
        retime.inspect_files([inputs], method="bogus")


def test_find_inputs_pairs(tmp_path: Path, inputs: Path) -> None:
    out = tmp_path / "out"
    pairs = find_inputs([inputs], out)
    assert pairs == [(p, out / p.relative_to(inputs)) for p in sorted(inputs.rglob("*.gl*"))]
    one = inputs / "paper_experiment.gltf"
    assert find_inputs([one], tmp_path / "x.glb") == [(one, tmp_path / "x.glb")]
    out.mkdir()
    assert find_inputs([one], out) == [(one, out / one.name)]  # an existing folder
    box = inputs / "nested" / "BoxAnimated.glb"
    assert find_inputs([one, box], tmp_path / "new") == [
        (one, tmp_path / "new" / one.name),
        (box, tmp_path / "new" / box.name),
    ]
    assert find_inputs([box, one], in_place=True) == [(box, box), (one, one)]
    upper = inputs / "UPPER.GLB"
    shutil.copy(BOX_GLB, upper)
    assert (upper, upper) in find_inputs([inputs], in_place=True)


def test_find_inputs_usage_errors(tmp_path: Path, inputs: Path) -> None:
    with pytest.raises(UsageError):
        find_inputs([inputs])
    with pytest.raises(UsageError):
        find_inputs([inputs], tmp_path / "out", in_place=True)
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(MADE / "paper_experiment.gltf", other)
    with pytest.raises(UsageError, match="both"):
        find_inputs([inputs / "paper_experiment.gltf", other / "paper_experiment.gltf"], "o")


def test_output_folder_inside_the_input_folder_is_not_searched(inputs: Path) -> None:
    retime.smooth_files([inputs], inputs / "smoothed", jobs=1)
    again = find_inputs([inputs], inputs / "smoothed")
    assert all("smoothed" not in src.parts for src, _ in again)


def test_smooth_file_and_inspect_file(tmp_path: Path) -> None:
    src = MADE / "every_channel.gltf"
    report = retime.inspect_file(src)
    assert isinstance(report, retime.FileResult) and report.output is None
    assert all(isinstance(t, retime.TrackReport) for t in report.tracks)
    result = retime.smooth_file(src, tmp_path / "out.glb")
    assert (tmp_path / "out.glb").is_file()
    assert result.output == str(tmp_path / "out.glb")
    assert [t.changed for t in result.tracks] == [t.changed for t in report.tracks]
    assert retime.inspect_file(tmp_path / "out.glb").changed == 0
    dry = retime.smooth_file(src, tmp_path / "dry.glb", dry_run=True)
    assert dry.dry_run and not (tmp_path / "dry.glb").exists()


def test_smooth_file_raises_one_error_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes(BOX_GLB.read_bytes()[:700])
    with pytest.raises(RetimeError) as caught:
        retime.smooth_file(bad, tmp_path / "out.glb")
    assert str(caught.value).startswith(f"{bad}: ")
    with pytest.raises(RetimeError, match=r"\.usda"):
        retime.smooth_file(MADE / "paper_experiment.gltf", tmp_path / "out.usda")
    notes = tmp_path / "notes.txt"  # a file of a type retime does not read (a missing one
    notes.write_text("not animation")  # is "no such file or folder", tested with the CLI)
    with pytest.raises(RetimeError, match="unsupported"):
        retime.smooth_file(notes, tmp_path / "out.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.glb", "notes.txt"]


def test_results_are_plain_objects(inputs: Path, tmp_path: Path) -> None:
    one_key = gltf_factory.one_key_file(inputs / "one_key.gltf")
    batch = retime.smooth_files([inputs], tmp_path / "out", jobs=1)
    assert pickle.loads(pickle.dumps(batch)).files == batch.files
    doc = [dataclasses.asdict(f) for f in batch.files]
    json.dumps(doc, allow_nan=False)
    still = next(t for f in batch.files if f.input == str(one_key) for t in f.tracks if t.keys == 1)
    assert (still.changed, still.reason) == (False, "single key")
    assert still.min_interval is None and still.start == still.end == 0.5


@pytest.mark.parametrize("block", [1 << 20, 1, 4, 7])
def test_track_reports_span_and_intervals_of_every_track(
    monkeypatch: pytest.MonkeyPatch, block: int
) -> None:
    """Tracks of 0, 1, 2 and more keys side by side: each report sees its own keys only,
    whatever blocks of tracks they are measured in."""
    from retime import results

    monkeypatch.setattr(results, "_SPAN_KEYS", block)
    rng = np.random.default_rng(5)
    counts = [0, 1, 2, 5, 1, 0, 3, 40, 1]
    tracks = []
    for n in counts:
        times = 100.0 * len(tracks) + np.cumsum(rng.uniform(0.1, 2.0, n))
        tracks.append(Track(f"/T{len(tracks)}", "translation", times, np.zeros((n, 3))))
    reasons = [None if i % 3 else "single key" for i in range(len(tracks))]
    reports = TrackReport.of_tracks(tracks, reasons)
    assert len(reports) == len(tracks)
    for track, reason, report in zip(tracks, reasons, reports, strict=True):
        gaps = np.diff(track.times)
        assert report.target == track.target and report.keys == track.keys
        assert report.start == (track.times[0] if track.keys else None)
        assert report.end == (track.times[-1] if track.keys else None)
        assert report.min_interval == (gaps.min() if gaps.size else None)
        assert report.max_interval == (gaps.max() if gaps.size else None)
        assert report.changed == (reason is None) and report.reason == reason
    assert TrackReport.of_tracks([], []) == []
    (empty,) = TrackReport.of_tracks(
        [Track("/E", "translation", np.empty(0), np.empty((0, 3)))], [""]
    )
    assert (empty.start, empty.end, empty.min_interval, empty.keys) == (None, None, None, 0)
