"""What the ``retime`` command prints: JSON documents, a file's summary line, the lines of
``--dry-run -v``, ``inspect``'s table (fitted to the terminal or in full), the progress bar.

Everything here is generic: what an operation says of its tracks comes from its outcome
class (:class:`retime.plan.Outcome`: its part of the summary line, the detail of a track,
its cell in ``inspect``), found through the registry.
"""

from __future__ import annotations

import json
import shutil
import sys
import textwrap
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
    if track.changed:  # with a note where it changes otherwise than asked
        state = command + (f", {track.describe(flag)}" if track.note else "")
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


def _inspect_rows(
    result: Any, forecasts: Sequence[str], changed_only: bool = False
) -> list[list[str]]:
    rows = []
    for t in _shown(result, changed_only):
        gaps = "-" if t.min_interval is None else f"{t.min_interval:.4g}..{t.max_interval:.4g}"
        rows.append(
            [
                t.target,
                t.path,
                f"{t.label} (loop)" if t.loop else t.label,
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


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], width: int | None = None) -> str:
    """Columns padded to their widest cell, two spaces apart.

    Given a ``width`` a line must fit: first one space apart, then the first column (the
    target, a name whose both ends tell tracks apart) down to :data:`_MIN_TARGET`, then the
    widest column in turn down to :data:`_MIN_COLUMN`, their cells cut in the middle."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    gap = 2
    if width is not None:
        if sum(widths) + gap * (len(widths) - 1) > width:
            gap = 1
        while sum(widths) + gap * (len(widths) - 1) > width:
            if widths[0] > _MIN_TARGET:
                widths[0] -= 1
                continue
            widest = max(range(len(widths)), key=lambda i: widths[i])
            if widths[widest] <= _MIN_COLUMN:
                break
            widths[widest] -= 1
    lines = [
        (" " * gap).join(_cut(c, w).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [header, *rows]
    ]
    return "\n".join(lines)


def _cut(cell: str, width: int) -> str:
    """``cell`` cut to ``width`` characters by an ellipsis in its middle, so that both its
    start and its end (a joint's side, an index) stay."""
    if len(cell) <= width:
        return cell
    tail = (width - 1) // 2
    return cell[: width - 1 - tail] + "…" + (cell[-tail:] if tail else "")


def _inspect_json(
    result: Any, forecasts: Sequence[str], changed_only: bool = False
) -> dict[str, Any]:
    """A file of inspect's JSON: its tracks, a list per forecast operation, the tangents."""
    tracks = _shown(result, changed_only)
    return {
        "input": result.input,
        "ok": result.error is None,
        "error": result.describe_error(flag),
        "seconds": round(result.seconds, 6),
        "tracks": [t.to_json(flag) for t in tracks],
        **{name: [_forecast_json(t.forecasts.get(name)) for t in tracks] for name in forecasts},
        "tangents": [t.tangents for t in tracks],
        "loop": [t.loop for t in tracks],
    }


def _shown(result: Any, changed_only: bool) -> list[Any]:
    """The tracks inspect lists: all of them, or with ``--changed-only`` those the inspected
    operation would change."""
    return [t for t in result.tracks if t.changed or not changed_only]


# ---- inspect fitted to a width -----------------------------------------------------------

#: The narrowest a shrunk column gets (its cells cut with an ellipsis) before the table is
#: left wider than the terminal; the target column is cut first, down to its own minimum.
_MIN_COLUMN = 8
_MIN_TARGET = 16

#: glTF's longest interpolation name, shortened in a fitted table.
_SHORT_NAMES = {"CUBICSPLINE": "CUBIC"}

#: Columns of a clip that a fitted table moves into the clip's heading when every track of
#: the clip has the same cell: (index in the full row, how the heading names the value).
_HOISTED = ((3, "{}"), (4, "{} keys"), (5, "time {}"), (6, "key interval {}"))


def inspect_width(wide: bool) -> int | None:
    """The width inspect's table fits, or ``None`` for the full table.

    Fitted only on a terminal, to its width (COLUMNS wins when set, as
    :func:`shutil.get_terminal_size` reads it). A file or a pipe gets the full table: it
    does not wrap, scripts grep whole reasons, and COLUMNS alone is no sign of a terminal
    (GNU readline exports it into every child of a Python process that loaded it)."""
    if wide or not sys.stdout.isatty():
        return None
    return shutil.get_terminal_size().columns


class _Legend:
    """The long texts of a fitted table (reasons, notes, tangent comparisons) by the short
    code that stands for them in its cells: one code per distinct text, in order of first
    use, listed under the file's table."""

    def __init__(self) -> None:
        self.codes: dict[str, str] = {}

    def code(self, text: str) -> str:
        return self.codes.setdefault(text, f"[{len(self.codes) + 1}]")

    def lines(self, width: int) -> list[str]:
        lines = []
        for text, code in self.codes.items():
            lead = f"  {code} "
            # break_on_hyphens=False: a flag (--include-baked) is never split across lines
            lines += textwrap.wrap(
                text,
                width,
                initial_indent=lead,
                subsequent_indent=" " * len(lead),
                break_on_hyphens=False,
            ) or [lead.rstrip()]
        return lines


def _split_cell(cell: str) -> tuple[str, str | None]:
    """A verdict cell as its short head and the text after it (``no: REASON`` -> ``no``,
    ``8 LINEAR (a key at every frame)`` -> ``8 LINEAR``, ``0.6 -> 0.3 (cannot be even:
    ...)``): the head stays in the cell, the rest goes to the legend."""
    if cell.startswith("no: "):
        return "no", cell[4:]
    cuts = [i for i in (cell.find(" ("), cell.find(": ")) if i > 0]
    if not cuts:
        return cell, None
    head, rest = cell[: min(cuts)], cell[min(cuts) :].removeprefix(": ").strip()
    close = _closing(rest) if rest.startswith("(") else -1
    if close == len(rest) - 1:
        rest = rest[1:-1]
    elif close > 0 and rest[close + 1 :].startswith(": "):  # "(note): reason"
        rest = f"{rest[1:close]}; {rest[close + 3 :]}"
    return head, rest


def _closing(text: str) -> int:
    """The index of the parenthesis that closes the one ``text`` starts with (-1: none)."""
    depth = 0
    for i, c in enumerate(text):
        depth += (c == "(") - (c == ")")
        if depth == 0:
            return i
    return -1


def _coded(row: Sequence[str], legend: _Legend) -> list[str]:
    """A full row's verdict cells with their long texts replaced by legend codes: each
    verdict column's head stays; a tangent comparison becomes its code alone."""
    first = len(_INSPECT_COLUMNS)
    cells = list(row[:first])
    low, _, high = cells[6].partition("..")
    if low == high:  # every key interval the same
        cells[6] = low
    cells[3] = _SHORT_NAMES.get(cells[3], cells[3])
    for cell in row[first:-1]:
        head, rest = _split_cell(cell)
        head = " ".join(_SHORT_NAMES.get(word, word) for word in head.split(" "))
        cells.append(head if rest is None else f"{head} {legend.code(rest)}")
    cells.append(row[-1] if row[-1] == "-" else legend.code(row[-1]))
    return cells


def _fitted_header(forecasts: Sequence[str]) -> list[str]:
    """A fitted table's short column titles: the verdict columns by operation name."""
    return [
        "target",
        "channel",
        "clip",
        "interp",
        "keys",
        "time",
        "key interval",
        INSPECTED,
        *forecasts,
        "tangents",
    ]


def inspect_lines(
    result: Any, forecasts: Sequence[str], width: int | None, changed_only: bool = False
) -> list[str]:
    """A file's block of inspect's table: its name, then the full table (``width`` None), or
    fitted to ``width``: a heading per clip (animation or op) with the cells every one of its
    tracks shares, a table of the rest with long texts as codes, and the legend of the codes.
    """
    lines = [result.input]
    tracks = _shown(result, changed_only)
    if not tracks:
        empty = f"  (no track {INSPECTED} would change)" if result.tracks else "  (no animation)"
        lines.append(empty)
        return lines
    rows = _inspect_rows(result, forecasts, changed_only)
    note = _players_note(result)
    if width is None:
        lines.append(_table(_inspect_header(forecasts), rows))
        return lines + ([note] if note else [])
    legend = _Legend()
    header = _fitted_header(forecasts)
    clips: dict[str, list[list[str]]] = {}
    for row in rows:
        clips.setdefault(row[2], []).append(_coded(row, legend))
    for label, clip in clips.items():
        lines.extend(_clip_lines(label, clip, header, width))
    lines.extend(legend.lines(width))
    if note:
        lines.extend(
            textwrap.wrap(note.strip(), width, initial_indent="  ", subsequent_indent="  ")
        )
    return lines


def _clip_lines(label: str, rows: list[list[str]], header: list[str], width: int) -> list[str]:
    """A clip's heading and table: the columns all of its rows agree on are in the heading;
    a verdict column that is ``-`` in every row is left out."""
    shared = [
        (i, form.format(rows[0][i])) for i, form in _HOISTED if len({r[i] for r in rows}) == 1
    ]
    hoisted = {i for i, _ in shared}
    drop = hoisted | {2}
    drop |= {i for i in range(len(_INSPECT_COLUMNS), len(header)) if all(r[i] == "-" for r in rows)}
    keep = [i for i in range(len(header)) if i not in drop]
    heading = ", ".join([label, *(text for _, text in shared)])
    lines = textwrap.wrap(heading, width, initial_indent="  ", subsequent_indent="    ")
    lines.append(_table([header[i] for i in keep], [[r[i] for i in keep] for r in rows], width))
    return lines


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
