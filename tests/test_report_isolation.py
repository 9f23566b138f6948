"""``report`` and ``view`` run their file as the batch commands do: in a worker process,
under ``--max-memory`` and ``--max-seconds``, with library warnings off stderr.

A hostile USD file that crashes pxr gives one error line naming the file instead of a
segfault of ``retime`` itself; a file that never ends is stopped at its time limit (held
for ever on a FIFO, so that the test does not depend on the machine's speed); a limit on
memory is honoured; numpy's warnings on a file whose values overflow float32 arithmetic
stay off stderr.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURES, MADE
from support import gltf_factory
from support.cli import ERROR_PREFIX, assert_no_traceback, error_lines, retime

CRASH = FIXTURES / "hostile" / "segfault_in_stage_open.usdc"

#: The command line, with the reading of every glTF file named ``a_slow*`` held for ever.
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


def _one_error_line(proc: subprocess.CompletedProcess[str], name: str) -> str:
    assert proc.returncode == 1, proc.stderr
    assert_no_traceback(proc)
    assert proc.stderr.count("\n") == 1, proc.stderr
    (line,) = error_lines(proc.stderr)
    assert line.startswith(f"{ERROR_PREFIX}") and name in line
    return line


@pytest.mark.parametrize("command", ["report", "view"])
def test_a_file_that_crashes_pxr_is_one_error_line(tmp_path: Path, command: str) -> None:
    src = tmp_path / "a_crash.usdc"
    shutil.copy(CRASH, src)
    proc = retime(command, src)
    line = _one_error_line(proc, "a_crash.usdc")
    # SIGSEGV in Usd.Stage.Open, or SIGABRT in the path check's read of the layer before it
    assert "USD library (pxr) crashed" in line and ("SIGSEGV" in line or "SIGABRT" in line)
    assert proc.stdout == ""


@pytest.mark.parametrize("command", ["report", "view"])
def test_the_time_limit_is_honoured(tmp_path: Path, command: str) -> None:
    src = tmp_path / "a_slow.gltf"
    shutil.copy(MADE / "paper_uneven.gltf", src)
    never = tmp_path / "never"
    os.mkfifo(never)
    proc = subprocess.run(
        [sys.executable, "-c", _SLOW, command, str(src), "--max-seconds", "2"],
        capture_output=True,
        text=True,
        env=dict(os.environ, NEVER=str(never)),
        timeout=120,
        check=False,
    )
    line = _one_error_line(proc, "a_slow.gltf")
    assert "stopped after 2 s (--max-seconds)" in line


@pytest.mark.parametrize("command", ["report", "view"])
def test_the_memory_limit_is_honoured(tmp_path: Path, command: str) -> None:
    src = tmp_path / "walk.gltf"
    shutil.copy(MADE / "paper_uneven.gltf", src)
    proc = retime(command, src, "--max-memory", "100")
    line = _one_error_line(proc, "walk.gltf")
    assert "--max-memory" in line


def test_no_library_warning_reaches_stderr(tmp_path: Path) -> None:
    """Values near float32's largest overflow the Hermite arithmetic (numpy warns): the
    report is made, and stderr stays empty."""
    doc = gltf_factory.load_base()
    big = np.float32(3e38)
    values = np.array([[0, 0, 0], [big, 0, 0], [-big, big, 0], [big, 0, 0], [0, big, 0]])
    times = np.arange(5) / 30.0
    spec = dict(node="Huge", path="translation", times=times, values=values.astype(np.float32))
    gltf_factory.add_channels(doc, [spec])
    src = gltf_factory.write(doc, tmp_path / "huge.gltf")
    proc = retime("report", src, "-o", tmp_path / "huge.html")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "Huge" in proc.stdout and (tmp_path / "huge.html").is_file()
