"""Planning one asset: which tracks an operation changes, and why it leaves the others alone.

An operation (:mod:`retime.operations`) turns the tracks a reader found into a :class:`Plan`:
a :class:`Verdict` per track (it changes, its result would equal it, or it is left alone,
each but the first with its reason), what it measured of each track (an :class:`Outcome`
of the operation's own kind) and the new tracks the writer is to store. Planning is pure: no
file is read or written here, so ``inspect``, the report and a dry run see exactly the
verdicts that the real run acts on.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Protocol

from .errors import name_options, opt
from .hermite.warp import TimeWarp
from .track import STEP, Track


class State(str, enum.Enum):
    """What an operation does to a track. The values are the names of the lists of a
    file's tracks in ``--json`` (a ``str``, so that a result stays plain data for JSON)."""

    CHANGED = "changed"
    #: the operation would change it, but its result equals it (counted apart)
    UNCHANGED = "unchanged"
    #: the operation leaves it alone for another reason
    LEFT_ALONE = "skipped"


@dataclass(frozen=True)
class Verdict:
    """What an operation does to one track, and why: for a track it leaves as it is the
    reason, for one it changes ``None`` or a note on how (:func:`changes_with`). Options in
    ``why`` are named ``{opt:NAME}`` (:func:`retime.errors.opt`)."""

    state: State
    why: str | None = None

    @property
    def changed(self) -> bool:
        return self.state is State.CHANGED

    @property
    def unchanged(self) -> bool:
        return self.state is State.UNCHANGED

    @property
    def text(self) -> str | None:
        """The reason as people read it (``None``: the track changes as asked): an unchanged
        track's says so first, ``unchanged: why``."""
        if self.state is State.UNCHANGED:
            return f"{UNCHANGED_TEXT}: {self.why}"
        return self.why


#: How people read the reason of an unchanged track: it begins with this.
UNCHANGED_TEXT = "unchanged"

#: The verdict of a track the operation changes.
CHANGES = Verdict(State.CHANGED)


def changes_with(note: str) -> Verdict:
    """The verdict of a track that changes, otherwise than asked for the reason ``note``
    (``--interpolation linear``: written cubic, as moved)."""
    return Verdict(State.CHANGED, note)


def unchanged(why: str) -> Verdict:
    """The verdict of a track whose result would equal it: it is not counted as changed,
    nor as skipped."""
    return Verdict(State.UNCHANGED, why)


def left_alone(why: str) -> Verdict:
    """The verdict of a track the operation does not change, for reason ``why``."""
    return Verdict(State.LEFT_ALONE, why)


def is_unchanged(verdict: Verdict | str | None) -> bool:
    """Whether ``verdict`` says the track's result equals it."""
    return isinstance(verdict, Verdict) and verdict.unchanged


def verdict(reason: Verdict | str | None) -> Verdict:
    """The verdict of a reason as operations give it: ``None`` for a track that changes, a
    :class:`Verdict`, or the text of why the track is left alone."""
    if reason is None:
        return CHANGES
    if isinstance(reason, Verdict):
        return reason
    return left_alone(reason)


def parse_reason(reason: str | None) -> Verdict:
    """The verdict of a reason given as text by a format (:meth:`retime.formats.base.Format
    .leaves_alone`), where a track whose result equals it says ``unchanged: why``."""
    prefix = f"{UNCHANGED_TEXT}: "
    if reason is not None and reason.startswith(prefix):
        return unchanged(reason[len(prefix) :])
    return verdict(reason)


class Reported(Protocol):
    """What an outcome reads of a track's report when it words it (the report itself,
    :class:`retime.results.TrackReport`, is built above operations and has these)."""

    @property
    def path(self) -> str: ...

    @property
    def keys(self) -> int: ...

    @property
    def changed(self) -> bool: ...

    @property
    def outcome(self) -> Outcome | None: ...


class Summary(NamedTuple):
    """An operation's part of the one line a file's result gets: ``{verb} {tracks} track(s)
    {detail}``, then how many tracks are unchanged if ``unchanged`` (and how many are left
    alone)."""

    tracks: int
    detail: str = ""
    unchanged: bool = True


class Outcome(Mapping[str, Any]):
    """What an operation measured of one track's result: a frozen dataclass of the
    operation's own kind (:data:`Operation.OUTCOME`), which says itself how people and JSON
    see it. It reads as the mapping of its JSON form too (``outcome["keys_after"]``).

    The class methods speak for every track of the operation, outcome or not: its part of a
    file's summary line and its cell in ``inspect``'s table, when it is forecast there."""

    #: the heading of ``inspect``'s column for this operation's forecast (``None``: the
    #: operation is not forecast there)
    COLUMN: ClassVar[str | None] = None

    def to_json(self, name: Callable[[str], str] = str) -> dict[str, Any]:
        """The JSON form (numbers that are not finite are ``None``), options in its text
        called ``name(api_name)``."""
        return dataclasses.asdict(self)  # type: ignore[call-overload, no-any-return]

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        """One line for people (``--dry-run -v``), options called ``name(api_name)``."""
        return ""

    @classmethod
    def summary(cls, tracks: Sequence[Reported]) -> Summary:
        """The operation's part of the summary line of a file with these tracks."""
        return Summary(sum(t.changed for t in tracks))

    @classmethod
    def cell(
        cls, verdict: Verdict, outcome: Outcome | None, name: Callable[[str], str] = str
    ) -> str:
        """What the operation would do to a track, for ``inspect``'s table."""
        return "-"

    def __getitem__(self, key: str) -> Any:
        return self.to_json()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.to_json())

    def __len__(self) -> int:
        return len(self.to_json())


def reason_for(verdict: Verdict, name: Callable[[str], str] = str) -> str | None:
    """``verdict``'s reason for people, each option called ``name(api_name)``."""
    text = verdict.text
    return None if text is None else name_options(text, name)


class Scope(str, enum.Enum):
    """What a time warp moves besides the tracks it lists (:class:`Warp`)."""

    #: the other animated properties of the lead's object
    OBJECT = "object"
    #: every animated property of the lead's rig (a glTF skin's joints, a USD SkelAnimation)
    RIG = "rig"
    #: every animated property of the lead's clip (glTF: its animation; USD: the stage)
    CLIP = "clip"
    #: every animated property of the asset, in all its clips (USD: the stage, one clip)
    ASSET = "asset"


@dataclass(frozen=True)
class Warp:
    """A time warp a plan applies to the asset: the clock ``W`` (old time to new time) that
    retimed the tracks ``moved``, and through which a format's writer moves, within
    ``scope``, what is animated but no track of the asset (USD's other xform ops), so that
    nothing animated falls out of step.

    Attributes:
        clock: ``W``, piecewise linear through the lead's old and new key times.
        moved: the indices, among the asset's tracks, of the tracks it retimed, the lead's
            among them; a track the reader could not make a curve of but whose keys its
            format can move in time (:attr:`retime.track.Track.follows`) is moved by the
            writer, with its object.
        scope: what else it moves (:class:`Scope`).
        lead: the track whose retiming made it, for people (``Mover translation``).
    """

    clock: TimeWarp
    moved: tuple[int, ...]
    scope: Scope = Scope.OBJECT
    lead: str = ""


class Plan(NamedTuple):
    """What an operation does to one asset.

    Attributes:
        verdicts: one per track of the asset, in its order.
        changed: the new tracks, each with the ``source`` of the track it replaces, in the
            order of the tracks they replace.
        outcomes: per track, what the operation measured of its result (``reduce``: the
            keys kept, the worst deviation), or ``None``; empty if it measures nothing.
        warps: the time warps that retimed tracks (``even``), each naming the tracks it
            moved (:class:`Warp`); empty for an operation that keeps the key times.
    """

    verdicts: Sequence[Verdict]
    changed: list[Track]
    outcomes: Sequence[Outcome | None] = ()
    warps: Sequence[Warp] = ()

    @classmethod
    def of(
        cls,
        reasons: Sequence[Verdict | str | None],
        changed: list[Track],
        outcomes: Sequence[Outcome | None] = (),
        warps: Sequence[Warp] = (),
    ) -> Plan:
        """The plan of reasons as operations collect them (:func:`verdict`)."""
        return cls([verdict(r) for r in reasons], changed, outcomes, warps)

    @property
    def reasons(self) -> list[str | None]:
        """Each track's reason as people read it (``None``: it changes)."""
        return [v.text for v in self.verdicts]

    def changed_warps(self) -> list[Warp | None]:
        """Per track of :attr:`changed`, the warp that moved it, or ``None``."""
        if not self.warps:
            return [None] * len(self.changed)
        of = {i: warp for warp in self.warps for i in warp.moved}
        return [of.get(i) for i, v in enumerate(self.verdicts) if v.changed]

    def settled(self, written: Sequence[str | None]) -> Plan:
        """This plan with the changed tracks that the writer would not write left alone:
        ``written[k]`` is why ``changed[k]`` is not written (text, ``unchanged: why`` for
        one whose output would equal it: :func:`parse_reason`), or ``None`` to write it
        (:meth:`retime.formats.base.Format.leaves_alone`). ``changed[k]`` replaces the
        ``k``-th track that changes."""
        if not any(written):
            return self
        verdicts = list(self.verdicts)
        outcomes = list(self.outcomes)
        kept = []
        changing = [i for i, v in enumerate(verdicts) if v.changed]
        for i, track, why in zip(changing, self.changed, written, strict=True):
            if why is None:
                kept.append(track)
            else:
                verdicts[i] = parse_reason(why)
                if outcomes:
                    outcomes[i] = None
        return Plan(verdicts, kept, outcomes, self.warps)


class Operation(Protocol):
    """A per-file operation: a module of :mod:`retime.operations` with these members."""

    #: the command's name (``smooth``) and what its summary line says it did (``smoothed``)
    NAME: str
    VERB: str
    #: the dataclass of its options (:mod:`retime.options`)
    OPTIONS: type
    #: the class of what it measures of each track (:class:`Outcome`)
    OUTCOME: type[Outcome]
    #: the format write options it always writes with (``reduce``: USD splines), by name
    FIXED_OUTPUT: Mapping[str, Any]
    #: the command's one line in ``retime --help``, its description and its examples
    HELP: str
    DESCRIPTION: str
    EXAMPLES: str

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

    The reasons every operation shares: what the reader could not make a curve of (but for
    ``reduce``, a track only it changes: :attr:`Track.reduce_only`, the reason any other
    operation gets), a path not chosen, STEP keys unless asked for, a single key. ``verb`` is
    the operation's
    name, for the hint on STEP keys.
    """
    if track.reduce_only:
        if verb != "reduce":
            return track.reduce_only
    elif track.unsupported:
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
