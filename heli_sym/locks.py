"""Advisory locks between processes on one file-system entry (the compile cache, a report's or an output set's folder).

:func:`entry_lock` holds an exclusive ``flock`` on a lock file beside (or in) what
it guards, so two heli-sym processes never build the same cache entry, install
into the same report folder or rename two output sets into one folder at once.  It never makes things worse than no lock:

* where ``fcntl`` is missing, or the lock file cannot be made (a read-only or full
  cache, a file system without locks), the work goes on unlocked;
* a holder that is killed cannot block anyone: the kernel releases its ``flock``
  when its last descriptor closes, i.e. when the process ends;
* a holder that is alive but stuck (stopped, hung) is waited for at most
  ``timeout`` seconds, with one line after :data:`WAIT_NOTE_S`; then the work goes
  on unlocked (every writer renames complete files into place, so an unlocked
  race wastes work and never leaves a broken file; two output sets renamed into one
  folder unlocked may then mix).

The lock file is removed by its holder on release (a holder killed meanwhile leaves an
empty, unlocked file, which the next holder reuses and removes); a
waiter that then holds the removed file's lock sees the path name another file
(or none) and takes the lock again on the current one.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

from heli_sym.errors import one_line

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["WAIT_NOTE_S", "LOCK_NAME", "entry_lock", "lock_path", "remove_unheld"]

#: Seconds of waiting for another process's lock before one line says so.
WAIT_NOTE_S = 3.0
#: Longest pause between two tries of a held lock [s].
_POLL_MAX_S = 0.2


def lock_path(path: Path) -> Path:
    """The lock file of the entry ``path``: ``path`` with ``.lock`` appended to its name.

    Parameters
    ----------
    path : pathlib.Path
        The entry guarded (a cache entry).

    Returns
    -------
    pathlib.Path
    """
    return path.with_name(path.name + ".lock")


def _say(message: str) -> None:
    print(one_line(f"heli-sym: {message}", None), file=sys.stderr)  # a folder's tab or ESC escaped


def _open(lock: Path) -> int | None:
    """A descriptor of ``lock`` (created when missing), or None when it cannot be made."""
    try:
        return os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0),
                       0o666)
    except OSError:
        return None


def _is_current(fd: int, lock: Path) -> bool:
    """Whether ``lock`` still names the file ``fd`` is open on (a holder removes it on release)."""
    try:
        st, now = os.fstat(fd), os.stat(lock, follow_symlinks=False)
    except OSError:
        return False
    return (st.st_dev, st.st_ino) == (now.st_dev, now.st_ino)


#: The name of a lock file made here: an output set's or a report's folder lock, a compiled library's entry lock.
LOCK_NAME = re.compile(r"^\.heli-sym-[a-z]+\.lock$|\.so\.lock$")


def remove_unheld(lock: Path, older_than: float) -> bool:
    """Remove the lock file ``lock`` a killed holder left: empty, unchanged for ``older_than`` s, held by nobody.

    Removed while holding its lock, as a holder does on release (a waiter that then locks
    the removed file sees the path gone, :func:`_is_current`, and locks the current one).

    Parameters
    ----------
    lock : pathlib.Path
    older_than : float
        Seconds since its last change.

    Returns
    -------
    bool
        Whether it was removed.
    """
    if fcntl is None:
        return False
    try:
        fd = os.open(lock, os.O_RDWR | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return False
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size or time.time() - st.st_mtime < older_than:
            return False
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held by a live process: BlockingIOError, kept
        if not _is_current(fd, lock):
            return False
        os.unlink(lock)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def _acquire(lock: Path, timeout: float, waiting: str, say: Callable[[str], None]) -> int | None:
    """The descriptor holding the lock of ``lock``, or None (no lock to be had, or ``timeout`` passed)."""
    if fcntl is None:
        return None
    t0, pause, noted = time.monotonic(), 0.01, False
    while True:
        fd = _open(lock)
        if fd is None:
            return None
        try:
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    waited = time.monotonic() - t0
                    if waited >= timeout:
                        say(f"{waiting}: gave up after {waited:.0f} s, going on without the lock")
                        os.close(fd)
                        return None
                    if not noted and waited >= WAIT_NOTE_S:
                        say(waiting)
                        noted = True
                    time.sleep(pause)
                    pause = min(2 * pause, _POLL_MAX_S)
        except OSError:  # ENOLCK (a file system without locks: nobody locks it) and the like: no lock, no file
            with contextlib.suppress(OSError):
                os.unlink(lock)
            os.close(fd)
            return None
        except BaseException:  # an interrupt while waiting
            os.close(fd)
            raise
        if _is_current(fd, lock):
            return fd
        os.close(fd)  # the holder removed the file we locked: lock the one there now


@contextlib.contextmanager
def entry_lock(lock: Path, waiting: str, timeout: float,
               say: Callable[[str], None] = _say) -> Iterator[bool]:
    """Hold the exclusive lock of the file ``lock`` for the ``with`` block (see the module's notes).

    Parameters
    ----------
    lock : pathlib.Path
        The lock file (made when missing, removed on release); its folder must exist.
    waiting : str
        The line said after :data:`WAIT_NOTE_S` s of waiting, e.g. ``"waiting for another
        heli-sym process compiling x"``.
    timeout : float
        Seconds to wait at most; then the block runs without the lock (one line says so).
    say : callable, optional
        How a line is said (default: ``heli-sym: <line>`` on stderr).

    Yields
    ------
    bool
        True when the lock is held, False when the block runs without it.
    """
    fd = _acquire(Path(lock), timeout, waiting, say)
    try:
        yield fd is not None
    finally:
        if fd is not None:
            with contextlib.suppress(OSError):  # removed while held: a waiter on it retries on a new file
                os.unlink(lock)
            os.close(fd)  # releases the lock
