"""How the USD writer saves smoothed tracks (its write options; no pxr needed to read them)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from ...options import check, option

USD_OUTPUTS = ("samples", "spline")


@dataclass(frozen=True)
class UsdOutput:
    """The USD writer's options.

    Attributes:
        usd_output: ``samples`` writes time samples, which USD interpolates linearly and
            every USD build and Blender 4.5 read: the curve baked at every frame, or, from
            ``reduce``, the fewest samples within its tolerances; ``spline`` writes Ts
            Hermite splines on single-axis ops (``xformOp:translateX/Y/Z``; from ``reduce``
            also ``rotateX/Y/Z`` and ``scaleX/Y/Z``).
        samples_per_frame: baking density; more than 1 adds sub-frame samples.
        override: write a layer that sublayers the input and holds only the smoothed
            opinions, instead of a copy of the input's root layer.
        keys_only: not an option but set by the plan (:mod:`retime.linear_output`): the
            LINEAR tracks written are already the fewest samples within tolerance, so their
            keys are the samples, without the frame grid.
    """

    GROUP: ClassVar[str] = "USD output"

    usd_output: str = option(
        "samples",
        "samples: time samples, linearly interpolated (any USD build, Blender 4.5): the curve "
        "at every frame, or with reduce the fewest samples within the tolerances; spline: Ts "
        "Hermite splines on single-axis ops such as xformOp:translateX/Y/Z (needs an OpenUSD "
        "build with spline support; Blender 4.5 drops them) (default: %(default)s)",
        choices=USD_OUTPUTS,
    )
    samples_per_frame: int = option(
        1,
        "baked samples per frame, >1 for motion blur (default: %(default)s)",
        minimum=1,
        metavar="N",
    )
    override: bool = option(
        False,
        "write a small layer that sublayers the input and holds only the changed opinions, "
        "instead of a copy of the root layer",
    )

    keys_only: bool = field(default=False, repr=False)

    #: Time samples are LINEAR keys: the writer samples a cubic curve at every frame itself.
    bakes_curves: ClassVar[bool] = True

    def __post_init__(self) -> None:
        check(self)

    @property
    def wants_linear(self) -> bool:
        """Whether the stage's curves are written as time samples (LINEAR keys)."""
        return self.usd_output == "samples"
