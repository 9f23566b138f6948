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

import dataclasses
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from .._lazy import module
from ..errors import name_options
from ..hermite import evaluate
from ..hermite.loops import seam_gap
from ..options import ReduceOptions
from ..plan import Outcome, Plan, Reported, Summary, Verdict, selection_reason, unchanged
from ..track import CUBIC, STEP, Track
from . import bake

np = module("numpy")
loops = module("retime.measures.loops")
# The fitting module is the largest of the Hermite package (a tenth of the command line's
# start-up): loaded when ``reduce`` first fits, not by every command that lists its options.
fitting = module("retime.hermite.fit")

if TYPE_CHECKING:
    from ..hermite.fit import Fit

NAME = "reduce"
VERB = "reduced"
OPTIONS = ReduceOptions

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
#: intervals is one and the same (to 0.1 %).
BAKED_MIN_KEYS = 8
BAKED_SHARE = 0.8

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
    A reduced or hand-keyed track has keys at scattered intervals."""
    if track.keys < BAKED_MIN_KEYS:
        return False
    gaps = np.diff(track.times)
    step = np.median(gaps)
    return bool(np.mean(np.abs(gaps - step) <= step * 1e-3) >= BAKED_SHARE)


def _bytes(track: Track) -> int:
    """glTF bytes of a track as it is: a float32 time and value(s) per key."""
    per_key = track.components * (3 if track.interpolation == CUBIC else 1)
    return 4 * track.keys * (1 + per_key)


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


def _fit_group(
    tracks: Sequence[Track],
    metric: str,
    tolerance: float,
    options: ReduceOptions,
    cyclic: Sequence[bool] = (),
    linear: bool = False,
) -> list[Fit | Verdict | str]:
    """The best fit of each track of one kind, or why there is none. ``cyclic``: per track,
    whether it is a loop, fitted with equal first and last values (and, but for LINEAR keys,
    whose slopes are their chords, slopes) where it closes within ``tolerance``
    (:func:`_closed`), the tolerance checked against the original motion. With ``linear``
    the best LINEAR fit (STEP stays STEP), for output that must be LINEAR keys."""
    cyclic = list(cyclic) or [False] * len(tracks)
    kw: dict[str, Any] = {"metric": metric, "stored_as": tracks[0].stored_as}
    many, one = fitting.fit_linear_many, fitting.fit_linear
    cubic = not linear or tracks[0].interpolation == STEP
    if cubic:
        many, one = fitting.best_fit_many, fitting.best_fit
        kw.update(
            interpolation_of_input=tracks[0].interpolation,
            tangents=options.tangents,
            ends=options.ends,
            continuity=options.continuity,
        )
    originals = [motion(t) for t in tracks]
    motions = [
        _closed(m, metric, tolerance) if loop else m
        for m, loop in zip(originals, cyclic, strict=True)
    ]
    candidates = None if tracks[0].interpolation == STEP else [m[2] for m in motions]
    looping = {"cyclic": cyclic} if cubic and any(cyclic) else {}
    try:
        found = many([m[:2] for m in motions], tolerance, candidates=candidates, **kw, **looping)
        return [
            _against(fit, o, m, metric, tolerance, kw["stored_as"])
            for fit, o, m in zip(found, originals, motions, strict=True)
        ]
    except ValueError:  # one track spoils the batch (ToleranceError too): fit each alone
        pass
    fits: list[Fit | Verdict | str] = []
    for (times, values, mask), track, original, loop in zip(
        motions, tracks, originals, cyclic, strict=True
    ):
        try:
            tie = {"cyclic": True} if loop and cubic else {}
            fit = one(times, values, tolerance, candidates=mask, **kw, **tie)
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
    fit: Fit,
    original: tuple[Any, Any, Any],
    fitted: tuple[Any, Any, Any],
    metric: str,
    tolerance: float,
    stored_as: str,
) -> Fit | str:
    """``fit`` of the motion ``fitted``, with its worst deviation from the ``original``
    motion where the two differ (a loop closed by :func:`_closed`); beyond ``tolerance``
    (the last sample's own difference, rounded to the file's precision): why not reduced."""
    if fitted[1] is original[1]:
        return fit
    error = float(
        fitting.player_error(
            original[0], original[1], fit, metric=metric, stored_as=stored_as
        ).max()
    )
    if error > tolerance:
        return "the loop's seam cannot be closed within the tolerance"
    return dataclasses.replace(fit, max_error=max(error, fit.max_error))


def plan(
    tracks: Sequence[Track],
    options: ReduceOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
) -> Plan:
    """Decide what ``reduce`` does: per track the smallest representation within tolerance.

    Tracks of the same property, interpolation and precision are fitted together; the frame
    rate does not matter (baked keys are told by their spacing, whatever it is). The tracks
    of a loop (:func:`retime.measures.loops.looping`) keep equal first and last keys.
    """
    return _plan(tracks, options, meters_per_unit, linear=False)


def plan_linear(
    tracks: Sequence[Track],
    options: ReduceOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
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
    return _plan(tracks, options, meters_per_unit, linear=True)


def _plan(
    tracks: Sequence[Track], options: ReduceOptions, meters_per_unit: float, linear: bool
) -> Plan:
    """:func:`plan`, or with ``linear`` :func:`plan_linear`."""
    cyclic = loops.looping(tracks, options.loop, options, meters_per_unit)
    reasons: list[Verdict | str | None] = [
        selection_reason(t, options.paths, include_step=True, verb=NAME) for t in tracks
    ]
    groups: dict[tuple[str, str, str, bool], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        if reasons[i] is None:
            baked = track.interpolation != CUBIC and _evenly_keyed(track)
            groups[track.path, track.interpolation, track.stored_as, baked].append(i)
    outcomes: list[Outcome | None] = [None] * len(tracks)
    changed: dict[int, Track] = {}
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
        metric, tolerance = options.of(tracks[members[0]].path, meters_per_unit)
        if not baked:
            tolerance *= SPARSE_TOLERANCE_SHARE
        # LINEAR rotations leave a share to players that blend quaternion components
        blend = fitting.BLEND_SHARE * tolerance if linear and metric == "angle" else 0.0
        fits = _fit_group(
            [tracks[i] for i in members],
            metric,
            tolerance - blend,
            options,
            [cyclic[i] for i in members],
            linear,
        )
        for i, fit in zip(members, fits, strict=True):
            track = tracks[i]
            if isinstance(fit, (str, Verdict)):
                reasons[i] = fit
                continue
            if blend and fit.interpolation != STEP:
                fit = _for_blending(fit, blend)
            outcomes[i] = Reduced(
                every_frame=_evenly_keyed(track),
                keys_after=fit.keys,
                interpolation_after=fit.interpolation,
                max_error=options.in_units(track.path, fit.max_error, meters_per_unit),
                bytes_before=_bytes(track),
                bytes_after=fit.bytes,
            )
            if fit.bytes >= _bytes(track):
                reasons[i] = unchanged(
                    "already sparse: no smaller representation within the tolerance"
                )
                continue
            changed[i] = track.with_keys(
                fit.times,
                fit.values,
                fit.interpolation,
                fit.in_slopes,
                fit.out_slopes,
                cyclic[i] or track.loop,
            )
    return Plan.of(reasons, [changed[i] for i in sorted(changed)], outcomes)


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
