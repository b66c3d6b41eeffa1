"""heli_sym.locks: one holder at a time, never a wait without end, never worse than no lock."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from heli_sym import locks

fcntl = pytest.importorskip("fcntl")
ROOT = Path(__file__).resolve().parents[2]


def _hold(lock: Path) -> int:
    """Another holder of ``lock`` (flock is per open file: a second descriptor of this process will do)."""
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def test_the_lock_is_held_in_the_block_and_its_file_removed_after(tmp_path):
    lock = tmp_path / "entry.lock"
    with locks.entry_lock(lock, "waiting", timeout=5) as held:
        assert held and lock.exists()
        fd = os.open(lock, os.O_RDWR)
        with pytest.raises(BlockingIOError):  # nobody else gets it meanwhile
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.close(fd)
    assert not lock.exists()


def test_a_held_lock_is_waited_for_with_one_line_and_taken_when_released(tmp_path, monkeypatch):
    monkeypatch.setattr(locks, "WAIT_NOTE_S", 0.05)
    lock, said = tmp_path / "entry.lock", []
    fd = _hold(lock)
    order = []

    def release():
        while not said:  # released only once the waiter has said it waits
            threading.Event().wait(0.01)
        order.append("released")
        os.unlink(lock)  # as a holder does: the waiter must lock the file there now, not the removed one
        os.close(fd)

    threading.Thread(target=release).start()
    with locks.entry_lock(lock, "waiting for another one", timeout=60, say=said.append) as held:
        order.append("held")
        assert held and lock.exists()
    assert order == ["released", "held"]
    assert said == ["waiting for another one"]
    assert not lock.exists()


def test_a_lock_that_stays_held_is_given_up_after_the_timeout(tmp_path):
    lock, said = tmp_path / "entry.lock", []
    fd = _hold(lock)
    try:
        with locks.entry_lock(lock, "waiting for X", timeout=0.3, say=said.append) as held:
            assert not held
        assert len(said) == 1 and said[0].startswith("waiting for X: gave up after") and "without the lock" in said[0]
        assert lock.exists()  # the holder's file: not removed by one that did not hold it
    finally:
        os.close(fd)


@pytest.mark.parametrize("case", ["missing folder", "no fcntl", "no locks on this file system"])
def test_no_lock_to_be_had_runs_the_block_unlocked_at_once(tmp_path, monkeypatch, case):
    lock, said = tmp_path / "entry.lock", []
    if case == "missing folder":
        lock = tmp_path / "gone" / "entry.lock"
    elif case == "no fcntl":
        monkeypatch.setattr(locks, "fcntl", None)
    else:
        class NoLocks:
            LOCK_EX = LOCK_NB = 0

            @staticmethod
            def flock(fd, how):
                raise OSError(37, "No locks available")

        monkeypatch.setattr(locks, "fcntl", NoLocks)
    with locks.entry_lock(lock, "waiting", timeout=60, say=said.append) as held:
        assert not held
    assert said == [] and not os.path.lexists(tmp_path / "gone") and not os.path.lexists(lock)


HOLDER = """
import sys, time
from pathlib import Path
from heli_sym import locks
with locks.entry_lock(Path(sys.argv[1]), "waiting", timeout=5):
    print("held", flush=True)
    time.sleep(600)
"""


def test_a_killed_holder_leaves_no_lock_behind(tmp_path):
    """flock dies with its process: a SIGKILL mid-block (no release run) blocks nobody."""
    lock = tmp_path / "entry.lock"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(lock)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout.readline().strip() == "held"
        with locks.entry_lock(lock, "waiting", timeout=0.2, say=lambda line: None) as held:
            assert not held  # it holds it
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
        assert lock.exists()  # left behind by the kill ...
        with locks.entry_lock(lock, "waiting", timeout=30) as held:
            assert held  # ... and free
        assert not lock.exists()
    finally:
        holder.kill()
        holder.wait()
