"""One batching layer: tracks to fits, in blocks of whole tracks, and one track as a batch.

:func:`run` validates the tracks, settles the one-sample and constant ones, cuts the rest
into blocks by component count and fits each block with a method of :mod:`.search`;
:func:`one` is the one-track form of every batched fit function.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from ..._lazy import module
from ..interpolation import CUBIC
from .checks import constant_tracks, player_error, reference
from .inputs import (
    align_hemispheres,
    candidate_mask,
    check_quaternions,
    check_tolerance,
    choose,
    float_dtype,
    one_track,
)
from .model import METRICS, Fit, Tracks, stored

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, DTypeLike

    from .model import Array, Index, Mask
    from .search import Search

#: Samples per block of tracks fitted together (whole tracks; see :func:`run`). Large enough
#: that the Python steps of a search round are shared by many tracks, small enough that a
#: block's float64 temporaries (a few MB each) stay in cache and are reused by the
#: allocator instead of being paged in afresh (measured in ``benchmarks/reduce_core.py``).
BLOCK_SAMPLES = 1 << 18


def run(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    metric: str,
    candidates: Sequence[ArrayLike | None] | None,
    stored_as: DTypeLike,
    method: Search,
    interpolation: str,
    budget: Sequence[int | None] | None = None,
    cyclic: Sequence[bool] | None = None,
) -> list[Fit | None]:
    """Validate, batch by component count and in blocks, fit with ``method``, split into Fits.

    ``method`` is a :class:`.search.Search`: ``method.start`` gives the first keys, on every
    block of the component count at once (its loop runs once per search step, however many
    tracks share it), and ``method.finish(tr, is_key, budget)`` returns, per block,
    ``(tr', ids, is_key, in_slopes, out_slopes, error)``: the fits of the tracks ``ids`` (of
    ``tr``) that it kept, on their batch ``tr'`` (:func:`.search.refine`). ``budget`` is per
    track the most keys worth finding (``None``: no limit); a track whose fit provably needs
    more is given ``None`` instead of a Fit (a constant track is always fitted: one key is
    never more). ``cyclic``: per track, whether it is a loop, whose first and last key then
    share one slope (:attr:`.model.Tracks.seam`; ``None``: none is).

    The tracks of a component count are fitted in blocks of about :data:`BLOCK_SAMPLES`
    samples. Tracks do not interact in any step, so the blocks give the same fits as one
    batch; the block bounds the float64 temporaries (memory) and keeps them in cache.
    """
    choose("metric", metric, METRICS)
    tol = check_tolerance(tolerance)
    dtype = float_dtype(stored_as)
    if isinstance(tracks, tuple) and len(tracks) == 2 and np.ndim(tracks[0]) == 1:
        raise ValueError("`tracks` must be a sequence of (times, values) pairs")
    tracks = list(tracks)
    if candidates is None:
        cands: list[ArrayLike | None] = [None] * len(tracks)
    else:
        cands = list(candidates)
        if len(cands) != len(tracks):
            raise ValueError(f"`candidates` must have one entry per track ({len(tracks)})")
    limits = [None] * len(tracks) if budget is None else list(budget)
    prepared = []
    for i, pair in enumerate(tracks):
        try:
            times, values = pair
        except (TypeError, ValueError):
            raise ValueError(f"`tracks[{i}]` must be a (times, values) pair") from None
        t, v = one_track(times, values, "values")
        if metric == "angle":
            check_quaternions(v)
            v = align_hemispheres(v)
        prepared.append((t, v, candidate_mask(cands[i], t.shape[0])))
    seams = [0.0] * len(tracks)
    for i in range(len(tracks)) if cyclic is not None else ():
        if cyclic[i]:
            v = prepared[i][1]
            seams[i] = -1.0 if metric == "angle" and float(v[0] @ v[-1]) < 0 else 1.0
    fits: list[Fit | None] = [None] * len(tracks)
    groups: dict[int, list[int]] = {}
    for i, (_, v, _) in enumerate(prepared):
        if v.shape[0] == 1:
            t = prepared[i][0]
            fit = with_error(Fit(np.zeros(1, np.intp), t, v, *one_key(v)), 0.0, interpolation)
            error = player_error(t, v, fit, metric=metric, stored_as=dtype)
            fits[i] = with_error(fit, float(error.max()))
        else:
            groups.setdefault(v.shape[1], []).append(i)
    for group in groups.values():
        # the blocks' tracks that need a search (not constant), and their budgets
        todo: list[tuple[Tracks, list[int], Index | None]] = []
        for members in blocks(group, [prepared[i][0].shape[0] for i in group]):
            tr = concatenate([prepared[i] for i in members], tol, metric, dtype, seams, members)
            constant, constant_error = constant_tracks(tr, interpolation)
            for b in np.flatnonzero(constant):
                i = members[b]
                t, v, _ = prepared[i]
                fit = Fit(np.zeros(1, np.intp), t[:1], v[:1], *one_key(v[:1]))
                fits[i] = with_error(fit, float(constant_error[b]), interpolation)
            rest = [members[b] for b in np.flatnonzero(~constant)]
            if not rest:
                continue
            if len(rest) < len(members):
                tr = concatenate([prepared[i] for i in rest], tol, metric, dtype, seams, rest)
            limit = None
            if any(limits[i] is not None for i in rest):
                big = np.iinfo(np.intp).max
                limit = np.array([big if limits[i] is None else limits[i] for i in rest])
            todo.append((tr, rest, limit))
        if not todo:
            continue
        # the first keys of every block at once (one search loop for the whole group), each
        # block's share of them refined on its own
        if len(todo) == 1:
            first_keys = [method.start(todo[0][0])]
        else:
            everyone = [i for _, rest, _ in todo for i in rest]
            whole = concatenate(
                [prepared[i] for i in everyone], tol, metric, dtype, seams, everyone
            )
            is_key_all = method.start(whole)
            ends = np.cumsum([tr.t.shape[0] for tr, _, _ in todo])
            first_keys = np.split(is_key_all, ends[:-1])
        for (tr, rest, limit), start_keys in zip(todo, first_keys, strict=True):
            tr, ids, is_key, in_s, out_s, error = method.finish(tr, start_keys, limit)
            kidx = np.flatnonzero(is_key)
            key_start = np.searchsorted(kidx, tr.first)
            key_stop = np.searchsorted(kidx, tr.last, side="right")
            worst = np.maximum.reduceat(error, tr.first) if error.size else error
            cubic = interpolation == CUBIC
            for b, i in enumerate(rest[r] for r in ids):
                keys = kidx[key_start[b] : key_stop[b]]
                sl = slice(key_start[b], key_stop[b])
                fits[i] = Fit(
                    keys - tr.first[b],
                    tr.t[keys],
                    tr.v[keys],
                    in_s[sl] if cubic else None,
                    out_s[sl] if cubic else None,
                    interpolation,
                    float(worst[b]),
                )
    return fits


def every(fits: list[Fit | None]) -> list[Fit]:
    """The fits of a :func:`run` without a budget (which fits every track)."""
    assert all(f is not None for f in fits)
    return [f for f in fits if f is not None]


def blocks(members: list[int], lengths: list[int]) -> list[list[int]]:
    """``members`` cut, in order, into runs of about :data:`BLOCK_SAMPLES` samples (at least
    one track each)."""
    blocks: list[list[int]] = []
    size = BLOCK_SAMPLES
    for i, n in zip(members, lengths, strict=True):
        if size + n > BLOCK_SAMPLES:
            blocks.append([])
            size = 0
        blocks[-1].append(i)
        size += n
    return blocks


def one_key(v: Array) -> tuple[Array | None, Array | None, str, float]:
    """The remaining Fit fields of a one-key cubic track: zero slopes."""
    return np.zeros_like(v[:1]), np.zeros_like(v[:1]), CUBIC, 0.0


def with_error(fit: Fit, error: float, interpolation: str | None = None) -> Fit:
    """``fit`` with ``max_error`` (and, for one key, the interpolation) replaced."""
    interp = fit.interpolation if interpolation is None else interpolation
    cubic = interp == CUBIC
    a = fit.in_slopes if fit.in_slopes is not None else np.zeros_like(fit.values)
    b = fit.out_slopes if fit.out_slopes is not None else np.zeros_like(fit.values)
    return Fit(
        fit.indices,
        fit.times,
        fit.values,
        a if cubic else None,
        b if cubic else None,
        interp,
        float(error),
        fit.value_bytes,
    )


def concatenate(
    parts: Sequence[tuple[Array, Array, Mask]],
    tol: float,
    metric: str,
    dtype: np.dtype[Any],
    seams: Sequence[float] = (),
    members: Sequence[int] = (),
) -> Tracks:
    """The tracks ``parts`` as one batch; ``seams[members[b]]`` is part ``b``'s
    :attr:`.model.Tracks.seam` (none given, or all 0: every track open)."""
    seam = np.array([seams[i] for i in members]) if seams and members else None
    lengths = np.array([p[0].shape[0] for p in parts], dtype=np.intp)
    last = np.cumsum(lengths) - 1
    first = last - lengths + 1
    t = np.concatenate([p[0] for p in parts])
    v = np.concatenate([p[1] for p in parts])
    cand = np.concatenate([p[2] for p in parts])
    vr = stored(v, dtype, "values")
    return Tracks(
        t=t,
        v=v,
        ref=reference(v, metric),
        tr=stored(t, dtype, "times"),
        vr=vr,
        vc=np.ascontiguousarray(v.T),
        vrc=np.ascontiguousarray(vr.T),
        first=first,
        last=last,
        track=np.repeat(np.arange(lengths.size), lengths),
        cand=cand,
        tol=tol,
        metric=metric,
        dtype=dtype,
        seam=seam if seam is not None and seam.any() else None,
    )


def one(
    many: Callable[..., list[Fit]],
    times: ArrayLike,
    values: ArrayLike,
    candidates: ArrayLike | None,
    /,
    *args: Any,
    **options: Any,
) -> Fit:
    """The fit of one track by the batched function ``many``:
    ``many([(times, values)], *args, candidates=[candidates], **options)[0]``. A batch of
    one is the same fit (tracks never interact), so every fit function is written once, for
    many tracks."""
    return many([(times, values)], *args, candidates=[candidates], **options)[0]
