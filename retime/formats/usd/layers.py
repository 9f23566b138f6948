"""The layer the smoothed opinions go into, and asset paths that must resolve from it.

Three layers can be written (:mod:`.writer` says which one when):

- :func:`root_in_place`: the input's root layer itself, as the reader opened it (a layer of
  its own, :data:`.stage.PRIVATE_ARG`), edited and exported as OUTPUT. The file is never
  saved; the layer goes away with the stage.
- :func:`root_copy`: the input's root layer, copied (``TransferContent``: every spec, all
  metadata, composition arcs and variants), to be edited and exported as OUTPUT. Its
  sublayers, references and payloads still point at the input's files.
- :func:`override_layer`: a new layer that sublayers the input and will hold only the smoothed
  opinions, the non-destructive USD way. It copies the root layer's metadata, because a
  stage reads ``upAxis``, ``defaultPrim``, ``timeCodesPerSecond``... from its root layer only,
  and an equal ``timeCodesPerSecond`` means the input is composed without rescaling.

Relative asset paths are re-anchored when the written layer lives in another folder than the
input's root layer (or came out of a ``.usdz``), so that they still resolve to the same files.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from pxr import Ar, Sdf, UsdUtils

from .model import UsdDocument
from .package import read_entries

#: ``scheme:`` of a URI (and a Windows drive letter): such paths are not re-anchored.
_URI = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")

#: Layer metadata that belongs to the layer stack itself, not to the stage it describes.
_STACK_FIELDS = ("subLayers", "subLayerOffsets")


#: Layers are edited as text-format anonymous layers whatever they are saved as: their data is
#: plain ``SdfData``. An anonymous ``.usdc`` layer keeps crate data, which is slower to edit
#: and took twice as long to export (measured: 5.2 s against 2.6 s at 10,000 x 125 samples).
_EDIT_TAG = ".usda"


def root_in_place(doc: UsdDocument, folder: Path | None) -> Sdf.Layer:
    """The stage's own root layer to author into; its asset paths resolve from ``folder``.

    No copy: copying the root layer cost 0.45 s and 90 MB at a million samples. The stage
    stays open on the edited layer, so an asset is written once (:meth:`UsdDocument.spend`).
    """
    doc.spend()
    layer = doc.root
    if folder is not None and (doc.is_package or not _same_folder(folder, doc.path.parent)):
        reanchor(layer, layer, folder)
    return layer


def root_copy(doc: UsdDocument, folder: Path | None) -> Sdf.Layer:
    """A copy of the root layer to author into; its asset paths resolve from ``folder``.

    ``folder`` is where the copy will be written; ``None`` keeps every path as it is (the
    copy goes back into the same ``.usdz`` package).
    """
    layer = Sdf.Layer.CreateAnonymous(_EDIT_TAG)
    layer.TransferContent(doc.root)
    if folder is not None and (doc.is_package or not _same_folder(folder, doc.path.parent)):
        reanchor(layer, doc.root, folder)
    return layer


def override_layer(doc: UsdDocument, folder: Path) -> Sdf.Layer:
    """An empty layer with the root layer's metadata that sublayers the input file."""
    layer = Sdf.Layer.CreateAnonymous(_EDIT_TAG)
    source, target = doc.root.pseudoRoot, layer.pseudoRoot
    # sorted: ListInfoKeys comes in hash order, another in each process, and the order the
    # fields are authored in is the order a .usdc stores them
    for key in sorted(source.ListInfoKeys()):
        if key not in _STACK_FIELDS:
            target.SetInfo(key, source.GetInfo(key))
    layer.subLayerPaths.append(relative_path(str(doc.path.resolve()), folder))
    return layer


def relative_path(absolute: str, folder: Path) -> str:
    """``absolute`` (a file, or ``package.usdz[inner]``) as an anchored path from ``folder``."""
    outer, inner = Ar.SplitPackageRelativePathOuter(absolute)
    rel = os.path.relpath(outer, folder).replace(os.sep, "/")
    if not rel.startswith("../"):
        rel = "./" + rel
    return Ar.JoinPackageRelativePath(rel, inner) if inner else rel


def reanchor(layer: Sdf.Layer, source: Sdf.Layer, folder: Path) -> None:
    """Rewrite the relative asset paths of ``layer`` (a copy of ``source``) to resolve from
    ``folder``: sublayers, references, payloads, asset-valued attributes, clips.

    Paths that start with ``./`` or ``../`` are always anchored. A bare ``dir/file.usda`` is
    anchored only if it exists beside ``source`` (else it is a resolver search path and stays
    as it is); absolute paths, URIs and ``\\`expression\\``` paths stay too.
    """
    UsdUtils.ModifyAssetPaths(layer, lambda path: _anchored(path, source, folder))


def moves_paths(doc: UsdDocument, folder: Path) -> bool:
    """Whether the root layer, saved in ``folder``, would need any asset path re-anchored
    (:func:`reanchor`) to resolve to the same files as now."""
    if not doc.is_package and _same_folder(folder, doc.path.parent):
        return False
    moved: list[str] = []

    def probe(path: str) -> str:
        if _anchored(path, doc.root, folder) != path:
            moved.append(path)
        return path  # unchanged: this only looks

    UsdUtils.ModifyAssetPaths(doc.root, probe)
    return bool(moved)


def _anchored(path: str, source: Sdf.Layer, folder: Path) -> str:
    """``path`` (relative to ``source``) as :func:`reanchor` writes it for ``folder``."""
    if not path or path.startswith("`") or os.path.isabs(path) or _URI.match(path):
        return path
    absolute = source.ComputeAbsolutePath(path)
    if absolute == path:
        return path
    outer = Ar.SplitPackageRelativePathOuter(absolute)[0]
    if not path.startswith(("./", "../")) and not os.path.exists(outer):
        return path
    return relative_path(absolute, folder)


def _same_folder(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def encoding(doc: UsdDocument) -> str:
    """``usda`` or ``usdc``: how the input's root layer is stored (a ``.usd`` can be either)."""
    fmt = doc.root.GetFileFormat().formatId
    if fmt in ("usda", "usdc"):
        return fmt
    if doc.is_package:
        first = read_entries(doc.path)[0]
        return sniff(first.data) if first.name.lower().endswith(".usd") else _suffix(first.name)
    return sniff(doc.path.read_bytes()[:8])


def sniff(data: bytes) -> str:
    """The encoding of a ``.usd`` file from its first bytes (crate files start ``PXR-USDC``)."""
    return "usdc" if data.startswith(b"PXR-USDC") else "usda"


def _suffix(name: str) -> str:
    return "usda" if name.lower().endswith(".usda") else "usdc"
