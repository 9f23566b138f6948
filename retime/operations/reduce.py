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

Each track is fitted at every step of a tolerance ladder (:func:`ladder`) and the smallest
fit kept, so that a looser tolerance never gives more bytes. With ``error="object"`` the
tolerance is a world-space bound for every point near a node of a hierarchy instead
(:func:`_object_shares`, :func:`_choose_config`, :mod:`retime.measures.hierarchy`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, ClassVar

from .. import linear_prune
from .._lazy import module
from ..errors import name_options
from ..hermite import evaluate
from ..hermite.loops import seam_gap
from ..measures.baked import evenly_keyed
from ..options import (
    EULER,
    LOCAL_TOLERANCE,
    OBJECT_SHELL,
    OBJECT_TOLERANCE,
    TRANSFORM,
    ReduceOptions,
)
from ..plan import Outcome, Plan, Reported, Summary, Verdict, selection_reason, unchanged
from ..track import CUBIC, LINEAR, STEP, Track
from . import bake

np = module("numpy")
loops = module("retime.measures.loops")
# The fitting module is the largest of the Hermite package (a tenth of the command line's
# start-up): loaded when ``reduce`` first fits, not by every command that lists its options.
fitting = module("retime.hermite.fit")

tree = module("retime.measures.hierarchy")
shared_samples = module("retime.operations.shared_samples")
matrices_fit = module("retime.measures.matrices")

if TYPE_CHECKING:
    from ..hermite.fit import Fit
    from ..measures.hierarchy import Hierarchy

NAME = "reduce"
VERB = "reduced"
OPTIONS = ReduceOptions

#: ``plan`` takes the file's node tree (``hierarchy``), for ``error="object"``.
USES_HIERARCHY = True

#: Write options this operation fixes: its USD samples are the fewest within tolerance, not a
#: grid of frames (``usd_output`` is the user's: time samples by default, or splines).
FIXED_OUTPUT = {"samples_per_frame": 1}

HELP = "thin out keys baked at every frame to the few keys within a tolerance"
DESCRIPTION = (
    "Find, per track, the fewest keys whose curve stays within the tolerance of the original "
    "motion at every original key (as a player evaluates it), and write them: glTF as "
    "CUBICSPLINE, LINEAR or STEP samplers, whichever is smallest (--interpolation linear: "
    "LINEAR or STEP only, which Blender's importer plays as written; it drops CUBICSPLINE "
    "tangents); USD as the fewest time samples (default) or Hermite splines (--usd-output "
    "spline, which Blender 4.5 drops). Everything else in the file survives."
)
EXAMPLES = """\
examples:
  retime reduce walk_baked.glb -o walk.glb
  retime reduce shot.usda -o shot_keys.usda --tolerance 0.001
  retime reduce exports/ -o reduced/ -j 4 --json > report.json
  retime reduce /farm/exports -o /farm/reduced --scheduler-file /farm/dask/scheduler.json
  retime reduce rig.glb --in-place --angle-tolerance 0.1 --paths translation,rotation
  retime reduce walk_baked.glb -o walk_blender.glb --interpolation linear

The guarantee: at every original key time, the reduced curve as a player evaluates it
(float32 keys, glTF's cubic formula, normalised quaternions) is within the tolerance of the
original value; with --interpolation linear (glTF) and USD time samples, at every moment.
CUBICSPLINE plays as fitted in three.js and in Blender with retime's add-on; Blender's own
importer drops the tangents (--interpolation linear, or retime bake). USD splines
(--usd-output spline: xformOp:translateX/Y/Z) need an OpenUSD build with spline support
(checked with usd-core 26.11); Blender 4.5 drops them.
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
    #: with ``error="object"``: the worst world-space displacement (metres) of the origin and
    #: shell points of this track's node and of every node below it, as measured on the
    #: output
    object_error: float | None = None
    #: with ``object_error``: the budget it is held to (metres; the default scaled with a rig
    #: of implausible size, :func:`object_budget`)
    object_budget: float | None = None

    def to_json(self, name: Callable[[str], str] = str) -> dict[str, Any]:
        data = super().to_json(name)
        for key in ("object_error", "object_budget"):
            if data[key] is None:
                del data[key]
        return data

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        unit = {"rotation": "°", EULER: "°", "translation": " m"}.get(track.path, "")
        if track.path == TRANSFORM:  # the worst of its parts, as a share of its tolerance
            unit = " of the tolerance"
        text = (
            f"{track.keys} -> {self.keys_after} keys {self.interpolation_after}, "
            f"{self.bytes_before} -> {self.bytes_after} bytes, max error "
            f"{self.max_error:.3g}{unit}"
        )
        if self.object_error is not None:
            text += f", object-space error {self.object_error:.3g} m"
            if self.object_budget is not None:
                text += f" (budget {self.object_budget:.3g} m)"
        return text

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
        measured = [
            (t.outcome.object_error, t.outcome.object_budget)
            for t in tracks
            if isinstance(t.outcome, Reduced) and t.outcome.object_error is not None
        ]
        if measured:
            keys += f", worst object-space error {max(e for e, _ in measured) * 1000:.3g} mm"
            budgets = {b for _, b in measured if b is not None}
            if budgets:
                keys += f" (budget {max(budgets) * 1000:.3g} mm)"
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


#: An interval of a LINEAR track this many times its median interval or longer is sampled
#: inside, at about the median interval (:func:`motion`), at most :data:`GAP_SAMPLES` times.
LONG_GAP = 1.5
GAP_SAMPLES = 64


def motion(track: Track, gaps: bool = False) -> tuple[Any, Any, Any]:
    """The original motion to match: ``(times, values, candidates)``.

    For LINEAR and STEP tracks these are the keys, all of them candidates. A cubic track is
    also sampled inside each segment (:data:`INTERIOR_SAMPLES`), where only its keys may
    become keys; rotations are normalised as a player shows them.

    With ``gaps`` (for a cubic fit) a baked LINEAR track that is not a rotation is also sampled
    inside its long intervals (:data:`LONG_GAP`), on its straight line, where only its keys
    may become keys: a cubic through a gap's two ends is otherwise free to swing between
    them. USD drops a sample equal to its neighbours, so a held stretch of a baked export
    is one such interval (Blender's cube holds its rotation for frames 1-6 with samples at 1
    and 6 only: a fit checked at the samples alone swung 0.3 degrees off the hold).
    """
    if (
        gaps
        and track.interpolation not in (CUBIC, STEP)
        and track.path != "rotation"
        and evenly_keyed(track)
    ):
        return _gap_samples(track)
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


def _gap_samples(track: Track) -> tuple[Any, Any, Any]:
    """A LINEAR track's keys and points on its line inside its long intervals, keys the
    only candidates (:func:`motion`)."""
    t = track.times
    if t.size < 3:
        return t, track.values, None
    step = np.diff(t)
    median = float(np.median(step))
    parts = np.where(step >= LONG_GAP * median, np.minimum(np.rint(step / median), GAP_SAMPLES), 1)
    if not (parts > 1).any():
        return t, track.values, None
    parts = parts.astype(np.int64)
    start = np.repeat(np.arange(step.size), parts)
    offset = np.arange(start.size) - np.repeat(np.cumsum(parts) - parts, parts)
    u = offset / parts[start]
    times = np.append(t[start] + step[start] * u, t[-1])
    values = track.values
    inner = values[start] + (values[start + 1] - values[start]) * u[:, None]
    values = np.concatenate([inner, values[-1:]])
    is_key = np.append(offset == 0, True)
    values[is_key] = track.values  # exactly the keys
    times[is_key] = t
    return times, values, is_key


def _bytes(track: Track) -> int:
    """glTF bytes of a track as it is: a float32 time and value(s) per key, each value
    component of :attr:`Track.value_bytes` (2 for a rotation stored as int16)."""
    per_key = track.components * (3 if track.interpolation == CUBIC else 1)
    return track.keys * (4 + track.value_bytes * per_key)


def _closed(motion: tuple[Any, Any, Any], metric: str, tolerance: float) -> tuple[Any, Any, Any]:
    """A loop's motion with its last value made its first (the sign of a quaternion kept),
    so that the fit's first and last keys are equal: where they differ by at most
    ``tolerance`` and by anything at all. The last sample then plays the first's value, off
    its own by that difference; :func:`_fit_group` measures that against the original."""
    times, values, mask = motion
    first, final = values[0], values[-1]
    if np.array_equal(first, final) or seam_gap(first, final, metric) > tolerance:
        return motion
    sign = -1.0 if metric == "angle" and float(first @ final) < 0 else 1.0
    values = values.copy()
    values[-1] = sign * first
    return times, values, mask


#: The steps of a normalized int16 component (glTF: ``c / 32767``).
SNORM16 = 32767

#: The share of a rotation's tolerance (radians) kept for rounding its keys to int16 steps,
#: at most: the fit is made within the rest, then measured once rounded. A value or tangent
#: component moves by at most ``1 / (2 * 32767)``, a unit quaternion's four by at most
#: ``1 / 32767`` together, which turns the rotation by at most twice that: 6.1e-5 rad
#: (0.0035 deg). The Hermite basis adds the tangents' rounding times at most ``dt / 4``;
#: 7.6e-5 rad covers it for keys up to a second apart, and the measurement decides.
INT16_MARGIN = 2.5 / SNORM16


def _int16(track: Track, metric: str, options: ReduceOptions, linear: bool) -> bool:
    """Whether ``reduce`` tries normalized int16 for a fit of ``track``: a glTF rotation
    (whose writer stores float32 otherwise) with ``rotations="int16"``, for cubic or
    LINEAR output alike but not ``--interpolation linear``'s (whose rotation keys are
    split again for players that blend components, :func:`_for_blending`)."""
    return (
        options.rotations == "int16"
        and metric == "angle"
        and not linear
        and track.slopes_written_as == "float32"
        and track.stored_as == "float32"
    )


def _as_int16(
    fit: Fit, original: tuple[Any, Any, Any], metric: str, tolerance: float, stored_as: str
) -> Fit | None:
    """``fit`` with its values and tangents rounded to normalized int16 steps (what a
    player plays: ``max(c / 32767, -1)``), and its error measured again, as played, against
    the ``original`` motion; ``None`` if a number is outside [-1, 1] (a fast rotation's
    tangent) or the rounded fit strays beyond ``tolerance``."""
    cubic = fit.interpolation == CUBIC
    parts = [fit.values, *((fit.in_slopes, fit.out_slopes) if cubic else ())]
    if any(p is None or not (np.abs(p) <= 1.0).all() for p in parts):
        return None
    rounded = [np.rint(np.asarray(p, dtype=np.float64) * SNORM16) / SNORM16 for p in parts]
    new = replace(
        fit,
        values=rounded[0],
        in_slopes=rounded[1] if cubic else fit.in_slopes,
        out_slopes=rounded[2] if cubic else fit.out_slopes,
        value_bytes=2,
    )
    error = float(
        fitting.player_error(
            original[0], original[1], new, metric=metric, stored_as=stored_as
        ).max()
    )
    return replace(new, max_error=error) if error <= tolerance else None


def _fit_group(
    tracks: Sequence[Track],
    metric: str,
    tolerance: float,
    options: ReduceOptions,
    max_bytes: Sequence[int | None] | None = None,
    looping: AbstractSet[int] = frozenset(),
    linear: bool = False,
) -> list[Fit | Verdict | str | None]:
    """The best fit of each track of one kind, or why there is none; with ``max_bytes``,
    ``None`` for a track with no fit below its bytes (:func:`.fit.best_fit_below`).

    ``looping`` holds the ``id`` of each track that is a loop's: it is fitted with equal
    first and last values (and, but for LINEAR keys, whose slopes are their chords, slopes)
    where it closes within ``tolerance`` (:func:`_closed`), the tolerance checked against
    the original motion. With ``linear`` the best LINEAR fit (STEP stays STEP), for output
    that must be LINEAR keys.

    A glTF rotation (:func:`_int16`) whose tolerance leaves room for it is fitted within
    ``tolerance`` less :data:`INT16_MARGIN`, weighed by int16 bytes, then rounded to int16
    steps and measured against the original motion (:func:`_as_int16`): the rounded fit if
    it is within ``tolerance``, else the float32 fit (within it too). A tighter tolerance is
    fitted in float32 and rounded where that stays within it. Each step's result depends on
    ``tolerance`` alone, so :func:`ladder`'s monotony holds."""
    if not _int16(tracks[0], metric, options, linear):
        return _fit_float(tracks, metric, tolerance, options, max_bytes, looping, linear)
    if tolerance > 2 * INT16_MARGIN:
        found = _fit_float(
            tracks, metric, tolerance - INT16_MARGIN, options, max_bytes, looping, linear, 2
        )
    else:
        # too tight to leave room: the float32 fit, rounded where that stays within it (keys
        # already on int16 steps, as a second run reads them, round to themselves); fitted
        # without max_bytes, which counts float32 bytes
        found = _fit_float(tracks, metric, tolerance, options, None, looping, linear)
    out: list[Fit | Verdict | str | None] = []
    for k, (fit, track) in enumerate(zip(found, tracks, strict=True)):
        if isinstance(fit, fitting.Fit):
            rounded = _as_int16(fit, motion(track), metric, tolerance, track.stored_as)
            below = None if max_bytes is None else [max_bytes[k]]
            (fit,) = fitting.smaller_than(
                [replace(fit, value_bytes=4) if rounded is None else rounded], below
            )
        out.append(fit)
    return out


def _fit_float(
    tracks: Sequence[Track],
    metric: str,
    tolerance: float,
    options: ReduceOptions,
    max_bytes: Sequence[int | None] | None = None,
    looping: AbstractSet[int] = frozenset(),
    linear: bool = False,
    value_bytes: int = 4,
) -> list[Fit | Verdict | str | None]:
    """:func:`_fit_group`'s fits at the file's float precision, weighed by ``value_bytes``
    a value component (:func:`.fit.best_fit_below`)."""
    cyclic = [id(t) in looping for t in tracks]
    cubic = not linear or tracks[0].interpolation == STEP
    kw: dict[str, Any] = {"metric": metric, "stored_as": tracks[0].stored_as}
    if cubic:
        kw.update(
            interpolation_of_input=tracks[0].interpolation,
            tangents=options.tangents,
            ends=options.ends,
            continuity=options.continuity,
        )
    originals = [motion(t, gaps=cubic) for t in tracks]
    motions = [
        _closed(m, metric, tolerance) if loop else m
        for m, loop in zip(originals, cyclic, strict=True)
    ]
    candidates = None if tracks[0].interpolation == STEP else [m[2] for m in motions]
    ties = {"cyclic": cyclic} if cubic and any(cyclic) else {}
    samples = [m[:2] for m in motions]
    try:
        if cubic:
            found = fitting.best_fit_below(
                samples,
                tolerance,
                max_bytes,
                candidates=candidates,
                **kw,
                **ties,
                **({"value_bytes": value_bytes} if value_bytes != 4 else {}),
            )
        else:
            found = fitting.smaller_than(
                fitting.fit_linear_many(samples, tolerance, candidates=candidates, **kw), max_bytes
            )
        return [
            _against(fit, o, m, metric, tolerance, kw["stored_as"])
            for fit, o, m in zip(found, originals, motions, strict=True)
        ]
    except ValueError:  # one track spoils the batch (ToleranceError too): fit each alone
        pass
    fits: list[Fit | Verdict | str | None] = []
    for k, ((times, values, mask), track, original, loop) in enumerate(
        zip(motions, tracks, originals, cyclic, strict=True)
    ):
        try:
            below = None if max_bytes is None else [max_bytes[k]]
            if cubic and value_bytes != 4:
                (fit,) = fitting.best_fit_below(
                    [(times, values)],
                    tolerance,
                    below,
                    candidates=[mask],
                    cyclic=[loop],
                    value_bytes=value_bytes,
                    **kw,
                )
            elif cubic:
                tie = {"cyclic": True} if loop else {}
                fit = fitting.best_fit(times, values, tolerance, candidates=mask, **kw, **tie)
                (fit,) = fitting.smaller_than([fit], below)
            else:
                fit = fitting.fit_linear(times, values, tolerance, candidates=mask, **kw)
                (fit,) = fitting.smaller_than([fit], below)
            fits.append(
                _against(fit, original, (times, values, mask), metric, tolerance, kw["stored_as"])
            )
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


def _against(
    fit: Fit | None,
    original: tuple[Any, Any, Any],
    fitted: tuple[Any, Any, Any],
    metric: str,
    tolerance: float,
    stored_as: str,
) -> Fit | str | None:
    """``fit`` of the motion ``fitted``, with its worst deviation from the ``original``
    motion where the two differ (a loop closed by :func:`_closed`); beyond ``tolerance``
    (the last sample's own difference, rounded to the file's precision): why not reduced."""
    if fit is None or fitted[1] is original[1]:
        return fit
    error = float(
        fitting.player_error(
            original[0], original[1], fit, metric=metric, stored_as=stored_as
        ).max()
    )
    if error > tolerance:
        return "the loop's seam cannot be closed within the tolerance"
    return replace(fit, max_error=max(error, fit.max_error))


#: The option that holds each property's tolerance (:meth:`ReduceOptions.of`).
TOLERANCE_OPTION = {
    "rotation": "angle_tolerance",
    EULER: "angle_tolerance",
    "scale": "scale_tolerance",
    "weights": "weight_tolerance",
}


def _local_steps(path: str, options: ReduceOptions, meters_per_unit: float) -> list[float]:
    """The tolerances (in the tracks' units) a track of ``path`` is fitted at with per-channel
    tolerances: the ladder (:func:`ladder`) of the option of ``path``, from a tenth of its
    default (:data:`LADDER_FLOOR`)."""
    name = TOLERANCE_OPTION.get(path, "tolerance")
    if name == "tolerance":  # None: the local default
        value, default = options.local_tolerance, LOCAL_TOLERANCE
    else:
        value = getattr(options, name)
        default = {f.name: f.default for f in fields(ReduceOptions)}[name]
    return [
        replace(options, **{name: step}).of(path, meters_per_unit)[1]
        for step in ladder(value, LADDER_FLOOR * default)
    ]


def _fit_ladder(
    tracks: Sequence[Track],
    metric: str,
    steps: Sequence[Sequence[float]],
    options: ReduceOptions,
    looping: AbstractSet[int] = frozenset(),
    linear: bool = False,
) -> list[Fit | Verdict | str]:
    """Per track, the smallest fit over its tolerances ``steps[i]`` (loosest first); on equal
    bytes the loosest step's. A track no step fits gets the loosest step's reason. Tracks of
    equal tolerance at a step are fitted together; ``looping`` and ``linear`` as in
    :func:`_fit_group`."""
    best: list[Fit | Verdict | str | None] = [None] * len(tracks)
    for level in range(max(len(s) for s in steps)):
        batches: dict[float, list[int]] = defaultdict(list)
        for i, own in enumerate(steps):
            if level < len(own):
                batches[own[level]].append(i)
        for tolerance, members in batches.items():
            subset = [tracks[i] for i in members]
            if level == 0:
                fits = _fit_group(subset, metric, tolerance, options, None, looping, linear)
                for i, fit in zip(members, fits, strict=True):
                    best[i] = fit
                continue
            # a tighter step is only worth fitting for fewer bytes than the best so far
            below = [best[i].bytes if isinstance(best[i], fitting.Fit) else None for i in members]
            fits = _fit_group(subset, metric, tolerance, options, below, looping, linear)
            for i, fit in zip(members, fits, strict=True):
                old = best[i]
                if isinstance(fit, fitting.Fit) and (
                    not isinstance(old, fitting.Fit) or fit.bytes < old.bytes
                ):
                    best[i] = fit
    assert all(f is not None for f in best)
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


#: Key times sampled per animation to measure lever arms and object-space errors, at most
#: (evenly chosen among the animation's key times beyond that).
OBJECT_SAMPLES = 2048


def _animations(
    tracks: Sequence[Track], chosen: set[int], nodes: dict[Any, int]
) -> dict[Any, tuple[list[int], list[int]]]:
    """Per animation (``owner[0]``): its tracks of the hierarchy's nodes, and those of
    them in ``chosen``."""
    out: dict[Any, tuple[list[int], list[int]]] = defaultdict(lambda: ([], []))
    for i, t in enumerate(tracks):
        if t.owner and t.owner[1] in nodes and t.path in tree.CHANNELS:
            every, mine = out[t.owner[0]]
            every.append(i)
            if i in chosen:
                mine.append(i)
    return out


def _sample_times(tracks: Sequence[Track]) -> Any:
    """The key times of ``tracks`` together, at most :data:`OBJECT_SAMPLES` of them."""
    at = np.unique(np.concatenate([np.asarray(t.times, dtype=np.float64) for t in tracks]))
    if at.size > OBJECT_SAMPLES:
        at = at[np.linspace(0, at.size - 1, OBJECT_SAMPLES).round().astype(int)]
    return at


def _object_shares(
    tracks: Sequence[Track],
    groups: dict[Any, list[int]],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
) -> dict[int, float]:
    """Per track of an animation measured in object space, its share ``k`` of the world
    budget: its tolerance (track units) per scene unit of world error; tracks not in it are
    measured per channel.

    An animation is measured in object space with ``error="object"`` when some animated
    node of it has an animated ancestor (a chain for errors to add up along) and its world
    transforms are finite. The world
    budget is split between its chosen tracks by :func:`retime.measures.hierarchy.budget`
    (with ``shell``), once, for a budget of one scene unit; each share is rounded down to a
    power of ``2^(1/4)``, so that tracks of nearly equal shares are fitted together. The
    shares do not depend on the tolerance.
    """
    if options.error != "object" or hierarchy is None:
        return {}
    chosen = {i for members in groups.values() for i in members}
    if not chosen or not any(tracks[i].owner for i in chosen):
        return {}
    h = hierarchy()
    if h is None:
        return {}
    nodes = h.index()
    out: dict[int, float] = {}
    for every, mine in _animations(tracks, chosen, nodes).values():
        node_of = {i: nodes[tracks[i].owner[1]] for i in mine}
        animated = set(node_of.values())
        ancestors = {n: tree.ancestors(h, n) for n in animated}
        if not mine or not any(animated.intersection(a) for a in ancestors.values()):
            continue
        at = _sample_times([tracks[i] for i in every])
        local = tree.channels_at([tracks[i] for i in every], nodes, at)
        fitted = {(node_of[i], tracks[i].path) for i in mine}
        split = tree.budget(h, local, at.size, 1.0, options.shell / meters_per_unit, fitted)
        if split is None:  # world transforms that overflow: measured per channel
            continue
        for i in mine:
            # a channel that stays put is fitted with its own tolerance (one key, off by
            # no more than it moves); the measured error below includes it
            k = split.tolerances.get((node_of[i], tracks[i].path), 0.0)
            if not (k > 0 and math.isfinite(k)):
                continue
            out[i] = 2.0 ** (math.floor(4 * math.log2(k)) / 4)
    return out


#: The largest rest-pose size (metres) of the animated nodes of a file that ``reduce`` takes at
#: its word. glTF's unit is the metre, but exporters write centimetres as metres (the Khronos
#: Fox: 121 "metres" long): beyond this the default object-space budget and shell
#: (:data:`retime.options.OBJECT_TOLERANCE`, :data:`~retime.options.OBJECT_SHELL`) scale
#: with the rig, as if it were :data:`REFERENCE_SIZE` across.
PLAUSIBLE_SIZE = 20.0
#: The size the default budget is stated for: a person (CesiumMan's rest pose: 1.5 m).
REFERENCE_SIZE = 1.5


def rig_size(
    tracks: Sequence[Track], hierarchy: Callable[[], Hierarchy | None] | None
) -> float | None:
    """The diagonal of the box around the rest-pose world positions of the nodes animated by
    ``tracks`` (scene units), or ``None`` with fewer than two such nodes or no hierarchy."""
    h = hierarchy() if hierarchy is not None else None
    if h is None:
        return None
    nodes = h.index()
    animated = sorted({nodes[t.owner[1]] for t in tracks if t.owner and t.owner[1] in nodes})
    if len(animated) < 2:
        return None
    positions = tree.worlds(h, {}, 1)[0][animated, :3, 3]
    return float(np.linalg.norm(np.ptp(positions, axis=0)))


def object_budget(
    tracks: Sequence[Track],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
) -> tuple[float, float, float]:
    """``(budget, shell, scale)``: the object-space tolerance and shell in metres, and the
    factor the defaults were scaled by.

    The defaults are 0.3 mm at 10 cm (:data:`~retime.options.OBJECT_TOLERANCE`,
    :data:`~retime.options.OBJECT_SHELL`), for rigs whose animated nodes span at most
    :data:`PLAUSIBLE_SIZE` in metres. A larger rig is taken to be in other units (a fox of
    121 m is centimetres): each default not given is scaled by ``size / REFERENCE_SIZE``, so
    that it is the same share of the rig as on a person. What is given is used as given.
    The scale depends on the file alone, never on the tolerance (monotony holds)."""
    scale = 1.0
    if options.error == "object" and (options.tolerance is None or options.shell is None):
        size = rig_size(tracks, hierarchy)
        if size is not None and size * meters_per_unit > PLAUSIBLE_SIZE:
            scale = size * meters_per_unit / REFERENCE_SIZE
    budget = OBJECT_TOLERANCE * scale if options.tolerance is None else options.tolerance
    shell = OBJECT_SHELL * scale if options.shell is None else options.shell
    return budget, shell, scale


#: How far above the tolerance the object-space configurations reach (:func:`_choose_config`):
#: the split of :func:`retime.measures.hierarchy.budget` bounds the worst case, in which
#: every joint's error points the same way at the same time; measured errors are smaller.
OBJECT_REACH = 10.0


def _fit_cumulative(
    tracks: Sequence[Track],
    metric: str,
    steps: Sequence[Sequence[float]],
    options: ReduceOptions,
    looping: AbstractSet[int] = frozenset(),
    linear: bool = False,
) -> list[list[Fit | Verdict | str]]:
    """Per track and step (``steps[i]``, tightest first), the smallest fit at that step or a
    tighter one (a reason where none fits): each step searches only below the best of the
    tighter ones. Tracks of equal tolerance at a step are fitted together; ``looping`` and
    ``linear`` as in :func:`_fit_group`."""
    best: list[Fit | Verdict | str | None] = [None] * len(tracks)
    out: list[list[Fit | Verdict | str]] = [[] for _ in tracks]
    for level in range(max(len(s) for s in steps)):
        batches: dict[float, list[int]] = defaultdict(list)
        for i, own in enumerate(steps):
            if level < len(own):
                batches[own[level]].append(i)
        for tolerance, members in batches.items():
            subset = [tracks[i] for i in members]
            below = [best[i].bytes if isinstance(best[i], fitting.Fit) else None for i in members]
            fits = _fit_group(subset, metric, tolerance, options, below, looping, linear)
            for i, fit in zip(members, fits, strict=True):
                old = best[i]
                if isinstance(fit, fitting.Fit):
                    if not isinstance(old, fitting.Fit) or fit.bytes < old.bytes:
                        best[i] = fit
                elif not isinstance(old, fitting.Fit) and fit is not None:
                    best[i] = fit  # the loosest step's reason
        for i in range(len(tracks)):
            current = best[i]
            out[i].append(current if current is not None else "cannot be reduced")
    return out


def _file_bytes(tracks: Sequence[Track], fits: dict[int, Fit], written: Sequence[int]) -> int:
    """glTF animation bytes of the file with the fits ``written`` in place of their tracks:
    key times shared by several tracks counted once while one of them keeps them."""
    written_set = set(written)
    total = sum(fits[i].bytes if i in written_set else _bytes(t) for i, t in enumerate(tracks))
    shared: dict[Any, list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        key = _shared_times(track)
        if key is not None:
            shared[key].append(i)
    for members in shared.values():
        keeping = sum(i not in written_set for i in members)
        if keeping > 1:
            total -= (keeping - 1) * 4 * tracks[members[0]].keys
    return total


def _choose_config(
    tracks: Sequence[Track],
    fitted: dict[int, Fit],
    by_config: dict[int, list[Fit | Verdict | str]],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
) -> tuple[int | None, dict[int, float]]:
    """The configuration of the object-space tracks to write, and their measured errors.

    Configuration ``c`` gives every track its best fit within ``k x_c`` (its share ``k``,
    :func:`_object_shares`, of the world error ``x_c``: the steps of the ladder from
    :data:`OBJECT_REACH` times the tolerance down to the floor). Each is measured on its
    output (:func:`_object_errors`); of those whose worst error is within the tolerance, the
    one with the fewest bytes (:func:`_file_bytes`; on a tie the loosest). The steps are the
    same numbers whatever the tolerance and the test is monotone in it, so a looser
    tolerance chooses among more configurations and never writes more bytes. ``None`` if no
    configuration is within the tolerance."""
    count = len(next(iter(by_config.values())))
    best: tuple[int, int, dict[int, float]] | None = None
    for c in range(count):
        fits = dict(fitted)
        fits.update({i: f[c] for i, f in by_config.items() if isinstance(f[c], fitting.Fit)})
        written = _worth_writing(tracks, fits)
        changed = {i: _written(tracks[i], fits[i]) for i in written}
        # every fitted track measured: a node whose channels all stay put is fitted with
        # its own tolerance, and what it carries must be within the budget too
        measured = set(by_config) | set(fitted)
        errors = _object_errors(tracks, changed, measured, options, meters_per_unit, hierarchy)
        # the budget: _plan gives options whose tolerance is set
        if max(errors.values(), default=0.0) > options.local_tolerance:
            continue
        total = _file_bytes(tracks, fits, written)
        if best is None or total < best[1]:
            best = (c, total, errors)
    return (None, {}) if best is None else (best[0], best[2])


def _object_errors(
    tracks: Sequence[Track],
    changed: dict[int, Track],
    measured: set[int],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
) -> dict[int, float]:
    """Per track of ``measured``, the worst world-space displacement (metres) of the origin
    and shell points of its node and of every node below it in the output (``changed`` in
    place of the originals), at the key times of its animation
    (:func:`retime.measures.hierarchy.object_errors`)."""
    h = hierarchy() if hierarchy is not None else None
    if h is None:
        return {}
    nodes = h.index()
    out: dict[int, float] = {}
    for every, mine in _animations(tracks, measured, nodes).values():
        if not mine:
            continue
        at = _sample_times([tracks[i] for i in every])
        before = tree.channels_at([tracks[i] for i in every], nodes, at)
        after = tree.channels_at(
            [changed.get(i, tracks[i]) for i in every],
            nodes,
            at,
            [tracks[i].owner for i in every],
        )
        shell = options.shell / meters_per_unit
        error = tree.object_errors(h, before, after, at.size, shell) * meters_per_unit
        # what a node carries: itself and every node below it
        carried = error.copy()
        for k in range(h.size):
            for j in tree.ancestors(h, k):
                carried[j] = max(carried[j], error[k])
        for i in mine:
            out[i] = float(carried[nodes[tracks[i].owner[1]]])
    return out


def plan(
    tracks: Sequence[Track],
    options: ReduceOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
    hierarchy: Callable[[], Hierarchy | None] | None = None,
) -> Plan:
    """Decide what ``reduce`` does: per track the smallest representation within tolerance.

    Tracks of the same property, interpolation and precision are fitted together; the frame
    rate does not matter (baked keys are told by their spacing, whatever it is).
    ``hierarchy`` gives the file's node tree (:attr:`retime.formats.base.Asset.hierarchy`),
    for ``error="object"``: its tolerances are split down each chain (:func:`_object_steps`)
    and the result is measured in object space (:attr:`Reduced.object_error`). The tracks of
    a loop (:func:`retime.measures.loops.looping`) keep equal first and last keys.
    """
    return _plan(tracks, options, meters_per_unit, hierarchy, linear=False)


def plan_linear(
    tracks: Sequence[Track],
    options: ReduceOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
    hierarchy: Callable[[], Hierarchy | None] | None = None,
) -> Plan:
    """:func:`plan` for output that must be LINEAR keys (glTF ``interpolation="linear"``,
    USD time samples): the fitter restricted to LINEAR and STEP keys, measured against the
    original motion itself (fewer keys, and less error, than LINEAR keys of a cubic fit).

    Between two original LINEAR keys both the original and the fitted polyline are straight,
    so their difference is largest at an original key, where the fitter checks it: the
    tolerance holds at every moment, not only at the keys (for rotations up to slerp's bend,
    which is what players show of either). Rotations are fitted within all but
    :data:`retime.hermite.fit.BLEND_SHARE` of the tolerance, which is left to players that
    blend quaternion components (Blender), keys added where they need it. A track
    that is cubic already is made LINEAR keys by ``bake``'s numerics
    (:func:`retime.operations.bake.linear_fits`), within the tolerance of its own curve at
    every moment.
    """
    return _plan(tracks, options, meters_per_unit, hierarchy, linear=True)


def _plan(
    tracks: Sequence[Track],
    options: ReduceOptions,
    meters_per_unit: float,
    hierarchy: Callable[[], Hierarchy | None] | None,
    linear: bool,
) -> Plan:
    """:func:`plan`, or with ``linear`` :func:`plan_linear`."""
    cyclic, implied = loops.loop_seams(tracks, options.loop, options, meters_per_unit)
    # a loop whose closing key is implied is fitted open: a player goes from its last key
    # to its first in no time, and the velocities there, a seam interval apart, differ as
    # the motion's do over one interval; the fit's own end slopes follow the motion into
    # and out of the wrap (CesiumMan: every track's velocity change there at most the
    # input's), where one slope for both ends would cost keys (docs/loops.md)
    cyclic = [c and seam is None for c, seam in zip(cyclic, implied, strict=True)]
    looping = {id(t) for t, loop in zip(tracks, cyclic, strict=True) if loop}
    reasons: list[Verdict | str | None] = [
        selection_reason(t, _paths(options.paths), include_step=True, verb=NAME) for t in tracks
    ]
    # the object-space budget and shell in metres, the defaults scaled with the rig
    budget, shell, scale = object_budget(tracks, options, meters_per_unit, hierarchy)
    in_object = replace(options, tolerance=budget, shell=shell)
    # tracks a file stores at one set of times (a USD SkelAnimation): reduced together
    shared = shared_samples.plan_shared(
        tracks,
        reasons,
        in_object if options.error == "object" else options,
        meters_per_unit,
        hierarchy,
    )
    groups: dict[tuple[str, str, str, bool], list[int]] = defaultdict(list)
    whole: list[int] = []  # USD matrix ops, fitted apart (retime.measures.matrices)
    for i, track in enumerate(tracks):
        if reasons[i] is not None or i in shared:
            continue
        if track.path == TRANSFORM:
            whole.append(i)
        else:
            baked = track.interpolation != CUBIC and evenly_keyed(track)
            groups[track.path, track.interpolation, track.stored_as, baked].append(i)
    outcomes: list[Outcome | None] = [None] * len(tracks)
    changed: dict[int, Track] = {}
    fitted: dict[int, Fit] = {}
    shares = _object_shares(tracks, groups, in_object, meters_per_unit, hierarchy)
    floor = LADDER_FLOOR * LOCAL_TOLERANCE * scale
    configs = ladder(OBJECT_REACH * budget, floor) if shares else []
    # per track measured in object space: its best fit at or below each configuration
    by_config: dict[int, list[Fit | Verdict | str]] = {}
    for (_, interpolation, _, baked), members in groups.items():
        if linear and interpolation == CUBIC:
            _linearise(
                [tracks[i] for i in members],
                members,
                options,
                meters_per_unit,
                reasons,
                outcomes,
                changed,
            )
            continue
        path = tracks[members[0]].path
        share = 1.0 if baked else SPARSE_TOLERANCE_SHARE
        metric, _ = options.of(path, meters_per_unit)
        # LINEAR rotations leave a share to players that blend quaternion components
        if linear and metric == "angle":
            share *= 1.0 - fitting.BLEND_SHARE
        # a track that is not baked (authored, or reduced already) keeps its local hundredth
        # of the tolerance: a share of the object budget would let a second run add another
        # budget's worth of error to the first's
        own = [i for i in members if i not in shares or not baked]
        tree_members = [i for i in members if i in shares and baked]
        if tree_members:
            steps = [
                [shares[i] * x / meters_per_unit * share for x in reversed(configs)]
                for i in tree_members
            ]
            found = _fit_cumulative(
                [tracks[i] for i in tree_members], metric, steps, options, looping, linear
            )
            for i, per_level in zip(tree_members, found, strict=True):
                by_config[i] = per_level[::-1]  # loosest first, as configs
        if not own:
            continue
        local = _local_steps(path, options, meters_per_unit)
        steps = [[t * share for t in local] for _ in own]
        fits = _fit_ladder([tracks[i] for i in own], metric, steps, options, looping, linear)
        for i, fit in zip(own, fits, strict=True):
            if isinstance(fit, (str, Verdict)):
                reasons[i] = fit
                continue
            fitted[i] = fit
    errors: dict[int, float] = {}
    if by_config:
        chosen, errors = _choose_config(
            tracks, fitted, by_config, in_object, meters_per_unit, hierarchy
        )
        for i, per_config in by_config.items():
            fit = per_config[chosen] if chosen is not None else None
            if isinstance(fit, fitting.Fit):
                fitted[i] = fit
            elif chosen is None:
                reasons[i] = (
                    "cannot be reduced: no fit keeps the object-space error within "
                    "the tolerance (error=object)"
                )
            else:
                reasons[i] = fit if fit is not None else per_config[0]
    for i in whole:
        found = _matrix_fit(tracks[i], options, meters_per_unit)
        if isinstance(found, str):
            reasons[i] = found
        else:
            fitted[i] = found
    for i, fit in fitted.items():
        track = tracks[i]
        metric, tolerance = options.of(track.path, meters_per_unit)
        if linear:
            share = 1.0 if evenly_keyed(track) else SPARSE_TOLERANCE_SHARE
            if fit.interpolation == LINEAR and i not in by_config:
                # the last pass: every key a greedy pass can drop within the fit's tolerance
                kept = (1.0 - fitting.BLEND_SHARE) * share if metric == "angle" else share
                fit = fitted[i] = linear_prune.prune_fit(fit, track, metric, tolerance * kept)
            if metric == "angle" and fit.interpolation != STEP:
                # keys added where a player that blends components would stray from slerp
                budget = linear_prune.blend_budget(track, fitting.BLEND_SHARE * tolerance * share)
                fit = fitted[i] = _for_blending(fit, budget)
        outcomes[i] = Reduced(
            every_frame=evenly_keyed(track),
            keys_after=fit.keys,
            interpolation_after=fit.interpolation,
            max_error=options.in_units(track.path, fit.max_error, meters_per_unit),
            bytes_before=_bytes(track),
            bytes_after=fit.bytes,
            object_error=errors.get(i),
            object_budget=budget if i in errors else None,
        )
    # LINEAR output is for players: a rotation's keys made to play right where components are
    # blended are worth writing when smaller than the track, whatever its times share
    worth = (
        [i for i, fit in fitted.items() if fit.bytes < _bytes(tracks[i])]
        if linear
        else _worth_writing(tracks, fitted)
    )
    for i in sorted(worth):
        changed[i] = _written(tracks[i], fitted[i], cyclic[i] or tracks[i].loop)
    for i in fitted.keys() - changed.keys():
        reasons[i] = unchanged("already sparse: no smaller representation within the tolerance")
    for i, result in shared.items():
        new = result.track
        if new is None:
            reasons[i] = result.reason
            continue
        track = tracks[i]
        outcomes[i] = Reduced(
            every_frame=evenly_keyed(track),
            keys_after=new.keys,
            interpolation_after=new.interpolation,
            max_error=options.in_units(track.path, result.max_error, meters_per_unit),
            bytes_before=_bytes(track),
            bytes_after=_bytes(new),
            object_error=result.object_error,
        )
        changed[i] = new
    return Plan.of(reasons, [changed[i] for i in sorted(changed)], outcomes)


def _paths(paths: Sequence[str]) -> tuple[str, ...]:
    """The track paths ``reduce`` reduces for its ``paths`` option: USD's Euler rotation ops
    are rotations too, and a matrix op's whole matrix is chosen with all its parts."""
    chosen = tuple(paths)
    if "rotation" in chosen:
        chosen += (EULER,)
    if {"translation", "rotation", "scale"} <= set(chosen):
        chosen += (TRANSFORM,)
    return chosen


def _matrix_fit(track: Track, options: ReduceOptions, meters_per_unit: float) -> Fit | str:
    """The fewest samples of a matrix track (path ``transform``, ``(n, 16)`` row-major
    values) within the translation, angle and scale tolerances together
    (:func:`retime.measures.matrices.fewest_samples`), as LINEAR keys; its ``max_error`` is
    the worst of the three as a share of its tolerance. A matrix that is not baked may move
    only :data:`SPARSE_TOLERANCE_SHARE` of them, as every other track."""
    if track.interpolation != LINEAR:
        return "held samples: kept as they are"
    share = 1.0 if evenly_keyed(track) else SPARSE_TOLERANCE_SHARE
    matrices = track.values.reshape(-1, 4, 4)
    kept, measured = matrices_fit.fewest_samples(
        track.times,
        matrices,
        share * options.local_tolerance / meters_per_unit,
        share * math.radians(options.angle_tolerance),
        share * options.scale_tolerance,
    )
    values = track.values[kept]
    return fitting.Fit(kept, track.times[kept], values, None, None, LINEAR, measured.share)


def _written(track: Track, fit: Fit, loop: bool = False) -> Track:
    """The track of ``fit``'s keys in place of ``track``; a fit rounded to int16 steps
    (:func:`_as_int16`) is stored as ``int16``, which the glTF writer writes as a normalized
    SHORT accessor."""
    new = track.with_keys(
        fit.times, fit.values, fit.interpolation, fit.in_slopes, fit.out_slopes, loop
    )
    return replace(new, stored_as="int16") if fit.value_bytes == 2 else new


def _for_blending(fit: Fit, budget: float) -> Fit:
    """A LINEAR rotation fit with keys added on its slerp path where a player that blends
    quaternion components would stray more than ``budget`` from it
    (:func:`retime.hermite.fit.split_for_blending`)."""
    times, values = fitting.split_for_blending(fit.times, fit.values, budget)
    if times.size == fit.times.size:
        return fit
    indices = np.arange(times.size)  # no longer the input's samples: not read by reduce
    return fitting.Fit(indices, times, values, None, None, fit.interpolation, fit.max_error)


def _linearise(
    tracks: Sequence[Track],
    members: Sequence[int],
    options: ReduceOptions,
    meters_per_unit: float,
    reasons: list[Verdict | str | None],
    outcomes: list[Outcome | None],
    changed: dict[int, Track],
) -> None:
    """Cubic tracks as the fewest LINEAR keys within the tolerances of their own curve
    (``bake``'s numerics), into ``reasons``, ``outcomes`` and ``changed`` at ``members``:
    written whatever their size, as output that must be LINEAR asks."""
    for i, track, result in zip(
        members, tracks, bake.linear_fits(tracks, options, meters_per_unit), strict=True
    ):
        if isinstance(result, str):
            reasons[i] = result
            continue
        new, baked = result
        outcomes[i] = Reduced(
            every_frame=False,
            keys_after=new.keys,
            interpolation_after=new.interpolation,
            max_error=baked.max_error,
            bytes_before=_bytes(track),
            bytes_after=_bytes(new),
        )
        changed[i] = new
