"""Helpers for the USD tests: stage snapshots, validation, file fingerprints.

No tests here; the ``test_usd_*`` and command-line modules import it (``from
support.usd_support import ...``). The fixture paths and lists are in ``tests/conftest.py``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Ar, Gf, Sdf, Usd, UsdGeom, UsdValidation

#: Tolerance of a value stored in each precision, relative to the value's magnitude.
PRECISION_RTOL = {"double": 1e-12, "float": 2e-7, "half": 1e-3}


def open_stage(path: Path) -> Usd.Stage:
    """A fresh stage of ``path``: its layers reloaded, so a rewritten file is read anew."""
    layer = Sdf.Layer.Find(str(path))
    if layer is not None:
        layer.Reload(force=True)
    return Usd.Stage.Open(str(path))


def smoothed_tracks(path: Path) -> list[Any]:
    """The tracks ``smooth`` writes for ``path`` with default options (curves of 2 or more
    keys: a track left alone has key times but no values)."""
    from retime.formats.usd import read
    from retime.measures.loops import loop_seams
    from retime.operations.smooth import smooth_tracks
    from retime.options import Limits, SmoothOptions, Tolerances

    trusted = Limits(allow_outside_paths=True)  # the fixtures share files across folders
    asset = read(path, trusted)
    loops, seams = loop_seams(asset.tracks, "auto", Tolerances(), asset.meters_per_unit)
    chosen = [
        i
        for i, t in enumerate(asset.tracks)
        if t.keys >= 2 and not t.unsupported and not t.reduce_only
    ]
    return smooth_tracks(
        [asset.tracks[i] for i in chosen],
        SmoothOptions(),
        cyclic=[loops[i] for i in chosen],
        closing=[seams[i] for i in chosen],
    )


def composed_samples(stage: Usd.Stage, attr_path: str) -> tuple[np.ndarray, np.ndarray]:
    """The composed (times, values) of a vector attribute's time samples."""
    attr = stage.GetAttributeAtPath(attr_path)
    times = np.array(attr.GetTimeSamples())
    return times, np.array([list(attr.Get(t)) for t in times], dtype=np.float64)


def fingerprint(paths: Iterable[Path]) -> dict[str, tuple[str, int]]:
    """sha256 and mtime of every file under ``paths``: to prove inputs are never modified."""
    result = {}
    for top in paths:
        for path in sorted([top] if top.is_file() else top.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                result[str(path)] = (digest, path.stat().st_mtime_ns)
    return result


def _asset_digest(path: Sdf.AssetPath) -> str:
    """What an asset path opens: the sha256 of the resolved file (a texture inside a usdz
    resolves to another package after repackaging, but to the same bytes)."""
    if not path.resolvedPath:
        return f"unresolved {path.path}"
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(path.resolvedPath))
    return hashlib.sha256(asset.GetBuffer()).hexdigest() if asset else f"unopened {path.path}"


def plain(value: Any) -> Any:
    """A USD value as comparable Python data (Gf and Vt values as nested tuples)."""
    if isinstance(value, Sdf.AssetPath):
        return ("asset", _asset_digest(value))
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    if isinstance(value, dict):
        return {k: plain(v) for k, v in sorted(value.items())}
    if isinstance(value, Gf.Matrix4d | Gf.Matrix3d | Gf.Matrix2d):
        return tuple(tuple(row) for row in value)
    if hasattr(value, "prependedItems"):  # an Sdf list op
        fields = ("isExplicit", "explicitItems", "prependedItems", "appendedItems", "deletedItems")
        return tuple(plain(getattr(value, f)) for f in fields)
    if hasattr(value, "__len__") and hasattr(value, "__getitem__"):
        return tuple(plain(v) for v in value)
    text = str(value)
    assert " at 0x" not in text, f"no comparable form for {type(value).__name__}"
    return text


def _spline_knots(attr: Usd.Attribute) -> Any:
    if not attr.HasSpline():
        return None
    spline = attr.GetSpline()
    return [
        (k.GetTime(), k.GetValue(), k.GetPreTanSlope(), k.GetPostTanSlope())
        for k in spline.GetKnots().values()
    ]


_ARC_METADATA = {"references", "payload", "inheritPaths", "specializes", "variantSetNames"}


def snapshot(
    stage: Usd.Stage,
    skip_values: set[str] = frozenset(),
    skip: set[str] = frozenset(),
    hidden: Iterable[Path] = (),
) -> dict[str, Any]:
    """Everything a stage composes to, as plain data, for before/after comparisons.

    ``skip_values``: attribute paths whose time samples and spline are left out (the smoothed
    ones: their default value and metadata are still compared). ``skip``: attribute paths
    left out entirely (ops replaced by single-axis spline ops). Composition arcs are
    compared by the layers and paths they bring in (the prim stack, without the root
    layers that a smoothed output replaces or adds), since re-anchored asset paths are
    spelled differently but open the same files. ``hidden``: more layers to leave out of
    the prim stacks (the input's root layer, which an ``--override`` output sublayers).
    """
    hidden_paths = {str(Path(p).resolve()) for p in hidden}
    roots = {stage.GetRootLayer()}
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        if layer.anonymous:
            roots.add(layer)
    root_info = stage.GetRootLayer().pseudoRoot
    data: dict[str, Any] = {
        "stage": {
            "tcps": stage.GetTimeCodesPerSecond(),
            "fps": stage.GetFramesPerSecond(),
            "start": stage.GetStartTimeCode(),
            "end": stage.GetEndTimeCode(),
            "upAxis": UsdGeom.GetStageUpAxis(stage),
            "metersPerUnit": UsdGeom.GetStageMetersPerUnit(stage),
            "defaultPrim": stage.GetRootLayer().defaultPrim,
            "layerInfo": {
                key: plain(root_info.GetInfo(key))
                for key in root_info.ListInfoKeys()
                if key not in ("subLayers", "subLayerOffsets")
            },
        }
    }
    for prim in stage.TraverseAll():
        meta = prim.GetAllAuthoredMetadata()
        entry: dict[str, Any] = {
            "metadata": {k: plain(v) for k, v in meta.items() if k not in _ARC_METADATA},
            "stack": [
                (spec.layer.realPath, str(spec.path))
                for spec in prim.GetPrimStack()
                if spec.layer not in roots
                and spec.layer.realPath
                and spec.layer.realPath not in hidden_paths
            ],
            "variants": {
                name: (
                    prim.GetVariantSet(name).GetVariantNames(),
                    prim.GetVariantSet(name).GetVariantSelection(),
                )
                for name in prim.GetVariantSets().GetNames()
            },
        }
        for prop in prim.GetProperties():
            path = str(prop.GetPath())
            if path in skip:
                continue
            record: dict[str, Any] = {
                "metadata": {
                    k: plain(v)
                    for k, v in prop.GetAllAuthoredMetadata().items()
                    if k not in ("timeSamples", "default", "spline", "connectionPaths")
                }
            }
            if isinstance(prop, Usd.Attribute):
                record["default"] = plain(prop.Get())
                record["connections"] = [str(p) for p in prop.GetConnections()]
                if path not in skip_values:
                    times = prop.GetTimeSamples()
                    record["samples"] = [(t, plain(prop.Get(t))) for t in times]
                    record["spline"] = _spline_knots(prop)
            else:
                record["targets"] = [str(p) for p in prop.GetTargets()]
            entry[prop.GetName()] = record
        data[str(prim.GetPath())] = entry
    return data


def diff(a: dict[str, Any], b: dict[str, Any], prefix: str = "") -> list[str]:
    """Readable differences between two snapshots (empty when equal)."""
    problems = []
    for key in sorted(set(a) | set(b)):
        where = f"{prefix}/{key}" if prefix else key
        if key not in a or key not in b:
            problems.append(f"{where}: only in {'output' if key in b else 'input'}")
        elif isinstance(a[key], dict) and isinstance(b[key], dict):
            problems.extend(diff(a[key], b[key], where))
        elif a[key] != b[key]:
            problems.append(f"{where}: {str(a[key])[:200]} != {str(b[key])[:200]}")
    return problems


_VALIDATORS: list[Any] = []


def validation_errors(stage: Usd.Stage) -> set[tuple[str, tuple[str, ...]]]:
    """``pxr.UsdValidation`` errors of a stage as (validator error name, sites)."""
    if not _VALIDATORS:
        _VALIDATORS.extend(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    context = UsdValidation.ValidationContext(_VALIDATORS)
    found = set()
    for error in context.Validate(stage):
        if error.GetType() != UsdValidation.ValidationErrorType.Error:
            continue
        sites = tuple(sorted(_site(site) for site in error.GetSites()))
        found.add((error.GetName(), sites))
    return found


def _site(site: Any) -> str:
    """Where a validation error is: a prim or property path (of the stage or of a spec)."""
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    for spec in (site.GetPropertySpec(), site.GetPrimSpec()):
        if spec:
            return str(spec.path)
    return ""


def local_to_world(stage: Usd.Stage, prim: str, time: float) -> np.ndarray:
    """The prim's local-to-world matrix at ``time`` as a 4x4 array."""
    matrix = UsdGeom.Xformable(stage.GetPrimAtPath(prim)).ComputeLocalToWorldTransform(time)
    return np.array(matrix)


def translate_samples(path: Path) -> dict[tuple[str, str], dict[float, tuple[float, ...]]]:
    """Every composed, time-sampled ``xformOp:translate*`` attribute of a stage, read with pxr:
    ``{(prim path, attribute): {time: value}}``."""
    stage = Usd.Stage.Open(str(path))
    assert stage, f"pxr cannot open {path}"
    found = {}
    for prim in stage.TraverseAll():
        for attr in prim.GetAttributes():
            if attr.GetName().startswith("xformOp:translate") and attr.GetNumTimeSamples():
                values = {}
                for t in attr.GetTimeSamples():
                    v = attr.Get(t)
                    values[t] = tuple(map(float, v)) if hasattr(v, "__len__") else (float(v),)
                found[(str(prim.GetPath()), attr.GetName())] = values
    return found


def world_positions(
    path: Path, prim: str, points: np.ndarray, times: np.ndarray, space: str = "parent"
) -> np.ndarray:
    """Points given in the parent space of ``prim`` (one row per time), in world space at
    each of ``times``: the world position of the prim's origin when ``points`` are the values
    of its leading translate ops (later ops rotate and scale about that origin).

    ``space="local"``: the points are in the prim's own space instead (a root joint's
    translation in its Skeleton's space)."""
    stage = open_stage(path)
    xformable = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    assert xformable, f"{path}: {prim} is not xformable"
    to_world = {
        "parent": xformable.ComputeParentToWorldTransform,
        "local": xformable.ComputeLocalToWorldTransform,
    }[space]
    out = np.empty((len(times), 3))
    for i, (t, p) in enumerate(zip(times, points, strict=True)):
        out[i] = (np.append(p, 1.0) @ np.array(to_world(float(t))))[:3]  # Gf: row vectors
    return out
