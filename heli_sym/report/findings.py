"""The findings of Tables 1-2 with their measured causes, for the report's tables section.

:func:`measured_findings` explains each discrepancy of the comparison
(:func:`heli_sym.analysis.compare.compare`'s ``findings``) by measurements, the
largest first, in plain words:

* **counterfactual runs** of CSMC on the maneuver -- started on the reference
  (``x0`` at P_r(0): the 5 m initial step removed) and without disturbance -- and
  the share of the squared error that each removes;
* **where the squared error lies**, for every controller from its own run: the
  first seconds (the initial step) and the seconds after each derivative jump of
  that axis's reference.

The possible causes every finding shares (the reconstruction of ENDO-SMC, the
unstated disturbance details, the surface gain correction, the conventions) are
listed once.  Each finding is ``{"id", "table", "column", "controllers", "message",
"causes": [{"effect", "text", "source"}], "caveats"}``; the tables section puts the
causes measured by the reproduction study (:mod:`heli_sym.report.reproduction`) first.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from heli_sym.analysis.compare import STEP_WINDOW
from heli_sym.report.constants import T1_COLS
from heli_sym.report.context import Context
from heli_sym.report.markup import esc, num

__all__ = ["MIN_EFFECT", "measured_findings", "findings_html"]

#: Causes explaining less than this share of the squared error are not listed.
MIN_EFFECT = 0.05
_UNITS = {"x": "m", "y": "m", "z": "m", "psi": "rad"}
_AXIS = {"x": 0, "y": 1, "z": 2}


def _errors(res: Any) -> dict[str, np.ndarray]:
    e = {c: res.x[:, i] - res.P_r[:, i] for c, i in _AXIS.items()}
    e["psi"] = res.x[:, 8] - res.psi_r
    return e


def _rms(res: Any) -> dict[str, float]:
    return {c: float(np.sqrt(np.mean(v ** 2))) for c, v in _errors(res).items()}


def _start_on_reference(ctx: Context) -> Any:
    from heli_sym.sim.loop import simulate
    from heli_sym.sim.scenario import load_scenario

    sc = load_scenario("maneuver").with_duration(ctx.durations["maneuver"])
    p0, _ = sc.reference.evaluate(0.0)
    x0 = list(sc.x0)
    x0[0:3] = [float(v) for v in p0[0]]
    return simulate(dataclasses.replace(sc, x0=tuple(x0)), "csmc", gains="default", seed=ctx.seed,
                    backend="auto", progress=False)


def _steps_text(col: str, w: dict[str, Any]) -> str:
    when = ", ".join(f"{num(s['t'])} s" for s in w["steps"])
    beyond = f", outside the first {num(w['start'][1])} s" if w.get("start") else ""
    return f"{STEP_WINDOW:g} s after the {col}_r derivative steps at {when}{beyond}"


def _causes(col: str, name: str, w: dict[str, Any], cf: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The measured causes of one controller's error in one column, largest first.

    ``w`` is the finding's ``error_windows`` (:meth:`heli_sym.analysis.compare` evidence: one
    partition of the run into the initial transient, the seconds after the reference's steps
    and the rest), so these shares are the ones its caveats quote.
    """
    u = _UNITS[col]
    out = []
    if cf:
        base = cf["base"][col]
        for key, what in (("start_on_reference", "the initial step to the reference (the run starts at z = 0, the "
                                                  "reference at z_r = -5 m)"),
                          ("no_disturbance", "the disturbance")):
            if key not in cf:
                continue
            alt = cf[key][col]
            effect = 1.0 - (alt / base) ** 2 if base > 0 else 0.0
            how = "starting on the reference" if key == "start_on_reference" else "without disturbance"
            share = "all" if effect > 0.995 else f"{100 * effect:.0f} %"
            out.append({"effect": effect, "source": f"counterfactual run: {how}",
                        "text": f"{share} of the squared error is {what}; {how} gives {num(alt, 3)} {u} "
                                f"instead of {num(base, 3)} {u}"})
    s = (w.get("shares") or {}).get(name)
    if s is None:
        return sorted(out, key=lambda c: -c["effect"])
    if not cf and w.get("start"):
        t1 = num(w["start"][1])
        out.append({"effect": s["start"], "source": f"share of the squared error in the first {t1} s",
                    "text": f"{100 * s['start']:.0f} % of the squared error lies in the first {t1} s "
                            "(the initial step to the reference)"})
    if w.get("steps"):
        out.append({"effect": s["steps"], "source": "share of the squared error after the reference's steps",
                    "text": f"{100 * s['steps']:.0f} % of the squared error lies in the {_steps_text(col, w)} "
                            "(the law re-reaches its surface)"})
    out.append({"effect": s["rest"], "source": "share of the squared error away from the start and the steps",
                "text": f"{100 * s['rest']:.0f} % of the squared error lies elsewhere (a steady tracking error "
                        "along the path)"})
    out = [c for c in out if c["effect"] >= MIN_EFFECT]
    return sorted(out, key=lambda c: -c["effect"])


def measured_findings(ctx: Context, data: dict[str, Any]) -> dict[str, Any]:
    """The findings of the tables section with measured causes and the shared caveats once.

    Parameters
    ----------
    ctx : Context
        The build context (its maneuver comparison and counterfactual runs).
    data : dict
        The tables section's data so far (``findings``).

    Returns
    -------
    dict
        ``{"counterfactuals": {...}, "shared_caveats": [...], "findings": [...]}``; each finding keeps the
        comparison's ``error_windows`` (where each named controller's squared error lies).
    """
    _, runs = ctx.comparison("maneuver")
    cf: dict[str, Any] = {}
    if "csmc" in runs:
        cf = {"base": _rms(runs["csmc"]),
              "start_on_reference": _rms(ctx.memo(("counterfactual", "start-on-reference"),
                                                  lambda: _start_on_reference(ctx))),
              "no_disturbance": _rms(ctx.disturbance_free("maneuver"))}
    raw = [(sc, f) for sc in ("maneuver", "hover") for f in (data.get("findings") or {}).get(sc, [])]
    seen: dict[str, int] = {}
    for _, f in raw:
        for c in f.get("likely_causes", []):
            seen[c] = seen.get(c, 0) + 1
    shared = [c for c, n in seen.items() if n > 1]
    out = []
    for i, (sc, f) in enumerate(raw):
        col = f.get("column")
        names = f.get("controllers") or []
        causes: list[dict[str, Any]] = []
        w = f.get("error_windows") or {}
        if sc == "maneuver" and f.get("table") == "table1" and col in T1_COLS:
            for n in names:
                for c in _causes(col, n, w, cf if n == "csmc" else None):
                    causes.append({**c, "text": f"{n}: {c['text']}"})
        out.append({"id": f"{sc}.{f.get('table', f.get('kind'))}.{col}.{f.get('kind')}.{i}", "scenario": sc,
                    "table": f.get("table"), "column": col, "controllers": names, "kind": f.get("kind"),
                    "message": f.get("message"), "causes": causes, "error_windows": w,
                    "caveats": [c for c in f.get("likely_causes", []) if c not in shared]})
    return {"counterfactuals": cf, "shared_caveats": shared, "findings": out,
            "source": "report counterfactual runs (CSMC, maneuver)"}


def _groups(findings: list[dict[str, Any]]) -> list[list[dict[str, Any]]]:
    """The findings by (scenario, table, column), in the order each column first appears."""
    out: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for f in findings:
        out.setdefault((f.get("scenario"), f.get("table"), f.get("column")), []).append(f)
    return list(out.values())


def _unique(items: Any) -> list[Any]:
    return list(dict.fromkeys(items))


def _caveats(items: Any) -> list[str]:
    """Caveats once each: of those that say the same before their first ';' (one per controller), the longest."""
    best: dict[str, str] = {}
    for c in items:
        key = c.split(";")[0]
        if len(c) > len(best.get(key, "")):
            best[key] = c
    return list(best.values())


def _column_table(group: list[dict[str, Any]], cells: dict[str, Any]) -> str:
    """One row per controller the column's findings name: the study's default and best cells, error shares.

    The shares are the comparison's ``error_windows`` of the findings (one partition of the run),
    so they are the numbers the caveats below the table quote.
    """
    col = group[0].get("column")
    w = next((f["error_windows"] for f in group if (f.get("error_windows") or {}).get("shares")), {})
    shares: dict[str, Any] = {}
    for f in group:
        shares.update((f.get("error_windows") or {}).get("shares") or {})
    names = [n for n in _unique(n for f in group for n in f.get("controllers") or []) if n in cells or n in shares]
    if not names:
        return ""
    what = "error" if group[0].get("table") == "table1" else "input"
    head = ["controller"]
    if cells:
        head += ["paper (printed)", "study: heli-sym's assumptions", "study: best set"]
    parts = []
    if shares:
        if w.get("start"):
            parts.append(("start", f"squared {what}: first {esc(num(w['start'][1]))} s (initial step)"))
        if w.get("steps"):
            parts.append(("steps", f"squared {what}: {esc(_steps_text(col, w))}"))
        parts.append(("rest", f"squared {what}: elsewhere"))
        head += [h for _, h in parts]
    rows = []
    for n in names:
        r = [f"<td><code>{esc(n)}</code></td>"]
        if cells:
            c = cells.get(n) or {}
            r += [f'<td class="num">{esc(c.get(k, "-"))}</td>' for k in ("printed", "default", "best")]
        s_n = shares.get(n)
        r += [f'<td class="num">{100 * s_n[k]:.0f} %</td>' if s_n else '<td class="num">-</td>' for k, _ in parts]
        rows.append("<tr>" + "".join(r) + "</tr>")
    ths = [f"<th>{head[0]}</th>"] + [f'<th class="num">{h}</th>' for h in head[1:]]
    return f'<table class="numbers"><thead><tr>{"".join(ths)}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def _group_html(group: list[dict[str, Any]]) -> str:
    """One column's findings: the reproduction study's causes once, each discrepancy, one table of controllers."""
    col = group[0].get("column")
    table_name = {"table1": "Table 1", "table2": "Table 2"}.get(group[0].get("table"), group[0].get("table") or "")
    study = [c for f in group for c in f["causes"] if str(c.get("source", "")).startswith("reproduction")]
    verdicts = _unique(c.get("column_text", c["text"]) for c in study)
    cells: dict[str, Any] = {}
    for c in study:
        cells.update(c.get("cells") or {})
    other = _unique(c["text"] for f in group for c in f["causes"]
                    if str(c.get("source", "")).startswith("counterfactual"))
    head = (f"<strong>{esc(col)}</strong> <span class=\"muted\">({esc(table_name)}, "
            f"{esc(group[0].get('scenario'))})</span>")
    if verdicts:
        head += ": " + "; ".join(esc(t) for t in verdicts) + "."
    items = "".join(f'<li id="finding-{esc(f["id"])}">{esc(f["message"])}</li>' for f in group)
    body = f'<p class="cause">{head}</p><ul class="discrepancies">{items}</ul>'
    body += _column_table(group, cells)
    if other:
        body += "<p>Counterfactual runs: " + "; ".join(esc(t) for t in other) + ".</p>"
    cav = _caveats(c for f in group for c in f["caveats"])
    if cav:
        body += '<ul class="causes">' + "".join(f"<li>{esc(c)}</li>" for c in cav) + "</ul>"
    return f'<li id="findings-{esc(group[0]["id"].rsplit(".", 2)[0])}">{body}</li>'


def findings_html(data: dict[str, Any]) -> str:
    """HTML of the findings: shared caveats once, then one item per column with its measured causes.

    Each column (of a table and scenario) says the reproduction study's main causes
    once, lists its discrepancies (ordering, magnitudes; each keeps its ``finding-<id>``
    anchor), the counterfactual runs' verdict for CSMC, and one table of where each
    named controller's squared error lies (first seconds, after the reference jumps,
    elsewhere).

    Parameters
    ----------
    data : dict
        The tables section's data with ``measured`` (:func:`measured_findings`).

    Returns
    -------
    str
    """
    m = data.get("measured") or {}
    parts = ['<h3 id="findings">Findings and their measured causes</h3>',
             '<p>One item per column that differs from the paper: first the assumption of the reproduction study '
             '(<a href="#reproduction">below</a>) that moves the column most, with the measured numbers; then each '
             'discrepancy, the counterfactual runs of CSMC and where each controller\'s squared error lies.</p>']
    fl = m.get("findings") or []
    if not fl:
        return parts[0] + "<p>No findings: the reproduction agrees with the paper's tables in ordering and magnitude.</p>"
    cf = m.get("counterfactuals") or {}
    if cf:
        rows = "".join(f"<tr><td>{esc(k.replace('_', ' '))}</td>"
                       + "".join(f'<td class="num">{esc(num(v[c], 3))}</td>' for c in T1_COLS) + "</tr>"
                       for k, v in cf.items())
        parts.append("<p>Counterfactual runs of CSMC on the maneuver (same seed and duration): RMS tracking error "
                     "per axis.</p><table class=\"numbers\"><thead><tr><th>run</th>"
                     + "".join(f'<th class="num">{c} [{_UNITS[c]}]</th>' for c in T1_COLS)
                     + f"</tr></thead><tbody>{rows}</tbody></table>")
    if m.get("shared_caveats"):
        parts.append("<p>Possible causes shared by every finding (not measured one by one):</p><ul class=\"causes\">"
                     + "".join(f"<li>{esc(c)}</li>" for c in m["shared_caveats"]) + "</ul>")
    parts.append('<ol class="findings">' + "".join(_group_html(g) for g in _groups(fl)) + "</ol>")
    return "\n".join(parts)
