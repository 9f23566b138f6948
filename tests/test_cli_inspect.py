"""``retime inspect``: its table, its JSON, and its errors.

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import json
import re
from pathlib import Path

from conftest import BOX_GLB, MADE
from support import gltf_factory
from support.cli import (
    ERROR_PREFIX,
    assert_no_traceback,
    error_lines,
    retime,
)

# ---- inspect --------------------------------------------------------------------------------

COLUMNS = {
    "target": r"target",
    "channel": r"channel|path",
    "interpolation": r"interp",
    "keys": r"keys",
    "time": r"^time",
    "interval": r"interval",
    "changes": r"smooth|change",
}


def parse_tables(stdout: str, files: list[Path]) -> dict[str, list[dict[str, str]]]:
    """The inspect text output as rows of {column: cell} per file (columns by header offset)."""
    names = {str(f) for f in files}
    tables: dict[str, list[dict[str, str]]] = {}
    lines = stdout.splitlines()
    i = 0
    while i < len(lines):
        assert lines[i] in names, f"expected a file name, got {lines[i]!r}"
        name, header = lines[i], lines[i + 1]
        spans = [(m.start(), m.group()) for m in re.finditer(r"\S+(?: \S+)*", header)]
        columns = {}
        for key, pattern in COLUMNS.items():
            found = [(start, title) for start, title in spans if re.search(pattern, title)]
            assert found, f"no {key} column in {header!r}"
            columns[key] = found[0][0]
        starts = sorted(s for s, _ in spans)
        rows = []
        i += 2
        while i < len(lines) and lines[i] not in names:
            line = lines[i]
            row = {}
            for key, start in columns.items():
                nxt = next((s for s in starts if s > start), None)
                row[key] = line[start:nxt].strip()
            rows.append(row)
            i += 1
        tables[name] = rows
    return tables


def numbers(cell: str) -> list[float]:
    return [float(x) for x in re.findall(r"\d+(?:\.\d+)?", cell)]


def test_inspect_table_columns_and_reasons(tmp_path: Path) -> None:
    one_key = gltf_factory.one_key_file(tmp_path / "one_key.gltf")
    files = [one_key, MADE / "every_channel.gltf", MADE / "paper_uneven.gltf"]
    proc = retime("inspect", *files)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    tables = parse_tables(proc.stdout, files)

    rows = {(r["target"], r["channel"]): r for r in tables[str(one_key)]}
    mover = rows[("Mover", "translation")]
    assert mover["interpolation"] == "LINEAR"
    assert mover["keys"] == "6"
    assert numbers(mover["time"]) == [1, 6]
    assert numbers(mover["interval"]) == [1, 1]
    assert mover["changes"].startswith("yes")
    still = rows[("Still", "translation")]
    assert still["keys"] == "1"
    assert numbers(still["interval"]) == []  # no interval between one key
    assert still["changes"].startswith("no") and "single key" in still["changes"]

    rows = {(r["target"], r["channel"]): r for r in tables[str(MADE / "every_channel.gltf")]}
    assert rows[("Stepper", "translation")]["interpolation"] == "STEP"
    assert rows[("Stepper", "translation")]["changes"].startswith("no")
    assert "STEP" in rows[("Stepper", "translation")]["changes"]
    assert rows[("Cubic", "rotation")]["changes"].startswith("no")
    assert "rotation" in rows[("Cubic", "rotation")]["changes"]
    assert rows[("TwoKeys", "scale")]["changes"].startswith("no")
    assert rows[("TwoKeys", "translation")]["keys"] == "2"
    assert rows[("Cubic", "translation")]["interpolation"] == "CUBICSPLINE"
    assert rows[("Cubic", "translation")]["changes"].startswith("yes")

    (uneven,) = tables[str(MADE / "paper_uneven.gltf")]
    assert numbers(uneven["time"]) == [0, 60]  # frames 0, 10, 15, 40, 45, 60
    assert numbers(uneven["interval"]) == [5, 25]


def test_inspect_options_change_the_verdict() -> None:
    every = MADE / "every_channel.gltf"
    default = json.loads(retime("inspect", every, "--json").stdout)["files"][0]["tracks"]
    wide = retime("inspect", every, "--json", "--include-step", "--paths", "translation,scale")
    tracks = json.loads(wide.stdout)["files"][0]["tracks"]
    verdict = {(t["target"], t["path"]): t["changed"] for t in tracks}
    assert not {(t["target"], t["path"]): t["changed"] for t in default}[("Stepper", "translation")]
    assert verdict[("Stepper", "translation")] and verdict[("TwoKeys", "scale")]
    assert not verdict[("Cubic", "rotation")]


def test_inspect_json_is_one_document(tmp_path: Path) -> None:
    one_key = gltf_factory.one_key_file(tmp_path / "one_key.gltf")
    proc = retime("inspect", one_key, MADE / "every_channel.gltf", "--json")
    assert proc.returncode == 0
    doc = json.loads(proc.stdout)
    assert doc["command"] == "inspect"
    assert [Path(f["input"]) for f in doc["files"]] == [one_key, MADE / "every_channel.gltf"]
    still = next(t for t in doc["files"][0]["tracks"] if t["target"] == "Still")
    assert still["keys"] == 1 and not still["changed"] and "single key" in still["reason"]
    assert still["min_interval"] is None and still["max_interval"] is None


def test_inspect_corrupt_file_is_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes(BOX_GLB.read_bytes()[:700])
    proc = retime("inspect", bad)
    assert proc.returncode == 1
    assert_no_traceback(proc)
    assert proc.stderr.splitlines() == error_lines(proc.stderr)
    assert len(error_lines(proc.stderr)) == 1
    assert error_lines(proc.stderr)[0].startswith(f"{ERROR_PREFIX}{bad}: ")
    assert str(bad) not in proc.stdout


def test_inspect_json_has_an_entry_for_a_failed_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF not really")
    proc = retime("inspect", bad, MADE / "paper_uneven.gltf", "--json")
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    assert [Path(f["input"]) for f in doc["files"]] == [bad, MADE / "paper_uneven.gltf"]
    failed, good = doc["files"]
    assert failed["ok"] is False and failed["tracks"] == []
    assert f"{ERROR_PREFIX}{failed['error']}" in error_lines(proc.stderr)
    assert failed["error"].startswith(f"{bad}: ")
    assert good["ok"] is True and good["error"] is None and len(good["tracks"]) == 1
    assert (doc["summary"]["files"], doc["summary"]["failed"]) == (2, 1)
