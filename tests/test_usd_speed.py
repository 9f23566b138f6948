"""Large stages go through bulk Sdf calls: smoothing costs a few Sdf copies of the file.

The bound is relative to the floor on the same machine (open the layer with Sdf and export
it again), in CPU time, so that a loaded machine slows both alike. Measured at 10,000 prims x
100 samples (``benchmarks/``): about 7 s of CPU against a 2.2 s floor; one ``Usd`` call per
sample would add about 5 s more (formats.md).
"""

from __future__ import annotations

import time

import numpy as np
from pxr import Gf, Sdf

import retime

PRIMS, SAMPLES = 2000, 100


def make_stage(path, prims=PRIMS, samples=SAMPLES):
    """``prims`` Xforms with a double3 translate, keyed every frame or every other frame."""
    rng = np.random.default_rng(7)
    gaps = rng.choice([1.0, 2.0], size=(prims, samples - 1), p=[0.75, 0.25])
    times = np.concatenate([np.zeros((prims, 1)), np.cumsum(gaps, axis=1)], axis=1)
    values = np.cumsum(rng.normal(0, 0.1, (prims, samples, 3)), axis=1)
    layer = Sdf.Layer.CreateAnonymous(".usda")
    with Sdf.ChangeBlock():
        for p in range(prims):
            prim = Sdf.CreatePrimInLayer(layer, f"/World/Node_{p:05d}")
            prim.specifier = Sdf.SpecifierDef
            prim.typeName = "Xform"
            order = Sdf.AttributeSpec(
                prim, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, Sdf.VariabilityUniform
            )
            order.default = ["xformOp:translate"]
            attr = Sdf.AttributeSpec(prim, "xformOp:translate", Sdf.ValueTypeNames.Double3)
            for t, v in zip(times[p].tolist(), values[p].tolist(), strict=True):
                layer.SetTimeSample(attr.path, t, Gf.Vec3d(*v))
    layer.Export(str(path))
    return times


def cpu(function, *args, **kwargs):
    start = time.process_time()
    function(*args, **kwargs)
    return time.process_time() - start


def test_large_stage_costs_a_few_sdf_copies(tmp_path):
    src = tmp_path / "big.usdc"
    times = make_stage(src)

    def floor():
        layer = Sdf.Layer.OpenAsAnonymous(str(src))
        assert layer.Export(str(tmp_path / "floor.usdc"))

    floor_cpu = cpu(floor)
    out = tmp_path / "out.usdc"
    retime_cpu = cpu(retime.smooth_file, src, out)
    assert retime_cpu < 6 * floor_cpu + 1.0, (retime_cpu, floor_cpu)

    layer = Sdf.Layer.FindOrOpen(str(out))
    attr = Sdf.Path("/World/Node_00003.xformOp:translate")
    written = layer.ListTimeSamplesForPath(attr)
    assert written == list(np.arange(times[3, 0], times[3, -1] + 1))
