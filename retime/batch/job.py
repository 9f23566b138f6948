"""One file's work: a :class:`Job` (plain data, so any executor can run it) and its guard.

:meth:`Job.run` is the whole work on one file: read, plan, decide the verdict, write.
:func:`run_guarded` runs it with any error made part of the result, as every executor does,
and :func:`failure` is the result of a file that failed with one error line.
"""

from __future__ import annotations

import time
import traceback
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, is_dataclass, replace
from pathlib import Path
from typing import Any

from .. import linear_output
from .._gc import collection_paused
from .._lazy import module
from ..errors import RetimeError, UsageError, one_line, opt
from ..formats import Asset, Format, check_input, format_for, format_name, read
from ..operations import operation
from ..options import Limits, Tolerances
from ..plan import Plan
from ..results import FileResult, Forecast, TrackReport

# The tangent comparison of a track's report: inspect's tangent column.
report_tangents = module("retime.measures.tangents")
loops = module("retime.measures.loops")


#: What the last job read and planned, while :func:`keep_last` is on (a worker's setting).
_last: list[Any] = []
_keeping = False


def keep_last() -> None:
    """From now on, keep the asset and plan of the last :meth:`Job.run` alive after it
    returns, until :func:`release_last`: a worker process releases them before its next
    job (so that no file's memory is held while another is worked on, and no file is read
    from a layer pxr still holds), and exits (``os._exit``) without ever freeing the last
    one. Freeing a stage of 10,000 prims and its tracks is about 0.05 s, a file's whole
    cost in a one-file batch."""
    global _keeping
    _keeping = True


def release_last() -> None:
    """Free what :func:`keep_last` kept of the last job."""
    _last.clear()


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
        plan, output = _planned(fmt, asset, self.operation, self.options, output)
        # The verdict first, the write last: whatever may fail (these reports allocate as
        # the write does) fails before the output is committed, never after it.
        reports = TrackReport.of_tracks(asset.tracks, plan.verdicts, plan.outcomes)
        if self.forecasts:
            found = [_forecast(fmt, asset, name, opts, output) for name, opts in self.forecasts]
            reports = [
                replace(r, forecasts={f.operation: f for f in fs})
                for r, *fs in zip(reports, *found, strict=True)
            ]
        if self.compare_tangents:
            mode = getattr(self.options, "loop", "auto")
            looping, seams = loops.loop_seams(
                asset.tracks, mode, Tolerances(), asset.meters_per_unit
            )
            reports = [
                replace(
                    r,
                    # the rule's curve as smooth writes it: a loop's across its seam
                    tangents=report_tangents.compare_tangents(
                        t, self.options, cyclic=lo, closing=seam
                    ),
                    loop=lo,
                )
                for r, t, lo, seam in zip(reports, asset.tracks, looping, seams, strict=True)
            ]
        if self.dst is not None and not self.dry_run:
            fmt.write(asset, plan, self.dst, output)
        if _keeping:
            _last[:] = [asset, plan]
        output = None if self.dst is None else str(self.dst)
        return FileResult(
            str(self.src), output, reports, time.perf_counter() - start, dry_run=self.dry_run
        )


def _planned(fmt: Format, asset: Asset, name: str, options: Any, output: Any) -> tuple[Plan, Any]:
    """The plan of operation ``name`` for ``asset`` (with the asset's units and frame length;
    as LINEAR keys where ``output`` asks for them: :mod:`retime.linear_output`), less what
    writing with ``output`` would not change (a track baked at its own keys is unchanged) or
    cannot hold; and the write options to write it with."""
    plan, output = linear_output.plan(asset, name, options, output)
    return plan.settled(fmt.leaves_alone(asset, plan, output)), output


def _forecast(fmt: Format, asset: Asset, name: str, options: Any, output: Any) -> list[Forecast]:
    """Per track, what operation ``name`` would do to it under another operation's write
    options: its verdict, and what the operation measured."""
    other, _ = _planned(fmt, asset, name, options, _fixed(name, output))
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
        usage = isinstance(exc, UsageError)
        if isinstance(exc, RetimeError):
            message = exc.in_file(job.src).render(opt)
        elif isinstance(exc, MemoryError) or _unmapped(exc):
            message = f"{job.src}: needs more memory than allowed ({opt('max_memory')})"
        else:
            message = one_line(f"{job.src}: unexpected {type(exc).__name__}: {exc}")
    result = failure(job, message, time.perf_counter() - start)
    result.usage_error = usage
    return result


def _unmapped(exc: Exception) -> bool:
    """Whether ``exc`` is a module that could not be loaded for want of address space: the
    dynamic loader's words when mapping a shared library fails (ENOMEM under the job's
    memory limit), which Python raises as an ``ImportError``, not a ``MemoryError``."""
    return isinstance(exc, ImportError) and "failed to map segment" in str(exc)


def failure(job: Job, message: str, seconds: float = 0.0) -> FileResult:
    """The result of ``job`` failing with the error line ``message``."""
    output = None if job.dst is None else str(job.dst)
    return FileResult(str(job.src), output, [], seconds, message, job.dry_run)
