"""Reading skeleton animation: the joint arrays of a ``SkelAnimation`` as tracks.

A ``UsdSkelAnimation`` holds the motion of all its joints in arrays, one element per joint
(in the order of its ``joints``): ``translations`` (``float3[]``), ``rotations`` (``quatf[]``),
``scales`` (``half3[]``), and one element per blend shape (in the order of its
``blendShapes``) in ``blendShapeWeights`` (``float[]``), each with one array per time sample.
Every element that moves is a track of its own, with the animation prim and the joint (or
blend shape) as its target (``/Rig/Skel/Anim[Root/Hip]``), all of one rig (``Track.rig``);
the writer writes the whole array again. The animation prim is visited once by the stage
traversal, however many skeletons bind it through ``skel:animationSource`` and however it is
reached (a reference, a payload), and its keys are composed like any other (offsets and
rescaling applied).

Joint translations are tracks every operation may change. Joint rotations (``(x, y, z, w)``
values, as glTF orders them; USD writes the real part first), scales and blend shape weights
are tracks only ``reduce`` changes (:attr:`retime.track.Track.reduce_only`): the arrays
share one set of sample times, which ``reduce`` thins out for all of them together
(:mod:`retime.operations.shared_samples`). ``smooth`` keeps them, and ``even`` moves them
with a warp of the rig or of the whole stage as arrays (the writer's :mod:`.warping`),
through the arrays' own tracks listed beside them (``follows``, with no keys of their own
once the elements are read: the elements' tracks show them).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from pxr import Usd

from ...errors import RetimeError
from ...track import Rig, Track
from .keys import STORED_AS, KeyContext, Keys, ValueType, key_times, read_keys
from .model import ArrayElement, ArraySource, JointSource, left_alone
from .stage import in_root, winning_spec

if TYPE_CHECKING:
    from ...measures.hierarchy import Hierarchy

#: The value types of ``translations`` that are read, by C++ type name.
_ARRAY_TYPES = {
    "VtArray<GfVec3f>": ValueType("float", (None, 3), "SkelAnimation translations"),
    "VtArray<GfVec3d>": ValueType("double", (None, 3), "SkelAnimation translations"),
    "VtArray<GfVec3h>": ValueType("half", (None, 3), "SkelAnimation translations"),
}

#: The other animated arrays of an animation, in glTF's words, with why the array's own
#: track (which moves with a warp) is left alone.
_KEPT = {
    "rotations": ("rotation", "joint rotations: kept as they are (retime changes translation)"),
    "scales": ("scale", "joint scales: kept as they are (retime changes translation)"),
    "blendShapeWeights": ("weights", "blend shape weights: kept as they are"),
}

#: The element types of the other arrays that are read as tracks, by C++ type name: their
#: precision and the components of one element.
_ELEMENT_TYPES = {
    "rotations": {
        "VtArray<GfQuatf>": ("float", 4),
        "VtArray<GfQuatd>": ("double", 4),
        "VtArray<GfQuath>": ("half", 4),
    },
    "scales": {
        "VtArray<GfVec3h>": ("half", 3),
        "VtArray<GfVec3f>": ("float", 3),
        "VtArray<GfVec3d>": ("double", 3),
    },
    "blendShapeWeights": {"VtArray<float>": ("float", 1)},
}

#: Why operations other than ``reduce`` keep a joint's rotation, scale or blend shape weight.
REDUCE_ONLY = (
    "{what}: only reduce changes them (one set of sample times for the whole SkelAnimation); "
    "smooth keeps them, even moves their arrays with the warp of the rig or the stage"
)
_WHAT = {
    "rotations": "joint rotations",
    "scales": "joint scales",
    "blendShapeWeights": "blend shape weights",
}


#: Every array of a SkelAnimation that this module reads or lists.
ARRAYS = ("joints", "translations", *_KEPT)


@dataclass(frozen=True, eq=False)
class SkelArrays:
    """Every animated array of one SkelAnimation: what ``reduce``'s writer writes again at the
    fewer sample times it chose for all of them.

    Attributes:
        prim: the animation prim's path.
        arrays: the animated arrays that were read (:class:`ArraySource`; rotations with
            ``(x, y, z, w)`` values, weights with one component).
        complete: whether every animated array was read: one that was not (a value block
            among its samples, a type retime does not read) keeps its samples, so the
            others must keep theirs.
    """

    prim: str
    arrays: tuple[ArraySource, ...]
    complete: bool

    @property
    def problem(self) -> str | None:
        """Why its samples cannot be fewer, or ``None``: an array not read keeps its own, and
        arrays at different times cannot all be written at some of them."""
        if not self.complete:
            return (
                "kept as it is: an animated array of its SkelAnimation that retime does not "
                "read keeps its samples, and its arrays share them"
            )
        if any(not np.array_equal(a.times, self.arrays[0].times) for a in self.arrays):
            return "kept as it is: its SkelAnimation's arrays have different sample times"
        return None


class _AnimationElement(ArrayElement):
    """What every element of a SkelAnimation's arrays says of itself beside its array's prim
    and precision: the samples it shares with the animation's other elements."""

    animation: SkelArrays | None

    @property
    def shared_samples(self) -> str:
        """What the tracks that share their sample times have in common: the prim."""
        return self.array.prim

    @property
    def shared_problem(self) -> str | None:
        """Why the animation's samples cannot be fewer (:attr:`SkelArrays.problem`)."""
        return None if self.animation is None else self.animation.problem


@dataclass(frozen=True, eq=False)
class SkelJointSource(_AnimationElement, JointSource):
    """One joint of a SkelAnimation's ``translations``, with all of its animation's arrays."""

    animation: SkelArrays | None = None


@dataclass(frozen=True, eq=False)
class ElementSource(_AnimationElement):
    """One element of a SkelAnimation's ``rotations``, ``scales`` or ``blendShapeWeights``:
    element ``index`` of ``array``, named ``element`` (a joint, or a blend shape)."""

    array: ArraySource
    index: int
    element: str
    animation: SkelArrays | None


def animation_of(track: Track) -> str | None:
    """The SkelAnimation prim whose joint translations ``track`` is part of (a joint's track,
    or the whole array left alone: a value block among its samples), else ``None``."""
    if isinstance(track.source, JointSource):
        return track.source.array.prim
    if track.unsupported and track.label == "translations" and track.path == "translation":
        return track.target  # the reader's op tracks are named xformOp:...
    return None


def joint_target(prim: str, joint: str) -> str:
    """How a joint's track names its target: ``/Rig/Skel/Anim[Root/Hip]``."""
    return f"{prim}[{joint}]"


def _names(prim: Usd.Prim, name: str) -> tuple[str, ...]:
    attr = prim.GetAttribute(name)
    return tuple(str(j) for j in (attr.Get() if attr else None) or ())


def animation_tracks(prim: Usd.Prim, context: KeyContext) -> Iterator[Track]:
    """The tracks of one ``SkelAnimation`` prim: a track per joint (or blend shape) whose
    value moves in one of its arrays, and the track of each other animated array (which
    ``even``'s warp moves); an array that cannot be read is listed as left alone, with its
    key times."""
    path = str(prim.GetPath())
    joints = _names(prim, "joints")
    arrays: list[ArraySource] = []
    listed: list[Track] = []
    complete = True
    translations: tuple[ArraySource, Keys] | None = None
    attr = prim.GetAttribute("translations")
    value_type = _ARRAY_TYPES.get(attr.GetTypeName().cppTypeName) if attr else None
    if value_type is not None:
        keys = read_keys(attr, value_type, context)
        if isinstance(keys, str):
            complete = False
            listed.append(left_alone(path, "translations", keys, times=key_times(attr, context)))
        elif keys is not None:
            array = _translations(path, joints, keys, value_type, attr, context)
            arrays.append(array)
            translations = array, keys
    elif attr and attr.ValueMightBeTimeVarying():
        complete = False
    elements: list[ArraySource] = []
    for name, (channel, reason) in _KEPT.items():
        other = prim.GetAttribute(name)
        if not (other and other.ValueMightBeTimeVarying()):
            continue
        names = _names(prim, "blendShapes") if name == "blendShapeWeights" else joints
        array = _element_array(path, other, names, context)
        if array is None:
            complete = False
        else:
            arrays.append(array)
            elements.append(array)
        # the array's own track: even's warp moves the array through it (follows); once
        # its elements are tracks, they show its keys
        times = key_times(other, context) if array is None else np.empty(0)
        kept = left_alone(path, name, reason, channel, follows=True, times=times)
        listed.append(replace(kept, rig=Rig(path)))
    animation = SkelArrays(path, tuple(arrays), complete)
    if translations is not None:
        yield from _joint_tracks(*translations, animation, context)
    for array in elements:
        yield from _element_tracks(array, animation, context)
    yield from listed


def _translations(
    path: str,
    joints: tuple[str, ...],
    keys: Keys,
    value_type: ValueType,
    attr: Usd.Attribute,
    context: KeyContext,
) -> ArraySource:
    samples = keys.values
    if samples.shape[1] != len(joints):
        raise RetimeError(
            f"translations has {samples.shape[1]} elements per sample but the animation "
            f"names {len(joints)} joints",
            file=context.path,
            where=str(attr.GetPath()),
        )
    return ArraySource(
        prim=path,
        attr="translations",
        joints=joints,
        times=keys.times,
        samples=samples,
        precision=value_type.precision,
        type_name=str(attr.GetTypeName()),
        root_spec=keys.root_spec,
        keys_in_root=keys.in_root,
    )


def _element_array(
    path: str, attr: Usd.Attribute, names: tuple[str, ...], context: KeyContext
) -> ArraySource | None:
    """An animated ``rotations``, ``scales`` or ``blendShapeWeights`` array as its samples
    ``(n, elements, components)`` at the stage's times, or ``None`` if retime does not read
    it (another value type, a value block among its samples, arrays of changing length or of
    another length than ``names``, a spline)."""
    name = attr.GetName()
    kind = _ELEMENT_TYPES[name].get(attr.GetTypeName().cppTypeName)
    if kind is None or attr.HasSpline():
        return None
    precision, components = kind
    times = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
    context.check_count(times.size * max(len(names), 1), attr, "values")
    if times.size == 0 or not np.isfinite(times).all():
        return None
    values = [attr.Get(float(t)) for t in times]
    if any(v is None or len(v) != len(names) for v in values):
        return None
    # numpy reads a quaternion array as (i, j, k, real): (x, y, z, w)
    samples = np.stack([np.asarray(v, dtype=np.float64) for v in values])
    samples = samples.reshape(times.size, len(names), components)
    found = winning_spec(attr)
    spec = in_root(found, attr.GetPath(), context.root)
    return ArraySource(
        prim=path,
        attr=name,
        joints=names,
        times=times,
        samples=samples,
        precision=precision,
        type_name=str(attr.GetTypeName()),
        root_spec=None if spec is None else str(spec),
    )


def _moving(samples: np.ndarray) -> list[int]:
    """The elements whose value changes: exporters write every joint at every frame, and
    one that stays put is written back as it is, but is no track."""
    return np.flatnonzero((samples != samples[:1]).any(axis=(0, 2))).tolist()


def _joint_tracks(
    array: ArraySource, keys: Keys, animation: SkelArrays, context: KeyContext
) -> Iterator[Track]:
    stored_as = STORED_AS[array.precision]
    for index in _moving(array.samples):
        joint = array.joints[index]
        yield Track(
            target=joint_target(array.prim, joint),
            path="translation",
            times=array.times,
            values=np.ascontiguousarray(array.samples[:, index, :]),
            interpolation=keys.interpolation,
            source=SkelJointSource(array, index, joint, animation),
            label="translations",
            stored_as=stored_as,
            # a joint path names its ancestors: ``Hips/Spine`` is one below ``Hips``
            rig=Rig(array.prim, joint.count("/")),
        )


def _element_tracks(
    array: ArraySource, animation: SkelArrays, context: KeyContext
) -> Iterator[Track]:
    channel = _KEPT[array.attr][0]
    joints = array.attr != "blendShapeWeights"
    reason = REDUCE_ONLY.format(what=_WHAT[array.attr])
    for index in _moving(array.samples):
        element = array.joints[index]
        yield Track(
            target=joint_target(array.prim, element),
            path=channel,
            times=array.times,
            values=np.ascontiguousarray(array.samples[:, index, :]),
            interpolation=context.sample_interpolation,
            source=ElementSource(array, index, element, animation),
            label=array.attr,
            stored_as=STORED_AS[array.precision],
            rig=Rig(array.prim, element.count("/") if joints else None),
            reduce_only=reason,
        )


#: The rest value of a channel of a joint an animation has no array for.
_REST = {"translations": (0.0, 0.0, 0.0), "rotations": (0.0, 0.0, 0.0, 1.0), "scales": (1.0,) * 3}


def hierarchy_of(tracks: Sequence[Track]) -> Callable[[], Hierarchy | None] | None:
    """The joints of the stage's SkelAnimations as one node tree, built when first called
    (:attr:`retime.formats.base.Asset.hierarchy`, for ``reduce --error object``); ``None``
    for a stage without any read.

    A node per joint of each animation, keyed by its tracks' target (``/Anim[Root/Hip]``),
    its parent the joint its path names above it (``Root`` for ``Root/Hip``), if the
    animation has it; its rest transform is the animation's first sample (a joint whose
    value never changes has it at every time), or the identity for an array the animation
    does not have."""
    animations = {
        id(a): a
        for a in (getattr(t.source, "animation", None) for t in tracks)
        if isinstance(a, SkelArrays)
    }
    if not animations:
        return None
    return functools.cache(lambda: _hierarchy(list(animations.values())))


def _hierarchy(animations: Sequence[SkelArrays]) -> Hierarchy:
    from ...measures.hierarchy import Hierarchy  # for reduce --error object alone

    keys: list[str] = []
    parents: list[int] = []
    rest: dict[str, list[np.ndarray]] = {name: [] for name in _REST}
    for animation in animations:
        arrays = {a.attr: a for a in animation.arrays}
        joints = next((a.joints for a in animation.arrays if a.attr != "blendShapeWeights"), ())
        index = {joint: len(keys) + k for k, joint in enumerate(joints)}
        for k, joint in enumerate(joints):
            keys.append(joint_target(animation.prim, joint))
            parents.append(index.get(joint.rpartition("/")[0], -1))
            for name, default in _REST.items():
                array = arrays.get(name)
                rest[name].append(np.asarray(default) if array is None else array.samples[0, k])

    def stacked(name: str, width: int) -> np.ndarray:
        return np.array(rest[name], dtype=np.float64).reshape(len(keys), width)

    return Hierarchy(
        parents=np.array(parents, dtype=int),
        translation=stacked("translations", 3),
        rotation=stacked("rotations", 4),
        scale=stacked("scales", 3),
        keys=tuple(keys),
    )
