"""Batches: input discovery, one job per file, executors, results in input order.

A :class:`Job` is everything one file needs (the operation, its options, the format write
options, the limits, the input and output paths) and :meth:`Job.run` is the whole work on
that file: read, plan, write. It is plain data, so any executor can run it: in this process
(:class:`InProcess`), in worker processes (:class:`Isolated`, the default of a batch, where
a crash in native code fails only the file that caused it) or as tasks on a Dask cluster
(:class:`retime.cluster.Cluster`). :func:`run` hands the
jobs to an executor and returns their results in input order whatever finishes first; a bad
file never stops the batch, its :class:`~retime.results.FileResult` carries the error line.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import resource
import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, is_dataclass, replace
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Protocol

from . import _cores as cores
from ._atomic import leftovers
from ._gc import collection_paused
from ._lazy import module
from ._memory import keep_freed_memory
from .errors import RetimeError, UsageError, one_line, opt
from .formats import (
    FORMATS,
    SUFFIXES,
    Asset,
    Format,
    check_input,
    format_for,
    format_name,
    read,
)
from .operations import operation
from .options import Limits
from .plan import Plan
from .results import BatchResult, FileResult, Forecast, TrackReport

# The report's own metrics (numpy only, not the report extra), for inspect's tangent column.
report_tangents = module("retime.report.tangents")


@dataclass(frozen=True)
class Job:
    """One file's work: ``operation`` on ``src`` under the given options, written to ``dst``.

    ``dst`` is ``None`` to write nothing (``inspect``); ``dry_run`` plans without writing.
    ``outputs`` maps a format's name (:data:`retime.formats.FORMATS`) to its write options.
    ``forecasts`` are other operations and their options, only planned, whose verdicts join
    each track's report (:attr:`TrackReport.forecasts`: ``inspect`` shows what ``reduce``
    would keep). With ``compare_tangents`` each cubic track's report also compares its
    authored tangents with those of the options' rule (``inspect``).
    """

    operation: str
    src: Path
    dst: Path | None
    options: Any
    outputs: Mapping[str, Any] = field(default_factory=dict)
    limits: Limits = field(default_factory=Limits)
    dry_run: bool = False
    forecasts: tuple[tuple[str, Any], ...] = ()
    compare_tangents: bool = False

    def run(self) -> FileResult:
        """Read ``src``, plan the operation, write ``dst``; raises :class:`RetimeError`."""
        with collection_paused():
            return self._run()

    def _run(self) -> FileResult:
        start = time.perf_counter()
        check_input(self.src)
        family = format_name(self.src)
        if self.dst is not None and format_name(self.dst) != family:
            fmt = format_for(self.src)  # refused before any reading
            raise RetimeError(
                f"cannot write {fmt.NAME} as {self.dst.suffix}: choose one of "
                + " ".join(fmt.SUFFIXES),
                file=self.dst,
            )
        fmt, asset = read(self.src, self.limits)
        output = self.outputs.get(fmt.NAME)
        plan = _planned(fmt, asset, self.operation, self.options, output)
        if self.dst is not None and not self.dry_run:
            fmt.write(asset, plan.changed, self.dst, output)
        reports = TrackReport.of_tracks(asset.tracks, plan.verdicts, plan.outcomes)
        if self.forecasts:
            found = [_forecast(fmt, asset, name, opts, output) for name, opts in self.forecasts]
            reports = [
                replace(r, forecasts={f.operation: f for f in fs})
                for r, *fs in zip(reports, *found, strict=True)
            ]
        if self.compare_tangents:
            reports = [
                replace(r, tangents=report_tangents.compare_tangents(t, self.options))
                for r, t in zip(reports, asset.tracks, strict=True)
            ]
        output = None if self.dst is None else str(self.dst)
        return FileResult(
            str(self.src), output, reports, time.perf_counter() - start, dry_run=self.dry_run
        )


def _planned(fmt: Format, asset: Asset, name: str, options: Any, output: Any) -> Plan:
    """The plan of operation ``name`` for ``asset`` (with the asset's units and frame length),
    less what writing with ``output`` would not change (a track baked at its own keys is
    unchanged) or cannot hold."""
    plan = operation(name).plan(
        asset.tracks, options, meters_per_unit=asset.meters_per_unit, frame=asset.frame
    )
    return plan.settled(fmt.leaves_alone(asset, plan.changed, output))


def _forecast(fmt: Format, asset: Asset, name: str, options: Any, output: Any) -> list[Forecast]:
    """Per track, what operation ``name`` would do to it under another operation's write
    options: its verdict, and what the operation measured."""
    other = _planned(fmt, asset, name, options, _fixed(name, output))
    outcomes = other.outcomes or [None] * len(asset.tracks)
    return [Forecast(name, verdict, o) for verdict, o in zip(other.verdicts, outcomes, strict=True)]


def _fixed(name: str, output: Any) -> Any:
    """``output`` with the write options that operation ``name`` always uses (``reduce``
    writes USD splines), for a forecast of it under another operation's options."""
    fixed = operation(name).FIXED_OUTPUT
    if output is None or not is_dataclass(output):
        return output
    return replace(output, **{k: v for k, v in fixed.items() if hasattr(output, k)})


def run_guarded(job: Job, debug: bool = False) -> FileResult:
    """:meth:`Job.run`, with any error made part of the result instead of raised."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # A batch reports each file in one line: library warnings (numpy's floating
            # point notes, zipfile's) are not errors, and stay out of stderr unless debugging.
            warnings.simplefilter("default" if debug else "ignore")
            return job.run()
    except Exception as exc:  # RetimeError, or a bug or an unforeseen file: keep going
        if debug:
            traceback.print_exc()
        if isinstance(exc, RetimeError):
            message = exc.in_file(job.src).render(opt)
        elif isinstance(exc, MemoryError):
            message = f"{job.src}: needs more memory than allowed ({opt('max_memory')})"
        else:
            message = one_line(f"{job.src}: unexpected {type(exc).__name__}: {exc}")
    return failure(job, message, time.perf_counter() - start)


def failure(job: Job, message: str, seconds: float = 0.0) -> FileResult:
    """The result of ``job`` failing with the error line ``message``."""
    output = None if job.dst is None else str(job.dst)
    return FileResult(str(job.src), output, [], seconds, message, job.dry_run)


# ----------------------------------------------------------------------------- discovery


def _files_in(folder: Path, skip_below: Path | None = None) -> list[Path]:
    """The files retime reads in ``folder`` and below, sorted, without temporaries of ours
    or anything inside ``skip_below`` (an output folder inside the input folder)."""
    return sorted(
        p
        for p in folder.rglob("*")
        if p.suffix.lower() in SUFFIXES
        and p.is_file()
        and ".retime-tmp" not in p.name
        and not (skip_below is not None and skip_below.resolve() in p.resolve().parents)
    )


def find_files(inputs: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Every input file: files as given, folders searched recursively for what retime reads."""
    files: list[Path] = []
    for item in inputs:
        path = Path(item)
        files.extend(_files_in(path) if path.is_dir() else [path])
    return files


def _same_file(src: Path, dst: Path) -> bool:
    """Whether ``dst`` is ``src``: the same path, a symlink to it, or a hard link (same inode)."""
    if dst.resolve() == src.resolve():
        return True
    try:
        return os.path.samefile(src, dst)
    except OSError:  # dst does not exist yet (or src is gone: the job will say so)
        return False


def find_inputs(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
) -> list[tuple[Path, Path]]:
    """Pair every input file with its output path.

    Folders are searched recursively for the suffixes retime reads. With ``in_place`` each
    file is its own output. Otherwise a single file input goes to ``output`` as named (unless
    ``output`` is an existing folder), and several inputs go into the folder ``output``: a
    file as ``output/NAME``, a folder's files at their paths relative to that folder.
    Without ``in_place`` an output that is its input (by path, symlink or hard link) is a
    :class:`UsageError`.
    """
    if in_place == (output is not None):
        raise UsageError(f"give either {opt('output')} or {opt('in_place')}", option="in_place")
    out = None if output is None else Path(output)
    pairs: list[tuple[Path, Path]] = []
    single = len(inputs) == 1 and not Path(inputs[0]).is_dir()
    if out is not None and not single and out.exists() and not out.is_dir():
        raise UsageError(f"{out} is a file; several inputs need an output folder")
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            for p in _files_in(path, skip_below=out):
                pairs.append((p, p if out is None else out / p.relative_to(path)))
        elif out is None:
            pairs.append((path, path))
        elif single and not out.is_dir():
            pairs.append((path, out))
        else:
            pairs.append((path, out / path.name))
    seen: dict[Path, Path] = {}
    for src, dst in pairs:
        if not in_place and _same_file(src, dst):
            # Replacing the input is what --in-place asks for; reached by -o (the same path,
            # a symlink or a hard link to it) it is a mistake that would lose the input.
            raise UsageError(
                f"is the input {src}; use {opt('in_place')} to replace it",
                option="output",
                file=dst,
            )
        key = dst.resolve()
        if key in seen and seen[key] != src:
            raise UsageError(f"{seen[key]} and {src} would both be written to {dst}")
        seen[key] = src
    return pairs


# ----------------------------------------------------------------------------- executors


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
                proc = context.Process(target=_serve, args=(child, scratch, threads), daemon=True)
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
                            yield i, _crashed(jobs[i], proc, now - began, late)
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
    context.set_forkserver_preload(["retime.batch"])
    return context


def _serve(conn: Any, scratch: str, threads: int = 1) -> None:
    """A worker: run each job received, send its result back, until told to stop.

    Its jobs may compute with up to ``threads`` threads (:mod:`retime._cores`): the
    worker's share of the cores, so that the workers of a batch never ask for more
    threads between them than there are cores. From its first glTF file on, its allocator
    keeps the temporaries numpy frees instead of re-faulting them (:mod:`retime._memory`);
    not for USD alone, whose allocations are pxr's (it cost a USD stage 2 to 4 %, in more
    page faults).

    Each job runs under its own memory limit (``RLIMIT_AS``, the soft limit only, so the
    next job may raise it again): a file that makes a library allocate without bound then
    fails that library's allocation in this worker, instead of exhausting the machine.
    """
    os.environ["TMPDIR"] = tempfile.tempdir = scratch  # scratch files die with the batch
    # Ctrl-C reaches the whole process group: the batch's own process stops the workers
    # and cleans up after them, so a worker neither stops on its own nor prints a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    cores.set_threads(threads)
    kept = False
    while (message := conn.recv()) is not None:
        job, debug = message
        if not kept and Path(job.src).suffix.lower() in FORMATS["glTF"].suffixes:
            kept = keep_freed_memory() or True  # once: it is the process's setting
        limit_memory(job.limits)
        conn.send(run_guarded(job, debug))


def limit_memory(limits: Limits) -> tuple[int, int]:
    """Bound this process's address space to ``limits.max_memory`` (the soft limit only, so
    it may be raised again); returns the ``(soft, hard)`` limits it had before."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = limits.max_memory * 2**20
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    return soft, hard


def remove_leftovers(job: Job, pid: int) -> None:
    """Remove the temporaries that process ``pid`` left beside ``job``'s output."""
    if job.dst is not None:
        for leftover in leftovers(job.dst.parent, pid):
            with contextlib.suppress(OSError):
                leftover.unlink()


def ended(job: Job, code: int | None, late: bool) -> str:
    """What became of ``job`` when the process running it ended with exit code ``code``
    (negative: the signal that killed it), or was stopped at its time limit (``late``)."""
    if late:
        return f"stopped after {job.limits.max_seconds} s ({opt('max_seconds')}); nothing written"
    if code is not None and code < 0:
        try:
            cause = f"signal {-code}, {signal.Signals(-code).name}"
        except ValueError:
            cause = f"signal {-code}"
    else:
        cause = f"exit code {code}"
    library = "the USD library (pxr)" if format_name(job.src) == "USD" else "native code"
    return (
        f"{library} crashed while retime worked on it ({cause}; a crash on running out of "
        f"memory is bounded by {opt('max_memory')}); nothing written"
    )


def _crashed(job: Job, proc: Any, seconds: float, late: bool) -> FileResult:
    """The result of a job whose worker died or was stopped for taking too long, after
    removing what the worker left beside the output."""
    remove_leftovers(job, proc.pid)
    return failure(job, f"{job.src}: {ended(job, proc.exitcode, late)}", seconds)


def executor_for(jobs: int | None, count: int) -> Executor:
    """The executor for ``count`` files, ``jobs`` at once (default: the number of cores):
    :class:`Isolated` workers, so that no file can take the batch down with it."""
    return Isolated(max(1, min(jobs or os.cpu_count() or 1, count)))


class Progress(Protocol):
    """What a batch tells as it goes (the command line's progress bar)."""

    def start(self, total: int) -> None: ...

    def advance(self, result: FileResult) -> None: ...


def run(
    jobs: Sequence[Job],
    *,
    executor: Executor | None = None,
    jobs_at_once: int | None = None,
    progress: Progress | None = None,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
) -> BatchResult:
    """Run ``jobs`` and return their results in input order.

    ``executor`` defaults to :func:`executor_for` ``jobs_at_once``. ``progress`` hears the
    total, then each result as it finishes; so does ``on_result``.
    """
    start = time.perf_counter()
    executor = executor or executor_for(jobs_at_once, len(jobs))
    if progress is not None:
        progress.start(len(jobs))
    results: list[FileResult | None] = [None] * len(jobs)
    for i, result in executor.map(jobs, debug):
        results[i] = result
        if progress is not None:
            progress.advance(result)
        if on_result is not None:
            on_result(result)
    return BatchResult(results, time.perf_counter() - start)  # type: ignore[arg-type]
