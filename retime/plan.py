"""Planning one asset: which tracks an operation changes, and why it leaves the others alone.

An operation (:mod:`retime.operations`) turns the tracks a reader found into a :class:`Plan`:
a reason per track it leaves alone (``None`` for a track it changes) and the new tracks the
writer is to store. Planning is pure: no file is read or written here, so ``inspect``, the
report and a dry run see exactly the verdicts that the real run acts on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

from .errors import opt
from .track import STEP, Track

#: How the reason of a track left alone begins when the operation's result would be the track
#: itself (its output equals its input): such a track is reported unchanged.
UNCHANGED = "unchanged"


def unchanged(why: str) -> str:
    """The reason for a track whose result equals it: ``unchanged: why``."""
    return f"{UNCHANGED}: {why}"


def is_unchanged(reason: str | None) -> bool:
    """Whether a reason (:func:`unchanged`) says the track's result equals it."""
    return reason is not None and reason.startswith(f"{UNCHANGED}:")


class Plan(NamedTuple):
    """What an operation does to one asset.

    Attributes:
        reasons: one per track of the asset, in its order: why the track is left alone, or
            ``None`` if it changes. Options are named ``{opt:NAME}`` (:func:`retime.errors.opt`).
        changed: the new tracks, each with the ``source`` of the track it replaces.
        outcomes: per track, what the operation measured of its result (``reduce``: the
            keys kept, the worst deviation), or ``None``; empty if it measures nothing.
    """

    reasons: list[str | None]
    changed: list[Track]
    outcomes: Sequence[dict[str, Any] | None] = ()

    def settled(self, written: Sequence[str | None]) -> Plan:
        """This plan with the changed tracks that the writer would not write left alone:
        ``written[k]`` is why ``changed[k]`` is not written, or ``None`` to write it
        (:meth:`retime.formats.base.Format.leaves_alone`). ``changed[k]`` replaces the
        ``k``-th track whose reason is ``None``."""
        if not any(written):
            return self
        reasons = list(self.reasons)
        outcomes = list(self.outcomes)
        kept = []
        changing = [i for i, reason in enumerate(reasons) if reason is None]
        for i, track, why in zip(changing, self.changed, written, strict=True):
            if why is None:
                kept.append(track)
            else:
                reasons[i] = why
                if outcomes:
                    outcomes[i] = None
        return Plan(reasons, kept, outcomes)


class Operation(Protocol):
    """A per-file operation: a module of :mod:`retime.operations` with these members."""

    #: the command's name (``smooth``) and what its summary line says it did (``smoothed``)
    NAME: str
    VERB: str
    #: the dataclass of its options (:mod:`retime.options`)
    OPTIONS: type

    def plan(
        self,
        tracks: Sequence[Track],
        options: Any,
        *,
        meters_per_unit: float = 1.0,
        frame: float | None = None,
    ) -> Plan:
        """Decide what the operation does to ``tracks`` (all the tracks of one asset, whose
        positions are in units of ``meters_per_unit`` metres and whose frames are ``frame``
        time units long, ``None`` if the file has no frame rate)."""
        ...


def selection_reason(
    track: Track, paths: Sequence[str], include_step: bool, verb: str
) -> str | None:
    """Why a track is not among those an operation was asked to change, or ``None``.

    The reasons every operation shares: what the reader could not make a curve of, a path
    not chosen, STEP keys unless asked for, a single key. ``verb`` is the operation's
    name, for the hint on STEP keys.
    """
    if track.unsupported:
        return track.unsupported
    if track.path not in paths:
        if track.path == "pointer":  # glTF's KHR_animation_pointer: no --paths selects it
            return "KHR_animation_pointer channels are kept as they are"
        return f"{track.path} not selected ({opt('paths')})"
    if track.interpolation == STEP and not include_step:
        return f"STEP interpolation ({opt('include_step')} to {verb} it)"
    if track.keys < 2:
        return "single key"
    return None
