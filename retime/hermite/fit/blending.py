"""LINEAR rotation keys that play alike whether a player slerps them or blends components.

glTF players (three.js, the specification) slerp between LINEAR rotation keys; Blender's
importer makes each quaternion component an F-curve of its own, so Blender blends the
components linearly and normalises (nlerp). On a segment whose keys are a rotation angle
``θ`` apart the two differ by at most ``K θ³`` radians, with ``K`` = :data:`BLEND_BOUND`
(the largest ratio of the exact deviation,
``max_u |2 atan2(u sin(θ/2), 1 - u + u cos(θ/2)) - uθ|``, to ``θ³`` over ``0 < θ <= π`` is
0.0046; it is 0.0040 for small angles). :func:`split_for_blending` adds keys on the slerp
path itself (so a slerping player plays exactly the same curve) until every segment is
short enough for a budget: then a blending player is within that budget of the slerping one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..._lazy import module

np = module("numpy")

if TYPE_CHECKING:
    from numpy.typing import NDArray

#: ``K`` of the module docstring: nlerp is within ``K θ³`` of slerp on a segment of angle θ.
BLEND_BOUND = 0.005

#: The share of an angle tolerance LINEAR rotation keys leave to a player that blends
#: components (Blender): the keys are fitted within the rest of it.
BLEND_SHARE = 0.1


def split_for_blending(
    times: NDArray[np.float64], values: NDArray[np.float64], budget: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """LINEAR quaternion keys ``(times (m,), values (m, 4))``, hemisphere-aligned, with
    keys added on the slerp path of every segment wider than ``budget`` allows (radians):
    ``n`` equal steps in time and angle where ``K (θ / n)³ <= budget``."""
    if times.size < 2 or budget <= 0.0:
        return times, values
    q = values / np.linalg.norm(values, axis=1, keepdims=True)
    a, b = q[:-1], q[1:]
    # the rotation angle between neighbours, exact near zero: 4 atan2(|a - b|, |a + b|)
    theta = 4.0 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
    steps = np.maximum(np.ceil(theta / np.cbrt(budget / BLEND_BOUND)), 1).astype(np.int64)
    if (steps == 1).all():
        return times, values
    seg = np.repeat(np.arange(steps.size), steps)
    first = np.cumsum(steps) - steps
    u = (np.arange(seg.size) - first[seg]) / steps[seg]
    phi = theta[seg] / 2.0  # the angle of the 4-vectors
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sin(phi)
        wa = np.where(s > 1e-12, np.sin((1.0 - u) * phi) / s, 1.0 - u)
        wb = np.where(s > 1e-12, np.sin(u * phi) / s, u)
    inner = wa[:, None] * a[seg] + wb[:, None] * b[seg]
    inner[u == 0.0] = values[:-1][seg[u == 0.0]]  # the keys themselves, exactly as fitted
    out_times = np.append(times[:-1][seg] + np.diff(times)[seg] * u, times[-1])
    out_values = np.concatenate([inner, values[-1:]])
    return out_times, out_values
