"""Write changed tracks back as samplers, leaving the rest of the asset intact.

A changed track keeps its key times (``smooth``: a CUBICSPLINE sampler with new tangents) or
has new ones (``reduce``: fewer keys, CUBICSPLINE, LINEAR or STEP). Accessors and samplers can
be shared (one input by many samplers, one sampler by many channels, one output accessor by
samplers of different animations), so nothing shared is rewritten in place: each changed
sampler gets a new output accessor (and a new input accessor where its times changed, one
per distinct set of times), and a sampler that also drives channels left alone is cloned.
Accessors and buffer views that the change orphans are removed, and the buffer is rebuilt
from the views still in use.
"""

from __future__ import annotations

import copy
import os
from collections import defaultdict
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote

import numpy as np

from ... import __version__
from ..._atomic import atomic_paths
from ...errors import RetimeError
from ...track import CUBIC, Track
from ..base import Asset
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


def _accessor_refs(gltf: dict[str, Any]) -> Iterator[tuple[dict[str, Any], str | int]]:
    """Every place in the JSON that holds an accessor index, as (container, key)."""
    for mesh in gltf.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attributes = prim.get("attributes", {})
            yield from ((attributes, k) for k in attributes)
            if "indices" in prim:
                yield prim, "indices"
            for target in prim.get("targets", []):
                yield from ((target, k) for k in target)
    for skin in gltf.get("skins", []):
        if "inverseBindMatrices" in skin:
            yield skin, "inverseBindMatrices"
    for anim in gltf.get("animations", []):
        for sampler in anim.get("samplers", []):
            yield sampler, "input"
            yield sampler, "output"
    for node in gltf.get("nodes", []):
        instancing = node.get("extensions", {}).get("EXT_mesh_gpu_instancing", {})
        attributes = instancing.get("attributes", {})
        yield from ((attributes, k) for k in attributes)


def _view_refs(value: Any) -> Iterator[dict[str, Any]]:
    """Every object anywhere in the JSON (extensions included) with a ``bufferView`` index."""
    if isinstance(value, dict):
        if isinstance(value.get("bufferView"), int):
            yield value
        for item in value.values():
            yield from _view_refs(item)
    elif isinstance(value, list):
        for item in value:
            yield from _view_refs(item)


def _output_payload(track: Track) -> bytes:
    """Output data of a sampler in the track's interpolation: for CUBICSPLINE per key
    in-tangent, value, out-tangent; for LINEAR and STEP the values.

    For weights the layout is the same with one scalar per morph target (spec 3.11).
    """
    if track.interpolation != CUBIC:
        return track.values.astype("<f4").tobytes()
    keyed = np.stack([track.in_slopes, track.values, track.out_slopes], axis=1)
    return keyed.astype("<f4").tobytes()


class _Builder:
    """Edits a copy of the JSON; keeps the bytes of every buffer view alongside it."""

    def __init__(self, doc: GltfDocument) -> None:
        self.doc = doc
        self.gltf = copy.deepcopy(doc.json)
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
    new_outputs: dict[tuple[int, int, bool, str, str], tuple[int, int]] = {}
    by_sampler: dict[tuple[int, int], list[Track]] = defaultdict(list)
    for track in changed:
        src: ChannelSource = track.source
        by_sampler[src.animation, src.sampler].append(track)
    replaced: set[int] = set()
    # Channels of each sampler, per animation: the channels that move to a copy below leave
    # a sampler that is never looked at again, so one look at each animation is enough.
    users_of: dict[int, dict[Any, set[int]]] = {}
    for (a, s), tracks in by_sampler.items():
        anim = gltf["animations"][a]
        if a not in users_of:
            users_of[a] = defaultdict(set)
            for c, ch in enumerate(anim["channels"]):
                users_of[a][ch.get("sampler")].add(c)
        sampler = anim["samplers"][s]
        # STEP and LINEAR samplers read an output accessor alike (one value per key), so two
        # such samplers sharing input and output that become the same kind of track get the
        # same new accessors.
        track = tracks[0]
        cubic = sampler.get("interpolation", "LINEAR") == "CUBICSPLINE"
        key = (sampler["input"], sampler["output"], cubic, track.interpolation, track.path)
        if key not in new_outputs:
            template = gltf["accessors"][sampler["output"]]
            payload = _output_payload(track)
            count = len(payload) // 4 // (1 if template["type"] == "SCALAR" else track.components)
            same_times = np.array_equal(keys_of[a, track.source.channel], track.times)
            times = (
                sampler["input"]
                if same_times
                else builder.add_times(track.times, gltf["accessors"][sampler["input"]])
            )
            new_outputs[key] = (times, builder.add_accessor(payload, template, count))
        replaced.update((sampler["input"], sampler["output"]))
        channels = {t.source.channel for t in tracks}
        users = users_of[a].get(s, set())
        if users <= channels:
            target = sampler
        else:  # the sampler also drives channels left alone: give ours a copy
            target = copy.deepcopy(sampler)
            anim["samplers"].append(target)
            for c in channels:
                anim["channels"][c]["sampler"] = len(anim["samplers"]) - 1
        target["interpolation"] = track.interpolation
        target["input"], target["output"] = new_outputs[key]
    return replaced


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
    if set(gltf.get("extensionsUsed", [])) - PRUNE_SAFE_EXTENSIONS:
        return
    refs = list(_accessor_refs(gltf))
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
    used_views = {h["bufferView"] for h in holders}
    keep_views = [i for i in range(len(builder.views)) if i in used_views]
    if len(keep_views) == len(builder.views):
        return
    remap = {old: new for new, old in enumerate(keep_views)}
    for holder in holders:
        holder["bufferView"] = remap[holder["bufferView"]]
    gltf["bufferViews"] = [gltf["bufferViews"][i] for i in keep_views]
    builder.views = [builder.views[i] for i in keep_views]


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
    asset = gltf.setdefault("asset", {"version": "2.0"})
    generator = asset.get("generator", "")
    if "retime" not in generator:
        asset["generator"] = (
            f"{generator}; retime {__version__}" if generator else (f"retime {__version__}")
        )


def _buffer_files(doc: GltfDocument) -> set[Path]:
    """The external buffer files of the input (resolved)."""
    return {
        (doc.path.parent / unquote(buf["uri"])).resolve()
        for buf in doc.json.get("buffers", [])
        if isinstance(buf.get("uri"), str) and not buf["uri"].startswith("data:")
    }


def write(asset: Asset, changed: Sequence[Track], dst: Path, output: None = None) -> None:
    """Write ``asset`` to ``dst`` (``.glb`` or ``.gltf``) with the ``changed`` tracks.

    glTF has no write options: the container follows ``dst``'s suffix.
    """
    doc: GltfDocument = asset.document
    if "EXT_meshopt_compression" in doc.json.get("extensionsUsed", []):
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
    binary_out = dst.suffix.lower() == ".glb"
    if binary_out:
        with atomic_paths(dst) as (tmp,), tmp.open("wb") as out:
            out.writelines(glb_parts(gltf, binary if builder.views else None))
    elif doc.embedded or not builder.views:
        if builder.views:
            buffer["uri"] = data_uri(binary)
        with atomic_paths(dst) as (tmp,):
            tmp.write_bytes(gltf_bytes(gltf))
    else:
        in_place = dst.resolve() == doc.path.resolve()
        inputs = _buffer_files(doc)
        bin_path = dst.with_suffix(".bin")
        if in_place and len(inputs) == 1:
            # Replace the input's own buffer file rather than leave it orphaned beside a new one.
            bin_path = next(iter(inputs))
        elif not in_place and bin_path.resolve() in inputs:
            raise RetimeError(
                f"writing {bin_path.name} would overwrite a buffer of the input "
                f"{doc.path.name}; choose another output name",
                file=dst,
            )
        rel = os.path.relpath(bin_path.resolve(), dst.resolve().parent).replace(os.sep, "/")
        buffer["uri"] = quote(rel)
        with atomic_paths(bin_path, dst) as (tmp_bin, tmp_gltf):
            tmp_bin.write_bytes(binary)
            tmp_gltf.write_bytes(gltf_bytes(gltf))
