"""An independent glTF decoder for the tests, which must not trust retime's own glTF reader.

Files are parsed with pygltflib (plus a few lines of GLB chunk parsing for the raw JSON), and
accessors are decoded here with numpy: byte strides, normalised integers, sparse substitution,
data URIs, the GLB BIN chunk and external buffers. Nothing of retime is imported (and the
constants below are this module's own, not the builder's, so that a mistake in one is not
repeated by the other).
"""

from __future__ import annotations

import base64
import copy
import hashlib
import json
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np
import pygltflib

FLOAT, BYTE, UBYTE, SHORT, USHORT, UINT = 5126, 5120, 5121, 5122, 5123, 5125
DTYPES = {
    BYTE: np.dtype("<i1"),
    UBYTE: np.dtype("<u1"),
    SHORT: np.dtype("<i2"),
    USHORT: np.dtype("<u2"),
    UINT: np.dtype("<u4"),
    FLOAT: np.dtype("<f4"),
}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
GLB_JSON, GLB_BIN = 0x4E4F534A, 0x004E4942
CUBIC, STEP, LINEAR = "CUBICSPLINE", "STEP", "LINEAR"


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_hashes(paths: Iterator[Path] | list[Path]) -> dict[str, str]:
    return {str(p): sha(p.read_bytes()) for p in paths}


def files_of(path: Path) -> list[Path]:
    """A glTF file and the external files (buffers, images) it names."""
    doc = raw_json(path)
    found = [path]
    for item in [*doc.get("buffers", []), *doc.get("images", [])]:
        uri = item.get("uri")
        if uri and not uri.startswith("data:"):
            found.append(path.parent / unquote(uri))
    return found


# ---- containers ---------------------------------------------------------------------------------


def glb_chunks(data: bytes) -> list[tuple[int, bytes]]:
    """The chunks of a GLB as ``(type, body)``; checks the header's total length."""
    magic, version, length = struct.unpack_from("<III", data)
    assert magic == 0x46546C67 and version == 2, "not a glTF 2.0 GLB"
    assert length == len(data), f"GLB header says {length} bytes, file has {len(data)}"
    chunks, offset = [], 12
    while offset < length:
        size, kind = struct.unpack_from("<II", data, offset)
        assert size % 4 == 0, f"GLB chunk at {offset} is not padded to 4 bytes"
        chunks.append((kind, data[offset + 8 : offset + 8 + size]))
        offset += 8 + size
    assert offset == length
    return chunks


def raw_json(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The glTF JSON exactly as the file holds it (a .gltf, or a .glb's JSON chunk)."""
    data = Path(path).read_bytes()
    if data[:4] == b"glTF":
        kind, body = glb_chunks(data)[0]
        assert kind == GLB_JSON
        return json.loads(body)
    return json.loads(data)


@dataclass
class Gltf:
    """A parsed glTF file: pygltflib's model, the raw JSON, and every buffer's bytes."""

    path: Path
    doc: pygltflib.GLTF2
    json: dict[str, Any]
    buffers: list[bytes]
    binary: bool
    bin_chunk: bytes | None = field(default=None, repr=False)


def load(path: str | os.PathLike[str]) -> Gltf:
    path = Path(path)
    data = path.read_bytes()
    binary = data[:4] == b"glTF"
    doc = pygltflib.GLTF2().load(str(path))
    bin_chunk = None
    if binary:
        chunks = glb_chunks(data)
        bin_chunk = next((body for kind, body in chunks[1:] if kind == GLB_BIN), None)
    buffers = []
    for i, buf in enumerate(doc.buffers):
        if buf.uri is None:
            assert binary and i == 0 and bin_chunk is not None, f"buffer {i} has no data"
            content = bin_chunk
        elif buf.uri.startswith("data:"):
            header, _, payload = buf.uri.partition(",")
            assert header.endswith(";base64"), header
            content = base64.b64decode(payload)
        else:
            content = (path.parent / unquote(buf.uri)).read_bytes()
        assert len(content) >= buf.byteLength, f"buffer {i} shorter than its byteLength"
        buffers.append(content)
    return Gltf(path, doc, raw_json(path), buffers, binary, bin_chunk)


# ---- accessors ----------------------------------------------------------------------------------


def _view_slice(g: Gltf, view_index: int) -> tuple[bytes, int, int]:
    view = g.doc.bufferViews[view_index]
    data = g.buffers[view.buffer]
    start = view.byteOffset or 0
    assert start + view.byteLength <= len(data), f"bufferView {view_index} past its buffer"
    return data, start, view.byteLength


def accessor_raw(g: Gltf, index: int) -> np.ndarray:
    """Accessor ``index`` as stored: ``(count, components)`` in its component type."""
    acc = g.doc.accessors[index]
    dtype = DTYPES[acc.componentType]
    width = WIDTHS[acc.type]
    if acc.type in ("MAT2", "MAT3") and dtype.itemsize < 4:
        raise NotImplementedError("matrix column padding of small component types")
    count = acc.count
    element = dtype.itemsize * width
    if acc.bufferView is None:
        out = np.zeros((count, width), dtype)
    else:
        data, start, length = _view_slice(g, acc.bufferView)
        stride = g.doc.bufferViews[acc.bufferView].byteStride or element
        first = start + (acc.byteOffset or 0)
        assert (acc.byteOffset or 0) + stride * (count - 1) + element <= length or count == 0
        if stride == element:
            raw = data[first : first + count * element]
        else:  # one element at a time: deliberately unlike retime's strided ndarray view
            raw = b"".join(
                data[first + i * stride : first + i * stride + element] for i in range(count)
            )
        out = np.frombuffer(raw, dtype).reshape(count, width).copy()
    if acc.sparse is not None:
        n = acc.sparse.count
        idx_info, val_info = acc.sparse.indices, acc.sparse.values
        data, start, _ = _view_slice(g, idx_info.bufferView)
        indices = np.frombuffer(
            data, DTYPES[idx_info.componentType], n, start + (idx_info.byteOffset or 0)
        )
        data, start, _ = _view_slice(g, val_info.bufferView)
        values = np.frombuffer(data, dtype, n * width, start + (val_info.byteOffset or 0))
        assert np.all(np.diff(indices.astype(np.int64)) > 0), "sparse indices must increase"
        out[indices.astype(np.int64)] = values.reshape(n, width)
    return out


def dequantize(raw: np.ndarray, normalized: bool) -> np.ndarray:
    """glTF 2.0 spec 3.11 ("Animations"): normalised integers to floats; others as float64."""
    if not normalized or raw.dtype.kind == "f":
        return raw.astype(np.float64)
    bits = raw.dtype.itemsize * 8
    if raw.dtype.kind == "i":
        return np.maximum(raw.astype(np.float64) / (2 ** (bits - 1) - 1), -1.0)
    return raw.astype(np.float64) / (2**bits - 1)


def accessor_float(g: Gltf, index: int) -> np.ndarray:
    return dequantize(accessor_raw(g, index), bool(g.doc.accessors[index].normalized))


def accessor_signature(g: Gltf, index: int) -> dict[str, Any]:
    """What must survive of an accessor wherever it lands: its JSON without buffer positions,
    its view's properties, and a hash of its decoded data."""
    acc = copy.deepcopy(g.json["accessors"][index])
    acc.pop("bufferView", None)
    acc.pop("byteOffset", None)
    for part in ("indices", "values"):
        if part in acc.get("sparse", {}):
            acc["sparse"][part].pop("bufferView")
            acc["sparse"][part].pop("byteOffset", None)
    view = {}
    if "bufferView" in g.json["accessors"][index]:
        view = dict(g.json["bufferViews"][g.json["accessors"][index]["bufferView"]])
        for key in ("buffer", "byteOffset", "byteLength"):
            view.pop(key, None)
    raw = accessor_raw(g, index)
    return {"json": acc, "view": view, "dtype": raw.dtype.str, "data": sha(raw.tobytes())}


def view_signature(g: Gltf, index: int) -> dict[str, Any]:
    view = dict(g.json["bufferViews"][index])
    data, start, length = _view_slice(g, index)
    for key in ("buffer", "byteOffset"):
        view.pop(key, None)
    return {"view": view, "data": sha(data[start : start + length])}


# ---- animation channels -------------------------------------------------------------------------


@dataclass
class Channel:
    """One animation channel, decoded independently of retime."""

    animation: int
    index: int
    sampler: int
    node: int | None
    path: str
    interpolation: str
    input: int
    output: int
    times: np.ndarray  # (n,) as stored (float32)
    raw: np.ndarray  # output accessor as stored, (count, components)
    normalized: bool

    @property
    def key(self) -> tuple[int, int]:
        return (self.animation, self.index)

    @property
    def keys(self) -> int:
        return int(self.times.shape[0])

    def keyed(self) -> np.ndarray:
        """Output as ``(keys, 1 or 3, components)``: for weights one scalar per target."""
        per = 3 if self.interpolation == CUBIC else 1
        assert self.raw.size % (self.keys * per) == 0, "output count does not match input"
        return self.raw.reshape(self.keys, per, -1)

    @property
    def values_raw(self) -> np.ndarray:
        keyed = self.keyed()
        return keyed[:, 1] if self.interpolation == CUBIC else keyed[:, 0]

    @property
    def values(self) -> np.ndarray:
        return dequantize(self.values_raw, self.normalized)

    @property
    def in_tangents(self) -> np.ndarray:
        assert self.interpolation == CUBIC
        return dequantize(self.keyed()[:, 0], self.normalized)

    @property
    def out_tangents(self) -> np.ndarray:
        assert self.interpolation == CUBIC
        return dequantize(self.keyed()[:, 2], self.normalized)


def channels(g: Gltf) -> dict[tuple[int, int], Channel]:
    found = {}
    for a, anim in enumerate(g.doc.animations):
        for c, ch in enumerate(anim.channels):
            sampler = anim.samplers[ch.sampler]
            times = accessor_raw(g, sampler.input)
            assert times.shape[1] == 1 and times.dtype == np.float32, "input must be float SCALAR"
            found[a, c] = Channel(
                animation=a,
                index=c,
                sampler=ch.sampler,
                node=ch.target.node,
                path=ch.target.path,
                interpolation=sampler.interpolation or LINEAR,
                input=sampler.input,
                output=sampler.output,
                times=times[:, 0],
                raw=accessor_raw(g, sampler.output),
                normalized=bool(g.doc.accessors[sampler.output].normalized),
            )
    return found


def interpolations(doc: dict[str, Any]) -> list[str]:
    """Each animation channel's sampler interpolation in file order, from the raw JSON."""
    return [
        anim["samplers"][ch["sampler"]].get("interpolation", "LINEAR")
        for anim in doc.get("animations", [])
        for ch in anim.get("channels", [])
    ]


# ---- references ---------------------------------------------------------------------------------


def accessor_refs(j: dict[str, Any]) -> Iterator[tuple[dict[str, Any], str]]:
    """Every place of the core spec (and EXT_mesh_gpu_instancing) holding an accessor index."""
    for mesh in j.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attributes = prim.get("attributes", {})
            yield from ((attributes, k) for k in attributes)
            if "indices" in prim:
                yield prim, "indices"
            for target in prim.get("targets", []):
                yield from ((target, k) for k in target)
    for skin in j.get("skins", []):
        if "inverseBindMatrices" in skin:
            yield skin, "inverseBindMatrices"
    for anim in j.get("animations", []):
        for sampler in anim.get("samplers", []):
            yield sampler, "input"
            yield sampler, "output"
    for node in j.get("nodes", []):
        attributes = node.get("extensions", {}).get("EXT_mesh_gpu_instancing", {}).get("attributes")
        yield from ((attributes, k) for k in attributes or {})


def view_holders(value: Any) -> Iterator[dict[str, Any]]:
    """Every JSON object holding a ``bufferView`` index (call it without ``bufferViews``)."""
    if isinstance(value, dict):
        if isinstance(value.get("bufferView"), int):
            yield value
        for item in value.values():
            yield from view_holders(item)
    elif isinstance(value, list):
        for item in value:
            yield from view_holders(item)
