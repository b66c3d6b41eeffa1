"""The checksummed disk cache every heli-sym cache uses: an entry is trusted only when its SHA-256 matches.

An entry is a file in the cache folder (:func:`heli_sym.jit.cache_dir`) with a
``<entry>.sha256`` beside it (:func:`checksum_path`), installed by :func:`write_cached`
through a temporary file renamed into place, its checksum last (:func:`install_entry`),
and read back by :func:`read_cached` only when the bytes match the recorded checksum: a
write cut short, a concurrent writer or a damaged disk is rebuilt, never used.  Entries are
read without blocking and only as regular files (:func:`read_entry`), so a FIFO or a device
where an entry belongs is an error, not a wait.  The compiled libraries of
:mod:`heli_sym.jit`, the derived model terms, the report's sections and the reproduction's
flights are all entries of this cache.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any, Callable

from heli_sym.fileio import sweep_stale, temp_prefix
from heli_sym.progress import note

__all__ = ["read_cached_json", "read_entry", "file_digest", "checksum_path", "recorded_digest", "install_entry", "write_cached",
           "read_cached"]


def read_entry(path: Path) -> bytes:
    """The bytes of the cache file ``path``, which must be a regular file.

    Opened without blocking and checked on the open descriptor, so a FIFO or a device
    where an entry belongs (a damaged cache) is an ``OSError``, never a read that waits
    forever.

    Parameters
    ----------
    path : pathlib.Path
        The file to read.

    Returns
    -------
    bytes

    Raises
    ------
    OSError
        Missing, unreadable, or not a regular file (``EINVAL``, naming ``path``).
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        return fh.read()


def file_digest(path: Path) -> str:
    """SHA-256 (hex) of the regular file ``path`` (read by :func:`read_entry`).

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    str
        64 hex digits.
    """
    return hashlib.sha256(read_entry(path)).hexdigest()


def checksum_path(so: Path) -> Path:
    """The file holding the SHA-256 of a cached library, written after a complete build.

    Parameters
    ----------
    so : pathlib.Path
        The cache entry (library or other artefact).

    Returns
    -------
    pathlib.Path
        ``so`` with ``.sha256`` appended to its name.
    """
    return so.with_name(so.name + ".sha256")


def recorded_digest(path: Path) -> str | None:
    """The SHA-256 recorded beside a cache entry, or None when its checksum file cannot be read.

    Parameters
    ----------
    path : pathlib.Path
        The entry.

    Returns
    -------
    str or None
    """
    try:
        return read_entry(checksum_path(path)).decode("ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None


def install_entry(tmp_file: Path, dest: Path) -> None:
    """Move a complete ``tmp_file`` (in the cache folder) to ``dest``, then its checksum file.

    The entry first, its checksum last: an entry whose checksum is missing or does not
    match (a write cut short, a concurrent writer) is rebuilt, never used.

    Parameters
    ----------
    tmp_file : pathlib.Path
        The complete new entry, in a temporary folder inside the cache folder.
    dest : pathlib.Path
        Where the entry goes; a folder there (a damaged cache) is removed first.
    """
    tmp_sum = tmp_file.with_name(tmp_file.name + ".sha256")
    tmp_sum.write_text(file_digest(tmp_file) + "\n")
    for target in (dest, checksum_path(dest)):  # a folder where an entry goes (a damaged cache): ours, cleared
        if target.is_dir() and not target.is_symlink():
            note(f"cache entry {target} is a folder: replacing it")
            shutil.rmtree(target)
    os.replace(tmp_file, dest)
    os.replace(tmp_sum, checksum_path(dest))


def write_cached(path: Path, data: bytes) -> bool:
    """Install ``data`` as the cache entry ``path`` (atomically, its checksum file last).

    Parameters
    ----------
    path : pathlib.Path
        The entry, in :func:`heli_sym.jit.cache_dir`.
    data : bytes
        Its content.

    Returns
    -------
    bool
        False when the cache folder cannot be written (nothing is left behind; the
        caller goes on without the cache).
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(path.parent)
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=temp_prefix("write")) as tmp:
            tmp_file = Path(tmp) / path.name
            tmp_file.write_bytes(data)
            install_entry(tmp_file, path)
    except OSError:
        return False
    return True


def read_cached(path: Path, what: str = "cached") -> bytes | None:
    """The bytes of the cache entry ``path`` when its checksum matches, else None.

    A missing entry is None silently; one that fails its checksum (or has none, or
    cannot be read) is None with one line on stderr saying it is rebuilt.

    Parameters
    ----------
    path : pathlib.Path
        The entry, in :func:`heli_sym.jit.cache_dir`.
    what : str, default "cached"
        How the line names the entry (for example "cached report section 'derivations'").

    Returns
    -------
    bytes or None
    """
    try:
        data = read_entry(path)
    except (FileNotFoundError, NotADirectoryError):  # no entry; or the cache folder is a file (noted on writing)
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP and not path.parent.is_dir():  # the folder is a loop of links: noted on writing
            return None
        note(f"{what} {path} cannot be read ({exc.strerror or exc}): computing it afresh")
        return None
    recorded = recorded_digest(path) or ""
    if hashlib.sha256(data).hexdigest() != recorded:
        note(f"{what} {path} {'fails its checksum' if recorded else 'has no checksum'}: rebuilding it")
        return None
    return data


def read_cached_json(path: Path, what: str, valid: Callable[[Any], bool], shape: str, again: str) -> Any | None:
    """The JSON value of the cache entry ``path`` (:func:`read_cached`) when ``valid`` accepts it, else None.

    A checksum says the bytes are whole, not that they are what the reader wrote (an entry damaged
    together with its checksum): bytes that are not JSON, or a value ``valid`` refuses, are None with
    one line ``<what> <path> is not <shape>: <again>``.

    Parameters
    ----------
    path : pathlib.Path
        The entry.
    what : str
        How the lines name the entry ("cached flight").
    valid : callable
        ``valid(value) -> bool``: the value has the shape the reader needs.
    shape : str
        What a valid value is, in the note ("a flight record").
    again : str
        What happens instead, in the note ("flying it again").

    Returns
    -------
    Any or None
    """
    data = read_cached(path, what)
    if data is None:
        return None
    try:
        value = json.loads(data.decode("utf-8"))
    except ValueError:  # UnicodeDecodeError is one
        value = None
    if value is None or not valid(value):
        note(f"{what} {path} is not {shape}: {again}")
        return None
    return value

