"""Tests of retime.hermite.playback: each piece against an independent form of its formula."""

from __future__ import annotations

import numpy as np
import pytest

from retime.hermite import evaluate
from retime.hermite.playback import (
    SLERP_STRAIGHT,
    as_stored,
    hermite_basis,
    hermite_basis_derivative,
    power_coefficients,
    rotation_angle_of_units,
    slerp,
    vector_angle,
)

U = np.linspace(0.0, 1.0, 101)


def test_basis_is_the_gltf_cubic_spline_basis() -> None:
    h00, h01, h10, h11 = hermite_basis(U)
    np.testing.assert_allclose(h00, 2 * U**3 - 3 * U**2 + 1, atol=1e-15)
    np.testing.assert_allclose(h01, -2 * U**3 + 3 * U**2, atol=1e-15)
    np.testing.assert_allclose(h10, U**3 - 2 * U**2 + U, atol=1e-15)
    np.testing.assert_allclose(h11, U**3 - U**2, atol=1e-15)
    # the end conditions that define it: values and derivatives at u = 0 and 1
    ends = np.array([0.0, 1.0])
    assert np.array(hermite_basis(ends)).tolist() == [[1, 0], [0, 1], [0, 0], [0, 0]]
    assert np.array(hermite_basis_derivative(ends)).tolist() == [[0, 0], [0, 0], [1, 0], [0, 1]]


def test_basis_derivative_is_the_derivative() -> None:
    h = 1e-6
    u = np.linspace(0.01, 0.99, 50)
    numeric = (np.array(hermite_basis(u + h)) - np.array(hermite_basis(u - h))) / (2 * h)
    np.testing.assert_allclose(np.array(hermite_basis_derivative(u)), numeric, atol=1e-8)


def test_power_form_plays_the_same_curve() -> None:
    rng = np.random.default_rng(3)
    t = np.array([0.0, 0.7, 2.0])
    v, a, b = rng.normal(size=(3, 3, 2))
    dt = np.diff(t)[:, None]
    c3, c2, c1, c0 = power_coefficients(dt, np.diff(v, axis=0), b[:-1], a[1:], v[:-1])
    at = np.array([0.1, 0.5, 1.3, 1.9])
    seg = np.searchsorted(t, at) - 1
    s = (at - t[seg])[:, None]
    value = ((c3[seg] * s + c2[seg]) * s + c1[seg]) * s + c0[seg]
    np.testing.assert_allclose(value, evaluate(t, v, a, b, at)[0], atol=1e-12)


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([np.sin(angle / 2)[:, None] * axis, np.cos(angle / 2)[:, None]], axis=1)


def test_slerp_turns_at_a_constant_rate_the_short_way() -> None:
    axis = np.array([1.0, 2.0, -0.5])
    u = np.linspace(0.0, 1.0, 11)
    p0 = _axis_angle(axis, np.full(u.size, 0.2))
    p1 = _axis_angle(axis, np.full(u.size, 1.4))
    expected = _axis_angle(axis, 0.2 + 1.2 * u)
    np.testing.assert_allclose(slerp(p0, p1, u), expected, atol=1e-15)
    # -p1 is the same rotation: the result is the same (the shorter way round)
    np.testing.assert_allclose(slerp(p0, -p1, u), expected, atol=1e-15)


def test_slerp_straight_below_the_threshold_is_the_same_numbers() -> None:
    axis = np.array([0.0, 0.0, 1.0])
    u = np.linspace(0.0, 1.0, 7)
    tiny = 0.5 * SLERP_STRAIGHT  # a rotation by 2 tiny: the 4-vectors are tiny apart
    p0 = _axis_angle(axis, np.zeros(u.size))
    p1 = _axis_angle(axis, np.full(u.size, 2 * tiny))
    np.testing.assert_allclose(slerp(p0, p1, u), _axis_angle(axis, 2 * tiny * u), atol=1e-17)
    # equal keys: exactly the key, no 0 / 0
    assert np.array_equal(slerp(p0, p0, u), p0)


def test_angles() -> None:
    axis = np.array([0.3, -1.0, 0.2])
    p = _axis_angle(axis, np.array([0.1, 0.1, 0.1]))
    q = _axis_angle(axis, np.array([0.1, 0.6, 0.1 + 2 * np.pi]))  # the last is -p
    np.testing.assert_allclose(rotation_angle_of_units(p, q), [0.0, 0.5, 0.0], atol=1e-12)
    assert rotation_angle_of_units(p, p).tolist() == [0.0, 0.0, 0.0]
    e = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    f = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    np.testing.assert_allclose(vector_angle(e, f), [0.0, np.pi / 2, np.pi], atol=1e-15)


def test_as_stored() -> None:
    x = np.array([0.1, 1e39])
    r = as_stored(x, np.dtype(np.float32))
    assert r.dtype == np.float64
    assert r[0] == float(np.float32(0.1))
    assert r[1] == np.inf
    assert as_stored(x, np.dtype(np.float64)).tolist() == x.tolist()


@pytest.mark.parametrize("u", [0.0, 0.25, 1.0])
def test_basis_sums_to_one(u: float) -> None:
    h00, h01, _, _ = hermite_basis(np.array([u]))
    assert (h00 + h01).tolist() == [1.0]
