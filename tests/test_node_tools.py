"""The Node harness (Khronos validator, three.js playback) checked on real, unmodified assets.

These tests prove the harness itself before it is used on retime's outputs. They skip only when
``node`` is not installed; with node present but ``tests/node/node_modules`` missing they fail
(CI runs ``npm ci --prefix tests/node``).
"""

from __future__ import annotations

import base64
import itertools
import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import BOX_EMBEDDED, BOX_GLB, BOX_GLTF, CESIUM_GLB, FOX_GLB, INTERP_GLTF
from support import node_tools

pytestmark = pytest.mark.skipif(
    not node_tools.node_available(),
    reason="node is not installed (the Node harness needs node; then npm ci --prefix tests/node)",
)


# What the pinned validator (2.0.0-dev.3.10) already reports on the untouched assets, besides
# hints: CesiumMan has one warning, InterpolationTest has infos (UNUSED_OBJECT).
KNOWN_WARNINGS = {"CesiumMan.glb": {("NODE_SKINNED_MESH_NON_ROOT", "/nodes/2")}}


@pytest.fixture(scope="module", autouse=True)
def _fixtures_present():
    missing = [p for p in (BOX_GLTF, BOX_GLB, INTERP_GLTF, CESIUM_GLB, FOX_GLB) if not p.is_file()]
    if missing:
        pytest.fail(f"glTF sample fixtures missing : {missing}")


# ---- independent glTF decoding (no three, no pygltflib) ---------------------------------------

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def _buffer_bytes(gltf_path: Path, doc: dict, index: int) -> bytes:
    uri = doc["buffers"][index]["uri"]
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    return (gltf_path.parent / uri).read_bytes()


def read_accessor(gltf_path: Path, doc: dict, index: int) -> np.ndarray:
    """A float32 accessor of a .gltf as a (count, components) float64 array."""
    acc = doc["accessors"][index]
    assert acc["componentType"] == 5126, "test decoder handles float accessors only"
    assert "sparse" not in acc
    view = doc["bufferViews"][acc["bufferView"]]
    data = _buffer_bytes(gltf_path, doc, view["buffer"])
    ncomp = COMPONENTS[acc["type"]]
    stride = view.get("byteStride") or 4 * ncomp
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    rows = [struct.unpack_from(f"<{ncomp}f", data, start + i * stride) for i in range(acc["count"])]
    return np.array(rows, dtype=np.float64)


def cubic_spline(times: np.ndarray, out: np.ndarray, t: float) -> np.ndarray:
    """glTF 2.0 Appendix C CUBICSPLINE at time t (out holds in-tangent, value, out-tangent)."""
    a, v, b = out[0::3], out[1::3], out[2::3]
    if t <= times[0]:
        return v[0]
    if t >= times[-1]:
        return v[-1]
    k = int(np.searchsorted(times, t, side="right")) - 1
    td = times[k + 1] - times[k]
    s = (t - times[k]) / td
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * v[k]
        + td * (s3 - 2 * s2 + s) * b[k]
        + (-2 * s3 + 3 * s2) * v[k + 1]
        + td * (s3 - s2) * a[k + 1]
    )


def quarter_points(times: np.ndarray) -> list[float]:
    pts = []
    for t0, t1 in itertools.pairwise(times):
        d = t1 - t0
        pts += [t0 + 0.25 * d, t0 + 0.5 * d, t0 + 0.75 * d]
    return pts


def copy_gltf(src: Path, dst_dir: Path) -> tuple[Path, dict]:
    """Copy a .gltf and every file next to it; returns the copy's path and parsed JSON."""
    for f in src.parent.iterdir():
        shutil.copy(f, dst_dir / f.name)
    dst = dst_dir / src.name
    return dst, json.loads(dst.read_text())


def single(tracks: list[dict]) -> dict:
    assert len(tracks) == 1, [t["name"] for t in tracks]
    return tracks[0]


# ---- cached harness runs ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def reports():
    files = [BOX_GLB, BOX_GLTF, BOX_EMBEDDED, INTERP_GLTF, CESIUM_GLB, FOX_GLB]
    return node_tools.validate_many(files)


@pytest.fixture(scope="module")
def interp_both():
    return node_tools.three_sample(INTERP_GLTF, "all", mode="both")


# ---- tests --------------------------------------------------------------------------------------


def test_node_modules_installed():
    assert not node_tools.node_modules_missing(), node_tools.INSTALL_HINT
    pkg = json.loads((node_tools.NODE_DIR / "package.json").read_text())
    for name, version in pkg["dependencies"].items():
        installed = json.loads(
            (node_tools.NODE_DIR / "node_modules" / name / "package.json").read_text()
        )
        assert installed["version"] == version, f"{name}: {node_tools.INSTALL_HINT}"


def test_validator_clean_on_real_fixtures(reports):
    assert len(reports) == 6
    for path, report in reports.items():
        name = Path(path).name
        issues = report["issues"]
        assert issues["numErrors"] == 0, (path, node_tools.messages(report))
        warnings = {(m["code"], m["pointer"]) for m in issues["messages"] if m["severity"] == 1}
        assert warnings == KNOWN_WARNINGS.get(name, set()), (path, warnings)
        assert report["validatorVersion"] == "2.0.0-dev.3.10"
    # External resources were really read (the .bin and the jpg of InterpolationTest).
    interp = reports[str(INTERP_GLTF.resolve())]
    storages = {(r["uri"], r["storage"]) for r in interp["info"]["resources"]}
    assert storages == {("interpolation.bin", "external"), ("l.jpg", "external")}
    assert "image" in next(r for r in interp["info"]["resources"] if r["uri"] == "l.jpg")


def test_validator_reports_missing_external_buffer(tmp_path):
    copy = tmp_path / BOX_GLTF.name
    shutil.copy(BOX_GLTF, copy)  # without BoxAnimated0.bin
    assert ("IO_ERROR", "/buffers/0/uri") in node_tools.validator_messages(copy)


def test_validator_flags_non_increasing_input(tmp_path):
    path, doc = copy_gltf(BOX_GLTF, tmp_path)
    sampler = doc["animations"][0]["samplers"][1]  # node 0 translation, 4 keys
    acc = doc["accessors"][sampler["input"]]
    view = doc["bufferViews"][acc["bufferView"]]
    times = read_accessor(path, doc, sampler["input"])[:, 0]
    assert len(times) == 4 and np.all(np.diff(times) > 0)
    # Swap the two inner keys: min/max stay right, only the order is broken.
    bin_path = path.parent / doc["buffers"][view["buffer"]]["uri"]
    data = bytearray(bin_path.read_bytes())
    off = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    struct.pack_into("<2f", data, off + 4, times[2], times[1])
    bin_path.write_bytes(bytes(data))

    errors = node_tools.validator_messages(path)
    assert ("ACCESSOR_ANIMATION_INPUT_NON_INCREASING", "/animations/0/samplers/1/input") in errors
    # The original is clean (test above): the swapped keys are the only error.
    assert {c for c, _ in errors} == {"ACCESSOR_ANIMATION_INPUT_NON_INCREASING"}


def test_validator_flags_output_count_mismatch(tmp_path):
    path, doc = copy_gltf(BOX_GLTF, tmp_path)
    sampler = doc["animations"][0]["samplers"][1]
    doc["accessors"][sampler["output"]]["count"] -= 1
    path.write_text(json.dumps(doc))
    codes = node_tools.validator_codes(path)
    assert "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT" in codes


def test_three_loads_real_fixtures_and_maps_nodes():
    for path in (BOX_GLTF, BOX_GLB, INTERP_GLTF, CESIUM_GLB, FOX_GLB):
        sample = node_tools.three_sample(path, [0.0], paths=["translation"])
        assert sample["threeRevision"] == "187"
        if path.suffix == ".gltf":
            doc = json.loads(path.read_text())
        else:
            raw = path.read_bytes()
            (jlen,) = struct.unpack_from("<I", raw, 12)
            doc = json.loads(raw[20 : 20 + jlen])
        assert len(sample["clips"]) == len(doc["animations"])
        for clip, anim in zip(sample["clips"], doc["animations"], strict=True):
            expected = {
                (i, ch["target"]["node"])
                for i, ch in enumerate(anim["channels"])
                if ch["target"]["path"] == "translation"
            }
            got = {(t["channel"], t["node"]) for t in clip["tracks"]}
            assert got == expected, path
            for t in clip["tracks"]:
                assert t["property"] == "position" and t["name"].endswith(".position")
                assert t["nodeName"] == doc["nodes"][t["node"]].get("name")
                assert len(t["values"]) == 1 and len(t["values"][0]) == 3


def test_three_cubicspline_matches_gltf_formula(interp_both):
    doc = json.loads(INTERP_GLTF.read_text())
    a_index = next(
        i for i, a in enumerate(doc["animations"]) if a["name"] == "CubicSpline Translation"
    )
    anim = doc["animations"][a_index]
    channel = anim["channels"][0]
    sampler = anim["samplers"][channel["sampler"]]
    assert sampler["interpolation"] == "CUBICSPLINE" and channel["target"]["path"] == "translation"
    key_times = read_accessor(INTERP_GLTF, doc, sampler["input"])[:, 0]
    out = read_accessor(INTERP_GLTF, doc, sampler["output"])
    assert len(out) == 3 * len(key_times)

    sample = node_tools.three_sample(INTERP_GLTF, paths=["translation"])  # "between" points
    track = single(node_tools.find_tracks(sample, clip=a_index, path="translation"))
    assert track["node"] == channel["target"]["node"]
    assert track["interpolation"] == "CUBICSPLINE"
    np.testing.assert_array_equal(track["keyTimes"], key_times)
    np.testing.assert_allclose(track["times"], quarter_points(key_times), rtol=0, atol=1e-12)
    expected = np.array([cubic_spline(key_times, out, t) for t in track["times"]])
    got = np.array(track["values"])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)
    # The curve really bends between keys (so the check above is not trivially linear).
    v = out[1::3]
    lerp = np.stack([np.interp(track["times"], key_times, v[:, i]) for i in range(3)], axis=1)
    assert np.max(np.abs(got - lerp)) > 1e-2

    # At the keys three returns the key values; outside the range it clamps.
    track_all = single(node_tools.find_tracks(interp_both, clip=a_index, path="translation"))
    at = dict(zip(track_all["times"], track_all["values"], strict=True))
    for t, value in zip(key_times, v, strict=True):
        np.testing.assert_allclose(at[float(t)], value, rtol=0, atol=1e-6)
    ends = node_tools.three_sample(INTERP_GLTF, [-1.0, key_times[-1] + 1.0], paths=["translation"])
    end_track = single(node_tools.find_tracks(ends, clip=a_index))
    np.testing.assert_allclose(end_track["values"], [v[0], v[-1]], rtol=0, atol=1e-6)


def test_three_linear_box_translation_midpoint():
    doc = json.loads(BOX_GLTF.read_text())
    anim = doc["animations"][0]
    channel = next(c for c in anim["channels"] if c["target"]["path"] == "translation")
    sampler = anim["samplers"][channel["sampler"]]
    assert sampler["interpolation"] == "LINEAR"
    key_times = read_accessor(BOX_GLTF, doc, sampler["input"])[:, 0]
    keys = read_accessor(BOX_GLTF, doc, sampler["output"])
    mids = [float(t0 + 0.5 * (t1 - t0)) for t0, t1 in itertools.pairwise(key_times)]

    for path in (BOX_GLTF, BOX_GLB):
        sample = node_tools.three_sample(path, mids, paths=["translation"])
        track = single(node_tools.find_tracks(sample, node=channel["target"]["node"]))
        assert track["interpolation"] == "LINEAR" and track["path"] == "translation"
        expected = 0.5 * (keys[:-1] + keys[1:])
        np.testing.assert_allclose(track["values"], expected, rtol=0, atol=1e-6)
        # A midpoint of a segment that moves differs from both of its keys.
        assert np.any(np.abs(np.array(track["values"]) - keys[:-1]) > 0.1)


def test_mixer_agrees_with_interpolant(interp_both):
    samples = [
        interp_both,
        node_tools.three_sample(BOX_GLTF, "all", mode="both"),
        node_tools.three_sample(CESIUM_GLB, "between", mode="both", paths=["translation"]),
    ]
    n = 0
    for sample in samples:
        for clip in sample["clips"]:
            for track in clip["tracks"]:
                assert track["mixerValues"] is not None, track["name"]
                np.testing.assert_allclose(
                    track["mixerValues"], track["values"], rtol=0, atol=1e-9, err_msg=track["name"]
                )
                n += len(track["values"])
    assert n > 500
    # The mixer path also clamps past the end (LoopOnce + clampWhenFinished, reset per sample):
    # sampling the end and beyond after a mid time must not wrap to the start.
    doc = json.loads(INTERP_GLTF.read_text())
    a_index = next(i for i, a in enumerate(doc["animations"]) if a["name"] == "Linear Translation")
    ends = node_tools.three_sample(INTERP_GLTF, [0.5, 100.0, 0.0, 100.0], mode="both")
    track = single(node_tools.find_tracks(ends, clip=a_index))
    assert track["mixerValues"] == track["values"]
    assert track["values"][1] == track["values"][3] != track["values"][2]


@pytest.mark.parametrize("count", [5, 14])
def test_sample_refuses_wrong_cubicspline_output_count(tmp_path, count):
    # 14 for 5 keys makes three's CUBICSPLINE interpolant loop forever (a non-integer value
    # size); 5 (another sampler's LINEAR output) silently gives 1-component garbage.
    path, doc = copy_gltf(INTERP_GLTF, tmp_path)
    anim = next(a for a in doc["animations"] if a["name"] == "CubicSpline Translation")
    if count == 5:
        linear = next(a for a in doc["animations"] if a["name"] == "Linear Translation")
        anim["samplers"][0]["output"] = linear["samplers"][0]["output"]
    else:
        doc["accessors"][anim["samplers"][0]["output"]]["count"] = count
    path.write_text(json.dumps(doc))
    with pytest.raises(node_tools.SamplingRefused, match=f"CUBICSPLINE output count {count} != 3"):
        node_tools.three_sample(path, timeout=30)
    assert "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT" in node_tools.validator_codes(path)
