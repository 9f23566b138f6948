"""Bezier handles that make a Blender F-curve the glTF cubic Hermite (standard library only).

A cubic Bezier segment from ``(f0, v0)`` to ``(f1, v1)`` with handles at
``(f0 + D/3, v0 + m0 D/3)`` and ``(f1 - D/3, v1 - m1 D/3)`` (``D = f1 - f0``) has
``x(s) = f0 + s D``, linear in the curve parameter, so its value is the cubic in time whose
end slopes are ``m0`` and ``m1`` (per frame): exactly the cubic Hermite. A glTF CUBICSPLINE
tangent is per second (spec Appendix C, ``p(s) = ... + h10 d b_k + h11 d a_{k+1}``, ``d`` the
interval in seconds), so the handle offsets in value are ``b_k d / 3`` and ``a_{k+1} d / 3``
whatever the frame rate: the frames only place the handles in time.

The importer maps every glTF value to Blender's F-curve values by an affine map ``A v + c``
(axis conversion, the node's correction rotations, a bone's rest pose): the tangents, being
derivatives, go through its linear part ``A`` alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Matrix = Sequence[Sequence[float]]


def affine(points: Sequence[Sequence[float]], a: Matrix, c: Sequence[float]) -> list[list[float]]:
    """``a @ p + c`` for every point ``p``."""
    return [
        [sum(r[j] * p[j] for j in range(len(p))) + ci for r, ci in zip(a, c, strict=True)]
        for p in points
    ]


def linear(points: Sequence[Sequence[float]], a: Matrix) -> list[list[float]]:
    """``a @ p`` for every point ``p`` (tangents)."""
    return affine(points, a, [0.0] * len(a))


def handles(
    frames: Sequence[float],
    times: Sequence[float],
    values: Sequence[float],
    in_tangents: Sequence[float],
    out_tangents: Sequence[float],
) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """Left and right handles ``(frame, value)`` of each key of one F-curve component.

    ``frames``: the keys' frames (the importer's ``t * fps``); ``times``: the same keys in
    seconds, from the file; ``values``, ``in_tangents`` (``a``), ``out_tangents`` (``b``):
    that component per key, in Blender's space. Segment ``k`` gets the right handle of key
    ``k`` and the left handle of key ``k + 1`` at a third of it. The first key's left handle
    and the last key's right handle continue their own tangent over the neighbouring
    segment's length (they only shape extrapolation).
    """
    n = len(frames)
    left = [(float(f), float(v)) for f, v in zip(frames, values, strict=True)]
    right = list(left)
    for k in range(n - 1):
        df = (frames[k + 1] - frames[k]) / 3.0
        dt = (times[k + 1] - times[k]) / 3.0
        right[k] = (frames[k] + df, values[k] + out_tangents[k] * dt)
        left[k + 1] = (frames[k + 1] - df, values[k + 1] - in_tangents[k + 1] * dt)
    if n >= 2:
        df, dt = (frames[1] - frames[0]) / 3.0, (times[1] - times[0]) / 3.0
        left[0] = (frames[0] - df, values[0] - in_tangents[0] * dt)
        df, dt = (frames[-1] - frames[-2]) / 3.0, (times[-1] - times[-2]) / 3.0
        right[-1] = (frames[-1] + df, values[-1] + out_tangents[-1] * dt)
    return left, right


def slerp_tangents(
    times: Sequence[float], quats: Sequence[Sequence[float]]
) -> tuple[list[list[float]], list[list[float]]]:
    """Per-second in- and out-tangents of keys that make each segment's cubic Hermite follow
    the slerp between its two quaternions (glTF's LINEAR rotation; Blender interpolates the
    four F-curves linearly and normalises, which is not slerp).

    On the great arc ``q(u) = (sin((1-u) θ) q0 + sin(u θ) q1) / sin θ`` (``cos θ = q0 . q1``,
    the keys in one hemisphere, as the importer makes them), the derivative in ``u`` is
    ``θ / sin θ (q1 - cos θ q0)`` at ``u = 0`` and ``θ / sin θ (cos θ q1 - q0)`` at ``u = 1``;
    per second it is divided by the interval. The Hermite with these end derivatives,
    normalised, stays within 1e-5° of slerp on segments up to 23° and 1e-3° at 57° (nlerp:
    0.015° and 0.23°). The first key's in-tangent and the last key's out-tangent continue
    their segment.
    """
    n = len(quats)
    width = len(quats[0]) if n else 0
    a = [[0.0] * width for _ in range(n)]
    b = [[0.0] * width for _ in range(n)]
    for k in range(n - 1):
        q0, q1 = quats[k], quats[k + 1]
        norm = math.sqrt(sum(x * x for x in q0) * sum(x * x for x in q1))
        cos = max(-1.0, min(1.0, sum(x * y for x, y in zip(q0, q1, strict=True)) / norm))
        theta = math.acos(cos)
        scale = theta / math.sin(theta) if theta > 1e-6 else 1.0
        d = times[k + 1] - times[k]
        b[k] = [scale * (y - cos * x) / d for x, y in zip(q0, q1, strict=True)]
        a[k + 1] = [scale * (cos * y - x) / d for x, y in zip(q0, q1, strict=True)]
    if n >= 2:
        a[0], b[-1] = b[0], a[-1]
    return a, b
