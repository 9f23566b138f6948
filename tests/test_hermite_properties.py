"""Property-based tests of retime.hermite over random tracks (hypothesis).

Formulas are written out here independently of the module, from the project's statement of
Chen & Li (2016) (docs/method.md): eq. 4-7 (tangent rules), eq. 8 (the Hermite segment) and the
glTF CUBICSPLINE formula.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from retime.hermite import (
    CONTINUITY,
    ENDS,
    RULES,
    blend_weights,
    evaluate,
    hermite_slopes,
    slopes,
    tangents,
)

SETTINGS = settings(
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

RULE_NAMES = sorted(RULES)
END_NAMES = sorted(ENDS)
CONTINUITY_NAMES = sorted(CONTINUITY)

# ---------------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------------


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def tracks(draw, *, batch: int | None = None, kinds=("floats", "grid", "held"), min_n: int = 2):
    """``(times, values)``: n in min_n..40 keys, k in 1..4 components.

    Times: a start in [-1e3, 1e3] plus cumulative positive gaps in [1e-3, 1e3].
    Values, by kind: ``floats`` any finite float in [-1e4, 1e4]; ``grid`` multiples of 1e-3 in
    [-1e4, 1e4] (chords are 0 or >= ~1e-3, so translating keeps them accurate); ``held``
    integers in -3..3, so many keys repeat a neighbour.
    """
    n = draw(st.integers(min_n, 40))
    k = draw(st.integers(1, 4))
    lead = () if batch is None else (batch,)
    gaps = draw(hnp.arrays(np.float64, (*lead, n - 1), elements=_floats(1e-3, 1e3)))
    start = draw(_floats(-1e3, 1e3))
    zero = np.zeros((*lead, 1))
    times = start + np.concatenate([zero, np.cumsum(gaps, axis=-1)], axis=-1)
    kind = draw(st.sampled_from(kinds))
    shape = (*lead, n, k)
    if kind == "floats":
        # |v| < 1e-9 is flushed to 0: far tinier chords underflow when squared (see the
        # xfail test_held_key_with_tiny_chord in test_hermite.py).
        tiny_to_zero = _floats(-1e4, 1e4).map(lambda x: 0.0 if abs(x) < 1e-9 else x)
        values = draw(hnp.arrays(np.float64, shape, elements=tiny_to_zero))
    elif kind == "grid":
        ints = draw(hnp.arrays(np.int64, shape, elements=st.integers(-(10**7), 10**7)))
        values = ints / 1000.0
    else:
        ints = draw(hnp.arrays(np.int64, shape, elements=st.integers(-3, 3)))
        values = ints.astype(np.float64)
    assert (np.diff(times, axis=-1) > 0).all()
    return times, values


def _scale(values: np.ndarray) -> float:
    """A value scale for tolerances: the largest magnitude of the track, at least 1."""
    return float(np.max(np.abs(values), initial=0.0)) + 1.0


def _rate_scale(times, values, in_s, out_s) -> float:
    """A slope scale for tolerances: the largest slope or chord rate |d_i| / Δ_i, at least 1e-9."""
    rates = np.abs(np.diff(values, axis=0)) / np.diff(times)[:, None]
    return float(max(np.max(np.abs(in_s)), np.max(np.abs(out_s)), np.max(rates))) + 1e-9


U_INTERIOR = np.array([0.05, 0.2, 1 / 3, 0.5, 0.7, 0.95])


def _interior_times(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample times strictly inside each segment: ``(at, seg)`` with shape (n-1, len(U))."""
    dt = np.diff(times)
    at = times[:-1, None] + U_INTERIOR[None, :] * dt[:, None]
    seg = np.broadcast_to(np.arange(times.size - 1)[:, None], at.shape)
    return at, seg


def _eq8(p0, p1, t0, t1, u):
    """Chen & Li eq. 8 (docs/method.md, "Notation"):
    P(u) = h00 P_i + h01 P_{i+1} + h10 T_i + h11 T_{i+1}."""
    u = u[..., None]
    h00 = 2 * u**3 - 3 * u**2 + 1
    h01 = -2 * u**3 + 3 * u**2
    h10 = u**3 - 2 * u**2 + u
    h11 = u**3 - u**2
    return h00 * p0 + h01 * p1 + h10 * t0 + h11 * t1


def _eq8_du(p0, p1, t0, t1, u):
    """d/du of eq. 8."""
    u = u[..., None]
    return (
        (6 * u**2 - 6 * u) * p0
        + (-6 * u**2 + 6 * u) * p1
        + (3 * u**2 - 4 * u + 1) * t0
        + (3 * u**2 - 2 * u) * t1
    )


def _gltf_cubicspline(v0, v1, b0, a1, dt, u):
    """glTF 2.0 CUBICSPLINE: v = h00 v_k + h10 Δ_k b_k + h01 v_{k+1} + h11 Δ_k a_{k+1}."""
    u = u[..., None]
    dt = dt[..., None]
    return (
        (2 * u**3 - 3 * u**2 + 1) * v0
        + (u**3 - 2 * u**2 + u) * dt * b0
        + (-2 * u**3 + 3 * u**2) * v1
        + (u**3 - u**2) * dt * a1
    )


def _norms(d: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum(d * d, axis=-1))


def _expected_tangents(times, values, weight) -> np.ndarray:
    """Eq. 4 at interior keys with ``weight(|d_{i-1}|, |d_i|, Δ_{i-1}, Δ_i)``, zero ends."""
    n = len(times)
    out = np.zeros_like(values)
    for i in range(1, n - 1):
        d_prev = values[i] - values[i - 1]
        d_next = values[i + 1] - values[i]
        w = weight(_norms(d_prev), _norms(d_next), times[i] - times[i - 1], times[i + 1] - times[i])
        out[i] = w * d_prev + (1 - w) * d_next
    return out


def _centripetal_weight(len_prev, len_next, dt_prev, dt_next):
    # eq. 5: a_i = |d_i| / (|d_i| + |d_{i-1}|); 1/2 when both are zero
    # (docs/method.md, "Degenerate keys").
    total = len_next + len_prev
    return len_next / total if total > 0 else 0.5


def _frame_aware_weight(len_prev, len_next, dt_prev, dt_next):
    # eq. 6: S_i = sqrt(|d_i| Δ_i) / (sqrt(|d_i| Δ_i) + sqrt(|d_{i-1}| Δ_{i-1})).
    ahead, behind = np.sqrt(len_next * dt_next), np.sqrt(len_prev * dt_prev)
    return ahead / (ahead + behind) if ahead + behind > 0 else 0.5


# ---------------------------------------------------------------------------------------------
# The curve passes through the keys; eq. 8 is exactly what gets evaluated
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(
    track=tracks(),
    rule=st.sampled_from(RULE_NAMES),
    ends=st.sampled_from(END_NAMES),
    continuity=st.sampled_from(CONTINUITY_NAMES),
)
def test_curve_passes_through_every_key(track, rule, ends, continuity):
    times, values = track
    in_s, out_s = hermite_slopes(times, values, rule=rule, ends=ends, continuity=continuity)
    value, _ = evaluate(times, values, in_s, out_s, times)
    np.testing.assert_allclose(value, values, rtol=0, atol=1e-12 * _scale(values))


@SETTINGS
@given(track=tracks(), rule=st.sampled_from(RULE_NAMES), ends=st.sampled_from(END_NAMES))
def test_shape_slopes_reproduce_eq8_under_gltf_formula(track, rule, ends):
    times, values = track
    T = tangents(times, values, rule=rule, ends=ends)
    in_s, out_s = slopes(times, T)  # default continuity: "shape"
    at, seg = _interior_times(times)
    dt = np.diff(times)[seg]
    u = (at - times[seg]) / dt  # the u of each sample time, as "evaluate at time t" means
    expected = _eq8(values[seg], values[seg + 1], T[seg], T[seg + 1], u)
    tol = 1e-10 * (_scale(values) + np.max(np.abs(T)))
    # glTF CUBICSPLINE written out here, with b_k = out_slopes[k], a_{k+1} = in_slopes[k+1]
    gltf = _gltf_cubicspline(values[seg], values[seg + 1], out_s[seg], in_s[seg + 1], dt, u)
    np.testing.assert_allclose(gltf, expected, rtol=0, atol=tol)
    # and the module's evaluator, which implements the same glTF formula
    value, deriv = evaluate(times, values, in_s, out_s, at)
    np.testing.assert_allclose(value, expected, rtol=0, atol=tol)
    expected_deriv = _eq8_du(values[seg], values[seg + 1], T[seg], T[seg + 1], u) / dt[..., None]
    deriv_tol = 1e-9 * np.max(np.abs(expected_deriv), initial=1.0) + 1e-12
    np.testing.assert_allclose(deriv, expected_deriv, rtol=0, atol=deriv_tol)


@SETTINGS
@given(track=tracks(), ends=st.sampled_from(END_NAMES))
def test_shape_slopes_are_tangent_over_adjacent_interval(track, ends):
    # docs/method.md, "File conventions": in-slope of key i = T_i / Δ_{i-1},
    # out-slope = T_i / Δ_i; first in and last out are 0.
    times, values = track
    T = tangents(times, values, ends=ends)
    in_s, out_s = hermite_slopes(times, values, ends=ends)
    dt = np.diff(times)[:, None]
    np.testing.assert_allclose(in_s[1:], T[1:] / dt, rtol=1e-15, atol=0)
    np.testing.assert_allclose(out_s[:-1], T[:-1] / dt, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(in_s[0], 0.0)
    np.testing.assert_array_equal(out_s[-1], 0.0)


# ---------------------------------------------------------------------------------------------
# Blend weights: range and invariances
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(track=tracks(), rule=st.sampled_from(RULE_NAMES))
def test_blend_weights_between_zero_and_one(track, rule):
    times, values = track
    w = blend_weights(times, values, rule=rule)
    assert w.shape == (len(times) - 2,)
    assert np.all(np.isfinite(w))
    assert np.all((w >= 0) & (w <= 1))


@SETTINGS
@given(
    track=tracks(),
    rule=st.sampled_from(RULE_NAMES),
    c=_floats(1e-2, 1e2),
    shift=_floats(-1e3, 1e3),
)
def test_blend_weights_invariant_under_time_scaling(track, rule, c, shift):
    times, values = track
    w = blend_weights(times, values, rule=rule)
    np.testing.assert_allclose(blend_weights(c * times, values, rule=rule), w, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        blend_weights(c * times + shift, values, rule=rule), w, rtol=0, atol=1e-6
    )


@SETTINGS
@given(
    track=tracks(kinds=("grid", "held")),
    rule=st.sampled_from(RULE_NAMES),
    a=st.one_of(_floats(-1e2, -1e-2), _floats(1e-2, 1e2)),
    b=st.integers(-(10**4), 10**4).map(float),
)
def test_blend_weights_invariant_under_position_scale_and_translation(track, rule, a, b):
    times, values = track
    w = blend_weights(times, values, rule=rule)
    np.testing.assert_allclose(blend_weights(times, a * values, rule=rule), w, rtol=0, atol=1e-9)
    np.testing.assert_allclose(blend_weights(times, values + b, rule=rule), w, rtol=0, atol=1e-6)
    np.testing.assert_allclose(
        blend_weights(times, a * values + b, rule=rule), w, rtol=0, atol=1e-6
    )


# ---------------------------------------------------------------------------------------------
# Curve shape: how it maps under changes of time and position
# ---------------------------------------------------------------------------------------------


def _curve(times, values, at, **options):
    in_s, out_s = hermite_slopes(times, values, **options)
    return evaluate(times, values, in_s, out_s, at)


@SETTINGS
@given(
    track=tracks(),
    rule=st.sampled_from(RULE_NAMES),
    ends=st.sampled_from(END_NAMES),
    continuity=st.sampled_from(CONTINUITY_NAMES),
    c=_floats(1e-2, 1e2),
)
def test_curve_under_time_scaling_is_same_path_at_scaled_times(track, rule, ends, continuity, c):
    # Scaling times by c gives the same curve at c*t, travelled 1/c as fast.
    times, values = track
    options = {"rule": rule, "ends": ends, "continuity": continuity}
    at, _ = _interior_times(times)
    value, deriv = _curve(times, values, at, **options)
    value_c, deriv_c = _curve(c * times, values, c * at, **options)
    scale = _scale(values)
    np.testing.assert_allclose(value_c, value, rtol=0, atol=1e-7 * scale)
    deriv_scale = np.max(np.abs(deriv), initial=0.0) + 1e-12
    np.testing.assert_allclose(c * deriv_c, deriv, rtol=0, atol=1e-6 * deriv_scale)


@SETTINGS
@given(
    track=tracks(),
    rule=st.sampled_from(RULE_NAMES),
    ends=st.sampled_from(END_NAMES),
    continuity=st.sampled_from(CONTINUITY_NAMES),
    a=st.one_of(_floats(-1e2, -1e-2), _floats(1e-2, 1e2)),
)
def test_curve_under_position_scaling_scales(track, rule, ends, continuity, a):
    times, values = track
    options = {"rule": rule, "ends": ends, "continuity": continuity}
    at, _ = _interior_times(times)
    value, deriv = _curve(times, values, at, **options)
    value_a, deriv_a = _curve(times, a * values, at, **options)
    tol = 1e-9 * abs(a) * _scale(values)
    np.testing.assert_allclose(value_a, a * value, rtol=0, atol=tol)
    # The derivative sums terms of the values' size over Δ: a held track's zero derivative
    # comes out as rounding noise of that size (1e-12 for values of 1e4), which need not
    # scale exactly, so the tolerance has a floor at that noise as well as the usual 1e-8.
    noise = 1e-9 * abs(a) * _scale(values) / float(np.min(np.diff(times)))
    deriv_scale = abs(a) * (np.max(np.abs(deriv), initial=0.0) + 1e-12)
    np.testing.assert_allclose(deriv_a, a * deriv, rtol=0, atol=1e-8 * deriv_scale + noise)


@SETTINGS
@given(
    track=tracks(kinds=("grid", "held")),
    rule=st.sampled_from(RULE_NAMES),
    ends=st.sampled_from(END_NAMES),
    continuity=st.sampled_from(CONTINUITY_NAMES),
    b=hnp.arrays(np.float64, 4, elements=st.integers(-(10**4), 10**4).map(float)),
)
def test_curve_under_position_translation_translates(track, rule, ends, continuity, b):
    times, values = track
    b = b[: values.shape[-1]]
    options = {"rule": rule, "ends": ends, "continuity": continuity}
    at, _ = _interior_times(times)
    value, deriv = _curve(times, values, at, **options)
    value_b, deriv_b = _curve(times, values + b, at, **options)
    tol = 1e-8 * (_scale(values) + np.max(np.abs(b)))
    np.testing.assert_allclose(value_b, value + b, rtol=0, atol=tol)
    deriv_scale = np.max(np.abs(deriv), initial=0.0) + 1.0
    np.testing.assert_allclose(deriv_b, deriv, rtol=0, atol=1e-6 * deriv_scale)


# ---------------------------------------------------------------------------------------------
# Held keys
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(
    track=tracks(),
    rule=st.sampled_from(["frame-aware", "centripetal"]),
    data=st.data(),
)
def test_held_key_gets_zero_tangent_and_flat_segment(track, rule, data):
    # docs/method.md, "Degenerate keys": where one chord is zero the tangent is zero, so a held key
    # does not overshoot. Force P_{j+1} = P_j; both keys of that segment get T = 0 (end keys
    # by the zero end condition) and the segment stays exactly at the held value.
    times, values = track
    values = values.copy()
    j = data.draw(st.integers(0, len(times) - 2), label="held segment")
    values[j + 1] = values[j]
    T = tangents(times, values, rule=rule)
    np.testing.assert_array_equal(T[j], 0.0)
    np.testing.assert_array_equal(T[j + 1], 0.0)
    in_s, out_s = hermite_slopes(times, values, rule=rule)
    at = times[j] + np.linspace(0.0, 1.0, 33) * (times[j + 1] - times[j])
    value, deriv = evaluate(times, values, in_s, out_s, at)
    tol = 1e-12 * _scale(values)
    np.testing.assert_allclose(value, np.broadcast_to(values[j], value.shape), rtol=0, atol=tol)
    np.testing.assert_allclose(deriv, 0.0, rtol=0, atol=tol)


@SETTINGS
@given(track=tracks(kinds=("held",)), rule=st.sampled_from(["frame-aware", "centripetal"]))
def test_every_repeated_key_has_zero_tangent(track, rule):
    # Same property on tracks with many repeats (integers in -3..3): every interior key equal
    # to either neighbour has T_i = 0 exactly.
    times, values = track
    T = tangents(times, values, rule=rule)
    for i in range(1, len(times) - 1):
        if np.array_equal(values[i], values[i - 1]) or np.array_equal(values[i], values[i + 1]):
            np.testing.assert_array_equal(T[i], 0.0)


# ---------------------------------------------------------------------------------------------
# Continuity modes
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(track=tracks(min_n=3), rule=st.sampled_from(RULE_NAMES), ends=st.sampled_from(END_NAMES))
def test_velocity_mode_derivative_continuous_at_interior_keys(track, rule, ends):
    times, values = track
    in_s, out_s = hermite_slopes(times, values, rule=rule, ends=ends, continuity="velocity")
    np.testing.assert_array_equal(in_s[1:-1], out_s[1:-1])
    # docs/method.md, "File conventions": m_i = 2 T_i / (Δ_{i-1} + Δ_i)
    T = tangents(times, values, rule=rule, ends=ends)
    dt = np.diff(times)
    m = 2 * T[1:-1] / (dt[:-1] + dt[1:])[:, None]
    np.testing.assert_allclose(in_s[1:-1], m, rtol=1e-14, atol=0)
    # and the evaluated curve: derivative just before each interior key (last float of the
    # previous segment) equals the derivative at the key (start of the next segment).
    keys = times[1:-1]
    _, d_left = evaluate(times, values, in_s, out_s, np.nextafter(keys, -np.inf))
    _, d_right = evaluate(times, values, in_s, out_s, keys)
    deriv_scale = _rate_scale(times, values, in_s, out_s)
    np.testing.assert_allclose(d_left, d_right, rtol=0, atol=1e-6 * deriv_scale)
    np.testing.assert_allclose(d_right, m, rtol=0, atol=1e-6 * deriv_scale)


@SETTINGS
@given(track=tracks(min_n=3), rule=st.sampled_from(RULE_NAMES))
def test_shape_mode_left_and_right_derivatives_are_in_and_out_slopes(track, rule):
    # In "shape" mode the derivative entering key i is T_i/Δ_{i-1}, leaving it T_i/Δ_i.
    times, values = track
    in_s, out_s = hermite_slopes(times, values, rule=rule, continuity="shape")
    keys = times[1:-1]
    _, d_left = evaluate(times, values, in_s, out_s, np.nextafter(keys, -np.inf))
    _, d_right = evaluate(times, values, in_s, out_s, keys)
    deriv_scale = _rate_scale(times, values, in_s, out_s)
    np.testing.assert_allclose(d_left, in_s[1:-1], rtol=0, atol=1e-6 * deriv_scale)
    np.testing.assert_allclose(d_right, out_s[1:-1], rtol=0, atol=1e-6 * deriv_scale)


# ---------------------------------------------------------------------------------------------
# End conditions and rules, against formulas written out here
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(track=tracks(), rule=st.sampled_from(RULE_NAMES))
def test_end_conditions(track, rule):
    times, values = track
    T_zero = tangents(times, values, rule=rule)
    # docs/method.md, "End conditions": T_0 = T_n = 0 by default.
    np.testing.assert_array_equal(T_zero[0], 0.0)
    np.testing.assert_array_equal(T_zero[-1], 0.0)
    T = tangents(times, values, rule=rule, ends="one-sided")
    np.testing.assert_array_equal(T[0], values[1] - values[0])  # T_0 = d_0
    np.testing.assert_array_equal(T[-1], values[-1] - values[-2])  # T_n = d_{n-1}
    # and the interior does not depend on the end condition
    np.testing.assert_array_equal(T[1:-1], T_zero[1:-1])


@SETTINGS
@given(track=tracks())
def test_catmull_rom_is_half_the_neighbour_difference(track):
    times, values = track
    T = tangents(times, values, rule="catmull-rom")
    expected = (values[2:] - values[:-2]) / 2  # T_i = (P_{i+1} - P_{i-1}) / 2
    np.testing.assert_allclose(T[1:-1], expected, rtol=0, atol=1e-12 * _scale(values))
    np.testing.assert_array_equal(blend_weights(times, values, rule="catmull-rom"), 0.5)


@SETTINGS
@given(track=tracks())
def test_centripetal_is_eq5(track):
    times, values = track
    expected = _expected_tangents(times, values, _centripetal_weight)
    T = tangents(times, values, rule="centripetal")
    np.testing.assert_allclose(T, expected, rtol=0, atol=1e-11 * _scale(values))


@SETTINGS
@given(track=tracks())
def test_frame_aware_is_eq6_eq7(track):
    times, values = track
    expected = _expected_tangents(times, values, _frame_aware_weight)
    T = tangents(times, values)  # default rule
    np.testing.assert_allclose(T, expected, rtol=0, atol=1e-11 * _scale(values))


# ---------------------------------------------------------------------------------------------
# Many tracks at once
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(
    data=st.data(),
    rule=st.sampled_from(RULE_NAMES),
    ends=st.sampled_from(END_NAMES),
    continuity=st.sampled_from(CONTINUITY_NAMES),
)
def test_batch_equals_each_track_alone(data, rule, ends, continuity):
    batch = data.draw(st.integers(1, 5), label="batch")
    times, values = data.draw(tracks(batch=batch), label="tracks")
    w = blend_weights(times, values, rule=rule)
    T = tangents(times, values, rule=rule, ends=ends)
    in_s, out_s = hermite_slopes(times, values, rule=rule, ends=ends, continuity=continuity)
    in_t, out_t = slopes(times, T, continuity=continuity)
    assert w.shape == (batch, times.shape[1] - 2)
    assert T.shape == in_s.shape == out_s.shape == values.shape
    for b in range(batch):
        one_t, one_v = times[b], values[b]
        np.testing.assert_allclose(w[b], blend_weights(one_t, one_v, rule=rule), rtol=1e-14)
        T_b = tangents(one_t, one_v, rule=rule, ends=ends)
        np.testing.assert_allclose(T[b], T_b, rtol=1e-14, atol=0)
        in_b, out_b = hermite_slopes(one_t, one_v, rule=rule, ends=ends, continuity=continuity)
        np.testing.assert_allclose(in_s[b], in_b, rtol=1e-14, atol=0)
        np.testing.assert_allclose(out_s[b], out_b, rtol=1e-14, atol=0)
        np.testing.assert_allclose(in_t[b], in_b, rtol=1e-14, atol=0)
        np.testing.assert_allclose(out_t[b], out_b, rtol=1e-14, atol=0)


@settings(SETTINGS, max_examples=40)
@given(data=st.data())
def test_batch_with_two_leading_dimensions(data):
    # (A, B, n) times: every leading dimension is an independent track.
    times, values = data.draw(tracks(batch=6), label="tracks")
    times4, values4 = times.reshape(2, 3, -1), values.reshape(2, 3, *values.shape[1:])
    T = tangents(times, values)
    np.testing.assert_allclose(tangents(times4, values4).reshape(T.shape), T, rtol=1e-14)


# ---------------------------------------------------------------------------------------------
# Outside the key range (random tracks)
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(
    track=tracks(),
    ends=st.sampled_from(END_NAMES),
    continuity=st.sampled_from(CONTINUITY_NAMES),
    before=_floats(1e-6, 1e6),
    after=_floats(1e-6, 1e6),
)
def test_outside_range_clamps(track, ends, continuity, before, after):
    times, values = track
    in_s, out_s = hermite_slopes(times, values, ends=ends, continuity=continuity)
    at = np.array([times[0] - before, times[-1] + after])
    value, deriv = evaluate(times, values, in_s, out_s, at)
    np.testing.assert_array_equal(value[0], values[0])
    np.testing.assert_array_equal(value[1], values[-1])
    np.testing.assert_array_equal(deriv, 0.0)
