"""How a worker's C allocator keeps the memory numpy frees, so that it is not re-faulted.

glibc's ``malloc`` serves a request of more than its threshold (128 KB at first) with a
fresh ``mmap`` and returns it to the system when freed; below that it takes the heap, and
returns the heap's free top to the system once it exceeds another threshold. The Hermite
module works a long track a block of keys at a time (:data:`retime.hermite.curve.BLOCK_KEYS`),
each block's temporaries a few hundred KB: with the defaults every block's come back as new
pages, which the system zeroes on first touch (about 4,000 page faults a million keys, a
third of the work there). :func:`keep_freed_memory` raises both thresholds in the worker
processes that run jobs, so such temporaries come from the heap and stay there: arrays of
a few MB and more are still mapped and unmapped as before, and at most
:data:`TRIM_BYTES` of freed heap is kept. Anything but glibc is left as it is.
"""

from __future__ import annotations

import sys

#: Requests up to this many bytes come from the heap (numpy's block temporaries, the
#: writer's chunks), larger ones from ``mmap`` as before.
MMAP_BYTES = 4 << 20
#: Free heap kept for the next requests before the rest goes back to the system.
TRIM_BYTES = 32 << 20

# glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def keep_freed_memory() -> bool:
    """Raise glibc's thresholds in this process (see the module); ``False`` if the C
    library is not glibc or refuses (nothing changed)."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        if not hasattr(libc, "gnu_get_libc_version"):  # musl has mallopt as a stub only
            return False
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_BYTES) and mallopt(_M_TRIM_THRESHOLD, TRIM_BYTES))
