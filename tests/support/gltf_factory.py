"""Make small glTF test files by adding animation channels to a hand-made fixture.

Made with the shared builder (numpy and the standard library, not retime), so a file made
here does not inherit retime's bugs. The base is ``fixtures/made/paper_experiment.gltf``: one
node "Mover" with a six-key LINEAR translation channel, a triangle mesh, and a single base64
data-URI buffer.
"""

from __future__ import annotations

import base64
import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
from conftest import MADE

from support.gltf_builder import DATA_URI_PREFIX, Builder

PAPER = MADE / "paper_experiment.gltf"


def load_base() -> dict[str, Any]:
    """A fresh copy of paper_experiment.gltf's JSON."""
    return copy.deepcopy(json.loads(PAPER.read_text(encoding="utf-8")))


def _builder(doc: dict[str, Any]) -> Builder:
    """A builder that appends to ``doc``'s data-URI buffer, views and accessors."""
    uri = doc["buffers"][0]["uri"]
    assert uri.startswith(DATA_URI_PREFIX), uri[:60]
    blob = base64.b64decode(uri[len(DATA_URI_PREFIX) :])
    return Builder(blob, doc["bufferViews"], doc["accessors"])


def add_channels(doc: dict[str, Any], channels: list[dict[str, Any]], animation: int = 0) -> None:
    """Add channels to ``doc``; each is ``dict(node=, path=, times=, values=[, interpolation=])``.

    A node named ``node`` is created (and put in the scene) if the file has none.
    """
    b = _builder(doc)
    nodes = doc["nodes"]
    anim = doc["animations"][animation]
    for ch in channels:
        times = np.asarray(ch["times"], dtype=np.float64).reshape(-1, 1)
        # No min/max for spoiled times: NaN or Infinity there is no JSON (refused as such).
        stored = times.astype("<f4")
        t = b.add(stored, bounds=bool(np.isfinite(stored).all()))
        values = np.asarray(ch["values"], dtype=np.float64)
        v = b.add(values.reshape(values.shape[0], -1).astype("<f4"))
        index = next((i for i, n in enumerate(nodes) if n.get("name") == ch["node"]), None)
        if index is None:
            nodes.append({"name": ch["node"]})
            index = len(nodes) - 1
            doc["scenes"][0]["nodes"].append(index)
        interpolation = ch.get("interpolation", "LINEAR")
        anim["samplers"].append({"input": t, "output": v, "interpolation": interpolation})
        target = {"node": index, "path": ch["path"]}
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1, "target": target})
    doc["buffers"][0] = {"byteLength": len(b.binary()), "uri": b.data_uri()}


def write(doc: dict[str, Any], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    return path


def one_key_file(path: Path) -> Path:
    """paper_experiment plus a node "Still" whose translation channel has a single key."""
    doc = load_base()
    add_channels(doc, [dict(node="Still", path="translation", times=[0.5], values=[[1, 2, 3]])])
    return write(doc, path)


def big_file(path: Path, channels: int = 200, keys: int = 4000, seed: int = 0) -> Path:
    """paper_experiment plus many long translation channels: a file that takes a while."""
    rng = np.random.default_rng(seed)
    doc = load_base()
    times = np.arange(keys, dtype=np.float64) / 30.0
    walk = rng.normal(size=(channels, keys, 3)).cumsum(axis=1)
    specs = [
        dict(node=f"Node{c}", path="translation", times=times, values=walk[c])
        for c in range(channels)
    ]
    add_channels(doc, specs)
    return write(doc, path)
