"""The identity of the running heli-sym code: one hash of every file of the installed package.

Two processes give the same numbers for the same inputs only when they run the same
code.  A campaign's workers on a given scheduler (``--scheduler``) may have been started
from another checkout or another version; :func:`package_hash` is what the campaign
compares before it trusts a worker (:func:`heli_sym.campaign.runner.cluster_client`),
and the first argument of every task the campaign submits (:func:`run_checked`), so a
worker that joins later refuses the work.

The hash covers the files a wheel of heli-sym ships (:data:`SUFFIXES`: the sources, the
data tables, the C and Jinja templates; files of other types, ``__pycache__`` and compiled
libraries do not count, but a scratch ``.py`` left in the package folder does), in sorted relative-path order, each as
``path NUL size NUL bytes``, after the version.  It is computed once per process, when this
module is imported (about 5 ms): the files a process loaded its code from may change later (a
``git pull`` in the checkout), and the hash must be that of the code it runs.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Callable

from heli_sym import __version__
from heli_sym.errors import WorkerCodeError

__all__ = ["SUFFIXES", "package_hash", "tree_hash", "check_same_code", "run_checked"]

#: File types of the package that make up its code (what ``pyproject.toml`` ships: sources and package data).
SUFFIXES = (".py", ".toml", ".j2", ".c", ".h")
_SKIP_DIRS = {"__pycache__"}
_HASH: list[str] = []


def _files(root: Path) -> list[Path]:
    return sorted((p for p in root.rglob("*") if p.name.endswith(SUFFIXES) and p.is_file()
                   and not _SKIP_DIRS.intersection(p.relative_to(root).parts)),
                  key=lambda p: p.relative_to(root).as_posix())


def package_hash() -> str:
    """SHA-256 (hex) of the heli-sym version and every source and data file of this process's package.

    Returns
    -------
    str
        64 hex digits; the same in every process that imports the same files.
    """
    if not _HASH:
        _HASH.append(tree_hash(Path(__file__).resolve().parent))
    return _HASH[0]


def tree_hash(root: Path) -> str:
    """SHA-256 (hex) of the heli-sym version and the :data:`SUFFIXES` files under ``root``.

    Parameters
    ----------
    root : pathlib.Path
        A folder.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256(f"heli-sym {__version__}\0".encode())
    for p in _files(root):
        data = p.read_bytes()
        h.update(p.relative_to(root).as_posix().encode() + b"\0" + str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()


def check_same_code(expected: str | None, where: str = "this worker") -> None:
    """Raise :class:`WorkerCodeError` when ``expected`` (a sender's :func:`package_hash`) is not this process's.

    Parameters
    ----------
    expected : str or None
        The sender's hash; None (a caller that sends none: nothing to compare) is accepted.
    where : str, default "this worker"
        Names the process in the message.

    Raises
    ------
    WorkerCodeError
        The hashes differ.
    """
    if expected is None:
        return
    mine = package_hash()
    if expected != mine:
        raise WorkerCodeError(f"{where} runs different heli-sym code (package hash {mine[:12]}, the campaign's "
                              f"{str(expected)[:12]}); start the workers from the same installation as the client")


def run_checked(expected: str, func: Callable[..., Any], *args: Any) -> Any:
    """``func(*args)`` after :func:`check_same_code` (the form every campaign task is submitted in).

    Parameters
    ----------
    expected : str
        The sender's :func:`package_hash`.
    func : callable
        The task (pickled by reference, so it is this process's code that runs).
    *args
        Its arguments.

    Returns
    -------
    object
        What ``func`` returns.

    Raises
    ------
    WorkerCodeError
        This process runs different code.
    """
    check_same_code(expected)
    return func(*args)


package_hash()  # at import: the code this process loaded, whatever its files become later
