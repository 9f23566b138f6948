"""Writing smoothed translate tracks back into USD, as baked samples or Hermite splines.

Where the opinions go:

- by default OUTPUT is the input's root layer with the smoothed opinions authored into it,
  in place (:func:`.layers.root_in_place`): whatever the writer reads of the composed stage
  it reads before the first edit. The layer of a ``.usdz`` is edited as a copy
  (:func:`.layers.root_copy`: USD edits no asset path inside a package), and so is a crate
  layer whose splines are written as text (:func:`_splines_as_text_from_crate`). Where the root
  layer already holds an op's winning opinion (at the prim, or inside one of its variants)
  it is replaced in place; where the animation comes from a weaker layer (a sublayer, a
  reference) a stronger opinion is added at the prim's path. The root layer's time codes
  are the stage's, so either way the times written are stage times and the composed result
  is the smoothed curve.
- with ``override``, OUTPUT is a new layer that sublayers the input
  (:func:`.layers.override_layer`) and holds only ``over`` opinions, at the same paths (an
  opinion in a variant of the root layer gets a stronger one in the same variant).

``samples`` bakes the curve (:func:`retime.hermite.evaluate`) at every frame between the
first and last key plus every key (:func:`.baking.bake_times`), keeping the op's precision;
``spline`` gives each axis a Ts Hermite spline, replacing a vector op by ``translateX/Y/Z``
ops at its place in ``xformOpOrder`` (refused for an op animated inside a variant whose
``xformOpOrder`` is authored outside it). The file format follows OUTPUT's suffix; a ``.usd``
keeps the input's encoding. Writing is atomic (:func:`retime._atomic.atomic_paths`).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from collections.abc import Set as AbstractSet
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Ar, Sdf, Usd, UsdUtils, Vt

from ..._atomic import atomic_paths, copy_into_place
from ...errors import RetimeError, opt
from ...hermite import evaluate
from ...hermite.warp import TimeWarp
from ...options import Limits
from ...plan import Plan, Scope
from ...track import CUBIC, LINEAR, STEP, Track
from ..base import Asset
from . import authoring, warping
from .baking import bake_counts, bake_times_stacked
from .layers import encoding, moves_paths, override_layer, root_copy, root_in_place
from .model import (
    DTYPES,
    INVERT,
    ArraySource,
    JointSource,
    MatrixSource,
    OpSource,
    UsdDocument,
    split_ops,
    split_token,
)
from .options import UsdOutput
from .package import Entry, read_entries, write_package
from .skeleton import ElementSource, SkelArrays
from .stage import guarded, quiet, root_spec_path
from .text import one_line

_VEC3_ARRAYS = {"double": Vt.Vec3dArray, "float": Vt.Vec3fArray, "half": Vt.Vec3hArray}
#: An orient op's samples: numpy's ``(x, y, z, w)`` rows are Gf's quaternions (imaginary, real).
_QUAT_ARRAYS = {"double": Vt.QuatdArray, "float": Vt.QuatfArray, "half": Vt.QuathArray}
_SCALAR_TYPES = {
    "double": Sdf.ValueTypeNames.Double,
    "float": Sdf.ValueTypeNames.Float,
    "half": Sdf.ValueTypeNames.Half,
}


#: Why a track whose output would equal its input is not written (every key already is a
#: baked sample), with what to do for a curve that matters.
UNCHANGED = (
    "unchanged: every key already is a baked sample ({opt:samples_per_frame} 2 or more bakes "
    "sub-frames, for motion blur; retime reduce finds the few keys behind them)"
)
#: Why a matrix op or a joint is not written as a spline.
SCALAR_SPLINES = (
    "USD splines hold single numbers, not matrices or joint arrays: only baked samples can "
    "hold this curve ({opt:usd_output} samples)"
)


#: Why an orient op is not written as a spline.
QUATERNION_SPLINES = (
    "USD splines hold single numbers, not quaternions: only time samples can hold this "
    "rotation ({opt:usd_output} samples)"
)


#: Why a SkelAnimation's joints are not retimed each by a warp of its own (``even`` per
#: joint): they share one array's sample times, and the joint rotations, which are no
#: tracks, would need the same warp. One warp of the rig or of the whole stage
#: (:attr:`retime.plan.Scope.RIG`, ``CLIP``) moves them all.
RETIMED_JOINTS = (
    "a skeleton joint: its SkelAnimation's joints share their times, so only one warp for "
    "all of them (its rig's, or the whole stage's) moves them"
)
#: Why a SkelAnimation's other arrays do not follow the warp: they share their sample times
#: with its joint translations, which are not written.
STILL_ARRAYS = (
    "kept as it is: its SkelAnimation's joint translations are not retimed, and its arrays "
    "share their times"
)


def leaves_alone(asset: Asset, plan: Plan, output: UsdOutput) -> list[str | None]:
    """Per changed track of ``plan``, why writing it would leave the stage's animation as it
    is, or why it cannot be written as asked; ``None`` for a track to write.

    Baked at the keys' own times (every key on the sample grid, nothing between them) a
    curve is its keys again: such a track is :data:`UNCHANGED`. USD has splines only for
    scalar attributes, so matrix ops and joint arrays are never splines
    (:data:`SCALAR_SPLINES`).
    """
    doc: UsdDocument = asset.document
    changed = plan.changed
    original = {id(t.source): t for t in asset.tracks}
    reasons: list[str | None] = [None] * len(changed)
    with guarded(doc.path, "cannot read USD"):  # what pxr prints stays off the terminal
        for i, (track, warp) in enumerate(zip(changed, plan.changed_warps(), strict=True)):
            if track.follows:  # an op moved with its prim's warp (warping), if it can be
                reasons[i] = warping.why_unmoved(doc, track, warp, asset.limits)
            elif (
                warp is not None
                and warp.scope is Scope.OBJECT
                and isinstance(track.source, JointSource)
            ):
                reasons[i] = RETIMED_JOINTS
    if output.usd_output == "spline":
        for i, track in enumerate(changed):
            if isinstance(track.source, MatrixSource | JointSource | ElementSource):
                reasons[i] = reasons[i] or SCALAR_SPLINES
            elif getattr(track.source, "kind", None) == "orient":
                reasons[i] = reasons[i] or QUATERNION_SPLINES
        _still_arrays(asset, changed, reasons)
        return reasons
    if output.keys_only:
        _shared_times(changed, reasons)
    spf = output.samples_per_frame
    candidates: dict[int, list[int]] = {}
    for i, track in enumerate(changed):
        old = original.get(id(track.source))
        if (
            not track.follows
            and old is not None
            and not getattr(track.source, "spline", False)
            and _same_keys(old, track)
        ):
            candidates.setdefault(track.keys, []).append(i)
    for count, members in candidates.items():
        # at most the keys on the grid (bake_counts counts them twice): no sample grid of a
        # hostile span is made here (the writer refuses it by its count)
        counts = bake_counts([changed[i].times for i in members], doc.frame, spf)
        members = [i for i, small in zip(members, counts <= 2 * count, strict=True) if small]
        if not members:
            continue
        keys = np.stack([changed[i].times for i in members])
        for rows, times, _ in bake_times_stacked(keys, doc.frame, spf):
            if times.shape[1] == count:
                for row in rows.tolist():
                    reasons[members[row]] = UNCHANGED
    _still_arrays(asset, changed, reasons)
    return reasons


#: Why a matrix op is not reduced to fewer time samples of its own (a SkelAnimation's
#: joints are, all together: :mod:`retime.operations.shared_samples`).
SHARED_TIMES = (
    "kept as it is: its sample times are shared (a matrix op's rotation and scale keep "
    "theirs), so fewer keys of its translation would be no fewer samples"
)
#: Why a matrix op's translation row is not written when its whole matrix is.
MATRIX_WHOLE = (
    "kept as it is: its matrix op is reduced as a whole (its transform track), rotation and "
    "scale with it"
)
#: Why held keys are not written as time samples.
HELD_SAMPLES = (
    "held (STEP) keys cannot be linearly interpolated time samples ({opt:usd_output} spline "
    "holds them)"
)


def _shared_times(changed: Sequence[Track], reasons: list[str | None]) -> None:
    """With ``keys_only`` (``reduce``'s fewest samples): the tracks whose keys cannot be
    their own samples, :data:`SHARED_TIMES` and :data:`HELD_SAMPLES`."""
    whole = {t.source.attr for t in changed if _whole(t)}
    for i, track in enumerate(changed):
        if _whole(track):
            continue
        if isinstance(track.source, MatrixSource) and track.source.attr in whole:
            reasons[i] = reasons[i] or MATRIX_WHOLE
        elif isinstance(track.source, MatrixSource):
            reasons[i] = reasons[i] or SHARED_TIMES
        elif track.interpolation == STEP:
            reasons[i] = reasons[i] or HELD_SAMPLES


def _whole(track: Track) -> bool:
    """Whether ``track`` is a matrix op's whole matrix (``reduce``'s fewest samples)."""
    return isinstance(track.source, MatrixSource) and track.source.whole


def _still_arrays(asset: Asset, changed: Sequence[Track], reasons: list[str | None]) -> None:
    """Give the arrays that follow a warp (rotations, scales, weights) of each SkelAnimation
    whose joint tracks are all left as they are the reason :data:`STILL_ARRAYS`: moved alone,
    they would no longer match the joint translations at any time (:mod:`.warping` leaves
    them alike)."""
    written = {
        t.source.array.prim
        for t, why in zip(changed, reasons, strict=True)
        if why is None and isinstance(t.source, JointSource)
    }
    still = warping.joint_animations(asset.tracks) - written
    for i, track in enumerate(changed):
        if track.follows and reasons[i] is None and track.target in still:
            reasons[i] = STILL_ARRAYS


def _same_keys(old: Track, new: Track) -> bool:
    """Whether ``new`` has the keys of ``old`` (an operation that keeps them passes the same
    arrays on: no comparison needed)."""
    return (old.key_times is new.key_times or np.array_equal(old.times, new.times)) and (
        old.key_values is new.key_values or np.array_equal(old.values, new.values)
    )


def write(asset: Asset, plan: Plan, dst: Path, output: UsdOutput) -> None:
    """Write the stage of ``asset`` with the changed tracks of ``plan`` to ``dst`` (see
    module doc).

    With nothing changed, the output is the input's own bytes, copied (nothing at all is
    written over the input itself) whenever that is the same stage: same encoding, no
    override layer asked for, and asset paths that resolve alike from ``dst``'s folder.
    """
    doc: UsdDocument = asset.document
    changed = plan.changed
    if output.override and _same_file(dst, doc.path):
        raise RetimeError(
            "an override layer sublayers the input: choose another output than the input",
            file=dst,
        )
    if not changed:
        # guarded: whether the paths move reads every asset path of the root layer, which in
        # a corrupt crate can be the first value read at all
        with guarded(doc.path, "cannot read USD"):
            copyable = _copyable(doc, dst, output)
        if copyable:
            with guarded(dst, "cannot write USD"):
                copy_into_place(doc.path, dst)
            return
    suffix = dst.suffix.lower()
    repack = suffix == ".usdz" and doc.is_package and not output.override
    # guarded: a full disk, a read-only folder or a failing pxr call is one clear error
    with guarded(dst, "cannot write USD"), atomic_paths(dst) as (tmp,), _scratch() as scratch:
        # Retimed prims' other xform ops (``even``), read before anything is authored.
        warps = plan.changed_warps()
        others = warping.collect(doc, asset.tracks, changed, warps, asset.limits)
        # The folder of the file the layer is saved as: its relative paths resolve from there.
        folder = scratch if suffix == ".usdz" else dst.parent
        with Sdf.ChangeBlock():  # the stage hears of the edits once, at the end
            if output.override:
                layer = override_layer(doc, folder)
            elif doc.is_package or _splines_as_text_from_crate(doc, dst, output):
                # USD refuses to edit asset paths in a package's layer: edit a copy of it
                layer = root_copy(doc, None if repack else folder)
            else:
                layer = root_in_place(doc, None if repack else folder)
            clocks = {id(t.source): w.clock for t, w in zip(changed, warps, strict=True) if w}
            author = _Author(doc, layer, not output.override, clocks, asset.limits)
            # a track that only follows a warp has no values: warping moves its op's own
            curves = [t for t in changed if not t.follows]
            if output.usd_output == "spline":
                author.splines(curves)
            else:
                author.bake(curves, output.samples_per_frame, output.keys_only)
            warping.author(layer, others)
        finite = author.finite
        if repack:
            _repack(layer, doc, scratch, tmp, finite)
        elif suffix == ".usdz":
            _package(layer, doc, scratch / f"{dst.stem}.usdc", tmp, asset.limits, finite)
        else:
            _export(layer, tmp, encoding(doc) if suffix == ".usd" else None, doc.path, finite)


class _Author:
    """Authors the smoothed opinions of one stage into one layer."""

    def __init__(
        self,
        doc: UsdDocument,
        layer: Sdf.Layer,
        into_root: bool,
        clocks: dict[int, TimeWarp] | None = None,
        limits: Limits | None = None,
    ) -> None:
        """``layer`` is the root layer or a copy of it (edit its opinions in place) or an override
        layer that sublayers it (add stronger opinions). ``clocks`` gives, by the ``id`` of the
        ``source`` of a track to author (the tracks authored may be copies, :meth:`_as_cubic`),
        the time warp that moved its keys (``even``)."""
        self.doc = doc
        self.layer = layer
        self.into_root = into_root
        self.clocks = clocks or {}
        self.limits = limits or Limits()
        self.order_edits: dict[str, dict[str, list[str]]] = {}
        # per joint array, its baked joints: (index, track, times, between, between_values)
        self.joints: dict[ArraySource, list[tuple[int, Track, Any, Any, Any]]] = {}
        # per SkelAnimation reduced to fewer shared samples, their times
        self.shared: dict[SkelArrays, np.ndarray] = {}
        #: attribute paths whose every time sample is at a finite time (see _author_samples)
        self.finite: set[Sdf.Path] = set()

    def path(self, source: OpSource, index: int) -> Sdf.Path:
        """Where to author ``source.attrs[index]``: at the path of the root layer's spec that
        holds its winning opinion, if it does, else at the composed path.

        The two differ inside a variant (``/Actor{motion=run}.xformOp:translate``); an
        override layer's spec at that path is the same variant's stronger opinion, so in
        both layers the other variants keep their own animation.
        """
        spec = source.root_specs[index]
        if not spec:
            return Sdf.Path(source.prim).AppendProperty(source.attrs[index])
        parsed = self.doc.spec_paths.get(spec)  # the reader's, not parsed again
        return parsed if parsed is not None else Sdf.Path(spec)

    def bake(
        self, tracks: Sequence[Track], samples_per_frame: int, keys_only: bool = False
    ) -> None:
        """Bake every track's curve on its own attribute(s), keys bit-exact.

        Tracks with the same number of keys and samples are done together: their sample
        times in whole-array steps (:func:`bake_times_stacked`), their curves by one
        :func:`evaluate`, between the keys only (at a key the curve is the key). The samples
        are then authored in the tracks' order, which is the order of new specs in the layer.
        With ``keys_only`` a LINEAR track's keys are its samples, without the frame grid:
        they are the fewest samples within tolerance already (``reduce``'s). Not for a
        joint, whose array's joints share their sample times, nor a matrix op, whose other
        rows keep theirs: those are sampled on the frame grid, on the LINEAR curve. But
        the joints of a SkelAnimation that ``reduce`` gave fewer shared samples
        (:mod:`retime.operations.shared_samples`) have them as their keys: every array of
        the animation is written at those times (:meth:`_write_shared`).
        """
        if keys_only:
            tracks = [t for t in tracks if not self._shares(t)]
        as_keys = [
            keys_only
            and t.interpolation == LINEAR
            and (_whole(t) or not isinstance(t.source, MatrixSource | JointSource))
            for t in tracks
        ]
        self._check_counts(
            [t for t, k in zip(tracks, as_keys, strict=True) if not k], samples_per_frame
        )
        tracks = [t if k else self._as_cubic(t) for t, k in zip(tracks, as_keys, strict=True)]
        stacks: dict[tuple[int, int], list[int]] = {}
        baked: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = [None] * len(tracks)
        for i, track in enumerate(tracks):
            if as_keys[i]:
                none = np.zeros(track.keys, dtype=bool)
                baked[i] = (track.times, none, np.empty((0, track.components)))
                continue
            stacks.setdefault((track.keys, track.components), []).append(i)
        for members in stacks.values():
            keys = np.stack([tracks[i].times for i in members])
            for rows, times, at_keys in bake_times_stacked(keys, self.doc.frame, samples_per_frame):
                batch = [tracks[members[row]] for row in rows]
                between = np.ones(times.shape, dtype=bool)
                np.put_along_axis(between, at_keys, False, axis=1)
                inner = times[between].reshape(len(rows), -1)
                if inner.shape[1]:
                    # huge keys or slopes overflow to inf: refused below, after the cast
                    with np.errstate(over="ignore", invalid="ignore"):
                        values, _ = evaluate(
                            keys[rows],
                            np.stack([t.values for t in batch]),
                            np.stack([t.in_slopes for t in batch]),
                            np.stack([t.out_slopes for t in batch]),
                            inner,
                        )
                else:
                    values = np.empty((len(rows), 0, batch[0].components))
                for row, row_times, row_between, row_values in zip(
                    rows, times, between, values, strict=True
                ):
                    baked[members[row]] = (row_times, row_between, row_values)
        for track, result, own in zip(tracks, baked, as_keys, strict=True):
            assert result is not None  # bake_times_stacked yields every row once
            self._samples(track, *result, new_keys=own)
        self._write_arrays()
        self._write_shared()

    def _shares(self, track: Track) -> bool:
        """Note the sample times of a track whose SkelAnimation ``reduce`` gave fewer shared
        samples (its LINEAR keys are them); whether it is one."""
        animation = getattr(track.source, "animation", None)
        if not isinstance(animation, SkelArrays) or track.interpolation != LINEAR:
            return False
        times = self.shared.setdefault(animation, track.times)
        assert np.array_equal(times, track.times)  # one set of times for the animation
        return True

    def _write_shared(self) -> None:
        """Author every animated array of each SkelAnimation of :attr:`shared` at its new
        sample times: its own samples there, bit for bit (the times are some of its own)."""
        for animation, times in self.shared.items():
            for array in animation.arrays:
                rows = np.searchsorted(array.times, times)
                assert np.array_equal(array.times[rows], times)
                stored = array.samples[rows].astype(DTYPES[array.precision])
                values = [_array_value(array.attr, array.precision, row) for row in stored]
                path = _attr_path(array.prim, array.attr, array.root_spec)
                self._author_samples(path, array.type_name, times, values, False)

    def _as_cubic(self, track: Track) -> Track:
        """``track`` as the cubic Hermite track of the same motion, for baking: LINEAR keys
        get their chords' slopes (``even`` warps a prim's other translate ops as they were).
        Held keys (a spline's, moved by ``even``) cannot be baked into samples, which the
        stage interpolates linearly."""
        if track.interpolation == CUBIC:
            return track
        if track.interpolation == STEP:
            raise RetimeError(
                f"held (STEP) keys cannot be baked into linearly interpolated samples (use "
                f"{opt('usd_output')} spline)",
                file=self.doc.path,
                where=_where(track),
            )
        chords = np.diff(track.values, axis=0) / np.diff(track.times)[:, None]
        ins = np.concatenate([np.zeros_like(chords[:1]), chords])
        outs = np.concatenate([chords, np.zeros_like(chords[:1])])
        return track.with_slopes(ins, outs)

    def _check_counts(self, tracks: Sequence[Track], samples_per_frame: int) -> None:
        """Refuse, before anything is allocated, a track that would bake more samples than
        :attr:`Limits.max_samples` (keys at 0 and 1e8, or a frame of a millionth of a time
        code, would be terabytes)."""
        limit = self.limits.max_samples
        counts = bake_counts([t.times for t in tracks], self.doc.frame, samples_per_frame)
        over = np.flatnonzero(counts > limit)
        if over.size:
            count = float(counts[over[0]])
            if math.isinf(count):
                amount = "an unbounded number of"
            else:  # keys far apart make counts of 300 digits: say them briefly
                amount = f"about {count:.0f}" if count < 1e15 else f"about {count:.3g}"
            raise RetimeError(
                f"baking would write {amount} samples, more than {opt('max_samples')} "
                f"({limit}); use fewer {opt('samples_per_frame')} or {opt('usd_output')} "
                "spline",
                file=self.doc.path,
                where=_where(tracks[over[0]]),
            )

    def _adds_only(self, track: Track, keys_in_root: bool) -> bool:
        """Whether the keys already are the samples of the specs authored into (not if an
        operation moved them: ``even``)."""
        return self.into_root and keys_in_root and id(track.source) not in self.clocks

    def _samples(
        self,
        track: Track,
        times: np.ndarray,
        between: np.ndarray,
        between_values: np.ndarray,
        new_keys: bool = False,
    ) -> None:
        """Author one track's baked samples, in the attribute's precision: ``times`` every
        sample time, ``between`` False at the keys, ``between_values`` the curve at the other
        times. A joint's samples wait for the other joints of its array
        (:meth:`_write_arrays`). ``new_keys``: the track's keys are not the spec's (a
        ``reduce``), so its samples replace the spec's."""
        source = track.source
        if isinstance(source, JointSource):
            self.joints.setdefault(source.array, []).append(
                (source.index, track, times, between, between_values)
            )
            return
        if not new_keys and self._adds_only(track, source.keys_in_root):
            # The spec holds exactly the keys: add the samples between them, so a track
            # keyed at every frame costs nothing (one SetTimeSample per sample is the
            # floor of Sdf authoring: docs/formats.md, "Sdf and Usd API speeds").
            if not between_values.size:
                return
            values, times, adds_only = between_values, times[between], True
        else:
            values = np.empty((times.size, track.components))
            values[~between], values[between] = track.values, between_values
            adds_only = False
        if isinstance(source, MatrixSource):
            self._matrix_samples(track, source, times, values, adds_only)
        else:
            self._op_samples(track, source, times, values, adds_only)

    def _op_samples(
        self, track: Track, source: OpSource, times: np.ndarray, values: np.ndarray, adds_only: bool
    ) -> None:
        """Samples of a translate op (or of each single-axis op)."""
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            values = values.astype(DTYPES[source.precision], copy=False)
        _check_finite(track, "baked values", values, self.doc.path)
        for index in range(len(source.attrs)):
            path = self.path(source, index)
            column = values[:, index] if source.single_axis else values
            samples = _sample_values(column, source.precision)
            self._author_samples(path, source.type_name, times, samples, adds_only)

    def _matrix_samples(
        self,
        track: Track,
        source: MatrixSource,
        times: np.ndarray,
        values: np.ndarray,
        adds_only: bool,
    ) -> None:
        """Samples of a matrix op: the matrices as USD interpolates them at ``times``, with
        the curve as their translation row, so rotation, scale and shear play as before (or,
        for its whole matrix, ``reduce``'s kept samples themselves)."""
        if source.whole:
            path = _attr_path(source.prim, source.attr, source.root_spec)
            samples = Vt.Matrix4dArray.FromNumpy(values.reshape(-1, 4, 4))
            self._author_samples(path, source.type_name, times, samples, adds_only)
            return
        # the other rows at the times they had (``even`` moved the keys through a warp)
        clock = self.clocks.get(id(track.source))
        at = times if clock is None else clock.inverse(times)
        matrices = as_interpolated(source.times, source.matrices, at, track.interpolation)
        matrices[:, 3, :3] = values
        _check_finite(track, "baked values", matrices, self.doc.path)
        path = _attr_path(source.prim, source.attr, source.root_spec)
        samples = Vt.Matrix4dArray.FromNumpy(matrices)
        self._author_samples(path, source.type_name, times, samples, adds_only)

    def _write_arrays(self) -> None:
        """Author each joint array whose joints were baked: at every sample time the whole
        array, the baked joints' curves in it and the other joints as USD interpolates them."""
        for array, joints in self.joints.items():
            _, first, times, between, _ = joints[0]
            adds_only = self._adds_only(first, array.keys_in_root)
            at = times[between] if adds_only else times
            # the other joints at the times they had (a warp of the whole stage moved them all)
            clock = self.clocks.get(id(first.source))
            was = at if clock is None else clock.inverse(at)
            samples = as_interpolated(array.times, array.samples, was, first.interpolation)
            for index, track, own_times, own_between, between_values in joints:
                # the joints of one array share their keys, so they share their sample times
                assert np.array_equal(own_times, times) and np.array_equal(own_between, between)
                if adds_only:
                    samples[:, index] = between_values
                else:
                    samples[~between, index], samples[between, index] = track.values, between_values
            if not at.size:
                continue
            with np.errstate(over="ignore", invalid="ignore"):  # checked just below
                stored = samples.astype(DTYPES[array.precision], copy=False)
            _check_finite(first, "baked values", stored, self.doc.path)
            vt_array = _VEC3_ARRAYS[array.precision]
            values = [vt_array.FromNumpy(row) for row in stored]
            path = _attr_path(array.prim, array.attr, array.root_spec)
            self._author_samples(path, array.type_name, at, values, adds_only)

    def _author_samples(
        self, path: Sdf.Path, type_name: str, times: np.ndarray, values: object, adds_only: bool
    ) -> None:
        """Author samples at ``path``: added between the keys its spec holds (``adds_only``),
        or replacing its samples. A path whose sample times are then all finite is noted in
        :attr:`finite`: the reader checked the keys and these times are checked here, so the
        check before a crate export need not read its times again."""
        if adds_only:
            authoring.add_samples(self.layer, path, times, values)
        else:
            spec_type = Sdf.ValueTypeNames.Find(type_name)
            authoring.set_samples(self.layer, path, spec_type, times, values)
        if np.isfinite(times).all():
            self.finite.add(path)

    def splines(self, tracks: Sequence[Track]) -> None:
        """Write every track as splines, then the ``xformOpOrder`` of prims that changed.

        Everything read from the composed stage (the axis op names in use, the variant and
        the current ``xformOpOrder`` of each prim) is read before the first edit: by default
        the splines are authored into the stage's own root layer, whose edits the stage
        would otherwise see as it goes (a copy of the layer cost a tenth of the run).
        """
        paths = [self._spline_paths(track) for track in tracks]
        orders = self._new_orders()
        for track, (spline_paths, replaced) in zip(tracks, paths, strict=True):
            if replaced is not None and self.into_root:
                authoring.remove_property(self.layer, replaced)
            self._spline(track, spline_paths)
        for path, order in orders:
            authoring.set_tokens(self.layer, path, order)

    def _spline_paths(self, track: Track) -> tuple[list[Sdf.Path], Sdf.Path | None]:
        """Where ``track``'s splines go, one path per axis, and the vector op they replace
        (``None`` for single-axis ops); refuses names in use and orders outside a variant."""
        source: OpSource = track.source
        if source.single_axis:
            return [self.path(source, index) for index in range(len(source.attrs))], None
        op_path = self.path(source, 0)
        prim = self.doc.stage.GetPrimAtPath(source.prim)
        names, order = self._axis_names(source, prim)
        owner = op_path.GetPrimOrPrimVariantSelectionPath()
        if owner.ContainsPrimVariantSelection():
            self._check_variant_order(source, owner, prim)
        self.order_edits.setdefault(source.prim, {})[source.attrs[0]] = order
        return [owner.AppendProperty(name) for name in names], op_path

    def _spline(self, track: Track, paths: Sequence[Sdf.Path]) -> None:
        """One Hermite spline per axis, at ``paths``."""
        source: OpSource = track.source
        type_name = _SCALAR_TYPES[source.precision]
        dtype = DTYPES[source.precision]
        cubic = track.interpolation == CUBIC  # LINEAR and STEP knots have no slopes
        in_s = track.in_slopes if cubic else np.zeros_like(track.values)
        out_s = track.out_slopes if cubic else in_s
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            for what, slopes in (("in-slopes", in_s), ("out-slopes", out_s)):
                _check_finite(track, what, slopes.astype(dtype), self.doc.path)
        for column, path in enumerate(paths):
            spline = authoring.hermite_spline(
                source.precision,
                track.times,
                track.values[:, column],
                in_s[:, column],
                out_s[:, column],
                track.interpolation,
                # a loop's splines repeat as the input's did, else from the first knot
                (source.loop or "reset") if track.loop else None,
            )
            authoring.set_spline(self.layer, path, type_name, spline)

    def _axis_names(self, source: OpSource, prim: Usd.Prim) -> tuple[list[str], list[str]]:
        """``xformOp:translate:sfx`` -> ``xformOp:translateX:sfx``... (``rotateXYZ`` ->
        ``rotateX/Y/Z``, ``scale`` -> ``scaleX/Y/Z``: :func:`.model.split_ops`), per
        component and in ``xformOpOrder``'s order, refusing names in use."""
        names, order = split_ops(source.attrs[0], source.kind)
        taken = set(prim.GetAuthoredPropertyNames())
        taken.update(prim.GetAttribute("xformOpOrder").Get() or ())
        for name in names:
            if name in taken:
                raise RetimeError(
                    f"cannot write {source.attrs[0]} as single-axis spline ops: {name} "
                    f"already exists (use {opt('usd_output')} samples)",
                    file=self.doc.path,
                    where=source.prim,
                )
        return names, order

    def _check_variant_order(self, source: OpSource, owner: Sdf.Path, prim: Usd.Prim) -> None:
        """Refuse to convert an op animated inside a variant whose ``xformOpOrder`` is not
        authored in that variant too: the new order would apply to the other variants,
        whose ops would then be missing."""
        order = root_spec_path(prim.GetAttribute("xformOpOrder"), self.doc.root)
        if order is None or order.GetPrimOrPrimVariantSelectionPath() != owner:
            variant = "=".join(owner.GetVariantSelection())
            raise RetimeError(
                f"{source.attrs[0]} is animated in variant {variant} "
                "but xformOpOrder is authored outside it: single-axis spline ops would change "
                f"the other variants (use {opt('usd_output')} samples)",
                file=self.doc.path,
                where=source.prim,
            )

    def _new_orders(self) -> list[tuple[Sdf.Path, list[str]]]:
        """Where and what to author as the ``xformOpOrder`` of every prim whose vector op
        becomes single-axis ops (read from the stage as it is)."""
        orders = []
        for prim_path, edits in self.order_edits.items():
            attr = self.doc.stage.GetPrimAtPath(prim_path).GetAttribute("xformOpOrder")
            path = root_spec_path(attr, self.doc.root) or attr.GetPath()
            order: list[str] = []
            for token in attr.Get():
                name, inverted = split_token(token)
                prefix = INVERT if inverted else ""
                order.extend(prefix + n for n in edits.get(name, [name]))
            orders.append((path, order))
        return orders


#: The Vt array of each SkelAnimation array other than the vectors, by precision.
_QUAT_ARRAYS = {"double": Vt.QuatdArray, "float": Vt.QuatfArray, "half": Vt.QuathArray}


def _array_value(attr: str, precision: str, row: np.ndarray) -> object:
    """One sample of a SkelAnimation array from ``(elements, components)`` numbers: vectors,
    quaternions from ``(x, y, z, w)`` (numpy's order of a Gf quaternion's memory), or one
    weight per blend shape."""
    if attr == "rotations":
        return _QUAT_ARRAYS[precision].FromNumpy(row)
    if attr == "blendShapeWeights":
        return Vt.FloatArray.FromNumpy(np.ascontiguousarray(row[:, 0]))
    return _VEC3_ARRAYS[precision].FromNumpy(row)


def _attr_path(prim: str, attr: str, root_spec: str | None) -> Sdf.Path:
    """Where to author ``prim.attr``: at the root layer's spec of its winning opinion if
    there is one (maybe inside a variant), else at the composed path."""
    return Sdf.Path(root_spec) if root_spec else Sdf.Path(prim).AppendProperty(attr)


def as_interpolated(
    keys: np.ndarray, samples: np.ndarray, times: np.ndarray, interpolation: str
) -> np.ndarray:
    """``samples`` (``(n, ...)`` at ``keys``) at ``times`` as USD interpolates them: linearly,
    component by component (``(1 - a) * v0 + a * v1``, as ``Usd_Lerp``), or held for a
    stage whose interpolation is held; clamped to the first and last sample."""
    right = np.clip(np.searchsorted(keys, times, side="right"), 1, max(keys.size - 1, 1))
    if keys.size == 1 or interpolation == STEP:
        index = np.clip(np.searchsorted(keys, times, side="right") - 1, 0, keys.size - 1)
        return samples[index].copy()
    left = right - 1
    alpha = np.clip((times - keys[left]) / (keys[right] - keys[left]), 0.0, 1.0)
    alpha = alpha.reshape(-1, *([1] * (samples.ndim - 1)))
    return (1.0 - alpha) * samples[left] + alpha * samples[right]


def _where(track: Track) -> str:
    """A track in an error: ``/Prim.xformOp:translate``."""
    return f"{track.target}.{track.label}"


def _check_finite(track: Track, what: str, values: np.ndarray, file: Path) -> None:
    """Refuse to write values that are not finite in the op's precision (a half overflows
    beyond 65504): the file would hold inf, which no reader can use."""
    if np.isfinite(values).all():
        return
    precision = track.source.precision
    largest = float(np.finfo(DTYPES[precision]).max)
    raise RetimeError(
        f"{what} are not finite in {precision} precision (beyond +-{largest:g}); "
        "the smoothed curve cannot be stored in this op",
        file=file,
        where=_where(track),
    )


def _sample_values(values: np.ndarray, precision: str) -> Iterable[object]:
    """Values to hand ``SetTimeSample``: Gf vectors (or quaternions) of the op's type, or
    plain floats."""
    if values.ndim == 1:
        return values.tolist()
    if values.shape[1] == 4:
        return _QUAT_ARRAYS[precision].FromNumpy(values)
    return _VEC3_ARRAYS[precision].FromNumpy(values)


@contextlib.contextmanager
def _scratch() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="retime-usd-") as name:
        yield Path(name)


def _same_file(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def _splines_as_text_from_crate(doc: UsdDocument, dst: Path, output: UsdOutput) -> bool:
    """Whether splines go from a crate (``.usdc``) root layer into a text file: pxr's text
    writer then takes 1.3 to 1.5 times as long on splines held in the crate layer's data as
    on the same splines in a copy of it (measured on 30,000 splines of 100 knots: 10.3 to
    11.8 s against 6.7 to 8.0 s, the copy 0.5 s), so these are written from a copy."""
    # (a .usd output keeps the input's encoding: crate here)
    return (
        output.usd_output == "spline" and dst.suffix.lower() == ".usda" and encoding(doc) == "usdc"
    )


def _copyable(doc: UsdDocument, dst: Path, output: UsdOutput) -> bool:
    """Whether the input's bytes at ``dst`` are the stage that writing it would give."""
    return (
        not output.override
        and dst.suffix.lower() == doc.path.suffix.lower()
        and not moves_paths(doc, dst.parent)
    )


def _export(
    layer: Sdf.Layer,
    path: Path,
    usd_encoding: str | None,
    source: Path,
    finite: AbstractSet[Sdf.Path] = frozenset(),
) -> None:
    """Save ``layer`` at ``path``, format by suffix (``usd_encoding`` for a ``.usd``).

    A crate (``.usdc``) layer with a time sample at a NaN time is refused first: the crate
    writer sorts sample times, NaN breaks the ordering, and the process crashes
    (``Sdf.Layer.Export`` segfaulted in most runs). ``finite``: attribute paths known to
    have finite sample times only, which that check skips.
    """
    crate = (usd_encoding or path.suffix.lower().lstrip(".")) == "usdc"
    if crate:
        check_sample_times(layer, source, finite)
    args = {"format": usd_encoding} if usd_encoding else {}
    with quiet() as diagnostics:
        if not layer.Export(str(path), comment="", args=args):
            raise RetimeError(f"USD could not write the layer{diagnostics.summary()}", file=path)


def check_sample_times(
    layer: Sdf.Layer, source: Path, finite: AbstractSet[Sdf.Path] = frozenset()
) -> None:
    """Refuse a layer holding a time sample at a non-finite time (see :func:`_export`).

    Every attribute spec is visited but those at the ``finite`` paths (whose times the
    caller knows): ``ListAllTimeSamples`` cannot be used, since a NaN time is lost when it
    is merged into one ordered set with the others.
    """
    bad: list[Sdf.Path] = []

    def visit(path: Sdf.Path) -> None:
        if bad or not path.IsPropertyPath() or path in finite:
            return
        if not layer.GetNumTimeSamplesForPath(path):
            return
        times = layer.ListTimeSamplesForPath(path)
        if not np.isfinite(np.fromiter(times, np.float64, len(times))).all():
            bad.append(path)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    if bad:
        raise RetimeError(
            "a time sample is at a non-finite time (NaN or inf), which USD cannot write "
            "to a .usdc file (write .usda, or fix the time)",
            file=source,
            where=str(bad[0]),
        )


def _repack(
    layer: Sdf.Layer, doc: UsdDocument, scratch: Path, tmp: Path, finite: AbstractSet[Sdf.Path]
) -> None:
    """The input package with its root layer replaced; every other file byte for byte."""
    entries = read_entries(doc.path)
    root = entries[0]
    written = scratch / Path(root.name).name
    usd_encoding = encoding(doc) if written.suffix.lower() == ".usd" else None
    _export(layer, written, usd_encoding, doc.path, finite)
    write_package([Entry(root.name, written.read_bytes()), *entries[1:]], tmp)


def _package(
    layer: Sdf.Layer,
    doc: UsdDocument,
    root: Path,
    tmp: Path,
    limits: Limits,
    finite: AbstractSet[Sdf.Path],
) -> None:
    """A new package of ``layer`` and everything it depends on (``CreateNewUsdzPackage``
    collects and re-points them), rewritten with fixed timestamps for repeatable bytes.

    Only files inside the input's folder tree are packaged (:func:`check_dependencies`).
    """
    _export(layer, root, None, doc.path, finite)
    layers = check_dependencies(root, doc.path, limits)
    for dependency in layers:  # re-exported by the packager when it re-points their paths
        if dependency.GetFileFormat().formatId == "usdc" or dependency.realPath.endswith(".usdc"):
            check_sample_times(dependency, doc.path)
    packaged = root.with_suffix(".usdz")
    with quiet() as diagnostics:
        if not UsdUtils.CreateNewUsdzPackage(str(root), str(packaged)):
            message = f"USD could not build the .usdz package{diagnostics.summary()}"
            raise RetimeError(message, file=tmp)
    write_package(read_entries(packaged), tmp)


#: How many outside files an error names before it says how many more there are.
_NAMED_FILES = 3


def check_dependencies(root: Path, source: Path, limits: Limits) -> list[Sdf.Layer]:
    """The layers a package of ``root`` would hold, refusing files outside the input's folder.

    ``CreateNewUsdzPackage`` copies every file the layers name (sublayers, references,
    payloads, asset-valued attributes: ``@/etc/passwd@`` too) into the package, so a package
    built from a file from anywhere could carry any file of this machine. A dependency is
    inside when its real path (symlinks resolved; the package itself, for a file inside a
    ``.usdz``) lies in the folder of ``source`` or below; others are an error unless
    :attr:`Limits.allow_outside_paths`.
    """
    layers, assets, _unresolved = UsdUtils.ComputeAllDependencies(str(root))
    deps = [layer for layer in layers if not _same_file(Path(layer.realPath or root), root)]
    if limits.allow_outside_paths:
        return deps
    top = source.parent.resolve()
    paths = [layer.realPath for layer in deps if layer.realPath] + [str(a) for a in assets]
    outside: list[str] = []
    for path in paths:
        outer = Ar.SplitPackageRelativePathOuter(path)[0]
        real = Path(os.path.realpath(outer))
        if not real.is_relative_to(top) and path not in outside:
            outside.append(path)
    if outside:
        shown = ", ".join(one_line(p, 120) for p in outside[:_NAMED_FILES])
        more = len(outside) - _NAMED_FILES
        rest = f" and {more} more" if more > 0 else ""
        raise RetimeError(
            f"the .usdz package would include files outside {one_line(str(top), 120)}: "
            f"{shown}{rest} (use {opt('allow_outside_paths')} to package them)",
            file=source,
        )
    return deps
