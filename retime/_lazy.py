"""The one way retime defers heavy imports: modules that load on first use.

``retime --help`` must start fast and must not import numpy, pxr or the report's plotting
libraries, yet the option registries (tangent rules, end conditions) that its help text lists
live in modules that compute with numpy. Such modules bind their heavy dependencies with
:func:`module`: the name is bound at once to a stand-in, the module is imported the first
time one of its attributes is read, and from then on reads go to the real module's namespace.
Optional dependencies of an extra (``retime[report]``) name the extra, so that
a missing one fails only when used, with the install command.

Package-level API objects (``retime.smooth_file``) are resolved the same way, by
:func:`attributes`, a module ``__getattr__`` that imports the defining module on first access.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from types import ModuleType

from .errors import UsageError


class _Deferred(ModuleType):
    """Stands for a module until one of its attributes is first read, then imports it.

    After the import the real module's namespace is copied in, so later reads are ordinary
    attribute lookups; a name the copy lacks (a submodule imported later) is still found
    on the real module. An optional library (``extra``) is instead looked up in
    ``sys.modules`` at every read: a cheap dict lookup, and a library removed since the last
    use still gets the install hint.
    """

    def __init__(self, name: str, extra: str | None) -> None:
        super().__init__(name)
        self.__dict__["_retime_extra"] = extra

    def __getattr__(self, attr: str) -> object:
        name, extra = self.__name__, self.__dict__["_retime_extra"]
        if extra:  # an optional library is looked up at each use, so its absence always shows
            return getattr(require(name, extra=extra), attr)
        real = importlib.import_module(name)
        self.__dict__.update(real.__dict__)
        return getattr(real, attr)


def module(name: str, *, extra: str | None = None) -> ModuleType:
    """``name``, imported when one of its attributes is first read.

    An already imported module is returned as it is. With ``extra``, a module that cannot
    be imported raises :class:`UsageError` saying how to install that extra, both from the
    package index and from a checkout, when it is first used.
    """
    return sys.modules.get(name) or _Deferred(name, extra)


def require(name: str, *, extra: str) -> ModuleType:
    """``name`` imported now, or :class:`UsageError` saying how to install ``extra``."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise missing(exc.name or name, extra) from None


def missing(name: str, extra: str) -> UsageError:
    """The error for an optional dependency ``name`` of ``retime[extra]`` that is not there."""
    top = name.split(".")[0]
    return UsageError(
        f'the {extra} needs {top}: pip install "retime[{extra}]" '
        f'(from a checkout of retime: pip install ".[{extra}]")'
    )


def attributes(package: str, where: Mapping[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` that imports ``where[name]`` to resolve ``name`` on first use."""

    def __getattr__(name: str) -> object:
        try:
            source = where[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(importlib.import_module(source), name)

    return __getattr__
