"""``even``: move key times so that translation has an even speed, and move the rest alike.

Tracks are grouped by what shares one time warp (:attr:`retime.options.EvenOptions.warp`):
the tracks of one object in one animation (a glTF node in one animation, a USD prim), where
the objects of one rig (a glTF skin's joints, a USD SkelAnimation) are one object; with
``warp="joint"`` every joint on its own; with ``warp="animation"`` all the tracks of one
animation (a USD stage is one); with ``warp="scene"`` all the tracks of the file. Each group
has a *lead*, a translation track: the object's first translation that can be evened (a
rig's topmost), or the translation of the object named ``lead``. Its
key values and their order, and its first and last key time, stay; its interior key times
become those at which the curve through the keys (the options' tangents, by default
frame-aware with one slope per key) has an even speed (:func:`retime.hermite.even.even_times`),
and it is written as a cubic track with those tangents. The lead's old and new key times
define a time warp (:class:`retime.hermite.warp.TimeWarp`) that moves every other track of the
group (rotation, scale, weights, another translate op) so that at each new time it shows what
it showed at the corresponding old time.

Speed is measured as the report measures it (:data:`retime.measures.metrics.SPEED_CV`), for the
file as it plays now, for the same tangents at the old times (what tangents alone achieve) and
after. Where the result is still uneven the outcome says why: a path that turns sharply at a
key must slow down there, whatever its timing.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar, NamedTuple

from .._lazy import module
from ..errors import RetimeError, UsageError, name_options, opt, quote
from ..hermite import hermite_slopes
from ..hermite.even import (
    Evening,
    chord_turns,
    derivative_planes,
    even_closed,
    segment_derivatives,
    snap_times,
)
from ..hermite.even import even_times as solve
from ..hermite.playback import as_stored, hermite_basis_derivative
from ..hermite.warp import Keys, TimeWarp, deviation, warp_keys
from ..options import LED_SCOPES, EvenOptions
from ..plan import (
    Outcome,
    Plan,
    Reported,
    Scope,
    Summary,
    Verdict,
    Warp,
    is_unchanged,
    unchanged,
)
from ..track import CUBIC, STEP, Track

np = module("numpy")
# The speed measure the report shows too, so that ``even`` and the report agree on what "even"
# means.
metrics = module("retime.measures.metrics")
loops = module("retime.measures.loops")

NAME = "even"
VERB = "evened"
OPTIONS = EvenOptions
FIXED_OUTPUT: dict[str, object] = {}

HELP = "move key times so that translation has an even speed, and the rest with it"
DESCRIPTION = (
    "Retime the translation keys of each node (USD: prim) so that its speed is even: arc "
    "length per segment proportional to duration, with the frame-aware tangents written as "
    "cubic keys. Key values, their order and the first and last key time stay. The same time "
    "warp moves the node's other channels (rotation, scale, weights; USD: its other xform "
    "ops). Everything else in the file survives."
)
EXAMPLES = """\
examples:
  retime even flythrough.glb -o flythrough_even.glb
  retime even shot.usda -o shot_even.usda --usd-output spline
  retime even walk.glb -o walk_even.glb --hold 4,9 --snap-frames
  retime even rig.glb -o rig_even.glb --warp animation --lead Root
  retime even exports/ --dry-run -v

Key values, their order and the first and last key time stay; the interior key times move so
that each segment lasts in proportion to its arc length. Every other channel of an evened node
(USD: the other xform ops of its prim) moves with it through the same time warp. A path that
turns sharply at a key must slow down there: the output says so, with the speed CV before and
after and the sharpest turn.
"""

#: A speed CV at or below this is even; above it the outcome says why the track is not.
EVEN_CV = 0.1

#: A key turn at least this sharp is named as a reason the speed cannot be even.
SHARP_TURN_DEG = 60.0

#: New key times within this share of the track's span of its current ones (or within one
#: unit in the last place of the file's precision) are the times it has: the solver settles
#: to 1e-12 of a stretch, so evening an even track changes nothing.
SAME_TIMES = 1e-9

#: A speed CV that falls by less than this is no gain: the track is left as it is.
NO_GAIN = 1e-6

#: Slopes within this many units in the last place of the file's precision (of the track's
#: largest slope) are the slopes it has: times read back from a file are rounded, and so are
#: the slopes computed from them.
SAME_SLOPES_ULPS = 8

#: The closest two new key times may be, as a share of a frame (:func:`min_spacing`): a
#: tenth. Blender takes keys within 0.01 frame of each other for one and merges them on
#: import; a tenth leaves a margin of ten, and no frame is drawn inside an interval that
#: short.
MIN_KEY_SPACING = 0.1

#: Samples per block of tracks in :func:`speed_cvs` (bounds the temporaries).
SAMPLE_BLOCK = 1 << 17

#: Segments per block of a track longer than :data:`SAMPLE_BLOCK` samples in
#: :func:`speed_cvs`: a power of two, so that every block starts where the matrix products
#: of a whole track would group its rows (the same numbers).
SEGMENT_BLOCK = 1 << 11


def speed_cvs(times: Any, values: Any, in_slopes: Any, out_slopes: Any) -> Any:
    """The report's speed CV of each of many keyed Hermite tracks of one shape, ``(B,)``
    (``nan`` for one that never moves): :func:`retime.measures.metrics.speed_cv` of each track
    sampled as the report samples it, the velocities of a block of tracks computed at once.

    A long track's speeds are made a block of :data:`SEGMENT_BLOCK` segments at a time, one
    velocity component at a time (:func:`retime.hermite.even.derivative_planes`), and only
    the speeds kept: its velocities (three times the speeds, for a 100,000-key track 21 MB)
    never exist at once. The same numbers as sampling the whole track."""
    tracks, n = times.shape
    m = metrics.samples_per_segment(n - 1)
    u = np.linspace(0.0, 1.0, m)
    out = np.empty(tracks)
    if (n - 1) * m > SAMPLE_BLOCK:
        basis = np.stack(hermite_basis_derivative(u)[1:])
        for row in range(tracks):
            out[row] = _long_speed_cv(
                times[row], values[row], in_slopes[row], out_slopes[row], u, basis
            )
        return out
    rows = max(1, SAMPLE_BLOCK // ((n - 1) * u.size))
    for start in range(0, tracks, rows):
        block = slice(start, start + rows)
        dt = np.diff(times[block], axis=1)[..., None]
        at = times[block, :-1, None] + dt * u
        du = segment_derivatives(
            times[block], values[block], in_slopes[block], out_slopes[block], u
        )
        velocity = du / dt[..., None]
        for row in range(at.shape[0]):
            out[start + row] = metrics.speed_cv(at[row], velocity[row])
    return out


def _long_speed_cv(t: Any, v: Any, a: Any, b: Any, u: Any, basis: Any) -> float:
    """:func:`retime.measures.metrics.speed_cv` of one long track (:func:`speed_cvs`): each
    sample's speed ``|dP/du| / Δ_i`` a block of segments at a time, then
    :func:`retime.measures.metrics.speed_cv_of` of them all."""
    s = t.size - 1
    k = v.shape[-1]
    dt = np.diff(t)
    # the first and last sample times of each segment, as the whole track's samples have them
    first, last = t[:-1] + dt * u[0], t[:-1] + dt * u[-1]
    speed = np.empty((s, u.size))
    work = np.empty((k + 1, SEGMENT_BLOCK, u.size))  # reused: see derivative_planes
    for start in range(0, s, SEGMENT_BLOCK):
        keys = slice(start, min(s, start + SEGMENT_BLOCK) + 1)
        span = dt[start : start + SEGMENT_BLOCK, None]
        here = work[:, : span.shape[0]]
        planes = derivative_planes(t[keys], v[keys], a[keys], b[keys], basis, list(here[:k]))
        squares = speed[start : start + SEGMENT_BLOCK]
        for c, p in enumerate(planes):
            np.divide(p, span, out=p)  # the velocity's component
            if c == 0:
                np.multiply(p, p, out=squares)
            else:
                squares += np.multiply(p, p, out=here[k])
        np.sqrt(squares, out=squares)
    return metrics.speed_cv_of(last - first, float(last[-1] - first[0]), speed)


def _file_slopes(track: Track) -> tuple[Any, Any]:
    """The slopes of the motion as the file plays it: a cubic track's own, a LINEAR track's
    chords (the Hermite form of a straight segment)."""
    if track.interpolation == CUBIC and track.in_slopes is not None:
        return track.in_slopes, track.out_slopes
    chords = np.diff(track.values, axis=0) / np.diff(track.times)[:, None]
    zero = np.zeros_like(chords[:1])
    return np.concatenate([zero, chords]), np.concatenate([chords, zero])


def _number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _owner(track: Track) -> tuple[Hashable, Hashable]:
    return track.owner or (None, track.target)


def _lead_reason(track: Track, options: EvenOptions) -> str | None:
    """Why a translation track cannot be evened, or ``None``."""
    if track.unsupported:
        return track.unsupported
    if track.keys < 2:
        return "single key"
    if track.interpolation == STEP:
        return "STEP keys jump between held values: there is no speed to even"
    values = track.key_values
    if (values == values[:1]).all():
        return "it does not move: there is no speed to even"
    beyond = [k for k in options.hold if k >= track.keys]
    if beyond:
        return f"{opt('hold')} names key {beyond[0]}, but the track has keys 0..{track.keys - 1}"
    if track.keys == 2:
        return "two keys: no key time between the first and last to move"
    if sum(0 < k < track.keys - 1 for k in options.hold) == track.keys - 2:
        return f"every key keeps its time ({opt('hold')})"
    return None


class _Group(NamedTuple):
    """Tracks that share one warp: ``lead`` (an index, or ``None`` with the ``reason`` the
    group is left alone) and every member, the lead included."""

    lead: int | None
    members: list[int]
    reason: str | None = None
    scope: Scope = Scope.OBJECT


def _groups(tracks: Sequence[Track], options: EvenOptions) -> list[_Group]:
    """The groups of ``tracks`` (module docstring), in order of their first track."""
    found: dict[Hashable, list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        clip, obj = _owner(track)
        if options.warp == "scene":
            found[None].append(i)
        elif options.warp == "animation":
            found[clip].append(i)
        elif options.warp == "node" and track.rig is not None:
            found[clip, _Body(track.rig.name)].append(i)
        else:
            found[clip, obj].append(i)
    if options.warp not in LED_SCOPES:
        return [_object_group(tracks, members, options) for members in found.values()]
    if tracks and not any(_is_lead(t, options) for t in tracks):
        raise RetimeError(f"no animated translation of {quote(options.lead)} ({opt('lead')})")
    return [_animation_group(tracks, members, options) for members in found.values()]


class _Body(NamedTuple):
    """The object a rig's parts are grouped as (never equal to an object of a track)."""

    rig: Hashable


def _check_hold(tracks: Sequence[Track], options: EvenOptions) -> None:
    """Refuse ``hold`` key numbers beyond the last key of every translation that could lead
    (a :class:`UsageError`: no track could honour them, and evening the rest would quietly
    do nothing). Where some translations are long enough, a shorter one is left alone with
    the reason instead (:func:`_lead_reason`)."""
    if not options.hold:
        return
    chosen = (
        (t for t in tracks if _is_lead(t, options))
        if options.warp in LED_SCOPES
        else (t for t in tracks if t.path == "translation")
    )
    keys = [t.keys for t in chosen if not t.unsupported and t.keys >= 2 and t.interpolation != STEP]
    if keys and options.hold[-1] >= max(keys):
        whose = "its translation has" if len(keys) == 1 else "its longest translation has"
        raise UsageError(
            f"{opt('hold')} takes key numbers 0..{max(keys) - 1} here ({whose} {max(keys)} "
            f"keys), got {options.hold[-1]}",
            option="hold",
        )


def _is_lead(track: Track, options: EvenOptions) -> bool:
    """Whether ``track`` is the translation of the object named by ``options.lead``."""
    return track.target == options.lead and track.path == "translation"


def _object_group(tracks: Sequence[Track], members: list[int], options: EvenOptions) -> _Group:
    """The group of one object's tracks, or of one rig's (led by its topmost joint whose
    translation can be evened: the rig's parts are one body, on one clock)."""
    moves = [i for i in members if tracks[i].path == "translation"]
    rig = options.warp == "node" and tracks[members[0]].rig is not None
    if rig:
        moves.sort(key=lambda i: _depth(tracks[i]))
    scope = Scope.RIG if rig else Scope.OBJECT
    whose = "its rig" if rig else "its object"
    for i in moves:
        if _lead_reason(tracks[i], options) is None:
            return _Group(i, members, scope=scope)
    if not moves:
        return _Group(None, members, f"no animated translation of {whose} to even", scope)
    if rig:
        return _Group(None, members, "no translation of its rig can be evened", scope)
    return _Group(None, members, "its object's translation is not evened", scope)


def _depth(track: Track) -> float:
    """How deep in its rig a track's object is (a part that is no joint: last)."""
    depth = None if track.rig is None else track.rig.depth
    return math.inf if depth is None else depth


def _animation_group(tracks: Sequence[Track], members: list[int], options: EvenOptions) -> _Group:
    leads = [i for i in members if _is_lead(tracks[i], options)]
    owners = {_owner(tracks[i]) for i in leads}
    if len({obj for _, obj in owners}) > 1:
        raise RetimeError(
            f"several animated objects are named {quote(options.lead)} ({opt('lead')})"
        )
    if len(owners) > 1:  # one object, animated in several animations of a scene warp
        raise RetimeError(
            f"{quote(options.lead)} ({opt('lead')}) is animated in {len(owners)} animations: "
            f"one clock for the scene needs one translation to lead it (use {opt('warp')} "
            "animation to even each animation on its own)"
        )
    scope = Scope.ASSET if options.warp == "scene" else Scope.CLIP
    if not leads:
        return _Group(
            None,
            members,
            f"no translation of {opt('lead')} {quote(options.lead)} in its animation",
            scope,
        )
    why = _lead_reason(tracks[leads[0]], options)
    if why is not None:
        return _Group(
            None, members, f"the translation of {opt('lead')} is not evened: {why}", scope
        )
    return _Group(leads[0], members, scope=scope)


def _held(options: EvenOptions, keys: int) -> Any:
    mask = np.zeros(keys, dtype=bool)
    mask[list(options.hold)] = True
    return mask


def _solve(
    group: Sequence[Track], options: EvenOptions, cyclic: bool, closing: Any = None
) -> list[Evening | str]:
    """:func:`retime.hermite.even.even_times` of tracks of one shape, together (``cyclic``:
    loops' leads, whose seam is a key like the others; ``closing``: with it, their seam
    intervals where their closing keys are implied, :func:`retime.hermite.even.even_closed`);
    a track whose keys cannot be evened (too close for their magnitude) gets the reason
    instead."""
    kw: dict[str, Any] = {
        "held": _held(options, group[0].keys),
        "rule": options.method,
        "ends": options.ends,
        "continuity": options.continuity,
    }

    def run(times: Any, values: Any, rows: Any) -> Evening:
        if closing is None:
            return solve(times, values, cyclic=cyclic, **kw)
        return even_closed(times, values, closing[rows], **kw)

    try:
        e = run(
            np.stack([t.times for t in group]),
            np.stack([t.values for t in group]),
            slice(None),
        )
        return [Evening(*(field[row] for field in e)) for row in range(len(group))]
    except ValueError:  # one track spoils the batch: solve each alone
        pass
    found: list[Evening | str] = []
    for row, track in enumerate(group):
        try:
            found.append(run(track.times, track.values, row))
        except ValueError as exc:
            found.append(f"cannot be evened: {str(exc).replace('`', '')}")
    return found


def _same_times(old: Any, new: Any, stored_as: str) -> bool:
    """Whether ``new`` key times are the ``old`` ones, to the solver's precision or to one
    unit in the last place of the file's (times read back from a file are rounded)."""
    ulp = np.abs(np.spacing(old.astype(stored_as))).astype(np.float64)
    return bool(np.all(np.abs(new - old) <= np.maximum(SAME_TIMES * (old[-1] - old[0]), ulp)))


def _stored_apart(times: Any, stored_as: str) -> bool:
    """Whether ``times`` stay strictly increasing once stored at the file's precision."""
    with np.errstate(over="ignore"):
        return bool((np.diff(times.astype(stored_as)) > 0).all())


def _same_slopes(track: Track, in_s: Any, out_s: Any) -> bool:
    """Whether ``track`` already is cubic with these slopes, at the file's precision."""
    if track.interpolation != CUBIC or track.in_slopes is None or track.out_slopes is None:
        return False
    old = np.concatenate([track.in_slopes, track.out_slopes])
    new = np.concatenate([in_s, out_s])
    slack = SAME_SLOPES_ULPS * np.finfo(np.dtype(track.stored_as)).eps * np.abs(new).max()
    return bool(np.all(np.abs(old - new) <= slack))


def _why_uneven(outcome: dict[str, Any], values: Any, options: EvenOptions) -> str | None:
    """Why the evened speed is not even (a CV above :data:`EVEN_CV`, or a solve that did not
    settle), in words; ``None`` if it is even."""
    causes = []
    if not outcome["converged"]:
        causes.append(
            f"the key times did not settle in {outcome['iterations']} iterations (last change "
            f"{outcome['last_change']:.2g} of a stretch)"
        )
    cv = outcome["speed_cv_after"]
    if cv is None or cv <= EVEN_CV:
        return "; ".join(causes) or None
    if outcome["turn_deg"] >= SHARP_TURN_DEG:
        causes.append(
            f"the path turns {outcome['turn_deg']:.0f}° at key {outcome['turn_key']} "
            f"(t={outcome['turn_time']:g}) and must slow down there"
        )
    chords = np.linalg.norm(np.diff(values, axis=0), axis=1)
    still = np.flatnonzero(chords <= 1e-9 * chords.max())
    if still.size:
        causes.append(f"it stops between keys {still[0]} and {still[0] + 1} (a repeated value)")
    if options.ends == "zero":
        causes.append(f"{opt('ends')} zero starts and ends at rest")
    if options.hold:
        causes.append(f"the held keys keep their times ({opt('hold')})")
    unsnapped = outcome["speed_cv_unsnapped"]
    if unsnapped is not None and unsnapped <= EVEN_CV:
        causes.append(f"the rounding to frames ({opt('snap_frames')})")
    if not causes:
        causes.append("its speed varies within its segments")
    return "; ".join(causes)


def _cv(x: float | None) -> str:
    return "-" if x is None else f"{x:.2g}"


def _worst(tracks: Sequence[Reported]) -> str:
    """The largest deviation of the warped tracks through the warp, per unit, for the
    summary line (``" (within 0.049° and 2.1e-07 m of the original)"``), and how many are
    beyond their tolerance; empty without a measured one."""
    worst: dict[str, float] = {}
    beyond = 0
    for t in tracks:
        o = t.outcome
        if t.changed and isinstance(o, Warped) and o.max_error is not None:
            unit = ERROR_UNITS.get(t.path, "")
            worst[unit] = max(worst.get(unit, 0.0), o.max_error)
            beyond += o.beyond
    if not worst:
        return ""
    units = [u for u in ERROR_UNITS.values() if u in worst] + [
        u for u in worst if u not in ERROR_UNITS.values()
    ]
    within = " and ".join(f"{worst[u]:.2g}{u}" for u in units)
    over = f"; {beyond} beyond tolerance (why: --dry-run -v)" if beyond else ""
    return f" (within {within} of the original{over})"


class EvenOutcome(Outcome):
    """What ``even`` measured of a track: :class:`Evened` for a lead, :class:`Warped` for a
    track moved with one."""

    COLUMN: ClassVar[str | None] = "even: speed CV"

    @classmethod
    def summary(cls, tracks: Sequence[Reported]) -> Summary:
        """The tracks evened, with their speed CV before and after (the median over
        several), and the tracks warped with them."""
        if not any(isinstance(t.outcome, Evened) for t in tracks):
            return super().summary(tracks)
        leads = [t.outcome for t in tracks if t.changed and isinstance(t.outcome, Evened)]
        moved = sum(t.changed for t in tracks) - len(leads)
        parts = []
        cvs = [(o.speed_cv_before, o.speed_cv_after) for o in leads]
        cvs = [(a, b) for a, b in cvs if a is not None and b is not None]
        if cvs:
            before, after = (sorted(x)[(len(x) - 1) // 2] for x in zip(*cvs, strict=True))
            median = " median" if len(cvs) > 1 else ""
            parts.append(f"speed CV{median} {before:.2g} -> {after:.2g}")
        uneven = sum(bool(o.limit_note) for o in leads)
        if uneven:  # never pretend: say how many are still uneven, and where to read why
            parts.append(f"{uneven} cannot be even (why: --dry-run -v)")
        speed = f" ({'; '.join(parts)})" if parts else ""
        warped = f", warped {moved} with {'them' if len(leads) > 1 else 'it'}" if moved else ""
        return Summary(len(leads), speed + warped + _worst(tracks))

    @classmethod
    def cell(
        cls, verdict: Verdict, outcome: Outcome | None, name: Callable[[str], str] = str
    ) -> str:
        """What ``even`` would do to a track: a lead's speed CV before and after."""
        reason = name_options(verdict.text or "", name)
        if isinstance(outcome, Evened):
            text = f"{_cv(outcome.speed_cv_before)} -> {_cv(outcome.speed_cv_after)}"
            if outcome.limit_note:
                text += f" (cannot be even: {outcome.describe_limit(name)})"
            return text if verdict.changed else f"{text}: {reason}"
        if verdict.changed:
            return "warped"
        return f"no: {reason}"


@dataclass(frozen=True, eq=False)
class Evened(EvenOutcome):
    """A lead: its speed CV as the file plays it (``before``), with the rule's tangents at
    the old times (``tangents``), after, and before rounding to frames (``unsnapped``); its
    sharpest key turn; its new key times; how the solve went; and why it cannot be even
    (``limit_note``, options named ``{opt:NAME}``; ``None`` if it is even: :attr:`limit`
    is the same for people, and JSON has it as ``limit``)."""

    speed_cv_before: float | None
    speed_cv_tangents: float | None
    speed_cv_after: float | None
    speed_cv_unsnapped: float | None
    turn_deg: float
    turn_key: int | None
    turn_time: float | None
    times_after: list[float]
    iterations: int
    converged: bool
    last_change: float
    limit_note: str | None

    @property
    def limit(self) -> str | None:
        """Why the track cannot be even, options called by their API names (``hold``)."""
        return self.describe_limit()

    def describe_limit(self, name: Callable[[str], str] = str) -> str | None:
        """:attr:`limit` with each option called ``name(api_name)`` (the CLI: its flag)."""
        return None if self.limit_note is None else name_options(self.limit_note, name)

    def to_json(self, name: Callable[[str], str] = str) -> dict[str, Any]:
        doc = super().to_json(name)
        doc["limit"] = self.describe_limit(name)
        del doc["limit_note"]
        return doc

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        text = f"speed CV {_cv(self.speed_cv_before)} -> {_cv(self.speed_cv_after)}"
        text += f"; tangents alone {_cv(self.speed_cv_tangents)}"
        if self.speed_cv_unsnapped is not None:
            text += f"; {_cv(self.speed_cv_unsnapped)} before rounding to frames"
        if self.turn_key is not None:
            text += f"; sharpest turn {self.turn_deg:.0f}° at key {self.turn_key}"
        if self.limit_note:
            text += f"; cannot be even: {self.describe_limit(name)}"
        return text


#: How each property's deviation is written after its number (the tolerance's unit).
ERROR_UNITS = {"rotation": "°", "translation": " m", "scale": " in scale", "weights": " in weight"}


def _error_text(path: str, error: float) -> str:
    return f"{error:.2g}{ERROR_UNITS.get(path, '')}"


@dataclass(frozen=True, eq=False)
class Warped(EvenOutcome):
    """A track moved with a lead (``warped_by`` names it): its keys before and after, and how
    far it plays from the original through the warp, ``max_error`` (the largest difference
    between the original at ``s`` and the moved track at ``W(s)``, at sub-frame times: in the
    unit of its tolerance, degrees, metres or the property's own; ``None`` for a rotation
    through a zero quaternion) against its ``tolerance``. None of these for a track without
    keys of its own that the writer moves (a kept USD op or array: ``keys_before`` is
    ``None``)."""

    warped_by: str
    keys_before: int | None = None
    keys_after: int | None = None
    max_error: float | None = None
    tolerance: float | None = None

    @property
    def beyond(self) -> bool:
        """Whether it plays further from the original than its tolerance: the keys that
        would bring it within are closer than ``even`` writes keys (a tenth of a frame), or
        the file's precision is coarser."""
        return (
            self.max_error is not None
            and self.tolerance is not None
            and self.max_error > self.tolerance
        )

    def to_json(self, name: Callable[[str], str] = str) -> dict[str, Any]:
        doc = super().to_json(name)
        return doc if self.keys_before is not None else {"warped_by": self.warped_by}

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        if self.keys_before is None:
            return f"warped with {self.warped_by}"
        text = f"warped with {self.warped_by}, {self.keys_before} -> {self.keys_after} keys"
        if self.max_error is not None:
            text += f", within {_error_text(track.path, self.max_error)} of the original"
        if self.beyond and self.tolerance is not None:
            text += (
                f" (beyond its tolerance {_error_text(track.path, self.tolerance)}: keys "
                "closer than a tenth of a frame, which even does not write, or a finer "
                "precision than the file's would be needed)"
            )
        return text


OUTCOME = EvenOutcome


class _Lead(NamedTuple):
    """One lead evened: its new track and warp, or the ``reason`` it is left alone (with the
    ``outcome`` where it was measured)."""

    track: Track | None
    warp: TimeWarp | None
    outcome: Evened | None
    reason: Verdict | str | None = None


def min_spacing(track: Track, frame: float | None, fps: float) -> float:
    """The closest two new key times of ``track`` may be: :data:`MIN_KEY_SPACING` of a
    ``frame``. Where that is ``None`` (glTF: no frame rate) a frame is ``1 / fps`` or
    the track's mean key interval, ``(t_last - t_first) / (keys - 1)``, whichever is
    shorter: the mean is the frame of an export sampled at every frame (at a rate above
    ``fps`` too), and a length that evening keeps (the first and last key stay), so that a
    second run finds the same spacing; a median would move with the new times. An evened
    pause (1 % of its stretch's mean interval) would otherwise land within Blender's 0.01
    frame on such a file. With ``snap_frames`` the keys are whole frames apart instead."""
    if frame is None:
        frame = min(1.0 / fps, float(track.times[-1] - track.times[0]) / (track.keys - 1))
    return MIN_KEY_SPACING * frame


def spaced(times: Any, held: Any, gap: float) -> Any:
    """``times`` with every interval at least ``gap`` long (where a stretch between held
    keys has room for it: else its intervals all become equal), the first and last and the
    held keys where they are.

    In each stretch the intervals shorter than ``gap`` are set to ``gap`` and the others
    scaled by one factor to keep the stretch's duration, repeated until none is short: the
    least change of the evened durations, in proportion, that keeps them apart."""
    t = np.asarray(times, dtype=np.float64)
    durations = np.diff(t)
    if durations.min() >= gap:
        return t
    out = t.copy()
    anchors = np.flatnonzero(held | (np.arange(t.size) == 0) | (np.arange(t.size) == t.size - 1))
    for a, b in itertools.pairwise(anchors):
        d = durations[a:b]
        total = t[b] - t[a]
        floor = min(gap, total / d.size)
        short = d < floor
        while short.any():
            free = total - floor * short.sum()
            d = np.where(short, floor, d * (free / d[~short].sum()) if (~short).any() else d)
            grown = short | (d < floor)
            if grown.sum() == short.sum():
                break
            short = grown
        out[a + 1 : b] = t[a] + np.cumsum(d)[:-1]
    return out


def _new_times(
    track: Track, solved: Evening | str, options: EvenOptions, frame: float, gap: float
) -> Any:
    """The lead's new key times (snapped to frames if asked, else at least ``gap`` apart:
    :func:`spaced`; its own where they are the same), or why it has none."""
    if isinstance(solved, str):
        return solved
    times = solved.times
    if options.snap_frames:  # whole frames apart
        times = snap_times(times, _held(options, track.keys), frame)
        if times is None:
            return (
                f"{opt('snap_frames')}: its keys do not fit on distinct frames ({frame:g} "
                "long) between the keys that keep their times"
            )
    else:
        times = spaced(times, _held(options, track.keys), gap)
    if _same_times(track.times, times, track.stored_as):
        return track.times  # exactly: an even track stays as it is
    if not _stored_apart(times, track.stored_as):
        return f"its new key times are too close to store apart as {track.stored_as}"
    return times


def _even_leads(
    leads: Sequence[Track],
    solved: Sequence[Evening | str],
    options: EvenOptions,
    frame: float,
    file_frame: float | None,
    cyclic: bool = False,
    closing: Any = None,
) -> list[_Lead]:
    """Leads of one shape evened: their new times, then the speed CVs of all of them at once
    (the file's, the tangents' at the old times, the evened and, when snapping, the unsnapped
    curve's), then each one's outcome and new track (``cyclic``: loops', with the seam's
    tangents; ``closing``: their implied seam intervals, as :func:`_solve` takes them)."""
    kw: dict[str, Any] = {
        "rule": options.method,
        "ends": options.ends,
        "continuity": options.continuity,
        "cyclic": cyclic,
    }
    found = [
        _new_times(t, e, options, frame, min_spacing(t, file_frame, options.fps))
        for t, e in zip(leads, solved, strict=True)
    ]
    results = {
        i: _Lead(None, None, None, why) for i, why in enumerate(found) if isinstance(why, str)
    }
    timed = [i for i in range(len(leads)) if i not in results]
    if closing is not None:
        kw["closing"] = closing[timed]
    if timed:
        values = np.stack([leads[i].values for i in timed])
        old = np.stack([leads[i].times for i in timed])
        new = np.stack([found[i] for i in timed])
        slopes = hermite_slopes(new, values, **kw)
        files = [_file_slopes(leads[i]) for i in timed]
        file_in, file_out = (np.stack([f[side] for f in files]) for side in (0, 1))
        cvs = {
            "speed_cv_before": speed_cvs(old, values, file_in, file_out),
            "speed_cv_tangents": speed_cvs(old, values, *hermite_slopes(old, values, **kw)),
            "speed_cv_after": speed_cvs(new, values, *slopes),
        }
        if options.snap_frames:
            unsnapped = np.stack([solved[i].times for i in timed])  # type: ignore[union-attr]
            at = hermite_slopes(unsnapped, values, **kw)
            cvs["speed_cv_unsnapped"] = speed_cvs(unsnapped, values, *at)
        for row, i in enumerate(timed):
            measured = {key: _number(float(cv[row])) for key, cv in cvs.items()}
            evening = solved[i]
            assert not isinstance(evening, str)  # it has new times
            row_slopes = (slopes[0][row], slopes[1][row])
            results[i] = _evened(leads[i], found[i], row_slopes, evening, measured, options)
    return [results[i] for i in range(len(leads))]


def _evened(
    track: Track,
    times: Any,
    slopes: tuple[Any, Any],
    solved: Evening,
    measured: dict[str, float | None],
    options: EvenOptions,
) -> _Lead:
    """One lead's outcome and new track, or why it is left as it is."""
    turns = np.degrees(chord_turns(track.values))
    sharpest = int(np.argmax(turns)) if turns.size else None
    outcome: dict[str, Any] = {
        "speed_cv_before": measured["speed_cv_before"],
        "speed_cv_tangents": measured["speed_cv_tangents"],
        "speed_cv_after": measured["speed_cv_after"],
        "speed_cv_unsnapped": measured.get("speed_cv_unsnapped"),
        "turn_deg": 0.0 if sharpest is None else float(turns[sharpest]),
        "turn_key": None if sharpest is None else sharpest + 1,
        "turn_time": None if sharpest is None else float(track.times[sharpest + 1]),
        "times_after": times.tolist(),
        "iterations": int(solved.iterations),
        "converged": bool(solved.converged),
        "last_change": float(solved.change),
    }
    outcome["limit_note"] = _why_uneven(outcome, track.values, options)
    evened_outcome = Evened(**outcome)
    if times is track.times and _same_slopes(track, *slopes):
        return _Lead(None, None, evened_outcome, unchanged("already even"))
    before, after = outcome["speed_cv_before"], outcome["speed_cv_after"]
    if before is not None and after is not None and not after < before - NO_GAIN:
        if before <= EVEN_CV:  # an evened file read back: its times differ by rounding only
            return _Lead(
                None, None, evened_outcome, unchanged(f"already even (speed CV {before:.2g})")
            )
        # A LINEAR path that doubles back keeps its speed through the turn, with a jump in
        # velocity there; a curve must slow down, and no timing makes it as even.
        return _Lead(
            None,
            None,
            evened_outcome,
            f"evening would not make its speed more even (speed CV {before:.2g}, evened "
            f"{after:.2g})",
        )
    in_s, out_s = slopes
    evened = replace(track, times=times, interpolation=CUBIC, in_slopes=in_s, out_slopes=out_s)
    return _Lead(evened, TimeWarp(track.times, times), evened_outcome)


def _warped(track: Track, warp: TimeWarp, tolerance: float, gap: float) -> Track | str:
    """``track`` moved through ``warp``, or why it is left as it is. A track that only
    ``follows`` (a USD op kept as it is) is moved by its format's writer: it stays as read,
    and the plan's warp lists it (:attr:`retime.plan.Warp.moved`). A cubic rotation gets
    keys until it plays within ``tolerance`` of the original (in the track's units,
    :meth:`retime.options.Tolerances.of`: radians), no two closer than ``gap``."""
    if track.unsupported:
        return track if track.follows else track.unsupported
    if track.reduce_only:
        return track.reduce_only
    if track.keys < 2:
        return "single key"
    keys = warp_keys(
        warp,
        Keys(track.times, track.values, track.in_slopes, track.out_slopes),
        track.interpolation,
        rotation=track.path == "rotation",
        tolerance=tolerance,
        gap=gap,
    )
    if keys.times.size == track.keys and np.array_equal(keys.times, track.times):
        return "the warp leaves its keys where they were"
    if not _stored_apart(keys.times, track.stored_as):
        return f"its warped key times are too close to store apart as {track.stored_as}"
    return replace(
        track,
        times=keys.times,
        values=keys.values,
        in_slopes=keys.in_slopes,
        out_slopes=keys.out_slopes,
    )


def _deviation(old: Track, new: Track, warp: TimeWarp, meters_per_unit: float) -> float:
    """How far a warped track plays from the original through the warp, in the unit of its
    tolerance (degrees, metres, the property's own): :func:`retime.hermite.warp.deviation`
    of its keys as the file stores them; ``nan`` for a rotation that has no direction
    somewhere (a zero quaternion)."""

    def keys(t: Track) -> Keys:
        def stored(x: Any) -> Any:
            return None if x is None else as_stored(x, np.dtype(t.stored_as))

        return Keys(stored(t.times), stored(t.values), stored(t.in_slopes), stored(t.out_slopes))

    error = deviation(
        warp, keys(old), keys(new), old.interpolation, rotation=old.path == "rotation"
    )
    return EvenOptions.in_units(old.path, error, meters_per_unit)


def plan(
    tracks: Sequence[Track],
    options: EvenOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
) -> Plan:
    """Decide what ``even`` does: per group (module docstring) the evened lead and the warped
    rest, or why they are left alone.

    ``frame`` is the length of a frame in the tracks' time unit (USD: ``timeCodesPerSecond /
    framesPerSecond`` time codes); ``None`` for a file without a frame rate (glTF), whose
    times are seconds: a frame is then ``1 / options.fps``. Speeds do not depend on the unit
    of length; ``meters_per_unit`` converts ``tolerance`` (metres) for the warped
    translations and their ``max_error`` back to metres. The leads of one shape are evened in
    one vectorised solve.
    """
    reasons: list[Verdict | str | None] = [None] * len(tracks)
    outcomes: list[Outcome | None] = [None] * len(tracks)
    changed: dict[int, Track] = {}
    warps: list[Warp] = []
    _check_hold(tracks, options)
    cyclic, seams = loops.loop_seams(tracks, options.loop, options, meters_per_unit)
    groups = _groups(tracks, options)
    shapes: dict[tuple[tuple[int, ...], bool, bool], list[int]] = defaultdict(list)
    for group in groups:
        if group.lead is not None:
            lead = group.lead
            implied = cyclic[lead] and seams[lead] is not None
            shapes[tracks[lead].values.shape, cyclic[lead], implied].append(lead)
    length = frame if frame is not None else 1.0 / options.fps
    evened_leads: dict[int, _Lead] = {}
    for (_, loop, implied), leads in shapes.items():
        group_tracks = [tracks[i] for i in leads]
        closing = np.array([seams[i] for i in leads]) if implied else None
        solved = _solve(group_tracks, options, loop, closing)
        evened = _even_leads(group_tracks, solved, options, length, frame, loop, closing)
        evened_leads.update(zip(leads, evened, strict=True))
    for group in groups:
        if group.lead is None:
            for i in group.members:
                own = options.warp not in LED_SCOPES and tracks[i].path == "translation"
                reasons[i] = (_lead_reason(tracks[i], options) if own else None) or group.reason
            continue
        lead = tracks[group.lead]
        evened = evened_leads[group.lead]
        outcomes[group.lead] = evened.outcome
        if evened.track is None or evened.warp is None:
            reasons[group.lead] = evened.reason
            same = is_unchanged(evened.reason)
            for i in group.members:
                if i != group.lead:
                    state = f"its lead {lead.target} {lead.path} is"
                    reasons[i] = (
                        unchanged(f"{state} already even") if same else f"{state} not evened"
                    )
            continue
        # a loop's tracks say so (USD: loop extrapolation), as smooth's and reduce's do
        # (not one whose closing key is implied: its period is not its span)
        looped = cyclic[group.lead] and seams[group.lead] is None and not evened.track.loop
        changed[group.lead] = replace(evened.track, loop=True) if looped else evened.track
        label = f"{lead.target} {lead.path}"
        moved = [group.lead]
        for i in group.members:
            if i == group.lead:
                continue
            tolerance = options.of(tracks[i].path, meters_per_unit)[1]
            gap = min_spacing(lead, frame, options.fps)
            warped = _warped(tracks[i], evened.warp, tolerance, gap)
            if isinstance(warped, str):
                reasons[i] = warped
                continue
            changed[i] = replace(warped, loop=True) if looped and not warped.follows else warped
            moved.append(i)
            if warped.follows:  # no keys here: the writer moves the op's own
                outcomes[i] = Warped(label)
                continue
            outcomes[i] = Warped(
                label,
                keys_before=tracks[i].keys,
                keys_after=warped.keys,
                max_error=_number(_deviation(tracks[i], warped, evened.warp, meters_per_unit)),
                tolerance=options.in_units(tracks[i].path, tolerance, meters_per_unit),
            )
        warps.append(Warp(evened.warp, tuple(sorted(moved)), group.scope, label))
    return Plan.of(reasons, [changed[i] for i in sorted(changed)], outcomes, warps)
