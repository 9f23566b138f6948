"""The component-wise (1-D) forms of the key search's arithmetic against the row forms.

The rotation window tests and the player check work on one component at a time (no
``(n, 4)`` gathers); their numbers must be those of the row forms in
:mod:`retime.hermite.playback` and :func:`retime.hermite.fit.checks.error_of` to the last
bit, since a last bit can move a key. The cubic window test is checked against an
independent least-squares solution.
"""

from __future__ import annotations

import numpy as np
import pytest

from retime.hermite.fit import batch, search
from retime.hermite.fit.checks import angle_error_columns, dot4, error_of, norm4
from retime.hermite.playback import norm, slerp, unit


def _columns(x: np.ndarray) -> list[np.ndarray]:
    return [np.ascontiguousarray(x[:, c]) for c in range(x.shape[1])]


@pytest.mark.parametrize("n", [1, 2, 7, 33, 1000, 10_007])
def test_dot_and_norm_of_four_columns_are_the_row_forms(n):
    rng = np.random.default_rng(n)
    x = rng.standard_normal((n, 4)) * rng.uniform(1e-6, 1e3, (n, 1))
    y = rng.standard_normal((n, 4))
    np.testing.assert_array_equal(dot4(_columns(x), _columns(y)), np.einsum("ij,ij->i", x, y))
    np.testing.assert_array_equal(norm4(*_columns(x)), norm(x))


@pytest.mark.parametrize("n", [1, 5, 1000])
def test_angle_error_of_columns_is_error_of(n):
    rng = np.random.default_rng(100 + n)
    played = rng.standard_normal((n, 4))
    ref = unit(played + 1e-4 * rng.standard_normal((n, 4)))
    refc = np.ascontiguousarray(ref.T)
    expected = error_of(played, ref, "angle")
    np.testing.assert_array_equal(angle_error_columns(_columns(played), refc), expected)
    rows = rng.permutation(n)
    np.testing.assert_array_equal(
        angle_error_columns(_columns(played[rows]), refc, rows), expected[rows]
    )


def test_slerp_of_windows_is_slerp_per_sample():
    rng = np.random.default_rng(7)
    count = 300
    p0 = unit(rng.standard_normal((count, 4)))
    # far apart, near (below SLERP_STRAIGHT), equal and opposite ends
    p1 = unit(
        p0 + rng.choice([1.0, 1e-3, 1e-12, 0.0], (count, 1)) * rng.standard_normal((count, 4))
    )
    p1[::7] *= -1.0
    lengths = rng.integers(1, 9, count)
    w = np.repeat(np.arange(count), lengths)
    u = rng.uniform(0.0, 1.0, w.size)
    got = search._slerp_windows(_columns(p0), _columns(p1), w, u)
    np.testing.assert_array_equal(np.stack(got, axis=1), slerp(p0[w], p1[w], u))


def test_cubic_window_error_is_the_least_squares_segment():
    """The worst error of the one cubic segment with both end slopes free, against
    ``numpy.linalg.lstsq`` on each window (the end values fixed, two unknown slopes; at
    least four interior samples, where the ridge of the normal equations is negligible)."""
    rng = np.random.default_rng(3)
    n = 400
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) / 30.0
    v = np.stack([np.sin(t * f + p) for f, p in rng.uniform(0.5, 4.0, (3, 2))], axis=1)
    tr = batch.concatenate([(t, v, np.ones(n, bool))], 1e-4, "distance", np.dtype("float32"))
    a = np.sort(rng.choice(n - 40, 60, replace=False))
    b = a + rng.integers(5, 40, a.size)
    got = search.cubic_window_error(tr, a, b)
    for i, (lo, hi) in enumerate(zip(a, b, strict=True)):
        dt = t[hi] - t[lo]
        x = (t[lo : hi + 1] - t[lo]) / dt
        h01 = 3 * x**2 - 2 * x**3
        basis = np.stack([(x**3 - 2 * x**2 + x) * dt, (x**3 - x**2) * dt], axis=1)
        r = v[lo : hi + 1] - (1 - h01)[:, None] * v[lo] - h01[:, None] * v[hi]
        slopes = np.linalg.lstsq(basis, r, rcond=None)[0]
        worst = np.linalg.norm(r - basis @ slopes, axis=1).max()
        assert got[i] == pytest.approx(worst, rel=1e-6, abs=1e-10)
