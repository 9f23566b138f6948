"""Cyclic garbage collection paused while one file is worked on.

A large glTF is a JSON tree of a million small dicts and lists, and a large USD stage gives a
million short-lived Gf vectors: every pass of the collector walks them all and finds nothing
to free (they hold no reference cycles), and the passes grow with the file (a sixth of a run
on a 40,000-channel GLB). Reference counting still frees everything as usual; what a job
leaves in cycles is collected once collection is back on.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def collection_paused() -> Iterator[None]:
    """No cyclic garbage collection inside the block; the collector's state as it was after."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
