"""Library and file text made safe for a one-line error (no pxr: the package reader uses it)."""

from __future__ import annotations

import re

#: The longest piece of library text (a quoted line of the file, a diagnostic) kept in an error.
QUOTE_LIMIT = 200

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def one_line(text: str, limit: int = QUOTE_LIMIT) -> str:
    """``text`` as one printable line of at most about ``limit`` characters.

    Runs of whitespace become one space and other control characters are escaped
    (``\\x1b``), so text quoted from a hostile file cannot break the one-line promise or
    drive the terminal; what is cut is marked with ``...``.
    """
    text = " ".join(text.split())
    text = _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)
    return text if len(text) <= limit else text[: limit - 3].rstrip() + "..."
