"""The commands that run the API on files: one per operation, and ``inspect``."""

from __future__ import annotations

import argparse
import sys

from .. import api
from .._version import __version__
from ..operations import INSPECTED, forecast, operation
from ..options import Limits
from .parser import _values, _written, flag
from .render import (
    _describe,
    _error,
    _file_json,
    _inspect_json,
    _print_json,
    _Progress,
    _summary_json,
    _track_line,
    inspect_lines,
    inspect_width,
)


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
            skip_existing=args.skip_existing,
            jobs=args.jobs,
            scheduler=args.scheduler,
            scheduler_file=args.scheduler_file,
            dry_run=args.dry_run,
            progress=progress,
            debug=args.debug,
            # one dict: the glTF output's tolerances are reduce's and bake's own options
            **{**_written(args), **_values(args, op.OPTIONS), **_values(args, Limits)},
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
                    print(_track_line(t, args.command))
        if len(batch.files) > 1 or batch.failed:
            print(f"{batch.succeeded} file(s) done, {batch.failed} failed in {batch.seconds:.2f} s")
        if batch.up_to_date and not batch.files:
            print("nothing to do: every output is newer than its input (--skip-existing)")
        elif batch.up_to_date:
            print(f"{batch.up_to_date} file(s) skipped: their output is newer (--skip-existing)")
    if any(r.usage_error for r in batch.files):
        return 2  # an option a file cannot honour (even --hold beyond its keys) is usage
    return 1 if batch.failed else 0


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
            "files": [_inspect_json(r, forecasts, args.changed_only) for r in batch.files],
            "summary": _summary_json(batch),
        }
        _print_json(doc)
    elif not args.quiet:
        width = inspect_width(args.wide)
        for r in batch.files:
            if r.error is None:
                print("\n".join(inspect_lines(r, forecasts, width, args.changed_only)))
    return 1 if batch.failed else 0
