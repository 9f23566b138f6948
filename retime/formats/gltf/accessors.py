"""glTF accessors decoded into numpy arrays: strides, normalised integers, sparse storage.

glTF 2.0 spec, section 3.6 (buffers, buffer views, accessors) and 3.6.2.3 (sparse accessors).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...errors import opt
from .container import GltfDocument, kind, objects, show

COMPONENT_DTYPES = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
FLOAT = 5126
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def check_layout(doc: GltfDocument) -> None:
    """Check every buffer view and the shape of every accessor before anything uses them.

    The writer repacks every view and renumbers accessors of meshes and skins as well as of
    animations, so a wrong type anywhere (a string index, a negative offset, a view past the
    end of its buffer) must be an error naming it here, not a crash later.
    """
    views = objects(doc.path, doc.json, "bufferViews")
    accessors = objects(doc.path, doc.json, "accessors")
    if _plain(doc, views, accessors):
        return
    for i, view in enumerate(views):
        where = f"bufferViews[{i}]"
        buffer = doc.index(view.get("buffer"), "buffer", where, len(doc.buffers))
        offset = doc.whole(view.get("byteOffset", 0), "byteOffset", where)
        length = doc.whole(view.get("byteLength"), "byteLength", where)
        if "byteStride" in view:
            doc.whole(view["byteStride"], "byteStride", where, 4, 252)
        if offset + length > len(doc.buffers[buffer]):
            raise doc.error(
                f"bytes {offset}..{offset + length} run past the end of buffer {buffer} "
                f"({len(doc.buffers[buffer])} bytes)",
                where,
            )
    for i, acc in enumerate(accessors):
        where = f"accessors[{i}]"
        # Looked up only if hashable: a list or object there is as unknown as a wrong number.
        component, shape = acc.get("componentType"), acc.get("type")
        if not isinstance(component, int) or component not in COMPONENT_DTYPES:
            raise doc.error(f"unknown componentType {show(component)}", where)
        if not isinstance(shape, str) or shape not in TYPE_SIZES:
            raise doc.error(f"unknown type {show(shape)}", where)
        doc.whole(acc.get("count"), "count", where)
        doc.whole(acc.get("byteOffset", 0), "byteOffset", where)
        if "bufferView" in acc:
            doc.index(acc["bufferView"], "bufferView", where, len(views))
        if "sparse" in acc:
            _check_sparse(doc, acc, where, len(views))


def _plain(doc: GltfDocument, views: list[Any], accessors: list[Any]) -> bool:
    """Whether every view and accessor passes :func:`check_layout` and none is sparse, found
    in one pass that names nothing (a file of 80,000 accessors spent a quarter of its
    reading building the names of places that had nothing wrong). ``False`` may also mean
    something :func:`check_layout` accepts: it then checks every place by name."""
    sizes = [len(b) for b in doc.buffers]
    for view in views:
        buffer, offset = view.get("buffer"), view.get("byteOffset", 0)
        length = view.get("byteLength")
        if not (type(buffer) is int and type(offset) is int and type(length) is int):
            return False
        if not (0 <= buffer < len(sizes) and offset >= 0 and length >= 0):
            return False
        if offset + length > sizes[buffer]:
            return False
        stride = view.get("byteStride", 4)
        if type(stride) is not int or not 4 <= stride <= 252:
            return False
    for acc in accessors:
        component, shape = acc.get("componentType"), acc.get("type")
        if type(component) is not int or component not in COMPONENT_DTYPES:
            return False
        if type(shape) is not str or shape not in TYPE_SIZES:
            return False
        count, offset = acc.get("count"), acc.get("byteOffset", 0)
        if type(count) is not int or type(offset) is not int or count < 0 or offset < 0:
            return False
        index = acc.get("bufferView", 0)
        if type(index) is not int or not 0 <= index < len(views) or "sparse" in acc:
            return False
    return True


def _check_sparse(doc: GltfDocument, acc: dict[str, Any], where: str, views: int) -> None:
    """The JSON shape of an accessor's ``sparse`` object (its data is checked when read)."""
    sparse = acc["sparse"]
    if not isinstance(sparse, dict):
        raise doc.error(f"sparse must be an object, not {kind(sparse)}", where)
    doc.whole(sparse.get("count"), "sparse.count", where, 1, acc["count"])
    for part in ("indices", "values"):
        info = sparse.get(part)
        if not isinstance(info, dict):
            raise doc.error(f"sparse.{part} must be an object, not {kind(info)}", where)
        doc.index(info.get("bufferView"), f"sparse.{part}.bufferView", where, views)
        doc.whole(info.get("byteOffset", 0), f"sparse.{part}.byteOffset", where)
    component = sparse["indices"].get("componentType")
    if isinstance(component, bool) or component not in (5121, 5123, 5125):
        raise doc.error(
            f"sparse.indices.componentType must be 5121, 5123 or 5125 (unsigned), "
            f"got {show(component)}",
            where,
        )


def _view_array(
    doc: GltfDocument,
    view_index: int,
    offset: int,
    count: int,
    dtype: np.dtype,
    width: int,
    where: str,
    stride_allowed: bool = True,
) -> NDArray[Any]:
    """``count`` elements of ``width`` components read through a buffer view.

    Only arithmetic on the sizes :func:`check_layout` checked happens before the sizes are
    known to fit, so a huge ``count`` is an error, never an allocation.
    """
    view = doc.json["bufferViews"][view_index]
    data = doc.buffers[view["buffer"]]
    view_offset = view.get("byteOffset", 0)
    view_length = view["byteLength"]
    element = dtype.itemsize * width
    stride = view.get("byteStride", 0) if stride_allowed else 0
    stride = stride or element
    needed = offset + (stride * (count - 1) + element if count else 0)
    if needed > view_length:
        raise doc.error(
            f"needs {needed} bytes of bufferViews[{view_index}] ({count} elements from "
            f"byte {offset}), which has {view_length}",
            where,
        )
    if count == 0:
        return np.zeros((0, width), dtype)
    return np.ndarray(
        (count, width),
        dtype,
        buffer=data,
        offset=view_offset + offset,
        strides=(stride, dtype.itemsize),
    )


def _dequantize(raw: NDArray[Any]) -> NDArray[np.float64]:
    """Normalised integers to floats (spec 3.11, "Animations": ``max(c / (2^(b-1) - 1), -1)``)."""
    info = np.iinfo(raw.dtype)
    out = raw.astype(np.float64) / info.max
    return np.maximum(out, -1.0) if info.min < 0 else out


def read_accessor(doc: GltfDocument, index: int) -> NDArray[Any]:
    """Accessor ``index`` as an array of shape ``(count, components)``.

    Float accessors keep their float32 values (so they can be written back bit for bit);
    normalised integers become float64 in [0, 1] or [-1, 1]; other integers keep their type.
    Elements read straight from a view are a read-only view of the buffer, not a copy.
    The layout was checked by :func:`check_layout`; here the data must fit its views, and an
    accessor whose elements are not all in a view (no view, or sparse) may not have more than
    ``limits.max_samples`` of them, since they are allocated from its ``count`` alone.
    """
    accessors = doc.json.get("accessors", [])
    where = f"accessors[{index}]"
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(accessors):
        raise doc.error(f"accessor {show(index)} does not exist", "animations")
    acc = accessors[index]
    dtype = COMPONENT_DTYPES[acc["componentType"]]
    width = TYPE_SIZES[acc["type"]]
    count = acc["count"]
    sparse = acc.get("sparse")
    limit = doc.limits.max_samples
    if ("bufferView" not in acc or sparse is not None) and count > limit:
        raise doc.error(
            f"count {count} is more than {opt('max_samples')} {limit} for an accessor "
            "without a buffer view or with sparse storage",
            where,
        )
    if "bufferView" in acc:
        offset = acc.get("byteOffset", 0)
        values = _view_array(doc, acc["bufferView"], offset, count, dtype, width, where)
    else:
        values = np.zeros((count, width), dtype)
    if sparse is not None:
        values = values.copy()  # a view of the buffer, or zeros: substitutes go into a copy
        _apply_sparse(doc, sparse, values, dtype, width, where)
    if acc.get("normalized") is True and dtype.kind in "iu":
        return _dequantize(values)
    return values


def _apply_sparse(
    doc: GltfDocument,
    sparse: dict[str, Any],
    values: NDArray[Any],
    dtype: np.dtype,
    width: int,
    where: str,
) -> None:
    """Write a sparse accessor's substitutes into ``values`` (spec 3.6.2.3): its indices must
    be strictly increasing and below ``count``, as the spec requires, or the file is refused."""
    n = sparse["count"]
    idx_info, val_info = sparse["indices"], sparse["values"]
    indices = _view_array(
        doc,
        idx_info["bufferView"],
        idx_info.get("byteOffset", 0),
        n,
        COMPONENT_DTYPES[idx_info["componentType"]],
        1,
        where + ".sparse.indices",
        stride_allowed=False,
    )[:, 0].astype(np.int64)
    count = values.shape[0]
    bad = np.flatnonzero(np.diff(indices) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise doc.error(
            f"sparse indices are not strictly increasing at {i} "
            f"({int(indices[i - 1])} then {int(indices[i])})",
            where,
        )
    if indices.size and int(indices[-1]) >= count:
        raise doc.error(f"sparse index {int(indices[-1])} is past count {count}", where)
    values[indices] = _view_array(
        doc,
        val_info["bufferView"],
        val_info.get("byteOffset", 0),
        n,
        dtype,
        width,
        where + ".sparse.values",
        stride_allowed=False,
    )
