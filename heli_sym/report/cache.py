"""The on-disk cache of report sections, keyed by a content hash of everything a section depends on.

A section's result (its ``html``, ``data`` and ``errors``, and the files it wrote
into the build folder, such as figures) is a deterministic function of the
heli-sym sources (every file of the package: code, data TOML, templates), the
seed, ``quick``, the versions of Python and of the libraries heli-sym uses, and
the tools it runs (the C compiler, make, ``arm-none-eabi-gcc``).  The key is the
SHA-256 of all of these, so a changed input always misses; an unchanged report
is rebuilt from the cache in seconds.

The entries live in ``heli_sym.jit.cache_dir() / "report"`` and are written and
read by :func:`heli_sym.disk_cache.write_cached` / :func:`heli_sym.disk_cache.read_cached`, the
compile cache's own discipline: a checksum beside every entry, an entry that
fails it (truncated, overwritten) is rebuilt with one line on stderr, never used.
A section that reports errors is not stored (an error may be passing: a full
disk, a missing tool), so it is computed again next time.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import platform
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path, PurePosixPath
from typing import Any, Callable

from heli_sym import disk_cache, jit, progress
from heli_sym.identity import package_hash

__all__ = ["CACHE_VERSION", "KEEP", "LIBRARIES", "cache_folder", "inputs_fingerprint", "section_key", "entry_path",
           "cached_section"]

#: Bumped when the stored record changes.
CACHE_VERSION = 1
#: Entries kept per section (the newest; older sources, other seeds are removed beyond this).
KEEP = 6
#: The distributions whose version is part of the key (what the sections import).
LIBRARIES = ("casadi", "numpy", "scipy", "sympy", "matplotlib", "pillow", "jinja2", "markupsafe", "markdown-it-py",
             "mdit-py-plugins", "latex2mathml", "docutils", "dask", "distributed", "pandas", "pyarrow", "fastparquet")
#: Environment variables that change what heli-sym computes (the cache folder itself does not).
_ENV = ("CC", "HELI_SYM_REQUIRE_CC")
_FINGERPRINT: list[dict[str, Any]] = []


def cache_folder() -> Path:
    """Folder of the cached report sections: ``heli_sym.jit.cache_dir() / "report"``.

    Returns
    -------
    Path
    """
    return jit.cache_dir() / "report"


def _tool_version(exe: str | None) -> str | None:
    """The first line of ``exe --version`` (None when the tool is missing)."""
    if exe is None:
        return None
    try:
        proc = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"{exe}: {exc}"
    return f"{exe}: " + ((proc.stdout or proc.stderr).strip().splitlines() or [""])[0]


def _cpu() -> str:
    """The CPU model and count (the benchmarks measure this machine)."""
    model = platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            model = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), model)
    except OSError:
        pass
    return f"{model} x {os.cpu_count()}"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def inputs_fingerprint() -> dict[str, Any]:
    """What every section depends on besides seed and ``quick`` (computed once per process).

    Returns
    -------
    dict
        ``{"tree": sha256 of the package, "python", "machine", "host", "cpu" (this machine: the
        benchmarks are cached too), "libraries": {name: version},
        "tools": {"cc", "make", "arm-none-eabi-gcc"}, "env": {name: value}}``.
    """
    if not _FINGERPRINT:
        _FINGERPRINT.append({
            "tree": package_hash(),  # the code that runs (heli_sym.identity: one rule)
            "python": sys.version, "machine": platform.machine(),
            "host": platform.node(), "cpu": _cpu(),
            "libraries": {d: _version(d) for d in LIBRARIES},
            "tools": {"cc": _tool_version(jit.find_compiler()), "make": _tool_version(shutil.which("make")),
                      "arm-none-eabi-gcc": _tool_version(shutil.which("arm-none-eabi-gcc"))},
            "env": {k: os.environ.get(k) for k in _ENV}})
    return _FINGERPRINT[0]


def section_key(name: str, seed: int, quick: bool, fingerprint: dict[str, Any] | None = None) -> str:
    """The cache key of a section (or a part of one) of the report.

    Parameters
    ----------
    name : str
        The section id (or the name of the cached part).
    seed : int
        The report's seed.
    quick : bool
        Whether the report is a quick one.
    fingerprint : dict, optional
        The other inputs; default :func:`inputs_fingerprint`.

    Returns
    -------
    str
        A SHA-256 hex digest; it changes whenever a source file, a library or tool version,
        the seed or ``quick`` does.
    """
    ident = {"v": CACHE_VERSION, "name": name, "seed": int(seed), "quick": bool(quick),
             **(inputs_fingerprint() if fingerprint is None else fingerprint)}
    return jit.content_hash(json.dumps(ident, sort_keys=True, default=str))


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.relative_to(folder).as_posix(): (p.stat().st_mtime_ns, p.stat().st_size)
            for p in folder.rglob("*") if p.is_file()} if folder.exists() else {}


def entry_path(name: str, seed: int, quick: bool) -> Path:
    """The cache entry of a section (or a part of one) of the report.

    Parameters
    ----------
    name : str
        The section id (or the name of the cached part).
    seed : int
        The report's seed.
    quick : bool
        Whether the report is a quick one.

    Returns
    -------
    Path
        In :func:`cache_folder`; :func:`heli_sym.jit.entry_state` says whether it is whole.
    """
    return cache_folder() / f"{name}_{section_key(name, seed, quick)[:32]}.pkl"


def cached_section(name: str, seed: int, quick: bool, build_dir: Path, compute: Callable[[], dict[str, Any]],
                   use_cache: bool = True) -> tuple[dict[str, Any], bool]:
    """``compute()`` (a section result), from the cache when an entry of the same key is there.

    The files ``compute`` writes into ``build_dir`` (figures) are stored with the result and
    written back on a hit, so a hit leaves the build folder as a miss does.

    Parameters
    ----------
    name : str
        The section id (or the name of the cached part).
    seed : int
        The report's seed.
    quick : bool
        Whether the report is a quick one.
    build_dir : Path
        The report's build folder.
    compute : callable
        Computes the result: a dict with ``html``, ``data`` and ``errors``.
    use_cache : bool, default True
        False: compute, neither read nor write the cache.

    Returns
    -------
    tuple
        (result, whether it came from the cache).
    """
    if not use_cache:
        return compute(), False
    key = section_key(name, seed, quick)
    path = entry_path(name, seed, quick)
    blob = disk_cache.read_cached(path, f"cached report section {name!r}")
    if blob is not None:
        try:
            rec = pickle.loads(blob)
            result, files = rec["result"], rec["files"]
            why = _not_this_entry(rec, name, key)
        except Exception:  # noqa: BLE001 - a checksummed entry of an older layout: rebuilt
            why = "cannot be read"
        if why:
            progress.note(f"cached report section {name!r} {path} {why}: rebuilding it")
        else:
            for rel, content in files.items():
                target = build_dir / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(content)
            return result, True
    before = _snapshot(build_dir)
    result = compute()
    if not result.get("errors"):
        after = _snapshot(build_dir)
        files = {rel: (build_dir / rel).read_bytes() for rel, st in sorted(after.items()) if before.get(rel) != st}
        buf = io.BytesIO()
        try:
            pickle.dump({"section": name, "key": key, "result": result, "files": files}, buf, protocol=4)
        except Exception:  # noqa: BLE001 - a result that cannot be pickled is simply not cached
            return result, False
        if disk_cache.write_cached(path, buf.getvalue()):
            _prune(name)
    return result, False


def _not_this_entry(rec: Any, name: str, key: str) -> str | None:
    """Why a checksummed record is not ``name``'s entry of ``key`` (another section's, a stray file), or None.

    A checksum only says the bytes are those written: an entry copied over another
    one's name with its checksum passed, and its section was shown in place of this one.
    """
    if not isinstance(rec, dict) or rec.get("section") != name or rec.get("key") != key:
        return "holds another section or key"
    result, files = rec.get("result"), rec.get("files")
    if not isinstance(result, dict) or not {"html", "data", "errors"} <= set(result):
        return "holds no section result"
    if not (isinstance(result["html"], str) and result["html"].strip() and isinstance(result["data"], dict)
            and result["data"] and isinstance(result["errors"], list)):  # an empty section passed as computed
        return "holds an empty or malformed section result"
    if not isinstance(files, dict) or not all(
            isinstance(rel, str) and isinstance(b, bytes) and PurePosixPath(rel).name not in ("", ".")
            and not PurePosixPath(rel).is_absolute()
            and ".." not in PurePosixPath(rel).parts and "\0" not in rel for rel, b in files.items()):
        return "names files outside the report"
    return None


def _prune(name: str) -> None:
    """Keep the :data:`KEEP` newest entries of a section (other seeds, quick or not, earlier sources)."""
    entries = []
    for p in cache_folder().glob(f"{name}_*.pkl"):
        try:
            entries.append((p.stat().st_mtime_ns, p))
        except OSError:
            pass
    for _, p in sorted(entries, reverse=True)[KEEP:]:
        for f in (p, disk_cache.checksum_path(p)):
            try:
                f.unlink()
            except OSError:
                pass
