"""retime.hermite.even (key times for an even speed) and retime.hermite.warp (the time warp).

What must hold, from docs/method.md, "Even speed by retiming": the fixed point has arc length
per segment proportional to duration in every stretch between held keys; held keys, the ends
and the values stay; times are strictly increasing, a segment that does not move lasting at
least the floor; retiming an even track changes nothing; a warped track plays at ``W(s)``
what the original played at ``s``. Reference values are computed here without the module:
arc lengths from dense polylines, slerp and the Hermite formula written out.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from retime.hermite import evaluate, even, hermite_slopes
from retime.hermite.even import (
    MIN_SHARE,
    chord_turns,
    even_times,
    segment_lengths,
    snap_times,
)
from retime.hermite.warp import Keys, TimeWarp, deviation, warp_keys
from retime.report.curves import Curve, hermite_coeffs
from retime.report.model import measure

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

PAPER = np.array([[1, 1, 0], [2, 1, 0], [3, 2, 0], [4, 2, 0], [5, 3, 0], [6, 3, 0]], float)
UNEVEN = np.array([0, 10, 15, 40, 45, 60], float)
EVEN_TANGENTS = {"ends": "one-sided", "continuity": "velocity"}


def report_cv(times: np.ndarray, values: np.ndarray, **tangents: str) -> float:
    """The report's speed CV of the rule's curve through the keys at ``times``."""
    in_s, out_s = hermite_slopes(times, values, **{**EVEN_TANGENTS, **tangents})
    curve = Curve("c", "c", "rule", times, values, hermite_coeffs(times, values, in_s, out_s))
    return measure(curve).values["speed_cv"]


def polyline_lengths(times: np.ndarray, values: np.ndarray, **tangents: str) -> np.ndarray:
    """Segment arc lengths from 20,001 points of the curve per segment (not quadrature)."""
    in_s, out_s = hermite_slopes(times, values, **{**EVEN_TANGENTS, **tangents})
    out = []
    for i in range(times.size - 1):
        at = np.linspace(times[i], times[i + 1], 20_001)
        p, _ = evaluate(times, values, in_s, out_s, at)
        out.append(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    return np.array(out)


# ---- the paper's uneven keys -------------------------------------------------------------------


def test_paper_uneven_keys_become_even() -> None:
    """From about 0.9 to at most 0.1 (0.063): the paper's uneven keys, same values, same ends."""
    before = report_cv(UNEVEN, PAPER)
    evened = even_times(UNEVEN, PAPER)
    after = report_cv(evened.times, PAPER)
    assert 0.85 < before < 0.95
    assert after <= 0.1 and after == pytest.approx(0.0627, abs=5e-4)
    assert evened.times[0] == 0 and evened.times[-1] == 60
    assert (np.diff(evened.times) > 0).all()
    assert evened.converged and evened.iterations <= 20


def test_fixed_point_has_arc_length_proportional_to_duration() -> None:
    evened = even_times(UNEVEN, PAPER)
    lengths = polyline_lengths(evened.times, PAPER)
    speed = lengths / np.diff(evened.times)
    assert speed == pytest.approx(np.full(5, lengths.sum() / 60), rel=1e-7)


def test_quadrature_matches_a_dense_polyline() -> None:
    t = np.array([0, 1, 3, 3.5, 6.0])
    v = np.array([[0, 0, 0], [1, 2, 0], [0, 3, 1], [2, 2, 2], [5, 0, 0.0]])
    in_s, out_s = hermite_slopes(t, v, ends="zero")
    assert segment_lengths(t, v, in_s, out_s) == pytest.approx(
        polyline_lengths(t, v, ends="zero", continuity="shape"), rel=1e-7
    )


def test_a_long_track_is_measured_a_block_at_a_time_to_the_same_numbers(monkeypatch) -> None:
    """A track with more segments than a block holds is measured a block of segments at a
    time: the same lengths, bit for bit, as one block holding the whole track."""
    rng = np.random.default_rng(5)
    n = 3 * (even.BLOCK // 32) + 77  # three blocks of segments and a part of one
    t = np.cumsum(rng.uniform(0.5, 1.5, (2, n)), axis=1)
    v = np.cumsum(rng.normal(0, 1, (2, n, 3)), axis=1)
    in_s, out_s = hermite_slopes(t, v, **EVEN_TANGENTS)
    blocks = segment_lengths(t, v, in_s, out_s)
    monkeypatch.setattr(even, "BLOCK", 1 << 40)
    whole = segment_lengths(t, v, in_s, out_s)
    np.testing.assert_array_equal(blocks, whole)
    assert (blocks > 0).all()


def test_zero_end_tangents_cannot_be_evened_away() -> None:
    """Zero ends start and stop at rest: the retiming helps, but not to 0.1."""
    after = even_times(UNEVEN, PAPER, ends="zero")
    assert report_cv(after.times, PAPER, ends="zero") > 0.15


# ---- holds, pauses, degenerate tracks ----------------------------------------------------------


def test_held_keys_keep_their_times_and_each_stretch_is_even() -> None:
    held = np.zeros(6, bool)
    held[2] = True
    evened = even_times(UNEVEN, PAPER, held=held)
    assert evened.times[2] == 15.0
    lengths = polyline_lengths(evened.times, PAPER)
    speed = lengths / np.diff(evened.times)
    assert speed[:2] == pytest.approx(np.full(2, lengths[:2].sum() / 15), rel=1e-7)
    assert speed[2:] == pytest.approx(np.full(3, lengths[2:].sum() / 45), rel=1e-7)


def test_a_pause_keeps_the_floor() -> None:
    """A repeated value gets MIN_SHARE of its stretch's mean segment; the rest share by length."""
    t = np.arange(5.0)
    v = np.array([[0, 0], [1, 0], [1, 0], [2, 0], [3, 0.0]])
    evened = even_times(t, v)
    gaps = np.diff(evened.times)
    assert gaps[1] == pytest.approx(MIN_SHARE * 4 / 4)
    assert (gaps > 0).all()


def test_a_track_that_does_not_move_keeps_its_times() -> None:
    t = np.array([0, 1, 5, 6.0])
    evened = even_times(t, np.ones((4, 3)))
    assert np.array_equal(evened.times, t)


def test_many_tracks_at_once_equal_one_at_a_time() -> None:
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.1, 2, (5, 8)), axis=1)
    values = rng.normal(size=(5, 8, 3))
    together = even_times(times, values).times
    for row in range(5):
        assert np.array_equal(together[row], even_times(times[row], values[row]).times)


def test_bad_input_is_one_clear_error() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        even_times([0, 1, 1, 2], np.zeros((4, 3)))
    with pytest.raises(ValueError, match="held"):
        even_times(UNEVEN, PAPER, held=[True, False])
    with pytest.raises(ValueError, match="unknown `rule`"):
        even_times(UNEVEN, PAPER, rule="nope")


# ---- properties over random tracks -------------------------------------------------------------


@st.composite
def tracks(draw):
    """``(times, values, held)``: 3..25 keys at gaps in [1e-2, 1e2], values in [-1e3, 1e3] with
    repeats among them (a value may copy the one before), some keys held."""
    n = draw(st.integers(3, 25))
    k = draw(st.integers(1, 3))
    gaps = draw(hnp.arrays(np.float64, n - 1, elements=st.floats(1e-2, 1e2)))
    times = draw(st.floats(-1e3, 1e3)) + np.concatenate([[0.0], np.cumsum(gaps)])
    values = draw(hnp.arrays(np.float64, (n, k), elements=st.floats(-1e3, 1e3)))
    repeat = draw(hnp.arrays(np.bool_, n - 1))
    for i in np.flatnonzero(repeat):
        values[i + 1] = values[i]
    held = draw(hnp.arrays(np.bool_, n))
    return times, values, held


@SETTINGS
@given(tracks())
# a path whose whole length is subnormal: its duration over its length overflows (hypothesis)
@example(
    (
        np.array([0.0, 1.0, 2.0]),
        np.array([[0.0], [2.22507386e-309], [2.22507386e-309]]),
        np.zeros(3, bool),
    )
)
def test_times_stay_strictly_increasing_with_held_keys_exact(track) -> None:
    times, values, held = track
    evened = even_times(times, values, held=held)
    assert (np.diff(evened.times) > 0).all()
    anchored = held.copy()
    anchored[[0, -1]] = True
    assert np.array_equal(evened.times[anchored], times[anchored])
    assert evened.converged


@SETTINGS
@given(tracks())
def test_retiming_an_even_track_changes_nothing(track) -> None:
    """Times that settled are a fixed point. A solve that stops at its iteration limit
    without settling (a stretch whose segments differ by a factor of fifty converges slowly)
    is reported so (``converged``: even's outcome says it did not settle), and is no even
    track to retime."""
    times, values, held = track
    first = even_times(times, values, held=held)
    assume(bool(np.all(first.converged)))
    once = first.times
    twice = even_times(once, values, held=held).times
    span = times[-1] - times[0]
    assert np.abs(twice - once).max() <= 1e-9 * span


@SETTINGS
@given(tracks())
# paths so short that the squares of their speed underflow (found by hypothesis)
@example(
    (
        np.array([0, 0.5, 75.5, 150.5, 225.5]),
        np.array([[1e-300], [0], [0], [0], [1]]),
        np.array([False, False, False, True, False]),
    )
)
@example(
    (
        np.array([0.0, 0.5, 54.5, 108.5]),
        np.array([[0.0], [1.67e-164], [1.67e-164], [1.67e-164]]),
        np.zeros(4, bool),
    )
)
def test_every_segment_gets_at_least_the_floor(track) -> None:
    times, values, held = track
    evened = even_times(times, values, held=held).times
    anchors = np.flatnonzero(np.r_[True, held[1:-1], True])
    for a, b in itertools.pairwise(anchors):
        if np.array_equal(values[a : b + 1], np.broadcast_to(values[a], values[a : b + 1].shape)):
            assert np.array_equal(evened[a : b + 1], times[a : b + 1])  # it does not move
            continue
        floor = MIN_SHARE * (times[b] - times[a]) / (b - a)
        assert (np.diff(evened[a : b + 1]) >= floor * (1 - 1e-9)).all()


# ---- snapping to frames ------------------------------------------------------------------------


def test_snap_to_frames_keeps_order_and_held_keys() -> None:
    t = np.array([0.3, 1.2, 1.4, 1.45, 7.0, 9.71])
    held = np.array([0, 0, 0, 0, 1, 0], bool)
    snapped = snap_times(t, held, 1.0)
    assert snapped[[0, 4, 5]] == pytest.approx([0.3, 7.0, 9.71])
    assert np.array_equal(snapped[1:4], [1, 2, 3])  # 1.4 and 1.45 move on to free frames
    assert (np.diff(snapped) > 0).all()
    assert snap_times(np.array([0, 0.2, 0.4, 1.0]), None, 1.0) is None  # 2 keys, no frame


@SETTINGS
@given(tracks(), st.sampled_from([1.0, 1 / 24, 0.5]))
def test_snapped_times_are_frames(track, frame) -> None:
    times, values, held = track
    evened = even_times(times, values, held=held).times
    snapped = snap_times(evened, held, frame)
    if snapped is None:
        return
    anchored = held.copy()
    anchored[[0, -1]] = True
    frames = snapped[~anchored] / frame
    assert np.allclose(frames, np.round(frames), atol=1e-9)
    assert (np.diff(snapped) > 0).all()
    assert np.array_equal(snapped[anchored], evened[anchored])


# ---- key turns ---------------------------------------------------------------------------------


def test_key_turns_bridge_pauses() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [1, 1], [0, 1], [0, 1.0]])
    # keys 2 and 3 both sit at the pause: the turn across it; key 4 never moves on
    assert np.degrees(chord_turns(square)) == pytest.approx([90, 90, 90, 0], abs=1e-9)
    back = np.array([[0, 0], [1, 0], [0, 0.0]])
    assert np.degrees(chord_turns(back)) == pytest.approx([180])


# ---- the warp ----------------------------------------------------------------------------------


def slerp(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shortest-path slerp of unit quaternions, written out."""
    dot = np.sum(a * b, axis=-1)
    b = np.where(dot[:, None] < 0, -b, b)
    omega = np.arccos(np.clip(np.abs(dot), -1, 1))[:, None]
    return (np.sin((1 - u[:, None]) * omega) * a + np.sin(u[:, None] * omega) * b) / np.sin(omega)


def play_linear_rotation(times: np.ndarray, quats: np.ndarray, at: np.ndarray) -> np.ndarray:
    i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, times.size - 2)
    u = np.clip((at - times[i]) / (times[i + 1] - times[i]), 0, 1)
    return slerp(quats[i], quats[i + 1], u)


def quat_about_z(degrees: np.ndarray) -> np.ndarray:
    h = np.radians(degrees) / 2
    return np.stack([np.zeros_like(h), np.zeros_like(h), np.sin(h), np.cos(h)], axis=1)


WARP = TimeWarp(np.array([0.0, 1.0, 1.5, 4.0, 5.0]), np.array([0.0, 1.7, 2.0, 3.1, 5.0]))


def test_warp_maps_and_inverts() -> None:
    s = np.array([-1.0, 0.0, 0.5, 1.2, 4.5, 5.0, 6.0])
    assert WARP(s) == pytest.approx([-1, 0, 0.85, 1.82, 4.05, 5, 6])
    assert WARP.inverse(WARP(s)) == pytest.approx(s)
    assert list(WARP.bends()) == [0.0, 1.0, 1.5, 4.0, 5.0]


def test_a_warped_linear_rotation_shows_the_same_orientation() -> None:
    """Rotation keys on other times than the warp's knots: keys are added where it bends."""
    times = np.array([0.2, 2.3, 4.6])
    quats = quat_about_z(np.array([0.0, 120.0, 200.0]))
    warped = warp_keys(WARP, Keys(times, quats), "LINEAR", rotation=True)
    assert warped.times.size == times.size + 3  # bends at 1.0, 1.5 and 4.0 lie inside
    s = np.linspace(0.2, 4.6, 301)
    original = play_linear_rotation(times, quats, s)
    moved = play_linear_rotation(warped.times, warped.values, WARP(s))
    assert np.abs(np.abs(np.sum(original * moved, axis=1)) - 1).max() < 1e-12


def test_a_warped_cubic_track_plays_the_same_curve() -> None:
    times = np.array([-0.5, 0.7, 2.0, 4.4, 6.0])
    values = np.array([[0, 1], [2, 0], [1, 1], [3, 2], [0, 0.0]])
    in_s, out_s = hermite_slopes(times, values)
    warped = warp_keys(WARP, Keys(times, values, in_s, out_s), "CUBICSPLINE")
    s = np.linspace(-0.5, 6.0, 401)
    original, d_original = evaluate(times, values, in_s, out_s, s)
    moved, d_moved = evaluate(*warped, WARP(s))
    assert moved == pytest.approx(original, abs=1e-12)
    # away from the bends the slope is the original's divided by the rate there
    s_mid = np.array([0.5, 1.2, 3.0])
    rate = np.array([1.7, 0.6, 1.1 / 2.5])[:, None]
    _, d0 = evaluate(times, values, in_s, out_s, s_mid)
    _, d1 = evaluate(*warped, WARP(s_mid))
    assert d1 == pytest.approx(d0 / rate, rel=1e-12)
    assert d_moved.shape == d_original.shape


def test_step_keys_only_move() -> None:
    times = np.array([0.5, 2.5, 4.5])
    values = np.array([[1.0], [2.0], [3.0]])
    warped = warp_keys(WARP, Keys(times, values), "STEP")
    assert warped.times == pytest.approx(WARP(times))
    assert np.array_equal(warped.values, values)


def _played_cubic_rotation(keys: Keys, at: np.ndarray) -> np.ndarray:
    """The glTF CUBICSPLINE player of a rotation: the Hermite of the components, normalised."""
    value, _ = evaluate(keys.times, keys.values, keys.in_slopes, keys.out_slopes, at)
    return value / np.linalg.norm(value, axis=1, keepdims=True)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=1)), 0.0, 1.0)))


def test_a_warped_cubic_rotation_gets_keys_until_it_plays_within_the_tolerance() -> None:
    """Keys 150° apart about z with zero slopes: the Hermite of the components runs along
    the chord, its length dips to cos 37.5° = 0.79, and a unit key at a bend alone changes
    the halves' shape by degrees. With a tolerance the segments next to it are halved until
    the normalised curve at ``W(s)`` is within it of the original at ``s`` (at 4,000 times,
    not retime's check times), every added key a unit quaternion, none closer than ``gap``."""
    times = np.array([0.2, 2.3, 4.6])
    quats = quat_about_z(np.array([0.0, 150.0, 300.0]))
    zero = np.zeros_like(quats)
    keys = Keys(times, quats, zero, zero)
    s = np.linspace(0.2, 4.6, 4001)
    original = _played_cubic_rotation(keys, s)
    bends_only = warp_keys(WARP, keys, "CUBICSPLINE", rotation=True)
    assert _angle_deg(original, _played_cubic_rotation(bends_only, WARP(s))).max() > 1.0
    tolerance, gap = np.radians(0.05), 0.02
    warped = warp_keys(WARP, keys, "CUBICSPLINE", rotation=True, tolerance=tolerance, gap=gap)
    seen = _angle_deg(original, _played_cubic_rotation(warped, WARP(s)))
    assert seen.max() <= 0.05
    assert warped.times.size > bends_only.times.size
    assert np.linalg.norm(warped.values, axis=1) == pytest.approx(1.0, abs=1e-12)
    assert np.diff(warped.times).min() >= gap - 1e-12


def test_the_key_spacing_stops_the_halving() -> None:
    """A gap as long as a segment: no key beyond the bends, and what remains is measured."""
    times = np.array([0.2, 2.3, 4.6])
    quats = quat_about_z(np.array([0.0, 150.0, 300.0]))
    zero = np.zeros_like(quats)
    keys = Keys(times, quats, zero, zero)
    bends_only = warp_keys(WARP, keys, "CUBICSPLINE", rotation=True)
    stopped = warp_keys(WARP, keys, "CUBICSPLINE", rotation=True, tolerance=1e-9, gap=10.0)
    assert np.array_equal(stopped.times, bends_only.times)
    error = deviation(WARP, keys, stopped, "CUBICSPLINE", rotation=True)
    s = np.linspace(0.2, 4.6, 4001)
    seen = _angle_deg(_played_cubic_rotation(keys, s), _played_cubic_rotation(stopped, WARP(s)))
    assert seen.max() <= np.degrees(error) * 1.01
    assert np.degrees(error) > 1.0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    keys=hnp.arrays(np.float64, (4, 4), elements=st.floats(-1, 1)),
    slopes=hnp.arrays(np.float64, (2, 4, 4), elements=st.floats(-2, 2)),
    tolerance_deg=st.sampled_from([0.05, 0.5]),
)
def test_the_reported_deviation_bounds_what_a_player_shows(
    keys: np.ndarray, slopes: np.ndarray, tolerance_deg: float
) -> None:
    """Any cubic rotation through :data:`WARP`: the measured deviation is what the player
    shows at 4,000 other times (to 5 %), and it is within the tolerance unless the key
    spacing stopped the halving (then the reported figure says so)."""
    lengths = np.linalg.norm(keys, axis=1, keepdims=True)
    if lengths.min() < 0.1:
        return
    quats = keys / lengths
    track = Keys(np.array([0.2, 1.3, 2.9, 4.6]), quats, slopes[0], slopes[1])
    s = np.linspace(0.2, 4.6, 4001)
    value, _ = evaluate(*track, s)
    if np.linalg.norm(value, axis=1).min() < 0.05:  # nearly no direction: no rotation to keep
        return
    tolerance, gap = np.radians(tolerance_deg), 0.01
    warped = warp_keys(WARP, track, "CUBICSPLINE", rotation=True, tolerance=tolerance, gap=gap)
    reported = np.degrees(deviation(WARP, track, warped, "CUBICSPLINE", rotation=True))
    seen = _angle_deg(_played_cubic_rotation(track, s), _played_cubic_rotation(warped, WARP(s)))
    assert seen.max() <= reported * 1.05 + 1e-9
    if np.diff(warped.times).min() >= 2 * gap:  # no segment was too short to halve
        assert reported <= tolerance_deg
