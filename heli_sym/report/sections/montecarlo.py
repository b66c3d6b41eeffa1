"""Section 6 of the report: the Monte-Carlo campaign over disturbance realisations (full report only)."""

from __future__ import annotations

import time
from typing import Any

from heli_sym.report.constants import T1_COLS, T2_COLS
from heli_sym.report.context import Context, error_message
from heli_sym.report.figures import embed_figure
from heli_sym.report.jsonable import jsonable
from heli_sym.report.markup import esc, num, table
from heli_sym.wording import counted

__all__ = ["CAMPAIGN_RUNTIME_KEYS", "section_montecarlo"]


#: Keys of the campaign summary that are wall-clock or machine records (kept in provenance.timings).
CAMPAIGN_RUNTIME_KEYS = ("workers", "warmup", "compiled_once_per_worker", "timing", "files", "text", "scheduler")


def _what_it_measures(summ: dict[str, Any]) -> str:
    """One paragraph on what the campaign's spread means: the start's offset from the reference, the same in every run."""
    import numpy as np

    from heli_sym.sim.scenario import load_scenario

    try:
        sc = load_scenario(str(summ.get("scenario")))
        rP, _ = sc.reference.evaluate(0.0)  # row 0: the reference position at t = 0
        offset = float(np.linalg.norm(np.asarray(sc.x0[0:3]) - rP[0]))
    except Exception:  # noqa: BLE001 - the paragraph is an explanation, not a result
        return ""
    start = (f"every run starts {esc(num(offset, 3))} m from the reference and lasts {esc(num(summ.get('duration')))}"
             " s, so the RMS values hold the same initial transient in every realisation; " if offset > 1e-9 else
             "every run starts on the reference; ")
    return (f"<p>What this measures: {start}their spread across the runs (the 95th percentile and maximum against "
            "the mean) is the disturbance's effect, not each controller's whole tracking error of Tables 1-2.</p>")


def section_montecarlo(ctx: Context) -> dict[str, Any]:
    """Section 6: Monte-Carlo over disturbance realisations (``heli_sym.campaign.monte_carlo.default_campaign``).

    Skipped in quick mode.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``.
    """
    if ctx.quick:
        return {"html": "<p>Skipped in quick mode (run <code>heli-sym report</code>, or the campaign on its own). "
                        f"Every result of this report is one disturbance realisation, seed {ctx.seed}.</p>",
                "data": {"available": True, "skipped": "quick mode"}, "errors": []}
    from heli_sym.campaign.monte_carlo import default_campaign

    t0 = time.perf_counter()
    summ = default_campaign(out_dir=None, seed=ctx.seed, progress=ctx.progress, with_rows=True)
    ctx.timings["montecarlo.wall_s"] = time.perf_counter() - t0
    runs = summ.pop("rows")  # the campaign's runs, for the figures
    ctx.timings["montecarlo.runtime"] = jsonable({k: summ.get(k) for k in CAMPAIGN_RUNTIME_KEYS})
    data = {k: v for k, v in summ.items() if k not in CAMPAIGN_RUNTIME_KEYS}
    parts = [f"<p>{esc(summ.get('runs'))} disturbance realisations (seeds {esc(summ['seeds'][0])}-"
             f"{esc(summ['seeds'][1])}) of the {esc(summ.get('scenario'))} scenario, "
             f"{esc(num(summ.get('duration')))} s, "
             f"for every controller (<code>heli_sym.campaign.monte_carlo.default_campaign</code>, Dask): "
             f"{esc(counted(summ['n_runs'], 'run'))}, {esc(summ['n_diverged'])} diverged, {esc(counted(summ['n_errors'], 'error'))}. "
             "Cells: mean / 95th percentile / maximum over the runs that finished.</p>"]
    parts.append(_what_it_measures(summ))
    for group, entries, unit in (("rms_error", T1_COLS, "m, m, m, rad"), ("rms_input", T2_COLS, "rad")):
        parts.append(f'<h3 id="mc-{group}">{esc(group.replace("_", " "))} ({esc(unit)})</h3>')
        rows = []
        for r in summ["table"]:
            cells = [" / ".join(num(r.get(f"{group}_{e}_{st}"), 3) for st in ("mean", "p95", "max"))
                     for e in entries]
            rows.append([esc(r["controller"]), esc(f"{r['ok']}/{r['runs']}")] + [esc(c) for c in cells])
        parts.append(table(["controller", "ok/runs", *entries], rows, cls="numbers"))
    figures, errors = _figures(ctx, summ, runs)
    parts.extend(html for html, _ in figures)
    if summ.get("not_ok"):
        parts.append("<p>Runs that did not finish:</p><ul>" + "".join(
            f"<li>{esc(r.get('controller'))} seed {esc(r.get('seed'))}: {esc(r.get('status'))}: "
            f"{esc(r.get('message'))}</li>" for r in summ["not_ok"][:20]) + "</ul>")
    return {"html": "\n".join(parts), "data": {"available": True, **data, "figures": [rec for _, rec in figures]},
            "errors": errors}


def _figures(ctx: Context, summ: dict[str, Any], rows: list[dict[str, Any]]) -> tuple[list[tuple[str, Any]], list[str]]:
    """The campaign's spread as figures (every run, and box plots), written as PNG and SVG, with captions."""
    from heli_sym.campaign.result import ROW_METRICS
    from heli_sym.plots.campaign import montecarlo_figures

    what = (f"{summ['runs']} disturbance realisations (seeds {summ['seeds'][0]}-{summ['seeds'][1]}) of a "
            f"{num(summ['duration'])} s {summ['scenario']}, every controller, the runs that finished")
    captions = {
        "montecarlo_rms_error_runs": f"The RMS tracking error per axis of every run (a dot each, a row per "
                                     f"controller) over {what}; the black tick is the controller's mean and the "
                                     "number at the right its range (max - min) in percent of the mean. The paper "
                                     "flies one realisation per controller (Tables 1-2); this is how far another "
                                     "one moves it.",
        "montecarlo_rms_error_box": f"Box plots of the RMS tracking error per axis over {what} (median, quartiles, "
                                    "whiskers at 1.5 IQR): the spread behind the table above.",
        "montecarlo_rms_input_box": f"Box plots of the RMS control input per channel over {what}: the paper's Table 2 "
                                    "quantity, spread over realisations.",
    }
    try:
        figs = montecarlo_figures(summ, rows, ROW_METRICS)
        out = [embed_figure(ctx.fig_dir, name, fig, captions.get(name, name)) for name, fig in figs.items()]
    except Exception as exc:  # noqa: BLE001 - the tables stand without the figures
        return [], [f"montecarlo figures: {error_message(exc)}"]
    return out, []
