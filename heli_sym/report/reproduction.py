"""The reproduction study in the report: the causes of the Tables 1-2 findings, measured.

:func:`report_study` runs :func:`heli_sym.analysis.reproduce.reproduce` (flights cached on
disk, so a rebuild is cheap) on a small space: the full report on the study's
``--quick`` space (:data:`heli_sym.analysis.reproduce_space` quick options of
``heli_sym/data/reproduce.toml``); ``report --quick`` on a tiny one -- the assumptions
:data:`TINY_ASSUMPTIONS` with their quick options, the seeds :data:`TINY_SEEDS`, the
quick maneuver duration.

:func:`study_causes` turns the study's attribution into the causes of one finding (a
column of Table 1 or 2): the assumptions the best set changes, ranked by their effect
on that column's distance, each with the measured numbers (the column's distance
under the default, with only that assumption applied, and the finding's cells under
the default and the best set).  :func:`study_html` shows default against best (per
cell), the figures and the honest conclusions (cells no hypothesis reproduces,
contradictory cells).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
from typing import Any, Mapping

from heli_sym.report.constants import QUICK_DURATIONS
from heli_sym.report.context import Context
from heli_sym.report.figures import embed_figure
from heli_sym.report.markup import esc, num, table
from heli_sym.wording import counted

__all__ = ["TINY_ASSUMPTIONS", "TINY_SEEDS", "MIN_CAUSE", "RUNTIME_KEYS", "report_space", "report_study",
           "study_causes", "study_figures", "study_html"]

#: Assumptions of the ``report --quick`` study (each with its quick options): 2 x 2 = 4 hypotheses.
TINY_ASSUMPTIONS = ("initial", "lambda")
#: Seeds of the ``report --quick`` study.
TINY_SEEDS = (0,)
#: A cause must change its column's distance (mean |log10 ratio|) by at least this much to be named.
MIN_CAUSE = 0.01
#: Keys of the study's result that depend on the machine or the cache (kept in provenance.timings).
RUNTIME_KEYS = ("flights", "timing")


def report_space(quick: bool) -> Any:
    """The hypothesis space of the report's study.

    Parameters
    ----------
    quick : bool
        The tiny space of ``report --quick`` instead of the study's quick space.

    Returns
    -------
    heli_sym.analysis.reproduce_space.Space
    """
    from heli_sym.analysis.reproduce_space import load_space

    sp = load_space(quick=True)
    if not quick:
        return sp
    keep = tuple(a for a in sp.assumptions if a.name in TINY_ASSUMPTIONS)
    return dataclasses.replace(sp, source=f"{sp.source} (report --quick: {', '.join(TINY_ASSUMPTIONS)}, seeds "
                                          f"{list(TINY_SEEDS)}, {QUICK_DURATIONS['maneuver']:g} s)",
                               scenario=sp.scenario.with_duration(QUICK_DURATIONS["maneuver"]), seeds=TINY_SEEDS,
                               assumptions=keep)


class _Lines(io.TextIOBase):
    """A text stream passing each complete line to a callback (the study's stage lines to the progress)."""

    def __init__(self, sink: Any) -> None:
        self.sink, self.buf = sink, ""

    def write(self, s: str) -> int:
        self.buf += s
        while "\n" in self.buf:
            line, self.buf = self.buf.split("\n", 1)
            if line.strip():
                self.sink(line.strip())
        return len(s)


def report_study(ctx: Context) -> dict[str, Any]:
    """The study of the report (memoised in the context; its stage lines go to the progress lines).

    Parameters
    ----------
    ctx : Context
        The build context (``quick`` picks the space).

    Returns
    -------
    dict
        What :func:`heli_sym.analysis.reproduce.reproduce` returns, without :data:`RUNTIME_KEYS`
        (those are written to ``ctx.timings["reproduce.*"]``).
    """
    def run() -> dict[str, Any]:
        from heli_sym.analysis.reproduce import reproduce

        with contextlib.redirect_stderr(_Lines(ctx.report)):
            res = reproduce(report_space(ctx.quick), workers=1 if ctx.quick else 2, progress=False)
        for k in RUNTIME_KEYS:
            ctx.timings[f"reproduce.{k}"] = res.get(k)
        return {k: v for k, v in res.items() if k not in RUNTIME_KEYS}
    return ctx.memo("reproduce", run)


def _cell_text(c: Mapping[str, Any]) -> str:
    return "diverged" if c["reproduced"] is None else num(c["reproduced"], 3)


def study_causes(study: Mapping[str, Any], table_key: str, column: str,
                 controllers: list[str]) -> list[dict[str, Any]]:
    """The measured causes of a finding in one column, from the study, main cause first.

    Parameters
    ----------
    study : mapping
        :func:`report_study`'s result.
    table_key : str
        ``"table1"`` or ``"table2"``.
    column : str
        The column (``x`` ... ``psi``, ``col`` ... ``ped``).
    controllers : list of str
        The controllers the finding names (their cells are quoted).

    Returns
    -------
    list of dict
        ``{"effect", "text", "source", "assumption", "option", "column_text", "cells"}`` (``text`` is
        ``column_text``, the column's verdict, followed by the named controllers' ``cells``:
        ``{name: {"default", "best", "printed"}}``, as text); ``effect`` is the mean of the
        column distance gained when the assumption alone is applied to the default and lost
        when it alone is reverted from the best set (log10 units); causes below
        :data:`MIN_CAUSE` are left out.  When none is left, one entry says that no
        assumption of the space moves the column (effect 0).
    """
    col_key = f"{table_key}.{column}"
    att = (study.get("best") or {}).get("attribution") or {}
    ranked = (att.get("ranked_causes") or {}).get(col_key, [])
    d0 = study["default"]["columns"].get(col_key)
    b = study["best"]["columns"].get(col_key)
    cells = {(c["controller"]): (c, cb) for c, cb in zip(study["default"]["cells"], study["best"]["cells"])
             if c["table"] == table_key and c["column"] == column}
    quoted = "; ".join(f"{n} {_cell_text(cells[n][0])} -> {_cell_text(cells[n][1])} (printed {num(cells[n][0]['printed'], 3)})"
                       for n in controllers if n in cells)
    named = {n: {"default": _cell_text(cells[n][0]), "best": _cell_text(cells[n][1]),
                 "printed": num(cells[n][0]["printed"], 3)} for n in controllers if n in cells}
    out = []
    for c in ranked:
        if c["effect"] < MIN_CAUSE:
            continue
        a = att["assumptions"][c["assumption"]]
        alone = a["applied_alone"]["columns"][col_key]
        rev = a["reverted"]["columns"][col_key]
        what = (f"the unstated '{c['assumption']}' taken as '{c['option']}' instead of heli-sym's "
                f"'{a['default_option']}': applied alone it brings the {column} column from "
                f"{num(d0, 3)} to {num(alone, 3)} (mean |log10 reproduced/printed| over the three "
                f"controllers), reverted from the best set it goes from {num(b, 3)} to {num(rev, 3)}")
        out.append({"effect": float(c["effect"]), "assumption": c["assumption"], "option": c["option"],
                    "source": "reproduction study: attribution of the best set", "column_text": what,
                    "cells": named, "text": what + (f"; default -> best: {quoted}" if quoted else "")})
    if not out:
        what = (f"no assumption of the study's space moves the {column} column by {MIN_CAUSE:g} or more "
                f"(distance {num(d0, 3)} default, {num(b, 3)} best)")
        out.append({"effect": 0.0, "assumption": None, "option": None,
                    "source": "reproduction study: attribution of the best set", "column_text": what,
                    "cells": named, "text": what + (f"; default -> best: {quoted}" if quoted else "")})
    return out


def study_figures(ctx: Context, study: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Write the study's figures (distances, per-cell ratio heat map) as PNG and SVG into the figure folder.

    Parameters
    ----------
    ctx : Context
        The build context (its figure folder).
    study : mapping
        :func:`report_study`'s result.

    Returns
    -------
    list of dict
        ``{"name", "png", "svg", "caption", "html"}`` per figure (``html``: the embedded figure).
    """
    from heli_sym.plots.reproduce import reproduce_figures

    captions = {"reproduce_ratios": "Per cell of Tables 1-2, reproduced / printed (log colour scale) for the default "
                                    "and the best hypothesis of the study; grey: diverged.",
                "reproduce_distance": "Distance (mean |log10 reproduced/printed| over the 24 cells) of every "
                                      "evaluated hypothesis, named by what it changes; green best, red default."}
    out = []
    figs = reproduce_figures(study)
    for name in ("reproduce_ratios", "reproduce_distance"):
        html, rec = embed_figure(ctx.fig_dir, name, figs[name], captions[name])
        out.append({**rec, "html": html})
    return out


def _ratio(c: Mapping[str, Any]) -> str:
    if c["ratio"] is None:
        return '<span class="err">diverged</span>'
    far = not 0.5 <= c["ratio"] <= 2.0
    txt = esc(num(c["ratio"], 3))
    return f'<span class="far-mark">{txt}</span>' if far else txt


def study_html(study: Mapping[str, Any], figures: list[dict[str, Any]], quick: bool) -> str:
    """HTML of the study: default vs best, assumptions, cells, figures and the conclusions.

    Parameters
    ----------
    study : mapping
        :func:`report_study`'s result.
    figures : list of dict
        :func:`study_figures`' entries.
    quick : bool
        Whether it is the tiny study of ``report --quick``.

    Returns
    -------
    str
    """
    d, b = study["default"], study["best"]
    parts = ['<h3 id="reproduction">Reproduction study: which unstated assumptions reproduce the tables</h3>']
    note = (" <strong>Quick mode:</strong> a tiny study (short flights, one seed); its numbers only show the "
            "machinery." if quick else "")
    parts.append(f"<p><code>heli_sym.analysis.reproduce</code> on <code>{esc(study['space'])}</code>: "
                 f"{counted(len(study['hypotheses']), 'hypothesis')} ({esc(study['search'])}), each flown for CSMC, ENDO-SMC "
                 f"and SMC over seeds {esc(', '.join(map(str, study['seeds'])))}, {esc(num(study['duration']))} s "
                 f"{esc(study['scenario'])}; a cell is the mean over the seeds. Distance: mean |log10(reproduced / "
                 f"printed)| over the 24 cells (0.301 = a factor 2 on every cell). Flights are cached on disk.{note}</p>")
    parts.append(f"<p><strong>Default</strong> (heli-sym's conventions): distance {esc(num(d['distance'], 3))}. "
                 f"<strong>Best</strong>: distance {esc(num(b['distance'], 3))}"
                 + (f" ({esc(num(b['distance'] / d['distance'], 3))} of the default's)." if d["distance"] > 0 else ".")
                 + "</p>")
    rows = []
    for name, a in study["assumptions"].items():
        changed = b["assumptions"][name] != d["assumptions"][name]
        best = f"<strong>{esc(b['assumptions'][name])}</strong>" if changed else esc(b["assumptions"][name])
        rows.append([f"<code>{esc(name)}</code>", esc(", ".join(a["options"])), esc(d["assumptions"][name]), best,
                     esc(a["justification"])])
    parts.append(table(["assumption", "options", "default", "best", "why it is open (the paper's text)"], rows))
    rows = []
    for cd, cb in zip(d["cells"], b["cells"]):
        rows.append([esc(cd["table"]), esc(cd["controller"]), esc(cd["column"]), esc(num(cd["printed"], 3)),
                     esc(_cell_text(cd)), _ratio(cd), esc(_cell_text(cb)), _ratio(cb)])
    parts.append(table(["table", "controller", "column", "printed", "default", "ratio", "best", "ratio"], rows,
                       cls="numbers"))
    for f in figures:
        parts.append(f["html"])
    c = study["conclusions"]
    parts.append('<h4 id="reproduction-conclusions">What the study concludes</h4>')
    if c["unreproduced"]:
        parts.append(f"<p>{len(c['unreproduced'])} of {len(d['cells'])} cells are not reproduced within a factor 2 "
                     "by any evaluated hypothesis:</p><ul>"
                     + "".join(f"<li>{esc(u['message'])}</li>" for u in c["unreproduced"]) + "</ul>")
    else:
        parts.append("<p>Every cell is reproduced within a factor 2 by some evaluated hypothesis.</p>")
    if c["contradictions"]:
        parts.append("<p>Cells that demand contradictory assumptions (no single reading of the paper gives both):"
                     "</p><ul>" + "".join(f"<li>{esc(x['message'])}</li>" for x in c["contradictions"]) + "</ul>")
    else:
        parts.append("<p>No two cells demand contradictory options of one assumption (each by more than a "
                     "factor 2).</p>")
    return "\n".join(parts)

