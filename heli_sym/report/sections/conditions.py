"""Section 3 of the report: every check of the printed and the default gains; reference smoothness."""

from __future__ import annotations

from typing import Any

from heli_sym.report.constants import REFERENCE_ORDER_NEEDED
from heli_sym.report.context import Context, error_message
from heli_sym.report.markup import compact, esc, num, slug, table, verdict_badge
from heli_sym.report.outline import NUMBER
from heli_sym.report.verdicts import check_verdict

__all__ = ["GAIN_SETS", "section_conditions"]


#: The gain sets checked side by side.
GAIN_SETS = ("paper-printed", "default")


def _smoothness_data() -> dict[str, Any]:
    from heli_sym.sim.reference import builtin_reference, smoothness

    out = {}
    for name in ("hover", "maneuver"):
        jumps = smoothness(builtin_reference(name))
        bad = [j for j in jumps if j["first_discontinuous_order"] <= REFERENCE_ORDER_NEEDED[j["axis"]]]
        out[name] = {"discontinuities": jumps, "violating": bad,
                     "smooth_enough": not bad}
    return {"needed_order": dict(REFERENCE_ORDER_NEEDED), "references": out}


def _counts(gain_set: str, checks: list[dict[str, Any]]) -> str:
    """'paper: 3 fails, ...; heli-sym: 40 pass, ...' of the checks of one gain set."""
    from heli_sym.report.verdicts import STATUSES

    vs = [check_verdict(gain_set, c) for c in checks]
    parts = []
    for kind, statuses in STATUSES.items():
        n = {s: sum(v["kind"] == kind and v["status"] == s for v in vs) for s in statuses}
        if any(n.values()):
            parts.append(f"{kind} " + ", ".join(f"{k} {x}" for k, x in n.items() if x))
    return f"{len(checks)} checks, " + "; ".join(parts)


def section_conditions(ctx: Context) -> dict[str, Any]:
    """Section 3: every check of the paper-printed and the default gains side by side; reference smoothness.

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
    results: dict[str, Any] = {}
    for g in GAIN_SETS:
        try:
            results[g] = ctx.verify(g)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"verify {g}: {error_message(exc)}")
    parts = []
    if results:
        ids: list[str] = []
        by: dict[str, dict[str, dict[str, Any]]] = {g: {} for g in results}
        # the derivation's claims do not depend on the gains: section 2 shows them once (and section 1 judges them)
        shown = {g: [c for c in r["checks"] if not c["id"].startswith("claim.")] for g, r in results.items()}
        for g, checks in shown.items():
            for c in checks:
                by[g][c["id"]] = c
                if c["id"] not in ids:
                    ids.append(c["id"])
        order = {g: [c["id"] for c in checks] for g, checks in shown.items()}
        ids.sort(key=lambda i: min((order[g].index(i) if i in order[g] else 10 ** 6) for g in results))
        summ = " &middot; ".join(
            f"<strong>{esc(g)}</strong>: " + _counts(g, checks) for g, checks in shown.items())
        parts.append(f'<h3 id="conditions-table">Design conditions, printed and default gains</h3><p>{summ}. '
                     "Every check of the printed gains, and the proof bounds and premises of the paper in the default "
                     "column, are findings about the paper (flag badges: holds / deviates / fails); the other checks "
                     "of <code>default</code> are heli-sym's own (square badges: pass / warn / fail). These counts are of "
                     "checks, one per row and gain set; section 1 counts findings, each of which gathers one or more of "
                     "these checks (the printed-gains finding, for one, gathers every gain condition of "
                     "<code>paper-printed</code>). The derivation's claims, the same for every gain set, are in "
                     f'<a href="#claims">section {NUMBER["derivations"]}</a>.</p>')
        rows = []
        for i in ids:
            title = next(by[g][i]["title"] for g in results if i in by[g])
            cells = [f"<code>{esc(i)}</code>", esc(title)]
            for g in results:
                c = by[g].get(i)
                if c:
                    v = check_verdict(g, c)
                    cells.append(f"{verdict_badge(v['kind'], v['status'])} {esc(v['detail'])}")
                else:
                    cells.append('<span class="muted">-</span>')
            rows.append(cells)
        parts.append(table(["id", "title", *results], rows, cls="checks side",
                            row_ids=[f"cond-{slug(i)}" for i in ids]))
        if "default" in results and results["default"].get("corrections"):
            parts.append("<p>Corrections in effect in <code>default</code>: " + "; ".join(
                f"<code>{esc(c['section'])}.{esc(c['field'])}</code> {esc(compact(c['printed']))} &rarr; "
                f"{esc(compact(c['corrected']))}" for c in results["default"]["corrections"])
                + f' (see <a href="#corrections">section {NUMBER["assumptions"]}</a>).</p>')
    smooth: dict[str, Any] = {}
    try:
        smooth = _smoothness_data()
    except Exception as exc:  # noqa: BLE001
        errors.append(f"reference smoothness: {error_message(exc)}")
    if smooth:
        parts.append('<h3 id="reference-smoothness">Reference smoothness</h3>')
        parts.append("<p>The sliding surface (30) and the law (32) use P_r up to its 4th derivative, the yaw "
                     "surface (33) and law (35) psi_r up to its 2nd; the tracking-error system assumes these "
                     "exist and are continuous. Jumps of the built-in references at their breakpoints "
                     "(exact one-sided limits, heli_sym.sim.reference.smoothness):</p>")
        rows = []
        for name, r in smooth["references"].items():
            if not r["discontinuities"]:
                rows.append([esc(name), "-", "-", "none", "-", verdict_badge("paper", "holds")])
            for j in r["discontinuities"]:
                need = smooth["needed_order"][j["axis"]]
                ok = j["first_discontinuous_order"] > need
                rows.append([esc(name), esc(j["axis"]), esc(num(j["t"])), esc(j["first_discontinuous_order"]),
                             esc(", ".join(f"order {k}: {num(v)}" for k, v in j["jumps"].items())),
                             verdict_badge("paper", "holds" if ok else "fails")])
        parts.append(table(["reference", "axis", "t [s]", "first discontinuous order", "jumps", "needs C^n"], rows))
    data = {"verify": results, "smoothness": smooth}
    return {"html": "\n".join(parts), "data": data, "errors": errors}
