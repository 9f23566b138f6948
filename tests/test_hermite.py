"""Deterministic tests of retime.hermite: the worked example, edge cases and bad inputs.

Reference values are written beside each check with where they come from. The property-based
tests (random tracks with hypothesis) are in ``test_hermite_properties.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from retime.hermite import (
    CONTINUITY,
    DEFAULT_CONTINUITY,
    DEFAULT_ENDS,
    DEFAULT_RULE,
    ENDS,
    RULES,
    blend_weights,
    evaluate,
    hermite_slopes,
    slopes,
    tangents,
)

# ---------------------------------------------------------------------------------------------
# Worked example: the project's statement of the method (docs/method.md, "Worked example (the
# paper's experiment, section 3.3)"); the points are those of Chen & Li (2016) section 3.3:
# x = 1..6, y = [1, 1, 2, 2, 3, 3].
# ---------------------------------------------------------------------------------------------

PAPER_POINTS = np.array([[1, 1], [2, 1], [3, 2], [4, 2], [5, 3], [6, 3]], dtype=float)
UNIFORM_FRAMES = np.arange(1.0, 7.0)  # the paper and docs/method.md: F = 1..6
UNEVEN_FRAMES = np.array([0.0, 10.0, 15.0, 40.0, 45.0, 60.0])  # docs/method.md: second spacing

WORKED_TOL = 1e-6  # docs/method.md prints 6 decimals


def test_registries_and_defaults():
    # docs/method.md, "Tangent rules": frame-aware is the default rule, zero end tangents the
    # default end condition, and the per-side ("shape") slopes the default conversion; the
    # others are options.
    assert DEFAULT_RULE == "frame-aware"
    assert DEFAULT_ENDS == "zero"
    assert DEFAULT_CONTINUITY == "shape"
    assert {"frame-aware", "centripetal", "catmull-rom"} <= set(RULES)
    assert {"zero", "one-sided"} <= set(ENDS)
    assert set(CONTINUITY) == {"shape", "velocity"}


def test_worked_example_uniform_frames_blend_weights():
    # docs/method.md, "Worked example": S_1..S_4 = 0.543214, 0.456786, 0.543214, 0.456786.
    s = blend_weights(UNIFORM_FRAMES, PAPER_POINTS)
    np.testing.assert_allclose(s, [0.543214, 0.456786, 0.543214, 0.456786], atol=WORKED_TOL)
    # Closed form (eq. 6 by hand): |d| alternates 1, sqrt(2), all intervals 1, so
    # S_1 = 2^(1/4) / (2^(1/4) + 1) and S_2 = 1 / (1 + 2^(1/4)).
    r = 2.0**0.25
    np.testing.assert_allclose(s, [r / (r + 1), 1 / (r + 1)] * 2, rtol=1e-12)


def test_worked_example_uniform_frames_tangents():
    # docs/method.md, "Worked example": every interior T_i = (1, 0.456786); T_0 = T_5 = (0, 0).
    t = tangents(UNIFORM_FRAMES, PAPER_POINTS)
    assert t.shape == (6, 2)
    np.testing.assert_allclose(t[1:-1], [[1.0, 0.456786]] * 4, atol=WORKED_TOL)
    np.testing.assert_array_equal(t[0], [0.0, 0.0])
    np.testing.assert_array_equal(t[-1], [0.0, 0.0])


def test_worked_example_uniform_frames_slopes():
    # With every interval 1 (docs/method.md, "File conventions") in = out = T_i;
    # the first in-slope and last out-slope are 0 (unused).
    in_s, out_s = hermite_slopes(UNIFORM_FRAMES, PAPER_POINTS)
    expected = np.array([[0.0, 0.0]] + [[1.0, 0.456786]] * 4 + [[0.0, 0.0]])
    np.testing.assert_allclose(in_s, expected, atol=WORKED_TOL)
    np.testing.assert_allclose(out_s, expected, atol=WORKED_TOL)
    in2, out2 = slopes(UNIFORM_FRAMES, tangents(UNIFORM_FRAMES, PAPER_POINTS))
    np.testing.assert_array_equal(in2, in_s)
    np.testing.assert_array_equal(out2, out_s)


def test_worked_example_uneven_frames_blend_weights():
    # Not printed in docs/method.md; derived by hand from eq. 6 with intervals 10, 5, 25, 5, 15 and
    # |d| = 1, sqrt2, 1, sqrt2, 1: S_1 = sqrt(5 sqrt2) / (sqrt(5 sqrt2) + sqrt(10)), etc.
    q = np.sqrt(np.sqrt(2.0))
    a1, b1 = q * np.sqrt(5.0), np.sqrt(10.0)
    a2, b2 = np.sqrt(25.0), q * np.sqrt(5.0)
    a3, b3 = q * np.sqrt(5.0), np.sqrt(25.0)
    a4, b4 = np.sqrt(15.0), q * np.sqrt(5.0)
    expected = [a1 / (a1 + b1), a2 / (a2 + b2), a3 / (a3 + b3), a4 / (a4 + b4)]
    s = blend_weights(UNEVEN_FRAMES, PAPER_POINTS)
    np.testing.assert_allclose(s, expected, rtol=1e-12)
    # and consistent with the tangents printed in docs/method.md: T_i = (1, 1 - S_i) where d_{i-1}
    # is horizontal (i = 1, 3) and (1, S_i) where it is the diagonal (i = 2, 4).
    np.testing.assert_allclose(
        [1 - s[0], s[1], 1 - s[2], s[3]],
        [0.543214, 0.652814, 0.652814, 0.592913],
        atol=WORKED_TOL,
    )


def test_worked_example_uneven_frames_tangents():
    # docs/method.md, "Worked example": T_1..T_4 = (1, 0.543214), (1, 0.652814),
    # (1, 0.652814), (1, 0.592913).
    t = tangents(UNEVEN_FRAMES, PAPER_POINTS)
    np.testing.assert_allclose(
        t[1:-1],
        [[1, 0.543214], [1, 0.652814], [1, 0.652814], [1, 0.592913]],
        atol=WORKED_TOL,
    )
    # docs/method.md, "Worked example": T_0 = T_n = 0 (the paper's "S0 = 0, Sn = 0").
    np.testing.assert_array_equal(t[0], [0.0, 0.0])
    np.testing.assert_array_equal(t[-1], [0.0, 0.0])


def test_worked_example_uneven_frames_slopes():
    # docs/method.md, "Worked example": in-tangents a_1..a_4 and out-tangents b_1..b_4,
    # printed to 6 decimals.
    in_s, out_s = hermite_slopes(UNEVEN_FRAMES, PAPER_POINTS)
    np.testing.assert_allclose(
        in_s[1:-1],
        [[0.1, 0.054321], [0.2, 0.130563], [0.04, 0.026113], [0.2, 0.118583]],
        atol=WORKED_TOL,
    )
    np.testing.assert_allclose(
        out_s[1:-1],
        [[0.2, 0.108643], [0.04, 0.026113], [0.2, 0.130563], [0.066667, 0.039528]],
        atol=WORKED_TOL,
    )
    # docs/method.md, "Worked example": the first key's in-tangent and the last key's
    # out-tangent are 0 (unused); with zero ends the first out-tangent and last in-tangent
    # are 0 too.
    for s in (in_s, out_s):
        np.testing.assert_array_equal(s[0], [0.0, 0.0])
        np.testing.assert_array_equal(s[-1], [0.0, 0.0])


def test_worked_example_curve_passes_through_paper_points():
    # The curve of the worked example meets the paper's points at their frames.
    for frames in (UNIFORM_FRAMES, UNEVEN_FRAMES):
        in_s, out_s = hermite_slopes(frames, PAPER_POINTS)
        value, _ = evaluate(frames, PAPER_POINTS, in_s, out_s, frames)
        np.testing.assert_allclose(value, PAPER_POINTS, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Small deterministic cases
# ---------------------------------------------------------------------------------------------


def test_two_keys_is_smoothstep():
    # Two keys, zero ends: eq. 8 with T_0 = T_1 = 0 is P0 + (P1 - P0)(3u² - 2u³).
    times, values = [2.0, 6.0], [[1.0, -1.0], [3.0, 5.0]]
    assert blend_weights(times, values).shape == (0,)
    np.testing.assert_array_equal(tangents(times, values), np.zeros((2, 2)))
    in_s, out_s = hermite_slopes(times, values)
    u = np.linspace(0, 1, 11)
    value, deriv = evaluate(times, values, in_s, out_s, 2.0 + 4.0 * u)
    p0, p1 = np.array(values)
    expected = p0 + (p1 - p0) * (3 * u**2 - 2 * u**3)[:, None]
    np.testing.assert_allclose(value, expected, atol=1e-12)
    np.testing.assert_allclose(deriv, (p1 - p0) * ((6 * u - 6 * u**2) / 4.0)[:, None], atol=1e-12)


def test_repeated_key_degenerate_weight_is_half_and_tangent_zero():
    # docs/method.md, "Degenerate keys": both chords zero -> 0/0; use S_i = 1/2 and T_i = 0.
    times = [0.0, 1.0, 2.0, 3.0, 4.0]
    values = [[0.0], [5.0], [5.0], [5.0], [1.0]]
    for rule in ("frame-aware", "centripetal"):
        w = blend_weights(times, values, rule=rule)
        assert w[1] == 0.5
        assert np.all(np.isfinite(w))
        t = tangents(times, values, rule=rule)
        np.testing.assert_array_equal(t[1:-1], np.zeros((3, 1)))


def test_shape_mode_slopes_differ_across_key_when_intervals_differ():
    # docs/method.md, "File conventions": "When Δ_{i-1} ≠ Δ_i the two slopes
    # differ": key 1 of times [0, 1, 3], values [0, 1, 3] has d_0 = 1, d_1 = 2, Δ_0 = 1, Δ_1 = 2;
    # S_1 = sqrt(4) / (sqrt(4) + sqrt(1)) = 2/3, T_1 = 2/3 * 1 + 1/3 * 2 = 4/3;
    # in = T_1 / 1 = 4/3, out = T_1 / 2 = 2/3.
    times, values = np.array([0.0, 1.0, 3.0]), np.array([[0.0], [1.0], [3.0]])
    np.testing.assert_allclose(blend_weights(times, values), [2 / 3], rtol=1e-12)
    in_s, out_s = hermite_slopes(times, values, continuity="shape")
    np.testing.assert_allclose(in_s[1], [4 / 3], rtol=1e-12)
    np.testing.assert_allclose(out_s[1], [2 / 3], rtol=1e-12)
    left = np.nextafter(1.0, -np.inf)
    _, d_left = evaluate(times, values, in_s, out_s, left)
    _, d_right = evaluate(times, values, in_s, out_s, 1.0)
    np.testing.assert_allclose(d_left, [4 / 3], rtol=1e-9)
    np.testing.assert_allclose(d_right, [2 / 3], rtol=1e-9)
    assert abs(d_left[0] - d_right[0]) > 0.5


def test_velocity_mode_one_slope_both_sides_deterministic():
    # docs/method.md, "File conventions": m_i = 2 T_i / (Δ_{i-1} + Δ_i); same
    # example: 2 * (4/3) / 3 = 8/9.
    times, values = np.array([0.0, 1.0, 3.0]), np.array([[0.0], [1.0], [3.0]])
    in_s, out_s = hermite_slopes(times, values, continuity="velocity")
    np.testing.assert_allclose(in_s[1], [8 / 9], rtol=1e-12)
    np.testing.assert_allclose(out_s[1], [8 / 9], rtol=1e-12)
    _, d_left = evaluate(times, values, in_s, out_s, np.nextafter(1.0, -np.inf))
    _, d_right = evaluate(times, values, in_s, out_s, 1.0)
    np.testing.assert_allclose(d_left, d_right, rtol=1e-9)


def test_one_sided_ends_deterministic():
    # docs/method.md, "End conditions" (retime/hermite/ends.py): one-sided ends T_0 = d_0,
    # T_n = d_{n-1}.
    times, values = [0.0, 1.0, 3.0, 4.0], [[0.0, 1.0], [2.0, 1.0], [3.0, 4.0], [3.5, 4.0]]
    t = tangents(times, values, ends="one-sided")
    np.testing.assert_array_equal(t[0], [2.0, 0.0])  # P_1 - P_0
    np.testing.assert_array_equal(t[-1], [0.5, 0.0])  # P_3 - P_2


def test_catmull_rom_deterministic():
    # Uniform Catmull-Rom: T_i = (P_{i+1} - P_{i-1}) / 2, e.g. T_1 = ([3, 4] - [0, 1]) / 2.
    times, values = [0.0, 1.0, 3.0, 4.0], [[0.0, 1.0], [2.0, 1.0], [3.0, 4.0], [3.5, 4.0]]
    t = tangents(times, values, rule="catmull-rom")
    np.testing.assert_allclose(t[1], [1.5, 1.5], rtol=1e-15)
    np.testing.assert_allclose(t[2], [0.75, 1.5], rtol=1e-15)


def test_evaluate_output_shapes():
    # evaluate docstring: results have shape at.shape + (k,).
    times, values = [0.0, 1.0, 2.0], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [0.0, 1.0, 0.0]]
    in_s, out_s = hermite_slopes(times, values)
    v, d = evaluate(times, values, in_s, out_s, 0.5)
    assert v.shape == d.shape == (3,)
    v, d = evaluate(times, values, in_s, out_s, np.full((2, 4), 0.5))
    assert v.shape == d.shape == (2, 4, 3)


# ---------------------------------------------------------------------------------------------
# 4. Outside the key range: clamp to the end values, derivative 0.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("continuity", sorted(CONTINUITY))
def test_evaluate_outside_range_clamps_with_zero_derivative(continuity):
    # One-sided ends so the end slopes are not zero: the clamp, not the tangent, must give 0.
    times = np.array([1.0, 2.0, 4.0, 5.0])
    values = np.array([[0.0, 3.0], [2.0, 1.0], [3.0, 4.0], [7.0, -2.0]])
    in_s, out_s = hermite_slopes(times, values, ends="one-sided", continuity=continuity)
    assert np.any(out_s[0] != 0) and np.any(in_s[-1] != 0)
    before = np.array([-1e6, -3.0, 0.0, np.nextafter(1.0, -np.inf)])
    after = np.array([np.nextafter(5.0, np.inf), 5.5, 100.0, 1e6])
    v, d = evaluate(times, values, in_s, out_s, before)
    np.testing.assert_array_equal(v, np.broadcast_to(values[0], v.shape))
    np.testing.assert_array_equal(d, np.zeros_like(d))
    v, d = evaluate(times, values, in_s, out_s, after)
    np.testing.assert_array_equal(v, np.broadcast_to(values[-1], v.shape))
    np.testing.assert_array_equal(d, np.zeros_like(d))
    # At the end keys themselves the value is the key and the derivative the end slope.
    v, d = evaluate(times, values, in_s, out_s, np.array([1.0, 5.0]))
    np.testing.assert_allclose(v, values[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(d, [out_s[0], in_s[-1]], rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# 3. Bad inputs: ValueError naming the argument, one test per kind of bad input.
# ---------------------------------------------------------------------------------------------

GOOD_TIMES = np.array([0.0, 1.0, 2.0, 3.0])
GOOD_VALUES = np.array([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0], [0.0, 3.0]])


def _call(func: str, times, values):
    """Call one public function with keys (times, values); slopes get values as tangents."""
    values = np.asarray(values, dtype=float)
    if func == "blend_weights":
        return blend_weights(times, values)
    if func == "tangents":
        return tangents(times, values)
    if func == "hermite_slopes":
        return hermite_slopes(times, values)
    if func == "slopes":
        return slopes(times, values)
    if func == "evaluate":
        zeros = np.zeros(values.shape)
        return evaluate(times, values, zeros, zeros, 0.5)
    raise AssertionError(func)


KEY_FUNCS = ["blend_weights", "tangents", "hermite_slopes", "slopes", "evaluate"]


@pytest.mark.parametrize("func", KEY_FUNCS)
def test_bad_times_equal(func):
    with pytest.raises(ValueError, match=r"`times` must be strictly increasing"):
        _call(func, [0.0, 1.0, 1.0, 3.0], GOOD_VALUES)


@pytest.mark.parametrize("func", KEY_FUNCS)
def test_bad_times_decreasing(func):
    with pytest.raises(ValueError, match=r"`times` must be strictly increasing"):
        _call(func, [0.0, 2.0, 1.0, 3.0], GOOD_VALUES)


@pytest.mark.parametrize("func", KEY_FUNCS)
def test_bad_times_nan(func):
    with pytest.raises(ValueError, match=r"`times` must be finite"):
        _call(func, [0.0, np.nan, 2.0, 3.0], GOOD_VALUES)


@pytest.mark.parametrize("func", KEY_FUNCS)
@pytest.mark.parametrize("inf", [np.inf, -np.inf])
def test_bad_times_inf(func, inf):
    with pytest.raises(ValueError, match=r"`times` must be finite"):
        _call(func, [0.0, 1.0, 2.0, inf], GOOD_VALUES)


@pytest.mark.parametrize("func", ["blend_weights", "tangents", "hermite_slopes", "evaluate"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_bad_values_not_finite(func, bad):
    values = GOOD_VALUES.copy()
    values[2, 1] = bad
    with pytest.raises(ValueError, match=r"`values` must be finite"):
        _call(func, GOOD_TIMES, values)


@pytest.mark.parametrize("func", ["blend_weights", "tangents", "hermite_slopes", "evaluate"])
@pytest.mark.parametrize("rows", [3, 5])
def test_bad_values_rows_differ_from_times(func, rows):
    values = np.zeros((rows, 2))
    with pytest.raises(ValueError, match=r"`values` must have shape"):
        _call(func, GOOD_TIMES, values)


@pytest.mark.parametrize("func", ["blend_weights", "tangents", "hermite_slopes", "evaluate"])
def test_bad_values_without_component_axis(func):
    # values must be (n, k); a flat (n,) array is rejected rather than guessed at.
    with pytest.raises(ValueError, match=r"`values` must have shape"):
        _call(func, GOOD_TIMES, np.zeros(4))


@pytest.mark.parametrize("func", ["blend_weights", "evaluate"])
def test_bad_single_key_where_curve_needed(func):
    with pytest.raises(ValueError, match=r"`times` must have at least 2 keys"):
        _call(func, [1.0], [[1.0, 2.0]])


@pytest.mark.parametrize("func", KEY_FUNCS)
def test_bad_zero_keys(func):
    with pytest.raises(ValueError, match=r"`times` must have at least"):
        _call(func, np.zeros(0), np.zeros((0, 3)))


@pytest.mark.parametrize("func", KEY_FUNCS)
def test_bad_times_scalar(func):
    with pytest.raises(ValueError, match=r"`times`"):
        _call(func, 1.0, [[1.0]])


def test_single_key_is_left_alone():
    # curve.tangents: "A track with a single key gets a zero tangent"; no error.
    times, values = [3.0], [[1.0, 2.0, 3.0]]
    np.testing.assert_array_equal(tangents(times, values), np.zeros((1, 3)))
    for rule in sorted(RULES):
        for ends in sorted(ENDS):
            for continuity in sorted(CONTINUITY):
                in_s, out_s = hermite_slopes(
                    times, values, rule=rule, ends=ends, continuity=continuity
                )
                np.testing.assert_array_equal(in_s, np.zeros((1, 3)))
                np.testing.assert_array_equal(out_s, np.zeros((1, 3)))
    # also in a batch of single-key tracks
    np.testing.assert_array_equal(
        tangents(np.zeros((4, 1)), np.ones((4, 1, 2))), np.zeros((4, 1, 2))
    )


@pytest.mark.parametrize("rule", ["bogus", "Frame-Aware", "", None, ["frame-aware"]])
@pytest.mark.parametrize("func", ["blend_weights", "tangents", "hermite_slopes"])
def test_bad_rule_name(func, rule):
    call = {
        "blend_weights": lambda: blend_weights(GOOD_TIMES, GOOD_VALUES, rule=rule),
        "tangents": lambda: tangents(GOOD_TIMES, GOOD_VALUES, rule=rule),
        "hermite_slopes": lambda: hermite_slopes(GOOD_TIMES, GOOD_VALUES, rule=rule),
    }[func]
    with pytest.raises(ValueError, match=r"unknown `rule`.*frame-aware"):
        call()


@pytest.mark.parametrize("ends", ["bogus", "natural", None])
@pytest.mark.parametrize("func", ["tangents", "hermite_slopes"])
def test_bad_ends_name(func, ends):
    call = {
        "tangents": lambda: tangents(GOOD_TIMES, GOOD_VALUES, ends=ends),
        "hermite_slopes": lambda: hermite_slopes(GOOD_TIMES, GOOD_VALUES, ends=ends),
    }[func]
    with pytest.raises(ValueError, match=r"unknown `ends`.*one-sided"):
        call()


@pytest.mark.parametrize("continuity", ["bogus", "C1", None])
@pytest.mark.parametrize("func", ["slopes", "hermite_slopes"])
def test_bad_continuity_name(func, continuity):
    call = {
        "slopes": lambda: slopes(GOOD_TIMES, GOOD_VALUES, continuity=continuity),
        "hermite_slopes": lambda: hermite_slopes(GOOD_TIMES, GOOD_VALUES, continuity=continuity),
    }[func]
    with pytest.raises(ValueError, match=r"unknown `continuity`.*velocity"):
        call()


@pytest.mark.parametrize("which", ["in_slopes", "out_slopes"])
@pytest.mark.parametrize("shape", [(4, 1), (3, 2), (4,), (4, 2, 1)])
def test_bad_slopes_shape_in_evaluate(which, shape):
    good = np.zeros(GOOD_VALUES.shape)
    bad = np.zeros(shape)
    args = (bad, good) if which == "in_slopes" else (good, bad)
    with pytest.raises(ValueError, match=rf"`{which}` must have the shape of `values`"):
        evaluate(GOOD_TIMES, GOOD_VALUES, *args, 0.5)


@pytest.mark.parametrize("which", ["in_slopes", "out_slopes"])
def test_bad_slopes_not_finite_in_evaluate(which):
    good = np.zeros(GOOD_VALUES.shape)
    bad = good.copy()
    bad[1, 0] = np.nan
    args = (bad, good) if which == "in_slopes" else (good, bad)
    with pytest.raises(ValueError, match=rf"`{which}` must be finite"):
        evaluate(GOOD_TIMES, GOOD_VALUES, *args, 0.5)


@pytest.mark.parametrize("at", [np.nan, np.inf, [0.5, np.nan]])
def test_bad_at_not_finite_in_evaluate(at):
    zeros = np.zeros(GOOD_VALUES.shape)
    with pytest.raises(ValueError, match=r"`at` must be finite"):
        evaluate(GOOD_TIMES, GOOD_VALUES, zeros, zeros, at)


def test_bad_batched_at_in_evaluate():
    # Many tracks at once: each needs its own row of times to evaluate at.
    times = np.stack([GOOD_TIMES, GOOD_TIMES])
    values = np.stack([GOOD_VALUES, GOOD_VALUES])
    zeros = np.zeros(values.shape)
    for at in (0.5, np.zeros(3), np.zeros((3, 4))):
        with pytest.raises(ValueError, match=r"`at` must have shape"):
            evaluate(times, values, zeros, zeros, at)


def test_batched_evaluate_equals_each_track_alone():
    """Tracks with different key times, each evaluated at its own times (keys included,
    and times outside the range), give what evaluating each alone gives, bit for bit."""
    rng = np.random.default_rng(7)
    batch, n, m = 6, 9, 40
    times = np.cumsum(rng.uniform(0.1, 2.0, (batch, n)), axis=1) - 3.0
    values = rng.normal(size=(batch, n, 3))
    in_s, out_s = hermite_slopes(times, values)
    at = rng.uniform(times[:, :1] - 1, times[:, -1:] + 1, (batch, m))
    at[:, :n] = times  # exactly at the keys
    value, deriv = evaluate(times, values, in_s, out_s, at)
    assert value.shape == deriv.shape == (batch, m, 3)
    for row in range(batch):
        one_v, one_d = evaluate(times[row], values[row], in_s[row], out_s[row], at[row])
        np.testing.assert_array_equal(value[row], one_v)
        np.testing.assert_array_equal(deriv[row], one_d)
    np.testing.assert_array_equal(value[:, :n], values)  # through every key, exactly
    grid = evaluate(
        times.reshape(2, 3, n),
        values.reshape(2, 3, n, 3),
        in_s.reshape(2, 3, n, 3),
        out_s.reshape(2, 3, n, 3),
        at.reshape(2, 3, m),
    )[0]
    np.testing.assert_array_equal(grid.reshape(batch, m, 3), value)


@pytest.mark.parametrize(
    "bad", [np.zeros((3, 2)), np.array([[0.0], [np.nan], [1.0], [2.0]])], ids=["shape", "nan"]
)
def test_bad_tangents_in_slopes_names_tangents(bad):
    with pytest.raises(ValueError, match=r"`tangents`"):
        slopes(GOOD_TIMES, bad)


@pytest.mark.parametrize("rule", ["frame-aware", "centripetal"])
@pytest.mark.parametrize(
    "values",
    [[[1e-200], [1e-200], [0.0]], [[0.0], [1e-200], [1e-200]]],
    ids=["held-then-tiny", "tiny-then-held"],
)
def test_held_key_with_tiny_chord(rule, values):
    # docs/method.md, "Degenerate keys": a held key (one neighbouring chord zero) gets a zero
    # tangent from the frame-aware and centripetal rules without a special case, whatever the
    # other chord's length.
    t = tangents([0.0, 1.0, 2.0], values, rule=rule)
    np.testing.assert_array_equal(t[1], [0.0])


@pytest.mark.parametrize("block", [4, 5])
@pytest.mark.parametrize("extra", [0, 1, 2, 3])
def test_long_tracks_in_blocks_equal_the_whole_track(monkeypatch, block, extra):
    """A track longer than a block is worked a block of keys at a time: every rule, end and
    continuity gives bit for bit what the tangents and slopes of the whole track give."""
    from retime.hermite import curve

    monkeypatch.setattr(curve, "BLOCK_KEYS", block)
    rng = np.random.default_rng(block * 10 + extra)
    n = 3 * block + extra  # the last block has 0 to 3 extra keys (a one-key block included)
    times = np.cumsum(rng.uniform(0.1, 2.0, n))
    values = rng.normal(size=(n, 3)) * np.array([1.0, 1e-170, 1e170])  # tiny and huge chords
    values[4] = values[3]  # a held key
    for rule in sorted(RULES):
        for ends in sorted(ENDS):
            for continuity in sorted(CONTINUITY):
                got = hermite_slopes(times, values, rule=rule, ends=ends, continuity=continuity)
                whole = slopes(
                    times, tangents(times, values, rule=rule, ends=ends), continuity=continuity
                )
                np.testing.assert_array_equal(got[0], whole[0])
                np.testing.assert_array_equal(got[1], whole[1])
    two = hermite_slopes(np.stack([times, times + 1.0]), np.stack([values, -values]))
    np.testing.assert_array_equal(two[0][1], hermite_slopes(times + 1.0, -values)[0])


def test_long_track_with_a_tangent_too_large_is_refused(monkeypatch):
    from retime.hermite import curve

    monkeypatch.setattr(curve, "BLOCK_KEYS", 4)
    times = np.arange(10.0)
    values = np.zeros((10, 1))
    values[7] = 1.7e308  # the chords are finite, their blend is not
    values[8] = -1.7e308
    with pytest.raises(ValueError, match=r"`tangents` must be finite"):
        hermite_slopes(times, values, ends="one-sided")


# ---------------------------------------------------------------------------------------------
# Slopes at the file's precision, float32 keys read a block at a time, threads: the numbers
# must be those of the plain float64 computation, cast once.
# ---------------------------------------------------------------------------------------------


def _keys32(n: int, seed: int, tracks: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """float32 keys at uneven times, with a held key: ``(n,)``, or ``(tracks, n)`` if given."""
    rng = np.random.default_rng(seed)
    shape = (tracks, n) if tracks else (n,)
    times = np.cumsum(rng.uniform(0.5, 1.5, shape), axis=-1).astype(np.float32) / 30
    values = rng.normal(size=(*shape, 3)).cumsum(axis=-2).astype(np.float32)
    if n > 4:
        values[..., 4, :] = values[..., 3, :]
    return times, values


@pytest.mark.parametrize("block", [4, 5, 7])
@pytest.mark.parametrize("n", [1, 2, 3, 7, 16, 29])
@pytest.mark.parametrize("tracks", [0, 3])
def test_float32_keys_and_slopes_equal_the_float64_slopes_cast(monkeypatch, block, n, tracks):
    """float32 keys (never made float64 whole), float32 slopes (cast a block at a time), in
    one thread or several: bit for bit the float64 slopes of the float64 keys, cast."""
    from retime.hermite import curve

    monkeypatch.setattr(curve, "BLOCK_KEYS", block)
    monkeypatch.setattr(curve, "THREAD_KEYS", 1)  # threads even for these few keys
    times, values = _keys32(n, block * 100 + n, tracks)
    for rule in sorted(RULES):
        for continuity in sorted(CONTINUITY):
            kw = {"rule": rule, "ends": "one-sided", "continuity": continuity}
            want = hermite_slopes(times.astype(np.float64), values.astype(np.float64), **kw)
            assert want[0].dtype == np.float64
            for dtype in (np.float32, np.float16, np.float64):
                for threads in (1, 2, 3):
                    got = hermite_slopes(times, values, dtype=dtype, threads=threads, **kw)
                    for g, w in zip(got, want, strict=True):
                        assert g.dtype == dtype and g.shape == w.shape
                        np.testing.assert_array_equal(g, w.astype(dtype))
                        assert np.isfinite(g).all()


def test_float32_slopes_of_a_long_track_with_the_real_block(monkeypatch):
    # Odd block boundaries at the real block size: 2.5 blocks, threads that split them.
    from retime.hermite import curve

    times, values = _keys32(curve.BLOCK_KEYS * 5 // 2 + 3, 7)
    want = hermite_slopes(times.astype(np.float64), values.astype(np.float64))
    monkeypatch.setattr(curve, "THREAD_KEYS", curve.BLOCK_KEYS)
    got = hermite_slopes(times, values, dtype=np.float32, threads=2)
    np.testing.assert_array_equal(got[0], want[0].astype(np.float32))
    np.testing.assert_array_equal(got[1], want[1].astype(np.float32))


@pytest.mark.parametrize("threads", [1, 3])
def test_long_track_errors_are_those_of_the_whole_keys(monkeypatch, threads):
    """Keys are checked a block at a time, but the error is the one the whole keys get: a
    time before a value, a bad key before a tangent too large, whichever block each is in."""
    from retime.hermite import curve

    monkeypatch.setattr(curve, "BLOCK_KEYS", 4)
    monkeypatch.setattr(curve, "THREAD_KEYS", 1)
    times, values = np.arange(20.0), np.zeros((20, 1))
    bad_value = values.copy()
    bad_value[2] = np.nan
    bad_time = times.copy()
    bad_time[17] = np.inf
    with pytest.raises(ValueError, match=r"`times` must be finite"):
        hermite_slopes(bad_time, bad_value, threads=threads)
    with pytest.raises(ValueError, match=r"`values` must be finite"):
        hermite_slopes(times.astype(np.float32), bad_value.astype(np.float32), threads=threads)
    back = times.copy()
    back[13] = back[12]
    with pytest.raises(ValueError, match=r"strictly increasing"):
        hermite_slopes(back, values, threads=threads)
    huge = values.copy()
    huge[2], huge[3] = 1.7e308, -1.7e308  # tangents not finite in the first block
    with pytest.raises(ValueError, match=r"`tangents` must be finite"):
        hermite_slopes(times, huge, ends="one-sided", threads=threads)
    huge[15] = np.nan  # ... and a bad value later: the value is named
    with pytest.raises(ValueError, match=r"`values` must be finite"):
        hermite_slopes(times, huge, ends="one-sided", threads=threads)


def test_threads_only_for_enough_keys(monkeypatch):
    """A thread is started only for :data:`THREAD_KEYS` keys or more, never more than asked."""
    import threading

    from retime.hermite import curve

    started: list[int] = []

    class Counted(threading.Thread):
        def start(self) -> None:
            started.append(1)
            super().start()

    monkeypatch.setattr(threading, "Thread", Counted)
    monkeypatch.setattr(curve, "BLOCK_KEYS", 8)
    monkeypatch.setattr(curve, "THREAD_KEYS", 32)
    times, values = _keys32(40, 1)  # 40 keys: one thread's worth
    hermite_slopes(times, values, threads=4)
    assert started == []
    times, values = _keys32(100, 2)  # 3 threads' worth: two helpers beside the caller's
    hermite_slopes(times, values, threads=8)
    assert len(started) == 2
    started.clear()
    hermite_slopes(times, values, threads=1)
    assert started == []
    times, values = _keys32(6, 3, tracks=20)  # short tracks stacked: 120 keys
    hermite_slopes(times, values, threads=2)
    assert len(started) == 1


@pytest.mark.parametrize("threads", [1, 3])
def test_stacked_track_errors_are_those_of_the_whole_keys(monkeypatch, threads):
    """Short tracks are checked a block of tracks at a time too: the error is the one the
    whole stack gets (a time before a value, a bad key before a tangent too large)."""
    from retime.hermite import curve

    monkeypatch.setattr(curve, "BLOCK_KEYS", 8)  # one track of 5 keys a block
    monkeypatch.setattr(curve, "THREAD_KEYS", 1)
    times = np.tile(np.arange(5.0), (10, 1))
    values = np.zeros((10, 5, 1))
    values[0, 2] = np.nan
    bad_times = times.copy()
    bad_times[7, 3] = np.inf
    with pytest.raises(ValueError, match=r"`times` must be finite"):
        hermite_slopes(bad_times.astype(np.float32), values, threads=threads)
    with pytest.raises(ValueError, match=r"`values` must be finite"):
        hermite_slopes(times, values, threads=threads)
    huge = np.zeros((10, 5, 1))
    huge[0, 1], huge[0, 2] = 1.7e308, -1.7e308
    with pytest.raises(ValueError, match=r"`tangents` must be finite"):
        hermite_slopes(times, huge, ends="one-sided", threads=threads)
    huge[9, 4] = np.nan
    with pytest.raises(ValueError, match=r"`values` must be finite"):
        hermite_slopes(times, huge, ends="one-sided", threads=threads)
