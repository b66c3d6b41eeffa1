"""Section 2 of the report: the derivation -- key formulas (MathML), claims, relative degree, pages."""

from __future__ import annotations

import hashlib
from typing import Any

from heli_sym.report.context import Context, error_message
from heli_sym.report.markdown_html import latex_to_mathml, markdown_to_html
from heli_sym.report.markup import esc, slug, table, verdict_badge
from heli_sym.report.verdicts import claim_verdict

__all__ = ["section_derivations"]


def _mathml(expr: Any) -> str:
    """Display MathML of a closed form, by the derivation pages' own route (their LaTeX names, then latex2mathml)."""
    from heli_sym.report.derivations import formula_latex

    return latex_to_mathml(formula_latex(expr), display=True)


def _key_formulas(der: Any) -> list[tuple[str, str, Any]]:
    """(key, description, sympy expression) of the formulas shown in MathML."""
    import sympy as sp

    from heli_sym.model.plant import derived_Pi_sympy

    s = der.sympy_forms
    _, _, Pi = derived_Pi_sympy()
    dc = s["d_channels"]
    out = [
        ("Pi", "derived attitude kinematics Pi(Theta), Theta_dot = Pi Omega (eq. 2)", Pi),
        ("body_f_p", "R^T f_p, the drift of P^(4) in the body frame (eq. 6)", s["body_f_p"]),
        ("K", "K(T_m), input matrix of P^(4) = f_p - (1/m) R K(T_m) [tau~_phi, tau~_theta, T~_m] (eq. 5-6)", s["K"]),
        ("f_psi", "f_psi, the drift of psi_ddot (eq. 7)", s["f_psi"]),
        ("g_psi", "g_psi, the input row of psi_ddot (eq. 7)", s["g_psi"]),
        ("d1", "d_1, mismatched disturbance channel of P_ddot (eq. 8-9)", dc["d1"]),
        ("body_d2", "R^T d_2, matched disturbance channel of P^(4), body frame (eq. 8-9)", s["body_d2"]),
        ("d3", "d_3, disturbance channel of psi_ddot (eq. 9)", dc["d3"]),
        ("decoupling_det", "det D(X) of the decoupling matrix of the extended system", s["decoupling_det"]),
    ]
    return [(k, d, e if not isinstance(e, sp.MatrixBase) else sp.Matrix(e)) for k, d, e in out]


#: A formula whose MathML is longer than this is folded (about three screen lines).
_FOLD_CHARS = 6000


def _size(expr: Any) -> str:
    import sympy as sp

    if isinstance(expr, sp.MatrixBase):
        return f"{expr.shape[0]} x {expr.shape[1]} matrix, {sp.count_ops(expr)} operations"
    return f"{sp.count_ops(expr)} operations"


def _det_cell(det: str | None) -> str:
    """det D as inline MathML (the sympy string when it does not parse back)."""
    import sympy as sp

    from heli_sym.report.derivations import formula_latex

    if not det:
        return "-"
    try:
        return latex_to_mathml(formula_latex(sp.sympify(det)))
    except (sp.SympifyError, TypeError, ValueError, SyntaxError):
        return f"<code>{esc(det)}</code>"


def _page_summary(name: str, text: str) -> str:
    """'01_model.md: <first heading>' of a derivation page."""
    title = next((ln.lstrip("#").strip() for ln in text.splitlines() if ln.startswith("#")), name)
    return f"{title} ({name}, {text.count('$$') // 2} displayed formulas)"


def section_derivations(ctx: Context) -> dict[str, Any]:
    """Section 2: the derivation -- key formulas (MathML), claims, relative degree, derivation pages.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``.
    """
    import sympy as sp

    der = ctx.derivation()
    errors: list[str] = []
    claims = [c.to_dict() for c in der.claims]
    rd = {k: v.to_dict() for k, v in der.relative_degree.items()}
    formulas = {}
    rows = []
    for key, desc, expr in _key_formulas(der):
        formulas[key] = {"description": desc, "sympy": sp.sstr(expr)}
        ml = _mathml(expr)
        if len(ml) > _FOLD_CHARS:  # a long closed form: folded under its description
            ml = (f"<details><summary>show the closed form ({esc(_size(expr))})</summary>"
                  f'<div class="math-block">{ml}</div></details>')
        rows.append([f"<code>{esc(key)}</code><br><small>{esc(desc)}</small>", ml])
    formulas["singular_set"] = {"description": "where the decoupling matrix is singular",
                                "sympy": "; ".join(der.sympy_forms.get("singular_set", []))}
    parts = ['<h3 id="key-formulas">Key formulas (derived)</h3>',
             "<p>Closed forms computed by heli-sym (sympy; its LaTeX with the derivation pages' symbol names, shown as "
             "MathML). "
             f"The decoupling matrix is singular where {esc(formulas['singular_set']['sympy'])}.</p>",
             table(["formula", "derived form"], rows, cls="formulas")]
    parts.append('<h3 id="claims">Printed equations vs the derivation</h3>')
    parts.append(table(["id", "claim", "status", "detail"],
                        [[f"<code>{esc(c['id'])}</code>", esc(c["title"]), verdict_badge("paper", claim_verdict(c)["status"]), esc(c["detail"])]
                         for c in claims], cls="checks", row_ids=[slug(c["id"]) for c in claims]))
    parts.append('<h3 id="relative-degree">Relative degree and zero dynamics</h3>')
    parts.append(table(["model", "n", "relative degrees", "total r", "n - r (zero dynamics)", "decoupling rank",
                         "vector relative degree", "det D"],
                        [[esc(v["model"]), esc(v["n"]), esc(", ".join(map(str, v["degrees"]))), esc(v["total"]),
                          esc(v["zero_dynamics_dim"]), esc("{}-{}".format(*v["decoupling_rank"])),
                          esc("defined" if v["well_defined"] else "not defined"),
                          _det_cell(v["decoupling_det"])] for v in rd.values()]))
    pages: dict[str, str] = {}
    try:
        from heli_sym.report.derivations import render as render_pages

        pages = render_pages(der)
    except Exception as exc:  # noqa: BLE001 - shown in the section
        errors.append(f"derivation pages: {error_message(exc)}")
    if pages:
        link_map = {name: f"deriv-{slug(name.rsplit('.', 1)[0])}" for name in pages}
        parts.append('<h3 id="derivation-pages">Derivation, step by step</h3>')
        parts.append("<p>The pages of <code>heli-sym derive</code> (the <code>derivations/</code> folder), each "
                     "folded: open one to read its steps.</p>")
        for name, text in pages.items():
            parts.append(f'<details class="page" id="{esc(link_map[name])}"><summary>{esc(_page_summary(name, text))}'
                         f'</summary><article class="mdpage">'
                         f"{markdown_to_html(text, link_map, heading_offset=3)}</article></details>")
    data = {"claims": claims, "relative_degree": rd, "formulas": formulas,
            "pages": {n: hashlib.sha256(t.encode()).hexdigest() for n, t in pages.items()}}
    return {"html": "\n".join(parts), "data": data, "errors": errors}
