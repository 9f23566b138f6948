"""The report's data: per track, every candidate curve and its metrics; text and JSON views."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import name_options
from ..formats import FORMATS, read
from ..measures import loops
from ..measures.curve import Curve
from ..measures.metrics import METRICS, samples_per_segment
from ..operations.smooth import plan
from ..options import Limits, SmoothOptions, Tolerances
from ..track import LINEAR, Track
from .curves import PAPER_FIGURE, candidate_curves


@dataclass(frozen=True)
class CurveReport:
    """One curve of a track and what it measures.

    ``values`` maps each :data:`METRICS` key to a float (``nan`` where undefined: a STEP
    curve jumps, so it has no velocity). ``per_key`` holds the per-key arrays behind the
    maxima: ``speed_jump`` and ``turn_deg`` at the interior keys, ``overshoot`` per segment.
    """

    curve: Curve
    values: dict[str, float]
    per_key: dict[str, list[float]]

    @property
    def name(self) -> str:
        return self.curve.name

    @property
    def label(self) -> str:
        return self.curve.label

    @property
    def role(self) -> str:
        return self.curve.role


def measure(curve: Curve) -> CurveReport:
    """Sample ``curve`` and compute every metric of :data:`METRICS`, in their order."""
    smp = curve.sample(samples_per_segment(curve.segments))
    values: dict[str, float] = {}
    per_key: dict[str, list[float]] = {}
    for metric in METRICS:
        if curve.jumps and metric.needs_velocity:
            values[metric.key] = float("nan")
            continue
        value, detail = metric.compute(smp, curve.values)
        values[metric.key] = value
        if metric.per_key and detail is not None:
            per_key[metric.per_key] = detail.tolist()
    return CurveReport(curve, values, per_key)


@dataclass(frozen=True)
class TrackMotion:
    """One track of the report: what it is and the report of each candidate curve."""

    track: Track
    curves: list[CurveReport]

    @property
    def title(self) -> str:
        """``target path`` with the channel label when it says more than the path."""
        t = self.track
        label = t.label if t.label and t.label != t.path else ""
        return " ".join(p for p in (t.target, t.path, f"({label})" if label else "") if p)

    def curve(self, name: str) -> CurveReport:
        """The curve called ``name``."""
        for c in self.curves:
            if c.name == name:
                return c
        raise KeyError(f"no curve {name!r}; curves: {', '.join(c.name for c in self.curves)}")


def _json_float(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _cell(x: float, fmt: str) -> str:
    return "—" if not math.isfinite(x) else format(x, fmt)


@dataclass
class FileReport:
    """The motion-quality report of one file (or of a list of in-memory tracks)."""

    source: str
    options: SmoothOptions
    tracks: list[TrackMotion] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """A plain JSON-serialisable dict (undefined metrics are ``None``)."""
        o = self.options
        return {
            "source": self.source,
            "options": {
                "method": o.method,
                "ends": o.ends,
                "continuity": o.continuity,
                "paths": list(o.paths),
                "include_step": o.include_step,
                "keep_cubic": o.keep_cubic,
                "include_baked": o.include_baked,
            },
            "metrics": {
                x.key: {
                    "header": x.header,
                    "unit": x.unit,
                    "criterion": x.criterion,
                    "definition": x.definition,
                }
                for x in METRICS
            },
            "tracks": [
                {
                    "target": tm.track.target,
                    "path": tm.track.path,
                    "label": tm.track.label,
                    "interpolation": tm.track.interpolation,
                    "keys": tm.track.keys,
                    "start": float(tm.track.times[0]),
                    "end": float(tm.track.times[-1]),
                    "curves": [
                        {
                            "name": c.name,
                            "label": c.label,
                            "role": c.role,
                            "paper_figure": PAPER_FIGURE.get(c.name),
                            "metrics": {k: _json_float(v) for k, v in c.values.items()},
                            "per_key": {
                                k: [_json_float(x) for x in v] for k, v in c.per_key.items()
                            },
                        }
                        for c in tm.curves
                    ],
                }
                for tm in self.tracks
            ],
            "skipped": list(self.skipped),
        }

    def track_table(self, tm: TrackMotion) -> list[list[str]]:
        """The table of one track as rows of cells: a header row, then one row per curve."""
        rows = [["curve", *(x.header for x in METRICS)]]
        for c in tm.curves:
            fig = PAPER_FIGURE.get(c.name)
            label = c.label + (f" [fig. {fig}]" if fig else "")
            rows.append([label, *(_cell(c.values[x.key], x.fmt) for x in METRICS)])
        return rows

    def to_text(self) -> str:
        """Aligned tables: per track, one row per curve and one column per metric."""
        o = self.options
        lines = [
            f"retime report: {self.source}",
            f"options: method={o.method} ends={o.ends} continuity={o.continuity}",
        ]
        if not self.tracks:
            lines.append("no track that smooth would change")
        for i, tm in enumerate(self.tracks, 1):
            t = tm.track
            lines += [
                "",
                f"track {i}/{len(self.tracks)}: {tm.title} — {t.interpolation}, {t.keys} keys, "
                f"t = {t.times[0]:g} .. {t.times[-1]:g}",
            ]
            rows = self.track_table(tm)
            widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
            for r in rows:
                cells = [r[0].ljust(widths[0])] + [
                    c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True)
                ]
                lines.append("  " + "  ".join(cells).rstrip())
        if self.skipped:
            n = len(self.skipped)
            lines += ["", f"not reported ({_tracks(n)} that smooth leaves alone):"]
            lines += [f"  {line}" for line in self.skipped_lines()]
        lines += ["", "columns:"]
        lines += [f"  {x.header}: {x.definition}" for x in METRICS]
        return "\n".join(lines) + "\n"

    def skipped_lines(self) -> list[str]:
        """The tracks left alone, one line per channel, animation (USD: op) and reason, in
        order of first appearance: a lone track by its target, a group by its count."""
        kind = "op" if Path(self.source).suffix.lower() in FORMATS["USD"].suffixes else "animation"
        groups: dict[tuple[str, str, str], list[str]] = {}
        for s in self.skipped:
            groups.setdefault((s["path"], s["label"], s["reason"]), []).append(s["target"])
        lines = []
        for (path, label, reason), targets in groups.items():
            of = f" of {kind} {label}" if label else ""
            if len(targets) == 1:
                lines.append(f"{targets[0]} {path}{of}: {reason}")
            else:
                lines.append(f"{len(targets)} {path} tracks{of}: {reason}")
        return lines


def _tracks(n: int) -> str:
    """``n`` tracks, in words with the right plural."""
    return f"{n} track{'' if n == 1 else 's'}"


def _skipped(track: Track, reason: str) -> dict[str, str]:
    return {"target": track.target, "path": track.path, "label": track.label, "reason": reason}


def in_seconds(track: Track, seconds_per_unit: float) -> Track:
    """``track`` with its key times in seconds and its slopes per second, from a time unit
    ``seconds_per_unit`` seconds long (USD: ``1 / timeCodesPerSecond``). The curve is the
    same motion, so its tangent rule curves are too: every rule depends on the key times
    only through their ratios."""
    if seconds_per_unit == 1.0:
        return track
    slopes = {
        name: None if s is None else s / seconds_per_unit
        for name, s in (("in_slopes", track.in_slopes), ("out_slopes", track.out_slopes))
    }
    return replace(track, times=track.times * seconds_per_unit, **slopes)


def report_tracks(
    tracks: Sequence[Track],
    *,
    source_name: str,
    options: SmoothOptions | None = None,
    seconds_per_unit: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
    cyclic: Sequence[bool] = (),
    closing: Sequence[float | None] = (),
) -> FileReport:
    """The report of in-memory ``tracks`` (all of them that have at least 2 keys).

    Key times are in units of ``seconds_per_unit`` seconds; every metric is reported per
    second (:func:`in_seconds`), and so are the reported tracks' times. ``progress`` hears
    ``(tracks done, tracks)`` after each track (a large rig takes a minute). ``cyclic`` and
    ``closing``: per track, whether it is a loop's and its implied seam interval (in the
    tracks' time unit), as :func:`retime.report.curves.candidate_curves` takes them (empty:
    every track is open)."""
    opts = options or SmoothOptions()
    report = FileReport(source_name, opts)
    for i, track in enumerate(tracks):
        if progress is not None and i:
            progress(i, len(tracks))
        if track.keys < 2:
            report.skipped.append(_skipped(track, "single key"))
            continue
        track = in_seconds(track, seconds_per_unit)
        seam = closing[i] if closing else None
        loop = {
            "cyclic": bool(cyclic and cyclic[i]),
            "closing": None if seam is None else seam * seconds_per_unit,
        }
        curves = [measure(c) for c in candidate_curves(track, opts, **loop)]
        report.tracks.append(TrackMotion(track, curves))
    if progress is not None and tracks:
        progress(len(tracks), len(tracks))
    return report


def report_file(
    src: str | os.PathLike[str],
    *,
    options: SmoothOptions | None = None,
    limits: Limits | None = None,
    progress: Callable[[int, int], None] | None = None,
    name: Callable[[str], str] = str,
) -> FileReport:
    """Read ``src`` and report every track that ``smooth`` would change under ``options``,
    with times in seconds whatever the file's time unit (``progress``: see
    :func:`report_tracks`). The reasons of the tracks left alone call each option
    ``name(api_name)`` (the command line passes its flags).

    Raises :class:`retime.errors.RetimeError` if the file cannot be read.
    """
    opts = options or SmoothOptions()
    path = Path(src)
    _, asset = read(path, limits)
    reasons = plan(asset.tracks, opts).reasons  # the same verdicts as inspect and smooth
    # loops as smooth tells them, from every track of a clip (the default tolerances)
    mpu = asset.meters_per_unit
    looping, seams = loops.loop_seams(asset.tracks, opts.loop, Tolerances(), mpu)
    kept: list[Track] = []
    cyclic: list[bool] = []
    closing: list[float | None] = []
    skipped: list[dict[str, str]] = []
    for track, reason, lo, seam in zip(asset.tracks, reasons, looping, seams, strict=True):
        if reason is None:
            kept.append(track)
            cyclic.append(lo)
            closing.append(seam)
        else:
            skipped.append(_skipped(track, name_options(reason, name)))
    report = report_tracks(
        kept,
        source_name=str(path),
        options=opts,
        seconds_per_unit=asset.seconds_per_unit,
        progress=progress,
        cyclic=cyclic,
        closing=closing,
    )
    report.skipped[:0] = skipped
    return report


#: The key frames of the paper's experiment (section 3.3) and the uneven second case.
PAPER_FRAMES: tuple[tuple[float, ...], ...] = ((1, 2, 3, 4, 5, 6), (0, 10, 15, 40, 45, 60))


def paper_experiment_tracks(frames: ArrayLike = PAPER_FRAMES[0]) -> list[Track]:
    """Chen & Li's experiment: ``x = 1..6``, ``y = [1, 1, 2, 2, 3, 3]``, ``z = 0``, LINEAR.

    ``frames`` is one sequence of 6 key frames (one track) or several (one track each),
    e.g. :data:`PAPER_FRAMES` for the paper's frames ``1..6`` and ``[0, 10, 15, 40, 45, 60]``.
    """
    f = np.asarray(frames, dtype=np.float64)
    rows = f[None, :] if f.ndim == 1 else f
    if rows.ndim != 2 or rows.shape[1] != 6:
        raise ValueError(f"`frames` must be 6 key frames (or rows of 6), got shape {f.shape}")
    values = np.stack([np.arange(1.0, 7.0), [1, 1, 2, 2, 3, 3], np.zeros(6)], axis=1)
    return [
        Track(
            target="paper",
            path="translation",
            times=row.copy(),
            values=values.copy(),
            interpolation=LINEAR,
            label="frames " + ",".join(f"{x:g}" for x in row),
        )
        for row in rows
    ]
