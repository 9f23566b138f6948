"""Discovery for a resumed batch: ``find_inputs(skip_existing=True)`` leaves out the inputs
whose output an earlier run already wrote (it exists, and is newer than its input)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from conftest import MADE

from retime.batch import find_inputs
from retime.errors import UsageError


def _touch(path: Path, seconds: int) -> None:
    """Set ``path``'s modification time, so that the order of times does not depend on
    how fast the test runs."""
    os.utime(path, ns=(seconds * 10**9, seconds * 10**9))


def test_an_output_newer_than_its_input_is_skipped(tmp_path: Path) -> None:
    src, out = tmp_path / "in", tmp_path / "out"
    (src / "deep").mkdir(parents=True)
    out.mkdir()
    for name in ("a.gltf", "b.gltf", "deep/c.gltf", "d.gltf"):
        shutil.copy(MADE / "paper_uneven.gltf", src / name)
        _touch(src / name, 1_000)
    (out / "deep").mkdir()
    for name, seconds in (("a.gltf", 2_000), ("deep/c.gltf", 2_000), ("b.gltf", 500)):
        (out / name).write_text("{}")
        _touch(out / name, seconds)  # a, c done after their inputs; b before its input changed
    every = find_inputs([src], out)
    assert [s.relative_to(src).as_posix() for s, _ in every] == [
        "a.gltf",
        "b.gltf",
        "d.gltf",
        "deep/c.gltf",
    ]
    left = find_inputs([src], out, skip_existing=True)
    assert [(s.name, d) for s, d in left] == [
        ("b.gltf", out / "b.gltf"),
        ("d.gltf", out / "d.gltf"),
    ]


def test_a_single_file_is_skipped_alike(tmp_path: Path) -> None:
    src, dst = tmp_path / "a.glb", tmp_path / "b.glb"
    src.write_bytes(b"glTF")
    dst.write_bytes(b"glTF")
    _touch(src, 1_000)
    _touch(dst, 2_000)
    assert find_inputs([src], dst, skip_existing=True) == []
    _touch(src, 3_000)  # the input changed since
    assert find_inputs([src], dst, skip_existing=True) == [(src, dst)]


def test_skip_existing_in_place_is_refused(tmp_path: Path) -> None:
    src = tmp_path / "a.gltf"
    shutil.copy(MADE / "paper_uneven.gltf", src)
    with pytest.raises(UsageError, match="needs"):
        find_inputs([src], in_place=True, skip_existing=True)
