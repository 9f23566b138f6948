"""Animation channels of a glTF asset as tracks (glTF 2.0 spec, section 3.11 and Appendix C)."""

from __future__ import annotations

import functools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import opt
from ...measures.hierarchy import Hierarchy
from ...options import Limits
from ...track import CUBIC, LINEAR, STEP, Rig, Track, key_problem
from ..base import Asset
from .accessors import COMPONENT_DTYPES, check_layout, read_accessor
from .container import GltfDocument, kind, objects, read_document, show

INTERPOLATIONS = {"LINEAR": LINEAR, "STEP": STEP, "CUBICSPLINE": CUBIC}


@dataclass(frozen=True)
class ChannelSource:
    """Where a track lives in the glTF JSON (indices into its arrays)."""

    animation: int
    channel: int
    sampler: int
    input: int
    output: int
    node: int | None


def _node_name(doc: GltfDocument, node: int | None) -> str:
    if node is None:
        return "(no node)"
    nodes = doc.json.get("nodes", [])
    name = nodes[node].get("name") if 0 <= node < len(nodes) else None
    return name if isinstance(name, str) and name else f"node {node}"


def _rigs(doc: GltfDocument) -> dict[int, Rig]:
    """The rig of each node that is a joint of a skin: the first skin listing it, and how
    many of that skin's joints are its ancestors. Skins and children that are not what the
    spec says (not lists, indices out of range, a cycle) are not followed: a rig is an
    extra, never a reason to refuse a file."""
    nodes = doc.json.get("nodes")
    skins = doc.json.get("skins")
    if not isinstance(nodes, list) or not isinstance(skins, list):
        return {}
    count = len(nodes)
    parent: dict[int, int] = {}
    for index, node in enumerate(nodes):
        children = node.get("children") if isinstance(node, dict) else None
        for child in children if isinstance(children, list) else ():
            if _is_index(child, count) and child not in parent:
                parent[child] = index
    rigs: dict[int, Rig] = {}
    for s, skin in enumerate(skins):
        joints = skin.get("joints") if isinstance(skin, dict) else None
        members = {j for j in joints if _is_index(j, count)} if isinstance(joints, list) else set()
        above: dict[int, int] = {}  # per node walked: how many members are its ancestors
        for joint in sorted(members - rigs.keys()):
            # walk up to a node already counted, the root, or (a hostile file) a cycle, then
            # count down the walk: each node is walked once a skin, so the cost is linear
            walk: list[int] = []
            on_walk: set[int] = set()
            node: int | None = joint
            while node is not None and node not in above and node not in on_walk:
                walk.append(node)
                on_walk.add(node)
                node = parent.get(node)
            depth = above[node] + (node in members) if node is not None and node in above else 0
            for walked in reversed(walk):
                above[walked] = depth
                depth += walked in members
            rigs[joint] = Rig(s, above[joint])
    return rigs


def _is_index(value: Any, count: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < count


def _read_channel(
    doc: GltfDocument, a: int, c: int, samplers: list[dict[str, Any]], rigs: dict[int, Rig]
) -> Track:
    anim = doc.json["animations"][a]
    channel = anim["channels"][c]
    where = f"animations[{a}].channels[{c}]"
    s = channel.get("sampler")
    if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < len(samplers):
        raise doc.error(f"sampler {show(s)} does not exist", where)
    target = channel.get("target")
    if not isinstance(target, dict):
        raise doc.error(f"target must be an object, not {kind(target)}", where)
    node, path = target.get("node"), target.get("path", "")
    if node is not None:
        doc.index(node, "target node", where, len(doc.json.get("nodes", [])))
    if not isinstance(path, str):
        raise doc.error(f"target.path must be a string, not {kind(path)}", where)
    sampler = samplers[s]
    where = f"animations[{a}].samplers[{s}]"
    name = sampler.get("interpolation", "LINEAR")
    interpolation = INTERPOLATIONS.get(name) if isinstance(name, str) else None
    if interpolation is None:
        raise doc.error(f"unknown interpolation {show(name)}", where)
    for key in ("input", "output"):
        if key not in sampler:
            raise doc.error(f"sampler has no {key} accessor", where)
        doc.index(sampler[key], f"{key} accessor", where, len(doc.json.get("accessors", [])))
    times = read_accessor(doc, sampler["input"])
    if times.shape[1] != 1:
        raise doc.error(f"input accessor {sampler['input']} is not SCALAR", where)
    # float32 keys stay the file's numbers (the track makes them float64 if it is asked to,
    # :class:`retime.track.Track`); anything else (normalised integers) is made float64 now.
    times = _float(times[:, 0])
    out = _float(read_accessor(doc, sampler["output"]))
    output = doc.json["accessors"][sampler["output"]]
    # normalized integers: what the file spends a value component on (reduce's byte counts)
    value_bytes = (
        COMPONENT_DTYPES[output["componentType"]].itemsize
        if output.get("normalized") is True
        else 4
    )
    n = times.shape[0]
    if n > doc.limits.max_samples:
        raise doc.error(
            f"{n} keys are more than {opt('max_samples')} {doc.limits.max_samples}", where
        )
    per_key = 3 if interpolation == CUBIC else 1
    # Weights hold one scalar per morph target and key (any multiple of the keys); every
    # other path one vector per key, so its count must match exactly.
    if (
        n == 0
        or out.shape[0] % (n * per_key)
        or (path != "weights" and out.shape[0] != n * per_key)
    ):
        raise doc.error(
            f"output accessor {sampler['output']} has {out.shape[0]} elements, which does not "
            f"match {n} {sampler.get('interpolation', 'LINEAR')} keys of input accessor "
            f"{sampler['input']}" + (" (CUBICSPLINE needs 3 per key)" if per_key == 3 else ""),
            where,
        )
    if interpolation == CUBIC and n < 2:
        raise doc.error("a CUBICSPLINE sampler needs at least 2 keys", where)
    width = out.shape[0] * out.shape[1] // (n * per_key)
    keyed = out.reshape(n, per_key, width)
    values = keyed[:, 1] if interpolation == CUBIC else keyed[:, 0]
    # The keys themselves (finite, increasing) are checked by _check_keys, many at once.
    return Track(
        target=_node_name(doc, node),
        path=path,
        times=times,
        values=np.ascontiguousarray(values),
        interpolation=interpolation,
        in_slopes=_slopes(keyed[:, 0]) if interpolation == CUBIC else None,
        out_slopes=_slopes(keyed[:, 2]) if interpolation == CUBIC else None,
        source=ChannelSource(a, c, s, sampler["input"], sampler["output"], node),
        label=anim["name"]
        if isinstance(anim.get("name"), str) and anim["name"]
        else f"animation {a}",
        stored_as="float32",  # what the writer stores slopes in (spec: float outputs)
        slopes_written_as="float32",  # whatever the options: glTF has none
        value_bytes=value_bytes,
        owner=(a, node),
        rig=None if node is None else rigs.get(node),
    )


def _float(array: np.ndarray) -> np.ndarray:
    """Keys as a track holds them: float32 as they are (a view of the file), else float64."""
    return array if array.dtype == np.float32 else array.astype(np.float64)


def _slopes(array: np.ndarray) -> np.ndarray:
    """Authored slopes as a track holds them: float64, contiguous."""
    return np.ascontiguousarray(array, dtype=np.float64)


def read(path: Path, limits: Limits | None = None) -> Asset:
    """Every animation channel of ``path`` as a :class:`Track`, in file order."""
    limits = limits or Limits()
    doc = read_document(path, limits)
    objects(path, doc.json, "nodes")  # target nodes are looked up by index
    check_layout(doc)
    tracks: list[Track] = []
    rigs = _rigs(doc)
    try:
        for a, anim in enumerate(objects(path, doc.json, "animations")):
            channels = objects(path, anim, "channels", f"animations[{a}]")
            # Checked once per animation, not per channel (that was quadratic in channels).
            samplers = objects(path, anim, "samplers", f"animations[{a}]") if channels else []
            for c, _ in enumerate(channels):
                try:
                    tracks.append(_read_channel(doc, a, c, samplers, rigs))
                except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
                    # JSON of an unexpected shape (a string where an object belongs, ...).
                    raise doc.error(
                        f"malformed animation data ({type(exc).__name__}: {exc})",
                        f"animations[{a}].channels[{c}]",
                    ) from None
    except Exception:
        _check_keys(doc, tracks)  # bad keys of an earlier channel are the first error
        raise
    _check_keys(doc, tracks)
    asset = Asset(path, tracks, doc, limits)
    asset.hierarchy = functools.cache(lambda: hierarchy(doc))
    return asset


def hierarchy(doc: GltfDocument) -> Hierarchy | None:
    """The node tree of ``doc`` (parents from ``children``; rest TRS, or the ``matrix`` of a
    node that has one), or ``None`` if its nodes do not make one (a node with two parents,
    TRS that are not numbers): then nothing measures in object space."""
    nodes = doc.json.get("nodes", [])
    n = len(nodes) if isinstance(nodes, list) else 0
    if n == 0:
        return None
    try:
        parents = np.full(n, -1, dtype=np.intp)
        translation = np.zeros((n, 3))
        rotation = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        scale = np.ones((n, 3))
        fixed = {}
        for i, node in enumerate(nodes):
            for child in node.get("children", ()):
                if not 0 <= child < n or child == i or parents[child] >= 0:
                    return None
                parents[child] = i
            if "matrix" in node:
                # glTF matrices are column-major
                fixed[i] = np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
            translation[i] = node.get("translation", translation[i])
            rotation[i] = node.get("rotation", rotation[i])
            scale[i] = node.get("scale", scale[i])
    except (AttributeError, IndexError, KeyError, TypeError, ValueError):
        return None
    if not (np.isfinite(translation).all() and np.isfinite(scale).all()):
        return None
    if not (np.isfinite(rotation).all() and (np.linalg.norm(rotation, axis=1) > 0).all()):
        return None
    return Hierarchy(parents, translation, rotation, scale, tuple(range(n)), fixed)


#: Keys of same-shaped tracks whose times and values are checked together.
_CHECK_KEYS = 65_536


def _check_keys(doc: GltfDocument, tracks: list[Track]) -> None:
    """Refuse the first track whose keys cannot be a track (:func:`key_problem`: a time or
    value not finite, times not increasing), in reading order.

    Tracks of one shape are checked a block at a time in a few numpy passes (one check per
    track was a sixth of reading 40,000 short channels); the test is the one
    :func:`key_problem` passes good keys with, and :func:`key_problem` words the error.
    """
    groups: dict[tuple[int, ...], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        groups[track.key_values.shape].append(i)
    bad: list[int] = []
    for (n, *_), members in groups.items():
        if n >= _CHECK_KEYS // 16 or len(members) == 1:  # few long tracks: one by one
            # The file's float32 numbers: a float32 difference has the sign of the exact
            # one, so they pass exactly when their float64 copies would.
            bad += [i for i in members if key_problem(tracks[i].key_times, tracks[i].key_values)]
            continue
        rows = max(1, _CHECK_KEYS // n)
        for start in range(0, len(members), rows):
            block = members[start : start + rows]
            times = np.stack([tracks[i].key_times for i in block])
            values = np.stack([tracks[i].key_values for i in block]).reshape(len(block), -1)
            good = (
                np.isfinite(times[:, 0])
                & np.isfinite(times[:, -1])
                & (np.diff(times, axis=1) > 0).all(axis=1)
                & np.isfinite(values).all(axis=1)
            )
            bad += [block[row] for row in np.flatnonzero(~good).tolist()]
    if bad:
        track = tracks[min(bad)]
        src: ChannelSource = track.source
        where = f"animations[{src.animation}].samplers[{src.sampler}]"
        raise doc.error(key_problem(track.times, track.values) or "keys not finite", where)
