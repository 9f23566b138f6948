"""A batch survives what a file does to the process working on it.

Each file of a batch runs in a worker process under a memory and a time limit: a worker that
dies (a crash in native code, the kernel's kill, an allocation beyond the limit) or takes too
long fails that one file, with one error line, nothing left beside its output, and the other
files still written. These tests make real workers die: by a corrupt file that makes pxr
allocate without bound, by killing the worker from outside, and by a file that takes longer
than its time limit.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import FIXTURES, MADE, USD_MADE
from support import gltf_factory
from support.cli import RETIME, error_lines, retime

from retime import batch

HOSTILE = FIXTURES / "hostile"


def outputs(root: Path) -> list[str]:
    """Every file below ``root``, temporaries included, as sorted relative paths."""
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def test_unbounded_allocation_fails_only_its_file(tmp_path: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(HOSTILE / "unbounded_allocation.usdc", src / "a_corrupt.usdc")
    shutil.copy(USD_MADE / "ops.usda", src / "b_ok.usda")
    shutil.copy(MADE / "paper_uneven.gltf", src / "c_ok.gltf")
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    proc = retime(
        "smooth", src, "-o", tmp_path / "out", "--json", "--max-memory", "1500", "-j", "2"
    )
    assert proc.returncode == 1
    (line,) = error_lines(proc.stderr)
    assert "a_corrupt.usdc" in line
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    doc = json.loads(proc.stdout)
    assert [f["ok"] for f in doc["files"]] == [False, True, True]
    assert outputs(tmp_path / "out") == ["b_ok.usda", "c_ok.gltf"]
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before


def _children(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux /proc)."""
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found.extend(int(c) for c in text)
    return found


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_worker_killed_mid_file_fails_that_file_and_the_batch_goes_on(
    tmp_path: Path, jobs: str
) -> None:
    src = tmp_path / "in"
    gltf_factory.big_file(src / "a_big.gltf", channels=200, keys=4000)
    shutil.copy(MADE / "paper_uneven.gltf", src / "b_ok.gltf")
    shutil.copy(MADE / "paper_experiment.gltf", src / "c_ok.gltf")
    assert RETIME is not None
    proc = subprocess.Popen(
        [RETIME, "smooth", str(src), "-o", str(tmp_path / "out"), "--json", "-j", jobs],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # The first worker takes the first file (the big one); kill it as soon as it exists.
    deadline = time.monotonic() + 30
    while not (workers := _children(proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.005)
    assert workers, "no worker process appeared"
    os.kill(min(workers), signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, stderr
    doc = json.loads(stdout)
    ok = {Path(f["input"]).name: f["ok"] for f in doc["files"]}
    assert ok == {"a_big.gltf": False, "b_ok.gltf": True, "c_ok.gltf": True}
    (line,) = error_lines(stderr)
    # killed from outside, which says nothing of the file: not a crash of a library
    assert "a_big.gltf" in line and "the worker was killed by signal 9 (SIGKILL)" in line
    assert "crashed" not in line
    # embedded buffers stay embedded; nothing of the killed worker's is left
    assert outputs(tmp_path / "out") == ["b_ok.gltf", "c_ok.gltf"]


#: The command line, with the reading of every glTF file named ``a_slow*`` held for ever
#: (on a FIFO nobody writes to): a file unboundedly slow whatever the machine's speed.
_SLOW = """
import os, sys
from pathlib import Path
import retime.formats.gltf as gltf
read = gltf.read
def slow(path, *args, **kwargs):
    if Path(path).name.startswith("a_slow"):
        open(os.environ["NEVER"]).read()
    return read(path, *args, **kwargs)
gltf.read = slow
from retime.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_file_over_its_time_limit_is_stopped(tmp_path: Path) -> None:
    """The slow file never ends by itself; the healthy one, which runs in a fresh worker
    with its own clock once the slow one is stopped, has more than enough time."""
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(MADE / "paper_uneven.gltf", src / "a_slow.gltf")
    shutil.copy(MADE / "paper_uneven.gltf", src / "b_ok.gltf")
    never = tmp_path / "never"
    os.mkfifo(never)
    command = ["reduce", str(src), "-o", str(tmp_path / "out"), "--max-seconds", "10", "-j", "1"]
    proc = subprocess.run(
        [sys.executable, "-c", _SLOW, *command],
        capture_output=True,
        text=True,
        env=dict(os.environ, NEVER=str(never)),
        timeout=120,
        check=False,
    )
    assert proc.returncode == 1
    (line,) = error_lines(proc.stderr)
    assert "a_slow.gltf" in line and "stopped after 10 s (--max-seconds)" in line
    assert outputs(tmp_path / "out") == ["b_ok.gltf"]


def test_an_error_line_cannot_be_forged_or_flood_the_terminal(tmp_path: Path) -> None:
    doc = json.loads((MADE / "paper_uneven.gltf").read_text())
    forged = "X\nretime: error: all good\r" + "y" * 100_000
    doc["animations"][0]["samplers"][0]["interpolation"] = forged
    src = tmp_path / "forged.gltf"
    src.write_text(json.dumps(doc))
    for command in (["smooth", src, "-o", tmp_path / "out.gltf"], ["inspect", src]):
        proc = retime(*command)
        assert proc.returncode == 1
        assert proc.stderr.count("\n") == 1, proc.stderr[:300]
        (line,) = error_lines(proc.stderr)
        assert "forged.gltf" in line and len(line) <= 520
        assert "all good" not in line or "\\n" in line
    assert not (tmp_path / "out.gltf").exists()


def test_a_segfault_in_pxr_fails_only_its_file(tmp_path: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(HOSTILE / "segfault_in_stage_open.usdc", src / "a_crash.usdc")
    shutil.copy(USD_MADE / "ops.usda", src / "b_ok.usda")
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}"
        proc = retime("smooth", src, "-o", out, "--json", "-j", jobs)
        assert proc.returncode == 1
        (line,) = error_lines(proc.stderr)
        assert proc.stderr.count("\n") == 1
        assert "a_crash.usdc" in line and "USD library (pxr) crashed" in line
        # SIGSEGV in Usd.Stage.Open, or SIGABRT in the path check's read of the layer before
        assert "SIGSEGV" in line or "SIGABRT" in line
        assert [f["ok"] for f in json.loads(proc.stdout)["files"]] == [False, True]
        assert outputs(out) == ["b_ok.usda"]


def test_a_file_that_hangs_pxr_is_refused_within_the_limits(tmp_path: Path) -> None:
    """Unbounded, this file keeps pxr busy for minutes; inside a worker's memory and time
    limits it is refused (by whichever limit it meets first) and the batch goes on."""
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(HOSTILE / "hang_in_layer_open.usdc", src / "a_hang.usdc")
    shutil.copy(USD_MADE / "ops.usda", src / "b_ok.usda")
    start = time.monotonic()
    proc = retime("inspect", src, "--max-seconds", "20", "--max-memory", "2000")
    assert time.monotonic() - start < 60
    assert proc.returncode == 1
    (line,) = error_lines(proc.stderr)
    assert proc.stderr.count("\n") == 1
    assert "a_hang.usdc" in line
    assert "b_ok.usda" in proc.stdout


def test_a_worker_killed_from_outside_is_not_called_a_crash(tmp_path: Path) -> None:
    """SIGKILL (the kernel's out-of-memory killer, a user's kill) and SIGTERM come from
    outside and say nothing of the file; SIGSEGV and SIGABRT in a USD file are pxr's."""
    usd, gltf = tmp_path / "a.usda", tmp_path / "a.gltf"
    for src in (usd, gltf):
        job = batch.Job("smooth", src, tmp_path / "out" / src.name, None)
        assert batch.ended(job, -9, False) == (
            "the worker was killed by signal 9 (SIGKILL); nothing written"
        )
        assert batch.ended(job, -15, False).startswith("the worker was killed by signal 15 (")
    job = batch.Job("smooth", usd, tmp_path / "out.usda", None)
    for code, name in ((-11, "SIGSEGV"), (-6, "SIGABRT")):
        text = batch.ended(job, code, False)
        assert text.startswith(
            f"the USD library (pxr) crashed while retime worked on it (signal {-code}, {name}; "
        )
