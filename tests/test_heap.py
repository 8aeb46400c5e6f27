"""The commands fix glibc's mmap threshold (``flexplan/heap.py``): an array of 1 MiB or
more freed goes back to the system, whatever was freed before it."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys

import pytest
import typer

from flexplan import cli, heap


def _glibc_with_mallinfo2() -> bool:
    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return False
    return hasattr(libc, "gnu_get_libc_version") and hasattr(libc, "mallinfo2")


# in a fresh process (the thresholds are the process's): a 4 MB array freed, then how
# many new mappings a 2 MB array takes (mallinfo2's hblks: chunks served by mmap)
_PROBE = """
import ctypes, sys
import numpy as np
from flexplan.heap import return_freed_memory

class Info(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (
        "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
        "uordblks", "fordblks", "keepcost")]

libc = ctypes.CDLL(None)
libc.mallinfo2.restype = Info
if sys.argv[1] == "set":
    assert return_freed_memory()
x = np.ones(4_000_000 // 8)
del x
before = libc.mallinfo2().hblks
y = np.ones(2_000_000 // 8)
print(libc.mallinfo2().hblks - before)
"""


def _new_mappings(mode: str) -> int:
    # (glibc's own tunables would set the thresholds for the "default" probe too)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], check=True, env=env,
                         capture_output=True, text=True).stdout
    return int(out)


@pytest.mark.skipif(not _glibc_with_mallinfo2(), reason="glibc's malloc (2.33 or later)")
def test_a_large_array_gets_its_own_mapping_after_a_larger_one_was_freed():
    # glibc by itself raises its threshold to the 4 MB freed: the 2 MB array comes from
    # the heap, where its space stays resident once freed between live arrays
    assert _new_mappings("default") == 0
    assert _new_mappings("set") == 1


def test_every_command_sets_the_policy(monkeypatch):
    calls = []
    monkeypatch.setattr(cli, "return_freed_memory", lambda: calls.append(1) or True)
    with pytest.raises(typer.Exit):
        cli.run_guarded(lambda: None)
    assert calls == [1]


def test_not_glibc_changes_nothing(monkeypatch):
    class Other:  # a C library with a mallopt that is not glibc's
        def mallopt(self, *args):  # pragma: no cover - must not be called
            raise AssertionError("called")

    monkeypatch.setattr(heap.ctypes, "CDLL", lambda *a, **k: Other())
    assert heap.return_freed_memory() is False
