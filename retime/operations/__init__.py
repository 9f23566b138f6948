"""The per-file operations: one module each, found by name.

An operation module has ``NAME``, ``VERB``, ``OPTIONS`` (its options dataclass) and
``plan(tracks, options) -> Plan`` (:class:`retime.plan.Operation`). It decides what changes;
reading, writing, batches and the command line are shared (:mod:`retime.api`,
:mod:`retime.batch`, :mod:`retime.cli`). To add one: a module here, a line in
:data:`OPERATIONS`, its functions in :mod:`retime.api` and its command in :mod:`retime.cli`.
"""

from __future__ import annotations

import importlib

from ..plan import Operation

OPERATIONS = {
    "smooth": "retime.operations.smooth",
    "reduce": "retime.operations.reduce",
    "even": "retime.operations.even",
}


def operation(name: str) -> Operation:
    """The operation module called ``name``."""
    return importlib.import_module(OPERATIONS[name])  # type: ignore[return-value]


def operation_options(name: str) -> type:
    """The options dataclass of operation ``name`` (importing an operation is cheap: its
    numpy loads on first use)."""
    return operation(name).OPTIONS


__all__ = ["OPERATIONS", "Operation", "operation", "operation_options"]
