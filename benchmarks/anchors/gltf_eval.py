"""An independent glTF 2.0 animation evaluator: accessors, samplers, node hierarchy, skinning.

Written for the anchor benchmarks so that retime's output is judged by code that shares
nothing with retime: it imports no ``retime`` module. pygltflib only parses the JSON and the
GLB container; every accessor is decoded here with numpy.

What it implements, from the glTF 2.0 specification:

* accessors (section 3.6.2 and 3.11): component types, ``normalized`` integers
  (``f = max(c / (2^(b-1) - 1), -1)`` for signed, ``c / (2^b - 1)`` for unsigned),
  ``byteStride``, accessors without a buffer view (zeros), sparse substitution;
* samplers (Appendix C): STEP holds the previous key; LINEAR interpolates component-wise,
  rotations with slerp along the shorter arc; CUBICSPLINE evaluates the Hermite basis
  ``p(t) = (2s^3-3s^2+1) v_k + td (s^3-2s^2+s) b_k + (-2s^3+3s^2) v_{k+1} + td (s^3-s^2) a_{k+1}``
  with ``td = t_{k+1} - t_k``, ``s = (t - t_k) / td``, outputs laid out per key as
  (in-tangent ``a``, value ``v``, out-tangent ``b``); rotations are normalised afterwards.
  Times outside the input range clamp to the first or last key;
* node transforms (section 3.5.3): ``matrix``, or ``T * R * S`` from the (animated) TRS;
  world matrices compose parent to child;
* linear blend skinning (section 3.7.3): ``v' = sum_i w_i * W(joint_i) * IBM_i * v``; the
  transform of the skinned mesh's own node is ignored, as the specification says.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pygltflib

_COMPONENT = {
    5120: (np.int8, 8, True),
    5121: (np.uint8, 8, False),
    5122: (np.int16, 16, True),
    5123: (np.uint16, 16, False),
    5125: (np.uint32, 32, False),
    5126: (np.float32, 32, False),
}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _buffer_bytes(doc: pygltflib.GLTF2, index: int, base: Path) -> bytes:
    buf = doc.buffers[index]
    if buf.uri is None:
        blob = doc.binary_blob()
        if blob is None:
            raise ValueError(f"buffer {index} has no uri and the file has no BIN chunk")
        return blob
    if buf.uri.startswith("data:"):
        return base64.b64decode(buf.uri.split(",", 1)[1])
    return (base / buf.uri).read_bytes()


def element_size(doc: pygltflib.GLTF2, accessor: int) -> int:
    """Bytes of one element of an accessor, tightly packed (no stride, no matrix padding)."""
    acc = doc.accessors[accessor]
    return _WIDTH[acc.type] * np.dtype(_COMPONENT[acc.componentType][0]).itemsize


class Document:
    """A parsed glTF file with decoded accessors (cached)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.gltf = pygltflib.GLTF2().load(str(self.path))
        self._buffers: dict[int, bytes] = {}
        self._accessors: dict[int, np.ndarray] = {}
        self.parents = [-1] * len(self.gltf.nodes)
        for i, node in enumerate(self.gltf.nodes):
            for c in node.children or []:
                self.parents[c] = i

    def _buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            self._buffers[index] = _buffer_bytes(self.gltf, index, self.path.parent)
        return self._buffers[index]

    def _view_elements(
        self, view_index: int, offset: int, count: int, dtype: np.dtype, width: int
    ) -> np.ndarray:
        view = self.gltf.bufferViews[view_index]
        data = self._buffer(view.buffer)
        start = (view.byteOffset or 0) + offset
        item = np.dtype(dtype).itemsize * width
        stride = view.byteStride or item
        raw = np.frombuffer(
            data, dtype=np.uint8, count=max(0, (count - 1) * stride + item), offset=start
        )
        if count == 0:
            return np.zeros((0, width), dtype=dtype)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)

    def accessor(self, index: int) -> np.ndarray:
        """Accessor ``index`` as float64 ``(count, width)``, normalised ints decoded to floats."""
        if index in self._accessors:
            return self._accessors[index]
        acc = self.gltf.accessors[index]
        dtype, bits, signed = _COMPONENT[acc.componentType]
        width = _WIDTH[acc.type]
        if acc.bufferView is None:
            raw = np.zeros((acc.count, width), dtype=dtype)
        else:
            raw = self._view_elements(acc.bufferView, acc.byteOffset or 0, acc.count, dtype, width)
        raw = raw.copy()
        if acc.sparse is not None and acc.sparse.count:
            sp = acc.sparse
            idt = _COMPONENT[sp.indices.componentType][0]
            idx = self._view_elements(
                sp.indices.bufferView, sp.indices.byteOffset or 0, sp.count, idt, 1
            )[:, 0]
            vals = self._view_elements(
                sp.values.bufferView, sp.values.byteOffset or 0, sp.count, dtype, width
            )
            raw[idx.astype(np.int64)] = vals
        out = raw.astype(np.float64)
        if acc.normalized and dtype != np.float32:
            scale = 2 ** (bits - 1) - 1 if signed else 2**bits - 1
            out = np.maximum(out / scale, -1.0)
        self._accessors[index] = out
        return out


@dataclass
class Channel:
    """One animation channel with its sampler's decoded data."""

    node: int
    path: str
    interpolation: str
    times: np.ndarray  # (n,)
    values: np.ndarray  # (n, w) or (3n, w) for CUBICSPLINE
    input_accessor: int
    output_accessor: int


@dataclass
class Animation:
    name: str
    channels: list[Channel] = field(default_factory=list)

    def key_times(self) -> np.ndarray:
        """Sorted union of the input times of every channel."""
        if not self.channels:
            return np.zeros(0)
        return np.unique(np.concatenate([c.times for c in self.channels]))


def animations(doc: Document) -> list[Animation]:
    """Every animation of ``doc`` with its channels decoded (channels without a node skipped)."""
    result = []
    for i, anim in enumerate(doc.gltf.animations or []):
        a = Animation(anim.name or f"animation_{i}")
        for ch in anim.channels:
            if ch.target.node is None or ch.target.path not in (
                "translation",
                "rotation",
                "scale",
            ):
                continue
            s = anim.samplers[ch.sampler]
            a.channels.append(
                Channel(
                    node=ch.target.node,
                    path=ch.target.path,
                    interpolation=s.interpolation or "LINEAR",
                    times=doc.accessor(s.input)[:, 0],
                    values=doc.accessor(s.output),
                    input_accessor=s.input,
                    output_accessor=s.output,
                )
            )
        result.append(a)
    return result


def _slerp(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Shorter-arc slerp of unit quaternions (rows), per row parameter ``s`` in [0, 1]."""
    d = np.sum(a * b, axis=-1)
    sign = np.where(d < 0, -1.0, 1.0)
    d = np.abs(d)
    b = b * sign[:, None]
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin_t = np.sin(theta)
    small = sin_t < 1e-9
    safe = np.where(small, 1.0, sin_t)
    wa = np.where(small, 1.0 - s, np.sin((1.0 - s) * theta) / safe)
    wb = np.where(small, s, np.sin(s * theta) / safe)
    q = wa[:, None] * a + wb[:, None] * b
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def sample(channel: Channel, t: np.ndarray) -> np.ndarray:
    """Channel values at times ``t`` (seconds), shape ``(len(t), width)``, per Appendix C."""
    t = np.asarray(t, dtype=np.float64)
    times = channel.times
    n = len(times)
    cubic = channel.interpolation == "CUBICSPLINE"
    vals = channel.values[1::3] if cubic else channel.values
    if n == 1:
        return np.repeat(vals[:1], len(t), axis=0)
    tc = np.clip(t, times[0], times[-1])
    # k: the last key with times[k] <= t, kept below n-1 so that k+1 exists.
    k = np.clip(np.searchsorted(times, tc, side="right") - 1, 0, n - 2)
    t0, t1 = times[k], times[k + 1]
    td = t1 - t0
    s = np.where(td > 0, (tc - t0) / np.where(td > 0, td, 1.0), 0.0)
    if channel.interpolation == "STEP":
        at_end = tc >= times[-1]
        return np.where(at_end[:, None], vals[-1], vals[k])
    if not cubic:
        if channel.path == "rotation":
            return _slerp(vals[k], vals[k + 1], s)
        return vals[k] + s[:, None] * (vals[k + 1] - vals[k])
    a_next = channel.values[0::3][k + 1]
    b_k = channel.values[2::3][k]
    s2, s3 = s * s, s * s * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = (s3 - 2 * s2 + s) * td
    h01 = -2 * s3 + 3 * s2
    h11 = (s3 - s2) * td
    p = (
        h00[:, None] * vals[k]
        + h10[:, None] * b_k
        + h01[:, None] * vals[k + 1]
        + h11[:, None] * a_next
    )
    if channel.path == "rotation":
        p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    return p


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(m, 3, 3)`` of quaternions ``(m, 4)`` in glTF order (x, y, z, w)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    m = np.empty((len(q), 3, 3))
    m[:, 0, 0] = 1 - 2 * (y * y + z * z)
    m[:, 0, 1] = 2 * (x * y - z * w)
    m[:, 0, 2] = 2 * (x * z + y * w)
    m[:, 1, 0] = 2 * (x * y + z * w)
    m[:, 1, 1] = 1 - 2 * (x * x + z * z)
    m[:, 1, 2] = 2 * (y * z - x * w)
    m[:, 2, 0] = 2 * (x * z - y * w)
    m[:, 2, 1] = 2 * (y * z + x * w)
    m[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def trs_matrix(t: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``T * R * S`` as ``(m, 4, 4)`` from translations, quaternions and scales (rows)."""
    m = np.zeros((len(t), 4, 4))
    m[:, :3, :3] = quat_to_matrix(r) * s[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


def rest_trs(node: pygltflib.Node) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The node's static TRS, or None when it is given as a ``matrix``."""
    if node.matrix is not None and not np.allclose(node.matrix, np.eye(4).ravel()):
        return None
    t = np.array(node.translation if node.translation is not None else [0.0, 0.0, 0.0], float)
    r = np.array(node.rotation if node.rotation is not None else [0.0, 0.0, 0.0, 1.0], float)
    s = np.array(node.scale if node.scale is not None else [1.0, 1.0, 1.0], float)
    return t, r, s


def local_matrices(doc: Document, anim: Animation | None, t: np.ndarray) -> np.ndarray:
    """Local matrices ``(nodes, len(t), 4, 4)`` of every node at times ``t`` under ``anim``."""
    t = np.asarray(t, dtype=np.float64)
    animated: dict[tuple[int, str], Channel] = {}
    for ch in anim.channels if anim else []:
        animated[(ch.node, ch.path)] = ch
    out = np.empty((len(doc.gltf.nodes), len(t), 4, 4))
    for i, node in enumerate(doc.gltf.nodes):
        trs = rest_trs(node)
        if trs is None:
            # glTF matrix is column-major; a node with a matrix must not be animated.
            out[i] = np.asarray(node.matrix, float).reshape(4, 4).T
            continue
        parts = []
        for path, rest in zip(("translation", "rotation", "scale"), trs, strict=True):
            ch = animated.get((i, path))
            parts.append(sample(ch, t) if ch is not None else np.repeat(rest[None], len(t), 0))
        out[i] = trs_matrix(*parts)
    return out


def world_matrices(doc: Document, local: np.ndarray) -> np.ndarray:
    """World matrices from local ones, composing each node with its ancestors."""
    world = np.empty_like(local)
    done = [False] * len(local)

    def visit(i: int) -> None:
        if done[i]:
            return
        p = doc.parents[i]
        if p < 0:
            world[i] = local[i]
        else:
            visit(p)
            world[i] = world[p] @ local[i]
        done[i] = True

    for i in range(len(local)):
        visit(i)
    return world


@dataclass
class SkinnedMesh:
    """The static data of one skinned primitive: rest positions, influences, bind matrices."""

    joints: list[int]  # node indices of the skin's joints
    inverse_bind: np.ndarray  # (J, 4, 4)
    positions: np.ndarray  # (V, 3)
    influence_joints: np.ndarray  # (V, K) indices into ``joints``
    influence_weights: np.ndarray  # (V, K), rows normalised to sum 1


def skinned_meshes(doc: Document) -> list[SkinnedMesh]:
    """Every primitive of every mesh instanced by a node with a skin."""
    result = []
    g = doc.gltf
    for node in g.nodes:
        if node.skin is None or node.mesh is None:
            continue
        skin = g.skins[node.skin]
        n_j = len(skin.joints)
        if skin.inverseBindMatrices is None:
            ibm = np.repeat(np.eye(4)[None], n_j, 0)
        else:
            ibm = doc.accessor(skin.inverseBindMatrices).reshape(n_j, 4, 4).transpose(0, 2, 1)
        for prim in g.meshes[node.mesh].primitives:
            attrs = prim.attributes
            pos = doc.accessor(attrs.POSITION)
            js, ws = [], []
            for k in range(4):
                j_acc = getattr(attrs, f"JOINTS_{k}", None)
                w_acc = getattr(attrs, f"WEIGHTS_{k}", None)
                if j_acc is None or w_acc is None:
                    break
                # JOINTS_n are never normalised: read the raw integers, not decode() floats.
                js.append(doc.accessor(j_acc).astype(np.int64))
                ws.append(doc.accessor(w_acc))
            if not js:
                continue
            jj = np.concatenate(js, axis=1)
            ww = np.concatenate(ws, axis=1)
            total = ww.sum(axis=1, keepdims=True)
            ww = ww / np.where(total > 0, total, 1.0)
            result.append(SkinnedMesh(list(skin.joints), ibm, pos, jj, ww))
    return result


def skin_vertices(mesh: SkinnedMesh, joint_world: np.ndarray) -> np.ndarray:
    """Skinned positions ``(T, V, 3)`` given the joints' world matrices ``(J, T, 4, 4)``."""
    skin_m = joint_world @ mesh.inverse_bind[:, None]  # (J, T, 4, 4)
    p = np.concatenate([mesh.positions, np.ones((len(mesh.positions), 1))], axis=1)  # (V, 4)
    out = np.zeros((joint_world.shape[1], len(p), 3))
    for k in range(mesh.influence_joints.shape[1]):
        m = skin_m[mesh.influence_joints[:, k]]  # (V, T, 4, 4)
        w = mesh.influence_weights[:, k]
        moved = np.einsum("vtij,vj->tvi", m[..., :3, :], p)
        out += w[None, :, None] * moved
    return out
