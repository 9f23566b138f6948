"""USD ``--usd-output samples`` (the default) on every real fixture with translate animation.

For each stage: the composed output holds the frame-aware curve (Chen & Li eq. 8, evaluated by
retime's Hermite module) at every written time, the written times are every frame between the
first and last key plus every key, keys are bit-exact, the local-to-world transform at each key
equals the input's, everything else composes to the same, UsdValidation finds no new error,
the input is untouched, and the same input gives the same bytes.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import USD_FIXTURES, USD_MADE, USD_REAL_ANIMATED, USD_REAL_STILL, usd_real
from pxr import Sdf, Usd
from support.usd_support import (
    PRECISION_RTOL,
    composed_samples,
    diff,
    fingerprint,
    local_to_world,
    open_stage,
    smoothed_tracks,
    snapshot,
    validation_errors,
)

import retime
from retime.formats import usd as usd_format
from retime.formats.usd import read
from retime.formats.usd.baking import bake_counts, bake_times, bake_times_stacked
from retime.formats.usd.options import UsdOutput
from retime.hermite import evaluate
from retime.operations.smooth import plan
from retime.options import Limits, SmoothOptions

#: The real fixtures share files across their folders (usd-wg-assets' ``_common``): trusted
#: input, read with outside paths allowed.
TRUSTED = Limits(allow_outside_paths=True)


def op_path(track):
    """The stage path of a vector track's attribute."""
    return f"{track.target}.{track.source.attrs[0]}"


def check_baked(src, out, samples_per_frame=1):
    """Every assertion of this module's docstring for ``src`` smoothed into ``out``."""
    smoothed = {(t.target, t.label): t for t in smoothed_tracks(src)}
    before, after = open_stage(src), open_stage(out)
    frame = after.GetTimeCodesPerSecond() / after.GetFramesPerSecond()
    assert smoothed, "a fixture with translate animation has tracks to smooth"
    for track in smoothed.values():
        times, values = composed_samples(after, op_path(track))
        expected_times, at_keys = bake_times(track.times, frame, samples_per_frame)
        np.testing.assert_array_equal(times, expected_times)
        curve, _ = evaluate(track.times, track.values, track.in_slopes, track.out_slopes, times)
        scale = max(1.0, float(np.abs(track.values).max()))
        rtol = PRECISION_RTOL[track.source.precision]
        np.testing.assert_allclose(values, curve, rtol=0, atol=rtol * scale)
        # keys: the same values, bit for bit, and the same transform
        in_attr = before.GetAttributeAtPath(f"{track.target}.{track.source.attrs[0]}")
        out_attr = after.GetAttributeAtPath(f"{track.target}.{track.source.attrs[0]}")
        for t in track.times:
            assert out_attr.Get(float(t)) == in_attr.Get(float(t))
            np.testing.assert_array_equal(
                local_to_world(after, track.target, float(t)),
                local_to_world(before, track.target, float(t)),
            )
        assert times[at_keys].tolist() == track.times.tolist()
    smoothed_attrs = {f"{t.target}.{t.source.attrs[0]}" for t in smoothed.values()}
    assert diff(snapshot(before, smoothed_attrs), snapshot(after, smoothed_attrs)) == []
    assert validation_errors(after) <= validation_errors(before)


@pytest.mark.parametrize("name", sorted(USD_REAL_ANIMATED))
def test_real_stage_baked(name, tmp_path):
    src = usd_real(name)
    untouched = fingerprint([USD_FIXTURES])
    out = tmp_path / ("smoothed" + src.suffix)
    result = retime.smooth_file(src, out, allow_outside_paths=True)
    frame = read(src, TRUSTED).document.frame
    tracks = read(src, TRUSTED).tracks
    animated = [
        (r, t)
        for r, t in zip(result.tracks, tracks, strict=True)
        if t.keys >= 2 and t.unsupported is None
    ]
    assert animated
    for report, track in animated:
        # baked at one sample a frame, a track keyed on every frame is its keys again
        own_keys = bake_times(track.times, frame)[0].size == track.keys
        assert report.unchanged == own_keys and report.changed == (not own_keys), report
    check_baked(src, out)
    if result.changed == 0 and src.suffix != ".usdz":
        assert out.read_bytes() == src.read_bytes()  # nothing to write: the input, copied
    assert fingerprint([USD_FIXTURES]) == untouched


@pytest.mark.parametrize("name", sorted(USD_REAL_STILL))
def test_stage_without_translate_animation_is_unchanged(name, tmp_path):
    src = usd_real(name)
    out = tmp_path / src.name
    result = retime.smooth_file(src, out)
    # other animated attributes are listed with why they are kept, never changed
    assert result.changed == 0
    assert all(t.reason and not t.changed for t in result.tracks), result.tracks
    assert diff(snapshot(open_stage(src)), snapshot(open_stage(out))) == []


def test_splines_of_other_attributes_survive(tmp_path):
    src = usd_real("splines")
    out = tmp_path / "splines.usda"
    retime.smooth_file(src, out)
    before, after = open_stage(src), open_stage(out)
    for path in ("/Prim1.xformOp:rotateX", "/Prim1.xformOp:rotateY", "/Prim1.xformOp:rotateZ"):
        rotate = after.GetAttributeAtPath(path)
        assert rotate.HasSpline()
        assert rotate.GetSpline() == before.GetAttributeAtPath(path).GetSpline()


@pytest.mark.parametrize("name", ["cube", "fps48_tcps24", "tcps48", "motion_blur"])
def test_frames_follow_the_stage_timing(name, tmp_path):
    """A frame is timeCodesPerSecond / framesPerSecond time codes (tcps 48 over a tcps-24
    sublayer: keys at 0 and 200, a frame is 2 codes; fps 48 at tcps 24: 0.5 codes)."""
    src = usd_real(name)
    out = tmp_path / ("out" + src.suffix)
    retime.smooth_file(src, out, allow_outside_paths=True)
    stage = open_stage(out)
    frame = stage.GetTimeCodesPerSecond() / stage.GetFramesPerSecond()
    asset = read(src, TRUSTED)
    track = next(t for t in asset.tracks if t.keys >= 2)
    times, _ = composed_samples(stage, op_path(track))
    assert np.allclose(np.diff(times), frame)
    assert times[0] == track.times[0] and times[-1] == track.times[-1]
    expected_frames = {"cube": 1.0, "fps48_tcps24": 0.5, "tcps48": 2.0, "motion_blur": 1.0}
    assert frame == expected_frames[name]


@pytest.mark.parametrize("per_frame", [2, 4])
def test_samples_per_frame_adds_sub_frame_samples(per_frame, tmp_path):
    src = usd_real("box_usdz")
    out = tmp_path / "box.usdz"
    retime.smooth_file(src, out, samples_per_frame=per_frame)
    check_baked(src, out, samples_per_frame=per_frame)
    (track,) = [t for t in read(src).tracks if t.unsupported is None]
    times, _ = composed_samples(open_stage(out), op_path(track))
    assert len(times) == 89 * per_frame + 1


def test_keys_at_every_frame_are_left_as_they_are(tmp_path):
    """A track keyed at every frame bakes to its own keys: the samples do not change, and
    the track is reported unchanged."""
    src = usd_real("teapot")
    out = tmp_path / "teapot.usda"
    result = retime.smooth_file(src, out)
    (track,) = [t for t in read(src).tracks if t.unsupported is None]
    (report,) = [r for r in result.tracks if r.label == track.label]
    assert report.unchanged and not report.changed and result.changed == 0
    before, after = open_stage(src), open_stage(out)
    assert composed_samples(before, op_path(track))[1].tolist() == (
        composed_samples(after, op_path(track))[1].tolist()
    )


def test_float3_values_stay_float3(tmp_path):
    src = usd_real("cubes")
    out = tmp_path / "cubes.usdc"
    retime.smooth_file(src, out, samples_per_frame=3)
    stage = open_stage(out)
    attr = stage.GetAttributeAtPath("/MyCube1.xformOp:translate")
    assert str(attr.GetTypeName()) == "float3"
    assert type(attr.Get(0.5)).__name__ == "Vec3f"


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz", ".usd"])
def test_same_input_gives_same_bytes(suffix, tmp_path):
    src = usd_real("interpolation_usdz")
    first, second = tmp_path / "one" / f"a{suffix}", tmp_path / "two" / f"a{suffix}"
    retime.smooth_file(src, first)
    retime.smooth_file(src, second)
    assert first.read_bytes() == second.read_bytes()


@pytest.mark.parametrize("options", [[], ["--override"], ["--usd-output", "spline"]])
def test_same_input_gives_same_bytes_in_every_process(options, tmp_path):
    """Separate processes, where pxr's hash orders differ (``ListInfoKeys`` of a layer
    with seven metadata fields came out in another order in each)."""
    src = usd_real("box_usdz")
    outputs = []
    for run in range(3):
        out = tmp_path / str(run) / "box.usdc"
        out.parent.mkdir()
        command = [sys.executable, "-m", "retime", "smooth", str(src), "-o", str(out), "-q"]
        subprocess.run([*command, *options], check=True, capture_output=True, timeout=120)
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1] == outputs[2]


def test_single_axis_half_and_float_ops_baked(tmp_path):
    """ops.usda: each op keeps its name and precision; single-axis ops sharing keys are baked
    from one 3-component curve; keys stay exact; the one-sample op stays as it is."""
    src = USD_MADE / "ops.usda"
    out = tmp_path / "ops.usda"
    retime.smooth_file(src, out, samples_per_frame=2)
    before, after = open_stage(src), open_stage(out)
    smoothed = {(t.target, t.label): t for t in smoothed_tracks(src)}
    assert len(smoothed) == 5
    for track in smoothed.values():
        expected_times, _ = bake_times(track.times, 1.0, 2)
        curve, _ = evaluate(
            track.times, track.values, track.in_slopes, track.out_slopes, expected_times
        )
        columns = []
        for name in track.source.attrs:
            attr = after.GetAttributeAtPath(f"{track.target}.{name}")
            assert str(attr.GetTypeName()) == track.source.type_name
            assert attr.GetTimeSamples() == expected_times.tolist()
            assert not attr.HasSpline() or attr.GetTimeSamples()  # samples win over a spline
            columns.append([np.atleast_1d(attr.Get(t)) for t in expected_times])
            original = before.GetAttributeAtPath(f"{track.target}.{name}")
            assert [attr.Get(float(t)) for t in track.times] == [
                original.Get(float(t)) for t in track.times
            ]
        values = np.concatenate(columns, axis=1).astype(np.float64)
        atol = PRECISION_RTOL[track.source.precision] * max(1.0, float(np.abs(curve).max()))
        np.testing.assert_allclose(values, curve, rtol=0, atol=4 * atol)
        # the transform is the input's where every op of the prim is at a key
        others = [o.times for o in smoothed.values() if o.target == track.target]
        for t in set.intersection(*(set(times.tolist()) for times in others)):
            np.testing.assert_array_equal(
                local_to_world(after, track.target, t), local_to_world(before, track.target, t)
            )
    assert after.GetAttributeAtPath("/Ops/Still.xformOp:translate:once").GetTimeSamples() == [7.0]
    skip = {f"{t.target}.{n}" for t in smoothed.values() for n in t.source.attrs}
    assert diff(snapshot(before, skip), snapshot(after, skip)) == []


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_baking_edits_no_layer_anyone_else_holds(suffix, tmp_path):
    """Baking authors into the reader's own root layer: a stage the caller already has open
    on the input, and the next read of the input, see the file as it is on disk."""
    src = tmp_path / f"cube{suffix}"
    Sdf.Layer.FindOrOpen(str(usd_real("cube"))).Export(str(src))
    held = Usd.Stage.Open(str(src))
    attr = held.GetAttributeAtPath(op_path(read(src).tracks[0]))
    samples = attr.GetTimeSamples()
    retime.smooth_file(src, tmp_path / f"out{suffix}")
    assert attr.GetTimeSamples() == samples
    assert not held.GetRootLayer().dirty
    again = read(src).tracks[0]
    assert again.times.tolist() == samples
    retime.smooth_file(src, tmp_path / f"again{suffix}")
    assert (tmp_path / f"again{suffix}").read_bytes() == (tmp_path / f"out{suffix}").read_bytes()


def test_an_asset_is_written_once(tmp_path):
    """The stage of a read asset carries the first write's edits: a second write refuses."""
    asset = read(usd_real("cube"))
    options = SmoothOptions()
    smoothed = plan(asset.tracks, options)
    usd_format.write(asset, smoothed, tmp_path / "one.usda", UsdOutput())
    with pytest.raises(RuntimeError, match="already written"):
        usd_format.write(asset, smoothed, tmp_path / "two.usda", UsdOutput())


@pytest.mark.parametrize(("frame", "per_frame"), [(1.0, 1), (1.0, 4), (2.0, 1), (0.5, 2)])
def test_stacked_bake_times_are_each_tracks_own(frame, per_frame):
    """Tracks keyed on the sample grid (of several spans), between it, and at times the grid
    cannot reproduce exactly: the stacked result is bake_times of every row."""
    rng = np.random.default_rng(11)
    step = frame / per_frame
    on_grid = np.cumsum(rng.integers(1, 4, (12, 6)), axis=1) * step
    off_grid = np.cumsum(rng.uniform(0.3, 2.5, (5, 6)), axis=1)
    inexact = np.tile(np.arange(6) * 0.1, (2, 1)) + 3.0  # 0.1 * k is no exact grid multiple
    keys = np.concatenate([on_grid, off_grid, inexact])
    rng.shuffle(keys)
    seen = []
    for rows, times, at_keys in bake_times_stacked(keys, frame, per_frame):
        assert times.shape[0] == at_keys.shape[0] == rows.size
        for row, row_times, row_at in zip(rows, times, at_keys, strict=True):
            expected_times, expected_at = bake_times(keys[row], frame, per_frame)
            np.testing.assert_array_equal(row_times, expected_times)
            np.testing.assert_array_equal(row_at, expected_at)
            seen.append(row)
    assert sorted(seen) == list(range(len(keys)))


@pytest.mark.parametrize(("frame", "per_frame"), [(1.0, 1), (1.0, 4), (0.5, 2), (1 / 7, 1)])
def test_bake_counts_bound_the_samples_from_above(frame, per_frame):
    """Tracks of different lengths counted together: each count is at least the samples
    bake_times makes and at most one more per key (a key on the grid is counted twice)."""
    rng = np.random.default_rng(5)
    keys = [np.cumsum(rng.uniform(0.1, 3.0, n)) for n in (2, 3, 7, 7, 40)]
    keys.append(np.arange(6) * frame / per_frame)  # every key on the grid: counted twice
    counts = bake_counts(keys, frame, per_frame)
    assert counts.shape == (len(keys),)
    for track_keys, count in zip(keys, counts, strict=True):
        made = bake_times(track_keys, frame, per_frame)[0].size
        assert made <= count <= made + track_keys.size
    assert counts[-1] == 2 * keys[-1].size


def test_bake_counts_of_hostile_spans_are_numbers_to_refuse():
    """Spans past the largest float count as infinitely many samples, never overflow; the
    rest are the grid's size plus the keys."""
    keys = [np.array([-1e308, 1e308]), np.array([0.0, 1e300]), np.array([0.0, 0.5, 1.0])]
    tiny = bake_counts(keys, 2.0**-30)  # a frame of 2^-30 time codes: exact divisions
    assert np.isinf(tiny[0]) and np.isinf(tiny[1]) and tiny[2] == 2**30 + 1 + 3
    assert bake_counts(keys[1:], 1.0).tolist() == [1e300, 2 + 3]


def test_stacked_bake_times_of_a_key_a_hair_off_the_grid():
    """A key whose grid index rounds to a whole number but whose grid time is not the key:
    its track leaves the whole-array path and keeps its own exact key time."""
    step = 1 / 7
    near = np.nextafter(5 * step, np.inf)
    assert near / step == 5.0 and 5 * step != near
    keys = np.array([[0.0, 2 * step, near, 9 * step], [0.0, 2 * step, 5 * step, 9 * step]])
    found = {}
    for rows, times, at_keys in bake_times_stacked(keys, 1.0, 7):
        for row, row_times, row_at in zip(rows, times, at_keys, strict=True):
            found[int(row)] = (row_times, row_at)
    for row in (0, 1):
        expected_times, expected_at = bake_times(keys[row], 1.0, 7)
        np.testing.assert_array_equal(found[row][0], expected_times)
        np.testing.assert_array_equal(found[row][1], expected_at)
    assert near in found[0][0] and 5 * step not in found[0][0]
