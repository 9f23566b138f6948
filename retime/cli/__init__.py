"""The ``retime`` command: a thin layer that parses arguments, calls the API and formats.

:mod:`~retime.cli.parser` builds the arguments (a command per registered operation),
:mod:`~retime.cli.commands` runs the operations and ``inspect``, :mod:`~retime.cli.report`
the report and the viewer, and :mod:`~retime.cli.render` prints what they found. Here:
:func:`main`, its exit codes and signals.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from ..errors import RetimeError, UsageError
from ..operations import OPERATIONS
from .commands import _run_batch, _run_inspect
from .parser import PROG, build_parser, flag
from .render import _error
from .report import _run_report, _run_view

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
        except KeyboardInterrupt as exc:  # a batch's says how many files were done
            _error("interrupted" + (f" ({exc})" if str(exc) else ""))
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


__all__ = ["build_parser", "flag", "main"]
