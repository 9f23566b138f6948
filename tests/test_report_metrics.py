"""The report's metric functions against cases computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retime.measures import metrics as m
from retime.measures.curve import Curve, hermite_coeffs
from retime.report.model import measure


def sampled(times, func, m_per_segment=65):
    """Sample an analytic curve segment by segment: ``func(t) -> (P, P', P'')``."""
    t = np.asarray(times, float)
    grid = t[:-1, None] + np.diff(t)[:, None] * np.linspace(0, 1, m_per_segment)[None, :]
    p, v, a = func(grid)
    return grid, p, v, a


def linear_curve(times, values) -> Curve:
    """A LINEAR (piecewise straight) curve through the keys."""
    t, v = np.asarray(times, float), np.asarray(values, float)
    z = np.zeros((t.size - 1, v.shape[1]))
    coeffs = np.stack([z, z, np.diff(v, axis=0) / np.diff(t)[:, None], v[:-1]])
    return Curve("linear", "linear", "rule", t, v, coeffs)


def hermite_curve(times, values, in_slopes, out_slopes) -> Curve:
    t, v = np.asarray(times, float), np.asarray(values, float)
    coeffs = hermite_coeffs(t, v, np.asarray(in_slopes, float), np.asarray(out_slopes, float))
    return Curve("hermite", "hermite", "rule", t, v, coeffs)


# -- a straight line at constant speed: every metric is 0 ---------------------------------


def test_straight_line_at_constant_speed_scores_zero_everywhere():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.4, 1.2])
    keys_t = np.array([0.0, 1.0, 2.5, 4.0])

    def line(t):
        return a + b * t[..., None], np.broadcast_to(b, (*t.shape, 3)), np.zeros((*t.shape, 3))

    t, p, v, acc = sampled(keys_t, line)
    assert m.speed_cv(t, v) == pytest.approx(0.0, abs=1e-12)
    assert m.bending_energy(t, acc) == 0.0
    assert m.total_turning(v) == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(m.velocity_turns(v), 0.0, atol=1e-7)
    np.testing.assert_allclose(m.speed_jumps(v), 0.0, atol=1e-12)
    assert m.overshoot(p, a + b * keys_t[:, None]) == pytest.approx(0.0, abs=1e-12)


# -- a circle at constant angular speed ---------------------------------------------------

R, W = 2.0, math.pi / 2  # radius 2, a quarter turn per second: keys at the quarter points


def circle(t):
    c, s = np.cos(W * t), np.sin(W * t)
    zero = np.zeros_like(t)
    p = np.stack([R * c, R * s, zero], -1)
    v = np.stack([-R * W * s, R * W * c, zero], -1)
    a = np.stack([-R * W * W * c, -R * W * W * s, zero], -1)
    return p, v, a


def test_full_circle_has_constant_speed_one_full_turn_and_known_bending():
    t, p, v, acc = sampled([0, 1, 2, 3, 4], circle)
    assert m.speed_cv(t, v) == pytest.approx(0.0, abs=1e-12)
    # |P''| = R ω² everywhere, so E = R² ω⁴ T = 4 (π/2)⁴ 4 = π⁴.
    assert m.bending_energy(t, acc) == pytest.approx(math.pi**4, rel=1e-12)
    # The direction turns by ω T = 2π; no key has a corner.
    assert m.total_turning(v) == pytest.approx(2 * math.pi, rel=1e-9)
    np.testing.assert_allclose(m.velocity_turns(v), 0.0, atol=1e-9)
    np.testing.assert_allclose(m.speed_jumps(v), 0.0, atol=1e-12)
    # Each quarter arc stays inside the box of its two keys (e.g. [0, 2] x [0, 2]).
    keys = circle(np.array([0.0, 1, 2, 3, 4]))[0]
    assert m.overshoot(p, keys) == pytest.approx(0.0, abs=1e-12)


def test_half_circle_turns_by_pi_and_leaves_the_box_of_its_keys():
    # One segment from (2, 0) to (-2, 0) through (0, 2): the box of the keys is the segment
    # y = 0, and the arc leaves it by the radius.
    _, p, v, _ = sampled([0, 2], circle)
    assert m.total_turning(v) == pytest.approx(math.pi, rel=1e-9)
    keys = circle(np.array([0.0, 2.0]))[0]
    assert m.overshoot(p, keys) == pytest.approx(R, rel=1e-12)


# -- a known overshooting curve -----------------------------------------------------------


def test_hermite_segment_overshoots_by_four_twentysevenths():
    # P0 = (0, 0), P1 = (1, 0), per-u tangents T0 = (1, 1), T1 = (1, 0): x(u) = u and
    # y(u) = h10(u) = u (1 - u)², whose maximum is 4/27 at u = 1/3. The box of the keys is
    # the segment y = 0, so the overshoot is 4/27.
    curve = hermite_curve([0, 1], [[0, 0], [1, 0]], [[0, 0], [1, 0]], [[1, 1], [0, 0]])
    smp = curve.sample(97)  # u = 1/3 is sample 32
    assert m.overshoot(smp.position, curve.values) == pytest.approx(4 / 27, rel=1e-12)
    np.testing.assert_allclose(smp.position[0, :, 0], np.linspace(0, 1, 97), atol=1e-15)
    # The report's own sampling (65 per segment) gets it to well within 0.1 %.
    assert measure(curve).values["overshoot"] == pytest.approx(4 / 27, rel=1e-3)


def test_overshoot_is_per_segment_box_not_the_whole_track():
    # A zig-zag that stays inside its overall range but leaves the box of one segment.
    curve = hermite_curve(
        [0, 1, 2], [[0.0], [1.0], [1.0]], [[0.0], [0.0], [0.0]], [[0.0], [1.0], [0.0]]
    )
    # Segment 1 (P = 1 -> 1) with T0 = 1, T1 = 0 rises to 1 + 4/27.
    per = m.segment_overshoot(curve.sample(97).position, curve.values)
    np.testing.assert_allclose(per, [0.0, 4 / 27], atol=1e-12)


# -- keys: speed jumps and direction changes ----------------------------------------------


def test_right_angle_corner_of_a_linear_path():
    curve = linear_curve([0, 1, 2], [[0, 0], [1, 0], [1, 1]])
    smp = curve.sample(9)
    np.testing.assert_allclose(np.degrees(m.velocity_turns(smp.velocity)), [90.0])
    assert math.degrees(m.total_turning(smp.velocity)) == pytest.approx(90.0)
    np.testing.assert_allclose(m.speed_jumps(smp.velocity), [0.0])  # speed 1 on both sides
    assert m.bending_energy(smp.times, smp.acceleration) == 0.0


def test_speed_doubling_at_a_key():
    # Speed 1 for one second, then 2 for one second, in a straight line.
    curve = linear_curve([0, 1, 2], [[0.0, 0], [1, 0], [3, 0]])
    smp = curve.sample(9)
    np.testing.assert_allclose(m.speed_jumps(smp.velocity), [0.5])  # |2 - 1| / 2
    # μ = 1.5, σ - μ = ±0.5 half the time each: CV = 0.5 / 1.5.
    assert m.speed_cv(smp.times, smp.velocity) == pytest.approx(1 / 3, rel=1e-12)
    assert m.total_turning(smp.velocity) == pytest.approx(0.0, abs=1e-12)


def test_speed_cv_weights_by_time_not_by_segment():
    # Speed 1 for 1 s, then 3 for 3 s: μ = (1 + 9) / 4 = 2.5 and the variance is
    # (1 · 1.5² + 3 · 0.5²) / 4 = 0.75 (a per-segment average would give μ = 2, CV = 0.5).
    curve = linear_curve([0, 1, 4], [[0.0], [1.0], [10.0]])
    smp = curve.sample(9)
    assert m.speed_cv(smp.times, smp.velocity) == pytest.approx(math.sqrt(0.75) / 2.5)
    np.testing.assert_allclose(m.speed_jumps(smp.velocity), [2 / 3])


def test_stop_and_reverse_counts_half_a_turn():
    # 0 -> 1 -> 0 with zero tangents: the motion stops at the middle key and goes back.
    curve = hermite_curve([0, 1, 2], [[0.0], [1.0], [0.0]], np.zeros((3, 1)), np.zeros((3, 1)))
    smp = curve.sample(33)
    np.testing.assert_allclose(np.degrees(m.velocity_turns(smp.velocity)), [180.0])
    assert math.degrees(m.total_turning(smp.velocity)) == pytest.approx(180.0)
    np.testing.assert_allclose(m.speed_jumps(smp.velocity), [0.0])  # 0 on both sides


def test_a_curve_that_never_moves_has_no_speed_cv():
    curve = linear_curve([0, 1], [[1.0, 2.0], [1.0, 2.0]])
    smp = curve.sample(9)
    assert math.isnan(m.speed_cv(smp.times, smp.velocity))
    assert m.total_turning(smp.velocity) == 0.0


# -- the integration rule and input checks ------------------------------------------------


def test_simpson_is_exact_for_cubics_on_uneven_segments():
    t = np.array([0.0, 0.5, 2.0, 2.25])
    grid = t[:-1, None] + np.diff(t)[:, None] * np.linspace(0, 1, 5)[None, :]
    f = 4 * grid**3 - grid + 1  # ∫0^2.25 = 2.25⁴ - 2.25²/2 + 2.25
    assert m.integrate(grid, f) == pytest.approx(2.25**4 - 2.25**2 / 2 + 2.25, rel=1e-13)


@pytest.mark.parametrize("count", [2, 4])
def test_sample_counts_must_be_odd_and_at_least_three(count):
    times = np.zeros((2, count))
    with pytest.raises(ValueError, match="m odd"):
        m.speed_cv(times, np.zeros((2, count, 3)))


def test_velocity_shape_must_match_times():
    with pytest.raises(ValueError, match="shape"):
        m.bending_energy(np.zeros((2, 5)), np.zeros((3, 5, 3)))


def test_overshoot_needs_one_more_key_than_segments():
    with pytest.raises(ValueError, match="key_values"):
        m.overshoot(np.zeros((2, 5, 3)), np.zeros((2, 3)))
