"""Loops: clips whose last keys flow into their first, as a player repeats them.

* the cyclic tangent is the rule's at the seam of the clip played twice (eq. 4-7 with the
  indices taken cyclically), for every rule and continuity;
* detection: a clip is a loop when every moving channel closes within its tolerance
  (``q`` and ``-q`` one rotation) and all span the same time;
* ``smooth`` on a loop, played two periods back to back by three.js (Fox's Walk, Run and
  Survey, a made loop): the seam neither stops the motion nor jumps more than an interior
  key does; ``--loop off``, and ``auto`` on a clip that does not close, write today's bytes;
* ``inspect`` marks a loop's tracks.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BLENDER_FIXTURES, MODELS
from support import gltf_factory, node_tools
from support.cli import retime

from retime.hermite import CONTINUITY, RULES, hermite_slopes, tangents
from retime.hermite.loops import seam_gap
from retime.measures.loops import clip_loops, looping
from retime.options import Tolerances
from retime.track import Track

FOX = MODELS / "Fox" / "glTF-Binary" / "Fox.glb"

needs_node = pytest.mark.skipif(
    not node_tools.node_available(), reason="node is not installed (needed for three.js)"
)


def _loop_keys(n: int = 9, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A closed path at uneven intervals: ``n + 1`` keys, the last equal to the first."""
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 2.0, n))])
    angle = 2 * np.pi * (times - times[0]) / (times[-1] - times[0])
    radius = 1 + 0.3 * rng.uniform(size=n + 1)
    radius[-1] = radius[0]
    values = np.stack([radius * np.cos(angle), radius * np.sin(angle), 0.2 * np.sin(2 * angle)], 1)
    values[-1] = values[0]
    return times, values


def _two_periods(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The keys of a loop played twice, back to back: the seam is key ``n``, interior."""
    period = times[-1] - times[0]
    return np.concatenate([times, times[1:] + period]), np.concatenate([values, values[1:]])


@pytest.mark.parametrize("rule", sorted(RULES))
@pytest.mark.parametrize("continuity", sorted(CONTINUITY))
def test_cyclic_ends_are_the_rule_at_the_seam_of_two_periods(rule: str, continuity: str) -> None:
    times, values = _loop_keys()
    n = times.size - 1
    t2, v2 = _two_periods(times, values)
    seam = tangents(t2, v2, rule=rule)[n]
    cyclic = tangents(times, values, rule=rule, cyclic=True)
    np.testing.assert_allclose(cyclic[0], seam, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cyclic[-1], seam, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(cyclic[1:-1], tangents(times, values, rule=rule)[1:-1])
    in2, out2 = hermite_slopes(t2, v2, rule=rule, continuity=continuity)
    in_s, out_s = hermite_slopes(times, values, rule=rule, continuity=continuity, cyclic=True)
    for end in (0, -1):  # both ends are the seam
        np.testing.assert_allclose(in_s[end], in2[n], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out_s[end], out2[n], rtol=1e-12, atol=1e-12)
    open_in, open_out = hermite_slopes(times, values, rule=rule, continuity=continuity)
    np.testing.assert_array_equal(in_s[1:-1], open_in[1:-1])
    np.testing.assert_array_equal(out_s[1:-1], open_out[1:-1])


def test_cyclic_slopes_of_many_tracks_and_float32_are_each_tracks() -> None:
    times, values = _loop_keys()
    stack_t = np.stack([times, times * 2])
    stack_v = np.stack([values, values[:, ::-1]])
    in_s, out_s = hermite_slopes(stack_t, stack_v, cyclic=True, dtype="float32")
    for row in range(2):
        one_in, one_out = hermite_slopes(stack_t[row], stack_v[row], cyclic=True)
        np.testing.assert_array_equal(in_s[row], one_in.astype(np.float32))
        np.testing.assert_array_equal(out_s[row], one_out.astype(np.float32))


def test_seam_gap_of_quaternions_ignores_the_sign() -> None:
    q = np.array([0.1, 0.7, 0.1, 0.7])
    q /= np.linalg.norm(q)
    assert seam_gap(q, -q, "angle") == pytest.approx(0.0, abs=1e-7)
    turned = np.array([np.sin(0.005), 0, 0, np.cos(0.005)])  # 0.01 rad about x
    assert seam_gap(np.array([0, 0, 0, 1.0]), -turned, "angle") == pytest.approx(0.01)
    assert seam_gap(np.zeros(3), np.array([3.0, 4.0, 0.0]), "distance") == 5.0


def _track(path: str, times, values, clip: int = 0, node: int = 0) -> Track:
    return Track(
        target=f"n{node}",
        path=path,
        times=np.asarray(times, float),
        values=np.asarray(values, float),
        owner=(clip, node),
    )


def test_a_clip_loops_when_every_moving_channel_closes_over_one_span() -> None:
    tol = Tolerances()  # 0.1 mm, 0.05°
    ring = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]]
    q0 = np.array([0, 0, np.sin(0.3), np.cos(0.3)])
    spin = [q0, [0, 0, 1, 0], [0, 0, np.sin(2), np.cos(2)], -q0]  # back to q0, as -q0
    clip = [_track("translation", [0, 1, 2, 3], ring), _track("rotation", [0, 1, 2, 3], spin)]
    held = _track("scale", [5.0], [[1, 1, 1]], node=1)  # one key: closes whatever it spans
    assert clip_loops([*clip, held], tol) == {0: True}
    off = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [2e-4, 0, 0]]  # 0.2 mm short of closing
    assert clip_loops([_track("translation", [0, 1, 2, 3], off)], tol) == {0: False}
    assert clip_loops([_track("translation", [0, 1, 2, 3], off)], tol, 0.01) == {0: True}  # cm
    later = _track("translation", [0, 1, 2, 4], ring, node=2)  # a longer span
    assert clip_loops([*clip, later], tol) == {0: False}
    other = _track("translation", [0, 1, 2, 4], ring, clip=1)  # its own clip
    assert clip_loops([*clip, other], tol) == {0: True, 1: True}
    unread = Track(
        "n3", "rotation", np.arange(4.0), np.zeros((0, 4)), unsupported="kept", owner=(0, 3)
    )
    assert clip_loops([*clip, unread], tol) == {0: False}  # not known to close
    assert looping([*clip, other], "off", tol) == [False] * 3
    assert looping([_track("translation", [0, 1, 2, 3], off)], "on", tol) == [True]


def _made_loop(path: Path, *, close: bool = True) -> Path:
    """A glTF file of one clip: the made loop's translation, and a rotation turning once."""
    doc = gltf_factory.load_base()
    doc["animations"][0] = {"name": "loop", "samplers": [], "channels": []}
    times, values = _loop_keys(12)
    if not close:
        values = values.copy()
        values[-1] += 0.01
    spin = np.linspace(0, np.pi, times.size)  # half angles: q(t_n) = -q(t_0)
    rotation = np.stack([0 * spin, 0 * spin, np.sin(spin), np.cos(spin)], 1)
    gltf_factory.add_channels(
        doc,
        [
            dict(node="Mover", path="translation", times=times / 4, values=values),
            dict(node="Mover", path="rotation", times=times / 4, values=rotation),
        ],
    )
    return gltf_factory.write(doc, path)


def _seams(
    path: Path, channel: str = "translation", *, cubic: bool = False
) -> list[dict[str, float]]:
    """Per ``channel`` track of ``path``, as three.js plays its clip twice back to back: the
    seam's and the interior keys' velocity jumps and speed ratios, and the gap there
    (distance, or for rotations the angle, ``q`` and ``-q`` one rotation: a quaternion loop
    ending at ``-q_0`` is compared with its first period's values negated). ``cubic``: only
    CUBICSPLINE tracks (a LINEAR track is C⁰ only, at the seam as at every key).

    Velocities on each side of a key are one-sided differences over ``h`` (a thousandth of
    the shortest interval) and ``2h``; playing on past the last key is playing from the
    first, so the seam's velocity before is the last key's and after it the first key's. A
    key's speed ratio is its speed over the mean chord speed of its two segments: 0 is a
    dead stop.
    """
    keys = node_tools.three_sample(path, times="keys", paths={channel})
    plan = []
    wanted: set[float] = set()
    for clip in keys["clips"]:
        for track in clip["tracks"]:
            kt = np.array(track["keyTimes"])
            if kt.size < 3 or (cubic and track["interpolation"] != "CUBICSPLINE"):
                continue  # no interior key to compare the seam with, or not asked for
            h = 1e-3 * float(np.diff(kt).min())
            plan.append((kt, h))
            for shift in (-2 * h, -h, 0.0, h, 2 * h):
                wanted.update((kt + shift).tolist())
    at = sorted(wanted)
    where = {x: i for i, x in enumerate(at)}
    played = node_tools.three_sample(path, times=at, paths={channel})
    tracks = [
        t
        for c in played["clips"]
        for t in c["tracks"]
        if len(t["keyTimes"]) >= 3 and not (cubic and t["interpolation"] != "CUBICSPLINE")
    ]
    found = []
    for (kt, h), track in zip(plan, tracks, strict=True):
        values = np.array(track["values"])
        if channel == "rotation":
            values /= np.linalg.norm(values, axis=1, keepdims=True)
            if values[where[kt[0]]] @ values[where[kt[-1]]] < 0:  # the seam flips the sign
                late = np.array(at) > (kt[0] + kt[-1]) / 2
                values[late] *= -1

        def p(x: float, values: np.ndarray = values) -> np.ndarray:
            return values[where[x]]

        # one-sided differences over h and 2h, extrapolated (Richardson): exact for a cubic
        # up to its third derivative, so the curvature of a segment is not read as a jump
        before = [(4 * p(k - h) - p(k - 2 * h) - 3 * p(k)) / -(2 * h) for k in kt[1:]]  # keys 1..n
        after = [(4 * p(k + h) - p(k + 2 * h) - 3 * p(k)) / (2 * h) for k in kt[:-1]]  # 0..n-1
        chords = [np.linalg.norm(p(b) - p(a)) / (b - a) for a, b in itertools.pairwise(kt)]
        # key i (1..n-1): entered by before[i-1], left by after[i]; the seam: before[-1], after[0]
        jumps = [np.linalg.norm(after[i] - before[i - 1]) for i in range(1, kt.size - 1)]

        def ratio(v_in: np.ndarray, v_out: np.ndarray, c_in: float, c_out: float) -> float:
            speed = (np.linalg.norm(v_in) + np.linalg.norm(v_out)) / 2
            return float(speed / ((c_in + c_out) / 2))

        ratios = [
            ratio(before[i - 1], after[i], chords[i - 1], chords[i]) for i in range(1, kt.size - 1)
        ]
        found.append(
            {
                "seam_jump": float(np.linalg.norm(after[0] - before[-1])),
                "interior_jump": float(max(jumps)),
                "seam_ratio": ratio(before[-1], after[0], chords[-1], chords[0]),
                "interior_ratio": float(min(ratios)),
                "speed": float(max(np.linalg.norm(v) for v in before + after)),
                "gap": seam_gap(
                    p(kt[0]), p(kt[-1]), "angle" if channel == "rotation" else "distance"
                ),
            }
        )
    return found


def _assert_seamless(
    seams: list[dict[str, float]], gap: float = Tolerances().tolerance, *, stops: bool = False
) -> None:
    """No velocity jump at the seam beyond the interior keys', no gap beyond ``gap``, and,
    unless the motion itself ``stops`` there (a reduced fit follows it, and a swing that
    turns at the seam does), no slower than at any interior key."""
    for s in seams:
        # float32 keys and slopes: a speed-continuous key still jumps by about 1e-6 of the speed
        assert s["seam_jump"] <= s["interior_jump"] + 1e-5 * s["speed"], s
        if not stops:
            assert s["seam_ratio"] >= min(s["interior_ratio"], 0.5), s  # no dead stop
        assert s["gap"] <= gap, s


@needs_node
@pytest.mark.parametrize("ends", ["zero", "one-sided"])
def test_smoothed_fox_plays_on_across_the_seam(tmp_path: Path, ends: str) -> None:
    out = tmp_path / "fox.glb"
    proc = retime("smooth", FOX, "-o", out, "--ends", ends, "--include-baked")
    assert proc.returncode == 0, proc.stderr
    seams = _seams(out)
    assert len(seams) == 3  # Survey, Walk, Run: the hips' translation
    _assert_seamless(seams)


@needs_node
def test_smoothed_made_loop_plays_on_across_the_seam(tmp_path: Path) -> None:
    src = _made_loop(tmp_path / "loop.gltf")
    for continuity in ("shape", "velocity"):
        out = tmp_path / f"loop_{continuity}.gltf"
        proc = retime("smooth", src, "-o", out, "--continuity", continuity)
        assert proc.returncode == 0, proc.stderr
        _assert_seamless(_seams(out))


@needs_node
def test_loop_off_stops_at_the_seam(tmp_path: Path) -> None:
    """What retime did before loops, and still does with ``--loop off``: zero ends stop the
    motion dead at the seam."""
    out = tmp_path / "fox.glb"
    assert retime("smooth", FOX, "-o", out, "--loop", "off", "--include-baked").returncode == 0
    assert all(s["seam_ratio"] < 0.01 for s in _seams(out))


def test_open_clips_are_smoothed_as_before(tmp_path: Path) -> None:
    """A clip that does not close: ``auto`` writes what ``off`` writes, byte for byte; so
    does a loop with ``off`` and ``--ends`` (which applies to open tracks only) alike."""
    src = _made_loop(tmp_path / "open.gltf", close=False)
    auto, off = tmp_path / "auto.gltf", tmp_path / "off.gltf"
    assert retime("smooth", src, "-o", auto).returncode == 0
    assert retime("smooth", src, "-o", off, "--loop", "off").returncode == 0
    assert auto.read_bytes() == off.read_bytes()
    loop = _made_loop(tmp_path / "loop.gltf")
    outs = []
    for ends in ("zero", "one-sided"):
        outs.append(tmp_path / f"loop_{ends}.gltf")
        assert retime("smooth", loop, "-o", outs[-1], "--ends", ends).returncode == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()
    forced = tmp_path / "forced.gltf"
    assert retime("smooth", src, "-o", forced, "--loop", "on").returncode == 0
    assert forced.read_bytes() != off.read_bytes()


def test_inspect_marks_the_tracks_of_a_loop(tmp_path: Path) -> None:
    loop = _made_loop(tmp_path / "loop.gltf")
    open_ = _made_loop(tmp_path / "open.gltf", close=False)
    proc = retime("inspect", loop, open_, "--json")
    assert proc.returncode == 0, proc.stderr
    files = json.loads(proc.stdout)["files"]
    assert files[0]["loop"] == [True, True] and files[1]["loop"] == [False, False]
    table = retime("inspect", loop).stdout
    assert table.count("(loop)") == 2, table
    off = json.loads(retime("inspect", loop, "--json", "--loop", "off").stdout)
    assert off["files"][0]["loop"] == [False, False]


def _dense_loop_solve(diag, off, rhs, first, last, seam):
    """The tied normal equations solved densely: minimise ``mᵀAm - 2yᵀm`` with ``m_l = s m_f``."""
    n = diag.size
    a = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
    basis = np.eye(n)
    for f, end, s in zip(first, last, seam, strict=True):
        if s:
            basis[:, f] += s * basis[:, end]
    tied = {end for end, s in zip(last, seam, strict=True) if s}
    keep = [i for i in range(n) if i not in tied]
    b = basis[:, keep]
    return b @ np.linalg.solve(b.T @ a @ b, b.T @ rhs)


@pytest.mark.parametrize("sizes", [(6, 2, 3, 9), (2, 7), (3, 3, 12)])
def test_tied_slopes_solve_the_constrained_least_squares(sizes: tuple[int, ...]) -> None:
    """Loops of two, three and many keys beside open tracks, quaternion sign included."""
    from retime.hermite.fit.lsq import _solve_loops
    from retime.hermite.fit.model import Keys

    rng = np.random.default_rng(len(sizes))
    last = np.cumsum(sizes) - 1
    first = last - np.array(sizes) + 1
    n = int(last[-1]) + 1
    off = rng.uniform(-1, 1, n - 1)
    off[last[:-1]] = 0.0  # tracks do not couple
    diag = np.abs(np.concatenate([[0], off])) + np.abs(np.concatenate([off, [0]])) + 0.5
    rhs = rng.normal(size=(n, 3))
    seam = np.array([1.0, -1.0, 0.0, 1.0][: len(sizes)])
    keys = Keys(np.ones(n, bool), np.arange(n), np.arange(n), first, last)
    got = _solve_loops(diag, off, rhs, keys, seam)
    want = _dense_loop_solve(diag, off, rhs, first, last, seam)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    for f, end, s in zip(first, last, seam, strict=True):
        if s:
            np.testing.assert_array_equal(got[end], s * got[f])


def _baked_loop(path: Path, *, frames: int = 60, fps: float = 30.0) -> Path:
    """A loop baked at every frame: a wobbling ring and a spin of one turn (``q_n = -q_0``)."""
    doc = gltf_factory.load_base()
    doc["animations"][0] = {"name": "baked loop", "samplers": [], "channels": []}
    phase = np.linspace(0, 2 * np.pi, frames + 1)
    times = np.arange(frames + 1) / fps
    ring = np.stack(
        [np.cos(phase) * (1 + 0.2 * np.sin(3 * phase)), np.sin(phase), 0.1 * np.cos(2 * phase)], 1
    )
    ring[-1] = ring[0]
    half = (phase + 0.3 * np.sin(phase)) / 2
    spin = np.stack([0 * half, np.sin(half), 0 * half, np.cos(half)], 1)
    gltf_factory.add_channels(
        doc,
        [
            dict(node="Mover", path="translation", times=times, values=ring),
            dict(node="Mover", path="rotation", times=times, values=spin),
        ],
    )
    return gltf_factory.write(doc, path)


#: A tolerance that thins the made loop out (1 mm, 0.1°): at 0.1 mm its ring keeps every key.
LOOSE = ("--tolerance", "0.001", "--angle-tolerance", "0.1")


def test_reduced_loop_keeps_one_value_and_one_slope_at_the_seam(tmp_path: Path) -> None:
    from retime.formats import read

    src = _baked_loop(tmp_path / "baked.gltf")
    out = tmp_path / "reduced.gltf"
    proc = retime("reduce", src, "-o", out, "--tangents", "fit", "--json", *LOOSE)
    assert proc.returncode == 0, proc.stderr
    changed = json.loads(proc.stdout)["files"][0]["changed"]
    assert {t["path"] for t in changed} == {"translation", "rotation"}
    _, asset = read(out)
    for track in asset.tracks:
        assert track.interpolation == "CUBICSPLINE" and track.keys < 30, track
        sign = -1.0 if track.path == "rotation" else 1.0  # the spin ends at -q_0
        np.testing.assert_array_equal(track.values[-1], sign * track.values[0])
        np.testing.assert_array_equal(track.in_slopes[-1], sign * track.out_slopes[0])
    off = tmp_path / "off.gltf"
    assert retime("reduce", src, "-o", off, "--loop", "off", *LOOSE).returncode == 0
    _, open_asset = read(off)
    assert any(
        not np.array_equal(t.in_slopes[-1], t.out_slopes[0] * (-1 if t.path == "rotation" else 1))
        for t in open_asset.tracks
    )


@needs_node
def test_reduced_loops_play_on_across_the_seam(tmp_path: Path) -> None:
    """Within the tolerance of the original at every sample (the reduce suite's guarantee),
    and across the seam as continuous as across any kept key, translation and rotation."""
    src = _baked_loop(tmp_path / "baked.gltf")
    for kind in ("fit", "frame-aware"):
        out = tmp_path / f"reduced_{kind}.gltf"
        assert retime("reduce", src, "-o", out, "--tangents", kind, *LOOSE).returncode == 0
        _assert_seamless(_seams(out), 1e-3)
        if kind == "fit":  # a rule's tangents across a sign flip: the open ends
            _assert_seamless(_seams(out, "rotation"), np.radians(0.1), stops=True)
    fox = tmp_path / "fox.glb"
    assert retime("reduce", FOX, "-o", fox).returncode == 0
    seams = _seams(fox, "rotation", cubic=True)
    assert len(seams) >= 3
    _assert_seamless(seams, np.radians(Tolerances().angle_tolerance), stops=True)


def test_the_worked_loop_of_the_method_page() -> None:
    """docs/method.md, "A loop at frames 0, 10, 15, 40, 45, 60"."""
    points = np.array([[0, 0], [1, 0], [2, 1], [1, 2], [0, 1], [0, 0]], float)
    times = np.array([0, 10, 15, 40, 45, 60], float)
    seam = np.array([0.550510, -0.449490])
    T = tangents(times, points, cyclic=True)
    np.testing.assert_allclose(T[0], seam, atol=1e-6)
    np.testing.assert_allclose(T[-1], seam, atol=1e-6)
    np.testing.assert_allclose(T[2], [0.381966, 1], atol=1e-6)
    in_s, out_s = hermite_slopes(times, points, cyclic=True)
    np.testing.assert_allclose(in_s[-1], [0.036701, -0.029966], atol=1e-6)
    np.testing.assert_allclose(out_s[0], [0.055051, -0.044949], atol=1e-6)
    in_v, out_v = hermite_slopes(times, points, cyclic=True, continuity="velocity")
    np.testing.assert_allclose(in_v[0], [0.044041, -0.035959], atol=1e-6)
    np.testing.assert_allclose(out_v[-1], [0.044041, -0.035959], atol=1e-6)


USD_LOOP = """#usda 1.0
(
    startTimeCode = 0
    endTimeCode = 60
    framesPerSecond = 24
    metersPerUnit = 1
)

def Xform "Walker"
{
    double3 xformOp:translate.timeSamples = {
        0: (0, 0, 0), 10: (1, 0, 0), 15: (2, 1, 0), 40: (1, 2, 0), 45: (0, 1, 0), 60: (0, 0, 0),
    }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""


def _usd_loop(path: Path) -> Path:
    """The method page's worked loop as a USD stage: one translate op, keys at 0..60."""
    path.write_text(USD_LOOP, encoding="utf-8")
    return path


def test_usd_spline_of_a_loop_loops_and_plays_on_across_the_seam(tmp_path: Path) -> None:
    """pxr plays the written splines past their last knot (loop extrapolation): two periods
    back to back, the seam's slope jump no larger than at the interior knots."""
    from pxr import Usd

    out = tmp_path / "loop.usda"
    proc = retime("smooth", _usd_loop(tmp_path / "in.usda"), "-o", out, "--usd-output", "spline")
    assert proc.returncode == 0, proc.stderr
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/Walker")
    h = 1e-3
    for axis in "XY":
        attr = prim.GetAttribute(f"xformOp:translate{axis}")
        spline = attr.GetSpline()
        assert spline.GetPostExtrapolation().IsLooping()
        assert spline.GetPreExtrapolation().IsLooping()

        def jump(t: float, attr=attr) -> float:
            before = (attr.Get(t) - attr.Get(t - h)) / h
            after = (attr.Get(t + h) - attr.Get(t)) / h
            return abs(after - before)

        for t in (1.0, 12.0, 33.0, 50.0):  # the second period repeats the first
            assert attr.Get(60.0 + t) == pytest.approx(attr.Get(t), abs=1e-9)
        interior = max(jump(t) for t in (10.0, 15.0, 40.0, 45.0))
        assert jump(60.0) <= interior + 1e-6
        assert abs(attr.Get(60.0 + h) - attr.Get(60.0 - h)) < 1e-3  # no step at the seam
        assert abs((attr.Get(60.0 + h) - attr.Get(60.0)) / h) > 0.01  # and no stop


def test_usd_samples_of_a_loop_follow_the_seam_tangent(tmp_path: Path) -> None:
    from pxr import Usd

    out = tmp_path / "baked.usda"
    assert retime("smooth", _usd_loop(tmp_path / "in.usda"), "-o", out).returncode == 0
    stage = Usd.Stage.Open(str(out))
    attr = stage.GetPrimAtPath("/Walker").GetAttribute("xformOp:translate")
    frames = np.array(attr.GetTimeSamples())
    baked = np.array([attr.Get(f) for f in frames])
    times = np.array([0, 10, 15, 40, 45, 60], float)
    points = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [1, 2, 0], [0, 1, 0], [0, 0, 0]], float)
    in_s, out_s = hermite_slopes(times, points, cyclic=True)
    from retime.hermite import evaluate

    want, _ = evaluate(times, points, in_s, out_s, frames)
    np.testing.assert_allclose(baked, want, atol=1e-9)
    assert np.linalg.norm(baked[1] - baked[0]) > 0.03  # the seam moves on: no ease in


def test_usd_loop_extrapolation_is_read_and_kept(tmp_path: Path) -> None:
    """A spline that repeats (``ExtrapLoopRepeat``, moving on by its offset every period, so
    its ends do not close) is a loop's: smoothed with the seam tangent, written looping in
    the same mode; today's reader left such splines alone."""
    from pxr import Sdf, Ts, Usd

    src = tmp_path / "walk.usda"
    stage = Usd.Stage.CreateNew(str(src))
    prim = stage.DefinePrim("/Walker", "Xform")
    attr = prim.CreateAttribute("xformOp:translateX", Sdf.ValueTypeNames.Double)
    prim.CreateAttribute("xformOpOrder", Sdf.ValueTypeNames.TokenArray).Set(["xformOp:translateX"])
    spline = Ts.Spline("double")
    spline.SetCurveType(Ts.CurveTypeHermite)
    for t, v in ((0, 0.0), (10, 1.0), (15, 1.5), (40, 2.0), (45, 2.8), (60, 3.0)):
        knot = Ts.Knot("double", nextInterp=Ts.InterpLinear)
        knot.SetTime(t)
        knot.SetValue(v)
        spline.SetKnot(knot)
    spline.SetPostExtrapolation(Ts.Extrapolation(Ts.ExtrapLoopRepeat))
    attr.SetSpline(spline)
    stage.Save()
    out = tmp_path / "smooth.usda"
    proc = retime("smooth", src, "-o", out, "--usd-output", "spline", "--json")
    assert proc.returncode == 0, proc.stderr
    assert len(json.loads(proc.stdout)["files"][0]["changed"]) == 1
    written = Usd.Stage.Open(str(out))
    played = written.GetPrimAtPath("/Walker").GetAttribute("xformOp:translateX")
    result = played.GetSpline()
    assert result.GetPostExtrapolation().mode == Ts.ExtrapLoopRepeat
    knots = list(result.GetKnots().values())
    times = np.array([0, 10, 15, 40, 45, 60], float)
    values = np.array([[0.0], [1.0], [1.5], [2.0], [2.8], [3.0]])
    in_s, out_s = hermite_slopes(times, values, cyclic=True)
    assert knots[0].GetPostTanSlope() == pytest.approx(out_s[0, 0])
    assert knots[-1].GetPreTanSlope() == pytest.approx(in_s[-1, 0])
    assert played.Get(70.0) == pytest.approx(played.Get(10.0) + 3.0)  # it walks on
    inspected = json.loads(retime("inspect", src, "--json").stdout)
    assert inspected["files"][0]["loop"] == [True]
    # --loop off: open ends, and the file's repeat kept
    off = tmp_path / "off.usda"
    assert (
        retime("smooth", src, "-o", off, "--usd-output", "spline", "--loop", "off").returncode == 0
    )
    kept_stage = Usd.Stage.Open(str(off))
    kept = kept_stage.GetPrimAtPath("/Walker").GetAttribute("xformOp:translateX")
    assert kept.GetSpline().GetPostExtrapolation().mode == Ts.ExtrapLoopRepeat
    first = next(iter(kept.GetSpline().GetKnots().values()))
    assert first.GetPostTanSlope() == 0.0  # zero ends


WALK = BLENDER_FIXTURES / "walk_sparse.glb", BLENDER_FIXTURES / "walk_sampled.glb"
WALK_USD = BLENDER_FIXTURES / "walk.usda"


def test_blender_walk_cycle_is_a_loop_in_every_export() -> None:
    """fixtures/blender/make_walk.py: keys that close, F-curves with a Cycles modifier."""
    proc = retime("inspect", *WALK, "--json")
    assert proc.returncode == 0, proc.stderr
    for doc in json.loads(proc.stdout)["files"]:
        assert doc["loop"] and all(doc["loop"]), doc["input"]
    # USD: the joints' rotations are read, and close with the rig's translation
    (usd,) = json.loads(retime("inspect", WALK_USD, "--json").stdout)["files"]
    assert usd["loop"] and all(usd["loop"])
    (usd,) = json.loads(retime("inspect", WALK_USD, "--json", "--loop", "off").stdout)["files"]
    assert not any(usd["loop"])


@needs_node
def test_blender_walk_cycle_smoothed_and_reduced_plays_on_across_the_seam(tmp_path: Path) -> None:
    """Blender's sparse export already plays on (a Cycles modifier makes Blender's
    automatic handles cyclic); smoothed by retime it still does, where with ``--loop off``
    the zero ends stop it at the seam. Reduced from the sampled export, its translation
    and every bone's rotation are C¹ across the seam."""
    sparse, sampled = WALK
    _assert_seamless(_seams(sparse))
    stopped = tmp_path / "walk_open.glb"
    assert retime("smooth", sparse, "-o", stopped, "--loop", "off").returncode == 0
    assert all(s["seam_ratio"] < 0.01 for s in _seams(stopped))
    smoothed = tmp_path / "walk_smooth.glb"
    assert retime("smooth", sparse, "-o", smoothed).returncode == 0
    _assert_seamless(_seams(smoothed))
    reduced = tmp_path / "walk_reduced.glb"
    assert retime("reduce", sampled, "-o", reduced).returncode == 0
    _assert_seamless(_seams(reduced, cubic=True))
    rotations = _seams(reduced, "rotation", cubic=True)
    assert len(rotations) >= 4
    _assert_seamless(rotations, np.radians(Tolerances().angle_tolerance), stops=True)


def test_blender_walk_cycle_usd_splines_loop(tmp_path: Path) -> None:
    """Blender's USD export, reduced as a loop (found by ``--loop auto``: the joints'
    rotations close with the rig's translation): the rig's translate splines loop (pxr plays
    them on past frame 25), one value and one slope at the seam."""
    from pxr import Usd

    out = tmp_path / "walk.usda"
    proc = retime("reduce", WALK_USD, "-o", out, "--json", "--usd-output", "spline")
    assert proc.returncode == 0, proc.stderr
    stage = Usd.Stage.Open(str(out))
    attrs = [a for a in stage.GetPrimAtPath("/root/Walker").GetAttributes() if a.HasSpline()]
    assert attrs
    for attr in attrs:
        spline = attr.GetSpline()
        assert spline.GetPostExtrapolation().IsLooping(), attr.GetName()
        knots = list(spline.GetKnots().values())
        assert knots[0].GetValue() == knots[-1].GetValue()
        assert knots[0].GetPostTanSlope() == pytest.approx(knots[-1].GetPreTanSlope(), abs=1e-12)
        for frame in (3.0, 9.5, 20.0):
            assert attr.Get(frame + 24) == pytest.approx(attr.Get(frame), abs=1e-9)
