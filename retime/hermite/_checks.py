"""Input checks shared by the Hermite functions.

Modelled on scipy.interpolate's `prepare_input`: one place that turns array-likes into float64
arrays and raises ``ValueError`` naming the offending argument.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import module

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray


def as_keys(
    times: ArrayLike, values: ArrayLike, *, min_keys: int = 1, name: str = "values"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate keys and return them as float64 arrays.

    ``times`` has shape ``(..., n)`` and ``values`` shape ``(..., n, k)``: leading dimensions
    are independent tracks of equal length, ``k`` is the number of components. ``name`` is
    what the caller calls ``values`` (``tangents`` for :func:`slopes`), for error messages.
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if t.ndim < 1:
        raise ValueError("`times` must be at least 1-D, one entry per key")
    if v.shape[:-1] != t.shape or v.ndim != t.ndim + 1:
        raise ValueError(
            f"`{name}` must have shape times.shape + (components,) = {t.shape} + (k,), "
            f"got {v.shape}"
        )
    n = t.shape[-1]
    if n < min_keys:
        raise ValueError(f"`times` must have at least {min_keys} keys, got {n}")
    if not np.isfinite(t).all():
        raise ValueError("`times` must be finite")
    if not np.isfinite(v).all():
        raise ValueError(f"`{name}` must be finite")
    if n > 1 and not (np.diff(t, axis=-1) > 0).all():
        raise ValueError("`times` must be strictly increasing")
    return t, v


def as_slopes(name: str, slopes: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Validate an array of per-key slopes against the shape of the values."""
    s = np.asarray(slopes, dtype=np.float64)
    if s.shape != shape:
        raise ValueError(f"`{name}` must have the shape of `values` {shape}, got {s.shape}")
    if not np.isfinite(s).all():
        raise ValueError(f"`{name}` must be finite")
    return s
