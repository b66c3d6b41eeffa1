"""Where a command's outputs go: checked before the work, and kept apart from each other.

:func:`check_writable` refuses an output folder or a ``--json`` file that cannot be written
before any work is done (one line, exit 2); :func:`json_apart` refuses a ``--json`` file
that is also one of the files the command writes (the figure or the data would be silently
replaced by the JSON, or the other way round), and :func:`inputs_apart` an output that is one of
the files the command reads (``verify --gains g.toml --json g.toml`` replaced the gain file), both
before the work and before anything is written.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any, Callable, Iterable, Tuple

from heli_sym.errors import HeliSymError
from heli_sym.fileio import folder_problem, write_user_target
from heli_sym.jsontext import json_text
from heli_sym.streams import own_stream

__all__ = ["check_writable", "json_apart", "inputs_apart", "same_file", "json_with_outputs", "refuse_foreign",
           "MARKER_BYTES", "Owned"]

#: A folder and the rule of the names a command writes into it (``(out, campaign.outputs.is_campaign_file)``):
#: for outputs whose names are known only after the work (a campaign's figures), their pattern before it.
Owned = Tuple["str | os.PathLike[str]", Callable[[str], bool]]

#: Bytes at the start of a file that :func:`refuse_foreign` looks for the generator's marker in.
MARKER_BYTES = 4096


def check_writable(folder: str | None = None, json_file: str | None = None) -> None:
    """Fail before the work when an output cannot be written (a usage error, exit 2).

    Parameters
    ----------
    folder : str, optional
        An output folder (made when missing).
    json_file : str, optional
        A file for the JSON document (``-`` is stdout; a link, pipe or device is written through).

    Raises
    ------
    HeliSymError
        Naming the target and what is in the way.
    """
    for target, is_file in ((folder, False), (json_file, True)):
        if target in (None, "-"):
            continue
        p = Path(str(target))
        if str(target) == "" or (is_file and p.is_dir()):
            raise HeliSymError(f"cannot write {str(target)!r}: a file name is needed (use - for stdout)")
        if is_file and p.is_symlink() and not p.exists():  # a link to a file yet to be made: written through
            home = Path(os.path.realpath(p)).parent
            problem = folder_problem(home) if home.is_dir() else f"{home} does not exist"
            if problem is not None:
                raise HeliSymError(f"cannot write {target}: it links to {os.readlink(p)!r}, and {problem}")
            continue
        if is_file and (p.is_symlink() or (p.exists() and not p.is_file())):
            if not os.access(p, os.W_OK):  # a link, a pipe or a device (/dev/stdout) is written through
                raise HeliSymError(f"cannot write {target}: not writable")
            continue  # (an existing regular file is replaced by a rename: its folder is checked below)
        problem = folder_problem(p.parent if is_file else p)
        if problem is not None:
            raise HeliSymError(f"cannot write {target}: {problem}")


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether ``a`` and ``b`` name one file: the same path once links are resolved, or the same inode.

    Parameters
    ----------
    a, b : path-like

    Returns
    -------
    bool
        True for ``x/../f`` and ``f``, a link and its target, two hard links of one file.
    """
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samestat(os.stat(a), os.stat(b))
    except (OSError, ValueError):  # one is missing (a file yet to be made): not the other one
        return False


def _owned_by(path: str | os.PathLike[str], owned: Owned | None) -> str | None:
    """``path``'s name when it is in ``owned``'s folder (links resolved) and its rule takes the name, else None."""
    if owned is None:
        return None
    real = os.path.realpath(path)
    name = os.path.basename(real)
    return name if os.path.dirname(real) == os.path.realpath(owned[0]) and owned[1](name) else None


def json_apart(json_file: str | None, paths: Iterable[str | os.PathLike[str]], owned: Owned | None = None) -> None:
    """Refuse a ``--json`` file that is one of ``paths``, the files the command is about to write.

    Parameters
    ----------
    json_file : str or None
        The ``--json`` argument (``None`` or ``-``: nothing to compare).
    paths : iterable of path-like
        The command's other outputs.
    owned : (folder, rule), optional
        Outputs known by their pattern only (:data:`Owned`): a file of ``folder`` whose name ``rule`` takes.

    Raises
    ------
    HeliSymError
        Naming the file both would write (a usage error: nothing has been written).
    """
    if json_file in (None, "-"):
        return
    name = _owned_by(json_file, owned)
    for p in paths:
        if same_file(p, json_file):
            name = Path(p).name
            break
    if name is not None:
        raise HeliSymError(f"--json {json_file} is also an output of this command ({name}); "
                           "name another file for the JSON")


def inputs_apart(inputs: Iterable[tuple[str, str | os.PathLike[str]]],
                 outputs: Iterable[tuple[str, str | os.PathLike[str] | None]], owned: Owned | None = None) -> None:
    """Refuse an output that is one of the files the command reads (it would be replaced by the output).

    Parameters
    ----------
    inputs : iterable of (str, path-like)
        What each input file is (``"the --gains file"``) and its path; a named gain set or a
        built-in scenario is no file and is left out by the caller.
    outputs : iterable of (str, path-like or None)
        The option that names each output (``"--json"``, ``"--out"``) and its path (None, ``-``: none).
    owned : (folder, rule), optional
        Outputs known by their pattern only (:data:`Owned`), named by ``--out``.

    Raises
    ------
    HeliSymError
        Naming the output and the input (a usage error, before the work: nothing has been written).
    """
    outputs = [(label, p) for label, p in outputs if p not in (None, "-")]
    for what, inp in inputs:
        if not os.path.lexists(inp):  # not there: its reader says so, and nothing of the user's is replaced
            continue
        hit = next(((label, p) for label, p in outputs if same_file(p, inp)), None)
        if hit is None and (name := _owned_by(inp, owned)) is not None:
            hit = ("--out", os.path.join(owned[0], name))
        if hit is not None:
            raise HeliSymError(f"{hit[0]} {hit[1]} is {what}, an input of this command: it would be replaced; "
                               "name another file for the output")


def json_with_outputs(data: Any, target: str | None, files: dict[Path, bytes]) -> bool:
    """Put the ``--json`` document with a command's output set; True when it is written that way.

    A plain file joins ``files`` (one set: all written, or none); a device, pipe or link is written
    at once, before the set, so its failure (``/dev/full``) leaves the outputs unwritten; stdout
    (``-``) is left to the caller, which prints it at the end (False).

    Parameters
    ----------
    data : object
        The JSON document (strict JSON: :func:`heli_sym.jsontext.json_text`).
    target : str or None
        The ``--json`` argument.
    files : dict of Path to bytes
        The command's output set, about to be written (:func:`heli_sym.fileio.atomic_write_set`);
        the JSON file is added to it.

    Returns
    -------
    bool

    Raises
    ------
    HeliSymError
        ``target`` is one of ``files`` (:func:`json_apart`).
    OSError
        The device, pipe or link could not be written.
    """
    if target in (None, "-"):
        return False
    json_apart(target, files)
    p = Path(target)
    if p.is_symlink() or (p.exists() and not p.is_file()):
        write_user_target(target, json_text(data).encode("utf-8"))
    else:
        files[p] = json_text(data).encode("utf-8")
    return True


def refuse_foreign(paths: Iterable[str | os.PathLike[str]], marker: str | tuple[str, ...], command: str) -> None:
    """Refuse to replace a regular file that ``command`` did not write (no ``marker`` in its first bytes).

    ``derive --out .`` replaced the project's own README.md with the derivations' one, and
    ``docs --out`` would replace any file (fault sweep 7a).  A file is taken as the
    command's own when ``marker`` (its "generated by ... do not edit" line) is in its first
    :data:`MARKER_BYTES` bytes; a missing file, a FIFO, a device or a folder is left to the
    write (a stream is written through; a folder fails there, named).

    Parameters
    ----------
    paths : iterable of path-like
        The files the command would write.
    marker : str or tuple of str
        The line every file the command writes starts with (within its first lines); a tuple: any
        of them (the marker and the words the command's earlier versions wrote).
    command : str
        The command, for the message (``"heli-sym derive"``).

    Raises
    ------
    HeliSymError
        Exit 2, naming the first foreign file and what to do.
    """
    needles = [m.encode("utf-8") for m in ((marker,) if isinstance(marker, str) else marker)]
    for path in paths:
        try:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        except OSError:
            continue  # missing, unreadable, a dangling link: nothing to keep, or the write names the fault
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode) or own_stream(st) is not None:  # '--out /dev/stdout > log': the stream
                continue
            head = os.read(fd, MARKER_BYTES)
        except OSError:
            continue
        finally:
            os.close(fd)
        if not any(n in head for n in needles):
            raise HeliSymError(f"{path} exists and was not written by {command}: it is not replaced; give an "
                               "--out where it writes only its own files, or move that file away")

