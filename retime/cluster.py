"""Batches on a Dask cluster: one task per file, with the results of a local batch.

:class:`Cluster` is an executor (:class:`retime.batch.Executor`) that sends each job to the
workers of a Dask ``distributed`` client and yields each file's result as its task completes.
A job names its files by path, so the workers must see the caller's inputs and outputs at the
same paths (a shared filesystem).

A worker runs the job in its own process, one retime file at a time: the work holds Python's
GIL, and a file's memory limit, its time limit and the capture of what pxr prints are per
process. A native crash kills that worker process; its nanny starts a new one and the
scheduler gives the file to another worker, until ``distributed.scheduler.allowed-failures``
more have died with it and the scheduler gives up (:class:`distributed.KilledWorker`). The
scheduler counts a death against every file the worker held, the ones waiting in its queue
too, so it cannot tell the file that crashed the workers from one that only shared a worker
with it: a file it gives up on is tried once more in a process of its own on a worker
(:func:`_alone`), where a crash is that file's error line and kills no worker.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import os
import pickle
import re
import resource
import signal
import subprocess
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._lazy import module, require
from .batch import Job, ended, failure, limit_memory, remove_leftovers, run_guarded
from .errors import RetimeError, UsageError, one_line, opt, quote
from .options import Limits
from .results import FileResult

if TYPE_CHECKING:
    from distributed import Client

dask = module("dask", extra="cluster")
distributed = module("distributed", extra="cluster")

#: How long retime waits for a scheduler to answer before saying it cannot reach it.
CONNECT_SECONDS = 5

_LOCAL = re.compile(r"local:(.*)")

# The process of a file that Dask gave up on (_alone): a fresh interpreter, since a Dask
# worker process is a daemon, which multiprocessing does not let have children.
_CHILD = "from retime.cluster import _child; _child()"

# One retime file at a time in a worker process, whatever its number of threads.
_one_file = threading.Lock()


@contextlib.contextmanager
def connect(
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    *,
    debug: bool = False,
) -> Iterator[Client]:
    """A client of the Dask scheduler at ``scheduler`` or of the one that wrote
    ``scheduler_file``, closed on exit.

    ``scheduler`` is an address (``tcp://10.0.0.5:8786``), or ``local:N`` for a
    ``LocalCluster`` of N worker processes of one thread on this machine, started here and
    closed on exit. A scheduler that does not answer within :data:`CONNECT_SECONDS` is a
    :class:`RetimeError`; without dask installed, a :class:`UsageError` says how to install
    the ``cluster`` extra. Dask's log lines stay off stderr until the client is closed,
    unless ``debug`` (see :class:`Cluster`).
    """
    require("distributed", extra="cluster")  # the install hint before any other complaint
    quiet = contextlib.nullcontext() if debug else _dask_logs_off()
    with quiet, _connect(scheduler, scheduler_file) as client:
        yield client


@contextlib.contextmanager
def _connect(
    scheduler: str | None, scheduler_file: str | os.PathLike[str] | None
) -> Iterator[Client]:
    """The client of :func:`connect`, closed on exit."""
    if scheduler is not None and (local := _LOCAL.fullmatch(scheduler)):
        workers = int(local.group(1)) if local.group(1).isdigit() else 0
        if workers < 1:
            raise UsageError(
                f"{opt('scheduler')} local:N takes a number of workers >= 1, got "
                + quote(scheduler),
                option="scheduler",
            )
        with (
            # On loopback a dead worker refuses at once: waiting Dask's default 30 s for
            # it (a result it held before it died) would only stall the batch.
            dask.config.set({"distributed.comm.timeouts.connect": f"{CONNECT_SECONDS}s"}),
            distributed.LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # any free port: another cluster may have 8787
                # A crash restarts a worker; the nanny's warnings would break the
                # command line's one line per error (the file's result says it instead).
                silence_logs=logging.CRITICAL,
                preload=[__name__],  # dask_setup below, in each worker process
            ) as local_cluster,
            distributed.Client(local_cluster, set_as_default=False) as client,
        ):
            yield client
        return
    if scheduler is not None:
        address, option = scheduler, "scheduler"
    elif scheduler_file is not None:
        address, option = _address_in(Path(scheduler_file)), "scheduler_file"
    else:
        raise UsageError(f"give {opt('scheduler')} or {opt('scheduler_file')}")
    try:
        _handshake(address)
        client = distributed.Client(address, timeout=CONNECT_SECONDS, set_as_default=False)
    except (OSError, TimeoutError, asyncio.TimeoutError):  # refused until the timeout, or mute
        raise RetimeError(
            f"no Dask scheduler answered at {quote(address)} ({opt(option)}) within "
            f"{CONNECT_SECONDS} s"
        ) from None
    except Exception as exc:  # not an address, or what answered is not a Dask scheduler
        raise RetimeError(
            f"cannot connect to a Dask scheduler at {quote(address)} ({opt(option)}): "
            f"{type(exc).__name__}: {one_line(str(exc), 200)}"
        ) from None
    with client:
        yield client


def _handshake(address: str) -> None:
    """Connect to ``address`` and shake hands as Dask does, within :data:`CONNECT_SECONDS`.

    ``distributed.Client`` waits for ever on a server that takes the connection and says
    nothing (a web server: the dashboard's port given by mistake), and one that fails to
    start spends seconds closing at exit with a traceback; this connection does neither. It
    runs in a thread of its own, since the caller may be running an event loop already.
    """

    async def shake() -> None:
        connecting = distributed.comm.connect(address, timeout=CONNECT_SECONDS)
        comm = await asyncio.wait_for(connecting, CONNECT_SECONDS + 1)
        await comm.close()

    with concurrent.futures.ThreadPoolExecutor(1) as thread:
        thread.submit(asyncio.run, shake()).result()


def _address_in(path: Path) -> str:
    """The scheduler's address in the file ``dask scheduler --scheduler-file PATH`` wrote."""
    try:
        address = json.loads(path.read_text(encoding="utf-8"))["address"]
    except FileNotFoundError:
        raise RetimeError("no such file or folder", file=path) from None
    except OSError as exc:
        raise RetimeError(exc.strerror or type(exc).__name__, file=path) from None
    except (ValueError, TypeError, KeyError):
        raise RetimeError(
            "not a Dask scheduler file (JSON with the scheduler's address)", file=path
        ) from None
    if not isinstance(address, str):
        raise RetimeError("not a Dask scheduler file (its address is not text)", file=path)
    return address


@dataclass
class Cluster:
    """Each job a task on the Dask cluster of ``client``, yielded as it completes.

    A task that fails on the cluster (anything but the job's own error, which is part of
    its result) is that file's error line; a file that Dask gave up on because its workers
    died is tried once more alone (:func:`_alone`). Dask's own log lines (a worker lost, a
    result computed again) stay off stderr while the batch runs, unless debugging: each
    file's result says what became of it.
    """

    client: Client

    def map(self, jobs: Sequence[Job], debug: bool) -> Iterator[tuple[int, FileResult]]:
        batch = uuid.uuid4().hex  # the keys' prefix names the operation on the dashboard
        keys = [f"retime-{job.operation}-{batch}-{i}" for i, job in enumerate(jobs)]
        here = [os.getcwd()] * len(jobs)  # what relative paths are relative to
        futures = self.client.map(_attempt, jobs, [debug] * len(jobs), here, key=keys)
        # Only the futures still running are held, so the cluster forgets each result
        # once it is here.
        waiting = {f.key: (i, f) for i, f in enumerate(futures)}
        alone: dict[str, int] = {}  # key of a second try -> workers that died in the first
        done = distributed.as_completed(futures, loop=self.client.loop)
        del futures
        try:
            with contextlib.nullcontext() if debug else _dask_logs_off():
                for future in done:
                    i, _ = waiting.pop(future.key)
                    job = jobs[i]
                    try:
                        result = future.result()
                    except distributed.KilledWorker as exc:
                        deaths = exc.allowed_failures + 1
                        if future.key in alone:
                            deaths += alone.pop(future.key)
                            yield i, failure(job, f"{job.src}: {_died(deaths, exc)}")
                            continue
                        key = f"retime-{job.operation}-alone-{batch}-{i}"
                        again = self.client.submit(_alone, job, debug, here[i], deaths, key=key)
                        alone[key] = deaths
                        waiting[key] = (i, again)
                        done.add(again)
                    except (Exception, distributed.CancelledError) as exc:
                        if debug:
                            traceback.print_exception(exc)
                        yield i, failure(job, f"{job.src}: {_lost(exc)}")
                    else:
                        yield i, result
        finally:  # interrupted: the cluster stops what it has not started
            if waiting:
                self.client.cancel([f for _, f in waiting.values()])


@contextlib.contextmanager
def _dask_logs_off() -> Iterator[None]:
    """Dask's log handlers (on the ``distributed`` logger, which its other loggers share)
    silenced, and restored after."""
    handlers = logging.getLogger("distributed").handlers
    levels = [h.level for h in handlers]
    for handler in handlers:
        handler.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for handler, level in zip(handlers, levels, strict=True):
            handler.setLevel(level)


def _died(deaths: int, exc: Any) -> str:
    """The error of a file whose workers kept dying, on its second try too."""
    return one_line(
        f"{deaths} Dask workers died running it (the last {exc.last_worker.address}); "
        "nothing written"
    )


def _lost(exc: BaseException) -> str:
    """The error of a task that failed on the cluster itself."""
    if isinstance(exc, distributed.CancelledError):
        reason = getattr(exc, "reason", None) or "the scheduler forgot it"
        return one_line(f"the Dask cluster cancelled it ({reason}); nothing written")
    return one_line(f"failed on the Dask cluster: {type(exc).__name__}: {exc}")


# ----------------------------------------------------------------------------- on a worker


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run in each worker process of ``local:N`` as it starts.

    Ctrl-C reaches the whole process group, workers included: the batch's own process
    cancels the tasks and closes the cluster, so a worker neither stops on its own nor
    prints a traceback.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _attempt(job: Job, debug: bool, folder: str) -> FileResult:
    """A job as a Dask task: in the worker's own process, under the job's limits, its
    relative paths taken from the caller's working ``folder``."""
    with _one_file, _limited(job.limits):
        before = os.getcwd()
        if _relative(job):
            try:
                os.chdir(folder)
            except OSError:
                return failure(job, f"{job.src}: {_elsewhere(folder)}")
        try:
            return run_guarded(job, debug)
        finally:
            os.chdir(before)


def _relative(job: Job) -> bool:
    """Whether ``job`` names a file by a path relative to the working folder."""
    return not job.src.is_absolute() or (job.dst is not None and not job.dst.is_absolute())


def _elsewhere(folder: str) -> str:
    """The error of a file given relative to a folder this worker does not have."""
    worker = distributed.get_worker().address
    return one_line(
        f"is relative to {folder}, which the Dask worker {worker} does not have: the workers "
        "must see the inputs and outputs at the same paths (a shared filesystem)"
    )


@contextlib.contextmanager
def _limited(limits: Limits) -> Iterator[None]:
    """``limits`` on this worker process while one file runs in it: ``max_memory`` bounds
    its address space (restored after), and at ``max_seconds`` the watchdog kills the
    process, which Dask then handles as a worker that died running the file."""
    _watchdog.start(limits.max_seconds)
    before = limit_memory(limits)
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, before)
        _watchdog.stop()


class _Watchdog:
    """One thread that kills this process when the file it works on passes its deadline
    (a timer thread per file cost 0.1 ms a file)."""

    def __init__(self) -> None:
        self._deadline: float | None = None
        self._changed = threading.Condition()
        self._thread: threading.Thread | None = None

    def start(self, seconds: float) -> None:
        """Watch a file that may take ``seconds`` from now."""
        with self._changed:
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._watch, daemon=True)
                self._thread.start()
            self._deadline = time.monotonic() + seconds
            self._changed.notify()

    def stop(self) -> None:
        """The file is done in time."""
        with self._changed:
            self._deadline = None

    def _watch(self) -> None:
        with self._changed:
            while True:
                if self._deadline is None:
                    self._changed.wait()
                elif (left := self._deadline - time.monotonic()) > 0:
                    self._changed.wait(left)
                else:
                    os.kill(os.getpid(), signal.SIGKILL)


_watchdog = _Watchdog()


def _alone(job: Job, debug: bool, folder: str, deaths: int) -> FileResult:
    """A job whose workers all died (``deaths`` of them), run once more in a fresh process
    of its own on this worker, in the caller's working ``folder`` and under the job's limits
    as a local batch runs it: a crash there is this file's error line, and a file that only
    shared a worker with a crashing one succeeds."""
    start = time.perf_counter()
    if _relative(job) and not os.path.isdir(folder):
        return failure(job, f"{job.src}: {_elsewhere(folder)}")
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=None if debug else subprocess.DEVNULL,
        cwd=folder if _relative(job) else None,
    )
    try:
        out, _ = child.communicate(pickle.dumps((job, debug)), timeout=job.limits.max_seconds)
        late = False
    except subprocess.TimeoutExpired:
        child.kill()
        out, _ = child.communicate()
        late = True
    if child.returncode == 0 and out:
        result: FileResult = pickle.loads(out)
        return result
    remove_leftovers(job, child.pid)
    cause = ended(job, child.returncode, late)
    message = f"{job.src}: {deaths} Dask workers died running it; in a process of its own, {cause}"
    return failure(job, message, time.perf_counter() - start)


def _child() -> None:
    """The process of :func:`_alone`: one job from stdin, run under its memory limit, and
    its result on stdout (whatever the libraries print goes to stderr instead)."""
    results = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    job, debug = pickle.load(sys.stdin.buffer)
    limit_memory(job.limits)
    pickle.dump(run_guarded(job, debug), results)
    results.close()
