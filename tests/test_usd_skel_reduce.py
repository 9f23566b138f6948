"""SkelAnimation joint rotations, scales and blend shape weights as tracks, and ``reduce`` to
the fewest sample times shared by all of an animation's arrays.

pxr is the independent player throughout: ``UsdAttribute.Get`` and
``UsdSkel.AnimQuery.ComputeJointLocalTransformComponents`` at sub-frames of the input and
of the output.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt
from support.cli import assert_no_traceback, retime

from retime.formats.usd import read

BLENDER = Path(__file__).resolve().parent.parent / "fixtures" / "blender"
ARMATURE = BLENDER / "armature.usda"
ANIM = "/root/Rig/Rig/RigAction"

#: Frames of the stage built here, and the frame where its motion turns (eighths: the
#: scales are exact in half precision, the translations in float).
FRAMES = np.arange(0.0, 17.0)
TURN = 8.0


def _z_rotation(angle: float) -> Gf.Quatf:
    return Gf.Quatf(math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def build_stage(path: Path, turn: bool = True) -> Path:
    """A skeleton ``A`` -> ``A/B`` with an animation whose every array moves in straight
    lines (lerp) and at an even angular speed (slerp) from frame 0 to 16, turning at frame
    8 where ``turn``: two segments, exactly what 3 samples play. ``A/B``'s rotation turns
    about Z through 160 degrees (quaternions of both signs on the way), ``A`` moves and
    scales, one of two blend shapes ramps."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(16)
    root = UsdSkel.Root.Define(stage, "/Rig")
    skel = UsdSkel.Skeleton.Define(stage, "/Rig/Skel")
    skel.GetJointsAttr().Set(["A", "A/B"])
    rest = [Gf.Matrix4d(1), Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))]
    skel.GetRestTransformsAttr().Set(rest)
    skel.GetBindTransformsAttr().Set(rest)
    anim = UsdSkel.Animation.Define(stage, "/Rig/Anim")
    anim.GetJointsAttr().Set(["A", "A/B"])
    anim.GetBlendShapesAttr().Set(["smile", "blink"])
    for f in FRAMES:
        # 0..1 to the turn, then back towards 0.5 (a corner at the turn)
        s = f / TURN if f <= TURN or not turn else 1.0 - 0.5 * (f - TURN) / TURN
        if not turn:
            s = f / FRAMES[-1]
        angle = math.radians(160.0) * s
        sign = -1.0 if f > 11 else 1.0  # q and -q: one rotation
        q = _z_rotation(angle)
        anim.GetTranslationsAttr().Set(
            Vt.Vec3fArray([Gf.Vec3f(2.0 * s, 0.5 * s, 0.0), Gf.Vec3f(0.0, 1.0, 0.0)]), f
        )
        anim.GetRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0), q * sign]), f)
        anim.GetScalesAttr().Set(
            Vt.Vec3hArray([Gf.Vec3h(1.0 + s, 1.0, 1.0), Gf.Vec3h(1.0, 1.0, 1.0)]), f
        )
        anim.GetBlendShapeWeightsAttr().Set(Vt.FloatArray([s, 0.0]), f)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    UsdSkel.BindingAPI.Apply(root.GetPrim())
    stage.Save()
    return path


def anim_query(path: Path, anim: str) -> tuple[Usd.Stage, UsdSkel.AnimQuery]:
    stage = Usd.Stage.Open(str(path))
    query = UsdSkel.Cache().GetAnimQuery(UsdSkel.Animation(stage.GetPrimAtPath(anim)))
    return stage, query


def components(query: UsdSkel.AnimQuery, time: float) -> tuple[np.ndarray, ...]:
    """pxr's joint translations, rotations ``(w, x, y, z)`` and scales at ``time``."""
    t, r, s = query.ComputeJointLocalTransformComponents(time)
    rotations = np.array([[q.GetReal(), *q.GetImaginary()] for q in r])
    return np.asarray(t, dtype=np.float64), rotations, np.asarray(s, dtype=np.float64)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation angle, degrees, between unit quaternions of any sign."""
    dot = np.abs((a * b).sum(-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(2 * np.arccos(np.clip(dot, 0.0, 1.0)))


def reduce_json(src: Path, dst: Path, *args: str) -> dict:
    proc = retime("reduce", src, "-o", dst, "--json", *args)
    assert proc.returncode == 0, proc.stderr
    assert_no_traceback(proc)
    (result,) = json.loads(proc.stdout)["files"]
    return result


# ------------------------------------------------------------------ what pxr plays


def test_pxr_plays_quaternion_arrays_by_slerp_and_vectors_by_lerp(tmp_path):
    """The interpolation the shared samples are fitted to: between two samples pxr gives
    each quaternion of a ``quatf[]`` by slerp the shorter way round (not a normalised lerp:
    through 160 degrees the two differ by 5 degrees), each vector of a ``float3[]`` and
    ``half3[]`` and each weight by lerp; ``AnimQuery`` plays the same."""
    from retime.operations.shared_samples import play

    src = build_stage(tmp_path / "s.usda", turn=False)
    stage, query = anim_query(src, "/Rig/Anim")
    anim = stage.GetPrimAtPath("/Rig/Anim")
    names = ("translations", "rotations", "scales", "blendShapeWeights")
    arrays = {}
    for name in names:
        attr = anim.GetAttribute(name)
        arrays[name] = np.array([np.asarray(attr.Get(f), dtype=np.float64) for f in FRAMES])
    # two samples alone, at 0 and 16: what pxr plays between them at a quarter, a half and
    # 7/8 of the way (whole frames, where ``play`` gives its values)
    two = tmp_path / "two.usda"
    layer = stage.GetRootLayer()
    for name in names:
        spec = layer.GetAttributeAtPath(anim.GetPath().AppendProperty(name))
        for f in FRAMES[1:-1]:
            layer.EraseTimeSample(spec.path, float(f))
    layer.Export(str(two))
    stage, query = anim_query(two, "/Rig/Anim")
    anim = stage.GetPrimAtPath("/Rig/Anim")
    kept = np.array([0, 16])
    for time in (4.0, 8.0, 14.0):
        u = time / 16
        for name in names:
            values = arrays[name].reshape(FRAMES.size, 2, -1)
            # numpy reads a Gf quaternion as (x, y, z, w), the order the tracks use
            got = np.asarray(anim.GetAttribute(name).Get(time), dtype=np.float64).reshape(2, -1)
            want = play(FRAMES, kept, values, name == "rotations")[int(time)]
            if name == "rotations":  # q and -q are one rotation
                assert angle_between(got, want).max() < 1e-4
            else:
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-3)
        _, rotations, _ = components(query, time)
        q = arrays["rotations"][[0, -1], 1]  # (x, y, z, w)
        want = play(np.array([0.0, 16.0, time]), np.array([0, 1]), q[[0, 1, 0]][:, None], True)
        assert angle_between(rotations[1], np.roll(want[2, 0], 1)) < 1e-3
        halfway = q[0] + u * (np.sign(q[0] @ q[1]) * q[1] - q[0])
        if time == 4.0:  # a normalised lerp is well off it
            assert angle_between(rotations[1], np.roll(halfway, 1)) > 1.0


# --------------------------------------------------------------------------- reading


def test_joint_rotations_scales_and_weights_are_tracks_with_values(tmp_path):
    """Every element that moves in ``rotations``, ``scales`` or ``blendShapeWeights`` is a
    track of its own, with pxr's values (rotations as (x, y, z, w)), of the animation's rig;
    the elements that stay put are none; only reduce changes them, and smooth and even say
    so."""
    src = build_stage(tmp_path / "s.usda")
    tracks = {(t.target, t.path): t for t in read(src).tracks}
    stage = Usd.Stage.Open(str(src))
    anim = stage.GetPrimAtPath("/Rig/Anim")
    rotation = tracks["/Rig/Anim[A/B]", "rotation"]
    scale = tracks["/Rig/Anim[A]", "scale"]
    weight = tracks["/Rig/Anim[smile]", "weights"]
    for track, name, index in (
        (rotation, "rotations", 1),
        (scale, "scales", 0),
        (weight, "blendShapeWeights", 0),
    ):
        attr = anim.GetAttribute(name)
        np.testing.assert_array_equal(track.times, attr.GetTimeSamples())
        want = np.array([np.asarray(attr.Get(f), dtype=np.float64)[index] for f in FRAMES])
        np.testing.assert_array_equal(track.values, want.reshape(FRAMES.size, -1))
        assert track.rig.name == "/Rig/Anim" and track.reduce_only
        assert track.label == name
    q = anim.GetAttribute("rotations").Get(5.0)[1]
    np.testing.assert_array_equal(rotation.values[5], [*q.GetImaginary(), q.GetReal()])
    assert rotation.rig.depth == 1 and scale.rig.depth == 0 and weight.rig.depth is None
    assert ("/Rig/Anim[A]", "rotation") not in tracks  # A's rotation stays put
    assert ("/Rig/Anim[blink]", "weights") not in tracks
    for command in ("smooth", "even"):
        proc = retime(command, src, "-o", tmp_path / f"{command}.usda", "--json", "--dry-run")
        assert proc.returncode == 0, proc.stderr
        (result,) = json.loads(proc.stdout)["files"]
        skipped = {(t["target"], t["path"]): t["reason"] for t in result["skipped"]}
        assert skipped["/Rig/Anim[A]", "scale"].startswith("joint scales: only reduce")
        assert skipped["/Rig/Anim[smile]", "weights"].startswith("blend shape weights: only")
        if command == "even":  # smooth says its rule smooths no quaternions
            assert skipped["/Rig/Anim[A/B]", "rotation"].startswith("joint rotations: only")


# --------------------------------------------------------------------------- reduce


def test_reduce_writes_every_array_at_the_fewest_shared_times(tmp_path):
    """Motion that is straight (and at an even angular speed) on either side of frame 8:
    every array comes back as its samples at frames 0, 8 and 16, bit for bit, and pxr
    plays the output as the input at every quarter frame; the joints and blend shapes are
    as they were."""
    src = build_stage(tmp_path / "s.usda")
    out = tmp_path / "out.usda"
    result = reduce_json(src, out)
    changed = {(t["target"], t["path"]): t["outcome"] for t in result["changed"]}
    # A's translation and scale, A/B's rotation, the smile
    assert len(changed) == 4
    assert {o["keys_after"] for o in changed.values()} == {3}
    stages = [Usd.Stage.Open(str(p)) for p in (src, out)]
    before, after = (st.GetPrimAtPath("/Rig/Anim") for st in stages)
    for name in ("translations", "rotations", "scales", "blendShapeWeights"):
        attr = after.GetAttribute(name)
        assert attr.GetTimeSamples() == [0.0, 8.0, 16.0], name
        for f in (0.0, 8.0, 16.0):
            assert attr.Get(f) == before.GetAttribute(name).Get(f)
    for name in ("joints", "blendShapes"):
        assert after.GetAttribute(name).Get() == before.GetAttribute(name).Get()
    _stage0, q0 = anim_query(src, "/Rig/Anim")  # the stage outlives the query
    _stage1, q1 = anim_query(out, "/Rig/Anim")
    for time in np.arange(0.0, 16.01, 0.25):
        (t0, r0, s0), (t1, r1, s1) = components(q0, time), components(q1, time)
        np.testing.assert_allclose(t1, t0, rtol=0, atol=1e-6)
        assert angle_between(r0, r1).max() < 1e-3
        np.testing.assert_allclose(s1, s0, rtol=0, atol=2e-3)  # half precision
        w0, w1 = (
            np.asarray(p.GetAttribute("blendShapeWeights").Get(time)) for p in (before, after)
        )
        np.testing.assert_allclose(w1, w0, rtol=0, atol=1e-6)


def test_blender_armature_comes_back_with_fewer_shared_samples_within_tolerance(tmp_path):
    """Blender's USD armature (three joints, Bezier keys sampled at each of 61 frames): at 1 cm and
    1 degree per channel (``--error local``) its joints share 32 samples (the authored keys
    are at 16 distinct frames; between them the Bezier curves bend, which linear samples
    must follow), and pxr plays every joint within the tolerances at every quarter frame. At
    the default 0.1 mm and 0.05 degrees every frame is needed: the joints are kept, already
    sparse."""
    out = tmp_path / "a.usda"
    per_channel = ("--error", "local")
    result = reduce_json(
        ARMATURE, out, *per_channel, "--tolerance", "0.01", "--angle-tolerance", "1"
    )
    joints = [t for t in result["changed"] if t["target"].startswith(ANIM + "[")]
    assert len(joints) == 6
    (count,) = {t["outcome"]["keys_after"] for t in joints}
    assert count < 40
    stage = Usd.Stage.Open(str(out))
    anim = stage.GetPrimAtPath(ANIM)
    times = anim.GetAttribute("translations").GetTimeSamples()
    assert len(times) == count and anim.GetAttribute("rotations").GetTimeSamples() == times
    source_stage = Usd.Stage.Open(str(ARMATURE))
    source = source_stage.GetPrimAtPath(ANIM)
    for name in ("translations", "rotations"):
        for t in times:
            assert anim.GetAttribute(name).Get(t) == source.GetAttribute(name).Get(t)
    _stage0, q0 = anim_query(ARMATURE, ANIM)  # the stage outlives the query
    _stage1, q1 = anim_query(out, ANIM)
    worst_t = worst_r = 0.0
    for time in np.arange(1.0, 61.001, 0.25):
        (t0, r0, _), (t1, r1, _) = components(q0, time), components(q1, time)
        worst_t = max(worst_t, float(np.linalg.norm(t1 - t0, axis=-1).max()))
        worst_r = max(worst_r, float(angle_between(r0, r1).max()))
    assert worst_t <= 0.01 * (1 + 1e-6) and worst_r <= 1.0 + 1e-3
    kept = reduce_json(ARMATURE, tmp_path / "b.usda", *per_channel, "--dry-run")
    reasons = [t["reason"] for t in kept["unchanged"] if t["target"].startswith(ANIM + "[")]
    assert len(reasons) == 6 and all("no fewer shared samples" in r for r in reasons)


def test_blender_armature_object_space_budget_holds_in_pxr(tmp_path):
    """``--error object``: the 5 cm budget is shared down the chain (the skeleton's joint
    paths are its hierarchy) and measured on the output; pxr's skeleton-space joint
    transforms of the output move every point within 10 cm of a joint by at most the
    budget at every frame."""
    out = tmp_path / "a.usda"
    result = reduce_json(ARMATURE, out, "--error", "object", "--tolerance", "0.05")
    joints = [t for t in result["changed"] if t["target"].startswith(ANIM + "[")]
    assert len(joints) == 6
    assert max(t["outcome"]["object_error"] for t in joints) <= 0.05
    assert joints[0]["outcome"]["keys_after"] < 61
    _stage0, q0 = anim_query(ARMATURE, ANIM)  # the stage outlives the query
    _stage1, q1 = anim_query(out, ANIM)
    worst = 0.0
    for time in np.arange(1.0, 62.0):
        m0 = _skel_space(q0, time)
        m1 = _skel_space(q1, time)
        for a, b in zip(m0, m1, strict=True):
            # the origin and the points 10 cm along each axis of the joint, carried by each
            points = np.vstack([np.zeros(3), 0.1 * np.eye(3), -0.1 * np.eye(3)])
            pa = points @ a[:3, :3] + a[3, :3]  # USD's row vectors
            pb = points @ b[:3, :3] + b[3, :3]
            worst = max(worst, float(np.linalg.norm(pa - pb, axis=1).max()))
    assert 0 < worst <= 0.05 * (1 + 1e-6)


def _skel_space(query: UsdSkel.AnimQuery, time: float) -> list[np.ndarray]:
    """Skeleton-space joint matrices: each joint's local transform (pxr's components: the
    armature has no scales, which ``ComputeJointLocalTransforms`` needs) after its
    parent's."""
    translations, rotations, _ = query.ComputeJointLocalTransformComponents(time)
    local = [
        np.array(Gf.Matrix4d(Gf.Rotation(Gf.Quatd(q)), Gf.Vec3d(t)))
        for t, q in zip(translations, rotations, strict=True)
    ]
    joints = [str(j) for j in query.GetJointOrder()]
    out: dict[str, np.ndarray] = {}
    for joint, m in zip(joints, local, strict=True):
        parent = joint.rpartition("/")[0]
        out[joint] = m @ out[parent] if parent in out else m
    return [out[j] for j in joints]


def test_reduce_keeps_the_animation_when_not_every_track_is_chosen(tmp_path):
    """``--paths translation``: the rotations stay, so the shared times must, and every
    joint track of the animation is kept, saying why; the file's animation is as it was."""
    src = build_stage(tmp_path / "s.usda")
    out = tmp_path / "out.usda"
    result = reduce_json(src, out, "--paths", "translation")
    kept = {
        (t["target"], t["path"]): t["reason"]
        for t in result["skipped"]
        if t["target"].startswith("/Rig/Anim[")
    }
    assert "reduced for all of its tracks together" in kept["/Rig/Anim[A]", "translation"]
    assert kept["/Rig/Anim[A/B]", "rotation"] == "rotation not selected (--paths)"
    assert not result["changed"]


def test_an_unread_array_keeps_the_animation(tmp_path):
    """A value block among the rotations: they are kept as they are (listed with their key
    times), so the other arrays keep every sample too."""
    src = build_stage(tmp_path / "s.usda")
    stage = Usd.Stage.Open(str(src))
    from pxr import Sdf

    UsdSkel.Animation(stage.GetPrimAtPath("/Rig/Anim")).GetRotationsAttr().Set(
        Sdf.ValueBlock(), 5.0
    )
    stage.Save()
    result = reduce_json(src, tmp_path / "out.usda", "--dry-run")
    kept = {(t["target"], t["label"]): t["reason"] for t in result["skipped"]}
    assert "does not read keeps its samples" in kept["/Rig/Anim[A]", "translations"]
    assert kept["/Rig/Anim", "rotations"].startswith("joint rotations: kept as they are")
    assert not result["changed"]


# ------------------------------------------------------------------- the search itself


@pytest.mark.parametrize("rotation", [False, True])
def test_fewest_times_keeps_every_sample_within_tolerance(rotation):
    """Every sample played from the kept ones is within its element's tolerance, the first
    and last are kept, and a motion that bends everywhere needs more samples the tighter
    the tolerance."""
    from retime.operations.shared_samples import Channel, deviation, fewest_times, play

    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.5, 1.5, 80))
    if rotation:
        angles = np.sin(t / 9)[:, None] * np.array([1.0, 2.0])
        v = np.stack(
            [np.zeros_like(angles), np.zeros_like(angles), np.sin(angles), np.cos(angles)], -1
        )
    else:
        v = np.stack([np.sin(t / 7), np.cos(t / 5), t / 30], -1)[:, None, :] * [[1.0], [3.0]]
    counts = []
    for tol in (1e-1, 1e-2, 1e-3):
        tolerances = np.array([tol, tol / 2])
        kept = fewest_times(t, [Channel(v, tolerances, rotation)])
        assert kept[0] == 0 and kept[-1] == t.size - 1
        assert (deviation(play(t, kept, v, rotation), v, rotation) <= tolerances).all()
        counts.append(kept.size)
    assert counts[0] < counts[1] < counts[2] <= t.size


def _shared_tracks(path: Path) -> list:
    return [t for t in read(path).tracks if getattr(t.source, "shared_samples", None)]


def _channels(tracks: list, angle: float, distance: float) -> list:
    from retime.operations.shared_samples import Channel

    return [
        Channel(
            t.values[:, None, :],
            np.array([math.radians(angle) if t.path == "rotation" else distance]),
            t.path == "rotation",
        )
        for t in tracks
    ]


@pytest.mark.parametrize(
    ("name", "angle", "distance"), [("armature", 1.0, 0.01), ("walk", 2.0, 0.02)]
)
def test_fewest_times_is_the_fewest_on_blender_exports(name, angle, distance):
    """The greedy search keeps as few samples as the exact shortest path over every
    segment that holds (each checked as the search checks it)."""
    from retime.operations.shared_samples import _holds, fewest_times

    tracks = _shared_tracks(BLENDER / f"{name}.usda")
    times = tracks[0].times
    channels = _channels(tracks, angle, distance)
    fewest = [1] + [0] * (times.size - 1)
    for j in range(1, times.size):
        fewest[j] = min(fewest[i] + 1 for i in range(j) if _holds(times, channels, i, j))
    assert fewest_times(times, channels).size == fewest[-1] < times.size


def test_fewer_samples_as_the_tolerance_grows():
    """On Blender's armature a looser tolerance never keeps more shared samples."""
    from retime.operations.shared_samples import fewest_times

    tracks = _shared_tracks(ARMATURE)
    counts = [
        fewest_times(tracks[0].times, _channels(tracks, 100 * d, d)).size
        for d in (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2)
    ]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1]


def test_blender_walk_joints_come_back_at_their_authored_frames(tmp_path):
    """Blender's USD walk (every bone keyed at frames 1, 7, 13, 19 and 25, sampled at every frame):
    within 5 degrees and 5 cm per channel its joints come back at exactly those five frames,
    the first and last samples equal (the cycle closes), and pxr plays every joint within
    the tolerance at every quarter frame."""
    src = BLENDER / "walk.usda"
    out = tmp_path / "walk.usda"
    reduce_json(src, out, "--error", "local", "--tolerance", "0.05", "--angle-tolerance", "5")
    stage = Usd.Stage.Open(str(out))
    anim = "/root/Walker/Walker/Walk"
    rotations = stage.GetPrimAtPath(anim).GetAttribute("rotations")
    assert rotations.GetTimeSamples() == [1.0, 7.0, 13.0, 19.0, 25.0]
    assert rotations.Get(1.0) == rotations.Get(25.0)
    _stage0, q0 = anim_query(src, anim)
    _stage1, q1 = anim_query(out, anim)
    worst = max(
        float(angle_between(components(q0, t)[1], components(q1, t)[1]).max())
        for t in np.arange(1.0, 25.001, 0.25)
    )
    assert 0 < worst <= 5.0 + 1e-3


def test_the_skeleton_is_the_stages_hierarchy():
    """The USD reader gives the joints of each SkelAnimation as a node tree (what
    ``--error object`` splits its budget down): a joint's parent is the joint its path names
    above it, its rest transform the animation's first sample."""
    asset = read(ARMATURE)
    h = asset.hierarchy()
    assert h.keys == tuple(f"{ANIM}[{j}]" for j in ("Root", "Root/Mid", "Root/Mid/Tip"))
    assert h.parents.tolist() == [-1, 0, 1]
    rotation = {t.target: t for t in asset.tracks if t.label == "rotations" and t.keys}
    np.testing.assert_array_equal(h.rotation[2], rotation[h.keys[2]].values[0])
    np.testing.assert_array_equal(h.scale, np.ones((3, 3)))  # Blender writes no scales


def test_even_treats_blenders_usd_walk_as_the_loop_it_is(tmp_path):
    """With the joints' rotations read, ``even --loop auto`` finds the walk's loop: it
    writes what ``--loop on`` writes (the seam an interior key of the warp), not the open
    clip's ``--loop off``."""
    src = BLENDER / "walk.usda"
    outputs = {}
    for mode in ("auto", "on", "off"):
        outputs[mode] = tmp_path / f"{mode}.usda"
        proc = retime("even", src, "-o", outputs[mode], "--loop", mode)
        assert proc.returncode == 0, proc.stderr
    assert outputs["auto"].read_bytes() == outputs["on"].read_bytes()
    assert outputs["auto"].read_bytes() != outputs["off"].read_bytes()


def test_a_referenced_animation_is_reduced_in_stage_time(tmp_path):
    """An animation referenced with a time offset and scale (stage time ``2 t + 5``): its
    fewer shared samples are written as a stronger opinion in the scene's root layer, at
    stage times, with the referenced layer as it was."""
    from pxr import Sdf

    build_stage(tmp_path / "anim.usda")
    anim_layer = tmp_path / "anim.usda"
    before = anim_layer.read_bytes()
    scene = Usd.Stage.CreateNew(str(tmp_path / "scene.usda"))
    prim = scene.DefinePrim("/Shot/Anim")
    prim.GetReferences().AddReference("./anim.usda", "/Rig/Anim", Sdf.LayerOffset(5.0, 2.0))
    scene.Save()
    out = tmp_path / "out.usda"
    result = reduce_json(tmp_path / "scene.usda", out)
    assert {t["outcome"]["keys_after"] for t in result["changed"]} == {3}
    assert anim_layer.read_bytes() == before
    source, written = (Usd.Stage.Open(str(p)) for p in (tmp_path / "scene.usda", out))
    for name in ("translations", "rotations", "scales", "blendShapeWeights"):
        attr = written.GetPrimAtPath("/Shot/Anim").GetAttribute(name)
        assert attr.GetTimeSamples() == [5.0, 21.0, 37.0], name
        old = source.GetPrimAtPath("/Shot/Anim").GetAttribute(name)
        for time in (5.0, 21.0, 37.0):
            assert attr.Get(time) == old.Get(time)
