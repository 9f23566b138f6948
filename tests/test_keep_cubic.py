"""``keep_cubic``: authored cubic tangents left alone, and how they compare with the rule's.

Blender's sparse glTF export (``fixtures/blender/object_sparse.glb``) carries CUBICSPLINE
translation keys whose tangents keep the speed continuous; ``smooth``'s default replaces
them, and ``keep_cubic`` keeps them.
"""

from __future__ import annotations

import json

from conftest import ROOT
from support.cli import retime as run_cli

import retime

SPARSE = ROOT / "fixtures" / "blender" / "object_sparse.glb"
USDA = ROOT / "fixtures" / "blender" / "object.usda"


def _translation(result: retime.FileResult) -> retime.TrackReport:
    return next(t for t in result.tracks if t.path == "translation")


def test_default_still_smooths_authored_cubic_tangents() -> None:
    track = _translation(retime.inspect_file(SPARSE))
    assert track.interpolation == "CUBICSPLINE" and track.changed


def test_keep_cubic_leaves_cubic_tracks_alone_with_the_reason(tmp_path) -> None:
    result = retime.smooth_file(SPARSE, tmp_path / "out.glb", keep_cubic=True)
    track = _translation(result)
    assert not track.changed
    assert track.reason is not None and "keep_cubic" in track.reason
    assert result.changed == 0


def test_keep_cubic_still_smooths_linear_tracks() -> None:
    # keyed at every frame: smoothed on request (include_baked), baked at two samples a frame,
    # so that smoothing changes it
    track = _translation(
        retime.inspect_file(USDA, keep_cubic=True, samples_per_frame=2, include_baked=True)
    )
    assert track.interpolation == "LINEAR" and track.changed


def test_cli_names_the_flag(tmp_path) -> None:
    proc = run_cli("inspect", str(SPARSE), "--keep-cubic")
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "translation" in x)
    assert "--keep-cubic" in line
    for command in ("smooth", "inspect", "report", "view"):
        assert "--keep-cubic" in run_cli(command, "--help").stdout, command


def test_inspect_compares_authored_tangents_with_the_rule() -> None:
    track = _translation(retime.inspect_file(SPARSE))
    tangents = track.tangents
    assert tangents is not None
    authored, rule = tangents["authored"], tangents["rule"]
    # Blender's tangents keep the speed continuous; the default rule's do not.
    assert authored["speed_jump"] < 0.05
    assert rule["speed_jump"] > authored["speed_jump"] + 0.1
    assert authored["overshoot"] >= 0 and rule["overshoot"] >= 0
    # Only cubic tracks are compared.
    assert _translation(retime.inspect_file(USDA)).tangents is None


def test_inspect_text_and_json_show_the_comparison() -> None:
    proc = run_cli("inspect", str(SPARSE))
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "translation" in x)
    assert "authored: speed jump" in line and "rule: speed jump" in line
    doc = json.loads(run_cli("inspect", str(SPARSE), "--json").stdout)
    # one comparison per track, beside the tracks (a track's verdict is the same as smooth's)
    file = doc["files"][0]
    i = next(i for i, t in enumerate(file["tracks"]) if t["path"] == "translation")
    assert set(file["tangents"][i]) == {"authored", "rule"}
    assert set(file["tangents"][i]["rule"]) == {"speed_jump", "overshoot"}


def test_a_comparison_that_overflows_is_no_number() -> None:
    """Keys of 1e306 (a hostile or corrupt file) make an authored curve whose overshoot is
    beyond float64: the comparison says so instead of reporting inf, which JSON cannot hold."""
    import numpy as np

    from retime.measures.tangents import compare_tangents, describe
    from retime.options import SmoothOptions
    from retime.track import CUBIC, Track

    values = np.array([[0.0, 0, 0], [1, 2, 1e306], [2, 0, 0]])
    in_slopes = np.array([[0.0, 0, 0], [0, 0, 1e306], [0, 0, 0]])
    out_slopes = np.array([[0.0, 0, 1e306], [0, 0, -1e306], [0, 0, 0]])
    track = Track("n", "translation", np.array([0.0, 1, 2]), values, CUBIC, in_slopes, out_slopes)
    comparison = compare_tangents(track, SmoothOptions())
    assert comparison["authored"]["overshoot"] is None
    json.dumps(comparison, allow_nan=False)
    assert "overshoot beyond float64" in describe(comparison)


def test_summary_says_when_smooth_breaks_speed_continuous_tangents(tmp_path) -> None:
    proc = run_cli("smooth", str(SPARSE), "-o", str(tmp_path / "out.glb"))
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stdout.splitlines()
    assert "speed-continuous authored tangents" in line
    assert "--keep-cubic" in line and "--continuity velocity" in line


def test_summary_is_quiet_when_the_rule_keeps_the_speed_continuous(tmp_path) -> None:
    result = retime.smooth_file(SPARSE, tmp_path / "out.glb", continuity="velocity")
    assert _translation(result).changed and _translation(result).outcome is None
    proc = run_cli("smooth", str(SPARSE), "-o", str(tmp_path / "v.glb"), "--continuity", "velocity")
    assert proc.returncode == 0, proc.stderr
    assert "speed-continuous" not in proc.stdout


def test_broken_continuity_is_measured_per_track(tmp_path) -> None:
    outcome = _translation(retime.smooth_file(SPARSE, tmp_path / "out.glb")).outcome
    assert outcome is not None
    assert outcome["speed_jump_before"] < 1e-3 < outcome["speed_jump_after"]
