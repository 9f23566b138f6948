"""Named choices (tangent rules, end conditions, continuities) that options refer to by name.

A registry is a ``dict`` from name to function, filled by its decorator where each function
is defined, with a one-line summary per name. Everything that lists or checks the choices
(the command-line help and validation, the API's option checks, the Hermite functions)
reads the registry, so adding a choice touches only the module that defines it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

F = TypeVar("F", bound=Callable[..., object])


class Registry(dict[str, F], Generic[F]):
    """Functions registered by name, with a summary each; ``kind`` names them in messages."""

    def __init__(self, kind: str) -> None:
        super().__init__()
        self.kind = kind
        self.summaries: dict[str, str] = {}

    def register(self, name: str, summary: str = "") -> Callable[[F], F]:
        """A decorator that registers the function under ``name``."""

        def add(func: F) -> F:
            self[name] = func
            self.summaries[name] = summary
            return func

        return add

    def choose(self, name: object) -> F:
        """The function registered as ``name``, or a ValueError listing the choices."""
        try:
            return self[name]  # type: ignore[index]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown `{self.kind}` {name!r}; choose one of: {', '.join(sorted(self))}"
            ) from None

    def describe(self) -> str:
        """The choices for people, in registration order: ``a (summary), b or c``."""
        names = [f"{n} ({s})" if s else n for n, s in self.summaries.items()]
        return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
