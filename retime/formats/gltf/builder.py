"""The writer's copy of the glTF JSON, edited copy-on-write, with the bytes of each buffer
view beside it (the input's, or new ones), and every place that names a buffer view."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from . import jsontree
from .accessors import FLOAT
from .container import Bytes, GltfDocument
from .stream import Output

#: Where a container sits in the JSON: the keys and indices from the top level down.
JsonPath = tuple[str | int, ...]
#: An object that names a buffer view: itself, if the writer may edit it as it is, else
#: where it is (to be copied before it is edited: :meth:`Builder.writable`).
Holder = dict[str, Any] | JsonPath


#: The JSON types that hold others.
_CONTAINERS = frozenset({dict, list})


def _shallow(value: Any) -> Any:
    """A copy of ``value``, one level deep, if it is an object."""
    return dict(value) if isinstance(value, dict) else value


class Builder:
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
        self.views: list[Bytes | Output | None] = [None] * len(gltf.get("bufferViews", []))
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

    def add_accessor(
        self,
        payload: Bytes | Output,
        template: dict[str, Any],
        count: int,
        component_type: int = FLOAT,
        normalized: bool = False,
    ) -> int:
        """A new accessor of ``count`` elements of ``template``'s type over a new buffer
        view of ``payload``: float32, or the integers of ``component_type`` (``normalized``:
        a rotation's int16 steps of [-1, 1])."""
        for key in ("bufferViews", "accessors"):
            if key not in self.gltf:
                self.gltf[key] = self.made_items([])
        self.gltf["bufferViews"].append({"buffer": 0, "byteLength": len(payload)})
        self.views.append(payload)
        accessor = {
            "bufferView": len(self.views) - 1,
            "componentType": component_type,
            "count": count,
            "type": template["type"],
        }
        if normalized:
            accessor["normalized"] = True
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

    def view_bytes(self, index: int) -> Bytes | Output:
        """The bytes of buffer view ``index``: new, or a view of the input's (no copy)."""
        payload = self.views[index]
        if payload is not None:
            return payload
        view = self.gltf["bufferViews"][index]
        start = int(view.get("byteOffset", 0))
        data = memoryview(self.doc.buffers[view["buffer"]])
        return data[start : start + int(view["byteLength"])]
