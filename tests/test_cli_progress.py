"""The progress bar of ``retime smooth``: on a terminal only, and never with ``--quiet`` or
``--json``.

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import MADE, MODELS
from support.cli import (
    BAR,
    SUFFIXES,
    files_under,
    retime,
    run_in_pty,
)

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


# ---- report: a bar of the file's tracks ---------------------------------------------------


def test_report_shows_a_bar_of_its_tracks_on_a_terminal(tmp_path: Path) -> None:
    """The worker that measures the tracks draws it, on the terminal it shares."""
    src = MADE / "every_channel.gltf"  # four tracks smooth would change
    code, terminal, _ = run_in_pty(["report", str(src)], tmp_path)
    assert code == 0, terminal
    assert BAR.search(terminal), terminal
    assert "4/4 [" in terminal and "track/s" in terminal
    code, terminal, out = run_in_pty(["report", str(src)], tmp_path, stdout_is_tty=False)
    assert code == 0
    assert not BAR.search(terminal) and "%|" not in terminal, terminal
    assert "track 4/4" in out
