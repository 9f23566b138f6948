"""Whether a track is baked: keys one frame apart, an exporter's key at every frame.

Two operations ask: ``reduce`` gives a baked track its whole tolerance (most intervals one
frame: :data:`BAKED_SHARE`, a clip may have a gap or two), and ``smooth`` leaves a track
keyed at *every* frame alone (every interval one frame: a share of 1), since every key is a
sample of a curve no tangent rule can recover. Both use :func:`evenly_keyed`.

An interval is one frame when it equals the median interval to :data:`BAKED_SPREAD`, or when
both its keys sit on the best-fitting frame grid ``a + b n`` within :data:`BAKED_SNAP` of a
frame, one frame apart (:func:`on_frame_grid`), which survives key times rounded to float32
far from zero. Pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .._lazy import module
from ..track import Track

np = module("numpy")

#: A track is baked when it has at least this many keys, and at least this share of its key
#: intervals is one frame of one rate: either one and the same to 0.1 % (:data:`BAKED_SPREAD`),
#: or both ends on the grid ``t0 + n / rate`` of the best-fitting rate to within
#: :data:`BAKED_SNAP` of a frame, one frame apart.
BAKED_MIN_KEYS = 8
BAKED_SHARE = 0.8
BAKED_SPREAD = 1e-3

#: How far (a share of a frame) a key may be off the grid of its track's rate and still be a
#: frame of it. Key times stored as float32 sit up to half a float32 step off their grid: at
#: 37.5 Hz from 1024 s that is 2^-14 s, 0.23 % of a frame, and two such neighbours make
#: intervals 0.46 % apart, which the 0.1 % test misses. A tenth of a frame is more than half
#: a float32 step for times up to 2^15 s (9 hours) at 37.5 Hz, 2^13 s (2.3 hours) at
#: 240 Hz, and still tells a key at every frame from keys set by hand between frames.
BAKED_SNAP = 0.1


def evenly_keyed(track: Track, share: float = BAKED_SHARE) -> bool:
    """Whether the track looks baked: at least :data:`BAKED_MIN_KEYS` keys, and at least
    ``share`` of its intervals one frame of one rate (1.0: every one, a key at every frame).
    A reduced or hand-keyed track has keys at scattered intervals.

    Either test makes a track baked: that share of intervals equal to 0.1 %, or that share
    one frame of the best-fitting grid (:func:`on_frame_grid`)."""
    if track.keys < BAKED_MIN_KEYS:
        return False
    gaps = np.diff(track.times)
    step = np.median(gaps)
    if np.mean(np.abs(gaps - step) <= step * BAKED_SPREAD) >= share:
        return True
    return bool(step > 0 and np.mean(on_frame_grid(track.times, step)) >= share)


#: The lowest rate at which keys at uniform intervals are samples of a bake, in a file
#: without a frame rate (glTF's seconds): 12 a second, animation on twos at 24 fps. Hand
#: keys spaced evenly but further apart are keys, which ``smooth`` is for.
MIN_BAKED_RATE = 12.0


def keyed_every_frame(track: Track, frame: float | None = None) -> bool:
    """Whether every key interval of ``track`` is one frame of its own rate
    (:func:`evenly_keyed` with a share of 1), and that rate is a frame rate: at most one
    ``frame`` of the file (its length in the unit of the key times), or where the file has
    no frame rate (``None``) at most ``1 / MIN_BAKED_RATE`` seconds. What ``smooth`` leaves
    alone."""
    longest = frame if frame is not None else 1.0 / MIN_BAKED_RATE
    if track.keys >= BAKED_MIN_KEYS:
        known = _every_frame_by_bounds(track.times, longest * (1.0 + BAKED_SNAP))
        if known is not None:
            return known
    if not evenly_keyed(track, 1.0):
        return False
    return float(np.median(np.diff(track.times))) <= longest * (1.0 + BAKED_SNAP)


def keyed_every_frame_all(tracks: Sequence[Track], frame: float | None = None) -> list[bool]:
    """:func:`keyed_every_frame` of every track, the same answers, in whole-file numpy
    passes: the tracks with as many keys (at least :data:`BAKED_MIN_KEYS`) are stacked and
    :func:`_every_frame_by_bounds` is taken of all their rows at once; the rows it does not
    settle, and the tracks of too few keys, go through :func:`keyed_every_frame`. One call
    a track was about 20 us of numpy overhead, a fifth of a second of a 10,000-prim stage."""
    longest = frame if frame is not None else 1.0 / MIN_BAKED_RATE
    limit = longest * (1.0 + BAKED_SNAP)
    result: list[bool | None] = [None] * len(tracks)
    by_length: dict[int, list[int]] = {}
    for i, track in enumerate(tracks):
        if track.keys >= BAKED_MIN_KEYS and track.times.ndim == 1:
            by_length.setdefault(track.keys, []).append(i)
    for members in by_length.values():
        settled = _every_frame_by_bounds_rows(np.stack([tracks[i].times for i in members]), limit)
        for i, known in zip(members, settled.tolist(), strict=True):
            result[i] = None if known < 0 else bool(known)
    return [
        known if known is not None else keyed_every_frame(track, frame)
        for track, known in zip(tracks, result, strict=True)
    ]


def _every_frame_by_bounds_rows(times: Any, limit: float) -> Any:
    """:func:`_every_frame_by_bounds` of each row of ``times`` (one track's key times a
    row): 1 (true), 0 (false) or -1 (unsettled: ``None``), by the same float64 operations
    in the same order, so the same answers."""
    gaps = np.diff(times, axis=1)
    shortest, longest = gaps.min(axis=1), gaps.max(axis=1)
    scale = np.maximum(np.abs(times[:, 0]), np.abs(times[:, -1]))
    with np.errstate(invalid="ignore"):
        valid = (shortest > 0) & np.isfinite(longest) & (scale * 1e-10 <= shortest)
        spread = (1.0 + 2 * BAKED_SNAP) / (1.0 - 2 * BAKED_SNAP) * (1.0 + _MARGIN)
        too_far = valid & (longest > spread * shortest)
        close = valid & ~too_far & (longest - shortest <= 0.5 * BAKED_SPREAD * shortest)
        below = close & (longest <= limit * (1.0 - _MARGIN))
        above = close & ~below & (shortest > limit * (1.0 + _MARGIN))
    settled = np.full(times.shape[0], -1, dtype=np.int8)
    settled[too_far | above] = 0
    settled[below] = 1
    return settled


#: Relative margins that keep :func:`_every_frame_by_bounds` clear of rounding: its answers
#: hold with every interval off by this share, far more than float64 rounding moves them.
_MARGIN = 1e-4


def _every_frame_by_bounds(times: Any, limit: float) -> bool | None:
    """:func:`keyed_every_frame` from the shortest and longest key interval alone, where
    they settle it; ``None`` where the full test must decide.

    The full test takes a median and may fit a frame grid by least squares, about 40 us a
    track (0.5 s of a 10,000-track USD stage); two reductions settle almost every track.
    Every interval equal to the median to :data:`BAKED_SPREAD` bounds ``longest / shortest``
    by ``(1 + spread) / (1 - spread)``, and both keys of every interval within
    :data:`BAKED_SNAP` of a grid frame one frame apart (:func:`on_frame_grid`) bound every
    interval to ``frame * (1 +- 2 snap)``, so ``longest / shortest <= 1.5``: beyond that
    (with a margin) neither test passes. Intervals within half the spread of the shortest
    are all within the spread of the median, which lies between the two, and the median is
    then below ``limit`` if the longest is, above it if the shortest is. Times so large
    that their rounding is not small against the intervals are left to the full test.
    """
    gaps = np.diff(times)
    shortest, longest = float(gaps.min()), float(gaps.max())
    scale = max(abs(float(times[0])), abs(float(times[-1])))
    if not (shortest > 0 and math.isfinite(longest) and scale * 1e-10 <= shortest):
        return None
    if longest > (1.0 + 2 * BAKED_SNAP) / (1.0 - 2 * BAKED_SNAP) * (1.0 + _MARGIN) * shortest:
        return False
    if longest - shortest <= 0.5 * BAKED_SPREAD * shortest:
        if longest <= limit * (1.0 - _MARGIN):
            return True
        if shortest > limit * (1.0 + _MARGIN):
            return False
    return None


def on_frame_grid(times: Any, step: float) -> Any:
    """Per interval, whether both its keys are on the best-fitting frame grid, one frame apart.

    Keys are snapped to frames of the mean of the intervals within two snaps of ``step`` (the
    median interval), counted from the first key;
    the grid ``a + b n`` is then fitted by least squares to the keys within
    :data:`BAKED_SNAP` of a frame, so that the rate comes from the whole track and not from one
    rounded interval, and the keys are snapped again to it, until no more keys join. A key is
    on the grid when it is within :data:`BAKED_SNAP` of a frame of it.
    """
    t = np.asarray(times, dtype=np.float64)
    gaps = np.diff(t)
    # The mean of the intervals near the median: rounding errors cancel in it, and not in
    # the median, which is one rounded interval.
    near_step = gaps[np.abs(gaps - step) <= 2 * BAKED_SNAP * step]
    if near_step.size == 0:  # an even count of intervals, the middle two far apart
        return np.zeros(t.size - 1, dtype=bool)
    a, b = t[0], float(np.mean(near_step))
    count = 0
    for _ in range(8):  # the grid grows from the first keys until it holds no more of them
        frames = np.round((t - a) / b)
        near = np.abs(t - a - frames * b) <= BAKED_SNAP * b
        if np.count_nonzero(near) in (count, 1) or np.ptp(frames[near]) == 0:
            break
        count = np.count_nonzero(near)
        b, a = np.polyfit(frames[near], t[near], 1)
        if not b > 0:
            return np.zeros(t.size - 1, dtype=bool)
    frames = np.round((t - a) / b)
    near = np.abs(t - a - frames * b) <= BAKED_SNAP * b
    return near[:-1] & near[1:] & (np.diff(frames) == 1)
