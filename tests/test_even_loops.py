"""``even`` on loops: the seam is a key like the others, so the evened clip plays on across
it, speed continuous, and keeps its duration. Played twice back to back in three.js."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from support import gltf_decode as dec
from support.cli import retime
from test_loops import FOX, _assert_seamless, _seams, needs_node


def _lead_times(src: Path, out: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per translation channel that moved, its key times before and after."""
    before, after = dec.channels(dec.load(src)), dec.channels(dec.load(out))
    return [
        (before[k].times, after[k].times)
        for k, c in after.items()
        if c.path == "translation" and not np.array_equal(c.times, before[k].times)
    ]


@needs_node
def test_evened_fox_plays_on_across_the_seam(tmp_path: Path) -> None:
    """Fox's Survey, Walk and Run are loops: their evened hips play on across the seam with
    no velocity jump beyond an interior key's, and each clip keeps its first and last key
    time. Open (``--loop off``) the seam of Walk and Run kinks: the ends' tangents are
    their own."""
    out, off = tmp_path / "fox.glb", tmp_path / "fox_off.glb"
    assert retime("even", FOX, "-o", out).returncode == 0
    seams = _seams(out)
    assert len(seams) == 3
    _assert_seamless(seams)
    moved = _lead_times(FOX, out)
    assert moved and all(a[0] == b[0] and a[-1] == b[-1] for a, b in moved)
    assert retime("even", FOX, "-o", off, "--loop", "off").returncode == 0
    kinks = [s["seam_jump"] / s["speed"] for s in _seams(off)]
    assert sum(k > 1e-3 for k in kinks) >= 2, kinks
