"""Tests of key reduction, retime.hermite.fit.

The tolerance is checked here independently of the module: the fit's keys are rounded to
float32 by hand and played with ``retime.hermite.evaluate`` (cubic), ``numpy.interp``
(linear) or by holding keys (step); rotation angles come from rotation matrices.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from retime.hermite import evaluate
from retime.hermite.fit import (
    Fit,
    ToleranceError,
    align_hemispheres,
    best_fit,
    collapse_step,
    fit_hermite,
    fit_hermite_many,
    fit_linear,
    fit_linear_many,
    fit_rule,
    player_error,
    rotation_angle,
    search,
    solve_tridiagonal,
)
from retime.track import CUBIC, LINEAR, STEP

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FPS = 30.0


def f32(x: np.ndarray) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).astype(np.float32).astype(np.float64)


def frame_times(n: int) -> np.ndarray:
    """Sample times at 30 fps, as float32 seconds (what a glTF file holds)."""
    return f32(np.arange(n) / FPS)


def played(times: np.ndarray, fit: Fit) -> np.ndarray:
    """The fit as a float32 player plays it at ``times``, not using retime.hermite.fit."""
    tk, vk = f32(fit.times), f32(fit.values)
    if fit.keys == 1:
        return np.broadcast_to(vk[0], (times.size, vk.shape[1]))
    if fit.interpolation == CUBIC:
        return evaluate(tk, vk, f32(fit.in_slopes), f32(fit.out_slopes), times)[0]
    if fit.interpolation == LINEAR:
        return np.stack([np.interp(times, tk, vk[:, c]) for c in range(vk.shape[1])], axis=1)
    held = np.clip(np.searchsorted(tk, times, side="right") - 1, 0, fit.keys - 1)
    return vk[held]


def distance_error(times: np.ndarray, values: np.ndarray, fit: Fit) -> np.ndarray:
    return np.linalg.norm(played(times, fit) - values, axis=1)


def matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(n, 3, 3)`` of unit quaternions ``(x, y, z, w)``."""
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    ).transpose(2, 0, 1)


def matrix_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle of the rotation ``R_a R_b^T``: ``acos((trace - 1) / 2)`` (fine away from 0)."""
    r = matrix(a) @ np.swapaxes(matrix(b), 1, 2)
    return np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1, 1))


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    if q0 @ q1 < 0:
        q1 = -q1
    phi = np.arccos(np.clip(q0 @ q1, -1, 1))
    return (np.sin((1 - u) * phi)[:, None] * q0 + np.sin(u * phi)[:, None] * q1) / np.sin(phi)


# ---------------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------------


@st.composite
def smooth_curves(draw):
    """A sum of sines per component, sampled at every frame: smooth, not piecewise cubic."""
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(2, 400))
    k = draw(st.integers(1, 4))
    rng = np.random.default_rng(seed)
    t = frame_times(n)
    amp = rng.uniform(0.1, 5.0, (3, k))
    freq = rng.uniform(0.05, 3.0, (3, k))
    phase = rng.uniform(0, 2 * np.pi, (3, k))
    values = (amp * np.sin(freq * t[:, None, None] + phase)).sum(axis=1)
    tol = draw(st.sampled_from([1e-4, 1e-3, 1e-2]))
    return t, values, tol


@st.composite
def c1_cubics(draw):
    """A C¹ cubic Hermite curve through K keys on the frame grid, sampled at every frame.

    Keys are at least 4 frames apart (a cubic with free end slopes fits any two samples, so
    closer keys are not recoverable), and the second derivative jumps at every interior key
    by enough that one frame past it is far beyond the tolerance.
    """
    seed = draw(st.integers(0, 2**32 - 1))
    knots = draw(st.integers(2, 8))
    rng = np.random.default_rng(seed)
    gaps = rng.integers(4, 60, knots - 1)
    frames = np.concatenate([[0], np.cumsum(gaps)])
    kt = f32(frames / FPS)
    kv = rng.uniform(-1.0, 1.0, (knots, 3))
    km = rng.uniform(-3.0, 3.0, (knots, 3))
    t = frame_times(frames[-1] + 1)
    values = evaluate(kt, kv, km, km, t)[0]
    dt = np.diff(kt)[:, None]
    chord = np.diff(kv, axis=0) / dt
    start = (6 * chord - 4 * km[:-1] - 2 * km[1:]) / dt  # f'' at the start of each segment
    end = (-6 * chord + 2 * km[:-1] + 4 * km[1:]) / dt  # and at its end
    jump = np.linalg.norm(start[1:] - end[:-1], axis=1)
    tol = 1e-4
    assume(jump.size == 0 or jump.min() * (1 / FPS) ** 2 / 2 > 50 * tol)
    return t, values, frames, tol


# ---------------------------------------------------------------------------------------------
# fit_hermite
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(smooth_curves())
def test_hermite_meets_tolerance_at_player_precision(curve):
    t, values, tol = curve
    fit = fit_hermite(t, values, tol)
    error = distance_error(t, values, fit)
    assert error.max() <= tol
    assert fit.max_error == pytest.approx(error.max(), rel=1e-6, abs=1e-12)
    assert fit.interpolation == CUBIC
    np.testing.assert_array_equal(fit.in_slopes, fit.out_slopes)  # one slope per key
    assert fit.indices[0] == 0
    assert fit.keys == 1 or fit.indices[-1] == t.size - 1
    np.testing.assert_array_equal(fit.times, t[fit.indices])
    np.testing.assert_array_equal(fit.values, values[fit.indices])


@SETTINGS
@given(c1_cubics())
def test_hermite_recovers_the_keys_of_a_c1_cubic(curve):
    t, values, frames, tol = curve
    fit = fit_hermite(t, values, tol)
    np.testing.assert_array_equal(fit.indices, frames)
    assert distance_error(t, values, fit).max() <= tol
    # reducing the output again (its keys + its own curve between them) changes nothing
    again_values = evaluate(fit.times, fit.values, fit.in_slopes, fit.out_slopes, t)[0]
    again_values[fit.indices] = fit.values
    again = fit_hermite(t, again_values, tol, candidates=fit.indices)
    np.testing.assert_array_equal(again.indices, fit.indices)
    np.testing.assert_allclose(again.in_slopes, fit.in_slopes, rtol=1e-6, atol=1e-6)


@SETTINGS
@given(smooth_curves())
def test_hermite_reducing_its_own_output_keeps_or_drops_keys(curve):
    t, values, tol = curve
    fit = fit_hermite(t, values, tol)
    assume(fit.keys > 1)
    # the output as a CUBIC input: its keys plus interior samples of its own curve
    again_values = evaluate(fit.times, fit.values, fit.in_slopes, fit.out_slopes, t)[0]
    again_values[fit.indices] = fit.values
    again = fit_hermite(t, again_values, tol, candidates=fit.indices)
    # Not always the same keys: the output's own curve is smoother than the input, and the
    # search may then reach past a key. It never needs more, nor other keys.
    assert set(again.indices) <= set(fit.indices)
    assert distance_error(t, again_values, again).max() <= tol
    np.testing.assert_array_equal(again.in_slopes, again.out_slopes)


def test_hermite_keeps_keys_among_candidates():
    t = frame_times(200)
    values = np.stack([np.sin(3 * t), np.cos(5 * t), t * t], axis=1)
    candidates = np.arange(0, 200, 7)
    fit = fit_hermite(t, values, 2e-3, candidates=candidates)
    assert set(fit.indices) <= set(candidates) | {199}
    assert distance_error(t, values, fit).max() <= 2e-3
    mask = np.zeros(200, dtype=bool)
    mask[candidates] = True
    assert fit_hermite(t, values, 2e-3, candidates=mask).indices.tolist() == fit.indices.tolist()
    # noise between the candidates cannot be followed: said, not looped over
    noisy = values + np.random.default_rng(3).normal(0, 0.01, values.shape)
    with pytest.raises(ToleranceError, match="every candidate a key"):
        fit_hermite(t, noisy, 2e-3, candidates=candidates)


def test_hermite_batched_equals_one_by_one():
    rng = np.random.default_rng(4)
    tracks = []
    for n in (2, 3, 50, 300, 1):
        t = frame_times(n)
        tracks.append((t, np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)))
    tracks.append((frame_times(40), np.ones((40, 3))))
    many = fit_hermite_many(tracks, 1e-3)
    for (t, v), fit in zip(tracks, many, strict=True):
        one = fit_hermite(t, v, 1e-3)
        np.testing.assert_array_equal(fit.indices, one.indices)
        assert distance_error(t, v, fit).max() <= 1e-3


@pytest.mark.parametrize("metric", ["distance", "angle"])
@pytest.mark.parametrize("fit_many", [fit_hermite_many, fit_linear_many])
def test_search_in_lanes_finds_the_keys_of_one_search(monkeypatch, metric, fit_many):
    """The greedy search walks long tracks in lanes from many starts and joins them where
    they meet: the keys are those of one walk from the track's start, whatever the lanes."""
    rng = np.random.default_rng(12)
    tracks, candidates = [], []
    for n in (700, 40, 1500):
        t = frame_times(n)
        # smooth motion with bends of every size: reaches vary, so lanes meet late or early
        steps = rng.normal(0, 1, (n, 4)) * rng.choice([0.002, 0.02], (n, 1))
        values = np.cumsum(np.cumsum(steps, axis=0), axis=0) * 0.01
        if metric == "angle":
            values[:, 3] += 1.0
            values /= np.linalg.norm(values, axis=1, keepdims=True)
        else:
            values = values[:, :3]
        tracks.append((t, values))
        candidates.append(rng.random(n) < 0.8)
    tol = 2e-3
    kw = {"metric": metric, "candidates": candidates}
    monkeypatch.setattr(search, "LANE_CANDIDATES", 1 << 30)
    monkeypatch.setattr(search, "LINEAR_LANE_CANDIDATES", 1 << 30)
    one_walk = fit_many(tracks, tol, **kw)
    for lane in (3, 17, 64):
        monkeypatch.setattr(search, "LANE_CANDIDATES", lane)
        monkeypatch.setattr(search, "LINEAR_LANE_CANDIDATES", lane)
        for a, b in zip(one_walk, fit_many(tracks, tol, **kw), strict=True):
            np.testing.assert_array_equal(a.indices, b.indices)
            assert a.max_error == b.max_error
    assert sum(f.keys for f in one_walk) < sum(t.size for t, _ in tracks) // 2


def test_tolerance_below_float32_is_an_error():
    t = frame_times(10)
    values = np.full((10, 1), 1.0 + 1e-9) + np.arange(10)[:, None] * 0.1
    with pytest.raises(ToleranceError, match="tolerance"):
        fit_hermite(t, values, 1e-12)


def test_solve_tridiagonal_matches_dense():
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 4, 5, 8, 9, 31, 64):
        off = rng.normal(size=n - 1)
        diag = np.abs(np.r_[off, 0]) + np.abs(np.r_[0, off]) + rng.uniform(0.1, 1, n)
        dense = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
        rhs = rng.normal(size=(n, 2))
        np.testing.assert_allclose(solve_tridiagonal(diag, off, rhs), np.linalg.solve(dense, rhs))


# ---------------------------------------------------------------------------------------------
# Rotations
# ---------------------------------------------------------------------------------------------


def test_rotation_angle_is_zero_for_equal_float32_quaternions():
    q = f32(random_quaternions(np.random.default_rng(6), 100))
    np.testing.assert_array_equal(rotation_angle(q, q), 0.0)
    np.testing.assert_array_equal(rotation_angle(q, -q), 0.0)


def test_rotation_angle_matches_arccos_and_matrices():
    rng = np.random.default_rng(7)
    a = random_quaternions(rng, 200)
    b = random_quaternions(rng, 200)
    theta = rotation_angle(a, b)
    np.testing.assert_allclose(theta, 2 * np.arccos(np.abs(np.einsum("ij,ij->i", a, b))))
    np.testing.assert_allclose(theta, matrix_angle(a, b), atol=1e-7)


def test_align_hemispheres():
    rng = np.random.default_rng(8)
    q = random_quaternions(rng, 50)
    aligned = align_hemispheres(q)
    assert (np.einsum("ij,ij->i", aligned[1:], aligned[:-1]) >= 0).all()
    np.testing.assert_allclose(np.abs(aligned), np.abs(q))
    np.testing.assert_array_equal(aligned[0], q[0])


@pytest.mark.parametrize("flip", [False, True])
def test_slerped_rotation_reduces_within_angle(flip):
    rng = np.random.default_rng(9)
    keys = random_quaternions(rng, 6)
    keys = align_hemispheres(keys)
    for i in range(1, 6):  # keep neighbouring keys less than 90° apart
        keys[i] = keys[i - 1] + 0.6 * (keys[i] - keys[i - 1])
        keys[i] /= np.linalg.norm(keys[i])
    q = np.concatenate([slerp(keys[i], keys[i + 1], np.linspace(0, 1, 40)[:-1]) for i in range(5)])
    q = np.concatenate([q, keys[-1:]])
    t = frame_times(q.shape[0])
    if flip:
        q[rng.random(q.shape[0]) < 0.3] *= -1
    tol = 1e-3
    for fit in (fit_hermite(t, q, tol, metric="angle"), fit_linear(t, q, tol, metric="angle")):
        assert fit.keys < q.shape[0] // 4
        assert (np.einsum("ij,ij->i", fit.values[1:], fit.values[:-1]) >= 0).all()
        if fit.interpolation == CUBIC:
            angle = matrix_angle(played(t, fit), q)
            assert angle.max() <= tol + 1e-6  # matrices read acos of ~1 coarsely
        assert fit.max_error <= tol
        assert player_error(t, q, fit, metric="angle").max() == pytest.approx(fit.max_error)
    linear = fit_linear(t, q, tol, metric="angle")
    assert linear.keys <= 6 + 2  # the slerp keys themselves (float32 rounding aside)


# ---------------------------------------------------------------------------------------------
# LINEAR, STEP, constants
# ---------------------------------------------------------------------------------------------


def test_linear_removes_collinear_keys_and_keeps_held_ones():
    t = np.array([0, 1, 2, 3, 4, 5, 6, 7.0])
    v = np.array([0, 1, 2, 2, 2, 2, 4, 6.0])[:, None]
    fit = fit_linear(t, v, 1e-6)
    assert fit.indices.tolist() == [0, 2, 5, 7]
    assert fit.in_slopes is None and fit.out_slopes is None
    assert distance_error(t, v, fit).max() <= 1e-6
    assert fit.bytes == 4 * 4 * (1 + 1)


def test_step_runs_collapse():
    t = np.arange(7.0)
    v = np.array([[0, 0], [0, 0], [1, 0], [1, 0], [1, 0], [0, 0], [0, 0.0]])
    fit = collapse_step(t, v)
    assert fit.indices.tolist() == [0, 2, 5, 6]
    assert fit.interpolation == STEP
    np.testing.assert_array_equal(played(t, fit), v)
    assert best_fit(t, v, 1.0, interpolation_of_input=STEP).interpolation == STEP


@pytest.mark.parametrize("kind", ["hermite", "linear", "step", "rule"])
def test_constant_track_is_one_key(kind):
    t = frame_times(30)
    v = np.tile([1.5, -2.0, 0.25], (30, 1))
    fit = {
        "hermite": lambda: fit_hermite(t, v, 1e-6),
        "linear": lambda: fit_linear(t, v, 1e-6),
        "step": lambda: collapse_step(t, v),
        "rule": lambda: fit_rule(t, v, 1e-6),
    }[kind]()
    assert fit.keys == 1 and fit.indices.tolist() == [0]
    assert distance_error(t, v, fit).max() == 0.0 == fit.max_error
    assert player_error(t, v, fit).max() == 0.0


def test_nearly_constant_is_one_cubic_key_but_not_one_linear_key():
    t = frame_times(30)
    v = np.ones((30, 1)) + 1e-5 * np.sin(np.arange(30))[:, None]
    assert fit_hermite(t, v, 1e-4).keys == 1
    assert fit_linear(t, v, 1e-4).keys == 2
    best = best_fit(t, v, 1e-4, interpolation_of_input=CUBIC)
    assert best.keys == 1 and best.interpolation == LINEAR  # cheapest way to hold a value


@pytest.mark.parametrize("n", [1, 2])
def test_tiny_tracks(n):
    t = np.arange(n, dtype=float)
    v = np.arange(n * 3, dtype=float).reshape(n, 3)
    for fit in (fit_hermite(t, v, 1e-6), fit_linear(t, v, 1e-6), fit_rule(t, v, 1e-6)):
        assert fit.indices.tolist() == list(range(n))
        assert distance_error(t, v, fit).max() == 0.0


def test_best_fit_picks_the_fewest_bytes():
    t = frame_times(300)
    line = np.stack([np.arange(300.0), 2 * np.arange(300.0)], axis=1) / 100
    best = best_fit(t, line, 1e-4)
    assert best.interpolation == LINEAR and best.keys == 2
    curve = np.stack([np.sin(t), np.cos(2 * t)], axis=1)
    cubic = fit_hermite(t, curve, 1e-4)
    best = best_fit(t, curve, 1e-4)
    assert best.bytes <= cubic.bytes and best.bytes <= fit_linear(t, curve, 1e-4).bytes
    assert distance_error(t, curve, best).max() <= 1e-4


# ---------------------------------------------------------------------------------------------
# fit_rule
# ---------------------------------------------------------------------------------------------


@SETTINGS
@given(
    smooth_curves(), st.sampled_from(["zero", "one-sided"]), st.sampled_from(["shape", "velocity"])
)
def test_rule_frame_aware_meets_tolerance(curve, ends, continuity):
    t, values, tol = curve
    fit = fit_rule(t, values, tol, rule="frame-aware", ends=ends, continuity=continuity)
    assert distance_error(t, values, fit).max() <= tol
    assert fit.max_error <= tol


# ---------------------------------------------------------------------------------------------
# Bad inputs
# ---------------------------------------------------------------------------------------------

T3 = np.array([0.0, 1.0, 2.0])
V3 = np.zeros((3, 2))


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: fit_hermite(T3, V3, -1.0), "tolerance"),
        (lambda: fit_hermite(T3, V3, float("nan")), "tolerance"),
        (lambda: fit_hermite(T3, V3, "x"), "tolerance"),
        (lambda: fit_hermite([0.0, 2.0, 1.0], V3, 1e-3), "times"),
        (lambda: fit_hermite([[0.0, 1.0, 2.0]], V3[None], 1e-3), "times"),
        (lambda: fit_hermite(T3, np.zeros((2, 2)), 1e-3), "values"),
        (lambda: fit_hermite(T3, [[0, 0], [np.inf, 0], [0, 0]], 1e-3), "values"),
        (lambda: fit_hermite(T3, V3, 1e-3, metric="cosine"), "metric"),
        (lambda: fit_hermite(T3, V3, 1e-3, metric="angle"), "values"),
        (lambda: fit_hermite(T3, np.zeros((3, 4)), 1e-3, metric="angle"), "values"),
        (lambda: fit_hermite(T3, V3, 1e-3, stored_as=np.int32), "stored_as"),
        (lambda: fit_hermite(T3, V3, 1e-3, candidates=[0, 5]), "candidates"),
        (lambda: fit_hermite(T3, V3, 1e-3, candidates=[True, False]), "candidates"),
        (lambda: fit_hermite(T3, V3, 1e-3, candidates=[0.5]), "candidates"),
        (lambda: fit_rule(T3, V3, 1e-3, rule="bezier"), "rule"),
        (lambda: fit_rule(T3, V3, 1e-3, ends="loop"), "ends"),
        (lambda: fit_rule(T3, V3, 1e-3, continuity="c2"), "continuity"),
        (lambda: fit_linear(T3, V3, 1e-3, metric=None), "metric"),
        (lambda: best_fit(T3, V3, 1e-3, interpolation_of_input="CUBIC"), "interpolation"),
        (lambda: best_fit(T3, V3, 1e-3, tangents="bezier"), "tangents"),
        (lambda: collapse_step(T3, np.zeros(3)), "values"),
        (lambda: player_error(T3, np.zeros((3, 3)), fit_linear(T3, V3, 1.0)), "values"),
        (lambda: align_hemispheres(np.zeros((3, 3))), "quaternions"),
        (lambda: fit_hermite_many([(T3, V3)], 1e-3, candidates=[None, None]), "candidates"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=f"`{name}"):
        call()
