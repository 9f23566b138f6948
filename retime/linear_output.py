"""Output that every player plays as written: an operation's curve as LINEAR keys.

Blender's glTF importer drops CUBICSPLINE tangents and Blender 4.5's USD importer drops USD
splines (docs/viewers.md); LINEAR keys (glTF LINEAR samplers, slerp for rotations; USD time
samples) play the same everywhere. A format's write options say whether they are asked for
(``wants_linear``: glTF ``interpolation="linear"``, USD ``usd_output="samples"``), and this
module turns a plan into one of LINEAR keys, after planning and before writing, so that an
operation need not know about it:

- an operation with a ``plan_linear`` of its own (``reduce``: its fitter restricted to
  LINEAR and STEP keys against the original motion; ``bake``, whose keys are LINEAR anyway)
  plans with it;
- otherwise the operation plans as usual and each new cubic track is made the fewest LINEAR
  keys within the tolerances of its curve at every moment, by ``bake``'s numerics
  (:func:`retime.operations.bake.linear_fits`), unless the format samples cubic curves
  itself (USD time samples are the curve baked at every frame: ``bakes_curves``).

The tolerances are the operation's own if it has them (``reduce``, ``bake``), else the write
options' (glTF's :class:`retime.formats.gltf.options.GltfOutput`); an angle tolerance finer
than float64 can check is raised to :data:`retime.linear_prune.ANGLE_FLOOR` (:func:`floored`).
Every LINEAR fit ends with :func:`retime.linear_prune.prune`, which drops each key a greedy
pass could drop.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from .formats import Asset
from .operations import operation
from .options import Tolerances
from .plan import Outcome, Plan, Verdict, changes_with
from .track import CUBIC, LINEAR, Track


def wants_linear(output: Any) -> bool:
    """Whether the write options ``output`` ask for LINEAR keys."""
    return bool(getattr(output, "wants_linear", False))


def plan(asset: Asset, name: str, options: Any, output: Any) -> tuple[Plan, Any]:
    """The plan of operation ``name`` for ``asset``, as LINEAR keys where ``output`` asks
    for them, and the write options to write it with (USD: its LINEAR tracks' keys are
    the samples, ``keys_only``)."""
    op = operation(name)
    kw: dict[str, Any] = {"meters_per_unit": asset.meters_per_unit, "frame": asset.frame}
    if getattr(op, "USES_HIERARCHY", False):  # an operation that measures in object space
        kw["hierarchy"] = asset.hierarchy
    if not wants_linear(output):
        return op.plan(asset.tracks, options, **kw), output
    options, output = floored(options), floored(output)
    direct = getattr(op, "plan_linear", None)
    if direct is not None:
        made = direct(asset.tracks, options, **kw)
        if output.bakes_curves and name != "bake":
            # bake's USD samples keep the frame grid they always had (docs/bake.md)
            output = replace(output, keys_only=True)
        return made, output
    made = op.plan(asset.tracks, options, **kw)
    if output.bakes_curves:
        return made, output
    tolerances = options if isinstance(options, Tolerances) else output
    return linearised(made, tolerances, asset.meters_per_unit), output


def floored(options: Any) -> Any:
    """``options`` with an angle tolerance of at least :data:`retime.linear_prune.ANGLE_FLOOR`
    (a finer one cannot be checked in float64: every key would be kept, even on a straight
    line); anything else as it is."""
    import math

    from .linear_prune import ANGLE_FLOOR

    least = math.degrees(ANGLE_FLOOR)
    if isinstance(options, Tolerances) and options.angle_tolerance < least:
        return replace(options, angle_tolerance=least)
    return options


def linearised(plan: Plan, tolerances: Tolerances, meters_per_unit: float = 1.0) -> Plan:
    """``plan`` with each new cubic track as the fewest LINEAR keys within ``tolerances`` of
    its curve at every moment (``bake``'s numerics). A track whose curve no LINEAR keys can
    follow within the tolerances (a segment would need too many samples) is left alone,
    saying why, unless an operation moved it in time with its object (``even``'s warp): that
    one is written cubic, as moved. The operation's outcome of the others is kept."""
    from .operations.bake import linear_fits

    changing = [i for i, v in enumerate(plan.verdicts) if v.changed]
    cubic = [k for k, t in enumerate(plan.changed) if t.interpolation == CUBIC and not t.follows]
    if not cubic:
        return plan
    fits = linear_fits([plan.changed[k] for k in cubic], tolerances, meters_per_unit)
    verdicts: list[Verdict | str | None] = list(plan.verdicts)
    outcomes: list[Outcome | None] = list(plan.outcomes) or [None] * len(plan.verdicts)
    changed: list[Track | None] = list(plan.changed)
    warps = plan.changed_warps()
    for k, result in zip(cubic, fits, strict=True):
        if isinstance(result, str):
            if warps[k] is not None:
                # moved in time with its object (even): written as moved, cubic, rather
                # than left on the old timing while the rest of its object moves
                verdicts[changing[k]] = changes_with(
                    f"written as cubic keys, moved with its object: LINEAR keys cannot "
                    f"follow its curve ({result})"
                )
                continue
            verdicts[changing[k]] = f"cannot be written as LINEAR keys: {result}"
            outcomes[changing[k]] = None
            changed[k] = None
            continue
        track, new = plan.changed[k], result[0]
        # the same track with new keys, everything else kept (the plan keeps its warp)
        changed[k] = replace(
            track,
            times=new.times,
            values=new.values,
            interpolation=LINEAR,
            in_slopes=None,
            out_slopes=None,
        )
    return Plan.of(
        verdicts,
        [t for t in changed if t is not None],
        outcomes if plan.outcomes else (),
        plan.warps,
    )
