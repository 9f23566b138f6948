"""The blocked arithmetic of ``even`` gives the numbers of the whole-array formulas, bit for bit.

``even`` measures long tracks a block of segments at a time, one velocity component at a
time, in arrays it reuses (retime.hermite.even, retime.operations.even.speed_cvs), and the
metrics sum their Simpson weights a few hundred rows a product. These are speed-ups only:
each test writes the formula out over the whole track at once, as the module did before, and
requires the same floats (``assert_array_equal``), so that outputs stay byte-identical.
"""

from __future__ import annotations

import numpy as np
import pytest

from retime.hermite import even, hermite_slopes
from retime.hermite.even import (
    derivative_planes,
    even_times,
    plane_lengths,
    segment_derivatives,
    segment_lengths,
)
from retime.hermite.playback import hermite_basis_derivative
from retime.hermite.rules import chord_length
from retime.measures import metrics
from retime.operations import even as even_op

EVEN_TANGENTS = {"ends": "one-sided", "continuity": "velocity"}


def _track(rng: np.random.Generator, tracks: int, keys: int) -> tuple[np.ndarray, ...]:
    """Uneven times, a smooth path with a repeated value (zero chords: the rescaled lengths)."""
    t = np.cumsum(rng.uniform(0.5, 1.5, (tracks, keys)), axis=1) / 30.0
    v = np.cumsum(rng.normal(0, 1, (tracks, keys, 3)), axis=1)
    v[:, 5] = v[:, 4]  # a pause
    a, b = hermite_slopes(t, v, **EVEN_TANGENTS)
    return t, v, a, b


def _old_lengths(t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The arc lengths as one product over whole tracks: chord_length(dP/du) @ weights."""
    u, w = even._gauss()
    return chord_length(segment_derivatives(t, v, a, b, u)) @ w


def _old_speed_cv(t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """speed_cv of one whole track sampled at once, the velocities of all its samples held."""
    m = metrics.samples_per_segment(t.size - 1)
    u = np.linspace(0.0, 1.0, m)
    dt = np.diff(t)[:, None]
    at = t[:-1, None] + dt * u
    velocity = segment_derivatives(t[None], v[None], a[None], b[None], u)[0] / dt[..., None]
    speed = np.linalg.norm(velocity, axis=-1)
    w = np.ones(m)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    h = (at[:, -1] - at[:, 0]) / (m - 1)
    duration = float(at[-1, -1] - at[0, 0])
    mean = float(np.sum(h / 3.0 * (speed @ w))) / duration
    var = float(np.sum(h / 3.0 * (((speed - mean) ** 2) @ w))) / duration
    return float(np.sqrt(max(var, 0.0)) / mean)


def test_derivative_planes_are_the_segment_derivatives() -> None:
    t, v, a, b = _track(np.random.default_rng(1), 3, 200)
    u, _ = even._gauss()
    basis = np.stack(hermite_basis_derivative(u)[1:])
    planes = derivative_planes(t, v, a, b, basis)
    whole = segment_derivatives(t, v, a, b, u)
    np.testing.assert_array_equal(np.stack(planes, axis=-1), whole)
    np.testing.assert_array_equal(plane_lengths(planes), chord_length(whole))


@pytest.mark.parametrize("keys", [300, 3 * (even.BLOCK // 32) + 77])
def test_segment_lengths_equal_one_product_over_the_whole_track(keys: int) -> None:
    """Short tracks many at once, long ones a block of segments at a time: the same floats."""
    t, v, a, b = _track(np.random.default_rng(2), 2, keys)
    np.testing.assert_array_equal(segment_lengths(t, v, a, b), _old_lengths(t, v, a, b))


def test_tiny_and_huge_paths_are_measured_without_under_or_overflow() -> None:
    t, v, a, b = _track(np.random.default_rng(3), 1, 50)
    for scale in (1e-170, 1e170):
        got = segment_lengths(t, v * scale, a * scale, b * scale)
        np.testing.assert_array_equal(got, _old_lengths(t, v * scale, a * scale, b * scale))
        assert got[0, 4] == 0 and (np.delete(got[0], 4) > 0).all()  # the pause: no length


def test_a_long_tracks_speed_cv_is_the_whole_tracks() -> None:
    """speed_cvs makes a long track's speeds a block at a time (never its velocities)."""
    keys = even_op.SAMPLE_BLOCK // 9 + 2 * even_op.SEGMENT_BLOCK + 33
    t, v, a, b = _track(np.random.default_rng(4), 2, keys)
    assert (keys - 1) * metrics.samples_per_segment(keys - 1) > even_op.SAMPLE_BLOCK
    got = even_op.speed_cvs(t, v, a, b)
    want = [_old_speed_cv(t[i], v[i], a[i], b[i]) for i in range(2)]
    np.testing.assert_array_equal(got, want)


def test_a_short_tracks_speed_cv_is_the_formula() -> None:
    t, v, a, b = _track(np.random.default_rng(5), 4, 120)
    got = even_op.speed_cvs(t, v, a, b)
    want = [_old_speed_cv(t[i], v[i], a[i], b[i]) for i in range(4)]
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("m", [9, 19, 33, 65])
def test_simpson_sums_a_few_rows_a_product_equal_one_product(m: int) -> None:
    rng = np.random.default_rng(6)
    f = rng.random((7 * metrics._rows(m) + 37, m))
    times = np.cumsum(rng.random((f.shape[0], 1)), axis=0) + np.linspace(0, 0.5, m)
    w = np.ones(m)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    h = (times[:, -1] - times[:, 0]) / (m - 1)
    assert metrics.integrate(times, f) == float(np.sum(h / 3.0 * (f @ w)))
    assert metrics._rows(m) * m <= metrics.PRODUCT or metrics._rows(m) == 64


def test_held_keys_and_pauses_solve_as_before() -> None:
    """The stretch sums over compact stretch numbers: several stretches per track, a track
    that does not move, pauses at the floor; times as one track at a time would get."""
    rng = np.random.default_rng(7)
    t, v, _, _ = _track(rng, 3, 40)
    v[1] = v[1, :1]  # a track that does not move: keeps its times
    held = np.zeros(40, bool)
    held[[9, 22]] = True
    together = even_times(t, v, held=held)
    for i in range(3):
        alone = even_times(t[i], v[i], held=held)
        np.testing.assert_array_equal(together.times[i], alone.times)
    np.testing.assert_array_equal(together.times[1], t[1])
    assert (together.times[:, [0, 9, 22, 39]] == t[:, [0, 9, 22, 39]]).all()


def test_tracks_solved_a_group_at_a_time_get_the_times_of_one_batch(monkeypatch) -> None:
    """even_times iterates a few tracks at a time (GROUP_KEYS): the same floats as all at once."""
    t, v, _, _ = _track(np.random.default_rng(8), 7, 60)
    monkeypatch.setattr(even, "GROUP_KEYS", 2 * 60)  # groups of two tracks, the last alone
    grouped = even_times(t, v, **EVEN_TANGENTS)
    monkeypatch.setattr(even, "GROUP_KEYS", 1 << 40)
    batch = even_times(t, v, **EVEN_TANGENTS)
    for a, b in zip(grouped, batch, strict=True):
        np.testing.assert_array_equal(a, b)
    assert grouped.times.shape == t.shape and grouped.iterations.shape == (7,)


def test_chord_turns_without_a_pause_are_the_bridged_formula() -> None:
    """A path that never stops takes the short way (no chord to bridge): the same angles as
    the bridging formula gives the same path with a pause in front of it."""
    rng = np.random.default_rng(9)
    v = np.cumsum(rng.normal(0, 1, (3, 500, 3)), axis=1)
    paused = np.concatenate([v[:, :1], v], axis=1)  # chord 0 does not move: bridged
    np.testing.assert_array_equal(even.chord_turns(v), even.chord_turns(paused)[:, 1:])
    assert (even.chord_turns(paused)[:, 0] == 0).all()
