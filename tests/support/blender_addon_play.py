"""Install retime's Blender add-on from its zip, import glTF files with it (or without it) and
print what Blender plays (run by Blender's Python module, from ``tests/support/blender.py``).

    python blender_addon_play.py --zip retime_blender.zip --install extension|legacy \
        [--without | --operator] [--frames 1,1.25,...] FILE [FILE ...]

The add-on is installed the way a user does, through Blender's own operators
(``extensions.package_install_files`` or ``preferences.addon_install`` +
``preferences.addon_enable``) into the user folders the caller points ``BLENDER_USER_*`` at.
Each file is imported into an empty scene through the add-on's ``import_gltf`` (or, with
``--without``, Blender's importer alone; with ``--operator``, the add-on's File > Import
operator, whose summary is then null), every action stashed in NLA is made active as
``import_check.py`` does, and one JSON line per file is printed::

    {"file", "summary": {"channels", "keys", "skipped"} | null, "frames": [...],
     "objects": {"NAME": {"location": [[x, y, z], ...], "rotation": [[w, x, y, z], ...]}},
     "bones": {"ARMATURE/BONE": {"location": ..., "rotation": ...}},   # world head, rotation
     "weights": {"OBJECT": [[w, ...], ...]},   # shape key values (after the basis)
     "handles": {"FREE": int, "other": int}}                          # of CUBICSPLINE keys

The first line is ``{"installed": MODULE, "operator": bool, "menu": bool}``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
from typing import Any, TextIO

import bpy

PACKAGE = "retime_blender"


def install(zip_path: str, how: str) -> str:
    """Install and enable the add-on; returns its module name."""
    if how == "extension":
        result = bpy.ops.extensions.package_install_files(
            filepath=zip_path, repo="user_default", enable_on_install=True
        )
        module = f"bl_ext.user_default.{PACKAGE}"
    else:
        result = bpy.ops.preferences.addon_install(filepath=zip_path)
        module = PACKAGE
        if "FINISHED" in result:
            result = bpy.ops.preferences.addon_enable(module=module)
    if "FINISHED" not in result or module not in bpy.context.preferences.addons:
        raise RuntimeError(f"installing {zip_path} as {how}: {result}")
    return module


def stash_to_active() -> None:
    """Give every ID left without an action its first stashed one (as import_check.py)."""
    ids = list(bpy.data.objects) + [k for k in bpy.data.shape_keys]
    for data in ids:
        ad = data.animation_data
        if ad is None or ad.action is not None:
            continue
        strips = [s for t in ad.nla_tracks for s in t.strips if s.action is not None]
        if strips:
            ad.action = strips[0].action
            if hasattr(ad, "action_slot"):
                ad.action_slot = strips[0].action_slot


def handle_types() -> dict[str, int]:
    counts = {"FREE": 0, "other": 0}
    for action in bpy.data.actions:
        for layer in action.layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    for fc in bag.fcurves:
                        for kp in fc.keyframe_points:
                            if kp.interpolation != "BEZIER":
                                continue
                            for t in (kp.handle_left_type, kp.handle_right_type):
                                counts["FREE" if t == "FREE" else "other"] += 1
    return counts


def play(path: str, module: Any, frames: list[float], operator: bool) -> dict[str, Any]:
    bpy.ops.wm.read_homefile(use_empty=True)
    summary = None
    if module is None:
        bpy.ops.import_scene.gltf(filepath=path)
    elif operator:  # what File > Import runs
        result = bpy.ops.import_scene.gltf_retime(filepath=path)
        if "FINISHED" not in result:
            raise RuntimeError(f"import_scene.gltf_retime: {result}")
    else:
        summary = module.import_gltf(path)
    stash_to_active()
    scene = bpy.context.scene
    objects = sorted(bpy.data.objects, key=lambda o: o.name)
    out: dict[str, Any] = {o.name: {"location": [], "rotation": []} for o in objects}
    bones: dict[str, Any] = {
        f"{o.name}/{b.name}": {"location": [], "rotation": []}
        for o in objects
        if o.pose
        for b in o.pose.bones
    }
    keyed = [o for o in objects if getattr(o.data, "shape_keys", None) is not None]
    weights: dict[str, list[list[float]]] = {o.name: [] for o in keyed}
    for f in frames:
        whole = math.floor(f)
        scene.frame_set(whole, subframe=f - whole)
        for o in keyed:  # the shape keys after the basis, in the glTF targets' order
            weights[o.name].append([kb.value for kb in o.data.shape_keys.key_blocks[1:]])
        for o in objects:
            m = o.matrix_world
            out[o.name]["location"].append(list(m.translation))
            out[o.name]["rotation"].append(list(m.to_quaternion()))
            if o.pose:
                for b in o.pose.bones:
                    mb = m @ b.matrix
                    bones[f"{o.name}/{b.name}"]["location"].append(list(mb.translation))
                    bones[f"{o.name}/{b.name}"]["rotation"].append(list(mb.to_quaternion()))
    return {
        "file": os.path.basename(path),
        "summary": summary,
        "fps": scene.render.fps / scene.render.fps_base,
        "frames": frames,
        "objects": out,
        "bones": bones,
        "weights": weights,
        "handles": handle_types(),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*", metavar="FILE")
    ap.add_argument("--zip", required=True)
    ap.add_argument("--install", choices=("extension", "legacy"), default="extension")
    ap.add_argument("--without", action="store_true", help="import with Blender's importer")
    ap.add_argument("--operator", action="store_true", help="import with the add-on's operator")
    ap.add_argument("--frames", default="1")
    args = ap.parse_args()
    frames = [float(f) for f in args.frames.split(",")]
    sys.stdout.flush()
    out: TextIO = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the importer's log lines (also from C) go to stderr
    with out:
        name = install(os.path.abspath(args.zip), args.install)
        module = importlib.import_module(name)
        menu = any(
            getattr(f, "__module__", "").startswith(name)
            for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
        )
        info = {
            "installed": name,
            "operator": hasattr(bpy.types, "IMPORT_SCENE_OT_gltf_retime"),
            "menu": menu,
        }
        json.dump(info, out)
        out.write("\n")
        out.flush()
        for file in args.files:
            path = os.path.abspath(file)
            result = play(path, None if args.without else module, frames, args.operator)
            json.dump(result, out)
            out.write("\n")
            out.flush()


if __name__ == "__main__":
    main()
