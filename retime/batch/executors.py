"""Executors: how a batch's jobs run, in this process or each in a worker process.

A crash in native code (pxr, numpy) kills the process it happens in, so a batch runs its
files in worker processes (:class:`Isolated`): a crash, the kernel's kill or a time limit
fails only the file that caused it. The Dask executor is :class:`retime.cluster.Cluster`.
"""

from __future__ import annotations

import contextlib
import functools
import multiprocessing as mp
import os
import resource
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Protocol

from .. import _atomic
from .. import _cores as cores
from .._memory import keep_freed_memory
from ..formats import FORMATS
from ..results import FileResult
from .job import Job, keep_last, release_last, run_guarded
from .limits import crashed, limit_memory, remove_leftovers


class Executor(Protocol):
    """Runs jobs; yields ``(index, result)`` for each job exactly once, in any order."""

    def map(self, jobs: Sequence[Job], debug: bool) -> Iterator[tuple[int, FileResult]]: ...


class InProcess:
    """Every job in this process, one after the other."""

    def map(self, jobs: Sequence[Job], debug: bool) -> Iterator[tuple[int, FileResult]]:
        for i, job in enumerate(jobs):
            yield i, run_guarded(job, debug)


@dataclass
class Isolated:
    """Each job in a worker process, ``workers`` at once, so a crash is that file's alone.

    A crash in native code (pxr, numpy) kills the process it happens in. Here it kills a
    worker: the job it was running becomes an error result naming the signal, whatever that
    worker left beside the output is removed, and a new worker takes the remaining jobs.
    Workers are started once and reused, so isolation costs a round trip through a pipe per
    file, not a process start (``benchmarks/`` measures it).
    """

    workers: int = 1

    def map(self, jobs: Sequence[Job], debug: bool) -> Iterator[tuple[int, FileResult]]:
        context = _worker_context()
        queue = list(enumerate(jobs))[::-1]
        running: dict[Any, tuple[Any, Any, int, float]] = {}  # conn -> proc, sentinel, job
        with tempfile.TemporaryDirectory(prefix="retime-workers-") as scratch:

            def assign(conn: Any, proc: Any) -> None:
                i, job = queue.pop()
                running[conn] = (proc, proc.sentinel, i, time.perf_counter())
                # A worker that died since its last result fails this job like a crash.
                with contextlib.suppress(OSError):
                    conn.send((job, debug))

            def start() -> None:
                parent, child = context.Pipe()
                threads = cores.share(min(self.workers, len(jobs)))
                # A forked worker holds a copy of every parent end open here (its own and
                # the other workers'), and would never read the end of file of a batch
                # that died while they are open: it closes them first.
                forked = context.get_start_method() == "fork"
                inherited = [parent, *running] if forked else []
                batch = os.getpid() if forked else None
                args = (child, scratch, threads, batch, inherited)
                proc = context.Process(target=_serve, args=args, daemon=True)
                proc.start()
                child.close()
                assign(parent, proc)

            try:
                for _ in range(min(self.workers, len(queue))):
                    start()
                while running:
                    now = time.perf_counter()
                    deadline = min(
                        began + jobs[i].limits.max_seconds for _, _, i, began in running.values()
                    )
                    ready = wait(
                        [*running, *(r[1] for r in running.values())], max(0.0, deadline - now)
                    )
                    now = time.perf_counter()
                    for conn in list(running):
                        proc, sentinel, i, began = running[conn]
                        late = now >= began + jobs[i].limits.max_seconds
                        if conn not in ready and sentinel not in ready and not late:
                            continue
                        del running[conn]
                        try:
                            if conn not in ready:  # too late: stop it, it has no result
                                raise EOFError
                            result = conn.recv()
                        except (EOFError, OSError):  # the worker died, or was stopped
                            if proc.is_alive():
                                proc.kill()
                            proc.join()
                            yield i, crashed(jobs[i], proc, now - began, late)
                            conn.close()
                            if queue:
                                start()
                            continue
                        yield i, result
                        if queue:
                            assign(conn, proc)
                        else:
                            with contextlib.suppress(OSError):  # it may have died since
                                conn.send(None)
                            conn.close()
                            proc.join()
            finally:  # interrupted (Ctrl-C, SIGTERM): stop the workers, remove what they left
                for proc, _, i, _ in running.values():
                    proc.kill()
                    proc.join()
                    remove_leftovers(jobs[i], proc.pid)


def _worker_context() -> Any:
    """How to start workers: ``fork`` (a few milliseconds) from a process with one thread
    that has not loaded pxr (the command line), else ``forkserver`` (workers fork from a
    clean server process, never from a caller that may hold threads or an open stage)."""
    if threading.active_count() == 1 and "pxr" not in sys.modules:
        return mp.get_context("fork")
    context = mp.get_context("forkserver")
    # the server imports what a worker runs (this module, and through it the job) once
    context.set_forkserver_preload([__name__])
    return context


def _serve(
    conn: Any,
    scratch: str,
    threads: int = 1,
    batch: int | None = None,
    inherited: Sequence[Any] = (),
) -> None:
    """A worker: run each job received, send its result back, until told to stop.

    It does not outlive its batch (:func:`_die_with_parent`: ``batch`` is the process
    that forked it, if it was forked), and never commits an output for a batch that is gone
    (:func:`_refuse_if_orphaned`); ``inherited`` are the connections of the batch's own
    process that a forked worker holds copies of, closed first.

    Its jobs may compute with up to ``threads`` threads (:mod:`retime._cores`): the
    worker's share of the cores, so that the workers of a batch never ask for more
    threads between them than there are cores. From its first glTF file on, its allocator
    keeps the temporaries numpy frees instead of re-faulting them (:mod:`retime._memory`);
    not for USD alone, whose allocations are pxr's (it cost a USD stage 2 to 4 %, in more
    page faults).

    What a job read and planned stays alive until the next job comes
    (:func:`retime.batch.job.keep_last`), and the worker exits (``os._exit``, as
    multiprocessing ends every child) without freeing the last file's.

    Each job runs under its own memory limit (``RLIMIT_AS``, the soft limit only, so it
    may be lifted again, as it is once the job is done and before its result is sent): a
    file that makes a library allocate without bound then fails that library's allocation
    in this worker, instead of exhausting the machine.
    """
    for other in inherited:
        other.close()
    _die_with_parent(batch)
    _atomic.before_commit = functools.partial(_refuse_if_orphaned, conn)
    os.environ["TMPDIR"] = tempfile.tempdir = scratch  # scratch files die with the batch
    # Ctrl-C reaches the whole process group: the batch's own process stops the workers
    # and cleans up after them, so a worker neither stops on its own nor prints a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    cores.set_threads(threads)
    kept = False
    keep_last()  # the last file's stage is never freed: the worker exits without it
    while (message := conn.recv()) is not None:
        release_last()  # the file before this one, before this one's limit and reading
        job, debug = message
        if not kept and Path(job.src).suffix.lower() in FORMATS["glTF"].suffixes:
            kept = keep_freed_memory() or True  # once: it is the process's setting
        before = limit_memory(job.limits)
        result = run_guarded(job, debug)
        # Its output may be committed: sending its result must not fail on the job's limit.
        resource.setrlimit(resource.RLIMIT_AS, before)
        conn.send(result)


#: prctl(2)'s option that names the signal a process gets when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


def _die_with_parent(batch: int | None) -> None:
    """Have the kernel kill this worker (SIGKILL) as soon as the process that started it
    dies, on Linux (``prctl(PR_SET_PDEATHSIG)``): a batch killed by SIGKILL cannot stop its
    workers itself, and one left running would hold the batch's stdout and stderr (a
    ``retime ... | tee log`` that never ends) and its memory. ``batch`` is the process
    expected as the parent: if it already died before the signal was asked for, the worker
    stops at once. Elsewhere :func:`_refuse_if_orphaned` and the closed connection stop it.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            prctl = ctypes.CDLL(None, use_errno=True).prctl
            prctl(_PR_SET_PDEATHSIG, ctypes.c_ulong(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # not glibc or musl: no prctl to call
            pass
    if batch is not None and os.getppid() != batch:
        os._exit(1)


def _refuse_if_orphaned(conn: Any) -> None:
    """Stop this worker, before it commits an output, if its batch is gone.

    The batch sends nothing while a job runs, so a connection with something to read is
    one whose other end was closed: the batch died (or was killed) after it handed out the
    job. ``SystemExit`` passes the job's guard, so the writers' ``finally`` blocks remove
    their temporaries on the way out and no output appears after the batch has ended.
    """
    if conn.poll():
        raise SystemExit(1)
