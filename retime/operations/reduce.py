"""``reduce``: densely keyed tracks back to the few keys their motion came from.

Exporters bake a key at every frame. For every chosen baked track this finds, with
:mod:`retime.hermite.fit`, the representation with the fewest bytes whose playback stays
within the tolerance of every original key (cubic keys with fitted or rule tangents, LINEAR
keys without the redundant ones, STEP runs collapsed, a constant track as one key), and
keeps the track as it is when nothing smaller meets the tolerance. Tracks that are not baked
(cubic, or keys at scattered intervals: authored, or reduced already) may move only a hundredth of
the tolerance (:data:`SPARSE_TOLERANCE_SHARE`), so reducing a file twice changes nothing.

What "within tolerance" means: at every original key time, the reduced track as a player
evaluates it (keys rounded to the file's precision, the cubic Hermite formula, rotations
normalised) is within the tolerance of the original value. For a track that is already
cubic, the original motion is sampled between its keys too, so that a reduced track is not
"reduced" again into a curve that only passes through its keys.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, ClassVar

from .._lazy import module
from ..errors import name_options
from ..hermite import evaluate
from ..options import ReduceOptions
from ..plan import Outcome, Plan, Reported, Summary, Verdict, selection_reason, unchanged
from ..track import CUBIC, STEP, Track

np = module("numpy")
# The fitting module is the largest of the Hermite package (a tenth of the command line's
# start-up): loaded when ``reduce`` first fits, not by every command that lists its options.
fitting = module("retime.hermite.fit")

if TYPE_CHECKING:
    from ..hermite.fit import Fit

NAME = "reduce"
VERB = "reduced"
OPTIONS = ReduceOptions

#: Write options this operation fixes: reduced keys are curves, which USD holds as splines.
FIXED_OUTPUT = {"usd_output": "spline", "samples_per_frame": 1}

HELP = "thin out keys baked at every frame to the few cubic keys within a tolerance"
DESCRIPTION = (
    "Find, per track, the fewest keys whose curve stays within the tolerance of the original "
    "motion at every original key (as a player evaluates it), and write them: glTF as "
    "CUBICSPLINE, LINEAR or STEP samplers, whichever is smallest; USD translate ops as Hermite "
    "splines. Everything else in the file survives."
)
EXAMPLES = """\
examples:
  retime reduce walk_baked.glb -o walk.glb
  retime reduce shot.usda -o shot_keys.usda --tolerance 0.001
  retime reduce exports/ -o reduced/ -j 4 --json > report.json
  retime reduce /farm/exports -o /farm/reduced --scheduler-file /farm/dask/scheduler.json
  retime reduce rig.glb --in-place --angle-tolerance 0.1 --paths translation,rotation

The guarantee: at every original key time, the reduced curve as a player evaluates it
(float32 keys, glTF's cubic formula, normalised quaternions) is within the tolerance of the
original value. USD translate ops are written as Hermite splines (xformOp:translateX/Y/Z),
which need an OpenUSD build with spline support (checked with usd-core 26.11).
"""


@dataclass(frozen=True, eq=False)
class Reduced(Outcome):
    """What ``reduce`` measured of a track it fitted: the keys and interpolation of the
    smallest representation within the tolerance, its worst deviation (in the tolerance's
    unit: degrees, metres, the property's own) and the glTF bytes before and after."""

    COLUMN: ClassVar[str | None] = "reduce keeps"

    every_frame: bool
    keys_after: int
    interpolation_after: str
    max_error: float
    bytes_before: int
    bytes_after: int

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        unit = {"rotation": "°", "translation": " m"}.get(track.path, "")
        return (
            f"{track.keys} -> {self.keys_after} keys {self.interpolation_after}, "
            f"{self.bytes_before} -> {self.bytes_after} bytes, max error "
            f"{self.max_error:.3g}{unit}"
        )

    @classmethod
    def summary(cls, tracks: Sequence[Reported]) -> Summary:
        """The tracks reduced, with the keys of the file before and after: every track of
        the output counts, the tracks it keeps as they are with their own keys."""
        output = [
            t.outcome.keys_after if t.changed and isinstance(t.outcome, Reduced) else None
            for t in tracks
        ]
        keys = ""
        if any(n is not None for n in output):
            after = sum(t.keys if n is None else n for t, n in zip(tracks, output, strict=True))
            keys = f" ({sum(t.keys for t in tracks)} -> {after} keys)"
        return Summary(sum(t.changed for t in tracks), keys)

    @classmethod
    def cell(
        cls, verdict: Verdict, outcome: Outcome | None, name: Callable[[str], str] = str
    ) -> str:
        """The keys ``reduce`` would keep, or why it leaves the track alone."""
        if not isinstance(outcome, Reduced):
            return f"no: {name_options(verdict.text, name)}" if verdict.text else "-"
        text = f"{outcome.keys_after} {outcome.interpolation_after}"
        if outcome.every_frame:
            text += " (a key at every frame)"
        return text if verdict.changed else f"{text}: already sparse"


OUTCOME = Reduced

#: The share of the tolerance a track that is not baked may move. Baked tracks (LINEAR or
#: STEP keys, most of them one frame apart: an exporter's key at every frame) get the whole
#: tolerance. Any other track is authored or already reduced: thinning it out is not what it
#: needs, and reducing an output again must not add another tolerance's worth of error to
#: the first run's, so it may move only this share of it (in practice: it stays as it is).
SPARSE_TOLERANCE_SHARE = 0.01

#: A track is baked when it has at least this many keys, and at least this share of its key
#: intervals is one frame of one rate: either one and the same to 0.1 % (:data:`BAKED_SPREAD`),
#: or both ends on the grid ``t0 + n / rate`` of the best-fitting rate to within
#: :data:`BAKED_SNAP` of a frame, one frame apart.
BAKED_MIN_KEYS = 8
BAKED_SHARE = 0.8
BAKED_SPREAD = 1e-3

#: How far (a share of a frame) a key may be off the grid of its track's rate and still be a
#: frame of it. Key times stored as float32 sit up to half a float32 step off their grid: at
#: 37.5 Hz from 1024 s that is 2^-14 s, 0.23 % of a frame, and two such neighbours make
#: intervals 0.46 % apart, which the 0.1 % test misses. A tenth of a frame leaves room for
#: float32 times up to 2^15 s (9 hours) at 240 Hz, and still tells a key at every frame
#: from keys set by hand between frames.
BAKED_SNAP = 0.1

#: How far below the default tolerance (of each property) the ladder of tolerances goes
#: (:func:`ladder`): from a tenth of it up, a looser tolerance never gives more bytes.
LADDER_FLOOR = 0.1

#: The tolerance ladder's steps per decade: 1, 2, 5 (the defaults are on it).
LADDER_STEPS = (1.0, 2.0, 5.0)


def ladder(tolerance: float, floor: float) -> list[float]:
    """The tolerances ``reduce`` fits at for ``tolerance``, loosest first: every 1-2-5 step
    (:data:`LADDER_STEPS`) from the largest one not above ``tolerance`` down to the smallest
    one not below ``floor``.

    Why: a fit is a greedy search, and a looser tolerance can lead it to worse keys (a
    Blender camera's translation: 6 cubic keys at 0.1 mm, 8 at 5 mm). The smallest fit over
    every step from the floor up is monotone by construction: a looser tolerance's steps
    include every step of a tighter one, and a fit within a tighter tolerance is within the
    looser one. Each step is the double nearest its decimal (``float("5e-05")``), so that
    it is the same number (and the same fit) whichever tolerance it is reached from. A
    tolerance below ``floor`` (or below the first step above it) is fitted as it is, alone."""
    if not (math.isfinite(tolerance) and tolerance >= floor > 0):
        return [tolerance]
    n = len(LADDER_STEPS)

    def value(j: int) -> float:
        return float(f"{LADDER_STEPS[j % n]:g}e{j // n}")

    def index(x: float) -> int:  # the largest step not above x (0.05 is its own step)
        j = n * math.floor(math.log10(x)) + n - 1
        while value(j) > x:
            j -= 1
        while value(j + 1) <= x:
            j += 1
        return j

    top, bottom = index(tolerance), index(floor)
    if value(bottom) < floor * (1 - 1e-9):  # 1e-9: a floor of 0.1 * 0.05 is the step 0.005
        bottom += 1
    if top < bottom:  # no step between the floor and the tolerance
        return [tolerance]
    return [value(j) for j in range(top, bottom - 1, -1)]


#: Samples of a cubic track's own curve taken inside each of its segments.
INTERIOR_SAMPLES = 7


def motion(track: Track) -> tuple[Any, Any, Any]:
    """The original motion to match: ``(times, values, candidates)``.

    For LINEAR and STEP tracks these are the keys, all of them candidates. A cubic track is
    also sampled inside each segment (:data:`INTERIOR_SAMPLES`), where only its keys may
    become keys; rotations are normalised as a player shows them.
    """
    if track.interpolation != CUBIC or track.keys < 2:
        return track.times, track.values, None
    t = track.times
    u = np.arange(INTERIOR_SAMPLES + 1) / (INTERIOR_SAMPLES + 1)
    times = np.append((t[:-1, None] + np.diff(t)[:, None] * u).ravel(), t[-1])
    values, _ = evaluate(t, track.values, track.in_slopes, track.out_slopes, times)
    is_key = np.zeros(times.size, dtype=bool)
    is_key[:: INTERIOR_SAMPLES + 1] = True
    values[is_key] = track.values  # exactly the keys, not the curve's rounding of them
    if track.path == "rotation":
        values = values / np.linalg.norm(values, axis=1, keepdims=True)
    return times, values, is_key


def _evenly_keyed(track: Track) -> bool:
    """Whether the track looks baked: many keys, most of them one frame apart (an exporter's
    key at every frame; a clip may still have a gap or two), which is what ``reduce`` is for.
    A reduced or hand-keyed track has keys at scattered intervals.

    Either test makes a track baked: most intervals equal to 0.1 %, or most intervals one
    frame of the best-fitting grid (:func:`_on_frame_grid`), which survives key times rounded
    to float32 far from zero."""
    if track.keys < BAKED_MIN_KEYS:
        return False
    gaps = np.diff(track.times)
    step = np.median(gaps)
    if np.mean(np.abs(gaps - step) <= step * BAKED_SPREAD) >= BAKED_SHARE:
        return True
    return bool(step > 0 and np.mean(_on_frame_grid(track.times, step)) >= BAKED_SHARE)


def _on_frame_grid(times: Any, step: float) -> Any:
    """Per interval, whether both its keys are on the best-fitting frame grid, one frame apart.

    Keys are snapped to frames of the mean of the intervals within two snaps of ``step`` (the
    median interval), counted from the first key;
    the grid ``a + b n`` is then fitted by least squares to the keys within
    :data:`BAKED_SNAP` of a frame, so that the rate comes from the whole track and not from one
    rounded interval, and the keys are snapped again to it, until no more keys join. A key is
    on the grid when it is within :data:`BAKED_SNAP` of a frame of it.
    """
    t = np.asarray(times, dtype=np.float64)
    gaps = np.diff(t)
    # The mean of the intervals near the median: rounding errors cancel in it, and not in
    # the median, which is one rounded interval.
    near_step = gaps[np.abs(gaps - step) <= 2 * BAKED_SNAP * step]
    if near_step.size == 0:  # an even count of intervals, the middle two far apart
        return np.zeros(t.size - 1, dtype=bool)
    a, b = t[0], float(np.mean(near_step))
    count = 0
    for _ in range(8):  # the grid grows from the first keys until it holds no more of them
        frames = np.round((t - a) / b)
        near = np.abs(t - a - frames * b) <= BAKED_SNAP * b
        if np.count_nonzero(near) in (count, 1) or np.ptp(frames[near]) == 0:
            break
        count = np.count_nonzero(near)
        b, a = np.polyfit(frames[near], t[near], 1)
        if not b > 0:
            return np.zeros(t.size - 1, dtype=bool)
    frames = np.round((t - a) / b)
    near = np.abs(t - a - frames * b) <= BAKED_SNAP * b
    return near[:-1] & near[1:] & (np.diff(frames) == 1)


def _bytes(track: Track) -> int:
    """glTF bytes of a track as it is: a float32 time and value(s) per key."""
    per_key = track.components * (3 if track.interpolation == CUBIC else 1)
    return 4 * track.keys * (1 + per_key)


def _fit_group(
    tracks: Sequence[Track],
    metric: str,
    tolerance: float,
    options: ReduceOptions,
    max_bytes: Sequence[int | None] | None = None,
) -> list[Fit | Verdict | str | None]:
    """The best fit of each track of one kind, or why there is none; with ``max_bytes``,
    ``None`` for a track with no fit below its bytes (:func:`.fit.best_fit_below`)."""
    kw: dict[str, Any] = {
        "metric": metric,
        "interpolation_of_input": tracks[0].interpolation,
        "tangents": options.tangents,
        "ends": options.ends,
        "continuity": options.continuity,
        "stored_as": tracks[0].stored_as,
    }
    motions = [motion(t) for t in tracks]
    candidates = None if tracks[0].interpolation == STEP else [m[2] for m in motions]
    try:
        return list(
            fitting.best_fit_below(
                [m[:2] for m in motions], tolerance, max_bytes, candidates=candidates, **kw
            )
        )
    except ValueError:  # one track spoils the batch (ToleranceError too): fit each alone
        pass
    fits: list[Fit | Verdict | str | None] = []
    for (times, values, mask), track in zip(motions, tracks, strict=True):
        try:
            fits.append(fitting.best_fit(times, values, tolerance, candidates=mask, **kw))
        except fitting.ToleranceError:
            # Even keeping every key: a cubic track's own per-side slopes are not one slope
            # per key; other keys are off by their own rounding to the file's precision.
            fits.append(
                unchanged("already sparse: its keys cannot be fewer within the tolerance")
                if track.interpolation == CUBIC
                else f"the tolerance is finer than the file's precision ({track.stored_as})"
            )
        except ValueError as exc:  # keys no curve can be fitted to (inf, zero quaternions)
            fits.append(f"cannot be reduced: {str(exc).replace('`', '')}")
    return fits


#: The option that holds each property's tolerance (:meth:`ReduceOptions.of`).
TOLERANCE_OPTION = {
    "rotation": "angle_tolerance",
    "scale": "scale_tolerance",
    "weights": "weight_tolerance",
}


def _fit_ladder(
    tracks: Sequence[Track],
    path: str,
    share: float,
    options: ReduceOptions,
    meters_per_unit: float,
) -> list[Fit | Verdict | str]:
    """Per track, the smallest fit over the tolerance ladder (:func:`ladder`) of the
    option of ``path``, each step times ``share``; on equal bytes the loosest step's. A track
    no step fits gets the loosest step's reason."""
    name = TOLERANCE_OPTION.get(path, "tolerance")
    default = {f.name: f.default for f in fields(ReduceOptions)}[name]
    best: list[Fit | Verdict | str | None] | None = None
    for step in ladder(getattr(options, name), LADDER_FLOOR * default):
        at_step = replace(options, **{name: step})
        metric, tolerance = at_step.of(path, meters_per_unit)
        if best is None:
            best = _fit_group(tracks, metric, tolerance * share, options)
            continue
        # a tighter step is only worth fitting for fewer bytes than the best so far
        below = [f.bytes if isinstance(f, fitting.Fit) else None for f in best]
        fits = _fit_group(tracks, metric, tolerance * share, options, below)
        for i, fit in enumerate(fits):
            if isinstance(fit, fitting.Fit) and (
                not isinstance(best[i], fitting.Fit) or fit.bytes < best[i].bytes
            ):
                best[i] = fit
    assert best is not None and all(f is not None for f in best)
    return [f for f in best if f is not None]


def _shared_times(track: Track) -> Any:
    """What identifies the stored key times of ``track`` if the file may store them once for
    several tracks (glTF: the sampler's input accessor, which a file's channels often
    share), else ``None``."""
    index = getattr(track.source, "input", None)
    return None if index is None else (type(track.source), index)


def _worth_writing(tracks: Sequence[Track], fitted: dict[int, Fit]) -> list[int]:
    """The fitted tracks whose fits make the file smaller, by glTF bytes.

    A track with key times of its own is worth its fit when the fit is smaller than the
    track (:func:`_bytes`). Key times several tracks share are stored once: while one of them
    keeps them, a fit saves only the values it replaces, and the times cost nothing more;
    only when every one of them is written anew do the times go. So for each set of tracks
    sharing times, of which all are fitted, the smaller of two choices: every track with a
    fit smaller than its values written (the times stay, unless that is all of them), or
    every track written (the times go). Without this, short clips whose channels share one
    time accessor grew when reduced (Fox's Walk: 6,048 to 6,072 bytes)."""
    shared: dict[Any, list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        key = _shared_times(track)
        if key is not None:
            shared[key].append(i)
    chosen: list[int] = []
    alone = set(fitted)
    for members in shared.values():
        if len(members) < 2:
            continue
        alone.difference_update(members)
        times = 4 * tracks[members[0]].keys
        values = {i: _bytes(tracks[i]) - times for i in members}
        if all(i in fitted for i in members):
            # the times go only if every track is written anew
            some = [i for i in members if fitted[i].bytes < values[i]]
            kept = sum(min(fitted[i].bytes, values[i]) for i in members)
            if len(some) < len(members):
                kept += times
            if sum(fitted[i].bytes for i in members) < kept:
                chosen.extend(members)
                continue
        chosen.extend(i for i in members if i in fitted and fitted[i].bytes < values[i])
    chosen.extend(i for i in alone if fitted[i].bytes < _bytes(tracks[i]))
    return sorted(chosen)


def plan(
    tracks: Sequence[Track],
    options: ReduceOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
) -> Plan:
    """Decide what ``reduce`` does: per track the smallest representation within tolerance.

    Tracks of the same property, interpolation and precision are fitted together; the frame
    rate does not matter (baked keys are told by their spacing, whatever it is).
    """
    reasons: list[Verdict | str | None] = [
        selection_reason(t, options.paths, include_step=True, verb=NAME) for t in tracks
    ]
    groups: dict[tuple[str, str, str, bool], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        if reasons[i] is None:
            baked = track.interpolation != CUBIC and _evenly_keyed(track)
            groups[track.path, track.interpolation, track.stored_as, baked].append(i)
    outcomes: list[Outcome | None] = [None] * len(tracks)
    fitted: dict[int, Fit] = {}
    for (*_, baked), members in groups.items():
        path = tracks[members[0]].path
        share = 1.0 if baked else SPARSE_TOLERANCE_SHARE
        fits = _fit_ladder([tracks[i] for i in members], path, share, options, meters_per_unit)
        for i, fit in zip(members, fits, strict=True):
            track = tracks[i]
            if isinstance(fit, (str, Verdict)):
                reasons[i] = fit
                continue
            outcomes[i] = Reduced(
                every_frame=_evenly_keyed(track),
                keys_after=fit.keys,
                interpolation_after=fit.interpolation,
                max_error=options.in_units(track.path, fit.max_error, meters_per_unit),
                bytes_before=_bytes(track),
                bytes_after=fit.bytes,
            )
            fitted[i] = fit
    changed: dict[int, Track] = {}
    for i in _worth_writing(tracks, fitted):
        fit = fitted[i]
        changed[i] = tracks[i].with_keys(
            fit.times, fit.values, fit.interpolation, fit.in_slopes, fit.out_slopes
        )
    for i in fitted.keys() - changed.keys():
        reasons[i] = unchanged("already sparse: no smaller representation within the tolerance")
    return Plan.of(reasons, [changed[i] for i in sorted(changed)], outcomes)
