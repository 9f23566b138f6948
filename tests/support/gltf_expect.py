"""What a smoothed glTF output must satisfy, checked against its input.

:func:`check_roundtrip` asserts every property of ``dst`` = ``retime smooth src``: the same
channels and key times; each channel that ``smooth`` rewrites (:func:`smoothed_by_rule`) is
CUBICSPLINE with bit-identical key values and the tangents that retime's Hermite module
defines (:func:`expected_slopes`, the only piece of retime used here); every other channel,
and all JSON outside the animation data (:func:`canonical`), unchanged; and a tight buffer
layout (:func:`check_layout`). Files are read with the independent decoder
(:mod:`support.gltf_decode`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

from support.gltf_decode import (
    CUBIC,
    DTYPES,
    FLOAT,
    STEP,
    WIDTHS,
    Channel,
    Gltf,
    accessor_refs,
    accessor_signature,
    channels,
    load,
    view_holders,
    view_signature,
)


def smoothed_by_rule(ch: Channel, paths=("translation",), include_step: bool = False) -> bool:
    """Which channels ``smooth`` rewrites as CUBICSPLINE: those of the chosen ``paths``
    (never rotation), not STEP unless ``include_step``, with at least two keys, and not
    constant (every key the same value and, if cubic, every tangent zero: no tangent rule
    changes such a channel)."""
    return (
        ch.path in paths
        and ch.path != "rotation"
        and (ch.interpolation != STEP or include_step)
        and ch.keys >= 2
        and not constant(ch)
    )


def constant(ch: Channel) -> bool:
    """Whether every key of ``ch`` holds its first value (and a cubic one has no slope)."""
    values = ch.values.reshape(ch.keys, -1)
    if not (values == values[:1]).all():
        return False
    if ch.interpolation == CUBIC:
        return not (ch.in_tangents.any() or ch.out_tangents.any())
    return True


def expected_slopes(ch: Channel, **rule: Any) -> tuple[np.ndarray, np.ndarray]:
    """``hermite_slopes`` of a channel's keys (times and values as the file stores them);
    ``cyclic=True`` among ``rule`` for a loop's channel (:func:`loop_animations`)."""
    from retime.hermite import hermite_slopes

    return hermite_slopes(ch.times.astype(np.float64), ch.values, **rule)


#: How close a channel's last value must be to its first for its clip to close: the
#: default tolerances (docs/loops.md), rotations as an angle in radians.
CLOSES_WITHIN = {"rotation": np.radians(0.05), "weights": 1e-3}


def loop_animations(channels: dict[tuple[int, int], Channel]) -> set[int]:
    """The animations that are loops (docs/loops.md): every channel that moves ends where it
    begins, within :data:`CLOSES_WITHIN` (else 1e-4; ``q`` and ``-q`` one rotation), and all
    of them span the same time."""
    moving: dict[int, list[Channel]] = {}
    for ch in channels.values():
        values = ch.values.astype(np.float64)
        if ch.keys > 1 and not (values == values[:1]).all():
            moving.setdefault(ch.animation, []).append(ch)
    loops = set()
    for animation, group in moving.items():
        spans = {(float(ch.times[0]), float(ch.times[-1])) for ch in group}
        closed = True
        for ch in group:
            first, last = ch.values[0].astype(np.float64), ch.values[-1].astype(np.float64)
            if ch.path == "rotation":
                cos = abs(first @ last) / (np.linalg.norm(first) * np.linalg.norm(last))
                gap = 2 * np.arccos(min(1.0, cos))
            else:
                gap = np.linalg.norm(last - first)
            closed &= bool(gap <= CLOSES_WITHIN.get(ch.path, 1e-4))
        if closed and len(spans) == 1:
            loops.add(animation)
    return loops


def _gap(ch: Channel, a: np.ndarray, b: np.ndarray) -> float:
    """How far apart two values of ``ch`` are: an angle for rotations, else a distance."""
    if ch.path == "rotation":
        cos = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
        return float(2 * np.arccos(min(1.0, cos)))
    return float(np.linalg.norm(b - a))


def implied_animations(channels: dict[tuple[int, int], Channel]) -> dict[int, float]:
    """The animations that are loops whose closing key is implied (docs/loops.md), with their
    seam interval (the last interval): not loops of :func:`loop_animations`, all moving
    channels over one span, each closing within its tolerance or keyed at one interval (8
    keys or more) with the step from its last value on to its first no longer than its
    longest (plus the tolerance) and turning at most twice as sharply as between keys."""
    closed = loop_animations(channels)
    moving: dict[int, list[Channel]] = {}
    for ch in channels.values():
        values = ch.values.astype(np.float64)
        if ch.keys > 1 and not (values == values[:1]).all():
            moving.setdefault(ch.animation, []).append(ch)
    found = {}
    for animation, group in moving.items():
        spans = {(float(ch.times[0]), float(ch.times[-1])) for ch in group}
        if animation in closed or len(spans) != 1:
            continue
        ok = True
        for ch in group:
            v = ch.values.astype(np.float64)
            tol = CLOSES_WITHIN.get(ch.path, 1e-4)
            if _gap(ch, v[0], v[-1]) <= tol:
                continue
            gaps = np.diff(ch.times.astype(np.float64))
            if ch.keys < 8 or np.abs(gaps - np.median(gaps)).max() > 1e-3 * np.median(gaps):
                ok = False
                break
            if ch.path == "rotation":  # each quaternion on its predecessor's side, unit length
                for i in range(1, len(v)):
                    v[i] *= -1.0 if v[i] @ v[i - 1] < 0 else 1.0
                v /= np.linalg.norm(v, axis=1, keepdims=True)
            first = v[0] if ch.path != "rotation" or v[0] @ v[-1] >= 0 else -v[0]
            steps = [_gap(ch, v[i], v[i + 1]) for i in range(len(v) - 1)]
            d = np.diff(v, axis=0)
            turn = 2 * np.linalg.norm(np.diff(d, axis=0), axis=1).max()
            turn += (0.5 if ch.path == "rotation" else 1.0) * tol
            closing = first - v[-1]
            ok = (
                _gap(ch, v[-1], first) <= max(steps) + tol
                and np.linalg.norm(closing - d[-1]) <= turn
                and np.linalg.norm(d[0] - closing) <= turn
            )
            if not ok:
                break
        if ok:
            found[animation] = float(group[0].times[-1]) - float(group[0].times[-2])
    return found


# ---- references, waste and canonical JSON -------------------------------------------------------


def unreferenced(j: dict[str, Any]) -> dict[str, set[int]]:
    """Indices of accessors, buffer views and samplers nothing refers to."""
    used_acc = {holder[key] for holder, key in accessor_refs(j)}
    rest = {k: v for k, v in j.items() if k != "bufferViews"}
    used_views = {h["bufferView"] for h in view_holders(rest)}
    samplers = {
        (a, s)
        for a, anim in enumerate(j.get("animations", []))
        for s in range(len(anim.get("samplers", [])))
    }
    used_samplers = {
        (a, ch["sampler"])
        for a, anim in enumerate(j.get("animations", []))
        for ch in anim.get("channels", [])
    }
    return {
        "accessors": set(range(len(j.get("accessors", [])))) - used_acc,
        "bufferViews": set(range(len(j.get("bufferViews", [])))) - used_views,
        "samplers": samplers - used_samplers,
    }


def _union_length(ranges: list[tuple[int, int]]) -> int:
    total, end = 0, None
    for lo, hi in sorted(ranges):
        if end is None or lo > end:
            total += hi - lo
            end = hi
        elif hi > end:
            total += hi - end
            end = hi
    return total


def dead_view_bytes(g: Gltf) -> int:
    """Bytes inside buffer views that no accessor, sparse part or other holder reaches.

    Interleaved (``byteStride``) views are not counted: when one accessor of such a view is
    replaced, the others keep their bytes (and stride) where they were.
    """
    j = g.json
    ranges: dict[int, list[tuple[int, int]]] = {i: [] for i in range(len(j.get("bufferViews", [])))}
    for acc in j.get("accessors", []):
        dtype, width = DTYPES[acc["componentType"]], WIDTHS[acc["type"]]
        element = dtype.itemsize * width
        if "bufferView" in acc:
            view = j["bufferViews"][acc["bufferView"]]
            stride = view.get("byteStride", element)
            lo = acc.get("byteOffset", 0)
            ranges[acc["bufferView"]].append((lo, lo + stride * (acc["count"] - 1) + element))
        sparse = acc.get("sparse")
        if sparse:
            n = sparse["count"]
            idx = sparse["indices"]
            lo = idx.get("byteOffset", 0)
            size = DTYPES[idx["componentType"]].itemsize
            ranges[idx["bufferView"]].append((lo, lo + n * size))
            val = sparse["values"]
            lo = val.get("byteOffset", 0)
            ranges[val["bufferView"]].append((lo, lo + n * element))
    rest = {k: v for k, v in j.items() if k not in ("bufferViews", "accessors")}
    for holder in view_holders(rest):  # images, extensions: the whole view
        i = holder["bufferView"]
        ranges[i].append((0, j["bufferViews"][i]["byteLength"]))
    return sum(
        j["bufferViews"][i]["byteLength"] - _union_length(r)
        for i, r in ranges.items()
        if r and "byteStride" not in j["bufferViews"][i]
    )


def canonical(g: Gltf) -> dict[str, Any]:
    """The JSON with index references replaced by what they point at, and the parts that
    smoothing may legitimately change (sampler data, buffer layout, generator) left out.

    Equal canonical forms mean: meshes, skins, materials, images, nodes, scenes, cameras,
    extensions, extras, names and the mesh/skin/image data are all unchanged.
    """
    j = copy.deepcopy(g.json)
    for holder, key in list(accessor_refs({k: v for k, v in j.items() if k != "animations"})):
        holder[key] = {"accessor": accessor_signature(g, holder[key])}
    rest = {k: v for k, v in j.items() if k not in ("accessors", "bufferViews", "buffers")}
    for holder in list(view_holders(rest)):
        holder["bufferView"] = view_signature(g, holder["bufferView"])
    for anim in j.get("animations", []):
        samplers = anim.pop("samplers", [])
        anim["channels"] = [
            {
                **{k: v for k, v in ch.items() if k != "sampler"},
                "sampler": {
                    k: v
                    for k, v in samplers[ch["sampler"]].items()
                    if k not in ("input", "output", "interpolation")
                },
            }
            for ch in anim.get("channels", [])
        ]
    j.get("asset", {}).pop("generator", None)
    for image in j.get("images", []):
        uri = image.get("uri")
        if uri and not uri.startswith("data:") and "://" not in uri:
            image["uri"] = str((g.path.parent / unquote(uri)).resolve())
    buffers = j.pop("buffers", [])
    j["buffer0"] = {k: v for k, v in (buffers or [{}])[0].items() if k not in ("uri", "byteLength")}
    j.pop("accessors", None)
    j.pop("bufferViews", None)
    return j


# ---- the round-trip check -----------------------------------------------------------------------


@dataclass
class RoundTrip:
    """What :func:`check_roundtrip` found: which channels were smoothed, which kept."""

    src: Gltf
    dst: Gltf
    before: dict[tuple[int, int], Channel]
    after: dict[tuple[int, int], Channel]
    smoothed: list[tuple[int, int]]
    kept: list[tuple[int, int]]


def _assert_same_keys(a: Channel, b: Channel, where: str) -> None:
    assert (b.node, b.path) == (a.node, a.path), f"{where}: target changed"
    assert b.times.tobytes() == a.times.tobytes(), f"{where}: key times changed"


def check_roundtrip(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    paths: tuple[str, ...] = ("translation",),
    include_step: bool = False,
    orphans_ok: bool = False,
    **rule: Any,
) -> RoundTrip:
    """Every property required of ``dst`` = ``retime smooth src`` (raises AssertionError).

    ``rule`` holds the Hermite options (``rule``/``ends``/``continuity`` of ``hermite_slopes``)
    and ``loop`` (``auto``: the channels of a loop, :func:`loop_animations`, get the seam's
    tangent at their ends); ``orphans_ok`` tolerates unreferenced accessors (and the bytes
    they hold).
    """
    a, b = load(src), load(dst)
    before, after = channels(a), channels(b)
    mode = rule.pop("loop", "auto")
    loops = loop_animations(before) if mode == "auto" else set()
    implied = implied_animations(before) if mode != "off" else {}
    assert before.keys() == after.keys(), "channels added or removed"
    smoothed, kept = [], []
    for key, old in before.items():
        new = after[key]
        where = f"{Path(dst).name} animations[{key[0]}].channels[{key[1]}] ({old.path})"
        _assert_same_keys(old, new, where)
        assert accessor_signature(b, new.input) == accessor_signature(a, old.input), (
            f"{where}: input accessor changed"
        )
        if smoothed_by_rule(old, paths, include_step):
            smoothed.append(key)
            assert new.interpolation == CUBIC, f"{where}: not CUBICSPLINE"
            acc_old = b.json["accessors"][new.output]
            assert acc_old["componentType"] == FLOAT and not acc_old.get("normalized"), where
            assert "sparse" not in acc_old, where
            assert acc_old["type"] == a.json["accessors"][old.output]["type"], where
            per = 1 if old.interpolation == CUBIC else 3
            assert new.raw.size == old.raw.size * per, f"{where}: output count"
            if old.values_raw.dtype == np.float32:
                expected_values = old.values_raw
            else:  # normalised integers: their float value, as float32
                expected_values = old.values.astype("<f4")
            assert new.values_raw.tobytes() == expected_values.tobytes(), (
                f"{where}: key values are not bit-identical"
            )
            cyclic = mode == "on" or key[0] in loops or key[0] in implied
            seam = {"closing": implied[key[0]]} if key[0] in implied else {}
            want_in, want_out = expected_slopes(old, cyclic=cyclic, **seam, **rule)
            scale = max(1.0, float(np.abs(want_in).max()), float(np.abs(want_out).max()))
            for got, want, side in (
                (new.in_tangents, want_in, "in"),
                (new.out_tangents, want_out, "out"),
            ):
                np.testing.assert_allclose(
                    got, want, rtol=1e-6, atol=1e-6 * scale, err_msg=f"{where}: {side}-tangents"
                )
        else:
            kept.append(key)
            assert new.interpolation == old.interpolation, f"{where}: interpolation changed"
            assert new.raw.dtype == old.raw.dtype, f"{where}: output type changed"
            assert new.raw.tobytes() == old.raw.tobytes(), f"{where}: output data changed"
            assert accessor_signature(b, new.output) == accessor_signature(a, old.output), (
                f"{where}: output accessor changed"
            )

    assert canonical(b) == canonical(a), "JSON outside the animation data changed"
    gen_a = a.json["asset"].get("generator", "")
    gen_b = b.json["asset"].get("generator", "")
    assert gen_b == gen_a or (gen_b.startswith(gen_a) and "retime" in gen_b[len(gen_a) :]), (
        f"generator {gen_a!r} became {gen_b!r}"
    )
    if smoothed or Path(src).read_bytes() != Path(dst).read_bytes():
        # (with nothing changed, retime may copy the input: its layout is the input's own)
        check_layout(a, b, orphans_ok=orphans_ok)
    return RoundTrip(a, b, before, after, smoothed, kept)


def check_layout(a: Gltf, b: Gltf, *, orphans_ok: bool = False) -> None:
    """No unreferenced objects, no dead or gap bytes the input did not have, one tight buffer,
    the container that ``b``'s suffix asks for."""
    for kind, orphans in unreferenced(b.json).items():
        if orphans_ok and kind == "accessors":
            continue
        assert len(orphans) <= len(unreferenced(a.json)[kind]), f"unreferenced {kind}: {orphans}"
    j = b.json
    views = j.get("bufferViews", [])
    assert len(j.get("buffers", [])) == (1 if views else 0), "expected one buffer"
    if views:
        end = 0
        for view in sorted(views, key=lambda v: v.get("byteOffset", 0)):
            assert view["buffer"] == 0
            start = view.get("byteOffset", 0)
            assert start == end + (-end % 4), f"gap or overlap before {view} (end {end})"
            end = start + view["byteLength"]
        assert j["buffers"][0]["byteLength"] == end, "buffer is larger than its views"
        assert len(b.buffers[0]) == end + (-end % 4 if b.binary else 0)
    assert orphans_ok or dead_view_bytes(b) <= dead_view_bytes(a), (
        f"dead bytes inside buffer views: {dead_view_bytes(b)} (input {dead_view_bytes(a)})"
    )

    def duplicates(g: Gltf) -> int:
        signatures = Counter(
            json.dumps(accessor_signature(g, i), sort_keys=True)
            for i in range(len(g.json.get("accessors", [])))
        )
        return sum(n - 1 for n in signatures.values())

    assert duplicates(b) <= duplicates(a), "identical accessors written more than once"
    # Container: by the output suffix; a .gltf embeds its buffer iff the input embedded all.
    if b.path.suffix.lower() == ".glb":
        assert b.binary
        if views:
            assert "uri" not in j["buffers"][0] and b.bin_chunk is not None
    else:
        assert not b.binary
        if views:
            uri = j["buffers"][0]["uri"]
            embedded = bool(a.json.get("buffers")) and all(
                buf.get("uri", "").startswith("data:") for buf in a.json["buffers"]
            )
            if embedded:
                assert uri.startswith("data:"), "embedded input, external output"
            else:
                # STEM.<16 hex of its sha256>.bin: named by its content, beside the .gltf.
                data = (b.path.parent / unquote(uri)).read_bytes()
                digest = hashlib.sha256(data).hexdigest()[:16]
                assert unquote(uri) == f"{b.path.stem}.{digest}.bin", uri
                assert len(data) == j["buffers"][0]["byteLength"]
