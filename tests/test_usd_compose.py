"""Where the smoothed opinions go: referenced and sublayered animation, ``--override``,
variants, asset paths from another folder, and the file formats of the output."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest
from conftest import USD_MADE, usd_real
from pxr import Sdf
from support.usd_support import (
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
from retime.formats.usd import read
from retime.formats.usd.baking import bake_times
from retime.hermite import evaluate
from retime.options import Limits

SHOT = USD_MADE / "referenced" / "shot.usda"
HERO = "/Shot/Hero.xformOp:translate"
BALL = "/Props/Ball.xformOp:translate"


def expected_curve(src, attr_path, samples_per_frame=1):
    """The smoothed track of ``attr_path`` and its curve at the frames it is baked at."""
    track = next(t for t in smoothed_tracks(src) if f"{t.target}.{t.source.attrs[0]}" == attr_path)
    times, _ = bake_times(track.times, 1.0, samples_per_frame)
    values, _ = evaluate(track.times, track.values, track.in_slopes, track.out_slopes, times)
    return track, times, values


def check_smoothed(stage, src, attr_path, atol):
    track, times, values = expected_curve(src, attr_path)
    got_times, got = composed_samples(stage, attr_path)
    np.testing.assert_array_equal(got_times, times)
    np.testing.assert_allclose(got, values, rtol=0, atol=atol)
    return track


def test_referenced_animation_with_offset_is_smoothed(tmp_path):
    """shot.usda references anim.usda with offset 10 and scale 1.5, and sublayers props.usda
    (tcps 12 under tcps 24, offset 4): the output's composed motion is the smoothed curve on
    the stage's timeline, authored in the output's root layer."""
    untouched = fingerprint([USD_MADE])
    out = tmp_path / "elsewhere" / "shot_smoothed.usda"
    retime.smooth_file(SHOT, out)
    before, after = open_stage(SHOT), open_stage(out)
    hero = check_smoothed(after, SHOT, HERO, 1e-12)
    np.testing.assert_array_equal(hero.times, 10 + 1.5 * np.array([0, 6, 10, 25, 30, 48]))
    ball = check_smoothed(after, SHOT, BALL, 1e-5)
    np.testing.assert_array_equal(ball.times, 4 + 2 * np.array([0, 3, 5, 12]))
    for t in hero.times:
        np.testing.assert_array_equal(
            local_to_world(after, "/Shot/Hero", t), local_to_world(before, "/Shot/Hero", t)
        )
    # the opinion is in the output's root layer, in its (= the stage's) time codes
    spec = Sdf.Layer.FindOrOpen(str(out)).GetAttributeAtPath(HERO)
    assert spec is not None
    assert min(spec.GetInfo("timeSamples")) == 10.0
    # sublayer and reference resolve from the other folder to the same layers, named as
    # files (the reader's private layer identifier is not written)
    skip = {HERO, BALL}
    assert diff(snapshot(before, skip), snapshot(after, skip)) == []
    assert "SDF_FORMAT_ARGS" not in out.read_text()
    assert validation_errors(after) <= validation_errors(before)
    assert fingerprint([USD_MADE]) == untouched


def test_override_writes_a_small_layer_over_the_input(tmp_path):
    untouched = fingerprint([USD_MADE])
    out = tmp_path / "over" / "shot_over.usda"
    retime.smooth_file(SHOT, out, override=True)
    assert fingerprint([USD_MADE]) == untouched
    layer = Sdf.Layer.FindOrOpen(str(out))
    (sublayer,) = layer.subLayerPaths
    assert sublayer.startswith("../") and (out.parent / sublayer).resolve() == SHOT.resolve()
    specs = []
    layer.Traverse(layer.pseudoRoot.path, specs.append)
    prims = [layer.GetPrimAtPath(p) for p in specs if p.IsPrimPath()]
    assert prims and all(p.specifier == Sdf.SpecifierOver for p in prims)
    properties = {str(p) for p in specs if p.IsPropertyPath()}
    assert properties == {HERO, BALL}
    before, after = open_stage(SHOT), open_stage(out)
    check_smoothed(after, SHOT, HERO, 1e-12)
    check_smoothed(after, SHOT, BALL, 1e-5)
    skip = {HERO, BALL}
    assert diff(snapshot(before, skip), snapshot(after, skip, hidden=[SHOT])) == []
    assert validation_errors(after) <= validation_errors(before)
    # the same composed motion as the default (root layer) output
    default = tmp_path / "default.usda"
    retime.smooth_file(SHOT, default)
    assert (
        composed_samples(open_stage(default), HERO)[1].tolist()
        == composed_samples(after, HERO)[1].tolist()
    )


def test_override_of_a_package_and_into_a_package(tmp_path):
    src = usd_real("interpolation_usdz")
    for suffix in (".usda", ".usdz"):
        out = tmp_path / f"over{suffix}"
        retime.smooth_file(src, out, override=True)
        before, after = open_stage(src), open_stage(out)
        attr = "/InterpolationTest/Geom/Cube_009.xformOp:translate"
        check_smoothed(after, src, attr, 1e-12)
        assert validation_errors(after) <= validation_errors(before)


def test_override_cannot_write_over_its_input(tmp_path):
    src = tmp_path / "shot.usda"
    shutil.copytree(SHOT.parent, tmp_path, dirs_exist_ok=True)
    before = src.read_bytes()
    with pytest.raises(retime.RetimeError, match="override"):
        retime.smooth_file(src, src, override=True)
    assert src.read_bytes() == before


def test_output_may_replace_the_input(tmp_path):
    shutil.copytree(SHOT.parent, tmp_path, dirs_exist_ok=True)
    src = tmp_path / "shot.usda"
    retime.smooth_file(src, src)
    check_smoothed(open_stage(src), SHOT, HERO, 1e-12)


@pytest.mark.parametrize("override", [False, True])
def test_animation_in_a_variant_is_smoothed_in_that_variant(override, tmp_path):
    src = USD_MADE / "variants.usda"
    out = tmp_path / "variants.usda"
    retime.smooth_file(src, out, override=override)
    after = open_stage(out)
    check_smoothed(after, src, "/Actor.xformOp:translate", 1e-12)
    spec = Sdf.Layer.FindOrOpen(str(out)).GetAttributeAtPath("/Actor{motion=run}.xformOp:translate")
    assert len(spec.GetInfo("timeSamples")) == 17  # the frames 0..16, in the variant
    # the other variant keeps its own animation
    after.GetPrimAtPath("/Actor").GetVariantSet("motion").SetVariantSelection("walk")
    times, values = composed_samples(after, "/Actor.xformOp:translate")
    assert times.tolist() == [0.0, 8.0, 24.0]
    assert values.tolist() == [[0, 0, 0], [1, 0, 0], [2, 0, 0]]


def test_splines_refuse_a_variant_whose_order_is_outside_it(tmp_path):
    out = tmp_path / "variants.usda"
    with pytest.raises(retime.RetimeError, match=r"variant motion=run .* other variants"):
        retime.smooth_file(USD_MADE / "variants.usda", out, usd_output="spline")
    assert not out.exists()


def test_usdz_to_usdz_keeps_every_other_file(tmp_path):
    src = usd_real("interpolation_usdz")
    out = tmp_path / "out.usdz"
    retime.smooth_file(src, out)
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(out) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist()[1:]:
            assert a.read(name) == b.read(name)
        assert all(i.compress_type == zipfile.ZIP_STORED for i in b.infolist())
    package = Sdf.ZipFile.Open(str(out))
    for name in package.GetFileNames():
        assert package.GetFileInfo(name).dataOffset % 64 == 0
    before, after = open_stage(src), open_stage(out)
    assert validation_errors(after) <= validation_errors(before)


def test_usdz_to_text_points_into_the_input_package(tmp_path):
    src = usd_real("interpolation_usdz")
    out = tmp_path / "sub" / "interp.usda"
    retime.smooth_file(src, out)
    text = out.read_text()
    assert "InterpolationTest.usdz[0/l.jpg]@" in text
    assert "SDF_FORMAT_ARGS" not in text
    assert text.startswith("#usda")
    before, after = open_stage(src), open_stage(out)
    smoothed = {f"{t.target}.{t.source.attrs[0]}" for t in read(src).tracks if t.source}
    assert diff(snapshot(before, smoothed), snapshot(after, smoothed)) == []


def test_text_with_sublayers_into_a_package(tmp_path):
    out = tmp_path / "shot.usdz"
    retime.smooth_file(SHOT, out)
    with zipfile.ZipFile(out) as package:
        names = package.namelist()
    assert names == ["shot.usdc", "0/anim.usda", "0/props.usda"]
    before, after = open_stage(SHOT), open_stage(out)
    check_smoothed(after, SHOT, HERO, 1e-12)
    assert validation_errors(after) <= validation_errors(before)


@pytest.mark.parametrize(
    ("name", "suffix", "header"),
    [
        ("cube", ".usdc", b"PXR-USDC"),
        ("teapot", ".usd", b"#usda 1.0"),  # a text layer with a .usd suffix stays text
        ("box_usdz", ".usd", b"PXR-USDC"),  # the package's crate root layer stays crate
        ("box_usdz", ".usda", b"#usda 1.0"),
    ],
)
def test_file_format_follows_the_output(name, suffix, header, tmp_path):
    out = tmp_path / f"out{suffix}"
    retime.smooth_file(usd_real(name), out)
    assert out.read_bytes().startswith(header)


def test_crate_input_written_as_usd_stays_crate(tmp_path):
    crate = tmp_path / "cube.usdc"
    retime.smooth_file(usd_real("cube"), crate)
    out = tmp_path / "cube.usd"
    retime.smooth_file(crate, out)
    assert out.read_bytes().startswith(b"PXR-USDC")


def test_value_clip_animation_is_read_from_the_stage_and_smoothed(tmp_path):
    """clips.usda takes its motion from value clips (the real clip_moving_sphere.usda, with
    clip times 0->1, 5->4, 20->10): the keys are the stage's, and the smoothed samples in
    the root layer are stronger than the clips. The clip lies in a sibling folder of the
    fixture's: reading it takes allow_outside_paths."""
    src = USD_MADE / "clips.usda"
    (track,) = read(src, Limits(allow_outside_paths=True)).tracks
    assert track.times.tolist() == [0.0, 5.0, 20.0]
    out = tmp_path / "clips.usda"
    retime.smooth_file(src, out, allow_outside_paths=True)
    after = open_stage(out)
    check_smoothed(after, src, "/Sphere.xformOp:translate", 1e-6)
    before = open_stage(src)
    assert (
        diff(
            snapshot(before, {"/Sphere.xformOp:translate"}),
            snapshot(after, {"/Sphere.xformOp:translate"}),
        )
        == []
    )


def test_override_layer_lists_prims_in_stage_order(tmp_path):
    """Tracks are baked in batches by size, but authored in the stage's order: the layer
    reads like the stage (ops.usda's tracks come in sizes 4x3, 4x1, 4x1, 4x3, 5x3)."""
    src = USD_MADE / "ops.usda"
    out = tmp_path / "ops_over.usda"
    retime.smooth_file(src, out, override=True)
    layer = Sdf.Layer.FindOrOpen(str(out))
    written = [str(child.path) for child in layer.GetPrimAtPath("/Ops").nameChildren]
    smoothed = [t.target for t in read(src).tracks if t.keys > 1]
    assert written == list(dict.fromkeys(smoothed))
