"""Key reduction: the few keys that densely baked motion came from, within a tolerance.

A track is ``times (n,)`` strictly increasing and ``values (n, k)``: the original motion, to
be matched at each of those sample times. A reduced track keeps a subset of the samples as
keys (always the first and the last; one key only for a constant track), with the key values
equal to the samples, plus, for cubic keys, slopes per time unit. On a segment
``[t_i, t_{i+1}]`` with ``Δ = t_{i+1} - t_i`` and ``u = (t - t_i) / Δ`` a cubic key pair plays
as (glTF CUBICSPLINE, USD Hermite)::

    v(t) = h00(u) v_i + h10(u) Δ b_i + h01(u) v_{i+1} + h11(u) Δ a_{i+1}
    h00 = 2u³ - 3u² + 1,  h10 = u³ - 2u² + u,  h01 = -2u³ + 3u²,  h11 = u³ - u²

with ``b_i`` the out-slope of key ``i`` and ``a_{i+1}`` the in-slope of key ``i + 1``.

**Player precision.** Every result is checked the way a player sees it: key times, values and
slopes rounded to ``stored_as`` (float32 for glTF), then evaluated in float64; rotations are
then normalised. ``Fit.max_error`` is that check's worst deviation over all samples, and
every fit function adds keys until it is within the tolerance (or raises
:class:`ToleranceError` when even keeping every candidate cannot get there).

**Metrics.** ``"distance"``: ``|played - original|`` (Euclidean, over the ``k`` components).
``"angle"``: ``values`` are quaternions ``(x, y, z, w)``; each sample is first put in its
predecessor's hemisphere (:func:`align_hemispheres`, and the fitted values are these aligned
ones), the curve is fitted component-wise, and the error is the rotation angle in radians
between the normalised played quaternion and the original, :func:`rotation_angle`.

Every function has a ``*_many`` form over a list of tracks: the work is then batched over
many tracks at once (numpy over the concatenated samples, Python loops only over search
steps or refinement rounds), which is what makes many short tracks fast. The batches are
blocks of whole tracks of about :data:`BLOCK_SAMPLES` samples: tracks never interact, so
this gives the same fits as one batch, with bounded memory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._lazy import module
from ._checks import as_keys
from .curve import (
    CONTINUITY,
    DEFAULT_CONTINUITY,
    DEFAULT_ENDS,
    DEFAULT_RULE,
    hermite_slopes,
)
from .ends import ENDS
from .interpolation import CUBIC, LINEAR, STEP
from .playback import (
    as_stored,
    hermite_basis,
    hermite_rows,
    norm,
    rotation_angle_of_units,
    slerp,
    unit,
)
from .rules import RULES

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, DTypeLike, NDArray

    Array = NDArray[np.float64]
    Index = NDArray[np.intp]
    Mask = NDArray[np.bool_]
    #: what a batch method returns: the batch it ended on, the ids of its tracks in the
    #: batch it was given, and per sample/key of the former is_key, in/out slopes, error
    Refined = tuple["_Tracks", Index, Mask, Array, Array, Array]
    Method = Callable[["_Tracks", Index | None], Refined]

METRICS = ("distance", "angle")

#: The greedy search of :func:`fit_hermite` asks each one-segment fit (both end slopes free)
#: to stay within this share of the tolerance: the global fit with one slope per key is
#: tighter than the independent segments, and the margin saves most of the keys that the
#: refinement would otherwise insert (measured in ``benchmarks/reduce_core.py``).
REACH_SHARE = 0.7

#: Relative weight of the pull of each slope towards the samples' finite-difference slope in
#: the least-squares fit. It only decides slopes the samples leave free (a key whose
#: neighbouring samples are all keys) and shifts the others by about this fraction.
_PRIOR_WEIGHT = 1e-9

#: Samples per block of tracks fitted together (whole tracks; see :func:`_run`). Large enough
#: that the Python steps of a search round are shared by many tracks, small enough that a
#: block's float64 temporaries (a few MB each) stay in cache and are reused by the
#: allocator instead of being paged in afresh (measured in ``benchmarks/reduce_core.py``).
BLOCK_SAMPLES = 1 << 18


def _choose(kind: str, name: object, choices: Iterable[str]) -> str:
    """``name`` if it is one of ``choices``, else a ValueError naming ``kind`` and the choices
    (the fixed choices of this module; registries check their own with ``Registry.choose``)."""
    names = sorted(choices)
    if not isinstance(name, str) or name not in names:
        raise ValueError(f"unknown `{kind}` {name!r}; choose one of: {', '.join(names)}")
    return name


class ToleranceError(ValueError):
    """The tolerance cannot be met at player precision, even keeping every candidate."""


@dataclass(frozen=True, eq=False)
class Fit:
    """A reduced track.

    Attributes:
        indices: ``(m,)`` the kept sample indices, increasing (``[0]`` for a constant track,
            else starting with 0 and ending with ``n - 1``).
        times: ``(m,)`` their sample times.
        values: ``(m, k)`` their sample values (for ``metric="angle"`` the hemisphere-aligned
            quaternions of :func:`align_hemispheres`).
        in_slopes, out_slopes: ``(m, k)`` slopes per time unit for ``CUBICSPLINE``, else
            ``None``. :func:`fit_hermite` gives ``in_slopes == out_slopes``.
        interpolation: ``"CUBICSPLINE"``, ``"LINEAR"`` or ``"STEP"`` (``retime.track``).
        max_error: the largest deviation from the original samples as the player evaluates
            the keys (see the module docstring), in the metric's unit.
    """

    indices: Index
    times: Array
    values: Array
    in_slopes: Array | None
    out_slopes: Array | None
    interpolation: str
    max_error: float

    @property
    def keys(self) -> int:
        """Number of keys."""
        return int(self.times.shape[0])

    @property
    def payload_floats(self) -> int:
        """Float32 numbers glTF stores: per key one time and ``k`` (``3k`` cubic) values."""
        per_key = self.values.shape[1] * (3 if self.interpolation == CUBIC else 1)
        return self.keys * (1 + per_key)

    @property
    def bytes(self) -> int:
        """Bytes of the sampler's input and output accessors in glTF: ``4 * payload_floats``."""
        return 4 * self.payload_floats


# ----------------------------------------------------------------------------- public helpers


def align_hemispheres(quaternions: ArrayLike) -> Array:
    """Flip the sign of quaternions so each is in its predecessor's hemisphere.

    ``q'_0 = q_0``, ``q'_i = s_i q_i`` with ``s_i = s_{i-1} sign(q_i · q_{i-1})`` (a zero dot
    product counts as positive), so ``q'_i · q'_{i-1} >= 0``: the same rotations, and a
    component-wise curve through them does not swing through the opposite hemisphere.
    ``quaternions`` is ``(n, 4)``; returns a float64 copy.
    """
    q = np.array(quaternions, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"`quaternions` must have shape (n, 4), got {q.shape}")
    if q.shape[0] > 1:
        flips = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
        odd = np.cumsum(flips) % 2 == 1
        q[1:][odd] *= -1.0
    return q


def rotation_angle(a: ArrayLike, b: ArrayLike) -> Array:
    """Rotation angle in radians between quaternions ``a`` and ``b`` ``(..., 4)``.

    Both are normalised; then ``θ = 4 atan2(min(|a-b|, |a+b|), max(|a-b|, |a+b|))``. For unit
    4-vectors ``atan2(|a-b|, |a+b|)`` is half the angle ``φ`` between them, and the rotation
    angle is ``2φ = 2 arccos|a·b|`` (the min/max picks the nearer of ``±b``, the same
    rotation). Unlike ``arccos`` of a dot product this is accurate near 0: two equal
    quaternions read exactly 0.
    """
    p = unit(np.asarray(a, dtype=np.float64))
    q = unit(np.asarray(b, dtype=np.float64))
    return rotation_angle_of_units(p, q)


# ------------------------------------------------------------------------------ the fitters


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
    return fit_hermite_many(
        [(times, values)],
        tolerance,
        metric=metric,
        candidates=[candidates],
        stored_as=stored_as,
    )[0]


def fit_hermite_many(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    *,
    metric: str = "distance",
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
) -> list[Fit]:
    """:func:`fit_hermite` of every ``(times, values)`` in ``tracks``, batched."""
    return _all(_run(tracks, tolerance, metric, candidates, stored_as, _hermite_batch, CUBIC))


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
    return fit_rule_many(
        [(times, values)],
        tolerance,
        rule=rule,
        ends=ends,
        continuity=continuity,
        metric=metric,
        candidates=[candidates],
        stored_as=stored_as,
    )[0]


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

    def batch(tr: _Tracks, budget: Index | None) -> Refined:
        return _rule_batch(tr, budget, rule, ends, continuity)

    return _all(_run(tracks, tolerance, metric, candidates, stored_as, batch, CUBIC))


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
    return fit_linear_many(
        [(times, values)],
        tolerance,
        metric=metric,
        candidates=[candidates],
        stored_as=stored_as,
    )[0]


def fit_linear_many(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    *,
    metric: str = "distance",
    candidates: Sequence[ArrayLike | None] | None = None,
    stored_as: DTypeLike = "float32",
) -> list[Fit]:
    """:func:`fit_linear` of every ``(times, values)`` in ``tracks``, batched."""
    return _all(_run(tracks, tolerance, metric, candidates, stored_as, _linear_batch, LINEAR))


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
    _choose("metric", metric, METRICS)
    dtype = _float_dtype(stored_as)
    t, v = _one_track(times, values, "values")
    if metric == "angle":
        _check_quaternions(v)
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
) -> Fit:
    """The representation with the fewest glTF bytes (:attr:`Fit.bytes`) within tolerance.

    ``interpolation_of_input`` says what the input may become: ``STEP`` only STEP
    (:func:`collapse_step`); ``LINEAR`` and ``CUBICSPLINE`` either LINEAR (:func:`fit_linear`)
    or cubic: :func:`fit_hermite` for ``tangents="fit"``, else :func:`fit_rule` with
    ``rule=tangents`` (and ``ends``, ``continuity``). A one-key cubic result (a constant) is
    offered as LINEAR too. On a tie the LINEAR fit wins. Raises :class:`ToleranceError` if
    no representation meets the tolerance.
    """
    return best_fit_many(
        [(times, values)],
        tolerance,
        metric=metric,
        interpolation_of_input=interpolation_of_input,
        tangents=tangents,
        ends=ends,
        continuity=continuity,
        candidates=[candidates],
        stored_as=stored_as,
    )[0]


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
) -> list[Fit]:
    """:func:`best_fit` of every ``(times, values)`` in ``tracks`` (all of one interpolation).

    A track that no representation fits raises :class:`ToleranceError` for the whole call;
    the batches are all-or-nothing, so callers who want a per-track fallback call
    :func:`best_fit` per track on that error.

    The LINEAR fit comes first: a cubic fit is only worth finding with fewer bytes than it
    (:func:`_cubic_budget`), and the cubic search stops on a track as soon as its keys reach
    that count (keys are only ever added), so the result is the same as fitting both in full.
    """
    _choose("interpolation_of_input", interpolation_of_input, (STEP, LINEAR, CUBIC))
    if tangents != "fit":
        _choose("tangents", tangents, ["fit", *RULES])
    if interpolation_of_input == STEP:
        if candidates is not None and any(c is not None for c in candidates):
            raise ValueError("`candidates` does not apply to a STEP input")
        return [collapse_step(t, v, metric=metric, stored_as=stored_as) for t, v in tracks]
    problem: ToleranceError | None = None
    try:
        linear: list[Fit] | None = fit_linear_many(
            tracks, tolerance, metric=metric, candidates=candidates, stored_as=stored_as
        )
    except ToleranceError as error:
        linear, problem = None, error
    budget = None if linear is None else [_cubic_budget(f) for f in linear]
    if tangents == "fit":
        method: Method = _hermite_batch
    else:
        ENDS.choose(ends)
        CONTINUITY.choose(continuity)

        def method(tr: _Tracks, limit: Index | None) -> Refined:
            return _rule_batch(tr, limit, tangents, ends, continuity)

    try:
        cubic: list[Fit | None] | None = _run(
            tracks, tolerance, metric, candidates, stored_as, method, CUBIC, budget
        )
    except ToleranceError as error:
        cubic, problem = None, error
    if linear is None and cubic is None:
        assert problem is not None
        raise problem
    best: list[Fit] = []
    for i in range(len(tracks)):
        choices = [f for f in (linear and linear[i], cubic and cubic[i]) if f is not None]
        for fit in list(choices):
            if fit.interpolation == CUBIC and fit.keys == 1:
                choices.append(_with_error(fit, fit.max_error, LINEAR))
        # min keeps the first of equal sizes: LINEAR comes first
        best.append(min(choices, key=lambda f: f.bytes))
    return best


def _cubic_budget(linear: Fit) -> int:
    """The most cubic keys with fewer bytes than the LINEAR fit ``linear`` (:attr:`Fit.bytes`:
    ``1 + 3k`` floats a cubic key, ``1 + k`` a LINEAR one). A one-key cubic fit is a constant,
    which is also offered as LINEAR, so at least one key is always worth finding."""
    k = linear.values.shape[1]
    return max(1, (linear.keys * (1 + k) - 1) // (1 + 3 * k))


def player_error(
    times: ArrayLike,
    values: ArrayLike,
    fit: Fit,
    *,
    metric: str = "distance",
    stored_as: DTypeLike = "float32",
) -> Array:
    """Deviation ``(n,)`` of ``fit`` as a player plays it from the samples ``(times, values)``.

    The keys' times, values and slopes are rounded to ``stored_as`` and evaluated in float64
    at ``times``: STEP holds the key at or before ``t``; LINEAR interpolates (slerp for
    ``angle``); CUBICSPLINE is the Hermite formula of the module docstring; outside the keys
    the end key is held, and one key is a constant. ``distance``: ``|played - value|``;
    ``angle``: :func:`rotation_angle` of the normalised played quaternion and the value.
    """
    _choose("metric", metric, METRICS)
    dtype = _float_dtype(stored_as)
    t, v = _one_track(times, values, "values")
    if v.shape[1] != fit.values.shape[1]:
        raise ValueError(
            f"`values` has {v.shape[1]} components but `fit` has {fit.values.shape[1]}"
        )
    if metric == "angle":
        _check_quaternions(v)
    tk = _round(fit.times, dtype, "fit.times")
    vk = _round(fit.values, dtype, "fit.values")
    if fit.keys == 1:
        played = np.broadcast_to(vk[0], v.shape)
    elif fit.interpolation == STEP:
        played = vk[np.clip(np.searchsorted(tk, t, side="right") - 1, 0, fit.keys - 1)]
    else:
        j = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, fit.keys - 2)
        dt = tk[j + 1] - tk[j]
        u = np.clip((t - tk[j]) / dt, 0.0, 1.0)
        if fit.interpolation == LINEAR:
            played = _interpolate_linear(vk[j], vk[j + 1], u, metric)
        elif fit.interpolation == CUBIC:
            if fit.in_slopes is None or fit.out_slopes is None:
                raise ValueError("`fit` is CUBICSPLINE but has no slopes")
            a = _round(fit.in_slopes, dtype, "fit.in_slopes")
            b = _round(fit.out_slopes, dtype, "fit.out_slopes")
            played = hermite_rows(vk[j], vk[j + 1], b[j], a[j + 1], u, dt)
        else:
            raise ValueError(f"`fit.interpolation` {fit.interpolation!r} is not known")
    return _error(played, _reference(v, metric), metric)


# --------------------------------------------------------------------------- the batch model


@dataclass
class _Tracks:
    """Many tracks of ``k`` components, concatenated (one sample per row).

    ``ref`` is what errors are measured against (``v`` normalised for ``angle``); ``tr``,
    ``vr`` are ``t``, ``v`` rounded to the storage type.
    """

    t: Array
    v: Array
    ref: Array
    tr: Array
    vr: Array
    vc: Array  # (k, N): v component-major, for 1-D work
    vrc: Array  # (k, N): vr component-major
    first: Index
    last: Index
    track: Index
    cand: Mask
    tol: float
    metric: str
    dtype: np.dtype[Any]

    def rounded(self, x: Array, name: str) -> Array:
        return _round(x, self.dtype, name)


def _run(
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    tolerance: float,
    metric: str,
    candidates: Sequence[ArrayLike | None] | None,
    stored_as: DTypeLike,
    method: Method,
    interpolation: str,
    budget: Sequence[int | None] | None = None,
) -> list[Fit | None]:
    """Validate, batch by component count and in blocks, fit with ``method``, split into Fits.

    ``method(tr, budget)`` returns ``(tr', ids, is_key, in_slopes, out_slopes, error)``: the
    fits of the tracks ``ids`` (of ``tr``) that it kept, on their batch ``tr'``
    (:func:`_refine`). ``budget`` is per track the most keys worth finding (``None``: no
    limit); a track whose fit provably needs more is given ``None`` instead of a Fit (a
    constant track is always fitted: one key is never more).

    The tracks of a component count are fitted in blocks of about :data:`BLOCK_SAMPLES`
    samples. Tracks do not interact in any step, so the blocks give the same fits as one
    batch; the block bounds the float64 temporaries (memory) and keeps them in cache.
    """
    _choose("metric", metric, METRICS)
    tol = _tolerance(tolerance)
    dtype = _float_dtype(stored_as)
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
        t, v = _one_track(times, values, "values")
        if metric == "angle":
            _check_quaternions(v)
            v = align_hemispheres(v)
        prepared.append((t, v, _candidate_mask(cands[i], t.shape[0])))
    fits: list[Fit | None] = [None] * len(tracks)
    groups: dict[int, list[int]] = {}
    for i, (_, v, _) in enumerate(prepared):
        if v.shape[0] == 1:
            t = prepared[i][0]
            fit = _with_error(Fit(np.zeros(1, np.intp), t, v, *_one_key(v)), 0.0, interpolation)
            error = player_error(t, v, fit, metric=metric, stored_as=dtype)
            fits[i] = _with_error(fit, float(error.max()))
        else:
            groups.setdefault(v.shape[1], []).append(i)
    for group in groups.values():
        for members in _blocks(group, [prepared[i][0].shape[0] for i in group]):
            tr = _concatenate([prepared[i] for i in members], tol, metric, dtype)
            constant, constant_error = _constant_tracks(tr, interpolation)
            for b in np.flatnonzero(constant):
                i = members[b]
                t, v, _ = prepared[i]
                fit = Fit(np.zeros(1, np.intp), t[:1], v[:1], *_one_key(v[:1]))
                fits[i] = _with_error(fit, float(constant_error[b]), interpolation)
            rest = [members[b] for b in np.flatnonzero(~constant)]
            if not rest:
                continue
            if len(rest) < len(members):
                tr = _concatenate([prepared[i] for i in rest], tol, metric, dtype)
            limit = None
            if any(limits[i] is not None for i in rest):
                big = np.iinfo(np.intp).max
                limit = np.array([big if limits[i] is None else limits[i] for i in rest])
            tr, ids, is_key, in_s, out_s, error = method(tr, limit)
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


def _all(fits: list[Fit | None]) -> list[Fit]:
    """The fits of a :func:`_run` without a budget (which fits every track)."""
    assert all(f is not None for f in fits)
    return [f for f in fits if f is not None]


def _blocks(members: list[int], lengths: list[int]) -> list[list[int]]:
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


def _one_key(v: Array) -> tuple[Array | None, Array | None, str, float]:
    """The remaining Fit fields of a one-key cubic track: zero slopes."""
    return np.zeros_like(v[:1]), np.zeros_like(v[:1]), CUBIC, 0.0


def _with_error(fit: Fit, error: float, interpolation: str | None = None) -> Fit:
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
    )


def _concatenate(
    parts: Sequence[tuple[Array, Array, Mask]], tol: float, metric: str, dtype: np.dtype[Any]
) -> _Tracks:
    lengths = np.array([p[0].shape[0] for p in parts], dtype=np.intp)
    last = np.cumsum(lengths) - 1
    first = last - lengths + 1
    t = np.concatenate([p[0] for p in parts])
    v = np.concatenate([p[1] for p in parts])
    cand = np.concatenate([p[2] for p in parts])
    vr = _round(v, dtype, "values")
    return _Tracks(
        t=t,
        v=v,
        ref=_reference(v, metric),
        tr=_round(t, dtype, "times"),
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
    )


def _constant_tracks(tr: _Tracks, interpolation: str) -> tuple[Mask, Array]:
    """Which tracks are one key, and that key's player error.

    Cubic: within the tolerance of the first sample at player precision. LINEAR and STEP:
    every sample exactly equal to the first.
    """
    if tr.metric == "distance":
        # 1-D per component (the arithmetic of _error) and, for LINEAR and STEP, the error
        # only of the tracks that are constant
        if interpolation == CUBIC:
            rows = np.arange(tr.t.shape[0])
        else:
            same = np.ones(tr.t.shape[0], dtype=bool)
            for vc in tr.vc:
                same &= vc == vc.take(tr.first).take(tr.track)
            constant = np.logical_and.reduceat(same, tr.first)
            rows = np.flatnonzero(constant[tr.track])
        track = tr.track.take(rows)
        total = np.zeros(rows.shape)
        for vrc, vc in zip(tr.vrc, tr.vc, strict=True):
            d = vrc.take(tr.first).take(track)
            d -= vc.take(rows)
            d *= d
            total += d
        error = np.sqrt(total, out=total)
        if interpolation == CUBIC:
            worst = np.maximum.reduceat(error, tr.first)
            return worst <= tr.tol, worst
        worst = np.zeros(tr.first.shape)
        if rows.size:
            lengths = (tr.last - tr.first + 1)[constant]
            worst[constant] = np.maximum.reduceat(error, np.cumsum(lengths) - lengths)
        return constant, worst
    played = tr.vr[tr.first[tr.track]]
    error = _error(played, tr.ref, tr.metric)
    worst = np.maximum.reduceat(error, tr.first)
    if interpolation == CUBIC:
        return worst <= tr.tol, worst
    same = (tr.v == tr.v[tr.first[tr.track]]).all(axis=1)
    return np.logical_and.reduceat(same, tr.first), worst


# ------------------------------------------------------------------------- input validation


def _tolerance(tolerance: float) -> float:
    try:
        tol = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"`tolerance` must be a number, got {tolerance!r}") from None
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"`tolerance` must be finite and >= 0, got {tolerance!r}")
    return tol


def _float_dtype(stored_as: DTypeLike) -> np.dtype[Any]:
    try:
        dtype = np.dtype(stored_as)
    except TypeError:
        raise ValueError(f"`stored_as` must be a numpy float type, got {stored_as!r}") from None
    if dtype.kind != "f":
        raise ValueError(f"`stored_as` must be a numpy float type, got {stored_as!r}")
    return dtype


def _one_track(times: ArrayLike, values: ArrayLike, name: str) -> tuple[Array, Array]:
    t, v = as_keys(times, values, min_keys=1, name=name)
    if t.ndim != 1:
        raise ValueError(f"`times` must be 1-D (one track), got shape {t.shape}")
    if v.shape[1] < 1:
        raise ValueError(f"`{name}` must have at least one component")
    return t, v


def _check_quaternions(v: Array) -> None:
    if v.shape[1] != 4:
        raise ValueError(
            f'`values` must be quaternions (x, y, z, w) for metric="angle", got '
            f"{v.shape[1]} components"
        )
    if not (np.einsum("ij,ij->i", v, v) > 0).all():
        raise ValueError("`values` has a zero quaternion")


def _candidate_mask(candidates: ArrayLike | None, n: int) -> Mask:
    """``candidates`` (mask or indices) as a mask with the first and last sample set."""
    if candidates is None:
        return np.ones(n, dtype=bool)
    c = np.asarray(candidates)
    if c.dtype == bool:
        if c.shape != (n,):
            raise ValueError(f"`candidates` as a mask must have shape ({n},), got {c.shape}")
        mask = c.copy()
    else:
        if c.ndim != 1 or (c.size and c.dtype.kind not in "iu"):
            raise ValueError("`candidates` must be a boolean mask or a 1-D array of indices")
        if c.size and (c.min() < 0 or c.max() >= n):
            raise ValueError(f"`candidates` indices must be in 0..{n - 1}")
        mask = np.zeros(n, dtype=bool)
        mask[c.astype(np.intp)] = True
    mask[0] = mask[-1] = True
    return mask


def _round(x: Array, dtype: np.dtype[Any], name: str) -> Array:
    """``x`` as the file stores it (``dtype``), back in float64."""
    r = as_stored(x, dtype)
    if not np.isfinite(r).all():
        raise ToleranceError(f"`{name}` does not fit in {dtype.name}")
    return r


# ----------------------------------------------------------------------------- evaluation


def _reference(v: Array, metric: str) -> Array:
    return unit(v) if metric == "angle" else v


def _error(played: Array, ref: Array, metric: str) -> Array:
    """Per-sample error of ``played`` against ``ref`` (already unit for ``angle``)."""
    if metric == "angle":
        return rotation_angle_of_units(unit(played), ref)
    return norm(played - ref)


def _interpolate_linear(q0: Array, q1: Array, u: Array, metric: str) -> Array:
    """Straight interpolation, or glTF slerp (shorter way) for ``angle``."""
    if metric != "angle":
        return q0 + u[:, None] * (q1 - q0)
    return slerp(unit(q0), unit(q1), u)


@dataclass
class _Keys:
    """Key bookkeeping of a key mask over concatenated tracks."""

    is_key: Mask  # (N,)
    idx: Index  # (K,) sample index of each key
    num: Index  # (N,) number of the key at or before each sample
    first: Index  # (B,) key number of each track's first key
    last: Index  # (B,) and of its last

    @classmethod
    def of(cls, tr: _Tracks, is_key: Mask) -> _Keys:
        num = np.cumsum(is_key) - 1
        return cls(is_key.copy(), np.flatnonzero(is_key), num, num[tr.first], num[tr.last])


def _play(tr: _Tracks, keys: _Keys, in_s: Array | None, out_s: Array | None, linear: bool) -> Array:
    """Error at every sample of the keys as the player evaluates them (``(N,)``).

    Each sample is looked up among the rounded key times of its track, as a player does: the
    rounding can move a sample that sits on a key into the neighbouring segment.
    """
    tk = tr.tr[keys.idx]
    gap = np.diff(tk)
    inside = np.ones(gap.shape, dtype=bool)
    inside[keys.last[:-1]] = False  # from a track's last key to the next track's first
    if not (gap[inside] > 0).all():
        raise ToleranceError(f"two kept key times are equal once stored as {tr.dtype.name}")
    vk = tr.vr[keys.idx]
    kf, kl = keys.first[tr.track], keys.last[tr.track]
    j = np.minimum(keys.num, kl - 1)
    j = np.where((tr.t < tk[j]) & (j > kf), j - 1, j)
    j = np.where((tr.t >= tk[j + 1]) & (j + 1 < kl), j + 1, j)
    dt = tk[j + 1] - tk[j]
    u = np.clip((tr.t - tk[j]) / dt, 0.0, 1.0)
    if not linear:
        assert in_s is not None and out_s is not None
        a = tr.rounded(in_s, "in_slopes")
        b = tr.rounded(out_s, "out_slopes")
    if tr.metric == "distance":
        # one component at a time on 1-D arrays: the same arithmetic as the (N, k) form
        # below, without its (N, k) gathers and temporaries
        if not linear:
            basis = hermite_basis(u)
            c0, c1 = basis[2] * dt, basis[3] * dt
        total = np.zeros(u.shape)
        for c in range(tr.vrc.shape[0]):
            kc = tr.vrc[c].take(keys.idx)
            p0, p1 = kc.take(j), kc.take(j + 1)
            if linear:
                p1 -= p0
                p1 *= u
                p1 += p0
                p1 -= tr.vc[c]
            else:
                p1 *= basis[1]
                p1 += basis[0] * p0
                p1 += c0 * b[:, c].take(j)
                p1 += c1 * a[:, c].take(j + 1)
                p1 -= tr.vc[c]
            p1 *= p1
            total += p1
        return np.sqrt(total, out=total)
    if linear:
        played = _interpolate_linear(vk[j], vk[j + 1], u, tr.metric)
    else:
        played = hermite_rows(vk[j], vk[j + 1], b[j], a[j + 1], u, dt)
    return _error(played, tr.ref, tr.metric)


# --------------------------------------------------------------------------- greedy search


def _windows(a: Index, b: Index) -> tuple[Index, Index, Index]:
    """Samples of the windows ``a[w]..b[w]`` (inclusive), concatenated.

    Returns ``(sample, owner, start)``: the sample indices, the window of each, and where
    each window starts in the concatenation (for ``reduceat``).
    """
    lengths = b - a + 1
    start = np.cumsum(lengths) - lengths
    owner = np.repeat(np.arange(a.size), lengths)
    sample = np.arange(int(lengths.sum())) + np.repeat(a - start, lengths)
    return sample, owner, start


def _cubic_window_error(tr: _Tracks, a: Index, b: Index) -> Array:
    """Worst error on ``a..b`` of the one cubic segment with both end slopes free (float64).

    With the end values fixed, sample ``s`` is ``h00 v_a + h01 v_b + c0 x0 + c1 x1`` with
    ``c0 = h10 Δ``, ``c1 = h11 Δ``: least squares gives the 2×2 normal equations
    ``[Σc0² Σc0c1; Σc0c1 Σc1²] [x0; x1] = [Σc0 r; Σc1 r]``, ``r = v_s - h00 v_a - h01 v_b``
    (one matrix for every component). A relative ridge of 1e-12 settles windows with fewer
    than two interior samples (which any cubic fits). Computed one component at a time on
    1-D arrays: gathers and reductions of rows are several times slower in numpy.
    """
    s, w, start = _windows(a, b)
    t0 = tr.t[a]
    dt = tr.t[b] - t0
    dtw = dt.take(w)
    u = (tr.t.take(s) - t0.take(w)) / dtw
    _, h01, h10, h11 = hermite_basis(u)
    c0, c1 = h10 * dtw, h11 * dtw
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
        r = y - va.take(w) - h01 * (comp.take(b) - va).take(w)
        q0 = np.add.reduceat(c0 * r, start)
        q1 = np.add.reduceat(c1 * r, start)
        x0 = (s11 * q0 - s01 * q1) * inv
        x1 = (s00 * q1 - s01 * q0) * inv
        r -= c0 * x0.take(w)
        r -= c1 * x1.take(w)
        if angle:
            played.append(y - r)
        else:
            total += r * r
    error = _error(np.stack(played, axis=1), tr.ref[s], "angle") if angle else np.sqrt(total)
    return np.maximum.reduceat(error, start)


def _linear_window_error(tr: _Tracks, a: Index, b: Index) -> Array:
    """Worst player-precision error on ``a..b`` of the straight (or slerp) segment a-b."""
    s, w, start = _windows(a, b)
    ta = tr.tr.take(a)
    u = tr.t.take(s)
    u -= ta.take(w)
    u /= (tr.tr.take(b) - ta).take(w)
    np.clip(u, 0.0, 1.0, out=u)
    if tr.metric != "distance":
        played = _interpolate_linear(tr.vr[a][w], tr.vr[b][w], u, tr.metric)
        return np.maximum.reduceat(_error(played, tr.ref[s], tr.metric), start)
    # the arithmetic of _interpolate_linear and _error, one component at a time in 1-D
    total = np.zeros(u.shape)
    for vrc, vc in zip(tr.vrc, tr.vc, strict=True):
        va = vrc.take(a)
        p = (vrc.take(b) - va).take(w)
        p *= u
        p += va.take(w)
        p -= vc.take(s)
        p *= p
        total += p
    return np.maximum.reduceat(np.sqrt(total, out=total), start)


def _greedy(
    tr: _Tracks,
    window_error: Callable[[_Tracks, Index, Index], Array],
    tol: float,
    free: int,
) -> Mask:
    """Keys by greedy farthest reach over the candidates, every track at once.

    From the current key, the farthest candidate whose window ``window_error`` keeps within
    ``tol`` is the next key: a search per track, in lock step (each round tests one window
    per track). Windows of up to ``free`` candidate steps always pass (a cubic with both end
    slopes free fits two interior samples exactly; a line fits none), so the search starts
    there. Its first test is at the previous reach (motion keeps its character), then it
    gallops up by doubling and bisects between the last window that passed and the first
    that failed.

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
    runs_from: list[Index] = [cfirst, clast]
    runs_to: list[Index] = [cfirst, clast]

    def forward(c: Index) -> Index:
        s = stop[c]
        runs_from.append(c)
        runs_to.append(s)
        return s

    cur = forward(cfirst.copy())
    end = clast.copy()
    live = cur < end
    cur, end = cur[live], end[live]
    guess = np.zeros(cur.shape, dtype=np.intp)
    lo = np.minimum(cur + known, end)
    hi = end + 1  # not known to fail yet
    fresh = np.ones(cur.shape, dtype=bool)
    while cur.size:
        done = (lo >= end) | (hi - lo <= 1)
        if done.any():
            reach = lo[done]
            guess[done] = reach - cur[done]
            cur[done] = forward(reach)
            lo[done] = np.minimum(cur[done] + known, end[done])
            hi[done] = end[done] + 1
            fresh[done] = True
            live = cur < end
            cur, end, guess, lo, hi, fresh = (x[live] for x in (cur, end, guess, lo, hi, fresh))
            continue
        span = np.where(fresh, guess, 2 * (lo - cur))
        gallop = np.minimum(end, np.maximum(lo + 1, cur + span))
        test = np.where(hi > end, gallop, (lo + hi) // 2)
        passed = window_error(tr, cidx[cur], cidx[test]) <= tol
        lo = np.where(passed, test, lo)
        hi = np.where(passed, hi, test)
        fresh[:] = False
    starts = np.concatenate(runs_from)
    stops = np.concatenate(runs_to)
    depth = np.bincount(starts, minlength=m + 1) - np.bincount(stops + 1, minlength=m + 1)
    is_key = np.zeros(tr.t.shape[0], dtype=bool)
    is_key[cidx[np.cumsum(depth[:m]) > 0]] = True
    return is_key


# ------------------------------------------------------------------------------ refinement


def _insert_worst(tr: _Tracks, is_key: Mask, keys: _Keys, error: Array) -> bool:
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


def _refine(
    tr: _Tracks,
    is_key: Mask,
    slopes: Callable[[_Tracks, _Keys], tuple[Array | None, Array | None]],
    linear: bool = False,
    budget: Index | None = None,
) -> Refined:
    """Slopes, player check, insertion; repeated until every sample is within tolerance.

    Terminates: every round adds a key to a track (or raises), and with all candidates kept
    a failing sample raises. Keys are only ever added, so a track with more keys than its
    ``budget`` (before a round) cannot end with fewer: it is dropped from the batch, and from
    the result (see :func:`_run`), which saves the rounds that would have completed it.
    """
    ids = np.arange(tr.first.size)
    while True:
        if budget is not None:
            count = np.cumsum(is_key)
            over = count[tr.last] - count[tr.first] + 1 > budget[ids]
            if over.any():
                tr, is_key = _subset(tr, ~over, is_key)
                ids = ids[~over]
                if ids.size == 0:
                    empty = np.zeros((0, tr.v.shape[1]))
                    return tr, ids, is_key, empty, empty, np.zeros(0)
        keys = _Keys.of(tr, is_key)
        in_s, out_s = slopes(tr, keys)
        error = _play(tr, keys, in_s, out_s, linear)
        if not _insert_worst(tr, is_key, keys, error):
            empty = np.zeros((0, tr.v.shape[1]))
            a = in_s if in_s is not None else empty
            b = out_s if out_s is not None else empty
            return tr, ids, is_key, a, b, error


def _subset(tr: _Tracks, keep: Mask, is_key: Mask) -> tuple[_Tracks, Mask]:
    """The tracks ``keep`` (per track) of ``tr`` as a batch of their own, with their keys."""
    rows = np.flatnonzero(keep[tr.track])
    lengths = (tr.last - tr.first + 1)[keep]
    last = np.cumsum(lengths) - 1
    sub = _Tracks(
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
    )
    return sub, is_key[rows]


def _hermite_batch(tr: _Tracks, budget: Index | None) -> Refined:
    is_key = _greedy(tr, _cubic_window_error, REACH_SHARE * tr.tol, free=3)

    def slopes(tr: _Tracks, keys: _Keys) -> tuple[Array, Array]:
        m = _c1_slopes(tr, keys)
        return m, m

    return _refine(tr, is_key, slopes, budget=budget)


def _linear_batch(tr: _Tracks, budget: Index | None) -> Refined:
    is_key = _greedy(tr, _linear_window_error, tr.tol, free=1)
    return _refine(tr, is_key, lambda tr, keys: (None, None), linear=True, budget=budget)


def _rule_batch(
    tr: _Tracks, budget: Index | None, rule: str, ends: str, continuity: str
) -> Refined:
    is_key = np.zeros(tr.t.shape[0], dtype=bool)
    is_key[tr.first] = is_key[tr.last] = True

    def slopes(tr: _Tracks, keys: _Keys) -> tuple[Array, Array]:
        # hermite_slopes takes tracks of equal length: one call per key count
        tk, vk = tr.t[keys.idx], tr.v[keys.idx]
        in_s, out_s = np.empty_like(vk), np.empty_like(vk)
        count = keys.last - keys.first + 1
        for n in np.unique(count):
            rows = keys.first[count == n][:, None] + np.arange(n)
            a, b = hermite_slopes(tk[rows], vk[rows], rule=rule, ends=ends, continuity=continuity)
            in_s[rows], out_s[rows] = a, b
        return in_s, out_s

    return _refine(tr, is_key, slopes, budget=budget)


# ------------------------------------------------------------------- C¹ least-squares slopes


def _c1_slopes(tr: _Tracks, keys: _Keys) -> Array:
    """One slope per key minimising the squared error over all samples (float64).

    Sample ``s`` in segment ``j`` (keys ``j``, ``j+1``) gives the residual
    ``r_s - c0_s m_j - c1_s m_{j+1}`` with ``r_s = v_s - h00 v_j - h01 v_{j+1}``,
    ``c0 = h10 Δ_j``, ``c1 = h11 Δ_j``. The normal equations are tridiagonal::

        A_jj = Σ_{s in j} c0² + Σ_{s in j-1} c1²,   A_j,j+1 = Σ_{s in j} c0 c1
        y_j  = Σ_{s in j} c0 r + Σ_{s in j-1} c1 r

    plus ``λ_j (m_j - g_j)`` with ``g_j`` the samples' central-difference slope at the key and
    ``λ_j = 1e-9 A_jj`` (1 where ``A_jj = 0``), which keeps the matrix positive definite and
    only decides slopes no sample constrains. Tracks do not couple (no sample lies between
    a track's last key and the next track's first), so one system serves all tracks.
    """
    k = tr.v.shape[1]
    n_keys = keys.idx.size
    s = np.flatnonzero(~keys.is_key)
    j = keys.num[s]
    ia, ib = keys.idx[j], keys.idx[j + 1]
    dt = tr.t[ib] - tr.t[ia]
    u = (tr.t[s] - tr.t[ia]) / dt
    h00, h01, h10, h11 = hermite_basis(u)
    c0, c1 = h10 * dt, h11 * dt
    diag = np.bincount(j, c0 * c0, n_keys) + np.bincount(j + 1, c1 * c1, n_keys)
    off = np.bincount(j, c0 * c1, n_keys)[:-1]
    rhs = np.empty((n_keys, k))
    j1 = j + 1
    for c in range(k):  # 1-D per component: no (N, k) gathers
        vc = tr.vc[c]
        r = vc.take(s)
        r -= h00 * vc.take(ia)
        r -= h01 * vc.take(ib)
        rhs[:, c] = np.bincount(j, c0 * r, n_keys)
        r *= c1
        rhs[:, c] += np.bincount(j1, r, n_keys)
    g = keys.idx
    lo = np.maximum(g - 1, tr.first[tr.track[g]])
    hi = np.minimum(g + 1, tr.last[tr.track[g]])
    prior = (tr.v[hi] - tr.v[lo]) / (tr.t[hi] - tr.t[lo])[:, None]
    weight = np.where(diag > 0, _PRIOR_WEIGHT * diag, 1.0)
    return solve_tridiagonal(diag + weight, off, rhs + weight[:, None] * prior)


def solve_tridiagonal(diag: Array, off: Array, rhs: Array) -> Array:
    """Solve the symmetric positive definite tridiagonal system ``A x = rhs``.

    ``A`` has ``diag`` ``(n,)`` on its diagonal and ``off`` ``(n-1,)`` beside it; ``rhs`` is
    ``(n, k)``. Cyclic reduction: each level eliminates the odd rows from the even ones,

        b'_i = b_i - a_i c_{i-1} / b_{i-1} - c_i a_{i+1} / b_{i+1}

    (``a``, ``c`` the sub- and super-diagonal), halving the system; then the odd unknowns
    follow from ``x_i = (d_i - a_i x_{i-1} - c_i x_{i+1}) / b_i``. That is Gaussian
    elimination in odd-even order, stable without pivoting for a positive definite matrix,
    and vectorised: ``log2 n`` numpy levels instead of a loop over ``n`` rows.
    """
    n = diag.shape[0]
    a = np.concatenate([[0.0], off])
    b = diag.astype(np.float64, copy=True)
    c = np.concatenate([off, [0.0]])
    d = np.array(rhs, dtype=np.float64, copy=True)
    levels = []
    while n > 1:
        ne, no = (n + 1) // 2, n // 2
        alpha = np.zeros(ne)
        gamma = np.zeros(ne)
        alpha[1:] = -a[2::2] / b[1::2][: ne - 1]
        gamma[:no] = -c[0::2][:no] / b[1::2]
        nb = b[0::2].copy()
        nb[1:] += alpha[1:] * c[1::2][: ne - 1]
        nb[:no] += gamma[:no] * a[1::2]
        na = np.zeros(ne)
        na[1:] = alpha[1:] * a[1::2][: ne - 1]
        nc = np.zeros(ne)
        nc[:no] = gamma[:no] * c[1::2]
        nd = d[0::2].copy()
        nd[1:] += alpha[1:, None] * d[1::2][: ne - 1]
        nd[:no] += gamma[:no, None] * d[1::2]
        levels.append((a, b, c, d))
        a, b, c, d, n = na, nb, nc, nd, ne
    x = d / b[:, None]
    for a, b, c, d in reversed(levels):
        n = b.shape[0]
        full = np.empty((n, d.shape[1]))
        full[0::2] = x
        odd = d[1::2] - a[1::2, None] * x[: n // 2]
        nxt = x[1 : n // 2 + 1]
        odd[: nxt.shape[0]] -= c[1::2][: nxt.shape[0], None] * nxt
        full[1::2] = odd / b[1::2, None]
        x = full
    return x
