"""``.usdz`` packages: read their files, write them back byte for byte and deterministically.

A usdz is a zip archive whose files are stored uncompressed, each file's data starting at a
multiple of 64 bytes, the first file being the root layer. ``Sdf.ZipFileWriter`` writes
that, but stamps the current time into every entry, so the same input would not give the
same bytes; this writer pins the timestamps and aligns the data itself, with padding in the
local header's extra field as ``Sdf.ZipFileWriter`` does.
"""

from __future__ import annotations

import re
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ...errors import RetimeError
from .text import one_line

_ALIGNMENT = 64
_PADDING_ID = 0x1986  # the extra-field id Sdf.ZipFileWriter pads with
_LOCAL_HEADER = 30  # bytes of a zip local file header before its name and extra field
_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest zip timestamp: fixed, so output is repeatable


@dataclass(frozen=True)
class Entry:
    """One file of a package."""

    name: str
    data: bytes


def read_entries(path: Path) -> list[Entry]:
    """The files of the package at ``path``, in archive order (the root layer first).

    Raises :class:`RetimeError` naming ``path`` for an archive that is not a readable zip
    (pxr reads some broken ones that Python's checks, CRCs included, refuse).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            entries = [Entry(info.filename, archive.read(info)) for info in archive.infolist()]
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError) as error:
        problem = one_line(str(error))
        raise RetimeError(f"corrupt .usdz package: {problem}", file=path) from None
    if not entries:
        raise RetimeError("corrupt .usdz package: it holds no files", file=path)
    for entry in entries:
        if unsafe_entry(entry.name):
            raise RetimeError(unsafe_entry_problem(path, entry.name), file=path)
    return entries


def unsafe_entry(name: str) -> bool:
    """Whether a package file's name is absolute (``/x``, ``\\x``, ``C:x``) or has a ``..``
    component: to whoever unpacks the package, such a name is a path outside it."""
    if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name):
        return True
    return ".." in re.split(r"[/\\]", name)


def unsafe_entry_problem(package: Path, name: str) -> str:
    """The refusal of a package holding a file named ``name`` (see :func:`unsafe_entry`)."""
    return (
        f"the .usdz package {one_line(package.name)} holds a file named {one_line(name)!r}, "
        "a path outside the package (a zip slip)"
    )


def write_package(entries: list[Entry], path: Path) -> None:
    """Write ``entries`` as a usdz package at ``path``: stored, 64-byte aligned, fixed times."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as archive:
        for entry in entries:
            info = zipfile.ZipInfo(entry.name, date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_STORED
            info.create_system = 3
            info.external_attr = 0o644 << 16
            start = archive.fp.tell() + _LOCAL_HEADER + len(entry.name.encode("utf-8"))
            info.extra = _padding(start)
            archive.writestr(info, entry.data)


def _padding(start: int) -> bytes:
    """An extra field that moves data starting at ``start`` to the next 64-byte boundary."""
    gap = -start % _ALIGNMENT
    if gap == 0:
        return b""
    if gap < 4:  # an extra field is at least its 4-byte header
        gap += _ALIGNMENT
    return struct.pack("<HH", _PADDING_ID, gap - 4) + bytes(gap - 4)
