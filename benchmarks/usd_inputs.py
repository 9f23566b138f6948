"""USD stages of many short animated prims, their pxr floors, and ``retime`` against them in
CPU time.

    python benchmarks/usd_inputs.py [--before CHECKOUT] [--repeat N] [--only every bake]
    python benchmarks/usd_inputs.py --write DIR      # the inputs alone

The inputs (:data:`INPUTS`, made by :func:`generate.make_usd`, seeded, the same bytes on
every run), each with what ``retime smooth`` does to it and the programs it is measured
against, one fresh process per run:

* ``every``: 10,000 ``Xform`` prims, each a ``double3 xformOp:translate`` of 100 samples at
  every frame (``.usdc``). ``smooth`` leaves tracks keyed at every frame alone, so the output
  is the input's bytes, copied. Floors: ``read-copy`` (:func:`read_copy`: open the stage,
  read every sample of every op into arrays, copy the file: the least that deciding
  "nothing to change" from the samples can cost) and ``sdf`` (``Sdf.Layer.FindOrOpen`` and
  ``Export``, ``children.py sdf``).
* ``bake``: 10,000 prims of 10 keys at uneven whole frames (gaps of 1 or 2 frames,
  ``.usdc``). ``smooth`` bakes each curve at the frames between its keys. Floor:
  ``minimum`` (``children.py usd-minimum``: one ``GetInfo('timeSamples')`` per op, the
  Hermite module on all tracks in one call, one ``SetTimeSample`` per new sample, one
  export), which writes the same bytes as retime: checked after every round.

CPU time is user + sys of the process and its children (``resource.getrusage
(RUSAGE_CHILDREN)`` around each run), which a machine shared with other work disturbs far
less than wall time. The commands of a round run one after another (interleaved), for
``--repeat`` rounds; printed per input and command: the median CPU and wall seconds and the
ratio of the CPU medians to each floor, with the 1-minute load average before the first
round and after the last.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from cpu_compare import timed  # noqa: E402  (CPU seconds of one command and its children)

#: name -> (prims, samples a prim, keyed at every frame)
INPUTS: dict[str, tuple[int, int, bool]] = {
    "every": (10_000, 100, True),
    "bake": (10_000, 10, False),
}

#: name -> the floors it is measured against (``child`` kinds of this script)
FLOORS: dict[str, tuple[str, ...]] = {
    "every": ("read-copy", "sdf"),
    "bake": ("minimum",),
}


def make(folder: Path, name: str) -> Path:
    """Write input ``name`` (:data:`INPUTS`) into ``folder`` if it is not there; its path."""
    import generate

    path = folder / f"usd_{name}.usdc"
    if not path.exists():
        prims, samples, every_frame = INPUTS[name]
        generate.make_usd(
            folder, prims, samples, stem=path.stem, every_frame=every_frame, suffixes=(".usdc",)
        )
    return path


def read_copy(src: str, dst: str) -> None:
    """Open the stage, read every time sample of every translate op as retime's reader
    does (the root layer's ``GetInfo('timeSamples')``, times and values made arrays), and
    copy the file: the floor of finding that nothing is to change."""
    import gc

    import numpy as np
    from pxr import Sdf, Usd, Vt

    gc.disable()  # a million short-lived Gf vectors: collection passes find nothing
    layer = Sdf.Layer.FindOrOpen(src)
    stage = Usd.Stage.Open(layer)
    read = 0
    for prim in stage.TraverseAll():
        attr = prim.GetAttribute("xformOp:translate")
        spec = layer.GetAttributeAtPath(attr.GetPath()) if attr else None
        if spec:
            samples = spec.GetInfo("timeSamples")
            times = np.fromiter(samples.keys(), np.float64, len(samples))
            values = np.asarray(Vt.Vec3dArray(list(samples.values())))
            read += times.size + values.shape[0]
    if not read:
        raise SystemExit(f"no samples in {src}")
    shutil.copyfile(src, dst)


def child(kind: str, src: str, dst: str) -> None:
    """Run one floor program (``read-copy``, ``sdf``, ``minimum``)."""
    import children

    if kind == "read-copy":
        read_copy(src, dst)
    elif kind == "sdf":
        children.sdf_copy(src, dst)
    elif kind == "minimum":
        children.usd_minimum(src, dst)
    else:
        raise SystemExit(f"unknown floor {kind!r}")


#: label -> (command, environment, output)
Commands = dict[str, tuple[list[str], dict[str, str], Path]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", type=Path, help="another checkout of retime to compare")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", choices=list(INPUTS), nargs="*", default=list(INPUTS))
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "retime-usd")
    parser.add_argument("--write", type=Path, help="only write the inputs into this folder")
    args = parser.parse_args(argv)
    if args.write:
        for name in INPUTS:
            print(make(args.write, name))
        return 0
    work = Path(tempfile.mkdtemp(prefix="retime-usd-"))
    checkouts = {"retime": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    plain = dict(os.environ, PYTHONPATH=str(ROOT))
    script = str(Path(__file__).resolve())
    cases = []
    for name in args.only:
        src = make(args.data, name)
        commands: Commands = {}
        for label, root in checkouts.items():
            env = dict(os.environ, PYTHONPATH=str(root))
            out = work / f"{label}_{name}.usdc"
            cmd = [sys.executable, "-m", "retime", "smooth", str(src), "-o", str(out), "-q"]
            commands[label] = (cmd, env, out)
        for floor in FLOORS[name]:
            out = work / f"{floor}_{name}.usdc"
            floor_cmd = [sys.executable, script, "child", floor, str(src), str(out)]
            commands[floor] = (floor_cmd, plain, out)
        cases.append((name, src, commands))
    load_before = os.getloadavg()[0]
    runs: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for _ in range(args.repeat):
        for name, src, commands in cases:
            for label, (cmd, env, _) in commands.items():
                runs.setdefault((name, label), []).append(timed(cmd, env, work))
            _check(name, src, commands)
    load_after = os.getloadavg()[0]
    print(f"load average {load_before:.2f} before, {load_after:.2f} after; median of {args.repeat}")
    for name, _, commands in cases:
        cpu = {label: statistics.median(c for c, _ in runs[name, label]) for label in commands}
        for label in commands:
            wall = statistics.median(w for _, w in runs[name, label])
            ratios = "  ".join(
                f"{cpu[label] / cpu[floor]:.2f}x {floor}"
                for floor in FLOORS[name]
                if label not in FLOORS[name]
            )
            print(f"{name:6} {label:10} cpu {cpu[label]:7.3f} s  wall {wall:7.3f} s  {ratios}")
    return 0


def _check(name: str, src: Path, commands: Commands) -> None:
    """The outputs are what the input says: a copy (``every``), the minimum's bytes (``bake``)."""
    expected = src if name == "every" else commands["minimum"][2]
    for label, (_, _, out) in commands.items():
        if label in ("retime", "before") and not filecmp.cmp(out, expected, shallow=False):
            raise SystemExit(f"{label} wrote other bytes than {expected} for {name}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "child":
        child(*sys.argv[2:])
        raise SystemExit(0)
    raise SystemExit(main())
