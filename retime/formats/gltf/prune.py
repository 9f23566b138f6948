"""What the rebuilt buffer keeps: accessors and buffer views the change orphaned are removed
(only where every place that could name one is known), the bytes of removed accessors are
cut out of views still in use, and the views left are laid out in one buffer."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from typing import Any

from .accessors import COMPONENT_DTYPES, TYPE_SIZES
from .builder import Builder, Holder
from .container import Bytes
from .stream import Output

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


def _compact_views(builder: Builder, touched: set[int], holders: list[Holder]) -> None:
    """Cut the bytes of removed accessors out of views that other accessors still use.

    Only plain views are compacted: no ``byteStride``, used by whole accessors alone (no
    sparse parts, images or extensions), no padded matrix columns. Each run of bytes still in
    use moves by a multiple of 4, so every accessor keeps its alignment. ``holders``: the
    objects that name a buffer view (:meth:`Builder.holders`).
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


def _view_of(builder: Builder, holder: Holder) -> Any:
    """The ``bufferView`` index a holder names."""
    return (builder.lookup(holder) if isinstance(holder, tuple) else holder)["bufferView"]


def prune(builder: Builder, candidates: set[int]) -> None:
    """Remove candidate accessors nothing refers to any more, and views nothing uses."""
    gltf = builder.gltf
    used_ext = gltf.get("extensionsUsed", [])
    if not isinstance(used_ext, list) or not set(strings(used_ext)) <= PRUNE_SAFE_EXTENSIONS:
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
        for holder, key in refs:  # all in objects the builder copied (see Builder)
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


def strings(items: list[Any]) -> list[str]:
    """``items`` with anything that is not a string as a name no extension has."""
    return [i if isinstance(i, str) else "\0not a name" for i in items]


def pack(builder: Builder) -> tuple[list[Bytes | Output], int]:
    """Lay every buffer view out in one buffer, each at an aligned offset: the buffer's
    pieces in order (not joined: a GLB is written from them, :func:`write_pieces`) and its
    length."""
    parts: list[Bytes | Output] = []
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
