"""The benchmark suite at its small size, end to end, so that it never rots.

No timing is asserted: only that one run completes and its JSON holds every measurement
with sane positive numbers. The gltf-transform peer runs only where
``npm install --prefix benchmarks`` has been done; everything else always runs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from conftest import BENCHMARKS as BENCH

PEER = BENCH / "node_modules" / ".bin" / "gltf-transform"

TIMED = [
    "help",
    "glb_retime",
    "glb_floor",
    "usdc_retime",
    "usdc_minimum",
    "usdc_floor",
    "usda_retime",
    "usda_minimum",
    "usda_floor",
    "usdc_spline_retime",
    "usda_spline_retime",
    "usda_spline_via_usdc",
    "usdc_every_retime",
    "usdc_every_floor",
    "glb_long_retime",
    "glb_long_x4_retime",
    "glb_wide_retime",
    "glb_wide_x4_retime",
    "batch_retime",
    "batch_one_retime",
]
FILES = [name for name in TIMED if name != "help"]
PEERS = ["glb_peer", "batch_peer", "batch_one_peer"] + [
    f"glb_{shape}_peer" for shape in ("long", "long_x4", "wide", "wide_x4")
]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], str]:
    """One small benchmark run in a temporary folder: (its JSON, its stdout)."""
    tmp = tmp_path_factory.mktemp("bench")
    out = tmp / "results.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(BENCH / "run.py"),
            "--size",
            "small",
            "--repeat",
            "1",
            "--warmup",
            "0",
            "--out",
            str(out),
            "--data",
            str(tmp / "data"),
            "--work",
            str(tmp / "work"),
            "--keep-openblas-env",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(out.read_text()), proc.stdout


def _positive(value: Any) -> bool:
    return isinstance(value, (int, float)) and value > 0


def test_every_command_measured(run: tuple[dict[str, Any], str]) -> None:
    doc, _ = run
    results = doc["measurements"]
    for name in TIMED:
        r = results[name]
        assert "error" not in r, (name, r)
        assert len(r["seconds"]) == 1 and _positive(r["median_seconds"]), (name, r)
        assert _positive(r["median_peak_rss_mb"]), (name, r)
    for name in FILES:
        assert _positive(results[name]["input_bytes"]), name
        assert _positive(results[name]["output_bytes"]), name
    for kind in ("glb", "usdc", "usda"):
        assert _positive(results[f"{kind}_retime"]["memory_limit_mb"])


def test_hermite_measured(run: tuple[dict[str, Any], str]) -> None:
    herm = run[0]["measurements"]["hermite"]
    assert herm["tracks"] == 200 and herm["keys"] == 200 * 100
    assert len(herm["call_seconds"]) == 1 and _positive(herm["median_call_seconds"])
    assert _positive(herm["keys_per_second"])


def test_peer_measured_or_skipped(run: tuple[dict[str, Any], str]) -> None:
    doc, _ = run
    for name in PEERS:
        peer = doc["measurements"][name]
        if PEER.exists():
            assert _positive(peer["median_seconds"]) and _positive(peer["output_bytes"]), peer
        else:
            assert "npm install --prefix benchmarks" in peer["skipped"], name
    ratios = ["glb_retime_to_peer", "glb_long_retime_to_peer", "glb_wide_x4_retime_to_peer"]
    for name in ratios:
        assert _positive(doc["ratios"][name]) if PEER.exists() else doc["ratios"][name] is None


def test_scaling_and_batch_ratios(run: tuple[dict[str, Any], str]) -> None:
    """Cost per key at four times the keys, and per file of a batch, are computed."""
    ratios = run[0]["ratios"]
    for shape in ("long", "wide"):
        assert _positive(ratios[f"glb_{shape}_retime_per_key_growth"]), shape
    # a difference of two short runs: any sign on a busy machine, but a number
    assert isinstance(ratios["batch_retime_ms_per_file"], float)
    for name in ("usdc_every_retime_to_floor", "usdc_spline_to_samples", "usda_spline_to_samples"):
        assert _positive(ratios[name]), name


def test_pxr_minimum_writes_what_retime_writes(run: tuple[dict[str, Any], str]) -> None:
    """The pxr-minimum rows are a floor of the same work only if their output is retime's."""
    doc, _ = run
    for kind in ("usdc", "usda"):
        assert doc["measurements"][f"{kind}_minimum"]["same_output_as_retime"] is True, kind
        assert _positive(doc["ratios"][f"{kind}_retime_to_minimum"]), kind
        assert _positive(doc["ratios"][f"{kind}_minimum_to_floor"]), kind


def test_ratios_targets_machine(run: tuple[dict[str, Any], str]) -> None:
    doc, stdout = run
    for kind in ("glb", "usdc", "usda"):
        assert _positive(doc["ratios"][f"{kind}_retime_to_floor"]), kind
    targets = {t["target"]: t for t in doc["targets"]}
    assert len(targets) == 20
    for name, t in targets.items():
        if "gltf-transform" in name and not PEER.exists():
            continue
        if name.startswith("batch"):  # a difference of two runs, see above
            assert isinstance(t["value"], float) and isinstance(t["met"], bool), t
            continue
        assert _positive(t["value"]) and isinstance(t["met"], bool), t
    machine = doc["machine"]
    for key in ("cpu", "cores", "memory_gib", "python", "numpy", "usd-core", "pygltflib"):
        assert machine[key], key
    assert doc["size"] == "small" and doc["inputs"]["glb"]["bytes"] > 0
    assert "| measurement |" in stdout and "| target |" in stdout


def test_generators_are_deterministic(tmp_path: Path) -> None:
    """The same size gives the same bytes, run after run."""
    digests = []
    for name in ("a", "b"):
        subprocess.run(
            [
                sys.executable,
                str(BENCH / "generate.py"),
                "--size",
                "small",
                "--out",
                str(tmp_path / name),
            ],
            check=True,
            capture_output=True,
            timeout=300,
        )
        folder = tmp_path / name
        digests.append(
            {
                str(p.relative_to(folder)): p.read_bytes()
                for p in sorted(folder.rglob("*"))
                if p.is_file()
            }
        )
    assert digests[0] == digests[1]
    assert sorted(digests[0]) == [
        "batch_1x2x10/0000.glb",
        *(f"batch_5x2x10/{i:04d}.glb" for i in range(5)),
        "bench_20x50.glb",
        "bench_50x20.usda",
        "bench_50x20.usdc",
        "bench_50x20_every_frame.usdc",
        "bench_long_2x500.glb",
        "bench_long_x4_2x2000.glb",
        "bench_wide_50x20.glb",
        "bench_wide_x4_200x20.glb",
    ]


def test_before_runs_another_checkout_interleaved(tmp_path: Path) -> None:
    """``--before CHECKOUT`` adds a copy of each retime command run from CHECKOUT (here this
    very checkout) and a before/after table."""
    out = tmp_path / "results.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(BENCH / "run.py"),
            "--size",
            "small",
            "--repeat",
            "1",
            "--warmup",
            "0",
            "--only",
            "glb_long",
            "--before",
            str(BENCH.parent),
            "--out",
            str(out),
            "--data",
            str(tmp_path / "data"),
            "--work",
            str(tmp_path / "work"),
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    results = json.loads(out.read_text())["measurements"]
    for name in ("glb_long_retime", "glb_long_x4_retime"):
        assert _positive(results[f"before_{name}"]["median_seconds"]), name
        assert _positive(results[name]["median_seconds"]), name
    assert "| retime smooth, GLB long |" in proc.stdout
