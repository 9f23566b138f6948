"""Bytes, keys and errors of an animation against its input, with the anchor evaluator.

Errors are measured on joint world matrices: the input's (evaluated by
:mod:`gltf_eval`) against a tool's, which come from the tool's glTF output (same evaluator)
or from a dump of ozz-animation's own sampling (:func:`read_ozz_dump`). Joints are matched
by node name. The input's mesh, skin weights and inverse bind matrices skin both, so a tool
that also re-encodes the mesh (gltfpack quantises positions) is judged on its animation only.

Measures, per animation, at every input key time ("keys") and at the midpoint of every pair of
consecutive key times ("mids"):

* skinned-vertex error: ``|v_in - v_out|`` of every vertex of every skinned primitive;
* joint error: distance between the world positions of each skin joint (of each animated
  node in a file without a skin);
* shell error at distance ``d``: for each joint, the six points at ``d`` along the +-x, +-y,
  +-z axes of the joint's input world frame (normalised, so ``d`` is a true distance in
  scene units); the input puts them there, the output carries the same joint-local points
  with its own matrix. This is the "virtual vertex" of ozz-animation's optimiser
  (a point at a distance from the joint) and ACL's shell metric.

All distances are in the scene's units: glTF's unit is the metre.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gltf_eval as ge
import numpy as np

SHELLS = (0.03, 0.10)


def animation_bytes(doc: ge.Document) -> int:
    """Bytes of every accessor an animation sampler reads (input, output), each counted once.

    Tightly packed element size times count: the data a player must hold, not the buffer
    view's padding or stride.
    """
    seen: set[int] = set()
    for anim in doc.gltf.animations or []:
        for s in anim.samplers:
            seen.update((s.input, s.output))
    return sum(ge.element_size(doc.gltf, a) * doc.gltf.accessors[a].count for a in seen)


def key_count(doc: ge.Document) -> int:
    """Keys summed over channels (a shared input counts once per channel that uses it)."""
    total = 0
    for anim in doc.gltf.animations or []:
        for ch in anim.channels:
            total += doc.gltf.accessors[anim.samplers[ch.sampler].input].count
    return total


def sample_times(anim: ge.Animation) -> tuple[np.ndarray, np.ndarray]:
    """(key times, midpoints between consecutive key times) of an input animation."""
    keys = anim.key_times()
    return keys, 0.5 * (keys[:-1] + keys[1:])


def gltf_joint_worlds(
    doc: ge.Document, anim_index: int | None, t: np.ndarray
) -> dict[str, np.ndarray]:
    """World matrices ``(T, 4, 4)`` of every named node, keyed by name."""
    anims = ge.animations(doc)
    anim = anims[anim_index] if anim_index is not None and anim_index < len(anims) else None
    world = ge.world_matrices(doc, ge.local_matrices(doc, anim, t))
    out: dict[str, np.ndarray] = {}
    for i, node in enumerate(doc.gltf.nodes):
        if node.name and node.name not in out:
            out[node.name] = world[i]
    return out


def match_animation(doc: ge.Document, name: str, index: int) -> int | None:
    """Index of the animation named ``name`` in ``doc``, else ``index`` if it exists."""
    anims = doc.gltf.animations or []
    for i, a in enumerate(anims):
        if a.name == name:
            return i
    return index if index < len(anims) else None


@dataclass
class OzzDump:
    """Joint model-space matrices sampled by ozz-animation, per joint name: ``(T, 4, 4)``."""

    times: np.ndarray
    joints: dict[str, np.ndarray]
    bytes: int | None
    keys: int | None


def read_ozz_dump(path: str | Path) -> OzzDump:
    """Read a dump written by the ozz sampling program described in ANCHORS.md.

    Format: ``#`` header lines ``# joint INDEX NAME``, ``# bytes N`` (ozz's in-memory
    animation size) and ``# keys K`` (translation, rotation and scale keys ozz stores), then one
    row per (time, joint): ``t joint m00 m01 ... m33`` (row-major).
    """
    names: dict[int, str] = {}
    size = keys = None
    rows = []
    for line in Path(path).read_text().splitlines():
        if line.startswith("# joint "):
            _, _, idx, name = line.split(" ", 3)
            names[int(idx)] = name
        elif line.startswith("# bytes "):
            size = int(line.split()[2])
        elif line.startswith("# keys "):
            keys = int(line.split()[2])
        elif line and not line.startswith("#"):
            rows.append([float(x) for x in line.split()])
    data = np.array(rows)
    times = np.unique(data[:, 0])
    joints = {}
    for idx, name in names.items():
        sel = data[data[:, 1] == idx]
        joints[name] = sel[:, 2:].reshape(-1, 4, 4)
    if any(len(m) != len(times) for m in joints.values()):
        raise ValueError(f"{path}: not every joint has a row at every time")
    return OzzDump(times, joints, size, keys)


def _percentile99(x: np.ndarray) -> float:
    return float(np.percentile(x, 99)) if x.size else 0.0


def errors(
    src: ge.Document,
    in_worlds: dict[str, np.ndarray],
    out_worlds: dict[str, np.ndarray],
    *,
    parent_fix: bool = False,
) -> dict[str, np.ndarray]:
    """Error samples of one animation: arrays for skinned, joint and shell errors.

    ``in_worlds`` and ``out_worlds`` map node names to world matrices ``(T, 4, 4)`` at the
    same times: the reference (the input, or a file of the curves the input was sampled
    from) and the tool's. ``src`` gives the mesh, skin and hierarchy.
    ``parent_fix``: the output matrices are relative to the skeleton's roots (ozz's model
    space); premultiply each root by the input's world matrix of its parent at rest.
    """
    g = src.gltf
    anims = ge.animations(src)
    rest_world = ge.world_matrices(src, ge.local_matrices(src, None, np.zeros(1)))
    meshes = ge.skinned_meshes(src)
    # Without a skin, the "joints" are the animated nodes (a camera, a cube).
    joints = sorted({j for m in meshes for j in m.joints}) or sorted(
        {c.node for a in anims for c in a.channels}
    )
    in_world: dict[int, np.ndarray] = {}
    out_by_node: dict[int, np.ndarray] = {}
    for j in joints:
        name = g.nodes[j].name
        for worlds, what in ((in_worlds, "reference"), (out_worlds, "output")):
            if name not in worlds:
                raise ValueError(f"{what} has no node named {name!r} (joint {j})")
        in_world[j] = in_worlds[name]
        m = out_worlds[name]
        if parent_fix:
            # ozz's model space is that of its skeleton's root r (the topmost ancestor of j
            # that is one of its joints): add the rest transform of r's parent.
            r = j
            while src.parents[r] >= 0 and g.nodes[src.parents[r]].name in out_worlds:
                r = src.parents[r]
            if src.parents[r] >= 0:
                m = rest_world[src.parents[r], 0] @ m
        out_by_node[j] = m
    skinned = []
    for mesh in meshes:
        w_in = np.stack([in_world[j] for j in mesh.joints])
        w_out = np.stack([out_by_node[j] for j in mesh.joints])
        diff = ge.skin_vertices(mesh, w_in) - ge.skin_vertices(mesh, w_out)
        skinned.append(np.linalg.norm(diff, axis=-1).ravel())
    w_in = np.stack([in_world[j] for j in joints])  # (J, T, 4, 4)
    w_out = np.stack([out_by_node[j] for j in joints])
    result = {
        "skinned": np.concatenate(skinned) if skinned else np.zeros(0),
        "joint": np.linalg.norm(w_in[..., :3, 3] - w_out[..., :3, 3], axis=-1).ravel(),
    }
    inv_in = np.linalg.inv(w_in)
    for d in SHELLS:
        errs = []
        for axis in range(3):
            direction = w_in[..., :3, axis]
            direction = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
            for sign in (1.0, -1.0):
                p_in = w_in[..., :3, 3] + sign * d * direction
                local = np.einsum("jtab,jtb->jta", inv_in[..., :3, :3], p_in) + inv_in[..., :3, 3]
                p_out = np.einsum("jtab,jtb->jta", w_out[..., :3, :3], local) + w_out[..., :3, 3]
                errs.append(np.linalg.norm(p_out - p_in, axis=-1))
        result[f"shell_{round(d * 100)}cm"] = np.max(np.stack(errs), axis=0).ravel()
    return result


def summarise(samples: dict[str, list[np.ndarray]]) -> dict[str, float]:
    """Worst and 99th percentile of each error kind, over every sample given."""
    out: dict[str, float] = {}
    for kind, parts in samples.items():
        x = np.concatenate(parts) if parts else np.zeros(0)
        out[f"{kind}_max"] = float(x.max()) if x.size else 0.0
        out[f"{kind}_p99"] = _percentile99(x)
    return out


def measure_gltf(
    src_path: str | Path, out_path: str | Path, reference: str | Path | None = None
) -> dict[str, object]:
    """Bytes, keys and errors (at key times and at midpoints) of a tool's glTF output.

    Errors are against ``src`` itself, or against ``reference`` (matched by animation and
    node name) evaluated at ``src``'s times.
    """
    src = ge.Document(src_path)
    out = ge.Document(out_path)
    ref = ge.Document(reference) if reference else src
    at_keys: dict[str, list[np.ndarray]] = {}
    at_mids: dict[str, list[np.ndarray]] = {}
    for i, anim in enumerate(ge.animations(src)):
        j = match_animation(out, anim.name, i)
        keys, mids = sample_times(anim)
        for t, acc in ((keys, at_keys), (mids, at_mids)):
            if not len(t):
                continue
            ref_worlds = gltf_joint_worlds(ref, match_animation(ref, anim.name, i), t)
            worlds = gltf_joint_worlds(out, j, t)
            for kind, x in errors(src, ref_worlds, worlds).items():
                acc.setdefault(kind, []).append(x)
    return {
        "bytes": animation_bytes(out),
        "keys": key_count(out),
        "at_keys": summarise(at_keys),
        "at_mids": summarise(at_mids),
    }


def measure_ozz(src_path: str | Path, dumps: list[tuple[str, Path, Path]]) -> dict[str, object]:
    """As :func:`measure_gltf` for ozz: ``dumps`` is ``(animation name, keys dump, mids dump)``.

    Bytes are the sum of the sizes of ozz's animation files (``.ozz`` beside each keys dump,
    same stem: ``animI.keys.dump`` -> ``animI.ozz``), as they are stored and shipped;
    ``bytes_in_memory`` sums ozz's ``Animation::size()`` reported in the dumps.
    """
    src = ge.Document(src_path)
    anims = ge.animations(src)
    at_keys: dict[str, list[np.ndarray]] = {}
    at_mids: dict[str, list[np.ndarray]] = {}
    total = 0
    in_memory = 0
    keys_total = 0
    for name, keys_dump, mids_dump in dumps:
        i = next(k for k, a in enumerate(anims) if a.name == name)
        keys, mids = sample_times(anims[i])
        for t, path, acc in ((keys, keys_dump, at_keys), (mids, mids_dump, at_mids)):
            if not len(t):
                continue
            dump = read_ozz_dump(path)
            if len(dump.times) != len(t) or not np.allclose(dump.times, t, atol=1e-6):
                raise ValueError(f"{path}: its times are not the input's")
            ref_worlds = gltf_joint_worlds(src, i, t)
            for kind, x in errors(src, ref_worlds, dump.joints, parent_fix=True).items():
                acc.setdefault(kind, []).append(x)
        head = read_ozz_dump(keys_dump)
        in_memory += head.bytes or 0
        keys_total += head.keys or 0
        total += keys_dump.with_name(keys_dump.name.split(".")[0] + ".ozz").stat().st_size
    return {
        "bytes": total,
        "bytes_in_memory": in_memory,
        "keys": keys_total,
        "at_keys": summarise(at_keys),
        "at_mids": summarise(at_mids),
    }
