"""Put an output in place: a ``.glb`` by one atomic rename; a ``.gltf`` with its buffer file,
named by the buffer's content, so that the ``.gltf`` and the buffer it names stay a matching
pair under a kill at any moment and between concurrent writers of one folder."""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import stat
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from ... import _cores as cores
from ..._atomic import atomic_paths, commit, folder_lock, output_mode, temporary
from ...errors import RetimeError
from . import jsontree
from .container import GltfDocument
from .stream import write_pieces

#: Hex digits of the sha256 of its bytes in the name of a written buffer file.
HASH_DIGITS = 16


def buffer_name(stem: str, binary: bytes) -> str:
    """The file name of the buffer of output ``STEM.gltf``: ``STEM.<hash>.bin``.

    Named by its content, so a buffer file never changes once written: a kill between
    publishing the buffer and the ``.gltf`` leaves the old ``.gltf`` with its old buffer,
    and writers of the same output never overwrite each other's buffer with other bytes.
    """
    return f"{stem}.{hashlib.sha256(binary).hexdigest()[:HASH_DIGITS]}.bin"


def _input_buffer_files(doc: GltfDocument) -> set[Path]:
    """The external buffer files of the input (resolved)."""
    files = set()
    for buf in doc.json.get("buffers", []):
        uri = buf.get("uri")
        if isinstance(uri, str) and not uri.startswith("data:"):
            with contextlib.suppress(OSError, RuntimeError, ValueError):
                files.add((doc.path.parent / unquote(uri)).resolve())
    return files


def _holds(path: Path, data: bytes) -> bool:
    """Whether ``path`` is a regular file (not a symlink) holding exactly ``data``."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size != len(data):
            return False
        with os.fdopen(os.dup(fd), "rb") as f:
            return f.read(len(data) + 1) == data
    except OSError:
        return False
    finally:
        os.close(fd)


def _named_by_its_hash(path: Path) -> bool:
    """Whether ``path`` is a regular file (not a symlink) whose bytes hash to the name
    :func:`buffer_name` gives them: a buffer retime wrote, not one that only looks alike."""
    digest = path.name.rsplit(".", 2)[-2] if path.name.count(".") >= 2 else ""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        with os.fdopen(os.dup(fd), "rb") as f:
            return hashlib.file_digest(f, "sha256").hexdigest()[:HASH_DIGITS] == digest
    except OSError:
        return False
    finally:
        os.close(fd)


def _previous_buffers(dst: Path) -> set[str]:
    """The content-named buffer files (:func:`buffer_name`) of the ``.gltf`` now at ``dst``.

    Only these may be removed when ``dst`` is replaced: named by retime's pattern for this
    very output, beside it, and referenced by the file being replaced (whether the bytes
    are those of the name is for :func:`_named_by_its_hash`, under the folder lock).
    Anything unreadable or odd (a symlink, not JSON) names none, so nothing is removed.
    """
    pattern = re.compile(re.escape(dst.stem) + rf"\.[0-9a-f]{{{HASH_DIGITS}}}\.bin")
    try:
        info = dst.lstat()
        if not stat.S_ISREG(info.st_mode):
            return set()
        doc = jsontree.loads(dst.read_bytes())
        buffers = doc.get("buffers", []) if isinstance(doc, dict) else []
    except Exception:
        return set()
    names = set()
    for buf in buffers if isinstance(buffers, list) else ():
        uri = buf.get("uri") if isinstance(buf, dict) else None
        if isinstance(uri, str) and pattern.fullmatch(unquote(uri)):
            names.add(unquote(uri))
    return names


def publish_gltf(doc: GltfDocument, dst: Path, text: bytes, binary: bytes | None) -> None:
    """Write ``dst`` (a ``.gltf``) and, if ``binary`` is given, its content-named buffer.

    Order: the buffer is renamed into place first, then the ``.gltf`` (the commit point),
    then the previous output's own content-named buffer is removed (only if its bytes hash
    to its name: a file that merely looks alike is not retime's). Under a kill at any
    step the ``.gltf`` at ``dst`` and the buffer it names stay a matching pair. The folder
    lock makes the renames and the removal of concurrent writers of one folder take turns,
    and whether the buffer is already in place is decided under it: another writer may
    remove a buffer found before the lock (its own previous one) while this one waits for
    it. An existing file is never rewritten: a buffer file already holding the same bytes is
    used as it is, and one of the input's buffer files is never replaced.
    """
    bin_path = None if binary is None else dst.parent / buffer_name(dst.stem, binary)
    inputs = _input_buffer_files(doc)
    in_place = dst.resolve() == doc.path.resolve()
    with contextlib.ExitStack() as stack:
        tmp_gltf = stack.enter_context(temporary(dst))
        tmp_gltf.write_bytes(text)

        def staged_buffer() -> Path | None:
            """The temporary holding ``binary``, or ``None`` if its file holds it already."""
            if bin_path is None or binary is None or _holds(bin_path, binary):
                return None
            if bin_path.resolve() in inputs:
                raise doc.error(
                    f"writing {bin_path} would overwrite a buffer of the input; "
                    "choose another output name"
                )
            tmp = stack.enter_context(temporary(bin_path))
            tmp.write_bytes(binary)
            return tmp

        # Written before the lock, so the lock is held for renames only (mostly).
        tmp_bin = staged_buffer()
        with folder_lock(dst.parent):
            if tmp_bin is None:
                tmp_bin = staged_buffer()  # the buffer found in place may have gone since
            mode = output_mode(dst)  # the buffer's too: as private as the .gltf naming it
            if tmp_bin is not None and bin_path is not None:
                commit(tmp_bin, bin_path, mode)
            previous = _previous_buffers(dst)
            commit(tmp_gltf, dst, mode)
            for name in sorted(previous - {None if bin_path is None else bin_path.name}):
                old = dst.parent / name
                # Not in place, a file the input reads is the input's, whatever its name;
                # in place, too, unless its bytes are those of its name: a look-alike may
                # be shared with other assets.
                if not in_place and old.resolve() in inputs:
                    continue
                if not _named_by_its_hash(old):
                    continue
                with contextlib.suppress(FileNotFoundError):
                    old.unlink()


def publish_glb(dst: Path, parts: list[Any]) -> None:
    """Write the GLB of ``parts`` (:func:`~.container.glb_parts`, the writer's new outputs
    among them) to ``dst``, atomically; a thread writes behind where the job may use two."""
    with atomic_paths(dst) as (tmp,), tmp.open("wb", buffering=1 << 20) as out:
        write_pieces(out, parts, cores.threads())


def write_error(doc: GltfDocument, dst: Path, exc: OSError) -> RetimeError:
    """An OS error while writing ``dst``, as one line naming the output."""
    # os.replace names the temporary first and the destination second: show the latter.
    name = next(
        (n for n in (exc.filename2, exc.filename) if isinstance(n, str) and ".retime-tmp" not in n),
        dst,
    )
    return doc.error(f"cannot write {name}: {exc.strerror or exc}")
