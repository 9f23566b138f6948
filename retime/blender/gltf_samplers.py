"""The CUBICSPLINE samplers of a glTF file, read with the standard library alone.

Blender's glTF importer keeps only the key values of a CUBICSPLINE sampler; the add-on reads
the same file again for the tangents. This reader is deliberately small and independent of
the importer's internals (which change between Blender releases): JSON or GLB container,
buffers from the GLB's BIN chunk, a file beside the glTF or a ``data:`` URI, accessors with
``byteStride``, normalized integers (glTF 2.0 spec, 3.11 "Animations": rotations and weights
may be stored as normalized bytes or shorts) and sparse accessors.

A CUBICSPLINE sampler of ``n`` keys has ``3 n`` output elements, per key the in-tangent
``a``, the value ``v`` and the out-tangent ``b`` (spec Appendix C); for morph weights each
element is ``targets`` scalars. Tangents are per second: the curve between keys ``k`` and
``k+1`` (``d = t[k+1] - t[k]``, ``s`` in [0, 1]) is the cubic Hermite
``h00 v[k] + h10 d b[k] + h01 v[k+1] + h11 d a[k+1]``.
"""

from __future__ import annotations

import base64
import json
import os
import struct
from dataclasses import dataclass
from typing import Any

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

#: componentType -> (struct code, bytes, divisor of a normalized value per the spec's table)
COMPONENTS = {
    5120: ("b", 1, 127.0),
    5121: ("B", 1, 255.0),
    5122: ("h", 2, 32767.0),
    5123: ("H", 2, 65535.0),
    5125: ("I", 4, None),
    5126: ("f", 4, None),
}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class GltfReadError(ValueError):
    """The file cannot be read as glTF (the message names the file and what is wrong)."""


@dataclass(frozen=True)
class CubicSampler:
    """One CUBICSPLINE sampler: ``times`` (seconds) and, per key, ``values``,
    ``in_tangents`` and ``out_tangents`` (lists of ``width`` floats, tangents per second)."""

    times: list[float]
    values: list[list[float]]
    in_tangents: list[list[float]]
    out_tangents: list[list[float]]


def load(path: str) -> tuple[dict[str, Any], bytes | None]:
    """The JSON document of a .gltf or .glb file and the GLB's BIN chunk (None without one)."""
    with open(path, "rb") as fh:
        data = fh.read()
    if len(data) >= 12 and struct.unpack_from("<I", data, 0)[0] == GLB_MAGIC:
        doc, binary, offset = None, None, 12
        while offset + 8 <= len(data):
            length, kind = struct.unpack_from("<II", data, offset)
            chunk = data[offset + 8 : offset + 8 + length]
            if kind == CHUNK_JSON and doc is None:
                doc = json.loads(chunk.decode("utf-8"))
            elif kind == CHUNK_BIN and binary is None:
                binary = chunk
            offset += 8 + length
        if doc is None:
            raise GltfReadError(f"{path}: GLB without a JSON chunk")
        return doc, binary
    try:
        return json.loads(data.decode("utf-8")), None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GltfReadError(f"{path}: neither GLB nor glTF JSON ({exc})") from exc


class Reader:
    """Accessors of one glTF file, decoded to lists of float tuples on demand."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.doc, self._bin = load(path)
        self._buffers: dict[int, bytes] = {}

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            buf = self.doc["buffers"][index]
            uri = buf.get("uri")
            if uri is None:
                if self._bin is None:
                    raise GltfReadError(f"{self.path}: buffer {index} has no uri and no GLB BIN")
                data = self._bin
            elif uri.startswith("data:"):
                data = base64.b64decode(uri.split(",", 1)[1])
            else:
                from urllib.parse import unquote

                folder = os.path.dirname(os.path.abspath(self.path))
                with open(os.path.join(folder, unquote(uri)), "rb") as fh:
                    data = fh.read()
            self._buffers[index] = data
        return self._buffers[index]

    def _read(
        self, view_index: int | None, offset: int, component: int, width: int, count: int
    ) -> list[tuple[float, ...]]:
        code, size, _ = COMPONENTS[component]
        if view_index is None:
            return [(0.0,) * width for _ in range(count)]
        view = self.doc["bufferViews"][view_index]
        data = self.buffer(view["buffer"])
        start = view.get("byteOffset", 0) + offset
        stride = view.get("byteStride") or size * width
        fmt = "<" + code * width
        end = start + stride * (count - 1) + size * width if count else start
        if end > len(data):
            raise GltfReadError(f"{self.path}: accessor data past the end of its buffer")
        return [struct.unpack_from(fmt, data, start + i * stride) for i in range(count)]

    def accessor(self, index: int) -> list[list[float]]:
        """Accessor ``index`` as ``count`` lists of floats (normalized integers mapped to
        [-1, 1] or [0, 1] as the spec says; sparse substitutions applied)."""
        acc = self.doc["accessors"][index]
        component, width, count = acc["componentType"], WIDTHS[acc["type"]], acc["count"]
        rows = self._read(acc.get("bufferView"), acc.get("byteOffset", 0), component, width, count)
        sparse = acc.get("sparse")
        if sparse:
            n = sparse["count"]
            idx = sparse["indices"]
            where = self._read(
                idx["bufferView"], idx.get("byteOffset", 0), idx["componentType"], 1, n
            )
            val = sparse["values"]
            new = self._read(val["bufferView"], val.get("byteOffset", 0), component, width, n)
            rows = list(rows)
            for (i,), row in zip(where, new, strict=True):
                rows[int(i)] = row
        divisor = COMPONENTS[component][2]
        if acc.get("normalized") and divisor is not None:
            return [[max(c / divisor, -1.0) for c in row] for row in rows]
        return [[float(c) for c in row] for row in rows]


def cubic_samplers(path: str) -> dict[tuple[int, int], CubicSampler]:
    """Every CUBICSPLINE sampler of the file, by ``(animation index, sampler index)``."""
    reader = Reader(path)
    found: dict[tuple[int, int], CubicSampler] = {}
    for a, anim in enumerate(reader.doc.get("animations", [])):
        for s, sampler in enumerate(anim.get("samplers", [])):
            if sampler.get("interpolation") != "CUBICSPLINE":
                continue
            times = [row[0] for row in reader.accessor(sampler["input"])]
            flat = reader.accessor(sampler["output"])
            n = len(times)
            if n == 0 or len(flat) % (3 * n):
                raise GltfReadError(
                    f"{path}: animation {a} sampler {s}: {len(flat)} CUBICSPLINE output "
                    f"elements for {n} keys (must be a multiple of 3 x {n})"
                )
            per = len(flat) // (3 * n)  # morph targets per key (1 for TRS elements)

            def part(key: int, which: int, flat: list[list[float]] = flat, per: int = per):
                rows = flat[(3 * key + which) * per : (3 * key + which + 1) * per]
                return [c for row in rows for c in row]

            found[(a, s)] = CubicSampler(
                times,
                [part(k, 1) for k in range(n)],
                [part(k, 0) for k in range(n)],
                [part(k, 2) for k in range(n)],
            )
    return found
