"""Section 4 of the report: disturbance-free tracking, the paper's two missions with every controller, Figures 3-12."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from heli_sym.report.constants import TRACKING_TOL, TRACKING_WINDOW
from heli_sym.report.context import FIG_DIR, Context, error_message
from heli_sym.report.figures import figure_html
from heli_sym.report.markup import esc, num, status_badge, table, verdict_badge

__all__ = ["section_simulations", "prefetch_simulations"]


def prefetch_simulations(ctx: Context) -> bool:
    """Compile the NMPC solver in the background unless the section is cached or there is no compiler.

    The mpc and mpc-of runs share one compiled solver, tens of seconds of C compiler with
    an empty cache.  Its source is generated here, in the calling thread (a second of
    CasADi, which a background thread would wait for behind the main thread's work), and
    the compiler runs in the background (:func:`heli_sym.jit.build_source`); the runs load
    the cached library, or wait for the build when it is still running.

    Parameters
    ----------
    ctx : Context

    Returns
    -------
    bool
        Whether anything was queued.
    """
    from heli_sym.jit import build_source, find_compiler
    from heli_sym.sim.mpc_loop import mpc_solver_source

    if ctx.is_cached("simulations") or find_compiler() is None:
        return False
    try:
        name, source = mpc_solver_source("default")
    except Exception:  # noqa: BLE001 - the section's own runs report the error
        return False
    ctx.prefetch("nmpc-solver", lambda: build_source(name, source))
    return True


def _tracking_data(res: Any) -> dict[str, Any]:
    t = res.t
    e = np.column_stack([res.x[:, 0:3] - res.P_r, res.x[:, 8] - res.psi_r])
    mask = t >= t[-1] - TRACKING_WINDOW
    tail = np.max(np.abs(e[mask]), axis=0)
    names = ("x", "y", "z", "psi")
    return {"duration": float(res.metrics.get("duration", t[-1])), "window_s": TRACKING_WINDOW,
            "tol": TRACKING_TOL, "final_error": dict(res.metrics["final_error"]),
            "max_abs_error_last_window": {n: float(v) for n, v in zip(names, tail)},
            "max_abs_error": dict(res.metrics["max_error"]),
            "converged": bool(np.all(tail < TRACKING_TOL))}


def _ftdo_rows(conv: dict[str, Any], duration: float) -> list[list[str]]:
    return [[esc(ch), esc(num(v["time"]) if v["time"] is not None else "never"), esc(num(v["tol"]))]
            for ch, v in conv.items()]


def _scenario_summary(result: dict[str, Any]) -> dict[str, Any]:
    """The parts of a compare result the report keeps per controller."""
    keep = ("rms_error", "rms_input", "chattering", "final_error", "max_error", "ftdo_convergence",
            "total_variation_rate", "gains", "backend", "duration", "seed", "diverged", "mpc")
    return {n: {k: v for k, v in m.items() if k in keep} for n, m in result["controllers"].items()}


def section_simulations(ctx: Context) -> dict[str, Any]:
    """Section 4: disturbance-free tracking, the paper's two missions with every controller, Figures 3-12.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``.
    """
    errors: list[str] = []
    parts: list[str] = []
    data: dict[str, Any] = {"durations": dict(ctx.durations), "quick": ctx.quick, "seed": ctx.seed}

    # -- disturbance-free runs (asymptotic tracking)
    nodist: dict[str, Any] = {}
    for sc in ("hover", "maneuver"):
        try:
            nodist[sc] = _tracking_data(ctx.disturbance_free(sc))
        except Exception as exc:  # noqa: BLE001
            errors.append(f"disturbance-free {sc} run: {error_message(exc)}")
            nodist[sc] = {"error": error_message(exc)}
    data["disturbance_free"] = nodist
    parts.append('<h3 id="tracking">Asymptotic tracking without disturbance (CSMC)</h3>')
    parts.append(f"<p>CSMC + FTDO, default gains, disturbance <code>none</code>. Converged means every error "
                 f"stays below {TRACKING_TOL:g} (m or rad) over the last {TRACKING_WINDOW:g} s.</p>")
    rows = []
    for sc, d in nodist.items():
        if "error" in d:
            rows.append([esc(sc), "-", f'<span class="err">{esc(d["error"])}</span>', "-", "-"])
            continue
        rows.append([esc(sc), esc(num(d["duration"])),
                     esc(", ".join(f"{k} {num(v)}" for k, v in d["final_error"].items())),
                     esc(", ".join(f"{k} {num(v)}" for k, v in d["max_abs_error_last_window"].items())),
                     verdict_badge("paper", "holds" if d["converged"] else "fails")])
    parts.append(table(["scenario", "duration [s]", "final error", f"max |error|, last {TRACKING_WINDOW:g} s",
                         "converged"], rows))

    # -- the missions, every controller
    figures: list[dict[str, Any]] = []
    runs_ok: dict[str, list[str]] = {}
    scen: dict[str, Any] = {}
    fig_dir = ctx.fig_dir
    for sc in ("hover", "maneuver"):
        try:
            result, runs = ctx.comparison(sc)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"{sc} comparison: {error_message(exc)}")
            scen[sc] = {"error": error_message(exc)}
            continue
        for n, m in result["controllers"].items():
            if "wall_s" in m:
                ctx.timings[f"run.{sc}.{n}.wall_s"] = m["wall_s"]
        summary = _scenario_summary(result)
        scen[sc] = {"controllers": summary, "disturbance": result.get("disturbance"),
                    "duration": result.get("duration")}
        runs_ok[sc] = [n for n in runs if runs[n] is not None]
        parts.append(f'<h3 id="sim-{sc}">{"Hover (section 5.1)" if sc == "hover" else "Maneuver (section 5.2)"}: '
                     f"{esc(num(result.get('duration')))} s, seed {ctx.seed}</h3>")
        rows = []
        for n, m in summary.items():
            if "diverged" in m:
                rows.append([esc(n), status_badge("fail"), f'<span class="err">{esc(m["diverged"])}</span>', "", ""])
                continue
            rows.append([esc(n), status_badge("pass"),
                         esc(", ".join(f"{k} {num(v)}" for k, v in m["rms_error"].items())),
                         esc(", ".join(f"{k} {num(v)}" for k, v in m["rms_input"].items())),
                         esc(", ".join(f"{k} {num(v)}" for k, v in m["chattering"].items()))])
        parts.append(table(["controller", "completed", "RMS error (x, y, z [m]; psi [rad])", "RMS input [rad]",
                             "chattering index [rad]"], rows))
        conv = summary.get("csmc", {}).get("ftdo_convergence")
        if conv:
            parts.append(f'<h4 id="ftdo-{sc}">FTDO convergence in closed loop ({esc(sc)}, CSMC)</h4>')
            parts.append(table(["channel", "converged at [s]", "tolerance"], _ftdo_rows(conv, result["duration"])))
        ok = {n: r for n, r in runs.items() if r is not None}
        if not ok:
            continue
        try:
            from heli_sym.plots.captions import figure_captions
            from heli_sym.plots.flights import drawn_controllers, figure_keys, make_figures, save_figures

            figs = make_figures(ok, sc)
            captions = figure_captions(ok, sc)
            kinds = figure_keys(ok, sc)
            paths = save_figures(figs, fig_dir)
            by_name: dict[str, dict[str, Path]] = {}
            for p in paths:
                by_name.setdefault(p.stem, {})[p.suffix.lstrip(".")] = p
            for name in figs:
                files = by_name.get(name, {})
                if "png" not in files:
                    raise RuntimeError(f"plots.save_figures wrote no PNG of {name}")
                entry = {"name": name, "scenario": sc, "png": f"{FIG_DIR}/{files['png'].name}",
                         "svg": f"{FIG_DIR}/{files['svg'].name}" if "svg" in files else None,
                         "caption": _caption(figs[name], name, captions.get(name, ""),
                                             drawn_controllers(ok, kinds.get(name, "")))}
                figures.append(entry)
                parts.append(figure_html(name, files["png"].read_bytes(), entry["caption"],
                                         [entry["png"], entry["svg"]]))
            _close_figures(figs)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"{sc} figures: {error_message(exc)}")
    data["scenarios"] = scen
    data["figures"] = figures
    data["completed"] = runs_ok
    return {"html": "\n".join(parts), "data": data, "errors": errors}


def _caption(fig: Any, name: str, text: str, controllers: list[str]) -> str:
    """The figure's title, what it shows against the paper's figure and claim (plots.captions), the controllers."""
    st = getattr(fig, "_suptitle", None)  # matplotlib keeps the suptitle here
    title = st.get_text() if st is not None else ""
    return f"{title or name}: {text} Controllers: {', '.join(controllers)}.".replace(": :", ":").replace(":  ", ": ")


def _close_figures(figs: dict[str, Any]) -> None:
    for f in figs.values():
        try:
            f.clf()
        except Exception:  # noqa: BLE001 - best effort
            pass
