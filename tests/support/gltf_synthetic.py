"""Small synthetic glTF files for the tests (strided views, sparse accessors, quantised
outputs, shared samplers), made with the shared :class:`~support.gltf_builder.Builder`:
numpy and the standard library, not retime."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from support.gltf_builder import BYTE, FLOAT, SHORT, UBYTE, UINT, USHORT, Builder

GENERATOR = "retime tests/support/gltf_synthetic.py"


def triangle(b: Builder) -> dict[str, Any]:
    """A one-triangle mesh (positions only)."""
    pos = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.5, 0]], dtype="<f4")
    position = b.add(pos, "VEC3", bounds=True, target=34962)
    return {"primitives": [{"attributes": {"POSITION": position}}]}


def write(b: Builder, path: Path, body: dict[str, Any], *, embedded: bool = False) -> Path:
    """Write ``body`` and the builder's data as a .gltf (buffer external or a data URI)."""
    return b.write_gltf(path, body, GENERATOR, embedded=embedded)


def animated_scene(b: Builder, samplers, channels, nodes: int, **extra: Any) -> dict[str, Any]:
    mesh = triangle(b)
    return {
        "scene": 0,
        "scenes": [{"nodes": list(range(nodes))}],
        "nodes": [{"name": f"N{i}", "mesh": 0} for i in range(nodes)],
        "meshes": [mesh],
        "animations": [{"name": "Synthetic", "samplers": samplers, "channels": channels}],
        **extra,
    }


PATH = np.array([[0, 0, 0], [1, 0.5, 0], [1.5, 2, 0.25], [3, 2, 1], [3.5, 1, 2]], dtype="<f4")
PATH_TIMES = [0.0, 0.4, 1.0, 1.2, 2.5]


def make_strided(path: Path) -> Path:
    """Translation and scale outputs interleaved in one view with byteStride 24, and an input
    accessor at a non-zero byteOffset of a view it shares with another input."""
    b = Builder()
    scale = (1 + 0.1 * PATH).astype("<f4")
    interleaved = np.concatenate([PATH, scale], axis=1).astype("<f4")  # (5, 6)
    view = b.view(interleaved.tobytes(), byteStride=24)
    trans = b.accessor(bufferView=view, byteOffset=0, componentType=FLOAT, count=5, type="VEC3")
    sc = b.accessor(bufferView=view, byteOffset=12, componentType=FLOAT, count=5, type="VEC3")
    two = np.asarray([0.0, 1.0], "<f4")
    times_view = b.view(np.concatenate([two, np.asarray(PATH_TIMES, "<f4")]).tobytes())
    t2 = b.accessor(
        bufferView=times_view, componentType=FLOAT, count=2, type="SCALAR", min=[0.0], max=[1.0]
    )
    t5 = b.accessor(
        bufferView=times_view,
        byteOffset=8,
        componentType=FLOAT,
        count=5,
        type="SCALAR",
        min=[0.0],
        max=[2.5],
    )
    two_keys = b.add(np.asarray([[0, 0, 0], [0, 0, 4]], "<f4"), "VEC3")
    samplers = [
        {"input": t5, "output": trans},
        {"input": t5, "output": sc},
        {"input": t2, "output": two_keys},
    ]
    channels = [
        {"sampler": 0, "target": {"node": 0, "path": "translation"}},
        {"sampler": 1, "target": {"node": 0, "path": "scale"}},
        {"sampler": 2, "target": {"node": 1, "path": "translation"}},
    ]
    return write(b, path, animated_scene(b, samplers, channels, 2))


def make_shared_sampler(path: Path) -> Path:
    """One LINEAR sampler driving a translation and a scale channel (only the translation is
    smoothed by default: the sampler must be split), one output accessor used by a LINEAR and
    a STEP sampler in two animations, and extensions, a camera, lights and extras to keep."""
    b = Builder()
    t = b.times(PATH_TIMES)
    out = b.add(PATH + 1, "VEC3")
    other = b.add(PATH[::-1] * 2, "VEC3")
    scene = animated_scene(
        b,
        [{"input": t, "output": out, "interpolation": "LINEAR"}],
        [
            {"sampler": 0, "target": {"node": 0, "path": "translation"}},
            {"sampler": 0, "target": {"node": 1, "path": "scale"}},
        ],
        3,
    )
    scene["animations"].append(
        {
            "name": "Second",
            "samplers": [
                {"input": t, "output": other, "interpolation": "STEP", "extras": {"s": 0}},
                {"input": t, "output": other, "interpolation": "LINEAR", "extras": {"s": 1}},
            ],
            "channels": [
                {"sampler": 0, "target": {"node": 2, "path": "translation"}},
                {"sampler": 1, "target": {"node": 1, "path": "translation"}},
            ],
            "extras": {"second": True},
        }
    )
    # Everything else that must survive: extensions (used and required), a camera, lights,
    # a material, names and extras at several levels, asset copyright and extras.
    scene["extensionsUsed"] = ["KHR_lights_punctual", "KHR_materials_emissive_strength"]
    scene["extensionsRequired"] = ["KHR_lights_punctual"]
    scene["extensions"] = {
        "KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 0.5, 0.25]}]}
    }
    scene["cameras"] = [
        {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}, "name": "Cam"}
    ]
    scene["nodes"][0]["camera"] = 0
    scene["nodes"][2]["extensions"] = {"KHR_lights_punctual": {"light": 0}}
    scene["nodes"][1]["extras"] = {"rig": {"side": "L"}}
    scene["materials"] = [
        {
            "name": "Glow",
            "emissiveFactor": [1, 1, 1],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}},
            "extras": {"shader": "glow"},
        }
    ]
    scene["meshes"][0]["primitives"][0]["material"] = 0
    scene["meshes"][0]["name"] = "Tri"
    scene["animations"][0]["samplers"][0]["extras"] = {"shared": "by two paths"}
    scene["animations"][0]["channels"][1]["extras"] = {"scale": True}
    doc_path = write(b, path, scene, embedded=True)
    doc = json.loads(doc_path.read_text())
    doc["asset"].update(copyright="CC0 test data", extras={"exporter": {"build": 12}})
    doc_path.write_text(json.dumps(doc, indent=2))
    return doc_path


def make_sparse(path: Path) -> Path:
    """Sparse animation accessors: a translation output with a base view and 2 substituted
    keys, one with no base view at all, and a STEP channel whose times are sparse too."""
    b = Builder()
    t = b.times(PATH_TIMES)
    base = b.view(np.zeros((5, 3), "<f4").tobytes())
    idx = b.view(np.asarray([1, 3], "<u1").tobytes())
    vals = b.view(np.asarray([[1, 2, 3], [4, 5, 6]], "<f4").tobytes())
    idx16 = b.view(np.asarray([0, 2, 4], "<u2").tobytes())
    vals3 = b.view(np.asarray([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "<f4").tobytes())
    sparse_out = b.accessor(
        bufferView=base,
        componentType=FLOAT,
        count=5,
        type="VEC3",
        sparse={
            "count": 2,
            "indices": {"bufferView": idx, "componentType": UBYTE},
            "values": {"bufferView": vals},
        },
    )
    viewless = b.accessor(
        componentType=FLOAT,
        count=5,
        type="VEC3",
        sparse={
            "count": 3,
            "indices": {"bufferView": idx16, "componentType": USHORT},
            "values": {"bufferView": vals3},
        },
    )
    # Times 0, 1, 2, 3, 4 made from a base of 0, 1, 0, 3, 0 and sparse keys 2 and 4.
    tbase = b.view(np.asarray([0, 1, 0, 3, 0], "<f4").tobytes())
    tidx = b.view(np.asarray([2, 4], "<u4").tobytes())
    tval = b.view(np.asarray([2, 4], "<f4").tobytes())
    sparse_t = b.accessor(
        bufferView=tbase,
        componentType=FLOAT,
        count=5,
        type="SCALAR",
        min=[0.0],
        max=[4.0],
        sparse={
            "count": 2,
            "indices": {"bufferView": tidx, "componentType": UINT},
            "values": {"bufferView": tval},
        },
    )
    samplers = [
        {"input": t, "output": sparse_out},
        {"input": t, "output": viewless},
        {"input": sparse_t, "output": viewless, "interpolation": "STEP"},
        {"input": sparse_t, "output": sparse_out},
    ]
    channels = [
        {"sampler": i, "target": {"node": i, "path": "translation"}} for i in range(len(samplers))
    ]
    return write(b, path, animated_scene(b, samplers, channels, len(samplers)))


def make_quantized(path: Path) -> Path:
    """Animation outputs as integers: translation as normalised SHORT and as plain UNSIGNED_BYTE,
    scale as normalised BYTE (core glTF allows neither for translation or scale: the validator
    reports ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT, and smoothing them all makes the
    file valid), rotation as normalised BYTE (valid, left alone)."""
    b = Builder()
    t = b.times(PATH_TIMES)
    trans_q = b.add(np.round(PATH / 4 * 32767).astype("<i2"), "VEC3", SHORT, normalized=True)
    trans_u = b.add((PATH * 10).astype("<u1"), "VEC3", UBYTE)
    scale_b = b.add(np.round(PATH / 4 * 127).astype("<i1"), "VEC3", BYTE, normalized=True)
    angles = np.linspace(0, 2, 5)
    quat = np.stack([np.zeros(5), np.sin(angles / 2), np.zeros(5), np.cos(angles / 2)], axis=1)
    rot = b.add(np.round(quat * 127).astype("<i1"), "VEC4", BYTE, normalized=True)
    samplers = [
        {"input": t, "output": trans_q},
        {"input": t, "output": trans_u},
        {"input": t, "output": scale_b},
        {"input": t, "output": rot},
    ]
    channels = [
        {"sampler": 0, "target": {"node": 0, "path": "translation"}},
        {"sampler": 1, "target": {"node": 1, "path": "translation"}},
        {"sampler": 2, "target": {"node": 1, "path": "scale"}},
        {"sampler": 3, "target": {"node": 0, "path": "rotation"}},
    ]
    return write(b, path, animated_scene(b, samplers, channels, 2))


SYNTHETIC = {
    "strided.gltf": make_strided,
    "shared.gltf": make_shared_sampler,
    "sparse.gltf": make_sparse,
    "quantized.gltf": make_quantized,
}
