"""``reduce`` and ``even`` against their peers in CPU time, for a shared machine.

    python benchmarks/cpu_compare.py [--before CHECKOUT] [--repeat N] [--only reduce|even]

On a machine shared with other work, wall time follows the load; the CPU time a process
and its children spend (user + sys, from ``resource.getrusage(RUSAGE_CHILDREN)`` around
each run) is disturbed far less. Every command is a fresh process; the commands of a round
run one after another (interleaved), ``repeat`` rounds; printed per input and command: the
median CPU and wall seconds, the ratio of the CPU medians to the peer's, and the 1-minute
load average before the first and after the last round.

* ``reduce``: the inputs of ``reduce_inputs.py`` (written to ``--data`` on first use),
  ``retime reduce IN -o OUT -q -j 1`` of this checkout (and of ``--before``) against
  ``npx --prefix benchmarks gltf-transform resample IN OUT``.
* ``even``: the inputs of ``even_inputs.py``, ``retime even`` against ``retime smooth`` of
  this checkout on the same file.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import even_inputs  # noqa: E402
import reduce_inputs  # noqa: E402


def timed(command: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float]:
    """(CPU seconds of the process and its children, wall seconds) of one run, in ``cwd``
    (not a checkout: ``python -m`` puts the working folder ahead of ``PYTHONPATH``)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL, cwd=cwd)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def retime(checkout: Path, op: str, src: Path, dst: Path) -> tuple[list[str], dict[str, str]]:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    return [sys.executable, "-m", "retime", op, str(src), "-o", str(dst), "-q", "-j", "1"], env


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", type=Path, help="another checkout of retime to compare")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", choices=["reduce", "even"], nargs="*", default=["reduce", "even"])
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "retime-cpu")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="retime-cpu-"))
    checkouts = {"retime": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    cases: list[tuple[str, dict[str, tuple[list[str], dict[str, str]]], str]] = []
    if "reduce" in args.only:
        for name in reduce_inputs.INPUTS:
            src = args.data / f"{name}.glb"
            if not src.exists():
                reduce_inputs.make(src, *reduce_inputs.INPUTS[name])
            commands = {
                f"{label} reduce": retime(root, "reduce", src, work / f"{label}_{name}.glb")
                for label, root in checkouts.items()
            }
            npx = ["npx", "--prefix", str(HERE), "gltf-transform", "resample"]
            out = work / f"rs_{name}.glb"
            commands["resample"] = ([*npx, str(src), str(out)], dict(os.environ))
            cases.append((name, commands, "resample"))
    if "even" in args.only:
        for name, keys in even_inputs.INPUTS.items():
            src = args.data / f"{name}.glb"
            if not src.exists():
                even_inputs.make(src, keys)
            commands = {
                f"{label} even": retime(root, "even", src, work / f"{label}_{name}.glb")
                for label, root in checkouts.items()
            }
            commands["smooth"] = retime(ROOT, "smooth", src, work / f"sm_{name}.glb")
            cases.append((name, commands, "smooth"))
    for name, commands, peer in cases:
        load = os.getloadavg()[0]
        runs: dict[str, list[tuple[float, float]]] = {label: [] for label in commands}
        for _ in range(args.repeat):
            for label, (command, env) in commands.items():
                runs[label].append(timed(command, env, work))
        peer_cpu = statistics.median(c for c, _ in runs[peer])
        print(f"{name} (load {load:.1f} -> {os.getloadavg()[0]:.1f})")
        for label, values in runs.items():
            cpu = statistics.median(c for c, _ in values)
            wall = statistics.median(w for _, w in values)
            ratio = cpu / peer_cpu
            print(f"  {label:16s} cpu {cpu:7.2f} s  wall {wall:7.2f} s  cpu/{peer} {ratio:5.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
