"""The inputs of the ``even`` speed benchmark: smooth paths keyed at uneven times.

    python benchmarks/even_inputs.py [--out DIR] [--only NAME ...]

Each GLB has 10 nodes, each with one LINEAR translation channel of ``keys`` keys and a time
accessor of its own. The key intervals are uniform in 0.5..1.5 frames at 30 fps (the uneven
timing ``even`` is for); the path is per component the sum of three sines of the key *index*
(periods 200-800 keys, amplitudes 0.5-2 m around an offset), so the keys are spread evenly
along the path while their times are not, and the motion has the same character at every
length:

=============================  ======  =========  =============
file                           nodes   keys       keys in all
=============================  ======  =========  =============
``even_10x10000.glb``          10      10,000     100,000
``even_10x30000.glb``          10      30,000     300,000
``even_10x100000.glb``         10      100,000    1,000,000
=============================  ======  =========  =============

The commands compared on each (user+sys CPU time of the process, which the load of a shared
machine disturbs less than wall time)::

    PYTHONPATH=. python -m retime even IN -o OUT -q
    PYTHONPATH=. python -m retime smooth IN -o OUT -q

Everything comes from a seeded ``numpy.random.Generator``: the same parameters give the same
bytes. The GLB is packed by the glTF builder the tests share (numpy and the standard library,
not retime). Written (float32) into ``DIR`` (default: ``retime-even`` in the temporary folder).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from support.gltf_builder import Builder, glb_bytes

SEED = 20261221
FPS = 30.0
NODES = 10
#: name -> keys per channel
INPUTS = {
    "even_10x10000": 10_000,
    "even_10x30000": 30_000,
    "even_10x100000": 100_000,
}


def motion(nodes: int, keys: int, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """Times ``(nodes, keys)`` and translations ``(nodes, keys, 3)``, float32."""
    rng = np.random.default_rng(seed)
    gaps = rng.uniform(0.5, 1.5, (nodes, keys - 1)) / FPS
    times = np.concatenate([np.zeros((nodes, 1)), np.cumsum(gaps, axis=1)], axis=1)
    index = np.arange(keys)
    values = rng.uniform(-5.0, 5.0, (nodes, 1, 3))
    for _ in range(3):
        period = rng.uniform(200.0, 800.0, (nodes, 1, 3))
        phase = rng.uniform(0.0, 2.0 * np.pi, (nodes, 1, 3))
        amp = rng.uniform(0.5, 2.0, (nodes, 1, 3))
        values = values + amp * np.sin(2.0 * np.pi * index[None, :, None] / period + phase)
    return times.astype(np.float32), values.astype(np.float32)


def make(path: Path, keys: int, nodes: int = NODES, seed: int = SEED) -> Path:
    """Write one benchmark GLB (module docstring) to ``path``."""
    times, values = motion(nodes, keys, seed)
    builder = Builder()
    samplers, channels = [], []
    node_list: list[dict[str, Any]] = [{"name": "root", "children": list(range(1, nodes + 1))}]
    for i in range(nodes):
        node_list.append({"name": f"node_{i:04d}", "translation": [float(x) for x in values[i, 0]]})
        t = builder.add(times[i][:, None], "SCALAR", bounds=True)
        out = builder.add(values[i], "VEC3")
        channels.append({"sampler": i, "target": {"node": i + 1, "path": "translation"}})
        samplers.append({"input": t, "output": out, "interpolation": "LINEAR"})
    body = {
        "scene": 0,
        "scenes": [{"name": "even", "nodes": [0]}],
        "nodes": node_list,
        "animations": [{"name": "uneven", "channels": channels, "samplers": samplers}],
    }
    document = builder.document(body, "retime benchmarks/even_inputs.py")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(glb_bytes(document, builder.binary()))
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "retime-even")
    parser.add_argument("--only", nargs="*", choices=sorted(INPUTS), default=sorted(INPUTS))
    args = parser.parse_args(argv)
    for name in args.only:
        keys = INPUTS[name]
        path = make(args.out / f"{name}.glb", keys)
        print(f"{path}  {NODES} channels x {keys} keys = {NODES * keys} keys")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
