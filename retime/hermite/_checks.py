"""Input checks shared by the Hermite functions.

Modelled on scipy.interpolate's `prepare_input`: one place that turns array-likes into float64
arrays and raises ``ValueError`` naming the offending argument.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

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
    key_shapes(t, v, min_keys=min_keys, name=name)
    check_keys(t, v, name=name)
    return t, v


def as_float_keys(
    times: ArrayLike, values: ArrayLike, *, min_keys: int = 1
) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
    """Keys as arrays of shapes checked as :func:`as_keys` checks them, but neither their
    numbers checked nor float32 arrays converted: a caller that works a block of keys at a
    time converts and checks each block (float32 to float64 is exact, so the numbers are
    those of :func:`as_keys`) instead of copying a whole track first."""
    t, v = np.asarray(times), np.asarray(values)
    if t.dtype.name not in _KEPT:
        t = t.astype(np.float64)
    if v.dtype.name not in _KEPT:
        v = v.astype(np.float64)
    key_shapes(t, v, min_keys=min_keys, name="values")
    return t, v


#: The float types :func:`as_float_keys` keeps as they are (names: numpy loads on first use).
_KEPT = ("float32", "float64")


def key_shapes(t: NDArray[Any], v: NDArray[Any], *, min_keys: int, name: str) -> None:
    """The shape checks of :func:`as_keys`."""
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


def check_keys(t: NDArray[Any], v: NDArray[Any], *, name: str = "values") -> None:
    """The number checks of :func:`as_keys`: finite times and values, increasing times."""
    if not np.isfinite(t).all():
        raise ValueError("`times` must be finite")
    if not np.isfinite(v).all():
        raise ValueError(f"`{name}` must be finite")
    if t.shape[-1] > 1 and not (np.diff(t, axis=-1) > 0).all():
        raise ValueError("`times` must be strictly increasing")


def keys_good(t: NDArray[Any], v: NDArray[Any]) -> bool:
    """Whether :func:`check_keys` passes (a float32 time difference has the sign of the
    exact one, so float32 keys pass exactly when their float64 copies do)."""
    return bool(
        np.isfinite(t).all()
        and np.isfinite(v).all()
        and (t.shape[-1] < 2 or (np.diff(t, axis=-1) > 0).all())
    )


def as_slopes(name: str, slopes: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Validate an array of per-key slopes against the shape of the values."""
    s = np.asarray(slopes, dtype=np.float64)
    if s.shape != shape:
        raise ValueError(f"`{name}` must have the shape of `values` {shape}, got {s.shape}")
    if not np.isfinite(s).all():
        raise ValueError(f"`{name}` must be finite")
    return s
