"""``retime report`` and ``retime view`` from the console script.

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from conftest import MADE
from support.cli import (
    retime,
)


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


def test_report_output_must_be_html(tmp_path: Path) -> None:
    """-o x.png would hold HTML: a usage error that points at --png DIR, and nothing read
    or written."""
    for name in ("x.png", "x.pdf"):
        proc = retime("report", MADE / "paper_uneven.gltf", "-o", tmp_path / name)
        assert proc.returncode == 2, proc.stderr
        assert ".html" in proc.stderr and "--png DIR" in proc.stderr
        assert not (tmp_path / name).exists()


def test_view_reuses_one_page_per_input(tmp_path: Path) -> None:
    """Repeated views of a file overwrite one page (temporary folder, keyed by the input's
    resolved path), instead of leaving a new multi-megabyte page behind on every call; another
    input gets a page of its own."""
    browser = tmp_path / "browser.sh"
    browser.write_text("#!/bin/sh\nexit 0\n")
    browser.chmod(0o755)
    temp = tmp_path / "temp"
    temp.mkdir()
    env = {**os.environ, "BROWSER": str(browser), "TMPDIR": str(temp)}
    pages = []
    for src in (
        MADE / "paper_uneven.gltf",
        MADE / "paper_uneven.gltf",
        MADE / "paper_experiment.gltf",
    ):
        proc = retime("view", src, "--json", env=env)
        assert proc.returncode == 0, proc.stderr
        pages.append(Path(json.loads(proc.stdout)["report"]))
    assert pages[0] == pages[1] != pages[2]
    assert temp in pages[0].parents
    written = sorted(p for p in temp.rglob("*") if p.is_file())
    assert written == sorted({pages[0], pages[2]})


def test_view_without_a_browser_says_where_the_page_is(tmp_path: Path, monkeypatch, capsys) -> None:
    """No browser could take the page (webbrowser.open is false): the page is still written,
    and stderr says where it is and that nothing opened it."""
    import webbrowser

    from retime.cli import main

    monkeypatch.setattr(webbrowser, "open", lambda *a, **k: False)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert main(["view", str(MADE / "paper_uneven.gltf"), "--json"]) == 0
    out, err = capsys.readouterr()
    page = Path(json.loads(out)["report"])
    assert page.is_file()
    assert f"no web browser could be opened; the report is at {page}" in err
