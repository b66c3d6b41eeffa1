"""The FTDO discretisation section: accuracy orders against Levant's, the closed-loop targets, the default.

From :func:`heli_sym.analysis.discretization.discretization_study` (what ``heli-sym
discretization`` computes; ``--quick`` in the quick report): the steady-state error of
every observer state against the sample time h for explicit Euler, the implicit
step and the Livne-Levant step, the log-log slopes beside Levant's asymptotic orders, the figure, the three
targets of the study on the closed loop and the decision on the default it implies.
"""

from __future__ import annotations

import math
from typing import Any

from heli_sym.conventions import H
from heli_sym.report.constants import (CHATTER_FLOOR, DISC_CHATTER_TARGET, DISC_D2_TARGET, DISC_HOVER_TARGET,
                                       DISC_ORDER_TOL, T2_COLS)
from heli_sym.report.context import Context, error_message
from heli_sym.report.figures import embed_figure
from heli_sym.report.markup import esc, num, status_badge, table

__all__ = ["EXACT", "order_rows", "target_rows", "section_discretization"]

#: A steady-state error at or below this everywhere counts as exact (the slope is then undefined).
EXACT = 1e-12


def order_rows(observer: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per (observer, method, state): slope, Levant's order, whether they agree.

    Parameters
    ----------
    observer : dict
        The ``"observer"`` part of the study.

    Returns
    -------
    list of dict
        ``{"observer", "method", "state" (the estimate's name: z_i, or y_i for the implicit step's outputs),
        "index", "slope", "expected", "max_error", "exact", "agrees"}``; an estimate agrees when it is
        exact (every error <= :data:`EXACT`) or its slope is within
        :data:`~heli_sym.report.constants.DISC_ORDER_TOL` of the order.
    """
    out = []
    for name, entry in observer["observers"].items():
        for method, d in entry["methods"].items():
            for i, (slope, exp) in enumerate(zip(d["slope"], d["expected_order"])):
                worst = max(d["error"][i])
                exact = worst <= EXACT
                ok = exact or (slope is not None and math.isfinite(slope) and abs(slope - exp) <= DISC_ORDER_TOL)
                out.append({"observer": name, "method": method, "state": d["estimates"][i], "index": i,
                            "slope": slope, "expected": exp, "max_error": worst, "exact": exact, "agrees": bool(ok)})
    return out


def target_rows(closed: dict[str, Any], method: str = "implicit") -> list[dict[str, Any]]:
    """The study's three closed-loop targets, measured, ``method`` against explicit Euler.

    Parameters
    ----------
    closed : dict
        The ``"closed_loop"`` part of the study.
    method : str, default "implicit"
        A discretisation other than explicit Euler (a key of ``closed["ratios_by_method"]``).

    Returns
    -------
    list of dict
        ``{"name", "value", "target", "met"}``: the d_2 step-RMS ratio (explicit / method,
        at least :data:`~heli_sym.report.constants.DISC_D2_TARGET`), the hover position RMS ratio
        (method / explicit, at most ``DISC_HOVER_TARGET``) and the smallest maneuver
        chattering ratio over the inputs that chatter with explicit Euler (index at least
        :data:`~heli_sym.report.constants.CHATTER_FLOOR`; explicit / method, at least ``DISC_CHATTER_TARGET``).
    """
    r = closed["ratios_by_method"][method]
    ch = r["maneuver_chattering_explicit_over_method"]
    base = closed["methods"]["explicit-euler"]["maneuver_chattering"]
    # an input whose explicit-Euler index is under the chattering floor does not chatter: there is nothing to divide
    judged = [c for c in T2_COLS if base[c] >= CHATTER_FLOOR] or list(T2_COLS)
    worst = min(judged, key=lambda c: ch[c])
    skipped = [c for c in T2_COLS if c not in judged]
    not_judged = f"; {', '.join(skipped)} under the floor of {CHATTER_FLOOR:g} rad" if skipped else ""
    d2 = r["d2_step_rms_explicit_over_method"]
    pos = r["hover_position_rms_method_over_explicit"]
    return [
        {"name": f"d_2 estimates' step-to-step RMS on the disturbed hover (t >= {num(closed['d2_from_s'])} s), "
                 f"explicit / {method}", "value": d2, "target": f">= {DISC_D2_TARGET:g}", "met": d2 >= DISC_D2_TARGET},
        {"name": f"hover position RMS error, {method} / explicit", "value": pos,
         "target": f"<= {DISC_HOVER_TARGET:g}", "met": pos <= DISC_HOVER_TARGET},
        {"name": f"CSMC input chattering index on the maneuver, explicit / {method} "
                 f"(smallest: {worst}{not_judged})",
         "value": ch[worst], "target": f">= {DISC_CHATTER_TARGET:g}", "met": ch[worst] >= DISC_CHATTER_TARGET},
    ]


def _figure(ctx: Context, observer: dict[str, Any]) -> str:
    from heli_sym.plots.discretization import discretization_figure

    html, _ = embed_figure(ctx.fig_dir, "discretization", discretization_figure(observer),
                           "Steady-state error of each observer state against the sample time (log-log), explicit "
                           "Euler solid, implicit dashed, Livne-Levant dotted; the legend gives the fitted slope "
                           "beside Levant's order.")
    return html


def section_discretization(ctx: Context) -> dict[str, Any]:
    """The FTDO discretisation study: orders, figure, closed-loop targets, the decision on the default.

    Parameters
    ----------
    ctx : Context
        The build context (``quick``: the study's quick form).

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``; ``data`` holds the study, ``orders`` (:func:`order_rows`),
        ``targets`` (:func:`target_rows`), ``decision`` and ``default``.
    """
    from heli_sym.analysis.discretization import DURATION, SAMPLE_TIMES, discretization_study
    from heli_sym.params import default_gains

    study = ctx.memo("discretization", lambda: discretization_study(quick=ctx.quick))
    obs, closed = study["observer"], study["closed_loop"]
    others = list(closed["ratios_by_method"])
    by_method = {m: target_rows(closed, m) for m in others}
    orders, targets = order_rows(obs), by_method["implicit"]
    # the first method (in FTDO_DISCRETIZATIONS order) that meets every target, else explicit Euler
    decision = next((m for m in others if all(t["met"] for t in by_method[m])), "explicit-euler")
    default = default_gains().ftdo.discretization
    data = {"study": study, "orders": orders, "targets": targets, "targets_by_method": by_method,
            "decision": decision, "default": default,
            "quick": ctx.quick}
    errors: list[str] = []
    quick = (f" <strong>Quick mode:</strong> observer runs of {num(obs['duration_s'])} s instead of "
             f"{num(DURATION)} s and the short closed-loop runs." if ctx.quick else "")
    parts = [f"<p><code>heli_sym.analysis.discretization.discretization_study</code> (<code>heli-sym "
             f"discretization</code>): each observer alone on f(t) = sin t for h = "
             f"{esc(', '.join(num(h * 1e3) for h in SAMPLE_TIMES))} ms, explicit Euler (the default, "
             "<code>[ftdo] discretization = \"explicit-euler\"</code>) against the implicit step "
             "(<code>\"implicit\"</code>: backward Euler, closed form for the first-order observers, 8 Newton steps "
             "for the third-order one) and the Livne-Levant step (<code>\"livne-levant\"</code>: explicit Euler plus "
             "the Taylor terms h^s/s! z_(i+s) of Livne and Levant 2014, Automatica 50(8); for the first-order "
             "observers it is explicit Euler). The implicit step's estimates of the derivatives are its outputs "
             "y_i (linear combinations of its states, exact on polynomials of the observer's order; "
             "<code>heli_sym.control.observers.implicit_outputs</code>), what the law reads. Levant's asymptotic "
             "accuracy with sampling step h is |z_i - f^(i)| ~ "
             "h^(n+1-i) (Levant 2003, Int. J. Control 76(9-10), Theorem 7): the log-log slope of the steady-state "
             f"error against h should be that order (within {DISC_ORDER_TOL:g} here).{quick}</p>"]
    hs = obs["observers"][next(iter(obs["observers"]))]["methods"]["explicit-euler"]["h_ms"]
    rows = []
    for r in orders:
        d = obs["observers"][r["observer"]]["methods"][r["method"]]
        i = r["index"]
        rows.append([esc(r["observer"]), esc(r["method"]), esc(r["state"])]
                    + [esc(num(e, 2)) for e in d["error"][i]]
                    + ["exact" if r["exact"] else esc(num(r["slope"], 3)), esc(r["expected"]),
                       status_badge("pass" if r["agrees"] else "warn")])
    parts.append('<h3 id="discretization-orders">Accuracy orders of the observers alone</h3>')
    parts.append(table(["observer", "method", "estimate"] + [f"h = {num(h)} ms" for h in hs]
                       + ["slope", "Levant's order", "agrees"], rows, cls="numbers"))
    try:
        parts.append(_figure(ctx, obs))
    except Exception as exc:  # noqa: BLE001
        errors.append(f"figure: {error_message(exc)}")
    m = closed["methods"]
    parts.append(f'<h3 id="discretization-targets">Closed loop at h = {num(H * 1e3)} ms (seed {closed["seed"]}): '
                 "the targets</h3>")
    methods = list(m)
    parts.append(table(["metric"] + methods, [
        ["d_2 step-to-step RMS (hover)"] + [esc(num(m[k]["d2_step_rms"], 3)) for k in methods],
        ["hover position RMS error [m]"] + [esc(num(m[k]["hover_position_rms_m"], 4)) for k in methods]]
        + [[f"maneuver chattering index {c} [rad]"] + [esc(num(m[k]["maneuver_chattering"][c], 3)) for k in methods]
           for c in T2_COLS]
        + [[f"the same over the smooth segments {c} [rad]"]
           + [esc(num(m[k]["maneuver_chattering_smooth_segments"][c], 3)) for k in methods] for c in T2_COLS]
        + [[f"the same, smooth segments, no disturbance {c} [rad]"]
           + [esc(num(m[k]["maneuver_chattering_smooth_no_disturbance"][c], 3)) for k in methods] for c in T2_COLS],
        cls="numbers"))
    parts.append(table(["method", "target", "measured", "required", "met"],
                       [[esc(k), esc(t["name"]), esc(num(t["value"], 4)), esc(t["target"]),
                         status_badge("pass" if t["met"] else "warn")] for k in others for t in by_method[k]],
                       cls="numbers"))
    met = ", ".join(f"{k} {sum(t['met'] for t in by_method[k])}" for k in others)
    parts.append(f'<p id="discretization-decision"><strong>Decision on the default:</strong> targets met of '
                 f"{len(targets)}: {esc(met)}, so the study's choice is <code>{esc(decision)}</code>; heli-sym's "
                 f"default gain set uses <code>{esc(default)}</code>"
                 + (" (consistent)." if decision == default else " (<strong>not</strong> what the study implies).")
                 + "</p>")
    rb = closed["ratios_by_method"]
    smooth = {k: rb[k]["maneuver_chattering_smooth_segments_explicit_over_method"] for k in others}
    calm = {k: rb[k]["maneuver_chattering_smooth_no_disturbance_explicit_over_method"] for k in others}
    if all(isinstance(v, float) and math.isfinite(v) for d in smooth.values() for v in d.values()):
        parts.append("<p>Over the reference's smooth segments only (the maneuver less 1 s either side of each "
                     "derivative jump of reference (51), where the response is the same for every discretisation), "
                     "the chattering ratios explicit / method are "
                     + esc("; ".join(f"{k}: " + ", ".join(f"{c} {num(smooth[k][c], 3)}" for c in T2_COLS)
                                     for k in others))
                     + ", and with the disturbance off (what is left is then the observers' own chattering and the "
                     "index's floor on a smooth input) "
                     + esc("; ".join(f"{k}: " + ", ".join(f"{c} {num(calm[k][c], 3)}" for c in T2_COLS)
                                     for k in others)) + ".</p>")
    else:
        parts.append("<p>The quick maneuver has no stretch of 1 s clear of the reference's derivative jumps, so the "
                     "smooth-segment chattering ratios are computed in the full report only.</p>")
    return {"html": "\n".join(parts), "data": data, "errors": errors}
