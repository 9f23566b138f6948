"""The asset path policy of USD input: a stage reads files of its own folder tree only.

A layer names other files by asset path: sublayers, references and payloads (in any prim
spec, variants included), value clips (``clips``: ``assetPaths``, ``manifestAssetPath``,
``templateAssetPath``). pxr opens each while it composes the stage or reads a value, and
retime writes what it read into its output, so a file that points at ``../../secret.usda``
or ``/home/someone/shot.usda`` would have that file read and copied. The policy is glTF's
(:func:`retime.formats.gltf.container`, buffers): every such path must lead, symlinks
followed, into the folder of the file given to retime or below it, unless
:attr:`retime.options.Limits.allow_outside_paths`.

How: a pre-scan of the layers, before ``Usd.Stage.Open``. :func:`check_layers` opens each
layer alone (``Sdf.Layer.FindOrOpen``: it parses that one file and opens nothing it names),
reads its asset paths, judges each one before anything touches it, and recurses into the
sublayers, references and payloads that pass. The layers it opened are handed back and kept
open until the stage is, so pxr composes those very layers from the registry instead of
reading the files again. The alternative, an ``Ar`` resolver that refuses outside paths,
cannot be had from Python: a resolver is a C++ plugin, and the default resolver's context
only adds search paths; it could not refuse anything.

Judging a path touches no file outside the tree (:meth:`_Policy.inside`): the path is
anchored as Sdf anchors it (relative to the layer's resolved path; inside a ``.usdz``,
relative to the layer's place in the package), normalised, and then followed one component
at a time with ``lstat``/``readlink``: a component that lies neither inside the tree nor
on the way to it is refused before it is looked at. A bare ``dir/file.usda`` that does not
exist beside its layer is looked up by pxr in the working folder and the resolver's search
path: what that finds is judged the same way. Variable expressions (```"${VAR}.usda"```)
are evaluated with the expression variables of the layer stack, as composition does.
Clip files are judged, not opened (pxr opens them when a value is read); for a clip
template, every file of its folder that the template could name is judged.
"""

from __future__ import annotations

import os
import re
import stat
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from pxr import Ar, Sdf

from ...errors import RetimeError, opt
from .package import unsafe_entry, unsafe_entry_problem
from .text import QUOTE_LIMIT, one_line

#: The most symlinks followed for one path (Linux's own limit, ``MAXSYMLINKS``).
_MAX_LINKS = 40

#: The keys of a clip set (``clips`` metadata) that hold asset paths.
_CLIP_ASSETS = ("assetPaths", "manifestAssetPath")


def check_layers(root: Sdf.Layer, path: Path, allow_outside: bool) -> list[Sdf.Layer]:
    """Refuse a stage at ``path`` (root layer ``root``) that would open a file outside the
    folder of ``path``; return the layers opened while checking, to keep open until the
    stage is.

    Raises :class:`RetimeError` naming the first asset path that leads outside, where it is
    authored and in which layer. With ``allow_outside`` nothing is checked.
    """
    if allow_outside:
        return []
    policy = _Policy(path)
    if _is_package(root):
        policy.check_package(Path(str(root.realPath or path)), root)
    policy.scan(root, dict(root.expressionVariables))
    return policy.opened


class _Policy:
    """One stage's pre-scan: the tree it may read, the layers seen and opened so far."""

    def __init__(self, path: Path) -> None:
        self.file = path
        self.root: str | None = None
        folder = os.path.abspath(path.parent)
        self.tops = (folder, os.path.realpath(folder))
        self.real_top = self.tops[1]
        self.seen: set[str] = set()
        self.packages: set[str] = set()
        self.opened: list[Sdf.Layer] = []

    def scan(self, layer: Sdf.Layer, variables: Mapping[str, Any]) -> None:
        """Judge every asset path of ``layer``; recurse into the layers that pass."""
        if layer.identifier in self.seen:
            return
        self.seen.add(layer.identifier)
        self.root = self.root or layer.identifier
        sublayers = set(layer.subLayerPaths)
        for asset in layer.GetCompositionAssetDependencies():
            identifier = self.judge(layer, asset, variables)
            if identifier is None:
                continue
            try:
                child = Sdf.Layer.FindOrOpen(identifier)
            except Exception:  # a layer that does not parse: composing the stage says so
                child = None
            if child is None:
                continue
            self.opened.append(child)
            if _is_package(child):
                self.check_package(Path(Ar.SplitPackageRelativePathOuter(identifier)[0]), layer)
            # a sublayer is of the same layer stack; a referenced layer roots its own, whose
            # variables the referencing stack's override
            own = {} if asset in sublayers else dict(child.expressionVariables)
            self.scan(child, {**own, **variables})
        for prim, clip_paths, templates in _clip_metadata(layer):
            for asset in clip_paths:
                self.judge(layer, asset, variables, where=prim)
            for template in templates:
                self.judge_template(layer, template, prim)

    def judge(
        self,
        layer: Sdf.Layer,
        asset: str,
        variables: Mapping[str, Any],
        where: str | None = None,
    ) -> str | None:
        """The identifier pxr opens for ``asset`` (authored in ``layer``), refusing one that
        leads outside; ``None`` for a path pxr cannot open either (composition says so)."""
        authored = asset
        if Sdf.VariableExpression.IsExpression(asset):
            result = Sdf.VariableExpression(asset).Evaluate(dict(variables))
            if result.errors or not isinstance(result.value, str):
                return None
            asset = result.value
        file_path = Sdf.Layer.SplitIdentifier(asset)[0]
        if not file_path:
            return None
        candidate = self.anchored(layer, file_path)
        if candidate is None or not self.inside(candidate):
            raise self.outside(layer, authored, where)
        identifier: str = layer.ComputeAbsolutePath(asset)
        outer = Ar.SplitPackageRelativePathOuter(Sdf.Layer.SplitIdentifier(identifier)[0])[0]
        if not os.path.isabs(outer):
            # a search path: pxr looks in the working folder and the resolver's search path
            found = str(Ar.GetResolver().Resolve(identifier))
            if not found:
                return None
            if not self.inside(os.path.normpath(Ar.SplitPackageRelativePathOuter(found)[0])):
                raise self.outside(layer, authored, where)
        return identifier

    def judge_template(self, layer: Sdf.Layer, template: str, where: str) -> None:
        """Judge the folder of a clip template and every file in it the template can name."""
        candidate = self.anchored(layer, template)
        if candidate is None or not self.inside(os.path.dirname(candidate)):
            raise self.outside(layer, template, where, "value clip template")
        folder, name = os.path.split(candidate)
        pattern = re.compile(re.sub(r"(\\#)+", r"-?[0-9]+", re.escape(name)) + r"\Z")
        try:
            names = [entry.name for entry in os.scandir(folder)]
        except OSError:
            return  # no folder: no clips, and the reader refuses what does not resolve
        for entry in names:
            if pattern.match(entry) and not self.inside(os.path.join(folder, entry)):
                raise self.outside(layer, os.path.join(os.path.dirname(template), entry), where)

    def anchored(self, layer: Sdf.Layer, file_path: str) -> str | None:
        """The file of this machine that ``file_path`` (authored in ``layer``) names,
        normalised as Sdf normalises it; for a path inside the layer's package, that package.
        ``None`` for a path that climbs out of its package."""
        if os.path.isabs(file_path):
            return os.path.normpath(file_path)
        anchor = str(layer.resolvedPath or layer.realPath)
        outer = Ar.SplitPackageRelativePathOuter(anchor)[0]
        if _is_package(layer) or Ar.IsPackageRelativePath(anchor):
            inner = Ar.SplitPackageRelativePathInner(anchor)[1] if "[" in anchor else ""
            climbed = os.path.normpath(os.path.join(os.path.dirname(inner), file_path))
            return None if climbed == ".." or climbed.startswith("../") else outer
        return os.path.normpath(os.path.join(os.path.dirname(outer), file_path))

    def inside(self, path: str) -> bool:
        """Whether absolute, normalised ``path`` is in the tree with every symlink followed.

        Followed by hand, one component at a time, so that nothing outside the tree is
        touched: a component is looked at (``lstat``) only if it lies inside the tree or is
        a folder on the way to it, and a link's target is judged before it is followed.
        """
        pending = path.split("/")[1:]
        current, links = "/", 0
        while pending:
            name = pending.pop(0)
            if name in ("", "."):
                continue
            if name == "..":
                current = os.path.dirname(current)
                continue
            step = os.path.join(current, name)
            if not self._may_touch(step):
                return False
            try:
                info = os.lstat(step)
            except OSError:  # not there: nothing to open, if it is in the tree
                return any(_within(step, top) for top in self.tops)
            if stat.S_ISLNK(info.st_mode):
                links += 1
                if links > _MAX_LINKS:
                    return False
                target = os.readlink(step)
                pending = target.split("/") + pending
                if target.startswith("/"):
                    current = "/"
                continue
            current = step
        return _within(current, self.real_top)

    def _may_touch(self, path: str) -> bool:
        return any(_within(path, top) or _within(top, path) for top in self.tops)

    def check_package(self, package: Path, layer: Sdf.Layer) -> None:
        """Refuse a ``.usdz`` holding a file whose name is absolute or climbs out (``..``,
        :func:`.package.unsafe_entry`)."""
        key = str(package)
        if key in self.packages:
            return
        self.packages.add(key)
        for name in entry_names(package):
            if unsafe_entry(name):
                raise RetimeError(unsafe_entry_problem(package, name), file=self.file)

    def outside(
        self, layer: Sdf.Layer, asset: str, where: str | None, kind: str | None = None
    ) -> RetimeError:
        """The refusal of ``asset``, naming what it is, where it is authored and the layer."""
        if kind is None:
            kind, where = _arc(layer, asset, where)
        place = f" of {where}" if where else ""
        in_layer = "" if layer.identifier == self.root else f" in {_layer_name(layer)}"
        return RetimeError(
            f"{kind} @{one_line(asset, QUOTE_LIMIT)}@{place}{in_layer} points outside the "
            f"folder of the USD file; a stage is read only from that folder and below "
            f"({opt('allow_outside_paths')} allows it)",
            file=self.file,
        )


def entry_names(package: Path) -> list[str]:
    """The names of the files of a zip archive (empty if it is no readable zip: the reader
    of the package then says so)."""
    try:
        with zipfile.ZipFile(package) as archive:
            return archive.namelist()
    except (OSError, zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError):
        return []


def _is_package(layer: Sdf.Layer) -> bool:
    return bool(layer.GetFileFormat().IsPackage())


def _within(path: str, top: str) -> bool:
    return path == top or path.startswith(top.rstrip("/") + "/")


def _layer_name(layer: Sdf.Layer) -> str:
    return one_line(str(layer.realPath or layer.identifier), QUOTE_LIMIT)


def _arc(layer: Sdf.Layer, asset: str, where: str | None) -> tuple[str, str | None]:
    """What kind of asset path ``asset`` is in ``layer`` and which prim spec holds it."""
    if where is not None:
        return "value clip", where
    if asset in layer.subLayerPaths:
        return "sublayer", None
    for spec in _prim_specs(layer):
        for kind, items in (("reference", spec.referenceList), ("payload", spec.payloadList)):
            if any(item.assetPath == asset for item in _list_items(items)):
                return kind, str(spec.path)
    return "asset path", None


def _list_items(items: Any) -> list[Any]:
    return [
        *items.explicitItems,
        *items.addedItems,
        *items.prependedItems,
        *items.appendedItems,
    ]


def _prim_specs(layer: Sdf.Layer) -> Iterator[Sdf.PrimSpec]:
    """Every prim spec of ``layer``, those inside variants too."""
    found: list[Sdf.Path] = []

    def visit(path: Sdf.Path) -> None:
        if path.IsPrimPath() or path.IsPrimVariantSelectionPath():
            found.append(path)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    for path in found:
        spec = layer.GetPrimAtPath(path)
        if spec:
            yield spec


def _clip_metadata(layer: Sdf.Layer) -> Iterator[tuple[str, list[str], list[str]]]:
    """Per prim spec with value clips: its path, its clip asset paths and its templates."""
    for spec in _prim_specs(layer):
        if not spec.HasInfo("clips"):
            continue
        assets: list[str] = []
        templates: list[str] = []
        for clip_set in dict(spec.GetInfo("clips")).values():
            if not isinstance(clip_set, dict):
                continue
            for key in _CLIP_ASSETS:
                value = clip_set.get(key)
                items = (
                    list(value) if isinstance(value, list | tuple | Sdf.AssetPathArray) else [value]
                )
                for item in items:
                    authored = getattr(item, "authoredPath", None) or getattr(item, "path", item)
                    if isinstance(authored, str) and authored:
                        assets.append(authored)
            template = clip_set.get("templateAssetPath")
            if isinstance(template, str) and template:
                templates.append(template)
        yield str(spec.path), assets, templates
