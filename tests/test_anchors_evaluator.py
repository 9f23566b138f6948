"""The anchor benchmarks' evaluator (benchmarks/anchors/gltf_eval.py) is itself checked.

Its sampler values must agree with three.js' (the suite's Node harness) on skinned assets:
RiggedSimple (LINEAR translations and slerped rotations) and Blender's unsampled armature
export (CUBICSPLINE), at every key and at quarter, mid and three-quarter points between keys.
Its skinning is checked against the defining property of linear blend skinning: with every
joint's world matrix equal to the inverse of its inverse bind matrix, the mesh is where it
was bound. Its error measures report zero for a file against itself.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import BENCHMARKS, BLENDER_FIXTURES, MODELS
from support import node_tools

sys.path.insert(0, str(BENCHMARKS / "anchors"))
import gltf_eval as ge
import measure

SKINNED = [
    MODELS / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb",
    BLENDER_FIXTURES / "armature_sparse.glb",
]


@pytest.mark.skipif(not node_tools.node_available(), reason="node is not installed")
@pytest.mark.parametrize("path", SKINNED, ids=lambda p: p.name)
def test_sampler_values_agree_with_three(path):
    sample = node_tools.three_sample(path, "all")
    doc = ge.Document(path)
    anims = ge.animations(doc)
    interpolations = set()
    compared = 0
    for clip in sample["clips"]:
        anim = anims[clip["index"]]
        for track in clip["tracks"]:
            key = (track["node"], track["path"])
            ch = next(c for c in anim.channels if (c.node, c.path) == key)
            ours = ge.sample(ch, np.array(track["times"]))
            theirs = np.array(track["values"])
            if ch.path == "rotation":
                # q and -q are one rotation; compare the nearer sign.
                diff = np.minimum(
                    np.abs(ours - theirs).max(axis=1), np.abs(ours + theirs).max(axis=1)
                )
            else:
                diff = np.abs(ours - theirs).max(axis=1)
            assert diff.max() < 1e-5, (path.name, track["name"], diff.max())
            interpolations.add(ch.interpolation)
            compared += len(diff)
    assert compared > 50
    expected = "LINEAR" if path.name.startswith("Rigged") else "CUBICSPLINE"
    assert expected in interpolations


@pytest.mark.parametrize("path", SKINNED, ids=lambda p: p.name)
def test_skinning_at_the_bind_pose_gives_the_mesh(path):
    meshes = ge.skinned_meshes(ge.Document(path))
    assert meshes
    for mesh in meshes:
        bind_world = np.linalg.inv(mesh.inverse_bind)[:, None]  # (J, 1, 4, 4)
        skinned = ge.skin_vertices(mesh, bind_world)
        np.testing.assert_allclose(skinned[0], mesh.positions, atol=1e-5)
        # Moving every joint rigidly by the same matrix moves the mesh by it.
        shift = np.eye(4)
        offset = np.array([0.5, -1.0, 2.0])
        shift[:3, 3] = offset
        moved = ge.skin_vertices(mesh, shift @ bind_world)
        np.testing.assert_allclose(moved[0], mesh.positions + offset, atol=1e-5)


def test_a_file_against_itself_has_no_error():
    path = SKINNED[0]
    r = measure.measure_gltf(path, path)
    for where in ("at_keys", "at_mids"):
        assert max(r[where].values()) < 1e-9
    assert r["bytes"] > 0 and r["keys"] > 0
