"""The Python API: every operation on one file (:func:`run_file`) and on many
(:func:`run_files`), and a named pair of functions per operation for documentation and
type hints (``smooth_file``, ``smooth_files``, ...).

Each function builds :class:`retime.batch.Job` objects and runs them: the single-file
functions raise :class:`retime.errors.RetimeError` on a bad file, the batch functions
(``*_files``) return a :class:`retime.results.BatchResult` in which a bad file is an error
result. Keyword options are the fields of the operation's options (:mod:`retime.options`),
of the formats' write options (``usd_output``, ``samples_per_frame``, ``override``) and of
:class:`retime.options.Limits`; the command line is a thin layer over these functions.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import batch
from ._lazy import module
from .batch import Job, find_inputs
from .batch.discovery import check_resumable, up_to_date
from .errors import RetimeError, UsageError, opt
from .formats import FORMATS
from .operations import INSPECTED, forecast, operation_options
from .operations import operation as operation_module
from .options import EvenOptions, Limits, ReduceOptions, SmoothOptions, build, specs, split
from .results import BatchResult, FileResult, TrackReport

# Only a batch on a Dask cluster needs it (and its asyncio, a sixth of the start-up).
cluster = module("retime.cluster")

if TYPE_CHECKING:
    from distributed import Client


__all__ = [
    "BatchResult",
    "FileResult",
    "TrackReport",
    "even_file",
    "even_files",
    "find_inputs",
    "inspect_file",
    "inspect_files",
    "reduce_file",
    "reduce_files",
    "run_file",
    "run_files",
    "smooth_file",
    "smooth_files",
]


def _jobs(
    operation: str,
    pairs: Sequence[tuple[Any, Any]],
    options: Any,
    kwargs: Mapping[str, Any],
    dry_run: bool = False,
) -> list[Job]:
    """A job per ``(src, dst)`` pair, with the operation's options, per-format write options
    and limits taken from ``kwargs`` (or ``options`` for the operation's own)."""
    cls = operation_options(operation)
    outputs = {name: entry.output_options() for name, entry in FORMATS.items()}
    written = [c for c in outputs.values() if c is not None]
    own, limits, *per_format = split(kwargs, cls, Limits, *written)
    if options is not None and own:
        raise TypeError("pass either options= or keyword options, not both")
    opts = options if options is not None else build(cls, own)
    fixed = operation_module(operation).FIXED_OUTPUT
    for given, cls in zip(per_format, written, strict=True):
        for name, value in fixed.items():
            if name in specs(cls) and given.setdefault(name, value) != value:
                raise UsageError(f"{operation} writes {opt(name)} {value}", option=name)
    made = dict(zip(written, per_format, strict=True))
    outs = {n: build(c, made[c]) for n, c in outputs.items() if c is not None}
    lim = build(Limits, limits)
    return [
        Job(operation, Path(src), None if dst is None else Path(dst), opts, outs, lim, dry_run)
        for src, dst in pairs
    ]


def inspect_file(
    src: str | os.PathLike[str], *, options: SmoothOptions | None = None, **kwargs: Any
) -> FileResult:
    """Report every animated track of ``src``, whether ``smooth`` would change it, what each
    other operation (with its default options) would do to it (:attr:`TrackReport.forecasts`
    by operation: what ``reduce`` would keep of it, what ``even`` would make of its speed),
    and how each cubic track's authored tangents compare with the rule's
    (:attr:`TrackReport.tangents`)."""
    job = _jobs(INSPECTED, [(src, None)], options, kwargs)[0]
    return _inspecting(job).run()


def _inspecting(job: Job) -> Job:
    """``job`` with what ``inspect`` adds to the verdicts of ``smooth``: the forecast of
    every other operation (:func:`retime.operations.forecast`), with its default options."""
    forecasts = tuple((name, operation_options(name)()) for name in forecast())
    return replace(job, forecasts=forecasts, compare_tangents=True)


def run_file(
    operation: str,
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    options: Any | None = None,
    dry_run: bool = False,
    **kwargs: Any,
) -> FileResult:
    """Operation ``operation`` (a name of :data:`retime.operations.OPERATIONS`) on ``src``,
    the result written to ``dst``.

    Keyword options are the fields of the operation's options dataclass (or give
    ``options``, one of them), of the formats' write options and of :class:`Limits`. The
    output format follows ``dst``'s suffix within the input's family (glTF or USD). ``dst``
    may equal ``src``: it is replaced atomically. With ``dry_run`` nothing is written.
    Raises :class:`RetimeError` on bad input.
    """
    return _jobs(operation, [(src, dst)], options, kwargs, dry_run)[0].run()


def run_files(
    operation: str,
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
    skip_existing: bool = False,
    jobs: int | None = None,
    client: Client | None = None,
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    dry_run: bool = False,
    options: Any | None = None,
    progress: batch.Progress | None = None,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
    **kwargs: Any,
) -> BatchResult:
    """Operation ``operation`` on many files or folders (see :func:`find_inputs`), ``jobs``
    files at a time (:func:`run_file` for the options).

    With ``skip_existing`` an input whose output exists and is newer than it is left out
    (:attr:`BatchResult.up_to_date` counts them), so that a stopped batch resumes where it
    was; a batch with every output up to date does nothing and is no error.

    A bad file never stops the batch: its :class:`FileResult` carries the error line, and a
    crash in native code fails only that file (each file runs in a worker process).
    Results come back in input order whatever finishes first; ``progress`` and ``on_result``
    hear of each file as it finishes. ``jobs`` defaults to the number of CPU cores. Finding
    no file to work on is a :class:`RetimeError`.

    On a Dask cluster instead (the ``cluster`` extra), each file is a task: ``client`` is a
    ``distributed.Client`` of yours, ``scheduler`` a scheduler's address (or ``"local:N"``
    for N worker processes started here) and ``scheduler_file`` the file a scheduler wrote
    its address to (see :mod:`retime.cluster`). The workers must see the inputs and
    outputs at the same paths; the results are those of a local batch.
    """
    check_resumable(in_place, skip_existing)
    pairs = find_inputs(inputs, output, in_place=in_place)
    # the folders are walked once: what is up to date is left out of what was found
    todo = [p for p in pairs if not up_to_date(*p)] if skip_existing else pairs
    if skip_existing and pairs and not todo:
        return BatchResult([], up_to_date=len(pairs))
    work = _jobs(operation, todo, options, kwargs, dry_run)
    where = dict(jobs=jobs, client=client, scheduler=scheduler, scheduler_file=scheduler_file)
    done = _run(inputs, work, where, progress, on_result, debug)
    return replace(done, up_to_date=len(pairs) - len(todo))


def inspect_files(
    inputs: Sequence[str | os.PathLike[str]],
    *,
    options: SmoothOptions | None = None,
    debug: bool = False,
    **kwargs: Any,
) -> BatchResult:
    """:func:`inspect_file` for many files or folders, one at a time in a worker process (a
    crash fails only its file); a bad file is an error result."""
    pairs = [(f, None) for f in batch.find_files(inputs)]
    jobs = [_inspecting(j) for j in _jobs(INSPECTED, pairs, options, kwargs)]
    return batch.run(jobs, jobs_at_once=1, debug=debug)


def smooth_file(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    options: SmoothOptions | None = None,
    dry_run: bool = False,
    **kwargs: Any,
) -> FileResult:
    """Smooth the animation of ``src`` and write the result to ``dst`` (:func:`run_file`).

    Keyword options are the fields of :class:`SmoothOptions` (``method``, ``ends``,
    ``continuity``, ``paths``, ...), of the formats' write options and of :class:`Limits`.
    """
    return run_file("smooth", src, dst, options=options, dry_run=dry_run, **kwargs)


def smooth_files(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
    jobs: int | None = None,
    client: Client | None = None,
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    dry_run: bool = False,
    options: SmoothOptions | None = None,
    progress: batch.Progress | None = None,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
    **kwargs: Any,
) -> BatchResult:
    """Smooth many files or folders, ``jobs`` files at a time, here or on a Dask cluster
    (:func:`run_files`)."""
    return run_files(
        "smooth",
        inputs,
        output,
        in_place=in_place,
        jobs=jobs,
        client=client,
        scheduler=scheduler,
        scheduler_file=scheduler_file,
        dry_run=dry_run,
        options=options,
        progress=progress,
        on_result=on_result,
        debug=debug,
        **kwargs,
    )


def reduce_file(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    options: ReduceOptions | None = None,
    dry_run: bool = False,
    **kwargs: Any,
) -> FileResult:
    """Thin out the keys of ``src`` within a tolerance and write the result to ``dst``
    (:func:`run_file`).

    Keyword options are the fields of :class:`ReduceOptions` (``tolerance``,
    ``angle_tolerance``, ``tangents``, ``paths``, ...), ``override`` for USD and the fields of
    :class:`Limits`. USD translate ops are written as Hermite splines. Each track's
    :attr:`TrackReport.outcome` says how many keys it kept and its worst deviation.
    """
    return run_file("reduce", src, dst, options=options, dry_run=dry_run, **kwargs)


def reduce_files(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
    jobs: int | None = None,
    client: Client | None = None,
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    dry_run: bool = False,
    options: ReduceOptions | None = None,
    progress: batch.Progress | None = None,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
    **kwargs: Any,
) -> BatchResult:
    """:func:`reduce_file` for many files or folders, as :func:`run_files` runs them
    (here or on a Dask cluster)."""
    return run_files(
        "reduce",
        inputs,
        output,
        in_place=in_place,
        jobs=jobs,
        client=client,
        scheduler=scheduler,
        scheduler_file=scheduler_file,
        dry_run=dry_run,
        options=options,
        progress=progress,
        on_result=on_result,
        debug=debug,
        **kwargs,
    )


def even_file(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    options: EvenOptions | None = None,
    dry_run: bool = False,
    **kwargs: Any,
) -> FileResult:
    """Retime the translation keys of ``src`` for an even speed and write the result to ``dst``
    (:func:`run_file`).

    Every other channel of an evened node (USD: the other xform ops of its prim) is moved by
    the same time warp. Keyword options are the fields of :class:`EvenOptions` (``method``,
    ``warp``, ``lead``, ``hold``, ``snap_frames``, ...), of the formats' write options and of
    :class:`Limits`. Each evened track's :attr:`TrackReport.outcome` holds its speed CV
    before and after, its sharpest key turn and, where it cannot be even, why (``limit``).
    """
    return run_file("even", src, dst, options=options, dry_run=dry_run, **kwargs)


def even_files(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
    jobs: int | None = None,
    client: Client | None = None,
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    dry_run: bool = False,
    options: EvenOptions | None = None,
    progress: batch.Progress | None = None,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
    **kwargs: Any,
) -> BatchResult:
    """:func:`even_file` for many files or folders, as :func:`run_files` runs them
    (here or on a Dask cluster)."""
    return run_files(
        "even",
        inputs,
        output,
        in_place=in_place,
        jobs=jobs,
        client=client,
        scheduler=scheduler,
        scheduler_file=scheduler_file,
        dry_run=dry_run,
        options=options,
        progress=progress,
        on_result=on_result,
        debug=debug,
        **kwargs,
    )


def _run(
    inputs: Sequence[str | os.PathLike[str]],
    work: Sequence[Job],
    where: Mapping[str, Any],
    progress: batch.Progress | None,
    on_result: Callable[[FileResult], None] | None,
    debug: bool,
) -> BatchResult:
    """The batch form of every operation: run its jobs where ``where`` says, ``jobs`` at
    once here, or on the Dask cluster of ``client``, ``scheduler`` or ``scheduler_file`` (at
    most one of the four is given). Finding no file to work on is a :class:`RetimeError`."""
    given = [name for name, value in where.items() if value is not None]
    if len(given) > 1:
        raise UsageError(f"give either {opt(given[0])} or {opt(given[1])}", option=given[1])
    if not work:
        raise RetimeError("no glTF or USD files found in " + " ".join(map(str, inputs)))
    if given in ([], ["jobs"]):
        return batch.run(
            work, jobs_at_once=where["jobs"], progress=progress, on_result=on_result, debug=debug
        )
    connection = (
        contextlib.nullcontext(where["client"])  # the caller's: left open
        if where["client"] is not None
        else cluster.connect(where["scheduler"], where["scheduler_file"], debug=debug)
    )
    with connection as client:
        executor = cluster.Cluster(client)
        return batch.run(
            work, executor=executor, progress=progress, on_result=on_result, debug=debug
        )
