"""Batches: input discovery, one job per file, executors, results in input order.

A :class:`Job` is everything one file needs (the operation, its options, the format write
options, the limits, the input and output paths) and :meth:`Job.run` is the whole work on
that file: read, plan, write. It is plain data, so any executor can run it: in this process
(:class:`InProcess`) or in worker processes (:class:`ProcessPool`). :func:`run` hands the
jobs to an executor and returns their results in input order whatever finishes first; a bad
file never stops the batch, its :class:`~retime.results.FileResult` carries the error line.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from .errors import RetimeError, UsageError, opt
from .formats import SUFFIXES, format_for, format_name, read
from .operations import operation
from .options import Limits
from .results import BatchResult, FileResult, TrackReport


@dataclass(frozen=True)
class Job:
    """One file's work: ``operation`` on ``src`` under the given options, written to ``dst``.

    ``dst`` is ``None`` to write nothing (``inspect``); ``dry_run`` plans without writing.
    ``outputs`` maps a format's name (:data:`retime.formats.FORMATS`) to its write options.
    """

    operation: str
    src: Path
    dst: Path | None
    options: Any
    outputs: Mapping[str, Any] = field(default_factory=dict)
    limits: Limits = field(default_factory=Limits)
    dry_run: bool = False

    def run(self) -> FileResult:
        """Read ``src``, plan the operation, write ``dst``; raises :class:`RetimeError`."""
        start = time.perf_counter()
        family = format_name(self.src)
        if self.dst is not None and format_name(self.dst) != family:
            fmt = format_for(self.src)  # refused before any reading
            raise RetimeError(
                f"cannot write {fmt.NAME} as {self.dst.suffix}: choose one of "
                + " ".join(fmt.SUFFIXES),
                file=self.dst,
            )
        fmt, asset = read(self.src, self.limits)
        plan = operation(self.operation).plan(asset.tracks, self.options)
        if self.dst is not None and not self.dry_run:
            fmt.write(asset, plan.changed, self.dst, self.outputs.get(fmt.NAME))
        reports = TrackReport.of_tracks(asset.tracks, plan.reasons)
        output = None if self.dst is None else str(self.dst)
        return FileResult(
            str(self.src), output, reports, time.perf_counter() - start, dry_run=self.dry_run
        )


def run_guarded(job: Job, debug: bool = False) -> FileResult:
    """:meth:`Job.run`, with any error made part of the result instead of raised."""
    start = time.perf_counter()
    try:
        return job.run()
    except Exception as exc:  # RetimeError, or a bug or an unforeseen file: keep going
        if debug:
            import traceback

            traceback.print_exc()
        if isinstance(exc, RetimeError):
            message = exc.in_file(job.src).render(opt)
        else:
            message = f"{job.src}: unexpected {type(exc).__name__}: {exc}"
    output = None if job.dst is None else str(job.dst)
    return FileResult(str(job.src), output, [], time.perf_counter() - start, message, job.dry_run)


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
class ProcessPool:
    """Jobs in ``workers`` processes at once (:class:`concurrent.futures.ProcessPoolExecutor`)."""

    workers: int

    def map(self, jobs: Sequence[Job], debug: bool) -> Iterator[tuple[int, FileResult]]:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(self.workers) as pool:
            futures = {pool.submit(run_guarded, job, debug): i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                i = futures[future]
                try:
                    yield i, future.result()
                except Exception as exc:  # the worker died (e.g. a crash inside pxr)
                    job = jobs[i]
                    message = f"{job.src}: worker process failed: {type(exc).__name__}: {exc}"
                    dst = None if job.dst is None else str(job.dst)
                    yield i, FileResult(str(job.src), dst, [], 0.0, message, job.dry_run)


def executor_for(jobs: int | None, count: int) -> Executor:
    """The executor for ``jobs`` parallel files (default: the number of cores) and ``count``
    files: in this process when only one would run at a time."""
    workers = max(1, min(jobs or os.cpu_count() or 1, count))
    return InProcess() if workers == 1 else ProcessPool(workers)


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
