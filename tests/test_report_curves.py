"""The report's candidate curves: the file's motion, the rules, and scipy's references."""

from __future__ import annotations

import numpy as np
import pytest

from retime.hermite import evaluate, hermite_slopes
from retime.measures.curve import EVEN, FILE, REFERENCE, SMOOTH
from retime.options import SmoothOptions
from retime.report import PAPER_FRAMES, candidate_curves, evaluate_track, paper_experiment_tracks
from retime.track import CUBIC, LINEAR, STEP, Track


def random_track(rng, n=7, interpolation=LINEAR) -> Track:
    times = np.cumsum(rng.uniform(0.2, 3.0, n))
    values = rng.normal(size=(n, 3))
    return Track("node", "translation", times, values, interpolation)


def test_every_hermite_curve_is_what_retime_hermite_evaluates():
    rng = np.random.default_rng(1)
    track = random_track(rng)
    at = np.concatenate([track.times, rng.uniform(track.times[0], track.times[-1], 200)])
    for opts in (SmoothOptions(), SmoothOptions(continuity="velocity", ends="one-sided")):
        for curve in candidate_curves(track, opts):
            if curve.role in (FILE, REFERENCE):
                continue
            times, ends = track.times, opts.ends
            rule, _, continuity = curve.name.partition("/")
            if curve.role == EVEN:  # the same keys at other times, with even's own tangents
                times, rule, ends, continuity = curve.times, opts.method, "one-sided", "velocity"
                assert not np.array_equal(times, track.times)
                assert (times[0], times[-1]) == (track.times[0], track.times[-1])
            a, b = hermite_slopes(
                times, track.values, rule=rule, ends=ends,
                continuity=continuity or opts.continuity,
            )  # fmt: skip
            want_p, want_v = evaluate(times, track.values, a, b, at)
            got_p, got_v = curve.at(at)
            np.testing.assert_allclose(got_p, want_p, atol=1e-12, err_msg=curve.name)
            np.testing.assert_allclose(got_v, want_v, atol=1e-11, err_msg=curve.name)


def test_sampled_acceleration_is_the_derivative_of_the_sampled_velocity():
    rng = np.random.default_rng(2)
    for curve in candidate_curves(random_track(rng)):
        smp = curve.sample(2001)
        h = smp.times[:, 1:2] - smp.times[:, :1]
        fd = (smp.velocity[:, 2:] - smp.velocity[:, :-2]) / (2 * h[..., None])
        np.testing.assert_allclose(fd, smp.acceleration[:, 1:-1], rtol=1e-5, atol=1e-6)


def test_linear_track_plays_as_numpy_interp():
    rng = np.random.default_rng(3)
    track = random_track(rng)
    at = np.linspace(track.times[0] - 1, track.times[-1] + 1, 301)
    value, _ = evaluate_track(track, at)
    for j in range(3):
        np.testing.assert_allclose(value[:, j], np.interp(at, track.times, track.values[:, j]))


def test_step_track_holds_each_key_until_the_next():
    track = Track("n", "translation", np.array([0.0, 1, 3]), np.array([[0.0], [5], [7]]), STEP)
    value, deriv = evaluate_track(track, [-1, 0, 0.999, 1, 2.9, 3, 4])
    np.testing.assert_array_equal(value[:, 0], [0, 0, 0, 5, 5, 7, 7])
    np.testing.assert_array_equal(deriv, 0.0)


def test_cubicspline_track_plays_its_stored_slopes():
    rng = np.random.default_rng(4)
    base = random_track(rng)
    a, b = rng.normal(size=(2, base.keys, 3))
    track = base.with_slopes(a, b)
    assert track.interpolation == CUBIC
    at = rng.uniform(base.times[0], base.times[-1], 100)
    want = evaluate(base.times, base.values, a, b, at)
    got = evaluate_track(track, at)
    np.testing.assert_allclose(got[0], want[0], atol=1e-12)
    np.testing.assert_allclose(got[1], want[1], atol=1e-11)


def test_single_key_track_is_constant():
    track = Track("n", "translation", np.array([2.0]), np.array([[1.0, 2, 3]]))
    value, deriv = evaluate_track(track, [0, 2, 5])
    np.testing.assert_array_equal(value, [[1, 2, 3]] * 3)
    np.testing.assert_array_equal(deriv, 0.0)


def test_natural_spline_is_c2_with_zero_curvature_at_the_ends():
    track = paper_experiment_tracks(PAPER_FRAMES[1])[0]
    curve = next(c for c in candidate_curves(track) if c.name == "natural-spline")
    smp = curve.sample(5)
    np.testing.assert_allclose(smp.acceleration[0, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(smp.acceleration[-1, -1], 0.0, atol=1e-12)
    np.testing.assert_allclose(smp.acceleration[:-1, -1], smp.acceleration[1:, 0], atol=1e-12)
    np.testing.assert_allclose(smp.velocity[:-1, -1], smp.velocity[1:, 0], atol=1e-12)


def test_pchip_is_monotone_between_keys():
    track = paper_experiment_tracks(PAPER_FRAMES[1])[0]
    curve = next(c for c in candidate_curves(track) if c.name == "pchip")
    smp = curve.sample(65)
    lo = np.minimum(track.values[:-1], track.values[1:])[:, None]
    hi = np.maximum(track.values[:-1], track.values[1:])[:, None]
    assert ((smp.position >= lo - 1e-12) & (smp.position <= hi + 1e-12)).all()


def test_curves_of_the_default_options():
    curves = candidate_curves(paper_experiment_tracks()[0])
    names = [c.name for c in curves]
    assert names == [
        "file", "frame-aware", "centripetal", "catmull-rom", "frame-aware/velocity", "even",
        "natural-spline", "pchip",
    ]  # fmt: skip
    assert [c.name for c in curves if c.role == SMOOTH] == ["frame-aware"]
    assert curves[0].label == "as file (LINEAR)"


def test_curves_follow_the_options():
    opts = SmoothOptions(method="centripetal", continuity="velocity")
    curves = candidate_curves(paper_experiment_tracks()[0], opts)
    names = [c.name for c in curves]
    assert [c.name for c in curves if c.role == SMOOTH] == ["centripetal/velocity"]
    assert "centripetal/shape" in names and "frame-aware/velocity" in names


def test_paper_experiment_matches_the_worked_example():
    even, uneven = paper_experiment_tracks(PAPER_FRAMES)
    np.testing.assert_array_equal(even.times, [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(uneven.times, [0, 10, 15, 40, 45, 60])
    np.testing.assert_array_equal(even.values[:, 1], [1, 1, 2, 2, 3, 3])
    assert even.interpolation == LINEAR and even.components == 3
    # docs/method.md, "Worked example": the frame-aware out-tangents b_1..b_4 at uneven frames are
    # the linear coefficients of segments 1..4.
    fa = next(c for c in candidate_curves(uneven) if c.name == "frame-aware")
    b = fa.coeffs[2, 1:5, :2]
    want = [[0.2, 0.108643], [0.04, 0.026113], [0.2, 0.130563], [0.066667, 0.039528]]
    np.testing.assert_allclose(b, want, atol=1e-6)


def test_paper_experiment_frames_must_be_six():
    with pytest.raises(ValueError, match="6 key frames"):
        paper_experiment_tracks([1, 2, 3])


def test_a_curve_needs_two_keys():
    track = Track("n", "translation", np.array([0.0]), np.array([[1.0, 2, 3]]))
    with pytest.raises(ValueError, match="at least 2 keys"):
        candidate_curves(track)
