"""Speed of the numerical core of key reduction (``retime.hermite.fit``), one process.

    python benchmarks/reduce_core.py [--tracks 2000] [--samples 1000] [--repeat 3]

Two inputs, each ``tracks`` tracks of ``samples`` samples with three components:

* ``glb``: the animation data of the benchmark GLB (:func:`generate.gltf_keys`): LINEAR keys
  at uneven times, a random walk, so little can be removed; tolerance 1e-3.
* ``smooth``: densely sampled smooth motion, as exporters bake it: per track a random C¹
  cubic Hermite curve through 10-30 knots on the frame grid (values in [-10, 10], slopes in
  [-1, 1] per frame), sampled at every frame of 30 fps (float32 seconds, as glTF holds
  them); tolerance 1e-4.

For each, every function that reduces a LINEAR or baked track is timed on all tracks in one
call (best of ``repeat``); printed: original keys per second, and the keys kept.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from generate import gltf_keys

from retime.hermite import evaluate
from retime.hermite.fit import (
    Fit,
    best_fit_many,
    fit_hermite_many,
    fit_linear_many,
    fit_rule_many,
)

Tracks = list[tuple[np.ndarray, np.ndarray]]


def glb_tracks(tracks: int, samples: int) -> Tracks:
    """The benchmark GLB's translation tracks (float32 data, as the file holds it)."""
    times, input_of, values = gltf_keys(tracks, samples)
    return [
        (times[input_of[i]].astype(np.float64), values[i].astype(np.float64)) for i in range(tracks)
    ]


def smooth_tracks(tracks: int, samples: int, seed: int = 7) -> Tracks:
    """Random C¹ piecewise cubics through 10-30 knots, sampled at every frame."""
    rng = np.random.default_rng(seed)
    frames = np.arange(samples, dtype=np.float64)
    out = []
    for _ in range(tracks):
        knots = int(rng.integers(10, 31))
        inner = np.sort(rng.choice(np.arange(1, samples - 1), knots - 2, replace=False))
        kt = np.concatenate([[0.0], inner, [samples - 1.0]])
        kv = rng.uniform(-10.0, 10.0, (knots, 3))
        km = rng.uniform(-1.0, 1.0, (knots, 3))
        values, _ = evaluate(kt, kv, km, km, frames)
        out.append(((frames / 30.0).astype(np.float32).astype(np.float64), values))
    return out


def timed(func: Callable[[], list[Fit]], repeat: int) -> tuple[float, list[Fit]]:
    best, fits = float("inf"), []
    for _ in range(repeat):
        start = time.perf_counter()
        fits = func()
        best = min(best, time.perf_counter() - start)
    return best, fits


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tracks", type=int, default=2000)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    inputs = {
        "glb": (glb_tracks(args.tracks, args.samples), 1e-3),
        "smooth": (smooth_tracks(args.tracks, args.samples), 1e-4),
    }
    print(f"{args.tracks} tracks x {args.samples} samples, best of {args.repeat}")
    print(f"{'input':8} {'function':18} {'seconds':>8} {'keys/s':>12} {'kept':>10}")
    for name, (tracks, tol) in inputs.items():
        total = sum(t.shape[0] for t, _ in tracks)
        runs: dict[str, Callable[[], list[Fit]]] = {
            "fit_hermite_many": lambda tr=tracks, e=tol: fit_hermite_many(tr, e),
            "fit_linear_many": lambda tr=tracks, e=tol: fit_linear_many(tr, e),
            "best_fit_many": lambda tr=tracks, e=tol: best_fit_many(tr, e),
            "fit_rule_many": lambda tr=tracks, e=tol: fit_rule_many(
                tr, e, rule="frame-aware", ends="one-sided", continuity="velocity"
            ),
        }
        for label, run in runs.items():
            seconds, fits = timed(run, args.repeat)
            kept = sum(f.keys for f in fits)
            print(f"{name:8} {label:18} {seconds:8.2f} {total / seconds:12,.0f} {kept:10,}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
