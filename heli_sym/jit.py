"""Compile CasADi Functions to C shared libraries, cached by a hash of their source.

The cache key is the SHA-256 of the generated C source together with the
compiler, its flags and the CasADi version, so a changed model, controller
or scenario never reuses a stale library, and an unchanged one is loaded
without compiling again.  The cache lives in ``$HELI_SYM_CACHE`` or the
user's cache directory (``$XDG_CACHE_HOME/heli-sym`` or ``~/.cache/heli-sym``).

When no C compiler is found the caller falls back to CasADi's virtual machine
(:func:`resolve_backend`) with one line saying why.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

from heli_sym.errors import HeliSymError

__all__ = [
    "BACKENDS",
    "CFLAGS",
    "compile_to_library",
    "CompileError",
    "cache_dir",
    "find_compiler",
    "note",
    "resolve_backend",
    "generate_source",
    "source_hash",
    "library_path",
    "compile_function",
    "is_cached",
    "checksum_path",
    "entry_state",
    "backend_of",
    "store_entry",
    "load_entry",
]

BACKENDS = ("auto", "c", "casadi")
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")
_NOTED: set[str] = set()


class CompileError(HeliSymError):
    """The C compiler failed on generated code."""

    exit_code = 1


def cache_dir() -> Path:
    """Directory holding compiled libraries."""
    if os.environ.get("HELI_SYM_CACHE"):
        return Path(os.environ["HELI_SYM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "heli-sym"


def find_compiler() -> str | None:
    """``$CC`` if set (empty means none), else the first of cc, gcc, clang on PATH."""
    if "CC" in os.environ:
        cc = os.environ["CC"].strip()
        return shutil.which(cc) if cc else None
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    return None


def note(message: str) -> None:
    """Print a one-line note to stderr once per process."""
    if message not in _NOTED:
        _NOTED.add(message)
        print(f"heli-sym: {message}", file=sys.stderr)


def resolve_backend(backend: str) -> str:
    """Map ``"auto"`` to ``"c"`` or ``"casadi"``; explain a fallback in one line.

    Raises
    ------
    HeliSymError
        Unknown backend, or ``"c"`` requested without a compiler.
    """
    if backend not in BACKENDS:
        raise HeliSymError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "casadi":
        return backend
    if find_compiler() is None:
        if backend == "c":
            raise HeliSymError("backend 'c' needs a C compiler (cc, gcc or clang, or set CC); use backend 'casadi'")
        note("no C compiler found (cc/gcc/clang or $CC): using the CasADi virtual machine (slower)")
        return "casadi"
    return "c"


def generate_source(fn: ca.Function) -> str:
    """C source of ``fn`` (CasADi code generation, no main, no header)."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False, "verbose": False})
    gen.add(fn)
    return gen.dump()


def source_hash(source: str, compiler: str, flags: tuple[str, ...] = CFLAGS) -> str:
    h = hashlib.sha256()
    for part in (source, os.path.basename(compiler), " ".join(flags), ca.__version__):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def library_path(fn: ca.Function, compiler: str | None = None) -> tuple[Path, str]:
    """Where the compiled ``fn`` lives in the cache, and its source."""
    compiler = compiler or find_compiler() or "cc"
    src = generate_source(fn)
    return cache_dir() / f"{fn.name()}_{source_hash(src, compiler)[:20]}.so", src


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def checksum_path(so: Path) -> Path:
    """The file holding the SHA-256 of a cached library, written after a complete build."""
    return so.with_name(so.name + ".sha256")


def entry_state(so: Path) -> str:
    """``"ok"``, ``"missing"`` or why the cache entry ``so`` cannot be trusted.

    An entry is trusted only when the library and its checksum file exist and the
    library's SHA-256 equals the recorded one, so a truncated or overwritten
    library is never handed to ``dlopen`` (which would end the process with SIGBUS).
    """
    if not so.exists():
        return "missing"
    try:
        recorded = checksum_path(so).read_text().strip()
    except OSError:
        return "has no checksum"
    try:
        actual = _digest(so)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    return "ok" if actual == recorded else "fails its checksum"


def store_entry(path: Path, data: bytes) -> bool:
    """Write a cache entry and its checksum (:func:`checksum_path`), each by a rename: the entry first.

    The same discipline as the compiled libraries: an entry whose checksum is missing or
    does not match (a write cut short, a concurrent writer) is never trusted by
    :func:`load_entry`.

    Parameters
    ----------
    path : Path
        The entry, inside :func:`cache_dir`.
    data : bytes
        Its content.

    Returns
    -------
    bool
        False when the cache folder cannot be written (a read-only cache only costs speed).
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as tmp:
            tmp_entry, tmp_sum = Path(tmp) / path.name, Path(tmp) / checksum_path(path).name
            tmp_entry.write_bytes(data)
            tmp_sum.write_text(hashlib.sha256(data).hexdigest() + "\n")
            os.replace(tmp_entry, path)
            os.replace(tmp_sum, checksum_path(path))
    except OSError:
        return False
    return True


def load_entry(path: Path, what: str = "cache entry") -> bytes | None:
    """The content of a cache entry written by :func:`store_entry`, or None when it must be rebuilt.

    A missing entry is None silently; one that fails its checksum (truncated, overwritten)
    or cannot be read is None with one line on stderr saying it is rebuilt.

    Parameters
    ----------
    path : Path
        The entry.
    what : str, default "cache entry"
        How the line names it (for example "cached report section derivations").

    Returns
    -------
    bytes or None
    """
    if not path.exists():
        return None
    try:
        data = path.read_bytes()
    except OSError as exc:
        state = f"cannot be read ({exc.strerror or exc})"
    else:
        try:
            recorded = checksum_path(path).read_text().strip()
        except OSError:
            state = "has no checksum"
        else:
            if hashlib.sha256(data).hexdigest() == recorded:
                return data
            state = "fails its checksum"
    note(f"{what} {path} {state}: rebuilding it")
    return None


class _CacheUnwritable(Exception):
    """The cache folder cannot hold a new entry (the caller falls back to the VM)."""


def _build(fn: ca.Function, compiler: str, so: Path, src: str) -> None:
    """Compile ``src`` into ``so`` via a temporary file renamed into place, then its checksum."""
    try:
        so.parent.mkdir(parents=True, exist_ok=True)
        tmp_dir = tempfile.TemporaryDirectory(dir=so.parent, prefix=".build-")
    except OSError as exc:
        raise _CacheUnwritable(f"{so.parent}: {exc.strerror or exc}") from None
    with tmp_dir as tmp:
        c_file = Path(tmp) / f"{fn.name()}.c"
        c_file.write_text(src)
        tmp_so = Path(tmp) / so.name
        proc = subprocess.run([compiler, *CFLAGS, str(c_file), "-o", str(tmp_so), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
            raise CompileError(f"compiling {fn.name()} failed: {first}")
        tmp_sum = Path(tmp) / checksum_path(so).name
        tmp_sum.write_text(_digest(tmp_so) + "\n")
        # the library first, its checksum last: an entry whose checksum is missing or
        # does not match (a build cut short, a concurrent writer) is rebuilt, never loaded
        os.replace(tmp_so, so)
        os.replace(tmp_sum, checksum_path(so))


def compile_function(fn: ca.Function, compiler: str | None = None) -> ca.Function:
    """Compile ``fn`` (or reuse the cached library) and load it with ``casadi.external``.

    A cache entry is loaded only when its checksum matches (:func:`entry_state`); a
    missing, truncated or corrupt one is rebuilt with one line on stderr.  When the
    cache folder cannot be written, ``fn`` itself (CasADi's virtual machine) is
    returned with one line saying why.

    Parameters
    ----------
    fn : casadi.Function
        Any CasADi Function.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.

    Returns
    -------
    casadi.Function
        The compiled function (or ``fn`` when the cache is unwritable), same signature.
    """
    compiler = compiler or find_compiler()
    if compiler is None:
        raise HeliSymError("no C compiler found (cc, gcc or clang, or set CC)")
    so, src = library_path(fn, compiler)
    # concurrent builders (campaign workers) need no lock: each builds in its own temporary
    # folder and renames complete files into place, so a loaded library is always whole
    try:
        state = entry_state(so)
        if state != "ok":
            if state not in ("missing", "has no checksum"):  # no checksum: old or cut-short build
                note(f"cached library {so} {state}: rebuilding it")
            _build(fn, compiler, so, src)
        try:
            return ca.external(fn.name(), str(so))
        except RuntimeError:  # checksum fine yet not loadable: rebuild once
            note(f"cached library {so} cannot be loaded: rebuilding it")
            _build(fn, compiler, so, src)
            return ca.external(fn.name(), str(so))
    except _CacheUnwritable as exc:
        note(f"compile cache not writable ({exc}): using the CasADi virtual machine (slower); "
             "set HELI_SYM_CACHE to a writable folder")
        return fn
    except OSError as exc:
        note(f"compile cache not usable ({exc.filename or so.parent}: {exc.strerror or exc}): "
             "using the CasADi virtual machine (slower); set HELI_SYM_CACHE to a writable folder")
        return fn


def backend_of(fn: ca.Function) -> str:
    """Which backend ``fn`` runs on: ``"c"`` for a library loaded by ``casadi.external``, else ``"casadi"``.

    The probe looks at the Function itself (CasADi's ``External`` class), not
    at what was requested, so a run reports the code that actually ran.

    Parameters
    ----------
    fn : casadi.Function
        A Function returned by :func:`compile_function` or a plain CasADi one.

    Returns
    -------
    str
        ``"c"`` or ``"casadi"``.
    """
    return "c" if fn.is_a("External", True) else "casadi"


def compile_to_library(fn: ca.Function, compiler: str | None = None) -> tuple[ca.Function, Path | None]:
    """:func:`compile_function`, also returning the cached library's path (to ship it by its hash).

    Parameters
    ----------
    fn : casadi.Function
        Any CasADi Function.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.

    Returns
    -------
    tuple
        The compiled function and the path of its library in :func:`cache_dir`; the path is
        None when :func:`compile_function` fell back to the VM (an unusable cache).
    """
    compiled = compile_function(fn, compiler)
    if backend_of(compiled) != "c":
        return compiled, None
    so, _ = library_path(fn, compiler or find_compiler())
    return compiled, so


def is_cached(fn: ca.Function, compiler: str | None = None) -> bool:
    """Whether :func:`compile_function` would load without compiling."""
    return entry_state(library_path(fn, compiler)[0]) == "ok"
