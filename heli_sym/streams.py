"""This process's standard streams: made usable at start, written as bytes, recognised behind a path.

:func:`open_standard_streams` puts /dev/null on a closed or read-only descriptor 0-2
and makes the text streams backslash-escape what their encoding cannot hold;
:func:`write_stream` writes UTF-8 bytes after what a stream holds;
:func:`is_own_stdout` / :func:`own_stream` tell a path (``/dev/stdout``, a link) that
is this process's own output, which :func:`heli_sym.fileio.write_user_target` writes
as the stream instead of reopening or truncating it; :class:`ReaderMayLeave`
(:func:`readers_may_leave`) lets a command run on when the reader of its stdout or
stderr leaves (``| head -1``).
"""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Any, Iterator

__all__ = ["open_standard_streams", "write_stream", "is_own_stdout", "own_stream", "ReaderMayLeave",
           "readers_may_leave"]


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
    try:
        stream.flush()
        if hasattr(stream, "buffer"):
            stream.buffer.write(data)
        else:
            stream.write(data.decode("utf-8"))
        stream.flush()
    except BrokenPipeError:  # the reader left (| head): the rest of the command goes on (ReaderMayLeave)
        _null_behind(stream)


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


def _null_behind(stream: Any) -> None:
    """Put /dev/null behind ``stream``'s descriptor (its reader left), so what follows is written and dropped."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
    finally:
        os.close(null)


class ReaderMayLeave:
    """A standard stream whose reader may go away (``| head -1``, ``| true``): then its text is dropped.

    A broken pipe on ``sys.stdout`` made the first ``print`` of a command raise, and the
    command stopped before writing its files (``derive --out d | true`` wrote nothing and
    exited 0; ``verify``'s exit 1 was lost).  This wrapper puts /dev/null behind the
    descriptor at the first broken pipe, so the command runs to its end, writes its
    outputs and returns its own exit code.

    Parameters
    ----------
    stream : text stream
        ``sys.stdout`` or ``sys.stderr`` (with a ``fileno``).
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)

    def write(self, text: str) -> int:
        """Write ``text``; a reader that left makes it go to /dev/null.

        Parameters
        ----------
        text : str

        Returns
        -------
        int
            Characters taken.
        """
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            _null_behind(self._stream)
            return len(text)

    def flush(self) -> None:
        """Flush; a reader that left makes what was held go to /dev/null."""
        try:
            self._stream.flush()
        except BrokenPipeError:
            _null_behind(self._stream)
            with contextlib.suppress(BrokenPipeError):
                self._stream.flush()


@contextlib.contextmanager
def readers_may_leave() -> Iterator[None]:
    """``sys.stdout`` and ``sys.stderr`` as :class:`ReaderMayLeave` in the block (streams with a descriptor only).

    Yields
    ------
    None
    """
    saved = sys.stdout, sys.stderr
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        try:
            stream.fileno()
        except (AttributeError, OSError, ValueError):  # a test's capture: nothing to wrap
            continue
        setattr(sys, name, ReaderMayLeave(stream))
    try:
        yield
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        sys.stdout, sys.stderr = saved

