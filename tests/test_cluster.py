"""``smooth`` and ``reduce`` on a Dask cluster: a scheduler and two workers started as
processes on loopback (``support.dask_cluster``), as a farm runs them.

Every file is written with the bytes of a ``-j 1`` run and the ``--json`` document is the
same; a worker killed mid-batch has its files run on the others; a file that crashes every
worker it lands on fails alone, after a bounded number of tries, and so does one over its
time limit, while one over its memory limit fails as in one process; a scheduler that nobody
runs, and dask not being installed, are one error line each. The console script runs in a
subprocess (``support.cli.retime``); the Python API in this process, with a client of its
own.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
from conftest import FIXTURES, MADE, USD_MADE
from support import gltf_factory
from support.cli import (
    BAR,
    RETIME,
    assert_no_traceback,
    error_lines,
    files_under,
    retime,
    run_in_pty,
    temp_leftovers,
    without_seconds,
)

from retime.api import reduce_files, smooth_files
from retime.errors import UsageError

pytestmark = pytest.mark.cluster  # a tier of its own: python -m pytest -m cluster

if TYPE_CHECKING:
    from support.dask_cluster import LoopbackCluster

BLENDER = FIXTURES / "blender"
CRASH = FIXTURES / "hostile" / "segfault_in_stage_open.usdc"
NO_DASK = "the cluster extra (dask[distributed]) is not installed: pip install -e '.[cluster]'"


def _mixed(root: Path) -> Path:
    """glTF (embedded, GLB, Blender's exports) and USD (text, crate, references) files, in
    nested folders."""
    from pxr import Sdf

    (root / "made").mkdir(parents=True)
    for name in ("paper_uneven.gltf", "paper_experiment.gltf", "every_channel.gltf"):
        shutil.copy(MADE / name, root / "made")
    (root / "blender").mkdir()
    for name in ("object_sampled.glb", "camera_sparse.glb", "armature.usda"):
        shutil.copy(BLENDER / name, root / "blender")
    shutil.copytree(USD_MADE / "referenced", root / "usd" / "referenced")
    shutil.copy(USD_MADE / "ops.usda", root / "usd")
    assert Sdf.Layer.FindOrOpen(str(USD_MADE / "ops.usda")).Export(str(root / "usd/ops.usdc"))
    return root


def _same_outputs(out: Path, reference: Path) -> None:
    """Every file under ``out`` is the file of that name under ``reference``, byte for byte,
    and no other is missing or left over."""
    assert files_under(out) == files_under(reference)
    for rel in files_under(reference):
        assert (out / rel).read_bytes() == (reference / rel).read_bytes(), rel
    assert not temp_leftovers(out)


def _document(proc: subprocess.CompletedProcess[str], out: Path) -> Any:
    """A ``--json`` document without its timings, with the output folder called OUT."""
    return without_seconds(json.loads(proc.stdout.replace(str(out), "OUT")))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LoopbackCluster]:
    pytest.importorskip("distributed", reason=NO_DASK)
    from support.dask_cluster import LoopbackCluster

    running = LoopbackCluster(tmp_path_factory.mktemp("dask"))
    try:
        yield running
    finally:
        running.close()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _mixed(tmp_path_factory.mktemp("inputs") / "in")


@pytest.fixture(scope="module")
def reference(
    inputs: Path, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, tuple[Path, subprocess.CompletedProcess[str]]]:
    """Each command's ``-j 1`` run over ``inputs``: its output folder and process."""
    runs = {}
    for command in ("smooth", "reduce"):
        out = tmp_path_factory.mktemp(f"reference-{command}") / "out"
        runs[command] = out, retime(command, inputs, "-o", out, "--json", "-j", "1")
    return runs


# ---- the same results as one process ------------------------------------------------------


@pytest.mark.parametrize("command", ["smooth", "reduce"])
def test_a_cluster_writes_what_one_process_writes(
    cluster: LoopbackCluster, inputs: Path, reference: dict[str, Any], command: str, tmp_path: Path
) -> None:
    ref_out, ref = reference[command]
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "out"
    proc = retime(command, inputs, "-o", out, "--json", "--scheduler-file", cluster.scheduler_file)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # nothing of Dask's own logging
    _same_outputs(out, ref_out)
    assert _document(proc, out) == _document(ref, ref_out)  # files in input order


def test_the_python_api_runs_a_batch_on_a_given_client(
    cluster: LoopbackCluster, inputs: Path, reference: dict[str, Any], tmp_path: Path
) -> None:
    ref_out, ref = reference["smooth"]
    heard: list[str] = []
    batch = smooth_files(
        [inputs], tmp_path / "out", client=cluster.client, on_result=lambda r: heard.append(r.input)
    )
    assert [f.input for f in batch.files] == [f["input"] for f in json.loads(ref.stdout)["files"]]
    assert batch.failed == 0 and sorted(heard) == sorted(f.input for f in batch.files)
    _same_outputs(tmp_path / "out", ref_out)
    assert cluster.client.status == "running"  # the caller's client is left open
    with pytest.raises(UsageError, match="give either jobs or client"):
        reduce_files([inputs], tmp_path / "again", jobs=2, client=cluster.client)
    assert not (tmp_path / "again").exists()


def test_relative_paths_are_relative_to_where_retime_runs(
    cluster: LoopbackCluster, inputs: Path, tmp_path: Path
) -> None:
    """The workers run in a folder of their own; a file named relative to the caller's
    working folder is read and written there, and reported as it was named."""
    shutil.copytree(inputs / "made", tmp_path / "in")
    proc = retime(
        "smooth",
        "in",
        "-o",
        "out",
        "--json",
        "--scheduler-file",
        cluster.scheduler_file,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    files = json.loads(proc.stdout)["files"]
    assert [(f["input"], f["output"]) for f in files] == [
        (f"in/{name}", f"out/{name}") for name in sorted(files_under(tmp_path / "in"))
    ]
    assert files_under(tmp_path / "out") == files_under(tmp_path / "in")


def test_the_progress_bar_follows_the_tasks(
    cluster: LoopbackCluster, inputs: Path, tmp_path: Path
) -> None:
    n = len(json.loads(retime("inspect", inputs, "--json").stdout)["files"])
    args = ["smooth", str(inputs), "-o", "out", "--scheduler-file", str(cluster.scheduler_file)]
    code, terminal, _ = run_in_pty(args, tmp_path)
    assert code == 0, terminal
    assert BAR.search(terminal) and f"{n}/{n} [" in terminal, terminal
    assert len(files_under(tmp_path / "out")) == n


def test_local_n_starts_worker_processes_here(
    inputs: Path, reference: dict[str, Any], tmp_path: Path
) -> None:
    pytest.importorskip("distributed", reason=NO_DASK)
    ref_out, ref = reference["reduce"]
    out = tmp_path / "out"
    proc = retime("reduce", inputs, "-o", out, "--json", "--scheduler", "local:2")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    _same_outputs(out, ref_out)
    assert _document(proc, out) == _document(ref, ref_out)


def test_ctrl_c_stops_a_local_n_batch_with_one_line(tmp_path: Path) -> None:
    """A terminal's Ctrl-C reaches the whole process group, the local workers too: the batch
    stops with one line, and no worker prints a traceback of its own."""
    pytest.importorskip("distributed", reason=NO_DASK)
    src, out = tmp_path / "in", tmp_path / "out"
    src.mkdir()
    for i in range(300):
        shutil.copy(USD_MADE / "ops.usda", src / f"{i:03d}.usda")
    assert RETIME is not None
    proc = subprocess.Popen(
        [RETIME, "smooth", str(src), "-o", str(out), "--scheduler", "local:2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while not (out.is_dir() and any(out.iterdir())) and time.monotonic() < deadline:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130
    said = re.fullmatch(r"retime: error: interrupted \((\d+) of 300 files done\)\n", stderr)
    assert said, stderr
    # a file is done once its result is back: its output was written before that
    assert int(said.group(1)) <= len(files_under(out)) < 300
    assert len(files_under(out)) > 0
    assert not temp_leftovers(out)


# ---- workers that die -----------------------------------------------------------------------


def test_a_worker_killed_mid_batch_has_its_files_run_on_the_others(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    src = tmp_path / "in"
    src.mkdir()
    for i in range(16):  # enough files that the batch is under way when the worker goes
        shutil.copy(MADE / "paper_uneven.gltf", src / f"{i:02d}_a.gltf")
        shutil.copy(USD_MADE / "ops.usda", src / f"{i:02d}_b.usda")
        shutil.copy(BLENDER / "object_sampled.glb", src / f"{i:02d}_c.glb")
    ref = retime("smooth", src, "-o", tmp_path / "ref", "--json", "-j", "1")
    assert ref.returncode == 0, ref.stderr
    doomed, address = cluster.add_worker()
    out = tmp_path / "out"
    assert RETIME is not None
    args = ["smooth", str(src), "-o", str(out), "--json", "--scheduler-file"]
    proc = subprocess.Popen(
        [RETIME, *args, str(cluster.scheduler_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Killed after the first result, while it holds files of the batch.
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (
        out.is_dir() and any(out.iterdir()) and cluster.client.processing([address])[address]
    ):
        time.sleep(0.01)
    held = cluster.client.processing([address])[address]
    written = len(files_under(out))
    cluster.kill(doomed)
    stdout, stderr = proc.communicate(timeout=120)
    assert held and 0 < written < 48, "the worker was not killed mid-batch"
    assert proc.returncode == 0, stderr
    assert stderr == ""
    assert all(f["ok"] for f in json.loads(stdout)["files"])
    assert len(files_under(out)) == 48
    for rel in files_under(tmp_path / "ref"):
        assert (out / rel).read_bytes() == (tmp_path / "ref" / rel).read_bytes(), rel


def test_a_file_that_crashes_every_worker_fails_alone(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(CRASH, src / "a_crash.usdc")
    for i in range(3):  # files that share workers with it
        shutil.copy(MADE / "paper_uneven.gltf", src / f"b{i}.gltf")
        shutil.copy(BLENDER / "object_sampled.glb", src / f"c{i}.glb")
    ref = retime("smooth", src, "-o", tmp_path / "ref", "--json", "-j", "1")
    # pxr reads memory it does not own on this file: in a process that has opened other
    # stages before, it is sometimes refused with an error instead of crashing. So every
    # worker that gets it starts afresh (the nanny's restarts do that after each crash) and
    # the files beside it are glTF, which pxr never sees.
    cluster.client.restart()
    out = tmp_path / "out"
    proc = retime("smooth", src, "-o", out, "--json", "--scheduler-file", cluster.scheduler_file)
    assert proc.returncode == ref.returncode == 1
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert proc.stderr.count("\n") == 1
    # Dask's tries (distributed.scheduler.allowed-failures, 3, and one), then one alone: pxr
    # crashes in Usd.Stage.Open (SIGSEGV) or in the path check's read of the layer (SIGABRT)
    assert re.search(
        r"a_crash\.usdc: 4 Dask workers died running it; in a process of its own, the USD "
        r"library \(pxr\) crashed while retime worked on it \(signal (11, SIGSEGV|6, SIGABRT); ",
        line,
    ), line
    files = json.loads(proc.stdout)["files"]
    assert [f["ok"] for f in files] == [False] + [True] * 6
    _same_outputs(out, tmp_path / "ref")


def test_a_file_over_its_memory_limit_fails_as_in_one_process(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    """Unbounded, this file makes pxr allocate until the machine runs out; under the memory
    limit set on the worker process while it works on the file, the allocation fails and the
    file is refused with the line of a local batch, the worker still alive."""
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(FIXTURES / "hostile" / "unbounded_allocation.usdc", src / "a_corrupt.usdc")
    shutil.copy(USD_MADE / "ops.usda", src / "b_ok.usda")
    limit = ["--max-memory", "3000"]
    ref = retime("smooth", src, "-o", tmp_path / "ref", "-j", "1", *limit)
    proc = retime(
        "smooth", src, "-o", tmp_path / "out", *limit, "--scheduler-file", cluster.scheduler_file
    )
    assert proc.returncode == ref.returncode == 1
    assert error_lines(proc.stderr) == error_lines(ref.stderr) == proc.stderr.splitlines()
    assert "a_corrupt.usdc" in proc.stderr and "Dask" not in proc.stderr
    _same_outputs(tmp_path / "out", tmp_path / "ref")


def test_a_file_over_its_time_limit_is_stopped_on_every_worker_and_reported(
    cluster: LoopbackCluster, tmp_path: Path
) -> None:
    src = tmp_path / "in"
    gltf_factory.big_file(src / "a_big.gltf", channels=400, keys=4000)
    shutil.copy(MADE / "paper_uneven.gltf", src / "b_ok.gltf")
    out = tmp_path / "out"
    proc = retime(
        "reduce", src, "-o", out, "--max-seconds", "1", "--scheduler-file", cluster.scheduler_file
    )
    assert proc.returncode == 1
    assert error_lines(proc.stderr) == [
        f"retime: error: {src / 'a_big.gltf'}: 4 Dask workers died running it; in a process of "
        "its own, stopped after 1 s (--max-seconds); nothing written"
    ]
    assert files_under(out) == {"b_ok.gltf"}


# ---- errors -------------------------------------------------------------------------------------


def test_a_scheduler_nobody_runs_is_one_error_line(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason=NO_DASK)
    with socket.socket() as s:  # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    proc = retime(
        "smooth", MADE / "paper_uneven.gltf", "-o", tmp_path / "o.gltf", "--scheduler", address
    )
    assert proc.returncode == 1
    assert proc.stderr == (
        f"retime: error: no Dask scheduler answered at '{address}' (--scheduler) within 5 s\n"
    )
    assert not (tmp_path / "o.gltf").exists()


def test_scheduler_options_are_checked(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason=NO_DASK)
    src = MADE / "paper_uneven.gltf"
    proc = retime("smooth", src, "-o", tmp_path / "o.gltf", "-j", "2", "--scheduler", "local:2")
    assert proc.returncode == 2
    assert "argument --scheduler: not allowed with argument -j/--jobs" in proc.stderr
    for bad in ("local:0", "local:two"):
        proc = retime("reduce", src, "-o", tmp_path / "o.gltf", "--scheduler", bad)
        assert proc.returncode == 2
        assert error_lines(proc.stderr) == [
            f"retime: error: --scheduler local:N takes a number of workers >= 1, got '{bad}'"
        ]
    (tmp_path / "notes.json").write_text('{"not": "a scheduler"}')
    for path, why in (
        (tmp_path / "none.json", "no such file or folder"),
        (tmp_path / "notes.json", "not a Dask scheduler file"),
    ):
        proc = retime("smooth", src, "-o", tmp_path / "o.gltf", "--scheduler-file", path)
        assert proc.returncode == 1
        assert error_lines(proc.stderr) == proc.stderr.splitlines()
        assert proc.stderr.startswith(f"retime: error: {path}: {why}")
    assert not (tmp_path / "o.gltf").exists()


def test_without_dask_the_scheduler_option_says_how_to_install_it(tmp_path: Path) -> None:
    args = ["smooth", str(MADE / "paper_uneven.gltf"), "-o", str(tmp_path / "o.gltf")]
    code = (
        "import sys; sys.modules['distributed'] = sys.modules['dask'] = None; "  # not importable
        f"from retime.cli import main; sys.exit(main({[*args, '--scheduler', 'local:2']!r}))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert error_lines(proc.stderr) == proc.stderr.splitlines()
    assert 'pip install "retime[cluster]"' in proc.stderr
    assert 'from a checkout of retime: pip install ".[cluster]"' in proc.stderr
    assert not (tmp_path / "o.gltf").exists()
