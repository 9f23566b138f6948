"""Retiming keys for an even speed: key times from arc length, solved to a fixed point.

Tangents cannot fix timing: with keys at frames 0, 10, 15, 40, 45, 60 along a path whose chords
are alike, every tangent rule leaves the speed uneven, because the key times spend 10 frames on
one stretch of path and 5 on the next. This module moves the key times instead. It keeps every
key value, their order and the first and last time, and solves for interior times at which the
curve through the keys (the rule's tangents at those times) covers arc length at a rate that is
the same in every segment::

    Δ_i / D = L_i(t) / Σ_j L_j(t),     L_i(t) = ∫_0^1 |dP_i/du| du

within each stretch of duration ``D`` between held keys (the ends are always held). The arc
lengths ``L_i`` depend on the times through the tangents, so the times are a fixed point
``t = F(t)``, found by iterating ``F`` from the file's own times or, where those are far from
it, from times in proportion to the chord lengths (:func:`even_times`). With one
slope per key (``continuity="velocity"``) the speed is continuous at every key, and the mean
speed of every segment of a stretch is ``Σ L / D``.

Notation as in :mod:`.curve`: keys ``i = 0..n`` at times ``t_i``, values ``P_i``, intervals
``Δ_i = t_{i+1} - t_i``. Pure numpy, whole arrays of tracks, no I/O.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any, NamedTuple

from .._lazy import module
from ._checks import as_keys
from .curve import DEFAULT_RULE, hermite_slopes
from .loops import closed
from .playback import hermite_basis_derivative, vector_angle
from .rules import _SQUARES_SAFE, chord_length, scaled_length

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

    Array = NDArray[np.float64]

#: The tangents ``even`` retimes with unless told otherwise: one slope per key (speed
#: continuous across keys) and the end chords' own speed at the ends. With zero end tangents
#: every track would start and stop at rest, which no retiming can make even.
EVEN_ENDS = "one-sided"
EVEN_CONTINUITY = "velocity"

#: The fixed point is reached when no interval changes by more than this share of its
#: stretch's duration in one iteration (or by more than the floating point resolution of its
#: times, where that is coarser: keys 0.01 apart at t = 256); after :data:`MAX_ITERATIONS`
#: the iteration stops and says so (:attr:`Evening.converged`). The worked example takes 7
#: iterations.
TOLERANCE = 1e-12
MAX_ITERATIONS = 100

#: Where the file's intervals differ from those in proportion to the chord lengths by more
#: than this share (of the chord's interval) somewhere in a track, :func:`even_times` starts
#: from the chord-proportional times instead of the file's: nearer the fixed point (on the
#: benchmark paths one iteration of five fewer). Times already near even start from
#: themselves, so that an even track settles in its first iteration, unchanged.
NEAR_CHORDS = 0.05

#: The least duration of a segment, as a share of the mean segment duration of its stretch
#: (``D / m`` for ``m`` segments). A segment that does not move (a repeated value) would get
#: no time at all; it gets this much, and the moving segments share the rest in proportion to
#: their arc length. So times stay strictly increasing, and a pause keeps a trace of itself.
MIN_SHARE = 0.01

#: Arc lengths: Gauss-Legendre quadrature with :data:`GAUSS_POINTS` nodes on each of
#: :data:`GAUSS_PIECES` equal parts of a segment. ``|dP/du|`` is the square root of a quartic,
#: smooth except where the speed touches zero; 4 x 8 nodes measure the worked example's
#: segments to 1e-15.
GAUSS_POINTS = 8
GAUSS_PIECES = 4

#: The pieces of the quadrature of the first iterations of :func:`even_times` (half the
#: evaluations: on the benchmark paths within 5e-11 of the full rule's length, against
#: 4e-8 with one piece). They only bring the times near the fixed point: a track settles
#: only on an iteration measured with the full rule, so the times returned are the full
#: rule's fixed point to the tolerance whatever the coarse rule's error, which can only
#: cost iterations.
COARSE_PIECES = 2

#: A track goes on to the full rule when an iteration with the coarse one changes no
#: interval by more than this many times the tolerance: the next change is then about a
#: 25th of that on smooth paths (the plain iteration's rate), within the tolerance.
COARSE_UNTIL = 30.0

#: Tracks of fewer segments than this use the full quadrature throughout. The tolerance is
#: a share of the stretch's duration, so a short stretch needs each segment's length to more
#: digits, which the coarse rule's fixed point lacks: on 2,000 random tracks of 3 to 30 keys
#: the coarse start took a fifth more iterations than none, where an iteration costs what its
#: array calls cost, not its nodes.
COARSE_SEGMENTS = 1024

#: Segment evaluations (segments x quadrature nodes) per block in :func:`segment_lengths`:
#: whole tracks, or a long track's segments a block at a time (bounds the temporaries).
BLOCK = 1 << 17

#: Keys per group of tracks :func:`even_times` iterates together (at least one track): its
#: arrays of every key then stay in the processor's cache from one step to the next.
GROUP_KEYS = 1 << 17

#: Chords shorter than this share of a track's longest chord are "not moving" for the turn
#: angles of :func:`chord_turns` (float32 rounding of a repeated value is not a direction).
STILL = 1e-9


class Evening(NamedTuple):
    """What :func:`even_times` found, per track (leading dimensions of its input).

    Attributes:
        times: ``(..., n)`` the new key times.
        iterations: ``(...)`` iterations until the change fell below the tolerance
            (``max_iterations`` where it never did).
        converged: ``(...)`` whether it did.
        change: ``(...)`` the largest change of an interval in the last iteration, as a
            share of its stretch's duration.
    """

    times: Array
    iterations: NDArray[np.intp]
    converged: NDArray[np.bool_]
    change: Array


def _gauss(count: int = GAUSS_PIECES) -> tuple[Array, Array]:
    """Nodes ``u`` in (0, 1) and weights summing to 1 of the composite Gauss-Legendre rule
    (:data:`GAUSS_POINTS` nodes on each of ``count`` equal pieces)."""
    x, w = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    pieces = np.arange(count)[:, None]
    u = ((pieces + (x + 1.0) / 2.0) / count).ravel()
    return u, np.tile(w / (2.0 * count), count)


def segment_derivatives(
    times: Array, values: Array, in_slopes: Array, out_slopes: Array, u: Array
) -> Array:
    """``dP/du`` of every segment of keyed Hermite tracks at the parameters ``u`` ``(q,)``:
    ``(B, n - 1, q, k)`` for tracks ``(B, n)``. On segment ``i``, with the per-``u`` tangents
    ``m0 = Δ_i b_i`` and ``m1 = Δ_i a_{i+1}`` (``a`` in-slopes, ``b`` out-slopes, as
    :func:`retime.hermite.evaluate` plays them)::

        dP/du = (6u - 6u²) d_i + (3u² - 4u + 1) m0 + (3u² - 2u) m1

    The velocity in time is ``dP/du / Δ_i``.
    """
    basis = np.stack(hermite_basis_derivative(u)[1:])  # (3, q): g01, g10, g11
    dt = np.diff(times, axis=-1)[..., None]
    parts = np.stack(
        [
            np.diff(values, axis=-2),
            out_slopes[:, :-1] * dt,
            in_slopes[:, 1:] * dt,
        ],
        axis=-1,
    )  # (B, n - 1, k, 3): one matrix product with the basis
    return np.swapaxes(parts @ basis, -1, -2)


def derivative_planes(
    times: Array,
    values: Array,
    in_slopes: Array,
    out_slopes: Array,
    basis: Array,
    out: list[Array] | None = None,
) -> list[Array]:
    """:func:`segment_derivatives` one component at a time: ``k`` arrays ``(..., n - 1, q)``,
    component ``c``'s ``dP/du`` at the nodes whose basis (``g01, g10, g11`` of
    :func:`retime.hermite.playback.hermite_basis_derivative`) is ``basis`` ``(3, q)``.

    The same numbers: each node's value is the same three products summed by the same
    matrix product (``[d, m0, m1] @ basis`` per segment and component), only laid out so
    that what follows (squares, sums, a square root) runs over long contiguous rows instead
    of an axis of three, and with one matrix product per component instead of one per
    segment. ``out``: ``k`` arrays of that shape to write them into (a caller measuring
    block after block reuses them: a new array of a megabyte is a new mapping of memory,
    whose pages the system zeroes at first touch, which costs more than the product).
    """
    dt = np.diff(times, axis=-1)
    planes = []
    for c in range(values.shape[-1]):
        parts = np.stack(
            [
                np.diff(values[..., c], axis=-1),
                out_slopes[..., :-1, c] * dt,
                in_slopes[..., 1:, c] * dt,
            ],
            axis=-1,
        )  # (..., n - 1, 3)
        planes.append(np.matmul(parts, basis, out=None if out is None else out[c]))
    return planes


def plane_lengths(planes: list[Array], scratch: Array | None = None) -> Array:
    """:func:`retime.hermite.rules.chord_length` of the vectors whose components are
    ``planes`` (arrays of one shape), with its numbers: the squares summed in component
    order, and the vectors whose sum of squares leaves the safe range measured again
    scaled by their largest component. ``scratch``: two arrays of that shape (``(2, ...)``)
    to compute in; the lengths are written into the first."""
    shape = planes[0].shape
    squares, tmp = np.empty((2, *shape)) if scratch is None else scratch
    with np.errstate(over="ignore"):  # beyond the safe range: measured again below
        np.multiply(planes[0], planes[0], out=squares)
        for p in planes[1:]:
            squares += np.multiply(p, p, out=tmp)
    low, high = _SQUARES_SAFE
    risky = None
    if squares.size and (squares.min() < low or not squares.max() < high):
        risky = (squares < low) | ~(squares < high)
    length = np.sqrt(squares, out=squares)
    if risky is not None:
        length[risky] = scaled_length(np.stack([p[risky] for p in planes], axis=-1))
    return length


def segment_lengths(
    times: Array, values: Array, in_slopes: Array, out_slopes: Array, pieces: int = GAUSS_PIECES
) -> Array:
    """Arc length of every segment of keyed Hermite tracks, ``(..., n - 1)``:
    ``L_i = ∫_0^1 |dP/du| du`` (:func:`segment_derivatives`) by composite Gauss-Legendre
    quadrature (``pieces`` of :data:`GAUSS_POINTS` nodes). Arrays as checked by the callers:
    ``times`` ``(..., n)``, the others ``(..., n, k)``; a block of tracks at a time, to bound
    the temporaries (arrays made once and used for every block).
    """
    u, w = _gauss(pieces)
    basis = np.stack(hermite_basis_derivative(u)[1:])
    n, k = values.shape[-2:]
    t2, v2 = times.reshape(-1, n), values.reshape(-1, n, k)
    a2, b2 = in_slopes.reshape(-1, n, k), out_slopes.reshape(-1, n, k)
    out = np.empty((t2.shape[0], n - 1))
    rows = BLOCK // (max(n - 1, 1) * u.size)
    if rows >= 1:
        rows = min(rows, t2.shape[0])
        work = np.empty((k + 2, rows, n - 1, u.size))
        for start in range(0, t2.shape[0], rows):
            block = slice(start, start + rows)
            here = work[:, : t2[block].shape[0]]
            planes = derivative_planes(
                t2[block], v2[block], a2[block], b2[block], basis, out=list(here[:k])
            )
            # |dP/du| without under- or overflow: squares of a path of 1e-164 are zero
            out[block] = plane_lengths(planes, here[k:]) @ w
        return out.reshape((*times.shape[:-1], n - 1))
    # A track longer than a block: its segments a block at a time, so the temporaries stay
    # the size of a block (in cache) however long the track. Each block starts a whole
    # number of blocks (a power of two segments) from the track's start, so the matrix
    # products group the rows as one product over the whole track does: the same numbers.
    segments = BLOCK // u.size
    work = np.empty((k + 2, segments, u.size))
    for row in range(t2.shape[0]):
        for start in range(0, n - 1, segments):
            keys = slice(start, min(n - 1, start + segments) + 1)
            here = work[:, : keys.stop - keys.start - 1]
            planes = derivative_planes(
                t2[row, keys], v2[row, keys], a2[row, keys], b2[row, keys], basis, list(here[:k])
            )
            out[row, start : start + segments] = plane_lengths(planes, here[k:]) @ w
    return out.reshape((*times.shape[:-1], n - 1))


def _held_mask(held: ArrayLike | None, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """``held`` broadcast to ``shape`` as booleans, with the first and last key always held."""
    mask = np.zeros(shape, dtype=bool) if held is None else np.asarray(held, dtype=bool)
    try:
        mask = np.broadcast_to(mask, shape).copy()
    except ValueError:
        raise ValueError(
            f"`held` must have the shape of `times` {shape} (or of one track), got {mask.shape}"
        ) from None
    mask[..., 0] = mask[..., -1] = True
    return mask


class _Stretches:
    """Where each segment's stretch (the run of segments between two held keys) begins and
    ends, for tracks ``(B, n)`` with values ``(B, n, k)``; stretches are numbered across all
    tracks for ``bincount``. ``still`` marks the keys of stretches that do not move."""

    def __init__(self, t: Array, v: Array, held: NDArray[np.bool_]) -> None:
        b, n = t.shape
        keys = np.arange(n)
        self.start_key = np.maximum.accumulate(np.where(held, keys, 0), axis=1)  # (B, n)
        last = np.where(held, keys, n - 1)[:, ::-1]
        end_key = np.minimum.accumulate(last, axis=1)[:, ::-1]
        seg_start = self.start_key[:, :-1]
        seg_end = end_key[:, 1:]
        # one number per stretch, in order (tracks, then keys): a segment's stretch is its
        # index; the stretches' segments are consecutive, ``counts`` of them each
        first = np.ones((b, n - 1), dtype=bool)
        first[:, 1:] = seg_start[:, 1:] != seg_start[:, :-1]
        self.index = np.cumsum(first.ravel()) - 1
        self.stretches = int(self.index[-1]) + 1
        self.counts = np.bincount(self.index, minlength=self.stretches)
        t_start = np.take_along_axis(t, seg_start, axis=1)
        t_end = np.take_along_axis(t, seg_end, axis=1)
        self.duration = (t_end - t_start).ravel()  # per segment
        self.floor = MIN_SHARE * self.duration / (seg_end - seg_start).ravel()
        # the finest change of an interval its times can show, as a share of the stretch
        magnitude = np.maximum(np.abs(t_start), np.abs(t_end)).ravel()
        self.resolution = 8 * np.finfo(np.float64).eps * magnitude / self.duration
        chords = chord_length(np.diff(v, axis=1)).ravel()
        still = (self.total(chords) == 0).reshape(b, n - 1)
        self.still = np.concatenate([still[:, :1], still], axis=1)  # key j: segment j - 1
        self.any_still = bool(still.any())

    def total(self, x: Array) -> Array:
        """The sum of per-segment ``x`` over each segment's stretch, per segment (each
        stretch's sum taken in segment order, by ``bincount``)."""
        return np.repeat(np.bincount(self.index, x, self.stretches), self.counts)


def _shares(lengths: Array, current: Array, stretches: _Stretches) -> Array:
    """Durations proportional to arc length within each stretch, none below its floor.

    ``Δ_i = max(floor, λ L_i)`` with ``λ`` per stretch such that the durations add up to the
    stretch's duration: the segments below the floor are fixed at it one round at a time
    (at most one round per segment; the longest segment never reaches the floor while
    :data:`MIN_SHARE` is below 1/2). A stretch that does not move at all keeps ``current``.
    """
    # the first round, with no segment at its floor yet (nothing fixed: the same numbers)
    free = stretches.total(lengths)
    with np.errstate(invalid="ignore", divide="ignore"):  # free == 0: kept below
        # each length's share of the free length first: for a path of 1e-309 in all,
        # duration / free overflows, while lengths / free is at most 1
        share = stretches.duration * (lengths / free)
    floored = (share < stretches.floor) & (free > 0)
    while floored.any():
        free = stretches.total(np.where(floored, 0.0, lengths))
        fixed = stretches.total(np.where(floored, stretches.floor, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(
                floored, stretches.floor, (stretches.duration - fixed) * (lengths / free)
            )
        below = ~floored & (share < stretches.floor) & (free > 0)
        if not below.any():
            break
        floored |= below
    return np.where(free > 0, share, current)


def _times_from(t: Array, durations: Array, stretches: _Stretches) -> Array:
    """Key times with these interval durations, every held key exactly where it was (and
    every key of a stretch that does not move)."""
    b, n = t.shape
    cum = np.zeros((b, n))
    np.cumsum(durations.reshape(b, n - 1), axis=1, out=cum[:, 1:])
    start = stretches.start_key
    cum -= np.take_along_axis(cum, start, axis=1)
    cum += np.take_along_axis(t, start, axis=1)
    return np.where(stretches.still, t, cum) if stretches.any_still else cum


def _start(t: Array, v: Array, stretches: _Stretches) -> tuple[Array, NDArray[np.bool_]]:
    """The times :func:`even_times` iterates from: per track the file's where its intervals
    are within :data:`NEAR_CHORDS` of the chord-proportional ones, else those (the
    durations :func:`_shares` gives the chord lengths ``|P_{i+1} - P_i|``, floors and held
    keys as in every iteration), and which tracks start from their own times. The chords
    are the arc lengths of the polyline, which the curve's arc lengths approach as the keys
    get denser."""
    current = np.diff(t, axis=1).ravel()
    guess = _shares(chord_length(np.diff(v, axis=1)).ravel(), current, stretches)
    with np.errstate(invalid="ignore", divide="ignore"):
        apart = (np.abs(current - guess) / guess).reshape(t.shape[0], -1)
    near = ~(apart.max(axis=1) > NEAR_CHORDS)  # nan (a still stretch): kept
    if near.all():
        return t, near
    return np.where(near[:, None], t, _times_from(t, guess, stretches)), near


def even_times(
    times: ArrayLike,
    values: ArrayLike,
    *,
    held: ArrayLike | None = None,
    rule: str = DEFAULT_RULE,
    ends: str = EVEN_ENDS,
    continuity: str = EVEN_CONTINUITY,
    tolerance: float = TOLERANCE,
    max_iterations: int = MAX_ITERATIONS,
    cyclic: bool = False,
) -> Evening:
    """Key times at which the curve through ``values`` has an even speed (module docstring).

    ``times`` ``(..., n)`` and ``values`` ``(..., n, k)`` as everywhere in this module, with
    ``n >= 2``. ``held``: booleans ``(n,)`` or ``(..., n)``, keys that keep their times (the
    first and last always do); each stretch between held keys is evened on its own. ``rule``,
    ``ends`` and ``continuity`` name the tangents the curve is measured with, at every
    iteration (:func:`retime.hermite.hermite_slopes`); ``cyclic``: the tracks are loops,
    whose ends get the rule's tangent across the seam instead of ``ends``, so that the speed
    measured there is the speed a player shows playing the clip again.

    Each iteration measures the segments' arc lengths with the tangents at the current times
    (:func:`segment_lengths`) and shares every stretch's duration among its segments in
    proportion to them, no segment below :data:`MIN_SHARE` of the stretch's mean (a segment
    that does not move gets that floor). It starts from :func:`_start`'s times; a long track
    that starts from its chords measures with :data:`COARSE_PIECES` until near the fixed
    point. A track stops when an iteration with the full quadrature changes no interval by
    more than ``tolerance`` of its stretch's duration, so tracks evened together get the
    times each gets alone. A stretch that does not move keeps its times.
    The times are strictly increasing; :class:`ValueError` if rounding would make two equal
    (keys too close for their magnitude).
    """
    t, v = as_keys(times, values, min_keys=2)
    n, k = v.shape[-2:]
    t2 = t.reshape(-1, n).copy()
    v2 = v.reshape(-1, n, k)
    held2 = _held_mask(held, t.shape).reshape(-1, n)
    if t2.shape[0] > 1 and t2.shape[0] * n > GROUP_KEYS:
        # a few tracks at a time: the iteration's whole-array steps stay in cache, and each
        # track gets the times it gets alone (tracks never interact)
        rows = max(1, GROUP_KEYS // n)
        kw = {"rule": rule, "ends": ends, "continuity": continuity, "cyclic": cyclic}
        parts = [
            even_times(
                t2[i : i + rows],
                v2[i : i + rows],
                held=held2[i : i + rows],
                tolerance=tolerance,
                max_iterations=max_iterations,
                **kw,
            )
            for i in range(0, t2.shape[0], rows)
        ]
        joined = (np.concatenate([part[f] for part in parts]) for f in range(4))
        return Evening(*(x.reshape((*t.shape[:-1], *x.shape[1:])) for x in joined))
    stretches = _Stretches(t2, v2, held2)
    tracks = t2.shape[0]
    iterations = np.full(tracks, max_iterations, dtype=np.intp)
    change = np.full(tracks, np.inf)
    active = np.ones(tracks, dtype=bool)  # a track stops where it settles: alone or not alike
    lengths = np.zeros((tracks, n - 1))
    # a track starting from its own times is measured with the full quadrature from the
    # first iteration on (an even track settles at once, to the times it has); the others
    # from when the coarse one brought them near the fixed point
    t2, full = _start(t2, v2, stretches)
    full |= n - 1 < COARSE_SEGMENTS
    for step in range(1, max_iterations + 1):
        # only the tracks still moving are measured; a settled track's lengths are not used
        on = np.flatnonzero(active)
        in_s, out_s = hermite_slopes(
            t2[on], v2[on], rule=rule, ends=ends, continuity=continuity, cyclic=cyclic
        )
        for is_full, pieces in ((False, COARSE_PIECES), (True, GAUSS_PIECES)):
            here = full[on] == is_full
            if here.all():
                lengths[on] = segment_lengths(t2[on], v2[on], in_s, out_s, pieces)
            elif here.any():
                rows = on[here]
                lengths[rows] = segment_lengths(t2[rows], v2[rows], in_s[here], out_s[here], pieces)
        measured_full = full.copy()
        current = np.diff(t2, axis=1).ravel()
        durations = _shares(lengths.ravel(), current, stretches)
        moved = np.abs(durations - current) / stretches.duration
        # a change the times cannot hold (at their floating point resolution) is none
        moved = np.where(moved <= stretches.resolution, 0.0, moved).reshape(tracks, n - 1)
        change = np.where(active, moved.max(axis=1), change)
        t2 = np.where(active[:, None], _times_from(t2, durations, stretches), t2)
        # only an iteration measured with the full quadrature settles a track
        settled = active & (change <= tolerance) & measured_full
        full |= active & (change <= COARSE_UNTIL * tolerance)
        full |= step >= max_iterations // 2  # one that settles slowly: the rest full
        iterations[settled] = step
        active &= ~settled
        if not active.any():
            break
    if not (np.diff(t2, axis=1) > 0).all():
        raise ValueError("`times` cannot be evened: keys too close in time for their magnitude")
    shape = t.shape[:-1]
    return Evening(
        t2.reshape(t.shape),
        iterations.reshape(shape),
        ~active.reshape(shape),  # settled (on an iteration with the full quadrature)
        change.reshape(shape),
    )


def snap_times(times: ArrayLike, held: ArrayLike | None, frame: float) -> Array | None:
    """One track's key times rounded to whole frames ``j * frame``, strictly increasing.

    Held keys (and the first and last) keep their times, on a frame or not. The keys between
    two held keys go to the nearest frame strictly inside their stretch, moved on by a frame
    where two would land on one; ``None`` if a stretch has fewer frames inside it than keys
    to place.
    """
    t = np.asarray(times, dtype=np.float64)
    mask = _held_mask(held, t.shape)
    out = t.copy()
    anchors = np.flatnonzero(mask)
    for a, b in itertools.pairwise(anchors):
        count = b - a - 1
        if count == 0:
            continue
        lo = math.floor(t[a] / frame) + 1
        lo += lo * frame <= t[a]  # a start just below a frame in floating point
        hi = math.ceil(t[b] / frame) - 1
        hi -= hi * frame >= t[b]
        if hi - lo + 1 < count:
            return None
        place = np.arange(count)
        index = np.clip(np.round(t[a + 1 : b] / frame), lo + place, hi - count + 1 + place)
        index = np.maximum.accumulate(index - place) + place  # one frame apart at least
        out[a + 1 : b] = index * frame
    return out


def chord_turns(values: ArrayLike) -> Array:
    """How far the path turns at each interior key, in radians, ``(..., n - 2)``.

    ``θ_i = ∠(d_{i-1}, d_i)``, the angle between the chords on either side of key ``i``: the
    direction change of the key polyline, which a curve through the keys must make somewhere
    near the key. A chord that does not move (shorter than :data:`STILL` of the track's
    longest) is bridged: the turn at a pause is the angle between the last moving chord
    before it and the first after it, and 0 where one side never moves. A turn near 180° is a
    path that doubles back, which no timing can take at an even speed.
    """
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[-2]
    if n < 3:
        return np.zeros((*v.shape[:-2], 0))
    d = np.diff(v, axis=-2)
    length = chord_length(d)
    moving = length > STILL * length.max(axis=-1, keepdims=True)
    if moving.all():  # nothing to bridge: each key's chords are those beside it
        unit = d / length[..., None]
        return vector_angle(unit[..., :-1, :], unit[..., 1:, :])
    unit = np.where(moving[..., None], d / np.where(moving, length, 1.0)[..., None], 0.0)
    index = np.arange(n - 1)
    before = np.maximum.accumulate(np.where(moving, index, -1), axis=-1)[..., :-1]
    after = np.minimum.accumulate(np.where(moving, index, n - 1)[..., ::-1], axis=-1)[..., ::-1]
    after = after[..., 1:]
    ok = (before >= 0) & (after < n - 1)
    a = np.take_along_axis(unit, np.clip(before, 0, n - 2)[..., None], axis=-2)
    b = np.take_along_axis(unit, np.clip(after, 0, n - 2)[..., None], axis=-2)
    angle = vector_angle(a, b)
    return np.where(ok, angle, 0.0)


def even_closed(
    times: ArrayLike,
    values: ArrayLike,
    closing: ArrayLike,
    *,
    held: ArrayLike | None = None,
    **tangents: Any,
) -> Evening:
    """:func:`even_times` of loops whose closing key is implied, one
    ``closing`` interval after the last (:func:`closed`): the speed is measured with the
    seam's tangents, as the loop with that key plays, and the key times come back without
    it. The last key keeps its time as the first does (and the ``held`` keys), so the clip
    keeps its span and its period; the seam interval is one a player never plays as motion
    (three.js goes from the last key to the first in no time), so there is no time to move
    across it."""
    t, v = closed(np.asarray(times, dtype=np.float64), np.asarray(values), closing)
    mask = np.zeros(t.shape, dtype=bool)
    if held is not None:
        mask[..., :-1] = np.broadcast_to(np.asarray(held, dtype=bool), t[..., :-1].shape)
    mask[..., -2] = True
    found = even_times(t, v, held=mask, cyclic=True, **tangents)
    return Evening(found.times[..., :-1], found.iterations, found.converged, found.change)
