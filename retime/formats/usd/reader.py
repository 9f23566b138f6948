"""Reading the translate animation of a composed USD stage into tracks.

Every prim of the stage is visited (``TraverseAll``: also overs, classes and inactive prims;
instance proxies are not editable and are left alone). The ops are the ``xformOpOrder``
entries of type ``translate`` (any suffix, any precision) and ``translateX/Y/Z``; an
``!invert!`` entry shares its forward op's attribute, so each attribute is read once.

Keys are composed: times are stage time codes, with reference and sublayer offsets, scales and
``timeCodesPerSecond`` rescaling applied. They are read at the Sdf level from the layer that
holds the winning opinion, one ``GetInfo('timeSamples')`` per attribute mapped through that
layer's offset (about 4x faster than ``Usd.Attribute.Get`` per sample: docs/formats.md,
"Sdf and Usd API speeds"); value clips, which only the stage can resolve, go through
``Usd.Attribute.Get``.
"""

from __future__ import annotations

import contextlib
import gc
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pxr import Sdf, Ts, Usd, UsdGeom, Vt

from ...errors import RetimeError, opt
from ...options import Limits
from ...track import CUBIC, LINEAR, STEP, Track, key_problem
from ..base import Asset
from .model import AXES, DTYPES, OpSource, UsdDocument, axis_op_name, split_token
from .stage import guarded, in_root, open_stage, winning_spec

Array = NDArray[np.float64]

#: Value type of a translate op -> (precision, components), keyed by the C++ type name so
#: that role names (``vector3d``, ``point3f``) are accepted like ``double3`` and ``float3``.
_OP_TYPES = {
    "GfVec3d": ("double", 3),
    "GfVec3f": ("float", 3),
    "GfVec3h": ("half", 3),
    "double": ("double", 1),
    "float": ("float", 1),
    "GfHalf": ("half", 1),
}

#: The Vt array that turns a list of sample values into one buffer (docs/formats.md, "Sdf and
#: Usd API speeds": ``np.asarray(Vt.Vec3dArray(values))`` is 6-17x faster than ``np.array``).
_VT_ARRAYS = {
    ("double", 3): Vt.Vec3dArray,
    ("float", 3): Vt.Vec3fArray,
    ("half", 3): Vt.Vec3hArray,
    ("double", 1): Vt.DoubleArray,
    ("float", 1): Vt.FloatArray,
    ("half", 1): Vt.HalfArray,
}


_STORED_AS = {precision: np.dtype(dtype).name for precision, dtype in DTYPES.items()}


@dataclass(frozen=True)
class _Keys:
    """The composed keys of one attribute, values ``(n, components)``."""

    times: Array
    values: Array
    interpolation: str
    in_slopes: Array | None = None
    out_slopes: Array | None = None
    spline: bool = False
    root_spec: str | None = None  # OpSource.root_specs
    in_root: bool = False  # OpSource.keys_in_root

    def kind(self) -> tuple[bytes, str, bool]:
        """What single-axis ops must share to form one track: key times and curve kind."""
        return self.times.tobytes(), self.interpolation, self.spline


@dataclass(frozen=True)
class _Op:
    """One translate entry of ``xformOpOrder``."""

    position: int
    name: str
    axis: int | None  # None: a vector op; 0-2: translateX/Y/Z
    suffix: str
    inverted: bool


class _Context:
    """What every op of one stage is read with."""

    def __init__(
        self, root: Sdf.Layer, sample_interpolation: str, path: Path, limits: Limits
    ) -> None:
        self.root = root
        self.sample_interpolation = sample_interpolation  # LINEAR, or STEP if samples are held
        self.path = path
        self.limits = limits
        self._order: Vt.TokenArray | None = None
        self._ops: tuple[_Op, ...] = ()

    def translate_ops(self, order: Vt.TokenArray, prim: Usd.Prim) -> tuple[_Op, ...]:
        """:func:`translate_ops` of a prim's order, kept while the next prims share it: most
        prims of a scene do, and comparing two orders (in C++) is 25 times cheaper than
        turning one into Python strings."""
        if self._order is None or type(order) is not type(self._order) or order != self._order:
            if not all(isinstance(token, str) for token in order):
                # a corrupt or hand-edited file: xformOpOrder of numbers, say
                raise RetimeError(
                    f"xformOpOrder holds {type(order).__name__} values, not op names",
                    file=self.path,
                    where=str(prim.GetPath()),
                )
            self._order, self._ops = order, translate_ops(order)
        return self._ops

    def check_count(self, count: int, attr: Usd.Attribute) -> None:
        """Refuse an attribute with more keys than :attr:`Limits.max_samples` before they
        are read: a hostile file can hold more than memory does."""
        if count > self.limits.max_samples:
            raise RetimeError(
                f"{count} keys, more than {opt('max_samples')} ({self.limits.max_samples})",
                file=self.path,
                where=str(attr.GetPath()),
            )


def read(path: Path, limits: Limits | None = None) -> Asset:
    """Open the stage at ``path`` and read every animated translate op as a track.

    Ops with one key are tracks too (``smooth`` reports and skips them), and so are ops
    animated in a way retime leaves alone (a value block among the samples, a spline with
    loops or jumps), with ``unsupported`` saying why; ops without time samples or a spline
    are not animated and are not tracks. Raises :class:`RetimeError` for a stage that does
    not open completely and for keys that cannot be a track (NaN, repeated times).
    """
    limits = limits or Limits()
    with guarded(path, "cannot read USD"):
        stage = open_stage(path)
        rates = _check_rates(stage, path)
        held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
        context = _Context(stage.GetRootLayer(), STEP if held else LINEAR, path, limits)
        with _collection_paused():
            tracks = [t for prim in stage.TraverseAll() for t in _prim_tracks(prim, context)]
        document = UsdDocument(path, stage, *rates)
    _check_keys([t for t in tracks if t.unsupported is None], path)
    return Asset(
        path=path,
        tracks=tracks,
        document=document,
        limits=limits,
        meters_per_unit=_meters_per_unit(stage, path),
        seconds_per_unit=1.0 / document.time_codes_per_second,
        frames_per_second=document.frames_per_second,
    )


def _meters_per_unit(stage: Usd.Stage, path: Path) -> float:
    """The stage's ``metersPerUnit``, refused unless positive and finite (tolerances in
    metres are divided by it)."""
    unit = UsdGeom.GetStageMetersPerUnit(stage)
    if not (math.isfinite(unit) and unit > 0):
        raise RetimeError(f"metersPerUnit is {unit}: it must be a positive number", file=path)
    return unit


def _check_rates(stage: Usd.Stage, path: Path) -> tuple[float, float]:
    """The stage's ``timeCodesPerSecond`` and ``framesPerSecond``, refused unless both are
    positive and finite: the frame length divides one by the other, and USD itself accepts
    ``timeCodesPerSecond = 0``, negative or NaN (framesPerSecond 0 is a parse error)."""
    rates = stage.GetTimeCodesPerSecond(), stage.GetFramesPerSecond()
    for name, rate in zip(("timeCodesPerSecond", "framesPerSecond"), rates, strict=True):
        if not (math.isfinite(rate) and rate > 0):
            raise RetimeError(f"{name} is {rate}: it must be a positive number", file=path)
    return rates


@contextlib.contextmanager
def _collection_paused() -> Iterator[None]:
    """No cyclic garbage collection while the prims are read.

    Each attribute's samples arrive as a dict of Gf vectors, a million short-lived objects
    for a large stage; the collector's passes over them (and over the tracks kept) find
    nothing and cost a seventh of reading 10,000 prims.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _check_keys(tracks: list[Track], file: Path) -> None:
    """Refuse keys that cannot be a track (NaN, repeated times), naming the first bad track.

    All tracks are checked in a few whole-file numpy passes; :func:`key_problem` words the
    error for the track that fails (one call per track was a tenth of reading 10,000 ops).
    """
    if not tracks:
        return
    times = np.concatenate([t.times for t in tracks])
    values_ok = np.isfinite(np.concatenate([t.values.ravel() for t in tracks])).all()
    starts = np.cumsum([t.keys for t in tracks])[:-1]
    rising = np.diff(times) > 0
    rising[starts - 1] = True  # the step from one track's last key to the next track's first
    if values_ok and np.isfinite(times).all() and rising.all():
        return
    for track in tracks:
        problem = key_problem(track.times, track.values)
        if problem:
            raise RetimeError(problem, file=file, where=f"{track.target}.{track.label}")


def translate_ops(order: Sequence[str]) -> tuple[_Op, ...]:
    """The translate entries of an ``xformOpOrder``, in order."""
    ops = []
    for position, token in enumerate(order):
        name, inverted = split_token(token)
        parts = name.split(":")
        if len(parts) < 2 or parts[0] != "xformOp":
            continue
        kind, suffix = parts[1], ":".join(parts[2:])
        if kind == "translate":
            ops.append(_Op(position, name, None, suffix, inverted))
        elif kind in ("translateX", "translateY", "translateZ"):
            ops.append(_Op(position, name, AXES.index(kind[-1]), suffix, inverted))
    return tuple(ops)


def _prim_tracks(prim: Usd.Prim, context: _Context) -> Iterator[Track]:
    order_attr = prim.GetAttribute("xformOpOrder")
    order = order_attr.Get() if order_attr else None
    if not order:
        return
    seen: set[str] = set()
    ops = context.translate_ops(order, prim)
    for op in ops:
        if op.axis is None and op.name not in seen:
            seen.add(op.name)
            yield from _vector_track(prim, op.name, context)
    for run in _axis_runs([op for op in ops if op.axis is not None]):
        yield from _axis_tracks(prim, run, seen, context)


def _vector_track(prim: Usd.Prim, name: str, context: _Context) -> Iterator[Track]:
    attr = prim.GetAttribute(name)
    op_type = _op_type(attr)
    if op_type is None or op_type[1] != 3:
        return
    keys = _read_keys(attr, op_type, context)
    if isinstance(keys, str):
        yield _left_alone(prim, name, keys)
    elif keys is not None:
        source = OpSource(
            prim=str(prim.GetPath()),
            attrs=(name,),
            axes=None,
            precision=op_type[0],
            type_name=str(attr.GetTypeName()),
            spline=keys.spline,
            root_specs=(keys.root_spec,),
            keys_in_root=keys.in_root,
        )
        yield _track(source, keys, name)


def _axis_runs(ops: list[_Op]) -> Iterator[list[_Op]]:
    """Single-axis ops that may form one vector: adjacent in the order, same suffix, forward.

    Translations commute, so adjacent ``translateZ, translateX, translateY`` are one
    translation; a rotate between two of them, an inverted op or another suffix splits them.
    """
    run: list[_Op] = []
    for op in ops:
        if run and (
            op.position != run[-1].position + 1
            or op.suffix != run[-1].suffix
            or op.inverted
            or run[-1].inverted
            or op.axis in {o.axis for o in run}
        ):
            yield run
            run = []
        run.append(op)
    if run:
        yield run


def _axis_tracks(
    prim: Usd.Prim, run: list[_Op], seen: set[str], context: _Context
) -> Iterator[Track]:
    """One track per set of ops in ``run`` that share key times, curve kind and precision."""
    groups: dict[tuple, list[tuple[int, str, _Keys]]] = {}
    for op in run:
        if op.name in seen:
            continue
        seen.add(op.name)
        attr = prim.GetAttribute(op.name)
        op_type = _op_type(attr)
        if op_type is None or op_type[1] != 1:
            continue
        keys = _read_keys(attr, op_type, context)
        if isinstance(keys, str):
            yield _left_alone(prim, op.name, keys)
        elif keys is not None:
            group = (*keys.kind(), op_type[0], str(attr.GetTypeName()))
            groups.setdefault(group, []).append((op.axis, op.name, keys))
    for group, members in groups.items():
        members.sort(key=lambda member: member[0])
        first = members[0][2]
        source = OpSource(
            prim=str(prim.GetPath()),
            attrs=tuple(name for _, name, _ in members),
            axes=tuple(axis for axis, _, _ in members),
            precision=group[-2],
            type_name=group[-1],
            spline=first.spline,
            root_specs=tuple(keys.root_spec for _, _, keys in members),
            keys_in_root=all(keys.in_root for _, _, keys in members),
        )
        yield _track(source, _columns([keys for _, _, keys in members]), axis_label(source))


def _columns(parts: list[_Keys]) -> _Keys:
    """Single-axis keys with the same times as one multi-component set of keys."""
    first = parts[0]

    def stack(field: str) -> Array | None:
        if getattr(first, field) is None:
            return None
        return np.concatenate([getattr(p, field) for p in parts], axis=1)

    return _Keys(
        first.times,
        stack("values"),
        first.interpolation,
        stack("in_slopes"),
        stack("out_slopes"),
        first.spline,
    )


def axis_label(source: OpSource) -> str:
    """``xformOp:translateX/Y/Z:suffix`` for a group of single-axis ops, else the op name."""
    if len(source.attrs) == 1:
        return source.attrs[0]
    return axis_op_name(source.attrs[0], "/".join(AXES[a] for a in source.axes or ()))


def _left_alone(prim: Usd.Prim, label: str, reason: str) -> Track:
    """An animated op that is not a curve retime can smooth: listed, with why, never written."""
    return Track(
        target=str(prim.GetPath()),
        path="translation",
        times=np.empty(0),
        values=np.empty((0, 3)),
        label=label,
        unsupported=reason,
    )


def _track(source: OpSource, keys: _Keys, label: str) -> Track:
    return Track(
        target=source.prim,
        path="translation",
        times=keys.times,
        values=keys.values,
        interpolation=keys.interpolation,
        in_slopes=keys.in_slopes,
        out_slopes=keys.out_slopes,
        source=source,
        label=label,
        stored_as=_STORED_AS[source.precision],
    )


def _op_type(attr: Usd.Attribute) -> tuple[str, int] | None:
    if not attr:
        return None
    return _OP_TYPES.get(attr.GetTypeName().cppTypeName)


VALUE_BLOCK = "time samples include a value block"
SPLINE_SHAPE = "a spline with loops, value blocks or jumps"


def _read_keys(
    attr: Usd.Attribute, op_type: tuple[str, int], context: _Context
) -> _Keys | str | None:
    """The composed keys of ``attr``; ``None`` if it is not animated; a reason (``str``) if
    it is animated in a way retime leaves alone."""
    source = attr.GetResolveInfo(Usd.TimeCode.EarliestTime()).GetSource()
    found = winning_spec(attr)
    path = in_root(found, attr.GetPath(), context.root)
    root_spec = None if path is None else str(path)
    if source == Usd.ResolveInfoSourceSpline:
        keys = _spline_keys(attr.GetSpline(), attr, context)
        return SPLINE_SHAPE if keys is None else replace(keys, root_spec=root_spec)
    if source == Usd.ResolveInfoSourceTimeSamples:
        if found is not None:
            context.check_count(found[0].layer.GetNumTimeSamplesForPath(found[0].path), attr)
        samples = _layer_samples(found, op_type, attr, context)
        in_root_samples = samples is not None and root_spec is not None
    elif source == Usd.ResolveInfoSourceValueClips:
        samples, in_root_samples = None, False
    else:
        return None
    if samples is None:
        context.check_count(attr.GetNumTimeSamples(), attr)
        samples = _stage_samples(attr, op_type, context)
    if samples is None or isinstance(samples, str):
        return samples
    return _Keys(
        *samples, context.sample_interpolation, root_spec=root_spec, in_root=in_root_samples
    )


def _layer_samples(
    found: tuple[Sdf.AttributeSpec, Sdf.LayerOffset] | None,
    op_type: tuple[str, int],
    attr: Usd.Attribute,
    context: _Context,
) -> tuple[Array, Array] | None:
    """Samples of the winning layer, times mapped to the stage; ``None`` to ask the stage."""
    if found is None:
        return None
    spec, offset = found
    samples = spec.GetInfo("timeSamples")  # {layer time: value}, in time order
    times = np.fromiter(samples.keys(), np.float64, len(samples))
    if not offset.IsIdentity():
        times = times * offset.scale + offset.offset  # Sdf.LayerOffset * t, vectorised
    values = _as_array(list(samples.values()), op_type, attr, context)
    if values is None:
        return None
    return times, values


def _stage_samples(
    attr: Usd.Attribute, op_type: tuple[str, int], context: _Context
) -> tuple[Array, Array] | str | None:
    """Samples as the stage resolves them, one ``Get`` per time (value clips); ``None`` if
    there are none, :data:`VALUE_BLOCK` if one is blocked."""
    times = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
    if times.size == 0:
        return None
    values = [attr.Get(float(t)) for t in times]
    if any(v is None for v in values):  # a value block
        return VALUE_BLOCK
    array = _as_array(values, op_type, attr, context)
    return VALUE_BLOCK if array is None else (times, array)


def _as_array(
    values: list, op_type: tuple[str, int], attr: Usd.Attribute, context: _Context
) -> Array | None:
    """Sample values as ``(n, components)`` float64; ``None`` if a sample is a value block.

    Raises :class:`RetimeError` for a sample that is not a number or vector of the op's
    size (a string where a time sample belongs, in a hand-edited or corrupt file)."""
    try:
        array = np.asarray(_VT_ARRAYS[op_type](values), dtype=np.float64)
    except TypeError:  # a value block, or values of another type than the op's
        if any(isinstance(v, Sdf.ValueBlock) for v in values):
            return None
        try:
            array = np.array([np.asarray(v, dtype=np.float64) for v in values])
            return array.reshape(len(values), op_type[1])
        except (TypeError, ValueError):
            kinds = sorted({type(v).__name__ for v in values})
            raise RetimeError(
                f"time samples hold {', '.join(kinds)} values, not the "
                f"{op_type[1]} number(s) of a {attr.GetTypeName()} translate op",
                file=context.path,
                where=str(attr.GetPath()),
            ) from None
    return array.reshape(len(values), op_type[1])


def _spline_keys(spline: Ts.Spline, attr: Usd.Attribute, context: _Context) -> _Keys | None:
    """The knots of a spline (already in stage time: ``GetSpline`` applies the offsets).

    Splines with loops, value blocks or dual-valued knots (jumps) are not a simple keyed curve
    and are left alone. Held / linear / curve segments give STEP / LINEAR / CUBIC tracks; the
    slopes of a linear segment are its chord slope, which makes the Hermite form exact.
    """
    if spline.HasLoops() or spline.HasValueBlocks():
        return None
    context.check_count(len(spline.GetKnots()), attr)
    knots = list(spline.GetKnots().values())
    if not knots or any(k.IsDualValued() for k in knots):
        return None
    times = np.array([k.GetTime() for k in knots], dtype=np.float64)
    values = np.array([[k.GetValue()] for k in knots], dtype=np.float64)
    segments = [k.GetNextInterpolation() for k in knots[:-1]]
    if segments and all(s == Ts.InterpHeld for s in segments):
        return _Keys(times, values, STEP, spline=True)
    if all(s == Ts.InterpLinear for s in segments):
        return _Keys(times, values, LINEAR, spline=True)
    in_slopes = np.array([[k.GetPreTanSlope()] for k in knots], dtype=np.float64)
    out_slopes = np.array([[k.GetPostTanSlope()] for k in knots], dtype=np.float64)
    for i, segment in enumerate(segments):
        if segment == Ts.InterpLinear:
            chord = (values[i + 1] - values[i]) / (times[i + 1] - times[i])
            out_slopes[i] = in_slopes[i + 1] = chord
    return _Keys(times, values, CUBIC, in_slopes, out_slopes, spline=True)
