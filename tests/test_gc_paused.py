"""Cyclic garbage collection is off while a job runs, and as it was before once it ends."""

from __future__ import annotations

import gc
from pathlib import Path

import pytest
from conftest import BOX_GLB

import retime
from retime.formats.gltf import reader


@pytest.fixture
def seen(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Whether collection was enabled each time the glTF reader ran."""
    states: list[bool] = []
    real = reader.read

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        states.append(gc.isenabled())
        return real(*args, **kwargs)

    monkeypatch.setattr(reader, "read", spy)
    monkeypatch.setattr("retime.formats.gltf.read", spy)
    return states


def test_paused_during_a_job_and_back_on_after(seen: list[bool], tmp_path: Path) -> None:
    assert gc.isenabled()
    retime.smooth_file(BOX_GLB, tmp_path / "out.glb")
    assert seen == [False]
    assert gc.isenabled()


def test_back_on_after_a_failed_job(seen: list[bool], tmp_path: Path) -> None:
    bad = tmp_path / "truncated.glb"
    bad.write_bytes(BOX_GLB.read_bytes()[:700])
    with pytest.raises(retime.RetimeError):
        retime.smooth_file(bad, tmp_path / "out.glb")
    assert seen == [False]
    assert gc.isenabled()


def test_left_off_if_it_was_off(seen: list[bool], tmp_path: Path) -> None:
    gc.disable()
    try:
        retime.smooth_file(BOX_GLB, tmp_path / "out.glb")
        assert not gc.isenabled()
    finally:
        gc.enable()
    assert seen == [False]


def test_every_job_of_a_batch(seen: list[bool], tmp_path: Path) -> None:
    from retime import batch

    jobs = retime.api._jobs(
        "smooth", [(BOX_GLB, tmp_path / f"{i}.glb") for i in range(3)], None, {}
    )
    result = batch.run(jobs, executor=batch.InProcess())
    assert result.failed == 0 and seen == [False, False, False]
    assert gc.isenabled()
