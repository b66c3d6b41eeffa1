"""heli_sym.heap: freed result arrays stay in the heap (glibc), and the workers get the same settings."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from heli_sym import heap

_GLIBC = sys.platform.startswith("linux") and heap._glibc() is not None

# a flight's arrays, allocated, written and freed three times; minor page faults of the last two rounds
_SERIES = """
import resource, sys
import numpy as np
from heli_sym import heap
if sys.argv[1] == "keep":
    assert heap.keep_freed_memory()
def flight():
    a = np.empty((60001, 35)); a[:] = 1.0
    b = np.empty((60, 30, 1000)); b[:] = 1.0
    c = b.transpose(1, 0, 2).copy()
    del a, b, c
flight()
r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
flight(); flight()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", _SERIES, mode], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not _GLIBC, reason="glibc's mallopt")
def test_kept_memory_serves_the_next_flight_without_fresh_pages():
    # 45 MB of fresh pages would be thousands of faults (4 KiB pages); kept in the heap, next to none
    assert _faults("keep") < 100


def test_workers_get_the_same_settings_by_environment():
    env = heap.worker_environ()
    assert env == {"MALLOC_MMAP_THRESHOLD_": str(heap.MMAP_THRESHOLD),
                   "MALLOC_TRIM_THRESHOLD_": str(heap.TRIM_THRESHOLD)}
    assert 0 < heap.MMAP_THRESHOLD <= heap.TRIM_THRESHOLD  # kept memory can hold what the heap serves


def test_a_flight_faults_in_fresh_pages_without_it():
    """The test above can fail: without the settings the same series faults (unless the kernel's pages are huge)."""
    if not _GLIBC:
        pytest.skip("glibc's mallopt")
    thp = Path("/sys/kernel/mm/transparent_hugepage/enabled")
    if thp.exists() and "[always]" in thp.read_text():
        pytest.skip("transparent huge pages always on: few faults either way")
    assert _faults("default") > 500
