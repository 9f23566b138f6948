"""``reduce`` against the game-engine codecs: baked detection that survives float32 key
times, outputs that never grow as the tolerance grows, shared key-time accessors.

* A capture keyed at 37.5 Hz whose times are float32 far from zero (a clip cut from a long
  take) is baked: reduced as much as the same capture starting at 0 s.
* Monotone in tolerance (hypothesis): a looser tolerance never gives more bytes, per track
  and for the file.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import BENCHMARKS, CESIUM_GLB, FIXTURES, FOX_GLB
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import reduce_play as rp

import retime
from retime.hermite import hermite_slopes
from retime.measures import hierarchy as tree
from retime.measures.baked import evenly_keyed
from retime.operations import reduce
from retime.operations.reduce import ladder
from retime.options import ReduceOptions
from retime.track import CUBIC, LINEAR, STEP, Track

sys.path.insert(0, str(BENCHMARKS / "anchors"))
import measure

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
    assert evenly_keyed(Track("n", "translation", times, np.zeros((times.size, 3))))


def test_scattered_and_shifted_keys_are_not_baked():
    rng = np.random.default_rng(3)
    scattered = np.sort(rng.uniform(0, 10, 40))
    # keys on frames 0, 1, 3, 4, 6, 7, ...: as many two-frame as one-frame intervals
    every_other_gap = np.cumsum(np.tile([1, 2], 10)) / 24.0
    # ten 1-frame and ten 3-frame intervals: the median (2 frames) is none of them
    one_or_three = np.cumsum(np.repeat([1, 3], 10)) / 24.0
    for times in (scattered, every_other_gap, one_or_three):
        assert not evenly_keyed(Track("n", "translation", times, np.zeros((times.size, 3))))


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


# ---- monotone in tolerance ------------------------------------------------------------------


def test_ladder_steps_are_the_same_numbers_from_any_tolerance():
    assert ladder(1e-4, 1e-5) == [1e-4, 5e-5, 2e-5, 1e-5]
    assert ladder(3e-4, 1e-5)[1:] == ladder(1e-4, 1e-5)
    assert ladder(0.05, 0.005) == [0.05, 0.02, 0.01, 0.005]
    assert ladder(0.07, 0.005) == ladder(0.05, 0.005)
    assert ladder(1e-6, 1e-5) == [1e-6]  # below the floor: fitted as it is
    assert ladder(0.0, 1e-5) == [0.0]


@st.composite
def baked_tracks(draw) -> list[Track]:
    """Tracks keyed at every frame (24 Hz), the kind ``reduce`` is for, on which a greedy fit
    is least predictable: a translation along a cubic Hermite curve through 3..7 keys at
    random frames (a DCC's curve, baked by its exporter; Blender's translations grew with the
    tolerance), a rotation about a random axis by smooth random angles with a little noise,
    and a STEP scale with held runs."""
    n = draw(st.integers(12, 120))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    times = np.arange(n) / 24.0
    count = draw(st.integers(3, 7))
    key_frames = np.unique(np.r_[0, n - 1, rng.integers(1, n - 1, count - 2)])
    key_times = key_frames / 24.0
    keys = rng.normal(0, draw(st.sampled_from([0.01, 0.3, 3.0])), (key_frames.size, 3))
    moves = rp.hermite_bake(key_times, keys, *hermite_slopes(key_times, keys), times)
    moves += rng.normal(0, draw(st.sampled_from([0.0, 1e-6, 1e-4])), moves.shape)
    angles = 90 * np.sin(rng.uniform(0.5, 4) * times) + rng.normal(0, 0.01, n)
    quats = rp.quaternion_about(rng.normal(size=3), angles)
    held = np.repeat(rng.integers(1, 4, (n + 3) // 4), 4)[:n, None] * np.ones((1, 3))
    return [
        Track("N0", "translation", times, moves, LINEAR, stored_as="float32"),
        Track("N1", "rotation", times, quats, LINEAR, stored_as="float32"),
        Track("N2", "scale", times, held, STEP, stored_as="float32"),
    ]


def _bytes_per_track(tracks: list[Track], tolerance: float, angle: float) -> list[int]:
    """What ``reduce`` writes per track at these tolerances: the reduced track's bytes, or
    the track's own when it keeps it."""
    options = ReduceOptions(tolerance=tolerance, angle_tolerance=angle)
    plan = reduce.plan(tracks, options, meters_per_unit=1.0)
    out = []
    for track, verdict, outcome in zip(tracks, plan.verdicts, plan.outcomes, strict=True):
        own = 4 * track.keys * (1 + track.components * (3 if track.interpolation == CUBIC else 1))
        out.append(outcome.bytes_after if verdict.changed else own)
    return out


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tracks=baked_tracks(),
    tight=st.floats(1e-5, 1e-2),
    looser=st.floats(1.0, 100.0),
    tight_angle=st.floats(0.005, 1.0),
    looser_angle=st.floats(1.0, 20.0),
)
def test_a_looser_tolerance_never_gives_more_bytes(
    tracks, tight, looser, tight_angle, looser_angle
):
    before = _bytes_per_track(tracks, tight, tight_angle)
    after = _bytes_per_track(tracks, tight * looser, tight_angle * looser_angle)
    assert all(a <= b for a, b in zip(after, before, strict=True)), (before, after)


@pytest.mark.parametrize("scene", ["object", "camera"])
def test_blender_translation_bytes_never_grow_with_the_tolerance(scene, tmp_path):
    """The cases that grew before: the cube's translation (6 cubic keys at 0.1 mm, 7 at 5 mm)
    and the camera's (6 at 0.1 mm, 8 at 5 mm)."""
    src = FIXTURES / "blender" / f"{scene}_sampled.glb"
    sizes = []
    for tolerance in (1e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 1e-1):
        result = retime.reduce_file(src, tmp_path / "out.glb", tolerance=tolerance, dry_run=True)
        sizes.append(
            [
                t.outcome.bytes_after if t.changed else t.outcome.bytes_before
                for t in result.tracks
                if t.path == "translation"
            ]
        )
    for tighter, looser in itertools.pairwise(sizes):
        assert all(a <= b for a, b in zip(looser, tighter, strict=True)), sizes


# ---- shared key times -----------------------------------------------------------------------


def test_clips_whose_channels_share_key_times_never_grow(tmp_path):
    """Fox's clips: 21 channels of each share one time accessor. Reducing a channel saves
    only its values while another keeps those times (the Walk grew from 6,048 bytes)."""
    dst = tmp_path / "fox.glb"
    assert retime.reduce_file(FOX_GLB, dst).error is None
    before, after = rp.animation_bytes(FOX_GLB), rp.animation_bytes(dst)
    assert before.keys() == after.keys()
    for name in before:
        assert after[name] <= before[name], (name, before[name], after[name])


# ---- the object-space budget ----------------------------------------------------------------


def _chain(depth: int, bone: float) -> tree.Hierarchy:
    """A straight chain of ``depth`` joints, each ``bone`` along +y from its parent."""
    n = depth
    translation = np.zeros((n, 3))
    translation[1:, 1] = bone
    return tree.Hierarchy(
        np.arange(-1, n - 1),
        translation,
        np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        np.ones((n, 3)),
        tuple(range(n)),
    )


def test_budget_shares_add_up_to_the_tolerance_along_every_chain():
    h = _chain(6, 0.5)
    # a branch off joint 2: two more joints
    h = tree.Hierarchy(
        np.append(h.parents, [2, 6]),
        np.vstack([h.translation, [[0.3, 0, 0], [0.3, 0, 0]]]),
        np.vstack([h.rotation, np.tile([0.0, 0, 0, 1], (2, 1))]),
        np.ones((8, 3)),
        tuple(range(8)),
    )
    count = 5
    turning = rp.quaternion_about(np.array([0, 0, 1.0]), np.linspace(0, 30, count))
    local = {(i, "rotation"): turning for i in range(8)}
    local[0, "translation"] = np.linspace([0, 0, 0], [1, 0, 0], count)
    split = tree.budget(h, local, count, 1e-3, 0.1)
    for leaf in (5, 7):
        path = [leaf, *tree.ancestors(h, leaf)]
        # every joint's contribution: its translation error plus its angle times its lever arm
        total = sum(
            split.tolerances.get((j, "translation"), 0.0)
            + split.tolerances[j, "rotation"] * split.lever[j]
            for j in path
        )
        assert total <= 1e-3 * (1 + 1e-9)
    # the root turns least (its lever is the whole chain), the leaves most
    angles = [split.tolerances[j, "rotation"] for j in range(6)]
    assert angles == sorted(angles)
    assert split.lever[0] == pytest.approx(2.5 + 0.1, rel=1e-6)


def test_measured_shell_error_bounds_a_rigid_turn():
    """One joint turned by a small angle moves the shell points of its child, a bone away,
    by that angle times their distance (to first order)."""
    h = _chain(2, 1.0)
    count = 3
    still = np.tile([0.0, 0, 0, 1], (count, 1))
    turned = rp.quaternion_about(np.array([0, 0, 1.0]), np.full(count, 0.01))
    errors = tree.object_errors(h, {(0, "rotation"): still}, {(0, "rotation"): turned}, count, 0.1)
    angle = np.radians(0.01)
    assert errors[1] == pytest.approx(angle * 1.1, rel=1e-3)


OBJECT_CASES = {
    "cesium_man": (CESIUM_GLB, 1e-3),
    "armature": (FIXTURES / "blender" / "armature_sampled.glb", 1e-3),
    # about 100 units long: a tolerance in proportion
    "fox": (FOX_GLB, 0.05),
}


@pytest.mark.parametrize("name", sorted(OBJECT_CASES))
def test_object_space_error_within_the_tolerance_measured_independently(name, tmp_path):
    """With ``error="object"``, the independent evaluator of the anchor benchmarks
    (``benchmarks/anchors/measure.py``: its own accessor decoding, sampling, hierarchy)
    finds every joint and every point at 10 cm from one within the tolerance of the input,
    at every key time; and the file's reported worst object-space error says so too."""
    src, tolerance = OBJECT_CASES[name]
    dst = tmp_path / f"{name}.glb"
    result = retime.reduce_file(src, dst, tolerance=tolerance, error="object", shell=0.1)
    assert result.error is None
    assert result.changed
    measured = measure.measure_gltf(src, dst)["at_keys"]
    assert measured["joint_max"] <= tolerance * (1 + 1e-6)
    assert measured["shell_10cm_max"] <= tolerance * (1 + 1e-6)
    reported = [t.outcome.object_error for t in result.tracks if t.outcome is not None]
    assert max(r for r in reported if r is not None) <= tolerance
    assert measured["shell_10cm_max"] <= max(r for r in reported if r is not None) * 1.01 + 1e-9


def test_object_space_bytes_never_grow_with_the_tolerance(tmp_path):
    sizes = []
    for tolerance in (2e-4, 5e-4, 1e-3, 3e-3):
        dst = tmp_path / f"cesium_{tolerance:g}.glb"
        retime.reduce_file(CESIUM_GLB, dst, tolerance=tolerance, error="object")
        sizes.append(sum(rp.animation_bytes(dst).values()))
    assert sizes == sorted(sizes, reverse=True), sizes


def test_object_mode_is_local_without_a_chain(tmp_path):
    """A flat scene (the Blender cube: one animated node) has no chain for errors to add up
    along: its channels keep their own tolerances, and the output is the local one."""
    src = FIXTURES / "blender" / "object_sampled.glb"
    local, whole = tmp_path / "local.glb", tmp_path / "object.glb"
    retime.reduce_file(src, local)
    retime.reduce_file(src, whole, error="object")
    assert local.read_bytes() == whole.read_bytes()
