"""``smooth``: recompute the tangents of the chosen tracks with a tangent rule.

Key times and values stay exactly as they were; every chosen track becomes a cubic Hermite
track whose slopes come from :func:`retime.hermite.hermite_slopes`. A track that already has
exactly those slopes (at the file's precision) is reported unchanged, so smoothing an output
again changes nothing. So is a track no tangent rule can change: a constant one (every rule
gives it zero slopes, and its curve stays that one value). A track keyed at every frame of
its own rate (:func:`retime.measures.baked.keyed_every_frame`) is unchanged too, unless
``include_baked``: its keys are an exporter's samples of a curve, played at the frames they
were taken at, and new tangents only bend the motion between frames; ``reduce`` is what
finds the keys behind them.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .. import _cores as cores
from .._lazy import module
from ..errors import opt
from ..hermite import hermite_slopes
from ..hermite.curve import BLOCK_KEYS
from ..options import SmoothOptions, Tolerances
from ..plan import Outcome, Plan, Reported, Summary, Verdict, selection_reason, unchanged
from ..track import CUBIC, Track

np = module("numpy")
tangents = module("retime.measures.tangents")
baked = module("retime.measures.baked")
loops = module("retime.measures.loops")

NAME = "smooth"
VERB = "smoothed"
OPTIONS = SmoothOptions
FIXED_OUTPUT: dict[str, object] = {}

HELP = "recompute translation tangents and write the smoothed asset"
DESCRIPTION = (
    "Recompute the tangents of translation keys with the frame-aware rule and write the "
    "result. Key times and values stay exact; only tangents change; everything else in the "
    "file survives."
)
EXAMPLES = """\
examples:
  retime smooth walk.glb -o walk_smooth.glb
  retime smooth shot.usda -o shot_smooth.usda --usd-output spline
  retime smooth exports/ -o smoothed/ -j 4 --json > report.json
  retime smooth /farm/exports -o /farm/smoothed --scheduler tcp://10.0.0.5:8786
  retime smooth scene.gltf --in-place --paths translation,scale

USD --usd-output spline writes OpenUSD Ts Hermite splines (xformOp:translateX/Y/Z); reading
them needs an OpenUSD build with spline support (checked with usd-core 26.11). The default,
samples, bakes the curve at every frame and is readable by every USD build.
"""


#: Why a track whose keys all hold one value is unchanged: every rule gives it zero slopes,
#: and its curve stays that one value.
CONSTANT = "constant: every key holds the same value"

#: Why a track keyed at every frame is unchanged (unless ``include_baked``).
BAKED = (
    "every key is a baked sample; retime reduce finds the keys behind them "
    "({opt:include_baked} smooths it anyway)"
)

#: A curve's speed is continuous (C¹) when its largest relative speed jump at a key
#: (:data:`retime.measures.metrics.SPEED_JUMP_MAX`) is at most this: float32 tangents
#: written to be continuous jump by about 1e-6.
C1_SPEED_JUMP = 1e-3


@dataclass(frozen=True)
class Smoothed(Outcome):
    """A cubic track whose authored tangents kept the speed continuous (C¹) and whose new
    ones do not: the largest relative speed jump at a key before and after
    (:func:`retime.measures.tangents.compare_tangents`). Other tracks have no outcome."""

    speed_jump_before: float
    speed_jump_after: float

    def detail(self, track: Reported, name: Callable[[str], str] = str) -> str:
        return (
            f"speed jump at keys {self.speed_jump_before:.2f} -> {self.speed_jump_after:.2f}, "
            f"the authored tangents were speed-continuous: {name('keep_cubic')} keeps them, "
            f"{name('continuity')} velocity keeps the speed continuous"
        )

    @classmethod
    def summary(cls, tracks: Sequence[Reported]) -> Summary:
        changed = sum(t.changed for t in tracks)
        broken = sum(t.changed and isinstance(t.outcome, Smoothed) for t in tracks)
        if not broken:
            return Summary(changed)
        return Summary(
            changed,
            f" ({broken} of them had speed-continuous authored tangents, now with speed jumps: "
            "{opt:keep_cubic} keeps them, {opt:continuity} velocity keeps the speed continuous)",
        )


def _c1_broken(
    old: Track, options: SmoothOptions, cyclic: bool = False, closing: float | None = None
) -> Smoothed | None:
    """The outcome of smoothing ``old`` if its authored cubic curve is C¹ and the rule's is
    not (:data:`C1_SPEED_JUMP`), else ``None``; the rule's curve is a loop's (``cyclic``,
    ``closing``: as in :func:`smooth_tracks`) where ``smooth`` writes one."""
    if old.interpolation != CUBIC:
        return None
    comparison = tangents.compare_tangents(old, options, cyclic=cyclic, closing=closing)
    if comparison is None:
        return None
    before = comparison["authored"]["speed_jump"]
    after = comparison["rule"]["speed_jump"]
    if before is None or after is None or before > C1_SPEED_JUMP or after <= C1_SPEED_JUMP:
        return None
    return Smoothed(before, after)


def _constant(track: Track) -> bool:
    """Whether ``track``'s curve is one value: equal keys and, if cubic, zero slopes."""
    values = track.key_values
    if not bool(np.all(values == values[:1])):
        return False
    if track.interpolation != CUBIC:
        return True
    return not (np.any(track.in_slopes) or np.any(track.out_slopes))


def cannot_change(
    track: Track, options: SmoothOptions, frame: float | None = None
) -> Verdict | None:
    """Why ``smooth`` leaves ``track`` as it is whatever the rule: constant
    (:data:`CONSTANT`), or keyed at every frame (:data:`BAKED`, unless
    ``options.include_baked``; ``frame`` is the file's frame length, ``None`` without a
    frame rate: :func:`retime.measures.baked.keyed_every_frame`); ``None`` if it smooths
    it."""
    if _constant(track):
        return unchanged(CONSTANT)
    if not options.include_baked and baked.keyed_every_frame(track, frame):
        return unchanged(BAKED)
    return None


def cannot_change_all(
    tracks: Sequence[Track], options: SmoothOptions, frame: float | None = None
) -> list[Verdict | None]:
    """:func:`cannot_change` of every track, the same verdicts, in whole-file numpy passes
    (one call a track was about 15 us of numpy overhead, 0.15 s of a 10,000-prim stage):
    the values of the tracks of one shape are stacked and compared with their first key at
    once (:func:`_constant` only for a cubic track found constant so, for its slopes), and
    the rest are asked :func:`retime.measures.baked.keyed_every_frame_all`."""
    constant = [False] * len(tracks)
    by_shape: dict[tuple[tuple[int, ...], str], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        by_shape[(track.key_values.shape, track.key_values.dtype.str)].append(i)
    for (shape, _), members in by_shape.items():
        values = np.stack([tracks[i].key_values for i in members])
        axes = tuple(range(1, len(shape) + 1))
        equal = np.all(values == values[:, :1], axis=axes).tolist()
        for i, same in zip(members, equal, strict=True):
            constant[i] = same and (tracks[i].interpolation != CUBIC or _constant(tracks[i]))
    verdicts: list[Verdict | None] = [unchanged(CONSTANT) if c else None for c in constant]
    if options.include_baked:
        return verdicts
    varying = [i for i, c in enumerate(constant) if not c]
    every = baked.keyed_every_frame_all([tracks[i] for i in varying], frame)
    for i, keyed in zip(varying, every, strict=True):
        if keyed:
            verdicts[i] = unchanged(BAKED)
    return verdicts


def skip_reason(track: Track, options: SmoothOptions) -> str | None:
    """Why ``smooth`` leaves ``track`` alone under ``options``, or ``None`` if it smooths it."""
    if track.path == "rotation" and not track.unsupported:
        return "rotation: quaternion keys are not smoothed by this rule"
    reason = selection_reason(track, options.paths, options.include_step, NAME)
    if reason is None and options.keep_cubic and track.interpolation == CUBIC:
        return f"authored cubic tangents kept ({opt('keep_cubic')})"
    return reason


def smooth_tracks(
    tracks: Sequence[Track],
    options: SmoothOptions,
    *,
    as_written: bool = False,
    threads: int = 1,
    cyclic: Sequence[bool] = (),
    closing: Sequence[float | None] = (),
) -> list[Track]:
    """The tracks with recomputed slopes, computed together where their shapes agree.

    Tracks with the same number of keys and components are stacked and go through the
    Hermite module in one vectorised call. Tracks longer than the Hermite module's block
    (:data:`retime.hermite.curve.BLOCK_KEYS`) go alone: it works one such track at a time
    anyway, and a stack would be a copy of all their keys. Keys go in as the reader gave
    them (:attr:`Track.key_values`: glTF's float32, made float64 a block at a time there).

    ``as_written``: the slopes of a track whose format casts them to a type whatever the
    options (:attr:`Track.slopes_written_as`) come at that type (the same file, from a
    quarter of the memory with float32); otherwise float64. ``threads``: how many threads
    the Hermite module may use for a call of many keys (:func:`retime.hermite.hermite_slopes`).
    ``cyclic``: per track, whether it is a loop, whose ends get the rule's tangent across
    the seam instead of ``options.ends`` (empty: none is). ``closing``: per loop whose
    closing key is implied, its seam interval (:func:`retime.measures.loops.seam_intervals`),
    ``None`` for the others (empty: none is): its last key gets the rule's tangent towards
    the first one interval on, and its first key the rule's from the last one interval back
    (:func:`retime.hermite.hermite_slopes` ``closing``). Such a track is not marked a loop
    (:attr:`Track.loop`): its period is not its span, which a USD loop repeats.
    """
    groups: dict[tuple[tuple[int, ...], str, bool, bool], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        dtype = (as_written and track.slopes_written_as) or "float64"
        loop = bool(cyclic and cyclic[i])
        implied = loop and bool(closing) and closing[i] is not None
        groups[(track.key_values.shape, dtype, loop, implied)].append(i)
    result: list[Track | None] = [None] * len(tracks)
    rule = {
        "rule": options.method,
        "ends": options.ends,
        "continuity": options.continuity,
        "threads": threads,
    }
    for ((keys, _), dtype, loop, implied), members in groups.items():
        seams = {"closing": np.array([closing[i] for i in members])} if implied else {}
        if keys > BLOCK_KEYS:
            for row, i in enumerate(members):
                own = {"closing": seams["closing"][row]} if implied else {}
                result[i] = _looping(
                    tracks[i].with_slopes(
                        *hermite_slopes(
                            tracks[i].key_times,
                            tracks[i].key_values,
                            dtype=dtype,
                            cyclic=loop,
                            **own,
                            **rule,
                        )
                    ),
                    loop and not implied,
                )
            continue
        times = np.stack([tracks[i].key_times for i in members])
        values = np.stack([tracks[i].key_values for i in members])
        in_s, out_s = hermite_slopes(times, values, dtype=dtype, cyclic=loop, **seams, **rule)
        for row, i in enumerate(members):
            result[i] = _looping(tracks[i].with_slopes(in_s[row], out_s[row]), loop and not implied)
    return result  # type: ignore[return-value]


def _looping(track: Track, loop: bool) -> Track:
    """``track`` (a new one) marked as a loop's (:attr:`Track.loop`) if it is one; a track
    whose file says it repeats stays marked so with open ends too (``--loop off``), so that
    its writer keeps the file's repeat."""
    if loop and not track.loop:
        object.__setattr__(track, "loop", True)
    return track


def _same_slopes(old: Track, new: Track) -> bool:
    """Whether ``new`` would store exactly the slopes ``old`` has, at the file's precision."""
    if old.interpolation != CUBIC or old.in_slopes is None or old.out_slopes is None:
        return False
    stored = np.dtype(old.stored_as)
    return np.array_equal(old.in_slopes.astype(stored), new.in_slopes.astype(stored)) and (
        np.array_equal(old.out_slopes.astype(stored), new.out_slopes.astype(stored))
    )


def plan(
    tracks: Sequence[Track],
    options: SmoothOptions,
    *,
    meters_per_unit: float = 1.0,
    frame: float | None = None,
) -> Plan:
    """Decide what ``smooth`` does: a skip reason per track and the smoothed tracks.

    Tangent rules are invariant to scale, so the scene's unit matters only to tell loops
    (:func:`retime.measures.loops.looping`, with the default tolerances), and its frame
    rate only to tell a track keyed at every frame. The tracks of a loop get the rule's
    tangent across the seam at both ends (across the seam interval where the clip's closing
    key is implied)."""
    reasons: list[Verdict | str | None] = [skip_reason(t, options) for t in tracks]
    pending = [i for i, r in enumerate(reasons) if r is None]
    verdicts = cannot_change_all([tracks[i] for i in pending], options, frame)
    for i, verdict in zip(pending, verdicts, strict=True):
        reasons[i] = verdict
    chosen = [i for i, r in enumerate(reasons) if r is None]
    cyclic, closing = (
        loops.loop_seams(tracks, options.loop, Tolerances(), meters_per_unit)
        if chosen
        else ([], [])
    )
    smoothed = smooth_tracks(
        [tracks[i] for i in chosen],
        options,
        as_written=True,
        threads=cores.threads(),
        cyclic=[cyclic[i] for i in chosen],
        closing=[closing[i] for i in chosen],
    )
    changed = []
    outcomes: list[Outcome | None] = [None] * len(tracks)
    for i, new in zip(chosen, smoothed, strict=True):
        if _same_slopes(tracks[i], new):
            reasons[i] = unchanged("already has these tangents")
        else:
            changed.append(new)
            outcomes[i] = _c1_broken(tracks[i], options, cyclic[i], closing[i])
    return Plan.of(reasons, changed, outcomes if any(outcomes) else ())


#: what smooth measures of a track: whether it lost speed continuity
OUTCOME = Smoothed
