"""``reduce``'s default for rigs: the object-space budget (0.3 mm at 10 cm), scaled with a rig
of implausible size; ``--error local`` as before.

* By default a rig (an animated node below another) is held to 0.3 mm at a 10 cm shell, as
  the anchor benchmarks' independent evaluator measures it, and the report says so.
* Fox (118 "metres" of joints, glTF's unit being the metre) gets the default scaled to its
  size: far fewer bytes than the unscaled budget, within the scaled one as measured.
* A tolerance or shell given is used as given.
* ``--error local`` measures each channel on its own (no object-space error reported).
"""

from __future__ import annotations

import sys

from conftest import BENCHMARKS, CESIUM_GLB, FOX_GLB
from support import reduce_play as rp

import retime
from retime.operations import reduce
from retime.options import OBJECT_TOLERANCE

sys.path.insert(0, str(BENCHMARKS / "anchors"))
import measure


def _reported(result: retime.FileResult) -> tuple[list[float], set[float]]:
    outcomes = [t.outcome for t in result.tracks if t.outcome is not None]
    errors = [o.object_error for o in outcomes if getattr(o, "object_error", None) is not None]
    budgets = {o.object_budget for o in outcomes if getattr(o, "object_budget", None)}
    return errors, budgets


def test_a_rig_is_held_to_the_object_space_default(tmp_path):
    dst = tmp_path / "cesium.glb"
    result = retime.reduce_file(CESIUM_GLB, dst)
    assert result.error is None and result.changed
    errors, budgets = _reported(result)
    assert errors and budgets == {OBJECT_TOLERANCE} and max(errors) <= OBJECT_TOLERANCE
    measured = measure.measure_gltf(CESIUM_GLB, dst)["at_keys"]
    assert measured["joint_max"] <= OBJECT_TOLERANCE * (1 + 1e-6)
    assert measured["shell_10cm_max"] <= OBJECT_TOLERANCE * (1 + 1e-6)
    # the byte goal of the anchors: at most 9.4 KB at at most 0.6 mm of skin
    assert sum(rp.animation_bytes(dst).values()) <= 9400
    assert measured["skinned_max"] <= 6e-4


def test_an_implausibly_large_rig_scales_the_default(tmp_path):
    """Fox's joints span 118 units: 0.3 mm of it would keep nearly every key (41 KB of its
    42 KB); scaled as if it were 1.5 m across, it is held to 0.0235 units at 7.8 units."""
    dst = tmp_path / "fox.glb"
    result = retime.reduce_file(FOX_GLB, dst)
    assert result.error is None
    errors, budgets = _reported(result)
    (budget,) = budgets
    size = budget / OBJECT_TOLERANCE * reduce.REFERENCE_SIZE
    assert 100 < size < 140  # Fox's rest pose, nose to tail
    assert max(errors) <= budget
    measured = measure.measure_gltf(FOX_GLB, dst)
    assert measured["at_keys"]["joint_max"] <= budget * (1 + 1e-6)
    before = sum(rp.animation_bytes(FOX_GLB).values())
    assert measured["bytes"] < 0.4 * before


def test_a_given_tolerance_and_shell_are_used_as_given(tmp_path):
    dst = tmp_path / "fox.glb"
    result = retime.reduce_file(FOX_GLB, dst, tolerance=0.1, shell=10.0)
    errors, budgets = _reported(result)
    assert budgets == {0.1} and max(errors) <= 0.1
    assert measure.measure_gltf(FOX_GLB, dst)["at_keys"]["joint_max"] <= 0.1 * (1 + 1e-6)


def test_local_measures_each_channel(tmp_path):
    dst = tmp_path / "cesium.glb"
    result = retime.reduce_file(CESIUM_GLB, dst, error="local")
    errors, _ = _reported(result)
    assert errors == []
    assert rp.over_tolerance(rp.play(CESIUM_GLB, dst)) == []


def test_world_transforms_that_overflow_are_measured_per_channel():
    """A hostile chain whose scales overflow to infinity in world space has no world error
    to split a budget over: ``budget`` says so (``None``) and reduce measures that
    animation per channel (a fuzzed armature made numpy's SVD fail there; before, a
    budget was split over infinite transforms)."""
    import numpy as np

    from retime.measures import hierarchy as tree

    h = tree.Hierarchy(
        parents=np.array([-1, 0, 1]),
        translation=np.zeros((3, 3)),
        rotation=np.tile([0.0, 0.0, 0.0, 1.0], (3, 1)),
        scale=np.full((3, 3), 1e200),
        keys=(0, 1, 2),
    )
    turning = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    local = {(1, "rotation"): turning, (2, "rotation"): turning}
    assert tree.budget(h, local, 4, 1.0, 0.1) is None
    h = tree.Hierarchy(
        parents=h.parents,
        translation=h.translation,
        rotation=h.rotation,
        scale=np.ones((3, 3)),
        keys=h.keys,
    )
    assert tree.budget(h, local, 4, 1.0, 0.1) is not None
