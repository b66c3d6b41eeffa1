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

from heli_sym.report.constants import T1_COLS
from heli_sym.report.context import Context
from heli_sym.report.markup import esc, num

__all__ = ["WINDOW", "MIN_EFFECT", "error_shares", "measured_findings", "findings_html"]

#: Length (s) of the window after the start and after each reference jump whose share is measured.
WINDOW = 3.0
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


def error_shares(res: Any, jumps: dict[str, list[float]]) -> dict[str, dict[str, Any]]:
    """Share of each column's squared tracking error in the first WINDOW s and after the reference jumps.

    Parameters
    ----------
    res : SimulationResult
        One run.
    jumps : dict
        ``{column: [times of the derivative jumps of that axis's reference]}``.

    Returns
    -------
    dict
        ``{column: {"start": share, "jumps": share, "jump_times": [...]}}`` (shares in [0, 1]).
    """
    out = {}
    for c, e in _errors(res).items():
        sq = e ** 2
        tot = float(sq.sum()) or 1.0
        start = res.t < WINDOW
        after = np.zeros_like(start)
        times = [t for t in jumps.get(c, []) if WINDOW <= t < float(res.t[-1])]
        for t in times:
            after |= (res.t >= t) & (res.t < t + WINDOW)
        out[c] = {"start": float(sq[start].sum()) / tot, "jumps": float(sq[after & ~start].sum()) / tot,
                  "jump_times": times}
    return out


def _jumps() -> dict[str, list[float]]:
    from heli_sym.sim.reference import builtin_reference, smoothness

    out: dict[str, list[float]] = {}
    for j in smoothness(builtin_reference("maneuver")):
        out.setdefault(j["axis"], []).append(float(j["t"]))
    return out


def _start_on_reference(ctx: Context) -> Any:
    from heli_sym.sim.loop import simulate
    from heli_sym.sim.scenario import load_scenario

    sc = load_scenario("maneuver").with_duration(ctx.durations["maneuver"])
    p0, _ = sc.reference.evaluate(0.0)
    x0 = list(sc.x0)
    x0[0:3] = [float(v) for v in p0[0]]
    return simulate(dataclasses.replace(sc, x0=tuple(x0)), "csmc", gains="default", seed=ctx.seed,
                    backend="auto", progress=False)


def _causes(col: str, name: str, shares: dict[str, Any], cf: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The measured causes of one controller's error in one column, largest first."""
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
    s = shares[col]
    if not cf:
        out.append({"effect": s["start"], "source": f"share of the squared error in the first {WINDOW:g} s",
                    "text": f"{100 * s['start']:.0f} % of the squared error lies in the first {WINDOW:g} s "
                            "(the initial step to the reference)"})
    if s["jump_times"]:
        when = ", ".join(f"{num(t)} s" for t in s["jump_times"])
        out.append({"effect": s["jumps"], "source": f"share of the squared error in the {WINDOW:g} s after the "
                                                    "reference jumps",
                    "text": f"{100 * s['jumps']:.0f} % of the squared error lies in the {WINDOW:g} s after the "
                            f"{col}_r derivative jumps at {when} (the law re-reaches its surface)"})
    rest = 1.0 - s["start"] - s["jumps"]
    out.append({"effect": rest, "source": "share of the squared error away from the start and the jumps",
                "text": f"{100 * rest:.0f} % of the squared error lies away from the first {WINDOW:g} s and the "
                        "reference jumps (a steady tracking error along the path)"})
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
        ``{"counterfactuals": {...}, "shares": {...}, "shared_caveats": [...], "findings": [...]}``.
    """
    _, runs = ctx.comparison("maneuver")
    jumps = _jumps()
    shares = {n: error_shares(r, jumps) for n, r in runs.items()}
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
        if sc == "maneuver" and f.get("table") == "table1" and col in T1_COLS:
            for n in names:
                if n in shares:
                    for c in _causes(col, n, shares[n], cf if n == "csmc" else None):
                        causes.append({**c, "text": f"{n}: {c['text']}"})
        out.append({"id": f"{sc}.{f.get('table', f.get('kind'))}.{col}.{f.get('kind')}.{i}", "scenario": sc,
                    "table": f.get("table"), "column": col, "controllers": names, "kind": f.get("kind"),
                    "message": f.get("message"), "causes": causes,
                    "caveats": [c for c in f.get("likely_causes", []) if c not in shared]})
    return {"counterfactuals": cf, "shares": shares, "shared_caveats": shared, "findings": out,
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


def _column_table(group: list[dict[str, Any]], shares: dict[str, Any], cells: dict[str, Any]) -> str:
    """One row per controller the column's findings name: the study's default and best cells, error shares."""
    col = group[0].get("column")
    names = _unique(n for f in group for n in f.get("controllers") or [])
    have_shares = [n for n in names if col in shares.get(n, {})]
    names = [n for n in names if n in cells or n in have_shares]
    if not names:
        return ""
    times = _unique(t for n in have_shares for t in shares[n][col].get("jump_times") or [])
    head = ["controller"]
    if cells:
        head += ["paper (printed)", "study: heli-sym's assumptions", "study: best set"]
    if have_shares:
        after = (f"3 s after the {esc(col)}<sub>r</sub> jumps at {esc(', '.join(num(t) + ' s' for t in times))}"
                 if times else "after the reference jumps")
        head += [f"squared error: first {WINDOW:g} s (initial step)", f"squared error: {after}",
                 "squared error: elsewhere (steady)"]
    rows = []
    for n in names:
        r = [f"<td><code>{esc(n)}</code></td>"]
        if cells:
            c = cells.get(n) or {}
            r += [f'<td class="num">{esc(c.get(k, "-"))}</td>' for k in ("printed", "default", "best")]
        if have_shares:
            s = shares.get(n, {}).get(col)
            vals = (s["start"], s["jumps"], 1.0 - s["start"] - s["jumps"]) if s else None
            r += ([f'<td class="num">{100 * v:.0f} %</td>' for v in vals] if vals else ['<td class="num">-</td>'] * 3)
        rows.append("<tr>" + "".join(r) + "</tr>")
    ths = [f"<th>{head[0]}</th>"] + [f'<th class="num">{h}</th>' for h in head[1:]]
    return f'<table class="numbers"><thead><tr>{"".join(ths)}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def _group_html(group: list[dict[str, Any]], shares: dict[str, Any]) -> str:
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
    body += _column_table(group, shares, cells)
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
    shares = m.get("shares") or {}
    parts.append('<ol class="findings">' + "".join(_group_html(g, shares) for g in _groups(fl)) + "</ol>")
    return "\n".join(parts)
