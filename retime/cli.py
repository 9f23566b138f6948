"""The ``retime`` command: a thin layer that parses arguments, calls the API and formats.

Heavy modules (numpy, pxr, the formats) are imported inside the commands, so that
``retime --help`` starts in a few tens of milliseconds.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

from . import __version__
from .options import USD_OUTPUTS, VECTOR_PATHS, SmoothOptions

PROG = "retime"
# Field defaults, read without constructing SmoothOptions (whose checks import numpy).
DEFAULTS = argparse.Namespace(**{f.name: f.default for f in fields(SmoothOptions)})

SMOOTH_EXAMPLES = """\
examples:
  retime smooth walk.glb -o walk_smooth.glb
  retime smooth shot.usda -o shot_smooth.usda --usd-output spline
  retime smooth exports/ -o smoothed/ -j 4 --json > report.json
  retime smooth scene.gltf --in-place --paths translation,scale

USD --usd-output spline writes OpenUSD Ts Hermite splines (xformOp:translateX/Y/Z); reading
them needs an OpenUSD build with spline support (checked with usd-core 26.11). The default,
samples, bakes the curve at every frame and is readable by every USD build.
"""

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

Needs the report extra: pip install "retime[report]" (scipy, plotly, matplotlib).
"""


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def _paths(text: str) -> tuple[str, ...]:
    return tuple(p.strip() for p in text.split(",") if p.strip())


def _add_smooth_options(parser: argparse.ArgumentParser) -> None:
    # Names are checked by SmoothOptions against the Hermite registries, which need numpy:
    # argparse choices would import it for every --help.
    group = parser.add_argument_group("tangents")
    group.add_argument(
        "--method",
        default=DEFAULTS.method,
        metavar="RULE",
        help="tangent rule: frame-aware (Chen & Li 2016 eq. 6-7), centripetal "
        "(eq. 5) or catmull-rom (default: %(default)s)",
    )
    group.add_argument(
        "--ends",
        default=DEFAULTS.ends,
        metavar="END",
        help="tangents of the first and last key: zero (ease in/out) or "
        "one-sided (keep the end chords' speed) (default: %(default)s)",
    )
    group.add_argument(
        "--continuity",
        default=DEFAULTS.continuity,
        metavar="MODE",
        help="shape: the paper's curve, per-side slopes; velocity: one slope "
        "per key, speed continuous across keys (default: %(default)s)",
    )
    group = parser.add_argument_group("what to smooth")
    group.add_argument(
        "--paths",
        type=_paths,
        default=DEFAULTS.paths,
        metavar="LIST",
        help=f"comma-separated animated properties to smooth, from "
        f"{','.join(VECTOR_PATHS)} (default: translation); rotation is never "
        "smoothed: the rules blend vectors, not quaternions",
    )
    group.add_argument(
        "--include-step", action="store_true", help="also smooth STEP (held) channels"
    )
    group = parser.add_argument_group("USD output")
    group.add_argument(
        "--usd-output",
        choices=USD_OUTPUTS,
        default=DEFAULTS.usd_output,
        help="samples: bake the curve at every frame (any USD build); spline: "
        "Ts Hermite splines on xformOp:translateX/Y/Z (needs an OpenUSD build "
        "with spline support) (default: %(default)s)",
    )
    group.add_argument(
        "--samples-per-frame",
        type=int,
        default=DEFAULTS.samples_per_frame,
        metavar="N",
        help="baked samples per frame, >1 for motion blur (default: %(default)s)",
    )
    group.add_argument(
        "--override",
        action="store_true",
        help="write a small layer that sublayers the input and holds only the "
        "smoothed opinions, instead of a copy of the root layer",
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

    smooth = commands.add_parser(
        "smooth",
        help="recompute translation tangents and write the smoothed asset",
        description="Recompute the tangents of translation keys with the frame-aware rule and "
        "write the result. Key times and values stay exact; only tangents change; everything "
        "else in the file survives.",
        epilog=SMOOTH_EXAMPLES,
        formatter_class=raw,
    )
    smooth.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="glTF (.gltf .glb) or USD (.usd .usda .usdc .usdz) files, or "
        "folders searched recursively",
    )
    where = smooth.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "-o",
        "--output",
        metavar="OUTPUT",
        help="output file, or output folder for many inputs (mirrors the input tree)",
    )
    where.add_argument("--in-place", action="store_true", help="replace each input atomically")
    smooth.add_argument(
        "--dry-run", action="store_true", help="say what would change and write nothing"
    )
    smooth.add_argument(
        "-j",
        "--jobs",
        type=_positive,
        default=None,
        metavar="N",
        help="files processed in parallel (default: number of cores)",
    )
    _add_smooth_options(smooth)
    _add_common(smooth)

    inspect = commands.add_parser(
        "inspect",
        help="list animated tracks and whether smooth would change them",
        description="List every animated track: target, channel, interpolation, keys, time "
        "range, key intervals, and whether 'smooth' would change it (and if not, why).",
        epilog=INSPECT_EXAMPLES,
        formatter_class=raw,
    )
    inspect.add_argument("inputs", nargs="+", metavar="FILE", help="files or folders")
    _add_smooth_options(inspect)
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
        help="also write a self-contained HTML viewer (works offline)",
    )
    report.add_argument("--png", metavar="DIR", help="also write path and speed plots as PNG")
    _add_smooth_options(report)
    _add_common(report)

    view = commands.add_parser(
        "view",
        help="open the HTML report of a file in the default browser",
        description="Write the HTML report of INPUT to a temporary file and open it in the "
        "default web browser.",
        epilog="example:\n  retime view walk.glb\n",
        formatter_class=raw,
    )
    view.add_argument("input", metavar="INPUT", help="a glTF or USD file")
    _add_smooth_options(view)
    _add_common(view)
    return parser


def _options(args: argparse.Namespace) -> SmoothOptions:
    return SmoothOptions(
        method=args.method,
        ends=args.ends,
        continuity=args.continuity,
        paths=args.paths,
        include_step=args.include_step,
        usd_output=args.usd_output,
        samples_per_frame=args.samples_per_frame,
        override=args.override,
    )


def _error(message: str) -> None:
    print(f"{PROG}: error: {message}", file=sys.stderr)


def _file_json(result: Any) -> dict[str, Any]:
    from dataclasses import asdict

    return {
        "input": result.input,
        "output": result.output,
        "ok": result.error is None,
        "error": result.error,
        "dry_run": result.dry_run,
        "seconds": round(result.seconds, 6),
        "changed": [asdict(t) for t in result.tracks if t.changed],
        "skipped": [asdict(t) for t in result.tracks if not t.changed],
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


def _describe(result: Any, verb: str) -> str:
    return (
        f"{result.input} -> {result.output}: {verb} {result.changed} track"
        f"{'s' if result.changed != 1 else ''}, left {result.skipped} alone "
        f"({result.seconds:.2f} s)"
    )


class _Progress:
    """A progress bar on a terminal (tqdm), nothing otherwise."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        self.tracks = 0
        if enabled and total > 1:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="file", file=sys.stderr, dynamic_ncols=True)

    def __call__(self, result: Any) -> None:
        if self.bar is not None:
            self.tracks += result.changed
            self.bar.set_postfix(tracks=self.tracks, refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _run_smooth(args: argparse.Namespace) -> int:
    from .api import find_inputs, smooth_pairs

    options = _options(args)
    pairs = find_inputs(args.inputs, args.output, in_place=args.in_place)
    if not pairs:
        _error("no glTF or USD files found in " + " ".join(args.inputs))
        return 1
    show_bar = not (args.quiet or args.json) and sys.stdout.isatty() and sys.stderr.isatty()
    progress = _Progress(len(pairs), show_bar)
    try:
        batch = smooth_pairs(
            pairs,
            jobs=args.jobs,
            dry_run=args.dry_run,
            options=options,
            on_result=progress,
            debug=args.debug,
        )
    finally:
        progress.close()
    for result in batch.files:
        if result.error:
            _error(result.error)
    if args.json:
        doc = {
            "retime": __version__,
            "command": "smooth",
            "dry_run": args.dry_run,
            "files": [_file_json(r) for r in batch.files],
            "summary": _summary_json(batch),
        }
        _print_json(doc)
    elif not args.quiet:
        verb = "would smooth" if args.dry_run else "smoothed"
        for result in batch.files:
            if result.error:
                continue
            print(_describe(result, verb))
            if args.dry_run:
                for t in result.tracks:
                    state = "smooth" if t.changed else f"skip: {t.reason}"
                    print(f"  {t.target} {t.path} [{t.label}]: {state}")
        if len(batch.files) > 1 or batch.failed:
            print(f"{batch.succeeded} file(s) done, {batch.failed} failed in {batch.seconds:.2f} s")
    return 1 if batch.failed else 0


def _inspect_rows(result: Any) -> list[list[str]]:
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
                "yes" if t.changed else f"no: {t.reason}",
            ]
        )
    return rows


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [header, *rows]
    ]
    return "\n".join(lines)


def _run_inspect(args: argparse.Namespace) -> int:
    from .api import inspect_files

    batch = inspect_files(args.inputs, options=_options(args), debug=args.debug)
    for result in batch.files:
        if result.error:
            _error(result.error)
    if args.json:
        doc = {
            "retime": __version__,
            "command": "inspect",
            "files": [
                {
                    "input": r.input,
                    "ok": r.error is None,
                    "error": r.error,
                    "seconds": round(r.seconds, 6),
                    "tracks": [_track_json(t) for t in r.tracks],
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
            "smooth changes it",
        ]
        for r in batch.files:
            if r.error is None:
                print(r.input)
                print(_table(header, _inspect_rows(r)) if r.tracks else "  (no animation)")
    return 1 if batch.failed else 0


def _track_json(track: Any) -> dict[str, Any]:
    from dataclasses import asdict

    return asdict(track)


def _build_report(args: argparse.Namespace) -> Any:
    try:
        from .report import report_file
    except ImportError as exc:
        from .errors import UsageError

        raise UsageError(f'the report needs {exc.name}: pip install "retime[report]"') from None
    return report_file(args.input, options=_options(args))


def _run_report(args: argparse.Namespace) -> int:
    from .report import write_html, write_png

    report = _build_report(args)
    written = []
    if args.output:
        written.append(write_html(report, args.output))
    if args.png:
        written.extend(write_png(report, args.png))
    if args.json:
        _print_json(report.to_json())
    elif not args.quiet:
        sys.stdout.write(report.to_text())
        for path in written:
            print(f"wrote {path}")
    return 0


def _run_view(args: argparse.Namespace) -> int:
    import tempfile
    import webbrowser
    from pathlib import Path

    from .report import write_html

    report = _build_report(args)
    folder = Path(tempfile.mkdtemp(prefix="retime-view-"))
    page = write_html(report, folder / (Path(args.input).stem + "_report.html"))
    if args.json:
        _print_json({"report": str(page)})
    elif not args.quiet:
        print(f"wrote {page}")
    webbrowser.open(page.as_uri())
    return 0


COMMANDS = {
    "smooth": _run_smooth,
    "inspect": _run_inspect,
    "report": _run_report,
    "view": _run_view,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (0 ok, 1 a file failed, 2 usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from .errors import RetimeError, UsageError

    try:
        return COMMANDS[args.command](args)
    except UsageError as exc:
        parser.exit(2, f"{PROG}: error: {exc}\n")
    except RetimeError as exc:
        if args.debug:
            raise
        _error(str(exc))
        return 1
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
