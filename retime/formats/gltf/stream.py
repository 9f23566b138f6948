"""New sampler outputs as bytes, and a buffer written in pieces.

A changed track's output data is never made whole: it is cast from the track's float64 (or
the file's float32) into float32 a chunk at a time, once to check that every number is
finite as float32 (:func:`make_outputs`) and once as it is written (:func:`write_pieces`),
so the memory it takes is one small buffer. A large GLB is written by a second thread while
the next chunk is cast (:class:`_Behind`).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from ...track import CUBIC, Track
from .container import Bytes, GltfDocument
from .reader import ChannelSource

#: Keys of float32 output data cast at a time (about 2.4 MB for translation splines).
CHUNK_KEYS = 65_536

#: The steps of a normalized signed 16-bit component: ``c / 32767`` plays as ``c`` (glTF 2.0,
#: "Animations": ``f = max(c / 32767, -1)``).
SNORM16 = 32767

#: What a track's :attr:`~retime.track.Track.stored_as` says of its new sampler output: the
#: accessor's component type and whether it is normalized. ``int16``: a rotation ``reduce``
#: rounded to normalized int16 steps (values and tangents in [-1, 1], measured as played).
STORAGE = {"int16": (np.dtype("<i2"), 5122, True)}
FLOAT32 = (np.dtype("<f4"), 5126, False)


class _Outputs:
    """The new sampler outputs of tracks of one shape, in their interpolation: CUBICSPLINE
    per key in-tangent, value, out-tangent; LINEAR and STEP the values (weights: the same
    layout with one scalar per morph target, spec 3.11).

    They are never made whole: each time they are needed (checked before anything is
    written, then written) they are cast from the tracks' float64 a chunk at a time into
    one small float32 buffer, which is all the memory they take.
    """

    def __init__(
        self, tracks: list[Track], cubic: bool, keys: int, width: int, int16: bool = False
    ) -> None:
        self.tracks = tracks
        # The keys as the reader gave them (the file's float32 for a smoothed track).
        self.parts = ("in_slopes", "key_values", "out_slopes") if cubic else ("key_values",)
        self.keys, self.width = keys, width
        # int16: the tracks hold multiples of 1 / SNORM16, written as their integers
        self.int16 = int16
        self.dtype, self.component_type, self.normalized = STORAGE["int16"] if int16 else FLOAT32
        self.track_bytes = keys * len(self.parts) * width * self.dtype.itemsize
        self._buffer: np.ndarray | None = None

    def buffer_shape(self) -> tuple[int, int, int]:
        """The shape of the float32 buffer a chunk is cast into."""
        per_chunk = max(1, CHUNK_KEYS // self.keys)  # whole tracks, or one track's keys
        return (per_chunk * min(self.keys, CHUNK_KEYS), len(self.parts), self.width)

    def chunks(
        self, rows: Sequence[int], buffers: Callable[[], np.ndarray] | None = None
    ) -> Iterator[tuple[int, int, np.ndarray]]:
        """``(row, first key, float32 chunk)`` for the tracks at ``rows``, in order: the
        chunks, one after the other, are their outputs' bytes. A chunk is ``(keys, parts,
        width)``: the keys of whole tracks one after the other, or some of one track's.

        Each chunk is a view of one buffer of :meth:`buffer_shape`, reused for the next
        chunk; or of ``buffers()`` for each chunk (a pool whose buffers come back once
        written, :class:`_Behind`)."""
        n, parts = self.keys, self.parts
        per_chunk = max(1, CHUNK_KEYS // n)  # whole tracks in a chunk, or one track's keys
        span = min(n, CHUNK_KEYS)
        if self._buffer is None and buffers is None:
            self._buffer = np.empty(self.buffer_shape(), self.dtype)
        own = self._buffer

        def take() -> np.ndarray:
            return own if buffers is None else buffers()  # type: ignore[return-value]

        with np.errstate(over="ignore", invalid="ignore"):
            if n <= CHUNK_KEYS:
                for at in range(0, len(rows), per_chunk):
                    some = rows[at : at + per_chunk]
                    chunk = take()[: len(some) * n]
                    for j, name in enumerate(parts):
                        arrays = [getattr(self.tracks[r], name) for r in some]
                        if self.int16:
                            chunk[:, j, :] = np.rint(np.concatenate(arrays) * SNORM16)
                        else:
                            np.concatenate(arrays, out=chunk[:, j, :], casting="same_kind")
                    yield some[0], 0, chunk
                return
            for row in rows:
                track = self.tracks[row]
                for first in range(0, n, span):
                    last = min(first + span, n)
                    chunk = take()[: last - first]
                    for j, name in enumerate(parts):
                        part = getattr(track, name)[first:last]
                        chunk[:, j, :] = np.rint(part * SNORM16) if self.int16 else part
                    yield row, first, chunk

    def stored_finite(self) -> bool:
        """Whether every part of every track is float32 already, and finite: the chunks
        then hold these very numbers. ``False`` says nothing (a part of another type, or a
        number not finite): the chunks tell."""
        parts = [getattr(track, name) for track in self.tracks for name in self.parts]
        if self.int16 or any(part.dtype != np.float32 for part in parts):
            return False
        return all(
            np.isfinite(part[first : first + CHUNK_KEYS]).all()
            for part in parts
            for first in range(0, len(part), CHUNK_KEYS)
        )


class Output:
    """The bytes of one new output accessor, a track's rows of an :class:`_Outputs`."""

    def __init__(self, outputs: _Outputs, row: int) -> None:
        self.outputs, self.row = outputs, row

    def __len__(self) -> int:
        return self.outputs.track_bytes


def make_outputs(doc: GltfDocument, tracks: Sequence[Track]) -> list[Output]:
    """Each track's new output data, checked: a slope can be finite in float64 and overflow
    float32 (keys 1e-39 apart give slopes near 1e39), and such a track is refused (the first
    in ``tracks``), since a file with infinite tangents is no animation."""
    groups: dict[tuple[bool, int, int, bool], list[int]] = defaultdict(list)
    for i, track in enumerate(tracks):
        int16 = track.stored_as in STORAGE
        groups[(track.interpolation == CUBIC, *track.key_values.shape, int16)].append(i)
    made: list[Any] = [None] * len(tracks)
    bad: dict[int, int] = {}  # track -> its first key not finite as float32
    for (cubic, n, k, int16), members in groups.items():
        outputs = _Outputs([tracks[i] for i in members], cubic, n, k, int16)
        # Long tracks already float32 (smoothed: the file's keys, slopes cast by the
        # Hermite module) are checked where they are, without the interleaving copy.
        checked = n > CHUNK_KEYS and outputs.stored_finite()
        for row, first, chunk in () if checked else outputs.chunks(range(len(members))):
            finite = np.isfinite(chunk)
            if finite.all():
                continue
            span = min(n, chunk.shape[0])  # keys of each track in the chunk
            keys_ok = finite.reshape(-1, span, len(outputs.parts) * k).all(axis=2)
            for offset in np.flatnonzero(~keys_ok.all(axis=1)).tolist():
                i = members[row + offset]
                key = first + int(np.flatnonzero(~keys_ok[offset])[0])
                bad[i] = min(bad.get(i, key), key)
        for row, i in enumerate(members):
            made[i] = Output(outputs, row)
    if bad:
        first_bad = min(bad)
        track, key = tracks[first_bad], bad[first_bad]
        src: ChannelSource = track.source
        raise doc.error(
            f"the new keys of {track.target} {track.path} at key {key} "
            f"(t={track.times[key]:g}) are not finite as float32 (keys too close in time?); "
            "the track cannot be written",
            f"animations[{src.animation}].samplers[{src.sampler}]",
        )
    return made


#: New output bytes from which a GLB is written through a thread (:class:`_Behind`) where
#: the job may use two: fewer are written sooner than a thread starts.
BEHIND_BYTES = 16 << 20


class _Behind:
    """Writes to ``out`` from a thread of its own while the caller casts the next chunk.

    The chunks come from a pool of two buffers (:meth:`buffer`): one is written while the
    other is filled, and a buffer goes back to the pool only once its bytes are out, so the
    file is byte for byte what writing each chunk in turn gives. The system's copy of the
    bytes into the file and numpy's casts both run without the interpreter's lock, on two
    cores. An error of the thread (a full disk) is raised to the caller, at its next write
    or at :meth:`close`.
    """

    def __init__(self, out: Any, shape: tuple[int, int, int], dtype: Any = "<f4") -> None:
        import queue
        import threading

        self.out = out
        self.todo: Any = queue.SimpleQueue()  # (bytes, its pool buffer or None); None: stop
        self.free: Any = queue.SimpleQueue()
        for _ in range(2):
            self.free.put(np.empty(shape, dtype))
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="retime-glb-writer", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while (item := self.todo.get()) is not None:
            data, buffer = item
            if self.error is None:
                try:
                    self.out.write(data)
                except BaseException as exc:  # raised in the caller's thread
                    self.error = exc
            if buffer is not None:
                self.free.put(buffer)  # even after an error: the caller may be waiting

    def buffer(self) -> np.ndarray:
        """A buffer of the pool, once its last bytes have been written."""
        return self.free.get()  # type: ignore[no-any-return]

    def write(self, data: Any, buffer: np.ndarray | None = None) -> None:
        """Write ``data`` after everything before it; ``buffer``: the pool's buffer that
        ``data`` is a view of, to reuse once written."""
        if self.error is not None:
            raise self.error
        self.todo.put((data, buffer))

    def close(self) -> None:
        """Wait until everything is written; raise the thread's error, if any."""
        self.todo.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error


def write_pieces(out: Any, pieces: Sequence[Bytes | Output], threads: int = 1) -> None:
    """Write buffer pieces in order; the new outputs among them a chunk at a time, runs of
    them from one :class:`_Outputs` together.

    With ``threads`` of 2 or more and at least :data:`BEHIND_BYTES` of new outputs of one
    shape, a thread writes while the next chunk is cast (:class:`_Behind`)."""
    outputs = [p for p in pieces if isinstance(p, Output)]
    shapes = {id(o.outputs): o.outputs for o in outputs}
    if threads >= 2 and len(shapes) == 1 and sum(map(len, outputs)) >= BEHIND_BYTES:
        behind = _Behind(out, outputs[0].outputs.buffer_shape(), outputs[0].outputs.dtype)
        try:
            _write_in_order(behind, pieces, behind.buffer)
        finally:
            behind.close()
        return
    _write_in_order(out, pieces, None)


def _write_in_order(
    out: Any, pieces: Sequence[Bytes | Output], buffers: Callable[[], np.ndarray] | None
) -> None:
    """:func:`write_pieces` to ``out``: a file, or a :class:`_Behind` and its pool of
    ``buffers``."""
    run: list[Output] = []

    def flush() -> None:
        if run:
            outputs = run[0].outputs
            for _, _, chunk in outputs.chunks([o.row for o in run], buffers):
                data = memoryview(chunk).cast("B")
                if buffers is None:
                    out.write(data)
                else:
                    out.write(data, chunk.base)
            run.clear()

    for piece in pieces:
        if isinstance(piece, Output):
            if run and piece.outputs is not run[0].outputs:
                flush()
            run.append(piece)
            continue
        flush()
        out.write(piece)
    flush()
