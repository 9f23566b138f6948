"""Loops whose closing key is implied: CesiumMan's walk, whose last key is the pose one frame
before its first (the period is the key span plus one interval).

* detection: such a clip is a loop (``auto``), but not an open clip that ends near its start,
  nor a few keys placed by hand, nor a clip that closes (a loop of the first kind);
* ``smooth``, played two periods back to back as three.js plays a repeating clip (time wraps
  at the clip's duration, the last key time, straight to the first key): the motion does not
  stop at the wrap, the pose jumps there by no more than an interior step, and the velocity
  changes across the wrap by no more than across an interior interval;
* ``reduce`` fits it open: the velocity changes across the wrap no more than the input's,
  the pose jump within the tolerance of the input's;
* ``even`` keeps the clip's span and gives its ends the seam's tangents;
* ``inspect``'s tangent comparison (which smooth's C1 warning uses too) and the report's
  rule curves use the cyclic rule on a loop's tracks;
* a clip that does not close writes today's bytes under ``auto`` as under ``off``.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import MODELS
from support import gltf_factory, node_tools
from support.cli import retime

from retime.formats import read
from retime.hermite import hermite_slopes
from retime.hermite.loops import seam_gap
from retime.measures import loops
from retime.options import SmoothOptions, Tolerances
from retime.track import Track

CESIUM_MAN = MODELS / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"

needs_node = pytest.mark.skipif(
    not node_tools.node_available(), reason="node is not installed (needed for three.js)"
)


def _track(path: str, times, values, clip: int = 0, node: int = 0) -> Track:
    return Track(
        target=f"n{node}",
        path=path,
        times=np.asarray(times, float),
        values=np.asarray(values, float),
        owner=(clip, node),
    )


def _cycle(frames: int = 24, fps: float = 24.0, *, implied: bool = True) -> tuple:
    """A baked cycle: a wobbling ring at every frame; ``implied``: without the closing frame
    (the last key one frame before the first again), else with it (last key = first)."""
    count = frames if implied else frames + 1
    phase = 2 * np.pi * np.arange(count) / frames
    times = (1 + np.arange(count)) / fps  # CesiumMan starts at frame 1
    ring = np.stack([np.cos(phase) * (1 + 0.2 * np.sin(3 * phase)), np.sin(phase), 0 * phase], 1)
    if not implied:
        ring[-1] = ring[0]
    return times, ring


def test_a_baked_cycle_without_its_closing_frame_is_a_loop() -> None:
    tol = Tolerances()
    times, ring = _cycle()
    assert loops.clip_kinds([_track("translation", times, ring)], tol) == {0: "implied"}
    assert loops.looping([_track("translation", times, ring)], "auto", tol) == [True]
    seams = loops.seam_intervals([_track("translation", times, ring)], "auto", tol)
    assert seams == [pytest.approx(1 / 24)]
    assert loops.seam_intervals([_track("translation", times, ring)], "off", tol) == [None]
    t2, r2 = _cycle(implied=False)  # the closing frame there: a loop that closes
    assert loops.clip_kinds([_track("translation", t2, r2)], tol) == {0: "closed"}
    assert loops.seam_intervals([_track("translation", t2, r2)], "auto", tol) == [None]


def test_open_clips_that_end_near_their_start_stay_open() -> None:
    tol = Tolerances()
    times, ring = _cycle()
    # a ring that runs on one frame past its start: it would have to turn about to close
    past = np.concatenate([ring, ring[:2]])
    t = (1 + np.arange(len(past))) / 24
    assert loops.clip_kinds([_track("translation", t, past)], tol) == {0: None}
    # half a ring and back the way it came, to one step from the start: a swing that plays
    # on across the wrap (it turns there as at its far end), a loop
    swing = np.concatenate([ring[:13], ring[11:0:-1]])
    t = (1 + np.arange(len(swing))) / 24
    assert loops.clip_kinds([_track("translation", t, swing)], tol) == {0: "implied"}
    # a move from A to B
    line = np.linspace([0, 0, 0], [1, 0, 0], 24)
    assert loops.clip_kinds([_track("translation", times, line)], tol) == {0: None}
    # the cycle stopped two frames short: the closing step is two steps long
    assert loops.clip_kinds([_track("translation", times[:-1], ring[:-1])], tol) == {0: None}
    # five keys placed by hand at one interval: no bake, whatever their steps
    hand = [[0, 6.6, 0], [0, 10, 0], [0, 6, 0], [0, 10, 0], [0, 6, 0]]
    assert loops.clip_kinds([_track("translation", np.arange(5) / 2.4, hand)], tol) == {0: None}
    # one channel of the clip ends elsewhere: the clip is open
    clip = [_track("translation", times, ring), _track("scale", times, 1 + line, node=1)]
    assert loops.clip_kinds(clip, tol) == {0: None}


def test_cesium_man_is_a_loop_with_an_implied_closing_key() -> None:
    _, asset = read(CESIUM_MAN)
    assert loops.clip_kinds(asset.tracks, Tolerances(), asset.meters_per_unit) == {0: "implied"}


def test_implied_slopes_are_those_of_the_loop_with_its_closing_key() -> None:
    times, ring = _cycle()
    dt = 1 / 24
    in_s, out_s = hermite_slopes(times, ring, cyclic=True, closing=dt)
    from retime.hermite.loops import closed

    t2, v2 = closed(times, ring, dt)
    full_in, full_out = hermite_slopes(t2, v2, cyclic=True)
    np.testing.assert_array_equal(in_s, full_in[:-1])
    np.testing.assert_array_equal(out_s, full_out[:-1])
    # the last key is an interior key towards the first, one interval on
    assert not np.allclose(out_s[-1], 0) and not np.allclose(in_s[0], 0)
    open_in, _ = hermite_slopes(times, ring)
    np.testing.assert_array_equal(in_s[1:-1], open_in[1:-1])


def _wraps(path: Path, channel: str) -> list[dict[str, float]]:
    """Per moving ``channel`` track of ``path``, what three.js shows where a repeating clip
    wraps: time goes on from the clip's duration (its last key time) at its start, so the
    pose goes from the last key straight to the first key (held from time 0 to it).

    ``jump``: how far the pose jumps there (distance, or angle with ``q`` and ``-q`` one
    rotation), against ``step``, the longest step between two keys; ``wrap``: the change of
    velocity across the wrap, from arriving at the last key to leaving the first, against
    ``across``, the largest change across an interval (leaving a key to arriving at the next)
    or at a key; ``ratio``: the slower of those two speeds over the chord speed there (0 is a
    dead stop), against ``interior``, the slowest interior key's ratio. Velocities are
    one-sided differences over ``h`` and ``2h`` (Richardson), quaternions normalised and
    signed as their first key.
    """
    keys = node_tools.three_sample(path, times="keys", paths={channel})
    plan, wanted = [], set()
    for clip in keys["clips"]:
        for track in clip["tracks"]:
            kt = np.array(track["keyTimes"])
            h = 1e-3 * float(np.diff(kt).min())
            plan.append((kt, h))
            for shift in (-2 * h, -h, 0.0, h, 2 * h):
                wanted.update((kt + shift).tolist())
    at = sorted(wanted)
    where = {x: i for i, x in enumerate(at)}
    played = node_tools.three_sample(path, times=at, paths={channel})
    tracks = [t for c in played["clips"] for t in c["tracks"]]
    metric = "angle" if channel == "rotation" else "distance"
    found = []
    for (kt, h), track in zip(plan, tracks, strict=True):
        values = np.array(track["values"])
        if channel == "rotation":
            values /= np.linalg.norm(values, axis=1, keepdims=True)
            ref = values[where[kt[0]]]
            values *= np.where(values @ ref < 0, -1.0, 1.0)[:, None]

        def p(x: float, values: np.ndarray = values) -> np.ndarray:
            return values[where[x]]

        steps = [seam_gap(p(a), p(b), metric) for a, b in itertools.pairwise(kt)]
        if max(steps) <= Tolerances().of(channel)[1]:
            continue  # a channel that does not move (float noise)
        before = [(4 * p(k - h) - p(k - 2 * h) - 3 * p(k)) / -(2 * h) for k in kt[1:]]  # 1..n
        after = [(4 * p(k + h) - p(k + 2 * h) - 3 * p(k)) / (2 * h) for k in kt[:-1]]  # 0..n-1
        chords = [np.linalg.norm(p(b) - p(a)) / (b - a) for a, b in itertools.pairwise(kt)]
        across = [np.linalg.norm(before[i] - after[i]) for i in range(kt.size - 1)]
        at_keys = [np.linalg.norm(after[i] - before[i - 1]) for i in range(1, kt.size - 1)]
        ratios = [
            min(np.linalg.norm(before[i - 1]), np.linalg.norm(after[i]))
            / ((chords[i - 1] + chords[i]) / 2)
            for i in range(1, kt.size - 1)
        ]
        seam_chord = seam_gap(p(kt[-1]), p(kt[0]), metric) / float(kt[1] - kt[0])
        found.append(
            {
                "jump": seam_gap(p(kt[-1]), p(kt[0]), metric),
                "step": max(steps),
                "wrap": float(np.linalg.norm(after[0] - before[-1])),
                "across": float(max(across) + max(at_keys)),
                "ratio": float(
                    min(np.linalg.norm(before[-1]), np.linalg.norm(after[0]))
                    / ((chords[-1] + max(seam_chord, chords[0])) / 2)
                ),
                "interior": float(min(ratios)),
                "speed": float(max(np.linalg.norm(v) for v in before + after)),
            }
        )
    return found


def _assert_wraps_on(wraps: list[dict[str, float]]) -> None:
    assert wraps
    for w in wraps:
        assert w["jump"] <= w["step"], w
        assert w["wrap"] <= w["across"] + 1e-5 * w["speed"], w
        assert w["ratio"] >= min(w["interior"], 0.5), w  # no dead stop at the wrap


@needs_node
def test_smoothed_cesium_man_plays_on_across_the_wrap(tmp_path: Path) -> None:
    """Its hips' translation, smoothed: with zero ends (``--loop off``, and ``auto`` before
    implied closing keys were known) the motion stops dead before every wrap."""
    out, off = tmp_path / "walk.glb", tmp_path / "walk_off.glb"
    proc = retime("smooth", CESIUM_MAN, "-o", out, "--include-baked")
    assert proc.returncode == 0, proc.stderr
    _assert_wraps_on(_wraps(out, "translation"))
    assert (
        retime("smooth", CESIUM_MAN, "-o", off, "--include-baked", "--loop", "off").returncode == 0
    )
    assert all(w["ratio"] < 0.01 for w in _wraps(off, "translation"))


@needs_node
def test_reduced_cesium_man_wraps_as_smoothly_as_the_input(tmp_path: Path) -> None:
    """Fitted open (each end's slope its own, following the motion into and out of the
    wrap), every rotation of the reduced walk changes its velocity across the wrap by no
    more than the input's LINEAR keys do (within 1 %), and jumps there as the input does, within the
    tolerance at either end; the clip keeps its span. (One slope for both ends, as a loop
    that closes gets, made it worse: many tracks fell back to LINEAR keys.)"""
    out = tmp_path / "walk.glb"
    proc = retime("reduce", CESIUM_MAN, "-o", out)
    assert proc.returncode == 0, proc.stderr
    _, after = read(out)
    assert {float(t.times[-1]) for t in after.tracks if t.keys > 1} == {2.0}
    before, reduced = _wraps(CESIUM_MAN, "rotation"), _wraps(out, "rotation")
    assert len(before) == len(reduced) >= 10
    angle = np.radians(Tolerances().angle_tolerance)
    for old, new in zip(before, reduced, strict=True):
        assert new["wrap"] <= old["wrap"] * 1.01, (old, new)  # within 1 %
        assert abs(new["jump"] - old["jump"]) <= 2 * angle, (old, new)


def test_evened_cesium_man_keeps_its_span_and_the_seams_tangents(tmp_path: Path) -> None:
    out = tmp_path / "walk.glb"
    proc = retime("even", CESIUM_MAN, "-o", out, "--json")
    assert proc.returncode == 0, proc.stderr
    _, before = read(CESIUM_MAN)
    _, after = read(out)
    lead = next(
        t for t in after.tracks if t.path == "translation" and t.interpolation == "CUBICSPLINE"
    )
    src = next(t for t in before.tracks if (t.target, t.path) == (lead.target, lead.path))
    assert lead.times[0] == src.times[0] and lead.times[-1] == src.times[-1]
    assert not np.array_equal(lead.times, src.times)
    dt = float(src.times[-1] - src.times[-2])
    in_s, out_s = hermite_slopes(
        lead.times, lead.values, continuity="velocity", cyclic=True, closing=dt
    )
    np.testing.assert_allclose(lead.out_slopes[0], out_s[0], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lead.in_slopes[-1], in_s[-1], rtol=1e-5, atol=1e-6)


def test_inspect_and_the_report_use_the_seams_rule_on_a_loop(tmp_path: Path) -> None:
    """The tangent column compares the authored tangents with the rule's as ``smooth``
    writes it on a loop: across the seam, not ``--ends``; the report's rule curves too."""
    from test_loops import _made_loop

    from retime.measures.tangents import compare_tangents
    from retime.report.model import report_file

    loop = _made_loop(tmp_path / "loop.gltf")  # keys at uneven times that close
    src = tmp_path / "cycle.gltf"  # with authored cubic tangents, speed continuous
    proc = retime("smooth", loop, "-o", src, "--continuity", "velocity")
    assert proc.returncode == 0, proc.stderr
    _, asset = read(src)
    (track,) = [t for t in asset.tracks if t.path == "translation"]
    cyclic = compare_tangents(track, SmoothOptions(), cyclic=True)
    zero = compare_tangents(track, SmoothOptions())
    assert cyclic != zero
    for mode, want in (("auto", cyclic), ("off", zero)):
        found = json.loads(retime("inspect", src, "--json", "--loop", mode).stdout)["files"][0]
        (row,) = [i for i, t in enumerate(found["tracks"]) if t["path"] == "translation"]
        assert found["tangents"][row] == json.loads(json.dumps(want)), mode
    report = report_file(src)
    (motion,) = [t for t in report.tracks if t.track.path == "translation"]
    _, out_s = hermite_slopes(track.times, track.values, cyclic=True)
    _, v = motion.curve("frame-aware").curve.at(np.array([track.times[0]]))
    np.testing.assert_allclose(v[0], out_s[0], rtol=1e-6, atol=1e-9)


def test_open_clips_are_written_as_before(tmp_path: Path) -> None:
    """A baked clip that does not close nor flow on into its start: ``auto`` writes what
    ``off`` writes, byte for byte, for every operation."""
    doc = gltf_factory.load_base()
    doc["animations"][0] = {"name": "move", "samplers": [], "channels": []}
    times = (1 + np.arange(24)) / 24
    path = np.stack([np.linspace(0, 1, 24), np.sin(np.linspace(0, 3, 24)), 0 * times], 1)
    gltf_factory.add_channels(
        doc, [dict(node="Mover", path="translation", times=times, values=path)]
    )
    src = gltf_factory.write(doc, tmp_path / "move.gltf")
    for op, extra in (("smooth", ["--include-baked"]), ("reduce", []), ("even", [])):
        auto, off = tmp_path / f"{op}_auto.gltf", tmp_path / f"{op}_off.gltf"
        assert retime(op, src, "-o", auto, *extra).returncode == 0
        assert retime(op, src, "-o", off, "--loop", "off", *extra).returncode == 0
        assert auto.read_bytes() == off.read_bytes(), op


def test_the_worked_implied_loop_of_the_method_page() -> None:
    """docs/method.md, "A loop whose closing key is implied"."""
    times = np.array([0, 10, 15, 40, 45], float)
    points = np.array([[0, 0], [1, 0], [2, 1], [1, 2], [0, 1]], float)
    in_s, out_s = hermite_slopes(times, points, cyclic=True, closing=5.0)
    np.testing.assert_allclose(in_s[0], [0.082843, -0.117157], atol=1e-6)
    np.testing.assert_allclose(out_s[0], [0.041421, -0.058579], atol=1e-6)
    np.testing.assert_allclose(in_s[-1], [-0.091357, -0.2], atol=1e-6)
    np.testing.assert_allclose(out_s[-1], [-0.091357, -0.2], atol=1e-6)
    np.testing.assert_allclose(out_s[2], [0.015279, 0.04], atol=1e-6)
