"""``retime reduce`` against its peers, side by side, in one run.

    python benchmarks/reduce.py [--out benchmarks/reduce_results.json] [--big FILE] [--no-big]

On the Blender sampled exports (``fixtures/blender/*_sampled.glb``), CesiumMan and Fox, this
runs ``retime reduce`` (default tolerances: 0.1 mm, 0.05°, 1e-4 scale, 1e-3 weights),
``gltf-transform resample`` (``--tolerance 1e-4``, its default: per component) and
``gltfpack`` (``-af 0 -kn -ke -at 24 -ar 16 -as 24``: no resampling, named nodes kept, the
finest animation quantization; and, as a second row, gltfpack's defaults with ``-kn``:
30 Hz resampling, 16/12/16 bits) and measures for each output:

* ``keys``: the sum over animation channels of the sampler input counts;
* ``anim_bytes``: the bytes of the accessors that animation samplers use (input and output,
  each accessor counted once: count x components x component size);
* the worst deviation from the input at the input's key times, by one evaluator written
  here (pygltflib decode and the glTF interpolation formulas: STEP, LINEAR with slerp for
  rotations, CUBICSPLINE, normalised quaternions): translation in metres (as a distance),
  rotation in degrees, scale as a distance. A channel the output drops is evaluated as
  its node's static value there.
* ``seconds``: wall time of the process.

Then the speed of ``retime reduce`` on the 2M-key benchmark GLB (``generate.py``; 2,000
LINEAR translation tracks of 1,000 keys), in original keys per second of one process with
the BLAS thread variables set to 1, and its peak memory (``wait4``), beside
``retime smooth`` on the same file.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MODELS = ROOT / "fixtures" / "gltf-sample-assets" / "Models"
INPUTS = {
    "blender object": ROOT / "fixtures/blender/object_sampled.glb",
    "blender camera": ROOT / "fixtures/blender/camera_sampled.glb",
    "blender armature": ROOT / "fixtures/blender/armature_sampled.glb",
    "CesiumMan": MODELS / "CesiumMan/glTF-Binary/CesiumMan.glb",
    "Fox": MODELS / "Fox/glTF-Binary/Fox.glb",
}
BIN = HERE / "node_modules" / ".bin"
RETIME = [sys.executable, "-m", "retime"]
GLTFPACK_SAME = ["-af", "0", "-kn", "-ke", "-at", "24", "-ar", "16", "-as", "24"]
GLTFPACK_DEFAULT = ["-kn"]
TOOLS = {
    "retime reduce": lambda i, o: [*RETIME, "reduce", str(i), "-o", str(o), "-q"],
    "gltf-transform resample": lambda i, o: [
        str(BIN / "gltf-transform"),
        "resample",
        str(i),
        str(o),
        "--tolerance",
        "1e-4",
    ],
    "gltfpack -af 0 (finest)": lambda i, o: [
        str(BIN / "gltfpack"),
        "-i",
        str(i),
        "-o",
        str(o),
        *GLTFPACK_SAME,
    ],
    "gltfpack defaults": lambda i, o: [
        str(BIN / "gltfpack"),
        "-i",
        str(i),
        "-o",
        str(o),
        *GLTFPACK_DEFAULT,
    ],
}
ONE_THREAD = {v: "1" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
SIZES = {5120: 4, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


# ---- the independent evaluator ------------------------------------------------------------------


def accessor(g: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    """An accessor as float64 ``(count, width)``: strides and normalised integers decoded."""
    a = g.accessors[index]
    width = WIDTH[a.type]
    dtype = np.dtype(DTYPES[a.componentType])
    out = np.zeros((a.count, width))
    if a.bufferView is not None:
        view = g.bufferViews[a.bufferView]
        stride = view.byteStride or dtype.itemsize * width
        start = (view.byteOffset or 0) + (a.byteOffset or 0)
        raw = np.frombuffer(
            blob, np.uint8, count=stride * (a.count - 1) + dtype.itemsize * width, offset=start
        )
        rows = np.lib.stride_tricks.as_strided(
            raw, shape=(a.count, width * dtype.itemsize), strides=(stride, 1)
        )
        out = np.ascontiguousarray(rows).view(dtype).reshape(a.count, width).astype(np.float64)
    if a.normalized:
        info = np.iinfo(dtype)
        out = np.maximum(out / info.max, -1.0) if info.min < 0 else out / info.max
    if a.sparse is not None:
        raise NotImplementedError("sparse animation accessors")
    return out


def slerp(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """glTF's spherical interpolation of unit quaternions rows, the shorter way."""
    dot = np.einsum("ij,ij->i", a, b)
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.abs(dot)
    phi = np.arccos(np.clip(dot, -1, 1))
    s = np.sin(phi)
    small = s < 1e-9
    wa = np.where(small, 1 - u, np.sin((1 - u) * phi) / np.where(small, 1, s))
    wb = np.where(small, u, np.sin(u * phi) / np.where(small, 1, s))
    return wa[:, None] * a + wb[:, None] * b


def evaluate(interp: str, path: str, t: np.ndarray, out: np.ndarray, at: np.ndarray) -> np.ndarray:
    """A sampler at times ``at`` by the glTF formulas (clamped outside its range)."""
    n = t.size
    if interp == "CUBICSPLINE":
        out = out.reshape(n, 3, -1)
        a_in, v, b_out = out[:, 0], out[:, 1], out[:, 2]
    else:
        v = out.reshape(n, -1)
    if n == 1:
        res = np.repeat(v[:1], at.size, axis=0)
    else:
        i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, n - 2)
        d = t[i + 1] - t[i]
        u = np.clip((at - t[i]) / d, 0, 1)
        if interp == "STEP":
            res = np.where((u >= 1)[:, None], v[i + 1], v[i])
        elif interp == "LINEAR":
            if path == "rotation":
                res = slerp(v[i], v[i + 1], u)
            else:
                res = v[i] + u[:, None] * (v[i + 1] - v[i])
        else:
            uu = u[:, None]
            res = (
                (2 * uu**3 - 3 * uu**2 + 1) * v[i]
                + (uu**3 - 2 * uu**2 + uu) * d[:, None] * b_out[i]
                + (-2 * uu**3 + 3 * uu**2) * v[i + 1]
                + (uu**3 - uu**2) * d[:, None] * a_in[i + 1]
            )
    if path == "rotation":
        res = res / np.linalg.norm(res, axis=1, keepdims=True)
    return res


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle in degrees between unit quaternion rows (``q`` and ``-q`` alike)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    b = np.where((np.einsum("ij,ij->i", a, b) < 0)[:, None], -b, b)
    return np.degrees(4 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1)))


def read(path: Path) -> dict[str, Any]:
    """A file's animation channels by ``(animation name, node name, path)`` and its
    nodes' static TRS by name, plus the animation accessor bytes."""
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob() or b""
    names = [n.name or f"#{i}" for i, n in enumerate(g.nodes)]
    channels: dict[tuple[str, str, str], tuple[str, np.ndarray, np.ndarray]] = {}
    used: set[int] = set()
    for a, anim in enumerate(g.animations):
        for ch in anim.channels:
            s = anim.samplers[ch.sampler]
            used.update((s.input, s.output))
            key = (anim.name or f"#{a}", names[ch.target.node], ch.target.path)
            times = accessor(g, blob, s.input)[:, 0]
            channels[key] = (s.interpolation or "LINEAR", times, accessor(g, blob, s.output))
    static = {}
    for n, name in zip(g.nodes, names, strict=True):
        static[(name, "translation")] = np.array(n.translation or [0, 0, 0], float)
        static[(name, "rotation")] = np.array(n.rotation or [0, 0, 0, 1], float)
        static[(name, "scale")] = np.array(n.scale or [1, 1, 1], float)
    nbytes = sum(
        g.accessors[i].count * WIDTH[g.accessors[i].type] * SIZES[g.accessors[i].componentType]
        for i in used
    )
    keys = sum(c[1].size for c in channels.values())
    return {"channels": channels, "static": static, "anim_bytes": nbytes, "keys": keys}


def deviation(src: dict[str, Any], dst: dict[str, Any]) -> dict[str, float]:
    """Worst deviation of ``dst`` from ``src`` at ``src``'s key times, per property."""
    worst = {"translation": 0.0, "rotation": 0.0, "scale": 0.0, "weights": 0.0}
    for key, (interp, t, out) in src["channels"].items():
        path = key[2]
        original = evaluate(interp, path, t, out, t)
        if key in dst["channels"]:
            d_interp, d_t, d_out = dst["channels"][key]
            played = evaluate(d_interp, path, d_t, d_out, t)
        elif key[1:] in dst["static"]:
            played = np.repeat(dst["static"][key[1:]][None], t.size, axis=0)
        else:
            raise KeyError(f"{key} is missing from the output")
        if path == "rotation":
            err = angle_deg(played, original)
        else:
            err = np.linalg.norm(played - original, axis=1)
        worst[path] = max(worst[path], float(err.max()))
    return worst


# ---- running ------------------------------------------------------------------------------------


def timed(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Run ``argv``; its wall seconds and peak RSS in MB (``wait4``). Raises on failure."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ, **(env or {})}
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{argv[0]} failed: {err[-2000:]}")
    return wall, usage.ru_maxrss / 1024


def compare(work: Path) -> list[dict[str, Any]]:
    """Every tool on every input: keys, animation bytes, worst deviations, seconds."""
    rows = []
    for name, src in INPUTS.items():
        before = read(src)
        rows.append(
            {
                "input": name,
                "tool": "input",
                "keys": before["keys"],
                "anim_bytes": before["anim_bytes"],
                "seconds": None,
                "worst": dict.fromkeys(("translation", "rotation", "scale"), 0.0),
            }
        )
        for tool, make in TOOLS.items():
            dst = work / f"{src.stem}.{tool.split()[0]}.{len(rows)}.glb"
            argv = make(src, dst)
            if not Path(argv[0]).exists() and argv[0] != sys.executable:
                rows.append({"input": name, "tool": tool, "skipped": "not installed"})
                continue
            seconds, _ = timed(argv, ONE_THREAD)
            after = read(dst)
            rows.append(
                {
                    "input": name,
                    "tool": tool,
                    "keys": after["keys"],
                    "anim_bytes": after["anim_bytes"],
                    "seconds": seconds,
                    "worst": deviation(before, after),
                }
            )
    return rows


def speed(big: Path, work: Path, repeat: int) -> dict[str, Any]:
    """``retime reduce`` and ``retime smooth`` on the 2M-key GLB: median wall, peak RSS."""
    keys = read(big)["keys"]
    found: dict[str, Any] = {"file": big.name, "keys": keys}
    for op in ("reduce", "smooth"):
        runs = [
            timed(
                [*RETIME, op, str(big), "-o", str(work / f"big_{op}.glb"), "-q", "-j", "1"],
                ONE_THREAD,
            )
            for _ in range(repeat)
        ]
        wall = sorted(r[0] for r in runs)[len(runs) // 2]
        found[op] = {
            "seconds": wall,
            "peak_rss_mb": max(r[1] for r in runs),
            "keys_per_second": keys / wall,
        }
    return found


def markdown(rows: list[dict[str, Any]], big: dict[str, Any] | None) -> str:
    """The results as Markdown tables."""
    lines = [
        "| input | tool | keys | animation bytes | vs resample | worst translation (m) "
        "| worst rotation (°) | worst scale | seconds |",
        "|---|---|--:|--:|--:|--:|--:|--:|--:|",
    ]
    resample = {
        r["input"]: r["anim_bytes"]
        for r in rows
        if r["tool"].startswith("gltf-tr") and "anim_bytes" in r
    }
    for r in rows:
        if "skipped" in r:
            lines.append(f"| {r['input']} | {r['tool']} | skipped: {r['skipped']} |||||||")
            continue
        w = r["worst"]
        ratio = r["anim_bytes"] / resample[r["input"]] if r["input"] in resample else None
        shown_ratio = "" if ratio is None else f"{ratio:.2f}x"
        seconds = "" if r["seconds"] is None else f"{r['seconds']:.2f}"
        lines.append(
            f"| {r['input']} | {r['tool']} | {r['keys']} | {r['anim_bytes']} | "
            f"{shown_ratio} | {w['translation']:.2g} | "
            f"{w['rotation']:.3g} | {w['scale']:.2g} | "
            f"{seconds} |"
        )
    if big:
        lines += [
            "",
            "| 2M-key GLB | median wall (s) | peak RSS (MB) | original keys/s |",
            "|---|--:|--:|--:|",
        ]
        for op in ("reduce", "smooth"):
            m = big[op]
            lines.append(
                f"| `retime {op}` | {m['seconds']:.2f} | {m['peak_rss_mb']:.0f} | "
                f"{m['keys_per_second']:,.0f} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the comparison (and the speed run), print Markdown, write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "reduce_results.json")
    parser.add_argument("--big", type=Path, help="the 2M-key GLB (generate.py --size full)")
    parser.add_argument("--no-big", action="store_true", help="skip the speed run")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="retime-reduce-bench-") as tmp:
        work = Path(tmp)
        rows = compare(work)
        big = None
        if not args.no_big:
            path = args.big
            if path is None:
                subprocess.run(
                    [
                        sys.executable,
                        str(HERE / "generate.py"),
                        "--size",
                        "full",
                        "--out",
                        str(work / "data"),
                    ],
                    check=True,
                )
                path = next((work / "data").glob("*.glb"))
            big = speed(path, work, args.repeat)
    doc = {
        "rows": rows,
        "big": big,
        "gltfpack": GLTFPACK_SAME,
        "tools": {t: shutil.which(str(BIN / t.split()[0])) for t in ("gltf-transform", "gltfpack")},
    }
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(markdown(rows, big))
    return 0


if __name__ == "__main__":
    sys.exit(main())
