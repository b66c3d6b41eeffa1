"""Ctrl-C and SIGTERM during a command: one line and exit 130 / 143, also when they arrive inside CasADi.

While a command runs (:func:`handled`), SIGINT raises ``KeyboardInterrupt`` and SIGTERM
:class:`Terminated` (a ``BaseException``, so no ``except Exception`` takes it for a failed
run), so every ``finally`` and ``with`` of the command runs and nothing is left
half-written.  An exception raised by a signal handler inside a CasADi call is often
lost: SWIG's overload resolution swallows it and tries the next signature, or reports
it as ``NotImplementedError: Wrong number or type of arguments`` (fault sweep 7a
measured 3 in 4 lost in a loop of ``SX`` additions).  So the handlers also *record*
the signal (:func:`pending`):

* the loops of long work ask :func:`check` between their steps (the flight chunks, the
  progress lines), which raises the recorded signal's exception again;
* the command line (:func:`heli_sym.cli.main`) takes any exception while a signal is
  recorded for that signal, and a command that returns while one is recorded as
  interrupted (its outputs are then whole: every write is atomic).

Only the first signal raises; a second one (a user pressing Ctrl-C again) is only
recorded, so it cannot land in the rollback of the first one's unwinding.  :func:`check`
raises in whatever thread calls it (a worker thread's job then ends with it as its error).

Only in the main thread (signals go there); elsewhere :func:`handled` changes nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Iterator

__all__ = ["Terminated", "handled", "pending", "check", "note", "run", "EXIT_CODES"]

#: The exit code of a command stopped by each signal (128 + the signal's number, as a shell reports it).
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

_PENDING: list[int] = []  # the signals received since handled() began, in order
_RAISED: list[int] = []  # the signal a handler has raised (at most one: later ones are recorded only)


class Terminated(BaseException):
    """SIGTERM arrived: unwound like a Ctrl-C (not an ``Exception``, so no catch-all takes it for a failed run)."""


def _exception(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def _on_signal(signum: int, frame: Any) -> None:
    note(signum)
    if not _RAISED:  # a second Ctrl-C is only recorded: raised, it could land in a rollback of the first's unwinding
        _RAISED.append(signum)
        raise _exception(signum)


def note(signum: int) -> None:
    """Record ``signum`` as received (a handler that defers it, e.g. while a Dask cluster starts, calls this too).

    Parameters
    ----------
    signum : int
        ``signal.SIGINT`` or ``signal.SIGTERM``.
    """
    if signum not in _PENDING:
        _PENDING.append(signum)


def pending() -> int | None:
    """The first signal received while :func:`handled` is in force, or None.

    Returns
    -------
    int or None
        ``signal.SIGINT`` or ``signal.SIGTERM``.
    """
    return _PENDING[0] if _PENDING else None


def check() -> None:
    """Raise the exception of a signal received meanwhile (one a CasADi call swallowed); nothing otherwise.

    Raises
    ------
    KeyboardInterrupt, Terminated
        For a recorded SIGINT or SIGTERM.
    """
    if _PENDING:
        raise _exception(_PENDING[0])


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """SIGINT and SIGTERM raise (and are recorded) in the block; the previous handlers are put back after.

    Yields
    ------
    None
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _PENDING.clear()
    _RAISED.clear()
    previous = {s: signal.signal(s, _on_signal) for s in EXIT_CODES}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _PENDING.clear()
        _RAISED.clear()


def run(func: Any, *args: Any) -> Any:
    """``func(*args)`` under :func:`handled`; a signal received meanwhile wins over what ``func`` did.

    Whatever ``func`` raised while a signal was recorded (a ``NotImplementedError`` that
    was a Ctrl-C inside CasADi, say), and a return after one that CasADi swallowed, end
    as that signal's exception.

    Parameters
    ----------
    func : callable
    *args
        Its arguments.

    Returns
    -------
    Any
        What ``func`` returned, when no signal arrived.

    Raises
    ------
    KeyboardInterrupt, Terminated
        A SIGINT or SIGTERM arrived.
    """
    with handled():
        try:
            out = func(*args)
        except (KeyboardInterrupt, Terminated, SystemExit):
            raise
        except BaseException:
            if _PENDING:
                raise _exception(_PENDING[0]) from None
            raise
        check()
        return out

