"""Freed memory back to the system: a fixed glibc ``malloc`` threshold for the commands.

A plan allocates and frees numpy arrays of a few hundred kB to a few MB thousands of times
(the stacked joint systems of a gradient batch, the linearized model's Jacobian). glibc
serves such an array by ``mmap`` at first, but raises its threshold each time one is freed
(up to 32 MB), so later ones come from the heap, where the space they leave between live
arrays is seldom given back: the resident memory of a process grows well past what is
alive (gentle 6x4, one plan, 90 s: 45 MB of arrays at their peak, the process 90 MB above
its start). A fixed threshold keeps every array of ``MMAP_THRESHOLD`` or more in its own
mapping, returned when it is freed, and the heap is trimmed from ``TRIM_THRESHOLD`` of
free space at its top.

Set once per process by the command line (``flexplan.cli.run_guarded``), not by the
library: how a host process manages its heap is its own business. Not glibc (macOS, musl):
nothing is changed.
"""

from __future__ import annotations

import ctypes

#: Arrays of this many bytes or more get a mapping of their own [B]: 1 MiB (at 128 kiB,
#: glibc's starting value, Example 1's plan was ~10% slower for the page faults of every
#: new mapping; at 1 MiB it was not slower).
MMAP_THRESHOLD = 1 << 20
#: Free space at the heap's top beyond which it is given back [B].
TRIM_THRESHOLD = 1 << 20

#: ``mallopt`` parameters (glibc's ``malloc.h``).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def return_freed_memory() -> bool:
    """Fix glibc's mmap and trim thresholds (``MMAP_THRESHOLD``, ``TRIM_THRESHOLD``) for
    this process. Returns whether they were set (False where the C library is not glibc).
    """
    try:
        libc = ctypes.CDLL(None)  # the process's own symbols, the C library's among them
        # (``ctypes.util.find_library`` runs ldconfig: ~4 ms of every command's start)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    if not hasattr(libc, "gnu_get_libc_version"):  # another C library's mallopt
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
