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
import io
import os
import re
import stat
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote

import numpy as np

from ... import _cores as cores
from ..._atomic import (
    atomic_paths,
    commit,
    copy_into_place,
    folder_lock,
    output_mode,
    temporary,
)
from ..._version import __version__
from ...errors import RetimeError
from ...track import CUBIC, Track
from ..base import Asset
from . import jsontree
from .accessors import COMPONENT_DTYPES, FLOAT, TYPE_SIZES
from .container import (
    Bytes,
    GltfDocument,
    data_uri,
    glb_parts,
    gltf_bytes,
    is_relative_uri,
    reanchor_uris,
)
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


#: Where a container sits in the JSON: the keys and indices from the top level down.
JsonPath = tuple[str | int, ...]
#: An object that names a buffer view: itself, if the writer may edit it as it is, else
#: where it is (to be copied before it is edited: :meth:`_Builder.writable`).
Holder = dict[str, Any] | JsonPath


#: Keys of float32 output data cast at a time (about 2.4 MB for translation splines).
CHUNK_KEYS = 65_536


class _Outputs:
    """The new sampler outputs of tracks of one shape, in their interpolation: CUBICSPLINE
    per key in-tangent, value, out-tangent; LINEAR and STEP the values (weights: the same
    layout with one scalar per morph target, spec 3.11).

    They are never made whole: each time they are needed (checked before anything is
    written, then written) they are cast from the tracks' float64 a chunk at a time into
    one small float32 buffer, which is all the memory they take.
    """

    def __init__(self, tracks: list[Track], cubic: bool, keys: int, width: int) -> None:
        self.tracks = tracks
        # The keys as the reader gave them (the file's float32 for a smoothed track).
        self.parts = ("in_slopes", "key_values", "out_slopes") if cubic else ("key_values",)
        self.keys, self.width = keys, width
        self.track_bytes = keys * len(self.parts) * width * 4
        self._buffer: np.ndarray | None = None

    def buffer_shape(self) -> tuple[int, int, int]:
        """The shape of the float32 buffer a chunk is cast into."""
        per_chunk = max(1, CHUNK_KEYS // self.keys)  # whole tracks, or one track's keys
        return (per_chunk * min(self.keys, CHUNK_KEYS), len(self.parts), self.width)

    def chunks(
        self, rows: Sequence[int], buffers: Callable[[], np.ndarray] | None = None
    ) -> Iterator[tuple[int, int, np.ndarray]]:
        """``(row, first key, float32 chunk)`` for the tracks at ``rows``, in order: the
        chunks, one after the other, are their outputs' bytes. A chunk is ``(keys, parts,
        width)``: the keys of whole tracks one after the other, or some of one track's.

        Each chunk is a view of one buffer of :meth:`buffer_shape`, reused for the next
        chunk; or of ``buffers()`` for each chunk (a pool whose buffers come back once
        written, :class:`_Behind`)."""
        n, parts = self.keys, self.parts
        per_chunk = max(1, CHUNK_KEYS // n)  # whole tracks in a chunk, or one track's keys
        span = min(n, CHUNK_KEYS)
        if self._buffer is None and buffers is None:
            self._buffer = np.empty(self.buffer_shape(), "<f4")
        own = self._buffer

        def take() -> np.ndarray:
            return own if buffers is None else buffers()  # type: ignore[return-value]

        with np.errstate(over="ignore", invalid="ignore"):
            if n <= CHUNK_KEYS:
                for at in range(0, len(rows), per_chunk):
                    some = rows[at : at + per_chunk]
                    chunk = take()[: len(some) * n]
                    for j, name in enumerate(parts):
                        arrays = [getattr(self.tracks[r], name) for r in some]
                        np.concatenate(arrays, out=chunk[:, j, :], casting="same_kind")
                    yield some[0], 0, chunk
                return
            for row in rows:
                track = self.tracks[row]
                for first in range(0, n, span):
                    last = min(first + span, n)
                    chunk = take()[: last - first]
                    for j, name in enumerate(parts):
                        chunk[:, j, :] = getattr(track, name)[first:last]
                    yield row, first, chunk

    def stored_finite(self) -> bool:
        """Whether every part of every track is float32 already, and finite: the chunks
        then hold these very numbers. ``False`` says nothing (a part of another type, or a
        number not finite): the chunks tell."""
        parts = [getattr(track, name) for track in self.tracks for name in self.parts]
        if any(part.dtype != np.float32 for part in parts):
            return False
        return all(
            np.isfinite(part[first : first + CHUNK_KEYS]).all()
            for part in parts
            for first in range(0, len(part), CHUNK_KEYS)
        )


class _Output:
    """The bytes of one new output accessor, a track's rows of an :class:`_Outputs`."""

    def __init__(self, outputs: _Outputs, row: int) -> None:
        self.outputs, self.row = outputs, row

    def __len__(self) -> int:
        return self.outputs.track_bytes


def _outputs(doc: GltfDocument, tracks: Sequence[Track]) -> list[_Output]:
    """Each track's new output data, checked: a slope can be finite in float64 and overflow
    float32 (keys 1e-39 apart give slopes near 1e39), and such a track is refused (the first
    in ``tracks``), since a file with infinite tangents is no animation."""
    groups: dict[tuple[bool, int, int], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        groups[(track.interpolation == CUBIC, *track.key_values.shape)].append(i)
    made: list[Any] = [None] * len(tracks)
    bad: dict[int, int] = {}  # track -> its first key not finite as float32
    for (cubic, n, k), members in groups.items():
        outputs = _Outputs([tracks[i] for i in members], cubic, n, k)
        # Long tracks already float32 (smoothed: the file's keys, slopes cast by the
        # Hermite module) are checked where they are, without the interleaving copy.
        checked = n > CHUNK_KEYS and outputs.stored_finite()
        for row, first, chunk in () if checked else outputs.chunks(range(len(members))):
            finite = np.isfinite(chunk)
            if finite.all():
                continue
            span = min(n, chunk.shape[0])  # keys of each track in the chunk
            keys_ok = finite.reshape(-1, span, len(outputs.parts) * k).all(axis=2)
            for offset in np.flatnonzero(~keys_ok.all(axis=1)).tolist():
                i = members[row + offset]
                key = first + int(np.flatnonzero(~keys_ok[offset])[0])
                bad[i] = min(bad.get(i, key), key)
        for row, i in enumerate(members):
            made[i] = _Output(outputs, row)
    if bad:
        first_bad = min(bad)
        track, key = tracks[first_bad], bad[first_bad]
        src: ChannelSource = track.source
        raise doc.error(
            f"the new keys of {track.target} {track.path} at key {key} "
            f"(t={track.times[key]:g}) are not finite as float32 (keys too close in time?); "
            "the track cannot be written",
            f"animations[{src.animation}].samplers[{src.sampler}]",
        )
    return made


#: New output bytes from which a GLB is written through a thread (:class:`_Behind`) where
#: the job may use two: fewer are written sooner than a thread starts.
BEHIND_BYTES = 16 << 20


class _Behind:
    """Writes to ``out`` from a thread of its own while the caller casts the next chunk.

    The chunks come from a pool of two buffers (:meth:`buffer`): one is written while the
    other is filled, and a buffer goes back to the pool only once its bytes are out, so the
    file is byte for byte what writing each chunk in turn gives. The system's copy of the
    bytes into the file and numpy's casts both run without the interpreter's lock, on two
    cores. An error of the thread (a full disk) is raised to the caller, at its next write
    or at :meth:`close`.
    """

    def __init__(self, out: Any, shape: tuple[int, int, int]) -> None:
        import queue
        import threading

        self.out = out
        self.todo: Any = queue.SimpleQueue()  # (bytes, its pool buffer or None); None: stop
        self.free: Any = queue.SimpleQueue()
        for _ in range(2):
            self.free.put(np.empty(shape, "<f4"))
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="retime-glb-writer", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while (item := self.todo.get()) is not None:
            data, buffer = item
            if self.error is None:
                try:
                    self.out.write(data)
                except BaseException as exc:  # raised in the caller's thread
                    self.error = exc
            if buffer is not None:
                self.free.put(buffer)  # even after an error: the caller may be waiting

    def buffer(self) -> np.ndarray:
        """A buffer of the pool, once its last bytes have been written."""
        return self.free.get()  # type: ignore[no-any-return]

    def write(self, data: Any, buffer: np.ndarray | None = None) -> None:
        """Write ``data`` after everything before it; ``buffer``: the pool's buffer that
        ``data`` is a view of, to reuse once written."""
        if self.error is not None:
            raise self.error
        self.todo.put((data, buffer))

    def close(self) -> None:
        """Wait until everything is written; raise the thread's error, if any."""
        self.todo.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error


def _write_pieces(out: Any, pieces: Sequence[Bytes | _Output], threads: int = 1) -> None:
    """Write buffer pieces in order; the new outputs among them a chunk at a time, runs of
    them from one :class:`_Outputs` together.

    With ``threads`` of 2 or more and at least :data:`BEHIND_BYTES` of new outputs of one
    shape, a thread writes while the next chunk is cast (:class:`_Behind`)."""
    outputs = [p for p in pieces if isinstance(p, _Output)]
    shapes = {id(o.outputs): o.outputs for o in outputs}
    if threads >= 2 and len(shapes) == 1 and sum(map(len, outputs)) >= BEHIND_BYTES:
        behind = _Behind(out, outputs[0].outputs.buffer_shape())
        try:
            _write_in_order(behind, pieces, behind.buffer)
        finally:
            behind.close()
        return
    _write_in_order(out, pieces, None)


def _write_in_order(
    out: Any, pieces: Sequence[Bytes | _Output], buffers: Callable[[], np.ndarray] | None
) -> None:
    """:func:`_write_pieces` to ``out``: a file, or a :class:`_Behind` and its pool of
    ``buffers``."""
    run: list[_Output] = []

    def flush() -> None:
        if run:
            outputs = run[0].outputs
            for _, _, chunk in outputs.chunks([o.row for o in run], buffers):
                data = memoryview(chunk).cast("B")
                if buffers is None:
                    out.write(data)
                else:
                    out.write(data, chunk.base)
            run.clear()

    for piece in pieces:
        if isinstance(piece, _Output):
            if run and piece.outputs is not run[0].outputs:
                flush()
            run.append(piece)
            continue
        flush()
        out.write(piece)
    flush()


#: The JSON types that hold others.
_CONTAINERS = frozenset({dict, list})


def _shallow(value: Any) -> Any:
    """A copy of ``value``, one level deep, if it is an object."""
    return dict(value) if isinstance(value, dict) else value


class _Builder:
    """Edits the JSON copy-on-write; keeps the bytes of every buffer view alongside it.

    The input's JSON is never changed, and never copied whole: the lists the writer
    renumbers or extends (buffer views, accessors, animations and their samplers) are
    copied with each of their objects, the small parts whose accessor indices it renumbers
    (meshes, skins, images, nodes with extensions) entirely, and anything else only along
    the path to an object it edits (:meth:`writable`).
    """

    def __init__(self, doc: GltfDocument) -> None:
        self.doc = doc
        # Containers the writer made, by id (held, so that no id is reused while this
        # lives), and the lists whose every item it made.
        self._made: dict[int, Any] = {}
        self._made_items: dict[int, list[Any]] = {}
        gltf = self.gltf = self.made(dict(doc.json))
        for key in ("bufferViews", "accessors"):
            if isinstance(gltf.get(key), list):
                gltf[key] = self.made_items([_shallow(x) for x in gltf[key]])
        if isinstance(gltf.get("animations"), list):
            gltf["animations"] = self.made_items([self._animation(a) for a in gltf["animations"]])
        for key in ("meshes", "skins", "images"):
            if key in gltf:
                gltf[key] = jsontree.copy_tree(gltf[key])
        nodes = gltf.get("nodes")
        if isinstance(nodes, list) and any(
            isinstance(n, dict) and "extensions" in n for n in nodes
        ):
            gltf["nodes"] = [
                jsontree.copy_tree(n) if isinstance(n, dict) and "extensions" in n else n
                for n in nodes
            ]
        if isinstance(gltf.get("asset"), dict):
            gltf["asset"] = dict(gltf["asset"])
        self.views: list[Bytes | _Output | None] = [None] * len(gltf.get("bufferViews", []))
        self.new_inputs: dict[bytes, int] = {}

    def made(self, container: Any) -> Any:
        """``container``, made by the writer: :meth:`writable` edits it without a copy."""
        self._made[id(container)] = container
        return container

    def made_items(self, items: list[Any]) -> list[Any]:
        """``items``, a list the writer made with every item in it (and all it will add)."""
        self._made_items[id(items)] = self.made(items)
        return items

    def is_made(self, container: Any, parent: Any) -> bool:
        """Whether the writer made ``container`` (an item of ``parent``)."""
        return id(container) in self._made or id(parent) in self._made_items

    def _animation(self, anim: Any) -> Any:
        """An animation with its own list of samplers, each sampler copied."""
        if not isinstance(anim, dict):
            return anim
        copy = dict(anim)
        if isinstance(anim.get("samplers"), list):
            copy["samplers"] = self.made_items([_shallow(x) for x in anim["samplers"]])
        return self.made(copy)

    def lookup(self, path: JsonPath) -> Any:
        """The container at ``path``, to read."""
        node: Any = self.gltf
        for key in path:
            node = node[key]
        return node

    def writable(self, path: JsonPath) -> Any:
        """The container at ``path``, to edit: it and every container above it are copied
        (one level deep) first unless the writer made them."""
        node: Any = self.gltf
        for key in path:
            child = node[key]
            if not self.is_made(child, node):
                child = self.made(dict(child) if isinstance(child, dict) else list(child))
                node[key] = child
            node = child
        return node

    def add_accessor(self, payload: Bytes | _Output, template: dict[str, Any], count: int) -> int:
        for key in ("bufferViews", "accessors"):
            if key not in self.gltf:
                self.gltf[key] = self.made_items([])
        self.gltf["bufferViews"].append({"buffer": 0, "byteLength": len(payload)})
        self.views.append(payload)
        accessor = {
            "bufferView": len(self.views) - 1,
            "componentType": FLOAT,
            "count": count,
            "type": template["type"],
        }
        if "name" in template:
            accessor["name"] = template["name"]
        self.gltf["accessors"].append(accessor)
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

    def holders(self) -> list[Holder]:
        """Every object with a ``bufferView`` index, anywhere in the JSON (extensions and
        extras included) but among the buffer views themselves, in no particular order.

        One iterative pass (``extras`` may nest deeper than Python recurses) that keeps
        only the open containers and the keys down to them, and opens only those holding
        another container (found by C loops: most lists and objects hold numbers and
        strings only). The top level itself is listed as the path ``()`` if it has such a
        key: it counts as a holder, as any object does, but it is never renumbered.
        """
        gltf = self.gltf
        found: list[Holder] = [()] if isinstance(gltf.get("bufferView"), int) else []
        keys: list[str | int] = []  # down to the container of the innermost open frame
        top = [(k, v) for k, v in gltf.items() if k != "bufferViews"]
        frames: list[tuple[Iterator[tuple[Any, Any]], Any]] = [(iter(top), gltf)]
        nests = _CONTAINERS.__contains__
        while frames:
            items, parent = frames[-1]
            for key, child in items:
                kind = type(child)
                if kind is dict:
                    if isinstance(child.get("bufferView"), int):
                        made = self.is_made(child, parent)
                        found.append(child if made else (*keys, key))
                    if not any(map(nests, map(type, child.values()))):
                        continue
                    frames.append((iter(child.items()), child))
                elif kind is list:
                    if not any(map(nests, map(type, child))):
                        continue
                    frames.append((iter(enumerate(child)), child))
                else:
                    continue
                keys.append(key)
                break
            else:
                frames.pop()
                if keys:
                    keys.pop()
        return found

    def view_bytes(self, index: int) -> Bytes | _Output:
        """The bytes of buffer view ``index``: new, or a view of the input's (no copy)."""
        payload = self.views[index]
        if payload is not None:
            return payload
        view = self.gltf["bufferViews"][index]
        start = int(view.get("byteOffset", 0))
        data = memoryview(self.doc.buffers[view["buffer"]])
        return data[start : start + int(view["byteLength"])]


def _retarget(builder: _Builder, changed: Sequence[Track], originals: Sequence[Track]) -> set[int]:
    """Point every changed channel at new data in the track's interpolation (and at new key
    times where they changed); return the accessors replaced."""
    gltf = builder.gltf
    keys_of = {(t.source.animation, t.source.channel): t.key_times for t in originals}
    new_outputs: dict[tuple[int, int, bool, str, str, int | None], tuple[int, int]] = {}
    by_sampler: dict[tuple[int, int], list[Track]] = defaultdict(list)
    for track in changed:
        src: ChannelSource = track.source
        by_sampler[src.animation, src.sampler].append(track)

    def output_key(a: int, s: int, track: Track) -> tuple[int, int, bool, str, str, int | None]:
        # STEP and LINEAR samplers read an output accessor alike (one value per key), so two
        # such samplers sharing input and output that become the same kind of track get the
        # same new accessors. A warped track's data depends on its warp and on its part in it
        # (``even``: the lead evened, the others moved), so it shares with no other sampler.
        sampler = gltf["animations"][a]["samplers"][s]
        cubic = sampler.get("interpolation", "LINEAR") == "CUBICSPLINE"
        own = None if track.warp is None else id(track)
        return (sampler["input"], sampler["output"], cubic, track.interpolation, track.path, own)

    # The first track of each new output accessor gives its data, all made at once.
    first: dict[tuple[int, int, bool, str, str, int | None], Track] = {}
    for (a, s), tracks in by_sampler.items():
        for alike in _alike(tracks):
            first.setdefault(output_key(a, s, alike[0]), alike[0])
    outputs = dict(zip(first, _outputs(builder.doc, list(first.values())), strict=True))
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
            key = output_key(a, s, track)
            if key not in new_outputs:
                template = gltf["accessors"][sampler["output"]]
                payload = outputs[key]
                size = 1 if template["type"] == "SCALAR" else track.components
                old_times = keys_of[a, track.source.channel]
                same_times = old_times is track.key_times or np.array_equal(
                    old_times, track.key_times
                )
                times = (
                    sampler["input"]
                    if same_times
                    else builder.add_times(track.key_times, gltf["accessors"][sampler["input"]])
                )
                new_outputs[key] = (
                    times,
                    builder.add_accessor(payload, template, len(payload) // 4 // size),
                )
            replaced.update((sampler["input"], sampler["output"]))
            channels = {t.source.channel for t in alike}
            users = users_of[a].setdefault(s, set())
            if users <= channels:
                target = sampler
            else:  # the sampler also drives other channels: give ours a copy
                target = jsontree.copy_tree(sampler)
                anim["samplers"].append(target)
                for c in channels:
                    builder.writable(("animations", a, "channels", c))["sampler"] = (
                        len(anim["samplers"]) - 1
                    )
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
        and np.array_equal(a.key_times, b.key_times)
        and all(
            (x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y))
            for x, y in (
                (a.key_values, b.key_values),
                (a.in_slopes, b.in_slopes),
                (a.out_slopes, b.out_slopes),
            )
        )
    )


def _compact_views(builder: _Builder, touched: set[int], holders: list[Holder]) -> None:
    """Cut the bytes of removed accessors out of views that other accessors still use.

    Only plain views are compacted: no ``byteStride``, used by whole accessors alone (no
    sparse parts, images or extensions), no padded matrix columns. Each run of bytes still in
    use moves by a multiple of 4, so every accessor keeps its alignment. ``holders``: the
    objects that name a buffer view (:meth:`_Builder.holders`).
    """
    gltf = builder.gltf
    # Every accessor is the writer's own (a copy), so never a path among the holders.
    accessors = {id(acc) for acc in gltf.get("accessors", [])}
    users: dict[int, list[Holder]] = defaultdict(list)
    for holder in holders:
        users[_view_of(builder, holder)].append(holder)
    for index in sorted(touched):
        view = gltf["bufferViews"][index]
        holders = users.get(index, [])
        if not holders or "byteStride" in view or builder.views[index] is not None:
            continue
        accs = [h for h in holders if isinstance(h, dict) and id(h) in accessors]
        if len(accs) < len(holders) or any(a["type"] in ("MAT2", "MAT3") for a in accs):
            continue
        runs: list[list[Any]] = []  # [start, end, accessors] of the bytes in use, merged
        for acc in sorted(accs, key=lambda a: int(a.get("byteOffset", 0))):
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


def _view_of(builder: _Builder, holder: Holder) -> Any:
    """The ``bufferView`` index a holder names."""
    return (builder.lookup(holder) if isinstance(holder, tuple) else holder)["bufferView"]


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
        gltf["accessors"] = builder.made_items([gltf["accessors"][i] for i in keep])
        for holder, key in refs:  # all in objects the builder copied (see _Builder)
            holder[key] = remap[holder[key]]
    holders = builder.holders()  # one walk, for the compaction and the renumbering
    if dead:
        _compact_views(builder, touched, holders)
    indices = [_view_of(builder, h) for h in holders]
    if not all(_is_index(i, len(builder.views)) for i in indices):
        return  # as for accessors: renumbering would give a dangling index a meaning
    used_views = set(indices)
    keep_views = [i for i in range(len(builder.views)) if i in used_views]
    if len(keep_views) == len(builder.views):
        return
    remap = {old: new for new, old in enumerate(keep_views)}
    for holder, old in zip(holders, indices, strict=True):
        if remap[old] == old or holder == ():  # the top level is never renumbered
            continue
        target = builder.writable(holder) if isinstance(holder, tuple) else holder
        target["bufferView"] = remap[old]
    gltf["bufferViews"] = builder.made_items([gltf["bufferViews"][i] for i in keep_views])
    builder.views = [builder.views[i] for i in keep_views]


def _strings(items: list[Any]) -> list[str]:
    """``items`` with anything that is not a string as a name no extension has."""
    return [i if isinstance(i, str) else "\0not a name" for i in items]


def _pack(builder: _Builder) -> tuple[list[Bytes | _Output], int]:
    """Lay every buffer view out in one buffer, each at an aligned offset: the buffer's
    pieces in order (not joined: a GLB is written from them, :func:`_write_pieces`) and its
    length."""
    parts: list[Bytes | _Output] = []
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
    return parts, offset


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


def _publish_gltf(doc: GltfDocument, dst: Path, text: bytes, binary: bytes | None) -> None:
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

    With nothing changed, the output is the input's own bytes, copied (and nothing at all is
    written over the input itself) whenever the copy is the same asset: see :func:`_copyable`.
    """
    doc: GltfDocument = asset.document
    if not changed and _copyable(doc, dst):
        try:
            copy_into_place(doc.path, dst)
        except OSError as exc:
            raise _write_error(doc, dst, exc) from None
        return
    if "EXT_meshopt_compression" in _strings(_list(doc.json.get("extensionsUsed"))):
        raise RetimeError("EXT_meshopt_compression buffers are not supported yet", file=doc.path)
    builder = _Builder(doc)
    replaced = _retarget(builder, changed, asset.tracks)
    _prune(builder, replaced)
    pieces, size = _pack(builder)
    gltf = builder.gltf
    _stamp_generator(gltf)
    reanchor_uris(gltf, doc.path.parent, dst.parent)
    first = (doc.json.get("buffers") or [{}])[0]
    buffer = {k: v for k, v in first.items() if k not in ("uri", "byteLength")}
    buffer["byteLength"] = size
    gltf["buffers"] = [buffer] if builder.views else []
    if not gltf["buffers"]:
        del gltf["buffers"]
    if dst.suffix.lower() == ".glb":
        parts = glb_parts(gltf, pieces if builder.views else None)
        external = None
    else:
        joined = io.BytesIO()
        _write_pieces(joined, pieces)
        binary = joined.getvalue()
        external = None if doc.embedded or not builder.views else binary
        if external is not None:
            buffer["uri"] = quote(buffer_name(dst.stem, binary))
        elif builder.views:
            buffer["uri"] = data_uri(binary)
        parts = [gltf_bytes(gltf)]
    try:
        if dst.suffix.lower() == ".glb":
            with atomic_paths(dst) as (tmp,), tmp.open("wb", buffering=1 << 20) as out:
                _write_pieces(out, parts, cores.threads())
        else:
            _publish_gltf(doc, dst, parts[0], external)
    except OSError as exc:  # a folder where the file belongs, a full disk...
        raise _write_error(doc, dst, exc) from None


def _copyable(doc: GltfDocument, dst: Path) -> bool:
    """Whether the input's bytes at ``dst`` are the asset that writing it would give: the
    same container, no buffer file beside it (the output never shares one with its input),
    and every image it names found alike from ``dst``'s folder."""
    if dst.suffix.lower() != doc.path.suffix.lower():
        return False
    buffers = [b for b in _list(doc.json.get("buffers")) if isinstance(b, dict)]
    if any(isinstance(b.get("uri"), str) and not b["uri"].startswith("data:") for b in buffers):
        return False
    if doc.path.parent.resolve() == dst.parent.resolve():
        return True
    images = [i for i in _list(doc.json.get("images")) if isinstance(i, dict)]
    return not any(is_relative_uri(image.get("uri")) for image in images)


def _list(value: Any) -> list[Any]:
    """``value`` if it is a list, else empty."""
    return value if isinstance(value, list) else []
