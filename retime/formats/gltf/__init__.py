"""glTF 2.0 (``.gltf`` with external or embedded buffers, and ``.glb``).

Reads every animation channel as a track, and writes smoothed tracks back as CUBICSPLINE
samplers with the rest of the asset unchanged.
"""

from collections.abc import Sequence
from typing import Any

from ...track import Track
from ..base import Asset
from .reader import read
from .writer import write

NAME = "glTF"
SUFFIXES = (".gltf", ".glb")


def leaves_alone(asset: Asset, changed: Sequence[Track], output: Any = None) -> list[str | None]:
    """Every changed track changes a glTF file: a sampler is rewritten only for new slopes or
    keys (the operations themselves leave alone a track whose result equals it)."""
    return [None] * len(changed)


__all__ = ["NAME", "SUFFIXES", "leaves_alone", "read", "write"]
