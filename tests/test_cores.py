"""The threads a job may compute with: one, unless its batch's workers leave cores free."""

from __future__ import annotations

import multiprocessing as mp
import resource
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from retime import _atomic, _cores, batch
from retime.batch import executors
from retime.options import SmoothOptions


def test_share_divides_the_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_cores, "cores", lambda: 4)
    assert [_cores.share(w) for w in (1, 2, 3, 4, 8, 0)] == [4, 2, 1, 1, 1, 4]


def test_one_thread_outside_a_batch_worker() -> None:
    # The caller's process (the API's InProcess, a Dask task) never computes in threads.
    assert _cores.threads() == 1


def _report_threads(conn, scratch: str, threads: int = 1, *inherited: object) -> None:
    """Stands for a worker: answers every job with the threads it was given."""
    while (message := conn.recv()) is not None:
        job, _ = message
        conn.send(batch.failure(job, f"threads {threads} {_cores.threads()}"))


@pytest.mark.parametrize(("workers", "files", "want"), [(1, 1, 4), (2, 5, 2), (8, 3, 1)])
def test_each_worker_gets_its_share(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, workers: int, files: int, want: int
) -> None:
    """``-j N``: the workers running at once share the cores, so that between them they
    never compute in more threads than there are cores."""
    monkeypatch.setattr(_cores, "cores", lambda: 4)
    monkeypatch.setattr(executors, "_worker_context", lambda: mp.get_context("fork"))
    monkeypatch.setattr(executors, "_serve", _report_threads)
    jobs = [
        batch.Job("smooth", tmp_path / f"{i}.glb", tmp_path / f"out{i}.glb", SmoothOptions())
        for i in range(files)
    ]
    results = batch.run(jobs, jobs_at_once=workers)
    assert {r.failure for r in results.files} == {f"threads {want} 1"}


def test_a_worker_sets_its_threads(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The real worker loop hands its share to the jobs it runs (:func:`_cores.threads`),
    and has its allocator keep freed memory (:mod:`retime._memory`) from its first glTF
    job on, once; never for USD jobs alone."""
    seen: list[object] = []
    monkeypatch.setattr(executors, "keep_freed_memory", lambda: seen.append("memory"))
    monkeypatch.setattr(executors, "run_guarded", lambda job, debug: seen.append(_cores.threads()))
    monkeypatch.setattr(executors.signal, "signal", lambda *args: None)
    monkeypatch.setattr(
        executors, "limit_memory", lambda limits: resource.getrlimit(resource.RLIMIT_AS)
    )
    monkeypatch.setattr(executors, "_die_with_parent", lambda pid: None)
    monkeypatch.setattr(_atomic, "before_commit", _atomic.before_commit)  # restored after
    monkeypatch.setattr(_cores, "_threads", 1)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(executors.tempfile, "tempdir", None)

    class Pipe:
        def __init__(self) -> None:
            self.messages = [
                (SimpleNamespace(limits=None, src=Path("a.usdc")), False),
                (SimpleNamespace(limits=None, src=Path("b.glb")), False),
                (SimpleNamespace(limits=None, src=Path("c.gltf")), False),
                None,
            ]

        def recv(self) -> object:
            return self.messages.pop(0)

        def send(self, result: object) -> None:
            pass

    executors._serve(Pipe(), str(tmp_path), 3)
    assert seen == [3, "memory", 3, 3]


def test_the_allocator_keeps_freed_memory_on_glibc() -> None:
    """On glibc both thresholds are set (``mallopt`` answers 1); elsewhere nothing is."""
    import platform

    from retime import _memory

    glibc = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"
    assert _memory.keep_freed_memory() is glibc
