"""The fewest samples of an animated 4x4 matrix that play within tolerances of it.

A USD ``matrix4d xformOp:transform`` holds translation, rotation and scale together, in the
row-vector convention (a point transforms as ``p' = p M``: the translation is the fourth
row, the upper 3x3 block is rotation times scale). Between two samples pxr interpolates
every component linearly (docs/formats.md, "Matrix ops"), and so does a kept subset of the
samples: this finds the fewest samples whose component-wise interpolation stays, at every
original sample and halfway between neighbouring ones, within

- ``translation`` of the fourth row (a distance, in the matrix's units),
- ``angle`` radians of the rotation of the 3x3 block (the angle between the two rotations,
  each the orthogonal part of its block's polar decomposition),
- ``scale`` of every singular value of the 3x3 block (the scales along its axes).

The translation row is linear between samples in both, so its error is largest at an
original sample; the rotation and scale of a component-wise blend are not linear, and are
checked halfway as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MatrixErrors:
    """The worst errors of a set of kept samples: translation (units), angle (radians) and
    scale, and the worst of the three as a share of its tolerance."""

    translation: float
    angle: float
    scale: float
    share: float


def _polar(blocks: Array) -> tuple[Array, Array]:
    """Rotations and singular values of ``(n, 3, 3)`` blocks (``U V^T`` of their SVD; a
    reflection's sign goes into the last singular value, so the rotation stays proper)."""
    u, s, vt = np.linalg.svd(blocks)
    sign = np.sign(np.linalg.det(u @ vt))
    u[:, :, -1] *= sign[:, None]
    s[:, -1] *= sign
    return u @ vt, s


def _angles(a: Array, b: Array) -> Array:
    """Radians of the rotation between rotation matrices ``a`` and ``b``: from the sine and
    cosine of the angle, exact near zero (the trace alone loses digits there)."""
    d = np.einsum("nij,nkj->nik", a, b)  # a @ b^T
    cos = (np.trace(d, axis1=1, axis2=2) - 1.0) / 2.0
    skew = np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0], d[:, 1, 0] - d[:, 0, 1]])
    sin = np.linalg.norm(skew, axis=0) / 2.0
    return np.arctan2(sin, cos)


def _blend(times: Array, matrices: Array, kept: Array, at: Array) -> Array:
    """The matrices of the ``kept`` samples interpolated component-wise at ``at``."""
    kt = times[kept]
    right = np.clip(np.searchsorted(kt, at, side="right"), 1, kt.size - 1)
    left = right - 1
    alpha = np.clip((at - kt[left]) / (kt[right] - kt[left]), 0.0, 1.0)[:, None, None]
    return (1.0 - alpha) * matrices[kept[left]] + alpha * matrices[kept[right]]


def _reference(times: Array, matrices: Array) -> tuple[Array, Array, Array, Array]:
    """Where the errors are measured (every sample, and halfway between neighbours), the
    matrices there, and their rotations and singular values."""
    half = (times[:-1] + times[1:]) / 2.0
    at = np.concatenate([times, half])
    mats = np.concatenate([matrices, (matrices[:-1] + matrices[1:]) / 2.0])
    order = np.argsort(at, kind="stable")
    at, mats = at[order], mats[order]
    rotations, singular = _polar(mats[:, :3, :3])
    return at, mats, rotations, singular


def errors(
    times: Array,
    matrices: Array,
    kept: Array,
    translation: float,
    angle: float,
    scale: float,
) -> MatrixErrors:
    """How far the ``kept`` samples (indices, first and last included) play from all of
    them (see the module docstring)."""
    at, mats, rotations, singular = _reference(times, matrices)
    return _errors(
        times, matrices, kept, at, mats, rotations, singular, (translation, angle, scale)
    )


def _errors(
    times: Array,
    matrices: Array,
    kept: Array,
    at: Array,
    mats: Array,
    rotations: Array,
    singular: Array,
    tolerances: tuple[float, float, float],
) -> MatrixErrors:
    played = _blend(times, matrices, kept, at)
    moved = np.linalg.norm(played[:, 3, :3] - mats[:, 3, :3], axis=1)
    rot, sv = _polar(played[:, :3, :3])
    turned = _angles(rot, rotations)
    scaled = np.abs(sv - singular).max(axis=1)
    worst = [float(x.max()) if x.size else 0.0 for x in (moved, turned, scaled)]
    share = max(
        w / t if t > 0 else (np.inf if w > 0 else 0.0)
        for w, t in zip(worst, tolerances, strict=True)
    )
    return MatrixErrors(*worst, share=float(share))


def fewest_samples(
    times: Array, matrices: Array, translation: float, angle: float, scale: float
) -> tuple[Array, MatrixErrors]:
    """The indices of the fewest samples (greedy: each kept sample reaches as far as the
    next one can while every sample between stays within the tolerances) and their errors.

    Greedy reach is optimal for one tolerance on straight lines between original samples
    when the error only grows with the segment; here it is the usual practice, checked as
    a whole afterwards: the result is always within the tolerances (every sample kept is
    the input itself).
    """
    n = times.size
    if n < 3:
        kept = np.arange(n)
        return kept, MatrixErrors(0.0, 0.0, 0.0, 0.0)
    at, mats, rotations, singular = _reference(times, matrices)
    tolerances = (translation, angle, scale)
    where = np.searchsorted(at, times)  # each sample's place among the measured times

    def fits(i: int, j: int) -> bool:
        lo, hi = where[i], where[j] + 1
        seg = np.array([i, j])
        return (
            _errors(
                times,
                matrices,
                seg,
                at[lo:hi],
                mats[lo:hi],
                rotations[lo:hi],
                singular[lo:hi],
                tolerances,
            ).share
            <= 1.0
        )

    kept = [0]
    i = 0
    while i < n - 1:
        j = i + 1
        step = 1
        # gallop out, then bisect back: the reach of sample i
        while j + step < n and fits(i, j + step):
            j += step
            step *= 2
        low, high = j, min(j + step, n)  # fits(i, low); not known beyond
        while high - low > 1:
            middle = (low + high) // 2
            if fits(i, middle):
                low = middle
            else:
                high = middle
        kept.append(low)
        i = low
    indices = np.array(kept)
    return indices, _errors(times, matrices, indices, at, mats, rotations, singular, tolerances)
