"""Write changed tracks back as samplers, leaving the rest of the asset intact.

The format's entry points (:func:`write`, :func:`leaves_alone`); the work is done, in this
order, by :mod:`.retarget` (changed channels pointed at new accessors, shared samplers
cloned, on the copy-on-write JSON of :mod:`.builder`), :mod:`.prune` (orphaned accessors
and views removed, the rest laid out in one buffer), :mod:`.stream` (the new outputs cast a
chunk at a time as they are checked and written) and :mod:`.publish` (the files put in
place atomically, a ``.gltf``'s buffer named by its content).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any
from urllib.parse import quote

from ..._atomic import copy_into_place
from ..._version import __version__
from ...plan import Plan
from ..base import Asset
from .builder import Builder
from .container import (
    GltfDocument,
    data_uri,
    glb_parts,
    gltf_bytes,
    is_relative_uri,
    reanchor_uris,
)
from .prune import pack, prune
from .publish import buffer_name, publish_glb, publish_gltf, write_error
from .retarget import retarget
from .stream import write_pieces


def leaves_alone(asset: Asset, plan: Plan, output: Any = None) -> list[str | None]:
    """Every changed track changes a glTF file: a sampler is rewritten only for new slopes or
    keys (the operations themselves leave alone a track whose result equals it)."""
    return [None] * len(plan.changed)


def _stamp_generator(gltf: dict[str, Any]) -> None:
    """Append ``; retime VERSION`` to ``asset.generator`` unless it already names retime (the
    docs/gltf.md states this rule); a file without a generator gets ``retime VERSION``."""
    asset = gltf.setdefault("asset", {"version": "2.0"})
    generator = asset.get("generator", "")
    if not isinstance(generator, str):
        return  # not a name to append to: left as the file had it
    if "retime" not in generator:
        asset["generator"] = (
            f"{generator}; retime {__version__}" if generator else (f"retime {__version__}")
        )


def write(asset: Asset, plan: Plan, dst: Path, output: None = None) -> None:
    """Write ``asset`` to ``dst`` (``.glb`` or ``.gltf``) with the changed tracks of ``plan``.

    glTF has no write options: the container follows ``dst``'s suffix. A ``.gltf`` whose
    input had external buffers gets one buffer file of its own, ``STEM.<hash>.bin``
    (:func:`buffer_name`), never the input's. All bytes are made before any file is created.

    With nothing changed, the output is the input's own bytes, copied (and nothing at all is
    written over the input itself) whenever the copy is the same asset: see :func:`_copyable`.
    """
    doc: GltfDocument = asset.document
    changed = plan.changed
    if not changed and _copyable(doc, dst):
        try:
            copy_into_place(doc.path, dst)
        except OSError as exc:
            raise write_error(doc, dst, exc) from None
        return
    builder = Builder(doc)
    # a track a warp moved (``even``) gets samplers of its own (see retarget)
    warped = {id(t) for t, w in zip(changed, plan.changed_warps(), strict=True) if w}
    replaced = retarget(builder, changed, asset.tracks, warped)
    prune(builder, replaced)
    pieces, size = pack(builder)
    gltf = builder.gltf
    _stamp_generator(gltf)
    reanchor_uris(gltf, doc.path.parent, dst.parent)
    first = (doc.json.get("buffers") or [{}])[0]
    buffer = {k: v for k, v in first.items() if k not in ("uri", "byteLength")}
    buffer["byteLength"] = size
    gltf["buffers"] = [buffer] if builder.views else []
    if not gltf["buffers"]:
        del gltf["buffers"]
    if dst.suffix.lower() == ".glb":
        parts = glb_parts(gltf, pieces if builder.views else None)
        external = None
    else:
        joined = io.BytesIO()
        write_pieces(joined, pieces)
        binary = joined.getvalue()
        external = None if doc.embedded or not builder.views else binary
        if external is not None:
            buffer["uri"] = quote(buffer_name(dst.stem, binary))
        elif builder.views:
            buffer["uri"] = data_uri(binary)
        parts = [gltf_bytes(gltf)]
    try:
        if dst.suffix.lower() == ".glb":
            publish_glb(dst, parts)
        else:
            publish_gltf(doc, dst, parts[0], external)
    except OSError as exc:  # a folder where the file belongs, a full disk...
        raise write_error(doc, dst, exc) from None


def _copyable(doc: GltfDocument, dst: Path) -> bool:
    """Whether the input's bytes at ``dst`` are the asset that writing it would give: the
    same container, no buffer file beside it (the output never shares one with its input),
    and every image it names found alike from ``dst``'s folder."""
    if dst.suffix.lower() != doc.path.suffix.lower():
        return False
    buffers = [b for b in _list(doc.json.get("buffers")) if isinstance(b, dict)]
    if any(isinstance(b.get("uri"), str) and not b["uri"].startswith("data:") for b in buffers):
        return False
    if doc.path.parent.resolve() == dst.parent.resolve():
        return True
    images = [i for i in _list(doc.json.get("images")) if isinstance(i, dict)]
    return not any(is_relative_uri(image.get("uri")) for image in images)


def _list(value: Any) -> list[Any]:
    """``value`` if it is a list, else empty."""
    return value if isinstance(value, list) else []
