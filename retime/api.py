"""The Python API: read a file, choose tracks, recompute their tangents, write the result.

The command line is a thin layer over these functions; everything it prints comes from the
plain result objects returned here.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import RetimeError
from .options import SmoothOptions
from .track import CUBIC, STEP, Track

if TYPE_CHECKING:
    from .formats import Asset, Format


@dataclass(frozen=True)
class TrackReport:
    """One track of a file: what it is, and whether ``smooth`` changes it (and if not, why)."""

    target: str
    path: str
    label: str
    interpolation: str
    keys: int
    start: float | None
    end: float | None
    min_interval: float | None
    max_interval: float | None
    changed: bool
    reason: str | None = None

    @classmethod
    def of_tracks(cls, tracks: Sequence[Track], reasons: Sequence[str | None]) -> list[TrackReport]:
        """The report of each track, with the reason ``smooth`` leaves it alone (``None``:
        it changes it). Spans and intervals come from a few numpy passes over all the tracks
        at once (one pass per track took 0.1 s of a 10,000-track file)."""
        import numpy as np

        if not tracks:
            return []
        keys = np.fromiter((t.keys for t in tracks), np.intp, len(tracks))
        ends = np.cumsum(keys)
        starts = ends - keys
        times = np.concatenate([t.times for t in tracks])
        gaps = np.diff(times, append=np.nan)  # gaps[i] follows key i...
        last = ends[keys > 0] - 1  # ...except at a track's last key, where it leaves the track
        low, high = gaps.copy(), gaps
        low[last], high[last] = np.inf, -np.inf
        spaced = np.flatnonzero(keys > 1)
        min_gap = np.full(len(tracks), np.nan)
        max_gap = np.full(len(tracks), np.nan)
        if spaced.size:
            min_gap[spaced] = np.minimum.reduceat(low, starts[spaced])
            max_gap[spaced] = np.maximum.reduceat(high, starts[spaced])
        padded = np.append(times, np.nan)  # a track without keys starts and ends at NaN
        first = padded[np.where(keys > 0, starts, times.size)]
        final = padded[np.where(keys > 0, ends - 1, times.size)]

        def number(x: float) -> float | None:
            return None if x != x else x  # NaN: no such key or interval

        return [
            cls(
                target=track.target,
                path=track.path,
                label=track.label or track.path,
                interpolation=track.interpolation,
                keys=track.keys,
                start=number(a),
                end=number(b),
                min_interval=number(lo),
                max_interval=number(hi),
                changed=reason is None,
                reason=reason,
            )
            for track, reason, a, b, lo, hi in zip(
                tracks,
                reasons,
                first.tolist(),
                final.tolist(),
                min_gap.tolist(),
                max_gap.tolist(),
                strict=True,
            )
        ]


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
    if track.unsupported:
        return track.unsupported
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


def _same_slopes(old: Track, new: Track) -> bool:
    """Whether ``new`` would store exactly the slopes ``old`` has, at the file's precision."""
    import numpy as np

    if old.interpolation != CUBIC or old.in_slopes is None or old.out_slopes is None:
        return False
    stored = np.dtype(old.stored_as)
    return np.array_equal(old.in_slopes.astype(stored), new.in_slopes.astype(stored)) and (
        np.array_equal(old.out_slopes.astype(stored), new.out_slopes.astype(stored))
    )


def plan(tracks: Sequence[Track], options: SmoothOptions) -> tuple[list[str | None], list[Track]]:
    """Decide what ``smooth`` does: a skip reason per track (``None`` = changed) and the
    smoothed tracks to write. A cubic track that already has exactly the new tangents is
    left alone, so smoothing an output again reports no change.
    """
    reasons = [skip_reason(t, options) for t in tracks]
    chosen = [i for i, r in enumerate(reasons) if r is None]
    smoothed = smooth_tracks([tracks[i] for i in chosen], options)
    changed = []
    for i, new in zip(chosen, smoothed, strict=True):
        if _same_slopes(tracks[i], new):
            reasons[i] = "already has these tangents"
        else:
            changed.append(new)
    return reasons, changed


def _options(options: SmoothOptions | None, kwargs: dict) -> SmoothOptions:
    if options is not None and kwargs:
        raise TypeError("pass either options= or keyword options, not both")
    return options if options is not None else SmoothOptions.from_kwargs(**kwargs)


def read_asset(src: Path) -> tuple[Format, Asset]:
    """The format of ``src`` and the file read with it; a missing file is a RetimeError."""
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
    _, asset = read_asset(path)
    reasons, _ = plan(asset.tracks, opts)
    reports = TrackReport.of_tracks(asset.tracks, reasons)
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
    from .formats import format_for

    fmt = format_for(src_path)
    if format_for(dst_path) is not fmt:  # refused before any reading
        raise RetimeError(
            f"cannot write {fmt.NAME} as {dst_path.suffix}: choose one of "
            + " ".join(fmt.SUFFIXES),
            file=dst_path,
        )
    _, asset = read_asset(src_path)
    reasons, smoothed = plan(asset.tracks, opts)
    if not dry_run:
        fmt.write(asset, smoothed, dst_path, opts)
    reports = TrackReport.of_tracks(asset.tracks, reasons)
    return FileResult(
        str(src_path), str(dst_path), reports, time.perf_counter() - start, dry_run=dry_run
    )


@dataclass
class BatchResult:
    """The results of many files, in input order, with counts for a summary."""

    files: list[FileResult]
    seconds: float = 0.0

    @property
    def failed(self) -> int:
        return sum(f.error is not None for f in self.files)

    @property
    def succeeded(self) -> int:
        return len(self.files) - self.failed


def find_inputs(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
) -> list[tuple[Path, Path]]:
    """Pair every input file with its output path.

    Folders are searched recursively for the suffixes retime reads. With ``in_place`` each
    file is its own output. Otherwise a single file input goes to ``output`` as named (unless
    ``output`` is an existing folder), and several inputs go into the folder ``output``: a
    file as ``output/NAME``, a folder's files at their paths relative to that folder.
    """
    from .errors import UsageError
    from .formats import SUFFIXES

    if in_place == (output is not None):
        raise UsageError("give either an output (-o) or --in-place")
    out = None if output is None else Path(output)
    pairs: list[tuple[Path, Path]] = []
    single = len(inputs) == 1 and not Path(inputs[0]).is_dir()
    if out is not None and not single and out.exists() and not out.is_dir():
        raise UsageError(f"{out} is a file; several inputs need an output folder")
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            found = sorted(
                p
                for p in path.rglob("*")
                if p.suffix.lower() in SUFFIXES
                and p.is_file()
                and ".retime-tmp" not in p.name
                and not (out is not None and out.resolve() in p.resolve().parents)
            )
            for p in found:
                pairs.append((p, p if out is None else out / p.relative_to(path)))
        elif out is None:
            pairs.append((path, path))
        elif single and not out.is_dir():
            pairs.append((path, out))
        else:
            pairs.append((path, out / path.name))
    seen: dict[Path, Path] = {}
    for src, dst in pairs:
        key = dst.resolve()
        if key in seen and seen[key] != src:
            raise UsageError(f"{seen[key]} and {src} would both be written to {dst}")
        seen[key] = src
    return pairs


def _guarded(
    src: Path, dst: Path | None, work: Callable[[], FileResult], debug: bool, dry_run: bool = False
) -> FileResult:
    """Run ``work`` for one file of a batch: errors become part of the result, never raised."""
    start = time.perf_counter()
    try:
        return work()
    except Exception as exc:  # RetimeError, or a bug or an unforeseen file: keep going
        if debug:
            import traceback

            traceback.print_exc()
        if isinstance(exc, RetimeError):
            message = str(exc.in_file(src))
        else:
            message = f"{src}: unexpected {type(exc).__name__}: {exc}"
    output = None if dst is None else str(dst)
    return FileResult(str(src), output, [], time.perf_counter() - start, message, dry_run)


def _smooth_one(
    src: Path, dst: Path, options: SmoothOptions, dry_run: bool, debug: bool
) -> FileResult:
    """One file of a batch (a module-level function, so worker processes can run it)."""
    work = lambda: smooth_file(src, dst, options=options, dry_run=dry_run)  # noqa: E731
    return _guarded(src, dst, work, debug, dry_run)


def inspect_files(
    inputs: Sequence[str | os.PathLike[str]],
    *,
    options: SmoothOptions | None = None,
    debug: bool = False,
    **kwargs: object,
) -> BatchResult:
    """:func:`inspect_file` for many files or folders; a bad file is an error result."""
    opts = _options(options, kwargs)
    start = time.perf_counter()
    files = [src for src, _ in find_inputs(inputs, in_place=True)]
    results = [
        _guarded(path, None, lambda p=path: inspect_file(p, options=opts), debug) for path in files
    ]
    return BatchResult(results, time.perf_counter() - start)


def smooth_files(
    inputs: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str] | None = None,
    *,
    in_place: bool = False,
    jobs: int | None = None,
    dry_run: bool = False,
    options: SmoothOptions | None = None,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
    **kwargs: object,
) -> BatchResult:
    """Smooth many files or folders (see :func:`find_inputs`), in parallel processes.

    A bad file never stops the batch: its :class:`FileResult` carries the error line.
    Results come back in input order whatever finishes first; ``on_result`` is called as
    each file finishes (for progress). ``jobs`` defaults to the number of CPU cores.
    """
    pairs = find_inputs(inputs, output, in_place=in_place)
    return smooth_pairs(
        pairs,
        jobs=jobs,
        dry_run=dry_run,
        options=_options(options, kwargs),
        on_result=on_result,
        debug=debug,
    )


def smooth_pairs(
    pairs: Sequence[tuple[Path, Path]],
    *,
    jobs: int | None = None,
    dry_run: bool = False,
    options: SmoothOptions,
    on_result: Callable[[FileResult], None] | None = None,
    debug: bool = False,
) -> BatchResult:
    """:func:`smooth_files` of ``(input, output)`` pairs already found by :func:`find_inputs`."""
    start = time.perf_counter()
    workers = max(1, min(jobs or os.cpu_count() or 1, len(pairs)))
    results: list[FileResult | None] = [None] * len(pairs)
    if workers == 1:
        for i, (src, dst) in enumerate(pairs):
            results[i] = _smooth_one(src, dst, options, dry_run, debug)
            if on_result:
                on_result(results[i])
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers) as pool:
            futures = {
                pool.submit(_smooth_one, src, dst, options, dry_run, debug): i
                for i, (src, dst) in enumerate(pairs)
            }
            for future in as_completed(futures):
                i = futures[future]
                try:
                    results[i] = future.result()
                except Exception as exc:  # the worker died (e.g. a crash inside pxr)
                    src, dst = pairs[i]
                    message = f"{src}: worker process failed: {type(exc).__name__}: {exc}"
                    results[i] = FileResult(str(src), str(dst), [], 0.0, message, dry_run)
                if on_result:
                    on_result(results[i])
    return BatchResult(results, time.perf_counter() - start)  # type: ignore[arg-type]
