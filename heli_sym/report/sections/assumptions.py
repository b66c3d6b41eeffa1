"""The assumptions section of the report: conventions, the ENDO-SMC reconstruction, the disturbance model, gain corrections."""

from __future__ import annotations

import inspect
from typing import Any

from heli_sym.report.constants import CONVENTIONS
from heli_sym.report.context import Context, error_message
from heli_sym.report.jsonable import jsonable
from heli_sym.report.markdown_html import rst_to_html
from heli_sym.report.markup import compact, esc, kv, slug, status_badge, table

__all__ = ["section_assumptions"]


def section_assumptions(ctx: Context) -> dict[str, Any]:
    """Assumptions: conventions, the ENDO-SMC reconstruction, the disturbance model, gain corrections.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``.
    """
    from heli_sym.params import CORRECTIONS, default_gains, paper_printed

    errors: list[str] = []
    parts = ['<h3 id="conventions">Conventions</h3>',
             "<p>Every value heli-sym uses where the paper is silent (also in docs/CONVENTIONS.md).</p>",
             table(["topic", "value used"], [[esc(t), esc(v)] for t, v in CONVENTIONS],
                    row_ids=[f"conv-{slug(t)}" for t, _ in CONVENTIONS])]
    data: dict[str, Any] = {"conventions": [{"topic": t, "value": v} for t, v in CONVENTIONS]}
    # ENDO-SMC
    parts.append('<h3 id="endo">ENDO-SMC is a reconstruction</h3>')
    try:
        from heli_sym.control import endo_smc

        note = (endo_smc.__doc__ or "").strip()
        data["endo_smc_note"] = note
        parts.append("<p>The paper prints only the switching gains of its comparator [28]; heli-sym's ENDO-SMC is a "
                     "documented reconstruction (<code>heli_sym.control.endo_smc</code>):</p>")
        parts.append(rst_to_html(inspect.cleandoc(endo_smc.__doc__ or "")))  # the docstring rendered, not raw RST
    except Exception as exc:  # noqa: BLE001
        errors.append(f"ENDO-SMC note: {error_message(exc)}")
    # disturbance
    parts.append('<h3 id="disturbance">Disturbance model</h3>')
    try:
        from heli_sym.sim.disturbance import make_disturbance
        from heli_sym.sim.scenario import load_scenario

        sc = load_scenario("maneuver")
        dist = make_disturbance(sc.disturbance, ctx.seed, z_w=default_gains().helicopter.Z_w).to_dict()
        data["disturbance"] = dist
        parts.append(f"<p>The realisation every run of this report uses (seed {ctx.seed}); all numbers and their "
                     "justification are in <code>heli_sym.sim.disturbance</code>.</p>")
        parts.append(kv({k: dist[k] for k in ("config", "seed", "dryden", "delta", "rms", "band_coverage",
                                               "parameters_sha256") if k in dist}))
    except Exception as exc:  # noqa: BLE001
        errors.append(f"disturbance model: {error_message(exc)}")
    # corrections
    parts.append('<h3 id="corrections">Gain corrections</h3>')
    printed = paper_printed()
    checks = {}
    try:
        checks = {c["id"]: c for c in ctx.verify("default")["checks"] if c["id"].startswith("correction.")}
    except Exception as exc:  # noqa: BLE001
        errors.append(f"correction verdicts: {error_message(exc)}")
    rows, corr = [], []
    for section, field, value, reason in CORRECTIONS:
        cid = f"correction.{section}.{field}"
        c = checks.get(cid)
        before = getattr(getattr(printed, section), field)
        corr.append({"section": section, "field": field, "printed": jsonable(before), "corrected": jsonable(value),
                     "reason": reason, "check": c})
        rows.append([f"<code>{esc(section)}.{esc(field)}</code>", esc(compact(before)), esc(compact(value)),
                     esc(reason), (f"{status_badge(c['status'])} {esc(c['detail'])}" if c else
                                   '<span class="muted">not recomputed</span>')])
    data["corrections"] = corr
    parts.append("<p>The <code>default</code> gain set is the printed one with these corrections; the verdict column "
                 "is recomputed by <code>heli_sym.verify.corrections.correction_checks</code>.</p>")
    parts.append(table(["field", "printed", "corrected", "reason", "recomputed verdict"], rows))
    return {"html": "\n".join(parts), "data": data, "errors": errors}
