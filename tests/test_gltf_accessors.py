"""retime's glTF accessor decoding (``retime.formats.gltf.accessors.read_accessor``) against the
independent decoder in ``gltf_oracle``, on every accessor of every glTF fixture: byte strides,
normalised integers, sparse accessors, data URIs, the GLB BIN chunk and external buffers."""

from __future__ import annotations

import json
from pathlib import Path

import gltf_oracle as o
import numpy as np
import pytest

from retime.errors import RetimeError
from retime.formats.gltf.accessors import read_accessor
from retime.formats.gltf.container import read_document

REAL = sorted(o.MODELS.glob("*/*/*.gl*"))
MADE = sorted(o.MADE.glob("*.gltf"))


def _id(path: Path) -> str:
    return f"{path.parent.parent.name}/{path.parent.name}/{path.name}"


def assert_same_decoding(path: Path) -> int:
    """Every accessor of ``path`` decodes alike in retime and the oracle; returns the count."""
    g = o.load(path)
    doc = read_document(path)
    n = len(g.json.get("accessors", []))
    for i in range(n):
        ours = o.accessor_raw(g, i)
        theirs = read_accessor(doc, i)
        acc = g.json["accessors"][i]
        where = f"{path.name} accessors[{i}]"
        if acc.get("normalized"):
            np.testing.assert_array_equal(theirs, o.accessor_float(g, i), err_msg=where)
        else:
            assert theirs.dtype == ours.dtype, where
            assert theirs.shape == ours.shape, where
            assert theirs.tobytes() == ours.tobytes(), where
    return n


def test_the_fixture_set_is_complete():
    names = {_id(p) for p in REAL}
    for model in ("InterpolationTest", "BoxAnimated", "CesiumMan", "Fox", "RiggedSimple"):
        assert any(n.startswith(model) for n in names), model
    assert "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf" in names
    assert "AnimatedMorphCube/glTF-Quantized/AnimatedMorphCube.gltf" in names
    assert len(MADE) == 3


@pytest.mark.parametrize("path", REAL + MADE, ids=_id)
def test_every_accessor_decodes_like_the_oracle(path):
    assert assert_same_decoding(path) > 0


@pytest.mark.parametrize("make", sorted(o.SYNTHETIC), ids=str)
def test_every_accessor_of_the_synthetic_files(tmp_path, make):
    path = o.SYNTHETIC[make](tmp_path / make)
    assert assert_same_decoding(path) > 0


def test_sparse_accessor_of_simple_sparse_accessor():
    path = o.MODELS / "SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf"
    g = o.load(path)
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
    np.testing.assert_array_equal(decoded, o.accessor_raw(g, 1))
    # The embedded variant (data URI) decodes the same.
    emb = o.MODELS / "SimpleSparseAccessor/glTF-Embedded/SimpleSparseAccessor.gltf"
    np.testing.assert_array_equal(read_accessor(read_document(emb), 1), decoded)


def test_glb_bin_chunk_external_bin_and_data_uri_agree():
    variants = [
        o.MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb",
        o.MODELS / "BoxAnimated/glTF/BoxAnimated.gltf",
        o.MODELS / "BoxAnimated/glTF-Embedded/BoxAnimated.gltf",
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
    path = o.make_strided(tmp_path / "strided.gltf")
    doc = read_document(path)
    assert doc.json["bufferViews"][0]["byteStride"] == 24
    np.testing.assert_array_equal(read_accessor(doc, 0), o.PATH)
    np.testing.assert_array_equal(read_accessor(doc, 1), (1 + 0.1 * o.PATH).astype("<f4"))
    # the second input starts 8 bytes into a view shared with the first
    np.testing.assert_array_equal(read_accessor(doc, 3)[:, 0], np.float32(o.PATH_TIMES))


def test_normalised_integers():
    path = o.MODELS / "AnimatedMorphCube/glTF-Quantized/AnimatedMorphCube.gltf"
    g = o.load(path)
    out = g.json["animations"][0]["samplers"][0]["output"]
    assert g.json["accessors"][out]["componentType"] == o.UBYTE
    decoded = read_accessor(read_document(path), out)
    raw = o.accessor_raw(g, out)
    np.testing.assert_array_equal(decoded, raw / 255.0)
    assert decoded.min() >= 0 and decoded.max() <= 1 and decoded.max() > 0.5


def test_normalised_signed_integers_clamp_at_minus_one(tmp_path):
    b = o.Builder()
    shorts = b.add(np.array([-32768, -32767, 0, 32767], "<i2"), "SCALAR", o.SHORT, normalized=True)
    sbytes = b.add(np.array([-128, -127, 0, 127], "<i1"), "SCALAR", o.BYTE, normalized=True)
    path = b.write(tmp_path / "n.gltf", {"asset": {"version": "2.0"}}, embedded=True)
    doc = read_document(path)
    for i in (shorts, sbytes):
        np.testing.assert_array_equal(read_accessor(doc, i)[:, 0], [-1.0, -1.0, 0.0, 1.0])
        np.testing.assert_array_equal(o.accessor_float(o.load(path), i)[:, 0], [-1, -1, 0, 1])


def test_accessor_past_the_end_of_its_view_is_an_error(tmp_path):
    b = o.Builder()
    acc = b.add(np.zeros((4, 3), "<f4"), "VEC3")
    b.accessors[acc]["count"] = 5
    path = b.write(tmp_path / "short.gltf", {"asset": {"version": "2.0"}}, embedded=True)
    with pytest.raises(RetimeError, match=r"accessors\[0\].*needs 60 bytes"):
        read_accessor(read_document(path), acc)


def test_oracle_reads_the_raw_json_of_a_glb():
    path = o.MODELS / "BoxAnimated/glTF-Binary/BoxAnimated.glb"
    text = json.loads(json.dumps(o.raw_json(path)))
    assert text == read_document(path).json
    assert o.load(path).bin_chunk is not None
