"""OpenUSD: translate animation of composed stages, written back as samples or Ts splines.

Reads ``.usd`` (text or crate), ``.usda``, ``.usdc`` and ``.usdz``; see :mod:`.reader` for what
is read and :mod:`.writer` for where the smoothed opinions go. ``pxr`` is imported only when
a USD file is read or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..._lazy import module
from .options import UsdOutput

if TYPE_CHECKING:
    from ...options import Limits
    from ...plan import Plan
    from ..base import Asset

NAME = "USD"
SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def read(path: Path, limits: Limits | None = None) -> Asset:
    """Every translate op of the composed stage at ``path`` as a track (see :mod:`.reader`)."""
    return _reader.read(Path(path), limits)


def leaves_alone(asset: Asset, plan: Plan, output: UsdOutput | None) -> list[str | None]:
    """Per changed track of ``plan``, why writing it would not change the stage (see
    :mod:`.writer`)."""
    return _writer.leaves_alone(asset, plan, output or UsdOutput())


def write(asset: Asset, plan: Plan, dst: Path, output: UsdOutput | None) -> None:
    """Write ``asset`` with the changed tracks of ``plan`` to ``dst`` (see :mod:`.writer`)."""
    _writer.write(asset, plan, Path(dst), output or UsdOutput())


# pxr is loaded with these, when a USD file is first read or written.
_reader = module("retime.formats.usd.reader")
_writer = module("retime.formats.usd.writer")
