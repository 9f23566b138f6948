"""The key search: greedy farthest reach over the candidates, then refinement.

The greedy step picks keys by the one-segment fits of windows of samples; the refinement
solves the slopes, checks at player precision and inserts a key in every failing segment
until none fails. Each :class:`Search` is one method of :func:`.batch.run`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

from ..._lazy import module
from ..curve import hermite_slopes
from ..playback import SLERP_STRAIGHT, unit
from .checks import angle_error_columns, dot4, error_of, norm4, play
from .lsq import c1_slopes
from .model import Keys, ToleranceError, Tracks

np = module("numpy")

if TYPE_CHECKING:
    from .model import Array, Index, Mask, Refined

#: The greedy search of :func:`fit_hermite` asks each one-segment fit (both end slopes free)
#: to stay within this share of the tolerance: the global fit with one slope per key is
#: tighter than the independent segments, and the margin saves most of the keys that the
#: refinement would otherwise insert (measured in ``benchmarks/reduce_core.py``).
REACH_SHARE = 0.7

#: The greedy search walks every track in lanes of this many candidates at once (a track of
#: fewer than two lanes is one), each from its own start, and joins them where they meet
#: (:func:`greedy`): the Python steps of a search then grow with the lane, not with the
#: track. Two walks meet a few hundred candidates after the later one starts (smooth motion
#: has a steady reach, so their keys stay out of step for a while), which is work done twice:
#: at 256 candidates it doubled the window tests of ``reduce_20x3x32000``, at 2,048 it adds
#: about a fifth (measured with ``benchmarks/reduce_fit.py``).
LANE_CANDIDATES = 2048
#: The lane of the LINEAR search: its reach is a few candidates (a key every two or three
#: frames on dense rotations), so a lane of 2,048 takes a Python step per key for about a
#: thousand keys, each on a few hundred tiny windows; lanes of 256 meet as soon, and took
#: 40 % less CPU on ``reduce_20x3x32000``'s rotations (``benchmarks/reduce_fit.py``).
LINEAR_LANE_CANDIDATES = 256


def windows(a: Index, b: Index) -> tuple[Index, Index, Index]:
    """Samples of the windows ``a[w]..b[w]`` (inclusive), concatenated.

    Returns ``(sample, owner, start)``: the sample indices, the window of each, and where
    each window starts in the concatenation (for ``reduceat``). Every window must hold at
    least one sample (``a <= b``).
    """
    lengths = b - a + 1
    start = np.cumsum(lengths) - lengths
    owner = np.repeat(np.arange(a.size), lengths)
    sample = np.arange(int(lengths.sum())) + np.repeat(a - start, lengths)
    return sample, owner, start


def cubic_window_error(tr: Tracks, a: Index, b: Index) -> Array:
    """Worst error on ``a..b`` of the one cubic segment with both end slopes free (float64).

    With the end values fixed, sample ``s`` is ``h00 v_a + h01 v_b + c0 x0 + c1 x1`` with
    ``c0 = h10 Δ``, ``c1 = h11 Δ``: least squares gives the 2×2 normal equations
    ``[Σc0² Σc0c1; Σc0c1 Σc1²] [x0; x1] = [Σc0 r; Σc1 r]``, ``r = v_s - h00 v_a - h01 v_b``
    (one matrix for every component). A relative ridge of 1e-12 settles windows with fewer
    than two interior samples (which any cubic fits). Computed one component at a time on
    1-D arrays: gathers and reductions of rows are several times slower in numpy.

    Only the interior samples ``a+1..b-1`` are evaluated (``b - a >= 2``): at the ends ``u``
    is exactly 0 and 1 (``Δ / Δ``), where ``h10``, ``h11`` and the residual are exactly 0,
    so they would add exact zeros to every sum and an error of 0.
    """
    s, w, start = windows(a + 1, b - 1)
    t0 = tr.t[a]
    dt = tr.t[b] - t0
    dtw = dt.take(w)
    u = tr.t.take(s)
    u -= t0.take(w)
    u /= dtw
    # hermite_basis without h00, in place: the same numbers
    u2 = u * u
    u3 = u2 * u
    h01 = 3.0 * u2
    h01 -= 2.0 * u3
    c0 = u3 - 2.0 * u2
    c0 += u
    c0 *= dtw  # h10 Δ
    u3 -= u2
    c1 = u3
    c1 *= dtw  # h11 Δ
    s00 = np.add.reduceat(c0 * c0, start)
    s01 = np.add.reduceat(c0 * c1, start)
    s11 = np.add.reduceat(c1 * c1, start)
    ridge = 1e-12 * (s00 + s11)
    s00 += ridge
    s11 += ridge
    det = s00 * s11 - s01 * s01
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=det > 0)
    angle = tr.metric == "angle"
    total = np.zeros(s.shape)
    played = []
    for comp in tr.vc:
        va = comp.take(a)
        y = comp.take(s)
        r = y - va.take(w)
        d = (comp.take(b) - va).take(w)
        d *= h01
        r -= d
        q0 = np.add.reduceat(c0 * r, start)
        q1 = np.add.reduceat(c1 * r, start)
        x = ((s11 * q0 - s01 * q1) * inv).take(w)
        x *= c0
        r -= x
        x = ((s00 * q1 - s01 * q0) * inv).take(w)
        x *= c1
        r -= x
        if angle:
            y -= r
            played.append(y)
        else:
            r *= r
            total += r
    error = angle_error_columns(played, tr.ref_columns(), s) if angle else np.sqrt(total)
    return np.maximum.reduceat(error, start)


def key_error(tr: Tracks) -> Array | None:
    """Per sample, its error as an end of a LINEAR window (its own key), or ``None`` where
    that depends on the window.

    A window's end is played at ``u = (t - t'_a) / (t'_b - t'_a)`` with ``t'`` the stored
    times: exactly 0 at ``a`` and 1 at ``b`` when the samples' times are stored exactly (as
    read from the file), and there :func:`linear_window_error` plays the stored end key
    itself (slerp's weights are ``sin φ / sin φ = 1`` and ``sin 0 = 0``; the straight form
    adds ``0 (v_b - v_a)``). For ``distance`` only the ``a`` end is exact: ``(v_b - v_a) + v_a``
    need not round to ``v_b``. Computed once per batch.
    """
    if tr.key_error is None:
        ends = tr.cand
        if not (tr.t[ends] == tr.tr[ends]).all():
            tr.key_error = np.zeros(0)
        elif tr.metric != "distance":
            tr.key_error = error_of(unit(tr.vr), tr.ref, tr.metric)
        else:
            total = np.zeros(tr.t.shape)
            for vrc, vc in zip(tr.vrc, tr.vc, strict=True):
                p = vrc - vc
                p *= p
                total += p
            tr.key_error = np.sqrt(total, out=total)
    return tr.key_error if tr.key_error.size else None


def linear_window_error(tr: Tracks, a: Index, b: Index) -> Array:
    """Worst player-precision error on ``a..b`` of the straight (or slerp) segment a-b.

    The ends whose error :func:`key_error` knows are taken from it instead of played again
    (``b - a >= 2``).
    """
    ends = key_error(tr)
    angle = tr.metric != "distance"
    first = a if ends is None else a + 1
    s, w, start = windows(first, b if ends is None or not angle else b - 1)
    ta = tr.tr.take(a)
    u = tr.t.take(s)
    u -= ta.take(w)
    u /= (tr.tr.take(b) - ta).take(w)
    np.clip(u, 0.0, 1.0, out=u)
    if angle:
        unit_columns = tr.unit_columns()
        p0 = [c.take(a) for c in unit_columns]
        p1 = [c.take(b) for c in unit_columns]
        played = _slerp_windows(p0, p1, w, u)
        worst = np.maximum.reduceat(angle_error_columns(played, tr.ref_columns(), s), start)
        if ends is not None:
            worst = np.maximum(worst, np.maximum(ends.take(a), ends.take(b)))
        return worst
    # the arithmetic of interpolate_linear and error_of, one component at a time in 1-D
    total = np.zeros(u.shape)
    for vrc, vc in zip(tr.vrc, tr.vc, strict=True):
        va = vrc.take(a)
        p = (vrc.take(b) - va).take(w)
        p *= u
        p += va.take(w)
        p -= vc.take(s)
        p *= p
        total += p
    worst = np.maximum.reduceat(np.sqrt(total, out=total), start)
    return worst if ends is None else np.maximum(worst, ends.take(a))


def _slerp_windows(p0: list[Array], p1: list[Array], w: Index, u: Array) -> list[Array]:
    """:func:`..playback.slerp` of the window ends ``p0[w]``, ``p1[w]`` at ``u``, the ends
    and the result as four components: the same arithmetic, with the terms of a window's
    ends (the sign, the angle ``φ``, ``sin φ``) computed once per window instead of once
    per sample."""
    sign = np.where(dot4(p0, p1) < 0, -1.0, 1.0)
    p1 = [c * sign for c in p1]
    phi = np.arctan2(
        norm4(*(x - y for x, y in zip(p0, p1, strict=True))),
        norm4(*(x + y for x, y in zip(p0, p1, strict=True))),
    )
    phi *= 2.0  # playback.half_angle, doubled
    s = np.sin(phi)
    straight = s < SLERP_STRAIGHT
    safe = np.where(straight, 1.0, s)
    phi, safe, straight = phi.take(w), safe.take(w), straight.take(w)
    w0 = np.where(straight, 1.0 - u, np.sin((1.0 - u) * phi) / safe)
    w1 = np.where(straight, u, np.sin(u * phi) / safe)
    played = []
    for x0, x1 in zip(p0, p1, strict=True):
        x = x0.take(w)
        x *= w0
        y = x1.take(w)
        y *= w1
        x += y
        played.append(x)
    return played


def greedy(
    tr: Tracks,
    window_error: Callable[[Tracks, Index, Index], Array],
    tol: float,
    free: int,
    lane: int,
) -> Mask:
    """Keys by greedy farthest reach over the candidates, every track at once.

    From the current key, the farthest candidate whose window ``window_error`` keeps within
    ``tol`` is the next key. Windows of up to ``free`` candidate steps always pass (a cubic
    with both end slopes free fits two interior samples exactly; a line fits none), so the
    search starts there. Its first test is at the previous reach (motion keeps its
    character), then it gallops up by doubling and bisects between the last window that
    passed and the first that failed. (Feasibility is not always monotone in the reach:
    rotations of the sampled fixtures have windows that fail between two that pass. Probing
    far first finds the farther reach there; stepping up from the previous reach by 1, 2, 4
    candidates instead took fewer window samples but a key more on three of them.)

    The search is a walk over states ``(key, previous reach)``, each of which decides all
    that follows; one walk per track would take a Python step per key of the longest
    track. So every track's candidates are cut into lanes of ``lane`` candidates, and
    all lanes of all tracks walk in lock step (one window per lane a round): first each from
    its own start over its own candidates, marking the states it passes; then each on from
    its first state beyond them until it reaches a state the lane of those candidates
    marked, from which the two walks are the same. The track's keys are those of its first
    lane's walk up to where it meets the next lane it reaches, then that lane's, and so
    on: exactly the keys of the one walk from the track's start, in Python steps that grow
    with the lane, not the track (the walks of smooth motion meet within a few keys).

    With ``free == 1`` (lines), windows of two steps are first tested for every candidate at
    once: where one fails, the reach is one step (feasibility is taken as monotone), so runs
    of them become keys without a search, which keeps noise-like motion fast.
    """
    cidx = np.flatnonzero(tr.cand)
    m = cidx.size
    cfirst = np.searchsorted(cidx, tr.first)
    clast = np.searchsorted(cidx, tr.last)
    pos = np.arange(m)
    if free == 1:
        end_of = clast[tr.track[cidx]]
        pair = pos + 2 <= end_of
        ok2 = np.zeros(m, dtype=bool)
        ok2[pair] = window_error(tr, cidx[pos[pair]], cidx[pos[pair] + 2]) <= tol
        # stop[c]: the first candidate at or after c from which a search is needed
        settled = np.where(ok2 | (pos >= end_of - 1), pos, m)
        stop = np.minimum.accumulate(settled[::-1])[::-1]
        known = 2  # from a stop, two steps are known to pass
    else:
        stop = pos
        known = free
    # lanes: every track's candidates cut into runs of ``lane``, each searched from its own
    # start at the same time (see the docstring)
    length = clast - cfirst + 1
    per_track = np.maximum(1, length // lane)
    lane_track = np.repeat(np.arange(cfirst.size), per_track)
    lane_start = cfirst[lane_track] + lane * (
        np.arange(lane_track.size) - np.repeat(np.cumsum(per_track) - per_track, per_track)
    )
    lane_limit = np.append(lane_start[1:], 0)
    last_lane = np.append(lane_track[1:] != lane_track[:-1], True)
    lane_limit[last_lane] = clast[lane_track[last_lane]] + 1
    lane_of = np.repeat(np.arange(lane_track.size), lane_limit - lane_start)
    lane_end = clast[lane_track]
    mark = np.full(m, -1, dtype=np.intp)  # per candidate: the guess its lane's state had there
    steps = _Steps(tr, window_error, tol, cidx, stop, known, mark)
    # phase 1: each lane over its own candidates, marking its states
    lanes = np.arange(lane_track.size)
    steps.parts.append((lanes, stop[lane_start], lane_start, stop[lane_start]))
    cur, guess = steps.walk(
        lanes, stop[lane_start], np.zeros(lanes.size, np.intp), lane_end, lane_limit, None
    )
    # phase 2: from the first state past its own candidates, each lane walks on until it
    # meets a state that the lane of those candidates had (from there on, it walks that
    # lane's path) or the track ends
    steps.walk(lanes, cur, guess, lane_end, None, lane_of)
    # the one path of each track: from lane 0, each lane's states after the one it was
    # entered at, up to the one at which it met another lane
    entry = np.full(lanes.size, m, dtype=np.intp)  # not on the path
    exit_at = steps.exit_at
    first_lane = np.flatnonzero(np.append(True, lane_track[1:] != lane_track[:-1]))
    entry[first_lane] = -1
    for k in range(lanes.size):
        x = exit_at[k]
        if entry[k] < m and x >= 0:
            entry[lane_of[x]] = x
    lane, after, runs_from, runs_to = steps.records()
    keep = after > entry[lane]
    starts = np.concatenate([cfirst, clast, runs_from[keep]])
    stops = np.concatenate([cfirst, clast, runs_to[keep]])
    depth = np.bincount(starts, minlength=m + 1) - np.bincount(stops + 1, minlength=m + 1)
    is_key = np.zeros(tr.t.shape[0], dtype=bool)
    is_key[cidx[np.cumsum(depth[:m]) > 0]] = True
    return is_key


class _Steps:
    """The greedy search's steps for lanes in lock step, and what they record.

    A lane's state is ``(cur, guess)``: the candidate the search stands on and the reach of
    the step that led there (its first test), which decide all that follows.
    """

    def __init__(
        self,
        tr: Tracks,
        window_error: Callable[[Tracks, Index, Index], Array],
        tol: float,
        cidx: Index,
        stop: Index,
        known: int,
        mark: Index,
    ) -> None:
        self.tr, self.window_error, self.tol = tr, window_error, tol
        self.cidx, self.stop, self.known, self.mark = cidx, stop, known, mark
        self.exit_at = np.full(0, -1, dtype=np.intp)
        self.parts: list[tuple[Index, Index, Index, Index]] = []

    def records(self) -> tuple[Index, Index, Index, Index]:
        """Per recorded step: its lane, the state it led to, and the run of keys it made."""
        return tuple(np.concatenate(x) for x in zip(*self.parts, strict=True))  # type: ignore[return-value]

    def walk(
        self,
        lane: Index,
        cur: Index,
        guess: Index,
        end: Index,
        limit: Index | None,
        lane_of: Index | None,
    ) -> tuple[Index, Index]:
        """Walk the lanes from ``(cur, guess)``, recording every step.

        With ``limit`` (phase 1): a lane's states before ``limit`` are marked, and it stops at
        the first state at or past it (returned, per lane, as ``(cur, guess)``; ``end`` for
        lanes that reached the track's end). With ``lane_of`` (phase 2): a lane stops at the
        first state that is marked with its guess (``exit_at``) or at the track's end.
        """
        out_cur, out_guess = cur.copy(), guess.copy()
        if lane_of is not None:
            self.exit_at = np.full(lane.size, -1, dtype=np.intp)
        ids = np.arange(lane.size)

        def arrive(k: Index, c: Index, g: Index) -> Mask:
            # the lanes ``k`` (positions in ``ids``) are at states (c, g): which walk on
            if limit is not None:
                inside = c < limit[k]
                self.mark[c[inside]] = g[inside]
                out_cur[k], out_guess[k] = c, g
                return inside & (c < end[k])
            met = (c < end[k]) & (self.mark[np.minimum(c, self.mark.size - 1)] == g)
            self.exit_at[k[met]] = c[met]
            return ~met & (c < end[k])

        on = arrive(ids, cur, guess)
        k, cur, guess = ids[on], cur[on], guess[on]
        cidx, known = self.cidx, self.known
        e = end[k]
        lo = np.minimum(cur + known, e)
        hi = e + 1  # not known to fail yet
        fresh = np.ones(cur.shape, dtype=bool)
        while cur.size:
            done = (lo >= e) | (hi - lo <= 1)
            if done.any():
                reach = lo[done]
                g = reach - cur[done]
                c = self.stop[reach]
                self.parts.append((lane[k[done]], c, reach, c))
                on = np.ones(cur.shape, dtype=bool)
                on[done] = arrive(k[done], c, g)
                guess[done] = g
                cur[done] = c
                lo[done] = np.minimum(c + known, e[done])
                hi[done] = e[done] + 1
                fresh[done] = True
                k, cur, e, guess, lo, hi, fresh = (x[on] for x in (k, cur, e, guess, lo, hi, fresh))
                continue
            span = np.where(fresh, guess, 2 * (lo - cur))
            gallop = np.minimum(e, np.maximum(lo + 1, cur + span))
            test = np.where(hi > e, gallop, (lo + hi) // 2)
            passed = self.window_error(self.tr, cidx[cur], cidx[test]) <= self.tol
            lo = np.where(passed, test, lo)
            hi = np.where(passed, hi, test)
            fresh[:] = False
        return out_cur, out_guess


def insert_worst(tr: Tracks, is_key: Mask, keys: Keys, error: Array) -> bool:
    """Add a key to every segment with a sample beyond the tolerance; ``False`` if none.

    The new key is the candidate nearest (in time) to the segment's worst sample, strictly
    inside the segment. Raises :class:`ToleranceError` where that is impossible: a key sample
    itself is off (its stored value), or a failing segment has no candidate inside.
    """
    bad = error > tr.tol
    if not bad.any():
        return False
    on_key = np.flatnonzero(bad & is_key)
    if on_key.size:
        i = on_key[0]
        raise ToleranceError(
            f"`tolerance` {tr.tol:g} is below what {tr.dtype.name} keys can hold: sample "
            f"{i - tr.first[tr.track[i]]} (t={tr.t[i]:g}) is {error[i]:g} off although it "
            "is a key"
        )
    # the worst failing sample of each segment (the first of equal ones): the failing samples
    # are in sample order, so a segment's are a run, reduced without sorting
    s = np.flatnonzero(bad)
    seg = keys.num[s]
    head = np.ones(s.shape, dtype=bool)
    head[1:] = seg[1:] != seg[:-1]
    starts = np.flatnonzero(head)
    es = error[s]
    top = np.maximum.reduceat(es, starts)
    at_top = es == np.repeat(top, np.diff(np.append(starts, s.size)))
    p = np.flatnonzero(at_top)
    first = np.ones(p.shape, dtype=bool)
    first[1:] = seg[p[1:]] != seg[p[:-1]]
    worst, seg = s[p[first]], seg[p[first]]
    cidx = np.flatnonzero(tr.cand)
    p = np.searchsorted(cidx, worst)  # cidx[p] >= worst; the track's ends are candidates
    right, left = cidx[p], cidx[p - 1]
    right_ok = right < keys.idx[seg + 1]
    left_ok = left > keys.idx[seg]
    nearer_right = (tr.t[right] - tr.t[worst]) <= (tr.t[worst] - tr.t[left])
    pick = np.where(right_ok & (nearer_right | ~left_ok), right, left)
    stuck = np.flatnonzero(~(right_ok | left_ok))
    if stuck.size:
        # No candidate inside: the slopes this segment shares with its neighbours must
        # change, so the nearest candidate not yet a key of the same track is added.
        free = cidx[~is_key[cidx]]
        w = worst[stuck]
        q = np.searchsorted(free, w)
        after = free[np.minimum(q, free.size - 1)] if free.size else w
        before = free[np.maximum(q - 1, 0)] if free.size else w
        track = tr.track[w]
        after_ok = (q < free.size) & (tr.track[after] == track)
        before_ok = (q > 0) & (tr.track[before] == track)
        if not (after_ok | before_ok).all():
            i = w[np.flatnonzero(~(after_ok | before_ok))[0]]
            raise ToleranceError(
                f"`tolerance` {tr.tol:g} cannot be met with the given `candidates`: sample "
                f"{i - tr.first[tr.track[i]]} (t={tr.t[i]:g}) is {error[i]:g} off with "
                "every candidate a key"
            )
        nearer_after = (tr.t[after] - tr.t[w]) <= (tr.t[w] - tr.t[before])
        pick[stuck] = np.where(after_ok & (nearer_after | ~before_ok), after, before)
    is_key[pick] = True
    return True


def refine(
    tr: Tracks,
    is_key: Mask,
    slopes: Callable[[Tracks, Keys], tuple[Array | None, Array | None]],
    linear: bool = False,
    budget: Index | None = None,
) -> Refined:
    """Slopes, player check, insertion; repeated until every sample is within tolerance.

    Terminates: every round adds a key to a track (or raises), and with all candidates kept
    a failing sample raises. Keys are only ever added, so a track with more keys than its
    ``budget`` (before a round) cannot end with fewer: it is dropped from the batch, and from
    the result (see :func:`run`), which saves the rounds that would have completed it.
    """
    ids = np.arange(tr.first.size)
    while True:
        if budget is not None:
            count = np.cumsum(is_key)
            over = count[tr.last] - count[tr.first] + 1 > budget[ids]
            if over.any():
                tr, is_key = subset(tr, ~over, is_key)
                ids = ids[~over]
                if ids.size == 0:
                    empty = np.zeros((0, tr.v.shape[1]))
                    return tr, ids, is_key, empty, empty, np.zeros(0)
        keys = Keys.of(tr, is_key)
        in_s, out_s = slopes(tr, keys)
        error = play(tr, keys, in_s, out_s, linear)
        if not insert_worst(tr, is_key, keys, error):
            empty = np.zeros((0, tr.v.shape[1]))
            a = in_s if in_s is not None else empty
            b = out_s if out_s is not None else empty
            return tr, ids, is_key, a, b, error


def subset(tr: Tracks, keep: Mask, is_key: Mask) -> tuple[Tracks, Mask]:
    """The tracks ``keep`` (per track) of ``tr`` as a batch of their own, with their keys."""
    rows = np.flatnonzero(keep[tr.track])
    lengths = (tr.last - tr.first + 1)[keep]
    last = np.cumsum(lengths) - 1
    sub = Tracks(
        t=tr.t[rows],
        v=tr.v[rows],
        ref=tr.ref[rows],
        tr=tr.tr[rows],
        vr=tr.vr[rows],
        vc=np.ascontiguousarray(tr.vc[:, rows]),
        vrc=np.ascontiguousarray(tr.vrc[:, rows]),
        first=last - lengths + 1,
        last=last,
        track=np.repeat(np.arange(lengths.size), lengths),
        cand=tr.cand[rows],
        tol=tr.tol,
        metric=tr.metric,
        dtype=tr.dtype,
        seam=None if tr.seam is None else tr.seam[keep],
    )
    return sub, is_key[rows]


class Search(NamedTuple):
    """A key search in two steps, as :func:`.batch.run` uses it.

    ``start(tr)`` gives the first keys of every track (a mask over the samples). Tracks never
    interact in it and its Python loop runs once per search step whatever the number of
    tracks, so it runs on all the blocks of a batch at once: its steps are shared by every
    track. ``finish(tr, is_key, budget)`` refines them to the fits (:func:`refine`), a block
    at a time, whose float64 temporaries scale with the block.
    """

    start: Callable[[Tracks], Mask]
    finish: Callable[[Tracks, Mask, Index | None], Refined]


def _c1_pair(tr: Tracks, keys: Keys) -> tuple[Array, Array]:
    m = c1_slopes(tr, keys)
    return m, m


def _no_slopes(tr: Tracks, keys: Keys) -> tuple[None, None]:
    return None, None


def _hermite_start(tr: Tracks) -> Mask:
    return greedy(tr, cubic_window_error, REACH_SHARE * tr.tol, free=3, lane=LANE_CANDIDATES)


def _hermite_finish(tr: Tracks, is_key: Mask, budget: Index | None) -> Refined:
    return refine(tr, is_key, _c1_pair, budget=budget)


def _linear_start(tr: Tracks) -> Mask:
    return greedy(tr, linear_window_error, tr.tol, free=1, lane=LINEAR_LANE_CANDIDATES)


def _linear_finish(tr: Tracks, is_key: Mask, budget: Index | None) -> Refined:
    return refine(tr, is_key, _no_slopes, linear=True, budget=budget)


def _ends_only(tr: Tracks) -> Mask:
    is_key = np.zeros(tr.t.shape[0], dtype=bool)
    is_key[tr.first] = is_key[tr.last] = True
    return is_key


#: C¹ cubic keys: greedy reach of one-segment fits, then least-squares slopes (fit_hermite).
HERMITE = Search(_hermite_start, _hermite_finish)
#: LINEAR keys: greedy reach of straight (slerp) segments checked at player precision.
LINEAR_KEYS = Search(_linear_start, _linear_finish)


def rule_search(rule: str, ends: str, continuity: str) -> Search:
    """Cubic keys with a tangent rule's slopes: from the end keys, refinement only (a rule's
    slopes depend on the neighbouring keys, so they are recomputed every round)."""

    def slopes(tr: Tracks, keys: Keys) -> tuple[Array, Array]:
        # hermite_slopes takes tracks of equal length: one call per key count (and loops,
        # whose ends get the rule across the seam, apart from open tracks)
        tk, vk = tr.t[keys.idx], tr.v[keys.idx]
        in_s, out_s = np.empty_like(vk), np.empty_like(vk)
        count = keys.last - keys.first + 1
        # a quaternion loop ending in the other hemisphere has no chord across the seam
        # that the rules could blend: its ends are those of an open track
        loop = np.zeros(count.shape, bool) if tr.seam is None else tr.seam > 0
        for n, cyclic in sorted(set(zip(count.tolist(), loop.tolist(), strict=True))):
            rows = keys.first[(count == n) & (loop == cyclic)][:, None] + np.arange(n)
            a, b = hermite_slopes(
                tk[rows], vk[rows], rule=rule, ends=ends, continuity=continuity, cyclic=cyclic
            )
            in_s[rows], out_s[rows] = a, b
        return in_s, out_s

    def finish(tr: Tracks, is_key: Mask, budget: Index | None) -> Refined:
        return refine(tr, is_key, slopes, budget=budget)

    return Search(_ends_only, finish)
