"""How the glTF writer saves changed tracks (its write options; no numpy needed to read them).

glTF players agree on LINEAR and STEP samplers, not on CUBICSPLINE: Blender's importer keeps
a CUBICSPLINE sampler's key values and drops its tangents (docs/viewers.md). With
``interpolation="linear"`` an operation's new curve is written as the fewest LINEAR keys
within the tolerances (:mod:`retime.linear_output`), which every player plays as written.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ...options import Tolerances, check, option

INTERPOLATIONS = ("cubic", "linear")


@dataclass(frozen=True)
class GltfOutput(Tolerances):
    """The glTF writer's options.

    Attributes:
        interpolation: ``cubic`` writes an operation's curve as it makes it (smooth's
            tangents, reduce's smallest representation, even's retimed keys: CUBICSPLINE
            where the curve is cubic); ``linear`` writes it as the fewest LINEAR keys (slerp
            for rotations) that stay within the tolerances of it at every moment.
        tolerance, angle_tolerance, scale_tolerance, weight_tolerance: with ``linear``, how
            far the LINEAR keys may stray from the curve (:class:`Tolerances`); ``reduce`` and
            ``bake`` have their own, which they use instead.
    """

    GROUP: ClassVar[str] = "glTF output"

    interpolation: str = option(
        "cubic",
        "cubic: CUBICSPLINE where the curve is cubic (three.js plays its tangents; Blender's "
        "importer drops them: import with retime's add-on, or retime bake the output); "
        "linear: the fewest LINEAR keys within the tolerances, which every player, Blender "
        "too, plays as written (default: %(default)s)",
        choices=INTERPOLATIONS,
    )

    def __post_init__(self) -> None:
        check(self)

    @property
    def wants_linear(self) -> bool:
        """Whether the curves must be written as LINEAR keys."""
        return self.interpolation == "linear"

    #: The writer does not sample cubic curves itself: LINEAR keys come from the plan.
    bakes_curves: ClassVar[bool] = False
