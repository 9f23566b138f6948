"""retime: even out the speed of keyframed motion in glTF and OpenUSD assets.

Translation keys are given cubic Hermite tangents by the frame-aware rule of Chen & Li
(2016), which weights each key's neighbouring chords by their length and duration.

    >>> import retime
    >>> result = retime.smooth_file("walk.glb", "walk_smooth.glb")    # doctest: +SKIP

The API objects are imported on first use so that ``import retime`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__version__ = "0.1.0"

_LAZY = {
    "smooth_file": "retime.api",
    "inspect_file": "retime.api",
    "smooth_tracks": "retime.api",
    "smooth_files": "retime.api",
    "inspect_files": "retime.api",
    "BatchResult": "retime.api",
    "FileResult": "retime.api",
    "TrackReport": "retime.api",
    "SmoothOptions": "retime.options",
    "RetimeError": "retime.errors",
    "Track": "retime.track",
}

if TYPE_CHECKING:
    from .api import (
        BatchResult,
        FileResult,
        TrackReport,
        inspect_file,
        inspect_files,
        smooth_file,
        smooth_files,
        smooth_tracks,
    )
    from .errors import RetimeError
    from .options import SmoothOptions
    from .track import Track


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'retime' has no attribute {name!r}")


__all__ = [
    "BatchResult",
    "FileResult",
    "RetimeError",
    "SmoothOptions",
    "Track",
    "TrackReport",
    "__version__",
    "inspect_file",
    "inspect_files",
    "smooth_file",
    "smooth_files",
    "smooth_tracks",
]
