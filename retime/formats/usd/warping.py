"""Moving a retimed prim's other animated properties through its time warp (``even``).

The reader makes tracks of translate ops only, and ``even`` moves those itself. A prim whose
translation is retimed has other ops (rotate, orient, scale, transform) that must follow the
same warp, or its orientation would no longer be where it was at each point of its path. This
module does that at the Sdf and Usd level, beside the writer:

- :func:`collect` reads, before anything is authored, every animated xform op of the prims a
  warp applies to (the prims of the changed tracks; every prim of the stage for a warp of
  the clip, :attr:`retime.plan.Scope.CLIP`: a stage is one clip), except the ops that are
  tracks of the asset. A warp of the whole stage also moves the arrays of each
  ``SkelAnimation`` that follow it (rotations, scales, blend shape weights: the writer leaves
  them out while its joint translations stay), and its translations with them where they hold
  no joint track: its joints share one set of sample times, so only one warp for all of them
  can move them.
  Composed values are read from the stage, so layer offsets, ``timeCodesPerSecond``
  rescaling and value clips are applied, and times are stage times.
- Time samples move to ``W(s)``. Where the warp bends between two samples a sample is added
  with the value the stage interpolates there (:meth:`retime.hermite.warp.TimeWarp.added_times`),
  so that the warp is linear between every two samples and the stage's own interpolation
  (linear, held, slerp for quaternions) plays ``x(W⁻¹(t))`` exactly.
- A spline is broken down at the same bends (``Ts.Spline.Breakdown``, which keeps its shape),
  then each knot moves to ``W(s)``; its slopes are divided and its tangent widths multiplied
  by the warp's rate on their side (a width is a time, a slope a value per time), so every
  segment is the same curve played at the new rate. Extrapolation is unchanged: the warp is
  the identity outside its knots.
- :func:`author` writes the results into the layer the writer authors into, at the path of the
  root layer's spec that holds the winning opinion (as the writer does for translate ops), or
  at the composed path as a stronger opinion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pxr import Sdf, Ts, Usd, UsdGeom

from ...hermite.warp import TimeWarp
from ...options import Limits
from ...plan import Scope, Warp
from ...track import LINEAR, Track
from . import authoring
from .keys import KeyContext
from .model import UsdDocument
from .skeleton import ARRAYS, animation_of
from .stage import root_spec_path

_ANIMATED = (Usd.ResolveInfoSourceTimeSamples, Usd.ResolveInfoSourceValueClips)


@dataclass(frozen=True)
class Warped:
    """One op's attribute moved through a warp: where to author it and its new opinion (time
    samples ``times`` and ``values``, or a ``spline``)."""

    path: Sdf.Path
    type_name: Sdf.ValueTypeName
    times: np.ndarray | None = None
    values: Sequence[Any] = ()
    spline: Ts.Spline | None = None


def _warps(
    changed: Sequence[Track], warps: Sequence[Warp | None]
) -> tuple[dict[str, TimeWarp], TimeWarp | None]:
    """The warp of each prim, and the one for the whole stage if there is one, from the
    warps of the ``changed`` tracks (``None`` for a track no warp moved)."""
    per_prim: dict[str, TimeWarp] = {}
    for track, warp in zip(changed, warps, strict=True):
        if warp is not None:
            if warp.scope in (Scope.CLIP, Scope.ASSET):
                return {}, warp.clock
            # a joint's track is named after its joint: the prim is its SkelAnimation
            per_prim[animation_of(track) or track.target] = warp.clock
    return per_prim, None


def collect(
    doc: UsdDocument,
    tracks: Sequence[Track],
    changed: Sequence[Track],
    warps: Sequence[Warp | None],
    limits: Limits,
) -> list[Warped]:
    """Every other animated xform op of the warped prims, moved through its prim's warp.

    ``tracks`` are all the tracks of the asset: the ops whose keys are tracks are moved by the
    operation itself and are left out here; the ops the reader only lists (a rotation kept as
    it is) are moved here. ``warps[k]`` is the warp that moved ``changed[k]``, or ``None``.
    Reads only: call it before anything is authored. An op that cannot be moved exactly (a
    value block among its samples, a spline that loops) stays as it is.
    """
    per_prim, everywhere = _warps(changed, warps)
    if everywhere is None and not per_prim:
        return []
    tracked: dict[str, set[str]] = {}
    for track in tracks:  # the ops whose keys are tracks, which the operation moves itself
        if track.unsupported:  # (a rotation op only reduce changes: moved here)
            continue
        source = track.source
        names = getattr(source, "attrs", None) or (getattr(source, "attr", None),)
        tracked.setdefault(track.target, set()).update(n for n in names if n)
    # a SkelAnimation's arrays that follow the warp: the writer has settled which (none while
    # its joint translations stay); translations that are no joint tracks move with them
    following: dict[str, set[str]] = {}
    for track in changed:
        if track.follows:
            following.setdefault(track.target, set()).add(track.label)
    # the animated attributes that are no xform ops (a camera's focal length), which the
    # reader lists as following their prim
    others: dict[str, list[str]] = {}
    for track in tracks:
        if track.follows and not track.label.startswith("xformOp:"):
            others.setdefault(track.target, []).append(track.label)
    joints = joint_animations(tracks)
    stage = doc.stage
    prims = (
        stage.TraverseAll()
        if everywhere is not None
        else (stage.GetPrimAtPath(p) for p in per_prim)
    )
    found: list[Warped] = []
    for prim in prims:
        path = str(prim.GetPath())
        warp = everywhere or per_prim[path]
        if prim.IsInstanceProxy():
            continue
        if prim.GetTypeName() == "SkelAnimation":
            names = following.get(path, set()) | (set() if path in joints else {"translations"})
            found.extend(_moved_arrays(prim, [a for a in ARRAYS if a in names], warp, doc, limits))
            continue
        seen = set(tracked.get(path, ()))
        ops = UsdGeom.Xformable(prim).GetOrderedXformOps() if prim.IsA(UsdGeom.Xformable) else []
        attrs = [op.GetAttr() for op in ops]
        attrs += [prim.GetAttribute(name) for name in others.get(path, ())]
        for attr in attrs:
            if attr.GetName() in seen:
                continue
            seen.add(attr.GetName())
            moved = _moved(attr, warp, doc, limits)
            if moved is not None:
                found.append(moved)
    return found


def joint_animations(tracks: Sequence[Track]) -> set[str]:
    """The SkelAnimation prims whose joint translations are among ``tracks``."""
    return {prim for prim in map(animation_of, tracks) if prim is not None}


def _moved_arrays(
    prim: Usd.Prim, names: Sequence[str], warp: TimeWarp, doc: UsdDocument, limits: Limits
) -> list[Warped]:
    """The animation's arrays ``names`` that are animated, each moved through ``warp``."""
    attrs = (prim.GetAttribute(name) for name in names)
    moved = (_moved(attr, warp, doc, limits) for attr in attrs if attr)
    return [m for m in moved if m is not None]


#: Why an op that follows its prim's warp stays as it is after all.
UNMOVED = (
    "kept as it is: a value block among its samples (or a looping spline) cannot be moved "
    "through the warp exactly"
)


def why_unmoved(doc: UsdDocument, track: Track, warp: Warp | None, limits: Limits) -> str | None:
    """Why the op of a track that ``follows`` its prim's ``warp`` cannot be moved through it
    (:data:`UNMOVED`), or ``None`` if :func:`collect` moves it."""
    attr = doc.stage.GetPrimAtPath(track.target).GetAttribute(track.label)
    if warp is None or not attr or _moved(attr, warp.clock, doc, limits) is None:
        return UNMOVED
    return None


def _target(attr: Usd.Attribute, doc: UsdDocument) -> Sdf.Path:
    """Where the writer authors ``attr``: the root layer's winning spec, else the attribute."""
    return root_spec_path(attr, doc.root) or attr.GetPath()


def _moved(attr: Usd.Attribute, warp: TimeWarp, doc: UsdDocument, limits: Limits) -> Warped | None:
    """``attr``'s opinion moved through ``warp``; ``None`` if it is not animated (or holds
    one sample, which no warp moves). Refuses more samples (or array values) than
    :attr:`Limits.max_samples` before reading them, as the reader does for tracks."""
    source = attr.GetResolveInfo(Usd.TimeCode.EarliestTime()).GetSource()
    if source == Usd.ResolveInfoSourceSpline:
        return _moved_spline(attr, warp, doc)
    if source not in _ANIMATED:
        return None
    context = KeyContext(doc.root, LINEAR, doc.path, limits)
    count = attr.GetNumTimeSamples()
    context.check_count(count, attr, "samples")
    if count < 2:
        return None
    times = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
    if attr.GetTypeName().isArray:  # joint rotations: an array a sample
        first = attr.Get(float(times[0]))
        context.check_count(count * len(first or ()), attr, "values")
    times = np.union1d(times, warp.added_times(times))
    values = [attr.Get(float(t)) for t in times]
    if any(v is None for v in values):
        return None  # a value block: the reader lists the op as one retime leaves alone
    return Warped(_target(attr, doc), attr.GetTypeName(), warp(times), values)


def _moved_spline(attr: Usd.Attribute, warp: TimeWarp, doc: UsdDocument) -> Warped | None:
    spline = attr.GetSpline()
    if spline.HasLoops():
        return None  # the reader lists a looping spline as one retime leaves alone
    knots = list(spline.GetKnots().values())
    if len(knots) < 2:
        return None
    for time in warp.added_times([k.GetTime() for k in knots]):
        spline.Breakdown(float(time))
    moved = Ts.Spline(spline.GetValueTypeName())
    moved.SetCurveType(spline.GetCurveType())
    moved.SetPreExtrapolation(spline.GetPreExtrapolation())
    moved.SetPostExtrapolation(spline.GetPostExtrapolation())
    for knot in spline.GetKnots().values():
        time = knot.GetTime()
        before = float(warp.rate(time, after=False))
        after = float(warp.rate(time, after=True))
        knot.SetTime(float(warp(time)))
        knot.SetPreTanSlope(knot.GetPreTanSlope() / before)
        knot.SetPostTanSlope(knot.GetPostTanSlope() / after)
        knot.SetPreTanWidth(knot.GetPreTanWidth() * before)
        knot.SetPostTanWidth(knot.GetPostTanWidth() * after)
        moved.SetKnot(knot)
    return Warped(_target(attr, doc), attr.GetTypeName(), spline=moved)


def author(layer: Sdf.Layer, warped: Sequence[Warped]) -> None:
    """Author every moved op into ``layer`` (inside the writer's ``Sdf.ChangeBlock``)."""
    for item in warped:
        if item.spline is not None:
            authoring.set_spline(layer, item.path, item.type_name, item.spline)
        else:
            assert item.times is not None
            authoring.set_samples(layer, item.path, item.type_name, item.times, item.values)
