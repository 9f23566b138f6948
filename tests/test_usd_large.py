"""A large stage (2,000 prims) goes through the batched baking path end to end.

Speed is measured by ``benchmarks/run.py`` (10,000 prims x 100 samples), never asserted in
tests: the machines running them are shared and noisy.
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf

import retime

pytestmark = pytest.mark.slow  # a large stage: python -m pytest -m slow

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


def test_large_stage_bakes_every_frame_of_every_prim(tmp_path):
    src = tmp_path / "big.usdc"
    times = make_stage(src)
    out = tmp_path / "out.usdc"
    result = retime.smooth_file(src, out)
    assert result.changed == PRIMS
    layer = Sdf.Layer.FindOrOpen(str(out))
    for prim in (0, 3, PRIMS - 1):
        attr = Sdf.Path(f"/World/Node_{prim:05d}.xformOp:translate")
        written = layer.ListTimeSamplesForPath(attr)
        assert written == list(np.arange(times[prim, 0], times[prim, -1] + 1))
