"""Bad stages fail with one clear error line, exit code 1, no traceback and no output file."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import ROOT, USD_MADE
from support.usd_support import fingerprint

import retime

BAD = USD_MADE / "bad"

#: bad stage -> what its error must say
CASES = {
    "unparseable.usda": r"cannot read USD: .*unparseable\.usda:8:1: parse error",
    "missing_sublayer.usda": r"Could not load sublayer @.*not_here\.usda@",
    "broken_sublayer.usda": r"Could not load sublayer @.*unparseable\.usda@ .* parse error",
    "missing_reference.usda": r"Could not open asset @.*not_here\.usda@ for reference",
    "nan_sample.usda": r"/World/Mover\.xformOp:translate: key 1 \(t=5\) has a non-finite value",
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_stage_raises_one_clear_error(name, tmp_path):
    out = tmp_path / "out.usda"
    with pytest.raises(retime.RetimeError, match=CASES[name]) as caught:
        retime.smooth_file(BAD / name, out)
    message = str(caught.value)
    assert message.startswith(str(BAD / name))
    assert "\n" not in message and "pxrInternal" not in message
    assert "SDF_FORMAT_ARGS" not in message  # the reader's private layer is its own business
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_stage_on_the_command_line(name, tmp_path):
    untouched = fingerprint([BAD])
    out = tmp_path / "out.usda"
    run = subprocess.run(
        [sys.executable, "-m", "retime", "smooth", str(BAD / name), "-o", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 1
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith(f"retime: error: {BAD / name}: ")
    assert "Traceback" not in run.stderr + run.stdout
    assert list(tmp_path.iterdir()) == []
    assert fingerprint([BAD]) == untouched


def test_a_failing_write_leaves_nothing(tmp_path):
    """The spline writer refuses to reuse an op name: the error leaves no output behind."""
    src = tmp_path / "taken.usda"
    src.write_text(
        """#usda 1.0
def Xform "A"
{
    double3 xformOp:translate.timeSamples = {
        0: (0, 0, 0),
        5: (1, 1, 1),
        9: (4, 0, 0),
    }
    double xformOp:translateX = 3
    uniform token[] xformOpOrder = ["xformOp:translateX", "xformOp:translate"]
}
"""
    )
    out = tmp_path / "out" / "taken.usda"
    with pytest.raises(retime.RetimeError, match="xformOp:translateX already exists"):
        retime.smooth_file(src, out, usd_output="spline")
    assert not out.parent.exists() or list(out.parent.iterdir()) == []
    retime.smooth_file(src, out)  # baked samples need no new op
    assert out.is_file()


def test_a_value_clip_that_no_longer_resolves_is_an_error(tmp_path):
    """clips.usda copied without its clip file: the stage composes without an error, but its
    motion is gone, so reading refuses it as it refuses a missing sublayer (not "(no
    animation)" and exit 0). (The clip would lie outside the copy's folder: allowed here.)"""
    src = tmp_path / "clips.usda"
    src.write_text((USD_MADE / "clips.usda").read_text())
    with pytest.raises(retime.RetimeError, match=r"value clip asset @.*clip_moving_sphere\.usda@"):
        retime.inspect_file(src, allow_outside_paths=True)
    run = subprocess.run(
        [sys.executable, "-m", "retime", "inspect", str(src), "--allow-outside-paths"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 1, run.stdout
    assert "(no animation)" not in run.stdout
    (line,) = run.stderr.splitlines()
    assert line.startswith(f"retime: error: {src}: value clip asset @")
