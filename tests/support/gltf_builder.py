"""The one glTF builder: the tests' synthetic files, ``fixtures/made/make_fixtures.py`` and
``benchmarks/generate.py`` all assemble their glTF files with :class:`Builder`.

Standard library and numpy only, never retime: a file made here does not inherit retime's
bugs, and the fixture script and the benchmark generator can import this module without
the test dependencies. Bytes, buffer views and accessors are laid out exactly as asked (one
view per :meth:`Builder.add`, each view starting at a multiple of 4 bytes), so the same calls
always give the same bytes.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

FLOAT, BYTE, UBYTE, SHORT, USHORT, UINT = 5126, 5120, 5121, 5122, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: The accessor type of an array whose rows hold this many components.
TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
#: The component type of an array by its (little-endian) dtype.
COMPONENTS = {"<f4": FLOAT, "|i1": BYTE, "|u1": UBYTE, "<i2": SHORT, "<u2": USHORT, "<u4": UINT}
DATA_URI_PREFIX = "data:application/octet-stream;base64,"
GLB_MAGIC, GLB_JSON, GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942


class Builder:
    """Collects buffer views and accessors and their bytes into one buffer.

    ``blob``, ``views`` and ``accessors`` may be a document's existing buffer and lists: the
    builder then appends to them (see ``gltf_factory.add_channels``).
    """

    def __init__(
        self,
        blob: bytes = b"",
        views: list[dict[str, Any]] | None = None,
        accessors: list[dict[str, Any]] | None = None,
    ) -> None:
        self.blob = bytearray(blob)
        self.views: list[dict[str, Any]] = [] if views is None else views
        self.accessors: list[dict[str, Any]] = [] if accessors is None else accessors

    def _pad(self) -> None:
        self.blob += b"\0" * (-len(self.blob) % 4)

    def view(self, data: bytes, **props: Any) -> int:
        """Append ``data`` as a buffer view (at a 4-byte boundary) with ``props``; its index."""
        self._pad()
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.views[-1].update(props)
        self.blob += data
        return len(self.views) - 1

    def accessor(self, **props: Any) -> int:
        """Append an accessor with exactly ``props``; its index."""
        self.accessors.append(props)
        return len(self.accessors) - 1

    def add(
        self,
        array: np.ndarray,
        kind: str | None = None,
        component: int | None = None,
        *,
        normalized: bool = False,
        bounds: bool = False,
        **view_props: Any,
    ) -> int:
        """Append ``array`` as its own view and an accessor of it; the accessor's index.

        ``kind`` (the accessor type) defaults to the one of the array's row width, and
        ``component`` to the one of its dtype. ``bounds`` adds ``min`` and ``max``.
        """
        array = np.asarray(array)
        if kind is None:
            kind = TYPES[array.reshape(array.shape[0], -1).shape[1]]
        if component is None:
            component = COMPONENTS[array.dtype.str]
        view = self.view(np.ascontiguousarray(array).tobytes(), **view_props)
        flat = array.reshape(-1, WIDTHS[kind])
        acc: dict[str, Any] = {
            "bufferView": view,
            "componentType": component,
            "count": len(flat),
            "type": kind,
        }
        if normalized:
            acc["normalized"] = True
        if bounds:
            to_json = float if array.dtype.kind == "f" else int
            acc["min"] = [to_json(x) for x in flat.min(axis=0)]
            acc["max"] = [to_json(x) for x in flat.max(axis=0)]
        return self.accessor(**acc)

    def times(self, values: Any) -> int:
        """Key times as a float32 SCALAR accessor with bounds."""
        return self.add(np.asarray(values, "<f4"), "SCALAR", bounds=True)

    def binary(self) -> bytes:
        """The buffer so far, padded to a multiple of 4 bytes."""
        self._pad()
        return bytes(self.blob)

    def data_uri(self) -> str:
        """The buffer as a base64 data URI."""
        return DATA_URI_PREFIX + base64.b64encode(self.binary()).decode()

    def document(
        self, body: dict[str, Any], generator: str, uri: str | None = None
    ) -> dict[str, Any]:
        """The glTF JSON: ``asset``, then ``body``, then the accessors, views and the buffer
        (with ``uri`` if given; a GLB's buffer has none)."""
        length = len(self.binary())
        doc: dict[str, Any] = {"asset": {"version": "2.0", "generator": generator}}
        doc.update(body)
        doc["accessors"] = self.accessors
        doc["bufferViews"] = self.views
        buffer: dict[str, Any] = {"byteLength": length}
        if uri is not None:
            buffer["uri"] = uri
        doc["buffers"] = [buffer]
        return doc

    def write_gltf(
        self,
        path: Path,
        body: dict[str, Any],
        generator: str,
        *,
        embedded: bool = False,
        indent: int = 2,
        newline: bool = False,
    ) -> Path:
        """Write a ``.gltf``: its buffer as a data URI, or as ``STEM.bin`` beside it."""
        if embedded:
            uri = self.data_uri()
        else:
            uri = path.stem + ".bin"
            (path.parent / uri).write_bytes(self.binary())
        doc = self.document(body, generator, uri)
        path.write_text(json.dumps(doc, indent=indent) + ("\n" if newline else ""))
        return path


def glb_bytes(document: dict[str, Any], binary: bytes) -> bytes:
    """A GLB 2.0 container: compact JSON chunk padded with spaces, BIN chunk with zeros."""
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = binary + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(text) + 8 + len(body)
    return b"".join(
        [
            struct.pack("<III", GLB_MAGIC, 2, total),
            struct.pack("<II", len(text), GLB_JSON),
            text,
            struct.pack("<II", len(body), GLB_BIN),
            body,
        ]
    )
