"""``retime --version`` and ``--help``, and what they import (nothing heavy).

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import importlib.metadata
import os
import re
import subprocess
import sys

import pytest
from support.cli import (
    HEAVY,
    retime,
)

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


def test_readme_says_how_to_install_the_report_beside_its_commands() -> None:
    """The quick start's first command stays as it is (it needs no extra); every code block of
    the README and of docs/ that runs ``retime report`` or ``retime view`` is followed by how
    to install the report extra, from a checkout and from the index."""
    from conftest import ROOT

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    quick = text.split("## Quick start", 1)[1].split("```sh\n", 1)[1].split("\n", 1)[0]
    assert (
        quick
        == "pip install . && retime smooth fixtures/made/paper_uneven.gltf -o paper_smooth.gltf"
    )
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    shown = 0  # code blocks that run report or view
    for page in pages:
        blocks = page.read_text(encoding="utf-8").split("```")
        for i in range(1, len(blocks), 2):  # the code blocks, each with the prose after it
            if re.search(r"^retime (report|view) ", blocks[i], re.M):
                shown += 1
                after = blocks[i + 1][:400]
                assert 'pip install ".[report]"' in after, (page.name, blocks[i])
                assert 'pip install "retime[report]"' in after, (page.name, blocks[i])
    assert shown >= 2  # the README's example and docs/report.md's


def test_inspect_offers_only_the_write_options_that_change_a_verdict() -> None:
    # inspect writes nothing: where an output would go (--override) is no option of it, while
    # how USD is baked decides whether a track is unchanged
    text = retime("inspect", "--help").stdout
    assert "--override" not in text
    assert "--samples-per-frame" in text and "--usd-output" in text
    proc = retime("inspect", "x.usda", "--override")
    assert proc.returncode == 2 and "unrecognized arguments: --override" in proc.stderr
