"""glibc's heap policy for heli-sym's own processes: the cli and the campaign workers.

A 60 s flight allocates about 45 MB of result arrays (the states, the log and its
per-channel copy, the wind table).  With glibc's defaults part of that memory is
given back to the kernel when a result is freed, and the next flight faults in
fresh zeroed pages: about 2 300 minor page faults a flight, measured at 3 % to 11 %
of a 60 s maneuver's ``simulate()`` call with the compiled step (1.5-7 ms of 53-62 ms).  Two settings keep it:

* ``M_MMAP_THRESHOLD`` = :data:`MMAP_THRESHOLD`: arrays below it come from the
  heap instead of a mapping of their own (glibc's adaptive threshold, which
  fixing it turns off, would not go higher either);
* ``M_TRIM_THRESHOLD`` = :data:`TRIM_THRESHOLD`: freed memory at the top of the
  heap is given back only beyond that much.

:func:`keep_freed_memory` sets both in this process (``heli-sym`` does at start, and
so does every campaign worker's preload; a library user may call it);
:func:`worker_environ` gives the same settings as the environment of a worker
process, which reads them before its first allocation (a variable the user's shell
already has wins there, but the preload's ``mallopt`` comes after it).
Nothing changes where the C library is not glibc.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "APPLIED", "keep_freed_memory", "worker_environ"]

#: Bytes: an allocation at least this large gets its own mapping (glibc's ``M_MMAP_THRESHOLD``; its adaptive
#: threshold stops at the same 32 MiB on 64-bit systems).
MMAP_THRESHOLD = 32 * 2**20
#: Bytes of freed memory kept at the top of the heap before glibc gives it back (``M_TRIM_THRESHOLD``).
TRIM_THRESHOLD = 128 * 2**20

#: ``[True]`` once :func:`keep_freed_memory` took in this process (a worker's preload sets it; tests read it).
APPLIED = [False]

# mallopt parameters of glibc's <malloc.h>
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def _glibc() -> ctypes.CDLL | None:
    """This process's C library when it is glibc (it has ``gnu_get_libc_version`` and ``mallopt``), else None."""
    if not sys.platform.startswith("linux"):  # CDLL(None) is a TypeError on Windows; macOS has no mallopt
        return None
    try:
        lib = ctypes.CDLL(None)
    except (OSError, TypeError):  # pragma: no cover - no dynamic loader (frozen or static builds)
        return None
    if not (hasattr(lib, "gnu_get_libc_version") and hasattr(lib, "mallopt")):
        return None
    return lib


def keep_freed_memory() -> bool:
    """Keep freed result arrays in this process's heap for the next flight (glibc only).

    Returns
    -------
    bool
        True when both settings took (glibc's ``mallopt`` returns 1 for each),
        False where the C library is not glibc or refused one.
    """
    lib = _glibc()
    if lib is None:
        return False
    lib.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    lib.mallopt.restype = ctypes.c_int
    ok_mmap = lib.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok_trim = lib.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    APPLIED[0] = ok_mmap and ok_trim
    return APPLIED[0]


def worker_environ() -> dict[str, str]:
    """The settings of :func:`keep_freed_memory` as environment variables of a new process.

    Returns
    -------
    dict of str
        ``MALLOC_MMAP_THRESHOLD_`` and ``MALLOC_TRIM_THRESHOLD_`` (glibc reads them at
        start; other C libraries ignore them).
    """
    return {"MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD), "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD)}
