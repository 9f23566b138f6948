"""OpenUSD: translate animation of composed stages, written back as samples or Ts splines.

Reads ``.usd`` (text or crate), ``.usda``, ``.usdc`` and ``.usdz``; see :mod:`.reader` for what
is read and :mod:`.writer` for where the smoothed opinions go. ``pxr`` is imported only when
a USD file is read or written.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ...options import SmoothOptions
    from ...track import Track
    from ..base import Asset

NAME = "USD"
SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def read(path: Path) -> Asset:
    """Every translate op of the composed stage at ``path`` as a track (see :mod:`.reader`)."""
    from .reader import read as read_stage

    return read_stage(Path(path))


def write(asset: Asset, smoothed: Sequence[Track], dst: Path, options: SmoothOptions) -> None:
    """Write ``asset`` with the ``smoothed`` tracks to ``dst`` (see :mod:`.writer`)."""
    from .writer import write as write_stage

    write_stage(asset, smoothed, Path(dst), options)
