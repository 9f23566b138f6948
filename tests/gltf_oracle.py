"""An independent glTF decoder and round-trip oracle for the glTF tests.

The tests must not trust retime's own glTF reader, so this module parses files with pygltflib
(plus a few lines of GLB chunk parsing for the raw JSON) and decodes accessors itself with
numpy: byte strides, normalised integers, sparse substitution, data URIs, the GLB BIN chunk and
external buffers. The only piece of retime used is the Hermite module, which *defines* the
expected tangents (``retime.hermite.hermite_slopes``).

Also here:

* :class:`Builder`: writes small synthetic glTF files (strided views, sparse accessors,
  quantised outputs, shared samplers) with the standard library and numpy, not with retime;
* :func:`check_roundtrip`: every check the issue asks of one output against its input;
* :func:`corpus`: the outputs the glTF tests share (each real and made fixture smoothed with
  the option sets the tests need), built once per test session, and their validator reports
  and three.js samples, so that every output is validated and played without paying for a
  Node start-up per test.
"""

from __future__ import annotations

import atexit
import base64
import copy
import functools
import hashlib
import itertools
import json
import os
import shutil
import struct
import tempfile
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np
import pygltflib

REPO = Path(__file__).resolve().parent.parent
MODELS = REPO / "fixtures" / "gltf-sample-assets" / "Models"
MADE = REPO / "fixtures" / "made"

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


def smoothed_by_rule(ch: Channel, paths=("translation",), include_step: bool = False) -> bool:
    """The issue's rule: which channels ``smooth`` rewrites as CUBICSPLINE."""
    return (
        ch.path in paths
        and ch.path != "rotation"
        and (ch.interpolation != STEP or include_step)
        and ch.keys >= 2
    )


def expected_slopes(ch: Channel, **rule: Any) -> tuple[np.ndarray, np.ndarray]:
    """``hermite_slopes`` of a channel's keys (times and values as the file stores them)."""
    from retime.hermite import hermite_slopes

    return hermite_slopes(ch.times.astype(np.float64), ch.values, **rule)


# ---- references, waste and canonical JSON -------------------------------------------------------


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


def unreferenced(j: dict[str, Any]) -> dict[str, set[int]]:
    """Indices of accessors, buffer views and samplers nothing refers to."""
    used_acc = {holder[key] for holder, key in accessor_refs(j)}
    rest = {k: v for k, v in j.items() if k != "bufferViews"}
    used_views = {h["bufferView"] for h in view_holders(rest)}
    samplers = {
        (a, s)
        for a, anim in enumerate(j.get("animations", []))
        for s in range(len(anim.get("samplers", [])))
    }
    used_samplers = {
        (a, ch["sampler"])
        for a, anim in enumerate(j.get("animations", []))
        for ch in anim.get("channels", [])
    }
    return {
        "accessors": set(range(len(j.get("accessors", [])))) - used_acc,
        "bufferViews": set(range(len(j.get("bufferViews", [])))) - used_views,
        "samplers": samplers - used_samplers,
    }


def _union_length(ranges: list[tuple[int, int]]) -> int:
    total, end = 0, None
    for lo, hi in sorted(ranges):
        if end is None or lo > end:
            total += hi - lo
            end = hi
        elif hi > end:
            total += hi - end
            end = hi
    return total


def dead_view_bytes(g: Gltf) -> int:
    """Bytes inside buffer views that no accessor, sparse part or other holder reaches.

    Interleaved (``byteStride``) views are not counted: when one accessor of such a view is
    replaced, the others keep their bytes (and stride) where they were.
    """
    j = g.json
    ranges: dict[int, list[tuple[int, int]]] = {i: [] for i in range(len(j.get("bufferViews", [])))}
    for acc in j.get("accessors", []):
        dtype, width = DTYPES[acc["componentType"]], WIDTHS[acc["type"]]
        element = dtype.itemsize * width
        if "bufferView" in acc:
            view = j["bufferViews"][acc["bufferView"]]
            stride = view.get("byteStride", element)
            lo = acc.get("byteOffset", 0)
            ranges[acc["bufferView"]].append((lo, lo + stride * (acc["count"] - 1) + element))
        sparse = acc.get("sparse")
        if sparse:
            n = sparse["count"]
            idx = sparse["indices"]
            lo = idx.get("byteOffset", 0)
            size = DTYPES[idx["componentType"]].itemsize
            ranges[idx["bufferView"]].append((lo, lo + n * size))
            val = sparse["values"]
            lo = val.get("byteOffset", 0)
            ranges[val["bufferView"]].append((lo, lo + n * element))
    rest = {k: v for k, v in j.items() if k not in ("bufferViews", "accessors")}
    for holder in view_holders(rest):  # images, extensions: the whole view
        i = holder["bufferView"]
        ranges[i].append((0, j["bufferViews"][i]["byteLength"]))
    return sum(
        j["bufferViews"][i]["byteLength"] - _union_length(r)
        for i, r in ranges.items()
        if r and "byteStride" not in j["bufferViews"][i]
    )


def canonical(g: Gltf) -> dict[str, Any]:
    """The JSON with index references replaced by what they point at, and the parts that
    smoothing may legitimately change (sampler data, buffer layout, generator) left out.

    Equal canonical forms mean: meshes, skins, materials, images, nodes, scenes, cameras,
    extensions, extras, names and the mesh/skin/image data are all unchanged.
    """
    j = copy.deepcopy(g.json)
    for holder, key in list(accessor_refs({k: v for k, v in j.items() if k != "animations"})):
        holder[key] = {"accessor": accessor_signature(g, holder[key])}
    rest = {k: v for k, v in j.items() if k not in ("accessors", "bufferViews", "buffers")}
    for holder in list(view_holders(rest)):
        holder["bufferView"] = view_signature(g, holder["bufferView"])
    for anim in j.get("animations", []):
        samplers = anim.pop("samplers", [])
        anim["channels"] = [
            {
                **{k: v for k, v in ch.items() if k != "sampler"},
                "sampler": {
                    k: v
                    for k, v in samplers[ch["sampler"]].items()
                    if k not in ("input", "output", "interpolation")
                },
            }
            for ch in anim.get("channels", [])
        ]
    j.get("asset", {}).pop("generator", None)
    for image in j.get("images", []):
        uri = image.get("uri")
        if uri and not uri.startswith("data:") and "://" not in uri:
            image["uri"] = str((g.path.parent / unquote(uri)).resolve())
    buffers = j.pop("buffers", [])
    j["buffer0"] = {k: v for k, v in (buffers or [{}])[0].items() if k not in ("uri", "byteLength")}
    j.pop("accessors", None)
    j.pop("bufferViews", None)
    return j


# ---- the round-trip check -----------------------------------------------------------------------


@dataclass
class RoundTrip:
    """What :func:`check_roundtrip` found: which channels were smoothed, which kept."""

    src: Gltf
    dst: Gltf
    before: dict[tuple[int, int], Channel]
    after: dict[tuple[int, int], Channel]
    smoothed: list[tuple[int, int]]
    kept: list[tuple[int, int]]


def _assert_same_keys(a: Channel, b: Channel, where: str) -> None:
    assert (b.node, b.path) == (a.node, a.path), f"{where}: target changed"
    assert b.times.tobytes() == a.times.tobytes(), f"{where}: key times changed"


def check_roundtrip(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    paths: tuple[str, ...] = ("translation",),
    include_step: bool = False,
    orphans_ok: bool = False,
    **rule: Any,
) -> RoundTrip:
    """Every property the issue asks of ``dst`` = ``retime smooth src`` (raises AssertionError).

    ``rule`` holds the Hermite options (``rule``/``ends``/``continuity`` of ``hermite_slopes``);
    ``orphans_ok`` tolerates unreferenced accessors (and the bytes they hold).
    """
    a, b = load(src), load(dst)
    before, after = channels(a), channels(b)
    assert before.keys() == after.keys(), "channels added or removed"
    smoothed, kept = [], []
    for key, old in before.items():
        new = after[key]
        where = f"{Path(dst).name} animations[{key[0]}].channels[{key[1]}] ({old.path})"
        _assert_same_keys(old, new, where)
        assert accessor_signature(b, new.input) == accessor_signature(a, old.input), (
            f"{where}: input accessor changed"
        )
        if smoothed_by_rule(old, paths, include_step):
            smoothed.append(key)
            assert new.interpolation == CUBIC, f"{where}: not CUBICSPLINE"
            acc_old = b.json["accessors"][new.output]
            assert acc_old["componentType"] == FLOAT and not acc_old.get("normalized"), where
            assert "sparse" not in acc_old, where
            assert acc_old["type"] == a.json["accessors"][old.output]["type"], where
            per = 1 if old.interpolation == CUBIC else 3
            assert new.raw.size == old.raw.size * per, f"{where}: output count"
            if old.values_raw.dtype == np.float32:
                expected_values = old.values_raw
            else:  # normalised integers: their float value, as float32
                expected_values = old.values.astype("<f4")
            assert new.values_raw.tobytes() == expected_values.tobytes(), (
                f"{where}: key values are not bit-identical"
            )
            want_in, want_out = expected_slopes(old, **rule)
            scale = max(1.0, float(np.abs(want_in).max()), float(np.abs(want_out).max()))
            for got, want, side in (
                (new.in_tangents, want_in, "in"),
                (new.out_tangents, want_out, "out"),
            ):
                np.testing.assert_allclose(
                    got, want, rtol=1e-6, atol=1e-6 * scale, err_msg=f"{where}: {side}-tangents"
                )
        else:
            kept.append(key)
            assert new.interpolation == old.interpolation, f"{where}: interpolation changed"
            assert new.raw.dtype == old.raw.dtype, f"{where}: output type changed"
            assert new.raw.tobytes() == old.raw.tobytes(), f"{where}: output data changed"
            assert accessor_signature(b, new.output) == accessor_signature(a, old.output), (
                f"{where}: output accessor changed"
            )

    assert canonical(b) == canonical(a), "JSON outside the animation data changed"
    gen_a = a.json["asset"].get("generator", "")
    gen_b = b.json["asset"].get("generator", "")
    assert gen_b == gen_a or (gen_b.startswith(gen_a) and "retime" in gen_b[len(gen_a) :]), (
        f"generator {gen_a!r} became {gen_b!r}"
    )
    check_layout(a, b, orphans_ok=orphans_ok)
    return RoundTrip(a, b, before, after, smoothed, kept)


def check_layout(a: Gltf, b: Gltf, *, orphans_ok: bool = False) -> None:
    """No unreferenced objects, no dead or gap bytes the input did not have, one tight buffer,
    the container that ``b``'s suffix asks for."""
    for kind, orphans in unreferenced(b.json).items():
        if orphans_ok and kind == "accessors":
            continue
        assert len(orphans) <= len(unreferenced(a.json)[kind]), f"unreferenced {kind}: {orphans}"
    j = b.json
    views = j.get("bufferViews", [])
    assert len(j.get("buffers", [])) == (1 if views else 0), "expected one buffer"
    if views:
        end = 0
        for view in sorted(views, key=lambda v: v.get("byteOffset", 0)):
            assert view["buffer"] == 0
            start = view.get("byteOffset", 0)
            assert start == end + (-end % 4), f"gap or overlap before {view} (end {end})"
            end = start + view["byteLength"]
        assert j["buffers"][0]["byteLength"] == end, "buffer is larger than its views"
        assert len(b.buffers[0]) == end + (-end % 4 if b.binary else 0)
    assert orphans_ok or dead_view_bytes(b) <= dead_view_bytes(a), (
        f"dead bytes inside buffer views: {dead_view_bytes(b)} (input {dead_view_bytes(a)})"
    )

    def duplicates(g: Gltf) -> int:
        signatures = Counter(
            json.dumps(accessor_signature(g, i), sort_keys=True)
            for i in range(len(g.json.get("accessors", [])))
        )
        return sum(n - 1 for n in signatures.values())

    assert duplicates(b) <= duplicates(a), "identical accessors written more than once"
    # Container: by the output suffix; a .gltf embeds its buffer iff the input embedded all.
    if b.path.suffix.lower() == ".glb":
        assert b.binary
        if views:
            assert "uri" not in j["buffers"][0] and b.bin_chunk is not None
    else:
        assert not b.binary
        if views:
            uri = j["buffers"][0]["uri"]
            embedded = bool(a.json.get("buffers")) and all(
                buf.get("uri", "").startswith("data:") for buf in a.json["buffers"]
            )
            if embedded:
                assert uri.startswith("data:"), "embedded input, external output"
            else:
                assert unquote(uri) == b.path.stem + ".bin", uri
                assert (b.path.parent / unquote(uri)).stat().st_size == j["buffers"][0][
                    "byteLength"
                ]


# ---- synthetic files ----------------------------------------------------------------------------


class Builder:
    """Assemble a small glTF by hand (bytes, views and accessors exactly as asked)."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def view(self, data: bytes, **props: Any) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.views[-1].update(props)
        self.blob += data
        return len(self.views) - 1

    def accessor(self, **props: Any) -> int:
        self.accessors.append(props)
        return len(self.accessors) - 1

    def add(
        self,
        array: np.ndarray,
        kind: str,
        component: int = FLOAT,
        *,
        normalized: bool = False,
        bounds: bool = False,
        **view_props: Any,
    ) -> int:
        view = self.view(np.ascontiguousarray(array).tobytes(), **view_props)
        flat = np.asarray(array).reshape(-1, WIDTHS[kind])
        acc: dict[str, Any] = {
            "bufferView": view,
            "componentType": component,
            "count": len(flat),
            "type": kind,
        }
        if normalized:
            acc["normalized"] = True
        if bounds:
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        return self.accessor(**acc)

    def times(self, values: list[float]) -> int:
        return self.add(np.asarray(values, "<f4"), "SCALAR", bounds=True)

    def triangle(self) -> dict[str, Any]:
        pos = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.5, 0]], dtype="<f4")
        position = self.add(pos, "VEC3", bounds=True, target=34962)
        return {"primitives": [{"attributes": {"POSITION": position}}]}

    def write(self, path: Path, body: dict[str, Any], *, embedded: bool = False) -> Path:
        self.blob += b"\0" * (-len(self.blob) % 4)
        doc: dict[str, Any] = {"asset": {"version": "2.0", "generator": "gltf_oracle.Builder"}}
        doc.update(body)
        doc["accessors"] = self.accessors
        doc["bufferViews"] = self.views
        if embedded:
            uri = "data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()
        else:
            uri = path.stem + ".bin"
            (path.parent / uri).write_bytes(bytes(self.blob))
        doc["buffers"] = [{"byteLength": len(self.blob), "uri": uri}]
        path.write_text(json.dumps(doc, indent=2))
        return path


def animated_scene(b: Builder, samplers, channels, nodes: int, **extra: Any) -> dict[str, Any]:
    mesh = b.triangle()
    return {
        "scene": 0,
        "scenes": [{"nodes": list(range(nodes))}],
        "nodes": [{"name": f"N{i}", "mesh": 0} for i in range(nodes)],
        "meshes": [mesh],
        "animations": [{"name": "Synthetic", "samplers": samplers, "channels": channels}],
        **extra,
    }


PATH = np.array([[0, 0, 0], [1, 0.5, 0], [1.5, 2, 0.25], [3, 2, 1], [3.5, 1, 2]], dtype="<f4")
PATH_TIMES = [0.0, 0.4, 1.0, 1.2, 2.5]


def make_strided(path: Path) -> Path:
    """Translation and scale outputs interleaved in one view with byteStride 24, and an input
    accessor at a non-zero byteOffset of a view it shares with another input."""
    b = Builder()
    scale = (1 + 0.1 * PATH).astype("<f4")
    interleaved = np.concatenate([PATH, scale], axis=1).astype("<f4")  # (5, 6)
    view = b.view(interleaved.tobytes(), byteStride=24)
    trans = b.accessor(bufferView=view, byteOffset=0, componentType=FLOAT, count=5, type="VEC3")
    sc = b.accessor(bufferView=view, byteOffset=12, componentType=FLOAT, count=5, type="VEC3")
    two = np.asarray([0.0, 1.0], "<f4")
    times_view = b.view(np.concatenate([two, np.asarray(PATH_TIMES, "<f4")]).tobytes())
    t2 = b.accessor(
        bufferView=times_view, componentType=FLOAT, count=2, type="SCALAR", min=[0.0], max=[1.0]
    )
    t5 = b.accessor(
        bufferView=times_view,
        byteOffset=8,
        componentType=FLOAT,
        count=5,
        type="SCALAR",
        min=[0.0],
        max=[2.5],
    )
    two_keys = b.add(np.asarray([[0, 0, 0], [0, 0, 4]], "<f4"), "VEC3")
    samplers = [
        {"input": t5, "output": trans},
        {"input": t5, "output": sc},
        {"input": t2, "output": two_keys},
    ]
    channels = [
        {"sampler": 0, "target": {"node": 0, "path": "translation"}},
        {"sampler": 1, "target": {"node": 0, "path": "scale"}},
        {"sampler": 2, "target": {"node": 1, "path": "translation"}},
    ]
    return b.write(path, animated_scene(b, samplers, channels, 2))


def make_shared_sampler(path: Path) -> Path:
    """One LINEAR sampler driving a translation and a scale channel (only the translation is
    smoothed by default: the sampler must be split), one output accessor used by a LINEAR and
    a STEP sampler in two animations, and extensions, a camera, lights and extras to keep."""
    b = Builder()
    t = b.times(PATH_TIMES)
    out = b.add(PATH + 1, "VEC3")
    other = b.add(PATH[::-1] * 2, "VEC3")
    scene = animated_scene(
        b,
        [{"input": t, "output": out, "interpolation": "LINEAR"}],
        [
            {"sampler": 0, "target": {"node": 0, "path": "translation"}},
            {"sampler": 0, "target": {"node": 1, "path": "scale"}},
        ],
        3,
    )
    scene["animations"].append(
        {
            "name": "Second",
            "samplers": [
                {"input": t, "output": other, "interpolation": "STEP", "extras": {"s": 0}},
                {"input": t, "output": other, "interpolation": "LINEAR", "extras": {"s": 1}},
            ],
            "channels": [
                {"sampler": 0, "target": {"node": 2, "path": "translation"}},
                {"sampler": 1, "target": {"node": 1, "path": "translation"}},
            ],
            "extras": {"second": True},
        }
    )
    # Everything else that must survive: extensions (used and required), a camera, lights,
    # a material, names and extras at several levels, asset copyright and extras.
    scene["extensionsUsed"] = ["KHR_lights_punctual", "KHR_materials_emissive_strength"]
    scene["extensionsRequired"] = ["KHR_lights_punctual"]
    scene["extensions"] = {
        "KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 0.5, 0.25]}]}
    }
    scene["cameras"] = [
        {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}, "name": "Cam"}
    ]
    scene["nodes"][0]["camera"] = 0
    scene["nodes"][2]["extensions"] = {"KHR_lights_punctual": {"light": 0}}
    scene["nodes"][1]["extras"] = {"rig": {"side": "L"}}
    scene["materials"] = [
        {
            "name": "Glow",
            "emissiveFactor": [1, 1, 1],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}},
            "extras": {"shader": "glow"},
        }
    ]
    scene["meshes"][0]["primitives"][0]["material"] = 0
    scene["meshes"][0]["name"] = "Tri"
    scene["animations"][0]["samplers"][0]["extras"] = {"shared": "by two paths"}
    scene["animations"][0]["channels"][1]["extras"] = {"scale": True}
    doc_path = b.write(path, scene, embedded=True)
    doc = json.loads(doc_path.read_text())
    doc["asset"].update(copyright="CC0 test data", extras={"exporter": {"build": 12}})
    doc_path.write_text(json.dumps(doc, indent=2))
    return doc_path


def make_sparse(path: Path) -> Path:
    """Sparse animation accessors: a translation output with a base view and 2 substituted
    keys, one with no base view at all, and a STEP channel whose times are sparse too."""
    b = Builder()
    t = b.times(PATH_TIMES)
    base = b.view(np.zeros((5, 3), "<f4").tobytes())
    idx = b.view(np.asarray([1, 3], "<u1").tobytes())
    vals = b.view(np.asarray([[1, 2, 3], [4, 5, 6]], "<f4").tobytes())
    idx16 = b.view(np.asarray([0, 2, 4], "<u2").tobytes())
    vals3 = b.view(np.asarray([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "<f4").tobytes())
    sparse_out = b.accessor(
        bufferView=base,
        componentType=FLOAT,
        count=5,
        type="VEC3",
        sparse={
            "count": 2,
            "indices": {"bufferView": idx, "componentType": UBYTE},
            "values": {"bufferView": vals},
        },
    )
    viewless = b.accessor(
        componentType=FLOAT,
        count=5,
        type="VEC3",
        sparse={
            "count": 3,
            "indices": {"bufferView": idx16, "componentType": USHORT},
            "values": {"bufferView": vals3},
        },
    )
    # Times 0, 1, 2, 3, 4 made from a base of 0, 1, 0, 3, 0 and sparse keys 2 and 4.
    tbase = b.view(np.asarray([0, 1, 0, 3, 0], "<f4").tobytes())
    tidx = b.view(np.asarray([2, 4], "<u4").tobytes())
    tval = b.view(np.asarray([2, 4], "<f4").tobytes())
    sparse_t = b.accessor(
        bufferView=tbase,
        componentType=FLOAT,
        count=5,
        type="SCALAR",
        min=[0.0],
        max=[4.0],
        sparse={
            "count": 2,
            "indices": {"bufferView": tidx, "componentType": UINT},
            "values": {"bufferView": tval},
        },
    )
    samplers = [
        {"input": t, "output": sparse_out},
        {"input": t, "output": viewless},
        {"input": sparse_t, "output": viewless, "interpolation": "STEP"},
        {"input": sparse_t, "output": sparse_out},
    ]
    channels = [
        {"sampler": i, "target": {"node": i, "path": "translation"}} for i in range(len(samplers))
    ]
    return b.write(path, animated_scene(b, samplers, channels, len(samplers)))


def make_quantized(path: Path) -> Path:
    """Animation outputs as integers: translation as normalised SHORT and as plain UNSIGNED_BYTE,
    scale as normalised BYTE (core glTF allows neither for translation or scale: the validator
    reports ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT, and smoothing them all makes the
    file valid), rotation as normalised BYTE (valid, left alone)."""
    b = Builder()
    t = b.times(PATH_TIMES)
    trans_q = b.add(np.round(PATH / 4 * 32767).astype("<i2"), "VEC3", SHORT, normalized=True)
    trans_u = b.add((PATH * 10).astype("<u1"), "VEC3", UBYTE)
    scale_b = b.add(np.round(PATH / 4 * 127).astype("<i1"), "VEC3", BYTE, normalized=True)
    angles = np.linspace(0, 2, 5)
    quat = np.stack([np.zeros(5), np.sin(angles / 2), np.zeros(5), np.cos(angles / 2)], axis=1)
    rot = b.add(np.round(quat * 127).astype("<i1"), "VEC4", BYTE, normalized=True)
    samplers = [
        {"input": t, "output": trans_q},
        {"input": t, "output": trans_u},
        {"input": t, "output": scale_b},
        {"input": t, "output": rot},
    ]
    channels = [
        {"sampler": 0, "target": {"node": 0, "path": "translation"}},
        {"sampler": 1, "target": {"node": 1, "path": "translation"}},
        {"sampler": 2, "target": {"node": 1, "path": "scale"}},
        {"sampler": 3, "target": {"node": 0, "path": "rotation"}},
    ]
    return b.write(path, animated_scene(b, samplers, channels, 2))


# ---- the shared corpus --------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One ``smooth`` run of the corpus: input, output path (relative), options."""

    name: str
    src: str  # relative to fixtures/, or "synthetic/NAME" (built), or "case:NAME" (an output)
    dst: str
    options: tuple[tuple[str, Any], ...] = ()

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.options)

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(self.kwargs.get("paths", ("translation",)))

    @property
    def include_step(self) -> bool:
        return bool(self.kwargs.get("include_step", False))

    @property
    def rule(self) -> dict[str, Any]:
        kw = self.kwargs
        out = {"rule": kw.get("method", "frame-aware"), "ends": kw.get("ends", "zero")}
        out["continuity"] = kw.get("continuity", "shape")
        return out


def _m(model: str, variant: str, name: str | None = None) -> str:
    return f"gltf-sample-assets/Models/{model}/{variant}/{name or model}" + (
        ".glb" if variant == "glTF-Binary" else ".gltf"
    )


SCALE = (("paths", ("translation", "scale")),)
WEIGHTS = (("paths", ("weights",)),)

CASES = [
    Case("interp_gltf", _m("InterpolationTest", "glTF"), "interp/InterpolationTest.gltf"),
    Case("interp_glb", _m("InterpolationTest", "glTF-Binary"), "interp_glb/Interp.glb"),
    Case("interp_scale", _m("InterpolationTest", "glTF"), "interp_scale/Interp.glb", SCALE),
    Case(
        "interp_step",
        _m("InterpolationTest", "glTF"),
        "interp_step/Interp.gltf",
        (*SCALE, ("include_step", True)),
    ),
    Case(
        "interp_elsewhere",
        _m("InterpolationTest", "glTF"),
        "elsewhere/deeper/Interp Moved.gltf",
    ),
    Case("box_glb", _m("BoxAnimated", "glTF-Binary"), "box_glb/Box.glb"),
    Case("box_glb_to_gltf", _m("BoxAnimated", "glTF-Binary"), "box_glb_to_gltf/Box.gltf"),
    Case("box_gltf_to_glb", _m("BoxAnimated", "glTF"), "box_gltf_to_glb/Box.glb"),
    Case("box_embedded", _m("BoxAnimated", "glTF-Embedded"), "box_embedded/Box.gltf"),
    Case("cesium", _m("CesiumMan", "glTF-Binary"), "cesium/CesiumMan.glb"),
    Case("fox", _m("Fox", "glTF-Binary"), "fox/Fox.glb"),
    Case("fox_gltf", _m("Fox", "glTF-Binary"), "fox_gltf/Fox.gltf"),
    Case("rigged_simple", _m("RiggedSimple", "glTF"), "rigged_simple/RiggedSimple.gltf"),
    Case("rigged_simple_glb", _m("RiggedSimple", "glTF-Binary"), "rigged_simple_glb/RS.glb"),
    Case("rigged_figure", _m("RiggedFigure", "glTF-Binary"), "rigged_figure/RiggedFigure.glb"),
    Case("morph_weights", _m("AnimatedMorphCube", "glTF"), "morph_weights/Morph.gltf", WEIGHTS),
    Case(
        "morph_quantized",
        _m("AnimatedMorphCube", "glTF-Quantized"),
        "morph_quantized/Morph.gltf",
        WEIGHTS,
    ),
    Case("morph_default", _m("AnimatedMorphCube", "glTF-Binary"), "morph_default/Morph.glb"),
    Case("triangle", _m("AnimatedTriangle", "glTF"), "triangle/Triangle.gltf"),
    Case("triangle_embedded", _m("AnimatedTriangle", "glTF-Embedded"), "tri_emb/Triangle.gltf"),
    Case("simple_skin", _m("SimpleSkin", "glTF-Embedded"), "simple_skin/SimpleSkin.glb"),
    Case("sparse_mesh", _m("SimpleSparseAccessor", "glTF"), "sparse_mesh/Sparse.gltf"),
    Case("paper", "made/paper_experiment.gltf", "paper/paper.gltf"),
    Case("paper_uneven", "made/paper_uneven.gltf", "paper_uneven/paper_uneven.glb"),
    Case(
        "paper_uneven_options",
        "made/paper_uneven.gltf",
        "paper_uneven_options/p.gltf",
        (("method", "centripetal"), ("ends", "one-sided"), ("continuity", "velocity")),
    ),
    Case("every", "made/every_channel.gltf", "every/every_channel.gltf"),
    Case(
        "every_all",
        "made/every_channel.gltf",
        "every_all/every_channel.glb",
        (*SCALE, ("include_step", True)),
    ),
    Case("strided", "synthetic/strided.gltf", "strided/strided.gltf"),
    Case("strided_scale", "synthetic/strided.gltf", "strided_scale/strided.glb", SCALE),
    Case("shared", "synthetic/shared.gltf", "shared/shared.gltf"),
    Case(
        "shared_step", "synthetic/shared.gltf", "shared_step/shared.glb", (("include_step", True),)
    ),
    Case("sparse_anim", "synthetic/sparse.gltf", "sparse_anim/sparse.gltf"),
    Case("quantized", "synthetic/quantized.gltf", "quantized/quantized.glb", SCALE),
    Case("resmooth_fox", "case:fox", "resmooth_fox/Fox.glb"),
    Case(
        "resmooth_interp",
        "case:interp_step",
        "resmooth_interp/Interp.gltf",
        (*SCALE, ("include_step", True)),
    ),
    Case(
        "resmooth_every",
        "case:every_all",
        "resmooth_every/every_channel.glb",
        (*SCALE, ("include_step", True)),
    ),
]
CASE_NAMES = [c.name for c in CASES]
BY_NAME = {c.name: c for c in CASES}
SYNTHETIC = {
    "strided.gltf": make_strided,
    "shared.gltf": make_shared_sampler,
    "sparse.gltf": make_sparse,
    "quantized.gltf": make_quantized,
}


@dataclass
class Corpus:
    root: Path
    inputs: dict[str, Path]  # case name -> input file
    outputs: dict[str, Path]  # case name -> output file
    results: dict[str, Any]  # case name -> retime FileResult
    hashes_before: dict[str, str]  # every input file (and its .bin/images) before the runs
    hashes_after: dict[str, str]


def _cleanup(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


@functools.lru_cache(maxsize=1)
def corpus() -> Corpus:
    """Run every :data:`CASES` entry once (in-process, through ``retime.smooth_file``)."""
    import retime

    root = Path(tempfile.mkdtemp(prefix="retime-gltf-corpus-"))
    atexit.register(_cleanup, root)
    (root / "synthetic").mkdir()
    for name, make in SYNTHETIC.items():
        make(root / "synthetic" / name)
    inputs: dict[str, Path] = {}
    for case in CASES:
        if case.src.startswith("case:"):
            continue
        base = root if case.src.startswith("synthetic/") else REPO / "fixtures"
        inputs[case.name] = base / case.src
    watched = sorted({f for p in inputs.values() for f in files_of(p)})
    before = file_hashes(watched)
    outputs, results = {}, {}
    for case in CASES:
        if case.src.startswith("case:"):
            inputs[case.name] = outputs[case.src[5:]]
        dst = root / "out" / case.dst
        results[case.name] = retime.smooth_file(inputs[case.name], dst, **case.kwargs)
        outputs[case.name] = dst
    return Corpus(root, inputs, outputs, results, before, file_hashes(watched))


@functools.lru_cache(maxsize=1)
def corpus_reports() -> dict[str, dict[str, Any]]:
    """Validator reports of every corpus input and output, in one Node run."""
    import node_tools

    c = corpus()
    files = sorted({*c.inputs.values(), *c.outputs.values()})
    return node_tools.validate_many(files)


def report_for(path: Path) -> dict[str, Any]:
    return corpus_reports()[str(Path(path).resolve())]


@functools.lru_cache(maxsize=1)
def corpus_samples() -> dict[str, dict[str, Any]]:
    """three.js samples (interpolant and mixer, between keys) of every corpus output and of
    the inputs of the cases whose unsmoothed channels are compared with the input's playback."""
    import node_tools

    c = corpus()
    jobs = {f"out:{name}": c.outputs[name] for name in played_cases()}
    jobs.update({f"in:{name}": c.inputs[name] for name in REPLAYED_INPUTS})

    def identity(path: Path) -> str:
        # Self-contained files with the same bytes play the same: sample them once.
        return sha(path.read_bytes()) if files_of(path) == [path] else str(path)

    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        futures: dict[str, Any] = {}
        for path in jobs.values():
            if identity(path) not in futures:
                futures[identity(path)] = pool.submit(
                    node_tools.three_sample, path, "between", "both"
                )
        return {key: futures[identity(path)].result() for key, path in jobs.items()}


def played_cases() -> list[str]:
    """Cases with a channel the rule smooths, or whose kept channels are compared in three."""
    c = corpus()
    return [
        case.name
        for case in CASES
        if case.name in REPLAYED_INPUTS
        or any(
            smoothed_by_rule(ch, case.paths, case.include_step)
            for ch in channels(load(c.inputs[case.name])).values()
        )
    ]


#: Cases whose input is also played by three, to compare the channels left alone.
REPLAYED_INPUTS = ("interp_scale", "every", "shared", "sparse_anim", "quantized", "box_glb")


def pairwise_times(times: np.ndarray) -> list[float]:
    """Quarter, mid and three-quarter points between consecutive keys (as sample.mjs)."""
    out: list[float] = []
    for t0, t1 in itertools.pairwise(times.astype(np.float64)):
        d = t1 - t0
        out += [t0 + 0.25 * d, t0 + 0.5 * d, t0 + 0.75 * d]
    return out
