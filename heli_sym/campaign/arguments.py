"""Checks of a campaign's arguments, in the client, before any cluster starts or task runs.

:func:`prepare` resolves the controllers, scenario, counts, gains,
disturbance and backend of :func:`heli_sym.campaign.montecarlo` and
:func:`heli_sym.campaign.sweep` into one dict (or raises a one-line
:class:`~heli_sym.errors.ConfigError`); :func:`check_out_dir` makes sure the
output folder takes files.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence


from heli_sym import jit, progress
from heli_sym._validate import MAX_WORKERS, integer
from heli_sym._validate import seed as check_seed
from heli_sym._validate import workers as check_workers
from heli_sym.control.registry import all_names
from heli_sym.errors import ConfigError
from heli_sym.fileio import folder_problem
from heli_sym.params import load_gains
from heli_sym.sim.disturbance import disturbance_table, make_disturbance
from heli_sym.sim.scenario import Scenario, load_scenario
from heli_sym.wording import beside, counted

__all__ = ["MAX_TASKS", "MAX_WORKERS", "MAX_FLIGHT_S", "known_controllers", "prepare", "check_size", "check_out_dir",
           "cap_workers",
           "usable_cores"]

#: Largest campaign (tasks) accepted; the largest cluster is :data:`heli_sym._validate.MAX_WORKERS`.
MAX_TASKS = 100_000
#: Seconds of flight a campaign may ask for at most (runs times their duration): 10^7 s is about
#: three hours of compiled CSMC flights on one worker, days of NMPC ones.
MAX_FLIGHT_S = 1e7


def check_size(n_tasks: int, duration: float, what: str = "campaign") -> None:
    """Refuse a campaign of more than :data:`MAX_TASKS` runs or :data:`MAX_FLIGHT_S` seconds of flight.

    Parameters
    ----------
    n_tasks : int
        Runs of the campaign (every controller and grid point).
    duration : float
        Seconds flown by each run.
    what : str, default "campaign"
        Names the campaign in the message (``"sweep"``).

    Raises
    ------
    ConfigError
        Too many runs or seconds (one line with what to change).
    """
    if n_tasks > MAX_TASKS:
        raise ConfigError(f"{what} of {n_tasks} runs exceeds {MAX_TASKS}; use fewer runs"
                          + (", values" if what == "sweep" else "") + " or controllers")
    if n_tasks * duration > MAX_FLIGHT_S:
        raise ConfigError(f"{what} of {n_tasks} runs of {duration:g} s is {beside(n_tasks * duration, MAX_FLIGHT_S)} s "
                          f"of flight, more than {MAX_FLIGHT_S:g} s; use fewer or shorter runs")


def known_controllers() -> list[str]:
    """What ``"all"`` means: :func:`heli_sym.control.registry.all_names`, the SX controllers then the MPC baselines.

    Returns
    -------
    list of str
    """
    return list(all_names())


def _controllers(controller: str | Sequence[str]) -> list[str]:
    known = known_controllers()
    if isinstance(controller, str):
        names = known if controller.strip().lower() == "all" else [c.strip() for c in controller.split(",")]
    elif isinstance(controller, (list, tuple)):
        names = [str(c).strip() for c in controller]
    else:
        raise ConfigError(f"controller: expected a name, 'all' or a list, got {type(controller).__name__}")
    names = [n.lower() for n in names]
    if not names or any(not n for n in names):
        raise ConfigError(f"controller: empty name in {controller!r}; choose from {', '.join(known)} or all")
    for n in names:
        if n not in known:
            raise ConfigError(f"unknown controller {n!r}; choose one of {', '.join(known)} or all")
    if len(set(names)) != len(names):
        raise ConfigError(f"controller list has repeats: {', '.join(names)}")
    return names


def prepare(controller: Any, scenario: Any, runs: Any, seed: Any, workers: Any, scheduler: Any,
            duration: Any, gains: Any, disturbance: Any, backend: str) -> dict[str, Any]:
    """Check and resolve the arguments shared by every campaign.

    Parameters
    ----------
    controller : str or list of str
        A name, a comma-separated list, a list or ``"all"``.
    scenario : str or Scenario
    runs : int
        Runs per controller (and grid point), 1 to :data:`MAX_TASKS`.
    seed : int
        First seed (>= 0).
    workers : int
        LocalCluster processes, 1 to :data:`MAX_WORKERS` (not checked with ``scheduler``).
    scheduler : str or None
        Address of an existing Dask scheduler.
    duration : float or None
        Override of the scenario's duration [s].
    gains : GainSet, str, path or None
    disturbance : {"paper", "none"}, dict or None
    backend : {"auto", "c", "casadi"}
        Resolved here, once.

    Returns
    -------
    dict
        ``names``, ``scenario`` (a Scenario), ``runs``, ``seed``, ``workers``,
        ``scheduler``, ``gains`` (a GainSet), ``disturbance`` (as given) and ``backend``.

    Raises
    ------
    ConfigError, ParameterError
        Any argument that does not fit (one line).
    """
    names = _controllers(controller)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not math.isfinite(duration):
            raise ConfigError(f"duration: expected a finite number of seconds, got {duration!r}")
        sc = sc.with_duration(float(duration))
    runs = integer(runs, "runs", minimum=1, maximum=MAX_TASKS)
    seed = check_seed(seed)
    if scheduler is None:
        workers = check_workers(workers)
    elif not isinstance(scheduler, str) or not scheduler.strip():
        raise ConfigError(f"scheduler: expected an address such as 'tcp://host:8786', got {scheduler!r}")
    gs = load_gains(gains)
    cfg = disturbance_table(sc, disturbance)
    make_disturbance(cfg, seed, z_w=gs.helicopter.Z_w)  # validates the table and the seed
    return {"names": names, "scenario": sc, "runs": runs, "seed": seed, "workers": workers,
            "scheduler": scheduler, "gains": gs, "disturbance": disturbance,
            "backend": jit.resolve_backend(backend)}


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where known), at least 1.

    Returns
    -------
    int
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def cap_workers(prep: dict[str, Any], n_tasks: int) -> dict[str, Any]:
    """Cap a local cluster's workers to the runs and the cores, with one line when it changes.

    More worker processes than runs only start idle processes; more than cores
    makes every run slower and the start-up longer (``--workers 64 --runs 2`` on
    2 cores did not finish in 400 s).  An external ``scheduler`` is left alone.

    Parameters
    ----------
    prep : dict
        :func:`prepare`'s result; its ``workers`` is updated in place.
    n_tasks : int
        Runs of the campaign.

    Returns
    -------
    dict
        ``prep``.
    """
    if prep.get("scheduler") is not None:
        return prep
    asked, cores = prep["workers"], usable_cores()
    capped = max(1, min(asked, n_tasks, cores))
    if capped != asked:
        why = counted(n_tasks, "run") if n_tasks <= cores else counted(cores, "core")
        progress.note(f"note: using {counted(capped, 'worker')} instead of {asked} ({why})")
        prep["workers"] = capped
    return prep


def check_out_dir(out_dir: str | Path | None) -> Path | None:
    """Fail before the campaign if ``out_dir`` cannot take files.

    Parameters
    ----------
    out_dir : str, Path or None
        The folder; a missing one is not created here (the campaign's files are written
        there at the end, :func:`heli_sym.campaign.outputs.finish`), its nearest existing
        parent is checked instead, so a campaign that fails leaves no empty folder behind.

    Returns
    -------
    Path or None
        ``out_dir`` as a Path; None without one.

    Raises
    ------
    ConfigError
        The folder (or the parent it would be created in) is not a folder or cannot be written.
    """
    if out_dir is None:
        return None
    out = Path(out_dir)
    problem = folder_problem(out)
    if problem is not None:
        raise ConfigError(f"cannot write to output folder {str(out)!r}: {problem}")
    return out
