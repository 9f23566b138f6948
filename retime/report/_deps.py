"""Optional dependencies of the report, imported when first used, with the install hint."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..errors import UsageError


def require(module: str) -> ModuleType:
    """Import ``module`` (scipy, plotly or matplotlib) or say how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = (exc.name or module).split(".")[0]
        raise UsageError(f'the report needs {top}: pip install "retime[report]"') from None
