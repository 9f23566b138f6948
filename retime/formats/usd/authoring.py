"""Sdf-level authoring of one attribute: time samples, a Hermite spline, a token list.

Everything here edits a layer directly, inside the caller's ``Sdf.ChangeBlock``: there
``layer.SetTimeSample`` is about 4x faster than ``Usd.Attribute.Set`` per sample, and
``SetInfo('timeSamples', dict)`` raises (docs/formats.md, "Sdf and Usd API speeds").
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray
from pxr import Sdf, Ts, Vt

from .model import LOOP_MODES

Array = NDArray[np.float64]


def attribute_spec(
    layer: Sdf.Layer,
    path: Sdf.Path,
    type_name: Sdf.ValueTypeName,
    variability: Sdf.Variability = Sdf.VariabilityVarying,
) -> Sdf.AttributeSpec:
    """The layer's spec at ``path``, created (with ``over`` prims above it) if missing."""
    spec = layer.GetAttributeAtPath(path)
    if spec:
        return spec
    prim_path = path.GetPrimOrPrimVariantSelectionPath()
    prim = layer.GetPrimAtPath(prim_path) or Sdf.CreatePrimInLayer(layer, prim_path)
    return Sdf.AttributeSpec(prim, path.name, type_name, variability)


def set_samples(
    layer: Sdf.Layer,
    path: Sdf.Path,
    type_name: Sdf.ValueTypeName,
    times: Array,
    values: Iterable[object],
) -> None:
    """Replace the attribute's time samples (and any spline beside them) with these."""
    spec = attribute_spec(layer, path, type_name)
    for key in ("timeSamples", "spline"):
        if spec.HasInfo(key):
            spec.ClearInfo(key)
    add_samples(layer, path, times, values)


def add_samples(layer: Sdf.Layer, path: Sdf.Path, times: Array, values: Iterable[object]) -> None:
    """Author these time samples on an existing attribute spec, keeping its other samples.

    ``values`` are of the attribute's own type (``Gf.Vec3f`` for ``float3``; plain floats are
    stored as the attribute's scalar type), so values read from the file go back bit for bit.
    """
    for time, value in zip(times.tolist(), values, strict=True):
        layer.SetTimeSample(path, time, value)


#: Ts's interpolation of the segment after a knot, per track interpolation.
_INTERP = {"CUBICSPLINE": "InterpCurve", "LINEAR": "InterpLinear", "STEP": "InterpHeld"}


def hermite_spline(
    precision: str,
    times: Array,
    values: Array,
    in_slopes: Array,
    out_slopes: Array,
    interpolation: str = "CUBICSPLINE",
    loop: str | None = None,
) -> Ts.Spline:
    """A Ts spline of curve type Hermite through the keys with these per-side slopes.

    Slopes are value per time code (``preTanSlope`` entering a knot, ``postTanSlope``
    leaving it), so the spline is eq. 8 exactly (docs/method.md, "File conventions"); every
    knot's segment is a curve (the Ts default is held), or, for LINEAR and STEP keys, a
    straight or held segment (the slopes are then unused). Extrapolation stays held, like
    the keys' clamped ends; a ``loop`` repeats the knots before and after them, in that
    mode (``retime.formats.usd.keys.LOOP_MODES``: ``reset`` starts each repeat at the first
    knot's value, as a glTF player repeats a clip; ``repeat`` adds the last knot's
    difference from the first at every repeat).
    """
    spline = Ts.Spline(precision)
    spline.SetCurveType(Ts.CurveTypeHermite)
    if loop is not None:
        mode = getattr(Ts, LOOP_MODES[loop])
        spline.SetPreExtrapolation(Ts.Extrapolation(mode))
        spline.SetPostExtrapolation(Ts.Extrapolation(mode))
    knot = Ts.Knot(precision, nextInterp=getattr(Ts, _INTERP[interpolation]))
    # pxr's Python API has no bulk knot construction (Ts.KnotMap has no constructor from
    # knots; usda text parsed by Sdf is slower still), so this is five calls a knot, the
    # floor: SetKnot copies, so one knot edited per key (half the cost of a new Ts.Knot
    # each), its methods bound once (a sixth less than looking them up per key).
    set_time, set_value = knot.SetTime, knot.SetValue
    set_pre, set_post, add = knot.SetPreTanSlope, knot.SetPostTanSlope, spline.SetKnot
    for t, v, pre, post in zip(
        times.tolist(), values.tolist(), in_slopes.tolist(), out_slopes.tolist(), strict=True
    ):
        set_time(t)
        set_value(v)
        set_pre(pre)
        set_post(post)
        add(knot)
    return spline


def set_spline(
    layer: Sdf.Layer, path: Sdf.Path, type_name: Sdf.ValueTypeName, spline: Ts.Spline
) -> None:
    """Give the attribute this spline and drop its time samples (samples would win)."""
    spec = attribute_spec(layer, path, type_name)
    if spec.HasInfo("timeSamples"):
        spec.ClearInfo("timeSamples")
    spec.SetInfo("spline", spline)


def set_tokens(layer: Sdf.Layer, path: Sdf.Path, tokens: Sequence[str]) -> None:
    """Author a uniform ``token[]`` default (``xformOpOrder``)."""
    spec = attribute_spec(layer, path, Sdf.ValueTypeNames.TokenArray, Sdf.VariabilityUniform)
    spec.default = Vt.TokenArray(list(tokens))


def remove_property(layer: Sdf.Layer, path: Sdf.Path) -> None:
    """Remove the layer's spec of a property, if it has one."""
    prim = layer.GetPrimAtPath(path.GetPrimOrPrimVariantSelectionPath())
    if prim and path.name in prim.properties:
        prim.RemoveProperty(prim.properties[path.name])
