"""What the ``reduce`` tests share: reduced files played back by three.js, compared with
the input's keys, and small inputs built for reduce.

The reference is the input as the independent decoder (``gltf_decode``) reads it: at every
key time of every input channel, the reduced file as three.js plays it (``sample.mjs``,
interpolant mode) must be within the tolerance of that key's value. For a CUBICSPLINE input
the input's own curve, as three.js plays it, is compared between its keys too.
Nothing of retime is imported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from support import gltf_decode as dec
from support import node_tools
from support.gltf_builder import Builder, glb_bytes

#: The default tolerances of ``retime reduce`` (ReduceOptions), restated independently.
TOLERANCE = {"translation": 1e-4, "rotation": 0.05, "scale": 1e-4, "weights": 1e-3}
#: Relative slack for float64 rounding differences between retime's check and three.js.
SLACK = 1e-6


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle in degrees between quaternions ``a`` and ``b`` ``(n, 4)``.

    Both are normalised and ``b`` is put in ``a``'s hemisphere (``q`` and ``-q`` are the same
    rotation); for unit 4-vectors ``atan2(|a-b|, |a+b|)`` is a quarter of the rotation angle.
    """
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    b = np.where((np.einsum("ij,ij->i", a, b) < 0)[:, None], -b, b)
    return np.degrees(
        4 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    )


def deviation(path: str, played: np.ndarray, original: np.ndarray) -> np.ndarray:
    """Per sample: the rotation angle (degrees) or the Euclidean distance."""
    if path == "rotation":
        return rotation_angle_deg(played, original)
    return np.linalg.norm(played - original, axis=1)


@dataclass
class Played:
    """One input channel against the reduced file as three.js plays it."""

    key: tuple[int, int]  # (animation, channel)
    path: str
    keys_before: int
    keys_after: int
    interpolation_after: str
    worst: float  # degrees for rotation, else the property's unit


def _between(times: np.ndarray) -> np.ndarray:
    d = np.diff(times)
    return (times[:-1, None] + d[:, None] * np.array([0.25, 0.5, 0.75])).ravel()


def _by_channel(sample: dict[str, Any]) -> dict[tuple[int, int], dict[str, Any]]:
    return {(c["index"], t["channel"]): t for c in sample["clips"] for t in c["tracks"]}


def play(src: Path, dst: Path, scale: dict[str, float] | None = None) -> list[Played]:
    """Every channel of ``src`` against ``dst`` as three.js plays it, at ``src``'s key times
    (and, for CUBICSPLINE inputs, between them against ``src`` as three.js plays it).

    ``scale`` multiplies the translation deviation (metres per unit of a scene). One
    ``sample.mjs`` run per distinct set of key times.
    """
    chans = dec.channels(dec.load(src))
    groups: dict[bytes, list[tuple[int, int]]] = {}
    for key, ch in chans.items():
        groups.setdefault(ch.times.tobytes(), []).append(key)
    found: list[Played] = []
    for raw, keys in groups.items():
        times = np.frombuffer(raw, np.float32).astype(np.float64)
        cubic = any(chans[k].interpolation == dec.CUBIC for k in keys)
        extra = _between(times) if cubic and times.size > 1 else np.empty(0)
        at = np.concatenate([times, extra])
        after = _by_channel(node_tools.three_sample(dst, at.tolist()))
        before = _by_channel(node_tools.three_sample(src, extra.tolist())) if extra.size else {}
        for key in keys:
            ch = chans[key]
            assert key in after, f"{dst}: channel {key} is not played"
            track = after[key]
            played = np.asarray(track["values"], dtype=np.float64)
            reference = ch.values.astype(np.float64).reshape(times.size, -1)
            if extra.size and ch.interpolation == dec.CUBIC:
                reference = np.concatenate([reference, np.asarray(before[key]["values"])])
            else:
                played = played[: times.size]
            err = deviation(ch.path, played, reference)
            if ch.path == "translation" and scale:
                err = err * scale.get("translation", 1.0)
            found.append(
                Played(
                    key,
                    ch.path,
                    ch.keys,
                    len(track["keyTimes"]),
                    track["interpolation"],
                    float(err.max()),
                )
            )
    return found


def over_tolerance(played: list[Played], tolerance: dict[str, float] | None = None) -> list[Played]:
    """The channels whose worst deviation exceeds its tolerance."""
    tol = {**TOLERANCE, **(tolerance or {})}
    return [p for p in played if not p.worst <= tol[p.path] * (1 + SLACK)]


# ---- inputs built for reduce -------------------------------------------------------------------


def triangle(b: Builder) -> dict[str, Any]:
    """A one-triangle mesh."""
    pos = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.5, 0]], dtype="<f4")
    return {"primitives": [{"attributes": {"POSITION": b.add(pos, "VEC3", bounds=True)}}]}


def write_glb(
    path: Path, tracks: list[tuple[str, str, np.ndarray, np.ndarray]], generator: str
) -> Path:
    """A GLB with one node per track: ``(path, interpolation, times, values)``, LINEAR or
    STEP (values one row per key)."""
    b = Builder()
    mesh = triangle(b)
    samplers, channels = [], []
    for i, (prop, interp, times, values) in enumerate(tracks):
        samplers.append(
            {
                "input": b.times(times),
                "output": b.add(np.asarray(values, "<f4")),
                "interpolation": interp,
            }
        )
        channels.append({"sampler": i, "target": {"node": i, "path": prop}})
    body = {
        "scene": 0,
        "scenes": [{"nodes": list(range(len(tracks)))}],
        "nodes": [{"name": f"N{i}", "mesh": 0} for i in range(len(tracks))],
        "meshes": [mesh],
        "animations": [{"name": "Built", "samplers": samplers, "channels": channels}],
    }
    doc = b.document(body, generator)
    path.write_bytes(glb_bytes(doc, b.binary()))
    return path


def hermite_bake(
    key_times: np.ndarray,
    keys: np.ndarray,
    in_slopes: np.ndarray,
    out_slopes: np.ndarray,
    times: np.ndarray,
) -> np.ndarray:
    """A cubic Hermite curve (slopes per time unit on each side of a key) at ``times``."""
    i = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, key_times.size - 2)
    d = key_times[i + 1] - key_times[i]
    u = ((times - key_times[i]) / d)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    return (
        h00 * keys[i]
        + h10 * d[:, None] * out_slopes[i]
        + h01 * keys[i + 1]
        + h11 * d[:, None] * in_slopes[i + 1]
    )


def frames(first: int, last: int, fps: float = 24.0) -> np.ndarray:
    """Frame times in seconds, as float32 rounds them."""
    return (np.arange(first, last + 1) / fps).astype(np.float32).astype(np.float64)


def quaternion_about(axis: np.ndarray, degrees: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)`` about one axis."""
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    half = np.radians(degrees)[:, None] / 2
    return np.concatenate([np.sin(half) * axis, np.cos(half)], axis=1)


def animation_bytes(path: Path) -> dict[str, int]:
    """Per animation, the bytes of every accessor its samplers read, a shared one once."""
    doc = dec.raw_json(path)
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
    size = {5126: 4, 5123: 2, 5122: 2, 5121: 1, 5120: 1}
    out = {}
    for a, anim in enumerate(doc["animations"]):
        used = {s[k] for s in anim["samplers"] for k in ("input", "output")}
        out[anim.get("name", str(a))] = sum(
            doc["accessors"][i]["count"]
            * width[doc["accessors"][i]["type"]]
            * size[doc["accessors"][i]["componentType"]]
            for i in used
        )
    return out
