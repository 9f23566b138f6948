"""The shortcuts that make large USD stages cheap give the answers of the long way.

* :func:`retime.measures.baked.keyed_every_frame` settles most tracks from their shortest
  and longest key interval: checked against the full test (:func:`evenly_keyed` with a
  share of 1 and the median interval) on grids, jittered grids, float32 times, mixed
  intervals and intervals at the thresholds.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from retime.measures.baked import (
    BAKED_SNAP,
    BAKED_SPREAD,
    evenly_keyed,
    keyed_every_frame,
)
from retime.track import Track


def _full_test(track: Track, frame: float | None) -> bool:
    """keyed_every_frame as it reads without the shortcut."""
    if not evenly_keyed(track, 1.0):
        return False
    longest = frame if frame is not None else 1.0 / 12.0
    return float(np.median(np.diff(track.times))) <= longest * (1.0 + BAKED_SNAP)


def _track(times: np.ndarray) -> Track:
    return Track("/n", "translation", times, np.zeros((times.size, 3)))


@settings(max_examples=400, deadline=None)
@given(
    keys=st.integers(2, 40),
    step=st.sampled_from([1.0, 2.0, 1 / 24, 1 / 30, 1 / 12, 0.5, 10.0, 1e-6]),
    start=st.sampled_from([0.0, -3.0, 17.25, 1024.0, 1e7, 1e12]),
    jitter=st.sampled_from([0.0, 1e-9, 1e-4, BAKED_SPREAD / 2, BAKED_SPREAD, 0.05, 0.1, 0.3]),
    doubled=st.sampled_from([0.0, 0.05, 0.3]),
    float32=st.booleans(),
    frame=st.sampled_from([None, 1.0, 2.0, 1 / 24, 0.5, 1e-6, 1.0 / 1.1]),
    seed=st.integers(0, 2**16),
)
def test_bounds_give_the_full_answer(
    keys: int,
    step: float,
    start: float,
    jitter: float,
    doubled: float,
    float32: bool,
    frame: float | None,
    seed: int,
) -> None:
    rng = np.random.default_rng(seed)
    gaps = np.where(rng.random(keys - 1) < doubled, 2.0, 1.0) * step
    times = start + np.concatenate([[0.0], np.cumsum(gaps)])
    times = times + rng.uniform(-jitter, jitter, keys) * step
    if float32:
        times = times.astype(np.float32).astype(np.float64)
    if not np.all(np.diff(times) > 0):
        return  # not a track: the readers refuse such keys before any operation
    track = _track(times)
    assert keyed_every_frame(track, frame) == _full_test(track, frame)


def test_bounds_at_the_thresholds() -> None:
    """Intervals at exactly the spread, the 1.5 ratio and the frame limit."""
    cases = []
    spread = (1 + BAKED_SPREAD / 2, 1 + BAKED_SPREAD, 1 + 2 * BAKED_SPREAD)
    for ratio in (1.0, *spread, 1.2, 1.5, 1.50016, 2.0):
        gaps = np.array([1.0, ratio] * 6)
        cases.append(np.concatenate([[0.0], np.cumsum(gaps)]))
    for limit in (1.1, 1.1 * (1 - 1e-5), 1.1 * (1 + 1e-5)):
        cases.append(np.arange(12) * limit)
    for times in cases:
        for frame in (None, 1.0, 1 / 1.1, 1.5):
            track = _track(times)
            assert keyed_every_frame(track, frame) == _full_test(track, frame), (times, frame)
