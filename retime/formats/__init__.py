"""File formats, found by file suffix. Each format is a module with ``read`` and ``write``.

To add a format: write ``retime/formats/NAME/`` with a module-level ``NAME``, ``SUFFIXES``,
``read`` and ``write`` (see :class:`retime.formats.base.Format`) and list its suffixes here.
Format modules are imported only when a file of theirs is opened, so that ``retime --help``
never pays for numpy, pxr or a glTF parser.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from ..errors import RetimeError
from .base import Asset, Format

_MODULES = {
    ".gltf": "retime.formats.gltf",
    ".glb": "retime.formats.gltf",
    ".usd": "retime.formats.usd",
    ".usda": "retime.formats.usd",
    ".usdc": "retime.formats.usd",
    ".usdz": "retime.formats.usd",
}

#: Every suffix retime reads, for folder searches.
SUFFIXES = tuple(_MODULES)


def format_for(path: str | Path) -> Format:
    """The format module that reads and writes ``path``, chosen by its suffix."""
    suffix = Path(path).suffix.lower()
    try:
        module = _MODULES[suffix]
    except KeyError:
        raise RetimeError(
            f"unsupported file type {suffix or '(no suffix)'!r}; retime reads "
            + " ".join(SUFFIXES),
            file=path,
        ) from None
    return importlib.import_module(module)  # type: ignore[return-value]


__all__ = ["SUFFIXES", "Asset", "Format", "format_for"]
