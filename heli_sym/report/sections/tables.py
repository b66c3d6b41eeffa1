"""Section 5 of the report: Tables 1-2 (maneuver) beside the paper's, column orderings, chattering, findings."""

from __future__ import annotations

from typing import Any

import math

from heli_sym.report.constants import DURATIONS, PAPER_CONTROLLERS, T1_COLS, T2_COLS
from heli_sym.report.context import Context, error_message
from heli_sym.report.findings import findings_html, measured_findings
from heli_sym.report.markup import esc, num, printed, table, verdict_badge
from heli_sym.report.reproduction import report_study, study_causes, study_figures, study_html
from heli_sym.report.verdicts import RATIO_LIMIT

__all__ = ["section_tables", "SEEDS", "QUICK_SEEDS", "seed_statistics"]

#: Seeds of the statistics over disturbance realisations (full report, ``--quick``).
SEEDS = 8
QUICK_SEEDS = 3

#: Two-sided 95 % Student-t quantiles t_{0.975, n-1} for n = 2..30 samples.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045)


def seed_statistics(tables: list[dict[str, Any]], key: str, cols: tuple[str, ...]) -> dict[str, Any]:
    """Mean, 95 % interval and first-rank counts of one table over seeds.

    Parameters
    ----------
    tables : list of dict
        One compare result per seed (``table1`` / ``table2`` rows with ``reproduction``).
    key : str
        ``"table1"`` or ``"table2"``.
    cols : tuple of str
        The columns.

    Returns
    -------
    dict
        ``{"n_seeds", "mean": {ctrl: {col}}, "ci95": {ctrl: {col: [lo, hi]}}, "first": {col: {ctrl: n}}}``;
        the interval is mean +- t s / sqrt(n) (Student t, n - 1 degrees of freedom), its lower end clipped
        at 0 (an RMS is never negative; ``"clipped"`` names the ``"<controller> <column>"`` cells where it was).
    """
    per: dict[str, dict[str, list[float]]] = {}
    first: dict[str, dict[str, int]] = {c: {} for c in cols}
    for res in tables:
        rows = [r for r in res[key] if r["controller"] in PAPER_CONTROLLERS and r.get("reproduction")]
        for r in rows:
            for c in cols:
                per.setdefault(r["controller"], {}).setdefault(c, []).append(float(r["reproduction"][c]))
        for c in cols:
            if len(rows) > 1:
                best = min(rows, key=lambda r: r["reproduction"][c])["controller"]
                first[c][best] = first[c].get(best, 0) + 1
    mean, ci = {}, {}
    clipped: list[str] = []
    for n, d in per.items():
        mean[n], ci[n] = {}, {}
        for c, xs in d.items():
            m = sum(xs) / len(xs)
            if len(xs) > 1:
                sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))
                h = _T975[min(len(xs), 30) - 2] * sd / math.sqrt(len(xs))
            else:
                h = float("nan")
            # an RMS is never negative: a Student interval reaching below 0 (few seeds, a large spread) ends at 0
            mean[n][c], ci[n][c] = m, [max(0.0, m - h) if h == h else m - h, m + h]
            if h == h and m - h < 0:
                clipped.append(f"{n} {c}")
    return {"n_seeds": len(tables), "mean": mean, "ci95": ci, "first": first, "clipped": clipped}


def _seed_runs(ctx: Context) -> list[dict[str, Any]]:
    """The maneuver compared at every seed of the statistics (the report's own seed first, shared)."""
    from heli_sym.analysis.compare import compare

    n = QUICK_SEEDS if ctx.quick else SEEDS
    seeds = [ctx.seed] + [s for s in range(ctx.seed + 1, ctx.seed + 1 + n)][: n - 1]
    out = [ctx.comparison("maneuver")[0]]
    for s in seeds[1:]:
        out.append(ctx.memo(("compare-seed", "maneuver", str(s)), lambda s=s: compare(
            scenario="maneuver", controllers=list(PAPER_CONTROLLERS), gains="default", seed=s,
            duration=ctx.durations["maneuver"], backend="auto", progress=False)))
        ctx.report(f"tables: seed {len(out)} of {n}")
    return out


def _cell(rep: Any, pap: Any) -> tuple[str, str, str]:
    """(reproduced, printed, ratio) cells; a ratio beyond RATIO_LIMIT is marked."""
    if rep is None or pap in (None, 0):
        return esc(num(rep)), esc(printed(pap)), "-"
    ratio = float(rep) / float(pap)
    far = not 1 / RATIO_LIMIT <= ratio <= RATIO_LIMIT
    cell = f'<span class="far-mark">{esc(num(ratio, 3))}</span>' if far else esc(num(ratio, 3))
    return esc(num(rep)), esc(printed(pap)), ("far:" if far else "") + cell


def _ordering(rows: list[dict[str, Any]], cols: tuple[str, ...]) -> dict[str, Any]:
    """Per column: reproduction and paper ranking of the paper's controllers, CSMC best or not."""
    have = [r for r in rows if r["controller"] in PAPER_CONTROLLERS and r.get("reproduction") and r.get("paper")]
    out: dict[str, Any] = {}
    for c in cols:
        rep = {r["controller"]: r["reproduction"][c] for r in have}
        pap = {r["controller"]: r["paper"][c] for r in have}
        rep_rank = sorted(rep, key=lambda n: rep[n])
        pap_rank = sorted(pap, key=lambda n: pap[n])
        out[c] = {"reproduction_rank": rep_rank, "paper_rank": pap_rank,
                  "same_order": rep_rank == pap_rank and len(rep_rank) == len(PAPER_CONTROLLERS),
                  "csmc_best": bool(rep_rank) and rep_rank[0] == "csmc" and len(rep_rank) > 1}
    return out


def section_tables(ctx: Context) -> dict[str, Any]:
    """Section 5: Tables 1-2 (maneuver) beside the paper's, column orderings, chattering, findings.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``.
    """
    result, _ = ctx.comparison("maneuver")
    errors: list[str] = []
    parts = []
    data: dict[str, Any] = {"duration": result["duration"], "paper_tables_apply": result.get("paper_tables_apply"),
                            "table1": result["table1"], "table2": result["table2"],
                            "ordering": {"table1": _ordering(result["table1"], T1_COLS),
                                         "table2": _ordering(result["table2"], T2_COLS)},
                            "ratios": result.get("ratios", {}),
                            "findings": {"maneuver": result.get("findings", [])}}
    note = ""
    if ctx.quick:
        note = (f" <strong>Quick mode:</strong> the runs last {num(result['duration'])} s instead of the paper's "
                f"{num(DURATIONS['maneuver'])} s, so the values are not comparable with the paper's.")
    parts.append(f"<p>Maneuver (section 5.2), default gains, seed {ctx.seed}; RMS over every 1 ms sample of the "
                 f"whole run.{note}</p>")
    try:
        runs = _seed_runs(ctx)
        data["seeds"] = {k: seed_statistics(runs, k, cols) for k, cols in (("table1", T1_COLS), ("table2", T2_COLS))}
        data["seeds"]["seeds"] = [r["seed"] for r in runs]
    except Exception as exc:  # noqa: BLE001
        errors.append(f"statistics over seeds: {error_message(exc)}")
        data["seeds"] = {}
    for key, title, cols, units in (("table1", "Table 1: RMS of tracking errors", T1_COLS, ("m", "m", "m", "rad")),
                                    ("table2", "Table 2: RMS of control inputs", T2_COLS, ("rad",) * 4)):
        parts.append(f'<h3 id="{key}">{esc(title)}</h3>')
        parts.append(f"<p>Seed {ctx.seed}: reproduced value, the paper's printed value and their ratio; a ratio "
                     f"beyond {RATIO_LIMIT:g}x either way is marked &#x2691;.</p>")
        headers = ["method"] + [f"{c} [{u}] {w}" for c, u in zip(cols, units) for w in ("repro", "paper", "ratio")]
        rows = []
        for r in result[key]:
            name = f"{esc(r['title'])} <code>{esc(r['controller'])}</code>"
            if r.get("diverged"):
                rows.append([name] + ['<span class="err">diverged</span>'] * (3 * len(cols)))
                continue
            p = r.get("paper") or {}
            rows.append([name] + [x for c in cols for x in _cell(r["reproduction"][c], p.get(c))])
        html_t = table(headers, rows, cls="numbers ratios")
        parts.append(html_t.replace("<td>far:", '<td class="far">'))
        st = data["seeds"].get(key) if data.get("seeds") else None
        if st:
            clip = (f" Where the interval would reach below 0 ({', '.join(st['clipped'])}: few seeds, a large "
                    "spread) it starts at 0, since an RMS is never negative." if st.get("clipped") else "")
            parts.append(f"<p>Over {st['n_seeds']} seeds ({', '.join(map(str, data['seeds']['seeds']))}): mean and "
                         f"95 % interval (Student t) of each cell, and how often each controller ranks first.{esc(clip)}</p>")
            srows = []
            for n in [c for c in PAPER_CONTROLLERS if c in st["mean"]]:
                srows.append([f"<code>{esc(n)}</code>"] + [
                    f"{esc(num(st['mean'][n][c], 3))} [{esc(num(st['ci95'][n][c][0], 3))}, "
                    f"{esc(num(st['ci95'][n][c][1], 3))}]" for c in cols])
            srows.append(["<strong>ranks first</strong>"] + [
                esc(", ".join(f"{k} {v}/{st['n_seeds']}" for k, v in sorted(st["first"][c].items(),
                                                                         key=lambda kv: -kv[1])))
                for c in cols])
            parts.append(table(["controller"] + [f"{c} [{u}] mean [95 % interval]" for c, u in zip(cols, units)],
                               srows, cls="numbers"))
        od = data["ordering"][key]
        parts.append(table(["column", "reproduction ranks (seed %d)" % ctx.seed, "paper ranks", "same order",
                            "CSMC first"],
                           [[esc(c), esc(" < ".join(o["reproduction_rank"])), esc(" < ".join(o["paper_rank"])),
                             verdict_badge("paper", "holds" if o["same_order"] else "deviates"),
                             verdict_badge("paper", "holds" if o["csmc_best"] else "fails")] for c, o in od.items()]))
    # chattering, both scenarios
    chat: dict[str, Any] = {}
    for sc in ("hover", "maneuver"):
        try:
            res_sc, _ = ctx.comparison(sc)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"{sc} chattering: {error_message(exc)}")
            continue
        chat[sc] = res_sc.get("chattering", {})
        if sc == "hover":
            data["findings"]["hover"] = [f for f in res_sc.get("findings", []) if f.get("kind") == "chattering"]
    data["chattering"] = chat
    parts.append('<h3 id="chattering">Chattering index (RMS of the input above 25 Hz, rad)</h3>')
    rows = []
    for sc, ch in chat.items():
        for n, v in ch.items():
            if "diverged" in v:
                rows.append([esc(sc), esc(n)] + ['<span class="err">diverged</span>'] * 5)
            else:
                rows.append([esc(sc), esc(n)] + [esc(num(v.get(c))) for c in (*T2_COLS, "total")])
    parts.append(table(["scenario", "controller", *T2_COLS, "total"], rows, cls="numbers"))
    try:
        data["measured"] = measured_findings(ctx, data)
    except Exception as exc:  # noqa: BLE001
        errors.append(f"findings: {error_message(exc)}")
        data["measured"] = {}
    study_part = ""
    try:
        study = report_study(ctx)
        figs = study_figures(ctx, study)
        data["reproduction"] = study
        data["reproduction_figures"] = [{k: v for k, v in f.items() if k != "html"} for f in figs]
        for f in (data["measured"] or {}).get("findings", []):
            if f.get("scenario") == "maneuver" and f.get("table") in ("table1", "table2") and f.get("column"):
                f["causes"] = study_causes(study, f["table"], f["column"], f["controllers"]) + f["causes"]
        data["measured"]["source"] = "reproduction study (main causes), then report counterfactual runs (CSMC)"
        study_part = study_html(study, figs, ctx.quick)
    except Exception as exc:  # noqa: BLE001
        errors.append(f"reproduction study: {error_message(exc)}")
        data["reproduction"] = {"error": error_message(exc)}
        study_part = f'<p class="err">reproduction study: {esc(error_message(exc))}</p>'
    parts.append(findings_html(data))
    parts.append(study_part)
    return {"html": "\n".join(parts), "data": data, "errors": errors}
