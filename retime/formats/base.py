"""What every file format provides: a reader into tracks and a writer of changed tracks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..options import Limits
from ..plan import Plan
from ..track import Track


@dataclass
class Asset:
    """A file as read: its tracks, and the format's own handle on everything else.

    ``meters_per_unit`` is the length of one unit of the file's positions (glTF: 1; USD:
    the stage's ``metersPerUnit``). ``seconds_per_unit`` is the length of one unit of its
    key times, in seconds (glTF: 1; USD: ``1 / timeCodesPerSecond``).
    ``frames_per_second`` is the file's frame rate, if it has one (USD: ``framesPerSecond``;
    glTF has none). ``document`` is
    whatever the format's writer needs to save the file back losslessly (the glTF JSON and
    buffers, the USD stage and layers); nothing outside the format looks inside it.
    ``hierarchy``, if the format has one, gives the file's node tree
    (:class:`retime.measures.hierarchy.Hierarchy`, or ``None``), built when first called:
    what an error budget in object space is measured on.
    """

    path: Path
    tracks: list[Track]
    document: Any = field(default=None, repr=False)
    limits: Limits = field(default_factory=Limits, repr=False)
    meters_per_unit: float = 1.0
    seconds_per_unit: float = 1.0
    frames_per_second: float | None = None
    hierarchy: Callable[[], Any] | None = field(default=None, repr=False)

    @property
    def frame(self) -> float | None:
        """The length of a frame in the unit of the key times, if the file has a frame rate."""
        if self.frames_per_second is None:
            return None
        return 1.0 / (self.frames_per_second * self.seconds_per_unit)


class Format(Protocol):
    """A file format: a module (or object) with these members."""

    NAME: str
    SUFFIXES: tuple[str, ...]

    def read(self, path: Path, limits: Limits | None = None) -> Asset:
        """Read every animated track of the file at ``path``, within ``limits``.

        Raises :class:`retime.errors.RetimeError` naming the file and the problem.
        """
        ...

    def leaves_alone(self, asset: Asset, plan: Plan, output: Any) -> list[str | None]:
        """Per track of ``plan.changed``, why writing it with ``output`` would leave the file's
        animation as it is (starting ``unchanged:``, :func:`retime.plan.unchanged`) or cannot
        be done, or ``None`` to write it. Such tracks are reported left alone and not written
        (:meth:`retime.plan.Plan.settled`).
        """
        ...

    def write(self, asset: Asset, plan: Plan, dst: Path, output: Any) -> None:
        """Write ``asset`` to ``dst`` with the changed tracks of ``plan`` replacing the
        originals, and what its time warps move (:attr:`retime.plan.Plan.warps`) moved with
        them.

        Each changed track is an original track of ``asset`` (same ``source``) with new
        slopes, or new keys; with none, a format may copy the input's bytes. ``output`` is
        an instance of the format's write options (``None`` for a format without any); the
        limits are the asset's own (:attr:`Asset.limits`). No writer reads an operation's
        options: what it must know of the operation's intent is in the plan. Writing is
        atomic: on error nothing is left at ``dst``. The input file is never modified.
        """
        ...
