"""Provenance of a report: commit, versions, date, inputs; wall-clock timings kept apart from the data.

Everything in the report's JSON except its ``provenance`` block is the same for
the same inputs and seed (:func:`reproducible_part`); :func:`split_timings`
moves the wall-clock measurements of the section data into that block.
"""

from __future__ import annotations

import datetime as _dt
import platform
import subprocess
from pathlib import Path
from typing import Any

from heli_sym import __version__
from heli_sym.timing import TIMING_KEYS, split_timings  # noqa: F401 - re-exported: the report's names

__all__ = ["DEPENDENCIES", "TIMING_KEYS", "git_commit", "versions", "provenance", "split_timings",
           "reproducible_part"]



def _requirements() -> tuple[str, ...]:
    """The distributions heli-sym requires on this Python: its installed metadata (pyproject.toml), extras left out."""
    from importlib import metadata

    from packaging.requirements import Requirement

    try:
        reqs = [Requirement(r) for r in metadata.requires("heli-sym") or ()]
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return ("casadi", "numpy", "sympy", "matplotlib")
    return tuple(r.name for r in reqs if r.marker is None or r.marker.evaluate({"extra": ""}))


#: Packages whose versions the provenance lists: every runtime requirement of heli-sym (the one list is
#: pyproject.toml's ``dependencies``).
DEPENDENCIES = _requirements()


def git_commit() -> dict[str, Any]:
    """The commit of the heli-sym checkout this package runs from, if it is one.

    Returns
    -------
    dict
        ``{"commit": sha or "unknown", "dirty": bool or None}``; "unknown" and None for an
        installed package or when git is missing.
    """
    repo = Path(__file__).resolve().parents[2]
    try:
        top = subprocess.run(["git", "-C", str(repo), "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, timeout=10)
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != repo:
            return {"commit": "unknown", "dirty": None}
        head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10)
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        commit = head.stdout.strip() if head.returncode == 0 else "unknown"
        return {"commit": commit or "unknown", "dirty": bool(dirty.stdout.strip()) if dirty.returncode == 0 else None}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}


def versions() -> dict[str, str]:
    """Versions of heli-sym, Python and :data:`DEPENDENCIES`.

    Returns
    -------
    dict
        ``{name: version or "not installed"}``.
    """
    from importlib import metadata

    out = {"heli-sym": __version__, "python": platform.python_version()}
    for name in DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def provenance(seed: int, quick: bool, command_line: str) -> dict[str, Any]:
    """The provenance block of a report (without its timings).

    Parameters
    ----------
    seed : int
        Seed of the report's runs.
    quick : bool
        Whether the report is a ``--quick`` one.
    command_line : str
        The command that built it ("" for a library call).

    Returns
    -------
    dict
        Version, git commit, dependency versions, date (UTC), seed, mode, command line, platform,
        simulation backend and compiler.
    """
    from heli_sym.jit import find_compiler

    backend = "unknown"
    try:
        backend = "c" if find_compiler() else "casadi"
    except Exception:  # noqa: BLE001
        pass
    return {"heli_sym_version": __version__, "git": git_commit(), "versions": versions(),
            "date_utc": _dt.datetime.now(_dt.timezone.utc).date().isoformat(),
            "seed": seed, "quick": quick, "command_line": command_line,
            "platform": platform.platform(), "simulation_backend": backend,
            "compiler": (find_compiler() or "none")}


def reproducible_part(report_json: dict[str, Any]) -> dict[str, Any]:
    """The report JSON without its ``provenance`` block (what must not change between runs).

    Parameters
    ----------
    report_json : dict
        The content of ``verification.json``.

    Returns
    -------
    dict
    """
    return {k: v for k, v in report_json.items() if k != "provenance"}
