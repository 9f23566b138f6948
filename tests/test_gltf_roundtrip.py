"""glTF round trips: real Khronos samples, the made fixtures and synthetic files, smoothed by
``retime.smooth_file``, read with the independent decoder (``support.gltf_decode``) and checked
against the expectations of ``support.gltf_expect``.

Every output here comes from ``support.gltf_corpus.corpus()``, which test_gltf_clients.py also runs
through the Khronos validator and three.js; outputs written by the tests below are compared
byte for byte with those corpus outputs.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from conftest import MADE, ROOT
from support import gltf_builder as builder
from support import gltf_corpus, node_tools
from support import gltf_decode as dec
from support import gltf_expect as expect
from support import gltf_synthetic as syn

import retime

# How many channels the rule smooths in each corpus case (pinned, so that a rule that silently
# selects nothing, or too much, fails here).
EXPECTED_SMOOTHED = {
    "interp_gltf": 2,
    "interp_glb": 2,
    "interp_scale": 4,
    "interp_step": 6,
    "interp_elsewhere": 2,
    "box_glb": 1,
    "box_glb_to_gltf": 1,
    "box_gltf_to_glb": 1,
    "box_embedded": 1,
    "cesium": 19,
    "fox": 3,
    "fox_gltf": 3,
    "rigged_simple": 1,
    "rigged_simple_glb": 1,
    "rigged_figure": 3,  # 16 of its 19 translation channels are constant: unchanged
    "morph_weights": 1,
    "morph_quantized": 1,
    "morph_default": 0,
    "triangle": 0,
    "triangle_embedded": 0,
    "simple_skin": 0,
    "sparse_mesh": 0,
    "paper": 1,
    "paper_uneven": 1,
    "paper_uneven_options": 1,
    "every": 4,
    "every_all": 6,
    "strided": 2,
    "strided_scale": 3,
    "shared": 2,
    "shared_step": 3,
    "sparse_anim": 3,
    "quantized": 3,
    "resmooth_fox": 3,
    "resmooth_interp": 6,
    "resmooth_every": 6,
}
RESMOOTHED = {
    "resmooth_fox": "fox",
    "resmooth_interp": "interp_step",
    "resmooth_every": "every_all",
}


@pytest.fixture(scope="module")
def corpus() -> gltf_corpus.Corpus:
    return gltf_corpus.corpus()


def roundtrip(corpus: gltf_corpus.Corpus, name: str) -> expect.RoundTrip:
    case = gltf_corpus.BY_NAME[name]
    return expect.check_roundtrip(
        corpus.inputs[name],
        corpus.outputs[name],
        paths=case.paths,
        include_step=case.include_step,
        **case.rule,
    )


def by_name(
    rt: expect.RoundTrip, name: str, path: str = "translation"
) -> tuple[dec.Channel, dec.Channel]:
    """The input and output channel animating node ``name``'s ``path``."""
    nodes = rt.src.json["nodes"]
    (key,) = [
        k for k, ch in rt.before.items() if nodes[ch.node].get("name") == name and ch.path == path
    ]
    return rt.before[key], rt.after[key]


def test_every_case_is_in_the_table():
    assert set(EXPECTED_SMOOTHED) == set(gltf_corpus.CASE_NAMES)


@pytest.mark.parametrize("name", gltf_corpus.CASE_NAMES)
def test_smoothed_channels_follow_the_rule_and_everything_else_survives(corpus, name):
    rt = roundtrip(corpus, name)
    assert len(rt.smoothed) == EXPECTED_SMOOTHED[name]
    # retime's own report names the same channels (file order = animation, channel order);
    # an output smoothed again already has its tangents and reports no change.
    changed = [t.changed for t in corpus.results[name].tracks]
    assert len(changed) == len(rt.before)
    expected = [False if name in RESMOOTHED else key in rt.smoothed for key in rt.before]
    assert changed == expected


def test_inputs_are_byte_identical_after_all_runs(corpus):
    assert len(corpus.hashes_before) >= 25
    assert corpus.hashes_after == corpus.hashes_before


@pytest.mark.parametrize("name", sorted(RESMOOTHED))
def test_smoothing_an_output_again_gives_the_same_bytes(corpus, name):
    first = corpus.outputs[RESMOOTHED[name]]
    again = corpus.outputs[name]
    assert first.name == again.name
    for a, b in zip(dec.files_of(first), dec.files_of(again), strict=True):
        assert a.name == b.name and a.read_bytes() == b.read_bytes(), a.name
    assert corpus.results[name].changed == 0


@pytest.mark.parametrize(
    ("name", "dst"),
    [("fox", "Fox.glb"), ("every_all", "every_channel.glb"), ("box_glb_to_gltf", "Box.gltf")],
)
def test_same_input_and_options_give_the_same_bytes(corpus, tmp_path, name, dst):
    case = gltf_corpus.BY_NAME[name]
    outs = []
    for run in ("a", "b"):
        retime.smooth_file(corpus.inputs[name], tmp_path / run / dst, **case.kwargs)
        outs.append({p.name: p.read_bytes() for p in (tmp_path / run).iterdir()})
    assert outs[0] == outs[1]
    # And the same bytes as the corpus output (which the validator and three.js check).
    assert outs[0] == {p.name: p.read_bytes() for p in corpus.outputs[name].parent.iterdir()}


@pytest.mark.parametrize(
    "name", ["box_glb", "cesium", "fox", "rigged_simple", "rigged_figure", "interp_gltf", "every"]
)
def test_output_grows_by_exactly_the_new_tangents(corpus, name):
    """Each replaced LINEAR output had no other user: it is gone, and the buffer grows by the
    two tangents per key and nothing else (CUBICSPLINE inputs keep their size)."""
    rt = roundtrip(corpus, name)
    growth = sum(
        2 * rt.before[k].values.size * 4
        for k in {rt.before[k].output: k for k in rt.smoothed}.values()
        if rt.before[k].interpolation != dec.CUBIC
    )
    assert growth > 0
    size_in = sum(b["byteLength"] for b in rt.src.json["buffers"])
    assert rt.dst.json["buffers"][0]["byteLength"] == size_in + growth
    # Accessors: one new per distinct smoothed output, minus the old outputs nothing uses now.
    new_outputs = {rt.after[k].output for k in rt.smoothed}
    dropped = {rt.before[k].output for k in rt.smoothed} - {rt.before[k].output for k in rt.kept}
    assert len(rt.dst.json["accessors"]) == (
        len(rt.src.json["accessors"]) + len(new_outputs) - len(dropped)
    )


def test_old_linear_output_accessor_is_removed(corpus):
    rt = roundtrip(corpus, "box_glb")
    (key,) = rt.smoothed
    old = dec.accessor_raw(rt.src, rt.before[key].output).tobytes()
    everything = [
        dec.accessor_raw(rt.dst, i).tobytes() for i in range(len(rt.dst.json["accessors"]))
    ]
    assert old not in everything
    assert len(rt.dst.json["accessors"]) == len(rt.src.json["accessors"])


def test_shared_output_views_are_compacted(corpus):
    """CesiumMan keeps all animation outputs in one buffer view: the 19 replaced translation
    outputs must be cut out of it, not left behind as dead bytes."""
    rt = roundtrip(corpus, "cesium")
    views = {rt.src.json["accessors"][rt.before[k].output]["bufferView"] for k in rt.smoothed}
    assert len(views) == 1  # the premise: one view shared with the kept rotation/scale outputs
    assert expect.dead_view_bytes(rt.dst) == 0


# ---- the every-channel fixture --------------------------------------------------------------


def test_every_channel_default(corpus):
    rt = roundtrip(corpus, "every")
    anim_in = rt.src.json["animations"][0]
    anim_out = rt.dst.json["animations"][0]
    a_in, a_out = by_name(rt, "SharedA")
    b_in, b_out = by_name(rt, "SharedB")
    # SharedA and SharedB share sampler 0: both smoothed, and still one sampler and one curve.
    assert a_in.sampler == b_in.sampler == 0
    assert a_out.sampler == b_out.sampler
    assert anim_out["samplers"][a_out.sampler]["interpolation"] == dec.CUBIC
    assert a_out.raw.tobytes() == b_out.raw.tobytes()
    # Held keys 2 and 3 (equal values): zero tangents on both sides of both keys, and
    # non-zero at their neighbours.
    assert np.array_equal(a_in.values[2], a_in.values[3])
    for side in (a_out.in_tangents, a_out.out_tangents):
        assert np.all(side[2:4] == 0)
    assert np.any(a_out.in_tangents[1] != 0) and np.any(a_out.out_tangents[4] != 0)
    # Zero end tangents (ease in / out).
    assert np.all(a_out.in_tangents[0] == 0) and np.all(a_out.out_tangents[-1] == 0)

    step_in, step_out = by_name(rt, "Stepper")
    assert step_in.interpolation == step_out.interpolation == dec.STEP
    assert step_out.raw.tobytes() == step_in.raw.tobytes()

    cubic_in, cubic_out = by_name(rt, "Cubic")
    assert cubic_in.interpolation == cubic_out.interpolation == dec.CUBIC
    assert cubic_out.values_raw.tobytes() == cubic_in.values_raw.tobytes()
    assert not np.allclose(cubic_out.in_tangents, cubic_in.in_tangents)
    assert not np.allclose(cubic_out.out_tangents, cubic_in.out_tangents)

    rot_in, rot_out = by_name(rt, "Cubic", "rotation")
    acc = rt.dst.json["accessors"][rot_out.output]
    assert acc["componentType"] == builder.SHORT and acc["normalized"] is True
    assert rot_out.raw.dtype == np.int16 and rot_out.raw.tobytes() == rot_in.raw.tobytes()

    two_in, two_out = by_name(rt, "TwoKeys")
    assert two_in.keys == 2 and two_out.interpolation == dec.CUBIC
    assert np.all(two_out.in_tangents == 0) and np.all(two_out.out_tangents == 0)

    scale_in, scale_out = by_name(rt, "TwoKeys", "scale")
    assert (
        scale_out.interpolation == dec.LINEAR and scale_out.raw.tobytes() == scale_in.raw.tobytes()
    )
    # extras at every level
    assert rt.dst.json["extras"] == {"pipeline": {"shot": "010", "version": 7}}
    assert anim_out["extras"] == anim_in["extras"] == {"take": 3}
    assert [n["extras"] for n in rt.dst.json["nodes"]] == [{"index": i} for i in range(5)]
    assert rt.dst.json["scenes"][0]["extras"] == {"note": "scene extras survive"}


def test_every_channel_with_step_and_scale(corpus):
    rt = roundtrip(corpus, "every_all")
    for name, path in [("Stepper", "translation"), ("TwoKeys", "scale")]:
        _, new = by_name(rt, name, path)
        assert new.interpolation == dec.CUBIC
    _, rot = by_name(rt, "Cubic", "rotation")
    assert rot.interpolation == dec.LINEAR and rot.raw.dtype == np.int16


# ---- the paper's worked example (docs/method.md, "Worked example") -----------------------------


def test_paper_experiment_tangents(corpus):
    rt = roundtrip(corpus, "paper")
    (key,) = rt.smoothed
    ch = rt.after[key]
    interior = np.tile([1.0, 0.456786, 0.0], (4, 1))
    np.testing.assert_allclose(ch.in_tangents[1:5], interior, atol=1e-6)
    np.testing.assert_allclose(ch.out_tangents[1:5], interior, atol=1e-6)
    assert np.all(ch.in_tangents[[0, 5]] == 0) and np.all(ch.out_tangents[[0, 5]] == 0)


def test_paper_uneven_tangents(corpus):
    rt = roundtrip(corpus, "paper_uneven")
    (key,) = rt.smoothed
    ch = rt.after[key]
    a = [(0.1, 0.054321), (0.2, 0.130563), (0.04, 0.026113), (0.2, 0.118583)]
    b = [(0.2, 0.108643), (0.04, 0.026113), (0.2, 0.130563), (0.066667, 0.039528)]
    np.testing.assert_allclose(ch.in_tangents[1:5, :2], a, atol=1e-6)
    np.testing.assert_allclose(ch.out_tangents[1:5, :2], b, atol=1e-6)


def test_tangent_options_reach_the_gltf_output(corpus):
    default = roundtrip(corpus, "paper_uneven").after
    options = roundtrip(corpus, "paper_uneven_options").after  # checked against those options
    (key,) = default
    assert not np.allclose(default[key].in_tangents, options[key].in_tangents)
    # one-sided ends: the first out-tangent is the first chord over its interval
    np.testing.assert_allclose(options[key].out_tangents[0], [0.1, 0.0, 0.0], atol=1e-7)


# ---- InterpolationTest: an input AND an output accessor shared across animations --------------


def test_interpolation_test_shared_step_and_linear_scale(corpus):
    rt = roundtrip(corpus, "interp_scale")
    anims = {a["name"]: i for i, a in enumerate(rt.src.json["animations"])}
    step, linear = (anims["Step Scale"], 0), (anims["Linear Scale"], 0)
    assert (rt.before[step].input, rt.before[step].output) == (
        rt.before[linear].input,
        rt.before[linear].output,
    )
    assert linear in rt.smoothed and step in rt.kept
    assert rt.after[linear].interpolation == dec.CUBIC
    assert rt.after[step].interpolation == dec.STEP
    assert rt.after[step].raw.tobytes() == rt.before[step].raw.tobytes()
    assert rt.after[step].output != rt.after[linear].output
    cubic = (anims["CubicSpline Scale"], 0)
    assert cubic in rt.smoothed  # old CUBICSPLINE tangents replaced
    assert not np.allclose(rt.after[cubic].out_tangents, rt.before[cubic].out_tangents)


def test_interpolation_test_step_and_linear_share_one_new_output(corpus):
    rt = roundtrip(corpus, "interp_step")
    anims = {a["name"]: i for i, a in enumerate(rt.src.json["animations"])}
    step, linear = (anims["Step Scale"], 0), (anims["Linear Scale"], 0)
    assert rt.after[step].interpolation == rt.after[linear].interpolation == dec.CUBIC
    assert rt.after[step].output == rt.after[linear].output


def test_interpolation_test_cubic_translation_gets_new_tangents(corpus):
    rt = roundtrip(corpus, "interp_gltf")
    anims = {a["name"]: i for i, a in enumerate(rt.src.json["animations"])}
    key = (anims["CubicSpline Translation"], 0)
    old, new = rt.before[key], rt.after[key]
    assert np.all(old.in_tangents == 0) and np.all(old.out_tangents == 0)  # flat in the sample
    assert np.abs(new.out_tangents[1:-1]).max() > 0.1
    assert new.output != old.output
    step = (anims["Step Translation"], 0)
    assert step in rt.kept and rt.after[step].interpolation == dec.STEP


# ---- samplers shared by channels left alone, sparse and integer data --------------------------


def test_sampler_shared_with_a_channel_left_alone_is_split(corpus):
    rt = roundtrip(corpus, "shared")
    trans, scale = (0, 0), (0, 1)
    assert rt.before[trans].sampler == rt.before[scale].sampler == 0
    assert rt.after[trans].sampler != rt.after[scale].sampler
    assert rt.after[scale].interpolation == dec.LINEAR
    samplers = rt.dst.json["animations"][0]["samplers"]
    assert samplers[rt.after[scale].sampler]["interpolation"] == "LINEAR"
    assert samplers[rt.after[trans].sampler]["interpolation"] == dec.CUBIC
    # the second animation: STEP and LINEAR samplers share one output accessor
    step, linear = (1, 0), (1, 1)
    assert rt.before[step].output == rt.before[linear].output
    assert step in rt.kept and linear in rt.smoothed
    extras = [s.get("extras") for s in rt.dst.json["animations"][1]["samplers"]]
    assert sorted(extras, key=str) == [{"s": 0}, {"s": 1}]


def test_extensions_cameras_lights_and_extras_survive(corpus):
    for name in ("shared", "shared_step"):
        before, after = dec.raw_json(corpus.inputs[name]), dec.raw_json(corpus.outputs[name])
        for key in ("extensionsUsed", "extensionsRequired", "extensions", "cameras", "materials"):
            assert after[key] == before[key], key
        assert after["nodes"] == before["nodes"]
        assert after["asset"]["copyright"] == "CC0 test data"
        assert after["asset"]["extras"] == {"exporter": {"build": 12}}
        channel_extras = [c.get("extras") for c in after["animations"][0]["channels"]]
        assert channel_extras == [None, {"scale": True}]


def test_shared_step_and_linear_get_one_accessor(corpus):
    rt = roundtrip(corpus, "shared_step")
    step, linear = (1, 0), (1, 1)
    assert rt.after[step].interpolation == rt.after[linear].interpolation == dec.CUBIC
    assert rt.after[step].output == rt.after[linear].output


def test_sparse_animation_accessors(corpus):
    rt = roundtrip(corpus, "sparse_anim")
    with_base = rt.before[0, 0].values
    np.testing.assert_array_equal(
        with_base, [[0, 0, 0], [1, 2, 3], [0, 0, 0], [4, 5, 6], [0, 0, 0]]
    )
    viewless = rt.before[0, 1].values
    np.testing.assert_array_equal(viewless, [[1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0], [0, 0, 1]])
    np.testing.assert_array_equal(rt.before[0, 2].times, [0, 1, 2, 3, 4])
    assert rt.smoothed == [(0, 0), (0, 1), (0, 3)] and rt.kept == [(0, 2)]
    # The STEP channel keeps its sparse accessors (and their data) as they were.
    kept = rt.dst.json["animations"][0]["samplers"][rt.after[0, 2].sampler]
    assert "sparse" in rt.dst.json["accessors"][kept["input"]]
    assert "sparse" in rt.dst.json["accessors"][kept["output"]]
    assert "bufferView" not in rt.dst.json["accessors"][kept["output"]]


def test_integer_outputs_are_decoded_then_written_as_float(corpus):
    rt = roundtrip(corpus, "quantized")
    q = rt.after[0, 0].values_raw
    np.testing.assert_array_equal(q, (np.round(syn.PATH / 4 * 32767) / 32767).astype("<f4"))
    np.testing.assert_array_equal(rt.after[0, 1].values_raw, (syn.PATH * 10).astype("<u1"))
    assert rt.after[0, 3].raw.dtype == np.int8 and (0, 3) in rt.kept


@pytest.mark.parametrize("name", ["morph_weights", "morph_quantized"])
def test_weights_opt_in(corpus, name):
    rt = roundtrip(corpus, name)
    (key,) = rt.smoothed
    old, new = rt.before[key], rt.after[key]
    assert old.path == "weights" and old.keys == 127
    acc = rt.dst.json["accessors"][new.output]
    assert acc["type"] == "SCALAR" and acc["count"] == 3 * 127 * 2
    assert new.values.shape == (127, 2)
    if name == "morph_quantized":
        assert old.raw.dtype == np.uint8 and acc["componentType"] == builder.FLOAT
        assert rt.dst.json["extensionsUsed"] == ["KHR_mesh_quantization"]
        assert rt.dst.json["extensionsRequired"] == ["KHR_mesh_quantization"]


def test_weights_are_left_alone_by_default(corpus):
    rt = roundtrip(corpus, "morph_default")
    assert rt.smoothed == [] and len(rt.kept) == 1


def test_strided_output(corpus):
    rt = roundtrip(corpus, "strided")
    np.testing.assert_array_equal(rt.before[0, 0].values_raw, syn.PATH)
    np.testing.assert_array_equal(rt.before[0, 1].values_raw, (1 + 0.1 * syn.PATH).astype("<f4"))
    assert rt.smoothed == [(0, 0), (0, 2)]
    assert (
        "byteStride"
        not in rt.dst.json["bufferViews"][
            rt.dst.json["accessors"][rt.after[0, 0].output]["bufferView"]
        ]
    )


# ---- containers and paths -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "files", "embedded"),
    [
        ("box_glb", {"Box.glb"}, None),
        ("box_gltf_to_glb", {"Box.glb"}, None),
        ("box_glb_to_gltf", {"Box.gltf", "Box.*.bin"}, False),
        ("box_embedded", {"Box.gltf"}, True),
        ("rigged_simple", {"RiggedSimple.gltf", "RiggedSimple.*.bin"}, False),
        ("triangle_embedded", {"Triangle.gltf"}, True),
        ("interp_elsewhere", {"Interp Moved.gltf", "Interp Moved.*.bin"}, False),
    ],
)
def test_output_container_follows_the_suffix(corpus, name, files, embedded):
    out = corpus.outputs[name]
    # No temporary files left; a buffer file is named STEM.<16 hex of its sha256>.bin.
    names = {re.sub(r"\.[0-9a-f]{16}\.bin$", ".*.bin", p.name) for p in out.parent.iterdir()}
    assert names == files
    data = out.read_bytes()
    if embedded is None:
        assert data[:4] == b"glTF"
        assert "uri" not in dec.raw_json(out)["buffers"][0]
    else:
        doc = json.loads(data)
        uri = doc["buffers"][0]["uri"]
        assert uri.startswith("data:") == embedded
        if not embedded:
            data = (out.parent / unquote(uri)).read_bytes()
            assert unquote(uri) == f"{out.stem}.{hashlib.sha256(data).hexdigest()[:16]}.bin"


def test_no_temporary_files_anywhere_in_the_corpus(corpus):
    leftovers = [p for p in (corpus.root / "out").rglob("*") if "retime-tmp" in p.name]
    assert leftovers == []


def test_gltf_written_to_another_folder_still_finds_its_image(corpus):
    out = corpus.outputs["interp_elsewhere"]
    src_image = corpus.inputs["interp_elsewhere"].parent / "l.jpg"
    (image,) = dec.raw_json(out)["images"]
    assert image["uri"] != "l.jpg"
    resolved = (out.parent / unquote(image["uri"])).resolve()
    assert resolved == src_image.resolve() and resolved.is_file()
    assert re.fullmatch(
        r"Interp%20Moved\.[0-9a-f]{16}\.bin", dec.raw_json(out)["buffers"][0]["uri"]
    )
    # Written next to its input's folder layout, the URI would stay as it was.
    same = corpus.outputs["interp_gltf"]
    assert (same.parent / unquote(dec.raw_json(same)["images"][0]["uri"])).resolve() == resolved


def test_generator_is_kept_and_may_name_retime(corpus):
    for name in ("box_glb", "cesium", "triangle", "every"):
        before = dec.raw_json(corpus.inputs[name])["asset"]
        after = dec.raw_json(corpus.outputs[name])["asset"]
        assert after["generator"].startswith(before.get("generator", ""))
        assert "retime" in after["generator"]
        assert after["version"] == "2.0"


def test_a_generator_that_names_retime_gets_no_second_stamp_as_the_docs_say(tmp_path):
    """The made fixtures' generator already names retime: smoothing keeps it as it was (no
    "; retime VERSION" appended), and docs/gltf.md says so."""
    src = MADE / "paper_uneven.gltf"
    before = dec.raw_json(src)["asset"]["generator"]
    assert "retime" in before
    out = tmp_path / "out.gltf"
    retime.smooth_file(src, out)
    assert dec.raw_json(out)["asset"]["generator"] == before
    page = " ".join((ROOT / "docs" / "gltf.md").read_text(encoding="utf-8").split())
    assert "`asset.generator` gets `; retime VERSION` appended unless it already names retime" in (
        page
    )


def test_read_tracks_of_the_strided_file_through_the_format(corpus):
    """retime's reader gives the de-interleaved keys of the strided synthetic file."""
    from retime.formats import gltf

    asset = gltf.read(Path(corpus.inputs["strided"]))
    trans, scale, two = asset.tracks
    np.testing.assert_array_equal(trans.values, syn.PATH.astype(np.float64))
    np.testing.assert_array_equal(
        scale.values, (1 + 0.1 * syn.PATH).astype("<f4").astype(np.float64)
    )
    assert two.keys == 2 and trans.keys == 5


# ---- an extension retime does not know ------------------------------------------------------


def vendor_extension_file(tmp_path: Path) -> Path:
    doc = json.loads((MADE / "every_channel.gltf").read_text())
    doc["extensionsUsed"] = ["EXT_vendor_example"]
    doc["nodes"][0]["extensions"] = {"EXT_vendor_example": {"flag": 1}}
    (tmp_path / "vendor.gltf").write_text(json.dumps(doc))
    return tmp_path / "vendor.gltf"


def test_unknown_extension_survives_and_the_motion_is_right(tmp_path):
    src = vendor_extension_file(tmp_path)
    dst = tmp_path / "out" / "vendor.glb"
    retime.smooth_file(src, dst)
    rt = expect.check_roundtrip(src, dst, orphans_ok=True)
    assert len(rt.smoothed) == 4
    assert rt.dst.json["extensionsUsed"] == ["EXT_vendor_example"]
    if node_tools.node_available():  # this output is not in the corpus: validate it here
        reports = node_tools.validate_many([src, dst])
        before, after = reports[str(src.resolve())], reports[str(dst.resolve())]
        assert node_tools.messages(after) == []
        warned = [
            {m["code"] for m in node_tools.messages(r, node_tools.WARNING)}
            for r in reports.values()
        ]
        assert warned[1] <= warned[0]
        assert after["info"]["animationCount"] == before["info"]["animationCount"] == 1


@pytest.mark.xfail(
    strict=True,
    reason="prune.prune keeps every orphaned accessor (and its bytes) when extensionsUsed names "
    "an extension outside PRUNE_SAFE_EXTENSIONS, because such an extension might hold accessor "
    "indices and renumbering would corrupt it. Kept on purpose (valid output, only larger), as "
    "docs/gltf.md says.",
)
def test_unknown_extension_output_has_no_orphans(tmp_path):
    # (the same bytes as the output validated in the test above)
    src = vendor_extension_file(tmp_path)
    dst = tmp_path / "out" / "vendor.glb"
    retime.smooth_file(src, dst)
    expect.check_roundtrip(src, dst)
