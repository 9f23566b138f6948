"""The Blender side of the add-on: an import operator, its menu entry and the importer hook.

Blender's glTF importer (glTF-Blender-IO) keeps only the key values of a CUBICSPLINE sampler
and gives the keys AUTO handles, so the file's tangents are lost. The operator here runs that
importer unchanged, then reads the file's CUBICSPLINE samplers itself
(:mod:`.gltf_samplers`) and sets every imported key's handles to FREE at a third of each
interval with the file's tangents (:mod:`.handles`): the F-curve is then the glTF Hermite.

Which F-curves a channel became, and how the importer converted its values, is learnt from
the importer itself through its documented user-extension hooks (an add-on module exposing
``glTF2ImportUserExtension``): ``gather_import_animation_channel_after_hook`` receives the
channel and the importer's node (``vnode``), whose conversion to Blender's F-curve values is,
for each path:

* translation: ``R_edit^-1 (r_after (u * Yup2Zup(t)) [+ bone-tip offset] - t_edit)``;
* rotation: ``R_edit^-1 r_after Yup2Zup(q) r_before`` (x, y, z, w to w, x, y, z);
* scale: a signed permutation of the components;
* weights: unchanged, one F-curve per shape key.

Each is affine in the value, so it is measured as ``A v + c`` by evaluating it at the zero
vector and the unit vectors with the importer's own functions and applied to the tangents
through ``A``. Before a channel is changed, ``A v + c`` of every key must equal the value
the importer wrote (up to the sign it gives a quaternion to keep neighbours in one
hemisphere); a channel that does not is left as imported and reported, so a future importer
that converts differently is never silently mis-corrected.

Quaternion keys are written without the importer's sign flips: the glTF curve (and
three.js) interpolates the components as stored, and flipping one key changes the segment.

LINEAR rotations are slerp in glTF; Blender blends the four F-curves linearly and normalises
(nlerp), up to 0.015° off on a 23° segment (CesiumMan: 0.014°, 79 µm at the feet). With
``slerp`` (the default) their keys get Bezier handles along the great arc
(:func:`.handles.slerp_tangents`), from the importer's own key values.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper
from mathutils import Quaternion, Vector

from .gltf_samplers import cubic_samplers
from .handles import affine, handles, linear, slerp_tangents

#: Largest difference allowed between the importer's key value and ``A v + c`` (relative
#: to values of 1 and more): both are float32 computations of the same map.
SELF_CHECK = 1e-4


@dataclass
class Channel:
    """One glTF channel as the importer made it: where its F-curves are and the map."""

    animation: int
    sampler: int
    track: str  #: the NLA track (the glTF animation's name in Blender) holding the action
    owner: str  #: "OBJECT" (object or armature) or "KEY" (the object's shape keys)
    object_name: str
    paths: list[tuple[str, int]]  #: (data_path, array index) per Blender component
    a: list[list[float]]  #: per Blender component, the row of the linear part
    c: list[float]
    rotation: bool
    label: str
    interpolation: str = "LINEAR"  #: the glTF sampler's


@dataclass
class Session:
    """What the hooks learnt during one import by :func:`import_gltf`."""

    channels: list[Channel] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


#: The import in progress by this add-on (None: an ordinary glTF import, left alone).
_session: Session | None = None


def _index(items: list[Any], item: Any) -> int:
    return next(i for i, x in enumerate(items) if x is item)


def _node_map(gltf: Any, vnode: Any, path: str) -> tuple[list[list[float]], list[float], int]:
    """``A`` (rows), ``c`` and the glTF width of the importer's conversion of ``path``."""
    kinds = type(vnode)
    is_bone = vnode.type == kinds.Bone
    parent_bone = (
        vnode.type == kinds.Object
        and vnode.parent is not None
        and gltf.vnodes[vnode.parent].type == kinds.Bone
    )

    def convert(v: list[float]) -> list[float]:
        if path == "translation":
            x = vnode.base_locs_to_final_locs([gltf.loc_gltf_to_blender(v)])[0]
            if parent_bone:
                x = x + Vector((0.0, -gltf.vnodes[vnode.parent].bone_length, 0.0))
            if is_bone:
                x = vnode.editbone_rot.conjugated() @ (x - vnode.editbone_trans)
            return list(x)
        if path == "rotation":
            q = vnode.base_rots_to_final_rots([gltf.quaternion_gltf_to_blender(v)])[0]
            if is_bone:
                q = vnode.editbone_rot.conjugated() @ q
            return list(Quaternion(q))
        if path == "scale":
            return list(vnode.base_scales_to_final_scales([gltf.scale_gltf_to_blender(v)])[0])
        raise ValueError(path)

    width = 4 if path == "rotation" else 3
    c = convert([0.0] * width)
    cols = [
        [x - c0 for x, c0 in zip(convert([float(i == j) for i in range(width)]), c, strict=True)]
        for j in range(width)
    ]
    a = [[cols[j][i] for j in range(width)] for i in range(len(c))]
    return a, c, width


class glTF2ImportUserExtension:  # the class name glTF-Blender-IO looks for
    """The importer's hooks: record each channel while :func:`import_gltf` runs."""

    def __init__(self) -> None:
        self.session = _session

    def gather_import_animation_channel_after_hook(
        self, animation: Any, vnode: Any, path: str, channel: Any, action: Any, gltf: Any
    ) -> None:
        if self.session is None:
            return
        try:
            if path == "pointer":
                path = channel.target.extensions["KHR_animation_pointer"]["pointer"].split("/")[3]
            a, c, _ = _node_map(gltf, vnode, path)
            is_bone = vnode.type == type(vnode).Bone
            owner = gltf.vnodes[vnode.bone_arma].blender_object if is_bone else vnode.blender_object
            prop = {"translation": "location", "rotation": "rotation_quaternion"}.get(path, path)
            if is_bone:
                bone = bpy.utils.escape_identifier(vnode.blender_bone_name)
                prop = f'pose.bones["{bone}"].{prop}'
            self.session.channels.append(
                Channel(
                    animation=_index(gltf.data.animations, animation),
                    sampler=channel.sampler,
                    track=animation.track_name,
                    owner="OBJECT",
                    object_name=owner.name,
                    paths=[(prop, i) for i in range(len(c))],
                    a=a,
                    c=c,
                    rotation=path == "rotation",
                    label=f"{owner.name} {prop}",
                    interpolation=animation.samplers[channel.sampler].interpolation or "LINEAR",
                )
            )
        except Exception as exc:  # reported by the operator; the importer goes on
            self.session.errors.append(f"{path} channel: {type(exc).__name__}: {exc}")

    def gather_import_animation_weight_after_hook(
        self, vnode: Any, animation: Any, gltf: Any
    ) -> None:
        if self.session is None:
            return
        try:
            node = vnode.mesh_node_idx
            channel = next(
                ch
                for ch in animation.channels
                if ch.target.node == node and ch.target.path == "weights"
            )
            names = gltf.data.meshes[gltf.data.nodes[node].mesh].shapekey_names
            obj = vnode.blender_object
            rows = [(i, n) for i, n in enumerate(names) if n is not None]
            self.session.channels.append(
                Channel(
                    animation=_index(gltf.data.animations, animation),
                    sampler=channel.sampler,
                    track=animation.track_name,
                    owner="KEY",
                    object_name=obj.name,
                    paths=[
                        (f'key_blocks["{bpy.utils.escape_identifier(n)}"].value', 0)
                        for _, n in rows
                    ],
                    a=[[float(j == i) for j in range(len(names))] for i, _ in rows],
                    c=[0.0] * len(rows),
                    rotation=False,
                    label=f"{obj.name} shape key weights",
                )
            )
        except StopIteration:
            return  # a weights animation through KHR_animation_pointer: not handled
        except Exception as exc:
            self.session.errors.append(f"weights channel: {type(exc).__name__}: {exc}")


def _fcurves(channel: Channel) -> Any:
    """The F-curve collection of the channel's action and slot (from the importer's NLA
    track named after the glTF animation), or None."""
    obj = bpy.data.objects.get(channel.object_name)
    if obj is None:
        return None
    target = obj if channel.owner == "OBJECT" else getattr(obj.data, "shape_keys", None)
    ad = getattr(target, "animation_data", None)
    if ad is None:
        return None
    track = ad.nla_tracks.get(channel.track)
    if track is None or not track.strips:
        return None
    strip = track.strips[0]
    action = strip.action
    slot = getattr(strip, "action_slot", None)
    if slot is not None and getattr(action, "layers", None):
        for layer in action.layers:
            for kstrip in layer.strips:
                bag = kstrip.channelbag(slot)
                if bag is not None:
                    return bag.fcurves
        return None
    return action.fcurves  # actions before slots (Blender 4.3 and older)


def _curves(channel: Channel, keys: int | None) -> list[Any]:
    """The channel's F-curves, one per Blender component (``keys`` each when given)."""
    fcurves = _fcurves(channel)
    if fcurves is None:
        raise ValueError("its F-curves were not found")
    curves = []
    for data_path, index in channel.paths:
        fc = fcurves.find(data_path, index=index)
        if fc is None:
            raise ValueError(f"no F-curve {data_path}[{index}]")
        if keys is not None and len(fc.keyframe_points) != keys:
            raise ValueError(
                f"{data_path}[{index}] has {len(fc.keyframe_points)} keys, the file {keys}"
            )
        curves.append(fc)
    return curves


def _write(
    curves: list[Any],
    frames: list[float],
    times: list[float],
    values: list[list[float]],
    a_in: list[list[float]],
    b_out: list[list[float]],
) -> int:
    """Set every key of ``curves`` (component ``i`` of the rows) to BEZIER with FREE handles
    from the tangents (:func:`.handles.handles`); returns the keys written."""
    n = len(frames)
    free = bpy.types.Keyframe.bl_rna.properties["handle_left_type"].enum_items["FREE"].value
    bezier = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["BEZIER"].value
    for i, fc in enumerate(curves):
        left, right = handles(
            frames, times, [v[i] for v in values], [v[i] for v in a_in], [v[i] for v in b_out]
        )
        points = fc.keyframe_points
        points.foreach_set("interpolation", [bezier] * n)
        points.foreach_set("handle_left_type", [free] * n)
        points.foreach_set("handle_right_type", [free] * n)
        points.foreach_set("co", [x for k in range(n) for x in (frames[k], values[k][i])])
        points.foreach_set("handle_left", [x for h in left for x in h])
        points.foreach_set("handle_right", [x for h in right for x in h])
        fc.update()
    return n * len(curves)


def _set_tangents(channel: Channel, sampler: Any) -> int:
    """Give the channel's F-curves the file's tangents; returns the keys changed.

    Raises ValueError (nothing changed) when the F-curves are not the ones the importer is
    expected to have made from this sampler."""
    curves = _curves(channel, len(sampler.times))
    values = affine(sampler.values, channel.a, channel.c)
    a_in = linear(sampler.in_tangents, channel.a)
    b_out = linear(sampler.out_tangents, channel.a)
    imported = [[kp.co[1] for kp in fc.keyframe_points] for fc in curves]
    frames = [kp.co[0] for kp in curves[0].keyframe_points]
    signs = (1.0, -1.0) if channel.rotation else (1.0,)
    for k in range(len(frames)):
        mine = [values[k][i] for i in range(len(curves))]
        theirs = [imported[i][k] for i in range(len(curves))]
        pairs = list(zip(mine, theirs, strict=True))
        if not any(
            all(abs(s * m - t) <= SELF_CHECK * max(1.0, abs(t)) for m, t in pairs) for s in signs
        ):
            raise ValueError(
                f"key {k}: the importer wrote {theirs}, the file's value maps to {mine} "
                "(the importer converts values differently than this add-on expects)"
            )
    return _write(curves, frames, sampler.times, values, a_in, b_out)


def _set_slerp(channel: Channel) -> int:
    """Make a LINEAR quaternion channel's F-curves follow slerp (:func:`.slerp_tangents`),
    from the importer's keys (already in one hemisphere); returns the keys changed."""
    curves = _curves(channel, None)
    n = len(curves[0].keyframe_points)
    if any(len(fc.keyframe_points) != n for fc in curves) or n < 2:
        return 0
    frames = [kp.co[0] for kp in curves[0].keyframe_points]
    quats = [[fc.keyframe_points[k].co[1] for fc in curves] for k in range(n)]
    # per frame: handles() only scales the tangents by the same intervals
    a_in, b_out = slerp_tangents(frames, quats)
    return _write(curves, frames, frames, quats, a_in, b_out)


def import_gltf(filepath: str, slerp: bool = True, **importer_options: Any) -> dict[str, Any]:
    """Import ``filepath`` with Blender's glTF importer, then give every CUBICSPLINE
    channel's F-curves the file's tangents and (``slerp``) make every LINEAR rotation
    follow slerp, as glTF specifies, instead of Blender's normalised linear blend.

    ``importer_options`` go to ``bpy.ops.import_scene.gltf`` unchanged. Returns
    ``{"channels": int, "keys": int, "slerp": int, "skipped": [str, ...]}``: CUBICSPLINE
    channels and F-curve keys set from tangents, LINEAR rotation channels made slerp, and
    why any channel was left as the importer made it.
    """
    global _session
    filepath = os.path.abspath(filepath)
    session = Session()
    _session = session
    try:
        result = bpy.ops.import_scene.gltf(filepath=filepath, **importer_options)
    finally:
        _session = None
    if "FINISHED" not in result:
        raise RuntimeError(f"{filepath}: Blender's glTF importer did not finish ({result})")
    samplers = cubic_samplers(filepath)
    done, keys, slerped, skipped = 0, 0, 0, list(session.errors)
    for channel in session.channels:
        sampler = samplers.get((channel.animation, channel.sampler))
        try:
            if sampler is not None:
                keys += _set_tangents(channel, sampler)
                done += 1
            elif slerp and channel.rotation and channel.interpolation == "LINEAR":
                slerped += _set_slerp(channel) > 0
            # STEP, and LINEAR translation, scale and weights: Blender plays them as written
        except ValueError as exc:
            skipped.append(f"{channel.label}: {exc}")
    return {"channels": done, "keys": keys, "slerp": slerped, "skipped": skipped}


class IMPORT_SCENE_OT_gltf_retime(bpy.types.Operator, ImportHelper):
    """Import a glTF 2.0 file with Blender's importer and keep its CUBICSPLINE tangents"""

    bl_idname = "import_scene.gltf_retime"
    bl_label = "Import glTF 2.0 with tangents"
    bl_options = {"REGISTER", "UNDO", "PRESET"}  # noqa: RUF012 - Blender reads it as is

    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb;*.gltf", options={"HIDDEN"})  # type: ignore[valid-type]
    slerp: BoolProperty(  # type: ignore[valid-type]
        name="Slerp LINEAR rotations",
        description="Give LINEAR rotation keys Bezier handles that follow slerp, as glTF "
        "players do (Blender blends quaternions linearly)",
        default=True,
    )

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            summary = import_gltf(self.filepath, slerp=self.slerp)
        except Exception as exc:
            self.report({"ERROR"}, f"{os.path.basename(self.filepath)}: {exc}")
            return {"CANCELLED"}
        for reason in summary["skipped"]:
            self.report({"WARNING"}, f"tangents not applied: {reason}")
        self.report(
            {"INFO"},
            f"glTF tangents set on {summary['channels']} channels ({summary['keys']} keys)",
        )
        return {"FINISHED"}


def menu_import(self: Any, context: bpy.types.Context) -> None:
    self.layout.operator(
        IMPORT_SCENE_OT_gltf_retime.bl_idname, text="glTF 2.0 with tangents (retime)"
    )


def register() -> None:
    bpy.utils.register_class(IMPORT_SCENE_OT_gltf_retime)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    bpy.utils.unregister_class(IMPORT_SCENE_OT_gltf_retime)
