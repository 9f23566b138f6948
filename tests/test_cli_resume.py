"""``--skip-existing``: a batch stopped half-way resumes where it was."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from conftest import MADE
from support.cli import assert_no_traceback, retime


def _tree(tmp_path: Path) -> Path:
    src = tmp_path / "in"
    src.mkdir()
    for path in sorted(MADE.glob("*.gltf")):
        shutil.copy(path, src)
    return src


def test_outputs_newer_than_their_inputs_are_skipped(tmp_path: Path) -> None:
    src, out = _tree(tmp_path), tmp_path / "out"
    assert retime("smooth", src, "-o", out, "-q").returncode == 0
    written = {p: p.stat().st_mtime_ns for p in out.iterdir()}
    assert len(written) == 3

    again = retime("smooth", src, "-o", out, "--skip-existing")
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip() == (
        "nothing to do: every output is newer than its input (--skip-existing)"
    )
    assert {p: p.stat().st_mtime_ns for p in out.iterdir()} == written

    changed = src / "paper_uneven.gltf"
    later = max(written.values()) + 10**9
    os.utime(changed, ns=(later, later))
    proc = retime("smooth", src, "-o", out, "--skip-existing", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert [Path(f["input"]).name for f in doc["files"]] == ["paper_uneven.gltf"]
    assert doc["summary"]["up_to_date"] == 2
    assert (out / "paper_uneven.gltf").stat().st_mtime_ns != written[out / "paper_uneven.gltf"]


def test_skip_existing_in_place_is_a_usage_error(tmp_path: Path) -> None:
    src = _tree(tmp_path)
    proc = retime("reduce", src, "--in-place", "--skip-existing")
    assert proc.returncode == 2
    assert_no_traceback(proc)
    assert "--skip-existing needs --output" in proc.stderr


def test_a_resumed_batch_walks_its_folders_once(tmp_path: Path, monkeypatch) -> None:
    """Resuming walks each input folder once (a batch over a big share pays for every walk),
    and still counts the inputs that are up to date."""
    from retime import api
    from retime.batch import discovery

    src, out = _tree(tmp_path), tmp_path / "out"
    assert api.smooth_files([src], out).files
    walks = []
    walk = discovery._files_in
    monkeypatch.setattr(discovery, "_files_in", lambda *a, **k: walks.append(a) or walk(*a, **k))
    result = api.smooth_files([src], out, skip_existing=True)
    assert len(walks) == 1 and result.up_to_date == 3 and not result.files
