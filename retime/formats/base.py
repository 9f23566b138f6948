"""What every file format provides: a reader into tracks and a writer of smoothed tracks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..options import SmoothOptions
from ..track import Track


@dataclass
class Asset:
    """A file as read: its tracks, and the format's own handle on everything else.

    ``document`` is whatever the format's writer needs to save the file back losslessly
    (the glTF JSON and buffers, the USD stage and layers); nothing outside the format
    looks inside it.
    """

    path: Path
    tracks: list[Track]
    document: Any = field(default=None, repr=False)


class Format(Protocol):
    """A file format: a module (or object) with these members."""

    NAME: str
    SUFFIXES: tuple[str, ...]

    def read(self, path: Path) -> Asset:
        """Read every animated track of the file at ``path``.

        Raises :class:`retime.errors.RetimeError` naming the file and the problem.
        """
        ...

    def write(
        self, asset: Asset, smoothed: Sequence[Track], dst: Path, options: SmoothOptions
    ) -> None:
        """Write ``asset`` to ``dst`` with ``smoothed`` tracks replacing the originals.

        Each smoothed track is an original track of ``asset`` (same ``source``) with
        ``interpolation == CUBIC`` and in/out slopes. Writing is atomic: on error nothing
        is left at ``dst``. The input file is never modified.
        """
        ...
