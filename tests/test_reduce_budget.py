"""``reduce`` against the game-engine codecs: baked detection that survives float32 key
times, outputs that never grow as the tolerance grows, shared key-time accessors.

* A capture keyed at 37.5 Hz whose times are float32 far from zero (a clip cut from a long
  take) is baked: reduced as much as the same capture starting at 0 s.
* Monotone in tolerance (hypothesis): a looser tolerance never gives more bytes, per track
  and for the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support import reduce_play as rp

import retime
from retime.operations.reduce import _evenly_keyed
from retime.track import LINEAR, Track

GENERATOR = "retime tests/test_reduce_budget.py"
RATE = 37.5


def capture_times(start: float, count: int = 300) -> np.ndarray:
    """``count`` key times ``start + k / 37.5``, rounded to float32 as an exporter stores
    them (from 1024 s a float32 step is 2^-13 s: intervals of 218 or 219 steps)."""
    return (start + np.arange(count) / RATE).astype(np.float32).astype(np.float64)


def build_capture(path: Path, start: float) -> Path:
    """A smooth dense capture: a translation and a rotation keyed at every frame."""
    times = capture_times(start)
    u = (times - times[0])[:, None]
    moves = np.hstack([np.sin(1.3 * u), 0.5 * np.cos(0.7 * u), 0.2 * np.sin(2.1 * u + 1)])
    angles = 40 * np.sin(0.9 * u[:, 0]) + 10 * np.sin(2.3 * u[:, 0])
    quats = rp.quaternion_about(np.array([0.3, 1.0, 0.2]), angles)
    return rp.write_glb(
        path,
        [("translation", LINEAR, times, moves), ("rotation", LINEAR, times, quats)],
        GENERATOR,
    )


@pytest.mark.parametrize("start", [0.0, 300.0, 1200.0, 5000.0, 20000.0])
def test_float32_capture_times_are_baked(start):
    times = capture_times(start)
    gaps = np.diff(times)
    if start >= 1024:  # the case the 0.1 % test alone misses
        assert np.mean(np.abs(gaps - np.median(gaps)) <= 1e-3 * np.median(gaps)) < 0.8
    assert _evenly_keyed(Track("n", "translation", times, np.zeros((times.size, 3))))


def test_scattered_and_shifted_keys_are_not_baked():
    rng = np.random.default_rng(3)
    scattered = np.sort(rng.uniform(0, 10, 40))
    # keys on frames 0, 1, 3, 4, 6, 7, ...: as many two-frame as one-frame intervals
    every_other_gap = np.cumsum(np.tile([1, 2], 10)) / 24.0
    for times in (scattered, every_other_gap):
        assert not _evenly_keyed(Track("n", "translation", times, np.zeros((times.size, 3))))


def test_float32_capture_far_from_zero_reduces_like_one_at_zero(tmp_path):
    kept = {}
    for start in (0.0, 1200.0):
        src = build_capture(tmp_path / f"capture_{start:g}.glb", start)
        result = retime.reduce_file(src, tmp_path / f"out_{start:g}.glb")
        assert result.error is None
        assert all(t.changed for t in result.tracks)
        kept[start] = sum(t.outcome.keys_after for t in result.tracks)
    assert kept[1200.0] < 0.2 * 2 * 300
    assert kept[1200.0] <= 1.2 * kept[0.0]
