"""Cubic Hermite curves through keys: tangents, file slopes and evaluation.

Notation (docs/method.md): keys ``i = 0..n`` at times ``t_i`` with values ``P_i``; chords
``d_i = P_{i+1} - P_i``; intervals ``Δ_i = t_{i+1} - t_i``. On segment ``[t_i, t_{i+1}]`` with
``u = (t - t_i) / Δ_i`` the curve is Chen & Li eq. 8::

    P(u) = h00(u) P_i + h01(u) P_{i+1} + h10(u) T_i + h11(u) T_{i+1}
    h00 = 2u³ - 3u² + 1,  h01 = -2u³ + 3u²,  h10 = u³ - 2u² + u,  h11 = u³ - u²

where ``T_i`` is a tangent per unit of ``u``. Files store slopes per unit of time on each side
of a key instead; :func:`slopes` converts exactly, so the written curve *is* eq. 8.

Arrays: ``times`` is ``(..., n)`` and ``values`` ``(..., n, k)``; leading dimensions are
independent tracks of equal length, processed together without a Python loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from .._lazy import module
from ._checks import as_float_keys, as_keys, as_slopes, check_keys, keys_good
from .ends import ENDS
from .loops import closed, seam_tangent
from .playback import hermite_segment
from .registry import Registry
from .rules import RULES, _share

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, DTypeLike, NDArray

    Array = NDArray[np.float64]
    Continuity = Callable[..., tuple[Array, Array]]

#: The defaults of the Hermite functions, which the options of every command share.
DEFAULT_RULE = "frame-aware"
DEFAULT_ENDS = "zero"
DEFAULT_CONTINUITY = "shape"

#: How per-segment tangents become per-side file slopes, by name (the ``continuity`` option).
CONTINUITY: Registry[Continuity] = Registry("continuity")

#: Keys per block in :func:`hermite_slopes` (whole tracks, at least one per block).
BLOCK_KEYS = 16_384


def blend_weights(times: ArrayLike, values: ArrayLike, rule: str = DEFAULT_RULE) -> Array:
    """The weights ``w_i`` of ``rule`` at the interior keys, shape ``(..., n - 2)``.

    For ``frame-aware`` these are the paper's ``S_i`` (eq. 6).
    """
    func = RULES.choose(rule)
    t, v = as_keys(times, values, min_keys=2)
    d = np.diff(v, axis=-2)
    dt = np.diff(t, axis=-1)
    return func(d[..., :-1, :], d[..., 1:, :], dt[..., :-1], dt[..., 1:])


def tangents(
    times: ArrayLike,
    values: ArrayLike,
    *,
    rule: str = DEFAULT_RULE,
    ends: str = DEFAULT_ENDS,
    cyclic: bool = False,
) -> Array:
    """Per-segment tangents ``T_i`` (eq. 4/7 at interior keys, ``ends`` at the two ends).

    ``T_i = w_i d_{i-1} + (1 - w_i) d_i`` with ``w_i`` from the named rule. A track with a
    single key gets a zero tangent. ``cyclic``: the track is a loop (its last key is its
    first, played again), and both ends get the rule's tangent across the seam
    (:func:`retime.hermite.loops.seam_tangent`) instead of ``ends``.
    """
    rule_func = RULES.choose(rule)
    end_func = ENDS.choose(ends)
    t, v = as_keys(times, values)
    out = _tangents(t, v, rule_func, end_func)
    if cyclic and t.shape[-1] >= 2:
        seam = seam_tangent(np.diff(v, axis=-2), np.diff(t, axis=-1), rule_func)
        out[..., 0, :] = out[..., -1, :] = seam
    return out


def _tangents(t: Array, v: Array, rule_func: Callable, end_func: Callable) -> Array:
    """:func:`tangents` of keys already checked by ``as_keys``."""
    out = np.zeros_like(v)
    if t.shape[-1] < 2:
        return out
    d = np.diff(v, axis=-2)
    dt = np.diff(t, axis=-1)
    if t.shape[-1] > 2:
        d_prev, d_next = d[..., :-1, :], d[..., 1:, :]
        chordwise = getattr(rule_func, "chordwise", None)
        if chordwise is None:
            w = rule_func(d_prev, d_next, dt[..., :-1], dt[..., 1:])
        else:  # the rule's numbers per chord, once each (see rules.py)
            g = chordwise(d, dt)
            w = _share(g[..., 1:], g[..., :-1])
        # T_i = w d_prev + (1 - w) d_next, written into ``out``. The weight is repeated for
        # each component rather than broadcast: numpy runs a broadcast over the short
        # component axis as a slow inner loop.
        w = np.repeat(np.asarray(w)[..., None], v.shape[-1], axis=-1)
        inner = out[..., 1:-1, :]
        np.multiply(w, d_prev, out=inner)
        inner += np.multiply(np.subtract(1.0, w, out=w), d_next, out=w)
    out[..., 0, :], out[..., -1, :] = end_func(d[..., 0, :], d[..., -1, :])
    return out


@CONTINUITY.register("shape", "the paper's curve, a slope per side of each key")
def _shape_slopes(
    dt: Array, T: Array, out: tuple[Array, Array] | None = None
) -> tuple[Array, Array]:
    """In-slope ``T_i / Δ_{i-1}``, out-slope ``T_i / Δ_i``: eq. 8 exactly (docs/method.md, "File
    conventions").

    ``out``: two arrays of ``T``'s shape to write the slopes into, instead of new ones.
    """
    in_s, out_s = (np.empty_like(T), np.empty_like(T)) if out is None else out
    in_s[..., 0, :] = 0.0
    out_s[..., -1, :] = 0.0
    # dt repeated for each component: the same divisions as broadcasting dt[..., None].
    dt_k = np.repeat(dt[..., None], T.shape[-1], axis=-1)
    np.divide(T[..., 1:, :], dt_k, out=in_s[..., 1:, :])
    np.divide(T[..., :-1, :], dt_k, out=out_s[..., :-1, :])
    return in_s, out_s


@CONTINUITY.register("velocity", "one slope per key, speed continuous across keys")
def _velocity_slopes(
    dt: Array, T: Array, out: tuple[Array, Array] | None = None
) -> tuple[Array, Array]:
    """One slope ``m_i = 2 T_i / (Δ_{i-1} + Δ_i)`` on both sides: C¹ in time, not eq. 8."""
    in_s, out_s = _shape_slopes(dt, T, out)
    m = 2.0 * T[..., 1:-1, :] / (dt[..., :-1] + dt[..., 1:])[..., None]
    in_s[..., 1:-1, :] = m
    out_s[..., 1:-1, :] = m
    return in_s, out_s


def slopes(
    times: ArrayLike, tangents: ArrayLike, *, continuity: str = DEFAULT_CONTINUITY
) -> tuple[Array, Array]:
    """Convert per-segment tangents to per-time-unit ``(in_slopes, out_slopes)``.

    ``continuity="shape"`` (default) is exact for eq. 8: the glTF CUBICSPLINE formula
    ``v = h00 v_k + h10 Δ_k b_k + h01 v_{k+1} + h11 Δ_k a_{k+1}`` with ``b_k = T_k / Δ_k`` and
    ``a_{k+1} = T_{k+1} / Δ_k`` is the paper's curve. The first in-slope and the last
    out-slope are unused and set to 0.
    """
    convert = CONTINUITY.choose(continuity)
    t, T = as_keys(times, tangents, name="tangents")
    if t.shape[-1] < 2:
        return np.zeros_like(T), np.zeros_like(T)
    return convert(np.diff(t, axis=-1), T)


def hermite_slopes(
    times: ArrayLike,
    values: ArrayLike,
    *,
    rule: str = DEFAULT_RULE,
    ends: str = DEFAULT_ENDS,
    continuity: str = DEFAULT_CONTINUITY,
    dtype: DTypeLike = None,
    threads: int = 1,
    cyclic: bool = False,
    closing: ArrayLike | None = None,
) -> tuple[NDArray[Any], NDArray[Any]]:
    """Tangents by ``rule`` and ``ends``, converted to file slopes: what the writers store.

    ``cyclic``: the tracks are loops; both ends get the seam's slopes (:func:`seam_slopes`)
    instead of those of ``ends``. ``closing`` (with ``cyclic``): the loops' closing keys are
    implied, one ``closing`` interval (a number, or one per track) after the last key
    (:func:`retime.hermite.loops.closed`): the slopes are those of the loop with that key
    added, which is then dropped. The last key is an interior key towards ``P_0``; its
    out-slope, and the first key's in-slope, are the seam interval's (a clip played once
    never uses them).

    The same numbers as ``slopes(times, tangents(times, values, ...))``, computed a block of
    tracks at a time (about :data:`BLOCK_KEYS` keys each) so that the temporaries stay in
    the processor's cache: on many tracks several times faster than whole arrays at once.

    ``dtype``: the float type of the slopes returned (default float64). They are computed in
    float64 a block at a time and cast once, so they are bit for bit
    ``hermite_slopes(...)[i].astype(dtype)``; a caller that stores float32 never holds the
    float64 slopes of a whole track. float32 keys are read a block at a time too (their
    float64 copies are exact), never copied whole.

    ``threads``: at most this many threads share the blocks of a call with many of them
    (:data:`THREAD_KEYS` keys or more a thread); numpy lets go of the interpreter while it
    computes, so they run on as many cores. The numbers do not depend on it.
    """
    if closing is not None and cyclic:
        t, v = as_float_keys(times, values)
        if t.shape[-1] >= 2:
            check_keys(t, v)
            t, v = closed(t, v, closing)
            in_s, out_s = hermite_slopes(
                t,
                v,
                rule=rule,
                ends=ends,
                continuity=continuity,
                dtype=dtype,
                threads=threads,
                cyclic=True,
            )
            return in_s[..., :-1, :], out_s[..., :-1, :]
    convert = CONTINUITY.choose(continuity)
    rule_func = RULES.choose(rule)
    end_func = ENDS.choose(ends)
    out_type = np.dtype(np.float64 if dtype is None else dtype)
    t, v = as_float_keys(times, values)
    n, k = v.shape[-2:]
    if n < 2:
        check_keys(t, v)
        return np.zeros(v.shape, out_type), np.zeros(v.shape, out_type)
    tracks = int(np.prod(t.shape[:-1]))
    t2, v2 = t.reshape(tracks, n), v.reshape(tracks, n, k)
    in_s, out_s = np.empty(v2.shape, out_type), np.empty(v2.shape, out_type)
    if n > BLOCK_KEYS:  # a block of keys at a time, each track alone
        work = [(row, start) for row in range(tracks) for start in range(0, n, BLOCK_KEYS)]

        def run(part: Sequence[tuple[int, int]]) -> str | None:
            return _key_blocks(t2, v2, part, rule_func, end_func, convert, in_s, out_s)

    else:  # whole tracks, as many as make a block
        rows = BLOCK_KEYS // n
        work = [(start, start + rows) for start in range(0, tracks, rows)]

        def run(part: Sequence[tuple[int, int]]) -> str | None:
            return _track_blocks(t2, v2, part, rule_func, end_func, convert, in_s, out_s)

    problem = _shared(run, work, min(threads, tracks * n // THREAD_KEYS))
    if problem is not None:
        check_keys(t, v)  # a bad key: the error as for the whole keys at once
        raise ValueError("`tangents` must be finite")  # as slopes() says it
    if cyclic:
        seam_in, seam_out = seam_slopes(t2, v2, rule_func, convert)
        in_s[:, 0], in_s[:, -1] = seam_in, seam_in
        out_s[:, 0], out_s[:, -1] = seam_out, seam_out
    return in_s.reshape(v.shape), out_s.reshape(v.shape)


def seam_slopes(
    t: NDArray[Any], v: NDArray[Any], rule_func: Callable, convert: Continuity
) -> tuple[Array, Array]:
    """The in- and out-slope at the seam of loops ``t`` ``(B, n)``, ``v`` ``(B, n, k)``.

    The seam is an interior key between ``P_{n-1}`` and ``P_1``: its tangent is the rule's
    across it (:func:`retime.hermite.loops.seam_tangent`) and its slopes are what
    ``convert`` (the continuity) makes of that tangent at the middle key of the three keys
    ``P_{n-1}, P_0, P_1`` at intervals ``Δ_{n-1}, Δ_0``: for ``shape`` ``T / Δ_{n-1}`` in and
    ``T / Δ_0`` out, for ``velocity`` ``2 T / (Δ_{n-1} + Δ_0)`` on both sides. Both ends of
    the track get them: the first key's in-slope and the last key's out-slope are unused
    by a player that plays the clip once, and are the seam's own when it loops (a USD
    spline's loop repeats its first knot, with both its slopes, at the end).
    """
    tb = np.stack([t[:, 0], t[:, 1], t[:, -1], t[:, -2]], axis=-1).astype(np.float64)
    vb = np.stack([v[:, 0], v[:, 1], v[:, -1], v[:, -2]], axis=-2).astype(np.float64)
    dt = np.stack([tb[:, 2] - tb[:, 3], tb[:, 1] - tb[:, 0]], axis=-1)  # Δ_{n-1}, Δ_0
    d = np.stack([vb[:, 2] - vb[:, 3], vb[:, 1] - vb[:, 0]], axis=-2)  # d_{n-1}, d_0
    T = np.zeros((t.shape[0], 3, v.shape[-1]))
    T[:, 1] = seam_tangent(d, dt, rule_func)
    in_s, out_s = convert(dt, T)
    return in_s[:, 1], out_s[:, 1]


#: Keys a thread of :func:`hermite_slopes` has at least: fewer would cost more to start
#: and join than they save.
THREAD_KEYS = 4 * BLOCK_KEYS


def _shared(
    run: Callable[[Sequence[Any]], str | None], work: Sequence[Any], threads: int
) -> str | None:
    """``run`` over ``work`` (a list of blocks that write disjoint slopes), split into
    ``threads`` contiguous parts run at once (here alone if ``threads`` < 2); the first
    problem any part reported, or ``None``."""
    threads = max(1, min(threads, len(work)))
    if threads == 1:
        return run(work)
    import threading

    bounds = [len(work) * i // threads for i in range(threads + 1)]
    found: list[str | None] = [None] * threads

    def part(i: int) -> None:
        found[i] = run(work[bounds[i] : bounds[i + 1]])

    helpers = [threading.Thread(target=part, args=(i,)) for i in range(1, threads)]
    for helper in helpers:
        helper.start()
    try:
        part(0)
    finally:
        for helper in helpers:
            helper.join()
    return next((f for f in found if f is not None), None)


def _track_blocks(
    t: Array,
    v: Array,
    blocks: Sequence[tuple[int, int]],
    rule_func: Callable,
    end_func: Callable,
    convert: Continuity,
    in_s: NDArray[Any],
    out_s: NDArray[Any],
) -> str | None:
    """The slopes of the tracks ``t[a:b]``, ``v[a:b]`` of each block ``(a, b)`` into
    ``in_s[a:b]`` and ``out_s[a:b]``; ``"keys"`` if a key is bad, ``"tangents"`` if a
    tangent is not finite. The keys are checked and made float64 a block at a time, as
    :func:`_key_blocks` does."""
    direct = in_s.dtype == np.float64
    for a, b in blocks:
        if not keys_good(t[a:b], v[a:b]):
            return "keys"
        tb = np.asarray(t[a:b], dtype=np.float64)
        vb = np.asarray(v[a:b], dtype=np.float64)
        T = _tangents(tb, vb, rule_func, end_func)
        if not np.isfinite(T).all():
            return "tangents"
        dt = np.diff(tb, axis=-1)
        if direct:
            convert(dt, T, (in_s[a:b], out_s[a:b]))
        else:  # float64, cast once
            in_s[a:b], out_s[a:b] = convert(dt, T)
    return None


def _key_blocks(
    t: NDArray[Any],
    v: NDArray[Any],
    blocks: Sequence[tuple[int, int]],
    rule_func: Callable,
    end_func: Callable,
    convert: Continuity,
    in_s: NDArray[Any],
    out_s: NDArray[Any],
) -> str | None:
    """The slopes of keys ``start`` to ``start + BLOCK_KEYS`` of track ``row``, for each
    block ``(row, start)`` of tracks longer than :data:`BLOCK_KEYS`, into ``in_s[row]`` and
    ``out_s[row]``; ``"keys"`` if a key is bad (not finite, times not increasing),
    ``"tangents"`` if a tangent is not finite.

    A key's tangent and slopes depend on its neighbours only, so each block is computed
    with one more key on either side (whose own numbers, those of an end, are dropped) and
    gives the numbers the whole track would: the temporaries stay in cache instead of
    being as long as the track, each a fresh allocation the system has to zero. The keys
    are checked and made float64 here, a block at a time, for the same reason.
    """
    n = t.shape[-1]
    for row, start in blocks:
        stop = min(start + BLOCK_KEYS, n)
        lo, hi = max(start - 1, 0), min(stop + 1, n)
        tb, vb = t[row, lo:hi], v[row, lo:hi]
        if not keys_good(tb, vb):
            return "keys"
        tb = np.asarray(tb, dtype=np.float64)[None]
        vb = np.asarray(vb, dtype=np.float64)[None]
        keep = slice(start - lo, stop - lo)
        T = _tangents(tb, vb, rule_func, end_func)
        if not np.isfinite(T[:, keep]).all():
            return "tangents"
        block_in, block_out = convert(np.diff(tb, axis=-1), T)
        in_s[row, start:stop] = block_in[0, keep]
        out_s[row, start:stop] = block_out[0, keep]
    return None


def _segments(t: Array, x: Array) -> Array:
    """Index ``k`` of the key at or before each time: ``t[..., k] <= x < t[..., k+1]``.

    ``t`` is ``(B, n)`` and ``x`` ``(B, m)``. All tracks are searched at once: numpy orders
    complex numbers lexicographically, so ``row + 1j * time`` sorts by track, then by time,
    exactly (no rounding of the times).
    """
    if t.shape[0] == 1:
        return np.searchsorted(t[0], x[0], side="right")[None] - 1
    rows = np.arange(t.shape[0], dtype=np.float64)[:, None]
    found = np.searchsorted((rows + 1j * t).ravel(), (rows + 1j * x).ravel(), side="right")
    return found.reshape(x.shape) - np.arange(t.shape[0])[:, None] * t.shape[1] - 1


def evaluate(
    times: ArrayLike,
    values: ArrayLike,
    in_slopes: ArrayLike,
    out_slopes: ArrayLike,
    at: ArrayLike,
) -> tuple[Array, Array]:
    """Value and first time-derivative of keyed Hermite tracks at times ``at``.

    One track: ``times`` is ``(n,)`` with ``n >= 2``, ``values`` and the slopes ``(n, k)``,
    ``at`` any shape, and the results have shape ``at.shape + (k,)``. Many tracks at once:
    ``times`` ``(..., n)``, ``values`` and slopes ``(..., n, k)``, ``at`` ``(..., m)`` with the
    same leading dimensions (each track at its own times), results ``(..., m, k)``.

    On segment ``k`` the curve is the glTF CUBICSPLINE formula with ``b_k = out_slopes[k]``
    and ``a_{k+1} = in_slopes[k+1]``. Outside ``[t_0, t_n]`` the value is clamped to the end
    key and the derivative is 0.
    """
    t, v = as_keys(times, values, min_keys=2)
    a = as_slopes("in_slopes", in_slopes, v.shape)
    b = as_slopes("out_slopes", out_slopes, v.shape)
    x = np.asarray(at, dtype=np.float64)
    if not np.isfinite(x).all():
        raise ValueError("`at` must be finite")
    n, k = t.shape[-1], v.shape[-1]
    if t.ndim > 1 and (x.ndim != t.ndim or x.shape[:-1] != t.shape[:-1]):
        raise ValueError(
            f"`at` must have shape times.shape[:-1] + (m,) = {t.shape[:-1]} + (m,) for many "
            f"tracks, got {x.shape}"
        )
    shape = (*x.shape, k)
    # Work on (B, n) tracks and (B, m) times; reshape back at the end.
    t, v, a, b = t.reshape(-1, n), v.reshape(-1, n, k), a.reshape(-1, n, k), b.reshape(-1, n, k)
    x = x.reshape(t.shape[0], -1)
    seg = np.clip(_segments(t, x), 0, n - 2)
    t0 = np.take_along_axis(t, seg, axis=-1)
    dt = np.take_along_axis(t, seg + 1, axis=-1) - t0
    u = np.clip((x - t0) / dt, 0.0, 1.0)[..., None]
    dt = dt[..., None]
    key = seg[..., None]
    p0 = np.take_along_axis(v, key, axis=-2)
    p1 = np.take_along_axis(v, key + 1, axis=-2)
    m0 = np.take_along_axis(b, key, axis=-2) * dt
    m1 = np.take_along_axis(a, key + 1, axis=-2) * dt
    value, deriv = hermite_segment(u, p0, p1, m0, m1)
    deriv = deriv / dt
    inside = ((x >= t[:, :1]) & (x <= t[:, -1:]))[..., None]
    deriv = np.where(inside, deriv, 0.0)
    return value.reshape(shape), deriv.reshape(shape)
