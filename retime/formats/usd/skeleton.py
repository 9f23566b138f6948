"""Reading skeleton animation: the joint translations of a ``SkelAnimation`` as tracks.

A ``UsdSkelAnimation`` holds the motion of all its joints in arrays, one element per joint
(in the order of its ``joints``): ``translations`` (``float3[]``), ``rotations`` (``quatf[]``),
``scales`` (``half3[]``), each with one array per time sample. Every joint whose translation
moves is a track of its own, with the animation prim and the joint as its target
(``/Rig/Skel/Anim[Root/Hip]``); the writer bakes the whole array again. The animation prim is
visited once by the stage traversal, however many skeletons bind it through
``skel:animationSource`` and however it is reached (a reference, a payload), and its keys are
composed like any other (offsets and rescaling applied).

Joint rotations, scales and blend shape weights are listed as left alone; they follow a
warp of the whole stage (``even --warp animation``), which moves every array of the
animation alike (the writer's :mod:`.warping`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np
from pxr import Usd

from ...errors import RetimeError
from ...track import Rig, Track
from .keys import STORED_AS, KeyContext, Keys, ValueType, key_times, read_keys
from .model import ArraySource, JointSource, left_alone

#: The value types of ``translations`` that are read, by C++ type name.
_ARRAY_TYPES = {
    "VtArray<GfVec3f>": ValueType("float", (None, 3), "SkelAnimation translations"),
    "VtArray<GfVec3d>": ValueType("double", (None, 3), "SkelAnimation translations"),
    "VtArray<GfVec3h>": ValueType("half", (None, 3), "SkelAnimation translations"),
}

#: The other animated arrays of an animation, in glTF's words, with why they are left alone.
_KEPT = {
    "rotations": ("rotation", "joint rotations: kept as they are (retime changes translation)"),
    "scales": ("scale", "joint scales: kept as they are (retime changes translation)"),
    "blendShapeWeights": ("weights", "blend shape weights: kept as they are"),
}


#: Every array of a SkelAnimation that this module reads or lists.
ARRAYS = ("joints", "translations", *_KEPT)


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


def animation_tracks(prim: Usd.Prim, context: KeyContext) -> Iterator[Track]:
    """The tracks of one ``SkelAnimation`` prim: a track per joint whose translation moves,
    and a track left alone per other animated array."""
    path = str(prim.GetPath())
    joints_attr = prim.GetAttribute("joints")
    joints = tuple(str(j) for j in (joints_attr.Get() if joints_attr else None) or ())
    attr = prim.GetAttribute("translations")
    value_type = _ARRAY_TYPES.get(attr.GetTypeName().cppTypeName) if attr else None
    if value_type is not None:
        keys = read_keys(attr, value_type, context)
        if isinstance(keys, str):
            yield left_alone(path, "translations", keys, times=key_times(attr, context))
        elif keys is not None:
            yield from _joint_tracks(path, joints, keys, value_type, attr, context)
    for name, (channel, reason) in _KEPT.items():
        other = prim.GetAttribute(name)
        if other and other.ValueMightBeTimeVarying():
            times = key_times(other, context)
            kept = left_alone(path, name, reason, channel, follows=True, times=times)
            yield replace(kept, rig=Rig(path))


def _joint_tracks(
    path: str,
    joints: tuple[str, ...],
    keys: Keys,
    value_type: ValueType,
    attr: Usd.Attribute,
    context: KeyContext,
) -> Iterator[Track]:
    samples = keys.values
    if samples.shape[1] != len(joints):
        raise RetimeError(
            f"translations has {samples.shape[1]} elements per sample but the animation "
            f"names {len(joints)} joints",
            file=context.path,
            where=str(attr.GetPath()),
        )
    array = ArraySource(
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
    # a joint whose translation never changes is not animated (exporters write every joint
    # at every frame): it is written back as it is, but is no track
    moving = np.flatnonzero((samples != samples[:1]).any(axis=(0, 2)))
    for index in moving.tolist():
        yield Track(
            target=joint_target(path, joints[index]),
            path="translation",
            times=array.times,
            values=np.ascontiguousarray(samples[:, index, :]),
            interpolation=keys.interpolation,
            source=JointSource(array, index, joints[index]),
            label="translations",
            stored_as=STORED_AS[value_type.precision],
            # a joint path names its ancestors: ``Hips/Spine`` is one below ``Hips``
            rig=Rig(path, joints[index].count("/")),
        )
