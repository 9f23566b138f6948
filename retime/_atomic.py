"""Atomic output: write beside the destination, then rename over it.

Temporaries are removed by ``finally`` blocks, so they go on any exception, including the
``KeyboardInterrupt`` of SIGINT and the ``SystemExit`` that the command line's SIGTERM
handler raises (:func:`retime.cli.main`). Only SIGKILL (or a crash) can leave one behind; it
is named ``.STEM.XXXX.retime-tmpSUFFIX``, which folder searches skip.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

try:  # POSIX; elsewhere writers of one folder are not serialised (see folder_lock)
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


@contextlib.contextmanager
def temporary(dst: Path) -> Iterator[Path]:
    """An empty temporary file beside ``dst`` (same folder, so renaming it is atomic), with
    ``dst``'s suffix (USD picks the file format by it); removed on exit unless committed."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        prefix=temp_prefix(dst), suffix=f".retime-tmp{dst.suffix}", dir=dst.parent
    )
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _may_commit() -> None:
    """Every commit's default check: none."""


#: Called before every commit; raises to refuse it (a batch worker whose batch is gone:
#: :func:`retime.batch.executors._refuse_if_orphaned`).
before_commit: Callable[[], None] = _may_commit


def commit(tmp: Path, dst: Path) -> None:
    """Rename the finished temporary ``tmp`` over ``dst``: ``dst`` appears whole, at once.

    ``os.replace`` replaces a symlink at ``dst`` itself, never the file it points to.
    :data:`before_commit` is asked first.
    """
    before_commit()
    os.chmod(tmp, 0o644)
    os.replace(tmp, dst)


@contextlib.contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` (``flock`` of the folder itself, no lock file).

    Writers that publish several files into one folder (a ``.gltf`` and its buffer, then
    the removal of the previous buffer) hold it for those few renames, so two processes
    writing the same output cannot interleave them.
    """
    if fcntl is None:  # pragma: no cover
        yield
        return
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the only descriptor releases the lock


def temp_prefix(dst: Path, pid: int | None = None) -> str:
    """How the temporaries of ``dst`` written by process ``pid`` (default: this one) begin.

    The process id is part of the name so that a batch can remove what a worker that
    crashed mid-write left behind, and nothing of another worker's.
    """
    return f".{dst.stem}.{os.getpid() if pid is None else pid}."


def leftovers(folder: Path, pid: int) -> list[Path]:
    """The temporaries that process ``pid`` left in ``folder`` (of any output written there:
    a ``.gltf`` and its buffer file have different names)."""
    if not folder.is_dir():
        return []
    # mkstemp's random part has no dot, so this cannot match another process's temporary
    name = re.compile(rf"^\..*\.{pid}\.[^.]+\.retime-tmp")
    return [p for p in folder.iterdir() if name.match(p.name)]


@contextlib.contextmanager
def atomic_paths(*destinations: Path) -> Iterator[list[Path]]:
    """Yield temporary paths beside ``destinations``; rename them into place on success.

    On any exception the temporaries are removed and no destination is touched, so nothing
    half-written is ever left where the real output belongs. The last one named is renamed
    last (put the file that references the others there).
    """
    with contextlib.ExitStack() as stack:
        temps = [stack.enter_context(temporary(dst)) for dst in destinations]
        yield temps
        for tmp, dst in zip(temps, destinations, strict=True):
            commit(tmp, dst)


def copy_into_place(src: Path, dst: Path) -> None:
    """Make ``dst`` a copy of ``src``, atomically (:func:`atomic_paths`); nothing at all
    when they are the same file (an output that is its own input and stays as it was)."""
    if src.resolve() == dst.resolve():
        return
    with atomic_paths(dst) as (tmp,):
        shutil.copyfile(src, tmp)
