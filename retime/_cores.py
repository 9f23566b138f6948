"""How many threads one job may compute with: its share of the cores, set by the batch.

A batch runs its files in worker processes, ``-j N`` of them at once; a worker that also
computed in threads of its own would take cores from the others. So a job uses more than
one thread only where its batch says so: :class:`retime.batch.Isolated` gives each of its
workers :func:`share` of the cores (a single file: all of them), and everything else (a
job run in the caller's process, a Dask task, whose worker has threads of its own) keeps
one. Even then only work large enough to pay for a thread starts one (the Hermite module:
:data:`retime.hermite.curve.THREAD_KEYS` keys a thread), so batches of small files never do.
"""

from __future__ import annotations

import os

_threads = 1


def threads() -> int:
    """How many threads a job in this process may compute with (1 unless set)."""
    return _threads


def set_threads(count: int) -> None:
    """Let the jobs of this process compute with up to ``count`` threads (at least 1)."""
    global _threads
    _threads = max(1, count)


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def share(workers: int) -> int:
    """The threads each of ``workers`` processes running at once may use: the cores
    divided between them, at least one."""
    return max(1, cores() // max(1, workers))
