"""Throughput of a Monte Carlo campaign on Dask with 1 and 2 worker processes, and a worker's set-up.

:func:`campaign_throughput` runs the same campaign with 1 and 2 workers side by side
(``repeats`` pairs, the order alternating so a drift of the machine's load hits both)
and times only the runs (``summary["timing"]["runs_s"]``); the cluster start and the
warm-up, which builds the compiled simulation once and ships it by content hash to
every other worker, are reported apart, with each worker's set-up: seconds from its
process's creation to ready (interpreter, dask, the imports and sympy's first use, in
the preload :mod:`heli_sym.campaign.ready`) and the warm-up load of the shipped terms
and library on a worker that did not build them.  :func:`worker_setup_breakdown` times
the stages of one fresh worker process in turn.  The target is a speed-up of at least
:data:`TARGET_SPEEDUP` with two workers on a two-core machine; the number is measured
and printed, never asserted (other work on the machine moves it:
:func:`machine_parallelism` measures, as a control, how much a plain CPU-bound loop
gains from a second process at the same time).
"""

from __future__ import annotations

import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["TARGET_SPEEDUP", "SETUP_TARGET_S", "campaign_throughput", "format_throughput", "machine_parallelism",
           "worker_setup_breakdown"]

#: Wanted runs/s ratio of 2 workers over 1 worker.
TARGET_SPEEDUP = 1.8
#: Wanted heli-sym set-up [s] of each worker after the first (the warm-up load of what was shipped).
SETUP_TARGET_S = 0.3


def _serial_runs_per_s(runs: int, scenario: str, duration: float, controller: str, backend: str) -> float:
    """In-process loop over the same seeds (after one warm-up run): the no-Dask reference."""
    from heli_sym.sim.loop import simulate

    simulate(scenario, controller, seed=0, duration=duration, backend=backend, progress=False)
    t0 = time.perf_counter()
    for i in range(runs):
        simulate(scenario, controller, seed=i, duration=duration, backend=backend, progress=False)
    return runs / (time.perf_counter() - t0)


def _burn(n: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t0


def machine_parallelism(n: int = 3_000_000) -> float:
    """Speed-up of a pure-Python loop in 2 processes over 1: what the machine gives right now.

    About 2 on an idle two-core machine; about 1 when another job holds a core.

    Parameters
    ----------
    n : int, default 3_000_000
        Loop length per process.

    Returns
    -------
    float
    """
    import multiprocessing

    one = _burn(n)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_burn, [1000, 1000])  # start-up
        t0 = time.perf_counter()
        pool.map(_burn, [n, n])
        two = time.perf_counter() - t0
    return 2 * one / two


def _one_campaign(workers: int, runs: int, duration: float, scenario: str, controller: str,
                  backend: str) -> dict[str, Any]:
    from heli_sym.campaign import montecarlo

    res = montecarlo(controller, scenario, runs=runs, seed=0, workers=workers, duration=duration, backend=backend,
                     progress=False)
    s = res.summary
    t = s["timing"]
    loads = [r for r in s["warmup"] if r.get("shipped") and r.get("built")]  # not the builder's memo hit
    builds = [r for r in s["warmup"] if not r.get("shipped") and r.get("built")]
    return {"runs_per_s": t["runs_per_s"], "runs_s": t["runs_s"], "startup_s": t["startup_s"],
            "warmup_s": t["warmup_s"], "n_diverged": res.n_diverged,
            "compiled_once_per_worker": s["compiled_once_per_worker"],
            "task_wall_s_mean": sum(r["wall_s"] for r in res.rows) / len(res.rows),
            "worker_ready_s": sorted(w["ready_s"] for w in s["workers"].values() if "ready_s" in w),
            "build_s": [r["seconds"] for r in builds],
            "shipped_load_s": [r["seconds"] for r in loads],
            "derived_on_loading_workers": sum(bool(r.get("derived")) for r in loads)}


def campaign_throughput(runs: int = 8, duration: float = 60.0, scenario: str = "maneuver", controller: str = "csmc",
                        backend: str = "auto", serial: bool = True, verbose: bool = True,
                        repeats: int = 2) -> dict[str, Any]:
    """Measure runs/s of the same Monte Carlo campaign with 1 and 2 workers, side by side.

    Parameters
    ----------
    runs : int, default 8
        Runs per campaign (seeds 0..runs-1); more amortise the per-task overhead better.
    duration : float, default 60.0
        Seconds flown per run (the paper's maneuver length).
    scenario : str, default "maneuver"
        Built-in scenario flown.
    controller : str, default "csmc"
        Controller flown.
    backend : {"auto", "c", "casadi"}
        Closed-loop backend.
    serial : bool, default True
        Also time a plain in-process loop (no Dask) as the reference.
    verbose : bool, default True
        Print the result (:func:`format_throughput`).
    repeats : int, default 2
        Pairs of (1-worker, 2-worker) campaigns, the order alternating; the speed-up is
        the median of the pairs' ratios.

    Returns
    -------
    dict
        ``{"runs", "duration", "cpu_count", "workers": {1: {...}, 2: {...}}, "speedup",
        "speedups", "target", "meets_target", "setup_after_first_s", "setup_target",
        "serial_runs_per_s", "machine_parallelism", "machine_parallelism_after"}``; each
        worker entry is the fastest of its repeats, with ``runs_per_s``, ``runs_s``,
        ``startup_s``, ``warmup_s``, ``compiled_once_per_worker``, ``worker_ready_s``,
        ``build_s``, ``shipped_load_s``, ``derived_on_loading_workers``.
    """
    out: dict[str, Any] = {"runs": runs, "duration": duration, "scenario": scenario, "controller": controller,
                           "cpu_count": os.cpu_count(), "workers": {}, "target": TARGET_SPEEDUP,
                           "setup_target": SETUP_TARGET_S, "repeats": repeats}
    out["machine_parallelism"] = machine_parallelism()
    trials: dict[int, list[dict[str, Any]]] = {1: [], 2: []}
    for rep in range(max(1, repeats)):
        for w in ((1, 2) if rep % 2 == 0 else (2, 1)):
            trials[w].append(_one_campaign(w, runs, duration, scenario, controller, backend))
    for w, ts in trials.items():
        out["workers"][w] = max(ts, key=lambda r: r["runs_per_s"] or 0.0)
    ratios = [b["runs_per_s"] / a["runs_per_s"] for a, b in zip(trials[1], trials[2])
              if a["runs_per_s"] and b["runs_per_s"]]
    out["speedups"] = ratios
    out["speedup"] = statistics.median(ratios) if ratios else None
    out["meets_target"] = bool(out["speedup"] is not None and out["speedup"] >= TARGET_SPEEDUP)
    loads = [s for ts in trials[2] for s in ts["shipped_load_s"]]
    out["setup_after_first_s"] = max(loads) if loads else None
    out["machine_parallelism_after"] = machine_parallelism()
    out["serial_runs_per_s"] = _serial_runs_per_s(runs, scenario, duration, controller, backend) if serial else None
    if verbose:
        print(format_throughput(out))
    return out


_STAGES_CODE = r"""
import json, pickle, sys, time
t0 = time.perf_counter()
out = {}
def lap(name):
    global t0
    now = time.perf_counter(); out[name] = now - t0; t0 = now
import casadi, numpy, sympy
lap("import casadi, numpy, sympy")
import distributed
lap("import distributed")
from heli_sym.campaign import tasks
from heli_sym.model.derivation import derive_terms, import_terms
lap("import heli_sym.campaign.tasks")
spec = pickle.load(open(sys.argv[1], "rb"))
sc = tasks._scenario_of(spec)
lap("scenario (reference: sympy parse, derivatives, lambdify)")
import_terms(spec["gains"].helicopter, spec["artefact"]["terms"])
der = derive_terms(spec["gains"].helicopter)
lap("derived terms (" + der.source + ")")
ctrl, terms, chunk = tasks.chunk_args(spec, sc)
lap("controller and disturbance")
shipped = tasks._load_shipped(spec, ctrl, sc, terms, chunk)
lap("compiled chunk (" + ("shipped library loaded" if shipped else "built") + ")")
run = dict(spec); run["artefact"] = {k: v for k, v in spec["artefact"].items() if k not in ("data", "terms")}
row = tasks.run_task(run)
lap("first run (" + row["status"] + ")")
print(json.dumps(out))
"""


def worker_setup_breakdown(scenario: str = "maneuver", controller: str = "csmc", duration: float = 60.0,
                           empty_cache: bool = True) -> dict[str, float]:
    """Seconds of each stage of one fresh worker process, from its start to its first run done.

    The artefact (compiled chunk and derived terms) is built here first, as the
    campaign's first worker does, then shipped to a new Python process that does what
    a worker does in turn: imports, scenario, derived terms, controller, library, one run.

    Parameters
    ----------
    scenario : str, default "maneuver"
        Built-in scenario.
    controller : str, default "csmc"
        Controller.
    duration : float, default 60.0
        Seconds flown by the run.
    empty_cache : bool, default True
        The new process gets an empty ``HELI_SYM_CACHE`` (a host without the shared disk
        cache: everything comes with the artefact).

    Returns
    -------
    dict
        Stage name to seconds (insertion order), and ``"process start to ready"``: the
        interpreter's own start (the whole wall time minus the stages).
    """
    from heli_sym.campaign.arguments import prepare
    from heli_sym.campaign.tasks import make_spec, warm_task

    prep = prepare(controller, scenario, 1, 0, 1, None, duration, None, None, "c")
    spec = make_spec(prep, controller, prep["gains"], 0, {}, controller)
    rec = warm_task({**spec, "return_artefact": True})
    if not rec.get("artefact"):
        raise RuntimeError(f"no compiled artefact to ship: {rec.get('error') or 'the compile cache fell back to the VM'}")
    spec["artefact"] = rec["artefact"]
    root = str(Path(__file__).resolve().parents[2])
    with tempfile.TemporaryDirectory(prefix="heli-sym-setup-") as tmp:
        path = Path(tmp) / "spec.pkl"
        path.write_bytes(pickle.dumps(spec))
        env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
        if empty_cache:
            env["HELI_SYM_CACHE"] = str(Path(tmp) / "cache")
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", _STAGES_CODE, str(path)], capture_output=True, text=True,
                              env=env, check=True)
        wall = time.perf_counter() - t0
    stages: dict[str, float] = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"interpreter start": wall - sum(stages.values()), **stages}


def _fmt_list(xs: list[float]) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in xs) + "]" if xs else "-"


def format_throughput(result: dict[str, Any]) -> str:
    """Text of :func:`campaign_throughput`'s result.

    Parameters
    ----------
    result : dict
        :func:`campaign_throughput`'s result.

    Returns
    -------
    str
    """
    lines = [f"campaign throughput: {result['runs']} x {result['duration']:g} s {result['scenario']} "
             f"({result['controller']}), {result['cpu_count']} CPUs"]
    for w, r in result["workers"].items():
        lines.append(f"  {w} worker(s): {r['runs_per_s']:.3g} runs/s (runs {r['runs_s']:.3g} s, mean task "
                     f"{r['task_wall_s_mean']:.3g} s; cluster start {r['startup_s']:.3g} s, warm-up "
                     f"{r['warmup_s']:.3g} s, compiled once per worker: {r['compiled_once_per_worker']})")
        if r.get("worker_ready_s") is not None:
            lines.append(f"      worker process start to ready (imports, preload) {_fmt_list(r['worker_ready_s'])} s; "
                         f"first worker's build {_fmt_list(r.get('build_s', []))} s; other workers' load of the "
                         f"shipped terms and library {_fmt_list(r.get('shipped_load_s', []))} s "
                         f"(derived the model there: {r.get('derived_on_loading_workers', 0)})")
    if result.get("serial_runs_per_s"):
        lines.append(f"  in-process loop (no Dask): {result['serial_runs_per_s']:.3g} runs/s")
    mp, mp2 = result.get("machine_parallelism"), result.get("machine_parallelism_after")
    if mp:
        worst = min(x for x in (mp, mp2) if x)
        lines.append(f"  control: two processes running a pure-Python loop side by side do {mp:.2f}x"
                     + (f" (before) and {mp2:.2f}x (after)" if mp2 else "")
                     + " the work per second of one process (2x on an idle 2-core machine; "
                     f"{'the machine was busy: read the speed-up against this' if worst < 1.7 else 'machine idle'})")
    setup = result.get("setup_after_first_s")
    if setup is not None:
        lines.append(f"  set-up of each worker after the first: {setup:.3g} s at most (target <= "
                     f"{result.get('setup_target', SETUP_TARGET_S):g} s: "
                     f"{'met' if setup <= result.get('setup_target', SETUP_TARGET_S) else 'NOT met'})")
    sp = result["speedup"]
    each = f", pairs {_fmt_list(result['speedups'])}" if result.get("speedups") else ""
    shown = f"{sp:.2f}" if sp is None or f"{sp:.2f}" != f"{result['target']:.2f}" or sp == result["target"] \
        else f"{sp:.4f}"  # 1.7992 is not "1.80x ... NOT met"
    lines.append(f"  speed-up 2 vs 1 worker: {shown}x{each} (target >= {result['target']:g}x: "
                 f"{'met' if result['meets_target'] else 'NOT met'})" if sp else "  speed-up: not measured")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    for stage, s in worker_setup_breakdown().items():
        print(f"{stage:58s} {s:7.3f} s")
    campaign_throughput(runs=int(sys.argv[1]) if len(sys.argv) > 1 else 24)
