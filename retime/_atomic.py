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
import stat
import tempfile
import threading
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


def commit(tmp: Path, dst: Path, mode: int | None = None) -> None:
    """Rename the finished temporary ``tmp`` over ``dst``: ``dst`` appears whole, at once,
    with permission bits ``mode`` (default :func:`output_mode`).

    ``os.replace`` replaces a symlink at ``dst`` itself, never the file it points to.
    :data:`before_commit` is asked first.
    """
    before_commit()
    os.chmod(tmp, output_mode(dst) if mode is None else mode)
    os.replace(tmp, dst)


def output_mode(dst: Path) -> int:
    """The permission bits an output written to ``dst`` gets.

    Those of the regular file it replaces (``--in-place``, or a rerun over an earlier
    output: a ``chmod`` the user made holds, and a private file stays private); for a new
    file (or one replacing a symlink) what any new file gets, ``0o666 & ~umask``. The
    temporaries are made by ``mkstemp`` (0600 while they are written), so the bits are set
    on commit.
    """
    with contextlib.suppress(OSError):
        info = os.lstat(dst)
        if stat.S_ISREG(info.st_mode):
            return stat.S_IMODE(info.st_mode) & 0o777  # no setuid, setgid or sticky bit
    return 0o666 & ~_umask()


_umask_lock = threading.Lock()


def _umask() -> int:
    """The process's umask, read without changing it where the system shows it (Linux's
    ``/proc/self/status``), else by setting and restoring it (``os.umask`` is the only
    portable way to read it; a file another thread creates in that moment gets 0o022)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    with _umask_lock:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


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
