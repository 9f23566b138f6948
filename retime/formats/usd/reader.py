"""Reading the transform animation of a composed USD stage into tracks.

Every prim of the stage is visited (``TraverseAll``: also overs, classes and inactive prims;
instance proxies are not editable and are left alone). Tracks are made of:

- the ``xformOpOrder`` entries of type ``translate`` (any suffix, any precision) and
  ``translateX/Y/Z``; an ``!invert!`` entry shares its forward op's attribute, so each
  attribute is read once;
- the translation row of a ``matrix4d xformOp:transform`` (Houdini's and Maya's usual op,
  Blender's with its "MAT" option), and the whole matrix as a track only ``reduce`` changes
  (path ``transform``);
- Euler rotation, orient and scale ops, as tracks only ``reduce`` changes
  (:attr:`retime.track.Track.reduce_only`: :func:`_reducible_op`);
- each joint whose translation moves in a ``SkelAnimation``'s ``translations``
  (:mod:`.skeleton`), found once however many skeletons bind it.

Other animated ops (inverted ones, an inverted matrix) and the joint rotations, scales and
blend shape weights are listed as tracks left alone, with the reason and their key
times (not their values), so that nothing animated goes unmentioned and ``inspect`` shows how
many keys each has. Keys are read by :mod:`.keys`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from ..._gc import collection_paused
from ...errors import RetimeError
from ...options import EULER, TRANSFORM, Limits
from ...track import CUBIC, KEY_BOUND, LINEAR, STEP, Track, key_problem
from ..base import Asset
from . import skeleton
from .keys import (
    MATRIX,
    OP_TYPES,
    STORED_AS,
    Array,
    KeyContext,
    Keys,
    ValueType,
    key_times,
    read_keys,
)
from .model import (
    AXES,
    EULER_OPS,
    SCALE_OPS,
    MatrixSource,
    OpSource,
    UsdDocument,
    axis_op_name,
    left_alone,
    split_token,
)
from .stage import guarded, open_stage


@dataclass(frozen=True)
class _Op:
    """One entry of ``xformOpOrder``: ``xformOp:KIND:SUFFIX``, maybe ``!invert!``."""

    position: int
    name: str
    kind: str  # translate, translateX, rotateXYZ, orient, scale, transform...
    axis: int | None  # translateX/Y/Z: 0-2; else None
    suffix: str
    inverted: bool

    @property
    def translates(self) -> bool:
        return self.kind.startswith("translate")


#: What each kind of op that retime does not change is, in glTF's words, for its listing.
_KEPT_PATHS = {"orient": "rotation", "scale": "scale", "transform": "translation"}


class _Context(KeyContext):
    """What every prim of one stage is read with: the key context and the parsed op order."""

    def __init__(
        self, root: Sdf.Layer, sample_interpolation: str, path: Path, limits: Limits
    ) -> None:
        super().__init__(root, sample_interpolation, path, limits)
        self._order: Vt.TokenArray | None = None
        self._ops: tuple[_Op, ...] = ()

    def ops(self, order: Vt.TokenArray, prim: Usd.Prim) -> tuple[_Op, ...]:
        """:func:`xform_ops` of a prim's order, kept while the next prims share it: most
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
            self._order, self._ops = order, xform_ops(order)
        return self._ops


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
        stage = open_stage(path, limits.allow_outside_paths)
        rates = _check_rates(stage, path)
        held = stage.GetInterpolationType() == Usd.InterpolationTypeHeld
        context = _Context(stage.GetRootLayer(), STEP if held else LINEAR, path, limits)
        with collection_paused():  # a stage gives a million short-lived Gf vectors
            tracks = [t for prim in stage.TraverseAll() for t in _prim_tracks(prim, context)]
        document = UsdDocument(path, stage, *rates, spec_paths=context.spec_paths)
    _check_keys([t for t in tracks if t.unsupported is None], path)
    return Asset(
        path=path,
        tracks=tracks,
        document=document,
        limits=limits,
        meters_per_unit=_meters_per_unit(stage, path),
        seconds_per_unit=1.0 / document.time_codes_per_second,
        frames_per_second=document.frames_per_second,
        hierarchy=skeleton.hierarchy_of(tracks),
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


def _check_keys(tracks: list[Track], file: Path) -> None:
    """Refuse keys that cannot be a track (NaN, repeated times, numbers beyond
    :data:`KEY_BOUND`), naming the first bad track.

    All tracks are checked in a few whole-file numpy passes; :func:`key_problem` words the
    error for the track that fails (one call per track was a tenth of reading 10,000 ops).
    The bound on chord slopes is checked as :func:`key_problem` does first: twice the largest
    value over the shortest interval.
    """
    if not tracks:
        return
    times = np.concatenate([t.times for t in tracks])
    values = np.abs(np.concatenate([t.values.ravel() for t in tracks]))
    starts = np.cumsum([t.keys for t in tracks])[:-1]
    gaps = np.diff(times)
    gaps[starts - 1] = np.inf  # the step from one track's last key to the next track's first
    with np.errstate(invalid="ignore"):
        largest = float(values.max()) if values.size else 0.0
        shortest = float(gaps.min()) if gaps.size else np.inf
        latest = float(np.abs(times).max())
    if (
        np.isfinite(largest)
        and np.isfinite(latest)
        and largest <= KEY_BOUND
        and latest <= KEY_BOUND
        and shortest >= 1 / KEY_BOUND
        and 2 * largest <= KEY_BOUND * shortest
    ):
        return
    for track in tracks:
        problem = key_problem(track.times, track.values)
        if problem:
            raise RetimeError(problem, file=file, where=f"{track.target}.{track.label}")


def xform_ops(order: Sequence[str]) -> tuple[_Op, ...]:
    """The ``xformOp:`` entries of an ``xformOpOrder``, in order."""
    ops = []
    for position, token in enumerate(order):
        name, inverted = split_token(token)
        parts = name.split(":")
        if len(parts) < 2 or parts[0] != "xformOp":
            continue
        kind, suffix = parts[1], ":".join(parts[2:])
        axis = AXES.index(kind[-1]) if kind in ("translateX", "translateY", "translateZ") else None
        ops.append(_Op(position, name, kind, axis, suffix, inverted))
    return tuple(ops)


def translate_ops(order: Sequence[str]) -> tuple[_Op, ...]:
    """The translate entries of an ``xformOpOrder``, in order."""
    return tuple(op for op in xform_ops(order) if op.translates)


def _prim_tracks(prim: Usd.Prim, context: _Context) -> Iterator[Track]:
    """Every track of one prim: its skeleton animation, its xform ops, then every other
    animated attribute, listed as kept."""
    context.enter(prim)
    read: set[str] = {"xformOpOrder"}
    if prim.GetTypeName() == "SkelAnimation":
        yield from skeleton.animation_tracks(prim, context)
        read.update(skeleton.ARRAYS)
    order = _order(prim, context)
    if order:
        ops = context.ops(order, prim)
        read.update(op.name for op in ops)
        yield from _op_tracks(prim, ops, context)
    yield from _other_attributes(prim, read, context)


def _order(prim: Usd.Prim, context: _Context) -> Vt.TokenArray | None:
    """The prim's ``xformOpOrder`` as ``Get()`` gives it: the default value (time samples
    are not read at the default time), from the root layer's spec where it holds the
    prim's every opinion (:attr:`KeyContext.flat`: 2 us instead of 5) and is a token
    array; anything else (a value block, values of another type) as the stage reads it."""
    if context.flat is not None:
        spec = context.root.GetAttributeAtPath(context.flat_path.AppendProperty("xformOpOrder"))
        if not spec or not spec.HasInfo("default"):
            return None
        order = spec.default
        if isinstance(order, Vt.TokenArray):
            return order
    order_attr = prim.GetAttribute("xformOpOrder")
    return order_attr.Get() if order_attr else None


def _others_animated(read: set[str], context: _Context) -> bool:
    """Whether the root layer's spec of a :attr:`KeyContext.flat` prim holds an attribute
    other than the ``read`` ones with more than one time sample or a spline: what
    :func:`_other_attributes` lists (a relationship holds neither). Its own check, on the
    composed attributes in their order, runs only then."""
    layer, path = context.root, context.flat_path
    # the spec's field of property names: a sixth of the cost of its ``properties`` map
    for name in context.flat.GetInfo("properties"):
        if name in read:
            continue
        prop = path.AppendProperty(name)
        if layer.GetNumTimeSamplesForPath(prop) > 1:
            return True
        spec = layer.GetAttributeAtPath(prop)
        if spec and spec.HasInfo("spline"):
            return True
    return False


#: Why an animated attribute that is no xform op is not a track.
OTHER_ATTRIBUTE = "animated, not a transform op: kept as it is, at its own times"
#: Why an animated xform op that ``xformOpOrder`` does not name is not a track.
UNORDERED_OP = "an xform op not in xformOpOrder (no part of the transform): kept as it is"


def _other_attributes(prim: Usd.Prim, read: set[str], context: _Context) -> Iterator[Track]:
    """The prim's animated attributes that are none of the ``read`` ones (a camera's focal
    length, a mesh's points, visibility...), each listed with why retime keeps it: retime
    changes translation, and says what it leaves, never drops it unmentioned."""
    if context.flat is not None and not _others_animated(read, context):
        return
    for name in prim.GetAuthoredPropertyNames():
        if name in read:
            continue
        attr = prim.GetAttribute(name)  # invalid for a relationship
        # (not ValueMightBeTimeVarying, which fails on a sample at a NaN time)
        if attr and (attr.GetNumTimeSamples() > 1 or attr.HasSpline()):
            reason = UNORDERED_OP if name.startswith("xformOp:") else OTHER_ATTRIBUTE
            times = key_times(attr, context)
            yield left_alone(
                str(prim.GetPath()), name, reason, "property", follows=True, times=times
            )


def _op_tracks(prim: Usd.Prim, ops: tuple[_Op, ...], context: _Context) -> Iterator[Track]:
    """The tracks of a prim's xform ops: translate ops (vector, single-axis runs), matrix
    ops, and every other animated op listed as kept."""
    seen: set[str] = set()
    for op in ops:
        if op.kind == "translate" and op.name not in seen:
            seen.add(op.name)
            yield from _vector_track(prim, op.name, context)
    for run in _axis_runs([op for op in ops if op.axis is not None]):
        yield from _axis_tracks(prim, run, seen, context)
    inverted = {op.name for op in ops if op.inverted}
    for op in ops:
        if op.translates or op.name in seen:
            continue
        seen.add(op.name)
        if op.kind == "transform" and op.name not in inverted:
            yield from _matrix_track(prim, op.name, context)
        elif op.kind in REDUCIBLE_OPS and op.name not in inverted:
            yield from _reducible_op(prim, op, context)
        else:
            yield from _kept_op(prim, op, context)


def _matrix_track(prim: Usd.Prim, name: str, context: _Context) -> Iterator[Track]:
    """The translation row of a ``matrix4d`` transform op as a track (row-vector matrices:
    the translation is the fourth row's first three numbers)."""
    attr = prim.GetAttribute(name)
    if not attr or attr.GetTypeName().cppTypeName != "GfMatrix4d":
        return
    keys = read_keys(attr, MATRIX, context)
    if isinstance(keys, str):
        yield left_alone(str(prim.GetPath()), name, keys, times=key_times(attr, context))
        return
    if keys is None:
        return
    matrices = keys.values
    bad = np.flatnonzero(~np.isfinite(matrices).all(axis=(1, 2)))
    if bad.size:
        raise RetimeError(
            f"key {bad[0]} (t={keys.times[bad[0]]:g}) has a non-finite matrix value",
            file=context.path,
            where=f"{prim.GetPath()}.{name}",
        )
    source = MatrixSource(
        prim=str(prim.GetPath()),
        attr=name,
        times=keys.times,
        matrices=matrices,
        root_spec=keys.root_spec,
        keys_in_root=keys.in_root,
    )
    yield Track(
        target=source.prim,
        path="translation",
        times=keys.times,
        values=np.ascontiguousarray(matrices[:, 3, :3]),
        interpolation=keys.interpolation,
        source=source,
        label=name,
        stored_as="float64",
    )
    if keys.times.size > 1:
        # the whole matrix, for reduce's fewest samples (retime.measures.matrices)
        yield Track(
            target=source.prim,
            path=TRANSFORM,
            times=keys.times,
            values=matrices.reshape(-1, 16),
            interpolation=keys.interpolation,
            source=replace(source, whole=True),
            label=name,
            stored_as="float64",
            unsupported=WHOLE_MATRIX,
            reduce_only=WHOLE_MATRIX,
        )


#: Why the whole-matrix track of a matrix op is kept by every operation but ``reduce``.
WHOLE_MATRIX = (
    "the whole matrix (rotation and scale too): only retime reduce changes it, to its fewest "
    "samples; the other operations change its translation row"
)


def _kept_op(prim: Usd.Prim, op: _Op, context: _Context) -> Iterator[Track]:
    """An animated op that retime keeps as it is (a rotation, a scale, an inverted matrix),
    listed with why."""
    attr = prim.GetAttribute(op.name)
    if not attr or not attr.ValueMightBeTimeVarying():
        return
    path = _KEPT_PATHS.get(op.kind, "rotation" if op.kind.startswith("rotate") else "")
    if op.kind == "transform":
        reason = "an inverted matrix op (!invert!): kept as it is"
    elif path:
        reason = f"{path} op: kept as it is (retime changes translation)"
    else:
        reason = f"{op.kind} op: kept as it is (not a translation)"
    times = key_times(attr, context)
    yield left_alone(
        str(prim.GetPath()), op.name, reason, path or "translation", follows=True, times=times
    )


#: The value type of an orient op (a quaternion, ``(x, y, z, w)`` as glTF's), by C++ type.
QUAT_TYPES = {
    "GfQuatd": ValueType("double", (4,), "orient op"),
    "GfQuatf": ValueType("float", (4,), "orient op"),
    "GfQuath": ValueType("half", (4,), "orient op"),
}
#: The ops :func:`_reducible_op` reads.
REDUCIBLE_OPS = EULER_OPS | SCALE_OPS | {"orient"}

#: Why a rotation or scale op is kept as it is by every operation but ``reduce``.
REDUCE_ONLY = (
    "{path} op: only retime reduce changes it (kept as it is: the other operations change "
    "translation)"
)


def _reducible_op(prim: Usd.Prim, op: _Op, context: _Context) -> Iterator[Track]:
    """An Euler rotation, orient or scale op as a track only ``reduce`` changes
    (:attr:`Track.reduce_only`; listed like :func:`_kept_op` for every other operation, and
    moved by ``even``'s warp of its prim as before).

    Euler angles (path ``euler``, degrees) read from time samples are unwrapped, channel by
    channel: a DCC that decomposes a matrix every frame writes 179.2 then -173.9 (Blender),
    and a whole turn more or less about one axis is the same rotation at that time, so the
    samples then lie on the short way between them that the motion took. An orient op is
    path ``rotation``: its quaternions ``(x, y, z, w)``, which pxr slerps between samples
    the shorter way, as glTF players do (measured: ``Attribute.Get`` halfway between q and
    -q' equals ``Gf.Slerp`` of q and q'). Keys no track can hold (NaN, more than
    :attr:`Limits.max_samples`, values of another shape) keep the op listed as it was, as
    every operation lists it."""
    attr = prim.GetAttribute(op.name)
    if not attr or not attr.ValueMightBeTimeVarying():
        return
    euler = op.kind in EULER_OPS
    single = op.kind in ("rotateX", "rotateY", "rotateZ", "scaleX", "scaleY", "scaleZ")
    components = 4 if op.kind == "orient" else 1 if single else 3
    op_type = _op_type(attr)
    if op.kind == "orient":
        op_type = QUAT_TYPES.get(attr.GetTypeName().cppTypeName)
    keys = None
    if op_type is not None and op_type.components == components:
        try:
            keys = read_keys(attr, op_type, context)
        except RetimeError:  # more keys than max_samples, values of another type: listed
            keys = None
    if not isinstance(keys, Keys) or keys.times.size < 2:
        yield from _kept_op(prim, op, context)
        return
    values = keys.values
    if euler and keys.interpolation != CUBIC:
        values = np.unwrap(values, period=360.0, axis=0)
    if key_problem(keys.times, values):
        yield from _kept_op(prim, op, context)
        return
    path = EULER if euler else "rotation" if op.kind == "orient" else "scale"
    axis = op.kind[-1] if single else None
    source = OpSource(
        prim=str(prim.GetPath()),
        attrs=(op.name,),
        axes=None if axis is None else (AXES.index(axis),),
        precision=op_type.precision,
        type_name=str(attr.GetTypeName()),
        spline=keys.spline,
        root_specs=(keys.root_spec,),
        keys_in_root=keys.in_root,
        loop=keys.loop,
        kind=op.kind,
    )
    reason = REDUCE_ONLY.format(path="scale" if path == "scale" else "rotation")
    yield Track(
        target=source.prim,
        path=path,
        times=keys.times,
        values=values,
        interpolation=keys.interpolation,
        in_slopes=keys.in_slopes,
        out_slopes=keys.out_slopes,
        source=source,
        label=op.name,
        stored_as=STORED_AS[source.precision],
        unsupported=reason,
        follows=True,
        reduce_only=reason,
        loop=keys.loop is not None,
    )


def _vector_track(prim: Usd.Prim, name: str, context: _Context) -> Iterator[Track]:
    """The track of a vector translate op; its type name is asked of pxr once (7 us a
    call)."""
    attr = prim.GetAttribute(name)
    if not attr:
        return
    type_name = attr.GetTypeName()
    op_type = OP_TYPES.get(type_name.cppTypeName)
    if op_type is None or op_type.components != 3:
        return
    keys = read_keys(attr, op_type, context)
    if isinstance(keys, str):
        yield left_alone(str(prim.GetPath()), name, keys, times=key_times(attr, context))
    elif keys is not None:
        source = OpSource(
            prim=str(prim.GetPath()),
            attrs=(name,),
            axes=None,
            precision=op_type.precision,
            type_name=str(type_name),
            spline=keys.spline,
            root_specs=(keys.root_spec,),
            keys_in_root=keys.in_root,
            loop=keys.loop,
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
    groups: dict[tuple, list[tuple[int, str, Keys]]] = {}
    for op in run:
        if op.name in seen:
            continue
        seen.add(op.name)
        attr = prim.GetAttribute(op.name)
        op_type = _op_type(attr)
        if op_type is None or op_type.components != 1:
            continue
        keys = read_keys(attr, op_type, context)
        if isinstance(keys, str):
            yield left_alone(str(prim.GetPath()), op.name, keys, times=key_times(attr, context))
        elif keys is not None:
            group = (*keys.kind(), op_type.precision, str(attr.GetTypeName()))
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
            loop=first.loop,
        )
        yield _track(source, _columns([keys for _, _, keys in members]), axis_label(source))


def _columns(parts: list[Keys]) -> Keys:
    """Single-axis keys with the same times as one multi-component set of keys."""
    first = parts[0]

    def stack(field: str) -> Array | None:
        if getattr(first, field) is None:
            return None
        return np.concatenate([getattr(p, field) for p in parts], axis=1)

    return Keys(
        first.times,
        stack("values"),
        first.interpolation,
        stack("in_slopes"),
        stack("out_slopes"),
        first.spline,
        loop=first.loop,
    )


def axis_label(source: OpSource) -> str:
    """``xformOp:translateX/Y/Z:suffix`` for a group of single-axis ops, else the op name."""
    if len(source.attrs) == 1:
        return source.attrs[0]
    return axis_op_name(source.attrs[0], "/".join(AXES[a] for a in source.axes or ()))


def _track(source: OpSource, keys: Keys, label: str) -> Track:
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
        stored_as=STORED_AS[source.precision],
        loop=keys.loop is not None,
    )


def _op_type(attr: Usd.Attribute) -> ValueType | None:
    if not attr:
        return None
    return OP_TYPES.get(attr.GetTypeName().cppTypeName)
