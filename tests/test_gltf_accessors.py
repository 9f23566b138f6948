"""retime's glTF accessor decoding (``retime.formats.gltf.accessors.read_accessor``) against the
independent decoder ``support.gltf_decode`` (the "oracle"), on every accessor of every glTF
fixture: byte strides, normalised integers, sparse accessors, data URIs, the GLB BIN chunk and
external buffers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import GLTF_MADE, GLTF_REAL, MODELS, TESTS
from support import gltf_builder as builder
from support import gltf_decode as dec
from support import gltf_synthetic as syn

from retime.errors import RetimeError
from retime.formats.gltf.accessors import read_accessor
from retime.formats.gltf.container import read_document


def _id(path: Path) -> str:
    return f"{path.parent.parent.name}/{path.parent.name}/{path.name}"


def assert_same_decoding(path: Path) -> int:
    """Every accessor of ``path`` decodes alike in retime and the oracle; returns the count."""
    g = dec.load(path)
    doc = read_document(path)
    n = len(g.json.get("accessors", []))
    for i in range(n):
        ours = dec.accessor_raw(g, i)
        theirs = read_accessor(doc, i)
        acc = g.json["accessors"][i]
        where = f"{path.name} accessors[{i}]"
        if acc.get("normalized"):
            np.testing.assert_array_equal(theirs, dec.accessor_float(g, i), err_msg=where)
        else:
            assert theirs.dtype == ours.dtype, where
            assert theirs.shape == ours.shape, where
            assert theirs.tobytes() == ours.tobytes(), where
    return n


def test_the_fixture_set_is_complete():
    names = {_id(p) for p in GLTF_REAL}
    for model in ("InterpolationTest", "BoxAnimated", "CesiumMan", "Fox", "RiggedSimple"):
        assert any(n.startswith(model) for n in names), model
    assert "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf" in names
    assert "AnimatedMorphCube/glTF-Quantized/AnimatedMorphCube.gltf" in names
    assert len(GLTF_MADE) == 3


@pytest.mark.parametrize("path", GLTF_REAL + GLTF_MADE, ids=_id)
def test_every_accessor_decodes_like_the_oracle(path):
    assert assert_same_decoding(path) > 0


@pytest.mark.parametrize("make", sorted(syn.SYNTHETIC), ids=str)
def test_every_accessor_of_the_synthetic_files(tmp_path, make):
    path = syn.SYNTHETIC[make](tmp_path / make)
    assert assert_same_decoding(path) > 0


def test_sparse_accessor_of_simple_sparse_accessor():
    path = MODELS / "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf"
    g = dec.load(path)
    acc = g.json["accessors"][1]
    assert acc["sparse"]["count"] == 3
    decoded = read_accessor(read_document(path), 1)
    base = np.frombuffer(
        g.buffers[0],
        "<f4",
        14 * 3,
        g.json["bufferViews"][acc["bufferView"]].get("byteOffset", 0) + acc.get("byteOffset", 0),
    ).reshape(14, 3)
    changed = np.flatnonzero(np.any(decoded != base, axis=1))
    assert len(changed) == 3  # exactly the substituted elements differ from the base view
    np.testing.assert_array_equal(decoded, dec.accessor_raw(g, 1))
    # The embedded variant (data URI) decodes the same.
    emb = MODELS / "SimpleSparseAccessor/glTF-Embedded/SimpleSparseAccessor.gltf"
    np.testing.assert_array_equal(read_accessor(read_document(emb), 1), decoded)


def test_glb_bin_chunk_external_bin_and_data_uri_agree():
    variants = [
        MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb",
        MODELS / "BoxAnimated/glTF/BoxAnimated.gltf",
        MODELS / "BoxAnimated/glTF-Embedded/BoxAnimated.gltf",
    ]
    docs = [read_document(p) for p in variants]
    assert [d.binary for d in docs] == [True, False, False]
    assert [d.embedded for d in docs] == [False, False, True]
    n = len(docs[0].json["accessors"])
    for i in range(n):
        first = read_accessor(docs[0], i)
        for d in docs[1:]:
            np.testing.assert_array_equal(read_accessor(d, i), first)


def test_interleaved_strided_view(tmp_path):
    path = syn.make_strided(tmp_path / "strided.gltf")
    doc = read_document(path)
    assert doc.json["bufferViews"][0]["byteStride"] == 24
    np.testing.assert_array_equal(read_accessor(doc, 0), syn.PATH)
    np.testing.assert_array_equal(read_accessor(doc, 1), (1 + 0.1 * syn.PATH).astype("<f4"))
    # the second input starts 8 bytes into a view shared with the first
    np.testing.assert_array_equal(read_accessor(doc, 3)[:, 0], np.float32(syn.PATH_TIMES))


def test_normalised_integers():
    path = MODELS / "AnimatedMorphCube/glTF-Quantized/AnimatedMorphCube.gltf"
    g = dec.load(path)
    out = g.json["animations"][0]["samplers"][0]["output"]
    assert g.json["accessors"][out]["componentType"] == builder.UBYTE
    decoded = read_accessor(read_document(path), out)
    raw = dec.accessor_raw(g, out)
    np.testing.assert_array_equal(decoded, raw / 255.0)
    assert decoded.min() >= 0 and decoded.max() <= 1 and decoded.max() > 0.5


def test_normalised_signed_integers_clamp_at_minus_one(tmp_path):
    b = builder.Builder()
    shorts = b.add(
        np.array([-32768, -32767, 0, 32767], "<i2"), "SCALAR", builder.SHORT, normalized=True
    )
    sbytes = b.add(np.array([-128, -127, 0, 127], "<i1"), "SCALAR", builder.BYTE, normalized=True)
    path = syn.write(b, tmp_path / "n.gltf", {"asset": {"version": "2.0"}}, embedded=True)
    doc = read_document(path)
    for i in (shorts, sbytes):
        np.testing.assert_array_equal(read_accessor(doc, i)[:, 0], [-1.0, -1.0, 0.0, 1.0])
        np.testing.assert_array_equal(dec.accessor_float(dec.load(path), i)[:, 0], [-1, -1, 0, 1])


def test_accessor_past_the_end_of_its_view_is_an_error(tmp_path):
    b = builder.Builder()
    acc = b.add(np.zeros((4, 3), "<f4"), "VEC3")
    b.accessors[acc]["count"] = 5
    path = syn.write(b, tmp_path / "short.gltf", {"asset": {"version": "2.0"}}, embedded=True)
    with pytest.raises(RetimeError, match=r"accessors\[0\].*needs 60 bytes"):
        read_accessor(read_document(path), acc)


def test_oracle_reads_the_raw_json_of_a_glb():
    path = MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb"
    text = json.loads(json.dumps(dec.raw_json(path)))
    assert text == read_document(path).json
    assert dec.load(path).bin_chunk is not None


@pytest.mark.parametrize("module", ["support.gltf_decode", "support.gltf_builder"])
def test_the_decoder_and_the_builder_never_import_retime(module):
    """The decoder checks retime's output, the builder makes its inputs: neither may share
    retime's code (and so its bugs)."""
    code = (
        f"import sys, {module}; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'retime'))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=TESTS, capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == "[]"


# ---- the layout check's quick pass ------------------------------------------------------

_ODD_VALUES = [None, True, False, -1, 0, 1, 3, 2**40, 1.0, "1", [1], {"a": 1}, 5126, "VEC3"]
_FIELDS = {
    "bufferViews": ["buffer", "byteOffset", "byteLength", "byteStride"],
    "accessors": ["componentType", "type", "count", "byteOffset", "bufferView", "sparse"],
}


@pytest.mark.parametrize("seed", range(200))
def test_the_quick_pass_never_accepts_what_the_named_checks_refuse(seed: int) -> None:
    """``_plain`` says yes only where the check of every place by name finds nothing wrong:
    else the file's first error would go unreported."""
    from retime.formats.gltf import accessors

    rng = np.random.default_rng(seed)
    doc = read_document(MODELS / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb")
    for _ in range(rng.integers(1, 3)):  # spoil or remove a field or two
        key = ["bufferViews", "accessors"][rng.integers(2)]
        items = doc.json[key]
        item = items[rng.integers(len(items))]
        field = _FIELDS[key][rng.integers(len(_FIELDS[key]))]
        if rng.random() < 0.2:
            item.pop(field, None)
        else:
            item[field] = _ODD_VALUES[rng.integers(len(_ODD_VALUES))]
    views, accs = doc.json["bufferViews"], doc.json["accessors"]
    quick = accessors._plain(doc, views, accs)
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(accessors, "_plain", lambda *args: False)
            accessors.check_layout(doc)
        named = True
    except RetimeError:
        named = False
    assert named or not quick


def test_the_quick_pass_accepts_every_fixture() -> None:
    """The usual case takes the quick pass (sparse accessors excepted)."""
    from retime.formats.gltf import accessors

    for path in GLTF_REAL + GLTF_MADE:
        doc = read_document(path)
        views = doc.json.get("bufferViews", [])
        accs = doc.json.get("accessors", [])
        sparse = any("sparse" in a for a in accs)
        assert accessors._plain(doc, views, accs) != sparse, path
