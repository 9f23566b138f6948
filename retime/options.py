"""Options of ``smooth``, with the defaults that the CLI and the Python API share."""

from __future__ import annotations

from dataclasses import dataclass, fields

from .errors import UsageError

#: glTF animation paths whose values are vectors that the tangent rules can blend.
VECTOR_PATHS = ("translation", "scale", "weights")
USD_OUTPUTS = ("samples", "spline")


@dataclass(frozen=True)
class SmoothOptions:
    """What ``smooth`` does; every field is also a command-line option of the same name.

    Attributes:
        method: tangent rule, a key of :data:`retime.hermite.RULES`.
        ends: end condition, a key of :data:`retime.hermite.ENDS`.
        continuity: ``shape`` (the paper's curve) or ``velocity`` (one slope per key).
        paths: which animated properties to smooth (glTF paths; USD translate ops are
            ``translation``). Rotation is never smoothed: the rules blend vectors, not
            rotations.
        include_step: also smooth STEP (held) channels.
        usd_output: ``samples`` (bake the curve) or ``spline`` (Ts Hermite splines).
        samples_per_frame: USD baking density; more than 1 adds sub-frame samples.
        override: USD only: write a layer that sublayers the input and holds only the
            smoothed opinions, instead of a copy of the input's root layer.
    """

    method: str = "frame-aware"
    ends: str = "zero"
    continuity: str = "shape"
    paths: tuple[str, ...] = ("translation",)
    include_step: bool = False
    usd_output: str = "samples"
    samples_per_frame: int = 1
    override: bool = False

    def __post_init__(self) -> None:
        from .hermite import CONTINUITY, ENDS, RULES

        for name, value, choices in (
            ("method", self.method, RULES),
            ("ends", self.ends, ENDS),
            ("continuity", self.continuity, CONTINUITY),
            ("usd_output", self.usd_output, USD_OUTPUTS),
        ):
            if value not in choices:
                raise UsageError(
                    f"unknown {name} {value!r}; choose one of: {', '.join(sorted(choices))}"
                )
        paths = (self.paths,) if isinstance(self.paths, str) else tuple(self.paths)
        for path in paths:
            if path == "rotation":
                raise UsageError(
                    "rotation cannot be smoothed: the tangent rules blend vectors, and "
                    "quaternion keys need a rotation-aware spline"
                )
            if path not in VECTOR_PATHS:
                raise UsageError(f"unknown path {path!r}; choose from: {', '.join(VECTOR_PATHS)}")
        object.__setattr__(self, "paths", paths)
        if int(self.samples_per_frame) != self.samples_per_frame or self.samples_per_frame < 1:
            raise UsageError(
                f"samples_per_frame must be a whole number >= 1, got {self.samples_per_frame}"
            )

    @classmethod
    def from_kwargs(cls, **options: object) -> SmoothOptions:
        """Build options from keyword arguments, refusing names that are not options."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise UsageError(f"unknown option(s): {', '.join(unknown)}")
        return cls(**options)  # type: ignore[arg-type]
