"""glTF accessors decoded into numpy arrays: strides, normalised integers, sparse storage.

glTF 2.0 spec, section 3.6 (buffers, buffer views, accessors) and 3.6.2.3 (sparse accessors).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .container import GltfDocument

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
    """``count`` elements of ``width`` components read through a buffer view."""
    views = doc.json.get("bufferViews", [])
    if not 0 <= view_index < len(views):
        raise doc.error(f"bufferView {view_index} does not exist", where)
    view = views[view_index]
    buffer_index = view.get("buffer", -1)
    if not 0 <= buffer_index < len(doc.buffers):
        raise doc.error(
            f"bufferViews[{view_index}] names buffer {buffer_index}, which does not exist", where
        )
    data = doc.buffers[buffer_index]
    view_offset = int(view.get("byteOffset", 0))
    view_length = int(view["byteLength"])
    if view_offset + view_length > len(data):
        raise doc.error(
            f"bufferViews[{view_index}] runs past the end of buffer {buffer_index}", where
        )
    element = dtype.itemsize * width
    stride = int(view.get("byteStride", 0)) if stride_allowed else 0
    stride = stride or element
    needed = offset + (stride * (count - 1) + element if count else 0)
    if needed > view_length:
        raise doc.error(
            f"needs {needed} bytes of bufferViews[{view_index}], which has {view_length}", where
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
    """
    accessors = doc.json.get("accessors", [])
    where = f"accessors[{index}]"
    if not isinstance(index, int) or not 0 <= index < len(accessors):
        raise doc.error(f"accessor {index} does not exist", "animations")
    acc = accessors[index]
    try:
        dtype = COMPONENT_DTYPES[acc["componentType"]]
        width = TYPE_SIZES[acc["type"]]
        count = int(acc["count"])
    except KeyError as exc:
        raise doc.error(f"missing or unknown {exc.args[0]!r}", where) from None
    if "bufferView" in acc:
        values = _view_array(
            doc, acc["bufferView"], int(acc.get("byteOffset", 0)), count, dtype, width, where
        ).copy()
    else:
        values = np.zeros((count, width), dtype)
    sparse = acc.get("sparse")
    if sparse:
        n = int(sparse["count"])
        idx_info, val_info = sparse["indices"], sparse["values"]
        idx_dtype = COMPONENT_DTYPES.get(idx_info.get("componentType"))
        if idx_dtype is None or idx_dtype.kind != "u":
            raise doc.error("sparse indices must be unsigned integers", where)
        indices = _view_array(
            doc,
            idx_info["bufferView"],
            int(idx_info.get("byteOffset", 0)),
            n,
            idx_dtype,
            1,
            where,
            stride_allowed=False,
        )[:, 0]
        if indices.size and int(indices.max()) >= count:
            raise doc.error(f"sparse index {int(indices.max())} is past count {count}", where)
        values[indices] = _view_array(
            doc,
            val_info["bufferView"],
            int(val_info.get("byteOffset", 0)),
            n,
            dtype,
            width,
            where,
            stride_allowed=False,
        )
    if acc.get("normalized") and dtype.kind in "iu":
        return _dequantize(values)
    return values
