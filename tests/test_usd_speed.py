"""The shortcuts that make large USD stages cheap give the answers of the long way.

* :func:`retime.measures.baked.keyed_every_frame` settles most tracks from their shortest
  and longest key interval: checked against the full test (:func:`evenly_keyed` with a
  share of 1 and the median interval) on grids, jittered grids, float32 times, mixed
  intervals and intervals at the thresholds.
* The USD reader reads a prim whose every opinion is one root-layer spec from that spec
  (:meth:`retime.formats.usd.keys.KeyContext.enter`): checked against the composed reading
  on every fixture stage and on hand-made prims at the edges.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from retime.errors import RetimeError
from retime.formats.usd import reader as usd_reader
from retime.formats.usd.keys import KeyContext
from retime.measures.baked import (
    BAKED_SNAP,
    BAKED_SPREAD,
    evenly_keyed,
    keyed_every_frame,
)
from retime.track import Track


def _full_test(track: Track, frame: float | None) -> bool:
    """keyed_every_frame as it reads without the shortcut."""
    if not evenly_keyed(track, 1.0):
        return False
    longest = frame if frame is not None else 1.0 / 12.0
    return float(np.median(np.diff(track.times))) <= longest * (1.0 + BAKED_SNAP)


def _track(times: np.ndarray) -> Track:
    return Track("/n", "translation", times, np.zeros((times.size, 3)))


@settings(max_examples=400, deadline=None)
@given(
    keys=st.integers(2, 40),
    step=st.sampled_from([1.0, 2.0, 1 / 24, 1 / 30, 1 / 12, 0.5, 10.0, 1e-6]),
    start=st.sampled_from([0.0, -3.0, 17.25, 1024.0, 1e7, 1e12]),
    jitter=st.sampled_from([0.0, 1e-9, 1e-4, BAKED_SPREAD / 2, BAKED_SPREAD, 0.05, 0.1, 0.3]),
    doubled=st.sampled_from([0.0, 0.05, 0.3]),
    float32=st.booleans(),
    frame=st.sampled_from([None, 1.0, 2.0, 1 / 24, 0.5, 1e-6, 1.0 / 1.1]),
    seed=st.integers(0, 2**16),
)
def test_bounds_give_the_full_answer(
    keys: int,
    step: float,
    start: float,
    jitter: float,
    doubled: float,
    float32: bool,
    frame: float | None,
    seed: int,
) -> None:
    rng = np.random.default_rng(seed)
    gaps = np.where(rng.random(keys - 1) < doubled, 2.0, 1.0) * step
    times = start + np.concatenate([[0.0], np.cumsum(gaps)])
    times = times + rng.uniform(-jitter, jitter, keys) * step
    if float32:
        times = times.astype(np.float32).astype(np.float64)
    if not np.all(np.diff(times) > 0):
        return  # not a track: the readers refuse such keys before any operation
    track = _track(times)
    assert keyed_every_frame(track, frame) == _full_test(track, frame)


def test_bounds_at_the_thresholds() -> None:
    """Intervals at exactly the spread, the 1.5 ratio and the frame limit."""
    cases = []
    spread = (1 + BAKED_SPREAD / 2, 1 + BAKED_SPREAD, 1 + 2 * BAKED_SPREAD)
    for ratio in (1.0, *spread, 1.2, 1.5, 1.50016, 2.0):
        gaps = np.array([1.0, ratio] * 6)
        cases.append(np.concatenate([[0.0], np.cumsum(gaps)]))
    for limit in (1.1, 1.1 * (1 - 1e-5), 1.1 * (1 + 1e-5)):
        cases.append(np.arange(12) * limit)
    for times in cases:
        for frame in (None, 1.0, 1 / 1.1, 1.5):
            track = _track(times)
            assert keyed_every_frame(track, frame) == _full_test(track, frame), (times, frame)


# ----------------------------------------------------------------------------- USD reading

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


def _usd_fixtures() -> list[Path]:
    return sorted(
        p
        for p in FIXTURES.rglob("*")
        if p.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz") and "hostile" not in p.parts
    )


def _plain(value: Any) -> Any:
    """A value of a track or of its source, comparable with ``==``: arrays as their type,
    shape and bytes, dataclasses field by field."""
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (
            type(value).__name__,
            *(_plain(getattr(value, f.name)) for f in dataclasses.fields(value)),
        )
    if isinstance(value, tuple | list):
        return tuple(_plain(v) for v in value)
    return value


def _read(path: Path) -> Any:
    """Every track of the stage at ``path`` in plain values, or the error it raises."""
    try:
        asset = usd_reader.read(path)
    except RetimeError as error:
        return ("error", str(error))
    return [_plain(track) for track in asset.tracks]


def _read_composed(path: Path, monkeypatch: pytest.MonkeyPatch) -> Any:
    """:func:`_read` with every prim read through the composed stage (no flat prims)."""

    def composed(self: KeyContext, prim: Any) -> None:
        self.flat = None
        return None

    with monkeypatch.context() as patch:
        patch.setattr(KeyContext, "enter", composed)
        return _read(path)


@pytest.mark.parametrize("path", _usd_fixtures(), ids=lambda p: p.name)
def test_flat_prims_read_as_composed(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every fixture stage (variants, references, sublayers, clips, splines, DCC files)
    gives the same tracks, errors and reasons read from flat specs as through the stage."""
    assert _read(path) == _read_composed(path, monkeypatch)


_EDGES = """#usda 1.0
(
    timeCodesPerSecond = 24
    framesPerSecond = 24
)
def Xform "Orders"
{
    def Xform "Sampled"
    {
        uniform token[] xformOpOrder.timeSamples = { 1: ["xformOp:translate"] }
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 1: (2, 3, 4), 3: (0, 0, 1) }
    }
    def Xform "Blocked"
    {
        uniform token[] xformOpOrder = None
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 1: (2, 3, 4) }
    }
    def Xform "Ints"
    {
        int[] xformOpOrder = [1, 2]
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 1: (2, 3, 4) }
    }
    def Xform "Relationship"
    {
        rel xformOpOrder = </Orders>
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 1: (2, 3, 4) }
    }
}
def Xform "Values"
{
    def Xform "Block"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 1: None, 2: (0, 0, 0) }
    }
    def Xform "DefaultAndSamples"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        double3 xformOp:translate = (9, 9, 9)
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 2: (0, 0, 0) }
    }
    def Xform "DefaultOnly"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        double3 xformOp:translate = (9, 9, 9)
    }
    def Xform "Uniform"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        uniform double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 2: (0, 0, 0) }
    }
    def Xform "Spline"
    {
        uniform token[] xformOpOrder = ["xformOp:translateX"]
        double xformOp:translateX.spline = {
            0: 1; post linear,
            5: 3,
        }
    }
    def Xform "Strings"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        string xformOp:translate.timeSamples = { 0: "a", 1: "b" }
    }
    def Xform "Missing"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
def Xform "Clipped" (
    clips = {
        dictionary default = {
            double2[] active = [(0, 0)]
            asset[] assetPaths = [@./clip.usda@]
            string primPath = "/Clip"
            double2[] times = [(0, 0), (5, 5)]
        }
    }
)
{
    def Xform "UnderClips"
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 2: (0, 0, 0) }
    }
}
def Mesh "Mesh"
{
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 2: (0, 0, 0) }
    float3 xformOp:rotateXYZ.timeSamples = { 0: (0, 0, 0), 2: (0, 90, 0) }
    float3 xformOp:scale.timeSamples = { 0: (1, 1, 1), 2: (2, 2, 2) }
    point3f[] points.timeSamples = { 0: [(0, 0, 0)], 1: [(1, 1, 1)] }
    float focalLength.timeSamples = { 1: 3 }
    double weight.spline = {
        0: 1,
        5: 3,
    }
    rel material:binding = </Mesh>
    def Xform "Inactive" (
        active = false
    )
    {
        uniform token[] xformOpOrder = ["xformOp:translate"]
        double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 2: (0, 0, 0) }
    }
}
class "Class"
{
    double3 xformOp:translate.timeSamples = { 0: (5, 5, 5), 4: (6, 6, 6) }
}
def Xform "Inherits" (
    inherits = </Class>
)
{
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "Internal" (
    references = </Mesh>
)
{
}
def Xform "Variants" (
    variants = {
        string v = "a"
    }
    prepend variantSets = "v"
)
{
    uniform token[] xformOpOrder = ["xformOp:translate"]
    variantSet "v" = {
        "a" {
            double3 xformOp:translate.timeSamples = { 0: (1, 1, 1), 3: (2, 2, 2) }
        }
    }
}
over "Over"
{
    uniform token[] xformOpOrder = ["xformOp:translate"]
    double3 xformOp:translate.timeSamples = { 0: (1, 2, 3), 2: (0, 0, 0) }
}
"""

_CLIP = """#usda 1.0
def Xform "Clip"
{
    def Xform "UnderClips"
    {
        double3 xformOp:translate.timeSamples = { 0: (7, 7, 7), 5: (8, 8, 8) }
    }
}
"""


@pytest.mark.parametrize("drop", [None, "Orders/Ints"])
def test_flat_edges_read_as_composed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, drop: str | None
) -> None:
    """Hand-made prims at the edges of what a flat spec holds (orders that are sampled,
    blocked, of numbers or a relationship; value blocks, defaults, uniform samples, splines,
    strings; other animated attributes and a relationship; value clips on a parent;
    inherits, internal references, variants, overs, inactive prims) read alike both ways.
    The prim that makes the whole read fail is then dropped, so the rest are compared."""
    stage_path = tmp_path / "edges.usda"
    stage_path.write_text(_EDGES)
    (tmp_path / "clip.usda").write_text(_CLIP)
    if drop:
        from pxr import Sdf

        layer = Sdf.Layer.FindOrOpen(str(stage_path))
        parent, name = drop.split("/")
        spec = layer.GetPrimAtPath(f"/{parent}")
        del spec.nameChildren[name]
        layer.Save()
    flat = _read(stage_path)
    assert flat == _read_composed(stage_path, monkeypatch)
    if drop:  # the rest read: every kind of prim above gave its tracks
        assert len(flat) > 10, flat
