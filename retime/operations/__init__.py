"""The per-file operations: one module each, found by name.

An operation module is everything about its operation (:class:`retime.plan.Operation`):
``NAME``, ``VERB``, ``OPTIONS`` (its options dataclass), ``OUTCOME`` (what it measures of a
track, and how people and JSON see it), ``FIXED_OUTPUT`` (the write options it always
uses), ``HELP``, ``DESCRIPTION`` and ``EXAMPLES`` (its command's help) and
``plan(tracks, options) -> Plan``. It decides what changes; reading, writing, batches, the
API's functions and the command line are shared, and made for every operation of
:data:`OPERATIONS` (:mod:`retime.api`, :mod:`retime.batch`, :mod:`retime.cli`). To add one:
a module here and its line in :data:`OPERATIONS`.
"""

from __future__ import annotations

import importlib

from ..plan import Operation

#: Every operation by name, in the order the command line lists them.
OPERATIONS = {
    "smooth": "retime.operations.smooth",
    "reduce": "retime.operations.reduce",
    "even": "retime.operations.even",
    "bake": "retime.operations.bake",
}

#: The operation whose verdicts ``inspect`` lists; the others whose outcome has a column
#: (:attr:`retime.plan.Outcome.COLUMN`) are forecast beside it (:func:`forecast`).
INSPECTED = "smooth"


def operation(name: str) -> Operation:
    """The operation module called ``name``."""
    return importlib.import_module(OPERATIONS[name])  # type: ignore[return-value]


def operation_options(name: str) -> type:
    """The options dataclass of operation ``name`` (importing an operation is cheap: its
    numpy loads on first use)."""
    return operation(name).OPTIONS


def forecast() -> list[str]:
    """The operations ``inspect`` forecasts for every track (with their default options),
    in registry order."""
    return [n for n in OPERATIONS if n != INSPECTED and operation(n).OUTCOME.COLUMN]


__all__ = ["INSPECTED", "OPERATIONS", "Operation", "forecast", "operation", "operation_options"]
