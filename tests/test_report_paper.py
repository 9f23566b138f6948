"""The report for the paper's experiment against its Table 1.

Chen & Li (2016), section 3.3, judge four curves through x = 1..6, y = [1, 1, 2, 2, 3, 3] at
frames 1..6 by eye (Table 1, with the text around it: "Good" > "Better" > "Medium" > "Poor"):

| curve                      | fairness      | velocity uniformity | direction uniformity |
|----------------------------|---------------|---------------------|----------------------|
| natural spline (fig. 2)    | Good (best)   | Medium              | Poor (worst)         |
| PCHIP (fig. 3)             | Poor (worst)  | Poor (worst)        | Good                 |
| centripetal (fig. 4)       | Good          | Medium              | Better               |
| frame-aware (fig. 5)       | Better        | Medium              | Good                 |

and claim that the frame-aware rule's velocity is more uniform than the centripetal one's.
The tests below pin which of these orderings the numbers reproduce and which they do not;
docs/paper.md states the same, so a change here must change that page.
"""

from __future__ import annotations

import pytest

from retime.options import SmoothOptions
from retime.report import PAPER_FRAMES, paper_experiment_tracks, report_tracks

FOUR = ("natural-spline", "pchip", "centripetal", "frame-aware")


def table(frames, ends="zero") -> dict[str, dict[str, float]]:
    report = report_tracks(
        paper_experiment_tracks(frames), source_name="paper", options=SmoothOptions(ends=ends)
    )
    return {c.name: c.values for c in report.tracks[0].curves}


@pytest.fixture(scope="module")
def even() -> dict[str, dict[str, float]]:
    return table(PAPER_FRAMES[0])


@pytest.fixture(scope="module")
def even_one_sided() -> dict[str, dict[str, float]]:
    return table(PAPER_FRAMES[0], ends="one-sided")


def ranking(t: dict[str, dict[str, float]], key: str) -> list[str]:
    """The paper's four curves from best (lowest) to worst on one metric."""
    return sorted(FOUR, key=lambda name: t[name][key])


# -- agreements ---------------------------------------------------------------------------


@pytest.mark.parametrize("ends", ["zero", "one-sided"])
def test_agrees_natural_spline_is_fairest_and_pchip_least_fair(ends):
    r = ranking(table(PAPER_FRAMES[0], ends), "bending_energy")
    assert r[0] == "natural-spline" and r[-1] == "pchip"


@pytest.mark.parametrize("ends", ["zero", "one-sided"])
def test_agrees_pchip_has_the_most_uniform_direction(ends):
    assert ranking(table(PAPER_FRAMES[0], ends), "turning_deg")[0] == "pchip"


def test_agrees_natural_spline_has_the_least_uniform_direction_with_zero_ends(even):
    assert ranking(even, "turning_deg")[-1] == "natural-spline"


@pytest.mark.parametrize("frames", PAPER_FRAMES, ids=["frames 1..6", "frames 0..60"])
@pytest.mark.parametrize("ends", ["zero", "one-sided"])
def test_agrees_frame_aware_speed_is_more_uniform_than_centripetal(frames, ends):
    t = table(frames, ends)
    assert t["frame-aware"]["speed_cv"] < t["centripetal"]["speed_cv"]


def test_agrees_pchip_has_the_least_uniform_velocity_with_one_sided_ends(even_one_sided):
    assert ranking(even_one_sided, "speed_cv")[-1] == "pchip"


# -- disagreements (stated in docs/paper.md) ----------------------------------------------


def test_disagrees_with_zero_ends_pchip_speed_is_more_uniform_than_the_hermite_rules(even):
    # The ease-in/ease-out of T_0 = T_n = 0 stops the Hermite curves at both ends, which
    # dominates their speed CV; PCHIP keeps moving there.
    assert even["pchip"]["speed_cv"] < even["frame-aware"]["speed_cv"]
    assert even["pchip"]["speed_cv"] < even["centripetal"]["speed_cv"]
    assert ranking(even, "speed_cv")[0] == "natural-spline"


@pytest.mark.parametrize("ends", ["zero", "one-sided"])
def test_disagrees_frame_aware_is_slightly_fairer_than_centripetal(ends):
    t = table(PAPER_FRAMES[0], ends)
    fa, cp = t["frame-aware"]["bending_energy"], t["centripetal"]["bending_energy"]
    assert fa < cp < 1.05 * fa  # the paper rates centripetal fairer; the gap is ~2 %


@pytest.mark.parametrize("ends", ["zero", "one-sided"])
def test_disagrees_centripetal_direction_is_slightly_more_uniform_than_frame_aware(ends):
    t = table(PAPER_FRAMES[0], ends)
    fa, cp = t["frame-aware"]["turning_deg"], t["centripetal"]["turning_deg"]
    assert cp < fa < 1.02 * cp  # the paper rates frame-aware better; the gap is ~1 %


def test_disagrees_with_one_sided_ends_frame_aware_turns_as_much_as_the_spline(even_one_sided):
    t = even_one_sided
    assert t["frame-aware"]["turning_deg"] > t["natural-spline"]["turning_deg"]


# -- facts of the uneven second case (the paper gives no numbers for it) ------------------


def test_uneven_frames_shape_continuity_trades_speed_jumps_for_fairness():
    t = table(PAPER_FRAMES[1])
    # One tangent, two per-side slopes: speed jumps by Δ_i / Δ_{i-1} at the 25-frame gap.
    assert t["frame-aware"]["speed_jump_max"] == pytest.approx(0.8, abs=1e-9)
    assert t["frame-aware/velocity"]["speed_jump_max"] == pytest.approx(0.0, abs=1e-9)
    assert t["frame-aware"]["bending_energy"] < t["frame-aware/velocity"]["bending_energy"]
    # fairest of the curves at the file's key times ("even" moves them, and bends less still)
    assert t["frame-aware"]["bending_energy"] == min(v["bending_energy"] for k, v in t.items()
                                                     if k not in ("file", "even"))  # fmt: skip
    assert t["even"]["bending_energy"] < t["frame-aware"]["bending_energy"]
    assert t["even"]["speed_cv"] <= 0.1 and t["even"]["speed_jump_max"] == pytest.approx(0.0)
    # The natural spline loops between the held keys: most turning, largest overshoot.
    assert max(t, key=lambda k: t[k]["turning_deg"]) == "natural-spline"
    assert max(t, key=lambda k: t[k]["overshoot"]) == "natural-spline"


# -- docs/paper.md's tables, as printed ---------------------------------------------------

PAGE_ROWS = {
    (PAPER_FRAMES[0], "zero"): """
  as file (LINEAR)                 0.1741      0.2929    180.00      45.00        0          0
  frame-aware (smooth) [fig. 5]    0.2742      0.0000    258.44       0.00   19.255    0.06766
  centripetal [fig. 4]             0.2775      0.0000    255.65       0.00   19.667    0.06135
  catmull-rom                      0.2709      0.0000    261.19       0.00       19    0.07406
  frame-aware/velocity             0.2742      0.0000    258.44       0.00   19.255    0.06766
  even (frame-aware, retimed)      0.0627      0.0000    258.52       0.00   8.6074    0.05065
  natural spline [fig. 2]          0.1744      0.0000    267.47       0.00   9.8182       0.14
  PCHIP [fig. 3]                   0.2402      0.0000    225.24       0.00       24          0
""",
    (PAPER_FRAMES[1], "zero"): """
  as file (LINEAR)                 0.8820      0.8586    180.00      45.00         0          0
  frame-aware (smooth) [fig. 5]    0.8940      0.8000    267.86       0.00  0.036401    0.08782
  centripetal [fig. 4]             0.9128      0.8000    255.65       0.00  0.072091    0.06135
  catmull-rom                      0.9046      0.8000    261.19       0.00  0.054673    0.07406
  frame-aware/velocity             0.9377      0.0000    320.60       0.00   0.16768     0.1317
  even (frame-aware, retimed)      0.0627      0.0000    258.52       0.00  0.0049811    0.05065
  natural spline [fig. 2]          0.6448      0.0000    535.08       0.00  0.047988     0.5048
  PCHIP [fig. 3]                   0.9963      0.0000    201.64       0.00   0.24316          0
""",
    (PAPER_FRAMES[0], "one-sided"): """
  as file (LINEAR)                 0.1741      0.2929    180.00      45.00        0          0
  frame-aware (smooth) [fig. 5]    0.1916      0.0000    267.63       0.00   11.255    0.06766
  centripetal [fig. 4]             0.1963      0.0000    263.96       0.00   11.667    0.06135
  catmull-rom                      0.1870      0.0000    271.27       0.00       11    0.07406
  frame-aware/velocity             0.1916      0.0000    267.63       0.00   11.255    0.06766
  even (frame-aware, retimed)      0.0627      0.0000    258.52       0.00   8.6074    0.05065
  natural spline [fig. 2]          0.1744      0.0000    267.47       0.00   9.8182       0.14
  PCHIP [fig. 3]                   0.2402      0.0000    225.24       0.00       24          0
""",
}


@pytest.mark.parametrize(
    ("frames", "ends"), list(PAGE_ROWS), ids=["frames 1..6", "frames 0..60", "one-sided ends"]
)
def test_paper_page_tables_are_what_the_report_prints(frames, ends):
    options = SmoothOptions(ends=ends)
    report = report_tracks(paper_experiment_tracks(frames), source_name="paper", options=options)
    text = report.to_text()
    for row in PAGE_ROWS[frames, ends].strip("\n").splitlines():
        assert row.split() == next(
            line.split() for line in text.splitlines() if line.startswith(row[:32])
        ), row


def test_the_paper_page_prints_the_tables_the_report_prints():
    """Every row of the three tables in docs/paper.md's first section is a row of the report's
    text for its case, number for number: the page cannot drift from the tables above."""
    from conftest import ROOT

    page = (ROOT / "docs" / "paper.md").read_text(encoding="utf-8")
    section = page.split("\n## ", 2)[1]  # the six keys of section 3.3
    tables = section.split("```")[1::2]
    cases = [(PAPER_FRAMES[0], "zero"), (PAPER_FRAMES[0], "one-sided"), (PAPER_FRAMES[1], "zero")]
    assert len(tables) == len(cases)
    for table, (frames, ends) in zip(tables, cases, strict=True):
        report = report_tracks(
            paper_experiment_tracks(frames), source_name="paper", options=SmoothOptions(ends=ends)
        )
        printed = {line[:32].strip(): line.split() for line in report.to_text().splitlines()}
        rows = [row for row in table.strip("\n").splitlines() if not row.startswith("  curve")]
        assert len(rows) >= 6
        for row in rows:
            assert printed[row[:32].strip()] == row.split(), row
