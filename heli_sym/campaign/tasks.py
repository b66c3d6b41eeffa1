"""The tasks of a campaign, run in the worker processes: warm-up builds and one run each.

A task takes a *spec* (:func:`make_spec`: controller, scenario as a dict,
gains, disturbance, seed, backend, the key of the compiled function it uses,
and the row's input columns).  :func:`run_task` flies one run and returns its
row (a run that stops is a row, never an exception), :func:`run_batch` a few
runs in turn (the campaign's tasks); :func:`warm_task` builds
or loads the compiled closed-loop function of a spec in the worker's memo;
:func:`prime_task` imports the simulation and derives the model without
building.  Each notes whether it found its functions already in the memos of
:func:`heli_sym.sim.step.chunk_function`, of the MPC solver
(:mod:`heli_sym.control.mpc.solver`) and of the MPC plant (:mod:`heli_sym.sim.mpc_loop`).

Compiled closed loops are built once per campaign and shipped by content hash: a spec
may carry ``artefact`` (:func:`heli_sym.sim.step.chunk_artefact`: library name, file name
in the disk cache, SHA-256, and in the warm-up its bytes), which the worker loads with
:func:`heli_sym.sim.step.load_chunk_artefact` -- no CasADi graph, no C source, no hash
computed again.  A spec with ``return_artefact`` asks :func:`warm_task` to return it, with
the serialised derived terms (:func:`heli_sym.model.derivation.export_terms`, named by their
content hash) that the controller's initial memory needs: a worker installs them in its disk
cache first, so it neither derives the model nor builds a graph.
"""

from __future__ import annotations

import json
import math
import os
import time
from typing import Any


from heli_sym.campaign.result import ROW_METRICS
from heli_sym.control.mpc import solver as mpc_solver
from heli_sym.control.registry import MPC_CONTROLLERS, controller_for, get_controller
from heli_sym.errors import HeliSymError, SimulationError
from heli_sym.model.derivation import export_terms, import_terms
from heli_sym.sim import mpc_loop, step
from heli_sym.sim.disturbance import disturbance_table, make_disturbance
from heli_sym.sim.loop import simulate
from heli_sym.sim.scenario import scenario_from_dict

__all__ = ["MPC_WARMUP_S", "make_spec", "chunk_args", "warm_task", "prime_task", "run_task", "run_batch",
           "failed_row"]

#: Seconds flown by the warm-up of an MPC baseline (its solver and plant do not depend on the duration).
MPC_WARMUP_S = 0.2

_SCENARIOS: dict[str, Any] = {}


def make_spec(prep: dict[str, Any], name: str, gains: Any, run: int, row_extra: dict[str, Any],
              build_key: str) -> dict[str, Any]:
    """The input of one run's task.

    Parameters
    ----------
    prep : dict
        :func:`heli_sym.campaign.arguments.prepare`'s result.
    name : str
        Controller.
    gains : GainSet
        Gains of this run (a sweep's point applied).
    run : int
        Run index; the seed is ``prep["seed"] + run``.
    row_extra : dict
        Input columns of the row between ``controller`` and ``run`` (a sweep's values).
    build_key : str
        Names the compiled function the run uses (runs of one key share one build).

    Returns
    -------
    dict
    """
    seed = prep["seed"] + run
    return {"controller": name, "scenario": prep["scenario"].to_dict(), "gains": gains,
            "disturbance": prep["disturbance"], "seed": seed, "backend": prep["backend"], "build_key": build_key,
            "row": {"controller": name, **row_extra, "run": run, "seed": seed}}


def _scenario_of(spec: dict[str, Any]) -> Any:
    key = json.dumps(spec["scenario"], sort_keys=True, default=str)
    if key not in _SCENARIOS:
        _SCENARIOS[key] = scenario_from_dict(spec["scenario"], source="campaign scenario")
    return _SCENARIOS[key]


def _where() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def _cache_keys() -> set[Any]:
    """Keys of every per-process memo of built functions (closed loop; MPC solver and plant)."""
    keys: set[Any] = {("loop", k) for k in step.CHUNK_MEMO}
    keys |= {("mpc_plant", k) for k in mpc_loop.PLANT_MEMO}
    keys |= {("mpc_solver", k) for k in mpc_solver.SOLVER_MEMO}
    return keys


def warm_task(spec: dict[str, Any]) -> dict[str, Any]:
    """Build (or load) the closed-loop function ``spec``'s runs use, in this worker process.

    Parameters
    ----------
    spec : dict
        A spec of :func:`make_spec`.

    Returns
    -------
    dict
        ``worker``, ``pid``, ``controller``, ``build_key``, ``built`` (functions
        added to the memos), ``seconds``, ``error`` (None, or the message of a
        failed build), ``shipped`` (the compiled chunk came with the spec, no graph
        was built), ``derived`` (the model was derived in this process, not loaded;
        absent for the MPC baselines) and, when the spec asks (``return_artefact``), ``artefact``
        (:func:`heli_sym.sim.step.chunk_artefact` with its bytes).
    """
    t0 = time.perf_counter()
    rec = {"worker": _where(), "pid": os.getpid(), "controller": spec["controller"], "build_key": spec["build_key"],
           "built": None, "seconds": 0.0, "error": None, "shipped": False}
    before = _cache_keys()
    try:
        sc = _scenario_of(spec)
        gs = spec["gains"]
        if spec["controller"] in MPC_CONTROLLERS:  # solver and plant memo do not depend on the duration
            try:
                simulate(sc, spec["controller"], gains=gs, disturbance=spec["disturbance"], seed=spec["seed"],
                         duration=min(sc.duration, MPC_WARMUP_S), backend=spec["backend"], progress=False)
            except SimulationError:
                pass
            rec["built"] = len(_cache_keys() - before)
            rec["seconds"] = time.perf_counter() - t0
            return rec
        shipped_terms = (spec.get("artefact") or {}).get("terms")
        if shipped_terms:  # before the controller is made: it loads these instead of deriving
            import_terms(gs.helicopter, shipped_terms)
        ctrl, terms, chunk = chunk_args(spec, sc)
        rec["shipped"] = _load_shipped(spec, ctrl, sc, terms, chunk)
        if not rec["shipped"]:
            step.chunk_function(ctrl, sc, terms, chunk, spec["backend"])
        if spec.get("return_artefact") and spec["backend"] == "c":
            rec["artefact"] = step.chunk_artefact(ctrl, sc, terms, chunk, with_data=True)
            if rec["artefact"] is not None:
                rec["artefact"]["terms"] = export_terms(gs.helicopter)
        rec["derived"] = ctrl.der.source == "derived"
    except HeliSymError as exc:
        rec["error"] = str(exc)
    rec["built"] = len(_cache_keys() - before)
    rec["seconds"] = time.perf_counter() - t0
    return rec


def chunk_args(spec: dict[str, Any], sc: Any) -> tuple[Any, tuple[str, ...], int]:
    """Controller, disturbance parts and chunk length of a closed-loop spec (what names its compiled chunk).

    Parameters
    ----------
    spec : dict
        A spec of :func:`make_spec`.
    sc : Scenario
        Its scenario.

    Returns
    -------
    tuple
        ``(controller, terms, chunk)`` as :func:`heli_sym.sim.step.chunk_function` takes them.
    """
    gs = spec["gains"]
    ctrl = controller_for(spec["controller"], gs)
    dist = make_disturbance(disturbance_table(sc, spec["disturbance"]), spec["seed"], z_w=gs.helicopter.Z_w)
    return ctrl, dist.terms, min(step.CHUNK, sc.n_steps)


def _load_shipped(spec: dict[str, Any], ctrl: Any, sc: Any, terms: tuple[str, ...], chunk: int) -> bool:
    """Load the spec's shipped compiled chunk into the memo; False when there is none to load here."""
    art = spec.get("artefact")
    if not art or spec["backend"] != "c" or spec["controller"] in MPC_CONTROLLERS:
        return False
    return step.load_chunk_artefact(ctrl, sc, terms, chunk, art)


def prime_task(spec: dict[str, Any]) -> None:
    """Derive the controller's model in this worker (what a build needs first; the import is this module's).

    Parameters
    ----------
    spec : dict
        A spec of :func:`make_spec`.
    """
    if spec["controller"] not in MPC_CONTROLLERS:
        try:
            get_controller(spec["controller"], spec["gains"].helicopter)
        except HeliSymError:
            pass


def _empty_metrics() -> dict[str, float]:
    return {f"{g}_{k}": math.nan for g, keys in ROW_METRICS.items() for k in keys}


def run_task(spec: dict[str, Any]) -> dict[str, Any]:
    """Fly one run of a campaign; never raises for a run that stops (it becomes a row).

    Parameters
    ----------
    spec : dict
        A spec of :func:`make_spec`.

    Returns
    -------
    dict
        The row: ``spec["row"]``, ``status`` ("ok", "diverged" or "error"),
        ``diverged``, ``message``, the metrics of
        :data:`~heli_sym.campaign.result.ROW_METRICS` (NaN unless ok), ``wall_s``,
        ``cache_hit`` (nothing was built), ``worker`` and ``pid``.
    """
    t0 = time.perf_counter()
    row: dict[str, Any] = dict(spec["row"])
    row.update(status="ok", diverged=False, message="", backend=None, **_empty_metrics())
    before = _cache_keys()
    try:
        sc = _scenario_of(spec)
        if spec.get("artefact") and spec["controller"] not in MPC_CONTROLLERS:
            ctrl, terms, chunk = chunk_args(spec, sc)
            _load_shipped(spec, ctrl, sc, terms, chunk)  # not loaded: simulate() builds as usual
        res = simulate(sc, spec["controller"], gains=spec["gains"], disturbance=spec["disturbance"],
                       seed=spec["seed"], backend=spec["backend"], progress=False)
        row["backend"] = res.metrics["backend"]  # the code that ran (the VM when a compile fell back)
        for g, keys in ROW_METRICS.items():
            for k in keys:
                row[f"{g}_{k}"] = float(res.metrics[g][k])
    except SimulationError as exc:
        row.update(status="diverged", diverged=True, message=str(exc))
    except Exception as exc:  # noqa: BLE001 - a failing run is recorded, the campaign goes on
        row.update(status="error", message=f"{type(exc).__name__}: {' '.join(str(exc).split())}")
    row["wall_s"] = time.perf_counter() - t0
    row["cache_hit"] = not (_cache_keys() - before)
    row["worker"] = _where()
    row["pid"] = os.getpid()
    return row


def run_batch(specs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`run_task` of each spec in turn: one task for several runs (:func:`heli_sym.campaign.runner.batches`).

    Parameters
    ----------
    specs : list of dict
        Specs of :func:`make_spec`.

    Returns
    -------
    list of dict
        Their rows, in the order of ``specs``.
    """
    return [run_task(s) for s in specs]


def failed_row(spec: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """The row of a task that raised instead of returning (e.g. its worker died).

    Parameters
    ----------
    spec : dict
        The task's spec.
    exc : BaseException
        What the future raised.

    Returns
    -------
    dict
        Status "error" with the exception's message, NaN metrics, no worker record.
    """
    row = dict(spec["row"])
    row.update(status="error", diverged=False, message=f"{type(exc).__name__}: {' '.join(str(exc).split())}",
               backend=None, **_empty_metrics(), wall_s=math.nan, cache_hit=None, worker=None, pid=None)
    return row
