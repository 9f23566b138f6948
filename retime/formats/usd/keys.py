"""Reading the composed keys of one attribute: time samples, value clips or a Ts spline.

Keys are composed: times are stage time codes, with reference and sublayer offsets, scales and
``timeCodesPerSecond`` rescaling applied. They are read at the Sdf level from the layer that
holds the winning opinion, one ``GetInfo('timeSamples')`` per attribute mapped through that
layer's offset (about 4x faster than ``Usd.Attribute.Get`` per sample: docs/formats.md,
"Sdf and Usd API speeds"); value clips, which only the stage can resolve, go through
``Usd.Attribute.Get``. Values may be vectors and numbers (translate ops), matrices
(``xformOp:transform``) or arrays of vectors (joint translations).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pxr import Sdf, Ts, Usd, Vt

from ...errors import RetimeError, opt
from ...options import Limits
from ...track import CUBIC, LINEAR, STEP
from .model import DTYPES, LOOP_MODES
from .stage import in_root, winning_spec

Array = NDArray[np.float64]


class KeyContext:
    """What every attribute of one stage is read with."""

    def __init__(
        self, root: Sdf.Layer, sample_interpolation: str, path: Path, limits: Limits
    ) -> None:
        self.root = root
        self.sample_interpolation = sample_interpolation  # LINEAR, or STEP if samples are held
        self.path = path
        self.limits = limits
        #: The root layer's spec of the prim being read (:meth:`enter`) when it holds every
        #: opinion of that prim, else ``None``.
        self.flat: Sdf.PrimSpec | None = None
        self._clipped: list[Sdf.Path] = []  # prims with value clips, which their subtree has
        self.flat_path: Sdf.Path | None = None  # the path of the prim being read
        #: the root layer's attribute paths read from, by their text (UsdDocument.spec_paths)
        self.spec_paths: dict[str, Sdf.Path] = {}

    def enter(self, prim: Usd.Prim) -> Sdf.PrimSpec | None:
        """Note which prim is read next, and whether its attributes can be read from the
        root layer's spec alone (:attr:`flat`); prims come in namespace order
        (``TraverseAll``), parents first.

        They can when the prim's stack is one spec, the root layer's at the prim's own path
        (no sublayer, reference, payload, inherit, specialize or variant gives an opinion,
        and no session layer), and no value clips apply (``clips`` on the prim or a parent).
        Its attribute values are then that spec's, without offsets: the reading skips the
        resolve source and the property stack of every attribute (about 20 us a prim of
        pxr calls, 0.2 s of a 10,000-prim stage). Any other prim is read through the stage.
        """
        path = prim.GetPath()
        clipped = any(path.HasPrefix(parent) for parent in self._clipped)
        stack = prim.GetPrimStack()
        spec = stack[0] if len(stack) == 1 else None
        if spec is None or spec.layer != self.root or spec.path != path:
            if not clipped and prim.HasAuthoredMetadata("clips"):
                self._clipped.append(path)
            self.flat = None
        elif clipped or spec.HasInfo("clips"):
            self._clipped.append(path)
            self.flat = None
        else:
            self.flat = spec
        self.flat_path = path
        return self.flat

    def flat_spec(self, attr: Usd.Attribute) -> bool:
        """Whether ``attr`` is of the prim :meth:`enter` found :attr:`flat`."""
        return self.flat is not None and attr.GetPrimPath() == self.flat_path

    def check_count(self, count: int, attr: Usd.Attribute, what: str = "keys") -> None:
        """Refuse an attribute with more keys (or array values) than
        :attr:`Limits.max_samples` before they are read: a hostile file can hold more than
        memory does."""
        if count > self.limits.max_samples:
            raise RetimeError(
                f"{count} {what}, more than {opt('max_samples')} ({self.limits.max_samples})",
                file=self.path,
                where=str(attr.GetPath()),
            )


@dataclass(frozen=True)
class ValueType:
    """What one sample of an attribute is: its precision and the shape of its value.

    ``shape`` is ``(3,)`` for a vector op, ``(1,)`` for a single-axis op, ``(4, 4)`` for a
    matrix op and ``(None, 3)`` for an array of vectors (joint translations), whose length
    is the file's; ``name`` is what the attribute is, for errors.
    """

    precision: str
    shape: tuple[int | None, ...]
    name: str

    @property
    def components(self) -> int:
        return int(self.shape[-1]) if len(self.shape) == 2 else int(self.shape[0])


#: Value type of a translate op, keyed by the C++ type name so that role names
#: (``vector3d``, ``point3f``) are accepted like ``double3`` and ``float3``.
OP_TYPES = {
    "GfVec3d": ValueType("double", (3,), "translate op"),
    "GfVec3f": ValueType("float", (3,), "translate op"),
    "GfVec3h": ValueType("half", (3,), "translate op"),
    "double": ValueType("double", (1,), "translate op"),
    "float": ValueType("float", (1,), "translate op"),
    "GfHalf": ValueType("half", (1,), "translate op"),
}
MATRIX = ValueType("double", (4, 4), "matrix4d transform op")

#: The Vt array that turns a list of sample values into one buffer (docs/formats.md, "Sdf and
#: Usd API speeds": ``np.asarray(Vt.Vec3dArray(values))`` is 6-17x faster than ``np.array``).
_VT_ARRAYS = {
    ("double", (3,)): Vt.Vec3dArray,
    ("float", (3,)): Vt.Vec3fArray,
    ("half", (3,)): Vt.Vec3hArray,
    ("double", (1,)): Vt.DoubleArray,
    ("float", (1,)): Vt.FloatArray,
    ("half", (1,)): Vt.HalfArray,
    ("double", (4, 4)): Vt.Matrix4dArray,
    # orient ops: (x, y, z, w) per sample, as numpy sees a Vt quaternion array (and glTF)
    ("double", (4,)): Vt.QuatdArray,
    ("float", (4,)): Vt.QuatfArray,
    ("half", (4,)): Vt.QuathArray,
}


STORED_AS = {precision: np.dtype(dtype).name for precision, dtype in DTYPES.items()}


@dataclass(frozen=True)
class Keys:
    """The composed keys of one attribute, values ``(n, *shape)`` of its :class:`ValueType`."""

    times: Array
    values: Array
    interpolation: str
    in_slopes: Array | None = None
    out_slopes: Array | None = None
    spline: bool = False
    root_spec: str | None = None  # OpSource.root_specs
    in_root: bool = False  # OpSource.keys_in_root
    loop: str | None = None  # OpSource.loop

    def kind(self) -> tuple[bytes, str, bool, str | None]:
        """What single-axis ops must share to form one track: key times, curve kind and how
        it repeats."""
        return self.times.tobytes(), self.interpolation, self.spline, self.loop


def _check_size(
    spec: Sdf.AttributeSpec, op_type: ValueType, attr: Usd.Attribute, context: KeyContext
) -> None:
    """Refuse too many samples before they are read; for arrays, too many values, judged by
    the length of the first sample (every sample must have that length)."""
    layer, path = spec.layer, spec.path
    count = layer.GetNumTimeSamplesForPath(path)
    context.check_count(count, attr)
    if op_type.shape[0] is None and count:
        first = layer.QueryTimeSample(path, layer.ListTimeSamplesForPath(path)[0])
        length = len(first) if hasattr(first, "__len__") else 1
        context.check_count(count * length, attr, "values")


VALUE_BLOCK = "time samples include a value block"
SPLINE_SHAPE = "a spline with loops, value blocks or jumps"


def _loop_mode(spline: Ts.Spline) -> str | bool | None:
    """How ``spline`` repeats after its last knot (:data:`LOOP_MODES`), ``None`` if it does
    not, ``False`` if it loops in a way retime leaves alone: inner loops (a copy without
    the extrapolation still has loops: asked without pxr's deprecation warning for inner
    loops) or oscillation."""
    if not spline.HasLoops():
        return None
    held = Ts.Spline(spline)
    held.SetPreExtrapolation(Ts.Extrapolation(Ts.ExtrapHeld))
    held.SetPostExtrapolation(Ts.Extrapolation(Ts.ExtrapHeld))
    if held.HasLoops():
        return False
    names = {getattr(Ts, mode): name for name, mode in LOOP_MODES.items()}
    ends = (spline.GetPreExtrapolation().mode, spline.GetPostExtrapolation().mode)
    found = {names.get(m, "other") for m in ends if Ts.Extrapolation(m).IsLooping()}
    return found.pop() if len(found) == 1 and "other" not in found else False


def read_keys(attr: Usd.Attribute, op_type: ValueType, context: KeyContext) -> Keys | str | None:
    """The composed keys of ``attr``; ``None`` if it is not animated; a reason (``str``) if
    it is animated in a way retime leaves alone."""
    if context.flat_spec(attr):
        keys = _flat_keys(attr, op_type, context)
        if keys is not _COMPOSED:
            return keys
    source = attr.GetResolveInfo(Usd.TimeCode.EarliestTime()).GetSource()
    found = winning_spec(attr)
    path = in_root(found, attr.GetPath(), context.root)
    root_spec = None if path is None else str(path)
    if source == Usd.ResolveInfoSourceSpline:
        keys = spline_keys(attr.GetSpline(), attr, context)
        return SPLINE_SHAPE if keys is None else replace(keys, root_spec=root_spec)
    if source == Usd.ResolveInfoSourceTimeSamples:
        if found is not None:
            _check_size(found[0], op_type, attr, context)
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
    return Keys(
        *samples, context.sample_interpolation, root_spec=root_spec, in_root=in_root_samples
    )


class _Composed:
    """What :func:`_flat_keys` returns for keys that only the composed reading can give."""


_COMPOSED = _Composed()
_NO_OFFSET = Sdf.LayerOffset()


def _flat_keys(
    attr: Usd.Attribute, op_type: ValueType, context: KeyContext
) -> Keys | str | _Composed | None:
    """:func:`read_keys` of an attribute of a prim whose every opinion is the root layer's
    spec (:attr:`KeyContext.flat`): the spec's time samples are the composed ones (time
    samples beat a spline and a default in one layer, and the root layer has no offset);
    without samples or a spline the attribute is not animated. :data:`_COMPOSED` for what
    the stage must resolve: a spline, a value block among the samples, arrays of values
    (joint translations, whose lengths are checked there)."""
    path = attr.GetPath()
    layer = context.root
    count = layer.GetNumTimeSamplesForPath(path)
    if not count:
        spec = layer.GetAttributeAtPath(path)
        return _COMPOSED if spec and spec.HasInfo("spline") else None
    if op_type.shape[0] is None:
        return _COMPOSED
    context.check_count(count, attr)
    samples = _layer_samples((layer.GetAttributeAtPath(path), _NO_OFFSET), op_type, attr, context)
    if samples is None:
        return _COMPOSED
    text = str(path)
    context.spec_paths[text] = path
    return Keys(*samples, context.sample_interpolation, root_spec=text, in_root=True)


def key_times(attr: Usd.Attribute, context: KeyContext) -> Array:
    """The composed times of an attribute's keys, without their values: for an animated
    property retime lists but leaves alone (a rotation op, joint rotations, a camera's focal
    length), so that ``inspect`` can say how many keys it has and when.

    A spline's knot times (``GetSpline`` applies the offsets), else the stage's time
    samples (offsets, scales, rescaling and value clips applied). Empty when there are none,
    when a time is not finite (a hand-edited file: no span to show), and when there are more
    than :attr:`Limits.max_samples`: the property is kept as it is whatever its count, so
    its times are not worth the memory, and a file is not refused for what it keeps.
    """
    limit = context.limits.max_samples
    if attr.HasSpline():
        knots = attr.GetSpline().GetKnots()
        if len(knots) > limit:
            return np.empty(0)
        times = np.array([k.GetTime() for k in knots.values()], dtype=np.float64)
    else:
        if attr.GetNumTimeSamples() > limit:
            return np.empty(0)
        times = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
    return times if np.isfinite(times).all() else np.empty(0)


def _layer_samples(
    found: tuple[Sdf.AttributeSpec, Sdf.LayerOffset] | None,
    op_type: ValueType,
    attr: Usd.Attribute,
    context: KeyContext,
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
    attr: Usd.Attribute, op_type: ValueType, context: KeyContext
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
    values: list, op_type: ValueType, attr: Usd.Attribute, context: KeyContext
) -> Array | None:
    """Sample values as ``(n, *shape)`` float64; ``None`` if a sample is a value block.

    Raises :class:`RetimeError` for a sample that is not a value of the attribute's shape
    (a string where a time sample belongs, in a hand-edited or corrupt file, or arrays of
    changing length, which USD does not interpolate)."""
    if op_type.shape[0] is None:
        return _stacked_arrays(values, op_type, attr, context)
    try:
        array = np.asarray(_VT_ARRAYS[op_type.precision, op_type.shape](values), dtype=np.float64)
    except TypeError:  # a value block, or values of another type than the op's
        if any(isinstance(v, Sdf.ValueBlock) for v in values):
            return None
        try:
            array = np.array([np.asarray(v, dtype=np.float64) for v in values])
            return array.reshape(len(values), *op_type.shape)
        except (TypeError, ValueError):
            kinds = sorted({type(v).__name__ for v in values})
            raise RetimeError(
                f"time samples hold {', '.join(kinds)} values, not the "
                f"{'x'.join(map(str, op_type.shape))} number(s) of a {attr.GetTypeName()} "
                f"{op_type.name}",
                file=context.path,
                where=str(attr.GetPath()),
            ) from None
    return array.reshape(len(values), *op_type.shape)


def _stacked_arrays(
    values: list, op_type: ValueType, attr: Usd.Attribute, context: KeyContext
) -> Array | None:
    """Array-valued samples (one vector per joint) as ``(n, length, components)`` float64."""
    if any(isinstance(v, Sdf.ValueBlock) for v in values):
        return None
    lengths = {
        len(v) if isinstance(v, Vt.Vec3fArray | Vt.Vec3dArray | Vt.Vec3hArray) else -1
        for v in values
    }
    if -1 in lengths:
        kinds = sorted({type(v).__name__ for v in values})
        raise RetimeError(
            f"time samples hold {', '.join(kinds)} values, not the vector arrays of a "
            f"{attr.GetTypeName()} {op_type.name}",
            file=context.path,
            where=str(attr.GetPath()),
        )
    if len(lengths) > 1:
        raise RetimeError(
            f"time samples hold arrays of {min(lengths)} to {max(lengths)} elements: "
            f"every sample of {op_type.name} needs one per joint",
            file=context.path,
            where=str(attr.GetPath()),
        )
    length = lengths.pop() if lengths else 0
    context.check_count(len(values) * length, attr, "values")
    return np.stack([np.asarray(v, dtype=np.float64) for v in values]).reshape(
        len(values), length, op_type.components
    )


def spline_keys(spline: Ts.Spline, attr: Usd.Attribute, context: KeyContext) -> Keys | None:
    """The knots of a spline (already in stage time: ``GetSpline`` applies the offsets).

    Splines with inner loops, oscillating loop extrapolation, value blocks or dual-valued
    knots (jumps) are not a simple keyed curve and are left alone; one whose knots repeat
    after the last (loop extrapolation, :func:`_loop_mode`) is a loop's keys (``loop``).
    Held / linear / curve segments give STEP / LINEAR / CUBIC tracks; the slopes of a linear
    segment are its chord slope, which makes the Hermite form exact.
    """
    loop = _loop_mode(spline)
    if loop is False or spline.HasValueBlocks():
        return None
    context.check_count(len(spline.GetKnots()), attr)
    knots = list(spline.GetKnots().values())
    if not knots or any(k.IsDualValued() for k in knots):
        return None
    times = np.array([k.GetTime() for k in knots], dtype=np.float64)
    values = np.array([[k.GetValue()] for k in knots], dtype=np.float64)
    segments = [k.GetNextInterpolation() for k in knots[:-1]]
    if segments and all(s == Ts.InterpHeld for s in segments):
        return Keys(times, values, STEP, spline=True, loop=loop)
    if all(s == Ts.InterpLinear for s in segments):
        return Keys(times, values, LINEAR, spline=True, loop=loop)
    in_slopes = np.array([[k.GetPreTanSlope()] for k in knots], dtype=np.float64)
    out_slopes = np.array([[k.GetPostTanSlope()] for k in knots], dtype=np.float64)
    for i, segment in enumerate(segments):
        if segment == Ts.InterpLinear:
            chord = (values[i + 1] - values[i]) / (times[i + 1] - times[i])
            out_slopes[i] = in_slopes[i + 1] = chord
    return Keys(times, values, CUBIC, in_slopes, out_slopes, spline=True, loop=loop)
