"""What the USD reader hands the writer: where each track came from, and the opened stage."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...track import Track

#: The three precisions of a translate op (UsdGeom: half3, float3, double3 and their scalar
#: single-axis ops), with the numpy type that holds their values exactly.
DTYPES: dict[str, type[np.floating]] = {
    "double": np.float64,
    "float": np.float32,
    "half": np.float16,
}

AXES = "XYZ"
INVERT = "!invert!"


def left_alone(
    target: str,
    label: str,
    reason: str,
    path: str = "translation",
    follows: bool = False,
    times: np.ndarray | None = None,
) -> Track:
    """An animated property that is not a curve retime can smooth: listed, with why, never
    written as a track (one that ``follows`` is moved in time with its object's warp).

    ``times`` are its key times where the reader knows them (``inspect`` shows their count,
    span and intervals); its values are never read, so they are ``(n, 0)``: no operation
    has numbers of it to change, and every one reads ``unsupported`` first.
    """
    times = np.empty(0) if times is None else times
    return Track(
        target=target,
        path=path,
        times=times,
        values=np.empty((times.size, 0)),
        label=label,
        unsupported=reason,
        follows=follows,
    )


def split_token(token: str) -> tuple[str, bool]:
    """An ``xformOpOrder`` entry as (op name, whether it is the ``!invert!`` of that op)."""
    if token.startswith(INVERT):
        return token[len(INVERT) :], True
    return token, False


def axis_op_name(op: str, axis: str, base: str = "translate") -> str:
    """``xformOp:translate:sfx`` with ``base`` + ``axis``: ``xformOp:translateX:sfx``."""
    return ":".join(["xformOp", f"{base}{axis}", *op.split(":")[2:]])


#: The Euler rotation ops (degrees). ``rotateXYZ``'s value is the angles about X, Y and Z,
#: applied X first: in ``xformOpOrder`` (outermost first) it is ``rotateZ, rotateY,
#: rotateX``, exactly (pxr gave the same matrix to the last bit for every order).
EULER_OPS = frozenset(
    ["rotateX", "rotateY", "rotateZ"]
    + ["rotate" + "".join(p) for p in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")]
)
#: The scale ops: ``scale`` (a vector) and ``scaleX/Y/Z``.
SCALE_OPS = frozenset(("scale", "scaleX", "scaleY", "scaleZ"))


def split_ops(op: str, kind: str) -> tuple[list[str], list[str]]:
    """The single-axis ops exactly equivalent to a vector op ``op`` of ``kind``: their names
    per component (X, Y, Z) and in ``xformOpOrder``'s order.

    Translations and a scale's factors commute (any order is the op); an Euler rotation's
    axes apply in the order of its name, so ``xformOpOrder``, outermost first, lists them
    backwards (``rotateXZY`` -> ``rotateY, rotateZ, rotateX``).
    """
    base = "rotate" if kind in EULER_OPS else kind
    names = [axis_op_name(op, axis, base) for axis in AXES]
    if base != "rotate":
        return names, names
    return names, [names[AXES.index(axis)] for axis in reversed(kind[len(base) :])]


#: The loop extrapolations retime reads and writes (Ts's ``ExtrapLoopRepeat`` and
#: ``ExtrapLoopReset``), by the name :attr:`OpSource.loop` gives them: the knots repeat after
#: the last one, ``repeat`` offset by the last knot's difference from the first.
LOOP_MODES = {"repeat": "ExtrapLoopRepeat", "reset": "ExtrapLoopReset"}


@dataclass(frozen=True)
class OpSource:
    """A translate op (or a run of single-axis ops), an Euler rotation op or a scale op on
    the composed stage.

    Attributes:
        prim: the prim path on the stage.
        attrs: the attribute names that hold the keys: one vector op
            (``xformOp:translate:offset``) or one to three single-axis ops
            (``xformOp:translateX`` ...), in the order of ``axes``.
        axes: ``None`` for a vector op; for single-axis ops the axis (0, 1, 2) of each attribute,
            which is also the column of the track's values that it holds.
        precision: ``double``, ``float`` or ``half``; written values keep it.
        type_name: the value type of each attribute (``double3``, ``float``, ``vector3d``...),
            for specs the writer creates.
        spline: the keys were read from a Ts spline rather than from time samples.
        root_specs: per attribute, the path of the root layer's spec that holds its winning
            opinion (the attribute's own path, or inside a variant) when there is one with no
            time offset, else ``None``: the writer replaces the opinion there.
        keys_in_root: the keys are exactly the time samples of those root specs, so baking
            only needs to add the samples between them.
        loop: how the spline repeats its knots after the last one (``repeat`` or ``reset``,
            ``retime.formats.usd.keys.LOOP_MODES``), ``None`` if it does not; a loop's
            splines are written with it again.
        kind: the op's kind: ``translate`` (also for ``translateX/Y/Z``), an Euler rotation
            (:data:`EULER_OPS`: ``rotateXYZ``, ``rotateX``...) or ``scale``/``scaleX/Y/Z``.
    """

    prim: str
    attrs: tuple[str, ...]
    axes: tuple[int, ...] | None
    precision: str
    type_name: str
    spline: bool = False
    root_specs: tuple[str | None, ...] = ()
    keys_in_root: bool = False
    loop: str | None = None
    kind: str = "translate"

    @property
    def single_axis(self) -> bool:
        """Whether the keys live on single-axis ops (``translateX/Y/Z``, ``rotateY``...)."""
        return self.axes is not None


@dataclass(frozen=True, eq=False)
class MatrixSource:
    """A ``matrix4d xformOp:transform`` whose translation row is a track.

    Attributes:
        prim: the prim path on the stage.
        attr: the op's attribute name (``xformOp:transform``, any suffix).
        times: ``(n,)`` the stage times of its samples (the track's key times).
        matrices: ``(n, 4, 4)`` its samples: the writer keeps their other rows, interpolated
            between the samples as USD does (component by component, linearly).
        root_spec, keys_in_root: as for :class:`OpSource`, for the one attribute.
        whole: the track is the whole matrix (``(n, 16)`` values, path ``transform``, which
            only ``reduce`` changes: its fewest samples), not its translation row.
    """

    prim: str
    attr: str
    times: np.ndarray
    matrices: np.ndarray
    root_spec: str | None = None
    keys_in_root: bool = False
    precision: str = "double"
    type_name: str = "matrix4d"
    whole: bool = False


@dataclass(frozen=True, eq=False)
class ArraySource:
    """An animated array of vectors, one per joint: ``SkelAnimation.translations``.

    Attributes:
        prim: the animation prim's path.
        attr: the attribute name (``translations``).
        joints: the animation's joint names, one per element.
        times: ``(n,)`` the stage times of its samples.
        samples: ``(n, joints, 3)`` its samples: joints that are not tracks (constant ones,
            or tracks left alone) are written as USD interpolates them.
        precision, type_name: of the attribute (``float``, ``float3[]``).
        root_spec, keys_in_root: as for :class:`OpSource`.
    """

    prim: str
    attr: str
    joints: tuple[str, ...]
    times: np.ndarray
    samples: np.ndarray
    precision: str
    type_name: str
    root_spec: str | None = None
    keys_in_root: bool = False


class ArrayElement:
    """One element of an :class:`ArraySource`: its prim and precision are its array's."""

    array: ArraySource

    @property
    def prim(self) -> str:
        return self.array.prim

    @property
    def precision(self) -> str:
        return self.array.precision


@dataclass(frozen=True, eq=False)
class JointSource(ArrayElement):
    """One joint of an :class:`ArraySource`: element ``index``, named ``joint``."""

    array: ArraySource
    index: int
    joint: str


@dataclass
class UsdDocument:
    """The opened stage and what the writer needs to know about the input file.

    ``stage`` stays open for the writer. Its root layer is the reader's own (opened apart
    from any other copy of the file in the process); baking authors into it in place, after
    which the document is spent: a second write would start from the first one's edits.
    """

    path: Path
    stage: Any
    time_codes_per_second: float
    frames_per_second: float
    spent: bool = False
    #: The root layer's attribute paths the reader parsed, by their text (a track's
    #: ``root_specs``): the writer authors at them without parsing the text again (an
    #: ``Sdf.Path`` from text is 10 to 25 us, a tenth of baking a 10-key op).
    spec_paths: dict[str, Any] = field(default_factory=dict, repr=False)

    def spend(self) -> None:
        """Mark the root layer as edited; raise if it already was."""
        if self.spent:
            raise RuntimeError(f"{self.path}: this USD asset was already written; read it again")
        self.spent = True

    @property
    def root(self) -> Any:
        """The root layer (for a ``.usdz``, the package's first layer)."""
        return self.stage.GetRootLayer()

    @property
    def is_package(self) -> bool:
        """Whether the input is a ``.usdz`` package."""
        return self.path.suffix.lower() == ".usdz"

    @property
    def frame(self) -> float:
        """Time codes per frame: ``timeCodesPerSecond / framesPerSecond``."""
        return self.time_codes_per_second / self.frames_per_second
