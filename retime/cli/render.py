"""What the ``retime`` command prints: JSON documents, a file's summary line, the lines of
``--dry-run -v``, ``inspect``'s table, the progress bar.

Everything here is generic: what an operation says of its tracks comes from its outcome
class (:class:`retime.plan.Outcome`: its part of the summary line, the detail of a track,
its cell in ``inspect``), found through the registry.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._lazy import module
from ..errors import name_options, one_line
from ..operations import INSPECTED, operation
from ..plan import Outcome
from ..results import Forecast
from .parser import PROG, flag

# The tangent comparison of a track's report: inspect's tangent column.
report_tangents = module("retime.measures.tangents")

#: inspect's columns before the verdicts
_INSPECT_COLUMNS = ("target", "channel", "animation / op", "interp", "keys", "time")
_INSPECT_COLUMNS += ("key interval",)


def _error(message: str) -> None:
    print(f"{PROG}: error: {one_line(message)}", file=sys.stderr)


def _file_json(result: Any) -> dict[str, Any]:
    return {
        "input": result.input,
        "output": result.output,
        "ok": result.error is None,
        "error": result.describe_error(flag),
        "dry_run": result.dry_run,
        "seconds": round(result.seconds, 6),
        "changed": [t.to_json(flag) for t in result.tracks if t.changed],
        "unchanged": [t.to_json(flag) for t in result.tracks if t.unchanged],
        "skipped": [t.to_json(flag) for t in result.tracks if not t.changed and not t.unchanged],
    }


def _summary_json(batch: Any) -> dict[str, Any]:
    return {
        "files": len(batch.files),
        "succeeded": batch.succeeded,
        "failed": batch.failed,
        "up_to_date": batch.up_to_date,
        "seconds": round(batch.seconds, 6),
    }


def _print_json(doc: Any) -> None:
    """The one JSON document of a ``--json`` run, alone on stdout."""
    json.dump(doc, sys.stdout, indent=2, allow_nan=False)
    print()


def _describe(result: Any, verb: str, outcome: type[Outcome]) -> str:
    """A file's one line: what the operation did to how many tracks (its own part:
    :meth:`retime.plan.Outcome.summary`), how many are unchanged, how many left alone."""
    summary = outcome.summary(result.tracks)
    same = f", {result.unchanged} unchanged" if summary.unchanged and result.unchanged else ""
    detail = name_options(summary.detail, flag)
    return (
        f"{result.input} -> {result.output}: {verb} {summary.tracks} track"
        f"{'s' if summary.tracks != 1 else ''}{detail}{same}, left {result.skipped} "
        f"alone ({result.seconds:.2f} s)"
    )


def _track_line(track: Any, command: str) -> str:
    """A track's line of ``--dry-run -v``: what the operation does to it, or why it is
    skipped, and what it measured."""
    if track.changed:
        state = command
    else:  # an unchanged track's reason says so itself
        state = ("" if track.unchanged else "skip: ") + track.describe(flag)
    return f"  {track.target} {track.path} [{track.label}]: {state}{_outcome(track)}"


def _outcome(track: Any) -> str:
    """What the operation measured of a track, for people (:meth:`retime.plan.Outcome.detail`)."""
    return f" ({track.outcome.detail(track, flag)})" if track.outcome else ""


def _inspect_header(forecasts: Sequence[str]) -> list[str]:
    """inspect's columns: the track, the inspected operation's verdict, each forecast's
    column (:attr:`retime.plan.Outcome.COLUMN`) and the tangent comparison."""
    columns = [operation(name).OUTCOME.COLUMN or name for name in forecasts]
    return [*_INSPECT_COLUMNS, f"{INSPECTED} changes it", *columns, "cubic tangents"]


def _inspect_rows(result: Any, forecasts: Sequence[str]) -> list[list[str]]:
    rows = []
    for t in result.tracks:
        gaps = "-" if t.min_interval is None else f"{t.min_interval:.4g}..{t.max_interval:.4g}"
        rows.append(
            [
                t.target,
                t.path,
                t.label,
                t.interpolation,
                str(t.keys),
                "-" if t.start is None else f"{t.start:.4g}..{t.end:.4g}",
                gaps,
                "yes" if t.changed else f"no: {t.describe(flag)}",
                *(_forecast(t, name) for name in forecasts),
                _tangents(t.tangents),
            ]
        )
    return rows


def _tangents(comparison: dict[str, dict[str, float]] | None) -> str:
    """How a cubic track's authored tangents compare with the rule's, for the inspect table."""
    return report_tangents.describe(comparison) if comparison else "-"


def _forecast(track: Any, name: str) -> str:
    """What operation ``name`` would do to a track, for the inspect table."""
    found = track.forecasts.get(name)
    if found is None:
        return "-"
    return operation(name).OUTCOME.cell(found.verdict, found.outcome, flag)


#: What ``inspect`` says under a file's table when it has cubic tracks: which players read
#: them (measured: docs/viewers.md), and what plays everywhere.
PLAYERS_NOTE = {
    "glTF": (
        "  CUBICSPLINE: three.js and the glTF formula play its tangents; Blender's importer "
        "drops them (AUTO handles): import with retime's add-on, or write LINEAR keys with "
        "--interpolation linear or retime bake (docs/viewers.md)"
    ),
    "USD": (
        "  CUBICSPLINE (USD splines): usd-core 26.11 plays them; Blender 4.5 drops them: "
        "write time samples with retime bake or reduce --usd-output samples "
        "(docs/viewers.md)"
    ),
}


def _players_note(result: Any) -> str | None:
    """The legend line under a file's table if it has cubic tracks, else ``None``."""
    if not any(t.interpolation == "CUBICSPLINE" for t in result.tracks):
        return None
    suffix = Path(result.input).suffix.lower()
    return PLAYERS_NOTE["glTF" if suffix in (".gltf", ".glb") else "USD"]


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [header, *rows]
    ]
    return "\n".join(lines)


def _inspect_json(result: Any, forecasts: Sequence[str]) -> dict[str, Any]:
    """A file of inspect's JSON: its tracks, a list per forecast operation, the tangents."""
    return {
        "input": result.input,
        "ok": result.error is None,
        "error": result.describe_error(flag),
        "seconds": round(result.seconds, 6),
        "tracks": [t.to_json(flag) for t in result.tracks],
        **{
            name: [_forecast_json(t.forecasts.get(name)) for t in result.tracks]
            for name in forecasts
        },
        "tangents": [t.tangents for t in result.tracks],
    }


def _forecast_json(found: Forecast | None) -> dict[str, Any] | None:
    """What another operation would do to a track, for inspect's JSON (one entry per track)."""
    return None if found is None else found.to_json(flag)


class _Progress:
    """A progress bar on a terminal (tqdm), nothing otherwise."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bar = None
        self.tracks = 0

    def start(self, total: int) -> None:
        if self.enabled and total > 1:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="file", file=sys.stderr, dynamic_ncols=True)

    def advance(self, result: Any) -> None:
        if self.bar is not None:
            self.tracks += result.changed
            self.bar.set_postfix(tracks=self.tracks, refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
