"""``retime.track.key_problem``: its fast answer for good keys never hides a bad key."""

from __future__ import annotations

import numpy as np
import pytest

from retime.track import KEY_BOUND, key_problem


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
    bound = KEY_BOUND
    if times.size == 0:
        return None
    bad = np.flatnonzero(np.abs(times) > bound)
    if bad.size:
        return f"key time {bad[0]} is {times[bad[0]]:g}: key times must lie within +-{bound:g}"
    flat = values.reshape(values.shape[0], -1)
    bad = np.flatnonzero((np.abs(flat) > bound).any(axis=1))
    if bad.size:
        return f"key {bad[0]} (t={times[bad[0]]:g}) has a value beyond +-{bound:g}"
    gaps = np.diff(times)
    bad = np.flatnonzero(gaps < 1 / bound)
    if bad.size:
        i = bad[0] + 1
        return (
            f"keys {i - 1} and {i} are {gaps[i - 1]:g} apart (t={times[i]:g}): "
            f"keys must be at least {1 / bound:g} apart"
        )
    with np.errstate(over="ignore"):
        bad = np.flatnonzero((np.abs(np.diff(flat, axis=0)) / gaps[:, None] > bound).any(axis=1))
    if bad.size:
        i = bad[0] + 1
        return (
            f"keys {i - 1} and {i} (t={times[i - 1]:g} and {times[i]:g}) change "
            f"by more than {bound:g} per time unit"
        )
    return None


SPOILERS = [np.nan, np.inf, -np.inf, 0.0, -1.0, 1e300, 1e-160, 1e149]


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


# ---- the glTF reader checks many tracks' keys at once -------------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_the_first_bad_channel_is_refused_as_one_at_a_time_would(tmp_path, seed) -> None:  # type: ignore[no-untyped-def]
    """Many same-shaped channels, some spoiled: the error names the first spoiled one in
    reading order, in :func:`key_problem`'s words."""
    from support import gltf_factory

    import retime

    rng = np.random.default_rng(seed)
    n, count = int(rng.integers(2, 12)), int(rng.integers(2, 40))
    specs, problems = [], []
    for i in range(count):
        times = np.cumsum(rng.uniform(0.1, 1.0, n))
        values = rng.normal(size=(n, 3))
        if rng.random() < 0.15:
            where = int(rng.integers(n))
            if rng.random() < 0.5:
                times[where] = SPOILERS[rng.integers(len(SPOILERS))]
            else:
                values[where, 1] = SPOILERS[rng.integers(3)]
        specs.append(dict(node=f"N{i}", path="translation", times=times, values=values))
        stored = times.astype("<f4").astype(np.float64), values.astype("<f4").astype(np.float64)
        problems.append(key_problem(*stored))
    doc = gltf_factory.load_base()
    gltf_factory.add_channels(doc, specs)
    src = gltf_factory.write(doc, tmp_path / "many.gltf")
    first = next((i for i, p in enumerate(problems) if p), None)
    if first is None:
        retime.smooth_file(src, tmp_path / "out.glb")
        return
    with pytest.raises(retime.RetimeError) as caught:
        retime.smooth_file(src, tmp_path / "out.glb")
    assert problems[first] in str(caught.value)
    assert f"samplers[{first + 1}]" in str(caught.value)  # the base file has one sampler


@pytest.mark.parametrize("bad_first", [True, False])
def test_bad_keys_then_malformed_json_and_the_reverse(tmp_path, bad_first) -> None:  # type: ignore[no-untyped-def]
    """Whichever channel comes first is the error, bad keys or malformed JSON."""
    from support import gltf_factory

    import retime

    spoiled = dict(node="Bad", path="translation", times=[0.0, 1.0, 1.0], values=np.zeros((3, 3)))
    fine = dict(node="Fine", path="translation", times=[0.0, 1.0, 2.0], values=np.ones((3, 3)))
    doc = gltf_factory.load_base()
    gltf_factory.add_channels(doc, [spoiled, fine] if bad_first else [fine, spoiled])
    broken = 2 if bad_first else 1  # channel 0 is the base file's
    doc["animations"][0]["channels"][broken]["target"] = "not an object"
    src = gltf_factory.write(doc, tmp_path / "mixed.gltf")
    with pytest.raises(retime.RetimeError) as caught:
        retime.smooth_file(src, tmp_path / "out.glb")
    message = str(caught.value)
    if bad_first:
        assert "not strictly increasing at key 2" in message and "samplers[1]" in message
    else:
        assert "target must be an object" in message and "channels[1]" in message


# ---- keys as the reader gave them ----------------------------------------------------------


def test_float32_keys_read_as_float64_once() -> None:
    """A track given the file's float32 keys reads them as float64 (the exact copy, made
    once), keeps them as given for code at the file's precision, and passes them on."""
    from retime.track import Track

    times = np.array([0.0, 0.1, 0.25], np.float32)
    values = np.array([[1.0, 2.0, 3.0], [0.1, 0.2, 0.3], [4.0, 5.0, 6.0]], np.float32)
    track = Track("n", "translation", times, values)
    assert track.key_times is times and track.key_values is values
    assert track.times.dtype == np.float64 and track.values.dtype == np.float64
    np.testing.assert_array_equal(track.times, times.astype(np.float64))
    assert track.times is track.times  # made once
    assert (track.keys, track.components) == (3, 3)
    cubic = track.with_slopes(np.zeros((3, 3), np.float32), np.ones((3, 3), np.float32))
    assert cubic.key_values is values  # not made float64 on the way
    moved = Track("n", "translation", np.arange(3.0), np.zeros((3, 3)))
    assert moved.key_times is moved.times  # float64 given: the same array


def test_gltf_smooth_keeps_file_numbers_and_float32_slopes() -> None:
    """A glTF track's keys are views of the file's float32 numbers; ``smooth`` gives it
    float32 slopes, the float64 slopes of its float64 keys cast (the writer's cast before)."""
    from conftest import MADE

    from retime.formats.gltf import read
    from retime.hermite import hermite_slopes
    from retime.operations import smooth
    from retime.options import SmoothOptions

    asset = read(next(p for p in sorted(MADE.glob("*.gltf")) if "cubic" not in p.name))
    tracks = [t for t in asset.tracks if t.path == "translation" and t.keys > 1]
    assert tracks and all(t.key_times.dtype == np.float32 for t in tracks)
    plan = smooth.plan(tracks, SmoothOptions())
    assert plan.changed
    for new in plan.changed:
        assert new.in_slopes.dtype == np.float32
        want = hermite_slopes(new.times, new.values)
        np.testing.assert_array_equal(new.in_slopes, want[0].astype(np.float32))
        np.testing.assert_array_equal(new.out_slopes, want[1].astype(np.float32))
