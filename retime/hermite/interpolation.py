"""How keys are interpolated: the names every layer of retime uses for them.

They are glTF's words (``STEP``, ``LINEAR``, ``CUBICSPLINE``); a USD reader maps its held,
linear and Hermite-spline keys onto them. This module is the lowest place they can live:
the Hermite module uses them, and the track model above it re-exports them.
"""

STEP = "STEP"
LINEAR = "LINEAR"
CUBIC = "CUBICSPLINE"  # cubic Hermite with per-side slopes (glTF CUBICSPLINE, USD Ts Hermite)

INTERPOLATIONS = (STEP, LINEAR, CUBIC)
