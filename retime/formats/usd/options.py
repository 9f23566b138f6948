"""How the USD writer saves smoothed tracks (its write options; no pxr needed to read them)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ...options import check, option

USD_OUTPUTS = ("samples", "spline")


@dataclass(frozen=True)
class UsdOutput:
    """The USD writer's options.

    Attributes:
        usd_output: ``samples`` bakes the curve at every frame (readable by every USD
            build); ``spline`` writes Ts Hermite splines on ``xformOp:translateX/Y/Z``.
        samples_per_frame: baking density; more than 1 adds sub-frame samples.
        override: write a layer that sublayers the input and holds only the smoothed
            opinions, instead of a copy of the input's root layer.
    """

    GROUP: ClassVar[str] = "USD output"

    usd_output: str = option(
        "samples",
        "samples: bake the curve at every frame (any USD build); spline: Ts Hermite splines "
        "on xformOp:translateX/Y/Z (needs an OpenUSD build with spline support) "
        "(default: %(default)s)",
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

    def __post_init__(self) -> None:
        check(self)
