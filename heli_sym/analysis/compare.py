"""Controller comparison on one plant and one disturbance realisation (Tables 1-2).

:func:`compare` flies every selected controller on the same scenario, gains,
disturbance configuration and seed (hence the same ``Delta`` and gust), and
sets the reproduction beside the paper's section 5.2 tables
(:data:`PAPER_TABLE1`, :data:`PAPER_TABLE2`, transcribed from the paper).
:func:`format_tables` renders the result as text.

Findings
--------
Every entry of ``result["findings"]`` exists because a number says so:

* ``ordering`` -- in a table column the controllers rank differently from
  the paper's ranking (the paper has CSMC < ENDO-SMC < traditional SMC in
  every column of both tables);
* ``magnitude`` -- a reproduced value divided by the paper's lies outside
  ``MAGNITUDE_BAND`` = [0.5, 2];
* ``chattering`` -- CSMC's chattering index of an input is not lower than
  a switching comparator's (SMC, ENDO-SMC), unless both are below the floor
  ``CHATTER_FLOOR`` (then neither chatters measurably).

Table findings are only made when the scenario flies the paper's maneuver
reference (the tables are section 5.2's).  Each finding carries
``likely_causes``: the candidate explanations whose evidence is present in
this run (an initial tracking error and the share of the squared error it
accounts for, reference derivative steps and the share of the error after
them, the ENDO-SMC reconstruction, heli-sym's disturbance and gain choices,
a shortened run, the RMS convention); a table finding also carries
``error_windows``: the one partition of the run those shares come from (the
initial transient, the seconds after the reference's steps outside it, the
rest) with each named controller's shares, which add up to 1.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from heli_sym.control.registry import CONTROLLERS
from heli_sym.errors import ConfigError, SimulationError
from heli_sym.sim.metrics import AXES, INPUTS, chattering_index
from heli_sym.params import GainSet, load_gains, paper_printed
from heli_sym.sim.reference import smoothness
from heli_sym.sim.scenario import Scenario, load_scenario
from heli_sym.conventions import (CHATTER_FLOOR, DURATIONS, H, MPC_CONTROLLERS, PAPER_CONTROLLERS, PAPER_TABLE1,
                                  PAPER_TABLE2, PAPER_TABLE_SCENARIO, PAPER_TITLES, SWITCHING_CONTROLLERS, UNITS)
from heli_sym.sim.loop import simulate
from heli_sym.sim.result import SimulationResult

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "PAPER_ORDER", "PAPER_TITLES", "MAGNITUDE_BAND", "CHATTER_FLOOR",
           "compare", "format_tables", "default_controllers"]

#: Row order of the paper's tables and the scenario they belong to (from :mod:`heli_sym.conventions`).
PAPER_ORDER = PAPER_CONTROLLERS
PAPER_TABLE_REFERENCE = PAPER_TABLE_SCENARIO
PAPER_DURATIONS = DURATIONS
#: Accepted band of reproduction / paper before a magnitude finding is made.
MAGNITUDE_BAND = (0.5, 2.0)
#: Window (s) used to attribute squared error to a transient (start, reference steps).
TRANSIENT_WINDOW = 5.0
STEP_WINDOW = 3.0

_T1_COLS = ("x", "y", "z", "psi")
_T2_COLS = INPUTS
_UNITS = UNITS
_SWITCHING = SWITCHING_CONTROLLERS
#: Output axes an input mainly serves (collective: heave; pedal: yaw and the collective's torque;
#: cyclic: x and y, mixed by the heading).
_INPUT_AXES = {"col": ["z"], "lon": ["x", "y", "psi"], "lat": ["x", "y", "psi"], "ped": ["psi", "z"]}


def default_controllers() -> list[str]:
    """All registered controllers: the paper's three first, then any others (e.g. MPC) in registry order."""
    names = [c for c in PAPER_ORDER if c in CONTROLLERS] + [c for c in CONTROLLERS if c not in PAPER_ORDER]
    return names + list(MPC_CONTROLLERS)


def _title(name: str) -> str:
    if name in CONTROLLERS:
        return CONTROLLERS[name].title
    return {"mpc": "NMPC baseline", "mpc-of": "NMPC, offset-free"}.get(name, name)


def _diverged(m: dict[str, Any]) -> bool:
    return "diverged" in m


def compare(scenario: str | Scenario = "maneuver", controllers: list[str] | tuple[str, ...] | None = None,
            gains: Any = None, disturbance: str | dict | None = None, seed: int = 0,
            duration: float | None = None, backend: str = "auto", return_results: bool = False,
            progress: bool | None = None) -> dict[str, Any] | tuple[dict[str, Any], dict[str, SimulationResult]]:
    """Fly several controllers on the same plant and disturbance and compare with Tables 1-2.

    Parameters
    ----------
    scenario : str or Scenario, default "maneuver"
        Built-in name, path to a scenario TOML, or a Scenario.
    controllers : sequence of str or str, optional
        Controller names, or one string of comma-separated names (``"csmc,smc"``); default
        :func:`default_controllers` (csmc, endo-smc, smc, then others).
    gains : GainSet, str or path, optional
        One gain set for every controller (each uses its own section); default ``"default"``.
    disturbance : {"paper", "none"}, dict or None
        As in :func:`heli_sym.sim.loop.simulate`; None uses the scenario's.
    seed : int, default 0
        Seed of the single disturbance realisation shared by all controllers.
    duration : float, optional
        Override the scenario's duration (s).
    backend : {"auto", "c", "casadi"}
        Simulation backend.
    return_results : bool, default False
        Also return the :class:`~heli_sym.sim.result.SimulationResult` of every run that finished.
    progress : bool, optional
        Progress bars of the runs (default: only on a terminal).

    Returns
    -------
    dict or (dict, dict)
        ``{"scenario", "seed", "duration" (flown), "duration_requested", "gains", "disturbance", "controllers",
        "table1", "table2", "chattering", "ratios", "findings", "paper_tables_apply"}``; with ``return_results`` also
        ``{name: SimulationResult}``.  A diverged run appears as ``{"diverged": message}``.

    Raises
    ------
    ConfigError
        Unknown or repeated controller name, empty selection, bad scenario or disturbance.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(duration)
    if isinstance(controllers, str):  # "csmc" is one name, not the letters c, s, m, c
        controllers = controllers.split(",")
    names = default_controllers() if controllers is None else [str(c).strip().lower() for c in controllers]
    if not names:
        raise ConfigError("compare: no controllers selected")
    if any(not n.strip() for n in names):
        raise ConfigError(f"compare: empty controller name in {','.join(names)!r}; name them, e.g. csmc,smc, or all")
    if len(set(names)) != len(names):
        raise ConfigError(f"compare: controller list has repeats: {', '.join(names)}")
    known = default_controllers()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ConfigError(f"unknown controller {unknown[0]!r}; choose one of {', '.join(known)}")
    gs: GainSet = load_gains(gains)
    metrics: dict[str, dict[str, Any]] = {}
    results: dict[str, SimulationResult] = {}
    for n in names:
        try:
            res = simulate(sc, n, gains=gs, disturbance=disturbance, seed=seed, backend=backend, progress=progress)
        except SimulationError as exc:
            metrics[n] = {"diverged": str(exc)}
            continue
        results[n] = res
        metrics[n] = res.metrics
    result = _assemble(sc, gs, seed, disturbance, metrics, results)
    return (result, results) if return_results else result


# --------------------------------------------------------------------------
# assembling the result
# --------------------------------------------------------------------------
def _assemble(sc: Scenario, gs: GainSet, seed: int, disturbance: Any, metrics: dict[str, dict[str, Any]],
              results: dict[str, SimulationResult]) -> dict[str, Any]:
    applies = sc.reference.name == PAPER_TABLE_REFERENCE
    ok = [n for n in metrics if not _diverged(metrics[n])]
    dist = metrics[ok[0]]["disturbance"] if ok else {"requested": disturbance if disturbance is not None
                                                     else sc.disturbance, "seed": int(seed)}
    out: dict[str, Any] = {
        "scenario": sc.name, "seed": int(seed), "duration": sc.flown_duration, "duration_requested": sc.duration,
        "gains": gs.name,
        "disturbance": dist, "paper_tables_apply": applies,
        "paper_tables_scenario": PAPER_TABLE_REFERENCE,
        "controllers": metrics,
        "table1": _table(metrics, "rms_error", _T1_COLS, PAPER_TABLE1),
        "table2": _table(metrics, "rms_input", _T2_COLS, PAPER_TABLE2),
        "chattering": {n: ({**metrics[n]["chattering"],
                            "total": float(np.sqrt(sum(v * v for v in metrics[n]["chattering"].values())))}
                           if n in ok else {"diverged": metrics[n]["diverged"]}) for n in metrics},
        "ratios": _ratios(metrics),
    }
    out["findings"] = _findings(out, sc, gs, results)
    return out


def _table(metrics: dict[str, dict[str, Any]], key: str, cols: tuple[str, ...],
           paper: dict[str, dict[str, float]]) -> list[dict[str, Any]]:
    rows = []
    for n, m in metrics.items():
        p = paper.get(n)
        row: dict[str, Any] = {"controller": n, "title": PAPER_TITLES.get(n, _title(n)),
                               "paper": dict(p) if p else None}
        if _diverged(m):
            row.update(reproduction=None, ratio_to_paper=None, diverged=m["diverged"])
        else:
            rep = {c: float(m[key][c]) for c in cols}
            row["reproduction"] = rep
            row["ratio_to_paper"] = {c: (rep[c] / p[c] if p and p[c] else None) for c in cols} if p else None
        rows.append(row)
    return rows


def _ratios(metrics: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Each controller's RMS values divided by CSMC's (reproduction and paper)."""
    base = metrics.get("csmc")
    if base is None or _diverged(base):
        return {}
    out: dict[str, Any] = {}
    for n, m in metrics.items():
        if _diverged(m):
            out[n] = {"diverged": m["diverged"]}
            continue
        entry: dict[str, Any] = {}
        for key, cols, paper in (("rms_error", _T1_COLS, PAPER_TABLE1), ("rms_input", _T2_COLS, PAPER_TABLE2)):
            entry[key] = {c: _div(m[key][c], base[key][c]) for c in cols}
            entry[f"paper_{key}"] = ({c: paper[n][c] / paper["csmc"][c] for c in cols}
                                     if n in paper and "csmc" in paper else None)
        entry["chattering"] = {c: _div(m["chattering"][c], base["chattering"][c]) for c in INPUTS}
        out[n] = entry
    return out


def _div(a: float, b: float) -> float | None:
    return float(a) / float(b) if b else None


# --------------------------------------------------------------------------
# findings
# --------------------------------------------------------------------------
def _findings(out: dict[str, Any], sc: Scenario, gs: GainSet,
              results: dict[str, SimulationResult]) -> list[dict[str, Any]]:
    found: list[dict[str, Any]] = []
    metrics = out["controllers"]
    ok = [n for n in PAPER_ORDER if n in metrics and not _diverged(metrics[n])]
    ev = _Evidence(sc, gs, results)
    if out["paper_tables_apply"]:
        for table, key, cols, paper in (("table1", "rms_error", _T1_COLS, PAPER_TABLE1),
                                        ("table2", "rms_input", _T2_COLS, PAPER_TABLE2)):
            have = [n for n in ok if n in paper]
            for c in cols:
                rep = {n: float(metrics[n][key][c]) for n in have}
                pap = {n: float(paper[n][c]) for n in have}
                rep_order = sorted(have, key=lambda n: rep[n])
                pap_order = sorted(have, key=lambda n: pap[n])
                if len(have) >= 2 and rep_order != pap_order:
                    moved = [n for n, m in zip(rep_order, pap_order) if n != m]
                    found.append({
                        "kind": "ordering", "table": table, "column": c, "controllers": moved,
                        "reproduction": rep, "paper": pap,
                        "message": (f"{table} {c}: reproduction ranks {' < '.join(rep_order)}, "
                                    f"the paper {' < '.join(pap_order)}"),
                        "likely_causes": ev.causes(table, c, moved),
                        "error_windows": ev.windows(table, c, moved),
                    })
                for n in have:
                    r = rep[n] / pap[n] if pap[n] else float("inf")
                    if not MAGNITUDE_BAND[0] <= r <= MAGNITUDE_BAND[1]:
                        found.append({
                            "kind": "magnitude", "table": table, "column": c, "controllers": [n],
                            "reproduction": rep[n], "paper": pap[n], "ratio": r,
                            "message": (f"{table} {c}, {n}: {rep[n]:.4g} {_UNITS[c]} vs the paper's "
                                        f"{pap[n]:.4g} (ratio {r:.3g}, outside "
                                        f"[{MAGNITUDE_BAND[0]:g}, {MAGNITUDE_BAND[1]:g}])"),
                            "likely_causes": ev.causes(table, c, [n]),
                            "error_windows": ev.windows(table, c, [n]),
                        })
    if "csmc" in ok:
        for other in _SWITCHING:
            if other not in ok:
                continue
            for c in INPUTS:
                a, b = float(metrics["csmc"]["chattering"][c]), float(metrics[other]["chattering"][c])
                if a >= b and max(a, b) >= CHATTER_FLOOR:
                    found.append({
                        "kind": "chattering", "table": "chattering", "column": c, "controllers": ["csmc", other],
                        "reproduction": {"csmc": a, other: b}, "paper": "CSMC chatter-free, " + other + " chatters",
                        "message": (f"chattering index of {c}: CSMC {a:.3g} rad is not lower than "
                                    f"{other}'s {b:.3g} rad"),
                        "likely_causes": ev.chattering_causes(c, other),
                    })
    found += _reaching_findings(out, gs, results)
    return found


def _reaching_findings(out: dict[str, Any], gs: GainSet, results: dict[str, SimulationResult]) -> list[dict[str, Any]]:
    """The SMC reaching condition, computed from the disturbance the SMC run actually met.

    On the traditional surface, ``sigma_dot = law + d_2 + Lambda_2 d_1`` per axis and
    ``sigma_psi_dot = law + d_3``, so the bound is ``sup|d_2 + Lambda_2 d_1|`` and ``sup|d_3|``
    over the run (true channels, as logged).
    """
    from heli_sym.verify.gains import smc_checks

    r = results.get("smc")
    if r is None or not np.any(r.d_true):
        return []
    lam2 = np.asarray(gs.surface.Lambda2, float)
    bound = [*np.max(np.abs(r.d_true[:, 3:6] + lam2 * r.d_true[:, 0:3]), axis=0), float(np.max(np.abs(r.d_true[:, 6])))]
    check = smc_checks(gs.smc, disturbance_bound=bound)[-1]
    out.setdefault("checks", []).append(check.to_dict())
    if check.status == "pass":
        return []
    return [{"kind": "reaching", "table": "conditions", "column": "smc", "controllers": ["smc"],
             "reproduction": check.data, "paper": "switching gains dominate the matched disturbance",
             "message": f"SMC reaching condition on the flown disturbance: {check.detail}",
             "likely_causes": ["the disturbance realisation is heli-sym's choice (the paper gives no magnitudes)"]}]


class _Evidence:
    """Computes which candidate causes of a disagreement are present in this run."""

    def __init__(self, sc: Scenario, gs: GainSet, results: dict[str, SimulationResult]) -> None:
        self.sc, self.gs, self.results = sc, gs, results
        P0, psi0 = sc.reference.evaluate(0.0)
        x0 = np.asarray(sc.x0, float)
        self.e0 = {**{a: float(x0[i] - P0[0][i]) for i, a in enumerate(AXES)}, "psi": float(x0[8] - psi0[0])}
        self.steps = [s for s in smoothness(sc.reference, 3) if s["t"] < sc.duration]

    # shares of squared signal in time windows ----------------------------------------------------
    def _signal(self, n: str, col: str) -> np.ndarray:
        r = self.results[n]
        if col in AXES:
            i = AXES.index(col)
            return r.x[:, i] - r.P_r[:, i]
        if col == "psi":
            return r.x[:, 8] - r.psi_r
        return r.u[:, INPUTS.index(col)]

    def _share(self, n: str, col: str, windows: list[tuple[float, float]],
               outside: list[tuple[float, float]] | None = None) -> float | None:
        """Share of ``n``'s squared ``col`` in ``windows`` but not in ``outside``."""
        if n not in self.results:
            return None
        t, s2 = self.results[n].t, self._signal(n, col) ** 2
        total = float(np.sum(s2))
        if total == 0.0:
            return None
        mask, out = np.zeros(t.shape, bool), np.zeros(t.shape, bool)
        for a, b in windows:
            mask |= (t >= a) & (t < b)
        for a, b in outside or []:
            out |= (t >= a) & (t < b)
        return float(np.sum(s2[mask & ~out]) / total)

    def windows(self, table: str, col: str, names: list[str]) -> dict[str, Any]:
        """Where ``names``' squared ``col`` lies: one partition of the run, the one every finding quotes.

        ``start`` is the first :data:`TRANSIENT_WINDOW` s when the column's axis starts off its
        reference (else None); ``steps`` the :data:`STEP_WINDOW` s after each derivative step of
        the reference on the column's axes, outside ``start``; ``rest`` the remainder.  The shares
        of each controller (``shares[n]``: ``start``, ``steps``, ``rest``) add up to 1.
        """
        axes = [col] if table == "table1" else _INPUT_AXES[col]
        init = [a for a in axes if abs(self.e0[a]) > 0.1]
        start = [(0.0, min(TRANSIENT_WINDOW, self.sc.duration))] if init else []
        steps = [s for s in self.steps if s["axis"] in axes]
        step_w = [(s["t"], s["t"] + STEP_WINDOW) for s in steps]
        shares: dict[str, dict[str, float]] = {}
        for n in names:
            a, b = self._share(n, col, start), self._share(n, col, step_w, start)
            if a is not None and b is not None:
                shares[n] = {"start": a, "steps": b, "rest": max(0.0, 1.0 - a - b)}
        return {"initial": init[0] if init else None, "start": start[0] if start else None,
                "steps": [{"axis": s["axis"], "t": float(s["t"]), "order": s["first_discontinuous_order"]}
                          for s in steps], "shares": shares}

    def _shares_text(self, shares: dict[str, dict[str, float]], key: str) -> str:
        return ", ".join(f"{n} {v[key]:.0%}" for n, v in shares.items())

    # candidate causes ---------------------------------------------------------------------------
    def causes(self, table: str, col: str, names: list[str]) -> list[str]:
        out: list[str] = []
        w = self.windows(table, col, names)
        if w["initial"]:
            a = w["initial"]
            x0 = np.asarray(self.sc.x0, float)
            P0, psi0 = self.sc.reference.evaluate(0.0)
            at0 = x0[8] if a == "psi" else x0[AXES.index(a)]
            ref0 = psi0[0] if a == "psi" else P0[0][AXES.index(a)]
            out.append(f"initial {abs(self.e0[a]):.3g} {_UNITS[a]} {a} error: the run starts at {a} = {at0:g} "
                       f"while {a}_r(0) = {ref0:g} (scenario {self.sc.name}); the first {w['start'][1]:g} s "
                       f"hold {self._shares_text(w['shares'], 'start')} of the squared {col}")
        if w["steps"]:
            when = ", ".join(f"{s['axis']}:{s['t']:g} s (order {s['order']})" for s in w["steps"])
            beyond = f" (outside the first {w['start'][1]:g} s)" if w["start"] else ""
            out.append(f"reference derivative steps (impulses ignored, conventions) at {when}; the "
                       f"{STEP_WINDOW:g} s after them{beyond} hold {self._shares_text(w['shares'], 'steps')} of the "
                       f"squared {col}")
        if "endo-smc" in names:
            e = self.gs.endo
            out.append(f"ENDO-SMC is heli-sym's reconstruction of [28] (observer structure and poles "
                       f"{e.pole_d1:g}/{e.pole_d2:g}/{e.pole_d3:g} rad/s not printed; K_P sign(sigma) reaches "
                       "the surface at a constant rate)")
        out.append(f"unstated disturbance details: Delta scale, gust model and seed are heli-sym choices"
                   f"{self._disturbance_text()}")
        printed = paper_printed()
        if dataclasses.asdict(self.gs.surface) != dataclasses.asdict(printed.surface):
            from heli_sym.verify.surface import surface_checks

            failing = [c.id for c in surface_checks(printed.surface) if c.status == "fail"]
            s_, p_ = self.gs.surface, printed.surface
            why = f"the printed set fails {', '.join(failing)}" if failing else "the printed set passes its checks"
            out.append(f"surface gains differ from the printed ones (gain set {self.gs.name!r}: "
                       f"Lambda1..3 = {list(s_.Lambda1)}, {list(s_.Lambda2)}, {list(s_.Lambda3)} vs printed "
                       f"{list(p_.Lambda1)}, {list(p_.Lambda2)}, {list(p_.Lambda3)}; {why})")
        paper_T = PAPER_DURATIONS.get(PAPER_TABLE_REFERENCE)
        if paper_T is not None and abs(self.sc.duration - paper_T) > 1e-9:
            out.append(f"run length {self.sc.duration:g} s differs from the paper's {paper_T:g} s")
        out.append(f"conventions: RMS over every {H * 1e3:g} ms sample of the whole run, transients included")
        return out

    def _disturbance_text(self) -> str:
        if not self.results:
            return ""
        d = self.results[next(iter(self.results))].metrics.get("disturbance", {})
        cfg = d.get("config", {})
        if cfg.get("kind") == "none":
            return " (this run: no disturbance)"
        g = cfg.get("gust", {})
        parts = [f"delta_scale {cfg['delta_scale']:g}" if "delta_scale" in cfg else "",
                 f"Dryden W20 {g['w20_knots']:g} kn, V0 {g['mean_wind_mps']:g} m/s" if g else "",
                 f"seed {d['seed']}" if "seed" in d else ""]
        text = ", ".join(p for p in parts if p)
        return f" (this run: {text})" if text else ""

    def chattering_causes(self, col: str, other: str) -> list[str]:
        out = []
        r = self.results.get("csmc")
        if r is not None and np.any(r.d_hat):
            hf = [chattering_index(r.d_hat[:, i], H) for i in range(r.d_hat.shape[1])]
            names = ["d1_x", "d1_y", "d1_z", "d2_x", "d2_y", "d2_z", "d3"]
            top = max(range(len(hf)), key=lambda i: hf[i])
            if hf[top] > 0:
                out.append(f"CSMC's FTDO estimates, which enter the laws (32), (35) directly, carry high-frequency "
                           f"content themselves (largest: {names[top]}, {hf[top]:.3g} RMS above 25 Hz): the sign "
                           "terms of eq. (17), (21), (25) under explicit Euler at h = 1 ms")
        out.append("chattering index is heli-sym's definition (RMS of the input above 25 Hz)")
        if other == "endo-smc":
            out.append("ENDO-SMC is heli-sym's reconstruction of [28]")
        return out


# --------------------------------------------------------------------------
# text rendering
# --------------------------------------------------------------------------
def _fmt(v: Any, width: int = 8) -> str:
    if v is None:
        return "-".rjust(width)
    return f"{v:.4f}".rjust(width) if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}".rjust(width)


def _render_table(title: str, rows: list[dict[str, Any]], cols: tuple[str, ...]) -> list[str]:
    lines = [title, f"{'method':<32}" + "".join(f"{c + ' [' + _UNITS[c] + ']':>19}" for c in cols),
             f"{'':<32}" + "".join(f"{'repro':>10}{'paper':>9}" for _ in cols)]
    for r in rows:
        name = f"{r['title']} ({r['controller']})"[:31]
        if r.get("diverged"):
            lines.append(f"{name:<32}diverged: {r['diverged']}")
            continue
        p = r["paper"] or {}
        lines.append(f"{name:<32}" + "".join(f"{_fmt(r['reproduction'][c], 10)}{_fmt(p.get(c), 9)}" for c in cols))
    return lines


def format_tables(result: dict[str, Any]) -> str:
    """Text of Table 1 and Table 2 (reproduction beside the paper), chattering, ratios and findings.

    Parameters
    ----------
    result : dict
        What :func:`compare` returned.

    Returns
    -------
    str
    """
    note = "" if result["paper_tables_apply"] else (
        f"  (paper values are the {result['paper_tables_scenario']} tables; shown for reference only)")
    lines = [f"scenario {result['scenario']}, {result['duration']:g} s, seed {result['seed']}, "
             f"gains {result['gains']!r}{note}", ""]
    lines += _render_table("Table 1: RMS of tracking errors", result["table1"], _T1_COLS) + [""]
    lines += _render_table("Table 2: RMS of control inputs", result["table2"], _T2_COLS) + [""]
    lines.append("Chattering index (RMS of the input above 25 Hz, rad)")
    lines.append(f"{'method':<32}" + "".join(f"{c:>10}" for c in (*INPUTS, "total")))
    for n, ch in result["chattering"].items():
        if "diverged" in ch:
            lines.append(f"{n:<32}diverged")
        else:
            lines.append(f"{n:<32}" + "".join(_fmt(ch[c], 10) for c in (*INPUTS, "total")))
    lines.append("")
    if result["ratios"]:
        lines.append("Ratios to CSMC (reproduction / paper)")
        cols = (*_T1_COLS, *_T2_COLS)
        lines.append(f"{'method':<32}" + "".join(f"{c:>15}" for c in cols))
        for n, r in result["ratios"].items():
            if "diverged" in r:
                lines.append(f"{n:<32}diverged")
                continue
            cells = []
            for c in cols:
                key = "rms_error" if c in _T1_COLS else "rms_input"
                rep, pap = r[key][c], (r[f"paper_{key}"] or {}).get(c)
                cells.append((f"{rep:.2f}" if rep is not None else "-") + "/" + (f"{pap:.2f}" if pap else "-"))
            lines.append(f"{n:<32}" + "".join(f"{c:>15}" for c in cells))
        lines.append("")
    lines.append(f"Findings ({len(result['findings'])})")
    for i, f in enumerate(result["findings"], 1):
        lines.append(f"{i:3d}. [{f['kind']}] {f['message']}")
        for c in f["likely_causes"]:
            lines.append(f"       - {c}")
    return "\n".join(lines) + "\n"
