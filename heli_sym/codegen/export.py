"""Write and check the standalone C exports (``heli-sym codegen``): names, dispatch, files on disk.

:func:`export` writes ``<out_dir>/<name>/`` and :func:`check` compares it with
a fresh :func:`render`, which dispatches to
:func:`heli_sym.codegen.controller.render_controller` (the SX controllers) or
:func:`heli_sym.codegen.mpc.render_mpc` (the NMPC baseline, ``mpc``;
``mpc-of`` resolves to it, one solver serves both).  ``options``
(MPCOptions) apply to the NMPC only.  :func:`controller_names` resolves a
``--controller`` argument.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from heli_sym.codegen.controller import render_controller
from heli_sym.codegen.mpc import render_mpc
from heli_sym.control.registry import CONTROLLERS
from heli_sym.conventions import CODEGEN_LEGACY_MARKERS, CODEGEN_MARKER, MPC_CONTROLLERS
from heli_sym.errors import ConfigError
from heli_sym.fileio import atomic_write_set, holds_bytes
from heli_sym.output_targets import refuse_foreign

__all__ = ["MPC_NAMES", "MPC_DOUBLE_ONLY", "canonical_name", "check", "check_problems", "controller_names", "export",
           "export_folder", "export_selection", "render", "write_files"]

#: The NMPC baseline's names: both export the one solver (``mpc-of`` only adds
#: the disturbance estimate d_hat as an input, which the same Function takes).
MPC_NAMES = MPC_CONTROLLERS  # the names of the NMPC baseline export (heli_sym.conventions)


def canonical_name(controller: str) -> str:
    """The export folder name of ``controller`` (``mpc-of`` -> ``mpc``, others unchanged).

    Parameters
    ----------
    controller : str
        Controller name (any case, surrounding blanks ignored).

    Returns
    -------
    str
    """
    text = str(controller).strip().lower()
    return "mpc" if text in MPC_NAMES else text


def export_folder(controller: str, real: str = "double") -> str:
    """The folder of an export under ``out_dir``: ``csmc`` (double) or ``csmc_float``.

    Parameters
    ----------
    controller : str
        Controller name (``mpc-of`` -> ``mpc``).
    real : {"double", "float"}, default "double"
        Floating-point type; a float export never overwrites the double one.

    Returns
    -------
    str
    """
    return canonical_name(controller) + ("_float" if real == "float" else "")


def controller_names(name: str = "csmc") -> list[str]:
    """Resolve a ``--controller`` argument to exportable names.

    Parameters
    ----------
    name : str, default "csmc"
        One name, a comma-separated list, or ``"all"`` (every registered
        controller in registration order, then ``"mpc"``).  ``"mpc-of"``
        resolves to ``"mpc"``: the offset-free variant uses the same
        generated solver (the disturbance estimate is one of its inputs).

    Returns
    -------
    list of str

    Raises
    ------
    ConfigError
        An unknown name.
    """
    known = list(CONTROLLERS) + ["mpc"]
    text = str(name).strip().lower()
    if text == "all":
        return known
    choices = ", ".join(known + ["mpc-of"])
    out = []
    for part in (canonical_name(p) for p in text.split(",")):
        if part not in known:
            raise ConfigError(f"unknown controller {part!r}; choose one of {choices} or all")
        if part not in out:
            out.append(part)
    if not out:
        raise ConfigError(f"no controller given; choose one of {choices} or all")
    return out


#: Why the NMPC export has no ``real="float"`` form.
MPC_DOUBLE_ONLY = "the mpc export is double only (its QP solve needs double precision)"


def export_selection(name: str = "csmc", real: str = "double") -> tuple[list[str], dict[str, str]]:
    """What ``--controller name --real real`` exports: the names, and those ``all`` leaves out, with why.

    ``all`` in float is every controller that has a float form (the NMPC has none, see
    :data:`MPC_DOUBLE_ONLY`); a controller named in ``name`` that cannot be made in
    ``real`` is an error.

    Parameters
    ----------
    name : str, default "csmc"
        As for :func:`controller_names`.
    real : {"double", "float"}, default "double"
        Floating-point type of the export.

    Returns
    -------
    names : list of str
        The controllers to export (or check), never empty.
    skipped : dict of str to str
        Controllers ``all`` leaves out: the reason of each.

    Raises
    ------
    ConfigError
        An unknown name, or the NMPC named with ``real="float"``.
    """
    names = controller_names(name)
    if real == "double" or "mpc" not in names:
        return names, {}
    if str(name).strip().lower() == "all":
        return [n for n in names if n != "mpc"], {"mpc": MPC_DOUBLE_ONLY}
    raise ConfigError(f"{MPC_DOUBLE_ONLY}; drop --real float or choose csmc, smc or endo-smc")


def render(controller: str = "csmc", gains: Any = None, options: Any = None, real: str = "double") -> dict[str, bytes]:
    """The exported files of ``controller`` as ``{file name: bytes}`` (nothing written).

    Parameters
    ----------
    controller : str, default "csmc"
        Registered controller name, or ``"mpc"`` / ``"mpc-of"`` (the NMPC
        solver, :func:`heli_sym.codegen.mpc.render_mpc`).
    gains : GainSet, str or path, optional
        Gain set of the default gains and the compiled-in helicopter parameters
        (for the NMPC: only its helicopter parameters).
    options : MPCOptions or dict, optional
        NMPC settings (``"mpc"`` only; default :class:`heli_sym.control.mpc.options.MPCOptions`).
    real : {"double", "float"}, default "double"
        Floating-point type of the controller library (SX controllers only;
        the NMPC export is double only: its QP solve needs the precision).

    Returns
    -------
    dict of str to bytes

    Raises
    ------
    ConfigError
        ``options`` given for a controller other than the NMPC, or
        ``real="float"`` for the NMPC.
    """
    if canonical_name(controller) == "mpc":
        if real != "double":
            raise ConfigError(f"{MPC_DOUBLE_ONLY}; drop --real float or choose csmc, smc or endo-smc")
        return render_mpc(gains, options)
    if options is not None:
        raise ConfigError(f"options apply to the mpc export only, not to {controller!r}")
    return render_controller(controller, gains, real)


def export(controller: str = "csmc", out_dir: str | Path = "codegen", gains: Any = None,
           options: Any = None, real: str = "double") -> list[Path]:
    """Write the standalone C export of ``controller`` to ``<out_dir>/<controller>/``.

    Parameters
    ----------
    controller : str, default "csmc"
        Registered controller name, or ``"mpc"`` (see :func:`controller_names`);
        ``"mpc-of"`` writes the same ``<out_dir>/mpc/`` (one solver serves both).
    out_dir : str or Path, default "codegen"
        Parent folder.
    gains : GainSet, str or path, optional
        Gain set for the default gains and the compiled-in helicopter
        parameters; ``"default"`` when omitted.  The folder is
        :func:`export_folder` (``<controller>_float`` for ``real="float"``).
    options : MPCOptions or dict, optional
        NMPC settings for ``"mpc"`` (horizon, weights, bounds, mode); the
        default :class:`heli_sym.control.mpc.options.MPCOptions` when omitted.  Not accepted
        for the other controllers.
    real : {"double", "float"}, default "double"
        Floating-point type of the controller library (see :func:`render`).

    Returns
    -------
    list of Path
        The files written (sorted; unchanged files are rewritten identically).

    Raises
    ------
    ConfigError
        Unknown controller, gains or options.
    CodegenError
        The controller cannot be exported.
    HeliSymError
        A file of the folder was not written by heli-sym (:func:`write_files`): nothing is written.
    """
    files = render(controller, gains, options, real)
    folder = Path(out_dir) / export_folder(controller, real)
    return write_files({folder / fname: data for fname, data in files.items()})


def write_files(files: dict[Path, bytes]) -> list[Path]:
    """Write the files that differ from what is on disk, as one set (:func:`heli_sym.fileio.atomic_write_set`).

    An export that cannot be written whole (a folder where a file goes, a full disk)
    changes nothing; unchanged files are not touched (their times stay).  A file that
    heli-sym did not write (no :data:`heli_sym.conventions.CODEGEN_MARKER` in its first
    lines: a user's ``README.md`` in the export folder) is never replaced: the whole
    export is refused before anything is written.

    Parameters
    ----------
    files : dict of Path to bytes
        Target path: content (the exports of one or several controllers).

    Returns
    -------
    list of Path
        Every target, in the order given.

    Raises
    ------
    HeliSymError
        A target is a file heli-sym did not write (:func:`heli_sym.output_targets.refuse_foreign`; exit 2).
    OSError
        With ``filename`` the target that could not be written.
    """
    changed = {p: d for p, d in files.items() if not holds_bytes(p, d)}
    refuse_foreign(changed, (CODEGEN_MARKER, *CODEGEN_LEGACY_MARKERS), "heli-sym codegen")  # an older export too
    atomic_write_set(changed)
    for p in changed:
        p.chmod(0o644)
    return list(files)


def check(controller: str = "csmc", out_dir: str | Path = "codegen", gains: Any = None,
          options: Any = None, real: str = "double") -> list[str]:
    """Names of the exported files that are missing or differ from a fresh export.

    Parameters
    ----------
    controller : str, default "csmc"
        As in :func:`export` (``"mpc-of"`` checks ``<out_dir>/mpc/``).
    out_dir : str or Path, default "codegen"
        Parent folder of the export.
    gains : GainSet, str or path, optional
        Gain set the export was made with.
    options : MPCOptions or dict, optional
        NMPC settings the export was made with (``"mpc"`` only).
    real : {"double", "float"}, default "double"
        Floating-point type the export was made with.

    Returns
    -------
    list of str
        File names relative to ``<out_dir>/<controller>/``; empty when up to date.
        Extra files (e.g. build products) are ignored.
    """
    folder = Path(out_dir) / export_folder(controller, real)
    stale = []
    for fname, data in render(controller, gains, options, real).items():
        path = folder / fname
        if not holds_bytes(path, data):
            stale.append(fname)
    return stale


def check_problems(controllers: list[str], out_dir: str | Path = "codegen", real: str = "double") -> list[str]:
    """How the exports of ``controllers`` in ``out_dir`` differ from fresh ones (the default gains), as phrases.

    Parameters
    ----------
    controllers : list of str
        Names as :func:`export_selection` gives them.
    out_dir : str or Path, default "codegen"
        Parent folder of the exports.
    real : {"double", "float"}, default "double"
        Floating-point type of the exports.

    Returns
    -------
    list of str
        Per controller at most one of ``"smc/ missing (never exported here, or not committed)"``
        (no folder at all), else ``"csmc/a.c, csmc/b.h missing"`` and ``"csmc/c.c stale (differs
        from a fresh export)"``; empty when every export is up to date.
    """
    out: list[str] = []
    for name in controllers:
        folder = export_folder(name, real)
        if not (Path(out_dir) / folder).is_dir():
            out.append(f"{folder}/ missing (never exported here, or not committed)")
            continue
        bad = check(name, out_dir, real=real)
        missing = [f for f in bad if not (Path(out_dir) / folder / f).exists()]
        stale = [f for f in bad if f not in missing]
        if missing:
            out.append(f"{', '.join(f'{folder}/{f}' for f in missing)} missing")
        if stale:
            out.append(f"{', '.join(f'{folder}/{f}' for f in stale)} stale (differ{'s' if len(stale) == 1 else ''} "
                       f"from a fresh export)")
    return out
