"""The inputs of the ``reduce`` speed benchmark: dense smooth motion, baked at every frame.

    python benchmarks/reduce_inputs.py [--out DIR] [--only NAME ...]

Each GLB has ``nodes`` nodes with three LINEAR channels each (translation, rotation, scale)
keyed at every frame of 30 fps, all samplers sharing one time accessor, as exporters bake
them. The motion is smooth and of the same character at every length, so the keys that
``reduce`` keeps grow in proportion to the frames:

* translation: per component the sum of three sines of periods 2-8 s and amplitudes
  0.05-0.5 m around an offset;
* rotation: the unit quaternion of a rotation vector whose components are such sums
  (amplitudes up to 0.6 rad), put in one hemisphere;
* scale: ``1 + 0.2 sin`` per component (periods 2-8 s).

Written (float32, as glTF stores it) into ``DIR`` (default: ``retime-reduce`` in the
temporary folder):

=================================  ======  =======  ====================
file                               nodes   frames   original keys
=================================  ======  =======  ====================
``reduce_20x3x500.glb``            20      500      30,000
``reduce_20x3x2000.glb``           20      2,000    120,000
``reduce_20x3x8000.glb``           20      8,000    480,000
``reduce_20x3x32000.glb``          20      32,000   1,920,000
``reduce_200x3x2000.glb``          200     2,000    1,200,000
=================================  ======  =======  ====================

The commands compared on each (wall time of the process)::

    PYTHONPATH=. python -m retime reduce IN -o OUT -q
    npx --prefix benchmarks gltf-transform resample IN OUT
    npx --prefix benchmarks gltfpack -i IN -o OUT -kn -ke -af 0

Everything comes from a seeded ``numpy.random.Generator``: the same parameters give the same
bytes. The GLB is packed by the glTF builder the tests share (numpy and the standard library,
not retime).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from support.gltf_builder import Builder, glb_bytes

SEED = 20240531
FPS = 30.0
#: name -> (nodes, frames)
INPUTS = {
    "reduce_20x3x500": (20, 500),
    "reduce_20x3x2000": (20, 2_000),
    "reduce_20x3x8000": (20, 8_000),
    "reduce_20x3x32000": (20, 32_000),
    "reduce_200x3x2000": (200, 2_000),
}

Array = NDArray[np.float64]


def _sines(
    rng: np.random.Generator, t: Array, shape: tuple[int, ...], amp: tuple[float, float]
) -> Array:
    """Per entry of ``shape`` the sum of three sines of ``t`` (periods 2-8 s), ``shape + t``."""
    total = np.zeros((*shape, t.size))
    for _ in range(3):
        period = rng.uniform(2.0, 8.0, shape)[..., None]
        phase = rng.uniform(0.0, 2.0 * np.pi, shape)[..., None]
        a = rng.uniform(*amp, shape)[..., None]
        total += a * np.sin(2.0 * np.pi * t / period + phase)
    return total


def motion(nodes: int, frames: int, seed: int = SEED) -> dict[str, Any]:
    """Times ``(frames,)`` and per channel values ``(nodes, frames, k)``, float32."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / FPS
    translation = rng.uniform(-5.0, 5.0, (nodes, 3, 1)) + _sines(rng, t, (nodes, 3), (0.05, 0.5))
    rv = _sines(rng, t, (nodes, 3), (0.05, 0.2))  # rotation vector, radians
    angle = np.linalg.norm(rv, axis=1, keepdims=True)
    axis = rv / np.where(angle > 0, angle, 1.0)
    quat = np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], axis=1)
    scale = 1.0 + 0.2 * np.sin(
        2.0 * np.pi * t / rng.uniform(2.0, 8.0, (nodes, 3, 1)) + rng.uniform(0, 6.3, (nodes, 3, 1))
    )
    return {
        "times": t.astype(np.float32),
        "translation": np.swapaxes(translation, 1, 2).astype(np.float32),
        "rotation": np.swapaxes(quat, 1, 2).astype(np.float32),
        "scale": np.swapaxes(scale, 1, 2).astype(np.float32),
    }


def make(path: Path, nodes: int, frames: int, seed: int = SEED) -> Path:
    """Write one benchmark GLB (module docstring) to ``path``."""
    m = motion(nodes, frames, seed)
    builder = Builder()
    times = builder.add(m["times"][:, None], "SCALAR", bounds=True)
    samplers, channels = [], []
    node_list: list[dict[str, Any]] = [{"name": "root", "children": list(range(1, nodes + 1))}]
    for i in range(nodes):
        node: dict[str, Any] = {"name": f"node_{i:04d}"}
        for path_name, kind in (("translation", "VEC3"), ("rotation", "VEC4"), ("scale", "VEC3")):
            values = m[path_name][i]
            node[path_name] = [float(x) for x in values[0]]
            out = builder.add(values, kind)
            channels.append(
                {"sampler": len(samplers), "target": {"node": i + 1, "path": path_name}}
            )
            samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})
        node_list.append(node)
    body = {
        "scene": 0,
        "scenes": [{"name": "reduce", "nodes": [0]}],
        "nodes": node_list,
        "animations": [{"name": "baked", "channels": channels, "samplers": samplers}],
    }
    document = builder.document(body, "retime benchmarks/reduce_inputs.py")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(glb_bytes(document, builder.binary()))
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "retime-reduce")
    parser.add_argument("--only", nargs="*", choices=sorted(INPUTS), default=sorted(INPUTS))
    args = parser.parse_args(argv)
    for name in args.only:
        nodes, frames = INPUTS[name]
        path = make(args.out / f"{name}.glb", nodes, frames)
        print(f"{path}  {nodes} nodes x 3 channels x {frames} frames = {nodes * 3 * frames} keys")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
