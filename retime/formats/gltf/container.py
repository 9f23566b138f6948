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
import re
import stat
import struct
import sys
from collections.abc import Sequence, Sized
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote

from ...errors import RetimeError, opt
from ...options import Limits
from . import jsontree

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A  # b"JSON"
CHUNK_BIN = 0x004E4942  # b"BIN\0"


@dataclass
class GltfDocument:
    """A glTF asset in memory: its JSON, the bytes of each buffer, and where it came from."""

    path: Path
    json: dict[str, Any]
    buffers: list[Bytes] = field(repr=False)  # each exactly its declared byteLength
    binary: bool  # read from a .glb
    embedded: bool  # every buffer was a data URI (so a .gltf output embeds its buffer too)
    limits: Limits = field(default_factory=Limits, repr=False)

    def error(self, message: str, where: str | None = None) -> RetimeError:
        """An error in this file, at ``where`` (a JSON path such as ``accessors[3]``)."""
        return RetimeError(message, file=self.path, where=where)

    def whole(
        self,
        value: object,
        what: str,
        where: str | None,
        minimum: int = 0,
        maximum: int | None = None,
    ) -> int:
        """:func:`whole` in this file."""
        return whole(self.path, value, what, where, minimum, maximum)

    def index(self, value: object, noun: str, where: str | None, size: int) -> int:
        """``value`` if it is an index into a list of ``size`` items: else an error saying
        the ``noun`` (``"target node"``, ``"buffer"``) is not a whole number or does not exist.
        """
        whole(self.path, value, noun, where)
        assert isinstance(value, int)
        if value >= size:
            raise self.error(f"{noun} {value} does not exist", where)
        return value


def _parse_glb(path: Path, data: bytes) -> tuple[dict[str, Any], memoryview | None]:
    """The JSON of a GLB and its BIN chunk, a view of ``data`` (not a copy of it)."""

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
    chunks: list[tuple[int, memoryview]] = []
    whole = memoryview(data)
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
        chunks.append((kind, whole[start : start + size]))
        offset = start + size + (-size % 4)
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise fail("GLB has no JSON chunk first")
    doc = _parse_json(path, bytes(chunks[0][1]))
    binary = next((body for kind, body in chunks[1:] if kind == CHUNK_BIN), None)
    return doc, binary


def _parse_json(path: Path, text: bytes) -> dict[str, Any]:
    try:
        doc = jsontree.loads(text)
    except UnicodeDecodeError as exc:
        raise RetimeError(f"invalid glTF JSON: not UTF-8 ({exc.reason})", file=path) from None
    except json.JSONDecodeError as exc:
        raise RetimeError(
            f"invalid glTF JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", file=path
        ) from None
    except jsontree.TooDeep as exc:
        raise RetimeError(f"invalid glTF JSON: {exc}", file=path) from None
    except jsontree.NotFinite as exc:
        raise RetimeError(f"invalid glTF JSON: {exc}", file=path, where=exc.pointer) from None
    except ValueError:  # the one other ValueError: an integer too long to convert
        raise RetimeError(
            f"invalid glTF JSON: an integer of more than {sys.get_int_max_str_digits()} digits",
            file=path,
        ) from None
    if not isinstance(doc, dict):
        raise RetimeError("invalid glTF JSON: the top level is not an object", file=path)
    asset = doc.get("asset")
    if not isinstance(asset, dict):
        raise RetimeError(f"asset must be an object, not {kind(asset)}", file=path)
    version = asset.get("version", "")
    version = version if isinstance(version, str) else json_repr(version)
    if not version.startswith("2."):
        raise RetimeError(
            f"asset.version is {version or 'missing'!r}; retime reads glTF 2.0", file=path
        )
    return doc


#: Bytes of a buffer as read: a file's bytes, or a slice of a GLB chunk without a copy.
Bytes = bytes | bytearray | memoryview

#: How many characters of a hostile value an error line shows.
SHOWN = 80
#: ``scheme:`` at the start of a URI (``http:``, ``file:``...); a relative path has none.
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def show(value: object) -> str:
    """``value`` for an error line: quoted, cut to :data:`SHOWN` characters, and with control
    characters escaped, so one hostile string cannot forge or break the one-line error."""
    text = value if isinstance(value, str) else json_repr(value)
    if len(text) > SHOWN:
        text = text[:SHOWN] + "..."
    return repr(text)


def json_repr(value: object) -> str:
    """A JSON value as its file spelled it, for messages (``True`` is ``true``)."""
    try:
        return jsontree.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def kind(value: object) -> str:
    """The JSON type of ``value``, for messages."""
    if isinstance(value, bool):
        return "a boolean"
    return {
        dict: "an object",
        list: "a list",
        str: "a string",
        int: "a number",
        float: "a number",
        type(None): "null",
    }.get(type(value), type(value).__name__)


def whole(
    path: Path,
    value: object,
    what: str,
    where: str | None,
    minimum: int = 0,
    maximum: int | None = None,
) -> int:
    """``value`` if it is a whole number in range, else an error naming ``what`` and ``value``.

    Booleans and floats are refused (``true`` and ``1.0`` are not indices): every index the
    writer follows must be a real ``int``.
    """
    if isinstance(value, bool) or not isinstance(value, int):
        raise RetimeError(
            f"{what} must be a whole number, not {kind(value)} ({show(value)})",
            file=path,
            where=where,
        )
    if value < minimum or (maximum is not None and value > maximum):
        bound = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
        raise RetimeError(f"{what} must be {bound}, got {value}", file=path, where=where)
    return value


def objects(path: Path, parent: dict[str, Any], key: str, where: str | None = None) -> list[Any]:
    """``parent[key]`` (absent: empty) as a list of JSON objects, or an error saying it is not."""
    items = parent.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise RetimeError(f"{key} must be a list of objects", file=path, where=where)
    return items


def _decode_data_uri(uri: str) -> bytes | None:
    """The bytes of a ``data:`` URI, or ``None`` if ``uri`` is not one.

    Base64 comes in groups of four characters, the last padded with ``=`` (RFC 4648
    section 4): Python's decoder also reads a payload of another length ending in padding,
    which the Khronos validator (INVALID_URI) and browsers refuse, so that is refused too."""
    if not uri.startswith("data:"):
        return None
    header, _, payload = uri.partition(",")
    if not header.endswith(";base64"):
        return unquote(payload).encode("latin-1")
    if len(payload) % 4:
        raise ValueError("base64 payload length is not a multiple of 4")
    return base64.b64decode(payload, validate=True)


def _read_buffer_file(path: Path, uri: str, length: int, limits: Limits, where: str) -> bytearray:
    """The first ``length`` bytes of the file a buffer ``uri`` names, under the path policy.

    The policy (docs/safety.md): the uri is percent-decoded and resolved (symlinks
    followed) against the glTF's folder, and must land in that folder or below unless
    ``limits.allow_outside_paths``; it must be a regular file (never a device or FIFO, which
    could block or never end) at least ``length`` bytes long, and no more than ``length``
    bytes are read, so a file's size, not its claims, bounds the memory used.
    """

    def fail(message: str) -> RetimeError:
        return RetimeError(message, file=path, where=where)

    decoded = unquote(uri)  # %2E%2E is "..": decode first, then judge the path
    if "\0" in decoded or (_SCHEME.match(uri) and not decoded.startswith("/")):
        raise fail(f"buffer uri {show(uri)} is not a relative file path")
    root = path.parent.resolve()
    try:
        target = (path.parent / decoded).resolve()
    except (OSError, RuntimeError, ValueError):  # a symlink loop, an unusable name
        raise fail(f"buffer file {show(uri)} cannot be resolved") from None
    if not limits.allow_outside_paths and not target.is_relative_to(root):
        raise fail(
            f"buffer uri {show(uri)} points outside the folder of the glTF; buffers are read "
            f"only from that folder and below ({opt('allow_outside_paths')} allows it)"
        )
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; O_NOFOLLOW: the path was
        # resolved above, so a symlink appearing here now is a swap, not the file we judged.
        fd = os.open(target, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    except FileNotFoundError:
        raise fail(f"buffer file {show(uri)} not found next to the glTF") from None
    except OSError as exc:
        raise fail(f"buffer file {show(uri)} cannot be read: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise fail(f"buffer uri {show(uri)} is not a regular file")
        if info.st_size < length:
            raise fail(
                f"buffer file {show(uri)} holds {info.st_size} bytes but byteLength is {length}"
            )
        data = bytearray(length)
        view, done = memoryview(data), 0
        while done < length:
            got = os.readv(fd, [view[done:]])
            if got == 0:  # the file shrank since fstat
                raise fail(f"buffer file {show(uri)} ended after {done} of {length} bytes")
            done += got
        return data
    except OSError as exc:
        raise fail(f"buffer file {show(uri)} cannot be read: {exc.strerror}") from None
    finally:
        os.close(fd)


def read_document(path: Path, limits: Limits | None = None) -> GltfDocument:
    """Read a ``.gltf`` or ``.glb`` and resolve every buffer (GLB BIN, data URI, file).

    Each buffer is exactly its declared ``byteLength`` long (a longer source is cut, a
    shorter one is an error), so every later size check is against what the JSON declares.
    """
    limits = limits or Limits()
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RetimeError(f"cannot read: {exc.strerror}", file=path) from None
    is_glb = data[:4] == b"glTF"
    if is_glb:
        doc, bin_chunk = _parse_glb(path, data)
    else:
        doc, bin_chunk = _parse_json(path, data), None
    _refuse_unsupported_compression(path, doc)
    buffers: list[Bytes] = []
    data_uris = 0
    for i, buf in enumerate(objects(path, doc, "buffers")):
        where = f"buffers[{i}]"
        length = whole(path, buf.get("byteLength"), "byteLength", where)
        uri = buf.get("uri")
        content: Bytes
        if uri is None:
            if bin_chunk is None:
                raise RetimeError(
                    "buffer has no uri and the file has no GLB BIN chunk", file=path, where=where
                )
            content = bin_chunk
        elif not isinstance(uri, str):
            raise RetimeError(
                f"buffer uri must be a string, not {kind(uri)}", file=path, where=where
            )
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
                content = _read_buffer_file(path, uri, length, limits, where)
        if len(content) < length:
            raise RetimeError(
                f"buffer holds {len(content)} bytes but byteLength is {length}",
                file=path,
                where=where,
            )
        buffers.append(content if len(content) == length else memoryview(content)[:length])
    embedded = bool(buffers) and data_uris == len(buffers)
    return GltfDocument(path, doc, buffers, binary=is_glb, embedded=embedded, limits=limits)


#: Extensions whose buffer views hold compressed bytes that retime cannot decode, and the
#: way to decompress a file first (``gltf-transform copy`` decodes EXT_meshopt_compression
#: and writes plain buffer views, checked with @gltf-transform/cli 4.5.1).
UNDECODED = {
    "EXT_meshopt_compression": (
        "gltf-transform copy IN OUT, from the npm package @gltf-transform/cli"
    ),
}


def _refuse_unsupported_compression(path: Path, doc: dict[str, Any]) -> None:
    """Refuse a file whose buffer views retime would read as the compressed bytes they
    hold (keys read from them are garbage), before any buffer is read."""
    used = doc.get("extensionsUsed")
    names = {n for n in used if isinstance(n, str)} if isinstance(used, list) else set()
    for name, how in UNDECODED.items():
        if name in names:
            raise RetimeError(f"{name} is not supported (decompress it first: {how})", file=path)


def is_relative_uri(uri: Any) -> bool:
    """Whether ``uri`` names a file relative to its glTF's folder: not a data URI, not
    ``scheme:...``, not absolute."""
    return (
        isinstance(uri, str)
        and bool(uri)
        and not uri.startswith(("data:", "/"))
        and not _SCHEME.match(uri)
    )


def reanchor_uris(doc: dict[str, Any], src_dir: Path, dst_dir: Path) -> None:
    """Rewrite relative image URIs so they still point at the same files from ``dst_dir``."""
    images = doc.get("images", [])
    if not images or not isinstance(images, list) or src_dir.resolve() == dst_dir.resolve():
        return  # nothing to rewrite (no folder is resolved for a file without images)
    for image in images:
        # Only re-anchored, never opened: an image is not read whatever its uri names.
        uri = image.get("uri") if isinstance(image, dict) else None
        if not is_relative_uri(uri) or "\0" in uri:
            continue
        try:
            target = (src_dir / unquote(uri)).resolve()
        except (OSError, RuntimeError, ValueError):  # a symlink loop, "%00": left as it is
            continue
        rel = os.path.relpath(target, dst_dir.resolve()).replace(os.sep, "/")
        image["uri"] = quote(rel, safe="/")


def _json_bytes(doc: dict[str, Any], pretty: bool) -> bytes:
    # Encoded without recursion: a valid file may nest its extras deeper than Python's limit.
    indent, end = (2, "\n") if pretty else (None, "")
    try:
        return (jsontree.dumps(doc, indent) + end).encode("utf-8")
    except UnicodeEncodeError:
        # A lone surrogate ("\\ud800" in the input) has no UTF-8 form: escape every
        # non-ASCII character instead, which keeps the same JSON strings.
        return (jsontree.dumps(doc, indent, ascii=True) + end).encode("ascii")


def glb_parts(doc: dict[str, Any], binary: Sequence[Sized] | None) -> list[Any]:
    """A GLB container in pieces, to be written in order without joining them (the buffer is
    never copied): JSON chunk padded with spaces, BIN chunk padded with zeros. ``binary`` is
    the BIN chunk's content in pieces of ``len()`` bytes each (the writer's own pieces are
    made only as they are written), one after the other."""
    text = _json_bytes(doc, pretty=False)
    pad = b" " * (-len(text) % 4)  # a piece of its own: the text is not copied to pad it
    parts: list[Any] = [struct.pack("<II", len(text) + len(pad), CHUNK_JSON), text, pad]
    if binary is not None:
        size = sum(len(b) for b in binary)
        pad = b"\0" * (-size % 4)
        parts += [struct.pack("<II", size + len(pad), CHUNK_BIN), *binary, pad]
    total = 12 + sum(len(p) for p in parts)
    return [struct.pack("<III", GLB_MAGIC, 2, total), *parts]


def glb_bytes(doc: dict[str, Any], binary: bytes | None) -> bytes:
    """A GLB container: :func:`glb_parts` joined."""
    return b"".join(glb_parts(doc, None if binary is None else [binary]))


def gltf_bytes(doc: dict[str, Any]) -> bytes:
    """The JSON of a ``.gltf`` file, indented for people."""
    return _json_bytes(doc, pretty=True)


def data_uri(binary: bytes) -> str:
    """A base64 data URI holding ``binary``."""
    return "data:application/octet-stream;base64," + base64.b64encode(binary).decode("ascii")
