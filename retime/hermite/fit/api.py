"""The fit functions: LINEAR, C¹ cubic, tangent-rule cubic, STEP, and the best of them.

Each batched ``*_many`` function has a one-track form (:func:`.batch.one`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from ..._lazy import module
from ..curve import CONTINUITY, DEFAULT_CONTINUITY, DEFAULT_ENDS, DEFAULT_RULE
from ..ends import ENDS
from ..interpolation import CUBIC, LINEAR, STEP
from ..rules import RULES
from .batch import every, one, run, with_error
from .checks import player_error
from .inputs import align_hemispheres, check_quaternions, choose, float_dtype, one_track
from .model import METRICS, Fit, ToleranceError
from .search import HERMITE, LINEAR_KEYS, Search, rule_search

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, DTypeLike


def fit_hermite(
    times: ArrayLike,
    values: ArrayLike,
    tolerance: float,
    *,
    metric: str = "distance",
    candidates: ArrayLike | None = None,
    stored_as: DTypeLike = "float32",
) -> Fit:
    """The fewest C¹ cubic keys found within ``tolerance``: one slope per key.

    ``candidates``: a boolean mask ``(n,)`` or an array of indices of the samples that may
    become keys (default: all); the first and last sample always are. Algorithm:

    1. Greedy farthest reach: from the current key ``i``, the farthest candidate ``j`` (by
       galloping, then bisection) such that one cubic segment with both end slopes free
       (least squares, a 2×2 system per segment) fits samples ``i..j`` within
       ``REACH_SHARE * tolerance``. For a C¹ piecewise cubic input these are its knots.
    2. Slopes ``m`` by linear least squares over all samples: sample ``s`` in segment
       ``[i, i+1]`` plays ``h00 v_i + h01 v_{i+1} + c0 m_i + c1 m_{i+1}`` with
       ``c0 = h10 Δ``, ``c1 = h11 Δ``, so the normal equations are tridiagonal (one matrix
       for all components), solved by cyclic reduction.
    3. Check at player precision; insert the candidate nearest to the worst sample of every
       segment that fails, and repeat 2-3 until none fails.

    A track within ``tolerance`` of its first sample becomes one key.
    """
    return one(
        fit_hermite_many,
        times,
        values,
        candidates,
        tolerance,
        metric=metric,
        stored_as=stored_as,
    )


def fit_hermite_many(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    *,
    metric: str = "distance",
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
) -> list[Fit]:
    """:func:`fit_hermite` of every ``(times, values)`` in ``tracks``, batched."""
    return every(run(tracks, tolerance, metric, candidates, stored_as, HERMITE, CUBIC))


def fit_rule(
    times: ArrayLike,
    values: ArrayLike,
    tolerance: float,
    *,
    rule: str = DEFAULT_RULE,
    ends: str = DEFAULT_ENDS,
    continuity: str = DEFAULT_CONTINUITY,
    metric: str = "distance",
    candidates: ArrayLike | None = None,
    stored_as: DTypeLike = "float32",
) -> Fit:
    """Cubic keys whose slopes come from a tangent rule, within ``tolerance``.

    The slopes are ``hermite_slopes(kept_times, kept_values, rule=, ends=, continuity=)``.
    Starting from the first and last sample, every round computes the rule's slopes on the
    kept keys, checks all samples at player precision and inserts the candidate nearest to
    the worst sample of each failing segment (a rule's slopes depend on the neighbouring
    keys, so they are recomputed every round).
    """
    return one(
        fit_rule_many,
        times,
        values,
        candidates,
        tolerance,
        rule=rule,
        ends=ends,
        continuity=continuity,
        metric=metric,
        stored_as=stored_as,
    )


def fit_rule_many(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    *,
    rule: str = DEFAULT_RULE,
    ends: str = DEFAULT_ENDS,
    continuity: str = DEFAULT_CONTINUITY,
    metric: str = "distance",
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
) -> list[Fit]:
    """:func:`fit_rule` of every ``(times, values)`` in ``tracks``, batched."""
    RULES.choose(rule)
    ENDS.choose(ends)
    CONTINUITY.choose(continuity)

    method = rule_search(rule, ends, continuity)
    return every(run(tracks, tolerance, metric, candidates, stored_as, method, CUBIC))


def fit_linear(
    times: ArrayLike,
    values: ArrayLike,
    tolerance: float,
    *,
    metric: str = "distance",
    candidates: ArrayLike | None = None,
    stored_as: DTypeLike = "float32",
) -> Fit:
    """LINEAR keys within ``tolerance``: the keys the straight segments do not need removed.

    Greedy farthest reach, each segment checked at player precision directly: ``distance``
    interpolates ``v_i + u (v_{i+1} - v_i)``; ``angle`` plays glTF's slerp,
    ``(sin((1-u)φ) q_i + sin(uφ) q_{i+1}) / sin φ`` with ``φ`` the angle between the unit
    4-vectors (the shorter way), normalised. A track whose samples are all exactly equal
    becomes one key.
    """
    return one(
        fit_linear_many,
        times,
        values,
        candidates,
        tolerance,
        metric=metric,
        stored_as=stored_as,
    )


def fit_linear_many(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    *,
    metric: str = "distance",
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
) -> list[Fit]:
    """:func:`fit_linear` of every ``(times, values)`` in ``tracks``, batched."""
    return every(run(tracks, tolerance, metric, candidates, stored_as, LINEAR_KEYS, LINEAR))


def collapse_step(
    times: ArrayLike,
    values: ArrayLike,
    *,
    metric: str = "distance",
    stored_as: DTypeLike = "float32",
) -> Fit:
    """STEP keys with each run of identical values collapsed to its first key.

    The last key of the track is kept too (it keeps the track's duration), unless all values
    are identical: then one key. For ``metric="angle"`` the quaternions are hemisphere-aligned
    first, so ``q`` then ``-q`` is one run. The motion is unchanged, exactly.
    """
    choose("metric", metric, METRICS)
    dtype = float_dtype(stored_as)
    t, v = one_track(times, values, "values")
    if metric == "angle":
        check_quaternions(v)
        v = align_hemispheres(v)
    n = t.shape[0]
    keep = np.zeros(n, dtype=bool)
    keep[0] = True
    keep[1:] = (v[1:] != v[:-1]).any(axis=1)
    if keep[1:].any():
        keep[-1] = True
    idx = np.flatnonzero(keep)
    fit = Fit(idx, t[idx], v[idx], None, None, STEP, 0.0)
    error = player_error(t, v, fit, metric=metric, stored_as=dtype)
    return Fit(idx, t[idx], v[idx], None, None, STEP, float(error.max()))


def best_fit(
    times: ArrayLike,
    values: ArrayLike,
    tolerance: float,
    *,
    metric: str = "distance",
    interpolation_of_input: str = LINEAR,
    tangents: str = "fit",
    ends: str = DEFAULT_ENDS,
    continuity: str = DEFAULT_CONTINUITY,
    candidates: ArrayLike | None = None,
    stored_as: DTypeLike = "float32",
    cyclic: bool = False,
) -> Fit:
    """The representation with the fewest glTF bytes (:attr:`Fit.bytes`) within tolerance.

    ``interpolation_of_input`` says what the input may become: ``STEP`` only STEP
    (:func:`collapse_step`); ``LINEAR`` and ``CUBICSPLINE`` either LINEAR (:func:`fit_linear`)
    or cubic: :func:`fit_hermite` for ``tangents="fit"``, else :func:`fit_rule` with
    ``rule=tangents`` (and ``ends``, ``continuity``). A one-key cubic result (a constant) is
    offered as LINEAR too. On a tie the LINEAR fit wins. Raises :class:`ToleranceError` if
    no representation meets the tolerance.

    ``cyclic``: the track is a loop; its cubic fits give the first and last key one slope
    (for a quaternion loop ending in the other hemisphere, ``s = -1``: opposite slopes), so
    that played again and again it is C¹ across the seam as between keys. A rule's
    tangents are then the rule across the seam (``ends`` does not apply). The values
    are the caller's: a loop's first and last sample are equal when it closes exactly.
    """
    return one(
        best_fit_many,
        times,
        values,
        candidates,
        tolerance,
        metric=metric,
        interpolation_of_input=interpolation_of_input,
        tangents=tangents,
        ends=ends,
        continuity=continuity,
        stored_as=stored_as,
        cyclic=[cyclic],
    )


def best_fit_many(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    *,
    metric: str = "distance",
    interpolation_of_input: str = LINEAR,
    tangents: str = "fit",
    ends: str = DEFAULT_ENDS,
    continuity: str = DEFAULT_CONTINUITY,
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
    cyclic: Sequence[bool] | None = None,
) -> list[Fit]:
    """:func:`best_fit` of every ``(times, values)`` in ``tracks`` (all of one interpolation;
    ``cyclic``: per track, whether it is a loop).

    A track that no representation fits raises :class:`ToleranceError` for the whole call;
    the batches are all-or-nothing, so callers who want a per-track fallback call
    :func:`best_fit` per track on that error.

    The LINEAR fit comes first: a cubic fit is only worth finding with fewer bytes than it
    (:func:`cubic_budget`), and the cubic search stops on a track as soon as its keys reach
    that count (keys are only ever added), so the result is the same as fitting both in full.
    """
    fits = best_fit_below(
        tracks,
        tolerance,
        None,
        metric=metric,
        interpolation_of_input=interpolation_of_input,
        tangents=tangents,
        ends=ends,
        continuity=continuity,
        candidates=candidates,
        stored_as=stored_as,
        cyclic=cyclic,
    )
    return every(fits)


def best_fit_below(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    max_bytes: Sequence[int | None] | None,
    *,
    metric: str = "distance",
    interpolation_of_input: str = LINEAR,
    tangents: str = "fit",
    ends: str = DEFAULT_ENDS,
    continuity: str = DEFAULT_CONTINUITY,
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
    cyclic: Sequence[bool] | None = None,
    value_bytes: int = 4,
) -> list[Fit | None]:
    """:func:`best_fit_many`, with per track the bytes a fit must stay below to be worth
    finding (``None``: any): a track none of whose fits is smaller gets ``None``. The
    searches stop on a track as soon as its keys reach that size (keys are only ever
    added), which makes fitting again at a tighter tolerance, for a smaller fit than one
    already found, cheap where there is none.

    ``value_bytes``: the bytes the caller will store each value and tangent component in
    (:attr:`Fit.value_bytes`; 2 for normalized int16): LINEAR and cubic fits are weighed,
    and the searches stopped, by those bytes, and the fits carry them. The tolerance is
    checked at ``stored_as``: the caller leaves room for its own rounding."""
    choose("interpolation_of_input", interpolation_of_input, (STEP, LINEAR, CUBIC))
    if tangents != "fit":
        choose("tangents", tangents, ["fit", *RULES])
    if interpolation_of_input == STEP:
        if candidates is not None and any(c is not None for c in candidates):
            raise ValueError("`candidates` does not apply to a STEP input")
        steps = [collapse_step(t, v, metric=metric, stored_as=stored_as) for t, v in tracks]
        return smaller_than(steps, max_bytes)
    widths = [np.shape(v)[1] if np.ndim(v) == 2 else 1 for _, v in tracks]
    problem: ToleranceError | None = None
    try:
        linear: list[Fit | None] | None = run(
            tracks,
            tolerance,
            metric,
            candidates,
            stored_as,
            LINEAR_KEYS,
            LINEAR,
            _keys_below(max_bytes, widths, 1, value_bytes),
        )
    except ToleranceError as error:
        linear, problem = None, error
    if linear is not None and value_bytes != 4:
        linear = [None if f is None else replace(f, value_bytes=value_bytes) for f in linear]
    budget = _keys_below(max_bytes, widths, 3, value_bytes) or [None] * len(tracks)
    if linear is not None:
        budget = [
            b if f is None else cubic_budget(f) if b is None else min(b, cubic_budget(f))
            for f, b in zip(linear, budget, strict=True)
        ]
    if tangents == "fit":
        method: Search = HERMITE
    else:
        ENDS.choose(ends)
        CONTINUITY.choose(continuity)
        method = rule_search(tangents, ends, continuity)

    try:
        cubic: list[Fit | None] | None = run(
            tracks, tolerance, metric, candidates, stored_as, method, CUBIC, budget, cyclic
        )
    except ToleranceError as error:
        cubic, problem = None, error
    if linear is None and cubic is None:
        assert problem is not None
        raise problem
    if cubic is not None and value_bytes != 4:
        cubic = [None if f is None else replace(f, value_bytes=value_bytes) for f in cubic]
    best: list[Fit | None] = []
    for i in range(len(tracks)):
        choices = [f for f in (linear and linear[i], cubic and cubic[i]) if f is not None]
        for fit in list(choices):
            if fit.interpolation == CUBIC and fit.keys == 1:
                choices.append(with_error(fit, fit.max_error, LINEAR))
        if max_bytes is not None and max_bytes[i] is not None:
            choices = [f for f in choices if f.bytes < max_bytes[i]]
        # min keeps the first of equal sizes: LINEAR comes first
        best.append(min(choices, key=lambda f: f.bytes) if choices else None)
    return best


def smaller_than(fits: Sequence[Fit], max_bytes: Sequence[int | None] | None) -> list[Fit | None]:
    """``fits``, each ``None`` where it is not smaller than its ``max_bytes`` (``None``: any
    size), as :func:`best_fit_below` gives them."""
    if max_bytes is None:
        return list(fits)
    return [f if m is None or f.bytes < m else None for f, m in zip(fits, max_bytes, strict=True)]


def _keys_below(
    max_bytes: Sequence[int | None] | None,
    widths: Sequence[int],
    floats_per_value: int,
    value_bytes: int = 4,
) -> list[int | None] | None:
    """Per track, the most keys of a float32 time and ``floats_per_value * width`` numbers
    of ``value_bytes`` (the value, with two tangents for a cubic key) whose bytes stay below
    ``max_bytes``; at least one (a constant is always fitted)."""
    if max_bytes is None:
        return None
    return [
        None if m is None else max(1, (m - 1) // (4 + value_bytes * floats_per_value * w))
        for m, w in zip(max_bytes, widths, strict=True)
    ]


def cubic_budget(linear: Fit) -> int:
    """The most cubic keys with fewer bytes than the LINEAR fit ``linear`` (:attr:`Fit.bytes`:
    a time and ``3k`` value numbers a cubic key, a time and ``k`` a LINEAR one, values of
    ``linear.value_bytes``). A one-key cubic fit is a constant, which is also offered as
    LINEAR, so at least one key is always worth finding."""
    k, b = linear.values.shape[1], linear.value_bytes
    return max(1, (linear.keys * (4 + b * k) - 1) // (4 + 3 * b * k))
