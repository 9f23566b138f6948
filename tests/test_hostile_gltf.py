"""Hostile glTF input: each test is a defect found by fuzzing, with the small file it needs.

Every refusal is checked the same way (:func:`assert_refused`): exit 1 (2 for usage), one
``retime: error: FILE: ...`` line and no traceback, no output and no temporary left, and
every file under the test's folder (the input, its buffers, any victim) exactly as it was.
Kills and races are staged in a child Python (:data:`STAGED`) that wraps ``os.replace``, the
one call that publishes a file, so the moment between two renames can be hit on purpose.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import os
import re
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import BOX_GLTF, MADE, USD_MADE
from support import gltf_decode as dec
from support import node_tools
from support.cli import ERROR_PREFIX, assert_no_traceback, error_lines, retime
from support.cli import temp_leftovers as temps
from support.gltf_builder import Builder

import retime as api
from retime.errors import RetimeError

#: The deepest JSON retime reads (docs/safety.md; retime.formats.gltf.jsontree.MAX_DEPTH).
MAX_JSON_DEPTH = 10_000
KEYS = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [3, 1, 0]]
BUFFER_NAME = re.compile(r"(?P<stem>.+)\.[0-9a-f]{16}\.bin")


def scene(
    folder: Path,
    name: str = "scene.gltf",
    *,
    times: Any = (0, 1, 2, 3),
    uri: str | None = None,
    write_bin: bool = True,
) -> Path:
    """A .gltf with one node moved by a four-key LINEAR translation, and its buffer file
    (``uri``, default ``STEM.bin``) beside it unless told otherwise."""
    folder.mkdir(parents=True, exist_ok=True)
    b = Builder()
    t = b.add(np.asarray(times, "<f4"), "SCALAR", bounds=True)
    v = b.add(np.asarray(KEYS, "<f4"))
    body = {
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "Mover"}],
        "animations": [
            {
                "samplers": [{"input": t, "output": v}],
                "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
            }
        ],
    }
    uri = uri or Path(name).stem + ".bin"
    if write_bin:
        (folder / uri).write_bytes(b.binary())
    path = folder / name
    path.write_text(json.dumps(b.document(body, "hostile", uri), indent=1))
    return path


def snapshot(root: Path) -> dict[str, Any]:
    """Every entry under ``root``: a file's mode, mtime and sha256, a folder, a symlink's
    target; a FIFO or device only by its mode (reading one would block or never end)."""
    state: dict[str, Any] = {}
    for p in sorted(root.rglob("*")):
        info = p.lstat()
        rel = p.relative_to(root).as_posix()
        if stat.S_ISLNK(info.st_mode):
            state[rel] = ("link", os.readlink(p))
        elif stat.S_ISREG(info.st_mode):
            digest = hashlib.sha256(p.read_bytes()).hexdigest()
            state[rel] = (info.st_mode, info.st_mtime_ns, info.st_ino, digest)
        else:
            state[rel] = ("special", info.st_mode)
    return state


def edit(path: Path, change: Any) -> Path:
    """Rewrite the JSON of ``path`` with ``change(doc)`` applied."""
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))
    return path


def assert_refused(
    proc: subprocess.CompletedProcess[str],
    file: Path,
    root: Path,
    before: dict[str, Any],
    *words: str,
    code: int = 1,
) -> str:
    """The refusal as the brief has it; ``before`` is ``snapshot(root)`` before the run."""
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    assert_no_traceback(proc)
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    (line,) = lines
    assert line.startswith(f"{ERROR_PREFIX}{file}"), line
    for word in words:
        assert word in line, (word, line)
    assert snapshot(root) == before  # nothing written, nothing left, nothing changed
    assert not temps(root)
    return line


def limited(*args: object, memory: int = 3 << 30, timeout: float = 60) -> Any:
    """``retime ARGS`` with its address space capped, so an allocation of gigabytes fails
    fast (unfixed, as an ``unexpected MemoryError``) instead of swapping the machine."""

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    exe = shutil.which("retime")
    assert exe, "the retime console script is not on PATH"
    return subprocess.run(
        [exe, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=cap,
        check=False,
    )


# ---- 1 and 3: buffers are read only from the asset's folder tree --------------------------


@pytest.mark.parametrize("how", ["dotdot", "absolute"])
def test_in_place_never_overwrites_a_buffer_outside_the_asset(tmp_path: Path, how: str) -> None:
    """The buffer uri names a file outside the asset: unfixed, ``--in-place`` replaced it."""
    victim = tmp_path / "victim.txt"
    src = scene(tmp_path / "asset", uri="../victim.txt")  # its buffer written as the victim
    assert victim.is_file()
    if how == "absolute":
        edit(src, lambda d: d["buffers"][0].update(uri=str(victim)))
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "--in-place")
    line = assert_refused(proc, src, tmp_path, before, "buffers[0]", "outside", "victim.txt")
    assert "--allow-outside-paths" in line


def test_allowed_outside_buffer_is_read_but_never_written(tmp_path: Path) -> None:
    """With --allow-outside-paths the outside buffer is read; in place the .gltf still gets a
    buffer file of its own beside it, and the outside file is left as it was."""
    src = scene(tmp_path / "asset", uri="../victim.bin")
    victim = tmp_path / "victim.bin"
    data = victim.read_bytes()
    proc = retime("smooth", src, "--in-place", "--allow-outside-paths")
    assert proc.returncode == 0, proc.stderr
    assert victim.read_bytes() == data
    (uri,) = [b["uri"] for b in dec.raw_json(src)["buffers"]]
    assert BUFFER_NAME.fullmatch(uri) and (src.parent / uri).is_file()
    assert dec.interpolations(dec.raw_json(src)) == ["CUBICSPLINE"]


@pytest.mark.parametrize(
    "uri", ["/ABS/secret.bin", "../secret.bin", "%2E%2E/secret.bin", "link.bin", "/etc/passwd"]
)
def test_files_outside_the_asset_are_never_read_into_the_output(tmp_path: Path, uri: str) -> None:
    """A second buffer, kept because an image uses its view, names a file outside the asset:
    unfixed, that file's bytes were copied into the output."""
    secret = tmp_path / "secret.bin"
    secret.write_bytes(b"TOP-SECRET-BYTES" * 4)
    src = scene(tmp_path / "asset")
    if uri == "link.bin":
        (src.parent / "link.bin").symlink_to(secret)
    if uri == "/etc/passwd" and not Path(uri).is_file():
        pytest.skip("no /etc/passwd here")
    uri = uri.replace("/ABS/secret.bin", str(secret))

    def add_buffer(doc: dict[str, Any]) -> None:
        doc["buffers"].append({"uri": uri, "byteLength": 16})
        doc["bufferViews"].append({"buffer": 1, "byteLength": 16})
        doc["images"] = [{"bufferView": len(doc["bufferViews"]) - 1, "mimeType": "image/png"}]

    edit(src, add_buffer)
    before = snapshot(tmp_path)
    out = tmp_path / "out" / "scene.glb"
    proc = retime("smooth", src, "-o", out)
    assert_refused(proc, src, tmp_path, before, "buffers[1]", "outside")


def test_error_line_shows_a_hostile_uri_quoted_cut_and_escaped(tmp_path: Path) -> None:
    src = scene(tmp_path / "asset")
    uri = "../\nretime: error: forged line\x1b[2J" + "x" * 500
    edit(src, lambda d: d["buffers"][0].update(uri=uri))
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.glb")
    line = assert_refused(proc, src, tmp_path, before, "buffers[0]", "'../\\nretime")
    assert "\x1b" not in line and "\\x1b" in line and len(line) < len(str(src)) + 300


# ---- 2: in place never rewrites a file another asset may share ----------------------------


def test_in_place_leaves_a_shared_buffer_alone(tmp_path: Path) -> None:
    """a.gltf and b.gltf share one .bin: unfixed, smoothing a in place rewrote it, and b then
    failed to read."""
    a = scene(tmp_path, "a.gltf", uri="shared.bin")
    b = scene(tmp_path, "b.gltf", uri="shared.bin")
    shared = (tmp_path / "shared.bin").read_bytes()
    b_before = retime("inspect", b, "--json")
    assert b_before.returncode == 0, b_before.stderr
    proc = retime("smooth", a, "--in-place")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "shared.bin").read_bytes() == shared
    b_after = retime("inspect", b, "--json")
    assert b_after.returncode == 0, b_after.stderr
    tracks = [json.loads(p.stdout)["files"][0]["tracks"] for p in (b_before, b_after)]
    assert tracks[0] == tracks[1]
    (uri,) = [buf["uri"] for buf in dec.raw_json(a)["buffers"]]
    assert BUFFER_NAME.fullmatch(uri).group("stem") == "a"
    assert dec.interpolations(dec.raw_json(a)) == ["CUBICSPLINE"]


def test_in_place_leaves_a_shared_buffer_named_like_retimes_alone(tmp_path: Path) -> None:
    """a.gltf and b.gltf share a.0123456789abcdef.bin, named as retime names its buffers but
    not holding bytes of that hash: unfixed, smoothing a in place removed it, and b then
    failed to read."""
    look_alike = "a.0123456789abcdef.bin"
    a = scene(tmp_path, "a.gltf", uri=look_alike)
    b = scene(tmp_path, "b.gltf", uri=look_alike)
    shared = (tmp_path / look_alike).read_bytes()
    assert not hashlib.sha256(shared).hexdigest().startswith("0123456789abcdef")
    b_before = retime("inspect", b, "--json")
    assert b_before.returncode == 0, b_before.stderr
    proc = retime("smooth", a, "--in-place")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / look_alike).read_bytes() == shared
    b_after = retime("inspect", b, "--json")
    assert b_after.returncode == 0, b_after.stderr
    tracks = [json.loads(p.stdout)["files"][0]["tracks"] for p in (b_before, b_after)]
    assert tracks[0] == tracks[1]
    (uri,) = [buf["uri"] for buf in dec.raw_json(a)["buffers"]]
    assert uri != look_alike and BUFFER_NAME.fullmatch(uri).group("stem") == "a"


def test_in_place_again_removes_the_buffer_it_wrote_before(tmp_path: Path) -> None:
    """A buffer whose name is the hash of its bytes is retime's own: smoothing in place again
    replaces it; the input's plain buffer stays."""
    a = scene(tmp_path, "a.gltf")
    names = []
    for options in (["--method", "catmull-rom"], ["--ends", "one-sided"]):
        proc = retime("smooth", a, "--in-place", *options)
        assert proc.returncode == 0, proc.stderr
        names += list(pair(a)[1])
    assert names[0] != names[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["a.gltf", "a.bin", names[1]])


@pytest.mark.parametrize("how", ["same path", "symlink", "hard link"])
@pytest.mark.parametrize("suffix", [".gltf", ".glb", ".usda"])
def test_output_that_is_the_input_is_a_usage_error(tmp_path: Path, how: str, suffix: str) -> None:
    """-o naming the input itself (a symlink to it, or a hard link) without --in-place:
    unfixed, a symlinked -o replaced the input and rewrote its .bin."""
    if suffix == ".gltf":
        src = scene(tmp_path / "in")
    elif suffix == ".glb":
        src = tmp_path / "in" / "scene.glb"
        api.smooth_file(scene(tmp_path / "make"), src)
        shutil.rmtree(tmp_path / "make")
    else:
        src = tmp_path / "in" / "ops.usda"
        src.parent.mkdir()
        shutil.copy(USD_MADE / "ops.usda", src)
    out = tmp_path / "out" / src.name
    if how == "same path":
        out = src
    else:
        out.parent.mkdir()
        (out.symlink_to if how == "symlink" else out.hardlink_to)(src)
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", out)
    assert_refused(proc, out, tmp_path, before, "is the input", "--in-place", code=2)


# ---- 8: sizes are checked against the file before anything is allocated -------------------


@pytest.mark.parametrize("sparse", [False, True])
def test_huge_count_without_buffer_view_is_refused(tmp_path: Path, sparse: bool) -> None:
    """An accessor of count 2^31 with no buffer view: unfixed, 8 GB were allocated."""
    src = scene(tmp_path / "in")

    def huge(doc: dict[str, Any]) -> None:
        acc = doc["accessors"][0]
        del acc["bufferView"]
        acc["count"] = 2**31
        if sparse:
            acc["sparse"] = {
                "count": 1,
                "indices": {"bufferView": 0, "componentType": 5125},
                "values": {"bufferView": 0},
            }

    edit(src, huge)
    before = snapshot(tmp_path)
    proc = limited("smooth", src, "-o", tmp_path / "out.glb")
    assert_refused(proc, src, tmp_path, before, "accessors[0]", "count 2147483648", "--max-samples")


def test_max_samples_flag_bounds_a_view_less_accessor(tmp_path: Path) -> None:
    src = scene(tmp_path / "in")
    edit(src, lambda d: d["accessors"][1].pop("bufferView"))  # four zero keys: still valid
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.glb", "--max-samples", "3")
    assert_refused(proc, src, tmp_path, before, "accessors[1]", "count 4", "--max-samples 3")


@pytest.mark.parametrize("what", ["/dev/zero", "fifo", "folder"])
def test_buffer_that_is_not_a_regular_file_is_refused(tmp_path: Path, what: str) -> None:
    """/dev/zero read gigabytes, a FIFO blocked for ever: only regular files are read."""
    src = scene(tmp_path / "in")
    uri = {"/dev/zero": "/dev/zero", "fifo": "pipe.bin", "folder": "dir.bin"}[what]
    if what == "fifo":
        os.mkfifo(src.parent / uri)
    if what == "folder":
        (src.parent / uri).mkdir()
    edit(src, lambda d: d["buffers"][0].update(uri=uri))
    before = snapshot(tmp_path)
    proc = limited("smooth", src, "-o", tmp_path / "out.glb", "--allow-outside-paths", timeout=30)
    assert_refused(proc, src, tmp_path, before, "buffers[0]", "not a regular file")


@pytest.mark.parametrize("length", [10**6, 2**40])
def test_buffer_file_shorter_than_its_byte_length_is_refused(tmp_path: Path, length: int) -> None:
    src = scene(tmp_path / "in")
    edit(src, lambda d: d["buffers"][0].update(byteLength=length))
    before = snapshot(tmp_path)
    proc = limited("smooth", src, "-o", tmp_path / "out.glb")
    assert_refused(proc, src, tmp_path, before, "buffers[0]", f"byteLength is {length}")


# ---- 10: JSON of the wrong type is named, never an "unexpected" exception ----------------

BAD_VALUES = ["7", -1, 2**40, 1.5, 1.0, True, None, [], {}, [0], {"a": 0}]


def _places(value: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key and (first two) list item of a JSON tree, but buffer uris and the asset."""
    found: list[tuple[Any, ...]] = []
    if isinstance(value, dict):
        items: Any = value.items()
    elif isinstance(value, list):
        items = enumerate(value[:2])
    else:
        return found
    for key, item in items:
        here = (*path, key)
        if key in ("uri", "asset"):
            continue
        found.append(here)
        found += _places(item, here)
    return found


@pytest.mark.slow  # a smooth of the file for each of 11 wrong values of every key: minutes
@pytest.mark.parametrize(
    "fixture", [MADE / "every_channel.gltf", BOX_GLTF], ids=["every_channel", "BoxAnimated"]
)
def test_every_value_of_a_wrong_type_is_an_error_naming_it(tmp_path: Path, fixture: Path) -> None:
    """Every key the reader or writer may touch, set to each wrong JSON type in turn: the
    file is either written and reads back, or refused with a RetimeError that is not the
    reader's catch-all. Unfixed, e.g. a list as componentType was an unexpected TypeError."""
    for f in fixture.parent.iterdir():
        shutil.copy(f, tmp_path / f.name)
    base = json.loads(fixture.read_text())
    src = tmp_path / fixture.name
    out = tmp_path / "out" / "o.gltf"
    problems = []
    for place in _places(base):
        for bad in BAD_VALUES:
            doc = copy.deepcopy(base)
            node = doc
            for key in place[:-1]:
                node = node[key]
            node[place[-1]] = bad
            src.write_text(json.dumps(doc))
            try:
                api.smooth_file(src, out, paths=("translation", "scale", "weights"))
                api.inspect_file(out)
            except RetimeError as exc:
                if "malformed animation data" in str(exc):
                    problems.append((place, bad, str(exc)))
            except Exception as exc:
                problems.append((place, bad, f"{type(exc).__name__}: {exc}"))
    assert not problems, problems[:10]


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d["accessors"][0].update(componentType=[5126]), "unknown componentType"),
        (lambda d: d["accessors"][0].update(count="4"), "count must be a whole number"),
        (lambda d: d["accessors"][0].update(byteOffset=-4), "byteOffset must be >= 0"),
        (lambda d: d["bufferViews"][0].update(buffer=True), "buffer must be a whole number"),
        (lambda d: d["bufferViews"][1].update(byteOffset=2**40), "run past the end"),
        (lambda d: d["animations"][0]["samplers"][0].update(input=1.0), "input accessor"),
        (lambda d: d["animations"][0]["channels"][0].update(target=[0]), "target must be"),
        (lambda d: d.update(asset=[]), "asset must be an object"),
    ],
    ids=["list type", "string count", "negative offset", "bool index", "huge offset",
         "float index", "list target", "list asset"],
)  # fmt: skip
def test_wrong_json_types_name_what_is_wrong(tmp_path: Path, change: Any, words: str) -> None:
    src = edit(scene(tmp_path / "in"), change)
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.gltf")
    line = assert_refused(proc, src, tmp_path, before, words)
    assert "unexpected" not in line and "malformed" not in line


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_deeply_nested_extras_are_accepted(tmp_path: Path, suffix: str) -> None:
    """A valid glTF with extras 600 deep: unfixed, refused with a RecursionError."""
    deep: Any = "bottom"
    for i in range(600):
        deep = [deep] if i % 2 else {"level": deep, "bufferView": "not an index"}
    src = edit(scene(tmp_path / "in"), lambda d: d["nodes"][0].update(extras=deep))
    out = tmp_path / "out" / f"scene{suffix}"
    proc = retime("smooth", src, "-o", out)
    assert proc.returncode == 0, proc.stderr
    written = dec.raw_json(out)
    assert written["nodes"][0]["extras"] == deep
    assert dec.interpolations(written) == ["CUBICSPLINE"]
    again = retime("inspect", out)
    assert again.returncode == 0, again.stderr


def test_json_nested_beyond_the_limit_is_one_clear_error(tmp_path: Path) -> None:
    depth = MAX_JSON_DEPTH + 10
    src = scene(tmp_path / "in")
    text = src.read_text().rstrip()
    src.write_text(text[:-1] + ', "extras": ' + "[" * depth + "]" * depth + "}")
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.glb")
    assert_refused(proc, src, tmp_path, before, "nested more than")


# ---- 11: outputs are always finite and read back ------------------------------------------


def with_number(path: Path, text: str) -> Path:
    """``path`` with ``extras`` holding ``{"big": [0, {"x/y": NUMBER}]}``, NUMBER written as
    ``text`` (json.dumps cannot write 1e400 or a literal as it is)."""
    edit(path, lambda doc: doc.update(extras={"big": [0, {"x/y": 123456789}]}))
    path.write_text(path.read_text().replace("123456789", text))
    return path


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
@pytest.mark.parametrize("text", ["1e400", "-1E+400", "1" * 400 + ".0", "NaN", "-Infinity"])
def test_a_number_that_is_not_a_finite_double_is_refused(
    tmp_path: Path, text: str, suffix: str
) -> None:
    """Unfixed, 1e400 (valid JSON, read as an infinity) was written back as ``Infinity``, an
    INVALID_JSON output from a valid input, and NaN literals were accepted and written back."""
    src = with_number(scene(tmp_path / "in"), text)
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "in" / f"out{suffix}")
    line = assert_refused(proc, src, tmp_path, before, "invalid glTF JSON")
    assert f"{src}: /extras/big/1/x~1y: " in line
    assert ("NaN" in line) == (text == "NaN")


def test_an_integer_too_long_to_convert_is_refused(tmp_path: Path) -> None:
    """Unfixed: ``unexpected ValueError: Exceeds the limit (4300 digits)``."""
    src = with_number(scene(tmp_path / "in"), "9" * 5000)
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "in" / "out.gltf")
    assert_refused(proc, src, tmp_path, before, "invalid glTF JSON", "integer of more than")


@pytest.mark.skipif(not node_tools.node_available(), reason="node is not installed")
def test_numbers_near_the_ends_of_the_double_range_are_kept(tmp_path: Path) -> None:
    """Numbers whose text looks like an overflow (a three-digit exponent, a long integer)
    but that are finite doubles are read and written as valid JSON."""
    text = "[1.7e308, -1e-400, 4.9e-324, " + "7" * 400 + "]"
    src = with_number(scene(tmp_path / "in"), text)
    outputs = [tmp_path / "out" / f"scene{suffix}" for suffix in (".gltf", ".glb")]
    for out in outputs:
        proc = retime("smooth", src, "-o", out)
        assert proc.returncode == 0, proc.stderr
        numbers = dec.raw_json(out)["extras"]["big"][1]["x/y"]
        assert numbers == [1.7e308, -0.0, 5e-324, int("7" * 400)]
    for report in node_tools.validate_many(outputs).values():
        assert not node_tools.messages(report, node_tools.ERROR), report


def test_keys_too_close_in_time_are_refused(tmp_path: Path) -> None:
    """Keys 1e-39 apart: unfixed, exit 0 and infinite tangents (float32 overflow)."""
    src = scene(tmp_path / "in", times=[0, 1e-39, 2e-39, 3e-39])
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.gltf")
    assert_refused(proc, src, tmp_path, before, "samplers[0]", "not finite as float32")


def _sparse(doc: dict[str, Any], index_props: dict[str, Any]) -> None:
    """Make output accessor 1 sparse: two substitutes from views 2 (indices) and 3."""
    doc["accessors"][1]["sparse"] = {
        "count": 2,
        "indices": {"bufferView": 2, "componentType": 5125, **index_props},
        "values": {"bufferView": 3},
    }


def _with_sparse_data(path: Path, indices: list[int], index_props: dict[str, Any]) -> Path:
    """``path`` with output accessor 1 sparse, substituting keys ``indices``."""
    doc = json.loads(path.read_text())
    blob = (path.parent / "scene.bin").read_bytes()
    extra = (
        np.asarray(indices, "<u4").tobytes() + np.asarray([[5, 5, 5], [6, 6, 6]], "<f4").tobytes()
    )
    doc["bufferViews"] += [
        {"buffer": 0, "byteOffset": len(blob), "byteLength": 8},
        {"buffer": 0, "byteOffset": len(blob) + 8, "byteLength": 24},
    ]
    (path.parent / "scene.bin").write_bytes(blob + extra)
    doc["buffers"][0]["byteLength"] = len(blob) + len(extra)
    _sparse(doc, index_props)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("indices", "changes", "words"),
    [
        ([1, 2], {"byteOffset": -4}, "sparse.indices.byteOffset must be >= 0"),
        ([2, 1], {}, "not strictly increasing"),
        ([1, 1], {}, "not strictly increasing"),
        ([1, 9], {}, "sparse index 9 is past count 4"),
    ],
    ids=["negative offset", "decreasing", "repeated", "past count"],
)
def test_bad_sparse_storage_is_refused(tmp_path: Path, indices, changes, words) -> None:
    """Unfixed, a negative sparse offset was accepted and the output did not read back."""
    src = _with_sparse_data(scene(tmp_path / "in"), indices, changes)
    before = snapshot(tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.gltf")
    assert_refused(proc, src, tmp_path, before, "accessors[1]", words)


def test_good_sparse_storage_still_reads(tmp_path: Path) -> None:
    src = _with_sparse_data(scene(tmp_path / "in"), [1, 2], {})
    out = tmp_path / "out.glb"
    proc = retime("smooth", src, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert retime("inspect", out).returncode == 0


# ---- 12: a .gltf and its buffer stay a matching pair --------------------------------------

#: A child that runs the retime CLI with ``os.replace`` wrapped: after publishing a ``.bin``
#: it does what argv[1] says (``kill``: die at once; ``pause``: announce it and wait for a
#: go-ahead file or 30 s); ``term`` announces the first rename and sleeps before it, waiting
#: for SIGTERM. ``lock`` wraps ``fcntl.flock`` instead: before taking its first lock of a
#: folder it announces it and waits for the go-ahead file.
STAGED = r"""
import fcntl, os, stat, sys, time
from pathlib import Path
mode, flag = sys.argv[1], Path(sys.argv[2])
real = os.replace
real_flock = fcntl.flock
def staged_flock(fd, op):
    if mode == "lock" and stat.S_ISDIR(os.fstat(fd).st_mode) and not flag.exists():
        flag.with_suffix(".ready").touch()
        end = time.monotonic() + 30
        while not flag.exists() and time.monotonic() < end:
            time.sleep(0.02)
    return real_flock(fd, op)
fcntl.flock = staged_flock
def staged(src, dst, *a, **k):
    if mode == "term":
        flag.with_suffix(".ready").touch()
        time.sleep(60)
    real(src, dst, *a, **k)
    if str(dst).endswith(".bin"):
        if mode == "kill":
            os._exit(9)
        if mode == "pause":
            flag.with_suffix(".ready").touch()
            end = time.monotonic() + 30
            while not flag.exists() and time.monotonic() < end:
                time.sleep(0.02)
os.replace = staged
from retime.cli import main
sys.exit(main(sys.argv[3:]))
"""


def staged(mode: str, flag: Path, *args: object) -> subprocess.Popen[str]:
    # The same interpreter and environment as the console script the other tests run.
    return subprocess.Popen(
        [sys.executable, "-c", STAGED, mode, str(flag), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(path: Path, proc: subprocess.Popen[str], seconds: float = 60) -> None:
    end = time.monotonic() + seconds
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.02)


def pair(gltf: Path) -> tuple[bytes, dict[str, bytes]]:
    """A .gltf's bytes and the bytes of every buffer file it names."""
    doc = dec.raw_json(gltf)
    files = {b["uri"]: (gltf.parent / b["uri"]).read_bytes() for b in doc.get("buffers", [])}
    return gltf.read_bytes(), files


def solo(tmp: Path, *options: str) -> tuple[bytes, dict[str, bytes]]:
    """What smoothing the scene to out/scene.gltf alone gives."""
    out = tmp / "solo" / "-".join(options or ("default",)) / "scene.gltf"
    proc = retime("smooth", tmp / "in" / "scene.gltf", "-o", out, *options)
    assert proc.returncode == 0, proc.stderr
    return pair(out)


def test_a_kill_between_buffer_and_gltf_leaves_the_old_pair(tmp_path: Path) -> None:
    """Unfixed, the new scene.bin replaced the old one before the kill, beside the old .gltf."""
    src = scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    first = retime("smooth", src, "-o", out, "--method", "catmull-rom")
    assert first.returncode == 0, first.stderr
    old = pair(out)
    proc = staged("kill", tmp_path / "go", "smooth", src, "-o", out)
    _, err = proc.communicate(timeout=120)
    # the file's worker died between the renames; the batch reports it and goes on
    assert proc.returncode == 1
    (line,) = error_lines(err)
    assert "scene.gltf" in line and "exit code 9" in line
    assert pair(out) == old  # the old .gltf, and the very buffer bytes it names
    assert retime("inspect", out).returncode == 0


def test_concurrent_writers_of_one_output_leave_a_matching_pair(tmp_path: Path) -> None:
    """A publishes its buffer, B writes the whole output, then A its .gltf: unfixed, A's .gltf
    (a smoothed track, a larger buffer) ended up beside B's buffer of the same name (nothing
    smoothed: a smaller one)."""
    src = scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    expected = [solo(tmp_path), solo(tmp_path, "--paths", "scale")]
    assert expected[0][0] != expected[1][0]  # the two runs write different JSON
    flag = tmp_path / "go"
    a = staged("pause", flag, "smooth", src, "-o", out)
    wait_for(flag.with_suffix(".ready"), a)
    b = subprocess.Popen(
        [shutil.which("retime") or "retime", "smooth", src, "-o", out, "--paths", "scale"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    with contextlib.suppress(subprocess.TimeoutExpired):
        b.wait(timeout=6)  # unfixed it finishes; fixed it waits for A's folder lock
    flag.touch()
    for proc in (a, b):
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    assert pair(out) in expected
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(["scene.gltf", *pair(out)[1]])


def test_a_buffer_found_before_the_lock_is_checked_again_under_it(tmp_path: Path) -> None:
    """A finds the buffer it needs already in place (a rerun of the same output) and waits for
    the folder lock while B replaces the output, removing that buffer: unfixed, A then
    published a .gltf naming the removed buffer, and both exited 0."""
    src = scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    expected = [solo(tmp_path), solo(tmp_path, "--paths", "scale")]
    first = retime("smooth", src, "-o", out)
    assert first.returncode == 0, first.stderr
    assert pair(out) == expected[0]
    flag = tmp_path / "go"
    a = staged("lock", flag, "smooth", src, "-o", out)
    wait_for(flag.with_suffix(".ready"), a)  # A has made its bytes and waits for the lock
    b = retime("smooth", src, "-o", out, "--paths", "scale")
    assert b.returncode == 0, b.stderr
    assert pair(out) == expected[1]  # B removed the buffer A found
    flag.touch()
    _, err = a.communicate(timeout=120)
    assert a.returncode == 0, err
    names = [buf["uri"] for buf in dec.raw_json(out)["buffers"]]
    assert all((out.parent / name).is_file() for name in names), names
    assert pair(out) == expected[0]
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(["scene.gltf", *names])


def test_previous_content_named_buffer_is_removed_and_nothing_else(tmp_path: Path) -> None:
    """Rewriting an output removes the buffer its old .gltf named (ours by name and by
    reference) and never a plain scene.bin or a look-alike nothing referenced."""
    src = scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    out.parent.mkdir()
    keep = {"scene.bin": b"a plain buffer of old", "scene.0123456789abcdef.bin": b"look-alike"}
    for name, data in keep.items():
        (out.parent / name).write_bytes(data)
    for options in (["--method", "catmull-rom"], ["--ends", "one-sided"], []):
        proc = retime("smooth", src, "-o", out, *options)
        assert proc.returncode == 0, proc.stderr
    (uri,) = pair(out)[1]
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(["scene.gltf", uri, *keep])
    for name, data in keep.items():
        assert (out.parent / name).read_bytes() == data


def test_sigterm_removes_the_temporaries(tmp_path: Path) -> None:
    """Unfixed, SIGTERM ended retime at once and its temporaries stayed beside the output."""
    src = scene(tmp_path / "in")
    out = tmp_path / "out" / "scene.gltf"
    flag = tmp_path / "go"
    proc = staged("term", flag, "smooth", src, "-o", out)
    wait_for(flag.with_suffix(".ready"), proc)
    assert temps(out.parent)  # the staging works: a temporary exists now
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert error_lines(err) == [f"{ERROR_PREFIX}terminated"], err
    assert not temps(tmp_path)
    assert not out.exists()
