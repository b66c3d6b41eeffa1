"""Section 1 of the report: every verdict, the paper's first, computed from the other sections' data."""

from __future__ import annotations

from typing import Any

from heli_sym.report.context import Context
from heli_sym.report.markup import esc, num, slug, table, verdict_badge
from heli_sym.report.verdicts import STATUSES, compute_verdicts, summarize

__all__ = ["section_summary", "GROUPS"]

#: (verdict-id prefix, heading) of the groups of paper verdicts, in page order.
GROUPS = (
    ("claim.", "Printed equations (2)-(9) and section 2.2 against the derivation"),
    ("proof.", "Stability proof"),
    ("ftdo.", "Observer premises"),
    ("gains_printed", "Printed gains"),
    ("reference", "References"),
    ("", "Closed-loop claims and Tables 1-2"),
)


def _group(vid: str) -> int:
    return next(i for i, (p, _) in enumerate(GROUPS) if vid.startswith(p))


def _rows(verdicts: list[dict[str, Any]]) -> tuple[list[list[str]], list[str], list[str]]:
    rows, ids, attrs = [], [], []
    for v in verdicts:
        rows.append([esc(v["title"]), verdict_badge(v["kind"], v["status"]), esc(v["detail"]),
                     f'<a href="{esc(v["evidence"])}">evidence</a>'])
        ids.append(f"summary-{slug(v['id'])}")
        attrs.append(f'data-kind="{esc(v["kind"])}" data-status="{esc(v["status"])}"')
    return rows, ids, attrs


#: Characters of a finding's reason shown at a glance (its first clause, cut at a word).
GLANCE_CHARS = 160


def _first_clause(detail: str) -> str:
    """The reason of a verdict up to its first ``;``, at most :data:`GLANCE_CHARS` characters (cut at a word)."""
    text = detail.split("; ")[0].strip()
    if len(text) <= GLANCE_CHARS:
        return text
    return text[:GLANCE_CHARS].rsplit(" ", 1)[0].rstrip(",:") + " ..."


def _glance(verdicts: list[dict[str, Any]]) -> str:
    """The findings that do not hold (or could not be checked) and heli-sym's checks that do not pass, one line each."""
    items = []
    for kind, keep, label, none in (("paper", ("fails", "deviates", "not-checkable"), "In the paper",
                                     "every finding holds"),
                                    ("heli-sym", ("fail", "warn"), "In heli-sym", "every check passes")):
        chosen = sorted((v for v in verdicts if v["kind"] == kind and v["status"] in keep),
                        key=lambda v: keep.index(v["status"]))
        if not chosen:
            items.append(f"<li><strong>{label}</strong>: {none}.</li>")
            continue
        lines = "".join(f'<li>{verdict_badge(kind, v["status"])} <a href="#summary-{slug(v["id"])}">{esc(v["title"])}'
                        "</a>" + (f' &mdash; <span class="muted">{esc(_first_clause(v["detail"]))}</span>'
                                  if v["detail"].strip() else "") + "</li>" for v in chosen)
        items.append(f"<li><strong>{label}</strong> ({len(chosen)}):<ul>{lines}</ul></li>")
    return '<div class="glance" id="summary-glance"><h3>At a glance</h3><ul>' + "".join(items) + "</ul></div>"


def section_summary(ctx: Context) -> dict[str, Any]:
    """Section 1: the counts of every verdict, the paper's findings by topic, heli-sym's non-passing checks.

    Parameters
    ----------
    ctx : Context
        The build context.

    Returns
    -------
    dict
        ``{"html", "data", "errors"}``; ``data`` holds ``verdicts`` and ``summary``
        (``{kind: {status: count}}``, the counts of ``verdicts``).
    """
    verdicts = compute_verdicts(ctx.sections, ctx.quick)
    counts = summarize(verdicts)
    boxes = []
    for kind, statuses in STATUSES.items():
        label = "The paper (findings)" if kind == "paper" else "heli-sym (its own checks)"
        cells = " ".join(f'<span class="count" id="count-{kind}-{s}">{verdict_badge(kind, s)} '
                         f'<strong>{counts[kind][s]}</strong></span>' for s in statuses)
        boxes.append(f'<div class="countbox kind-{kind}"><p class="kindlabel">{label}</p><p>{cells}</p></div>')
    head = ('<div class="counts">' + "".join(boxes) + "</div>"
            + '<p class="counts-note">Section errors: <strong><span id="n-section-errors">{n_section_errors}'
              "</span></strong>. A flag badge is a finding about the paper (its equations, gains, proof, tables); "
              "a square badge is a check of heli-sym itself (default gains, completed runs, generated code). "
              "Only heli-sym failures and section errors make <code>heli-sym report</code> exit 1.</p>"
            + ("<p class=\"warnbox\"><strong>Quick mode</strong>: short runs "
               f"(hover {num(ctx.durations['hover'])} s, maneuver {num(ctx.durations['maneuver'])} s); "
               "simulation verdicts are a first look only.</p>" if ctx.quick else ""))
    paper = [v for v in verdicts if v["kind"] == "paper"]
    parts = [head, _glance(verdicts), '<h3 id="summary-paper">Findings about the paper</h3>']
    for i, (_, heading) in enumerate(GROUPS):
        vs = [v for v in paper if _group(v["id"]) == i]
        if not vs:
            continue
        n = {s: sum(v["status"] == s for v in vs) for s in STATUSES["paper"]}
        parts.append(f"<h4>{esc(heading)} <small class=\"muted\">("
                     + ", ".join(f"{x} {k}" for k, x in n.items() if x) + ")</small></h4>")
        rows, ids, attrs = _rows(vs)
        parts.append(table(["claim", "verdict", "why (computed)", "evidence"], rows, cls="summary",
                           row_ids=ids, row_attrs=attrs))
    mine = [v for v in verdicts if v["kind"] == "heli-sym"]
    bad = [v for v in mine if v["status"] != "pass"]
    good = [v for v in mine if v["status"] == "pass"]
    parts.append('<h3 id="summary-heli-sym">Checks of heli-sym itself</h3>')
    if bad:
        rows, ids, attrs = _rows(bad)
        parts.append(table(["check", "status", "detail", "evidence"], rows, cls="summary heli", row_ids=ids,
                           row_attrs=attrs))
    else:
        parts.append("<p>Every check of heli-sym passes.</p>")
    if good:
        rows, ids, attrs = _rows(good)
        parts.append(f"<details><summary>{len(good)} passing checks of heli-sym</summary>"
                     + table(["check", "status", "detail", "evidence"], rows, cls="summary heli", row_ids=ids,
                             row_attrs=attrs) + "</details>")
    return {"html": "\n".join(parts), "data": {"verdicts": verdicts, "summary": counts}, "errors": []}
