"""Reading translate animation from composed USD stages into tracks."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, USD_MADE, USD_REAL_ANIMATED, usd_real
from pxr import Sdf
from support.usd_support import open_stage

import retime
from retime.formats.usd import read
from retime.formats.usd.reader import OTHER_ATTRIBUTE, UNORDERED_OP, translate_ops
from retime.options import Limits
from retime.track import CUBIC, LINEAR, STEP

#: The real fixtures share files across their folders (usd-wg-assets' ``_common``): trusted
#: input, read with outside paths allowed.
TRUSTED = Limits(allow_outside_paths=True)

#: What each real stage holds, as measured with pxr: (tracks, precision, keys per track).
MANIFEST = {
    "dancing_cubes": (27, {"double"}, {20}),
    "clip_sphere": (1, {"float"}, {2}),
    "motion_blur": (2, {"double"}, {2}),
    "camera": (1, {"double"}, {9}),
    "light": (1, {"double"}, {3}),
    "cubes": (2, {"float"}, {3}),
    "instancer": (6, {"double"}, {3}),
    "teapot": (1, {"double"}, {480}),
    "box_usdz": (1, {"double"}, {4}),
    "interpolation_usdz": (3, {"double"}, {5, 9, 41}),
    "cube": (1, {"double"}, {2}),
    "fps48_tcps24": (1, {"double"}, {2}),
    "tcps48": (1, {"double"}, {2}),
}


def stage_keys(stage, prim, attrs):
    """Keys as the stage composes them: ``GetTimeSamples`` and ``Get`` (or the spline)."""
    columns = []
    for name in attrs:
        attr = stage.GetAttributeAtPath(f"{prim}.{name}")
        times = attr.GetTimeSamples()
        if not times:
            times = list(attr.GetSpline().GetKnots().keys())
        columns.append(np.array([np.atleast_1d(attr.Get(t)) for t in times], dtype=float))
    return np.array(times), np.concatenate(columns, axis=1)


def translate_tracks(asset):
    """The tracks of translate ops; every other track is an animated op listed as kept."""
    found = [t for t in asset.tracks if t.label.startswith("xformOp:translate")]
    for track in asset.tracks:
        if track not in found:
            assert track.unsupported and "kept as it is" in track.unsupported, track
    return found


@pytest.mark.parametrize("name", sorted(USD_REAL_ANIMATED))
def test_real_stage_tracks_are_the_composed_keys(name):
    asset = read(usd_real(name), TRUSTED)
    count, precisions, keys = MANIFEST[name]
    tracks = translate_tracks(asset)
    assert len(tracks) == count
    assert {t.source.precision for t in tracks} == precisions
    assert {t.keys for t in tracks} == keys
    stage = open_stage(usd_real(name))
    for track in tracks:
        assert track.path == "translation" and track.interpolation == LINEAR
        times, values = stage_keys(stage, track.target, track.source.attrs)
        assert track.times.tolist() == times.tolist()
        assert track.values.tolist() == values.tolist()


def test_manifest_timings():
    assert read(usd_real("tcps48"), TRUSTED).tracks[0].times.tolist() == [0.0, 200.0]
    assert read(usd_real("motion_blur")).tracks[0].times.tolist() == [-1.0, 10.0]
    assert read(usd_real("box_usdz")).tracks[0].times.tolist() == [0.0, 30.0, 60.0, 89.0]
    (teapot,) = translate_tracks(read(usd_real("teapot")))
    assert teapot.label == "xformOp:translate:zoomedIn"
    assert read(usd_real("fps48_tcps24"), TRUSTED).document.frame == 0.5
    assert read(usd_real("tcps48"), TRUSTED).document.frame == 2.0


def test_referenced_and_sublayered_keys_are_on_the_stage_timeline():
    asset = read(USD_MADE / "referenced" / "shot.usda")
    tracks = {t.target: t for t in translate_tracks(asset)}
    assert tracks["/Shot/Hero"].times.tolist() == [10.0, 19.0, 25.0, 47.5, 55.0, 82.0]
    assert tracks["/Props/Ball"].times.tolist() == [4.0, 10.0, 14.0, 28.0]  # tcps 12 -> 24
    assert tracks["/Props/Ball"].source.precision == "float"


def test_single_axis_ops_and_splines():
    tracks = {(t.target, t.label): t for t in read(USD_MADE / "ops.usda").tracks}
    axes = tracks[("/Ops/Axes", "xformOp:translateX/Y/Z")]
    # the order is translateZ, translateX, translateY; the track's columns are X, Y, Z
    assert axes.source.attrs == ("xformOp:translateX", "xformOp:translateY", "xformOp:translateZ")
    assert axes.values.tolist() == [[0, 1, 0], [2, 1, -1], [3, 4, -1], [7, 4, 2]]
    lift = tracks[("/Ops/Axes", "xformOp:translateX:lift")]
    assert lift.values.shape == (4, 1) and lift.source.precision == "float"
    spline = tracks[("/Ops/Spline", "xformOp:translateY")]
    assert spline.interpolation == CUBIC and spline.source.spline
    assert spline.times.tolist() == [0, 8, 10, 40]
    assert spline.out_slopes[:, 0].tolist() == [0.5, 0.25, 0.0, 0.0]
    assert spline.in_slopes[:, 0].tolist() == [0.0, 0.25, 0.0, 0.0]
    pivot = tracks[("/Ops/Pivot", "xformOp:translate:pivot")]
    assert pivot.source.precision == "half"
    assert [t.label for t in read(USD_MADE / "ops.usda").tracks].count(
        "xformOp:translate:pivot"
    ) == 1
    assert tracks[("/Ops/Still", "xformOp:translate:once")].keys == 1
    assert ("/Ops/Still", "xformOp:translate") not in tracks  # a default only: no animation


def test_translate_ops_of_an_order():
    ops = translate_ops(
        [
            "xformOp:translate:pivot",
            "xformOp:rotateXYZ",
            "!invert!xformOp:translate:pivot",
            "!resetXformStack!",
            "xformOp:translateZ:lift",
            "xformOp:transform",
        ]
    )
    assert [(o.position, o.name, o.axis, o.suffix, o.inverted) for o in ops] == [
        (0, "xformOp:translate:pivot", None, "pivot", False),
        (2, "xformOp:translate:pivot", None, "pivot", True),
        (4, "xformOp:translateZ:lift", 2, "lift", False),
    ]


def stage_file(tmp_path, body):
    path = tmp_path / "stage.usda"
    path.write_text("#usda 1.0\n" + body)
    return path


def test_axes_split_by_a_rotation_or_by_their_keys(tmp_path):
    path = stage_file(
        tmp_path,
        """
def Xform "A"
{
    double xformOp:translateX.timeSamples = { 0: 0, 5: 1, 9: 2 }
    float xformOp:rotateZ = 10
    double xformOp:translateY.timeSamples = { 0: 0, 5: 1, 9: 2 }
    double xformOp:translateZ.timeSamples = { 0: 0, 4: 1, 9: 2 }
    uniform token[] xformOpOrder = [
        "xformOp:translateX", "xformOp:rotateZ", "xformOp:translateY", "xformOp:translateZ"
    ]
}
""",
    )
    assert sorted(t.label for t in read(path).tracks) == [
        "xformOp:translateX",
        "xformOp:translateY",
        "xformOp:translateZ",
    ]


def test_spline_kinds(tmp_path):
    path = stage_file(
        tmp_path,
        """
def Xform "A"
{
    double xformOp:translateX.spline = {
        0: 0; post held,
        5: 1; post held,
        9: 3; post held,
    }
    double xformOp:translateY.spline = {
        0: 0; post linear,
        5: 1; post linear,
        9: 3; post linear,
    }
    uniform token[] xformOpOrder = ["xformOp:translateX", "xformOp:rotateZ", "xformOp:translateY"]
}
""",
    )
    kinds = {t.label: t.interpolation for t in read(path).tracks}
    assert kinds == {"xformOp:translateX": STEP, "xformOp:translateY": LINEAR}


def test_value_blocks_and_ops_outside_the_order_are_listed_as_left_alone(tmp_path):
    path = stage_file(
        tmp_path,
        """
def Xform "A"
{
    double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 5: None, 9: (1, 1, 1) }
    double3 xformOp:translate:unused.timeSamples = { 0: (0, 0, 0), 9: (1, 1, 1) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
""",
    )
    track, unused = read(path).tracks  # the op not in xformOpOrder is listed, never a curve
    assert (track.target, track.label) == ("/A", "xformOp:translate")
    assert track.unsupported == "time samples include a value block"
    # their key times are known (inspect shows them), their values are never read
    assert track.times.tolist() == [0, 5, 9] and track.values.shape == (3, 0)
    assert (unused.label, unused.times.tolist()) == ("xformOp:translate:unused", [0, 9])
    assert unused.unsupported == UNORDERED_OP
    # inspect says why; smooth leaves the samples exactly as they were.
    report = retime.inspect_file(path)
    assert [(t.changed, t.reason, t.keys, t.start, t.end) for t in report.tracks] == [
        (False, "time samples include a value block", 3, 0, 9),
        (False, UNORDERED_OP, 2, 0, 9),
    ]
    out = tmp_path / "out.usda"
    result = retime.smooth_file(path, out)
    assert result.changed == 0
    attr = Sdf.Path("/A.xformOp:translate")

    def samples(file):
        layer = Sdf.Layer.FindOrOpen(str(file))
        return [
            (t, str(layer.QueryTimeSample(attr, t))) for t in layer.ListTimeSamplesForPath(attr)
        ]

    assert samples(out) == samples(path)
    assert len(samples(path)) == 3


def test_instance_proxies_are_read_from_their_source(tmp_path):
    path = stage_file(
        tmp_path,
        """
class Xform "Source"
{
    def Xform "Child"
    {
        double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 4: (1, 0, 0), 8: (1, 2, 0) }
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}

def Xform "Instance" (
    instanceable = true
    references = </Source>
)
{
}
""",
    )
    assert [t.target for t in read(path).tracks] == ["/Source/Child"]


def test_pxr_is_imported_only_for_usd_files():
    code = "import sys, retime, retime.formats, retime.api; print('pxr' in sys.modules)"
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert run.stdout.strip() == "False"


def test_every_other_animated_attribute_is_listed_as_kept(tmp_path):
    """A camera's focal length, visibility, a mesh's points: listed with why, never dropped
    unmentioned, and written exactly as they were."""
    path = stage_file(
        tmp_path,
        """
def Camera "Cam"
{
    float focalLength.timeSamples = { 0: 35, 10: 50 }
    float fStop.timeSamples = { 0: 2.8 }
    token visibility.timeSamples = { 0: "inherited", 5: "invisible" }
    float horizontalAperture = 20.955
    rel proxyPrim = </Cam>
    double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 4: (1, 0, 0), 10: (3, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Mesh "Shape"
{
    point3f[] points.timeSamples = { 0: [(0, 0, 0)], 1: [(1, 0, 0)] }
}
""",
    )
    tracks = read(path).tracks
    listed = [(t.target, t.path, t.label, t.unsupported) for t in tracks if t.unsupported]
    # one sample is no animation; a default and a relationship are none either
    assert sorted(listed) == [
        ("/Cam", "property", "focalLength", OTHER_ATTRIBUTE),
        ("/Cam", "property", "visibility", OTHER_ATTRIBUTE),
        ("/Shape", "property", "points", OTHER_ATTRIBUTE),
    ]
    assert [t.label for t in tracks if not t.unsupported] == ["xformOp:translate"]
    out = tmp_path / "out.usda"
    result = retime.smooth_file(path, out, samples_per_frame=2)
    assert result.changed == 1
    assert sorted(t.label for t in result.tracks if t.reason == OTHER_ATTRIBUTE) == [
        "focalLength",
        "points",
        "visibility",
    ]
    before, after = Sdf.Layer.FindOrOpen(str(path)), Sdf.Layer.FindOrOpen(str(out))
    for prop in ("/Cam.focalLength", "/Cam.visibility", "/Shape.points"):
        attr = Sdf.Path(prop)
        assert after.ListTimeSamplesForPath(attr) == before.ListTimeSamplesForPath(attr)
        for t in before.ListTimeSamplesForPath(attr):
            assert after.QueryTimeSample(attr, t) == before.QueryTimeSample(attr, t)
