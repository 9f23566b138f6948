"""The ``report`` and ``view`` commands: the report of one file, as text, JSON, HTML or PNG."""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
import warnings
import webbrowser
from pathlib import Path
from typing import Any

from .._lazy import module
from ..errors import UsageError
from ..options import Limits, SmoothOptions
from .parser import PROG, _values, flag
from .render import _print_json

# The report's modules compute with numpy and plot with plotly or matplotlib.
report = module("retime.report")


def _build_report(args: argparse.Namespace) -> Any:
    """The report model of ``args.input``, built in a worker process under the limits, as
    the batch commands run a file: a crash or a limit is the file's one error line."""
    from ..batch.isolate import TrackBar, isolated

    show_bar = not (args.quiet or args.json) and sys.stdout.isatty() and sys.stderr.isatty()
    return isolated(
        report.report_file,
        args.input,
        Limits(**_values(args, Limits)),
        debug=args.debug,
        options=SmoothOptions(**_values(args, SmoothOptions)),
        progress=TrackBar() if show_bar else None,
        name=flag,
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
    with warnings.catch_warnings():  # the plotting libraries' notes are not errors
        warnings.simplefilter("default" if args.debug else "ignore")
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
    with warnings.catch_warnings():  # the plotting library's notes are not errors
        warnings.simplefilter("default" if args.debug else "ignore")
        page = report.write_html(motion, _view_page(args.input))
    if args.json:
        _print_json({"report": str(page)})
    elif not args.quiet:
        print(f"wrote {page}")
    if not _opened(page):
        # the page is written all the same: say where, since nothing shows it
        print(f"{PROG}: no web browser could be opened; the report is at {page}", file=sys.stderr)
    return 0


def _opened(page: Path) -> bool:
    """Whether a web browser took ``page``: :func:`webbrowser.open` is false when no browser
    is registered or each one failed, and raises :class:`webbrowser.Error` for some."""
    try:
        return bool(webbrowser.open(page.as_uri()))
    except webbrowser.Error:
        return False
