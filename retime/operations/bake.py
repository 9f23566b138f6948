"""``bake``: the file's own curves, as LINEAR keys that every player plays the same.

Blender's glTF importer keeps CUBICSPLINE key values but drops their tangents, and Blender
4.5's USD importer drops USD splines: a cubic curve plays as authored only where a player
implements it. LINEAR keys (glTF LINEAR samplers, USD time samples) play the same in every
player. ``bake`` plays each chosen cubic track as the file does (the glTF CUBICSPLINE formula,
USD Hermite splines; rotations normalised) and writes the fewest LINEAR keys (slerp for
rotations, as players interpolate them) that stay within the tolerance of that curve
everywhere, not only where they are checked. A track that is already LINEAR or STEP plays
the same everywhere already: it is unchanged.

The guarantee, and why it holds between the times that are checked. On each segment of the
original curve ``c`` (a cubic between two keys) the samples are ``m`` equal steps ``h``
apart, the segment's keys among them, and the fitted LINEAR curve ``L`` has its keys at
samples. So between two neighbouring samples ``L`` is a straight line and ``e = L - c`` a
cubic with ``e'' = -c''``; linear interpolation's error bound gives, on that step,

    |e(t)| <= max(|e(s_j)|, |e(s_j+1)|) + h² / 8 · max |c''|.

``c''`` is linear on a segment, so its largest value is at one end: ``|2 c2|`` or ``|6 c3 Δ
+ 2 c2|`` in the power form ``c = c3 s³ + c2 s² + c1 s + c0``. ``m`` is chosen per segment
so that the second term is at most :data:`BETWEEN_SHARE` of the tolerance, and the fitter
holds the samples within the rest. Rotation keys also leave
:data:`retime.hermite.fit.BLEND_SHARE` of the angle tolerance to players that blend
quaternion components instead of slerping (Blender): keys are added on the slerp path where
neighbours are too far apart for that (:mod:`retime.hermite.fit.blending`). For rotations
the bound is applied to the quaternion curve before it is normalised where its length stays
near 1 (at least :data:`DIP_LENGTH`), with the rotation angle at most ``π`` times the
distance of two unit quaternions; on a segment where it dips shorter (neighbouring keys in
opposite hemispheres, as Blender exports bones that point down), to the normalised curve,
whose bend is bounded from the curve's piece by piece (:func:`_adaptive`: samples dense
where the curve swings round near zero length, few elsewhere). The fitted keys end with
:func:`retime.linear_prune.prune`, which drops every key whose removal keeps the samples
within the fitter's share.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from .. import linear_prune
from .._lazy import module
from ..hermite import evaluate
from ..hermite.playback import power_coefficients
from ..options import Tolerances, option
from ..plan import Outcome, Plan, Reported, Summary, Verdict, selection_reason, unchanged
from ..track import CUBIC, Track

np = module("numpy")
# The fitting module is the largest of the Hermite package: loaded when ``bake`` first fits.
fitting = module("retime.hermite.fit")

NAME = "bake"
VERB = "baked"

#: The properties ``bake`` plays and writes.
BAKE_PATHS = ("translation", "rotation", "scale", "weights")

#: The share of the tolerance the motion between two neighbouring samples may add to the
#: error at the samples (module docstring); the fitter holds the samples within the rest.
BETWEEN_SHARE = 0.25

#: The most samples one segment of the original curve is checked at: a segment that would
#: need more (a curve bending hard within a tolerance far below it) is left alone, saying so.
MAX_SAMPLES_PER_SEGMENT = 4096

#: The most samples of one track's curve: what a bake may hold of a track, bounded before
#: anything is allocated (the default ``--max-samples``).
MAX_SAMPLES_PER_TRACK = 10_000_000

#: Write options this operation fixes: LINEAR keys, which are what USD time samples hold.
FIXED_OUTPUT = {"usd_output": "samples", "interpolation": "linear"}

HELP = "play cubic curves as the file does and write them as LINEAR keys every player plays"
DESCRIPTION = (
    "Play each cubic track (glTF CUBICSPLINE, USD splines) as the file does and write the "
    "fewest LINEAR keys (slerp for rotations) that stay within the tolerance of that curve at "
    "every moment: glTF LINEAR samplers, USD time samples. Blender's glTF importer drops "
    "CUBICSPLINE tangents and Blender 4.5 drops USD splines; LINEAR keys play the same "
    "everywhere. Tracks that are LINEAR or STEP already are unchanged."
)
EXAMPLES = """\
examples:
  retime bake walk_reduced.glb -o walk_linear.glb
  retime bake shot_splines.usda -o shot_samples.usda --samples-per-frame 2
  retime bake exports/ -o baked/ -j 4 --tolerance 0.0005

The guarantee: at every moment between the first and last key, the baked LINEAR keys as a
player interpolates them (float32 keys, slerp for rotations) are within the tolerance of the
file's own curve, not only at the times that are checked.
"""


@dataclass(frozen=True)
class BakeOptions(Tolerances):
    """How closely ``bake``'s LINEAR keys follow the file's curves (:class:`Tolerances`),
    and which properties it bakes (``paths``)."""

    paths: tuple[str, ...] = option(
        BAKE_PATHS,
        "comma-separated animated properties to bake, from {choices} (default: all)",
        choices=BAKE_PATHS,
        metavar="LIST",
        group="what to bake",
    )


OPTIONS = BakeOptions


@dataclass(frozen=True, eq=False)
class Baked(Outcome):
    """What ``bake`` measured of a track it baked: its LINEAR keys, how many samples of the
    file's curve they were checked at, and their worst deviation there (in the tolerance's
    unit: degrees, metres, the property's own)."""

    keys_after: int
    samples_checked: int
    max_error: float

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        unit = {"rotation": "°", "translation": " m"}.get(track.path, "")
        return (
            f"{track.keys} cubic -> {self.keys_after} LINEAR keys, max error "
            f"{self.max_error:.3g}{unit} at {self.samples_checked} samples of the curve"
        )

    @classmethod
    def summary(cls, tracks: Sequence[Reported]) -> Summary:
        """The tracks baked, with their keys before and after."""
        done = [t for t in tracks if t.changed and isinstance(t.outcome, Baked)]
        keys = ""
        if done:
            after = sum(t.outcome.keys_after for t in done)  # type: ignore[union-attr]
            keys = f" ({sum(t.keys for t in done)} cubic -> {after} LINEAR keys)"
        return Summary(len(done), keys)


OUTCOME = Baked


def _bends(track: Track) -> Any:
    """Per segment, ``max |c''|`` of the curve (at one end: ``c''`` is linear)."""
    dt = np.diff(track.times)[:, None]
    c3, c2 = _power(track)[:2]
    return np.maximum(
        np.linalg.norm(2.0 * c2, axis=1), np.linalg.norm(6.0 * c3 * dt + 2.0 * c2, axis=1)
    )


def _power(track: Track) -> Any:
    """The segments of a cubic track in power form ``(4, segments, k)``: ``c3, c2, c1, c0``
    in the time since the segment's start."""
    return power_coefficients(
        np.diff(track.times)[:, None],
        np.diff(track.values, axis=0),
        track.out_slopes[:-1],
        track.in_slopes[1:],
        track.values[:-1],
    )


def _steps(width: Any, bend: Any, metric: str, tolerance: float) -> Any:
    """The least number of equal steps of each ``width`` whose straight lines miss a curve
    bending at most ``bend`` by at most :data:`BETWEEN_SHARE` of ``tolerance``."""
    scale = math.pi if metric == "angle" else 1.0
    budget = BETWEEN_SHARE * tolerance
    with np.errstate(divide="ignore", invalid="ignore"):
        steps = width * np.sqrt(bend * scale / (8.0 * budget))
    return np.maximum(np.ceil(np.nan_to_num(steps, nan=1.0, posinf=np.inf)), 1.0)


def sample_times(track: Track, metric: str, tolerance: float) -> tuple[Any, Any] | str:
    """The times at which ``bake`` samples the file's curve of a cubic track (its keys
    among them), and the index of each key in them; or why there are none.

    A segment is cut into equal steps (:func:`_steps`), except a rotation
    segment whose quaternion curve dips short (:func:`_dips`: neighbouring keys in
    opposite hemispheres). There the normalised curve turns fast only near the dip, so
    the segment is halved until each piece meets the bound of the module docstring with
    that piece's own bend (:func:`_adaptive`): dense samples at the dip, few elsewhere."""
    t = track.times
    bend = _bends(track)
    dips = _dips(track, bend) if metric == "angle" else np.zeros(bend.shape, dtype=bool)
    steps = _steps(np.diff(t), bend, metric, tolerance)
    pieces: dict[int, Any] = {}
    if dips.any():
        pieces = _adaptive(track, np.flatnonzero(dips), tolerance)
        if isinstance(pieces, str):
            return pieces
        for i, offsets in pieces.items():
            steps[i] = offsets.size
    if not np.isfinite(steps).all() or steps.max() > MAX_SAMPLES_PER_SEGMENT:
        return (
            f"its curve bends too sharply for the tolerance: a segment would need more "
            f"than {MAX_SAMPLES_PER_SEGMENT} samples"
        )
    if steps.sum() >= MAX_SAMPLES_PER_TRACK:
        return (
            f"its curve would need {steps.sum() + 1:.0f} samples for the tolerance, "
            f"more than {MAX_SAMPLES_PER_TRACK}"
        )
    counts = steps.astype(np.int64)
    seg = np.repeat(np.arange(t.size - 1), counts)
    first = np.cumsum(counts) - counts
    u = (np.arange(seg.size) - first[seg]) / counts[seg]
    for i, offsets in pieces.items():
        u[first[i] : first[i] + counts[i]] = offsets
    at = np.append(t[seg] + np.diff(t)[seg] * u, t[-1])
    return at, np.append(first, seg.size)


#: The most halvings of a dipping segment's pieces before a piece too short to meet the
#: bound is taken as a curve through zero length (no rotation there).
MAX_HALVINGS = 40


def _adaptive(track: Track, segments: Any, tolerance: float) -> dict[int, Any] | str:
    """Per dipping rotation segment, the starts of its pieces as fractions ``[0, 1)`` of
    it: each piece ``[a, b]`` of width ``h`` is halved until, with ``m`` its middle,

    * ``C2 = max(|c''(a)|, |c''(b)|)`` (exact: ``c''`` is linear),
    * ``C1 = |c'(m)| + C2 h / 2 >= max |c'|`` and ``R = |c(m)| - C1 h / 2 <= min |c|``,

    ``R > 0`` and ``π h² / 8 · (C2 / R + 4 C1² / R²) <= share · tolerance``: the bend of the
    normalised curve ``n = c / r`` (``r = |c|``), which is what a player shows, plus the
    bend of slerp between keys this close. ``n' = P c' / r`` with ``P`` the projection off
    ``c``, so ``|n''| <= |c''| / r + 3 |c'|² / r²``; slerp's bend is ``ω²`` with ``ω`` the
    angular speed of its keys, about the curve's ``C1 / R``. A segment that needs more than
    :data:`MAX_SAMPLES_PER_SEGMENT` pieces, or a piece halved :data:`MAX_HALVINGS` times, is
    why there are none."""
    dt = np.diff(track.times)
    c3, c2, c1, c0 = (c[segments] for c in _power(track))
    budget = BETWEEN_SHARE * tolerance
    seg = np.arange(segments.size)
    a = np.zeros(segments.size)
    width = np.ones(segments.size)
    done_seg, done_a = [], []
    for _ in range(MAX_HALVINGS):
        d = dt[segments[seg]]
        h = width * d
        s = (a + width / 2.0)[:, None] * d[:, None]
        lo, hi = a[:, None] * d[:, None], (a + width)[:, None] * d[:, None]
        c3s, c2s, c1s, c0s = c3[seg], c2[seg], c1[seg], c0[seg]
        second = np.maximum(
            np.linalg.norm(6.0 * c3s * lo + 2.0 * c2s, axis=1),
            np.linalg.norm(6.0 * c3s * hi + 2.0 * c2s, axis=1),
        )
        speed = np.linalg.norm((3.0 * c3s * s + 2.0 * c2s) * s + c1s, axis=1) + second * h / 2
        length = np.linalg.norm(((c3s * s + c2s) * s + c1s) * s + c0s, axis=1) - speed * h / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            bend = second / length + 4.0 * speed**2 / length**2
            ok = (length > 0.0) & (math.pi * h**2 / 8.0 * bend <= budget)
        done_seg.append(seg[ok])
        done_a.append(a[ok])
        seg, a, width = seg[~ok], a[~ok], width[~ok]
        if not seg.size:
            break
        counts = np.bincount(np.concatenate([*done_seg, seg, seg]), minlength=segments.size)
        if counts.max() > MAX_SAMPLES_PER_SEGMENT:
            break
        seg, a, width = np.repeat(seg, 2), np.repeat(a, 2), np.repeat(width, 2) / 2.0
        a[1::2] += width[1::2]
    if seg.size:
        return (
            f"its curve bends too sharply for the tolerance: a segment would need more "
            f"than {MAX_SAMPLES_PER_SEGMENT} samples"
        )
    found, starts = np.concatenate(done_seg), np.concatenate(done_a)
    return {int(segments[k]): np.sort(starts[found == k]) for k in range(segments.size)}


#: A rotation segment whose quaternion curve stays at least this long is bent as the curve
#: is (the bound of the module docstring); one that dips shorter is bent as the normalised
#: curve, which turns faster where the curve passes near zero (:func:`_adaptive`).
DIP_LENGTH = 0.9

#: Points per segment at which a rotation curve's length and speed are first looked at, and
#: the most a dipping segment is looked at (each round 8 times as many).
LENGTH_POINTS = 32
MAX_LENGTH_POINTS = 2048


def _lengths(track: Track, bend: Any) -> tuple[Any, Any]:
    """Per segment of a rotation curve, a lower bound of its length ``|c|`` and an upper
    bound of its speed ``|c'|``: both taken at ``p`` equal steps ``h`` of the segment,
    widened by what they can change between two of them (the speed by ``max |c''| h / 2``,
    the length by ``max |c'| h / 2``); a segment is looked at more closely (up to
    :data:`MAX_LENGTH_POINTS`) while its length bound is not positive."""
    t = track.times
    shortest = np.full(bend.shape, np.inf)
    fastest = np.zeros(bend.shape)
    todo = np.arange(bend.size)
    points = LENGTH_POINTS
    while todo.size:
        u = np.arange(points + 1) / points
        at = (t[todo, None] + np.diff(t)[todo, None] * u).ravel()
        values, slopes = evaluate(t, track.values, track.in_slopes, track.out_slopes, at)
        h = np.diff(t)[todo] / points
        speed = np.linalg.norm(slopes, axis=1).reshape(-1, points + 1).max(axis=1)
        speed = speed + bend[todo] * h / 2.0
        length = np.linalg.norm(values, axis=1).reshape(-1, points + 1).min(axis=1)
        shortest[todo] = length - speed * h / 2.0
        fastest[todo] = speed
        todo = todo[(shortest[todo] <= 0.0) & (length > 0.0)]
        points *= 8
        if points > MAX_LENGTH_POINTS:
            break
    return shortest, fastest


def _dips(track: Track, bend: Any) -> Any:
    """Per segment of a rotation curve, whether its quaternion curve may be shorter than
    :data:`DIP_LENGTH` somewhere (:func:`_lengths`)."""
    return _lengths(track, bend)[0] < DIP_LENGTH


def samples(track: Track, at: Any, keys: Any) -> tuple[Any, Any]:
    """The file's curve of a cubic track at times ``at`` (:func:`sample_times`), as a player
    shows it: rotations normalised; at ``keys`` exactly the track's key values."""
    values, _ = evaluate(track.times, track.values, track.in_slopes, track.out_slopes, at)
    values[keys] = track.values  # exactly the keys, not the curve's rounding of them
    if track.path == "rotation":
        values = values / np.linalg.norm(values, axis=1, keepdims=True)
    return at, values


def skip_reason(track: Track, options: BakeOptions) -> Verdict | str | None:
    """Why ``bake`` leaves ``track`` alone, or ``None`` if it bakes it."""
    reason = selection_reason(track, options.paths, include_step=True, verb=NAME)
    if reason is not None:
        return reason
    if track.interpolation != CUBIC:
        return unchanged(f"{track.interpolation} keys play the same in every player")
    return None


def linear_fits(
    tracks: Sequence[Track], tolerances: Tolerances, meters_per_unit: float = 1.0
) -> list[tuple[Track, Baked] | str]:
    """Per cubic track of ``tracks``, its fewest LINEAR keys within ``tolerances`` of its
    curve at every moment (module docstring) and what was measured of them, or why there are
    none. Tracks of one property and precision are fitted together. This is ``bake``'s work,
    and that of every operation whose output is asked for as LINEAR keys
    (:mod:`retime.linear_output`)."""
    results: list[tuple[Track, Baked] | str | None] = [None] * len(tracks)
    groups: dict[tuple[str, str], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        groups[track.path, track.stored_as].append(i)
    for (path, stored_as), members in groups.items():
        metric, tolerance = tolerances.of(path, meters_per_unit)
        if tolerance <= 0.0:
            for i in members:
                results[i] = f"a {path} tolerance of 0 leaves no LINEAR keys to choose"
            continue
        motions, kept = [], []
        for i in members:
            found = sample_times(tracks[i], metric, tolerance)
            if isinstance(found, str):
                results[i] = found
                continue
            motions.append(samples(tracks[i], *found))
            kept.append(i)
        if not kept:
            continue
        # rotations leave a share to players that blend quaternion components (Blender)
        blend = fitting.BLEND_SHARE * tolerance if metric == "angle" else 0.0
        bound = (1.0 - BETWEEN_SHARE) * tolerance - blend
        fits = fitting.fit_linear_many(motions, bound, metric=metric, stored_as=stored_as)
        for i, (at, played), fit in zip(kept, motions, fits, strict=True):
            track = tracks[i]
            # the last pass: every key whose removal keeps the samples within the bound
            keep, error = linear_prune.prune(
                fit.times, fit.values, at, played, bound, metric, stored_as
            )
            times, values = fit.times[keep], fit.values[keep]
            if metric == "angle":  # neighbours in one hemisphere: blending goes the same way
                values = fitting.align_hemispheres(values)
            if blend:
                times, values = fitting.split_for_blending(times, values, blend)
            outcome = Baked(
                keys_after=int(times.size),
                samples_checked=int(at.size),
                max_error=tolerances.in_units(track.path, error, meters_per_unit),
            )
            results[i] = (track.with_keys(times, values, fit.interpolation), outcome)
    assert all(r is not None for r in results)
    return results  # type: ignore[return-value]


def plan(
    tracks: Sequence[Track],
    options: BakeOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
) -> Plan:
    """Decide what ``bake`` does: per cubic track, the fewest LINEAR keys within tolerance
    of its curve (:func:`linear_fits`); the frame rate does not matter (the samples follow
    the curve's bending, not the frames)."""
    reasons: list[Verdict | str | None] = [skip_reason(t, options) for t in tracks]
    chosen = [i for i, reason in enumerate(reasons) if reason is None]
    outcomes: list[Outcome | None] = [None] * len(tracks)
    changed: list[Track] = []
    for i, result in zip(
        chosen, linear_fits([tracks[i] for i in chosen], options, meters_per_unit), strict=True
    ):
        if isinstance(result, str):
            reasons[i] = result
        else:
            changed.append(result[0])
            outcomes[i] = result[1]
    return Plan.of(reasons, changed, outcomes)


#: ``bake``'s output is LINEAR keys whatever is asked of it (:mod:`retime.linear_output`).
plan_linear = plan


__all__ = ["BAKE_PATHS", "BakeOptions", "Baked", "linear_fits", "plan", "plan_linear"]
