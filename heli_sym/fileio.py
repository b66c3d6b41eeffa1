"""File input and output at the edge: user files read safely, outputs written atomically.

Nothing half-written on disk if a run fails; a user's input file is read only when
it is a regular file of bounded size (:func:`read_user_file`, :func:`load_user_toml`).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import shutil
import socket
import stat
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from heli_sym._validate import hash_tag
from heli_sym.errors import ConfigError, write_error
from heli_sym.locks import LOCK_NAME, entry_lock, remove_unheld
from heli_sym.streams import own_stream, write_stream

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["atomic_write_bytes", "atomic_write_set", "atomic_write_text", "folder_problem", "host_digest",
           "temp_prefix", "sweep_stale", "STALE_AFTER_S", "WRITE_LOCK", "WRITE_LOCK_TIMEOUT_S", "MAX_INPUT_BYTES", "MAX_NESTING", "user_path", "read_user_file",
           "write_user_target", "holds_bytes", "load_user_toml", "safe_filename"]


#: A temporary entry of heli-sym: a folder ``.<kind>-<pid>-<host digest>-<random>`` (:func:`temp_prefix`), or an
#: atomic write's file ``.<name>.<pid>-<host digest>.<random>.tmp``.
_TMP_NAME = re.compile(r"^\.(?:build|write|report)-(\d{1,10})-([0-9a-f]{8})-|^\..+\.(\d{1,10})-([0-9a-f]{8})\.[^.]+\.tmp$")
#: Seconds after its last change before a dead process's temporary entry is swept (a process of another PID
#: namespace on a host of the same name, e.g. a container sharing the cache, may look dead while it builds).
STALE_AFTER_S = 3600.0
#: The lock file, in each folder of a set, that :func:`atomic_write_set` holds while it renames (two processes
#: writing one set into one folder take turns, so the last writer's set is there whole, never a mix).
WRITE_LOCK = ".heli-sym-write.lock"
#: Seconds :func:`atomic_write_set` waits for another writer's renames at most (then it renames unlocked).
WRITE_LOCK_TIMEOUT_S = 60.0


def host_digest() -> str:
    """Eight hex digits naming this host (by its name) in temporary names."""
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


def temp_prefix(kind: str) -> str:
    """Prefix of a temporary folder (``kind``: build, write, report): names the process and host that own it.

    :func:`sweep_stale` removes such a folder once its process is gone.
    """
    return f".{kind}-{os.getpid()}-{host_digest()}-"


def _temp_file_prefix(path: Path) -> str:
    """Prefix of an atomic write's temporary file beside ``path`` (its process and host: swept once gone).

    The name is cut to 100 characters, so the temporary name of a file whose own name is
    near ``NAME_MAX`` still fits.
    """
    return f".{path.name[:100]}.{os.getpid()}-{host_digest()}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError, ValueError):  # another user's process; a pid out of range is not ours
        return True
    return True


def sweep_stale(folder: Path) -> list[Path]:
    """Remove the temporary entries a killed process left in ``folder`` (a cache folder, an output folder).

    A build, a write or a report works in a temporary folder named after its process
    and host (``.build-<pid>-<host>-...``, :func:`temp_prefix`), an atomic write in a
    temporary file so named; a process killed mid-way (SIGKILL, or a SIGTERM that
    stops the interpreter with a compiler running) cannot remove it.  An entry is
    removed when its host is this one (by name), its process no longer runs and it has
    not changed for :data:`STALE_AFTER_S`; other hosts' entries (a cache shared over the
    network) and live processes' are left alone.  An empty lock file of :mod:`heli_sym.locks`
    that nobody holds and that has not changed for as long (its holder was killed) is removed
    too.  Called before every build and write.

    Parameters
    ----------
    folder : pathlib.Path
        A cache or output folder.

    Returns
    -------
    list of pathlib.Path
        The entries removed.
    """
    host, removed = host_digest(), []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    now = time.time()
    for name in names:
        m = _TMP_NAME.match(name)
        if not m:
            if LOCK_NAME.search(name) and remove_unheld(Path(folder) / name, STALE_AFTER_S):
                removed.append(Path(folder) / name)
            continue
        pid, owner = (m.group(1), m.group(2)) if m.group(1) else (m.group(3), m.group(4))
        if owner != host or _alive(int(pid)):  # this process is alive too
            continue
        path = Path(folder) / name
        try:
            st = path.lstat()
            if now - st.st_mtime < STALE_AFTER_S:
                continue
            if stat.S_ISDIR(st.st_mode):
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink()
        except OSError:
            continue
        if not os.path.lexists(path):
            removed.append(path)
    return removed


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename.

    Any ``OSError`` (a full disk, a read-only folder) is raised again naming ``path``,
    never the temporary file, which is removed; ``path`` keeps its previous content.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(path.parent)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_temp_file_prefix(path), suffix=".tmp")
    except OSError as exc:  # name the file the user asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):  # e.g. a full disk: name the user's file, never the temporary one
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


def atomic_write_set(files: dict[Path, bytes]) -> None:
    """Write several files as one set: every one to a temporary file first, then all renamed.

    When any write fails (a full disk), no file of the set changes, the temporary
    files are removed and the error names the user's file.  A target that is a folder
    fails before any rename, and a rename that fails after others (the set half
    replaced) puts the old files back from second names taken before the first
    rename (hard links; copies where links are refused: :func:`_set_aside`).  A set of
    several files is renamed holding the lock :data:`WRITE_LOCK` of each of its folders
    (:func:`heli_sym.locks.entry_lock`), so two processes writing one folder at once
    leave one whole set, the last one's.

    Parameters
    ----------
    files : dict of Path to bytes
        Target path: content.

    Raises
    ------
    OSError
        With ``filename`` the target that could not be written.
    """
    staged: list[tuple[str, Path]] = []
    made: list[Path] = []  # folders this call created, removed again when the set is not written
    swept: set[Path] = set()
    try:
        for path, data in files.items():
            path = Path(path)
            try:
                missing = [q for q in (path.parent, *path.parent.parents) if not q.exists()]
                path.parent.mkdir(parents=True, exist_ok=True)
                made.extend(missing)
                if path.parent not in swept:
                    sweep_stale(path.parent)
                    swept.add(path.parent)
                fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_temp_file_prefix(path), suffix=".tmp")
                staged.append((tmp, path))
                umask = os.umask(0)
                os.umask(umask)
                os.fchmod(fd, 0o666 & ~umask)
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        for _, path in staged:  # a folder (or a device) where a file goes fails before any rename
            if path.exists() and not path.is_file():
                raise OSError(errno.EISDIR if path.is_dir() else errno.EEXIST, "not a regular file", str(path))
        # the old files set aside first (none renamed yet), so a rename that fails half-way puts the old set back
        backups: list[tuple[str, Path, Path | None]] = []
        held = contextlib.ExitStack()
        try:
            for folder in sorted({path.parent.resolve() for _, path in staged}) if len(staged) > 1 else ():
                held.enter_context(entry_lock(folder / WRITE_LOCK, f"waiting for another heli-sym process "
                                              f"writing into {folder}", WRITE_LOCK_TIMEOUT_S))
            for tmp, path in staged:
                backups.append((tmp, path, _set_aside(path)))
            for tmp, path in staged:
                try:
                    os.replace(tmp, path)
                except OSError as exc:
                    raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        except BaseException:  # a failed rename, or a Ctrl-C / SIGTERM between two: the old set back
            for tmp, path, old in backups:
                renamed = not os.path.lexists(tmp)
                with contextlib.suppress(OSError):
                    if old is not None:
                        if renamed:
                            os.replace(old, path)
                        else:
                            old.unlink()
                    elif renamed:
                        path.unlink()
            raise
        finally:
            held.close()  # the folders' locks: the set is renamed (or put back)
        for _, _, old in backups:
            if old is not None:
                with contextlib.suppress(OSError):
                    old.unlink()
    except BaseException:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        for folder in sorted(set(made), key=lambda q: len(q.parts), reverse=True):  # deepest first
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when empty
        raise
    finally:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass


def _set_aside(path: Path) -> Path | None:
    """A second name beside ``path`` for what is there now (None: nothing is), to put it back.

    A hard link of the entry itself (a symbolic link stays a link), or a copy where
    the file system refuses hard links (vfat, ``fs.protected_hardlinks``).

    Raises
    ------
    OSError
        Neither could be made (the set is then not written), naming ``path``.
    """
    if not os.path.lexists(path):
        return None
    old = path.with_name(f"{_temp_file_prefix(path)}{secrets.token_hex(4)}-old.tmp")  # swept if left by a kill
    try:
        os.link(path, old, follow_symlinks=False)
    except OSError:
        try:
            if path.is_symlink():
                os.symlink(os.readlink(path), old)
            else:
                shutil.copy2(path, old)
        except OSError as exc:
            with contextlib.suppress(OSError):
                old.unlink()
            raise OSError(exc.errno, f"cannot keep the previous file to restore it ({exc.strerror or exc})",
                          str(path)) from None
    return old


def write_user_target(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to a file the user names: through a link, a device or a FIFO in place, else atomically.

    Renaming a new file over a link would replace the link itself (as root, over
    ``/dev/stdout`` or ``/dev/full`` the device node), so a link, a device and a FIFO
    are written through, opened by the kernel on the user's own path (so its link
    protections hold, a loop is ELOOP, and no folder is made for a dangling link);
    a link to this process's own standard output or error (``/dev/stdout`` into a pipe
    or a file opened for appending) is that stream, written, not reopened or
    truncated.  A regular file or a new name is replaced whole (:func:`atomic_write_bytes`).

    Parameters
    ----------
    path : str or path-like
        The user's target.
    data : bytes
        Its new content.

    Raises
    ------
    HeliSymError
        One line naming ``path`` (:func:`heli_sym.errors.write_error`: exit 1 for a full disk, else 2).
    """
    target = Path(path)
    try:
        if not (target.is_symlink() or (target.exists() and not target.is_file())):
            atomic_write_bytes(target, data)
            return
        try:
            st: os.stat_result | None = os.stat(target)  # the kernel follows the link
        except FileNotFoundError:
            st = None  # a dangling link: its file is made where it points, if that folder exists
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(target))
        stream = own_stream(st) if st is not None else None
        if stream is not None:
            write_stream(stream, data)
            return
        fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NONBLOCK", 0)
                     | getattr(os, "O_NOCTTY", 0), 0o644)
        os.set_blocking(fd, True)  # non-blocking only for the open: a FIFO nobody reads is ENXIO, not a hang
        with open(fd, "wb") as f:
            f.write(data)
    except OSError as exc:
        if exc.errno == errno.ENXIO and target.exists() and stat.S_ISFIFO(os.stat(target).st_mode):
            raise write_error(path, OSError(exc.errno, "no process is reading this FIFO")) from None
        raise write_error(path, exc) from None


def holds_bytes(path: str | os.PathLike[str], data: bytes) -> bool:
    """Whether ``path`` is a regular file (links followed) holding exactly ``data`` (a ``--check``'s test).

    Opened without blocking and checked on the descriptor, and read only when its size
    is ``len(data)``: a FIFO, a device (``/dev/zero``), a folder or an unreadable file is
    simply not up to date, instead of a hang, an endless read or a traceback.

    Parameters
    ----------
    path : str or path-like
        A committed file.
    data : bytes
        What it should hold.

    Returns
    -------
    bool
    """
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError:
        return False
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size != len(data):
            return False
        chunks, total = [], 0
        while total <= len(data):
            block = os.read(fd, 1 << 16)
            if not block:
                break
            chunks.append(block)
            total += len(block)
        return b"".join(chunks) == data
    except OSError:
        return False
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """Text variant of :func:`atomic_write_bytes` (UTF-8, ``\\n`` line ends)."""
    atomic_write_bytes(path, text.encode("utf-8"))


#: Largest user input file read (gains, scenario) [bytes]; a real one is a few kB.
MAX_INPUT_BYTES = 1 << 20
#: Deepest nesting of arrays and tables accepted in a user TOML file.
MAX_NESTING = 16


def folder_problem(folder: str | os.PathLike[str]) -> str | None:
    """Why files cannot be written into ``folder`` (made when missing), or None when they can.

    The nearest existing folder on its path is probed by creating (and removing) a
    temporary file in it: ``os.access`` is defeated by root, ``/proc`` and read-only
    mounts.  Nothing is created that stays, so a command checked this way and then
    failing leaves no empty folder behind.

    Parameters
    ----------
    folder : path-like
        The folder files will be written into.

    Returns
    -------
    str or None
        E.g. ``"/x is a file, not a folder"`` or ``"/x is not writable (Permission denied)"``.
    """
    where = Path(folder)
    missing: list[str] = []
    try:
        while not where.exists() and where != where.parent:  # the nearest existing folder on its path
            if os.path.lexists(where):  # a symbolic link to nothing (or to itself): mkdir would fail on it
                try:
                    os.stat(where)
                except OSError as exc:
                    if exc.errno == errno.ELOOP:
                        return f"{where} is a loop of symbolic links ({os.readlink(where)!r} leads back to it)"
                return f"{where} is a symbolic link to a missing {os.readlink(where)!r}"
            missing.append(where.name)
            where = where.parent
        if not where.is_dir():
            return f"{where} is a file, not a folder" if where.is_file() else f"{where} is not a directory"
        name_max = os.pathconf(where, "PC_NAME_MAX")
        if any(len(os.fsencode(n)) > name_max for n in missing):
            return f"a folder name on that path is longer than {name_max} bytes"
        with tempfile.NamedTemporaryFile(dir=where, prefix=".heli-sym-probe-"):
            return None
    except OSError as exc:  # ENOENT on a folder that exists: a virtual file system (/proc) makes no files
        why = "no file can be made there" if exc.errno == errno.ENOENT and where.is_dir() else exc.strerror or exc
        return f"{where} is not writable ({why})"


def user_path(name: str | os.PathLike[str], what: str, named: tuple[str, ...] = ()) -> Path:
    """The path of an input file the user names, refusing an empty name (``Path("")`` is the current folder).

    Parameters
    ----------
    name : str or path-like
        The user's argument (``--scenario``, ``--gains``, ``--space``, a space's ``settings.scenario``).
    what : str
        What the file is, e.g. ``"scenario"``; starts the message.
    named : tuple of str, optional
        The built-in names the argument may be instead, said in the message.

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        ``name`` is empty or blank: "an empty path", as an empty ``--out`` or ``--json`` is.
    """
    if isinstance(name, str) and not name.strip():  # it read as '.': "scenario . is a folder"
        raise ConfigError(f"{what}: an empty path; name {', '.join(named) + ' or ' if named else ''}a .toml file")
    return Path(name)


def read_user_file(path: str | os.PathLike[str], what: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a file the user names, refusing what is not a regular file or is too large.

    A FIFO, a device (``/dev/zero``), a socket or a folder is rejected at once
    instead of blocking or reading without end; the file is opened without
    blocking and checked again after opening, so a swap between the check and the
    open does not hang either.

    Parameters
    ----------
    path : str or path-like
        The user's path, named in every message.
    what : str
        What the file is, e.g. ``"gain file"``; starts the messages.
    limit : int
        Largest size read [bytes], default :data:`MAX_INPUT_BYTES`.

    Returns
    -------
    bytes

    Raises
    ------
    ConfigError
        Missing, unreadable, not a regular file, or larger than ``limit``.
    """
    name = str(path)
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {name}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                    else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
            raise ConfigError(f"{what} {name} is {kind}; give a regular .toml file")
        if st.st_size > limit:
            raise ConfigError(f"{what} {name} is {st.st_size} bytes, over the {_size(limit)} limit of an input "
                              "file; is it the right file?")
        chunks, total = [], 0
        while True:
            try:
                block = os.read(fd, 1 << 16)
            except OSError as exc:
                raise ConfigError(f"cannot read {what} {name}: {exc.strerror or exc}") from None
            if not block:
                break
            total += len(block)
            if total > limit:  # it grew while being read
                raise ConfigError(f"{what} {name} grew over the {_size(limit)} limit of an input file while it "
                                  "was read; is it the right file?")
            chunks.append(block)
        return b"".join(chunks)
    finally:
        os.close(fd)


def _size(n: int) -> str:
    """``n`` bytes in words: ``"1 MiB"`` for a whole number of MiB, else ``"<n> bytes"``."""
    return f"{n >> 20} MiB" if n >= 1 << 20 and n % (1 << 20) == 0 else f"{n} bytes"


def _nesting(value: Any) -> int:
    """Deepest nesting of dicts and lists in ``value`` (iterative: no recursion limit)."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            item = list(item.values())
        elif not isinstance(item, list):
            continue
        deepest = max(deepest, depth + 1)
        if deepest > MAX_NESTING:
            return deepest
        stack.extend((v, depth + 1) for v in item)
    return deepest


def load_user_toml(path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """Parse a TOML file the user names (:func:`read_user_file`, then ``tomllib``), errors in one line.

    Parameters
    ----------
    path : str or path-like
        The user's path.
    what : str
        What the file is, e.g. ``"scenario"``; starts the messages.

    Returns
    -------
    dict
        The parsed table, nested at most :data:`MAX_NESTING` deep.

    Raises
    ------
    ConfigError
        Unreadable (see :func:`read_user_file`), not UTF-8, malformed TOML or nested too deeply.
    """
    raw = read_user_file(path, what)
    try:
        text = raw.decode("utf-8-sig")  # a leading byte-order mark (Windows editors) is not TOML: dropped
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: not UTF-8 text (byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path} is not valid TOML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ConfigError(f"{what} {path}: arrays or tables nested more than {MAX_NESTING} deep") from None
    if _nesting(data) > MAX_NESTING:
        raise ConfigError(f"{what} {path}: arrays or tables nested more than {MAX_NESTING} deep")
    return data


def safe_filename(name: str, max_length: int = 120) -> str:
    """``name`` made into one plain file name: never a path, never hidden, never empty.

    Every character outside ``A-Z a-z 0-9 . _ + -`` becomes ``_`` (so ``/``, ``\\``
    and ``..`` cannot leave the output folder), leading dots are dropped and the
    result is cut to ``max_length`` characters; a name that had to change ends in
    ``-`` and 8 hex digits of its SHA-256, so ``"Flug ü"`` and ``"Flug ö"`` do not
    write the same file.

    Parameters
    ----------
    name : str
        A label (a scenario's or a controller's name).
    max_length : int
        Longest result.

    Returns
    -------
    str
    """
    text = str(name)
    safe = "".join(c if (c.isascii() and c.isalnum()) or c in "._+-" else "_" for c in text).lstrip(".")
    core = safe if safe.strip("_") else "unnamed"
    if core == text and len(core) <= max_length:
        return core
    # characters were replaced or dropped, or the name is long: two names must not share a file
    tag = hash_tag(text)
    return core[:max(max_length - len(tag), 1)] + tag
