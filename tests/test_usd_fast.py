"""The whole-file passes that replace per-track numpy calls give the per-track answers.

* :func:`retime.operations.smooth.cannot_change_all` against :func:`cannot_change` of each
  track, and :func:`retime.measures.baked.keyed_every_frame_all` against
  :func:`keyed_every_frame`, on stacks of tracks of mixed lengths, precisions and kinds
  (constant, cubic with and without slopes, keyed at every frame, jittered, short, times
  at the thresholds of the bounds test).
* :func:`retime.measures.loops.clip_kinds` (its stacked ``_holding`` and the comparison
  of closing channels only where the clip spans one time) against the same test written
  per track.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from retime.measures import loops
from retime.measures.baked import (
    BAKED_SPREAD,
    keyed_every_frame,
    keyed_every_frame_all,
)
from retime.operations.smooth import cannot_change, cannot_change_all
from retime.options import SmoothOptions, Tolerances
from retime.track import CUBIC, LINEAR, Track


def _tracks(seed: int, count: int) -> list[Track]:
    """``count`` tracks of assorted kinds, drawn from ``seed``: many share a shape (so
    they are stacked), some are alone."""
    rng = np.random.default_rng(seed)
    tracks = []
    for _ in range(count):
        keys = int(rng.choice([0, 1, 2, 7, 8, 10, 10, 10, 100]))
        step = float(rng.choice([1.0, 2.0, 1 / 24, 0.5]))
        gaps = np.where(rng.random(max(keys - 1, 0)) < rng.choice([0.0, 0.3]), 2.0, 1.0)
        times = (
            float(rng.choice([0.0, 17.25, 1e7]))
            + step * np.concatenate([[0.0], np.cumsum(gaps)])[:keys]
        )
        jitter = float(rng.choice([0.0, 0.0, BAKED_SPREAD / 4, BAKED_SPREAD, 0.05]))
        times = times + rng.uniform(-jitter, jitter, keys) * step
        if keys > 1 and not np.all(np.diff(times) > 0):
            times = np.arange(keys) * step
        components = int(rng.choice([1, 3, 3]))
        kind = rng.choice(["constant", "moving", "first-differs", "last-differs"])
        values = np.zeros((keys, components)) + rng.normal(size=components)
        if kind == "moving":
            values = values + rng.normal(size=(keys, components))
        elif kind == "first-differs" and keys:
            values[0, -1] += 1e-12
        elif kind == "last-differs" and keys:
            values[-1, 0] -= 1.0
        if rng.random() < 0.3:
            values = values.astype(np.float32)
        if rng.random() < 0.4:
            slopes = np.zeros((keys, components))
            if rng.random() < 0.5 and keys:
                slopes[rng.integers(keys), 0] = 0.5
            tracks.append(
                Track("/p", "translation", times, values, CUBIC, slopes, np.zeros_like(slopes))
            )
        else:
            tracks.append(Track("/p", "translation", times, values, LINEAR))
    return tracks


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    frame=st.sampled_from([None, 1.0, 2.0, 1 / 24, 0.5]),
    include_baked=st.booleans(),
)
def test_cannot_change_all_gives_each_tracks_verdict(
    seed: int, frame: float | None, include_baked: bool
) -> None:
    tracks = _tracks(seed, 60)
    options = SmoothOptions(include_baked=include_baked)
    assert cannot_change_all(tracks, options, frame) == [
        cannot_change(t, options, frame) for t in tracks
    ]


def test_keyed_every_frame_all_at_the_thresholds() -> None:
    """Rows at exactly the spread, the 1.5 ratio and the frame limit, stacked together."""
    cases = []
    spread = (1 + BAKED_SPREAD / 2, 1 + BAKED_SPREAD, 1 + 2 * BAKED_SPREAD)
    for ratio in (1.0, *spread, 1.2, 1.5, 1.50016, 2.0):
        cases.append(np.concatenate([[0.0], np.cumsum([1.0, ratio] * 6)])[:12])
    for limit in (1.1, 1.1 * (1 - 1e-5), 1.1 * (1 + 1e-5)):
        cases.append(np.arange(12) * limit)
    cases.append(1e12 + np.arange(12) * 1e-3)  # rounding not small: the full test
    tracks = [Track("/n", "translation", t, np.arange(t.size * 3.0).reshape(-1, 3)) for t in cases]
    for frame in (None, 1.0, 1 / 1.1, 1.5):
        assert keyed_every_frame_all(tracks, frame) == [keyed_every_frame(t, frame) for t in tracks]


def _clip_kinds_per_track(tracks: list[Track], tolerances: Tolerances) -> dict:
    """clip_kinds of one USD stage (one clip) written one track at a time."""
    moving = [t for t in tracks if t.keys and not loops._holds(t)]
    spans = {(float(t.key_times[0]), float(t.key_times[-1])) for t in moving}
    said = bool(moving) and all(t.loop for t in moving)
    spanned = len(spans) == 1 and next(iter(spans))[1] > next(iter(spans))[0]
    shut = [loops.closes(t, tolerances) for t in moving]
    if said or (spanned and all(shut)):
        return {None: loops.CLOSED}
    if spanned and all(
        s or loops.flows_on(t, tolerances) for t, s in zip(moving, shut, strict=True)
    ):
        return {None: loops.IMPLIED}
    return {None: None}


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**16), closing=st.booleans(), one_span=st.booleans())
def test_clip_kinds_gives_the_per_track_answer(seed: int, closing: bool, one_span: bool) -> None:
    tracks = [t for t in _tracks(seed, 30) if t.keys >= 2]
    if one_span:  # one span for all (else the clip is open whatever its values)
        tracks = [
            Track(
                "/p",
                "translation",
                np.linspace(0.0, 9.0, t.keys),
                t.values,
                t.interpolation,
                t.in_slopes,
                t.out_slopes,
            )
            for t in tracks
        ]
    if closing:
        for t in tracks:
            t.values[-1] = t.values[0]
    tolerances = Tolerances()
    assert loops.clip_kinds(tracks, tolerances) == _clip_kinds_per_track(tracks, tolerances)
