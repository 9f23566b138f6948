"""Atomic output: write beside the destination, then rename over it."""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path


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

    Each temporary path keeps its destination's suffix (USD picks the file format by it).
    On any exception the temporaries are removed and no destination is touched, so nothing
    half-written is ever left where the real output belongs. Renames are ``os.replace`` on
    the same filesystem, so each file appears whole; the last one named is renamed last
    (put the file that references the others there).
    """
    temps: list[Path] = []
    try:
        for dst in destinations:
            dst.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(
                prefix=temp_prefix(dst), suffix=f".retime-tmp{dst.suffix}", dir=dst.parent
            )
            os.close(fd)
            temps.append(Path(name))
        yield temps
        for tmp, dst in zip(temps, destinations, strict=True):
            os.chmod(tmp, 0o644)
            os.replace(tmp, dst)
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
