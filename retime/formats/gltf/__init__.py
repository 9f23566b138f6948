"""glTF 2.0 (``.gltf`` with external or embedded buffers, and ``.glb``).

Reads every animation channel as a track, and writes smoothed tracks back as CUBICSPLINE
samplers (LINEAR ones with ``interpolation="linear"``: :mod:`.options`) with the rest of the
asset unchanged. numpy and the glTF reader load only when a glTF file is first read or
written, so that listing the write options (``retime --help``) costs nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..._lazy import module
from .options import GltfOutput

if TYPE_CHECKING:
    from ...options import Limits
    from ...track import Track
    from ..base import Asset

NAME = "glTF"
SUFFIXES = (".gltf", ".glb")


def read(path: Path, limits: Limits | None = None) -> Asset:
    """Every animation channel of the glTF at ``path`` as a track (see :mod:`.reader`)."""
    return _reader.read(path, limits)


def leaves_alone(asset: Asset, changed: Sequence[Track], output: Any = None) -> list[str | None]:
    """Per changed track, why writing it would not change the file (see :mod:`.writer`)."""
    return _writer.leaves_alone(asset, changed, output)


def write(asset: Asset, changed: Sequence[Track], dst: Path, output: Any = None) -> None:
    """Write ``asset`` with the ``changed`` tracks to ``dst`` (see :mod:`.writer`); the
    write options (:class:`.options.GltfOutput`) are the plan's business, not the writer's."""
    _writer.write(asset, changed, dst, None)


# numpy and pygltflib are loaded with these, when a glTF file is first read or written.
_reader = module("retime.formats.gltf.reader")
_writer = module("retime.formats.gltf.writer")

__all__ = ["NAME", "SUFFIXES", "GltfOutput", "leaves_alone", "read", "write"]
