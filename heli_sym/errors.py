"""Exceptions for heli-sym.

Every error a *user* can cause (bad gains, malformed TOML, unknown names,
singular configurations, diverging flights) is a :class:`HeliSymError`.
The command-line layer prints its message on one line and exits with
``exit_code`` instead of showing a traceback.
"""

from __future__ import annotations

import errno as _errno
import unicodedata as _unicodedata

__all__ = ["HeliSymError", "ParameterError", "ConfigError", "SimulationError", "OutputError", "CompileError",
           "WorkerCodeError", "ClusterLostError", "RUN_FAILURE_ERRNOS", "write_error", "one_line", "LONGEST_LINE"]

_ESCAPES = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
#: Longest error line: what a message quotes of the user's text beyond it is left out in the middle.
LONGEST_LINE = 600


def one_line(message: str, longest: int | None = LONGEST_LINE) -> str:
    """A message on one line whatever it quotes: control characters (a path's newline, tab or ESC) escaped.

    Line breaks and tabs as ``\\n``, ``\\r``, ``\\t``, every other C0/C1 control character as ``\\xNN``,
    so a quoted name can neither split the line nor send a terminal escape sequence; a line longer than
    ``longest`` characters keeps its start and its end (the advice).

    Parameters
    ----------
    message : str
        The whole line as printed (``heli-sym: error: ...``).
    longest : int or None, default LONGEST_LINE
        Longest result; None: no cut (a warning listing what failed keeps every item).

    Returns
    -------
    str
    """
    line = "".join(_ESCAPES.get(c, f"\\x{ord(c):02x}") if _unicodedata.category(c) == "Cc" else c for c in message)
    if longest is not None and len(line) > longest:  # a 500 000-character key quoted twice made a 1 MB line
        head, tail = longest * 2 // 3, longest // 4
        line = f"{line[:head]} ...[{len(line) - head - tail} characters left out]... {line[-tail:]}"
    return line


class HeliSymError(Exception):
    """Base class of the user-facing errors; message is one line."""

    exit_code = 2


class ParameterError(HeliSymError, ValueError):
    """A parameter or gain set is malformed (wrong key, shape, type, value)."""


class ConfigError(HeliSymError, ValueError):
    """A scenario or configuration file is malformed or names something unknown."""


class SimulationError(HeliSymError, RuntimeError):
    """A run stopped: singular configuration or divergence."""

    exit_code = 1


class OutputError(HeliSymError):
    """Writing a result failed for the machine, not the command line (a full disk, a quota, an I/O error)."""

    exit_code = 1


class CompileError(HeliSymError):
    """The C compiler failed on generated code (or did not finish in time)."""

    exit_code = 1


class WorkerCodeError(HeliSymError):
    """A process runs different heli-sym code from the one that sent it work (:mod:`heli_sym.identity`)."""


class ClusterLostError(HeliSymError):
    """The Dask scheduler of a campaign was lost, froze or kept no worker: the campaign cannot finish (exit 1)."""

    exit_code = 1


#: errno values of a write that fails the run (exit 1) rather than the command line (exit 2).
RUN_FAILURE_ERRNOS = frozenset({_errno.ENOSPC, _errno.EDQUOT, _errno.EIO, _errno.EFBIG})


def write_error(target: object, exc: OSError) -> HeliSymError:
    """The one-line error of a failed write of the user's ``target`` (never an internal name).

    Parameters
    ----------
    target : path-like or str
        The file or folder the user asked for.
    exc : OSError
        The failure.

    Returns
    -------
    HeliSymError
        An :class:`OutputError` (exit 1) for a full disk, a quota or an I/O error, else a
        :class:`HeliSymError` (exit 2: the path is wrong).
    """
    cls = OutputError if exc.errno in RUN_FAILURE_ERRNOS else HeliSymError
    return cls(f"cannot write {target}: {exc.strerror or exc}")
