"""Gain sweeps: :func:`sweep` flies a line (one gain) or a grid (two gains) of values.

A gain is ``"section.field"`` or ``"section.field[i]"`` of the gain set
(:mod:`heli_sym.campaign.parameters`); the runs are tasks on Dask, a few to a task
(:mod:`heli_sym.campaign.runner`).  Runs whose helicopter parameters are the
same share one compiled function.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Sequence

from heli_sym.campaign.arguments import cap_workers, check_out_dir, check_size, prepare
from heli_sym.campaign.outputs import finish
from heli_sym.campaign.parameters import parse_parameter, sweep_values
from heli_sym.campaign.result import CampaignResult
from heli_sym.campaign.runner import campaign_bar, execute
from heli_sym.campaign.summary import collect
from heli_sym.campaign.tasks import make_spec
from heli_sym.errors import ConfigError, HeliSymError
from heli_sym.control.registry import MPC_CONTROLLERS, controller_for

__all__ = ["sweep"]


def _reads(name: str, param: Any, values: Sequence[float], gains: Any) -> bool:
    """Whether controller ``name`` flies differently when ``param`` changes (the plant always does).

    The swept values, the base gain set and a few probes away from them are compared
    (a single swept value shows no change by itself); a probe the field refuses is
    skipped, and when nothing can be compared the gain counts as read.
    """
    if param.section == "helicopter":
        return True
    if name in MPC_CONTROLLERS:  # the NMPC baselines read none of the sweepable controller sections
        return False
    base = values[0]
    seen, compared = set(), 0
    for v in (*values, 2.0 * base + 1.0, 0.5 * base, base + 1.0):
        try:
            gs = param.apply(gains, v)
        except HeliSymError:  # e.g. a probe outside the field's range
            continue
        compared += 1
        seen.add(json.dumps(controller_for(name, gs).used_gains(gs), sort_keys=True, default=str))
    return len(seen) > 1 or compared < 2


def sweep(controller: str | Sequence[str] = "csmc", scenario: Any = "hover", param: str = "csmc.K_P[2]",
          values: Sequence[float] = (10.0, 20.0, 40.0), param2: str | None = None,
          values2: Sequence[float] | None = None, runs: int = 1, seed: int = 0, workers: int = 2,
          scheduler: str | None = None, duration: float | None = None, out_dir: str | Path | None = None,
          progress: bool | None = None, *, gains: Any = None, disturbance: str | dict | None = None,
          backend: str = "auto", warmup: bool = True) -> CampaignResult:
    """Sweep one gain (line) or two gains (grid), ``runs`` seeds per point, on Dask.

    Parameters
    ----------
    controller : str or list of str, default "csmc"
        As in :func:`~heli_sym.campaign.monte_carlo.montecarlo`.  A controller that does
        not use the swept section flies unchanged.
    scenario : str or Scenario, default "hover"
        Built-in name, scenario TOML path or Scenario.
    param : str, default "csmc.K_P[2]"
        ``"section.field"`` or ``"section.field[i]"`` of the gain set (see
        :func:`~heli_sym.campaign.parameters.valid_parameters`); without an index a
        scalar value sets every entry of a vector field.  ``helicopter.*`` changes the compiled model,
        so each value builds its own function.
    values : sequence of float
        Values of ``param`` (finite, no repeats).
    param2 : str, optional
        Second gain: the grid is ``values x values2``.
    values2 : sequence of float, optional
        Values of ``param2``.
    runs : int, default 1
        Seeds per grid point (``seed + i``); 1 gives one row per point and controller.
    seed : int, default 0
        First seed (>= 0).
    workers : int, default 2
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of an existing Dask scheduler.
    duration : float, optional
        Override the scenario's duration [s].
    out_dir : str or Path, optional
        Folder for the outputs (line plot for one gain, heat maps for two).
    progress : bool, optional
        Progress over the runs; default: a bar on a terminal, else a plain line every few
        seconds (:func:`heli_sym.campaign.runner.campaign_bar`); False: nothing.
    gains : GainSet, str or path, optional
        Base gain set the swept values are applied to; ``"default"`` when omitted.
    disturbance : {"paper", "none"}, dict or None
        As in :func:`heli_sym.sim.loop.simulate`.
    backend : {"auto", "c", "casadi"}
        Simulation backend.
    warmup : bool, default True
        Build the closed-loop functions on every worker before the runs.

    Returns
    -------
    CampaignResult
        ``table`` has one row per controller and grid point; the swept values are
        columns named by the parameters.

    Raises
    ------
    ConfigError, ParameterError
        Unknown parameter (the message lists the valid names), bad values (also a value
        the field rejects, e.g. NaN or a mass <= 0), or anything
        :func:`~heli_sym.campaign.monte_carlo.montecarlo` rejects.
    """
    prep = prepare(controller, scenario, runs, seed, workers, scheduler, duration, gains, disturbance, backend)
    p1 = parse_parameter(param)
    v1 = sweep_values(values, "values")
    params, grid, v2 = [p1], [(v,) for v in v1], []
    if param2 is not None or values2 is not None:
        if param2 is None or values2 is None:
            raise ConfigError("sweep: give both param2 and values2 for a two-dimensional sweep")
        p2 = parse_parameter(param2)
        if p2.text == p1.text:
            raise ConfigError(f"sweep: param2 {p2.text!r} is the same as param")
        v2 = sweep_values(values2, "values2")
        params.append(p2)
    n_tasks = len(prep["names"]) * len(v1) * max(1, len(v2)) * prep["runs"]
    check_size(n_tasks, prep["scenario"].duration, "sweep")  # before the grid is built (two long lists multiply)
    if v2:
        grid = [(a, b) for a in v1 for b in v2]
    for p, vals in zip(params, (v1, v2) if v2 else (v1,)):
        if not any(_reads(n, p, vals, prep["gains"]) for n in prep["names"]):
            raise ConfigError(f"sweep: no controller flown ({', '.join(prep['names'])}) reads {p.text}; every row "
                              f"would be the same: sweep a gain of its own section, or fly a controller that reads it")
    cap_workers(prep, n_tasks)
    out = check_out_dir(out_dir)
    gain_sets = []
    for point in grid:
        gs = prep["gains"]
        for p, v in zip(params, point):
            gs = p.apply(gs, v)
        gain_sets.append(gs)
    specs = []
    cols = [p.text for p in params]
    for n in prep["names"]:
        for point, gs in zip(grid, gain_sets):
            bkey = f"{n}|{json.dumps(gs.helicopter.to_dict(), sort_keys=True)}"
            for i in range(prep["runs"]):
                specs.append(make_spec(prep, n, dataclasses.replace(gs, name=f"{gs.name}+sweep"), i,
                                       dict(zip(cols, point)), bkey))
    extra = {"params": cols, "values": v1, "values2": v2 if len(params) == 2 else None}
    with campaign_bar("sweep", len(specs), progress, prep) as bar:  # from the cluster's start to the files
        rows, info = execute(specs, prep, bar, warmup, "sweep")
        return finish(collect("sweep", prep, specs, rows, info, ["controller", *cols], extra), out, bar)
