"""A batch killed by SIGKILL leaves no worker behind, and no output appears after it died.

SIGKILL gives ``retime`` no chance to stop its workers itself. Each worker must notice on its
own: the kernel kills it with its parent (Linux), and whatever outlives the batch refuses to
commit an output. Otherwise it would finish its file after ``retime`` is gone and then wait
for ever for the next job, holding ``retime``'s stdout and stderr: ``retime smooth dir -o out
| tee log`` would never end.

The workers are held deterministically, not by a slow file: the command line runs with the
glTF writer wrapped so that each worker, before it writes anything, says it got there and
waits on a FIFO that the test opens when it chooses. Workers fork from that process, so they
run the wrapped writer.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import MADE

#: The command line, with every glTF write held at a gate (a FIFO) until the test opens it.
_GATED = """
import os, sys
from pathlib import Path
import retime.formats.gltf as gltf
import retime.batch
write = gltf.write
def gated(asset, changed, dst, *args, **kwargs):
    if not Path(dst).name.startswith(os.environ.get("HOLD", "")):
        return write(asset, changed, dst, *args, **kwargs)
    marker = os.path.join(os.environ["GATE_DIR"], f"reached-{os.getpid()}")
    open(marker, "w").close()
    with open(os.environ["GATE"]) as gate:  # blocks until the test opens it for writing
        gate.read()
    return write(asset, changed, dst, *args, **kwargs)
gltf.write = gated
if os.environ.get("NO_PDEATHSIG"):  # only the commit-time check is left
    for module in (retime.batch, sys.modules.get("retime.batch.executors")):
        if module is not None:
            module._die_with_parent = lambda batch: None
from retime.cli import main
sys.exit(main(sys.argv[1:]))
"""

#: How long a worker may take to go once its batch is dead: generous, it is a bound on a
#: failure (a worker that never goes), not a measure of speed.
GONE_WITHIN = 30.0


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def _files(root: Path) -> list[Path]:
    """Every file below ``root`` (temporaries included)."""
    return [p for p in root.rglob("*") if p.is_file()] if root.exists() else []


def _wait_until(condition: object, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():  # type: ignore[operator]
            return True
        time.sleep(0.02)
    return bool(condition())  # type: ignore[operator]


class _Gated:
    """``retime smooth IN -o OUT -j 2`` over two glTF files, run by :data:`_GATED`."""

    def __init__(self, tmp_path: Path, pdeathsig: bool, jobs: str = "2", hold: str = "") -> None:
        self.src = tmp_path / "in"
        self.src.mkdir()
        shutil.copy(MADE / "paper_uneven.gltf", self.src / "a.gltf")
        shutil.copy(MADE / "paper_experiment.gltf", self.src / "b.gltf")
        self.out = tmp_path / "out"
        self.gates = tmp_path / "gates"
        self.gates.mkdir()
        self.gate = tmp_path / "gate"
        os.mkfifo(self.gate)
        env = dict(os.environ, GATE=str(self.gate), GATE_DIR=str(self.gates), HOLD=hold)
        if not pdeathsig:
            env["NO_PDEATHSIG"] = "1"
        command = [sys.executable, "-c", _GATED, "smooth", str(self.src), "-o", str(self.out)]
        self.proc = subprocess.Popen(
            [*command, "-j", jobs], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env
        )
        self.workers: list[int] = []

    def wait_for_workers(self, count: int = 2) -> list[int]:
        """The pids of ``count`` workers, once they wait at the gate."""
        reached = lambda: len(list(self.gates.iterdir())) == count  # noqa: E731
        assert _wait_until(reached, 120), "the workers never reached the writer"
        self.workers = [int(p.name.split("-")[1]) for p in self.gates.iterdir()]
        return self.workers

    def open_gate(self) -> bool:
        """Let whatever waits at the gate go on; False if nothing waits (no reader)."""
        try:
            fd = os.open(self.gate, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as exc:
            assert exc.errno == errno.ENXIO
            return False
        os.close(fd)  # the readers see the end of the FIFO and write
        return True

    def cleanup(self) -> None:
        """Stop what the test started and a failing fix left running (by pid)."""
        if self.proc.poll() is None:
            self.proc.kill()
        for pid in self.workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        self.proc.wait()


@pytest.fixture
def gated(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[_Gated]:
    param = request.param if isinstance(request.param, tuple) else (request.param,)
    run = _Gated(tmp_path, *param)  # (pdeathsig, jobs, the names held at the gate)
    try:
        yield run
    finally:
        run.cleanup()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize("gated", [True], indirect=True)
def test_the_workers_die_with_a_killed_batch(gated: _Gated) -> None:
    workers = gated.wait_for_workers()
    gated.proc.kill()
    gated.proc.wait()
    gone = _wait_until(lambda: not any(_alive(pid) for pid in workers), GONE_WITHIN)
    assert gone, f"workers {[p for p in workers if _alive(p)]} outlived their batch"
    assert not gated.open_gate()  # nobody is left waiting at it
    gated.proc.communicate(timeout=GONE_WITHIN)  # the pipes reach their end
    assert _files(gated.out) == []


@pytest.mark.parametrize("gated", [False], indirect=True)
def test_a_worker_that_outlives_its_batch_commits_nothing(gated: _Gated) -> None:
    """Without the kernel's help (other systems, or a worker that got past the kill), the
    worker asks before it commits whether its batch is still there, and stops."""
    workers = gated.wait_for_workers()
    gated.proc.kill()
    gated.proc.wait()
    assert all(_alive(pid) for pid in workers)  # held at the gate, the batch gone
    assert gated.open_gate()
    gone = _wait_until(lambda: not any(_alive(pid) for pid in workers), GONE_WITHIN)
    assert gone, f"workers {[p for p in workers if _alive(p)]} outlived their batch"
    gated.proc.communicate(timeout=GONE_WITHIN)  # the pipes reach their end
    assert _files(gated.out) == []  # no output, and no temporary left of it


@pytest.mark.parametrize("gated", [(True, "1", "b")], indirect=True)
def test_ctrl_c_says_how_many_files_were_done(gated: _Gated) -> None:
    """One worker: ``a.gltf`` is written, ``b.gltf`` held at the gate when Ctrl-C comes
    (the worker takes it only once the batch has ``a.gltf``'s result)."""
    gated.wait_for_workers(1)
    gated.proc.send_signal(signal.SIGINT)
    _, stderr = gated.proc.communicate(timeout=GONE_WITHIN)
    assert gated.proc.returncode == 130
    assert stderr.decode() == "retime: error: interrupted (1 of 2 files done)\n"
    assert sorted(p.name for p in _files(gated.out)) == ["a.gltf"]
