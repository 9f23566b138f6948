"""USD ``--usd-output spline``: Ts Hermite splines on ``translateX/Y/Z`` ops.

The spline is evaluated by OpenUSD itself (``attr.Get`` and ``ComputeLocalToWorldTransform``),
an implementation independent of retime's: it must equal retime's curve between the keys and
the baked ``samples`` output at every baked time (1e-9 for double ops).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import USD_MADE, USD_REAL_ANIMATED, usd_real
from support.usd_support import (
    PRECISION_RTOL,
    diff,
    fingerprint,
    local_to_world,
    open_stage,
    smoothed_tracks,
    snapshot,
    validation_errors,
)

import retime
from retime.formats.usd.baking import bake_times
from retime.hermite import evaluate

#: A double op's spline must match the curve to this, relative to the values' magnitude.
DOUBLE_TOL = 1e-9


def axis_names(op: str) -> list[str]:
    """``xformOp:translate:sfx`` -> the three single-axis op names."""
    parts = op.split(":")
    return [":".join(["xformOp", f"translate{a}", *parts[2:]]) for a in "XYZ"]


def spline_values(stage, prim, names, times):
    """``attr.Get(t)`` of single-axis ops as an ``(n, len(names))`` array."""
    attrs = [stage.GetAttributeAtPath(f"{prim}.{n}") for n in names]
    assert all(a.HasSpline() and not a.GetTimeSamples() for a in attrs)
    return np.array([[a.Get(float(t)) for a in attrs] for t in times], dtype=np.float64)


def dense_times(track, frame):
    """Four samples per frame between the keys, the keys, and points just inside each gap."""
    times, _ = bake_times(track.times, frame, 4)
    gaps = track.times[:-1] + np.diff(track.times) * np.array([[1e-3], [0.5], [1 - 1e-3]])
    return np.union1d(times, gaps.ravel())


@pytest.mark.parametrize("name", sorted(USD_REAL_ANIMATED))
def test_real_stage_spline(name, tmp_path):
    src = usd_real(name)
    spline_out = tmp_path / ("spline" + src.suffix)
    baked_out = tmp_path / ("baked" + src.suffix)
    untouched = fingerprint([src.parent])
    trusted = {"allow_outside_paths": True}  # usd-wg-assets' _common is a sibling folder
    # include_baked: these stages are keyed at every frame, and the test is of the writing
    retime.smooth_file(src, spline_out, usd_output="spline", include_baked=True, **trusted)
    retime.smooth_file(src, baked_out, samples_per_frame=4, include_baked=True, **trusted)
    assert fingerprint([src.parent]) == untouched

    tracks = smoothed_tracks(src)
    before, spline, baked = open_stage(src), open_stage(spline_out), open_stage(baked_out)
    frame = before.GetTimeCodesPerSecond() / before.GetFramesPerSecond()
    replaced, added = set(), set()
    for track in tracks:
        op = track.source.attrs[0]
        names = axis_names(op)
        tol = (DOUBLE_TOL if track.source.precision == "double" else 0) + PRECISION_RTOL[
            track.source.precision
        ]
        atol = tol * max(1.0, float(np.abs(track.values).max()))

        # the op became three single-axis ops at its place in xformOpOrder
        order_before = list(before.GetPrimAtPath(track.target).GetAttribute("xformOpOrder").Get())
        order_after = list(spline.GetPrimAtPath(track.target).GetAttribute("xformOpOrder").Get())
        at = order_before.index(op)
        assert order_after == [*order_before[:at], *names, *order_before[at + 1 :]]

        # OpenUSD's spline evaluation is retime's curve, between and at the keys
        times = dense_times(track, frame)
        curve, _ = evaluate(track.times, track.values, track.in_slopes, track.out_slopes, times)
        got = spline_values(spline, track.target, names, times)
        np.testing.assert_allclose(got, curve, rtol=0, atol=atol)
        keys = spline_values(spline, track.target, names, track.times)
        assert keys.tolist() == track.values.tolist(), "knots hold the key values exactly"

        # the composed transform equals the baked curve's at every baked time
        for t in bake_times(track.times, frame, 4)[0]:
            np.testing.assert_allclose(
                local_to_world(spline, track.target, float(t)),
                local_to_world(baked, track.target, float(t)),
                rtol=0,
                atol=atol,
            )
        for t in track.times:
            np.testing.assert_allclose(
                local_to_world(spline, track.target, float(t)),
                local_to_world(before, track.target, float(t)),
                rtol=0,
                atol=1e-12 * max(1.0, float(np.abs(track.values).max())),
            )
        replaced |= {f"{track.target}.{op}", f"{track.target}.xformOpOrder"}
        added |= {f"{track.target}.{n}" for n in names}

    assert diff(snapshot(before, skip=replaced), snapshot(spline, skip=replaced | added)) == []
    assert validation_errors(spline) <= validation_errors(before)


def test_existing_splines_and_single_axis_ops(tmp_path):
    """ops.usda: translateX/Y/Z samples sharing keys, a lone translateX:lift, a Hermite
    translateY spline, a half3 pivot with its !invert! twin, a float3 op with a default."""
    src = USD_MADE / "ops.usda"
    out = tmp_path / "ops.usda"
    retime.smooth_file(src, out, usd_output="spline")
    before, after = open_stage(src), open_stage(out)
    tracks = {(t.target, t.label): t for t in smoothed_tracks(src)}
    checks = {
        ("/Ops/Axes", "xformOp:translateX/Y/Z"): [
            "xformOp:translateX",
            "xformOp:translateY",
            "xformOp:translateZ",
        ],
        ("/Ops/Axes", "xformOp:translateX:lift"): ["xformOp:translateX:lift"],
        ("/Ops/Spline", "xformOp:translateY"): ["xformOp:translateY"],
    }
    for key, names in checks.items():
        track = tracks[key]
        times = dense_times(track, 1.0)
        curve, _ = evaluate(track.times, track.values, track.in_slopes, track.out_slopes, times)
        tol = 1e-9 if track.source.precision == "double" else 1e-5
        np.testing.assert_allclose(
            spline_values(after, key[0], names, times), curve, rtol=0, atol=tol
        )
    # single-axis ops keep their names and places
    for prim in ("/Ops/Axes", "/Ops/Spline"):
        order = before.GetPrimAtPath(prim).GetAttribute("xformOpOrder").Get()
        assert after.GetPrimAtPath(prim).GetAttribute("xformOpOrder").Get() == order
    # the inverted pivot follows its forward op, inverted axis by axis
    pivot = list(after.GetPrimAtPath("/Ops/Pivot").GetAttribute("xformOpOrder").Get())
    names = axis_names("xformOp:translate:pivot")
    assert pivot == [*names, "xformOp:rotateX", *("!invert!" + n for n in names)]
    assert str(after.GetAttributeAtPath(f"/Ops/Pivot.{names[0]}").GetTypeName()) == "half"
    baked_out = tmp_path / "baked.usda"
    retime.smooth_file(src, baked_out)
    baked = open_stage(baked_out)
    for t in range(41):
        np.testing.assert_allclose(
            local_to_world(after, "/Ops/Pivot", float(t)),
            local_to_world(baked, "/Ops/Pivot", float(t)),
            rtol=0,
            atol=1e-3,  # half precision
        )
    # a float3 op with a default becomes float ops; its default no longer applies
    offset = [
        after.GetAttributeAtPath(f"/Ops/Float.{n}") for n in axis_names("xformOp:translate:offset")
    ]
    assert all(str(a.GetTypeName()) == "float" and a.HasSpline() for a in offset)
    assert not after.GetAttributeAtPath("/Ops/Float.xformOp:translate:offset")
    # the one-sample op is left as it is
    once = after.GetAttributeAtPath("/Ops/Still.xformOp:translate:once")
    assert once.GetTimeSamples() == [7.0]
    assert validation_errors(after) <= validation_errors(before)


def test_spline_in_usdc_and_usdz(tmp_path):
    src = usd_real("box_usdz")
    for suffix in (".usdc", ".usdz"):
        out = tmp_path / f"box{suffix}"
        retime.smooth_file(src, out, usd_output="spline")
        stage = open_stage(out)
        attr = stage.GetAttributeAtPath("/BoxAnimated/Geom/node_0.xformOp:translateY")
        assert attr.HasSpline() and len(attr.GetSpline().GetKnots().keys()) == 4


def test_smoothing_spline_output_again_changes_nothing(tmp_path):
    """Every spline written (double, float and half ops) reads back with exactly the slopes
    smooth would write, compared at the op's precision: a second run reports no change."""
    out = tmp_path / "ops.usda"
    first = retime.smooth_file(USD_MADE / "ops.usda", out, usd_output="spline")
    assert first.changed >= 4
    again = retime.inspect_file(out, usd_output="spline")
    cubic = [t for t in again.tracks if t.interpolation == "CUBICSPLINE"]
    assert len(cubic) == first.changed
    assert {t.reason for t in cubic} == {"unchanged: already has these tangents"}
    assert all(t.unchanged for t in cubic)
