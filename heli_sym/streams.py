"""This process's standard streams: made usable at start, written as bytes, recognised behind a path.

:func:`open_standard_streams` puts /dev/null on a closed or read-only descriptor 0-2
and makes the text streams backslash-escape what their encoding cannot hold;
:func:`write_stream` writes UTF-8 bytes after what a stream holds;
:func:`is_own_stdout` / :func:`own_stream` tell a path (``/dev/stdout``, a link) that
is this process's own output, which :func:`heli_sym.fileio.write_user_target` writes
as the stream instead of reopening or truncating it.
"""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["open_standard_streams", "write_stream", "is_own_stdout", "own_stream"]


def write_stream(stream: Any, data: bytes) -> None:
    """``data`` (UTF-8 bytes) on ``stream`` after what it already holds, whatever the stream's encoding.

    Written to the stream's byte buffer (JSON is UTF-8 on an ASCII terminal too); a stream
    without one (a test's capture) gets the decoded text.

    Parameters
    ----------
    stream : text stream
        ``sys.stdout`` or ``sys.stderr``.
    data : bytes
    """
    stream.flush()
    if hasattr(stream, "buffer"):
        stream.buffer.write(data)
    else:
        stream.write(data.decode("utf-8"))
    stream.flush()


def is_own_stdout(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` (links followed, e.g. ``/dev/stdout``) is this process's standard output.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    bool
    """
    try:
        return own_stream(os.stat(path)) is sys.stdout
    except OSError:
        return False


def own_stream(st: os.stat_result) -> Any:
    """``sys.stdout`` or ``sys.stderr`` when ``st`` is the file behind its descriptor (1 or 2), else None.

    Parameters
    ----------
    st : os.stat_result
        A file's status (links followed).

    Returns
    -------
    text stream or None
    """
    for fd, stream in ((1, sys.stdout), (2, sys.stderr)):
        try:
            own = os.fstat(fd)
        except OSError:
            continue
        if stream is not None and (own.st_dev, own.st_ino) == (st.st_dev, st.st_ino):
            return stream
    return None


def _unusable(fd: int) -> bool:
    """Whether descriptor ``fd`` is closed, or (1 and 2) open for reading only."""
    try:
        os.fstat(fd)
    except OSError:
        return True
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return False
    return fd != 0 and fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_ACCMODE == os.O_RDONLY


def open_standard_streams() -> list[int]:
    """Put /dev/null on each of the descriptors 0, 1, 2 that is closed or cannot be written; return those.

    Text that the streams' encoding cannot hold (a non-ASCII scenario name under
    ``PYTHONIOENCODING=ascii`` or ``LC_ALL=C``) is written as backslash escapes instead of
    raising ``UnicodeEncodeError``.  A closed stderr would otherwise be the descriptor of the next file opened (a report's
    output, say), which every warning line would then be written into; Python sets
    ``sys.stdout`` / ``sys.stderr`` to None for a stream closed at start.  A launcher
    run with ``2>&-`` may leave its own script open for reading there (pyenv's shims
    do), where every write fails.

    Returns
    -------
    list of int
        The descriptors that were closed or not writable (now /dev/null).
    """
    closed = []
    for fd in (0, 1, 2):
        if _unusable(fd):
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
            closed.append(fd)
    if sys.stdout is None or 1 in closed:
        sys.stdout = open(1, "w", encoding="utf-8", errors="backslashreplace", closefd=False)
    if sys.stderr is None or 2 in closed:
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", closefd=False)
    for stream in (sys.stdout, sys.stderr):  # a name in 'ü' or a helicopter emoji on an ASCII terminal: \xfc, no traceback
        if hasattr(stream, "reconfigure") and stream.errors == "strict":
            stream.reconfigure(errors="backslashreplace")
    return closed
