"""``smooth`` leaves constant tracks unchanged: every tangent rule gives them zero slopes, so
converting them to cubic keys would only make the file larger."""

from __future__ import annotations

from pathlib import Path

from support import gltf_factory
from support.cli import retime as run_cli

import retime
from retime.report import report_file

CONSTANT = "unchanged: constant: every key holds the same value"


def _with_still(path: Path) -> Path:
    """paper_experiment plus a node "Still" whose translation holds one value at 5 keys."""
    doc = gltf_factory.load_base()
    still = dict(node="Still", path="translation", times=[0, 0.5, 1, 2, 3], values=[[1, 2, 3]] * 5)
    gltf_factory.add_channels(doc, [still])
    return gltf_factory.write(doc, path)


def test_constant_track_is_unchanged_and_not_written(tmp_path: Path) -> None:
    src = _with_still(tmp_path / "in.gltf")
    result = retime.smooth_file(src, tmp_path / "out.gltf")
    still = next(t for t in result.tracks if t.target == "Still")
    assert not still.changed and still.unchanged
    assert still.reason == CONSTANT
    mover = next(t for t in result.tracks if t.target == "Mover" and t.path == "translation")
    assert mover.changed
    out = retime.inspect_file(tmp_path / "out.gltf")
    assert next(t for t in out.tracks if t.target == "Still").interpolation == "LINEAR"


def test_cli_counts_constant_tracks_unchanged(tmp_path: Path) -> None:
    src = _with_still(tmp_path / "in.gltf")
    proc = run_cli("smooth", str(src), "-o", str(tmp_path / "out.gltf"))
    assert proc.returncode == 0, proc.stderr
    assert "smoothed 1 track, 1 unchanged" in proc.stdout


def test_report_does_not_list_constant_tracks(tmp_path: Path) -> None:
    src = _with_still(tmp_path / "in.gltf")
    report = report_file(src)
    assert [t.track.target for t in report.tracks] == ["Mover"]
    (still,) = [s for s in report.skipped if s["target"] == "Still"]
    assert still["reason"] == CONSTANT
