"""The ``retime`` command: a thin layer that parses arguments, calls the API and formats.

Every option flag is derived from its declaration (:mod:`retime.options` and the formats'
write options): the flag is the API name with dashes, and its help, default and allowed
values come from the same place. Options appear only on the commands that use them. Heavy
modules (numpy, pxr) load on first use, so ``retime --help`` starts in tens of milliseconds.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import signal
import sys
import tempfile
import threading
import webbrowser
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from . import api
from ._lazy import module
from ._version import __version__
from .errors import RetimeError, UsageError, one_line
from .formats import FORMATS
from .operations import INSPECTED, OPERATIONS, forecast, operation
from .options import Limits, SmoothOptions, specs
from .plan import Outcome
from .results import Forecast

# The report's modules compute with numpy and plot with plotly or matplotlib.
report = module("retime.report")
report_tangents = module("retime.report.tangents")

PROG = "retime"

INSPECT_EXAMPLES = """\
examples:
  retime inspect walk.glb
  retime inspect exports/ --json
"""


REPORT_EXAMPLES = """\
examples:
  retime report walk.glb
  retime report walk.glb -o walk_report.html --png figures/
  retime report shot.usda --json > metrics.json

Needs the report extra: pip install "retime[report]" (scipy, plotly, matplotlib); from a
checkout of retime: pip install ".[report]".
"""


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def _list(text: str) -> tuple[str, ...]:
    return tuple(p.strip() for p in text.split(",") if p.strip())


def flag(name: str) -> str:
    """The command-line flag of the option whose API name is ``name``."""
    return "--" + name.replace("_", "-")


def _add_options(
    parser: argparse.ArgumentParser, *classes: type, fixed: Mapping[str, object] = {}
) -> None:
    """A flag for every option of ``classes`` but those the command ``fixed``, under each
    option's group heading.

    Values are checked by the options dataclass itself (one set of checks for the command
    line and the API), so argparse only parses whole numbers and comma-separated lists.
    """
    groups: dict[str, argparse._ArgumentGroup] = {}
    for cls in classes:
        for name, (field, spec) in specs(cls).items():
            if name in fixed:
                continue
            title = spec.group or cls.GROUP
            if title not in groups:
                groups[title] = parser.add_argument_group(title)
            text = spec.help.replace("{choices}", spec.describe_choices())
            if isinstance(field.default, bool):
                groups[title].add_argument(flag(name), action="store_true", help=text)
                continue
            kind = _list if isinstance(field.default, tuple) else type(field.default)
            metavar = spec.metavar or "{" + ",".join(spec.choices or ()) + "}"
            groups[title].add_argument(
                flag(name), type=kind, default=field.default, metavar=metavar, help=text
            )


def _values(args: argparse.Namespace, cls: type) -> dict[str, Any]:
    """The options of ``cls`` as the command line gave them."""
    return {name: getattr(args, name) for name in specs(cls)}


def _written(args: argparse.Namespace) -> dict[str, Any]:
    """Every format write option the command line offered (commands that write)."""
    values: dict[str, Any] = {}
    for cls in _output_classes():
        values.update({n: getattr(args, n) for n in specs(cls) if hasattr(args, n)})
    return values


def _output_classes() -> list[type]:
    return [c for c in (e.output_options() for e in FORMATS.values()) if c is not None]


def _add_batch_arguments(parser: argparse.ArgumentParser) -> None:
    """Inputs, where the outputs go, and how the batch runs: what every writing command has."""
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="glTF (.gltf .glb) or USD (.usd .usda .usdc .usdz) files, or "
        "folders searched recursively",
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "-o",
        "--output",
        metavar="OUTPUT",
        help="output file, or output folder for many inputs (mirrors the input tree)",
    )
    where.add_argument("--in-place", action="store_true", help="replace each input atomically")
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="say what would change and write nothing (one line per file; -v: per track)",
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="with --dry-run, also one line per track: what it would do, or why it is skipped",
    )
    how = parser.add_mutually_exclusive_group()
    how.add_argument(
        "-j",
        "--jobs",
        type=_positive,
        default=None,
        metavar="N",
        help="files processed in parallel (default: number of cores)",
    )
    how.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run each file as a task on the Dask cluster whose scheduler is at ADDRESS "
        "(tcp://HOST:8786), or on local:N, N worker processes started here; the workers "
        "must see INPUT and OUTPUT at the same paths (needs retime[cluster])",
    )
    how.add_argument(
        "--scheduler-file",
        metavar="PATH",
        help="as --scheduler, for the scheduler that wrote its address to PATH "
        "(dask scheduler --scheduler-file PATH)",
    )


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", action="store_true", help="print one JSON document on stdout and nothing else"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Even out the speed of keyframed motion in glTF and OpenUSD assets with "
        "frame-aware Hermite tangents (Chen & Li 2016).",
        epilog="run 'retime COMMAND --help' for a command's options and examples",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    raw = argparse.RawDescriptionHelpFormatter

    for name in OPERATIONS:  # a command per operation, all of it from the operation's module
        op = operation(name)
        command = commands.add_parser(
            name,
            help=op.HELP,
            description=op.DESCRIPTION,
            epilog=op.EXAMPLES,
            formatter_class=raw,
        )
        _add_batch_arguments(command)
        _add_options(command, op.OPTIONS, *_output_classes(), Limits, fixed=op.FIXED_OUTPUT)
        _add_common(command)

    inspect = commands.add_parser(
        "inspect",
        help="list animated tracks and whether smooth would change them",
        description="List every animated track: target, channel, interpolation, keys, time "
        "range, key intervals, and whether 'smooth' would change it (and if not, why).",
        epilog=INSPECT_EXAMPLES,
        formatter_class=raw,
    )
    inspect.add_argument("inputs", nargs="+", metavar="FILE", help="files or folders")
    # the write options too: whether a track changes depends on them (baked at its own keys,
    # a USD track is unchanged)
    _add_options(inspect, operation(INSPECTED).OPTIONS, *_output_classes(), Limits)
    _add_common(inspect)

    report = commands.add_parser(
        "report",
        help="measure the motion before and after, per tangent rule",
        description="Compare, for every track that 'smooth' would change, the motion as the "
        "file plays it now with the curve of each tangent rule (and a natural cubic spline "
        "and PCHIP), measured by speed uniformity, speed jumps and direction changes at keys, "
        "total turning, bending energy and overshoot.",
        epilog=REPORT_EXAMPLES,
        formatter_class=raw,
    )
    report.add_argument("input", metavar="INPUT", help="a glTF or USD file")
    report.add_argument(
        "-o",
        "--output",
        metavar="HTML",
        help="also write a self-contained HTML viewer (works offline) to HTML, a name ending "
        "in .html",
    )
    report.add_argument("--png", metavar="DIR", help="also write path and speed plots as PNG")
    _add_options(report, SmoothOptions, Limits)
    _add_common(report)

    view = commands.add_parser(
        "view",
        help="open the HTML report of a file in the default browser",
        description="Write the HTML report of INPUT to a page in the temporary folder and open "
        "it in the default web browser. Each input has one page there (retime-view-UID/), "
        "which viewing it again overwrites.",
        epilog="example:\n  retime view walk.glb\n",
        formatter_class=raw,
    )
    view.add_argument("input", metavar="INPUT", help="a glTF or USD file")
    _add_options(view, SmoothOptions, Limits)
    _add_common(view)
    return parser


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
    return (
        f"{result.input} -> {result.output}: {verb} {summary.tracks} track"
        f"{'s' if summary.tracks != 1 else ''}{summary.detail}{same}, left {result.skipped} "
        f"alone ({result.seconds:.2f} s)"
    )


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


def _run_batch(args: argparse.Namespace) -> int:
    """An operation's command: one batch call, then its errors, JSON or summary lines."""
    op = operation(args.command)
    show_bar = not (args.quiet or args.json) and sys.stdout.isatty() and sys.stderr.isatty()
    progress = _Progress(show_bar)
    try:
        batch = api.run_files(
            args.command,
            args.inputs,
            args.output,
            in_place=args.in_place,
            jobs=args.jobs,
            scheduler=args.scheduler,
            scheduler_file=args.scheduler_file,
            dry_run=args.dry_run,
            progress=progress,
            debug=args.debug,
            **_values(args, op.OPTIONS),
            **_written(args),
            **_values(args, Limits),
        )
    finally:
        progress.close()
    for result in batch.files:
        if result.error:
            _error(result.describe_error(flag))
    if args.json:
        doc = {
            "retime": __version__,
            "command": args.command,
            "dry_run": args.dry_run,
            "files": [_file_json(r) for r in batch.files],
            "summary": _summary_json(batch),
        }
        _print_json(doc)
    elif not args.quiet:
        verb = f"would {args.command}" if args.dry_run else op.VERB
        for result in batch.files:
            if result.error:
                continue
            print(_describe(result, verb, op.OUTCOME))
            if args.dry_run and args.verbose:
                for t in result.tracks:
                    if t.changed:
                        state = args.command
                    else:  # an unchanged track's reason says so itself
                        state = ("" if t.unchanged else "skip: ") + t.describe(flag)
                    print(f"  {t.target} {t.path} [{t.label}]: {state}{_outcome(t)}")
        if len(batch.files) > 1 or batch.failed:
            print(f"{batch.succeeded} file(s) done, {batch.failed} failed in {batch.seconds:.2f} s")
    return 1 if batch.failed else 0


def _outcome(track: Any) -> str:
    """What the operation measured of a track, for people (:meth:`retime.plan.Outcome.detail`)."""
    return f" ({track.outcome.detail(track, flag)})" if track.outcome else ""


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


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [header, *rows]
    ]
    return "\n".join(lines)


def _run_inspect(args: argparse.Namespace) -> int:
    forecasts = forecast()
    batch = api.inspect_files(
        args.inputs,
        debug=args.debug,
        **_values(args, operation(INSPECTED).OPTIONS),
        **_written(args),
        **_values(args, Limits),
    )
    for result in batch.files:
        if result.error:
            _error(result.describe_error(flag))
    if args.json:
        doc = {
            "retime": __version__,
            "command": "inspect",
            "files": [
                {
                    "input": r.input,
                    "ok": r.error is None,
                    "error": r.describe_error(flag),
                    "seconds": round(r.seconds, 6),
                    "tracks": [t.to_json(flag) for t in r.tracks],
                    **{
                        name: [_forecast_json(t.forecasts.get(name)) for t in r.tracks]
                        for name in forecasts
                    },
                    "tangents": [t.tangents for t in r.tracks],
                }
                for r in batch.files
            ],
            "summary": _summary_json(batch),
        }
        _print_json(doc)
    elif not args.quiet:
        header = [
            "target",
            "channel",
            "animation / op",
            "interp",
            "keys",
            "time",
            "key interval",
            f"{INSPECTED} changes it",
            *(operation(name).OUTCOME.COLUMN or name for name in forecasts),
            "cubic tangents",
        ]
        for r in batch.files:
            if r.error is None:
                print(r.input)
                rows = _inspect_rows(r, forecasts)
                print(_table(header, rows) if r.tracks else "  (no animation)")
    return 1 if batch.failed else 0


def _forecast_json(found: Forecast | None) -> dict[str, Any] | None:
    """What another operation would do to a track, for inspect's JSON (one entry per track)."""
    return None if found is None else found.to_json(flag)


def _build_report(args: argparse.Namespace) -> Any:
    return report.report_file(
        args.input,
        options=SmoothOptions(**_values(args, SmoothOptions)),
        limits=Limits(**_values(args, Limits)),
    )


def _check_html_output(output: str | None) -> None:
    """``report -o`` writes HTML, so it must be named ``.html`` (checked before any reading,
    as ``smooth`` checks its output suffix): a ``.png`` or ``.pdf`` would hold HTML."""
    if output is not None and Path(output).suffix.lower() != ".html":
        suffix = Path(output).suffix or "(no suffix)"
        raise UsageError(
            f"{flag('output')} writes the HTML viewer and must end in .html, not {suffix}; "
            "--png DIR writes PNG plots into a folder",
            option="output",
            file=output,
        )


def _run_report(args: argparse.Namespace) -> int:
    _check_html_output(args.output)
    motion = _build_report(args)
    written = []
    if args.output:
        written.append(report.write_html(motion, args.output))
    if args.png:
        written.extend(report.write_png(motion, args.png))
    if args.json:
        _print_json(motion.to_json())
    elif not args.quiet:
        sys.stdout.write(motion.to_text())
        for path in written:
            print(f"wrote {path}")
    return 0


def _view_page(src: str) -> Path:
    """Where ``view`` writes the page of ``src``: one name per input (its resolved path's
    hash) in a folder of this user's in the temporary folder, so viewing a file again
    overwrites its page instead of leaving another one behind. A folder of that name that is
    not this user's own private folder is not used: a fresh folder is made instead."""
    uid = os.getuid() if hasattr(os, "getuid") else None
    folder = Path(tempfile.gettempdir()) / ("retime-view" if uid is None else f"retime-view-{uid}")
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        st = folder.lstat()
        private = folder.is_dir() and not folder.is_symlink()
        if uid is not None:
            private = private and st.st_uid == uid and not st.st_mode & 0o077
    except OSError:
        private = False
    if not private:
        folder = Path(tempfile.mkdtemp(prefix="retime-view-"))
    key = hashlib.sha256(str(Path(src).resolve()).encode("utf-8", "surrogateescape"))
    return folder / f"{Path(src).stem}-{key.hexdigest()[:12]}_report.html"


def _run_view(args: argparse.Namespace) -> int:
    motion = _build_report(args)
    page = report.write_html(motion, _view_page(args.input))
    if args.json:
        _print_json({"report": str(page)})
    elif not args.quiet:
        print(f"wrote {page}")
    webbrowser.open(page.as_uri())
    return 0


COMMANDS = {
    **dict.fromkeys(OPERATIONS, _run_batch),
    "inspect": _run_inspect,
    "report": _run_report,
    "view": _run_view,
}


class _Terminated(SystemExit):
    """SIGTERM, raised where the program was: a ``SystemExit``, so no ``except Exception``
    (the batch's per-file guard) swallows it, and every ``finally`` on the way runs."""


def _on_sigterm(signum: int, frame: object) -> None:
    # Without a handler SIGTERM ends the process at once and the atomic writers' temporaries
    # stay behind; raising lets their ``finally`` remove them, as for SIGINT. A second
    # SIGTERM meanwhile ends the process for real.
    signal.signal(signum, signal.SIG_DFL)
    raise _Terminated(128 + signum)


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """SIGTERM raises :class:`_Terminated` while the command runs (main thread only: a
    handler cannot be installed elsewhere); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (0 ok, 1 a file failed, 2 usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    with _sigterm_raises():
        try:
            return COMMANDS[args.command](args)
        except UsageError as exc:
            parser.exit(2, f"{PROG}: error: {exc.render(flag)}\n")
        except RetimeError as exc:
            if args.debug:
                raise
            _error(exc.render(flag))
            return 1
        except _Terminated:
            _error("terminated")
            return 128 + signal.SIGTERM
        except KeyboardInterrupt:
            _error("interrupted")
            return 130
        except BrokenPipeError:  # stdout closed early (retime ... | head): not an error of ours
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 141
        except Exception as exc:
            if args.debug:
                raise
            _error(f"unexpected {type(exc).__name__}: {exc} (run with --debug for a traceback)")
            return 1
        return 0


if __name__ == "__main__":
    sys.exit(main())
