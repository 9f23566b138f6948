"""Write changed tracks back as samplers, leaving the rest of the asset intact.

A changed track keeps its key times (``smooth``: a CUBICSPLINE sampler with new tangents) or
has new ones (``reduce``: fewer keys, CUBICSPLINE, LINEAR or STEP). Accessors and samplers can
be shared (one input by many samplers, one sampler by many channels, one output accessor by
samplers of different animations), so nothing shared is rewritten in place: each changed
sampler gets a new output accessor (and a new input accessor where its times changed, one
per distinct set of times), and a sampler that also drives channels left alone, or channels
that change differently (``even``: a translation evened, a scale warped), is cloned.
Accessors and buffer views that the change orphans are removed, and the buffer is rebuilt
from the views still in use.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import stat
from collections import defaultdict
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote

import numpy as np

from ... import __version__
from ..._atomic import atomic_paths, commit, folder_lock, temporary
from ...errors import RetimeError
from ...track import CUBIC, Track
from ..base import Asset
from . import jsontree
from .accessors import COMPONENT_DTYPES, FLOAT, TYPE_SIZES
from .container import GltfDocument, data_uri, glb_parts, gltf_bytes, reanchor_uris
from .reader import ChannelSource

ALIGN = 4  # glTF: buffer view offsets of vertex data are multiples of 4 (and of every type)

#: Extensions whose JSON holds no accessor index outside the places :func:`_accessor_refs`
#: visits, so orphaned accessors can be removed and the rest renumbered safely. A file that
#: uses any other extension keeps its orphaned accessors (correct, only larger).
PRUNE_SAFE_EXTENSIONS = frozenset(
    {
        "EXT_mesh_gpu_instancing",
        "EXT_texture_webp",
        "EXT_texture_avif",
        "KHR_animation_pointer",
        "KHR_draco_mesh_compression",
        "KHR_lights_punctual",
        "KHR_materials_anisotropy",
        "KHR_materials_clearcoat",
        "KHR_materials_diffuse_transmission",
        "KHR_materials_dispersion",
        "KHR_materials_emissive_strength",
        "KHR_materials_ior",
        "KHR_materials_iridescence",
        "KHR_materials_pbrSpecularGlossiness",
        "KHR_materials_sheen",
        "KHR_materials_specular",
        "KHR_materials_transmission",
        "KHR_materials_unlit",
        "KHR_materials_variants",
        "KHR_materials_volume",
        "KHR_mesh_quantization",
        "KHR_texture_basisu",
        "KHR_texture_transform",
        "KHR_xmp_json_ld",
    }
)


class _Malformed(Exception):
    """A place that holds accessor indices is not shaped as the spec says."""


def _objs(parent: Any, key: str) -> list[dict[str, Any]]:
    """``parent[key]`` as a list of objects (absent: empty); :class:`_Malformed` if not one."""
    items = parent.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise _Malformed
    return items


def _obj(parent: dict[str, Any], key: str) -> dict[str, Any]:
    """``parent[key]`` as an object (absent: empty); :class:`_Malformed` if not one."""
    value = parent.get(key, {})
    if not isinstance(value, dict):
        raise _Malformed
    return value


def _accessor_refs(gltf: dict[str, Any]) -> Iterator[tuple[dict[str, Any], str | int]]:
    """Every place in the JSON that holds an accessor index, as (container, key).

    Raises :class:`_Malformed` (while iterating) where such a place is of the wrong JSON
    type: indices hidden there could not be renumbered, so nothing may be pruned.
    """
    for mesh in _objs(gltf, "meshes"):
        for prim in _objs(mesh, "primitives"):
            attributes = _obj(prim, "attributes")
            yield from ((attributes, k) for k in attributes)
            if "indices" in prim:
                yield prim, "indices"
            for target in _objs(prim, "targets"):
                yield from ((target, k) for k in target)
    for skin in _objs(gltf, "skins"):
        if "inverseBindMatrices" in skin:
            yield skin, "inverseBindMatrices"
    for anim in _objs(gltf, "animations"):
        for sampler in _objs(anim, "samplers"):
            yield sampler, "input"
            yield sampler, "output"
    for node in _objs(gltf, "nodes"):
        instancing = _obj(_obj(node, "extensions"), "EXT_mesh_gpu_instancing")
        attributes = _obj(instancing, "attributes")
        yield from ((attributes, k) for k in attributes)


def _is_index(value: Any, size: int) -> bool:
    """Whether ``value`` is an index into a list of ``size`` (``true`` and ``1.0`` are not)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < size


def _view_refs(value: Any) -> Iterator[dict[str, Any]]:
    """Every object anywhere in the JSON (extensions included) with a ``bufferView`` index.

    Iterative (:func:`jsontree.walk`): ``extras`` may nest deeper than Python recurses.
    """
    for node in jsontree.walk(value):
        if isinstance(node, dict) and isinstance(node.get("bufferView"), int):
            yield node


def _output_payload(doc: GltfDocument, track: Track) -> bytes:
    """Output data of a sampler in the track's interpolation: for CUBICSPLINE per key
    in-tangent, value, out-tangent; for LINEAR and STEP the values.

    For weights the layout is the same with one scalar per morph target (spec 3.11). A
    slope can be finite in float64 and overflow float32 (keys 1e-39 apart give slopes near
    1e39): such a track is refused, since a file with infinite tangents is no animation.
    """
    if track.interpolation == CUBIC:
        keyed = np.stack([track.in_slopes, track.values, track.out_slopes], axis=1)
    else:
        keyed = track.values[:, None]
    with np.errstate(over="ignore", invalid="ignore"):
        stored = keyed.astype("<f4")
    finite = np.isfinite(stored).reshape(stored.shape[0], -1).all(axis=1)
    if not finite.all():
        key = int(np.flatnonzero(~finite)[0])
        src: ChannelSource = track.source
        raise doc.error(
            f"the new keys of {track.target} {track.path} at key {key} "
            f"(t={track.times[key]:g}) are not finite as float32 (keys too close in time?); "
            "the track cannot be written",
            f"animations[{src.animation}].samplers[{src.sampler}]",
        )
    return stored.tobytes()


class _Builder:
    """Edits a copy of the JSON; keeps the bytes of every buffer view alongside it."""

    def __init__(self, doc: GltfDocument) -> None:
        self.doc = doc
        self.gltf = jsontree.copy_tree(doc.json)  # copy.deepcopy recurses: extras can be deep
        self.views: list[bytes | None] = [None] * len(self.gltf.get("bufferViews", []))
        self.new_inputs: dict[bytes, int] = {}

    def add_accessor(self, payload: bytes, template: dict[str, Any], count: int) -> int:
        self.gltf.setdefault("bufferViews", []).append({"buffer": 0, "byteLength": len(payload)})
        self.views.append(payload)
        accessor = {
            "bufferView": len(self.views) - 1,
            "componentType": FLOAT,
            "count": count,
            "type": template["type"],
        }
        if "name" in template:
            accessor["name"] = template["name"]
        self.gltf.setdefault("accessors", []).append(accessor)
        return len(self.gltf["accessors"]) - 1

    def add_times(self, times: np.ndarray, template: dict[str, Any]) -> int:
        """A new input accessor of key times (float32 seconds, with the ``min`` and ``max``
        the spec requires of sampler inputs); the same times get one accessor."""
        payload = times.astype("<f4").tobytes()
        if payload not in self.new_inputs:
            index = self.add_accessor(payload, {**template, "type": "SCALAR"}, times.size)
            stored = np.frombuffer(payload, "<f4")
            self.gltf["accessors"][index]["min"] = [float(stored[0])]
            self.gltf["accessors"][index]["max"] = [float(stored[-1])]
            self.new_inputs[payload] = index
        return self.new_inputs[payload]

    def view_bytes(self, index: int) -> bytes:
        payload = self.views[index]
        if payload is not None:
            return payload
        view = self.gltf["bufferViews"][index]
        start = int(view.get("byteOffset", 0))
        return self.doc.buffers[view["buffer"]][start : start + int(view["byteLength"])]


def _retarget(builder: _Builder, changed: Sequence[Track], originals: Sequence[Track]) -> set[int]:
    """Point every changed channel at new data in the track's interpolation (and at new key
    times where they changed); return the accessors replaced."""
    gltf = builder.gltf
    keys_of = {(t.source.animation, t.source.channel): t.times for t in originals}
    new_outputs: dict[tuple[int, int, bytes, bytes], tuple[int, int]] = {}
    by_sampler: dict[tuple[int, int], list[Track]] = defaultdict(list)
    for track in changed:
        src: ChannelSource = track.source
        by_sampler[src.animation, src.sampler].append(track)
    replaced: set[int] = set()
    # Channels of each sampler, per animation: the channels that move to a copy below leave
    # the sampler to the others, so one look at each animation is enough.
    users_of: dict[int, dict[Any, set[int]]] = {}
    for (a, s), tracks in by_sampler.items():
        anim = gltf["animations"][a]
        if a not in users_of:
            users_of[a] = defaultdict(set)
            for c, ch in enumerate(anim["channels"]):
                users_of[a][ch.get("sampler")].add(c)
        sampler = anim["samplers"][s]
        for alike in _alike(tracks):
            track = alike[0]
            # Samplers that share input and output and become the same keys get the same new
            # accessors (STEP and LINEAR samplers read an output accessor alike).
            payload = _output_payload(builder.doc, track)
            key = (sampler["input"], sampler["output"], payload, track.times.tobytes())
            if key not in new_outputs:
                template = gltf["accessors"][sampler["output"]]
                size = 1 if template["type"] == "SCALAR" else track.components
                same_times = np.array_equal(keys_of[a, track.source.channel], track.times)
                times = (
                    sampler["input"]
                    if same_times
                    else builder.add_times(track.times, gltf["accessors"][sampler["input"]])
                )
                new_outputs[key] = (
                    times,
                    builder.add_accessor(payload, template, len(payload) // 4 // size),
                )
            replaced.update((sampler["input"], sampler["output"]))
            channels = {t.source.channel for t in alike}
            users = users_of[a][s]
            if users <= channels:
                target = sampler
            else:  # the sampler also drives other channels: give ours a copy
                target = jsontree.copy_tree(sampler)
                anim["samplers"].append(target)
                for c in channels:
                    anim["channels"][c]["sampler"] = len(anim["samplers"]) - 1
                users -= channels
            target["interpolation"] = track.interpolation
            target["input"], target["output"] = new_outputs[key]
    return replaced


def _alike(tracks: list[Track]) -> list[list[Track]]:
    """The changed tracks of one sampler, grouped by their new keys: channels that shared a
    sampler may change differently (``even`` evens a translation and warps a scale that
    shared its sampler), and each different result needs a sampler of its own."""
    if len(tracks) == 1:
        return [tracks]
    groups: list[list[Track]] = []
    for track in tracks:
        for group in groups:
            if _same_keys(group[0], track):
                group.append(track)
                break
        else:
            groups.append([track])
    return groups


def _same_keys(a: Track, b: Track) -> bool:
    """Whether two changed tracks would be written as the same sampler data."""
    return (
        a.interpolation == b.interpolation
        and np.array_equal(a.times, b.times)
        and all(
            (x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y))
            for x, y in (
                (a.values, b.values),
                (a.in_slopes, b.in_slopes),
                (a.out_slopes, b.out_slopes),
            )
        )
    )


def _compact_views(builder: _Builder, touched: set[int]) -> None:
    """Cut the bytes of removed accessors out of views that other accessors still use.

    Only plain views are compacted: no ``byteStride``, used by whole accessors alone (no
    sparse parts, images or extensions), no padded matrix columns. Each run of bytes still in
    use moves by a multiple of 4, so every accessor keeps its alignment.
    """
    gltf = builder.gltf
    accessors = {id(acc) for acc in gltf.get("accessors", [])}
    users: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for holder in _view_refs({k: v for k, v in gltf.items() if k != "bufferViews"}):
        users[holder["bufferView"]].append(holder)
    for index in sorted(touched):
        view = gltf["bufferViews"][index]
        holders = users.get(index, [])
        if not holders or "byteStride" in view or builder.views[index] is not None:
            continue
        if any(id(h) not in accessors or h["type"] in ("MAT2", "MAT3") for h in holders):
            continue
        runs: list[list[Any]] = []  # [start, end, accessors] of the bytes in use, merged
        for acc in sorted(holders, key=lambda a: int(a.get("byteOffset", 0))):
            start = int(acc.get("byteOffset", 0))
            size = COMPONENT_DTYPES[acc["componentType"]].itemsize * TYPE_SIZES[acc["type"]]
            end = start + size * int(acc["count"])
            if runs and start <= runs[-1][1]:
                runs[-1][1] = max(runs[-1][1], end)
                runs[-1][2].append(acc)
            else:
                runs.append([start, end, [acc]])
        data = builder.view_bytes(index)
        out = bytearray()
        for start, end, accs in runs:
            new_start = len(out) + (start - len(out)) % ALIGN
            out += b"\0" * (new_start - len(out)) + data[start:end]
            for acc in accs:
                offset = int(acc.get("byteOffset", 0)) - (start - new_start)
                if offset or "byteOffset" in acc:
                    acc["byteOffset"] = offset
        if len(out) < len(data):
            builder.views[index] = bytes(out)
            view["byteLength"] = len(out)


def _prune(builder: _Builder, candidates: set[int]) -> None:
    """Remove candidate accessors nothing refers to any more, and views nothing uses."""
    gltf = builder.gltf
    used_ext = gltf.get("extensionsUsed", [])
    if not isinstance(used_ext, list) or not set(_strings(used_ext)) <= PRUNE_SAFE_EXTENSIONS:
        return
    try:
        refs = list(_accessor_refs(gltf))
    except _Malformed:
        return  # indices may hide where they cannot be renumbered: keep every accessor
    size = len(gltf.get("accessors", []))
    if not all(_is_index(holder[key], size) for holder, key in refs):
        return  # a dangling index stays as it was, and so must what it could point at
    used = {holder[key] for holder, key in refs}
    dead = sorted(candidates - used)
    if dead:
        touched = {gltf["accessors"][i].get("bufferView") for i in dead} - {None}
        dead_set = set(dead)
        keep = [i for i in range(len(gltf["accessors"])) if i not in dead_set]
        remap = {old: new for new, old in enumerate(keep)}
        gltf["accessors"] = [gltf["accessors"][i] for i in keep]
        for holder, key in refs:
            holder[key] = remap[holder[key]]
        _compact_views(builder, touched)
    holders = list(_view_refs({k: v for k, v in gltf.items() if k != "bufferViews"}))
    if not all(_is_index(h["bufferView"], len(builder.views)) for h in holders):
        return  # as for accessors: renumbering would give a dangling index a meaning
    used_views = {h["bufferView"] for h in holders}
    keep_views = [i for i in range(len(builder.views)) if i in used_views]
    if len(keep_views) == len(builder.views):
        return
    remap = {old: new for new, old in enumerate(keep_views)}
    for holder in holders:
        holder["bufferView"] = remap[holder["bufferView"]]
    gltf["bufferViews"] = [gltf["bufferViews"][i] for i in keep_views]
    builder.views = [builder.views[i] for i in keep_views]


def _strings(items: list[Any]) -> list[str]:
    """``items`` with anything that is not a string as a name no extension has."""
    return [i if isinstance(i, str) else "\0not a name" for i in items]


def _pack(builder: _Builder) -> bytes:
    """Lay every buffer view out in one buffer, each at an aligned offset."""
    parts: list[bytes] = []
    offset = 0
    payloads = [builder.view_bytes(i) for i in range(len(builder.views))]
    for view, payload in zip(builder.gltf.get("bufferViews", []), payloads, strict=True):
        pad = -offset % ALIGN
        if pad:
            parts.append(b"\0" * pad)
            offset += pad
        view["buffer"] = 0
        if offset or "byteOffset" in view:
            view["byteOffset"] = offset
        parts.append(payload)
        offset += len(payload)
    return b"".join(parts)


def _stamp_generator(gltf: dict[str, Any]) -> None:
    """Append ``; retime VERSION`` to ``asset.generator`` unless it already names retime (the
    README states this rule); a file without a generator gets ``retime VERSION``."""
    asset = gltf.setdefault("asset", {"version": "2.0"})
    generator = asset.get("generator", "")
    if not isinstance(generator, str):
        return  # not a name to append to: left as the file had it
    if "retime" not in generator:
        asset["generator"] = (
            f"{generator}; retime {__version__}" if generator else (f"retime {__version__}")
        )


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


def _previous_buffers(dst: Path) -> set[str]:
    """The content-named buffer files (:func:`buffer_name`) of the ``.gltf`` now at ``dst``.

    Only these may be removed when ``dst`` is replaced: named by retime's pattern for this
    very output, beside it, and referenced by the file being replaced. Anything unreadable or
    odd (a symlink, not JSON) names none, so nothing is removed.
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


def _publish_gltf(doc: GltfDocument, dst: Path, text: bytes, binary: bytes | None) -> None:
    """Write ``dst`` (a ``.gltf``) and, if ``binary`` is given, its content-named buffer.

    Order: the buffer is renamed into place first, then the ``.gltf`` (the commit point),
    then the previous output's own content-named buffer is removed. Under a kill at any
    step the ``.gltf`` at ``dst`` and the buffer it names stay a matching pair. The folder
    lock makes the renames and the removal of concurrent writers of one folder take turns.
    An existing file is never rewritten: a buffer file already holding the same bytes is
    used as it is, and one of the input's buffer files is never replaced.
    """
    bin_path = None if binary is None else dst.parent / buffer_name(dst.stem, binary)
    inputs = _input_buffer_files(doc)
    in_place = dst.resolve() == doc.path.resolve()
    with contextlib.ExitStack() as stack:
        tmp_gltf = stack.enter_context(temporary(dst))
        tmp_gltf.write_bytes(text)
        tmp_bin = None
        if bin_path is not None and binary is not None and not _holds(bin_path, binary):
            if bin_path.resolve() in inputs:
                raise doc.error(
                    f"writing {bin_path} would overwrite a buffer of the input; "
                    "choose another output name"
                )
            tmp_bin = stack.enter_context(temporary(bin_path))
            tmp_bin.write_bytes(binary)
        with folder_lock(dst.parent):
            if tmp_bin is not None and bin_path is not None:
                commit(tmp_bin, bin_path)
            previous = _previous_buffers(dst)
            commit(tmp_gltf, dst)
            for name in sorted(previous - {None if bin_path is None else bin_path.name}):
                old = dst.parent / name
                # Not in place, a file the input reads is the input's, whatever its name.
                if not in_place and old.resolve() in inputs:
                    continue
                with contextlib.suppress(FileNotFoundError):
                    old.unlink()


def _write_error(doc: GltfDocument, dst: Path, exc: OSError) -> RetimeError:
    """An OS error while writing ``dst``, as one line naming the output."""
    # os.replace names the temporary first and the destination second: show the latter.
    name = next(
        (n for n in (exc.filename2, exc.filename) if isinstance(n, str) and ".retime-tmp" not in n),
        dst,
    )
    return doc.error(f"cannot write {name}: {exc.strerror or exc}")


def write(asset: Asset, changed: Sequence[Track], dst: Path, output: None = None) -> None:
    """Write ``asset`` to ``dst`` (``.glb`` or ``.gltf``) with the ``changed`` tracks.

    glTF has no write options: the container follows ``dst``'s suffix. A ``.gltf`` whose
    input had external buffers gets one buffer file of its own, ``STEM.<hash>.bin``
    (:func:`buffer_name`), never the input's. All bytes are made before any file is created.
    """
    doc: GltfDocument = asset.document
    if "EXT_meshopt_compression" in _strings(_list(doc.json.get("extensionsUsed"))):
        raise RetimeError("EXT_meshopt_compression buffers are not supported yet", file=doc.path)
    builder = _Builder(doc)
    replaced = _retarget(builder, changed, asset.tracks)
    _prune(builder, replaced)
    binary = _pack(builder)
    gltf = builder.gltf
    _stamp_generator(gltf)
    reanchor_uris(gltf, doc.path.parent, dst.parent)
    first = (doc.json.get("buffers") or [{}])[0]
    buffer = {k: v for k, v in first.items() if k not in ("uri", "byteLength")}
    buffer["byteLength"] = len(binary)
    gltf["buffers"] = [buffer] if builder.views else []
    if not gltf["buffers"]:
        del gltf["buffers"]
    if dst.suffix.lower() == ".glb":
        parts = glb_parts(gltf, binary if builder.views else None)
        external = None
    else:
        external = None if doc.embedded or not builder.views else binary
        if external is not None:
            buffer["uri"] = quote(buffer_name(dst.stem, binary))
        elif builder.views:
            buffer["uri"] = data_uri(binary)
        parts = [gltf_bytes(gltf)]
    try:
        if dst.suffix.lower() == ".glb":
            with atomic_paths(dst) as (tmp,), tmp.open("wb") as out:
                out.writelines(parts)
        else:
            _publish_gltf(doc, dst, parts[0], external)
    except OSError as exc:  # a folder where the file belongs, a full disk...
        raise _write_error(doc, dst, exc) from None


def _list(value: Any) -> list[Any]:
    """``value`` if it is a list, else empty."""
    return value if isinstance(value, list) else []
