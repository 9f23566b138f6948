"""Batches: input discovery, one job per file, executors, results in input order.

A :class:`Job` (:mod:`.job`) is everything one file needs (the operation, its options, the
format write options, the limits, the input and output paths) and :meth:`Job.run` is the
whole work on that file: read, plan, write. It is plain data, so any executor
(:mod:`.executors`) can run it: in this process (:class:`InProcess`), in worker processes
(:class:`Isolated`, the default of a batch, where a crash in native code fails only the file
that caused it; :mod:`.limits` bounds them and words how one ended) or as tasks on a Dask
cluster (:class:`retime.cluster.Cluster`). :mod:`.discovery` finds the inputs and pairs them
with their outputs. :func:`run` hands the jobs to an executor and returns their results in
input order whatever finishes first; a bad file never stops the batch, its
:class:`~retime.results.FileResult` carries the error line.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from typing import Protocol

from ..results import BatchResult, FileResult
from .discovery import find_files, find_inputs, up_to_date
from .executors import Executor, InProcess, Isolated
from .isolate import isolated
from .job import Job, failure, run_guarded
from .limits import CRASH_SIGNALS, ended, limit_memory, remove_leftovers

__all__ = [
    "CRASH_SIGNALS",
    "BatchResult",
    "Executor",
    "FileResult",
    "InProcess",
    "Interrupted",
    "Isolated",
    "Job",
    "Progress",
    "ended",
    "executor_for",
    "failure",
    "find_files",
    "find_inputs",
    "isolated",
    "limit_memory",
    "remove_leftovers",
    "run",
    "run_guarded",
    "up_to_date",
]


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
    total, then each result as it finishes; so does ``on_result``. Interrupted (Ctrl-C),
    it raises :class:`Interrupted`, which says how many files were done.
    """
    start = time.perf_counter()
    executor = executor or executor_for(jobs_at_once, len(jobs))
    if progress is not None:
        progress.start(len(jobs))
    results: list[FileResult | None] = [None] * len(jobs)
    try:
        for i, result in executor.map(jobs, debug):
            results[i] = result
            if progress is not None:
                progress.advance(result)
            if on_result is not None:
                on_result(result)
    except KeyboardInterrupt:
        finished = [r for r in results if r is not None]
        raise Interrupted(finished, len(jobs)) from None
    return BatchResult(results, time.perf_counter() - start)  # type: ignore[arg-type]


class Interrupted(KeyboardInterrupt):
    """A batch stopped by Ctrl-C: ``results`` are those of the files it had finished, in
    input order, of ``total`` files (every output is written whole, or not at all)."""

    def __init__(self, results: Sequence[FileResult], total: int) -> None:
        super().__init__(results, total)
        self.results = list(results)
        self.total = total

    def __str__(self) -> str:
        failed = sum(r.failure is not None for r in self.results)
        text = f"{len(self.results)} of {self.total} files done"
        return text + (f", {failed} of them failed" if failed else "")
