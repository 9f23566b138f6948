"""The Python API: read a file, choose tracks, recompute their tangents, write the result.

The command line is a thin layer over these functions; everything it prints comes from the
plain result objects returned here.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .errors import RetimeError
from .options import SmoothOptions
from .track import STEP, Track


@dataclass(frozen=True)
class TrackReport:
    """One track of a file: what it is, and whether ``smooth`` changes it (and if not, why)."""

    target: str
    path: str
    label: str
    interpolation: str
    keys: int
    start: float
    end: float
    min_interval: float | None
    max_interval: float | None
    changed: bool
    reason: str | None = None

    @classmethod
    def of(cls, track: Track, reason: str | None) -> TrackReport:
        gaps = track.times[1:] - track.times[:-1]
        return cls(
            target=track.target,
            path=track.path,
            label=track.label or track.path,
            interpolation=track.interpolation,
            keys=track.keys,
            start=float(track.times[0]) if track.keys else float("nan"),
            end=float(track.times[-1]) if track.keys else float("nan"),
            min_interval=float(gaps.min()) if gaps.size else None,
            max_interval=float(gaps.max()) if gaps.size else None,
            changed=reason is None,
            reason=reason,
        )


@dataclass
class FileResult:
    """What happened to one file: its tracks, where the output went, how long it took."""

    input: str
    output: str | None
    tracks: list[TrackReport] = field(default_factory=list)
    seconds: float = 0.0
    error: str | None = None
    dry_run: bool = False

    @property
    def changed(self) -> int:
        return sum(t.changed for t in self.tracks)

    @property
    def skipped(self) -> int:
        return sum(not t.changed for t in self.tracks)


def skip_reason(track: Track, options: SmoothOptions) -> str | None:
    """Why ``smooth`` leaves ``track`` alone under ``options``, or ``None`` if it smooths it."""
    if track.path == "rotation":
        return "rotation: quaternion keys are not smoothed by this rule"
    if track.path not in options.paths:
        return f"{track.path} not selected (--paths)"
    if track.interpolation == STEP and not options.include_step:
        return "STEP interpolation (--include-step to smooth it)"
    if track.keys < 2:
        return "single key"
    return None


def smooth_tracks(tracks: Sequence[Track], options: SmoothOptions) -> list[Track]:
    """The tracks with recomputed slopes, computed together where their shapes agree.

    Tracks with the same number of keys and components are stacked and go through the
    Hermite module in one vectorised call.
    """
    import numpy as np

    from .hermite import hermite_slopes

    groups: dict[tuple[int, int], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        groups[track.values.shape].append(i)
    result: list[Track | None] = [None] * len(tracks)
    for members in groups.values():
        times = np.stack([tracks[i].times for i in members])
        values = np.stack([tracks[i].values for i in members])
        in_s, out_s = hermite_slopes(
            times, values, rule=options.method, ends=options.ends, continuity=options.continuity
        )
        for row, i in enumerate(members):
            result[i] = tracks[i].with_slopes(in_s[row], out_s[row])
    return result  # type: ignore[return-value]


def _options(options: SmoothOptions | None, kwargs: dict) -> SmoothOptions:
    if options is not None and kwargs:
        raise TypeError("pass either options= or keyword options, not both")
    return options if options is not None else SmoothOptions.from_kwargs(**kwargs)


def _read(src: Path):
    from .formats import format_for

    fmt = format_for(src)
    if not src.is_file():
        raise RetimeError("no such file", file=src)
    return fmt, fmt.read(src)


def inspect_file(
    src: str | os.PathLike[str], *, options: SmoothOptions | None = None, **kwargs: object
) -> FileResult:
    """Report every animated track of ``src`` and whether ``smooth`` would change it."""
    opts = _options(options, kwargs)
    start = time.perf_counter()
    path = Path(src)
    _, asset = _read(path)
    reports = [TrackReport.of(t, skip_reason(t, opts)) for t in asset.tracks]
    return FileResult(str(path), None, reports, time.perf_counter() - start)


def smooth_file(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    options: SmoothOptions | None = None,
    dry_run: bool = False,
    **kwargs: object,
) -> FileResult:
    """Smooth the animation of ``src`` and write the result to ``dst``.

    Keyword options are the fields of :class:`SmoothOptions` (``method``, ``ends``,
    ``continuity``, ``paths``, ...). The output format follows ``dst``'s suffix within the
    input's family (glTF or USD). ``dst`` may equal ``src``: it is replaced atomically.
    With ``dry_run`` nothing is written. Raises :class:`RetimeError` on bad input.
    """
    opts = _options(options, kwargs)
    start = time.perf_counter()
    src_path, dst_path = Path(src), Path(dst)
    fmt, asset = _read(src_path)
    from .formats import format_for

    if format_for(dst_path) is not fmt:
        raise RetimeError(
            f"cannot write {fmt.NAME} as {dst_path.suffix}: choose one of "
            + " ".join(fmt.SUFFIXES),
            file=dst_path,
        )
    reasons = [skip_reason(t, opts) for t in asset.tracks]
    chosen = [t for t, r in zip(asset.tracks, reasons) if r is None]
    smoothed = smooth_tracks(chosen, opts)
    if not dry_run:
        fmt.write(asset, smoothed, dst_path, opts)
    reports = [TrackReport.of(t, r) for t, r in zip(asset.tracks, reasons)]
    return FileResult(
        str(src_path), str(dst_path), reports, time.perf_counter() - start, dry_run=dry_run
    )
