"""CPU time of ``reduce``'s fitting alone on the motion of ``reduce_inputs.py``, one process.

    python benchmarks/reduce_fit.py [--only NAME ...] [--repeat N] [--profile]

For each input of :data:`reduce_inputs.INPUTS` (the same seeded motion, float32 as the GLB
stores it, without writing the file), the three channel groups go through
:func:`retime.hermite.fit.best_fit_many` as ``retime reduce`` calls it (its default
tolerances: 0.1 mm, 0.05°, scale 1e-4; LINEAR input). Printed per input: the thread's CPU
time (best of ``repeat``; CPU time, not wall time, because a shared machine's load disturbs
it far less), original keys per CPU second, the cost per key relative to the first input
printed, the keys kept, and the load average. ``--profile`` prints a cProfile of one run of
each input instead.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import pstats
import time

import numpy as np
from reduce_inputs import INPUTS, motion

from retime.hermite.fit import Fit, best_fit_many

#: ``retime reduce``'s defaults: (metric, tolerance) per channel
CHANNELS = {
    "translation": ("distance", 1e-4),
    "rotation": ("angle", math.radians(0.05)),
    "scale": ("distance", 1e-4),
}


def tracks_of(name: str) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """The input's tracks per channel, as float64 copies of the float32 data."""
    nodes, frames = INPUTS[name]
    m = motion(nodes, frames)
    t = m["times"].astype(np.float64)
    return {c: [(t, v.astype(np.float64)) for v in m[c]] for c in CHANNELS}


def fit_all(groups: dict[str, list[tuple[np.ndarray, np.ndarray]]]) -> list[Fit]:
    fits: list[Fit] = []
    for channel, tracks in groups.items():
        metric, tol = CHANNELS[channel]
        fits += best_fit_many(tracks, tol, metric=metric, interpolation_of_input="LINEAR")
    return fits


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", choices=list(INPUTS), default=list(INPUTS))
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args(argv)
    base = None
    for name in args.only:
        groups = tracks_of(name)
        keys = sum(t[0].size for g in groups.values() for t in g)
        if args.profile:
            profile = cProfile.Profile()
            profile.runcall(fit_all, groups)
            print(f"== {name}")
            pstats.Stats(profile).sort_stats("cumulative").print_stats(30)
            continue
        best = math.inf
        for _ in range(args.repeat):
            start = time.thread_time()
            fits = fit_all(groups)
            best = min(best, time.thread_time() - start)
        per_key = best / keys
        base = base or per_key
        kept = sum(f.keys for f in fits)
        print(
            f"{name:20s} {keys:>9,} keys  cpu {best:7.2f} s  {keys / best:>10,.0f} keys/s  "
            f"per key x{per_key / base:.2f}  kept {kept:,}  load {os.getloadavg()[0]:.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
