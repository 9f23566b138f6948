"""retime's Blender add-on (``retime/blender/``): a glTF import that keeps CUBICSPLINE tangents.

Blender's glTF importer keeps a CUBICSPLINE key's value and gives it AUTO handles, so every
CUBICSPLINE file plays in Blender with Blender's curve. The add-on sets FREE handles from the
file's tangents. Checked here, in every Blender release of ``support.blender.RELEASES``
found (4.5 and 5.0; a missing release is skipped, saying how to install it):

* the zip ``python -m retime.blender`` builds installs through Blender's own mechanisms
  (as an extension and as a legacy add-on) and adds its File > Import entry;
* with it, CUBICSPLINE files play within :data:`METRES` and :data:`DEGREES` of three.js
  (the suite's GLTFLoader harness, tests/node/sample.mjs), world transforms at every quarter
  frame: Blender's own sparse exports (a cube, a camera and its target, a 3-bone rig) and
  ``retime reduce`` outputs of Blender's sampled exports and of CesiumMan (19 joints);
* without it, the same files play farther off than that (so the check can fail).

Bones are compared by their world head (the joint's world origin) and their world rotation
up to the constant rotation the importer gives each bone's axes (measured at the first
frame): ``R_blender(t) = R_three(t) R_rest``. Blender's objects and bones by name.

The pure-Python parts (the file reader, the handle formula, the zip) are checked without
Blender.
"""

from __future__ import annotations

import base64
import json
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import BLENDER_FIXTURES, CESIUM_GLB, MODELS, ROOT
from support import blender as bl
from support.node_tools import require_node_modules, three_sample

from retime import __version__
from retime.blender import bl_info
from retime.blender.build import MANIFEST, PACKAGE, build
from retime.blender.gltf_samplers import GltfReadError, Reader, cubic_samplers
from retime.blender.handles import handles, slerp_tangents

#: The issue's bar: float32 precision of three.js, in metres and degrees.
METRES = 1e-5
DEGREES = 0.01
WEIGHTS = 1e-5  #: morph target weights (float32 steps near 1 are 6e-8)
FPS = 24.0  # Blender's default scene rate, which the importer maps seconds to frames with
#: Every quarter frame over the longest file (the objects' 1..61; CesiumMan's 0..49).
FRAMES = np.arange(0.0, 61.0 + 1e-9, 0.25)

SPARSE = ("object_sparse", "camera_sparse", "armature_sparse")
#: ``retime reduce`` (its defaults, then the arguments given) of each file.
REDUCED: dict[str, tuple[Path, tuple[str, ...]]] = {
    "object_reduced": (BLENDER_FIXTURES / "object_sampled.glb", ()),
    "armature_reduced": (BLENDER_FIXTURES / "armature_sampled.glb", ()),
    # per channel, the rig's Root and Mid rotations are int16 cubic keys (its Tip int16 LINEAR)
    "armature_local": (BLENDER_FIXTURES / "armature_sampled.glb", ("--error", "local")),
    "cesium_reduced": (CESIUM_GLB, ()),
    "morph_reduced": (
        MODELS / "AnimatedMorphCube" / "glTF-Binary" / "AnimatedMorphCube.glb",
        (),
    ),
}
#: The reduced files whose rotations must include normalized int16 CUBICSPLINE samplers (the
#: default ``--rotations int16``), whose tangents the add-on must dequantize (``c / 32767``).
INT16_CUBIC = ("armature_local", "cesium_reduced")
#: LINEAR rotations only: Blender blends quaternions linearly, glTF (and three.js) slerps.
LINEAR = {"cesium_linear": CESIUM_GLB}
CASES = (*SPARSE, *REDUCED, *LINEAR)


# ---- the files ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Blender's sparse exports as they are and ``retime reduce`` of the sampled files."""
    out = tmp_path_factory.mktemp("reduced")
    found = {name: BLENDER_FIXTURES / f"{name}.glb" for name in SPARSE}
    for name, (src, args) in REDUCED.items():
        found[name] = out / f"{name}.glb"
        run = subprocess.run(
            [sys.executable, "-m", "retime", "reduce", str(src), "-o", str(found[name]), *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=False,
        )
        assert run.returncode == 0, run.stderr
    for name, path in found.items():
        assert cubic_samplers(str(path)), f"{name}: no CUBICSPLINE sampler to test"
    for name in INT16_CUBIC:
        assert int16_cubic_rotations(found[name]), f"{name}: no int16 CUBICSPLINE rotation"
    return {**found, **LINEAR}


def int16_cubic_rotations(path: Path) -> int:
    """How many rotation channels of ``path`` are CUBICSPLINE samplers whose output is
    normalized SHORT (glTF 2.0, 3.11: rotations may be stored as normalized integers)."""
    doc = pygltflib.GLTF2().load(str(path))
    found = 0
    for anim in doc.animations:
        for channel in anim.channels:
            sampler = anim.samplers[channel.sampler]
            output = doc.accessors[sampler.output]
            found += (
                channel.target.path == "rotation"
                and sampler.interpolation == "CUBICSPLINE"
                and output.componentType == pygltflib.SHORT
                and bool(output.normalized)
            )
    return found


@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The zip, built by the documented command."""
    return bl.build_addon(tmp_path_factory.mktemp("addon") / "retime_blender.zip", ROOT)


# ---- three.js: the independent player ------------------------------------------------------------


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of ``(..., 4)`` quaternions ``(w, x, y, z)``."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def degrees_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle of the rotation between unit quaternions, in degrees."""
    dot = np.abs(np.sum(a * b, axis=-1)) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` rotated by unit quaternions ``q`` (w, x, y, z)."""
    p = np.concatenate([np.zeros((*v.shape[:-1], 1)), v], axis=-1)
    return qmul(qmul(q, p), qconj(q))[..., 1:]


def matrix_quaternion(m: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` of a rotation matrix (Shepperd's method)."""
    w, x, y, z = (
        np.sqrt(max(0.0, 1 + m[0, 0] + m[1, 1] + m[2, 2])) / 2,
        np.sqrt(max(0.0, 1 + m[0, 0] - m[1, 1] - m[2, 2])) / 2,
        np.sqrt(max(0.0, 1 - m[0, 0] + m[1, 1] - m[2, 2])) / 2,
        np.sqrt(max(0.0, 1 - m[0, 0] - m[1, 1] + m[2, 2])) / 2,
    )
    x = np.copysign(x, m[2, 1] - m[1, 2])
    y = np.copysign(y, m[0, 2] - m[2, 0])
    z = np.copysign(z, m[1, 0] - m[0, 1])
    return np.array([w, x, y, z])


def three_world(path: Path, frames: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """World position and rotation (Blender's axes, ``(w, x, y, z)``) of every node that an
    animation moves (itself or an ancestor), by node index, as three.js plays the file at
    ``frames / FPS`` seconds (all animations at once, as import_check.py plays them).

    three.js gives each animated node's local translation, rotation and scale; the
    hierarchy is composed here (T R S per node: position ``p_parent + R_parent (S_parent
    t)``, exact for the uniform scales of these files), the static nodes from the file."""
    gltf = pygltflib.GLTF2().load(str(path))
    n, count = len(gltf.nodes), frames.size
    t = np.zeros((n, count, 3))
    r = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, count, 1))
    s = np.ones((n, count, 3))
    moving = set()
    for i, node in enumerate(gltf.nodes):
        if node.matrix is not None:  # static: T R S of it (column-major, no shear)
            m = np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
            t[i], s[i] = m[:3, 3], np.linalg.norm(m[:3, :3], axis=0)
            r[i] = matrix_quaternion(m[:3, :3] / s[i][0])
            continue
        if node.translation is not None:
            t[i] = node.translation
        if node.rotation is not None:
            x, y, z, w = node.rotation
            r[i] = [w, x, y, z]
        if node.scale is not None:
            s[i] = node.scale
    sample = three_sample(path, times=[float(f) / FPS for f in frames])
    for clip in sample["clips"]:
        for track in clip["tracks"]:
            i, values = track["node"], np.asarray(track["values"], dtype=np.float64)
            if i is None or track["path"] not in ("translation", "rotation", "scale"):
                continue
            moving.add(i)
            if track["path"] == "translation":
                t[i] = values
            elif track["path"] == "scale":
                s[i] = values
            else:
                r[i] = values[:, [3, 0, 1, 2]] / np.linalg.norm(values, axis=-1, keepdims=True)
    parent = {c: i for i, node in enumerate(gltf.nodes) for c in node.children or []}
    world: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def visit(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if i not in world:
            if i in parent:
                pp, pr, ps = visit(parent[i])
                world[i] = (pp + rotate(pr, ps * t[i]), qmul(pr, r[i]), ps * s[i])
            else:
                world[i] = (t[i], r[i], s[i])
        return world[i]

    def chain(i: int) -> list[int]:
        return [i, *chain(parent[i])] if i in parent else [i]

    found = {}
    for i in range(n):
        up = chain(i)
        if moving.isdisjoint(up):
            continue
        p, q, _ = visit(i)
        found[i] = (bl.gltf_to_blender(p), np.stack([q[:, 0], q[:, 1], -q[:, 3], q[:, 2]], -1))
    return found


def deviations(path: Path, played: dict) -> dict[str, tuple[float, float]]:
    """Largest distance (m) and angle (°) between what Blender played and three.js, by
    Blender name (object, or ``ARMATURE/BONE``) of every animated node Blender has."""
    gltf = pygltflib.GLTF2().load(str(path))
    joints = {j for skin in gltf.skins for j in skin.joints}
    expected = three_world(path, np.asarray(played["frames"]))
    found = {}
    for i, (pos, rot) in expected.items():
        name = gltf.nodes[i].name
        if i in joints:
            keys = [k for k in played["bones"] if k.split("/", 1)[1] == name]
            assert len(keys) == 1, f"{path.name}: bone {name!r} in Blender: {keys}"
            got = played["bones"][keys[0]]
        elif name in played["objects"] and gltf.nodes[i].skin is None:
            got = played["objects"][name]
        else:
            continue
        where = np.asarray(got["location"])
        turn = np.asarray(got["rotation"])
        rest = qmul(qconj(rot[0]), turn[0])  # the importer's constant bone-axis rotation
        metres = float(np.linalg.norm(where - pos, axis=-1).max())
        angle = float(degrees_between(turn, qmul(rot, np.broadcast_to(rest, rot.shape))).max())
        found[keys[0] if i in joints else name] = (metres, angle)
    sample = three_sample(path, times=[float(f) / FPS for f in played["frames"]])
    for clip in sample["clips"]:
        for track in clip["tracks"]:
            if track["path"] != "weights":
                continue
            name = gltf.nodes[track["node"]].name
            want = np.asarray(track["values"], dtype=np.float64)
            got = np.asarray(played["weights"][name])
            assert got.shape == want.shape, (name, got.shape, want.shape)
            found[f"{name} weights"] = (float(np.abs(got - want).max()), 0.0)
    assert found, f"{path.name}: no animated node to compare"
    return found


# ---- Blender, per release ----------------------------------------------------------------------


@pytest.fixture(scope="module", params=sorted(bl.RELEASES))
def blender(request: pytest.FixtureRequest) -> bl.Blender:
    """Blender of one supported release (skipped, saying how to get it, when absent)."""
    release = request.param
    try:
        found = bl.find_release(release)
    except bl.BlenderUnusable as exc:
        pytest.fail(str(exc), pytrace=False)
    if found is None:
        pytest.skip(f"Blender (bpy {release}) is not installed: {bl.enable(release)}")
    return found


_RUNS: dict[tuple[str, bool], bl.AddonRun] = {}


def run(
    blender: bl.Blender, addon_zip: Path, files: dict[str, Path], tmp: Path, without: bool
) -> bl.AddonRun:
    """All cases in one Blender process per release, with or without the add-on."""
    key = (blender.python, without)
    if key not in _RUNS:
        require_node_modules()
        paths = [files[c] for c in CASES]
        _RUNS[key] = bl.addon_play(
            blender, addon_zip, paths, FRAMES, tmp / f"user-{without}", without=without
        )
    return _RUNS[key]


@pytest.mark.parametrize("install", ["extension", "legacy"])
def test_zip_installs_in_blender(blender, addon_zip, tmp_path, install):
    """Blender's own installers accept the zip, the File > Import entry exists and its
    operator imports a CUBICSPLINE file with the file's tangents."""
    path = BLENDER_FIXTURES / "armature_sparse.glb"
    got = bl.addon_play(
        blender, addon_zip, [path], FRAMES[::8], tmp_path, install=install, operator=True
    )
    module = f"bl_ext.user_default.{PACKAGE}" if install == "extension" else PACKAGE
    assert got.installed == {"installed": module, "operator": True, "menu": True}
    doc = got.files[path]
    assert doc["handles"] == {"FREE": 2 * 83, "other": 0}
    for name, (metres, angle) in deviations(path, doc).items():
        assert metres <= METRES and angle <= DEGREES, (name, metres, angle)


@pytest.mark.parametrize("case", CASES)
def test_addon_plays_the_files_tangents(blender, addon_zip, files, tmp_path_factory, case):
    played = run(blender, addon_zip, files, tmp_path_factory.mktemp("u"), False).files
    doc = played[files[case]]
    assert doc["summary"]["skipped"] == [], doc["summary"]
    assert doc["summary"]["channels"] + doc["summary"]["slerp"] > 0
    assert doc["handles"]["other"] == 0, "a CUBICSPLINE key kept the importer's AUTO handles"
    for name, (metres, angle) in deviations(files[case], doc).items():
        if name.endswith(" weights"):
            assert metres <= WEIGHTS, f"{case} in {blender.version}: {name} {metres:.3g} off"
            continue
        assert metres <= METRES, f"{case} in {blender.version}: {name} {metres:.3g} m off"
        assert angle <= DEGREES, f"{case} in {blender.version}: {name} {angle:.3g}° off"


@pytest.mark.parametrize("case", CASES)
def test_without_the_addon_blender_plays_its_own_curve(
    blender, addon_zip, files, tmp_path_factory, case
):
    """Blender's importer alone (the add-on installed and enabled: its hook leaves ordinary
    glTF imports alone) plays the keys with AUTO handles, farther off than the bar."""
    played = run(blender, addon_zip, files, tmp_path_factory.mktemp("u"), True).files
    if case not in LINEAR:
        assert played[files[case]]["handles"]["FREE"] == 0
    found = deviations(files[case], played[files[case]])
    assert any(m > METRES or a > DEGREES for m, a in found.values()), (case, found)


# ---- without Blender -----------------------------------------------------------------------------


def test_reader_reads_the_tangents_as_written():
    """The add-on's reader gives the file's accessor (a, v, b) triplets, by pygltflib."""
    path = BLENDER_FIXTURES / "object_sparse.glb"
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()
    found = cubic_samplers(str(path))
    assert found
    for (a, s), sampler in found.items():
        acc = gltf.accessors[gltf.animations[a].samplers[s].output]
        view = gltf.bufferViews[acc.bufferView]
        width = {"VEC3": 3, "VEC4": 4}[acc.type]
        raw = np.frombuffer(
            blob, np.float32, acc.count * width, view.byteOffset + (acc.byteOffset or 0)
        ).reshape(-1, 3, width)
        np.testing.assert_array_equal(sampler.in_tangents, raw[:, 0])
        np.testing.assert_array_equal(sampler.values, raw[:, 1])
        np.testing.assert_array_equal(sampler.out_tangents, raw[:, 2])


def test_reader_refuses_a_short_cubic_output(tmp_path):
    doc = json.loads((ROOT / "fixtures" / "made" / "every_channel.gltf").read_text())
    doc["accessors"][doc["animations"][0]["samplers"][2]["output"]]["count"] -= 1
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(doc))
    with pytest.raises(GltfReadError, match=r"bad\.gltf: animation 0 sampler 2: "):
        cubic_samplers(str(bad))


def test_handles_at_a_third_are_the_hermite():
    """A Bezier segment with the add-on's handles is the glTF Hermite (spec Appendix C)."""
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.05, 1.0, 6))
    frames = times * 30.0
    v, a, b = rng.normal(size=(3, 6))
    left, right = handles(frames, times, v, a, b)
    for k in range(5):
        s = np.linspace(0.0, 1.0, 11)
        p0, p1, p2, p3 = (frames[k], v[k]), right[k], left[k + 1], (frames[k + 1], v[k + 1])
        bez = [
            (1 - s) ** 3 * p0[i]
            + 3 * (1 - s) ** 2 * s * p1[i]
            + 3 * (1 - s) * s**2 * p2[i]
            + s**3 * p3[i]
            for i in (0, 1)
        ]
        d = times[k + 1] - times[k]
        h = (
            (2 * s**3 - 3 * s**2 + 1) * v[k]
            + (s**3 - 2 * s**2 + s) * d * b[k]
            + (-2 * s**3 + 3 * s**2) * v[k + 1]
            + (s**3 - s**2) * d * a[k + 1]
        )
        np.testing.assert_allclose(bez[0], frames[k] + s * (frames[k + 1] - frames[k]))
        np.testing.assert_allclose(bez[1], h, atol=1e-12)


def test_zip_is_one_folder_with_manifest_and_bl_info(addon_zip, tmp_path):
    with zipfile.ZipFile(addon_zip) as zf:
        names = sorted(zf.namelist())
        manifest = zf.read(f"{PACKAGE}/blender_manifest.toml").decode()
    assert names == [
        f"{PACKAGE}/{n}"
        for n in (
            "__init__.py",
            "addon.py",
            "blender_manifest.toml",
            "gltf_samplers.py",
            "handles.py",
        )
    ]
    assert manifest == MANIFEST and f'version = "{__version__}"' in manifest
    assert ".".join(map(str, bl_info["version"])) == __version__
    again = build(tmp_path / "again.zip")
    assert again.read_bytes() == addon_zip.read_bytes(), "the build is not reproducible"


def test_zip_build_error_is_one_line(tmp_path):
    out = tmp_path / "missing" / "x.zip"
    run = subprocess.run(
        [sys.executable, "-m", "retime.blender", "-o", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert run.returncode == 1
    assert run.stderr.count("\n") == 1 and str(out) in run.stderr, run.stderr
    assert not out.parent.exists()


@pytest.mark.parametrize(("degrees", "bound"), [(5.7, 1e-5), (22.9, 2e-5), (57.3, 1.2e-3)])
def test_slerp_tangents_follow_the_great_arc(degrees, bound):
    """The cubic with slerp's end derivatives, normalised (what Blender plays), stays within
    ``bound`` degrees of slerp over a segment turning ``degrees``; nlerp is far worse."""
    half = np.radians(degrees) / 2
    axis = np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = np.array([np.cos(half), *(np.sin(half) * axis)])
    times, frames = [0.5, 0.9], [12.0, 21.6]
    a, b = slerp_tangents(times, [q0, q1])
    u = np.linspace(0.0, 1.0, 101)
    curve = []
    for i in range(4):
        left, right = handles(frames, times, [q0[i], q1[i]], [a[0][i], a[1][i]], [b[0][i], b[1][i]])
        p0, p1, p2, p3 = q0[i], right[0][1], left[1][1], q1[i]
        curve.append(
            (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u**2 * p2 + u**3 * p3
        )
    played = np.stack(curve, axis=-1)
    slerp = np.stack([np.cos(u * half), *(np.sin(u * half)[None] * axis[:, None])], axis=-1)
    nlerp = (1 - u)[:, None] * q0 + u[:, None] * q1
    worst = degrees_between(played, slerp).max()
    assert worst <= bound
    assert degrees_between(nlerp, slerp).max() > 10 * worst


def _view(doc: dict, folder: Path, index: int, offset: int, dtype: str, count: int) -> np.ndarray:
    """``count`` items of ``dtype`` from buffer view ``index`` (tightly packed views)."""
    view = doc["bufferViews"][index]
    data = (folder / doc["buffers"][view["buffer"]]["uri"]).read_bytes()
    return np.frombuffer(data, dtype, count, view.get("byteOffset", 0) + offset)


def test_reader_decodes_normalized_and_sparse_accessors():
    """Normalized bytes map to [0, 1] by /255 (spec 3.11), sparse values replace the base."""
    quantized = MODELS / "AnimatedMorphCube" / "glTF-Quantized" / "AnimatedMorphCube.gltf"
    doc = json.loads(quantized.read_text())
    out = doc["animations"][0]["samplers"][0]["output"]
    acc = doc["accessors"][out]
    raw = _view(doc, quantized.parent, acc["bufferView"], acc["byteOffset"], "u1", acc["count"])
    got = np.asarray(Reader(str(quantized)).accessor(out))[:, 0]
    np.testing.assert_array_equal(got, raw / 255.0)

    sparse = MODELS / "SimpleSparseAccessor" / "glTF" / "SimpleSparseAccessor.gltf"
    doc = json.loads(sparse.read_text())
    acc = doc["accessors"][1]
    want = _view(
        doc, sparse.parent, acc["bufferView"], acc.get("byteOffset", 0), "<f4", 3 * acc["count"]
    )
    want = want.reshape(-1, 3).copy()
    sp = acc["sparse"]
    kind = {5121: "u1", 5123: "<u2", 5125: "<u4"}[sp["indices"]["componentType"]]
    where = _view(
        doc,
        sparse.parent,
        sp["indices"]["bufferView"],
        sp["indices"].get("byteOffset", 0),
        kind,
        sp["count"],
    )
    new = _view(
        doc,
        sparse.parent,
        sp["values"]["bufferView"],
        sp["values"].get("byteOffset", 0),
        "<f4",
        3 * sp["count"],
    )
    want[where.astype(int)] = new.reshape(-1, 3)
    np.testing.assert_array_equal(np.asarray(Reader(str(sparse)).accessor(1)), want)


def test_reader_dequantizes_reduce_int16_rotations(tmp_path):
    """``retime reduce``'s int16 rotations (normalized SHORT, tangents included) read as the
    spec's ``max(c / 32767, -1)`` (glTF 2.0, 3.11), not as raw integers 32767x too large."""
    out = tmp_path / "cesium.glb"
    run = subprocess.run(
        [sys.executable, "-m", "retime", "reduce", str(CESIUM_GLB), "-o", str(out), "-q"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    gltf = pygltflib.GLTF2().load(str(out))
    blob = gltf.binary_blob()
    found = cubic_samplers(str(out))
    checked = 0
    for (a, s), sampler in found.items():
        acc = gltf.accessors[gltf.animations[a].samplers[s].output]
        if acc.componentType != pygltflib.SHORT:
            continue
        assert acc.normalized and acc.type == "VEC4"
        view = gltf.bufferViews[acc.bufferView]
        stride = view.byteStride or 8
        start = view.byteOffset + (acc.byteOffset or 0)
        raw = np.stack(
            [np.frombuffer(blob, "<i2", 4, start + i * stride) for i in range(acc.count)]
        ).reshape(-1, 3, 4)
        want = np.maximum(raw / 32767.0, -1.0)
        np.testing.assert_array_equal(sampler.in_tangents, want[:, 0])
        np.testing.assert_array_equal(sampler.values, want[:, 1])
        np.testing.assert_array_equal(sampler.out_tangents, want[:, 2])
        assert np.allclose(np.linalg.norm(sampler.values, axis=1), 1.0, atol=1e-4)
        checked += 1
    assert checked


def test_reader_clamps_the_most_negative_short(tmp_path):
    """-32768 and -32767 both read as -1 (the spec's ``max(c / 32767, -1)``)."""
    data = struct.pack("<4h", -32768, -32767, 0, 32767)
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [
            {
                "byteLength": len(data),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
            }
        ],
        "bufferViews": [{"buffer": 0, "byteLength": len(data)}],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5122,
                "normalized": True,
                "count": 1,
                "type": "VEC4",
            }
        ],
    }
    path = tmp_path / "short.gltf"
    path.write_text(json.dumps(doc))
    assert Reader(str(path)).accessor(0) == [[-1.0, -1.0, 0.0, 1.0]]
