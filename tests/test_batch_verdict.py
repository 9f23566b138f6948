"""A file's verdict is decided before its output is committed.

A job that fails after its output was renamed into place would report a failure for a file
that was written (with ``--in-place``: an input replaced by a run that says it failed). So
everything that may fail runs before the write, and nothing that may fail runs after it:
here the reports of the tracks, the largest allocation after reading, fail with the memory
error a ``--max-memory`` limit gives, and the output must not exist, nor the input change.
"""

from __future__ import annotations

import resource
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest
from conftest import MADE

from retime import _atomic, batch
from retime.api import _jobs
from retime.batch import executors
from retime.options import Limits
from retime.results import TrackReport


def _no_memory_for_reports(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args: object, **kwargs: object) -> list[TrackReport]:
        raise MemoryError

    monkeypatch.setattr(TrackReport, "of_tracks", classmethod(fail))


@pytest.mark.parametrize("operation", ["smooth", "reduce", "even"])
def test_a_failed_file_has_no_output(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, operation: str
) -> None:
    src = tmp_path / "walk.gltf"
    shutil.copy(MADE / "paper_uneven.gltf", src)
    dst = tmp_path / "out" / "walk.gltf"
    _no_memory_for_reports(monkeypatch)
    (job,) = _jobs(operation, [(src, dst)], None, {})
    result = batch.run([job], executor=batch.InProcess()).files[0]
    assert result.error == f"{src}: needs more memory than allowed (max_memory)"
    assert not dst.exists()
    assert not dst.parent.exists() or list(dst.parent.iterdir()) == []


def test_in_place_a_failed_file_keeps_its_input(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    src = tmp_path / "walk.gltf"
    shutil.copy(MADE / "paper_uneven.gltf", src)
    before = src.read_bytes()
    _no_memory_for_reports(monkeypatch)
    (job,) = _jobs("smooth", [(src, src)], None, {})
    result = batch.run([job], executor=batch.InProcess()).files[0]
    assert result.error is not None and "needs more memory" in result.error
    assert src.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["walk.gltf"]


def test_a_worker_lifts_the_memory_limit_before_it_sends_the_result(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The result of a job whose output is committed goes back to the batch whatever the
    job's memory limit: pickling it must not be what runs out of memory."""
    before = resource.getrlimit(resource.RLIMIT_AS)
    limits_at_send: list[tuple[int, int]] = []
    monkeypatch.setattr(executors, "run_guarded", lambda job, debug: "result")
    monkeypatch.setattr(executors, "_die_with_parent", lambda pid: None)
    monkeypatch.setattr(executors.signal, "signal", lambda *args: None)
    monkeypatch.setattr(_atomic, "before_commit", _atomic.before_commit)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(executors.tempfile, "tempdir", None)

    class Pipe:
        def __init__(self) -> None:
            job = SimpleNamespace(limits=Limits(max_memory=100_000), src=Path("a.usda"))
            self.messages: list[object] = [(job, False), None]

        def recv(self) -> object:
            return self.messages.pop(0)

        def send(self, result: object) -> None:
            limits_at_send.append(resource.getrlimit(resource.RLIMIT_AS))

    try:
        executors._serve(Pipe(), str(tmp_path))
    finally:
        resource.setrlimit(resource.RLIMIT_AS, before)
    assert limits_at_send == [before]


def test_a_library_that_cannot_be_mapped_needs_more_memory(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Under the memory limit the dynamic loader can fail to map a module's library: that
    is the limit too, not an unexpected error."""
    src = tmp_path / "walk.gltf"
    shutil.copy(MADE / "paper_uneven.gltf", src)
    message = "/usr/lib/x.so: failed to map segment from shared object"

    def unmappable(*args: object, **kwargs: object) -> None:
        raise ImportError(message)

    monkeypatch.setattr("retime.formats.gltf.read", unmappable)
    (job,) = _jobs("smooth", [(src, tmp_path / "out.gltf")], None, {})
    assert batch.run_guarded(job).error == f"{src}: needs more memory than allowed (max_memory)"
