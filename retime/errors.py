"""The one error type retime reports to people: a file, what is wrong, and where."""

from __future__ import annotations

import re
from collections.abc import Callable
from os import PathLike

#: How a message names an option: ``{opt:samples_per_frame}``. ``str(error)`` shows the API
#: name (``samples_per_frame``); the command line shows the flag (``--samples-per-frame``).
_OPTION = re.compile(r"\{opt:([a-z_]+)\}")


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
        return ": ".join(p for p in (self.file, self.where, message) if p)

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
