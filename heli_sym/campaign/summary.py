"""From a campaign's rows to its result: statistics, the summary, its text.

:func:`collect` groups the rows into the table (mean, 95th percentile and
maximum of each metric over the runs that finished), counts each worker's
tasks, cache hits and builds (:func:`worker_records`) and assembles the
summary of a :class:`~heli_sym.campaign.result.CampaignResult`;
:func:`jsonable` makes it JSON-ready (NaN as null); :func:`format_summary`
is its plain-text report.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from heli_sym.campaign.result import ROW_METRICS, STAT_METRICS, STATS, CampaignResult
from heli_sym.wording import counted

__all__ = ["stats_table", "worker_records", "collect", "format_summary"]


def _stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r["status"] == "ok"]
    out: dict[str, Any] = {"runs": len(rows), "ok": len(ok), "diverged": sum(r["status"] == "diverged" for r in rows),
                           "errors": sum(r["status"] == "error" for r in rows)}
    for m in STAT_METRICS:
        v = np.array([r[m] for r in ok], float)
        out[f"{m}_mean"] = float(np.mean(v)) if v.size else math.nan
        out[f"{m}_p95"] = float(np.percentile(v, 95)) if v.size else math.nan
        out[f"{m}_max"] = float(np.max(v)) if v.size else math.nan
    return out


def stats_table(rows: list[dict[str, Any]], group_cols: list[str]) -> list[dict[str, Any]]:
    """One row per group of ``rows``: the group's columns, counts and the statistics of each metric.

    Parameters
    ----------
    rows : list of dict
        Campaign rows.
    group_cols : list of str
        Columns that make a group (``["controller"]``, plus the swept parameters).

    Returns
    -------
    list of dict
        In order of first appearance: ``runs``, ``ok``, ``diverged``, ``errors`` and
        ``<metric>_<stat>`` (NaN when no run of the group finished).
    """
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[c] for c in group_cols), []).append(r)
    return [{**dict(zip(group_cols, k)), **_stats(g)} for k, g in groups.items()]


def worker_records(rows: list[dict[str, Any]], specs: list[dict[str, Any]], info: dict[str, Any]) -> bool:
    """Per-worker counts of runs, cache hits and builds, added to ``info["workers"]``.

    ``tasks`` counts the runs a worker flew (one row each; a Dask task may fly several,
    :func:`heli_sym.campaign.runner.batches`), ``cache_hits`` and ``task_builds`` those
    that found their compiled function or built it, ``task_wall_s`` their seconds.

    Parameters
    ----------
    rows : list of dict
        The rows, in spec order.
    specs : list of dict
        The specs they ran.
    info : dict
        Runtime information of :func:`heli_sym.campaign.runner.execute` (updated in place).

    Returns
    -------
    bool
        True when, on every worker, each distinct function set (controller
        and helicopter parameters) was built by at most one call (warm-up or task).
    """
    builds: dict[tuple[Any, Any], int] = {}
    workers = info.setdefault("workers", {})
    for rec in info["warmup"]:
        w = workers.setdefault(rec["worker"], {"pid": rec["pid"]})
        w["warmup_builds"] = w.get("warmup_builds", 0) + (rec["built"] or 0)
        key = (rec["worker"], rec["build_key"])
        builds[key] = builds.get(key, 0) + (1 if rec["built"] else 0)  # calls that built something
    for row, spec in zip(rows, specs):
        if row["worker"] is None:
            continue
        w = workers.setdefault(row["worker"], {"pid": row["pid"]})
        w["tasks"] = w.get("tasks", 0) + 1
        if row["cache_hit"] is not None:
            w["cache_hits"] = w.get("cache_hits", 0) + int(row["cache_hit"])
            b = 0 if row["cache_hit"] else 1
            w["task_builds"] = w.get("task_builds", 0) + b
            builds[(row["worker"], spec["build_key"])] = builds.get((row["worker"], spec["build_key"]), 0) + b
        w["task_wall_s"] = w.get("task_wall_s", 0.0) + float(row["wall_s"])
    for w in workers.values():
        for k in ("tasks", "cache_hits", "task_builds", "warmup_builds"):
            w.setdefault(k, 0)
        w.setdefault("task_wall_s", 0.0)
    return all(n <= 1 for n in builds.values())


def collect(kind: str, prep: dict[str, Any], specs: list[dict[str, Any]], rows: list[dict[str, Any]],
            info: dict[str, Any], group_cols: list[str], extra: dict[str, Any]) -> CampaignResult:
    """The result of a campaign whose rows are in (its summary not yet JSON-ready, no files).

    Parameters
    ----------
    kind : {"montecarlo", "sweep"}
    prep : dict
        :func:`heli_sym.campaign.arguments.prepare`'s result.
    specs, rows : list of dict
        The specs and their rows, in the same order.
    info : dict
        Runtime information of :func:`heli_sym.campaign.runner.execute`.
    group_cols : list of str
        Columns of a table row's group.
    extra : dict
        Entries of the summary after ``backend`` (a sweep's parameters and values).

    Returns
    -------
    CampaignResult
    """
    once = worker_records(rows, specs, info)
    table = stats_table(rows, group_cols)
    sc, gs = prep["scenario"], prep["gains"]
    t_runs = info["timing"].get("runs_s") or math.nan
    summary = {
        "kind": kind, "scenario": sc.name, "duration": sc.flown_duration, "duration_requested": sc.duration,
        "controllers": prep["names"],
        "runs": prep["runs"], "seed": prep["seed"], "seeds": [prep["seed"], prep["seed"] + prep["runs"] - 1],
        "gains": gs.name, "disturbance": prep["disturbance"] if prep["disturbance"] is not None else sc.disturbance,
        "backend": _backend_ran(rows, prep["backend"]), "backend_requested": prep["backend"], **extra,
        "n_runs": len(rows), "n_diverged": sum(r["status"] == "diverged" for r in rows),
        "n_errors": sum(r["status"] == "error" for r in rows),
        "table": table,
        "not_ok": [{c: r[c] for c in (*group_cols, "run", "seed", "status", "message")}
                   for r in rows if r["status"] != "ok"],
        "scheduler": info.get("scheduler"), "n_workers": info.get("n_workers", len(info.get("workers", {}))),
        "workers": info.get("workers", {}), "warmup": info.get("warmup", []),
        "compiled_once_per_worker": once,
        "timing": {**info["timing"], "runs_per_s": len(rows) / t_runs if t_runs and t_runs > 0 else None},
        "files": [],
    }
    return CampaignResult(kind=kind, rows=rows, table=table, summary=summary)


def _backend_ran(rows: list[dict[str, Any]], requested: str) -> str:
    """The backend whose code the runs ran (``"c"``, ``"casadi"``, ``"mixed"``); ``requested`` when none finished."""
    ran = {r.get("backend") for r in rows if r.get("backend")}
    return ran.pop() if len(ran) == 1 else "mixed" if ran else requested


def _g(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3g}"


def _value(v: Any) -> str:
    """A swept gain's value as it reads back: ``0.3`` and ``0.30000000000000004`` are two rows, not twice 0.3."""
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        short = f"{v:.6g}"
        return short if float(short) == v else repr(float(v))
    return _g(v)


def format_summary(result: CampaignResult | dict[str, Any], timing: bool = True) -> str:
    """Plain-text report of a campaign: the per-controller (per-point) table and what did not finish.

    Parameters
    ----------
    result : CampaignResult or dict
        A result or its ``summary``.
    timing : bool, default True
        End with the timing line (cluster start, warm-up, runs/s, one build per worker).

    Returns
    -------
    str
    """
    s = result.summary if isinstance(result, CampaignResult) else result
    head = "Monte Carlo" if s["kind"] == "montecarlo" else f"Sweep of {' x '.join(s['params'])}"
    lines = [f"{head}: {s['scenario']} {s['duration']:g} s, {s['runs']} run(s) per "
             f"{'controller' if s['kind'] == 'montecarlo' else 'point'} (seeds {s['seeds'][0]}-{s['seeds'][1]}), "
             f"gains {s['gains']}, backend {s['backend']}, {s['n_workers']} worker(s)",
             f"{counted(s['n_runs'], 'run')}: {s['n_runs'] - s['n_diverged'] - s['n_errors']} ok, {s['n_diverged']} diverged, "
             f"{counted(s['n_errors'], 'error')}"]
    keys = ["controller"] + list(s.get("params") or [])
    shown = STATS if s["runs"] > 1 else ("mean",)
    widths = [max(len(k), *(len(_value(r[k]) if k != "controller" else r[k]) for r in s["table"])) for k in keys]
    for group, entries, unit in (("rms_error", ROW_METRICS["rms_error"], "m, m, m, rad"),
                                 ("rms_input", ROW_METRICS["rms_input"], "rad")):
        lines.append("")
        lines.append(f"{group.replace('_', ' ')} ({unit}), {' / '.join(shown)} over the runs that finished")
        cells = [[" / ".join(_g(r[f"{group}_{e}_{st}"]) for st in shown) for e in entries] for r in s["table"]]
        cw = [max(len(e), *(len(c[j]) for c in cells)) + 3 for j, e in enumerate(entries)]
        lines.append("  ".join(k.ljust(w) for k, w in zip(keys, widths)) + "  ok/n   "
                     + "".join(e.rjust(w) for e, w in zip(entries, cw)))
        for r, c in zip(s["table"], cells):
            left = "  ".join((r[k] if k == "controller" else _value(r[k])).ljust(w) for k, w in zip(keys, widths))
            ok = f"{r['ok']}/{r['runs']}"
            lines.append(f"{left}  {ok:7}" + "".join(x.rjust(w) for x, w in zip(c, cw)))
    if s["not_ok"]:
        lines.append("")
        lines.append("runs that did not finish:")
        for r in s["not_ok"][:10]:
            where = ", ".join(f"{k}={_value(r[k])}" for k in (s.get("params") or []))
            lines.append(f"  {r['controller']} seed {r['seed']}{' ' + where if where else ''}: {r['status']}: "
                         f"{r['message']}")
        if len(s["not_ok"]) > 10:
            lines.append(f"  ... and {len(s['not_ok']) - 10} more (see the runs CSV)")
    t = s.get("timing") or {}
    if timing:
        lines.append("")
        lines.append(f"time: cluster {_g(t.get('startup_s'))} s, warm-up {_g(t.get('warmup_s'))} s, runs "
                     f"{_g(t.get('runs_s'))} s ({_g(t.get('runs_per_s'))} runs/s, {_g(t.get('tasks'))} tasks); "
                     + (f"compiled once per worker: {'yes' if s['compiled_once_per_worker'] else 'NO'}"
                        if s["backend"] == "c" else f"ran on backend {s['backend']}"
                        + ("" if s["backend"] == s["backend_requested"] else f" (asked: {s['backend_requested']})")))
    if s["files"]:
        lines.append(f"wrote {counted(len(s['files']), 'file')}: {', '.join(s['files'])}")
    return "\n".join(lines)
