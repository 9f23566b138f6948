"""The motion-quality report: the paper's Table 1 criteria as numbers, and a viewer.

For every track that ``smooth`` would change, the report compares the motion as the file
plays it now with the curve of each tangent rule and with the paper's comparison curves (a
natural cubic spline and PCHIP through the same keys over time), and measures each one:
velocity uniformity, speed jumps at keys, direction uniformity, fairness and overshoot
(:mod:`retime.measures.metrics` states every formula and declares every column).

    >>> from retime.report import paper_experiment_tracks, report_tracks
    >>> report = report_tracks(paper_experiment_tracks(), source_name="paper")
    >>> print(report.to_text())                                # doctest: +SKIP

Views: :meth:`FileReport.to_text`, :meth:`FileReport.to_json`, :func:`write_html` (one
self-contained page, Plotly) and :func:`write_png` (matplotlib figures). Plotly, matplotlib
and scipy are imported only when needed (``pip install retime[report]``).
"""

from __future__ import annotations

from ..measures.curve import Curve
from ..measures.metrics import METRICS, Metric
from .curves import candidate_curves, evaluate_track
from .html import write_html
from .model import (
    PAPER_FRAMES,
    CurveReport,
    FileReport,
    TrackMotion,
    paper_experiment_tracks,
    report_file,
    report_tracks,
)
from .png import write_png

__all__ = [
    "METRICS",
    "PAPER_FRAMES",
    "Curve",
    "CurveReport",
    "FileReport",
    "Metric",
    "TrackMotion",
    "candidate_curves",
    "evaluate_track",
    "paper_experiment_tracks",
    "report_file",
    "report_tracks",
    "write_html",
    "write_png",
]
