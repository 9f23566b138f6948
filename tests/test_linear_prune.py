"""LINEAR output keeps no key a greedy pass could drop: ``retime.linear_prune``.

The benchmark's claim (``benchmarks/linear.py``): with gltf-transform resample's own worst
errors as its tolerances, retime's LINEAR output has no more keys than resample's, at an
equal or smaller error, on every file of the benchmark. The errors are measured by the
benchmark's own evaluator (pygltflib and the glTF formulas), not by retime.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import BENCHMARKS, BLENDER_FIXTURES
from support.cli import retime

PEER = BENCHMARKS / "node_modules" / ".bin" / "gltf-transform"


def test_collinear_keys_go_and_corners_stay() -> None:
    """A polyline with three corners, keyed every 0.1 s: only the ends and corners stay,
    and the kept keys play every sample exactly."""
    from retime.linear_prune import prune

    t = np.arange(41) / 10.0
    corners = np.interp(t, [0.0, 1.0, 2.5, 3.0, 4.0], [0.0, 2.0, -1.0, 0.0, 3.0])
    values = np.stack([corners, -corners], axis=1)
    keep, error = prune(t, values, t, values, 1e-9, "distance", "float64")
    assert np.flatnonzero(keep).tolist() == [0, 10, 25, 30, 40]
    assert error <= 1e-9


def test_no_sample_leaves_the_tolerance() -> None:
    """A noisy curve: whatever goes, every sample stays within the tolerance of the kept
    keys played as LINEAR, and fewer keys stay at a looser tolerance."""
    from retime.linear_prune import prune

    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 10.0, 400))
    v = np.stack([np.sin(t), np.cos(2 * t)], axis=1) + rng.normal(0, 1e-3, (t.size, 2))
    counts = []
    for tolerance in (1e-3, 1e-2, 1e-1):
        keep, error = prune(t, v, t, v, tolerance, "distance", "float64")
        played = np.stack([np.interp(t, t[keep], v[keep, c]) for c in range(2)], axis=1)
        assert np.linalg.norm(played - v, axis=1).max() <= tolerance * (1 + 1e-12)
        assert error <= tolerance
        counts.append(int(keep.sum()))
    assert counts[0] > counts[1] > counts[2] >= 2, counts


def test_a_rotation_on_one_arc_keeps_its_ends_within_max_angle() -> None:
    """A 90° turn at constant speed: slerp plays it from its ends, but not wider than
    ``max_angle`` a segment."""
    from retime.linear_prune import prune

    t = np.linspace(0.0, 1.0, 31)
    half = np.radians(90.0) * t / 2.0
    q = np.stack([np.zeros_like(half), np.sin(half), np.zeros_like(half), np.cos(half)], 1)
    keep, _ = prune(t, q, t, q, 1e-9, "angle", "float64")
    assert np.flatnonzero(keep).tolist() == [0, 30]
    keep, _ = prune(t, q, t, q, 1e-9, "angle", "float64", max_angle=np.radians(40.0))
    kept = np.flatnonzero(keep)
    assert np.diff(t[kept]).max() * 90.0 <= 40.0 + 1e-9 and kept.size > 2


def test_a_tolerance_below_float64_rounding_still_drops_collinear_rotation_keys(
    tmp_path: Path,
) -> None:
    """The cube's rotation: at 1.3e-14° (what resample's output is off by), keys on an
    exact slerp arc go (53 of 61 stay) instead of the track being left alone."""
    dst = tmp_path / "out.glb"
    proc = retime(
        "reduce",
        BLENDER_FIXTURES / "object_sampled.glb",
        "-o",
        dst,
        "--json",
        "--interpolation",
        "linear",
        "--angle-tolerance",
        "1.3e-14",
    )
    assert proc.returncode == 0, proc.stderr
    (rotation,) = [
        t for t in json.loads(proc.stdout)["files"][0]["changed"] if t["path"] == "rotation"
    ]
    assert rotation["outcome"]["keys_after"] == 53


@pytest.mark.skipif(not PEER.exists(), reason="npm ci --prefix benchmarks installs resample")
def test_never_more_keys_than_resample_at_its_own_error(tmp_path: Path) -> None:
    sys.path.insert(0, str(BENCHMARKS))
    try:
        linear = importlib.import_module("linear")
    finally:
        sys.path.remove(str(BENCHMARKS))
    rows = linear.compare(tmp_path)
    by = {(r["input"], r["tool"]): r for r in rows}
    for name in linear.INPUTS:
        peer = by[name, "gltf-transform resample"]
        mine = by[name, linear.AT_EQUAL]
        assert mine["keys"] <= peer["keys"], (name, mine["keys"], peer["keys"])
        for path, error in mine["worst"].items():
            assert error <= max(peer["worst"][path], linear.LEAST), (name, path, error)
