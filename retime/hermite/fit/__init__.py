"""Key reduction: the few keys that densely baked motion came from, within a tolerance.

A track is ``times (n,)`` strictly increasing and ``values (n, k)``: the original motion, to
be matched at each of those sample times. A reduced track keeps a subset of the samples as
keys (always the first and the last; one key only for a constant track), with the key values
equal to the samples, plus, for cubic keys, slopes per time unit. On a segment
``[t_i, t_{i+1}]`` with ``Δ = t_{i+1} - t_i`` and ``u = (t - t_i) / Δ`` a cubic key pair plays
as (glTF CUBICSPLINE, USD Hermite)::

    v(t) = h00(u) v_i + h10(u) Δ b_i + h01(u) v_{i+1} + h11(u) Δ a_{i+1}
    h00 = 2u³ - 3u² + 1,  h10 = u³ - 2u² + u,  h01 = -2u³ + 3u²,  h11 = u³ - u²

with ``b_i`` the out-slope of key ``i`` and ``a_{i+1}`` the in-slope of key ``i + 1``.

**Player precision.** Every result is checked the way a player sees it: key times, values and
slopes rounded to ``stored_as`` (float32 for glTF), then evaluated in float64; rotations are
then normalised. ``Fit.max_error`` is that check's worst deviation over all samples, and
every fit function adds keys until it is within the tolerance (or raises
:class:`ToleranceError` when even keeping every candidate cannot get there).

**Metrics.** ``"distance"``: ``|played - original|`` (Euclidean, over the ``k`` components).
``"angle"``: ``values`` are quaternions ``(x, y, z, w)``; each sample is first put in its
predecessor's hemisphere (:func:`align_hemispheres`, and the fitted values are these aligned
ones), the curve is fitted component-wise, and the error is the rotation angle in radians
between the normalised played quaternion and the original, :func:`rotation_angle`.

Every fit function has a ``*_many`` form over a list of tracks: the work is then batched over
many tracks at once (numpy over the concatenated samples, Python loops only over search
steps or refinement rounds), which is what makes many short tracks fast. The batches are
blocks of whole tracks of about :data:`BLOCK_SAMPLES` samples: tracks never interact, so
this gives the same fits as one batch, with bounded memory.

The package, one job a module, each using only those before it:

* ``model``: the results (:class:`Fit`, :class:`ToleranceError`) and the batch model (many
  tracks concatenated, the key bookkeeping over them, values as stored);
* ``inputs``: validation of what callers pass;
* ``checks``: the player-precision check of keys against the samples (the playback itself is
  :mod:`retime.hermite.playback`);
* ``lsq``: the least-squares C¹ slopes and the tridiagonal solver;
* ``search``: the key search (greedy farthest reach, then refinement by insertion);
* ``batch``: the one batching layer, tracks to fits in blocks, and the one-track form of
  every batched function;
* ``api``: the fit functions;
* ``blending``: LINEAR rotation keys that a player blending quaternion components (Blender)
  plays as a slerping one does.
"""

from .api import (
    best_fit,
    best_fit_below,
    best_fit_many,
    collapse_step,
    fit_hermite,
    fit_hermite_many,
    fit_linear,
    fit_linear_many,
    fit_rule,
    fit_rule_many,
    smaller_than,
)
from .batch import BLOCK_SAMPLES
from .blending import BLEND_SHARE, split_for_blending
from .checks import player_error, rotation_angle
from .inputs import align_hemispheres
from .lsq import solve_tridiagonal
from .model import METRICS, Fit, ToleranceError
from .search import REACH_SHARE

__all__ = [
    "BLEND_SHARE",
    "BLOCK_SAMPLES",
    "METRICS",
    "REACH_SHARE",
    "Fit",
    "ToleranceError",
    "align_hemispheres",
    "best_fit",
    "best_fit_below",
    "best_fit_many",
    "collapse_step",
    "fit_hermite",
    "fit_hermite_many",
    "fit_linear",
    "fit_linear_many",
    "fit_rule",
    "fit_rule_many",
    "player_error",
    "rotation_angle",
    "smaller_than",
    "solve_tridiagonal",
    "split_for_blending",
]
