"""An error budget in object space: one world-space tolerance shared down a node hierarchy.

A per-channel tolerance lets errors add up along a joint chain: a rotation error ``θ`` at a
joint moves every point of its subtree at distance ``r`` from it by up to
``2 sin(θ/2) r <= θ r``, and a translation error ``t`` moves the whole subtree by ``t``
(times the parent's world scale). A point attached to joint ``k`` therefore moves by at most
the sum, over ``k`` and its ancestors ``j``, of ``t_j + θ_j r_j + σ_j r_j / s_j`` (first
order in the errors; ``σ`` a scale error, ``s`` the joint's smallest scale factor).

:func:`budget` splits a world budget ``τ`` so that this sum is at most ``τ`` along every
root-to-leaf path, for every point within ``shell`` of a joint, and for every joint below:

* the lever arm of joint ``j`` is ``r_j = shell +`` the farthest any descendant joint comes
  from it (world space, over the animation's key times): the points it carries are its
  descendants and the points around them (a mesh skinned to them);
* every animated joint on a path gets an equal share ``τ / L_j``, ``L_j`` the most animated
  joints on any root-to-leaf path through ``j`` (so that the shares on any path add up to at
  most ``τ``), split equally between its moving channels (a channel that stays put, to a
  millionth, becomes one key off by its rounding only: it takes no share, and no tolerance
  is given for it);
* a share ``e`` is a translation tolerance ``e / S`` (``S`` the parent's largest world scale
  factor, so that it is in the joint's local units), an angle ``e / r_j`` and a scale
  tolerance ``e s_j / r_j``.

So leaf bones may turn further (short levers), roots less (their lever is the whole body).
This is the idea of ozz-animation's hierarchical tolerance ("distance" from each joint)
and of ACL's virtual vertices on a shell around each joint, written here from that
statement, not from either's code.

:func:`object_errors` measures what a result did: the world displacement of each joint and
of the six points at ``shell`` along its world axes, between two sets of local transforms.

Pure numpy; formats provide a :class:`Hierarchy` (glTF: the nodes), operations the tracks.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .._lazy import module
from ..hermite import evaluate
from ..hermite.playback import slerp

np = module("numpy")

#: The channels a local transform is made of, as tracks name them.
CHANNELS = ("translation", "rotation", "scale")


@dataclass(frozen=True, eq=False)
class Hierarchy:
    """A file's node tree, format-neutral: per node its parent (``-1``: a root), its rest
    local transform (translation, rotation as a unit quaternion ``(x, y, z, w)``, scale;
    ``fixed`` holds the local matrix of a node that has one instead, which is never
    animated), and the key its tracks carry as ``Track.owner[1]`` (glTF: the node index)."""

    parents: Any  # (n,) int
    translation: Any  # (n, 3)
    rotation: Any  # (n, 4)
    scale: Any  # (n, 3)
    keys: tuple[Hashable, ...]
    fixed: Mapping[int, Any] = field(default_factory=dict)  # node -> (4, 4)

    @property
    def size(self) -> int:
        return len(self.keys)

    def index(self) -> dict[Hashable, int]:
        """The node of each track owner key."""
        return {k: i for i, k in enumerate(self.keys)}

    def order(self) -> list[int]:
        """Nodes with every parent before its children (a cycle's nodes are left out)."""
        depth = self.depths()
        return sorted((i for i in range(self.size) if depth[i] >= 0), key=lambda i: depth[i])

    def depths(self) -> list[int]:
        """Per node its number of ancestors, ``-1`` for a node on or below a cycle."""
        depth: list[int | None] = [None] * self.size
        for start in range(self.size):
            chain: list[int] = []
            i = start
            while i >= 0 and depth[i] is None and i not in chain:
                chain.append(i)
                i = int(self.parents[i])
            if i < 0:
                base = -1
            else:
                known = depth[i]
                base = known if known is not None and known >= 0 else None  # None: a cycle
            for j in reversed(chain):
                base = None if base is None else base + 1
                depth[j] = -1 if base is None else base
        return [-1 if d is None else d for d in depth]


def matrices(translation: Any, rotation: Any, scale: Any) -> Any:
    """Local matrices ``T R S`` of ``(..., 3)``, ``(..., 4)`` (normalised here) and
    ``(..., 3)``."""
    q = rotation / np.linalg.norm(rotation, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    r = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    m = np.zeros((*translation.shape[:-1], 4, 4))
    m[..., :3, :3] = r * scale[..., None, :]
    m[..., :3, 3] = translation
    m[..., 3, 3] = 1.0
    return m


def worlds(h: Hierarchy, local: Mapping[tuple[int, str], Any], count: int) -> Any:
    """World matrices ``(count, n, 4, 4)`` of every node, each node's channels from
    ``local[(node, channel)]`` (``(count, width)`` values) where given, else its rest."""
    n = h.size
    out = np.tile(np.eye(4), (count, n, 1, 1))
    for i in h.order():
        if i in h.fixed:
            m = np.broadcast_to(np.asarray(h.fixed[i], dtype=np.float64), (count, 4, 4))
        else:
            parts = [
                local.get((i, c), np.broadcast_to(getattr(h, c)[i], (count, width)))
                for c, width in zip(CHANNELS, (3, 4, 3), strict=True)
            ]
            m = matrices(*(np.asarray(p, dtype=np.float64) for p in parts))
        p = int(h.parents[i])
        out[:, i] = m if p < 0 else out[:, p] @ m
    return out


def ancestors(h: Hierarchy, i: int) -> list[int]:
    """The ancestors of node ``i``, its parent first."""
    chain = []
    p = int(h.parents[i])
    while p >= 0 and len(chain) <= h.size:
        chain.append(p)
        p = int(h.parents[p])
    return chain


def lever_arms(h: Hierarchy, world: Any, shell: float) -> Any:
    """Per node ``shell +`` the farthest any descendant's origin comes from its origin
    (world space, over the times of ``world``)."""
    pos = world[:, :, :3, 3]
    reach = np.zeros(h.size)
    for k in range(h.size):
        for j in ancestors(h, k):
            reach[j] = max(reach[j], float(np.linalg.norm(pos[:, k] - pos[:, j], axis=-1).max()))
    return reach + shell


def _still(values: Any) -> bool:
    """Whether sampled channel values stay put (to a millionth of their size)."""
    v = np.asarray(values, dtype=np.float64)
    return bool(np.ptp(v, axis=0).max() <= 1e-6 * max(1.0, float(np.abs(v).max())))


@dataclass(frozen=True)
class Budget:
    """What :func:`budget` gives: per ``(node, channel)`` its tolerance (translation in the
    node's local units, rotation in radians, scale as a factor), and per node its share of
    the world budget and its lever arm."""

    tolerances: dict[tuple[int, str], float]
    share: Any
    lever: Any


def budget(
    h: Hierarchy,
    local: Mapping[tuple[int, str], Any],
    count: int,
    tolerance: float,
    shell: float,
    fitted: set[tuple[int, str]] | None = None,
) -> Budget | None:
    """Split the world budget ``tolerance`` (scene units) between the channels ``fitted``
    (default: all of ``local``) as the module docstring says. ``local`` holds the values of
    every animated channel ``(node, channel)`` at ``count`` common times (the motion the
    lever arms are measured on); the channels not fitted are exact, and take no share.
    ``None`` where the world transforms are not all finite (a hostile file's scales
    overflow along the chain): no world error can be measured there."""
    fitted = set(local) if fitted is None else fitted
    world = worlds(h, local, count)
    if not np.isfinite(world).all():
        return None
    lever = lever_arms(h, world, shell)
    animated = sorted({i for i, _ in fitted})
    flag = np.zeros(h.size, dtype=bool)
    flag[animated] = True
    # the most animated nodes on a root-to-leaf path through each node: those above it, it,
    # and the most below it
    above = np.zeros(h.size, dtype=int)
    below = np.zeros(h.size, dtype=int)
    order = h.order()
    for i in order:
        p = int(h.parents[i])
        above[i] = flag[i] + (above[p] if p >= 0 else 0)
    for i in reversed(order):
        p = int(h.parents[i])
        if p >= 0:
            below[p] = max(below[p], below[i] + flag[i])
    longest = above + below
    share = np.where(flag, tolerance / np.maximum(longest, 1), 0.0)
    tolerances: dict[tuple[int, str], float] = {}
    for i in animated:
        channels = [c for c in CHANNELS if (i, c) in fitted]
        still = [c for c in channels if _still(local[i, c])]
        moving = len(channels) - len(still)
        p = int(h.parents[i])
        parent_scale = (
            1.0 if p < 0 else float(np.linalg.norm(world[:, p, :3, :3], ord=2, axis=(1, 2)).max())
        )
        for c in channels:
            # a channel that does not move becomes one key, off by its rounding only: it
            # takes no share (its tolerance is left to the caller), the moving ones all
            if c in still and moving:
                continue
            e = share[i] / (moving or len(channels))
            if c == "translation":
                tolerances[i, c] = e / parent_scale
            elif c == "rotation":
                tolerances[i, c] = e / lever[i]
            else:
                s = np.abs(np.asarray(local[i, c], dtype=np.float64)).min()
                tolerances[i, c] = e * float(s) / lever[i]
    return Budget(tolerances, share, lever)


def shell_points(world: Any, shell: float) -> Any:
    """Per time and node, its origin and the six points at ``shell`` along its world
    axes (normalised): ``(count, n, 7, 3)``."""
    origin = world[..., :3, 3]
    axes = world[..., :3, :3]
    axes = axes / np.maximum(np.linalg.norm(axes, axis=-2, keepdims=True), 1e-300)
    offsets = np.concatenate([np.zeros((*axes.shape[:-2], 3, 1)), axes, -axes], axis=-1)
    points = origin[..., :, None] + shell * offsets
    return np.moveaxis(points, -1, -2)


def object_errors(
    h: Hierarchy,
    before: Mapping[tuple[int, str], Any],
    after: Mapping[tuple[int, str], Any],
    count: int,
    shell: float,
) -> Any:
    """Per node the worst world displacement of its origin and its shell points (the
    original's world axes carried by the result's joint: the displacement of points fixed
    to it), between the local channels ``before`` and ``after``."""
    w0 = worlds(h, before, count)
    w1 = worlds(h, after, count)
    points = shell_points(w0, shell)  # (count, n, 7, 3)
    # the points in each node's frame before, carried to the world by its frame after
    inv = np.linalg.inv(w0)
    local = np.einsum("tnij,tnpj->tnpi", inv[..., :3, :3], points) + inv[..., None, :3, 3]
    moved = np.einsum("tnij,tnpj->tnpi", w1[..., :3, :3], local) + w1[..., None, :3, 3]
    return np.linalg.norm(moved - points, axis=-1).max(axis=(0, 2))


def sample(
    times: Any,
    values: Any,
    interpolation: str,
    at: Any,
    in_slopes: Any = None,
    out_slopes: Any = None,
    rotation: bool = False,
) -> Any:
    """A track played at the times ``at`` (clamped to its keys): STEP holds, LINEAR
    interpolates (slerp for rotations), CUBICSPLINE is the Hermite curve; rotations are
    normalised."""
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    at = np.clip(np.asarray(at, dtype=np.float64), t[0], t[-1])
    if t.size == 1:
        out = np.broadcast_to(v[0], (at.size, v.shape[1])).copy()
    elif interpolation == "STEP":
        out = v[np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 1)]
    elif interpolation == "CUBICSPLINE":
        out, _ = evaluate(t, v, in_slopes, out_slopes, at)
    else:
        i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 2)
        u = (at - t[i]) / (t[i + 1] - t[i])
        a, b = v[i], v[i + 1]
        out = slerp(a, b, u) if rotation else a + u[:, None] * (b - a)
    if rotation:
        out = out / np.linalg.norm(out, axis=1, keepdims=True)
    return out


def channels_at(
    tracks: Sequence[Any],
    nodes: Mapping[Hashable, int],
    at: Any,
    owners: Sequence[Any] | None = None,
) -> dict[tuple[int, str], Any]:
    """``(node, channel) -> values at the times `at``` of the tracks (objects with
    ``owner``, ``path``, ``times``, ``values``, ``interpolation``, ``in_slopes``,
    ``out_slopes``) whose node is in ``nodes``; ``owners`` in place of theirs (a track
    of new keys carries none)."""
    out = {}
    for k, track in enumerate(tracks):
        owner = track.owner if owners is None else owners[k]
        node = nodes.get(owner[1]) if owner else None
        if node is None or track.path not in CHANNELS:
            continue
        out[node, track.path] = sample(
            track.times,
            track.values,
            track.interpolation,
            at,
            track.in_slopes,
            track.out_slopes,
            rotation=track.path == "rotation",
        )
    return out
