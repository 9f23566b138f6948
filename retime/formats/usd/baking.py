"""Which times a baked curve is sampled at (pure numpy: no pxr)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Frame-grid times this close to a key are the key itself: the key keeps its exact time and
#: value instead of gaining a near-duplicate sample (:func:`snap_distance`).
#:
#: Exporters write frame times with float noise: a float32 time code is off by up to about
#: 6e-8 of its value (half an ulp), so frame 3023 is read as 3023.00016, and a float32
#: second times 24 drifts alike. The noise grows with the time, so the bound does too:
#: :data:`NOISE` of the time (about sixteen float32 ulps), at least :data:`SNAP_MIN` and at
#: most :data:`SNAP` of a sample step. A bound that grows only with the step (a hundredth of
#: it) would also swallow a sample that belongs on the curve: a key ``even`` put 0.002
#: frames after a quarter frame took that quarter frame's place, and the renderer asking for
#: the quarter frame got the curve 0.002 frames later (15 µm off on a rig's root).
NOISE = 1e-6
SNAP_MIN = 1e-6
SNAP = 1e-2


def snap_distance(times: Array, step: float) -> Array:
    """How far from a key each grid time of ``times`` may be and still be that key:
    ``clip(NOISE * |t|, SNAP_MIN * step, SNAP * step)``."""
    return np.clip(NOISE * np.abs(times), SNAP_MIN * step, SNAP * step)


def bake_times(
    keys: Array, frame: float, samples_per_frame: int = 1
) -> tuple[Array, NDArray[np.intp]]:
    """Every sample time of a baked track, and where each key is among them.

    The samples are the frames ``k * frame`` (time codes per frame: ``timeCodesPerSecond /
    framesPerSecond``) from the first key to the last, ``samples_per_frame`` per frame, plus
    every key time; a grid time within :func:`snap_distance` of a key is that key (keys just
    off whole frames keep their own times, and a track keyed at every frame bakes to its own
    keys). USD interpolates time samples linearly, so these samples are what a renderer sees
    of the curve at frames (and at sub-frames, for motion blur).

    Returns ``(times, key_index)`` with ``times[key_index] == keys``. This is the definition,
    one track at a time; the writer uses :func:`bake_times_stacked`.
    """
    keys = np.asarray(keys, dtype=np.float64)
    step = frame / samples_per_frame
    first = math.ceil(keys[0] / step - SNAP)
    last = math.floor(keys[-1] / step + SNAP)
    grid = np.arange(first, last + 1, dtype=np.float64) * step
    grid = grid[(grid > keys[0]) & (grid < keys[-1])]
    nearest = np.clip(np.searchsorted(keys, grid), 1, keys.size - 1)
    gap = np.minimum(grid - keys[nearest - 1], keys[nearest] - grid)
    times = np.union1d(keys, grid[gap > snap_distance(grid, step)])
    return times, np.searchsorted(times, keys)


def bake_times_stacked(
    keys: Array, frame: float, samples_per_frame: int = 1
) -> Iterator[tuple[NDArray[np.intp], Array, NDArray[np.intp]]]:
    """:func:`bake_times` of many tracks with the same number of keys, ``keys`` ``(m, n)``.

    Yields ``(rows, times, key_index)`` for groups of tracks that have the same number of
    samples: ``times`` ``(len(rows), s)`` and ``key_index`` ``(len(rows), n)``, each row equal
    to ``bake_times(keys[row], ...)``. Tracks keyed on the sample grid (the common case) are
    the grid itself, keys included, done together in whole-array steps; the others go
    through :func:`bake_times` one by one.
    """
    keys = np.asarray(keys, dtype=np.float64)
    step = frame / samples_per_frame
    index = keys / step
    on_grid = (index == np.round(index)).all(axis=1)
    if on_grid.any():
        spans = np.zeros(len(keys), dtype=np.intp)
        spans[on_grid] = (index[on_grid, -1] - index[on_grid, 0]).astype(np.intp) + 1
        for span in np.unique(spans[on_grid]):
            rows = np.flatnonzero(on_grid & (spans == span))
            first = index[rows, :1]
            times = (first + np.arange(span, dtype=np.float64)) * step
            at_keys = (index[rows] - first).astype(np.intp)
            # the grid reproduces each key time exactly (else: the general path below)
            exact = (np.take_along_axis(times, at_keys, axis=1) == keys[rows]).all(axis=1)
            on_grid[rows[~exact]] = False
            if exact.any():
                yield rows[exact], times[exact], at_keys[exact]
    for row in np.flatnonzero(~on_grid):
        times, at_keys = bake_times(keys[row], frame, samples_per_frame)
        yield np.array([row]), times[None], at_keys[None]


def bake_counts(keys: Sequence[Array], frame: float, samples_per_frame: int = 1) -> Array:
    """How many samples :func:`bake_times` gives for each track's ``keys``, at most, without
    making them.

    That is the sample grid from the first key to the last plus every key: at most the
    keys more than the exact count (a key on the grid is one sample, not two). Floats, so
    that the count of hostile keys (times 0 and 1e300, or a frame of 1e-9 time codes) is a
    number to refuse (``inf`` past the largest float), not an overflow or an allocation of
    terabytes. Only each track's first and last key and its length matter, so tracks of any
    lengths are counted together.
    """
    firsts = np.fromiter((k[0] for k in keys), np.float64, len(keys))
    lasts = np.fromiter((k[-1] for k in keys), np.float64, len(keys))
    sizes = np.fromiter((len(k) for k in keys), np.float64, len(keys))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        span = (lasts - firsts) / (np.float64(frame) / samples_per_frame)
        return np.where(np.isfinite(span), np.floor(span) + 1.0 + sizes, np.inf)
