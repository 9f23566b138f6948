"""Hostile USD input, as fuzzing found it: each failure is refused with one clear error line.

Every case builds a small input in ``tmp_path`` and runs the ``retime`` console script in a
subprocess (some of these inputs crashed the process before retime refused them). A refusal
is: exit code 1, stderr exactly one line ``retime: error: FILE: ...`` that names the file,
no traceback, nothing at the output path and no temporary left beside it, the input
byte for byte as it was.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURES
from pxr import Sdf
from support.cli import ERROR_PREFIX, RETIME, retime, snapshot, temp_leftovers

from retime.formats.usd.stage import clean_message
from retime.track import key_problem

BLENDER = FIXTURES / "blender"

#: One translate op keyed at these times and values, in a stage with this layer metadata.
STAGE = """#usda 1.0
(
{metadata}
)
def Xform "A"
{{
    {type} xformOp:translate.timeSamples = {{
{samples}
    }}
    uniform token[] xformOpOrder = ["xformOp:translate"]
{extra}
}}
"""


def stage_text(
    samples: dict[str, str] | None = None,
    *,
    metadata: str = "",
    type: str = "double3",
    extra: str = "",
) -> str:
    """A small stage: ``samples`` maps a time (as written) to a value (as written)."""
    samples = samples or {"0": "(0, 0, 0)", "5": "(1, 1, 1)", "9": "(4, 0, 0)"}
    lines = "\n".join(f"        {t}: {v}," for t, v in samples.items())
    return STAGE.format(metadata=metadata, type=type, samples=lines, extra=extra)


def write_stage(folder: Path, name: str = "scene.usda", **kwargs: object) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(stage_text(**kwargs))  # type: ignore[arg-type]
    return path


def refused(
    src: Path, out: Path, *flags: object, says: str, names: Path | None = None, cwd: Path
) -> str:
    """Run ``smooth -q src -o out``; assert it is a clean refusal; return the error line."""
    before = snapshot(src.parent)
    proc = retime("smooth", "-q", src, "-o", out, *flags, cwd=cwd)
    assert proc.returncode == 1, (proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith(f"{ERROR_PREFIX}{names or src}"), line
    assert says in line, line
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "unexpected" not in line, line
    assert not out.exists()
    assert not out.parent.exists() or list(out.parent.iterdir()) == []
    assert temp_leftovers(out.parent.parent) == []
    assert snapshot(src.parent) == before  # the input byte for byte, nothing added beside it
    return line


# ---- 4: a .usdz packages only files inside the input's folder -------------------------------


def test_usdz_does_not_package_files_from_elsewhere(tmp_path):
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "secret.png").write_bytes(b"not yours")
    scene = tmp_path / "scene"
    (scene / "tex").mkdir(parents=True)
    (scene / "tex" / "ok.png").write_bytes(b"fine")
    os.symlink(tmp_path / "elsewhere" / "secret.png", scene / "tex" / "link.png")
    extra = (
        "    asset a = @/etc/passwd@\n"
        "    asset b = @../elsewhere/secret.png@\n"
        "    asset c = @./tex/ok.png@\n"
        "    asset d = @./tex/link.png@\n"
    )
    src = write_stage(scene, extra=extra)
    out = tmp_path / "out" / "scene.usdz"
    line = refused(src, out, says="outside", cwd=tmp_path)
    assert "/etc/passwd" in line and "secret.png" in line and "link.png" in line
    assert "ok.png" not in line
    assert "--allow-outside-paths" in line

    # the option packages them, as before
    proc = retime("smooth", "-q", src, "-o", out, "--allow-outside-paths", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    names = zipfile.ZipFile(out).namelist()
    assert any(n.endswith("passwd") for n in names)


def test_usdz_of_files_inside_the_folder_is_written(tmp_path):
    scene = tmp_path / "scene"
    (scene / "tex").mkdir(parents=True)
    (scene / "tex" / "ok.png").write_bytes(b"fine")
    src = write_stage(scene, extra="    asset c = @./tex/ok.png@\n")
    out = tmp_path / "out" / "scene.usdz"
    proc = retime("smooth", "-q", src, "-o", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert any(n.endswith("ok.png") for n in zipfile.ZipFile(out).namelist())


# ---- 7: baking and reading are bounded by --max-samples -------------------------------------


def test_keys_far_apart_are_refused_before_baking(tmp_path):
    samples = {"0": "(0, 0, 0)", "5": "(1, 1, 1)", "100000000": "(4, 0, 0)"}
    src = write_stage(tmp_path / "in", samples=samples)
    line = refused(src, tmp_path / "out" / "o.usda", says="--max-samples", cwd=tmp_path)
    assert "/A.xformOp:translate" in line and "100000004 samples" in line


def test_tiny_time_codes_per_second_is_refused_before_baking(tmp_path):
    src = write_stage(tmp_path / "in", metadata="    timeCodesPerSecond = 1e-6")
    line = refused(src, tmp_path / "out" / "o.usdc", says="--max-samples", cwd=tmp_path)
    assert "/A.xformOp:translate" in line


def test_huge_time_codes_are_refused(tmp_path):
    # beyond what the maths can hold: refused as keys, whatever the command
    samples = {"-1e300": "(0, 0, 0)", "1e300": "(1, 1, 1)"}
    src = write_stage(tmp_path / "in", samples=samples)
    line = refused(src, tmp_path / "out" / "o.usda", says="key times must lie within", cwd=tmp_path)
    assert "/A.xformOp:translate" in line and "-1e+300" in line
    # within it, but a bake at every frame would be endless: refused by the bake's bound
    samples = {"-1e12": "(0, 0, 0)", "1e12": "(1, 1, 1)"}
    src = write_stage(tmp_path / "in2", samples=samples)
    line = refused(src, tmp_path / "out2" / "o.usda", says="--max-samples", cwd=tmp_path)
    assert "about 2000000000003 samples" in line


def test_max_samples_bounds_baking_and_reading(tmp_path):
    samples = {str(t): f"({t}, 0, 0)" for t in range(0, 100, 10)}
    src = write_stage(tmp_path / "in", samples=samples)
    out = tmp_path / "out" / "o.usda"
    # --include-baked: its keys are evenly spaced (a key at every frame of their own rate)
    limit = ("--max-samples", "50", "--include-baked")
    line = refused(src, out, *limit, says="more than --max-samples (50)", cwd=tmp_path)
    assert "baking would write about 101 samples" in line
    # more keys than the limit: refused by the reader, for any command
    line = refused(
        src, out, "--max-samples", "9", says="10 keys, more than --max-samples (9)", cwd=tmp_path
    )
    assert "/A.xformOp:translate" in line
    proc = retime("inspect", src, "--max-samples", "9", cwd=tmp_path)
    assert proc.returncode == 1 and "10 keys" in proc.stderr


# ---- 9: one line, whatever pxr prints --------------------------------------------------------


#: A byte of the crate written by :func:`_crate`, and a value for it, that make pxr print
#: ``failed call to posix_madvise`` to the C-level stderr: the last section's size in the
#: table of contents (64 MB past the end of the file), which pxr survives.
MADVISE_OFFSET, MADVISE_VALUE = -5, 0x04


def _crate(tmp_path: Path) -> bytes:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(stage_text())
    path = tmp_path / "base.usdc"
    assert layer.Export(str(path))
    return path.read_bytes()


def test_text_pxr_prints_to_stderr_is_kept_off_it(tmp_path):
    """pxr prints ``failed call to posix_madvise`` straight to file descriptor 2 while it
    opens this crate, and then reads it: the run succeeds with nothing on stderr."""
    data = bytearray(_crate(tmp_path))
    data[MADVISE_OFFSET] = MADVISE_VALUE
    src = tmp_path / "in" / "scene.usdc"
    src.parent.mkdir()
    src.write_bytes(bytes(data))
    check = subprocess.run(
        [sys.executable, "-c", "import sys; from pxr import Usd; Usd.Stage.Open(sys.argv[1])", src],
        capture_output=True,
        text=True,
        check=False,
    )
    assert "posix_madvise" in check.stderr  # what pxr does with it, without retime
    proc = retime("smooth", "-q", src, "-o", tmp_path / "out" / "o.usda", cwd=tmp_path)
    assert proc.returncode == 0
    assert proc.stderr == ""


def test_control_characters_and_long_quotes_are_escaped_and_cut(tmp_path):
    src = tmp_path / "in" / "scene.usda"
    src.parent.mkdir()
    src.write_text('#usda 1.0\ndef Xform "A" {\n  double x = ' + "\x1b[31m" + "y" * 5000 + "\n}\n")
    line = refused(src, tmp_path / "out" / "o.usda", says="cannot read USD", cwd=tmp_path)
    assert "\x1b" not in line and len(line) < 700


def test_the_one_line_of_a_multi_error_message():
    text = (
        "\n\tError in 'f' at line 1 in file a.cpp : 'first\x07 ' "
        "\n\tError in 'g' at line 2 in file b.cpp : 'second'"
    )
    assert clean_message(text) == "first\\x07"


# ---- 9 and 10: disk full, read-only folder, permission denied, corrupt input ----------------


def _long_stage(folder: Path) -> Path:
    samples = {str(t): f"({t}, {t * 0.5}, 0)" for t in range(0, 2000, 7)}
    return write_stage(folder, samples=samples)


@pytest.fixture
def full_disk(tmp_path):
    """A 64 kB tmpfs: needs root and permission to mount (skipped otherwise)."""
    folder = tmp_path / "full"
    folder.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    yield folder
    subprocess.run(["umount", str(folder)], check=False)


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_a_full_disk_is_one_clear_line(tmp_path, full_disk, suffix):
    src = _long_stage(tmp_path / "in")
    out = full_disk / f"o{suffix}"
    proc = retime("smooth", "-q", src, "-o", out, "--include-baked", cwd=tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"{ERROR_PREFIX}{out}: cannot write USD: no space left"), lines
    assert list(full_disk.iterdir()) == []


#: Runs retime's command line with one function replaced, to simulate what root cannot
#: meet (permission denied) or a disk that fills while the package is written. Batch workers
#: start from a clean process that would not see the replacement, so the batch runs in this
#: one.
_PATCHED = """
import errno, os, sys
import retime.batch
import retime.formats.usd.{module} as target
def fail(*args, **kwargs):
    raise OSError(errno.{code}, os.strerror(errno.{code}), args[-1] if args else None)
setattr(target, "{name}", fail)
retime.batch.executor_for = lambda jobs, count: retime.batch.InProcess()
from retime.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize(
    ("module", "name", "code", "says"),
    [
        ("package", "write_package", "ENOSPC", "no space left on the device (disk full)"),
        ("writer", "atomic_paths", "EACCES", "permission denied"),
        ("writer", "atomic_paths", "EROFS", "read-only file system"),
    ],
)
def test_file_system_failures_are_named(tmp_path, module, name, code, says):
    src = write_stage(tmp_path / "in")
    out = tmp_path / "out" / "o.usdz"
    script = _PATCHED.format(module=module, name=name, code=code)
    proc = subprocess.run(
        [sys.executable, "-c", script, "smooth", "-q", str(src), "-o", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    assert proc.stderr.splitlines() == [proc.stderr.strip()], proc.stderr
    assert proc.stderr.startswith(f"{ERROR_PREFIX}{out}: cannot write USD: {says}")
    assert not out.exists()


def test_a_read_only_folder_is_named(tmp_path):
    """A read-only tmpfs (root ignores file modes): needs permission to mount."""
    folder = tmp_path / "ro"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro", "tmpfs", str(folder)]).returncode:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        src = write_stage(tmp_path / "in")
        proc = retime("smooth", "-q", src, "-o", folder / "o.usda", cwd=tmp_path)
        assert proc.returncode == 1
        assert proc.stderr.splitlines() == [proc.stderr.strip()], proc.stderr
        assert "cannot write USD: read-only file system" in proc.stderr
    finally:
        subprocess.run(["umount", str(folder)], check=False)


def _package(tmp_path: Path) -> Path:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(stage_text())
    folder = tmp_path / "in"
    folder.mkdir()
    assert layer.Export(str(folder / "scene.usdc"))
    out = folder / "scene.usdz"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as archive:
        archive.write(folder / "scene.usdc", "scene.usdc")
    (folder / "scene.usdc").unlink()
    return out


def test_a_usdz_with_a_bad_crc_is_a_corrupt_package(tmp_path):
    src = _package(tmp_path)
    data = bytearray(src.read_bytes())
    data[200] ^= 0x01  # inside the stored layer: pxr reads it, zipfile's CRC check fails
    src.write_bytes(bytes(data))
    refused(src, tmp_path / "out" / "o.usdz", says="corrupt .usdz package", cwd=tmp_path)


def test_a_usdz_with_a_broken_name_is_a_corrupt_package(tmp_path):
    src = _package(tmp_path)
    data = src.read_bytes()
    end = data.rindex(b"PK\x01\x02")  # the central directory's entry: its name
    data = data[: end + 46] + b"\x1bcene.usdc" + data[end + 56 :]
    src.write_bytes(data)
    line = refused(src, tmp_path / "out" / "o.usdz", says="corrupt .usdz package", cwd=tmp_path)
    assert "\x1b" not in line


@pytest.mark.parametrize(
    ("samples", "says"),
    [
        ({"0": "(0, 0, 0)", "5": '"up"', "9": "(4, 0, 0)"}, "Not enough values to parse"),
        ({"0": "(0, 0, 0)", "5": "(1, 1)", "9": "(4, 0, 0)"}, "Tuple dimensions error"),
        ({"0": "(0, 0, 0)", "inf": "(1, 1, 1)"}, "key time 1 is inf"),
        # NaN first: later keys compare equal to it, so it stays and holds the last value
        ({"nan": "(0, 0, 0)", "5": "(1, 1, 1)", "9": "(4, 0, 0)"}, "key time 0 is nan"),
    ],
    ids=["string-sample", "short-vector", "inf-time", "nan-time"],
)
def test_wrong_values_in_the_text_are_named(tmp_path, samples, says):
    src = write_stage(tmp_path / "in", samples=samples)
    line = refused(src, tmp_path / "out" / "o.usda", says=says, cwd=tmp_path)
    assert "/A.xformOp:translate" in line or "cannot read USD" in line


def test_a_sample_of_another_type_in_a_crate_is_named(tmp_path):
    """A flipped byte in a real Blender export: one sample becomes a float in a double3 op
    (it was ``unexpected ValueError: ... inhomogeneous shape``)."""
    layer = Sdf.Layer.FindOrOpen(str(BLENDER / "object_tos.usda"))
    src = tmp_path / "in" / "object_tos.usdc"
    src.parent.mkdir()
    assert layer.Export(str(src))
    data = bytearray(src.read_bytes())
    assert data[5810] == 0x17, "the crate writer lays this file out differently now"
    data[5810] = 0x07
    src.write_bytes(bytes(data))
    line = refused(src, tmp_path / "out" / "o.usda", says="time samples hold", cwd=tmp_path)
    assert "/root/Cube.xformOp:translate" in line


@pytest.mark.parametrize(
    "metadata",
    ["timeCodesPerSecond = -24", "timeCodesPerSecond = 0", "timeCodesPerSecond = nan"],
)
def test_bad_time_rates_are_named(tmp_path, metadata):
    src = write_stage(tmp_path / "in", metadata=f"    {metadata}")
    refused(src, tmp_path / "out" / "o.usda", says="it must be a positive number", cwd=tmp_path)


def test_an_ill_typed_op_order_is_named(tmp_path):
    src = tmp_path / "in" / "scene.usda"
    src.parent.mkdir()
    text = stage_text().replace(
        'uniform token[] xformOpOrder = ["xformOp:translate"]',
        "uniform double[] xformOpOrder = [1, 2]",
    )
    src.write_text(text)
    line = refused(src, tmp_path / "out" / "o.usda", says="xformOpOrder holds", cwd=tmp_path)
    assert "/A" in line


def test_bytes_that_are_not_text_are_named(tmp_path):
    src = tmp_path / "in" / "scene.usda"
    src.parent.mkdir()
    src.write_bytes(stage_text().encode().replace(b'"A"', b'"A\xb7"'))
    refused(src, tmp_path / "out" / "o.usda", says="not UTF-8", cwd=tmp_path)


# ---- 11: output is finite in the op's precision ---------------------------------------------


def test_baked_half_values_that_overflow_are_refused(tmp_path):
    samples = {"0": "(0, 0, 0)", "1": "(65000, 0, 0)", "40": "(0, 0, 0)", "41": "(0, 0, 0)"}
    src = write_stage(tmp_path / "in", samples=samples, type="half3")
    line = refused(
        src, tmp_path / "out" / "o.usda", says="not finite in half precision", cwd=tmp_path
    )
    assert "/A.xformOp:translate" in line and "baked values" in line


def test_spline_half_slopes_that_overflow_are_refused(tmp_path):
    samples = {"0": "(0, 0, 0)", "0.5": "(65000, 0, 0)", "1": "(0, 0, 0)"}
    src = write_stage(tmp_path / "in", samples=samples, type="half3")
    out = tmp_path / "out" / "o.usda"
    line = refused(
        src,
        out,
        "--usd-output",
        "spline",
        "--ends",
        "one-sided",
        "--loop",  # the keys close: a loop's seam tangent is 0 here, the open ends' overflow
        "off",
        says="not finite",
        cwd=tmp_path,
    )
    assert "slopes" in line


# ---- 5: a NaN sample time, which crashed the crate writer -----------------------------------


@pytest.mark.parametrize("suffix", [".usdc", ".usdz"])
def test_a_nan_time_on_another_attribute_is_refused_before_export(tmp_path, suffix):
    """``Sdf.Layer.Export`` to ``.usdc`` segfaulted on this in most runs: three runs here."""
    src = write_stage(tmp_path / "in", extra="    float[] other.timeSamples = { nan: [1, 2, 3] }")
    for _ in range(3):
        line = refused(src, tmp_path / "out" / f"o{suffix}", says="non-finite time", cwd=tmp_path)
        assert "/A.other" in line
    # text layers hold it fine
    proc = retime("smooth", "-q", src, "-o", tmp_path / "out" / "o.usda", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


# ---- 1: a stage reads files of its own folder tree only --------------------------------------

#: The file outside the asset's folder that the hostile stages point at: its animation is what
#: a read of it would copy into the output.
SECRET = """#usda 1.0
(
    defaultPrim = "A"
)
def Xform "A"
{
    double3 xformOp:translate.timeSamples = {0: (0, 0, 0), 5: (1234.5, 1, 1), 9: (4, 0, 0)}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""

#: A prim whose animation comes from value clips ``{clips}`` (a clip set's fields).
CLIPS = """#usda 1.0
def Xform "A" (
    clips = {{
        dictionary default = {{
            double2[] active = [(0, 0)]
            string primPath = "/A"
{clips}
        }}
    }}
)
{{
    double3 xformOp:translate
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""


def _layer(body: str = "", metadata: str = "") -> str:
    return f"#usda 1.0\n(\n{metadata}\n)\n{body}\n"


def _outside_cases(top: Path) -> dict[str, tuple[dict[str, str], str]]:
    """Per case: the files of ``top/in`` (name -> text) and what the refusal names.

    ``top/outside/secret.usda`` (and a clip ``secret.1.usda``) is what they point at.
    """
    secret = top / "outside" / "secret.usda"
    ref = 'def "A" (\n    {arc} = @{path}@\n)\n{{\n}}\n'
    return {
        "sublayer": (
            {"scene.usda": _layer(metadata="subLayers = [@../outside/secret.usda@]")},
            "sublayer",
        ),
        "absolute sublayer": (
            {"scene.usda": _layer(metadata=f"subLayers = [@{secret}@]")},
            "sublayer",
        ),
        "reference": (
            {"scene.usda": _layer(ref.format(arc="references", path="../outside/secret.usda"))},
            "reference @../outside/secret.usda@ of /A",
        ),
        "payload": (
            {"scene.usda": _layer(ref.format(arc="payload", path="../outside/secret.usda"))},
            "payload @../outside/secret.usda@ of /A",
        ),
        "reference in a variant": (
            {
                "scene.usda": _layer(
                    'def "A" (\n    variants = {string v = "a"}\n    prepend variantSets = "v"\n)\n'
                    '{\n    variantSet "v" = {\n'
                    '        "a" (references = @../outside/secret.usda@) {\n'
                    "        }\n    }\n}\n"
                )
            },
            "reference @../outside/secret.usda@ of /A{v=a}",
        ),
        "sublayer of a sublayer": (
            {
                "scene.usda": _layer(metadata="subLayers = [@./sub/sub.usda@]"),
                "sub/sub.usda": _layer(metadata="subLayers = [@../../outside/secret.usda@]"),
            },
            "sub.usda",
        ),
        "reference in a referenced layer": (
            {
                "scene.usda": _layer(ref.format(arc="references", path="./shot.usda")),
                "shot.usda": _layer(ref.format(arc="references", path=str(secret))),
            },
            "shot.usda",
        ),
        "value clip": (
            {"scene.usda": CLIPS.format(clips="asset[] assetPaths = [@../outside/secret.usda@]")},
            "value clip @../outside/secret.usda@ of /A",
        ),
        "clip manifest": (
            {
                "scene.usda": CLIPS.format(
                    clips="asset[] assetPaths = [@./clip.usda@]\n"
                    "asset manifestAssetPath = @../outside/secret.usda@"
                ),
                "clip.usda": SECRET,
            },
            "value clip @../outside/secret.usda@",
        ),
        "clip template": (
            {
                "scene.usda": CLIPS.format(
                    clips='string templateAssetPath = "../outside/secret.#.usda"\n'
                    "double templateStartTime = 1\ndouble templateEndTime = 1\n"
                    "double templateStride = 1"
                )
            },
            "value clip template @../outside/secret.#.usda@",
        ),
        "variable expression": (
            {
                "scene.usda": _layer(
                    metadata='expressionVariables = {string WHERE = "../outside"}\n'
                    'subLayers = [@`"${WHERE}/secret.usda"`@]'
                )
            },
            "sublayer",
        ),
        "symlinked file": (
            {"scene.usda": _layer(metadata="subLayers = [@./link.usda@]")},
            "link.usda",
        ),
        "symlinked folder": (
            {"scene.usda": _layer(ref.format(arc="references", path="./dir/secret.usda"))},
            "dir/secret.usda",
        ),
    }


def _outside_stage(top: Path, case: str) -> tuple[Path, str]:
    """``top/in/scene.usda`` of ``case`` (see :func:`_outside_cases`) and what it names."""
    (top / "outside").mkdir(parents=True, exist_ok=True)
    (top / "outside" / "secret.usda").write_text(SECRET)
    (top / "outside" / "secret.1.usda").write_text(SECRET)
    files, names = _outside_cases(top)[case]
    for name, text in files.items():
        (top / "in" / name).parent.mkdir(parents=True, exist_ok=True)
        (top / "in" / name).write_text(text)
    if case == "symlinked file":
        os.symlink(top / "outside" / "secret.usda", top / "in" / "link.usda")
    if case == "symlinked folder":
        os.symlink(top / "outside", top / "in" / "dir")
    return top / "in" / "scene.usda", names


OUTSIDE_CASES = list(_outside_cases(Path("/")))


@pytest.mark.parametrize("case", OUTSIDE_CASES)
def test_a_stage_that_points_outside_its_folder_is_refused(tmp_path, case):
    src, names = _outside_stage(tmp_path, case)
    out = tmp_path / "out" / "scene.usda"
    line = refused(src, out, says="points outside the folder of the USD file", cwd=tmp_path)
    assert names in line, line
    assert "--allow-outside-paths" in line


@pytest.mark.parametrize("command", ["reduce", "even", "inspect", "report"])
def test_every_command_refuses_them(tmp_path, command):
    """Every case at once, one file per case (in a folder of its own): one line per file."""
    sources = []
    for i, case in enumerate(OUTSIDE_CASES):
        src = _outside_stage(tmp_path / f"c{i}", case)[0]
        sources.append(src.rename(src.with_name(f"scene{i}.usda")))  # one output name each
    if command == "report":  # one file a run
        runs = [retime("report", "-q", src, cwd=tmp_path) for src in sources]
    else:
        out = ["-o", tmp_path / "out"] if command != "inspect" else []
        runs = [retime(command, "-q", *sources, *out, cwd=tmp_path)]
    lines = [line for proc in runs for line in proc.stderr.splitlines()]
    assert all(proc.returncode == 1 for proc in runs), lines
    assert len(lines) == len(sources), lines
    for src in sources:
        (line,) = [line for line in lines if line.startswith(f"{ERROR_PREFIX}{src}: ")]
        assert "points outside the folder of the USD file" in line, line
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.usd*"))


@pytest.mark.parametrize("case", ["sublayer", "reference", "value clip", "symlinked folder"])
def test_allow_outside_paths_reads_them(tmp_path, case):
    src, _ = _outside_stage(tmp_path, case)
    out = tmp_path / "out" / "scene.usda"
    proc = retime("smooth", "-q", src, "-o", out, "--allow-outside-paths", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "1234.5" in out.read_text()  # the outside file's animation, smoothed


def test_a_bare_path_found_in_the_working_folder_is_refused(tmp_path):
    """pxr looks a bare ``secret.usda`` that is not beside its layer up in the working folder:
    that is outside the asset's folder too."""
    src, _ = _outside_stage(tmp_path, "sublayer")
    src.write_text(_layer(metadata="subLayers = [@secret.usda@]"))
    line = refused(
        src, tmp_path / "out" / "o.usda", says="points outside", cwd=tmp_path / "outside"
    )
    assert "sublayer @secret.usda@" in line


def test_layers_inside_the_folder_are_read(tmp_path):
    """Sublayers, references and clips inside the tree, through an inner symlink too."""
    top = tmp_path / "in"
    (top / "parts").mkdir(parents=True)
    (top / "parts" / "anim.usda").write_text(SECRET)
    os.symlink(top / "parts", top / "alias")
    (top / "scene.usda").write_text(
        _layer(
            'def "B" (references = @./alias/anim.usda@</A>)\n{\n}\n',
            "subLayers = [@parts/anim.usda@]",
        )
    )
    proc = retime("inspect", "--json", top / "scene.usda", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("xformOp:translate") == 2


def _zip_package(path: Path, entries: dict[str, str]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as archive:
        for name, text in entries.items():
            archive.writestr(name, text)
    return path


def test_a_package_that_points_outside_is_refused(tmp_path):
    _outside_stage(tmp_path, "sublayer")
    secret = tmp_path / "outside" / "secret.usda"
    for target in (str(secret), "../outside/secret.usda"):
        src = _zip_package(
            tmp_path / "in" / "scene.usdz",
            {"scene.usda": _layer(metadata=f"subLayers = [@{target}@]")},
        )
        line = refused(src, tmp_path / "out" / "o.usda", says="points outside", cwd=tmp_path)
        assert f"sublayer @{target}@" in line


def test_a_package_layer_stack_inside_the_package_is_read(tmp_path):
    src = _zip_package(
        tmp_path / "in" / "scene.usdz",
        {
            "scene.usda": _layer(metadata="subLayers = [@./anim/anim.usda@]"),
            "anim/anim.usda": SECRET,
        },
    )
    proc = retime("smooth", "-q", src, "-o", tmp_path / "out" / "o.usdz", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""


STRACE = shutil.which("strace")


def _touched(log: Path) -> list[str]:
    """The path each traced system call was asked for (its first string argument)."""
    paths = []
    for line in log.read_text(errors="replace").splitlines():
        match = re.search(r'"((?:[^"\\]|\\.)*)"', line)
        if match:
            paths.append(match.group(1))
    return paths


@pytest.mark.skipif(STRACE is None, reason="strace is not installed (apt-get install strace)")
def test_no_file_outside_the_folder_is_touched(tmp_path):
    """Evidence from the kernel's side: every system call that takes a file name (open, stat,
    readlink, access...), traced in every process of an ``inspect`` of all the cases, names
    no file of the outside folders. The same trace with ``--allow-outside-paths`` shows the
    outside file opened, so the trace does see it."""
    sources = []
    for i, case in enumerate(OUTSIDE_CASES):
        src = _outside_stage(tmp_path / f"c{i}", case)[0]
        sources.append(src.rename(src.with_name(f"scene{i}.usda")))
    log = tmp_path / "trace.log"

    def traced(*flags: str) -> list[str]:
        command = [STRACE, "-f", "-qq", "-e", "trace=%file", "-o", str(log), str(RETIME)]
        proc = subprocess.run(
            [*command, "inspect", "-q", *map(str, sources), *flags],
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        if not flags:
            assert proc.returncode == 1, proc.stderr
        return [p for p in _touched(log) if "/outside" in p or "secret" in p]

    assert traced() == []
    assert any(p.endswith("/outside/secret.usda") for p in traced("--allow-outside-paths"))


# ---- a .usdz whose file names lead outside it is refused -----------------------------------


@pytest.mark.parametrize("name", ["../../x.usda", "/abs.usda", "tex/../../x.png"])
@pytest.mark.parametrize("suffix", [".usdz", ".usda"])
def test_a_package_with_a_zip_slip_name_is_refused(tmp_path, name, suffix):
    """Re-packaging would pass the name on verbatim; whoever unpacks it writes outside."""
    src = _zip_package(tmp_path / "in" / "scene.usdz", {"scene.usda": SECRET, name: "x"})
    out = tmp_path / "out" / f"o{suffix}"
    line = refused(src, out, says="a path outside the package (a zip slip)", cwd=tmp_path)
    assert repr(name) in line
    # whatever else is allowed
    proc = retime("smooth", "-q", src, "-o", out, "--allow-outside-paths", cwd=tmp_path)
    if suffix == ".usdz":
        assert proc.returncode == 1 and "zip slip" in proc.stderr, proc.stderr
        assert not out.exists()


# ---- keys the Hermite maths would overflow on are refused, naming the track and key ---------

#: samples -> what the refusal says
OVERFLOWING = {
    "huge values": ({"0": "(0, 0, 0)", "5": "(1e308, 1, 1)", "9": "(-1e308, 0, 0)"}, "key 1 (t=5)"),
    "keys 1e-320 apart": (
        {"0": "(0, 0, 0)", "1e-320": "(1, 1, 1)", "9": "(4, 0, 0)"},
        "keys 0 and 1 are 9.99989e-321 apart",
    ),
    "steep chord": (
        {"0": "(0, 0, 0)", "1e-60": "(1e100, 1, 1)", "9": "(4, 0, 0)"},
        "keys 0 and 1 (t=0 and 1e-60) change by more than 1e+150",
    ),
    "huge times": ({"0": "(0, 0, 0)", "1e200": "(1, 1, 1)"}, "key time 1 is 1e+200"),
}


@pytest.mark.parametrize("case", sorted(OVERFLOWING))
@pytest.mark.parametrize("command", ["smooth", "reduce", "even"])
def test_keys_beyond_the_bound_are_refused(tmp_path, case, command):
    samples, says = OVERFLOWING[case]
    src = write_stage(tmp_path / "in", samples=samples)
    out = tmp_path / "out" / "o.usda"
    proc = retime(command, "-q", src, "-o", out, cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"{ERROR_PREFIX}{src}: /A.xformOp:translate: "), line
    assert says in line and "unexpected" not in line, line
    assert not out.exists()


def test_key_bound_is_the_shared_key_check():
    """The bound is :func:`retime.track.key_problem`'s, which the glTF reader uses too (its
    float32 keys always lie within it)."""
    times = np.array([0.0, 1.0, 2.0])
    ok = np.array([[0.0], [1e150], [-1e150]])
    assert key_problem(times * 1e-140, ok / 1e146) is None  # chords of 2e144
    assert (
        key_problem(times, ok)
        == "keys 1 and 2 (t=1 and 2) change by more than 1e+150 per time unit"
    )
    assert "beyond +-1e+150" in key_problem(times, ok * 2)
    assert "are 1e-200 apart" in key_problem(times * 1e-200, ok * 0)
    f32 = np.finfo(np.float32)
    extreme = np.array([[f32.max], [-f32.max], [f32.max]], dtype=np.float32)
    gaps = np.array([0, f32.smallest_subnormal, 2 * f32.smallest_subnormal], dtype=np.float32)
    assert key_problem(gaps, extreme) is None


# ---- corrupt crate values are refused in one line by every command ---------------------------

HOSTILE = FIXTURES / "hostile"


@pytest.mark.parametrize(
    "name, says",
    [
        ("corrupt_asset_path.usdc", "Invalid asset path string"),
        ("corrupt_value_type.usdc", "unsupported type enum value"),
        ("non_utf8_type_name.usdc", "a name that is not UTF-8 text"),
    ],
)
@pytest.mark.parametrize("command", ["smooth", "reduce", "even"])
def test_a_corrupt_crate_value_is_refused_by_every_command(tmp_path, name, says, command):
    """Written into another folder, where whether asset paths move is asked (and reading them
    raised outside the guard when nothing changed)."""
    src = tmp_path / "in" / name
    src.parent.mkdir()
    shutil.copy(HOSTILE / name, src)
    for companion in ("sub.usda", "r.usda"):  # the layers non_utf8_type_name.usdc names
        (src.parent / companion).write_text("#usda 1.0\n")
    out = tmp_path / "out" / "o.usdc"
    proc = retime(command, "-q", src, "-o", out, cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(ERROR_PREFIX) and says in line, line
    assert "unexpected" not in line
    assert not out.exists()
