"""retime: even out the speed of keyframed motion in glTF and OpenUSD assets.

Translation keys are given cubic Hermite tangents by the frame-aware rule of Chen & Li
(2016), which weights each key's neighbouring chords by their length and duration.

    >>> import retime
    >>> result = retime.smooth_file("walk.glb", "walk_smooth.glb")    # doctest: +SKIP

The API objects are imported on first use so that ``import retime`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import attributes
from ._version import __version__

if TYPE_CHECKING:
    from .api import (
        even_file,
        even_files,
        inspect_file,
        inspect_files,
        reduce_file,
        reduce_files,
        run_file,
        run_files,
        smooth_file,
        smooth_files,
    )
    from .errors import RetimeError
    from .operations.smooth import smooth_tracks
    from .options import EvenOptions, Limits, ReduceOptions, SmoothOptions
    from .results import BatchResult, FileResult, TrackReport
    from .track import Track

__getattr__ = attributes(
    "retime",
    {
        "smooth_file": "retime.api",
        "inspect_file": "retime.api",
        "smooth_files": "retime.api",
        "inspect_files": "retime.api",
        "reduce_file": "retime.api",
        "reduce_files": "retime.api",
        "even_file": "retime.api",
        "even_files": "retime.api",
        "run_file": "retime.api",
        "run_files": "retime.api",
        "smooth_tracks": "retime.operations.smooth",
        "BatchResult": "retime.results",
        "FileResult": "retime.results",
        "TrackReport": "retime.results",
        "Limits": "retime.options",
        "SmoothOptions": "retime.options",
        "ReduceOptions": "retime.options",
        "EvenOptions": "retime.options",
        "RetimeError": "retime.errors",
        "Track": "retime.track",
    },
)


__all__ = [
    "BatchResult",
    "EvenOptions",
    "FileResult",
    "Limits",
    "ReduceOptions",
    "RetimeError",
    "SmoothOptions",
    "Track",
    "TrackReport",
    "__version__",
    "even_file",
    "even_files",
    "inspect_file",
    "inspect_files",
    "reduce_file",
    "reduce_files",
    "run_file",
    "run_files",
    "smooth_file",
    "smooth_files",
    "smooth_tracks",
]
