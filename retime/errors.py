"""The one error type retime reports to people: a file, what is wrong, and where."""

from __future__ import annotations

from os import PathLike


class RetimeError(Exception):
    """A problem with an input, an output or an option, shown to the user as one line.

    ``str(error)`` is ``"FILE: WHERE: MESSAGE"`` with the parts that are known.
    """

    def __init__(
        self, message: str, *, file: str | PathLike[str] | None = None, where: str | None = None
    ) -> None:
        super().__init__(message)
        self.message = message
        self.file = None if file is None else str(file)
        self.where = where

    def __str__(self) -> str:
        return ": ".join(p for p in (self.file, self.where, self.message) if p)

    def in_file(self, file: str | PathLike[str]) -> RetimeError:
        """This error with ``file`` filled in if it was not known where it was raised."""
        if self.file is None:
            self.file = str(file)
        return self


class UsageError(RetimeError):
    """An option that cannot be honoured (exit code 2 on the command line)."""
