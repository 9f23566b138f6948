"""The sizes of a benchmark run (standard library only, so the runner stays small)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Size:
    """The dimensions of one benchmark run.

    ``glb_shapes``: more GLBs, ``(name, nodes, keys)`` each, for the scaling rows: ``long``
    (few channels of many keys) and ``wide`` (many channels of few keys), each at a base size
    and at four times its keys (``NAME_x4``: the same channels, four times the keys for
    ``long``, four times the channels for ``wide``). ``batch_files`` small GLBs of
    ``batch_nodes`` x ``batch_keys`` are the batch rows. ``usd_every_frame`` is a stage of
    ``usd_prims`` x ``usd_samples`` keyed at every frame.
    """

    name: str
    gltf_nodes: int
    gltf_keys: int
    usd_prims: int
    usd_samples: int
    hermite_tracks: int
    hermite_keys: int
    sphere: tuple[int, int]  # latitude bands, longitude segments of the mesh
    glb_shapes: tuple[tuple[str, int, int], ...]
    batch_files: int
    batch_nodes: int
    batch_keys: int


SIZES = {
    "full": Size(
        "full",
        2000,
        1000,
        10_000,
        100,
        2000,
        1000,
        (128, 256),
        (
            ("long", 10, 100_000),
            ("long_x4", 10, 400_000),
            ("wide", 10_000, 100),
            ("wide_x4", 40_000, 100),
        ),
        500,
        4,
        60,
    ),
    "small": Size(
        "small",
        20,
        50,
        50,
        20,
        200,
        100,
        (8, 16),
        (("long", 2, 500), ("long_x4", 2, 2000), ("wide", 50, 20), ("wide_x4", 200, 20)),
        5,
        2,
        10,
    ),
}

#: The scaling pairs: base shape and its four-times-the-keys counterpart.
SCALING = (("long", "long_x4"), ("wide", "wide_x4"))


def input_names(size: Size) -> dict[str, str]:
    """The file (or folder) names of the inputs of ``size``, by kind: ``glb``, ``usdc``,
    ``usda``, ``usdc_every`` (keyed at every frame), ``glb_SHAPE`` for each of
    ``glb_shapes``, ``batch`` (a folder of ``batch_files`` GLBs) and ``batch_one`` (a folder
    holding the first of them)."""
    stem = f"bench_{size.usd_prims}x{size.usd_samples}"
    names = {
        "glb": f"bench_{size.gltf_nodes}x{size.gltf_keys}.glb",
        "usdc": f"{stem}.usdc",
        "usda": f"{stem}.usda",
        "usdc_every": f"{stem}_every_frame.usdc",
    }
    for shape, nodes, keys in size.glb_shapes:
        names[f"glb_{shape}"] = f"bench_{shape}_{nodes}x{keys}.glb"
    names["batch"] = f"batch_{size.batch_files}x{size.batch_nodes}x{size.batch_keys}"
    names["batch_one"] = f"batch_1x{size.batch_nodes}x{size.batch_keys}"
    return names
