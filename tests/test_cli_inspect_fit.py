"""``retime inspect`` on a terminal: a table that fits its width, ``--wide`` for the full
table, ``--changed-only``.

The console script runs on a pseudo-terminal of a known size (with COLUMNS unset, or set
to override it), and with stdout a pipe for the full table."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from conftest import MADE, MODELS
from support.cli import retime, run_in_pty

RIGS = [
    MODELS / "CesiumMan/glTF-Binary/CesiumMan.glb",
    MODELS / "Fox/glTF-Binary/Fox.glb",
    MODELS / "RiggedFigure/glTF-Binary/RiggedFigure.glb",
    MADE / "every_channel.gltf",
]
CODE = re.compile(r"\[(\d+)\]")


def on_terminal(args: list[object], columns: int, env_columns: str | None = None) -> str:
    """What retime prints on a pseudo-terminal ``columns`` wide (COLUMNS unset, or set to
    ``env_columns``), its lines joined by newlines."""
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    if env_columns is not None:
        env["COLUMNS"] = env_columns
    code, terminal, _ = run_in_pty([str(a) for a in args], Path.cwd(), columns=columns, env=env)
    assert code == 0
    return terminal.replace("\r\n", "\n")


@pytest.mark.parametrize("rig", RIGS, ids=lambda p: p.stem)
def test_inspect_fits_a_100_column_terminal(rig: Path) -> None:
    text = on_terminal(["inspect", rig], 100)
    lines = text.splitlines()
    assert lines[0] == str(rig)  # the file's name is never cut
    assert max(len(line) for line in lines[1:]) <= 100
    # the full table of the same file is wider: the fitting is not a no-op
    assert max(len(line) for line in retime("inspect", rig).stdout.splitlines()) > 100
    # every track is still there, one line each, with its smooth verdict
    tracks = json.loads(retime("inspect", rig, "--json").stdout)["files"][0]["tracks"]
    rows = [line for line in lines if line.split()[:1] in [[t["target"]] for t in tracks]]
    assert len(rows) == len(tracks)


def test_inspect_fitted_codes_stand_for_the_full_reasons() -> None:
    rig = MODELS / "CesiumMan/glTF-Binary/CesiumMan.glb"
    text = on_terminal(["inspect", rig], 100)
    lines = text.splitlines()
    legend: dict[str, str] = {}
    for line in lines:
        found = re.match(r"  \[(\d+)\] (.*)", line)
        if found:
            legend[found[1]] = found[2]
        elif legend and line.startswith("      "):  # a legend entry wrapped
            legend[list(legend)[-1]] += " " + line.strip()
    used = {code for line in lines if not line.startswith("  [") for code in CODE.findall(line)}
    assert used and used == set(legend)
    reasons = {
        t["reason"]
        for t in json.loads(retime("inspect", rig, "--json").stdout)["files"][0]["tracks"]
    }
    assert {r for r in reasons if r} <= set(legend.values())
    # the shared cells of the clip are in its heading, not in every row
    # (a loop: its keys stop one frame before the first again)
    assert lines[1].startswith("  animation 0 (loop), LINEAR, 48 keys, time 0.04167..2")
    assert "key interval" not in lines[2]


def test_inspect_columns_env_sets_the_width_on_a_terminal() -> None:
    text = on_terminal(["inspect", RIGS[0]], 200, env_columns="80")
    assert max(len(line) for line in text.splitlines()[1:]) <= 80
    assert max(len(line) for line in text.splitlines()[1:]) > 70  # not fitted to 100 or 200


def test_inspect_wide_is_the_full_table_a_pipe_gets() -> None:
    for rig in RIGS:
        piped = retime("inspect", rig).stdout
        assert on_terminal(["inspect", rig, "--wide"], 100) == piped
        assert retime("inspect", rig, "--wide").stdout == piped
        assert "smooth changes it" in piped.splitlines()[1]


def test_inspect_changed_only() -> None:
    every = MADE / "every_channel.gltf"
    full = json.loads(retime("inspect", every, "--json").stdout)["files"][0]
    only = json.loads(retime("inspect", every, "--json", "--changed-only").stdout)["files"][0]
    assert [t for t in full["tracks"] if t["changed"]] == only["tracks"]
    assert 0 < len(only["tracks"]) < len(full["tracks"])
    kept = [i for i, t in enumerate(full["tracks"]) if t["changed"]]
    for name in ("reduce", "even", "tangents"):  # the per-track lists stay in step
        assert only[name] == [full[name][i] for i in kept]
    table = retime("inspect", every, "--changed-only").stdout.splitlines()
    # the file's name, the heading, a line a track, and the line on who plays CUBICSPLINE
    assert table[-1].startswith("  CUBICSPLINE:")
    assert len(table) == 3 + len(only["tracks"])
    smooth = table[1].index("smooth changes it")
    assert all(line[smooth:].startswith("yes") for line in table[2:-1])
    fitted = on_terminal(["inspect", every, "--changed-only"], 100).splitlines()
    names = {t["target"] for t in only["tracks"]}
    rows = [line for line in fitted if line.split()[:1] and line.split()[0] in names]
    assert len(rows) == len(only["tracks"]) and all(" yes " in line for line in rows)


def test_inspect_changed_only_with_nothing_to_change() -> None:
    text = retime("inspect", MODELS / "Fox/glTF-Binary/Fox.glb", "--changed-only").stdout
    assert "b_Hip_01" in text and "b_Head_05" not in text
    step = retime(
        "inspect", MODELS / "Fox/glTF-Binary/Fox.glb", "--changed-only", "--paths", "scale"
    )
    assert step.stdout.splitlines()[1:] == ["  (no track smooth would change)"]


def test_split_cell_keeps_the_head() -> None:
    from retime.cli.render import _split_cell

    assert _split_cell("yes") == ("yes", None)
    assert _split_cell("no: scale not selected (--paths)") == ("no", "scale not selected (--paths)")
    assert _split_cell("8 CUBICSPLINE (a key at every frame)") == (
        "8 CUBICSPLINE",
        "a key at every frame",
    )
    assert _split_cell("6 LINEAR (a key at every frame): already sparse") == (
        "6 LINEAR",
        "a key at every frame; already sparse",
    )
    assert _split_cell("0.6 -> 0.3 (cannot be even: turns at key 7 (t=0.3))") == (
        "0.6 -> 0.3",
        "cannot be even: turns at key 7 (t=0.3)",
    )


def test_cut_keeps_both_ends() -> None:
    from retime.cli.render import _cut

    cut = _cut("Skeleton_arm_joint_L__4_", 12)
    assert len(cut) == 12 and cut.startswith("Skelet") and cut.endswith("L__4_")
    assert _cut("short", 12) == "short"
