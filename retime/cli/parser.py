"""The ``retime`` command's arguments: a subcommand per operation of the registry
(:data:`retime.operations.OPERATIONS`), then ``inspect``, ``report`` and ``view``.

Every option flag is derived from its declaration (:mod:`retime.options` and the formats'
write options): the flag is the API name with dashes, and its help, default and allowed
values come from the same place. Options appear only on the commands that use them. An
operation's help, description and examples come from its module. Heavy modules (numpy, pxr)
load on first use, so ``retime --help`` starts in tens of milliseconds.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from .._version import __version__
from ..formats import FORMATS
from ..operations import INSPECTED, OPERATIONS, operation
from ..options import Limits, SmoothOptions, specs

PROG = "retime"

INSPECT_EXAMPLES = """\
examples:
  retime inspect walk.glb
  retime inspect walk.glb --changed-only
  retime inspect exports/ --wide > tracks.txt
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


#: The write options that change no verdict, only what a written file holds: not on inspect.
INSPECT_IGNORES: Mapping[str, object] = {
    "override": False,
    "interpolation": "cubic",
    "tolerance": 1e-4,
    "angle_tolerance": 0.05,
    "scale_tolerance": 1e-4,
    "weight_tolerance": 1e-3,
}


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
    seen: set[str] = set()
    for cls in classes:
        for name, (field, spec) in specs(cls).items():
            # an option two classes declare (glTF output's tolerances, reduce's) is one flag,
            # the first class's
            if name in fixed or name in seen:
                continue
            seen.add(name)
            title = spec.group or cls.GROUP
            if title not in groups:
                groups[title] = parser.add_argument_group(title)
            text = spec.help.replace("{choices}", spec.describe_choices())
            if isinstance(field.default, bool):
                groups[title].add_argument(flag(name), action="store_true", help=text)
                continue
            kind = _list if isinstance(field.default, tuple) else type(field.default)
            if field.default is None:  # a default that depends on other options
                kind = float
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
        "--skip-existing",
        action="store_true",
        help="skip inputs whose output exists and is newer than the input (resume a batch)",
    )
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
    inspect.add_argument(
        "--wide",
        action="store_true",
        help="print every column and every reason in full on a terminal too (a pipe or a "
        "file always gets the full table); by default a terminal gets a table that fits its "
        "width (COLUMNS if set): the cells an animation's tracks share in a heading, long "
        "reasons as [N] with a legend below",
    )
    inspect.add_argument(
        "--changed-only",
        action="store_true",
        help=f"list only the tracks '{INSPECTED}' would change (in --json too)",
    )
    # the write options that decide a verdict too (baked at its own keys, a USD track is
    # unchanged), but not where the output goes: inspect writes nothing
    _add_options(
        inspect, operation(INSPECTED).OPTIONS, *_output_classes(), Limits, fixed=INSPECT_IGNORES
    )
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
