"""Monte Carlo over disturbance realisations: :func:`montecarlo`, and the report's :func:`default_campaign`.

Run ``i`` of a controller uses seed ``seed + i``, so a campaign is reproducible
run for run; the runs are tasks on Dask, a few to a task (:mod:`heli_sym.campaign.runner`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from heli_sym.campaign.arguments import cap_workers, check_out_dir, check_size, prepare
from heli_sym.campaign.outputs import finish
from heli_sym.campaign.result import RUNTIME_COLUMNS, RUNTIME_SUMMARY_KEYS, CampaignResult
from heli_sym.campaign.runner import campaign_bar, execute
from heli_sym.campaign.summary import collect, format_summary
from heli_sym.campaign.tasks import make_spec

__all__ = ["montecarlo", "default_campaign"]


def montecarlo(controller: str | Sequence[str] = "csmc", scenario: Any = "hover", runs: int = 16, seed: int = 0,
               workers: int = 2, scheduler: str | None = None, duration: float | None = None,
               out_dir: str | Path | None = None, progress: bool | None = None, *, gains: Any = None,
               disturbance: str | dict | None = None, backend: str = "auto", warmup: bool = True) -> CampaignResult:
    """Monte Carlo over disturbance realisations: ``runs`` seeds per controller, on Dask.

    Parameters
    ----------
    controller : str or list of str, default "csmc"
        A name, a comma-separated list, a list, or ``"all"``
        (:func:`~heli_sym.campaign.arguments.known_controllers`: csmc, smc, endo-smc, then the MPC baselines
        ``mpc``, ``mpc-of``).
    scenario : str or Scenario, default "hover"
        Built-in name, scenario TOML path or Scenario.
    runs : int, default 16
        Realisations per controller; run ``i`` uses seed ``seed + i``.
    seed : int, default 0
        First seed (>= 0).
    workers : int, default 2
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of an existing Dask scheduler (``"tcp://host:8786"``); its
        workers must have heli-sym installed.  Default: a LocalCluster of
        ``workers`` processes with one thread each, closed afterwards.
    duration : float, optional
        Override the scenario's duration [s].
    out_dir : str or Path, optional
        Folder for the CSV/Parquet/JSON/PNG outputs; nothing is written without it.
    progress : bool, optional
        Progress over the runs; default: a bar on a terminal, else a plain line every few
        seconds (:func:`heli_sym.campaign.runner.campaign_bar`); False: nothing.
    gains : GainSet, str or path, optional
        Gain set for every run; ``"default"`` when omitted.
    disturbance : {"paper", "none"}, dict or None
        As in :func:`heli_sym.sim.loop.simulate`; None uses the scenario's.
    backend : {"auto", "c", "casadi"}
        Resolved once here (one note if no compiler), then used by every worker.
    warmup : bool, default True
        Build the closed-loop functions on every worker before the runs (see
        :mod:`heli_sym.campaign`).

    Returns
    -------
    CampaignResult
        ``table`` has one row per controller.

    Raises
    ------
    ConfigError, ParameterError
        Bad controller, scenario, gains, disturbance, counts, output folder or scheduler
        (before any run).  A run that diverges does not raise: it is a row with ``diverged=True``.
    """
    prep = prepare(controller, scenario, runs, seed, workers, scheduler, duration, gains, disturbance, backend)
    check_size(len(prep["names"]) * prep["runs"], prep["scenario"].duration)
    out = check_out_dir(out_dir)
    cap_workers(prep, len(prep["names"]) * prep["runs"])
    specs = [make_spec(prep, n, prep["gains"], i, {}, n) for n in prep["names"] for i in range(prep["runs"])]
    with campaign_bar("montecarlo", len(specs), progress, prep) as bar:  # from the cluster's start to the files
        rows, info = execute(specs, prep, bar, warmup, "montecarlo")
        return finish(collect("montecarlo", prep, specs, rows, info, ["controller"], {}), out, bar)


def default_campaign(out_dir: str | Path | None = None, seed: int = 0, quick: bool = False, runs: int | None = None,
                     duration: float | None = None, workers: int = 2, scheduler: str | None = None,
                     progress: bool | None = False, include_runtime: bool = False,
                     with_rows: bool = False) -> dict[str, Any]:
    """The campaign of the verification report: seeds x every controller on a short hover.

    Parameters
    ----------
    out_dir : str or Path, optional
        Where to write the campaign files (none without it).
    seed : int, default 0
        First seed.
    quick : bool, default False
        4 runs of a 2 s hover instead of 8 runs of a 5 s hover.
    runs, duration : optional
        Override the run count and the hover length [s].
    workers : int, default 2
    scheduler : str, optional
        Existing Dask scheduler instead of a LocalCluster of ``workers`` processes.
    progress : bool, optional
    include_runtime : bool, default False
        Keep what changes from one call to the next (worker addresses and pids, warm-up
        records, timing) under ``"runtime"``; without it the result is reproducible.
    with_rows : bool, default False
        Also return the runs (``"rows"``: ``controller``, ``seed``, ``status`` and the row
        metrics of each, without what changes between calls: wall time, worker, pid), for
        figures of the spread (:func:`heli_sym.plots.campaign.montecarlo_figures`).

    Returns
    -------
    dict
        The campaign summary (``CampaignResult.summary``) without its runtime part, with
        ``"text"``: :func:`~heli_sym.campaign.summary.format_summary` without the timing line.
    """
    runs = runs if runs is not None else (4 if quick else 8)
    duration = duration if duration is not None else (2.0 if quick else 5.0)
    res = montecarlo("all", "hover", runs=runs, seed=seed, workers=workers, scheduler=scheduler, duration=duration,
                     out_dir=out_dir, progress=progress)
    runtime = {k: res.summary[k] for k in RUNTIME_SUMMARY_KEYS if k in res.summary}
    out = {k: v for k, v in res.summary.items() if k not in RUNTIME_SUMMARY_KEYS}
    out["text"] = format_summary(res, timing=False)
    if with_rows:
        out["rows"] = [{k: v for k, v in r.items() if k not in RUNTIME_COLUMNS} for r in res.rows]
    if include_runtime:
        out["runtime"] = runtime
    return out
