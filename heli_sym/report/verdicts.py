"""The report's verdicts: one model for every finding about the paper and every check of heli-sym.

Every verdict is ``{"id", "kind", "status", "title", "detail", "evidence"}``:

``kind = "paper"``
    A finding about the paper (its printed equations, gains, proof, tables, claims);
    ``status`` is one of :data:`PAPER_STATUSES` (holds / deviates / fails / not-checkable).
``kind = "heli-sym"``
    A check of heli-sym itself (its default gains, completed runs, generated code);
    ``status`` is one of :data:`HELI_SYM_STATUSES` (pass / warn / fail).

:func:`compute_verdicts` computes the list from the ``data`` of the built sections -- never typed
in -- and gives the same list from the live data and from ``verification.json``;
:func:`summarize` counts it (``{kind: {status: count}}``).  :func:`claim_verdict` is the one rule
turning a derivation claim into a paper verdict: ``heli-sym derive --json`` and the report use it,
so a claim has the same status in both.  :func:`check_verdict` classifies a check of ``verify``.
"""

from __future__ import annotations

from typing import Any

from heli_sym.report.constants import (CHATTER_FLOOR, DURATIONS, SWITCHING_CONTROLLERS, T1_COLS, T2_COLS,
                                       TRACKING_TOL, TRACKING_WINDOW)
from heli_sym.report.jsonable import canonical
from heli_sym.report.markup import num, slug
from heli_sym.report.outline import NUMBER, TITLES
from heli_sym.wording import counted

__all__ = ["PAPER_STATUSES", "HELI_SYM_STATUSES", "STATUSES", "KINDS", "GAIN_CONDITION_PREFIXES", "claim_status",
           "claim_verdict", "check_verdict", "compute_verdicts", "summarize", "make_verdict", "RATIO_LIMIT"]

#: Statuses of a finding about the paper.
PAPER_STATUSES = ("holds", "deviates", "fails", "not-checkable")
#: Statuses of a check of heli-sym itself.
HELI_SYM_STATUSES = ("pass", "warn", "fail")
#: The two kinds of verdict.
KINDS = ("paper", "heli-sym")
#: ``{kind: statuses}``.
STATUSES = {"paper": PAPER_STATUSES, "heli-sym": HELI_SYM_STATUSES}
#: A reproduced table cell farther than this factor from the printed one is marked.
RATIO_LIMIT = 2.0

#: Check ids that are conditions on a gain set (used by the printed-gains verdict).
GAIN_CONDITION_PREFIXES = ("surface.", "hurwitz.", "csmc.", "smc.", "endo.", "ftdo.", "mpc.")
#: Check ids of ``verify`` that are findings about the paper whatever the gain set.
_PAPER_CHECK_PREFIXES = ("claim.", "proof.", "reference.")
_CHECK_TO_PAPER = {"pass": "holds", "warn": "deviates", "fail": "fails"}


def make_verdict(vid: str, kind: str, status: str, title: str, detail: str, evidence: str) -> dict[str, Any]:
    """One verdict, checked against the vocabulary of its kind.

    Parameters
    ----------
    vid : str
        Unique id (a derivation claim keeps its check id, e.g. ``claim.eq2.Pi``).
    kind : str
        ``"paper"`` or ``"heli-sym"``.
    status : str
        One of ``STATUSES[kind]``.
    title : str
        What is claimed or checked, one line.
    detail : str
        Why this status, computed.
    evidence : str
        In-page anchor (``#...``) of the evidence.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        Unknown kind or a status outside the kind's vocabulary.
    """
    if kind not in STATUSES or status not in STATUSES[kind]:
        raise ValueError(f"verdict {vid!r}: status {status!r} is not one of {STATUSES.get(kind)} of kind {kind!r}")
    return {"id": vid, "kind": kind, "status": status, "title": title, "detail": detail, "evidence": evidence}


def claim_status(c: dict[str, Any]) -> str:
    """The computed check status of a claim: a paper finding that ``verify`` reports as ``warn`` is its ``fail``.

    Parameters
    ----------
    c : dict
        A check (``status``, optional ``data.claim_status``).

    Returns
    -------
    str
        ``pass``, ``warn`` or ``fail``.
    """
    return (c.get("data") or {}).get("claim_status", c["status"])


def _strip_paper(detail: str) -> str:
    return detail[len("paper: "):] if detail.startswith("paper: ") else detail


def claim_verdict(c: dict[str, Any], evidence: str | None = None) -> dict[str, Any]:
    """The paper verdict of one derivation claim (``heli-sym derive`` and the report share this rule).

    Parameters
    ----------
    c : dict
        A claim check (``id``, ``title``, ``status``, ``detail``, optional ``data``).
    evidence : str, optional
        Anchor; default the claim's row of the derivation section.

    Returns
    -------
    dict
        A ``paper`` verdict: pass -> holds, warn -> deviates, fail -> fails.
    """
    return make_verdict(c["id"], "paper", _CHECK_TO_PAPER[claim_status(c)], c["title"], _strip_paper(c["detail"]),
                        evidence or f"#{slug(c['id'])}")


def check_verdict(gain_set: str, c: dict[str, Any]) -> dict[str, Any]:
    """A check of ``verify`` as a verdict: about the paper or about heli-sym.

    The printed gains, the claims, the proof bounds, the references and every check ``verify``
    marks ``paper:`` are findings about the paper; the other checks of heli-sym's gain sets are
    checks of heli-sym.

    Parameters
    ----------
    gain_set : str
        The gain set checked (``paper-printed`` is the paper's).
    c : dict
        The check (``id``, ``title``, ``status``, ``detail``).

    Returns
    -------
    dict
        The verdict, id ``<gain set>:<check id>``, evidence the row of the conditions table.
    """
    vid, ev = f"{gain_set}:{c['id']}", f"#cond-{slug(c['id'])}"
    paper = (gain_set == "paper-printed" or c["id"].startswith(_PAPER_CHECK_PREFIXES)
             or c["detail"].startswith("paper: "))
    if paper:
        return make_verdict(vid, "paper", _CHECK_TO_PAPER[claim_status(c)], c["title"], _strip_paper(c["detail"]), ev)
    return make_verdict(vid, "heli-sym", c["status"], c["title"], c["detail"], ev)


def summarize(verdicts: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """``{kind: {status: count}}`` of a verdict list (every status of every kind, zeros included).

    Parameters
    ----------
    verdicts : list of dict

    Returns
    -------
    dict
    """
    return {k: {s: sum(v["kind"] == k and v["status"] == s for v in verdicts) for s in st}
            for k, st in STATUSES.items()}


def _sec(sections: dict[str, Any], sid: str) -> tuple[dict[str, Any] | None, str]:
    s = sections.get(sid)
    if s is None:
        return None, f"section {NUMBER[sid]} ({TITLES[sid]}) was not built"
    if s["status"] == "error":
        return None, f"section {NUMBER[sid]} failed: {s['errors'][0]}"
    return s["data"], ""


def _v(vid: str, claim: str, verdict: str, reason: str, evidence: str, checks: list[str] | None = None) -> dict:
    return make_verdict(vid, "paper", verdict, claim, reason, evidence)


def _heli_sym(sections: dict[str, Any]) -> list[dict[str, Any]]:
    """The checks of heli-sym itself: default gains, completed runs, generated code."""
    out: list[dict[str, Any]] = []
    cond = (sections.get("conditions") or {}).get("data") or {}
    r = (cond.get("verify") or {}).get("default")
    for c in (r or {}).get("checks", []):
        v = check_verdict("default", c)
        if v["kind"] == "heli-sym":
            out.append(v)
    sim = (sections.get("simulations") or {}).get("data") or {}
    for sc, d in (sim.get("scenarios") or {}).items():
        for n, m in (d.get("controllers") or {}).items():
            ok = "diverged" not in m
            out.append(make_verdict(f"run:{sc}.{n}", "heli-sym", "pass" if ok else "fail",
                                    f"{sc} run of {n} completes", "completed" if ok else m["diverged"],
                                    "#sec-simulations"))
    out += _discretization(sections)
    cg = (sections.get("codegen") or {}).get("data") or {}
    eq = cg.get("equivalence") or {}
    for n, v in (eq.get("controllers") or {}).items():
        out.append(make_verdict(f"codegen:{n}", "heli-sym", v["status"], f"compiled C equals CasADi VM ({n})",
                                v["detail"], "#equivalence"))
    if eq.get("available") is False:
        out.append(make_verdict("codegen:compiled-vs-vm", "heli-sym", "warn", "compiled C equals CasADi VM",
                                f"not checked: {eq.get('reason')}", "#equivalence"))
    fl = cg.get("float_closed_loop") or {}
    if fl:
        out.append(make_verdict("codegen-float:closed-loop", "heli-sym", fl["status"] if fl.get("available") else "warn",
                                "the float32 controller flies the maneuver like the double one (difference <= 1 % "
                                "of the RMS error)", fl.get("detail") or f"not checked: {fl.get('reason')}",
                                "#float32"))
    mcu = cg.get("mcu") or {}
    if mcu:
        out.append(make_verdict("codegen-mcu:csmc", "heli-sym", mcu["status"] if mcu.get("available") else "warn",
                                "the float CSMC builds for a Cortex-M4F within 64 KiB of flash and 4 KiB of stack",
                                mcu.get("detail") or f"not built: {mcu.get('reason')}", "#mcu"))
    exp = cg.get("export") or {}
    if "error" in exp:
        out.append(make_verdict("codegen-export", "heli-sym", "fail", "the C99 export builds and passes its C test",
                                exp["error"], "#export"))
    else:
        for n, e in exp.items():
            out.append(make_verdict(f"codegen-export:{n}", "heli-sym", e["c_test"]["status"],
                                    f"exported C99 of {n} passes its C test", e["c_test"]["detail"], "#export"))
    return out


def _discretization(sections: dict[str, Any]) -> list[dict[str, Any]]:
    """The FTDO discretisation study's checks: accuracy orders, the closed-loop targets, the default."""
    d = (sections.get("discretization") or {}).get("data") or {}
    if not d.get("orders"):
        return []
    off = [f"{r['observer']} {r['method']} {r['state']}: slope {num(r['slope'], 3)}, order {r['expected']}"
           for r in d["orders"] if not r["agrees"]]
    n = len(d["orders"])
    out = [make_verdict("discretization.orders", "heli-sym", "warn" if off else "pass",
                        "the discretised FTDOs keep Levant's asymptotic accuracy orders (log-log slopes)",
                        f"{n - len(off)} of {n} observer states agree (exact or slope within the tolerance)"
                        + (f"; off: {'; '.join(off)}" if off else ""), "#discretization-orders")]
    t = d["targets"]
    missed = [x for x in t if not x["met"]]
    out.append(make_verdict("discretization.targets", "heli-sym", "warn" if missed else "pass",
                            "the implicit FTDO step meets the study's closed-loop targets",
                            "; ".join(f"{x['name']}: {num(x['value'], 4)} (required {x['target']}, "
                                      f"{'met' if x['met'] else 'missed'})" for x in t)
                            + (" (quick mode: short runs)" if d.get("quick") else ""), "#discretization-targets"))
    out.append(make_verdict("discretization.default", "heli-sym", "pass" if d["decision"] == d["default"] else "warn",
                            "the default FTDO discretisation is the one the study implies",
                            f"study: {d['decision']} ({len(t) - len(missed)} of {len(t)} targets met); default gain "
                            f"set: {d['default']}", "#discretization-decision"))
    return out


def _paper_checks(sections: dict[str, Any]) -> list[dict[str, Any]]:
    """The derivation claims and the proof/assumption findings of ``verify``, one verdict per check."""
    out: list[dict[str, Any]] = []
    der, why = _sec(sections, "derivations")
    cond, why_c = _sec(sections, "conditions")
    r = ((cond or {}).get("verify") or {}).get("default")
    if der is not None:
        out += [claim_verdict(c) for c in der["claims"]]
    elif r is not None:
        # section 3 leaves the claims to section 2, which failed: the verdicts themselves carry the claims' details
        out += [claim_verdict(c, "#sec-derivations") for c in r["checks"] if c["id"].startswith("claim.")]
    else:
        out.append(make_verdict("claims", "paper", "not-checkable", "The printed equations (2)-(9) and section 2.2",
                                why or why_c, "#sec-derivations"))
    if r is None:
        out.append(make_verdict("proof", "paper", "not-checkable", "The stability proof's bounds (38) and (47) hold",
                                why_c or "verify default failed", "#sec-conditions"))
        return out
    for c in r["checks"]:
        v = check_verdict("default", c)
        if v["kind"] == "paper" and not c["id"].startswith(("claim.", "reference.")):
            out.append({**v, "id": c["id"]})
    return out


def compute_verdicts(sections: dict[str, dict[str, Any]], quick: bool = False) -> list[dict[str, Any]]:
    """Every verdict of the report, computed from the ``data`` of the built sections.

    Parameters
    ----------
    sections : dict
        ``{section id: section result}`` with ``status``, ``errors`` and ``data``.
    quick : bool
        Whether the runs are the short ones of ``--quick`` (a too-short run makes
        convergence claims "not-checkable" instead of "fails").

    Returns
    -------
    list of dict
        Paper verdicts first, then heli-sym's; see :func:`make_verdict`.

    Notes
    -----
    The rules, in terms of the evidence:

    * a derivation claim: pass -> holds, warn -> deviates, fail -> fails (:func:`claim_verdict`);
    * a proof bound or assumption ``verify`` marks ``paper:``: fails;
    * the printed gains: *fails* on any failing gain condition, *deviates* on a warning;
    * reference smoothness: *fails* if a derivative the law needs jumps;
    * FTDO: *fails* on a failing observer condition; *deviates* on a warning or when a
      closed-loop channel converges late (second half of the run) or not at all;
    * asymptotic tracking: every disturbance-free error below :data:`TRACKING_TOL` over the last
      :data:`TRACKING_WINDOW` s (too short a ``--quick`` run: *not-checkable*);
    * chattering: *fails* if CSMC's index of an input is not below a switching law's (both below
      :data:`CHATTER_FLOOR`: ignored); *deviates* if CSMC's own index is measurable;
    * reproduction: *fails* when the study finds cells that demand contradictory assumptions,
      *deviates* when a cell of the best set is beyond :data:`RATIO_LIMIT` or no hypothesis
      reproduces some cell, else *holds*;
    * Tables 1-2: *holds* if CSMC ranks first in every column in the paper's full order and every
      cell is within :data:`RATIO_LIMIT` of the printed one; *deviates* if CSMC ranks first in more
      than half of the columns; else *fails*;
    * heli-sym: each check of the default gains, each run, each compiled-vs-VM comparison and each
      exported controller's C test keeps its own pass / warn / fail.
    """
    # canonical form (plain JSON types, sorted keys): the same verdicts from the live data and from the JSON file
    sections = canonical(sections)
    out = _paper_checks(sections)
    # -- the printed gains
    cond, why = _sec(sections, "conditions")
    claim = ("The printed gains (section 5) satisfy the design conditions: Hurwitz sliding surfaces, controller "
             "and observer gain conditions")
    r = (cond or {}).get("verify", {}).get("paper-printed")
    if r is None:
        out.append(_v("gains_printed", claim, "not-checkable", why or "verify paper-printed failed",
                      "#conditions-table"))
    else:
        # only the conditions on the gains themselves (not the paper's findings, the trajectory or the
        # disturbance premise, judged in their own verdicts)
        cs = [c for c in r["checks"] if c["id"].startswith(GAIN_CONDITION_PREFIXES)
              and ".assumption." not in c["id"] and c["id"] != "smc.reaching"]
        fails = [c for c in cs if c["status"] == "fail"]
        warns = [c for c in cs if c["status"] == "warn"]
        verdict = "fails" if fails else "deviates" if warns else "holds"
        reason = (f"of {len(cs)} gain conditions {len(cs) - len(fails) - len(warns)} hold, {len(fails)} fail, "
                  f"{len(warns)} deviate"
                  + (f"; failing: {', '.join(c['id'] for c in fails)}" if fails else "")
                  + (f"; deviating: {', '.join(c['id'] for c in warns)}" if warns else ""))
        out.append(_v("gains_printed", claim, verdict, reason, "#conditions-table"))
    sm = (cond or {}).get("smoothness")
    claim = ("The references are smooth enough for the law: P_r continuous up to its 4th derivative, "
             "psi_r up to its 2nd (needed by eq. 30-35)")
    if not sm:
        out.append(_v("reference", claim, "not-checkable", why or "smoothness not computed", "#reference-smoothness"))
    else:
        bad = [(n, j) for n, r_ in sm["references"].items() for j in r_["violating"]]
        if not bad:
            out.append(_v("reference", claim, "holds", "no derivative jumps up to the needed orders",
                          "#reference-smoothness"))
        else:
            desc = ", ".join(f"{n} {j['axis']} at t = {num(j['t'])} s (order {j['first_discontinuous_order']})"
                             for n, j in bad)
            out.append(_v("reference", claim, "fails", f"derivative jumps in {desc}; the law sees impulses that "
                          "heli-sym ignores (conventions)", "#reference-smoothness"))
    # -- FTDO finite-time convergence
    sim, why_sim = _sec(sections, "simulations")
    claim = "The FTDOs estimate the disturbances exactly after a finite time (eq. 10-25)"
    r = (cond or {}).get("verify", {}).get("default")
    if r is None and sim is None:
        out.append(_v("ftdo", claim, "not-checkable", why or why_sim, "#conditions-table"))
    else:
        notes, verdict = [], "holds"
        ids = []
        if r is not None:
            cs = [c for c in r["checks"] if c["id"].startswith("ftdo.")]
            ids = [c["id"] for c in cs]
            conv = [c for c in cs if c["id"].endswith(".convergence")]
            if any(c["status"] == "fail" for c in cs if not c["id"].endswith(".family")):
                verdict = "fails"
                notes.append("failing: " + ", ".join(c["id"] for c in cs if c["status"] == "fail"))
            if not conv:
                verdict = "not-checkable" if verdict == "holds" else verdict
                notes.append("no offline convergence check")
            warns = [c["id"] for c in cs if c["status"] == "warn"]
            if warns and verdict == "holds":
                verdict = "deviates"
            if warns:
                notes.append("warnings: " + ", ".join(warns))
            if conv:
                notes.append("offline: " + "; ".join(f"{c['id']} {c['status']}" for c in conv))
        else:
            notes.append(why)
        for sc, d in ((sim or {}).get("scenarios") or {}).items():
            cv = (d.get("controllers") or {}).get("csmc", {}).get("ftdo_convergence") if "error" not in d else None
            if not cv:
                notes.append(f"{sc}: no closed-loop convergence data")
                continue
            never = [k for k, v in cv.items() if v["time"] is None]
            late = [k for k, v in cv.items() if v["time"] is not None and v["time"] > 0.5 * d["duration"]]
            if never:
                notes.append(f"{sc}: {', '.join(never)} not within tolerance at the end of the run")
                if verdict == "holds":
                    verdict = "deviates"
            elif late:
                notes.append(f"{sc}: {', '.join(late)} converge only in the second half of the run")
                if verdict == "holds":
                    verdict = "deviates"
            else:
                notes.append(f"{sc}: every channel within tolerance by "
                             f"{num(max(v['time'] for v in cv.values()))} s")
        if sim is None:
            notes.append(why_sim)
        out.append(_v("ftdo", claim, verdict, "; ".join(notes), "#cond-ftdo.d1.convergence", ids))
    # -- asymptotic tracking
    claim = ("Asymptotic tracking: without disturbance the hover and maneuver errors of CSMC + FTDO tend to zero")
    nd = (sim or {}).get("disturbance_free")
    if not nd:
        out.append(_v("tracking", claim, "not-checkable", why_sim, "#tracking"))
    else:
        errs = [sc for sc, d in nd.items() if "error" in d]
        bad = [sc for sc, d in nd.items() if "error" not in d and not d["converged"]]
        desc = "; ".join(f"{sc}: max |e| over the last {TRACKING_WINDOW:g} s "
                         + ", ".join(f"{k} {num(d['max_abs_error_last_window'][k], 2)}" for k in T1_COLS)
                         for sc, d in nd.items() if "error" not in d)
        if errs:
            verdict = "not-checkable"
            desc = f"runs failed: {', '.join(errs)}; " + desc
        elif bad and quick:
            verdict = "not-checkable"
            desc = f"quick mode: runs too short to judge convergence ({', '.join(bad)}); " + desc
        elif bad:
            verdict = "fails"
        else:
            verdict = "holds"
        out.append(_v("tracking", claim, verdict, desc + f" (tolerance {TRACKING_TOL:g})", "#tracking"))
    # -- chattering
    tab, why_tab = _sec(sections, "tables")
    claim = "The CSMC does not chatter, unlike traditional SMC and ENDO-SMC (switching laws)"
    chat = (tab or {}).get("chattering")
    if not chat:
        out.append(_v("chattering", claim, "not-checkable", why_tab or "no chattering data", "#chattering"))
    else:
        notes, worse, above = [], [], []
        for sc, ch in chat.items():
            c = ch.get("csmc")
            if not c or "diverged" in c:
                notes.append(f"{sc}: no CSMC run")
                continue
            for col in T2_COLS:
                if c[col] >= CHATTER_FLOOR:
                    above.append(f"{sc} {col} {num(c[col], 2)}")
                for o in SWITCHING_CONTROLLERS:
                    v = ch.get(o)
                    if v and "diverged" not in v and c[col] >= v[col] and max(c[col], v[col]) >= CHATTER_FLOOR:
                        worse.append(f"{sc} {col}: CSMC {num(c[col], 2)} >= {o} {num(v[col], 2)}")
            ratios = [ch[o][col] / c[col] for o in SWITCHING_CONTROLLERS for col in T2_COLS
                      if ch.get(o) and "diverged" not in ch[o] and c[col] > 0
                      and max(c[col], ch[o][col]) >= CHATTER_FLOOR]
            if ratios:
                notes.append(f"{sc}: switching laws' index / CSMC's between {num(min(ratios), 3)} and "
                             f"{num(max(ratios), 3)} on the inputs where either is >= {CHATTER_FLOOR:g} rad")
        if not any(ch.get("csmc") and "diverged" not in ch["csmc"] for ch in chat.values()):
            verdict = "not-checkable"
        elif worse:
            verdict = "fails"
            notes.insert(0, "CSMC not lower: " + "; ".join(worse))
        elif above:
            verdict = "deviates"
            notes.insert(0, f"CSMC lower than SMC and ENDO-SMC on every input where either chatters measurably "
                            f"(>= {CHATTER_FLOOR:g} rad), but CSMC itself is measurable on " + ", ".join(above))
        else:
            verdict = "holds"
            notes.insert(0, f"every CSMC index below {CHATTER_FLOOR:g} rad")
        out.append(_v("chattering", claim, verdict, "; ".join(notes), "#chattering"))
    # -- Tables 1-2
    for key, cols, claim in (("table1", T1_COLS, "Table 1: CSMC has the smallest RMS tracking error in every "
                                                 "column (ENDO-SMC next, traditional SMC last)"),
                             ("table2", T2_COLS, "Table 2: CSMC has the smallest RMS control input in every column "
                                                 "(ENDO-SMC next, traditional SMC last)")):
        od = (tab or {}).get("ordering", {}).get(key)
        if not od:
            out.append(_v(key, claim, "not-checkable", why_tab or "no table", f"#{key}"))
            continue
        stats = ((tab or {}).get("seeds") or {}).get(key) or {}
        if stats.get("first"):  # over seeds: a column counts when CSMC ranks first in most seeds
            n_seeds = stats["n_seeds"]
            best = {c: 2 * stats["first"][c].get("csmc", 0) > n_seeds for c in cols if c in stats["first"]}
            rank_txt = "; ".join(f"{c}: CSMC first in {stats['first'][c].get('csmc', 0)} of {counted(n_seeds, 'seed')}"
                                 for c in cols if c in stats["first"])
        else:
            best = {c: o["csmc_best"] for c, o in od.items()}
            rank_txt = "; ".join(f"{c}: {' < '.join(od[c]['reproduction_rank'])}" for c in cols if c in od)
        n_best = sum(best.values())
        n_same = sum(o["same_order"] for o in od.values())
        far = [f"{r['controller']} {c} {num(r['ratio_to_paper'][c], 3)}x" for r in (tab or {}).get(key, [])
               if r.get("ratio_to_paper") for c in cols
               if r["ratio_to_paper"].get(c) is not None
               and not 1 / RATIO_LIMIT <= r["ratio_to_paper"][c] <= RATIO_LIMIT]
        ranked = [o for o in od.values() if len(o["reproduction_rank"]) > 1]
        desc = (f"CSMC ranks first in {n_best} of {len(od)} columns, the paper's full order in {n_same}; "
                + rank_txt + (f"; beyond {RATIO_LIMIT:g}x of the printed value: {', '.join(far)}" if far else ""))
        if not ranked:
            verdict = "not-checkable"
        elif n_best == len(od):
            verdict = "holds" if n_same == len(od) and not far else "deviates"
        elif 2 * n_best > len(od):
            verdict = "deviates"
        else:  # CSMC best in half of the columns or fewer
            verdict = "fails"
        if quick and verdict != "not-checkable":
            desc = (f"quick mode ({num(tab['duration'])} s instead of {num(DURATIONS['maneuver'])} s): "
                    + desc)
        out.append(_v(key, claim, verdict, desc, f"#{key}"))
    out.append(_reproduction_verdict(tab, why_tab, quick))
    return out + _heli_sym(sections)


def _reproduction_verdict(tab: dict[str, Any] | None, why: str, quick: bool) -> dict[str, Any]:
    """Whether one reading of the paper's unstated details reproduces Tables 1-2 (the reproduction study)."""
    claim = ("Tables 1-2 follow from one reading of the details the paper leaves unstated (reproduction study: "
             "every cell within a factor 2, no contradictory cells)")
    st = (tab or {}).get("reproduction") or {}
    if not st or "error" in st:
        return _v("reproduction", claim, "not-checkable", st.get("error") or why or "no reproduction study",
                  "#reproduction")
    d, b, c = st["default"], st["best"], st["conclusions"]
    far = [f"{x['table']} {x['controller']} {x['column']}" for x in b["cells"]
           if x["ratio"] is None or not 1 / RATIO_LIMIT <= x["ratio"] <= RATIO_LIMIT]
    changed = {k: v for k, v in b["assumptions"].items() if d["assumptions"].get(k) != v}
    desc = (f"{counted(len(st['hypotheses']), 'hypothesis')}, seeds {st['seeds']}: distance default {num(d['distance'], 3)}, "
            f"best {num(b['distance'], 3)} ({', '.join(f'{k} = {v}' for k, v in changed.items()) or 'the default'}); "
            f"best set: {len(far)} of {len(b['cells'])} cells beyond {RATIO_LIMIT:g}x; "
            f"{len(c['unreproduced'])} cells no hypothesis reproduces; {len(c['contradictions'])} contradictions"
            + (f" ({'; '.join(x['message'] for x in c['contradictions'])})" if c["contradictions"] else ""))
    verdict = "fails" if c["contradictions"] else "deviates" if far or c["unreproduced"] else "holds"
    if quick:
        desc = "quick mode (a tiny study of short flights): " + desc
    return _v("reproduction", claim, verdict, desc, "#reproduction")
