"""Reproduction study: which unstated assumptions reproduce the paper's Tables 1-2 (:func:`reproduce`).

The hypothesis space (:mod:`heli_sym.analysis.reproduce_space`, default
``heli_sym/data/reproduce.toml``) declares each detail the paper leaves open with
its options.  A *hypothesis* picks one option of each; it is flown for CSMC,
ENDO-SMC and SMC over every seed of the space on the paper's maneuver.

Distance
    A cell of Tables 1-2 is one (controller, column): 3 controllers x (4 error + 4
    input columns) = 24 cells.  The reproduced value of a cell is the mean over
    the seeds of the RMS; the distance of a hypothesis is the mean over the 24
    cells of ``|log10(reproduced / printed)|`` (0: every cell exact; 0.301: every
    cell off by a factor 2), each at most :data:`DIVERGED_PENALTY` (a factor 1000).
    A cell whose flight diverged for any seed counts :data:`DIVERGED_PENALTY`, and so
    does a reproduced value of exactly 0 (a signal the flights never excite, e.g. with
    no disturbance): infinitely far in log terms, it is as far as a diverged cell, in
    the distance and in the conclusions alike.

Search
    Full factorial when the space has at most ``settings.max_factorial``
    hypotheses; otherwise coordinate descent from the default: for each
    assumption in file order, every option is tried with the others held, the
    best is kept (ties keep the current option); passes repeat until one changes
    nothing or ``settings.max_passes`` is reached.  Then every one-option change
    of the best set (its neighbourhood) is evaluated too, which the conclusions
    use.

Flights
    Each distinct flight (controller, gains that controller uses, initial state,
    disturbance, seed, duration) runs once, a few to a task on dask.distributed
    (:func:`heli_sym.analysis.reproduce_flights.fly_batch`) through the campaign machinery
    (:func:`heli_sym.campaign.runner.cluster_client`, ``batches``,
    :func:`heli_sym.campaign.dispatch.batch_results`; a flight lost even when flown alone ends the study with
    one line, the finished flights cached): a
    LocalCluster by default, started on the first batch that has flights to fly
    and kept for the whole study, of ``workers`` processes capped to that batch's
    flights and the usable cores (as :func:`heli_sym.campaign.arguments.cap_workers`
    does; a cap of 1 flies in this process instead); or the workers of an existing
    scheduler when ``scheduler`` is given (contact bounded by
    :func:`heli_sym.campaign.contact.open_client`).  ``workers=1`` flies in this
    process.  A study whose flights are all cached starts no cluster.  A flight
    stores its squared tracking errors and inputs summed in
    :data:`~heli_sym.analysis.reproduce_space.BIN_S` bins, so every evaluation
    window is computed from the same flight.  Results are cached as checksummed JSON under
    ``heli_sym.jit.cache_dir() / "reproduce"`` (:class:`heli_sym.analysis.reproduce_flights.Flights`) by the SHA-256 of the flight and
    of heli-sym's model, control and simulation sources, so a rerun is cheap and
    a code change re-flies.

Timing (measured on the project's 2-core machine, C backend, LocalCluster of 2 workers)
    ``heli-sym reproduce --quick`` (16 hypotheses, full factorial, 72 flights of 60 s):
    14 s with an empty flight cache and the compiled closed loops cached, 30 s
    with ``HELI_SYM_CACHE`` empty (three closed loops compiled), 4 s rerun (every
    flight cached, no cluster started).  The full study (the shipped space, 1728
    hypotheses, coordinate descent converged in 2 passes, 34 hypotheses
    evaluated, 195 flights): 57 s wall with an empty flight cache; best distance
    0.232 vs 0.368 for the default (0.63x); the quick factorial's best
    (``lambda3_only``, ``on_reference``, ``delta_scale`` 0.03: 0.261) is off the
    descent's path, which is a local search.  The same full study on the former
    per-batch process pool took 4.5 min (a fresh pool and its imports per batch,
    the machine shared).

Attribution and conclusions
    For each assumption the best set changes: the distance (overall and per
    column) with only that assumption reverted to its default, and with only it
    applied to the default; per column the assumptions ranked by their effect,
    the mean of the column distance gained when applied alone and lost when
    reverted (the two differ when assumptions interact).
    ``conclusions.unreproduced`` lists the cells no evaluated hypothesis brings
    within a factor 2 (with the closest); ``conclusions.contradictions`` the
    assumptions for which, with the others as in the best (or the default) set,
    some cells need one option and others another, each by more than a factor 2
    (a preference that only exists because the other options diverge is marked).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Mapping

import numpy as np

from heli_sym._validate import workers as check_workers
from heli_sym.analysis.reproduce_flights import Flights
from heli_sym.analysis.reproduce_space import Space, flight_plan, load_space, window_bin
from heli_sym.conventions import PAPER_CONTROLLERS, PAPER_TABLE1, PAPER_TABLE2
from heli_sym.errors import ConfigError
from heli_sym.wording import counted

__all__ = ["DIVERGED_PENALTY", "WITHIN", "COLUMNS", "reproduce", "cells_distance", "format_study"]

#: |log10 ratio| counted for a cell whose flight diverged.
DIVERGED_PENALTY = 3.0
#: Factor within which a cell counts as reproduced.
WITHIN = 2.0
#: The 8 columns of Tables 1-2 as (table, column, index of the signal in a flight record).
COLUMNS = (("table1", "x"), ("table1", "y"), ("table1", "z"), ("table1", "psi"),
           ("table2", "col"), ("table2", "lon"), ("table2", "lat"), ("table2", "ped"))


# --------------------------------------------------------------------------- distance
def _paper(paper: Mapping[str, Any] | None) -> dict[str, dict[str, dict[str, float]]]:
    p = paper if paper is not None else {"table1": PAPER_TABLE1, "table2": PAPER_TABLE2}
    try:
        return {t: {c: {col: float(p[t][c][col]) for tt, col in COLUMNS if tt == t} for c in PAPER_CONTROLLERS}
                for t in ("table1", "table2")}
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"paper tables: missing or non-numeric cell ({exc}); give table1/table2 per controller")


def cells_distance(cells: list[dict[str, Any]]) -> tuple[float, dict[str, float]]:
    """Distance of a set of cells: overall and per column (``"table1.x"`` ...).

    Parameters
    ----------
    cells : list of dict
        Cells ``{"table", "controller", "column", "printed", "reproduced", "ratio"}`` (ratio None: diverged).

    Returns
    -------
    distance : float
        Mean ``|log10 ratio|``, each at most :data:`DIVERGED_PENALTY` (a diverged cell's, and a zero
        reproduced value's).
    columns : dict
        The same mean per column.
    """
    def err(c: dict[str, Any]) -> float:
        return min(_err(c), DIVERGED_PENALTY)

    cols: dict[str, list[float]] = {}
    for c in cells:
        cols.setdefault(f"{c['table']}.{c['column']}", []).append(err(c))
    return float(np.mean([err(c) for c in cells])), {k: float(np.mean(v)) for k, v in cols.items()}


class _Study:
    """Evaluates hypotheses (memoised), in batches so one batch's flights run in parallel."""

    def __init__(self, space: Space, flights: Flights, paper: dict[str, Any]) -> None:
        self.space, self.flights, self.paper = space, flights, paper
        self.done: dict[tuple[tuple[str, str], ...], dict[str, Any]] = {}
        self.order: list[dict[str, Any]] = []
        self.batches = 0

    @staticmethod
    def _key(h: Mapping[str, str]) -> tuple[tuple[str, str], ...]:
        return tuple(sorted(h.items()))

    def evaluate(self, hyps: list[dict[str, str]], label: str) -> list[dict[str, Any]]:
        todo = [h for h in hyps if self._key(h) not in self.done]
        plans, specs = {}, {}
        for h in todo:
            plan = flight_plan(self.space, h)
            keys = {}
            for c in PAPER_CONTROLLERS:
                for s in self.space.seeds:
                    k, spec = self.flights.spec(plan, c, s)
                    keys[(c, s)] = k
                    specs[k] = spec
            plans[self._key(h)] = (h, plan, keys)
        if todo:
            self.batches += 1
            new = (f"{len(todo)} of {counted(len(hyps), 'hypothesis')}" if len(todo) < len(hyps)
                   else counted(len(todo), "hypothesis"))
            self.flights.run(specs, f"{label} ({new} to fly)")  # the others were flown already: not "15" for 16
        for hk, (h, plan, keys) in plans.items():
            cells = self._cells(plan, keys)
            d, cols = cells_distance(cells)
            rec = {"assumptions": dict(h), "distance": d, "columns": cols, "cells": cells}
            self.done[hk] = rec
            self.order.append(rec)
        return [self.done[self._key(h)] for h in hyps]

    def _cells(self, plan: Mapping[str, Any], keys: Mapping[tuple[str, int], str]) -> list[dict[str, Any]]:
        i0 = window_bin(plan["settle_s"])  # the rule the space's settle_s was validated by
        out = []
        for c in PAPER_CONTROLLERS:
            recs = [self.flights.record(keys[(c, s)]) for s in self.space.seeds]
            bad = next((r for r in recs if r["status"] != "ok"), None)
            rms = None if bad else np.mean([np.sqrt(np.sum(np.asarray(r["sums"])[i0:], axis=0)
                                                    / np.sum(r["counts"][i0:])) for r in recs], axis=0)
            for j, (table, col) in enumerate(COLUMNS):
                printed = self.paper[table][c][col]
                cell: dict[str, Any] = {"table": table, "controller": c, "column": col, "printed": printed,
                                        "reproduced": None if bad else float(rms[j]),
                                        "ratio": None if bad else float(rms[j]) / printed}
                if bad:
                    cell["diverged"] = bad["message"]
                out.append(cell)
        return out


# --------------------------------------------------------------------------- search
def _search(study: _Study) -> tuple[str, dict[str, Any]]:
    space = study.space
    if space.size() <= space.max_factorial:
        recs = study.evaluate(space.factorial(), "full factorial")
        return "full factorial", min(recs, key=lambda r: r["distance"])
    current = study.evaluate([space.default], "default")[0]
    for p in range(space.max_passes):
        changed = False
        for a in space.assumptions:
            if len(a.options) < 2:
                continue
            cands = [{**current["assumptions"], a.name: o} for o in a.options]
            recs = study.evaluate(cands, f"pass {p + 1}, {a.name}")
            best = min(recs, key=lambda r: r["distance"])
            if best["distance"] < current["distance"] - 1e-12:
                current, changed = best, True
        if not changed:
            break
    return f"coordinate descent from the default ({p + 1} passes)", current


def _steps(study: Any) -> tuple[dict[str, Any], str, dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Every hypothesis the study evaluates, in order: the default, the search, the neighbourhoods, the attribution.

    ``study`` has ``space`` and ``evaluate(hypotheses, label)`` (:class:`_Study`); what it flies is
    bounded by :meth:`heli_sym.analysis.reproduce_space.Space.max_hypotheses`.
    """
    default = study.evaluate([study.space.default], "default")[0]
    how, best = _search(study)
    hoods = {"best": _neighbourhood(study, best["assumptions"])}
    if best["assumptions"] != default["assumptions"]:
        hoods["default"] = _neighbourhood(study, default["assumptions"])
    return default, how, best, hoods, _attribution(study, default, best)


def _neighbourhood(study: _Study, best: Mapping[str, str]) -> dict[str, dict[str, dict[str, Any]]]:
    hyps = {a.name: {o: {**best, a.name: o} for o in a.options} for a in study.space.assumptions}
    recs = study.evaluate([h for opts in hyps.values() for h in opts.values()], "neighbourhood of the best")
    it = iter(recs)
    return {a: {o: next(it) for o in opts} for a, opts in hyps.items()}


def _attribution(study: _Study, default: dict[str, Any], best: dict[str, Any]) -> dict[str, Any]:
    d0, b = default["assumptions"], best["assumptions"]
    changed = [a.name for a in study.space.assumptions if b[a.name] != d0[a.name]]
    hyps = [h for a in changed for h in ({**b, a: d0[a]}, {**d0, a: b[a]})]
    recs = study.evaluate(hyps, "attribution")
    out: dict[str, Any] = {}
    for i, a in enumerate(changed):
        rev, app = recs[2 * i], recs[2 * i + 1]
        out[a] = {"option": b[a], "default_option": d0[a],
                  "reverted": {"distance": rev["distance"], "columns": rev["columns"]},
                  "applied_alone": {"distance": app["distance"], "columns": app["columns"]}}
    ranked = {}
    for col in default["columns"]:
        causes = [{"assumption": a, "option": b[a],
                   "gain_applied_alone": default["columns"][col] - out[a]["applied_alone"]["columns"][col],
                   "loss_when_reverted": out[a]["reverted"]["columns"][col] - best["columns"][col]} for a in changed]
        for c in causes:
            c["effect"] = 0.5 * (c["gain_applied_alone"] + c["loss_when_reverted"])
        ranked[col] = sorted(causes, key=lambda c: -c["effect"])
    return {"assumptions": out, "ranked_causes": ranked}


def _cell_name(c: Mapping[str, Any]) -> str:
    return f"{c['table']} {c['controller']} {c['column']}"


def _err(c: Mapping[str, Any]) -> float:
    """``|log10 ratio|`` of a cell; :data:`DIVERGED_PENALTY` for a diverged one and for a reproduced 0 (no logarithm)."""
    return DIVERGED_PENALTY if c["ratio"] is None or c["ratio"] <= 0 else abs(math.log10(c["ratio"]))


def _conclusions(study: _Study, hoods: dict[str, dict[str, dict[str, dict[str, Any]]]]) -> dict[str, Any]:
    tol = math.log10(WITHIN)
    unrep = []
    n_cells = len(study.order[0]["cells"])
    for i in range(n_cells):
        closest = min(study.order, key=lambda r: _err(r["cells"][i]))
        c = closest["cells"][i]
        if _err(c) > tol:
            ratio = "diverged" if c["ratio"] is None else f"ratio {c['ratio']:.3g}"
            rep = "diverged" if c["reproduced"] is None else f"{c['reproduced']:.4g}"
            unrep.append({"cell": _cell_name(c), "printed": c["printed"], "closest": {
                "assumptions": closest["assumptions"], "reproduced": c["reproduced"], "ratio": c["ratio"]},
                "message": (f"{_cell_name(c)}: no hypothesis within {WITHIN:g}x of the printed {c['printed']:g}; "
                            f"closest {rep} ({ratio}) under {closest['assumptions']}")})
    contra = []
    for context, h in hoods.items():
        for a, opts in h.items():
            if len(opts) < 2:
                continue
            groups: dict[str, list[dict[str, Any]]] = {}
            for i in range(n_cells):
                errs = {o: _err(r["cells"][i]) for o, r in opts.items()}
                pref = min(errs, key=lambda o: errs[o])
                if all(errs[pref] + tol <= e for o, e in errs.items() if o != pref):
                    c = opts[pref]["cells"][i]
                    others_diverge = all(r["cells"][i]["ratio"] is None for o, r in opts.items() if o != pref)
                    groups.setdefault(pref, []).append(
                        {"cell": _cell_name(c), "ratios": {o: r["cells"][i]["ratio"] for o, r in opts.items()},
                         "others_diverge": others_diverge})
            if len(groups) >= 2:
                parts = "; ".join(f"{o} for " + ", ".join(g["cell"] + (" (else diverges)" if g["others_diverge"] else "")
                                                          for g in cells) for o, cells in groups.items())
                contra.append({"assumption": a, "context": context, "options": groups,
                               "message": (f"{a}, other assumptions as in the {context} set: cells need contradictory "
                                           f"options (each by more than {WITHIN:g}x): {parts}")})
    return {"unreproduced": unrep, "contradictions": contra}


# --------------------------------------------------------------------------- entry point
def reproduce(space: Any = None, quick: bool = False, workers: int = 2, scheduler: str | None = None,
              backend: str = "auto", paper: Mapping[str, Any] | None = None, cache: bool = True,
              progress: bool | None = None) -> dict[str, Any]:
    """Search the hypothesis space for the assumptions that reproduce Tables 1-2.

    Parameters
    ----------
    space : str, path or Space, optional
        A space TOML file or a loaded :class:`~heli_sym.analysis.reproduce_space.Space`;
        default the shipped ``heli_sym/data/reproduce.toml``.
    quick : bool, default False
        The ``--quick`` study (the space's quick options and settings).
    workers : int, default 2
        Local worker processes (1: fly in this process).
    scheduler : str, optional
        Address of an existing dask.distributed scheduler to fly on instead.
    backend : {"auto", "c", "casadi"}
        Simulation backend.
    paper : mapping, optional
        ``{"table1": {controller: {column: value}}, "table2": ...}`` to reproduce instead of the
        paper's printed tables (the synthetic test uses heli-sym's own).
    cache : bool, default True
        Read and write the flight cache.
    progress : bool, optional
        Progress on stderr; default: a bar on a terminal, else the count of flights every few
        seconds (:class:`heli_sym.progress.Ticker`); False: nothing.

    Returns
    -------
    dict
        ``{"space", "search", "seeds", "duration", "assumptions" (justifications), "hypotheses":
        [{"assumptions", "distance"}], "default": {"assumptions", "distance", "columns", "cells"},
        "best": {... , "attribution"}, "conclusions", "flights", "timing"}``.

    Raises
    ------
    ConfigError
        Bad space file, paper tables, worker count or scheduler.
    """
    t0 = time.perf_counter()
    workers = check_workers(workers)
    sp = space if isinstance(space, Space) else load_space(space, quick=quick)
    if isinstance(space, Space) and quick:
        sp = space.quick()
    pap = _paper(paper)
    show = sys.stderr.isatty() if progress is None else bool(progress)
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ConfigError(f"scheduler: expected an address such as 'tcp://host:8786', got {scheduler!r}")
    flights = Flights(sp, backend, workers, scheduler, show, cache)
    flights.tick = progress is None and not show
    study = _Study(sp, flights, pap)
    try:
        default, how, best, hoods, attribution = _steps(study)
    finally:
        flights.close()
    concl = _conclusions(study, hoods)
    return {
        "space": sp.source, "quick": bool(quick), "search": how, "seeds": list(sp.seeds),
        "duration": sp.scenario.duration, "scenario": sp.scenario.name,
        "assumptions": {a.name: {"justification": a.justification, "options": list(a.options),
                                 "default": a.default} for a in sp.assumptions},
        "hypotheses": [{"assumptions": r["assumptions"], "distance": r["distance"]} for r in study.order],
        "default": default, "best": {**best, "attribution": attribution}, "conclusions": concl,
        # how this run got its flights (it differs between a cold and a warm cache), and its wall clock apart
        "flights": {"flown": flights.flown, "cached": flights.cached, "executor": flights.used(),
                    "backend": flights.backend},
        "timing": {"total_s": time.perf_counter() - t0, "cluster_startup_s": flights.startup_s},
    }


def format_study(result: Mapping[str, Any]) -> str:
    """Text summary of :func:`reproduce`'s result.

    Parameters
    ----------
    result : mapping
        What :func:`reproduce` returned.

    Returns
    -------
    str
    """
    d, b = result["default"], result["best"]
    lines = [f"reproduction study: {counted(len(result['hypotheses']), 'hypothesis')} ({result['search']}), "
             f"seeds {result['seeds']}, {result['duration']:g} s {result['scenario']}",
             f"default  distance {d['distance']:.3f}  {d['assumptions']}",
             f"best     distance {b['distance']:.3f}  {b['assumptions']}", "",
             f"{'cell':<24}{'printed':>10}{'default':>10}{'best':>10}{'ratio d':>9}{'ratio b':>9}"]
    for cd, cb in zip(d["cells"], b["cells"]):
        def f(v: Any, w: int, p: str = ".4g") -> str:
            return ("diverged" if v is None else format(v, p)).rjust(w)

        lines.append(f"{_cell_name(cd):<24}{f(cd['printed'], 10)}{f(cd['reproduced'], 10)}{f(cb['reproduced'], 10)}"
                     f"{f(cd['ratio'], 9, '.3g')}{f(cb['ratio'], 9, '.3g')}")
    att = b["attribution"]
    if att["assumptions"]:
        lines += ["", "attribution (distance with only this reverted / only this applied to the default):"]
        for a, e in att["assumptions"].items():
            lines.append(f"  {a} = {e['option']} (default {e['default_option']}): reverted "
                         f"{e['reverted']['distance']:.3f}, applied alone {e['applied_alone']['distance']:.3f}")
        lines.append("main cause per column (column distance gained applied alone / lost reverted):")
        for col, causes in att["ranked_causes"].items():
            top = causes[0]
            lines.append(f"  {col:<12} {top['assumption']} = {top['option']} ({top['gain_applied_alone']:+.3f} / "
                         f"{top['loss_when_reverted']:+.3f})")
    c = result["conclusions"]
    lines += ["", f"cells no hypothesis reproduces within {WITHIN:g}x: {len(c['unreproduced'])}"]
    lines += [f"  {u['message']}" for u in c["unreproduced"]]
    lines += [f"contradictory assumptions: {len(c['contradictions'])}"] + [f"  {x['message']}" for x in c["contradictions"]]
    fl = result["flights"]
    lines += ["", f"flights: {fl['flown']} flown, {fl['cached']} from the cache ({fl['executor']}, "
              f"backend {fl['backend']}); {result['timing']['total_s']:.1f} s"]
    return "\n".join(lines) + "\n"
