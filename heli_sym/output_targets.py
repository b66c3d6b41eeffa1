"""Where a command's outputs go: checked before the work, and kept apart from each other.

:func:`check_writable` refuses an output folder or a ``--json`` file that cannot be written
before any work is done (one line, exit 2); :func:`json_apart` refuses a ``--json`` file
that is also one of the files the command writes (the figure or the data would be silently
replaced by the JSON, or the other way round), before anything is written.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any, Iterable

from heli_sym.errors import HeliSymError
from heli_sym.fileio import folder_problem, write_user_target
from heli_sym.jsontext import json_text
from heli_sym.streams import own_stream

__all__ = ["check_writable", "json_apart", "json_with_outputs", "refuse_foreign", "MARKER_BYTES"]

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


def json_apart(json_file: str | None, paths: Iterable[str | os.PathLike[str]]) -> None:
    """Refuse a ``--json`` file that is one of ``paths``, the files the command is about to write.

    Parameters
    ----------
    json_file : str or None
        The ``--json`` argument (``None`` or ``-``: nothing to compare).
    paths : iterable of path-like
        The command's other outputs.

    Raises
    ------
    HeliSymError
        Naming the file both would write (a usage error: nothing has been written).
    """
    if json_file in (None, "-"):
        return
    target = os.path.realpath(json_file)
    for p in paths:
        if os.path.realpath(p) == target:
            raise HeliSymError(f"--json {json_file} is also an output of this command ({Path(p).name}); "
                               "name another file for the JSON")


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

