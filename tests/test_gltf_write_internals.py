"""The glTF writer's fast paths against the plain definitions they replace.

The writer edits the JSON copy-on-write, finds the objects that name buffer views in one
walk, builds every new sampler output as float32 in one pass and encodes with the standard
encoder until it reaches the recursion limit. Each is checked here against the slow, obvious
version on random data, and the input's JSON is checked to be unchanged by a write.
"""

from __future__ import annotations

import io
import json
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import BOX_GLB, FOX_GLB, MADE, MODELS
from support.gltf_synthetic import SYNTHETIC

from retime.errors import RetimeError
from retime.formats import read
from retime.formats.gltf import jsontree, stream
from retime.formats.gltf.builder import Builder, Holder
from retime.formats.gltf.reader import ChannelSource
from retime.operations import operation
from retime.options import ReduceOptions, SmoothOptions
from retime.track import CUBIC, LINEAR, STEP, Track

# ---- the input's JSON is never changed ---------------------------------------------------


def _inputs(tmp_path: Path) -> list[Path]:
    tmp_path.mkdir(parents=True, exist_ok=True)
    made = [make(tmp_path / name) for name, make in SYNTHETIC.items()]
    return [
        *made,
        BOX_GLB,
        FOX_GLB,
        MADE / "every_channel.gltf",
        MODELS / "SimpleSparseAccessor" / "glTF-Embedded" / "SimpleSparseAccessor.gltf",
        MODELS / "AnimatedMorphCube" / "glTF-Quantized" / "AnimatedMorphCube.gltf",
    ]


@pytest.mark.parametrize("op", ["smooth", "reduce"])
def test_a_write_leaves_the_input_json_as_it_was(tmp_path: Path, op: str) -> None:
    options = SmoothOptions(paths=("translation", "scale", "weights"), include_step=True)
    chosen = options if op == "smooth" else ReduceOptions()
    changed = 0
    for src in _inputs(tmp_path / "in"):
        fmt, asset = read(src)
        before = json.dumps(asset.document.json)
        plan = operation(op).plan(asset.tracks, chosen)
        changed += bool(plan.changed)
        written = []
        for i, suffix in enumerate((".glb", ".gltf", ".glb")):
            dst = tmp_path / op / f"{src.stem}_{i}{suffix}"
            fmt.write(asset, plan, dst, None)
            assert json.dumps(asset.document.json) == before, (src, suffix)
            written.append(dst.read_bytes())
        assert written[0] == written[2], src  # a second write of the same asset: the same
    # reduce leaves the small synthetic files as they are (every_channel.gltf's tracks share
    # their key times: a reduced one would make the file larger)
    assert changed >= 2


# ---- the objects that name a buffer view ------------------------------------------------


def _holders_by_walking(gltf: dict[str, Any]) -> list[int]:
    """The definition: ids of every object with an int ``bufferView``, found by
    :func:`jsontree.walk` of the JSON without its buffer views."""
    top = {k: v for k, v in gltf.items() if k != "bufferViews"}
    return [
        id(gltf) if node is top else id(node)
        for node in jsontree.walk(top)
        if isinstance(node, dict) and isinstance(node.get("bufferView"), int)
    ]


def _random_tree(rng: np.random.Generator, depth: int) -> Any:
    roll = rng.random()
    if depth == 0 or roll < 0.3:
        return [1, 2.5, "bufferView", None, True][rng.integers(5)]
    if roll < 0.6:
        return [_random_tree(rng, depth - 1) for _ in range(rng.integers(4))]
    node: dict[str, Any] = {f"k{i}": _random_tree(rng, depth - 1) for i in range(rng.integers(4))}
    if rng.random() < 0.4:
        node["bufferView"] = [3, True, "2", 1.0, None][rng.integers(5)]
    return node


class _Doc:
    """Enough of a document for the builder: its JSON and no buffers."""

    def __init__(self, gltf: dict[str, Any]) -> None:
        self.json, self.buffers = gltf, []


@pytest.mark.parametrize("seed", range(40))
def test_holders_are_those_a_walk_finds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    gltf = {f"top{i}": _random_tree(rng, 6) for i in range(4)}
    gltf["accessors"] = [{"bufferView": 0, "extras": _random_tree(rng, 4)} for _ in range(3)]
    gltf["bufferViews"] = [{"bufferView": 1}]  # never a holder: the views themselves
    if seed % 3 == 0:
        gltf["bufferView"] = 7  # the top level holds one too
    builder = Builder(_Doc(gltf))  # type: ignore[arg-type]
    found = [id(_resolve(builder, h)) for h in builder.holders()]
    assert sorted(found) == sorted(_holders_by_walking(builder.gltf))
    assert json.dumps(builder.gltf) == json.dumps(gltf)  # copies, where they are, of the same


def _resolve(builder: Builder, holder: Holder) -> Any:
    return builder.lookup(holder) if isinstance(holder, tuple) else holder


def test_only_the_writer_s_own_objects_are_edited_in_place() -> None:
    gltf: dict[str, Any] = {
        "accessors": [{"bufferView": 0, "sparse": {"indices": {"bufferView": 1}}}],
        "images": [{"bufferView": 2}],
        "extensions": {"X": {"bufferView": 3}},
        "bufferViews": [],
    }
    original = json.dumps(gltf)
    builder = Builder(_Doc(gltf))  # type: ignore[arg-type]
    holders = builder.holders()
    objects = [h for h in holders if isinstance(h, dict)]
    paths = sorted(h for h in holders if isinstance(h, tuple))
    assert objects == [builder.gltf["accessors"][0]]  # its own copy
    assert objects[0] is not gltf["accessors"][0]
    assert paths == [("accessors", 0, "sparse", "indices"), ("extensions", "X"), ("images", 0)]
    for path in paths:
        builder.writable(path)["bufferView"] = 9
    assert json.dumps(gltf) == original
    assert builder.gltf["extensions"]["X"] == {"bufferView": 9}
    assert builder.gltf["accessors"][0]["sparse"]["indices"] == {"bufferView": 9}


def test_holders_deeper_than_python_recurses() -> None:
    deep: Any = {"bufferView": 0}
    for _ in range(3 * sys.getrecursionlimit()):
        deep = [deep]
    gltf = {"extras": deep, "bufferViews": []}
    builder = Builder(_Doc(gltf))  # type: ignore[arg-type]
    (holder,) = builder.holders()
    assert isinstance(holder, tuple) and len(holder) == 3 * sys.getrecursionlimit() + 1
    builder.writable(holder)["bufferView"] = 1
    assert builder.lookup(holder) == {"bufferView": 1}
    assert jsontree.dumps(gltf).count('{"bufferView":0}') == 1  # the input's, unchanged


# ---- sampler outputs as float32 -----------------------------------------------------------


def _payload_by_stacking(track: Track) -> bytes:
    """The definition: in-tangent, value, out-tangent per key (or the values), as float32."""
    if track.interpolation == CUBIC:
        keyed = np.stack([track.in_slopes, track.values, track.out_slopes], axis=1)
    else:
        keyed = track.values[:, None]
    with np.errstate(over="ignore", invalid="ignore"):
        return keyed.astype("<f4").tobytes()


def _track(rng: np.random.Generator, i: int, keys: int, width: int, kind: str) -> Track:
    values = rng.normal(0, 10.0 ** rng.integers(-3, 30), (keys, width))
    slopes = (
        None if kind != CUBIC else rng.normal(0, 10.0 ** rng.integers(-3, 30), (2, keys, width))
    )
    return Track(
        target=f"n{i}",
        path="translation",
        times=np.arange(keys, dtype=np.float64),
        values=values,
        interpolation=kind,
        in_slopes=None if slopes is None else slopes[0],
        out_slopes=None if slopes is None else slopes[1],
        source=ChannelSource(0, i, i, 0, 1, i),
    )


def _written(outputs: list[stream.Output]) -> bytes:
    out = io.BytesIO()
    stream.write_pieces(out, outputs)
    return out.getvalue()


@pytest.mark.parametrize("chunk", [stream.CHUNK_KEYS, 7])
@pytest.mark.parametrize("seed", range(20))
def test_outputs_are_the_float32_stack_of_each_track(
    monkeypatch: pytest.MonkeyPatch, seed: int, chunk: int
) -> None:
    """Whole tracks a chunk at a time, and long tracks' keys a chunk at a time."""
    monkeypatch.setattr(stream, "CHUNK_KEYS", chunk)
    rng = np.random.default_rng(seed)
    shapes = [(int(rng.integers(1, 40)), int(rng.integers(1, 5))) for _ in range(4)]
    tracks = [
        _track(rng, i, *shapes[rng.integers(len(shapes))], [CUBIC, LINEAR, STEP][rng.integers(3)])
        for i in range(30)
    ]
    for t in tracks:  # finite as float32: below its largest number
        for a in (t.values, t.in_slopes, t.out_slopes):
            if a is not None:
                np.clip(a, -3e38, 3e38, out=a)
    outputs = stream.make_outputs(_Doc({}), tracks)  # type: ignore[arg-type]
    for track, output in zip(tracks, outputs, strict=True):
        assert len(output) == len(_payload_by_stacking(track))
        assert _written([output]) == _payload_by_stacking(track)
    order = rng.permutation(len(tracks))  # runs of one shape, rows in any order
    expected = b"".join(_payload_by_stacking(tracks[i]) for i in order)
    assert _written([outputs[i] for i in order]) == expected


@pytest.mark.parametrize("chunk", [stream.CHUNK_KEYS, 4])
def test_outputs_refuse_the_first_track_not_finite_as_float32(
    monkeypatch: pytest.MonkeyPatch, chunk: int
) -> None:
    monkeypatch.setattr(stream, "CHUNK_KEYS", chunk)
    rng = np.random.default_rng(0)
    tracks = [_track(rng, i, 6, 3, CUBIC) for i in range(5)]
    for t in tracks:
        for a in (t.values, t.in_slopes, t.out_slopes):
            np.clip(a, -1.0, 1.0, out=a)
    tracks[3].out_slopes[4, 1] = 1e39  # finite in float64, infinite in float32
    tracks[1].in_slopes[2, 0] = -1e40
    tracks.append(_track(rng, 5, 9, 2, LINEAR))  # another shape, later: not the first
    tracks[5].values[0, 0] = 1e39
    path = Path("x.glb")

    class Doc(_Doc):
        def error(self, message: str, where: str | None = None) -> RetimeError:
            return RetimeError(message, file=path, where=where)

    with pytest.raises(RetimeError) as caught:
        stream.make_outputs(Doc({}), tracks)  # type: ignore[arg-type]
    assert "n1 translation at key 2 (t=2)" in str(caught.value)
    assert "samplers[1]" in str(caught.value)
    tracks[1].in_slopes[2, 0] = 0.0
    tracks[1].values[5, 2] = np.inf  # a later key, in a later chunk if chunks are small
    with pytest.raises(RetimeError, match=r"n1 translation at key 5 \(t=5\)"):
        stream.make_outputs(Doc({}), tracks)  # type: ignore[arg-type]


@pytest.mark.parametrize("chunk", [stream.CHUNK_KEYS, 4])
@pytest.mark.parametrize("values_type", [np.float32, np.float64])
def test_float32_outputs_are_checked_where_they_are(
    monkeypatch: pytest.MonkeyPatch, chunk: int, values_type: type
) -> None:
    """Tracks longer than a chunk whose parts are all float32 (smoothed glTF tracks: the
    file's keys, slopes at float32) are checked without the interleaving copy: the same
    bytes, and the same first key refused, as through the chunks."""
    monkeypatch.setattr(stream, "CHUNK_KEYS", chunk)
    rng = np.random.default_rng(1)
    n = 2 * chunk + 3
    tracks = []
    for i in range(4):
        t = _track(rng, i, n, 3, CUBIC)
        tracks.append(
            Track(
                target=t.target,
                path=t.path,
                times=t.times.astype(np.float32),
                values=np.clip(t.values, -1, 1).astype(values_type),
                interpolation=CUBIC,
                in_slopes=np.clip(t.in_slopes, -1, 1).astype(np.float32),
                out_slopes=np.clip(t.out_slopes, -1, 1).astype(np.float32),
                source=t.source,
            )
        )
    outputs = stream.make_outputs(_Doc({}), tracks)  # type: ignore[arg-type]
    assert _written(outputs) == b"".join(map(_payload_by_stacking, tracks))
    path = Path("x.glb")

    class Doc(_Doc):
        def error(self, message: str, where: str | None = None) -> RetimeError:
            return RetimeError(message, file=path, where=where)

    tracks[2].out_slopes[n - 2, 1] = np.inf
    tracks[1].in_slopes[n - 1, 0] = -np.inf  # the last key of a later chunk
    tracks[1].out_slopes[chunk + 1, 2] = np.nan  # an earlier key of that track
    with pytest.raises(RetimeError) as caught:
        stream.make_outputs(Doc({}), tracks)  # type: ignore[arg-type]
    assert f"n1 translation at key {chunk + 1} (t={chunk + 1})" in str(caught.value)
    assert "samplers[1]" in str(caught.value)


def _long_outputs(chunk: int, tracks: int = 3) -> list[stream.Output]:
    rng = np.random.default_rng(2)
    made = []
    for i in range(tracks):
        t = _track(rng, i, 5 * chunk + 2, 3, CUBIC)
        for a in (t.values, t.in_slopes, t.out_slopes):
            np.clip(a, -1.0, 1.0, out=a)
        made.append(t)
    return stream.make_outputs(_Doc({}), made)  # type: ignore[arg-type]


@pytest.mark.parametrize("chunk", [stream.CHUNK_KEYS, 3])
def test_written_behind_is_written_in_turn(monkeypatch: pytest.MonkeyPatch, chunk: int) -> None:
    """A thread writing while the next chunk is cast writes the very bytes of writing each
    piece in turn, in their order; one job thread, or too few bytes, start no thread."""
    monkeypatch.setattr(stream, "CHUNK_KEYS", chunk)
    monkeypatch.setattr(stream, "BEHIND_BYTES", 1)
    outputs = _long_outputs(chunk)
    pieces = [b"head", outputs[2], memoryview(b"mid"), outputs[0], outputs[1], b"tail"]
    started: list[int] = []
    real = stream._Behind

    class Counted(real):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any) -> None:
            started.append(1)
            super().__init__(*args)

    monkeypatch.setattr(stream, "_Behind", Counted)
    in_turn, behind = io.BytesIO(), io.BytesIO()
    stream.write_pieces(in_turn, pieces, threads=1)
    assert started == []
    stream.write_pieces(behind, pieces, threads=2)
    assert started == [1]
    assert behind.getvalue() == in_turn.getvalue()
    assert in_turn.getvalue().startswith(b"head") and in_turn.getvalue().endswith(b"tail")
    monkeypatch.setattr(stream, "BEHIND_BYTES", 1 << 40)
    stream.write_pieces(io.BytesIO(), pieces, threads=2)
    assert started == [1]


def test_an_error_writing_behind_is_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stream, "CHUNK_KEYS", 3)
    monkeypatch.setattr(stream, "BEHIND_BYTES", 1)
    outputs = _long_outputs(3)

    class Full(io.BytesIO):
        def write(self, data: Any) -> int:
            if self.tell() > 100:
                raise OSError(28, "No space left on device")
            return super().write(data)

    with pytest.raises(OSError, match="No space left"):
        stream.write_pieces(Full(), [b"head", *outputs], threads=2)


# ---- encoding at any depth --------------------------------------------------------------


def _dumps_with_room(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` on a thread with a large stack and a high recursion limit."""
    out: dict[str, str] = {}
    old_limit, old_stack = sys.getrecursionlimit(), threading.stack_size()
    sys.setrecursionlimit(100_000)
    threading.stack_size(512 * 1024 * 1024)
    try:
        thread = threading.Thread(target=lambda: out.update(text=json.dumps(value, **kwargs)))
        thread.start()
        thread.join()
    finally:
        threading.stack_size(old_stack)
        sys.setrecursionlimit(old_limit)
    return out["text"]


@pytest.mark.parametrize("indent", [None, 2])
def test_dumps_falls_back_past_the_recursion_limit(indent: int | None) -> None:
    deep: Any = ["bottom", 1.5, None]
    for i in range(2 * sys.getrecursionlimit()):
        deep = [deep, i] if i % 2 else {"level": deep, "é": "\ud800" if i == 7 else "x"}
    separators = (",", ":") if indent is None else None
    for ascii in (False, True):
        expected = _dumps_with_room(deep, indent=indent, separators=separators, ensure_ascii=ascii)
        assert jsontree.dumps(deep, indent, ascii=ascii) == expected


def test_dumps_is_json_dumps_on_a_shallow_tree() -> None:
    rng = np.random.default_rng(3)
    tree = {f"k{i}": _random_tree(rng, 5) for i in range(20)}
    assert jsontree.dumps(tree) == json.dumps(tree, separators=(",", ":"), ensure_ascii=False)
    assert jsontree.dumps(tree, 2) == json.dumps(tree, indent=2, ensure_ascii=False)
    assert jsontree._dumps_deep(tree, 2, False) == json.dumps(tree, indent=2, ensure_ascii=False)
