"""What an operation reports: per track, per file, per batch (plain data, for people and JSON)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ._lazy import module
from .errors import name_options
from .plan import Outcome, State, Verdict, reason_for, verdict
from .track import Track

np = module("numpy")


@dataclass(frozen=True)
class Forecast(Mapping[str, Any]):
    """What another operation would do to a track, only planned (``inspect``): its verdict
    and what it measured. It reads as the mapping of its JSON form (``changes``, ``reason``
    and the outcome's own entries)."""

    operation: str
    verdict: Verdict
    outcome: Outcome | None = None

    def to_json(self, name: Callable[[str], str] = str) -> dict[str, Any]:
        """The JSON form, options in the reason called ``name(api_name)``."""
        doc = {"changes": self.verdict.changed, "reason": reason_for(self.verdict, name)}
        return {**doc, **(self.outcome.to_json(name) if self.outcome is not None else {})}

    def __getitem__(self, key: str) -> Any:
        return self.to_json()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.to_json())

    def __len__(self) -> int:
        return len(self.to_json())


@dataclass(frozen=True)
class TrackReport:
    """One track of a file: what it is, and what the operation does to it (if it does not
    change it, why).

    ``outcome`` is what the operation measured of its result (``reduce``: keys kept, worst
    deviation, bytes); ``forecasts`` what other operations would do (``inspect``: ``reduce``
    and ``even``), by operation, which are not part of the track's verdict (nor of
    equality). ``tangents`` compares a cubic track's authored tangents with the rule's
    (``inspect``: :func:`retime.measures.tangents.compare_tangents`), also outside equality.
    ``loop`` says whether the track's clip is a loop (``inspect``:
    :func:`retime.measures.loops.clip_loops`), ``None`` where not measured.
    """

    target: str
    path: str
    label: str
    interpolation: str
    keys: int
    start: float | None
    end: float | None
    min_interval: float | None
    max_interval: float | None
    verdict: Verdict
    outcome: Outcome | None = None
    forecasts: Mapping[str, Forecast] = field(default_factory=dict, compare=False)
    tangents: dict[str, dict[str, float]] | None = field(default=None, compare=False)
    loop: bool | None = field(default=None, compare=False)

    @property
    def state(self) -> State:
        return self.verdict.state

    @property
    def changed(self) -> bool:
        """Whether the operation changes the track."""
        return self.verdict.changed

    @property
    def unchanged(self) -> bool:
        """Whether the operation's result is the track itself (:func:`retime.plan.unchanged`):
        it is not counted as changed, nor as skipped."""
        return self.verdict.unchanged

    @property
    def note(self) -> str | None:
        """Why the operation leaves the track alone, options named ``{opt:NAME}``."""
        return self.verdict.text

    @property
    def reason(self) -> str | None:
        """Why the operation leaves the track alone (``None``: it changes it)."""
        return reason_for(self.verdict)

    def describe(self, name: Callable[[str], str] = str) -> str | None:
        """:attr:`reason` with each option called ``name(api_name)`` (the CLI: its flag)."""
        return reason_for(self.verdict, name)

    def to_json(self, name: Callable[[str], str] = str) -> dict[str, Any]:
        """The JSON form of the track and its verdict (``--json``), options in the reason
        called ``name(api_name)``; forecasts and tangents are ``inspect``'s own entries."""
        doc: dict[str, Any] = {k: getattr(self, k) for k in _JSON_FIELDS}
        doc["outcome"] = None if self.outcome is None else self.outcome.to_json(name)
        doc["reason"] = self.describe(name)
        return doc

    @classmethod
    def of_tracks(
        cls,
        tracks: Sequence[Track],
        reasons: Sequence[Verdict | str | None],
        outcomes: Sequence[Outcome | None] = (),
    ) -> list[TrackReport]:
        """The report of each track, with the operation's verdict (or the reason it leaves it
        alone, ``None``: it changes it, :func:`retime.plan.verdict`). Spans and intervals
        come from a few numpy passes over many tracks at once (one pass per track took 0.1 s
        of a 10,000-track file), a block of about :data:`_SPAN_KEYS` keys at a time (whole
        arrays of every key were the largest memory of a run on long tracks; blocks of a few
        MB are memory a worker's allocator reuses, :mod:`retime._memory`, where larger ones
        were fresh pages)."""
        if not tracks:
            return []
        first, final, min_gap, max_gap = [], [], [], []
        block: list[Track] = []
        size = 0
        for track in tracks:
            block.append(track)
            size += track.keys
            if size >= _SPAN_KEYS:
                _spans(block, first, final, min_gap, max_gap)
                block, size = [], 0
        if block:
            _spans(block, first, final, min_gap, max_gap)

        def number(x: float) -> float | None:
            return None if x != x else x  # NaN: no such key or interval

        return [
            cls(
                target=track.target,
                path=track.path,
                label=track.label or track.path,
                interpolation=track.interpolation,
                keys=track.keys,
                start=number(a),
                end=number(b),
                min_interval=number(lo),
                max_interval=number(hi),
                verdict=verdict(reason),
                outcome=outcome,
            )
            for track, reason, outcome, a, b, lo, hi in zip(
                tracks,
                reasons,
                outcomes or [None] * len(tracks),
                first,
                final,
                min_gap,
                max_gap,
                strict=True,
            )
        ]


#: What :meth:`TrackReport.to_json` holds before the outcome and the reason.
_JSON_FIELDS = (
    "target",
    "path",
    "label",
    "interpolation",
    "keys",
    "start",
    "end",
    "min_interval",
    "max_interval",
    "changed",
)

#: Keys of the tracks whose spans :meth:`TrackReport.of_tracks` measures together (2 MB
#: of float64 times: below :data:`retime._memory.MMAP_BYTES`).
_SPAN_KEYS = 1 << 18


def _spans(
    tracks: Sequence[Track],
    first: list[float],
    final: list[float],
    min_gap: list[float],
    max_gap: list[float],
) -> None:
    """Append each track's first and last key time and its shortest and longest interval
    (NaN where it has no such key or interval) to the four lists."""
    keys = np.fromiter((t.keys for t in tracks), np.intp, len(tracks))
    ends = np.cumsum(keys)
    starts = ends - keys
    # float64 as the tracks read them, made here from the keys as given (glTF: float32).
    times = np.concatenate([t.key_times for t in tracks], dtype=np.float64)
    gaps = np.diff(times, append=np.nan)  # gaps[i] follows key i...
    last = ends[keys > 0] - 1  # ...except at a track's last key, where it leaves the track
    low, high = gaps.copy(), gaps
    low[last], high[last] = np.inf, -np.inf
    spaced = np.flatnonzero(keys > 1)
    shortest = np.full(len(tracks), np.nan)
    longest = np.full(len(tracks), np.nan)
    if spaced.size:
        shortest[spaced] = np.minimum.reduceat(low, starts[spaced])
        longest[spaced] = np.maximum.reduceat(high, starts[spaced])
    padded = np.append(times, np.nan)  # a track without keys starts and ends at NaN
    first += padded[np.where(keys > 0, starts, times.size)].tolist()
    final += padded[np.where(keys > 0, ends - 1, times.size)].tolist()
    min_gap += shortest.tolist()
    max_gap += longest.tolist()


@dataclass
class FileResult:
    """What happened to one file: its tracks, where the output went, how long it took."""

    input: str
    output: str | None
    tracks: list[TrackReport] = field(default_factory=list)
    seconds: float = 0.0
    failure: str | None = field(default=None, repr=False)
    dry_run: bool = False
    #: the failure is an option this file cannot honour (the command line exits 2)
    usage_error: bool = field(default=False, repr=False)

    @property
    def error(self) -> str | None:
        """The error line if the file failed, else ``None``."""
        return None if self.failure is None else name_options(self.failure)

    def describe_error(self, name: Callable[[str], str] = str) -> str | None:
        """:attr:`error` with each option called ``name(api_name)`` (the CLI: its flag)."""
        return None if self.failure is None else name_options(self.failure, name)

    @property
    def changed(self) -> int:
        return sum(t.changed for t in self.tracks)

    @property
    def unchanged(self) -> int:
        """Tracks the operation would change, but whose result equals them."""
        return sum(t.unchanged for t in self.tracks)

    @property
    def skipped(self) -> int:
        """Tracks the operation leaves alone for another reason."""
        return sum(t.state is State.LEFT_ALONE for t in self.tracks)


@dataclass
class BatchResult:
    """The results of many files, in input order, with counts for a summary."""

    files: list[FileResult]
    seconds: float = 0.0
    #: inputs left out because their output was newer (``skip_existing``)
    up_to_date: int = 0

    @property
    def failed(self) -> int:
        return sum(f.failure is not None for f in self.files)

    @property
    def succeeded(self) -> int:
        return len(self.files) - self.failed
