"""Measures of motion, in numpy alone: what ``even``, ``inspect`` and the report agree on.

- :mod:`retime.measures.curve`: a motion through a track's keys as a piecewise cubic over
  time (the file's own, or a tangent rule's), sampled segment by segment;
- :mod:`retime.measures.metrics`: the paper's Table 1 criteria as numbers (speed CV, speed
  jumps, turning, key turns, bending energy, overshoot), each with the column that shows it;
- :mod:`retime.measures.tangents`: authored cubic tangents against the tangent rule's;
- :mod:`retime.measures.loops`: which clips are loops, the detection operations share.
- :mod:`retime.measures.baked`: which tracks are baked (a key at every frame), the test
  ``reduce`` and ``smooth`` share.
- :mod:`retime.measures.hierarchy`: a node tree, and one world-space error budget split down
  its chains and measured on a result (``reduce --error object``).

This layer stands on the track model, the options and the Hermite module, and below the
operations and the report: it reads no file and imports neither scipy nor a plotting library,
so an operation may measure with it and the report is a view of it. Import the submodules;
this package imports nothing, so that naming it costs nothing.
"""
