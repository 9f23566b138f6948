"""The glTF container: JSON, GLB chunks and buffers, read and written byte-exactly.

retime keeps the glTF JSON as the file authored it (a plain ``dict``), rather than a
dataclass mirror such as pygltflib's: a pygltflib load + save adds default-valued properties
(``normalized: false``, ``byteOffset: 0``, material factors) and turns integer ``min``/``max``
into floats, and everything retime does not smooth must survive untouched.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote

from ...errors import RetimeError

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A  # b"JSON"
CHUNK_BIN = 0x004E4942  # b"BIN\0"


@dataclass
class GltfDocument:
    """A glTF asset in memory: its JSON, the bytes of each buffer, and where it came from."""

    path: Path
    json: dict[str, Any]
    buffers: list[bytes] = field(repr=False)
    binary: bool  # read from a .glb
    embedded: bool  # every buffer was a data URI (so a .gltf output embeds its buffer too)

    def error(self, message: str, where: str | None = None) -> RetimeError:
        return RetimeError(message, file=self.path, where=where)


def _parse_glb(path: Path, data: bytes) -> tuple[dict[str, Any], bytes | None]:
    def fail(message: str) -> RetimeError:
        return RetimeError(message, file=path)

    if len(data) < 12:
        raise fail(f"truncated GLB: {len(data)} bytes, shorter than the 12-byte header")
    magic, version, length = struct.unpack_from("<III", data)
    if magic != GLB_MAGIC:
        raise fail("not a GLB file (bad magic); a .glb must start with 'glTF'")
    if version != 2:
        raise fail(f"GLB version {version}; retime reads glTF 2.0")
    if length > len(data):
        raise fail(f"truncated GLB: header says {length} bytes, file has {len(data)}")
    chunks: list[tuple[int, bytes]] = []
    offset = 12
    while offset < length:
        if offset + 8 > length:
            raise fail(f"truncated GLB: chunk header at byte {offset} is cut off")
        size, kind = struct.unpack_from("<II", data, offset)
        start = offset + 8
        if start + size > length:
            raise fail(
                f"truncated GLB: chunk {len(chunks)} at byte {offset} needs {size} bytes, "
                f"{length - start} left"
            )
        chunks.append((kind, data[start : start + size]))
        offset = start + size + (-size % 4)
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise fail("GLB has no JSON chunk first")
    doc = _parse_json(path, chunks[0][1])
    binary = next((body for kind, body in chunks[1:] if kind == CHUNK_BIN), None)
    return doc, binary


def _parse_json(path: Path, text: bytes) -> dict[str, Any]:
    try:
        doc = json.loads(text)
    except UnicodeDecodeError as exc:
        raise RetimeError(f"invalid glTF JSON: not UTF-8 ({exc.reason})", file=path) from None
    except json.JSONDecodeError as exc:
        raise RetimeError(
            f"invalid glTF JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", file=path
        ) from None
    if not isinstance(doc, dict):
        raise RetimeError("invalid glTF JSON: the top level is not an object", file=path)
    version = str(doc.get("asset", {}).get("version", ""))
    if not version.startswith("2."):
        raise RetimeError(
            f"asset.version is {version or 'missing'!r}; retime reads glTF 2.0", file=path
        )
    return doc


def _decode_data_uri(uri: str) -> bytes | None:
    """The bytes of a base64 ``data:`` URI, or ``None`` if ``uri`` is not one."""
    if not uri.startswith("data:"):
        return None
    header, _, payload = uri.partition(",")
    if not header.endswith(";base64"):
        return unquote(payload).encode("latin-1")
    return base64.b64decode(payload, validate=True)


def read_document(path: Path) -> GltfDocument:
    """Read a ``.gltf`` or ``.glb`` and resolve every buffer (GLB BIN, data URI, file)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RetimeError(f"cannot read: {exc.strerror}", file=path) from None
    is_glb = data[:4] == b"glTF"
    if is_glb:
        doc, bin_chunk = _parse_glb(path, data)
    else:
        doc, bin_chunk = _parse_json(path, data), None
    buffers: list[bytes] = []
    data_uris = 0
    for i, buf in enumerate(doc.get("buffers", [])):
        where = f"buffers[{i}]"
        uri = buf.get("uri")
        if uri is None:
            if bin_chunk is None:
                raise RetimeError(
                    "buffer has no uri and the file has no GLB BIN chunk", file=path, where=where
                )
            content = bin_chunk
        else:
            try:
                decoded = _decode_data_uri(uri)
            except (binascii.Error, ValueError):
                raise RetimeError(
                    "buffer data URI is not valid base64", file=path, where=where
                ) from None
            if decoded is not None:
                data_uris += 1
                content = decoded
            else:
                target = path.parent / unquote(uri)
                try:
                    content = target.read_bytes()
                except OSError:
                    raise RetimeError(
                        f"buffer file {uri!r} not found next to the glTF", file=path, where=where
                    ) from None
        length = int(buf.get("byteLength", 0))
        if len(content) < length:
            raise RetimeError(
                f"buffer holds {len(content)} bytes but byteLength is {length}",
                file=path,
                where=where,
            )
        buffers.append(content)
    embedded = bool(buffers) and data_uris == len(buffers)
    return GltfDocument(path, doc, buffers, binary=is_glb, embedded=embedded)


def reanchor_uris(doc: dict[str, Any], src_dir: Path, dst_dir: Path) -> None:
    """Rewrite relative image URIs so they still point at the same files from ``dst_dir``."""
    if src_dir.resolve() == dst_dir.resolve():
        return
    for image in doc.get("images", []):
        uri = image.get("uri")
        if not uri or uri.startswith("data:") or "://" in uri or uri.startswith("/"):
            continue
        target = (src_dir / unquote(uri)).resolve()
        rel = os.path.relpath(target, dst_dir.resolve()).replace(os.sep, "/")
        image["uri"] = quote(rel, safe="/")


def _json_bytes(doc: dict[str, Any], pretty: bool) -> bytes:
    if pretty:
        return (json.dumps(doc, indent=2, ensure_ascii=False) + "\n").encode("utf-8")
    return json.dumps(doc, separators=(",", ":"), ensure_ascii=False).encode("utf-8")


def glb_parts(doc: dict[str, Any], binary: bytes | None) -> list[bytes]:
    """A GLB container in pieces, to be written in order without joining them (the buffer is
    never copied): JSON chunk padded with spaces, BIN chunk padded with zeros."""
    text = _json_bytes(doc, pretty=False)
    text += b" " * (-len(text) % 4)
    parts = [struct.pack("<II", len(text), CHUNK_JSON), text]
    if binary is not None:
        pad = -len(binary) % 4
        parts += [struct.pack("<II", len(binary) + pad, CHUNK_BIN), binary, b"\0" * pad]
    total = 12 + sum(len(p) for p in parts)
    return [struct.pack("<III", GLB_MAGIC, 2, total), *parts]


def glb_bytes(doc: dict[str, Any], binary: bytes | None) -> bytes:
    """A GLB container: :func:`glb_parts` joined."""
    return b"".join(glb_parts(doc, binary))


def gltf_bytes(doc: dict[str, Any]) -> bytes:
    """The JSON of a ``.gltf`` file, indented for people."""
    return _json_bytes(doc, pretty=True)


def data_uri(binary: bytes) -> str:
    """A base64 data URI holding ``binary``."""
    return "data:application/octet-stream;base64," + base64.b64encode(binary).decode("ascii")
