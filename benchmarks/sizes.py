"""The sizes of a benchmark run (standard library only, so the runner stays small)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Size:
    """The dimensions of one benchmark run."""

    name: str
    gltf_nodes: int
    gltf_keys: int
    usd_prims: int
    usd_samples: int
    hermite_tracks: int
    hermite_keys: int
    sphere: tuple[int, int]  # latitude bands, longitude segments of the mesh


SIZES = {
    "full": Size("full", 2000, 1000, 10_000, 100, 2000, 1000, (128, 256)),
    "small": Size("small", 20, 50, 50, 20, 200, 100, (8, 16)),
}


def input_names(size: Size) -> dict[str, str]:
    """The file names of the inputs of ``size``: ``glb``, ``usdc`` and ``usda``."""
    stem = f"bench_{size.usd_prims}x{size.usd_samples}"
    return {
        "glb": f"bench_{size.gltf_nodes}x{size.gltf_keys}.glb",
        "usdc": f"{stem}.usdc",
        "usda": f"{stem}.usda",
    }
