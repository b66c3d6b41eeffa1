"""Exceptions for heli-sym.

Every error a *user* can cause (bad gains, malformed TOML, unknown names,
singular configurations, diverging flights) is a :class:`HeliSymError`.
The command-line layer prints its message on one line and exits with
``exit_code`` instead of showing a traceback.
"""

from __future__ import annotations

import errno as _errno

__all__ = ["HeliSymError", "ParameterError", "ConfigError", "SimulationError", "OutputError", "CompileError",
           "WorkerCodeError", "ClusterLostError", "RUN_FAILURE_ERRNOS", "write_error"]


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
