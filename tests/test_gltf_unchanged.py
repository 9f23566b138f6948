"""A glTF file that ``retime`` leaves as it is: copied byte for byte when the copy is the
same asset, re-packed when it would not be (another container, buffer files, images that
must be re-anchored), and never written over itself."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

from conftest import BOX_GLB, MODELS
from support import gltf_decode as dec
from support.cli import retime
from support.gltf_builder import glb_bytes

TRIANGLE = MODELS / "AnimatedTriangle"  # rotation keys only: nothing for smooth to change


def _smooth(*args: object) -> dict:
    run = retime("smooth", *args, "--json")
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def _unchanged(result: dict) -> None:
    (file,) = result["files"]
    assert file["changed"] == [], file


def test_an_embedded_gltf_with_nothing_to_change_is_copied(tmp_path):
    src = TRIANGLE / "glTF-Embedded" / "AnimatedTriangle.gltf"
    dst = tmp_path / "elsewhere" / "out.gltf"
    _unchanged(_smooth(src, "-o", dst))
    assert dst.read_bytes() == src.read_bytes()


def test_a_smoothed_glb_smoothed_again_is_its_own_bytes(tmp_path):
    first, again = tmp_path / "first.glb", tmp_path / "other" / "again.glb"
    _smooth(BOX_GLB, "-o", first)
    assert first.read_bytes() != BOX_GLB.read_bytes()  # the first run changed something
    _unchanged(_smooth(first, "-o", again))
    assert again.read_bytes() == first.read_bytes()


def test_in_place_with_nothing_to_change_writes_nothing(tmp_path):
    src = tmp_path / "box.glb"
    _smooth(BOX_GLB, "-o", src)
    before = src.stat()
    _unchanged(_smooth(src, "--in-place"))
    after = src.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)


def test_buffer_files_are_never_shared_with_the_output(tmp_path):
    folder = tmp_path / "in"
    shutil.copytree(TRIANGLE / "glTF", folder)
    src, dst = folder / "AnimatedTriangle.gltf", folder / "out.gltf"
    _unchanged(_smooth(src, "-o", dst))
    doc = json.loads(dst.read_text())
    (buffer,) = doc["buffers"]  # re-packed into one buffer file of the output's own
    assert buffer["uri"].startswith("out.") and (folder / buffer["uri"]).is_file()
    assert "retime" in doc["asset"]["generator"]


def test_another_container_is_written_not_copied(tmp_path):
    first, dst = tmp_path / "first.glb", tmp_path / "again.gltf"
    _smooth(BOX_GLB, "-o", first)
    _unchanged(_smooth(first, "-o", dst))
    assert dst.read_bytes()[:1] == b"{"  # JSON text, not a copy of the GLB
    assert len(dec.channels(dec.load(dst))) == len(dec.channels(dec.load(first)))


def _with_image(glb: Path, uri: str) -> bytes:
    """``glb`` with one more image, by ``uri`` (its JSON chunk rewritten, BIN kept)."""
    data = glb.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20 : 20 + length])
    doc["images"] = [*doc.get("images", []), {"uri": uri}]
    (bin_length,) = struct.unpack_from("<I", data, 20 + length)
    start = 20 + length + 8
    return glb_bytes(doc, data[start : start + bin_length])


def test_a_relative_image_is_re_anchored_not_copied_elsewhere(tmp_path):
    first = tmp_path / "first.glb"
    _smooth(BOX_GLB, "-o", first)
    src = tmp_path / "textured.glb"
    src.write_bytes(_with_image(first, "tex.png"))
    beside, below = tmp_path / "beside.glb", tmp_path / "sub" / "below.glb"
    _unchanged(_smooth(src, "-o", beside))
    assert beside.read_bytes() == src.read_bytes()  # same folder: the image resolves alike
    _unchanged(_smooth(src, "-o", below))
    (image,) = dec.load(below).json["images"]
    assert image["uri"] == "../tex.png"
