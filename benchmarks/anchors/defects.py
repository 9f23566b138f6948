"""Measure two defects of ``retime reduce``: jittered capture detection, tolerance monotonicity.

Usage (from the repository root)::

    python benchmarks/anchors/defects.py [--retime retime] [--work DIR] \\
        [--out benchmarks/anchors/defects.json] MONOTONE_INPUT.glb ...

1. **Jittered capture.** :func:`make_capture` writes a dense capture: a chain of joints whose
   rotations (and the root's translation) are smooth sines, keyed at 37.5 Hz, with the key
   times stored as float32. A clip cut from a long take starts late, where float32 steps
   are coarse: from 256 s a step is 2^-15 s (30.5 us) and the 26.67 ms interval is 873.8
   steps, stored as 874 or 873 (0.11 % apart); from 1024 s a step is 2^-13 s and the
   interval 218.45 steps, stored as 218 or 219 (0.46 % apart), about half of each. So a
   share of the intervals misses a 0.1 % "same interval" test although the capture is
   perfectly regular. The same motion starting at 0 s is the control. Each is reduced at the
   default tolerances and the keys kept are counted.
2. **Monotone in tolerance.** Each MONOTONE_INPUT is reduced at ``--tolerance`` 1e-5 .. 1e-1
   (1-2-5 steps; the other tolerances at their defaults), and the animation bytes and keys of
   every channel are recorded. A looser tolerance should never give more bytes.
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import gltf_eval as ge  # noqa: E402
import measure  # noqa: E402

TOLERANCES = [1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 1e-1]


def capture_times(start: float, rate: float, count: int) -> np.ndarray:
    """``count`` key times ``start + k / rate`` rounded to float32, as float32."""
    return (start + np.arange(count) / rate).astype(np.float32)


def _quat_xyz(angles: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of intrinsic X-then-Y-then-Z rotations by ``angles`` (n, 3)."""
    half = angles / 2
    c, s = np.cos(half), np.sin(half)
    qx = np.stack([s[:, 0], 0 * c[:, 0], 0 * c[:, 0], c[:, 0]], axis=1)
    qy = np.stack([0 * c[:, 1], s[:, 1], 0 * c[:, 1], c[:, 1]], axis=1)
    qz = np.stack([0 * c[:, 2], 0 * c[:, 2], s[:, 2], c[:, 2]], axis=1)

    def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ax, ay, az, aw = a.T
        bx, by, bz, bw = b.T
        return np.stack(
            [
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
                aw * bw - ax * bx - ay * by - az * bz,
            ],
            axis=1,
        )

    return mul(mul(qx, qy), qz)


def make_capture(
    path: Path, *, start: float, rate: float = 37.5, seconds: float = 8.0, joints: int = 6
) -> int:
    """Write the capture described in the module docstring; returns its key count."""
    n = int(seconds * rate)
    times = capture_times(start, rate, n)
    u = (np.arange(n) / rate)[:, None]
    rng = np.random.default_rng(7)
    blobs: list[bytes] = []
    accessors: list[pygltflib.Accessor] = []
    views: list[pygltflib.BufferView] = []
    offset = 0

    def add(data: np.ndarray, kind: str, minmax: bool = False) -> int:
        nonlocal offset
        raw = np.ascontiguousarray(data, dtype=np.float32).tobytes()
        views.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=len(raw)))
        acc = pygltflib.Accessor(
            bufferView=len(views) - 1, componentType=5126, count=len(data), type=kind
        )
        if minmax:
            acc.min, acc.max = [float(data.min())], [float(data.max())]
        accessors.append(acc)
        blobs.append(raw)
        offset += len(raw)
        return len(accessors) - 1

    t_acc = add(times, "SCALAR", minmax=True)
    nodes, samplers, channels = [], [], []
    for j in range(joints):
        freq = rng.uniform(0.2, 1.2, size=(1, 3))
        phase = rng.uniform(0, 2 * np.pi, size=(1, 3))
        amp = rng.uniform(0.2, 0.6, size=(1, 3))
        angles = amp * np.sin(2 * np.pi * freq * u + phase)
        q = _quat_xyz(angles)
        samplers.append(pygltflib.AnimationSampler(input=t_acc, output=add(q, "VEC4")))
        channels.append(
            pygltflib.AnimationChannel(
                sampler=len(samplers) - 1,
                target=pygltflib.AnimationChannelTarget(node=j, path="rotation"),
            )
        )
        nodes.append(
            pygltflib.Node(
                name=f"joint{j}",
                translation=[0.0, 0.0 if j == 0 else 0.3, 0.0],
                children=[j + 1] if j + 1 < joints else [],
            )
        )
    root = np.concatenate(
        [np.sin(0.5 * u), 1.0 + 0.05 * np.sin(3.1 * u), 0.8 * np.cos(0.4 * u)], axis=1
    )
    samplers.append(pygltflib.AnimationSampler(input=t_acc, output=add(root, "VEC3")))
    channels.append(
        pygltflib.AnimationChannel(
            sampler=len(samplers) - 1,
            target=pygltflib.AnimationChannelTarget(node=0, path="translation"),
        )
    )
    blob = b"".join(blobs)
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0", generator="retime benchmarks/anchors/defects.py"),
        scene=0,
        scenes=[pygltflib.Scene(nodes=[0])],
        nodes=nodes,
        animations=[pygltflib.Animation(name="capture", samplers=samplers, channels=channels)],
        accessors=accessors,
        bufferViews=views,
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
    )
    doc.set_binary_blob(blob)
    doc.save_binary(str(path))
    return len(channels) * n


def interval_share(times: np.ndarray) -> float:
    """Share of the key intervals within 0.1 % of the median interval."""
    gaps = np.diff(times.astype(np.float64))
    step = np.median(gaps)
    return float(np.mean(np.abs(gaps - step) <= step * 1e-3))


def channel_sizes(path: Path) -> dict[str, dict[str, object]]:
    """Per channel ("node.path"): keys, interpolation and bytes (input + output accessors)."""
    doc = ge.Document(path)
    g = doc.gltf
    out: dict[str, dict[str, object]] = {}
    for anim in g.animations or []:
        for ch in anim.channels:
            s = anim.samplers[ch.sampler]
            name = f"{g.nodes[ch.target.node].name}.{ch.target.path}"
            size = sum(ge.element_size(g, a) * g.accessors[a].count for a in (s.input, s.output))
            out[name] = {
                "keys": g.accessors[s.input].count,
                "interpolation": s.interpolation,
                "bytes": size,
            }
    return out


def reduce(retime: str, src: Path, out: Path, *extra: str) -> None:
    subprocess.run([retime, "reduce", str(src), "-o", str(out), "-q", *extra], check=True)


def _glb_times(path: Path) -> np.ndarray:
    doc = ge.Document(path)
    return doc.accessor(doc.gltf.animations[0].samplers[0].input)[:, 0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("inputs", nargs="*", help="files for the monotonicity sweep")
    ap.add_argument("--retime", default="retime")
    ap.add_argument("--work", default=str(HERE.parent / "work" / "anchors-defects"))
    ap.add_argument("--out", default=str(HERE / "defects.json"))
    args = ap.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    result: dict[str, object] = {"capture": {}, "monotone": {}}
    starts = (("start 0 s (control)", 0.0), ("start 300 s", 300.0), ("start 1200 s", 1200.0))
    for label, start in starts:
        src = work / f"capture_{int(start)}.glb"
        keys_in = make_capture(src, start=start)
        out = work / f"capture_{int(start)}_reduced.glb"
        reduce(args.retime, src, out)
        result["capture"][label] = {
            "interval_share_within_0.1%": interval_share(_glb_times(src)),
            "keys_in": keys_in,
            "keys_out": measure.key_count(ge.Document(out)),
            "bytes_in": measure.animation_bytes(ge.Document(src)),
            "bytes_out": measure.animation_bytes(ge.Document(out)),
        }
    for path in map(Path, args.inputs):
        sweep = []
        for tol in TOLERANCES:
            out = work / f"{path.stem}_{tol:g}.glb"
            reduce(args.retime, path, out, "--tolerance", f"{tol:g}")
            doc = ge.Document(out)
            sweep.append(
                {
                    "tolerance": tol,
                    "bytes": measure.animation_bytes(doc),
                    "keys": measure.key_count(doc),
                    "channels": channel_sizes(out),
                }
            )
        result["monotone"][path.name] = sweep
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    for label, r in result["capture"].items():
        print(f"capture {label}: {r}")
    for name, sweep in result["monotone"].items():
        grows = [
            f"{a['tolerance']:g}->{b['tolerance']:g}: {a['bytes']}->{b['bytes']} B"
            for a, b in itertools.pairwise(sweep)
            if b["bytes"] > a["bytes"]
        ]
        print(f"{name}: " + ", ".join(f"{s['tolerance']:g}:{s['bytes']}" for s in sweep))
        print(f"  grows: {grows or 'never'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
