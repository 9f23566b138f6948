"""A real Dask cluster on loopback for the cluster tests: a scheduler and workers, each
started as its own process with the ``dask`` command line, as on a farm.

Every process runs in a session of its own, so :meth:`LoopbackCluster.kill` takes a worker
down the way a machine goes (its nanny, the worker and their children, no restart), and
:meth:`LoopbackCluster.close` leaves nothing running. Every wait is bounded.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import distributed

#: How long a scheduler or a worker may take to start on a busy machine.
START_SECONDS = 90

# On loopback a dead worker refuses at once; Dask's default 30 s for reaching one (a
# result it held before it died) would only make the tests wait.
ENV = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "5s"}


class LoopbackCluster:
    """``dask scheduler`` and ``workers`` times ``dask worker`` (one thread each) on
    127.0.0.1, their logs in ``folder``."""

    def __init__(self, folder: Path, workers: int = 2) -> None:
        self.folder = folder
        self.scheduler_file = folder / "scheduler.json"
        self.workers: list[subprocess.Popen[bytes]] = []
        self.scheduler = self._start(
            "scheduler",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(self.scheduler_file),
        )
        try:
            deadline = time.monotonic() + START_SECONDS
            while not self._address() and time.monotonic() < deadline:
                if self.scheduler.poll() is not None:
                    raise RuntimeError(f"dask scheduler exited: {self.log('scheduler')}")
                time.sleep(0.05)
            self.address = self._address()
            if not self.address:
                raise RuntimeError(f"dask scheduler did not start: {self.log('scheduler')}")
            self.client = distributed.Client(self.address, set_as_default=False)
            for _ in range(workers):
                self.add_worker()
        except BaseException:
            self.close()
            raise

    def _start(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        with open(self.folder / f"{name}.log", "wb") as log:
            return subprocess.Popen(
                [sys.executable, "-m", "dask", *args],
                cwd=self.folder,  # not the caller's: relative paths must not work by chance
                stdout=log,
                stderr=subprocess.STDOUT,
                env=ENV,
                start_new_session=True,
            )

    def _address(self) -> str | None:
        try:
            return json.loads(self.scheduler_file.read_text())["address"]
        except (OSError, ValueError, KeyError):  # not written yet, or half written
            return None

    def log(self, name: str) -> str:
        """The end of a process's log, for a failure's message."""
        path = self.folder / f"{name}.log"
        return path.read_text(errors="replace")[-2000:] if path.exists() else ""

    def add_worker(self) -> tuple[subprocess.Popen[bytes], str]:
        """Start one more worker, wait until the scheduler has it; its process and address."""
        name = f"worker{len(self.workers)}"
        known = set(self.client.scheduler_info()["workers"])
        worker = self._start(
            name,
            "worker",
            self.address,
            "--nthreads",
            "1",
            "--host",
            "127.0.0.1",
            "--no-dashboard",
            "--local-directory",
            str(self.folder / name),
        )
        self.workers.append(worker)
        deadline = time.monotonic() + START_SECONDS
        while not (new := set(self.client.scheduler_info()["workers"]) - known):
            if worker.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"dask worker did not start: {self.log(name)}")
            time.sleep(0.05)
        return worker, new.pop()

    def kill(self, process: subprocess.Popen[bytes]) -> None:
        """Kill ``process`` and everything it started (a worker: its nanny and the worker
        process), at once."""
        with contextlib.suppress(ProcessLookupError):  # all of them gone already
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)

    def close(self) -> None:
        if getattr(self, "client", None) is not None:
            self.client.close(timeout=10)
        for process in [*self.workers, self.scheduler]:
            self.kill(process)
