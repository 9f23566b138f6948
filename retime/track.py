"""The in-memory track model shared by readers, the Hermite module and writers."""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

from ._lazy import module

# The interpolation names, re-exported: readers, writers and operations name them from here.
from .hermite.interpolation import CUBIC, LINEAR, STEP

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import NDArray


class Rig(NamedTuple):
    """A rig a track's object is a part of: ``name``, hashable and the same for every part
    of one rig (glTF: the skin's index; USD: the SkelAnimation's path), and ``depth``, how
    many of the rig's joints are above the object (0: a top joint; ``None``: a part that is
    no joint, such as a USD SkelAnimation's rotations array)."""

    name: Hashable
    depth: int | None = None


class _Keys:
    """A key field of :class:`Track` (``times``, ``values``): float64 to whoever reads it.

    A reader may give the file's own float32 numbers instead (glTF): they are kept as they
    are, readable as ``key_times`` / ``key_values`` by code that works at the file's
    precision (the Hermite module, the glTF writer), and made float64 the first time the
    field itself is read, once. The copy is exact, so every reader sees the numbers it saw
    when readers converted eagerly; a ``smooth`` of a glTF file never makes it at all (the
    float64 copy of 4M keys was a quarter of the work).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.given, self.made = f"_given_{name}", f"_made_{name}"

    def __get__(self, track: Any, owner: type | None = None) -> Any:
        if track is None:  # on the class: no default (dataclasses ask)
            raise AttributeError(self.given[7:])
        made = track.__dict__.get(self.made)
        if made is None:
            given = track.__dict__[self.given]
            made = given if given.dtype == np.float64 else given.astype(np.float64)
            track.__dict__[self.made] = made
        return made

    def __set__(self, track: Any, value: Any) -> None:
        track.__dict__[self.given] = value
        track.__dict__.pop(self.made, None)


__all__ = ["CUBIC", "LINEAR", "STEP", "Track", "key_problem"]


@dataclass(frozen=True, eq=False)
class Track:
    """One animated property: keys, how the file interpolates them, and where they came from.

    Attributes:
        target: what is animated, for people: a glTF node name or a USD prim path.
        path: the animated property, in glTF words: ``translation``, ``rotation``, ``scale``
            or ``weights`` (a USD translate op is ``translation``).
        times: ``(n,)`` float64 key times, strictly increasing, in the file's unit
            (glTF: seconds; USD: time codes). A reader may give float32 ones (the file's
            own numbers): reading the field gives them as float64, made once on first read;
            :attr:`key_times` gives them as given.
        values: ``(n, k)`` float64 key values; float32 as given alike (:attr:`key_values`).
        interpolation: :data:`STEP`, :data:`LINEAR` or :data:`CUBIC`.
        in_slopes, out_slopes: ``(n, k)`` slopes per time unit entering and leaving each key,
            for :data:`CUBIC` tracks; ``None`` otherwise. float64, or the type of
            ``slopes_written_as`` in a track an operation made.
        source: the reader's reference back into the file (opaque to everything else).
        label: a short name of the channel as the file calls it (``xformOp:translate``).
        stored_as: the numpy type the file keeps values and slopes in (``float32`` for glTF,
            ``float16``/``float32``/``float64`` for USD half/float/double), so that results
            can be compared at the precision the file can hold.
        unsupported: why the reader could not make this animated property a curve retime
            can smooth (the track then has no values, at most its key times for listings,
            and is never written), or ``None``.
        owner: ``(clip, object)``, hashable keys saying which object the track animates in
            which animation, where ``target`` alone cannot (glTF: the animation and node
            indices; node names need not be unique). ``None``: the asset is one animation
            and ``target`` names the object (USD prim paths).
        rig: the rig the object is a part of, if it is one (:class:`Rig`: glTF: the first
            skin whose joints include the node; USD: the SkelAnimation of a joint, or of an
            array kept as it is), else ``None``. The parts of one rig are one body: what
            retimes one retimes them all.
        follows: for an ``unsupported`` track, that its format's writer can move its keys in
            time with its object although no operation reads them (a USD rotation op kept as
            it is): an operation that retimes the object (``even``) lists it as moved by its
            warp (:attr:`retime.plan.Warp.moved`).
        slopes_written_as: the numpy type its format's writer casts the slopes of a new
            track of this one to, whatever the write options (glTF: ``float32``), or
            ``None`` if it may keep them as they are (USD splines hold doubles). An
            operation may compute such slopes at that type directly: the file is the same,
            and the float64 slopes of a long track are never held whole.
        value_bytes: the bytes the file spends on a value (or tangent) component: 4 for
            float32; a glTF output of normalized integers 2 (int16) or 1 (int8). Read so
            that ``reduce`` counts a track's bytes as the file holds them; an operation's new
            keys are float unless it says otherwise (``stored_as="int16"``: ``reduce``'s
            normalized int16 rotations, written so by the glTF writer).
        loop: the track repeats, its last key flowing into its first: an operation made it
            as a loop's (``retime.measures.loops``), or its file says it repeats (a USD
            spline with loop extrapolation). A writer that can say so does (USD: loop
            extrapolation).
        reduce_only: why the operations other than ``reduce`` leave this track as it is, for
            a track only ``reduce`` changes, else ``None``: a USD rotation, orient, scale or
            matrix op (kept by the others as an ``unsupported`` track with the same reason,
            which ``reduce`` looks past), or a SkelAnimation's joint rotations, scales and
            blend shape weights (their arrays share one set of sample times, reduced
            together).
    """

    target: str
    path: str
    times: NDArray[np.float64] = _Keys()  # type: ignore[assignment]
    values: NDArray[np.float64] = _Keys()  # type: ignore[assignment]
    interpolation: str = LINEAR
    in_slopes: NDArray[np.float64] | None = None
    out_slopes: NDArray[np.float64] | None = None
    source: Any = field(default=None, repr=False)
    label: str = ""
    stored_as: str = "float64"
    unsupported: str | None = None
    owner: tuple[Hashable, Hashable] | None = None
    rig: Rig | None = None
    follows: bool = False
    slopes_written_as: str | None = None
    loop: bool = False
    reduce_only: str | None = None
    value_bytes: int = 4

    @property
    def key_times(self) -> NDArray[np.floating]:
        """The key times as the reader gave them: float64, or the file's float32 (the same
        numbers as :attr:`times`, without making a float64 copy)."""
        return self.__dict__["_given_times"]  # type: ignore[no-any-return]

    @property
    def key_values(self) -> NDArray[np.floating]:
        """The key values as the reader gave them (see :attr:`key_times`)."""
        return self.__dict__["_given_values"]  # type: ignore[no-any-return]

    @property
    def keys(self) -> int:
        """Number of keys."""
        return int(self.key_times.shape[0])

    @property
    def components(self) -> int:
        """Number of components per value (3 for translation)."""
        return int(self.key_values.shape[1])

    def with_slopes(self, in_slopes: NDArray[Any], out_slopes: NDArray[Any]) -> Track:
        """A copy of this track as a cubic Hermite track with the given slopes (its keys
        as they were given, not made float64).

        The copy is of the instance's fields as they are, not through ``__init__``: the
        class checks nothing there, and ``dataclasses.replace`` (``__init__`` again, each
        field set through ``object.__setattr__``) cost 4.5 µs a track against 0.6 µs, on
        files of tens of thousands of tracks.
        """
        new = object.__new__(Track)
        new.__dict__.update(
            self.__dict__, interpolation=CUBIC, in_slopes=in_slopes, out_slopes=out_slopes
        )
        return new

    def with_keys(
        self,
        times: NDArray[Any],
        values: NDArray[Any],
        interpolation: str,
        in_slopes: NDArray[Any] | None = None,
        out_slopes: NDArray[Any] | None = None,
        loop: bool = False,
    ) -> Track:
        """A track of new keys in place of this one (``reduce``'s and ``bake``'s fits): the
        same property, with what the file's writer needs to put it where this one was (its
        ``source``, ``label`` and stored type)."""
        return Track(
            target=self.target,
            path=self.path,
            times=times,
            values=values,
            interpolation=interpolation,
            in_slopes=in_slopes,
            out_slopes=out_slopes,
            source=self.source,
            label=self.label,
            stored_as=self.stored_as,
            loop=loop,
        )


#: The largest magnitude of a key time, a key value and a chord slope between neighbouring
#: keys, and the reciprocal of the shortest interval between keys (:func:`key_problem`).
#: Within it any product of two of these numbers (a slope times an interval, a squared speed,
#: a value over an interval) stays below 1e300, finite in float64 with room for the sums the
#: tangent rules and the Hermite basis take. float32 keys (glTF) always lie within it: their
#: largest value is 3.4e38 and their smallest interval 1.4e-45.
KEY_BOUND = 1e150


def key_problem(times: NDArray[np.float64], values: NDArray[np.float64]) -> str | None:
    """Why these keys cannot be a track, naming the first bad key; ``None`` if they can.

    Keys must be finite, their times strictly increasing, and within :data:`KEY_BOUND`:
    times and values of magnitude at most 1e150, neighbouring keys at least 1e-150 apart,
    and no chord steeper than 1e150 (value change over time between neighbouring keys).
    Beyond it the slopes and curves overflow to inf, which no operation can use.
    """
    if times.shape[0] != values.shape[0]:
        return f"{times.shape[0]} key times but {values.shape[0]} values"
    # The usual case first, in as few passes as it takes: increasing times whose first and
    # last are finite are all finite (a NaN or an infinity inside breaks the increase).
    if (
        times.size
        and np.isfinite(times[0])
        and np.isfinite(times[-1])
        and (np.diff(times) > 0).all()
        and np.isfinite(values).all()
    ):
        return _bound_problem(times, values)
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        return f"key time {bad[0]} is {times[bad[0]]}"
    bad = np.flatnonzero(~np.isfinite(values).all(axis=tuple(range(1, values.ndim))))
    if bad.size:
        return f"key {bad[0]} (t={times[bad[0]]:g}) has a non-finite value"
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        i = bad[0] + 1
        return (
            f"key times are not strictly increasing at key {i} ({times[i - 1]:g} then {times[i]:g})"
        )
    return None


def _bound_problem(times: NDArray[np.floating], values: NDArray[np.floating]) -> str | None:
    """Which key of finite, increasing keys lies beyond :data:`KEY_BOUND`, if one does.

    The chord slopes are computed only when the largest value change over the shortest
    interval could exceed the bound (never for float32 keys): one scalar test otherwise.
    """
    bound = KEY_BOUND
    flat = values.reshape(values.shape[0], -1)
    largest = float(np.abs(flat).max()) if flat.size else 0.0
    latest = max(abs(float(times[0])), abs(float(times[-1])))
    gaps = np.diff(times.astype(np.float64))
    shortest = float(gaps.min()) if gaps.size else math.inf
    if (
        latest <= bound
        and largest <= bound
        and shortest >= 1 / bound
        and 2 * largest <= bound * shortest
    ):
        return None
    if latest > bound:
        i = int(np.flatnonzero(np.abs(times.astype(np.float64)) > bound)[0])
        return f"key time {i} is {float(times[i]):g}: key times must lie within +-{bound:g}"
    if largest > bound:
        i = int(np.flatnonzero((np.abs(flat) > bound).any(axis=1))[0])
        return f"key {i} (t={float(times[i]):g}) has a value beyond +-{bound:g}"
    if shortest < 1 / bound:
        i = int(np.flatnonzero(gaps < 1 / bound)[0]) + 1
        return (
            f"keys {i - 1} and {i} are {gaps[i - 1]:g} apart (t={float(times[i]):g}): "
            f"keys must be at least {1 / bound:g} apart"
        )
    with np.errstate(over="ignore"):
        slopes = np.abs(np.diff(flat.astype(np.float64), axis=0)) / gaps[:, None]
    steep = np.flatnonzero((slopes > bound).any(axis=1))
    if steep.size:
        i = int(steep[0]) + 1
        return (
            f"keys {i - 1} and {i} (t={float(times[i - 1]):g} and {float(times[i]):g}) change "
            f"by more than {bound:g} per time unit"
        )
    return None
