"""The one error type retime reports to people: a file, what is wrong, and where."""

from __future__ import annotations

import re
from collections.abc import Callable
from os import PathLike

#: How a message names an option: ``{opt:samples_per_frame}``. ``str(error)`` shows the API
#: name (``samples_per_frame``); the command line shows the flag (``--samples-per-frame``).
_OPTION = re.compile(r"\{opt:([a-z_]+)\}")


#: The longest error line retime prints; a file's own strings can be of any length.
MAX_LINE = 500
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def one_line(text: str, limit: int = MAX_LINE) -> str:
    """``text`` as one printable line of at most ``limit`` characters: control characters
    (a newline in a file's own string could forge a second error line) are escaped, and
    the rest is cut with an ellipsis."""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], text)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def quote(value: object, limit: int = 200) -> str:
    """A value taken from a file, quoted for a message: escaped and cut to ``limit``."""
    return "'" + one_line(str(value), limit) + "'"


def opt(name: str) -> str:
    """The placeholder for option ``name`` in a message."""
    return "{opt:" + name + "}"


def name_options(text: str, name: Callable[[str], str] = str) -> str:
    """``text`` with each option placeholder replaced by ``name(api_name)``."""
    return _OPTION.sub(lambda m: name(m.group(1)), text)


class RetimeError(Exception):
    """A problem with an input, an output or an option, shown to the user as one line.

    ``str(error)`` is ``"FILE: WHERE: MESSAGE"`` with the parts that are known. Options in
    the message are written ``{opt:NAME}`` (:func:`opt`), so each front end can call them
    what its users type (:meth:`render`).
    """

    def __init__(
        self, message: str, *, file: str | PathLike[str] | None = None, where: str | None = None
    ) -> None:
        super().__init__(message)
        self.message = message
        self.file = None if file is None else str(file)
        self.where = where

    def render(self, name: Callable[[str], str] = str) -> str:
        """The error line, with each option in the message called ``name(api_name)``."""
        message = name_options(self.message, name)
        return one_line(": ".join(p for p in (self.file, self.where, message) if p))

    def __str__(self) -> str:
        return self.render()

    def in_file(self, file: str | PathLike[str]) -> RetimeError:
        """This error with ``file`` filled in if it was not known where it was raised."""
        if self.file is None:
            self.file = str(file)
        return self


class UsageError(RetimeError):
    """An option that cannot be honoured (exit code 2 on the command line).

    ``option`` is the API name of the option at fault, if one is.
    """

    def __init__(self, message: str, *, option: str | None = None, **where: object) -> None:
        super().__init__(message, **where)  # type: ignore[arg-type]
        self.option = option
