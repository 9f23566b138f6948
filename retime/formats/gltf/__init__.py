"""glTF 2.0 (``.gltf`` with external or embedded buffers, and ``.glb``).

Reads every animation channel as a track, and writes smoothed tracks back as CUBICSPLINE
samplers with the rest of the asset unchanged.
"""

from .reader import read
from .writer import leaves_alone, write

NAME = "glTF"
SUFFIXES = (".gltf", ".glb")

__all__ = ["NAME", "SUFFIXES", "leaves_alone", "read", "write"]
