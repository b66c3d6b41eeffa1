"""Robustness campaigns on Dask: Monte Carlo over disturbance realisations and gain sweeps.

:func:`montecarlo` flies ``runs`` realisations of the disturbance (run ``i``
uses seed ``seed + i``, so a campaign is reproducible run for run) for each
selected controller; :func:`sweep` flies a one- or two-dimensional grid of
one or two gains (``"section.field"`` or ``"section.field[i]"``).  The runs are
tasks of :mod:`dask.distributed`, a few short runs to a task
(:func:`heli_sym.campaign.runner.batches`), on a ``LocalCluster`` of worker
*processes* (one thread each) by default, or on an existing cluster when a
scheduler address is given.

Building the compiled simulation once per worker
------------------------------------------------
:func:`heli_sym.sim.step.chunk_function` is memoised per process and the
compiled C library is cached on disk by source hash (:mod:`heli_sym.jit`).
Worker processes live for the whole campaign, so before the runs a warm-up
builds each distinct closed-loop function once in the campaign (spread over
the workers: the C compiler runs once per function) and then loads it on
every other worker from the disk cache.  Every task records whether its
function was already in the worker's memo at task start (``cache_hit``) and
its wall time; ``summary["compiled_once_per_worker"]`` says whether every
worker built each function at most once.  Without the warm-up the first task
of each controller on a worker builds it and the later ones reuse it.  The
warm-up builds each function in an ordinary task the scheduler may place anywhere (no task is
pinned to a worker address: a worker lost during the warm-up would leave its pinned tasks
waiting for good), then loads it on every worker by one ``client.run`` of
:func:`heli_sym.campaign.runner.warm_here`, which loads from the disk cache or the shipped
bytes in a thread beside the worker's event loop, so a long load does not stall its
heartbeats (:func:`heli_sym.campaign.runner.warm_workers`); a worker that joins an existing
cluster later builds on its first task, which its ``cache_hit`` shows.  The
LocalCluster's workers get heli-sym's heap policy instead of dask's
``MALLOC_TRIM_THRESHOLD_`` (see :func:`heli_sym.campaign.runner.local_cluster`).

Results
-------
A :class:`CampaignResult` holds one row per run (a diverged run is a row with
``diverged=True`` and the message of the
:class:`~heli_sym.errors.SimulationError`; the campaign goes on), one summary
row per controller (and grid point of a sweep) with the mean, 95th
percentile and maximum of each RMS metric over the runs that finished, and
the JSON-ready summary.  With ``out_dir`` the campaign writes, atomically and
only once every run is in (nothing half-written if it is interrupted),
``<kind>_runs.csv``, ``<kind>_table.csv``, ``<kind>_summary.json``, the
figures (PNG) and ``<kind>_runs.parquet`` when pyarrow is installed.

Modules
-------
==================  ==========================================================
``parameters``      the swept gains: ``section.field[i]``, valid names, values
``arguments``       checks of the arguments, in the client, before any task
``tasks``           what runs in a worker: warm-up builds, one run, its row
``runner``          dask.distributed: LocalCluster or scheduler, warm-up, tasks
``dispatch``        tasks in flight, collected as they end; lost workers and schedulers
``result``          :class:`CampaignResult` and the row and table columns
``summary``         statistics, the summary, :func:`format_summary`
``outputs``         the CSV/Parquet/JSON/PNG files (figures: :mod:`heli_sym.plots.campaign`)
``monte_carlo``     :func:`montecarlo` and the report's :func:`default_campaign`
``gain_sweep``      :func:`sweep`
==================  ==========================================================

The ``heli-sym montecarlo`` and ``heli-sym sweep`` commands are defined in :mod:`heli_sym.cli`.
"""

from __future__ import annotations

from heli_sym.campaign.arguments import MAX_TASKS, MAX_WORKERS, known_controllers
from heli_sym.campaign.gain_sweep import sweep
from heli_sym.campaign.monte_carlo import default_campaign, montecarlo
from heli_sym.campaign.parameters import SWEEP_SECTIONS, GainParameter, parse_parameter, valid_parameters
from heli_sym.campaign.result import (
    ROW_METRICS, RUNTIME_COLUMNS, RUNTIME_SUMMARY_KEYS, STAT_METRICS, STATS, CampaignResult,
)
from heli_sym.campaign.summary import format_summary

__all__ = ["CampaignResult", "GainParameter", "montecarlo", "sweep", "format_summary", "default_campaign",
           "parse_parameter", "valid_parameters", "known_controllers", "RUNTIME_SUMMARY_KEYS", "STAT_METRICS",
           "MAX_TASKS", "MAX_WORKERS", "ROW_METRICS", "STATS", "RUNTIME_COLUMNS", "SWEEP_SECTIONS"]
