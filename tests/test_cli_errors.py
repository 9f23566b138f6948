"""Bad files (each one error line, nothing at the output, the other files still done) and
usage errors (exit 2) of the ``retime`` command line.

The console script runs in a subprocess (``support.cli.retime``): exit codes, what is on
stdout and stderr, and what is written to disk, on copies of the real fixtures in a
temporary folder."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from conftest import BOX_GLB, BOX_GLTF, MADE
from support import gltf_factory
from support.cli import (
    ERROR_PREFIX,
    assert_no_traceback,
    error_lines,
    files_under,
    retime,
    snapshot,
    temp_leftovers,
)

# ---- bad files ------------------------------------------------------------------------------


def test_corrupt_file_is_one_error_line_and_nothing_at_the_output(tmp_path: Path) -> None:
    bad = tmp_path / "bad.glb"
    bad.write_bytes(BOX_GLB.read_bytes()[:700])
    existing = tmp_path / "existing.glb"
    existing.write_bytes(b"previous content")
    for dst in (tmp_path / "new.glb", existing):
        proc = retime("smooth", bad, "-o", dst)
        assert proc.returncode == 1
        assert_no_traceback(proc)
        assert error_lines(proc.stderr) == proc.stderr.splitlines()
        assert len(error_lines(proc.stderr)) == 1
        assert error_lines(proc.stderr)[0].startswith(f"{ERROR_PREFIX}{bad}: ")
    assert not (tmp_path / "new.glb").exists()
    assert existing.read_bytes() == b"previous content"
    assert not temp_leftovers(tmp_path)


def test_a_failed_write_leaves_nothing_at_the_output(tmp_path: Path) -> None:
    """The buffer of a .gltf cannot be put in place (a folder has its name): neither file is."""
    src = BOX_GLTF
    # The buffer's name follows its content: learn it from a run elsewhere.
    probe = retime("smooth", src, "-o", tmp_path / "probe" / "scene.gltf")
    assert probe.returncode == 0, probe.stderr
    (name,) = [b["uri"] for b in json.loads((tmp_path / "probe/scene.gltf").read_text())["buffers"]]
    shutil.rmtree(tmp_path / "probe")
    (tmp_path / "out" / name).mkdir(parents=True)
    proc = retime("smooth", src, "-o", tmp_path / "out" / "scene.gltf")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert line.startswith(f"{ERROR_PREFIX}{src}: ")
    assert "cannot write" in line and name in line
    assert files_under(tmp_path) == set()
    assert (tmp_path / "out" / name).is_dir()


def test_output_folder_that_is_a_file(tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("keep me")
    inputs = [MADE / "paper_experiment.gltf", MADE / "paper_uneven.gltf"]
    proc = retime("smooth", *inputs, "-o", blocker)
    assert proc.returncode == 2  # a usage error, said once, not a failure per file
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert "need an output folder" in line
    assert blocker.read_text() == "keep me"
    assert not temp_leftovers(tmp_path)


def _truncated_glb(path: Path) -> Path:
    """A real GLB cut short: its header promises more bytes than the file has."""
    path.write_bytes(BOX_GLB.read_bytes()[:700])
    return path


def _odd(change: Any) -> Any:
    def make(path: Path) -> Path:
        doc = gltf_factory.load_base()
        change(doc)
        return gltf_factory.write(doc, path)

    return make


# glTF files whose JSON has the wrong shape somewhere: each must be one error line naming the
# file, whether the reader foresaw the problem or it surfaced as an unexpected exception.
ODD_FILES = {
    "sampler without input": _odd(lambda d: d["animations"][0]["samplers"][0].pop("input")),
    "animation is a string": _odd(lambda d: d.__setitem__("animations", ["x"])),
    "channel target is a string": _odd(
        lambda d: d["animations"][0]["channels"][0].__setitem__("target", "x")
    ),
    "node index is a string": _odd(
        lambda d: d["animations"][0]["channels"][0]["target"].__setitem__("node", "x")
    ),
    "negative accessor count": _odd(lambda d: d["accessors"][2].__setitem__("count", -1)),
    "buffers is a string": _odd(lambda d: d.__setitem__("buffers", "x")),
    "unknown interpolation": _odd(
        lambda d: d["animations"][0]["samplers"][0].__setitem__("interpolation", "SMOOTH")
    ),
    "missing buffer view": _odd(lambda d: d["accessors"][2].__setitem__("bufferView", 42)),
    "truncated GLB": _truncated_glb,
    "not JSON": lambda p: (p.write_bytes(b"{ not json"), p)[1],
}


@pytest.mark.parametrize("make", ODD_FILES.values(), ids=ODD_FILES.keys())
def test_odd_file_is_one_error_line_in_smooth_and_inspect(tmp_path: Path, make: Any) -> None:
    odd = make(tmp_path / "a_odd.glb" if make is _truncated_glb else tmp_path / "a_odd.gltf")
    good = Path(shutil.copy(MADE / "paper_uneven.gltf", tmp_path / "b_good.gltf"))
    for proc in (
        retime("smooth", odd, good, "-o", tmp_path / "out", "-j", "1"),
        retime("inspect", odd, good),
    ):
        assert proc.returncode == 1
        assert_no_traceback(proc)
        assert proc.stderr.splitlines() == error_lines(proc.stderr), proc.stderr
        (line,) = error_lines(proc.stderr)
        assert line.startswith(f"{ERROR_PREFIX}{odd}: "), line
        assert len(line) > len(f"{ERROR_PREFIX}{odd}: ") + 5  # says what is wrong
        assert str(good) in proc.stdout  # the next file was still done
    assert files_under(tmp_path / "out") == {"b_good.gltf"}


def test_traceback_only_with_debug(tmp_path: Path) -> None:
    bad = _truncated_glb(tmp_path / "a_bad.glb")
    odd = ODD_FILES["animation is a string"](tmp_path / "b_odd.gltf")
    good = shutil.copy(MADE / "paper_uneven.gltf", tmp_path / "c_good.gltf")
    for jobs in ("1", "2"):
        plain = retime("smooth", bad, odd, good, "-o", tmp_path / f"out{jobs}", "-j", jobs)
        assert plain.returncode == 1
        assert_no_traceback(plain)
        assert len(error_lines(plain.stderr)) == 2
        debug = retime(
            "smooth", bad, odd, good, "-o", tmp_path / f"dbg{jobs}", "-j", jobs, "--debug"
        )
        assert debug.returncode == 1
        assert debug.stderr.count("Traceback") == 2, debug.stderr
        assert len(error_lines(debug.stderr)) == 2
        assert (tmp_path / f"dbg{jobs}" / "c_good.gltf").is_file()
    plain = retime("inspect", bad, odd, good)
    assert_no_traceback(plain)
    debug = retime("inspect", bad, odd, good, "--debug")
    assert debug.returncode == 1
    assert debug.stderr.count("Traceback") == 2, debug.stderr
    assert len(error_lines(debug.stderr)) == 2
    assert str(good) in debug.stdout


def test_unsupported_file_type_is_one_error_line(tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("hello\n")
    good = shutil.copy(MADE / "paper_experiment.gltf", tmp_path)
    proc = retime("smooth", notes, good, "-o", tmp_path / "out")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    errors = error_lines(proc.stderr)
    assert len(errors) == 1, proc.stderr
    assert errors[0].startswith(f"{ERROR_PREFIX}{notes}: ")
    assert ".txt" in errors[0]
    assert files_under(tmp_path / "out") == {"paper_experiment.gltf"}
    inspect = retime("inspect", notes)
    assert inspect.returncode == 1
    assert error_lines(inspect.stderr) == inspect.stderr.splitlines()
    assert len(error_lines(inspect.stderr)) == 1 and str(notes) in inspect.stderr


def test_missing_input_is_one_error_line(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.glb"
    proc = retime("smooth", missing, "-o", tmp_path / "out.glb")
    assert proc.returncode == 1
    assert_no_traceback(proc)
    assert len(error_lines(proc.stderr)) == 1 and str(missing) in proc.stderr
    assert not (tmp_path / "out.glb").exists()


@pytest.mark.parametrize("command", ["report", "view", "inspect", "smooth", "reduce", "even"])
def test_a_missing_path_is_named_as_missing_not_as_a_file_type(
    tmp_path: Path, command: str
) -> None:
    """A path that is not there says so, whatever its suffix (none here), in every command."""
    missing = tmp_path / "nowhere"
    writes = ["-o", tmp_path / "out.glb"] if command in ("smooth", "reduce", "even") else []
    proc = retime(command, missing, *writes)
    assert proc.returncode == 1, proc.stderr
    assert_no_traceback(proc)
    assert error_lines(proc.stderr) == [f"{ERROR_PREFIX}{missing}: no such file or folder"]
    assert "unsupported file type" not in proc.stderr


@pytest.mark.parametrize("command", ["report", "view"])
def test_a_folder_given_to_report_is_named_as_a_folder(tmp_path: Path, command: str) -> None:
    """report and view read one file: a folder is named as a folder, not as a file type."""
    folder = tmp_path / "exports"
    folder.mkdir()
    shutil.copy(MADE / "paper_experiment.gltf", folder)
    proc = retime(command, folder)
    assert proc.returncode == 1, proc.stderr
    assert_no_traceback(proc)
    (line,) = error_lines(proc.stderr)
    assert line.startswith(f"{ERROR_PREFIX}{folder}: is a folder"), line
    assert "unsupported file type" not in proc.stderr


# ---- usage errors ---------------------------------------------------------------------------


USAGE_ERRORS = {
    "no command": [],
    "unknown command": ["frobnicate"],
    "smooth without inputs": ["smooth"],
    "smooth -o without inputs": ["smooth", "-o", "out"],
    "-o with --in-place": ["smooth", "IN", "-o", "out.gltf", "--in-place"],
    "neither -o nor --in-place": ["smooth", "IN"],
    "unknown --method": ["smooth", "IN", "-o", "out.gltf", "--method", "bogus"],
    "unknown --method with --json": ["smooth", "IN", "-o", "out.gltf", "--method", "x", "--json"],
    "unknown --ends": ["smooth", "IN", "-o", "out.gltf", "--ends", "bogus"],
    "unknown --continuity": ["smooth", "IN", "-o", "out.gltf", "--continuity", "bogus"],
    "--paths rotation": ["smooth", "IN", "-o", "out.gltf", "--paths", "rotation"],
    "--paths with rotation": ["smooth", "IN", "-o", "out.gltf", "--paths", "translation,rotation"],
    "unknown --paths": ["smooth", "IN", "-o", "out.gltf", "--paths", "colour"],
    "--samples-per-frame 0": ["smooth", "IN", "-o", "out.gltf", "--samples-per-frame", "0"],
    "--samples-per-frame text": ["smooth", "IN", "-o", "out.gltf", "--samples-per-frame", "x"],
    "unknown --usd-output": ["smooth", "IN", "-o", "out.gltf", "--usd-output", "bogus"],
    "-j text": ["smooth", "IN", "-o", "out.gltf", "-j", "many"],
    "-j 0": ["smooth", "IN", "-o", "out.gltf", "-j", "0"],
    "-j negative": ["smooth", "IN", "-o", "out.gltf", "-j", "-2"],
    "inspect without files": ["inspect"],
    "inspect unknown --method": ["inspect", "IN", "--method", "bogus"],
    "inspect --paths rotation": ["inspect", "IN", "--paths", "rotation"],
    "two inputs to one output": ["smooth", "IN", "OTHER/paper_experiment.gltf", "-o", "out"],
    "unknown option": ["smooth", "IN", "-o", "out.gltf", "--frobnicate"],
    "report -o not .html": ["report", "IN", "-o", "out.png"],
    "report -o .pdf": ["report", "IN", "-o", "out.pdf"],
}


@pytest.mark.parametrize("args", USAGE_ERRORS.values(), ids=USAGE_ERRORS.keys())
def test_usage_errors_exit_2(tmp_path: Path, args: list[str]) -> None:
    src = shutil.copy(MADE / "paper_experiment.gltf", tmp_path)
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(MADE / "paper_experiment.gltf", other)
    before = snapshot(tmp_path)
    argv = [str(src) if a == "IN" else a.replace("OTHER", str(other)) for a in args]
    proc = retime(*argv, cwd=tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stdout == ""
    assert_no_traceback(proc)
    assert "error" in proc.stderr
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize(
    ("args", "flag_name", "api_name"),
    [
        (["--samples-per-frame", "0"], "--samples-per-frame", "samples_per_frame"),
        (["--method", "bogus"], "--method", None),
        (["--max-samples", "0"], "--max-samples", "max_samples"),
    ],
)
def test_option_errors_name_the_flag_the_user_typed(
    tmp_path: Path, args: list[str], flag_name: str, api_name: str | None
) -> None:
    src = shutil.copy(MADE / "paper_experiment.gltf", tmp_path)
    proc = retime("smooth", src, "-o", tmp_path / "out.gltf", *args)
    assert proc.returncode == 2
    (line,) = [line for line in proc.stderr.splitlines() if line.startswith("retime: error:")]
    assert flag_name in line, line
    if api_name:
        assert api_name not in line, line
