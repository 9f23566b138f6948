"""Validation of what callers pass to the fit functions: one clear ``ValueError`` each."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from ..._lazy import module
from .._checks import as_keys

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, DTypeLike

    from .model import Array, Mask


def choose(kind: str, name: object, choices: Iterable[str]) -> str:
    """``name`` if it is one of ``choices``, else a ValueError naming ``kind`` and the choices
    (the fixed choices of this module; registries check their own with ``Registry.choose``)."""
    names = sorted(choices)
    if not isinstance(name, str) or name not in names:
        raise ValueError(f"unknown `{kind}` {name!r}; choose one of: {', '.join(names)}")
    return name


def check_tolerance(tolerance: float) -> float:
    try:
        tol = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"`tolerance` must be a number, got {tolerance!r}") from None
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"`tolerance` must be finite and >= 0, got {tolerance!r}")
    return tol


def float_dtype(stored_as: DTypeLike) -> np.dtype[Any]:
    try:
        dtype = np.dtype(stored_as)
    except TypeError:
        raise ValueError(f"`stored_as` must be a numpy float type, got {stored_as!r}") from None
    if dtype.kind != "f":
        raise ValueError(f"`stored_as` must be a numpy float type, got {stored_as!r}")
    return dtype


def one_track(times: ArrayLike, values: ArrayLike, name: str) -> tuple[Array, Array]:
    t, v = as_keys(times, values, min_keys=1, name=name)
    if t.ndim != 1:
        raise ValueError(f"`times` must be 1-D (one track), got shape {t.shape}")
    if v.shape[1] < 1:
        raise ValueError(f"`{name}` must have at least one component")
    return t, v


def check_quaternions(v: Array) -> None:
    if v.shape[1] != 4:
        raise ValueError(
            f'`values` must be quaternions (x, y, z, w) for metric="angle", got '
            f"{v.shape[1]} components"
        )
    if not (np.einsum("ij,ij->i", v, v) > 0).all():
        raise ValueError("`values` has a zero quaternion")


def candidate_mask(candidates: ArrayLike | None, n: int) -> Mask:
    """``candidates`` (mask or indices) as a mask with the first and last sample set."""
    if candidates is None:
        return np.ones(n, dtype=bool)
    c = np.asarray(candidates)
    if c.dtype == bool:
        if c.shape != (n,):
            raise ValueError(f"`candidates` as a mask must have shape ({n},), got {c.shape}")
        mask = c.copy()
    else:
        if c.ndim != 1 or (c.size and c.dtype.kind not in "iu"):
            raise ValueError("`candidates` must be a boolean mask or a 1-D array of indices")
        if c.size and (c.min() < 0 or c.max() >= n):
            raise ValueError(f"`candidates` indices must be in 0..{n - 1}")
        mask = np.zeros(n, dtype=bool)
        mask[c.astype(np.intp)] = True
    mask[0] = mask[-1] = True
    return mask


def align_hemispheres(quaternions: ArrayLike) -> Array:
    """Flip the sign of quaternions so each is in its predecessor's hemisphere.

    ``q'_0 = q_0``, ``q'_i = s_i q_i`` with ``s_i = s_{i-1} sign(q_i · q_{i-1})`` (a zero dot
    product counts as positive), so ``q'_i · q'_{i-1} >= 0``: the same rotations, and a
    component-wise curve through them does not swing through the opposite hemisphere.
    ``quaternions`` is ``(n, 4)``; returns a float64 copy.
    """
    q = np.array(quaternions, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"`quaternions` must have shape (n, 4), got {q.shape}")
    if q.shape[0] > 1:
        flips = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
        odd = np.cumsum(flips) % 2 == 1
        q[1:][odd] *= -1.0
    return q
