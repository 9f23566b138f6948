"""One file's function run as a batch runs a file: in a worker process, under its limits.

``report`` and ``view`` read a file and compute with pxr and numpy as the batch commands
do, so a hostile file can crash, hang or exhaust them alike. :func:`isolated` runs such a
function (the report model of a file) in an :class:`~retime.batch.executors.Isolated`
worker under the file's memory and time limits, with library warnings kept off stderr, and
returns what it returned: a crash, a limit or an error is one :class:`RetimeError` naming
the file, and the caller's process never loads pxr.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._gc import collection_paused
from ..errors import RetimeError
from ..options import Limits
from ..results import FileResult
from .executors import Isolated


@dataclass(frozen=True)
class Call:
    """``function(src, limits=limits, **kwargs)`` as a job of an executor: it writes no
    output of its own (``dst`` is ``None``), so a worker that dies leaves nothing to remove.
    ``function`` must be importable by name (a module's function), to reach the worker."""

    function: Callable[..., Any]
    src: Path
    limits: Limits = field(default_factory=Limits)
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    dst: None = None
    dry_run: bool = False

    def run(self) -> Any:
        with collection_paused():
            return self.function(self.src, limits=self.limits, **self.kwargs)


def isolated(
    function: Callable[..., Any],
    src: str | os.PathLike[str],
    limits: Limits | None = None,
    *,
    debug: bool = False,
    **kwargs: Any,
) -> Any:
    """What ``function(src, limits=limits, **kwargs)`` returns, computed in a worker process
    under ``limits``; raises :class:`RetimeError` with the file's one error line if it
    raised, crashed, or passed a limit (its line as the batch commands give it)."""
    job = Call(function, Path(src), limits or Limits(), dict(kwargs))
    ((_, result),) = Isolated(1).map([job], debug)  # type: ignore[list-item]
    if isinstance(result, FileResult) and result.failure is not None:
        raise RetimeError(result.failure)
    return result


class TrackBar:
    """A progress bar of one file's tracks (tqdm, on stderr), for a function run by
    :func:`isolated` that reports ``(tracks done, tracks)``: it is drawn by the worker that
    does the work, on the stderr it shares with the command line. One track draws none."""

    def __init__(self) -> None:
        self._bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        if total < 2:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="track", file=sys.stderr, dynamic_ncols=True)
        self._bar.update(done - self._bar.n)
        if done >= total:
            self._bar.close()
            sys.stderr.flush()  # a worker ends without flushing its streams
