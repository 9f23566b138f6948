"""``retime.track.key_problem``: its fast answer for good keys never hides a bad key."""

from __future__ import annotations

import numpy as np
import pytest

from retime.track import key_problem


def _problem_by_definition(times: np.ndarray, values: np.ndarray) -> str | None:
    """Each rule checked in turn over every key, the first broken one worded."""
    if times.shape[0] != values.shape[0]:
        return f"{times.shape[0]} key times but {values.shape[0]} values"
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        return f"key time {bad[0]} is {times[bad[0]]}"
    bad = np.flatnonzero(~np.isfinite(values).all(axis=tuple(range(1, values.ndim))))
    if bad.size:
        return f"key {bad[0]} (t={times[bad[0]]:g}) has a non-finite value"
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        i = bad[0] + 1
        return (
            f"key times are not strictly increasing at key {i} ({times[i - 1]:g} then {times[i]:g})"
        )
    return None


SPOILERS = [np.nan, np.inf, -np.inf, 0.0, -1.0, 1e300]


@pytest.mark.parametrize("seed", range(60))
def test_the_same_verdict_as_checking_every_rule(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8))
    times = np.cumsum(rng.uniform(0.1, 1.0, n))
    values = rng.normal(size=(n, int(rng.integers(1, 4))))
    for _ in range(rng.integers(0, 3)):  # spoil a time or a value, or neither
        where = int(rng.integers(n))
        if rng.random() < 0.6:
            times[where] = SPOILERS[rng.integers(len(SPOILERS))]
        else:
            values[where, 0] = SPOILERS[rng.integers(3)]
    assert key_problem(times, values) == _problem_by_definition(times, values)


@pytest.mark.parametrize(
    "times",
    [[0.0, np.inf], [-np.inf, 0.0], [np.nan], [0.0, np.nan, 2.0], [0.0, np.inf, 2.0], []],
)
def test_non_finite_times_anywhere(times: list[float]) -> None:
    t = np.asarray(times, dtype=np.float64)
    values = np.zeros((t.size, 3))
    assert key_problem(t, values) == _problem_by_definition(t, values)
    assert key_problem(t, values) is not None or t.size == 0
