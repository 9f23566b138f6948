"""How ``even_times`` reaches its fixed point quickly, and that the point is still the same.

The solve starts from chord-proportional times where the file's are far from them, and
measures its first iterations with a coarser quadrature (retime.hermite.even ``_start``,
``COARSE_PIECES``). Neither may change what is solved for: the times returned must be a fixed
point of the full quadrature (checked here by measuring them with it and sharing the
duration by hand), an even track must settle in its first iteration without moving, and the
start and the coarse rule must actually save work (counted in iterations and in segment
evaluations, not in seconds).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from retime.hermite import even, hermite_slopes
from retime.hermite.even import TOLERANCE, even_times, segment_lengths

EVEN_TANGENTS = {"ends": "one-sided", "continuity": "velocity"}


def _path(keys: int, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Uneven times (intervals 0.5..1.5 frames) along sines of the key index: keys spread
    evenly along the path while their times are not (as ``benchmarks/even_inputs.py``)."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, keys - 1))]) / 30.0
    i = np.arange(keys)[:, None]
    period = rng.uniform(200, 800, (3, 3))
    amp = rng.uniform(0.5, 2.0, (3, 3))
    v = sum(amp[j] * np.sin(2 * np.pi * i / period[j] + j) for j in range(3))
    return t, v


def _full_rule_change(times: np.ndarray, values: np.ndarray, held: tuple[int, ...] = ()) -> float:
    """The largest change of an interval one plain iteration with the full quadrature would
    make, as a share of its stretch's duration (stretches between the ends and the keys
    ``held``; no segment near its floor)."""
    a, b = hermite_slopes(times, values, **EVEN_TANGENTS)
    lengths = segment_lengths(times, values, a, b)
    worst = 0.0
    keys = (0, *held, times.size - 1)
    for start, end in itertools.pairwise(keys):
        span = times[end] - times[start]
        part = lengths[start:end]
        wanted = span * part / part.sum()
        worst = max(worst, float(np.abs(wanted - np.diff(times[start : end + 1])).max() / span))
    return worst


@pytest.mark.parametrize("keys", [6, 300, 3000])
def test_the_result_is_a_fixed_point_of_the_full_quadrature(keys: int) -> None:
    t, v = _path(keys)
    evened = even_times(t, v)
    assert evened.converged
    assert evened.times[0] == t[0] and evened.times[-1] == t[-1]
    assert _full_rule_change(evened.times, v) <= 2 * TOLERANCE


@pytest.mark.parametrize("keys", [6, 300, 3000])
def test_an_even_track_settles_in_its_first_iteration(keys: int) -> None:
    t, v = _path(keys)
    once = even_times(t, v).times
    again = even_times(once, v)
    assert again.iterations == 1 and again.converged
    assert np.abs(again.times - once).max() <= TOLERANCE * (t[-1] - t[0])


def test_the_start_and_the_coarse_rule_save_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Against the plain iteration from the file's times, every iteration with the full
    quadrature: fewer iterations, and far fewer segments measured with the full rule; the
    times agree to far below a frame."""
    t, v = _path(3000)
    seen: list[tuple[int, int]] = []
    measure = even.segment_lengths

    def counting(times, values, in_s, out_s, pieces=even.GAUSS_PIECES):  # type: ignore[no-untyped-def]
        seen.append((pieces, times.shape[0]))
        return measure(times, values, in_s, out_s, pieces)

    monkeypatch.setattr(even, "segment_lengths", counting)
    fast = even_times(t, v)
    fast_full = sum(rows for pieces, rows in seen if pieces == even.GAUSS_PIECES)
    seen.clear()
    monkeypatch.setattr(even, "NEAR_CHORDS", np.inf)  # every track from the file's times
    monkeypatch.setattr(even, "COARSE_PIECES", even.GAUSS_PIECES)
    plain = even_times(t, v)
    assert plain.converged and fast.converged
    assert fast.iterations < plain.iterations
    assert fast_full == 1 < plain.iterations == len(seen)
    assert np.abs(fast.times - plain.times).max() <= 1e-9 * (t[-1] - t[0])


def test_a_track_far_from_its_chords_starts_from_them() -> None:
    """The paper's uneven keys (intervals 10 and 5 frames over like chords) start from the
    chord-proportional times; the result is the same fixed point, held keys exact."""
    values = np.array([[1, 1, 0], [2, 1, 0], [3, 2, 0], [4, 2, 0], [5, 3, 0], [6, 3, 0]], float)
    times = np.array([0, 10, 15, 40, 45, 60], float)
    held = np.array([False, False, False, True, False, False])
    evened = even_times(times, values, held=held)
    assert evened.converged and evened.times[3] == 40
    assert _full_rule_change(evened.times, values, held=(3,)) <= 2 * TOLERANCE
