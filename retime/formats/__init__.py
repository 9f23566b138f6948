"""File formats, found by file suffix: one package per format, one line per format here.

A format is a package ``retime/formats/NAME/`` whose module defines ``NAME``, ``SUFFIXES``,
``read`` and ``write`` (see :class:`retime.formats.base.Format`), and optionally a dataclass
of write options (``retime.formats.usd.options.UsdOutput``,
``retime.formats.gltf.options.GltfOutput``). Its line in :data:`FORMATS`
names them without importing the package: a format is imported only when one of its files is
opened, so that ``retime --help`` never pays for numpy, pxr or a glTF parser.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import RetimeError
from ..options import Limits
from .base import Asset, Format


@dataclass(frozen=True)
class Entry:
    """A format's registry line: its module, suffixes and write options (``module:Class``)."""

    module: str
    suffixes: tuple[str, ...]
    output: str | None = None

    def output_options(self) -> type | None:
        """The dataclass of the format's write options, if it has any."""
        if self.output is None:
            return None
        module, _, name = self.output.partition(":")
        return getattr(importlib.import_module(module), name)


FORMATS = {
    "glTF": Entry(
        "retime.formats.gltf",
        (".gltf", ".glb"),
        output="retime.formats.gltf.options:GltfOutput",
    ),
    "USD": Entry(
        "retime.formats.usd",
        (".usd", ".usda", ".usdc", ".usdz"),
        output="retime.formats.usd.options:UsdOutput",
    ),
}

_BY_SUFFIX = {suffix: name for name, entry in FORMATS.items() for suffix in entry.suffixes}

#: Every suffix retime reads, for folder searches.
SUFFIXES = tuple(_BY_SUFFIX)


def format_name(path: str | Path) -> str:
    """The name of the format that reads ``path`` (its key in :data:`FORMATS`), by suffix."""
    suffix = Path(path).suffix.lower()
    try:
        return _BY_SUFFIX[suffix]
    except KeyError:
        raise RetimeError(
            f"unsupported file type {suffix or '(no suffix)'!r}; retime reads "
            + " ".join(SUFFIXES),
            file=path,
        ) from None


def format_for(path: str | Path) -> Format:
    """The format module that reads and writes ``path``, chosen by its suffix."""
    return importlib.import_module(FORMATS[format_name(path)].module)  # type: ignore[return-value]


def check_input(path: str | Path) -> None:
    """Raise :class:`RetimeError` if ``path`` is not a file to read: a folder where a file is
    expected, or nothing at all (said before the suffix, which a folder usually lacks)."""
    p = Path(path)
    if p.is_dir():
        raise RetimeError("is a folder, not a glTF or USD file", file=path)
    if not p.exists():
        raise RetimeError("no such file or folder", file=path)


def read(path: Path, limits: Limits | None = None) -> tuple[Format, Asset]:
    """The format of ``path`` and the file read with it; a missing file or a folder is a
    :class:`RetimeError`."""
    check_input(path)
    fmt = format_for(path)
    if not path.is_file():
        raise RetimeError("not a regular file", file=path)
    return fmt, fmt.read(path, limits)


__all__ = [
    "FORMATS",
    "SUFFIXES",
    "Asset",
    "Entry",
    "Format",
    "check_input",
    "format_for",
    "format_name",
    "read",
]
