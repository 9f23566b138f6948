"""The results of key reduction and the batch model its steps share.

:class:`Fit` is a reduced track; :class:`Tracks` is many tracks of one component count
concatenated (one sample per row), :class:`Keys` the bookkeeping of a key mask over them;
:func:`stored` is a value as the file stores it, or :class:`ToleranceError` where it cannot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..._lazy import module
from ..interpolation import CUBIC
from ..playback import as_stored, unit

np = module("numpy")

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import NDArray

    Array = NDArray[np.float64]
    Index = NDArray[np.intp]
    Mask = NDArray[np.bool_]
    #: what a batch method returns: the batch it ended on, the ids of its tracks in the
    #: batch it was given, and per sample/key of the former is_key, in/out slopes, error
    Refined = tuple["Tracks", Index, Mask, Array, Array, Array]
    Method = Callable[["Tracks", Index | None], Refined]


METRICS = ("distance", "angle")


class ToleranceError(ValueError):
    """The tolerance cannot be met at player precision, even keeping every candidate."""


@dataclass(frozen=True, eq=False)
class Fit:
    """A reduced track.

    Attributes:
        indices: ``(m,)`` the kept sample indices, increasing (``[0]`` for a constant track,
            else starting with 0 and ending with ``n - 1``).
        times: ``(m,)`` their sample times.
        values: ``(m, k)`` their sample values (for ``metric="angle"`` the hemisphere-aligned
            quaternions of :func:`align_hemispheres`).
        in_slopes, out_slopes: ``(m, k)`` slopes per time unit for ``CUBICSPLINE``, else
            ``None``. :func:`fit_hermite` gives ``in_slopes == out_slopes``.
        interpolation: ``"CUBICSPLINE"``, ``"LINEAR"`` or ``"STEP"`` (``retime.track``).
        max_error: the largest deviation from the original samples as the player evaluates
            the keys (see the module docstring), in the metric's unit.
        value_bytes: bytes of each stored value and tangent component: 4 (float32), or 2
            for normalized int16 (glTF rotations: 32767 steps of [-1, 1]); key times are
            float32 either way.
    """

    indices: Index
    times: Array
    values: Array
    in_slopes: Array | None
    out_slopes: Array | None
    interpolation: str
    max_error: float
    value_bytes: int = 4

    @property
    def keys(self) -> int:
        """Number of keys."""
        return int(self.times.shape[0])

    @property
    def payload_floats(self) -> int:
        """Float32 numbers glTF stores: per key one time and ``k`` (``3k`` cubic) values."""
        per_key = self.values.shape[1] * (3 if self.interpolation == CUBIC else 1)
        return self.keys * (1 + per_key)

    @property
    def bytes(self) -> int:
        """Bytes of the sampler's input and output accessors in glTF: 4 a key time, and
        :attr:`value_bytes` a value or tangent component (float32: ``4 * payload_floats``)."""
        values = self.payload_floats - self.keys
        return 4 * self.keys + self.value_bytes * values


@dataclass
class Tracks:
    """Many tracks of ``k`` components, concatenated (one sample per row).

    ``ref`` is what errors are measured against (``v`` normalised for ``angle``); ``tr``,
    ``vr`` are ``t``, ``v`` rounded to the storage type.
    """

    t: Array
    v: Array
    ref: Array
    tr: Array
    vr: Array
    vc: Array  # (k, N): v component-major, for 1-D work
    vrc: Array  # (k, N): vr component-major
    first: Index
    last: Index
    track: Index
    cand: Mask
    tol: float
    metric: str
    dtype: np.dtype[Any]
    #: per sample, its error as a LINEAR window's end (``search.key_error``), once known
    key_error: Array | None = None
    #: per track, 0 for an open track, or for a loop the sign ``s`` of its last sample
    #: against its first (``v_n = s v_0``: ``-1`` for a quaternion loop ending in the other
    #: hemisphere), whose last slope is then ``s`` times its first; ``None``: all open
    seam: Array | None = None
    #: ``ref`` and the unit stored values ``unit(vr)``, component-major ``(k, N)``, once
    #: asked for (:meth:`ref_columns`, :meth:`unit_columns`): what the rotation checks reuse
    refc: Array | None = None
    unitc: Array | None = None

    def rounded(self, x: Array, name: str) -> Array:
        return stored(x, self.dtype, name)

    def ref_columns(self) -> Array:
        """``ref`` component-major, ``(k, N)``."""
        if self.refc is None:
            self.refc = np.ascontiguousarray(self.ref.T)
        return self.refc

    def unit_columns(self) -> Array:
        """``unit(vr)`` component-major, ``(k, N)``: the stored quaternions as slerp takes
        them (a row's unit vector does not depend on the others, so its columns at ``a``
        are ``unit(vr[a])``'s, computed once)."""
        if self.unitc is None:
            self.unitc = np.ascontiguousarray(unit(self.vr).T)
        return self.unitc


@dataclass
class Keys:
    """Key bookkeeping of a key mask over concatenated tracks."""

    is_key: Mask  # (N,)
    idx: Index  # (K,) sample index of each key
    num: Index  # (N,) number of the key at or before each sample
    first: Index  # (B,) key number of each track's first key
    last: Index  # (B,) and of its last

    @classmethod
    def of(cls, tr: Tracks, is_key: Mask) -> Keys:
        num = np.cumsum(is_key) - 1
        return cls(is_key.copy(), np.flatnonzero(is_key), num, num[tr.first], num[tr.last])


def stored(x: Array, dtype: np.dtype[Any], name: str) -> Array:
    """``x`` as the file stores it (``dtype``), back in float64."""
    r = as_stored(x, dtype)
    if not np.isfinite(r).all():
        raise ToleranceError(f"`{name}` does not fit in {dtype.name}")
    return r
