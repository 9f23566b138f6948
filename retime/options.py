"""Options of retime's operations: one dataclass per group, the single source of each option.

Every option is a dataclass field declared with :func:`option`: its name is the Python API
keyword, its default and allowed values are checked in one place (:func:`check`), and the
command line derives the flag (``method`` -> ``--method``), the help text and the default
shown there from the same declaration. Allowed values may be a registry of the Hermite module
(:class:`retime.hermite.registry.Registry`), so a new tangent rule is a new choice everywhere
without touching this file.

Format write options (USD ``samples_per_frame``...) live in their format's package; this
module holds the tangent options and the safety limits that every command shares.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from .errors import UsageError, opt
from .hermite import CONTINUITY, DEFAULT_CONTINUITY, DEFAULT_ENDS, DEFAULT_RULE, ENDS, RULES
from .hermite.even import EVEN_CONTINUITY, EVEN_ENDS
from .hermite.registry import Registry

T = TypeVar("T")

#: glTF animation paths whose values are vectors that the tangent rules can blend.
VECTOR_PATHS = ("translation", "scale", "weights")


@dataclass(frozen=True)
class Spec:
    """How an option is offered and checked (the metadata of its dataclass field).

    Attributes:
        help: one line for people; ``{choices}`` is replaced by the allowed values.
        choices: the allowed values (a registry or a tuple); a tuple option allows a list
            of them.
        minimum: the smallest allowed value of a whole-number option.
        minimum_value: the smallest allowed value of a real-number option (exclusive).
        metavar: the placeholder shown in the command-line help.
        group: the heading the option is listed under in the command-line help.
        check: a further check of the value, returning the problem or ``None``.
    """

    help: str
    choices: Collection[str] | None = None
    minimum: int | None = None
    minimum_value: float | None = None
    metavar: str | None = None
    group: str | None = None
    check: Callable[[Any], str | None] | None = None

    def describe_choices(self) -> str:
        """The allowed values for people."""
        describe = getattr(self.choices, "describe", None)
        return describe() if describe else ", ".join(self.choices or ())


def option(default: T, help: str, **spec: Any) -> T:
    """A dataclass field that is an option; ``spec`` are the fields of :class:`Spec`."""
    if isinstance(default, (list, dict, set)):
        raise TypeError("option defaults must be immutable (use a tuple)")
    return dataclasses.field(default=default, metadata={"option": Spec(help, **spec)})


def specs(cls: type) -> dict[str, tuple[dataclasses.Field[Any], Spec]]:
    """The options of an options dataclass, by name, in declaration order."""
    return {
        f.name: (f, f.metadata["option"]) for f in dataclasses.fields(cls) if "option" in f.metadata
    }


def check(options: Any) -> None:
    """Check every option of ``options`` against its declaration, normalising lists to tuples.

    Raises :class:`UsageError` naming the option by its API name (``UsageError.option``).
    """
    for name, (field, spec) in specs(type(options)).items():
        value = getattr(options, name)
        if isinstance(field.default, tuple):
            value = (value,) if isinstance(value, str) else tuple(value)
            object.__setattr__(options, name, value)
            items = value
        else:
            items = (value,)
        problem = spec.check(value) if spec.check else None
        if problem:
            raise UsageError(problem, option=name)
        if spec.choices is not None:
            for item in items:
                if item not in spec.choices:
                    raise UsageError(
                        f"unknown {opt(name)} value {item!r}; choose from: "
                        + ", ".join(
                            sorted(spec.choices)
                            if isinstance(spec.choices, Registry)
                            else spec.choices
                        ),
                        option=name,
                    )
        # None: a real option's default that depends on other options (reduce's tolerance)
        if spec.minimum_value is not None and value is not None:
            _check_real(name, value, spec.minimum_value)
        if spec.minimum is not None and (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or int(value) != value
            or value < spec.minimum
        ):
            raise UsageError(
                f"{opt(name)} must be a whole number >= {spec.minimum}, got {value!r}", option=name
            )


def _check_real(name: str, value: Any, above: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > above:
        raise UsageError(f"{opt(name)} must be a number > {above:g}, got {value!r}", option=name)
    if value == float("inf"):
        raise UsageError(f"{opt(name)} must be finite, got {value!r}", option=name)


def build(cls: type[T], values: Mapping[str, Any]) -> T:
    """``cls(**values)``, refusing names that are not its options."""
    unknown = sorted(set(values) - set(specs(cls)))
    if unknown:
        raise UsageError(f"unknown option(s): {', '.join(unknown)}")
    return cls(**values)


def split(values: Mapping[str, Any], *classes: type) -> list[dict[str, Any]]:
    """``values`` divided among ``classes`` by the options each declares (unknown: an error)."""
    parts: list[dict[str, Any]] = [{} for _ in classes]
    for name, value in values.items():
        for part, cls in zip(parts, classes, strict=True):
            if name in specs(cls):
                part[name] = value
                break
        else:
            raise UsageError(f"unknown option: {name}")
    return parts


#: How an operation tells loops (clips whose last keys are their first, or the pose one
#: interval before it, played again and again): ``auto`` detects them
#: (:func:`retime.measures.loops.clip_loops`), ``on`` treats every clip as one, ``off`` none.
LOOP_MODES = ("auto", "on", "off")


def loop_option(group: str | None = None) -> str:
    """The ``loop`` option, declared alike on every operation that treats loops."""
    return option(
        "auto",
        "{choices}: whether a clip is a loop, its last key flowing into its first (auto: "
        "when every channel's last value is its first within the tolerance, or its keys "
        "stop one frame before the first again, and all span the same time) "
        "(default: %(default)s)",
        choices=LOOP_MODES,
        metavar="MODE",
        group=group,
    )


def _no_rotation(paths: tuple[str, ...]) -> str | None:
    if "rotation" in paths:
        return (
            "rotation cannot be smoothed: the tangent rules blend vectors, and quaternion "
            "keys need a rotation-aware spline"
        )
    return None


@dataclass(frozen=True)
class SmoothOptions:
    """The tangents ``smooth`` computes, and which tracks it smooths.

    Attributes:
        method: tangent rule, a name in :data:`retime.hermite.RULES`.
        ends: end condition, a name in :data:`retime.hermite.ENDS`.
        continuity: a name in :data:`retime.hermite.CONTINUITY`: ``shape`` (the paper's
            curve) or ``velocity`` (one slope per key).
        paths: which animated properties to smooth (glTF paths; USD translate ops are
            ``translation``). Rotation is never smoothed: the rules blend vectors, not
            rotations.
        include_step: also smooth STEP (held) channels.
        keep_cubic: leave tracks that already have authored cubic tangents (glTF
            CUBICSPLINE, USD Hermite splines) as they are.
        include_baked: also smooth tracks keyed at every frame. By default they are
            unchanged: every key is a baked sample of a curve, and no tangent rule
            through the samples is nearer that curve than the samples played linearly
            (``reduce`` finds the keys behind them).
        loop: :data:`LOOP_MODES`: the tracks of a loop get the rule's tangent across the
            seam at both ends, and ``ends`` applies to open tracks only.
    """

    GROUP: ClassVar[str] = "tangents"

    method: str = option(
        DEFAULT_RULE,
        "tangent rule: {choices} (default: %(default)s)",
        choices=RULES,
        metavar="RULE",
    )
    ends: str = option(
        DEFAULT_ENDS,
        "tangents of the first and last key: {choices} (default: %(default)s)",
        choices=ENDS,
        metavar="END",
    )
    continuity: str = option(
        DEFAULT_CONTINUITY,
        "{choices} (default: %(default)s)",
        choices=CONTINUITY,
        metavar="MODE",
    )
    paths: tuple[str, ...] = option(
        ("translation",),
        "comma-separated animated properties to smooth, from {choices} (default: "
        "translation); rotation is never smoothed: the rules blend vectors, not quaternions",
        choices=VECTOR_PATHS,
        metavar="LIST",
        group="what to smooth",
        check=_no_rotation,
    )
    include_step: bool = option(False, "also smooth STEP (held) channels", group="what to smooth")
    keep_cubic: bool = option(
        False,
        "keep the authored tangents of cubic tracks (glTF CUBICSPLINE, USD splines) "
        "instead of replacing them with the rule's",
        group="what to smooth",
    )
    include_baked: bool = option(
        False,
        "smooth tracks keyed at every frame too (by default they are unchanged: every key "
        "is a baked sample)",
        group="what to smooth",
    )
    loop: str = loop_option()

    def __post_init__(self) -> None:
        check(self)

    @classmethod
    def from_kwargs(cls, **options: object) -> SmoothOptions:
        """Build options from keyword arguments, refusing names that are not options."""
        return build(cls, options)


@dataclass(frozen=True)
class Limits:
    """Bounds on what retime reads and writes for one file, against hostile or broken input.

    Attributes:
        allow_outside_paths: read buffers and package files that lie outside the asset's
            own folder tree (by default such a reference is an error).
        max_samples: the most samples retime holds or writes for one track (keys read from
            a file, samples baked into one): beyond it the file is refused, naming the track.
        max_memory: in a batch, the address space one file's worker process may use, in MB
            (a corrupt file can make the USD library allocate without bound).
        max_seconds: in a batch, how long one file may take before its worker is stopped.
    """

    GROUP: ClassVar[str] = "safety"

    allow_outside_paths: bool = option(
        False,
        "read buffers and package files outside the asset's own folder (refused by default)",
    )
    max_samples: int = option(
        10_000_000,
        "refuse a track that would hold or bake more samples than this (default: %(default)s)",
        minimum=1,
        metavar="N",
    )
    max_memory: int = option(
        8192,
        "in a batch, the most memory one file's worker may take, in MB (default: %(default)s)",
        minimum=64,
        metavar="MB",
    )
    max_seconds: int = option(
        3600,
        "in a batch, the longest one file may take, in seconds (default: %(default)s)",
        minimum=1,
        metavar="S",
    )

    def __post_init__(self) -> None:
        check(self)


class _FitOrRule(Collection[str]):
    """``fit`` (least-squares slopes) or any tangent rule: the choices of ``reduce``'s
    ``tangents``, read from the rule registry when asked."""

    def __contains__(self, name: object) -> bool:
        return name == "fit" or name in RULES

    def __iter__(self):  # type: ignore[no-untyped-def]
        yield "fit"
        yield from RULES

    def __len__(self) -> int:
        return 1 + len(RULES)

    def describe(self) -> str:
        return "fit (one least-squares slope per key) or a tangent rule: " + RULES.describe()


#: The path of a USD Euler rotation op's track (``rotateXYZ``, ``rotateX``...): its angles in
#: degrees, one column per axis. ``--paths rotation`` selects it with the quaternions.
EULER = "euler"
#: The rotation between two Euler rotations R1(a1) R2(a2) R3(a3) and R1(b1) R2(b2) R3(b3) is
#: at most |a1 - b1| + |a2 - b2| + |a3 - b3| (the angle between rotations is a distance that
#: rotating both alike keeps), and that sum is at most sqrt(3) times the channels' Euclidean
#: norm, which the fitter bounds: so ``--angle-tolerance`` over sqrt(3) bounds the angle.
EULER_NORM = math.sqrt(3.0)

#: The path of a USD matrix op's whole-matrix track (``(n, 16)`` values), which ``reduce``
#: brings to its fewest samples within ``tolerance`` (of its translation row),
#: ``angle_tolerance`` and ``scale_tolerance`` together (:mod:`retime.measures.matrices`).
TRANSFORM = "transform"

#: Every animated property ``reduce`` can thin out.
REDUCE_PATHS = ("translation", "rotation", "scale", "weights")


@dataclass(frozen=True)
class Tolerances:
    """How far keys written in place of a motion may stray from it, per property: the
    tolerances of ``reduce`` and ``bake``, and of the channels ``even`` moves through a warp.

    Attributes:
        tolerance: the largest distance between the original and the new translation, in
            metres (a USD stage's units are converted with its ``metersPerUnit``).
        angle_tolerance: the largest rotation between them, in degrees.
        scale_tolerance: the largest change of a scale factor (a vector distance).
        weight_tolerance: the largest change of the morph target weights.
    """

    GROUP: ClassVar[str] = "tolerances"

    tolerance: float = option(
        1e-4,
        "largest translation error, in metres (default: %(default)s = 0.1 mm)",
        metavar="D",
        minimum_value=0.0,
        group="tolerances",
    )
    angle_tolerance: float = option(
        0.05,
        "largest rotation error, in degrees (default: %(default)s)",
        metavar="DEG",
        minimum_value=0.0,
        group="tolerances",
    )
    scale_tolerance: float = option(
        1e-4,
        "largest scale error (default: %(default)s)",
        metavar="S",
        minimum_value=0.0,
        group="tolerances",
    )
    weight_tolerance: float = option(
        1e-3,
        "largest morph weight error (default: %(default)s)",
        metavar="W",
        minimum_value=0.0,
        group="tolerances",
    )

    def __post_init__(self) -> None:
        check(self)

    def of(self, path: str, meters_per_unit: float = 1.0) -> tuple[str, float]:
        """The error metric of property ``path`` and its tolerance in the track's own
        units: ``angle`` in radians for rotations, else ``distance`` (translation in the
        scene's units: metres divided by ``meters_per_unit``)."""
        if path == "rotation":
            return "angle", math.radians(self.angle_tolerance)
        if path == EULER:
            # Euler angles in degrees: the rotation's angle is at most the sum of the
            # channels' errors, which is at most sqrt(3) times their Euclidean norm
            return "distance", self.angle_tolerance / EULER_NORM
        if path == "scale":
            return "distance", self.scale_tolerance
        if path == "weights":
            return "distance", self.weight_tolerance
        return "distance", self.local_tolerance / meters_per_unit

    @property
    def local_tolerance(self) -> float:
        """The translation tolerance of one channel, in metres: :attr:`tolerance`, or its
        default (:data:`LOCAL_TOLERANCE`) where it is ``None`` (reduce's "by mode")."""
        return LOCAL_TOLERANCE if self.tolerance is None else self.tolerance

    @staticmethod
    def in_units(path: str, error: float, meters_per_unit: float = 1.0) -> float:
        """A deviation measured in the track's units (:meth:`of`), in the tolerance's:
        degrees, metres, or the property's own."""
        if path == "rotation":
            return math.degrees(error)
        if path == EULER:  # the bound on the rotation's angle, as :meth:`of` keeps it
            return error * EULER_NORM
        return error * meters_per_unit if path == "translation" else error


#: How ``reduce`` measures its tolerance: in object space down a node hierarchy, or per
#: channel.
ERROR_MODES = ("object", "local")

#: The default translation tolerance of one channel, in metres (0.1 mm).
LOCAL_TOLERANCE = 1e-4
#: ``reduce``'s default object-space budget and shell, in metres: 0.3 mm at 10 cm from each
#: joint (docs/reduce.md: the angle it allows a leaf, 3e-3 rad, is ACL's 0.1 mm at 3 cm; the
#: translation 3 times ozz-animation's 1 mm at 10 cm, tighter).
OBJECT_TOLERANCE = 3e-4
OBJECT_SHELL = 0.1

#: How ``reduce`` stores the rotations it writes in glTF: normalized int16 where the
#: tolerance holds as played, or float32.
ROTATION_STORAGE = ("int16", "float")


@dataclass(frozen=True)
class ReduceOptions(Tolerances):
    """How ``reduce`` thins out densely keyed tracks, and how far it may stray
    (:class:`Tolerances`).

    The guarantee: at every original key time, the reduced track as a player evaluates it
    (glTF: float32 keys, the CUBICSPLINE formula, normalised quaternions) is within the
    tolerance of the original value.

    Attributes:
        tolerance: with ``error="object"``, the world-space budget in metres (``None``:
            :data:`OBJECT_TOLERANCE`); for channels measured locally, the translation
            tolerance (``None``: :data:`LOCAL_TOLERANCE`).
        tangents: ``fit`` (one slope per kept key, the least-squares best over every
            original key: C¹, no speed jumps) or a tangent rule's tangents on the kept keys.
        ends, continuity: for a tangent rule, as in ``smooth``.
        error: ``object`` (the default): ``tolerance`` bounds the world-space displacement
            of every point within ``shell`` (metres) of each node of a hierarchy, its
            ancestors' errors included (:mod:`retime.measures.hierarchy`); used for every
            animation with an animated node below another animated node, the others are
            ``local``: each channel within its own tolerance.
        shell: the radius, in metres, of the points around each joint that ``object``
            holds to the tolerance (ozz-animation measures 10 cm from each joint, ACL 3 cm;
            ``None``: :data:`OBJECT_SHELL`). Where neither is given and a rig's rest pose
            is of a size implausible in metres, both defaults are scaled with it
            (:func:`retime.operations.reduce.object_budget`).
        rotations: :data:`ROTATION_STORAGE`: ``int16`` writes a glTF rotation it reduces
            as normalized int16 values and tangents (core glTF 2.0; 2 bytes a component
            against 4) wherever they fit [-1, 1] and the tolerance holds once they are
            rounded to int16 steps; ``float`` keeps float32. USD is not affected.
        paths: which animated properties to reduce.
        loop: :data:`LOOP_MODES`: the first and last key of a loop's tracks keep one value
            and one slope, so that it plays on across the seam as it does between keys.
    """

    tangents: str = option(
        "fit",
        "{choices} (default: %(default)s)",
        choices=_FitOrRule(),
        metavar="KIND",
        group="tangents",
    )
    ends: str = option(
        DEFAULT_ENDS,
        "with a tangent rule, the end tangents: {choices} (default: %(default)s)",
        choices=ENDS,
        metavar="END",
        group="tangents",
    )
    continuity: str = option(
        DEFAULT_CONTINUITY,
        "with a tangent rule: {choices} (default: %(default)s)",
        choices=CONTINUITY,
        metavar="MODE",
        group="tangents",
    )
    tolerance: float | None = option(  # type: ignore[assignment]
        None,
        "largest error, in metres: with --error object the world-space displacement of any "
        "point within --shell of a joint (default 0.3 mm, scaled with a rig of implausible "
        "size), else the translation's (default 0.1 mm)",
        metavar="D",
        minimum_value=0.0,
        group="tolerances",
    )
    error: str = option(
        "object",
        "how the tolerances are measured: object (--tolerance bounds the world-space "
        "displacement of any point within --shell of each node of a hierarchy, all its "
        "ancestors' errors included, as measured on the output; animations without an "
        "animated chain are local) or local (each channel on its own) (default: %(default)s)",
        choices=ERROR_MODES,
        metavar="MODE",
        group="tolerances",
    )
    shell: float | None = option(
        None,
        "with --error object, the distance from each joint within which every point is "
        "held to --tolerance, in metres (default: 10 cm, scaled with a rig of implausible "
        "size)",
        metavar="D",
        minimum_value=0.0,
        group="tolerances",
    )
    rotations: str = option(
        "int16",
        "how glTF rotations are stored: int16 (normalized, core glTF: wherever the "
        "tolerance holds as played after rounding) or float (float32) (default: %(default)s)",
        choices=ROTATION_STORAGE,
        metavar="KIND",
        group="tolerances",
    )
    paths: tuple[str, ...] = option(
        REDUCE_PATHS,
        "comma-separated animated properties to reduce, from {choices} (default: all)",
        choices=REDUCE_PATHS,
        metavar="LIST",
        group="what to reduce",
    )
    loop: str = loop_option("tangents")

    def __post_init__(self) -> None:
        check(self)


#: How ``even`` shares its time warps: one per object, or one for a whole animation.
#: What one time warp of ``even`` moves: see :attr:`EvenOptions.warp`.
WARP_SCOPES = ("node", "joint", "animation", "scene")
#: The scopes whose warp is led by :attr:`EvenOptions.lead`.
LED_SCOPES = ("animation", "scene")


def _key_numbers(keys: tuple[Any, ...]) -> str | None:
    for key in keys:
        text = str(key).strip()
        if isinstance(key, bool) or not (isinstance(key, int) or text.isdigit()) or int(key) < 0:
            return f"{opt('hold')} takes key numbers (0 is the first key), got {key!r}"
    return None


@dataclass(frozen=True)
class EvenOptions(Tolerances):
    """How ``even`` retimes keys for an even speed, and what moves with them, and how far
    the channels it moves may stray from their original between keys (:class:`Tolerances`:
    a cubic rotation gets keys until it stays within them).

    Attributes:
        method, ends, continuity: the tangents the evened curve is measured and written with,
            as in ``smooth``; by default one slope per key (speed continuous at keys) and the
            end chords' speed at the ends.
        warp: ``node``: each node (USD: prim) with animated translation is evened, and its
            other channels (USD: its other animated properties) follow its warp, but the
            joints of one rig (glTF: a skin; USD: a SkelAnimation) are one body: one warp,
            led by the rig's topmost joint whose translation can be evened, moves them all;
            ``joint``: the same, but every joint on its own clock as well (USD cannot
            store that: its joints share their times); ``animation``: the translation of
            :attr:`lead` is evened and one warp moves the whole animation (USD: the
            stage), for parts that must stay in step; ``scene``: the same for every
            animation of the file at once (glTF exporters such as Blender's write one
            animation per object; a USD stage is one animation).
        lead: with ``warp="animation"`` or ``"scene"``, the node (glTF: its name; USD: the
            prim path) whose translation is evened.
        hold: key numbers (0 is the first) that keep their times: contacts, cuts. Each
            stretch between held keys is evened on its own; the first and last key always
            keep theirs.
        snap_frames: round the new key times to whole frames, keeping them increasing.
        loop: :data:`LOOP_MODES`: a loop's lead is evened with its seam as a key like the
            others (the rule's tangent across it, the speed even through it), and the clip
            keeps its duration.
        fps: the frame rate of :attr:`snap_frames` for glTF, whose times are seconds without
            a frame rate; USD stages use their own ``framesPerSecond``.
    """

    GROUP: ClassVar[str] = "timing"

    method: str = option(
        DEFAULT_RULE,
        "tangent rule: {choices} (default: %(default)s)",
        choices=RULES,
        metavar="RULE",
        group="tangents",
    )
    ends: str = option(
        EVEN_ENDS,
        "tangents of the first and last key: {choices} (default: %(default)s)",
        choices=ENDS,
        metavar="END",
        group="tangents",
    )
    continuity: str = option(
        EVEN_CONTINUITY,
        "{choices} (default: %(default)s)",
        choices=CONTINUITY,
        metavar="MODE",
        group="tangents",
    )
    warp: str = option(
        "node",
        "node: even each node's (USD: prim's) translation and move its other channels with "
        "it, a skinned rig's joints all with its top joint; joint: every joint on its own "
        "clock too; animation: one warp from --lead for the whole animation (USD: the "
        "stage); scene: one warp from --lead for every animation of the file (glTF "
        "exporters write one per object) (default: %(default)s)",
        choices=WARP_SCOPES,
    )
    lead: str = option(
        "",
        "with --warp animation or scene, the node whose translation is evened (glTF: its "
        "name; USD: the prim path)",
        metavar="NODE",
    )
    hold: tuple[int, ...] = option(
        (),
        "comma-separated key numbers (0 is the first) that keep their times, e.g. contacts "
        "or cuts; each stretch between them is evened on its own",
        metavar="KEYS",
        check=_key_numbers,
    )
    snap_frames: bool = option(
        False, "round the new key times to whole frames (keeping them increasing)"
    )
    loop: str = loop_option("tangents")
    fps: float = option(
        24.0,
        "the frame rate of --snap-frames for glTF, which has none; USD uses the stage's "
        "framesPerSecond (default: %(default)s)",
        metavar="FPS",
        minimum_value=0.0,
    )

    def __post_init__(self) -> None:
        check(self)
        object.__setattr__(self, "hold", tuple(sorted({int(k) for k in self.hold})))
        if self.warp in LED_SCOPES and not self.lead:
            raise UsageError(
                f"{opt('warp')} {self.warp} needs {opt('lead')}: the node whose translation "
                "leads the warp",
                option="lead",
            )
        if self.lead and self.warp not in LED_SCOPES:
            raise UsageError(
                f"{opt('lead')} applies only to {opt('warp')} animation or scene", option="lead"
            )

    @classmethod
    def from_kwargs(cls, **options: object) -> EvenOptions:
        """Build options from keyword arguments, refusing names that are not options."""
        return build(cls, options)
