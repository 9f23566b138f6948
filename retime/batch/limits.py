"""A worker's limits, and what became of a file whose worker died or was stopped.

A file runs under a memory limit (``RLIMIT_AS``, set in the worker running it) and a time
limit (the executor stops the worker at the deadline). A worker that ends without a result
fails that file with one line saying how it ended, after what it left beside the output is
removed.
"""

from __future__ import annotations

import contextlib
import resource
import signal
from typing import Any

from .._atomic import leftovers
from ..errors import opt
from ..formats import format_name
from ..options import Limits
from ..results import FileResult
from .job import Job, failure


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


#: The signals a process gets from its own fault (a bad memory access, an abort, an illegal
#: instruction): a worker ended by one of them crashed in the library working on its file.
#: Any other (SIGKILL, SIGTERM) came from outside, and says nothing about the file.
CRASH_SIGNALS = frozenset({"SIGSEGV", "SIGBUS", "SIGABRT", "SIGILL", "SIGFPE", "SIGSYS", "SIGTRAP"})


def ended(job: Job, code: int | None, late: bool) -> str:
    """What became of ``job`` when the process running it ended with exit code ``code``
    (negative: the signal that killed it), or was stopped at its time limit (``late``)."""
    if late:
        return f"stopped after {job.limits.max_seconds} s ({opt('max_seconds')}); nothing written"
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = None
        if name not in CRASH_SIGNALS:  # sent by another process or the system: say only that
            known = f"signal {-code}" + ("" if name is None else f" ({name})")
            return f"the worker was killed by {known}; nothing written"
        cause = f"signal {-code}, {name}"
    else:
        cause = f"exit code {code}"
    library = "the USD library (pxr)" if format_name(job.src) == "USD" else "native code"
    return (
        f"{library} crashed while retime worked on it ({cause}; a crash on running out of "
        f"memory is bounded by {opt('max_memory')}); nothing written"
    )


def crashed(job: Job, proc: Any, seconds: float, late: bool) -> FileResult:
    """The result of a job whose worker died or was stopped for taking too long, after
    removing what the worker left beside the output."""
    remove_leftovers(job, proc.pid)
    return failure(job, f"{job.src}: {ended(job, proc.exitcode, late)}", seconds)
