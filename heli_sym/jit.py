"""Compile CasADi Functions to C shared libraries, cached by a hash of their source.

The cache key is the SHA-256 of the generated C source together with the
compiler, its flags and the CasADi version, so a changed model, controller
or scenario never reuses a stale library, and an unchanged one is loaded
without compiling again.  The cache lives in ``$HELI_SYM_CACHE`` or the
user's cache directory (``$XDG_CACHE_HOME/heli-sym`` or ``~/.cache/heli-sym``).

When no C compiler is found the caller falls back to CasADi's virtual machine
(:func:`resolve_backend`) with one line saying why.  When the cache folder cannot
take a library (unwritable, full), it is built in a temporary folder of this process
instead (removed at exit; the C backend asked for stays C), and only if that fails too
does a caller with a fallback get the virtual machine; one line says which.  Processes
sharing the cache compile a library once: the others wait for its lock and load it.

The same folder and the same rule of trust hold other derived artefacts (e.g. the
serialised CasADi Functions of :func:`heli_sym.model.derivation.derive_terms`):
:func:`content_hash` names an entry, :mod:`heli_sym.disk_cache` installs it with its
checksum file last and returns its bytes only when they match.
"""

from __future__ import annotations

import atexit
import errno
import hashlib
import os
import shutil
import struct
import sys
import tempfile
import threading
from pathlib import Path

import casadi as ca

from heli_sym.c_runtime import rewrite_runtime
from heli_sym.compiler import compile_timeout, disk_full, run_compiler
from heli_sym.disk_cache import checksum_path, install_entry, read_entry, recorded_digest
from heli_sym.errors import CompileError, HeliSymError, OutputError
from heli_sym.fileio import folder_problem, sweep_stale, temp_prefix
from heli_sym.locks import entry_lock, lock_path
from heli_sym.progress import note, waiting

__all__ = [
    "BACKENDS",
    "CFLAGS",
    "compile_to_library",
    "CompileError",
    "cache_dir",
    "find_compiler",
    "resolve_backend",
    "generate_source",
    "source_hash",
    "library_path",
    "compile_function",
    "compile_source",
    "build_source",
    "source_library_path",
    "is_cached",
    "entry_state",
    "library_problem",
    "backend_of",
    "content_hash",
]

BACKENDS = ("auto", "c", "casadi")
#: Flags of every library heli-sym compiles.  ``-ffp-contract=off``: no ``a * b + c`` fused into one
#: multiply-add, on any compiler and processor, so compiled code rounds each operation as CasADi's
#: virtual machine does (clang contracts within an expression by default, which on a processor with
#: FMA, e.g. arm64, changes the last bits; GCC's ISO C mode contracts nothing already).
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off")


def cache_dir() -> Path:
    """Directory holding compiled libraries.

    Returns
    -------
    pathlib.Path
        ``$HELI_SYM_CACHE`` if set (a leading ``~`` is the home folder, as a shell would expand it unquoted),
        else ``$XDG_CACHE_HOME/heli-sym`` or ``~/.cache/heli-sym`` (not created here).
    """
    if os.environ.get("HELI_SYM_CACHE"):
        return Path(os.environ["HELI_SYM_CACHE"]).expanduser()  # "~/x" made a folder named '~' in the cwd
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "heli-sym"


def find_compiler() -> str | None:
    """``$CC`` if set (empty means none), else the first of cc, gcc, clang on PATH.

    Returns
    -------
    str or None
        Path of the compiler executable, or None when there is none.
    """
    if "CC" in os.environ:
        cc = os.environ["CC"].strip()
        return shutil.which(cc) if cc else None
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _no_compiler() -> str:
    """Why :func:`find_compiler` found none, in one line: ``$CC``'s value when it is set."""
    if "CC" in os.environ:
        if not os.environ["CC"].strip():
            return "no C compiler found: CC is set empty (unset it to use cc, gcc or clang)"
        return (f"no C compiler found: CC={os.environ['CC']!r} is not an executable on PATH (CC names the "
                "compiler alone, without flags; unset CC to use cc, gcc or clang)")
    return "no C compiler found (cc, gcc or clang, or set CC)"


def resolve_backend(backend: str) -> str:
    """Map ``"auto"`` to ``"c"`` or ``"casadi"``; explain a fallback in one line.

    Parameters
    ----------
    backend : {"auto", "c", "casadi"}
        The backend asked for; ``"auto"`` is ``"c"`` when :func:`find_compiler` finds one.

    Returns
    -------
    str
        ``"c"`` or ``"casadi"``.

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
            raise HeliSymError(f"backend 'c' needs a C compiler ({_no_compiler()}); use backend 'casadi'")
        note(f"{_no_compiler()}: using the CasADi virtual machine (slower)")
        return "casadi"
    return "c"


def generate_source(fn: ca.Function) -> str:
    """C source of ``fn`` (CasADi code generation, no main, no header; :func:`heli_sym.c_runtime.rewrite_runtime`).

    Parameters
    ----------
    fn : casadi.Function
        Any CasADi Function.

    Returns
    -------
    str
        Complete C source exporting ``fn.name()``.
    """
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False, "verbose": False})
    gen.add(fn)
    return rewrite_runtime(gen.dump())


def content_hash(*parts: str | bytes) -> str:
    """SHA-256 (hex) of ``parts`` in order, each followed by a NUL byte: the name of a cache entry.

    Parameters
    ----------
    *parts : str or bytes
        Everything the entry depends on (text is UTF-8 encoded).

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode() if isinstance(part, str) else part)
        h.update(b"\0")
    return h.hexdigest()


def source_hash(source: str, compiler: str, flags: tuple[str, ...] = CFLAGS) -> str:
    """Cache key of a compiled library: its C source, the compiler's name, the flags and the CasADi version.

    Parameters
    ----------
    source : str
        Complete C source.
    compiler : str
        Compiler executable (only its base name counts).
    flags : tuple of str, default CFLAGS
        Compiler flags.

    Returns
    -------
    str
        SHA-256 in hex (:func:`content_hash`).
    """
    return content_hash(source, os.path.basename(compiler), " ".join(flags), ca.__version__)


def library_path(fn: ca.Function, compiler: str | None = None) -> tuple[Path, str]:
    """Where the compiled ``fn`` lives in the cache, and its source.

    Parameters
    ----------
    fn : casadi.Function
        Any CasADi Function.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler` (``"cc"`` if none).

    Returns
    -------
    (pathlib.Path, str)
        The library's path (:func:`source_library_path`) and the C source of :func:`generate_source`.
    """
    src = generate_source(fn)
    return source_library_path(fn.name(), src, compiler), src


def source_library_path(name: str, source: str, compiler: str | None = None) -> Path:
    """Where the library of the C ``source`` exporting the CasADi Function ``name`` lives in the cache.

    Parameters
    ----------
    name : str
        The Function the source exports (CasADi's external API).
    source : str
        Complete C source.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.

    Returns
    -------
    pathlib.Path
    """
    compiler = compiler or find_compiler() or "cc"
    return cache_dir() / f"{name}_{source_hash(source, compiler)[:20]}.so"


def entry_state(so: Path) -> str:
    """``"ok"``, ``"missing"`` or why the cache entry ``so`` cannot be trusted.

    An entry is trusted only when the library and its checksum file exist and the
    library's SHA-256 equals the recorded one, so a truncated or overwritten
    library is never handed to ``dlopen`` (which would end the process with SIGBUS).

    Parameters
    ----------
    so : pathlib.Path
        The cache entry.

    Returns
    -------
    str
        ``"ok"``, ``"missing"``, ``"has no checksum"``, ``"fails its checksum"`` or ``"cannot be read (...)"``.
    """
    if not so.exists():
        return "missing"
    recorded = recorded_digest(so)
    if recorded is None:
        return "has no checksum"
    try:
        data = read_entry(so)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if hashlib.sha256(data).hexdigest() != recorded:
        return "fails its checksum"
    return library_problem(data) if so.suffix == ".so" else "ok"


def library_problem(data: bytes) -> str:
    """``"ok"``, or why the bytes of a cached ``.so`` cannot be a whole ELF library.

    A checksum says the bytes are the ones recorded, not that they are a library: a
    truncated library whose checksum file was rewritten passed, and ``dlopen`` ended the
    process with SIGBUS.  The ELF header, the program and section header tables and every
    loaded segment must lie inside the file.  A file that is not ELF (macOS's Mach-O) is
    left to ``dlopen``.

    Parameters
    ----------
    data : bytes
        The file's content.

    Returns
    -------
    str
    """
    if data[:4] != b"\x7fELF":
        return "is not an ELF library" if sys.platform.startswith("linux") else "ok"
    if len(data) < 52 or data[4] not in (1, 2) or data[5] not in (1, 2):
        return "is a truncated ELF library (no whole header)"
    wide, end = data[4] == 2, "<" if data[5] == 1 else ">"
    head = struct.Struct(end + ("16xHHIQQQIHHHHHH" if wide else "16xHHIIIIIHHHHHH"))
    if len(data) < head.size:
        return "is a truncated ELF library (no whole header)"
    _, _, _, _, phoff, shoff, _, _, phentsize, phnum, shentsize, shnum, _ = head.unpack_from(data)
    if phoff + phentsize * phnum > len(data) or shoff + shentsize * shnum > len(data):
        return f"is a truncated ELF library ({len(data)} bytes, its header tables reach beyond)"
    seg = struct.Struct(end + ("IIQQQQQQ" if wide else "IIIIIIII"))
    if phnum and phentsize < seg.size:
        return "is a malformed ELF library (program headers too short)"
    for i in range(phnum):
        f = seg.unpack_from(data, phoff + i * phentsize)
        p_type, offset, filesz = (f[0], f[2], f[5]) if wide else (f[0], f[1], f[4])
        if p_type == 1 and offset + filesz > len(data):  # PT_LOAD
            return f"is a truncated ELF library ({len(data)} bytes, a loaded segment reaches beyond)"
    return "ok"


class _CacheUnwritable(OSError):
    """The cache folder cannot hold a new entry (``errno`` ENOSPC or EDQUOT: it is full; ``strerror``: why)."""


def _build(name: str, compiler: str, so: Path, src: str) -> None:
    """Compile ``src`` into ``so`` (its folder made) via a temporary file renamed into place, then its checksum."""
    try:
        tmp_dir = tempfile.TemporaryDirectory(dir=so.parent, prefix=temp_prefix("build"))
    except OSError as exc:
        raise _CacheUnwritable(exc.errno, f"{so.parent}: {exc.strerror or exc}") from None
    with tmp_dir as tmp:
        c_file = Path(tmp) / f"{name}.c"
        c_file.write_text(src)
        tmp_so = Path(tmp) / so.name
        kept = "not kept: the cache cannot take it" if so.parent in _UNCACHED else "cached for next time"
        proc = run_compiler([compiler, *CFLAGS, str(c_file), "-o", str(tmp_so), "-lm"],
                             f"compiling {name} ({len(src) / 1e6:.1f} MB of C) with {Path(compiler).name} ({kept})",
                             compile_timeout(len(src)), tmp)
        failed = proc.returncode != 0 or not tmp_so.is_file()
        full = (disk_full(proc) or _low_space(so.parent, len(src))) if failed else None
        if full is not None:  # the disk, not the source: build it elsewhere (never recorded in _FAILED)
            raise _CacheUnwritable(full, f"{so.parent}: {os.strerror(full)}")
        if failed and not so.parent.is_dir():  # the cache folder was removed meanwhile (rm -rf of the cache)
            raise _CacheUnwritable(errno.ENOENT, f"{so.parent}: the folder disappeared during the build")
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or ["(no output)"])[0]
            first = first.replace(f"{tmp}{os.sep}", "")  # the file's name, not its temporary folder
            raise CompileError(f"compiling {name} with {compiler} failed (exit {proc.returncode}): {first}; "
                               "check the compiler (CC) or run with --backend casadi")
        if not tmp_so.is_file():  # e.g. CC=/bin/true: "success" without a library
            raise CompileError(f"compiling {name}: {compiler} exited 0 but wrote no library; "
                               "check the compiler (CC) or run with --backend casadi")
        problem = library_problem(tmp_so.read_bytes())  # e.g. a wrapper that writes text: never installed
        if problem != "ok":
            raise CompileError(f"compiling {name}: {compiler} exited 0 but its output {problem}; "
                               "check the compiler (CC) or run with --backend casadi")
        install_entry(tmp_so, so)


#: Free bytes below which a failed compile counts as a full disk (its message may not have been written:
#: the compiler's output goes to files in the same folder).
LOW_SPACE_BYTES = 16 << 20


def _low_space(folder: Path, source_bytes: int) -> int | None:
    """``errno.ENOSPC`` when ``folder``'s file system has less room than a build of that size needs, else None."""
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return None
    return errno.ENOSPC if free < max(LOW_SPACE_BYTES, 4 * source_bytes) else None


def compile_function(fn: ca.Function, compiler: str | None = None) -> ca.Function:
    """Compile ``fn`` (or reuse the cached library) and load it with ``casadi.external``.

    A cache entry is loaded only when its checksum matches (:func:`entry_state`); a missing,
    truncated or corrupt one is rebuilt with one line on stderr.  An unusable cache builds in a
    temporary folder, else returns ``fn`` itself (the virtual machine), with one line saying why.

    Parameters
    ----------
    fn : casadi.Function
        Any CasADi Function.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.

    Returns
    -------
    casadi.Function
        The compiled function (or ``fn`` when neither the cache nor a temporary folder takes it), same signature.
    """
    compiled, _ = _compile(fn.name(), generate_source(fn), compiler, fn)
    return compiled


def compile_source(name: str, source: str, compiler: str | None = None,
                   fallback: ca.Function | None = None) -> tuple[ca.Function, Path | None]:
    """Compile C ``source`` exporting the CasADi Function ``name`` (or reuse the cached library) and load it.

    The same cache, checksums and fallbacks as :func:`compile_function`, for source that is
    not one CasADi Function's code generation (e.g. a generated step with a hand-written
    loop around it, :func:`heli_sym.sim.step.chunk_source`).

    Parameters
    ----------
    name : str
        The Function the source exports (CasADi's external API: ``name``, ``name_n_in``, ...).
    source : str
        Complete C source.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.
    fallback : casadi.Function, optional
        What to return when the cache folder cannot be used (the same computation in the
        VM); without it that case raises :class:`heli_sym.errors.HeliSymError`.

    Returns
    -------
    tuple
        The loaded Function and its library's path (None when ``fallback`` was returned).
    """
    return _compile(name, source, compiler, fallback)


#: One lock per library being built in this process (guarded by ``_BUILDING_GUARD``): a thread
#: asking for a library another thread is compiling waits for it instead of compiling it again.
_BUILDING: dict[Path, threading.Lock] = {}
_BUILDING_GUARD = threading.Lock()
#: Libraries whose source the compiler rejected in this process, with the error (:func:`_ensure_built`).
_FAILED: dict[Path, str] = {}


def _ensure_built(name: str, compiler: str, so: Path, src: str, force: bool = False) -> None:
    """Build ``so`` from ``src`` unless the cache holds a whole copy (one build per library at a time).

    ``force`` rebuilds a whole-looking copy too (one that would not load).  Threads wait for one build
    (:data:`_BUILDING`), other processes for the lock beside the entry (:func:`heli_sym.locks.entry_lock`,
    at most the compile's time bound), then use what it built.  A source the compiler rejected is not
    compiled again in this process (its library's name hashes the source, the compiler and its flags):
    the same :class:`CompileError` is raised at once (:data:`_FAILED`).
    """
    with _BUILDING_GUARD:
        lock = _BUILDING.setdefault(so, threading.Lock())
    if not lock.acquire(blocking=False):  # another thread builds it (the report's background queue): said on the ticks
        with waiting(f"another thread's compile of {name}, {len(src) / 1e6:.2g} MB of C"):
            lock.acquire()
    try:
        if so in _FAILED:
            raise CompileError(_FAILED[so])
        if not force and entry_state(so) == "ok":
            return
        try:
            so.parent.mkdir(parents=True, exist_ok=True)
            sweep_stale(so.parent)
        except OSError as exc:
            raise _CacheUnwritable(exc.errno, f"{so.parent}: {exc.strerror or exc}") from None
        with entry_lock(lock_path(so), f"waiting for another heli-sym process compiling {name}",
                        compile_timeout(len(src)), note):
            state = "rebuilt" if force else entry_state(so)  # another process may have built it meanwhile
            if state == "ok":
                return
            if state not in ("rebuilt", "missing", "has no checksum"):  # no checksum: old or cut-short build
                note(f"cached library {so} {state}: rebuilding it")
            try:
                _build(name, compiler, so, src)
            except CompileError as exc:
                _FAILED[so] = str(exc)
                raise
    finally:
        lock.release()


def _target(name: str, src: str, compiler: str | None) -> tuple[str, Path]:
    """The compiler to use (:func:`find_compiler` by default) and the cached library of ``src``."""
    compiler = compiler or find_compiler()
    if compiler is None:
        raise HeliSymError(_no_compiler())
    return compiler, source_library_path(name, src, compiler)


def build_source(name: str, source: str, compiler: str | None = None) -> Path:
    """Compile C ``source`` into the cache without loading it, unless a whole copy is there.

    For a build started ahead of its use (the report compiles the NMPC solver in a
    background thread): a later :func:`compile_source` or :func:`compile_function` of
    the same source loads it, or waits for a build still running in this process.

    Parameters
    ----------
    name : str
        The Function the source exports.
    source : str
        Complete C source.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.

    Returns
    -------
    Path
        The library in :func:`cache_dir`.

    Raises
    ------
    HeliSymError
        No compiler, an unusable cache folder or a failed compilation.
    """
    compiler, so = _target(name, source, compiler)
    try:
        _ensure_built(name, compiler, so, source)
    except OSError as exc:
        why, advice, error = _trouble(exc, so)
        raise error(f"{why}; {advice}") from None
    return so


def _trouble(exc: OSError, so: Path) -> tuple[str, str, type[HeliSymError]]:
    """Why the cache could not take ``so`` (never a temporary name), what to do, and the error if nothing else works.

    A full file system or quota (of a write, or in the compiler's output: :func:`heli_sym.compiler.disk_full`)
    fails the run (exit 1) like a full disk under any output; a cache folder that cannot be made is named as
    ``HELI_SYM_CACHE`` set it, with what is in its way (:func:`heli_sym.fileio.folder_problem`).
    """
    where = exc.strerror if isinstance(exc, _CacheUnwritable) else f"{so}: {exc.strerror or exc}"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"compile cache full ({where})", "free space there or set HELI_SYM_CACHE to a folder with room", OutputError
    if not isinstance(exc, _CacheUnwritable):
        return f"compile cache not usable ({where})", "set HELI_SYM_CACHE to a writable folder", HeliSymError
    folder, problem = so.parent, folder_problem(so.parent) or where
    named = f"HELI_SYM_CACHE={folder}" if os.environ.get("HELI_SYM_CACHE") and folder == cache_dir() else str(folder)
    problem = named + problem[len(str(folder)):] if problem.startswith(str(folder)) else f"{named}: {problem}"
    return f"compile cache not writable ({problem})", "set HELI_SYM_CACHE to a writable folder", HeliSymError


def _compile(name: str, src: str, compiler: str | None, fallback: ca.Function | None) -> tuple[ca.Function, Path | None]:
    """Load ``src``'s library from the cache, building it first when needed (see :func:`compile_function`)."""
    compiler, so = _target(name, src, compiler)
    try:
        _ensure_built(name, compiler, so, src)
        try:
            return ca.external(name, str(so)), so
        except RuntimeError:  # checksum fine yet not loadable: rebuild once
            note(f"cached library {so} cannot be loaded: rebuilding it")
            _ensure_built(name, compiler, so, src, force=True)
            try:
                return ca.external(name, str(so)), so
            except RuntimeError as exc:  # a library the compiler just built that dlopen refuses: not kept
                for f in (so, checksum_path(so)):
                    f.unlink(missing_ok=True)
                first = (str(exc).strip().splitlines() or [""])[-1][:300]
                raise CompileError(f"the library {compiler} built for {name} cannot be loaded ({first}); "
                                   "check the compiler (CC) or run with --backend casadi") from None
    except OSError as exc:  # (a full cache included: its library is no compiler fault)
        why, advice, error = _trouble(exc, so)
    try:  # the same library, built where this process alone uses it (the C backend asked for stays C)
        private = _uncached_folder() / so.name
        _ensure_built(name, compiler, private, src)
        loaded = ca.external(name, str(private))
    except (OSError, RuntimeError):
        if fallback is None:
            raise error(f"{why}; {advice}") from None
        note(f"{why}: using the CasADi virtual machine (slower); {advice}")
        return fallback, None
    note(f"{why}: compiled into a temporary folder, not kept (every run compiles again); {advice}")
    return loaded, private


#: This process's folder for the libraries an unusable cache could not take (:func:`_uncached_folder`).
_UNCACHED: list[Path] = []


def _uncached_folder() -> Path:
    """A temporary folder of this process for libraries built outside the cache, removed at exit."""
    with _BUILDING_GUARD:
        if not _UNCACHED:  # named like the cache's own temporary folders: swept once this process is gone
            sweep_stale(Path(tempfile.gettempdir()))
            folder = Path(tempfile.mkdtemp(prefix=temp_prefix("build") + "uncached-"))
            atexit.register(shutil.rmtree, folder, True)
            _UNCACHED.append(folder)
        return _UNCACHED[0]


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
    return _compile(fn.name(), generate_source(fn), compiler, fn)


def is_cached(fn: ca.Function, compiler: str | None = None) -> bool:
    """Whether :func:`compile_function` would load without compiling.

    Parameters
    ----------
    fn : casadi.Function
        Any CasADi Function.
    compiler : str, optional
        Compiler executable; default :func:`find_compiler`.

    Returns
    -------
    bool
        True when the library's cache entry is ``"ok"`` (:func:`entry_state`).
    """
    return entry_state(library_path(fn, compiler)[0]) == "ok"
