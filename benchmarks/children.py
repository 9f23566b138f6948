"""The programs that :mod:`run` starts, one fresh process per measurement.

``python benchmarks/children.py KIND ARGS...`` with KIND one of:

* ``pygltflib SRC DST``: the glTF floor, ``pygltflib.GLTF2().load(SRC)`` then ``save(DST)``,
  the file unchanged.
* ``sdf SRC DST``: the USD floor, ``Sdf.Layer.FindOrOpen(SRC)`` then ``Export(DST)``, the
  layer unchanged.
* ``usd-minimum SRC DST``: the least a Python program using pxr's Python API can do to
  write what ``retime smooth SRC -o DST`` writes for the benchmark's stage (see
  :func:`usd_minimum`); the runner checks that the two outputs are the same bytes.
* ``spline-via-usdc SRC DST``: ``retime smooth SRC --usd-output spline`` written as a
  ``.usdc`` beside ``DST`` (the API, in this process), then that layer exported as ``DST``
  (a ``.usda``): whether the text is cheaper made from a crate file than by retime directly.
* ``glb-minimum SRC DST [THREADS]``: the least a Python program with numpy and retime's
  Hermite module can do to smooth a long benchmark GLB (see :func:`glb_minimum`).
* ``hermite TRACKS KEYS REPEAT``: ``retime.hermite.hermite_slopes`` on ``(TRACKS, KEYS)``
  times and ``(TRACKS, KEYS, 3)`` values in one call, ``REPEAT`` times after one warm-up
  call; prints one JSON line with the seconds of each call.

Each prints nothing else on stdout, so the parent can read the JSON of ``hermite``.
"""

from __future__ import annotations

import json
import sys
import time


def pygltflib_copy(src: str, dst: str) -> None:
    """Load a glTF/GLB with pygltflib and save it again, doing nothing in between."""
    from pygltflib import GLTF2

    GLTF2().load(src).save(dst)


def sdf_copy(src: str, dst: str) -> None:
    """Open a USD layer with Sdf and export it again, doing nothing in between."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(src)
    if layer is None or not layer.Export(dst):
        raise SystemExit(f"could not copy {src} to {dst}")


def usd_minimum(src: str, dst: str) -> None:
    """Bake the benchmark stage's tracks with nothing but the calls the work needs.

    One ``GetInfo('timeSamples')`` per op of the root layer (the stage has no composition
    arcs), the Hermite module on all tracks in one call, the curves evaluated at the whole
    frames between the keys (the stage keys whole frames at 24 time codes and frames per
    second), one ``SetTimeSample`` per new sample into the opened layer, one export. No
    checks, no reports, no other layer or op kind: the floor of any implementation over
    pxr's Python API, which has no bulk read or write of time samples.
    """
    import gc

    import numpy as np
    from pxr import Sdf, Usd, Vt

    from retime.hermite import evaluate, hermite_slopes

    gc.disable()  # a million short-lived Gf vectors: collection passes find nothing
    layer = Sdf.Layer.FindOrOpen(src)
    stage = Usd.Stage.Open(layer)
    paths, times, values = [], [], []
    for prim in stage.TraverseAll():
        attr = prim.GetAttribute("xformOp:translate")
        if attr and attr.GetNumTimeSamples():
            samples = layer.GetAttributeAtPath(attr.GetPath()).GetInfo("timeSamples")
            paths.append(attr.GetPath())
            times.append(np.fromiter(samples.keys(), np.float64, len(samples)))
            values.append(np.asarray(Vt.Vec3dArray(list(samples.values()))))
    keys, points = np.stack(times), np.stack(values)
    in_slopes, out_slopes = hermite_slopes(keys, points)
    frames = keys[:, -1] - keys[:, 0] + 1  # every whole frame of a track, keys included
    with Sdf.ChangeBlock():
        for count in np.unique(frames):
            rows = np.flatnonzero(frames == count)
            grid = keys[rows, :1] + np.arange(count)
            between = np.ones(grid.shape, dtype=bool)
            np.put_along_axis(between, (keys[rows] - keys[rows, :1]).astype(int), False, 1)
            at = grid[between].reshape(len(rows), -1)
            baked, _ = evaluate(keys[rows], points[rows], in_slopes[rows], out_slopes[rows], at)
            for row, row_times, row_values in zip(rows, at, baked, strict=True):
                samples = Vt.Vec3dArray.FromNumpy(row_values)
                for t, v in zip(row_times.tolist(), samples, strict=True):
                    layer.SetTimeSample(paths[row], t, v)
    if not layer.Export(dst, comment=""):
        raise SystemExit(f"could not write {dst}")


def glb_minimum(src: str, dst: str, threads: str = "1") -> None:
    """Smooth a long benchmark GLB (one animation of LINEAR VEC3 translations, tightly
    packed float32) with nothing but the work: read the file, the Hermite module's float32
    slopes of each sampler, the input's JSON and key times then the CUBICSPLINE outputs
    interleaved a chunk at a time (the bytes of retime's output but for its JSON edits and
    padding: not a valid GLB), a rename over ``dst``. No checks, no JSON edits, no
    reports: the floor of ``retime smooth`` on these files, whose start-up, reading,
    slopes and writing it shares."""
    import os
    import struct

    import numpy as np

    from retime._memory import keep_freed_memory
    from retime.hermite import hermite_slopes

    keep_freed_memory()
    with open(src, "rb") as f:
        data = f.read()
    (size,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20 : 20 + size])
    binary = 20 + size + 8

    def array(index: int) -> np.ndarray:
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        width = 1 if acc["type"] == "SCALAR" else 3
        start = binary + view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        return np.frombuffer(data, "<f4", acc["count"] * width, start).reshape(-1, width)

    outputs, times = [], []
    for sampler in doc["animations"][0]["samplers"]:
        values = array(sampler["output"])
        times.append(array(sampler["input"])[:, 0])
        slopes = hermite_slopes(times[-1], values, dtype=np.float32, threads=int(threads))
        outputs.append((slopes[0], values, slopes[1]))
    tmp = f"{dst}.minimum-tmp"
    with open(tmp, "wb", buffering=0) as out:
        out.write(data[:binary])
        for keys in times:
            out.write(memoryview(keys).cast("B"))
        chunk = np.empty((65_536, 3, 3), "<f4")
        for parts in outputs:
            for first in range(0, len(parts[1]), len(chunk)):
                last = min(first + len(chunk), len(parts[1]))
                for j, part in enumerate(parts):
                    chunk[: last - first, j] = part[first:last]
                out.write(memoryview(chunk[: last - first]).cast("B"))
    os.replace(tmp, dst)


def spline_via_usdc(src: str, dst: str) -> None:
    """Smooth ``src`` into a spline ``.usdc`` beside ``dst``, then export that as ``dst``."""
    from pathlib import Path

    from pxr import Sdf

    import retime

    crate = Path(dst).with_suffix(".via.usdc")
    retime.smooth_file(src, crate, usd_output="spline")
    layer = Sdf.Layer.FindOrOpen(str(crate))
    if layer is None or not layer.Export(dst):
        raise SystemExit(f"could not write {dst}")


def hermite_keys(tracks: int, keys: int, seed: int = 7) -> tuple[object, object]:
    """Uneven key times ``(tracks, keys)`` and random-walk values ``(tracks, keys, 3)``."""
    import numpy as np

    rng = np.random.default_rng(seed)
    gaps = rng.uniform(0.5, 1.5, (tracks, keys - 1)) / 30.0
    times = np.concatenate([np.zeros((tracks, 1)), np.cumsum(gaps, axis=1)], axis=1)
    values = np.cumsum(rng.normal(0.0, 0.05, (tracks, keys, 3)), axis=1)
    return times, values


def blas_info() -> list[dict[str, object]]:
    """The BLAS libraries loaded in this process and the kernel each runs.

    threadpoolctl (if installed) names the kernel (``architecture``); without it, numpy's
    build configuration names the library only.
    """
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        import numpy as np

        try:
            blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        except Exception:  # an older numpy, another layout: nothing to report
            return []
        return [{"internal_api": blas.get("name"), "version": blas.get("version")}]
    keep = ("internal_api", "version", "architecture", "num_threads", "threading_layer")
    return [{k: lib.get(k) for k in keep} for lib in threadpool_info()]


def simd_info() -> list[str]:
    """The widest SIMD extensions numpy dispatches to on this processor."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:
        return []
    wanted = ("SSE42", "AVX2", "FMA3", "AVX512F", "AVX512_SKX", "AVX512_ICL", "AVX512_SPR")
    return [name for name in wanted if features.get(name)]


def hermite_bench(tracks: int, keys: int, repeat: int) -> dict[str, object]:
    """Time ``hermite_slopes`` (frame-aware, zero ends, shape continuity) on many tracks."""
    from retime.hermite import hermite_slopes

    times, values = hermite_keys(tracks, keys)
    hermite_slopes(times, values, rule="frame-aware")  # warm-up: first-touch pages, caches
    seconds, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.thread_time()
        hermite_slopes(times, values, rule="frame-aware")
        seconds.append(time.perf_counter() - start)
        cpu.append(time.thread_time() - start_cpu)
    return {
        "tracks": tracks,
        "keys": tracks * keys,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "blas": blas_info(),
        "simd": simd_info(),
    }


def main(argv: list[str]) -> int:
    """Dispatch on the first argument (see the module docstring)."""
    kind, *args = argv
    if kind == "pygltflib":
        pygltflib_copy(*args)
    elif kind == "sdf":
        sdf_copy(*args)
    elif kind == "usd-minimum":
        usd_minimum(*args)
    elif kind == "glb-minimum":
        glb_minimum(*args)
    elif kind == "spline-via-usdc":
        spline_via_usdc(*args)
    elif kind == "hermite":
        tracks, keys, repeat = (int(a) for a in args)
        print(json.dumps(hermite_bench(tracks, keys, repeat)))
    else:
        raise SystemExit(f"unknown child {kind!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
