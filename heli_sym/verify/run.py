"""``heli-sym verify``: every computed check of a gain set in one result.

:func:`verify` collects

1. the design conditions of the gains (:func:`heli_sym.verify.conditions.condition_checks`:
   sliding-surface Hurwitz conditions, controller gains, the proof's
   eq. (38) and (47), the FTDO observers);
2. the derivation claims (:func:`heli_sym.verify.claims.derive`), ids ``claim.*``;
3. for every documented correction in effect (:data:`heli_sym.params.CORRECTIONS`;
   all of them for the ``default`` set) a check ``correction.<section>.<field>``
   that recomputes the relevant condition on the printed and on the corrected
   value.

Findings about the paper versus verdicts on the gains
-----------------------------------------------------
A failing ``claim.*`` (a printed equation differs from the derivation) or a
failing ``proof.*`` (a step of the printed stability proof uses an invalid
bound) is a finding about the paper; it does not make a user's gains wrong.
Such checks are reported with status ``"warn"``, their detail prefixed
``"paper: "`` and ``data["claim_status"] = "fail"``.  All other checks keep
their computed status, so ``fail`` in the summary always concerns the gains.
"""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path
from typing import Any, Callable

from heli_sym.checks import STATUSES, Check
from heli_sym.control.mpc.checks import mpc_checks
from heli_sym.control.mpc.options import MPCOptions
from heli_sym.errors import ConfigError, one_line
from heli_sym.params import GainSet, load_gains
from heli_sym.verify.claims import derive
from heli_sym.verify.conditions import condition_checks
from heli_sym.verify.corrections import correction_checks, corrections_in_effect, plain_value
from heli_sym.verify.flight import (disturbance_checks, first_steps_checks, reference_checks,
                                    reference_finite_checks)
from heli_sym.verify.ftdo import assumption_checks

__all__ = ["verify", "verify_exit_code", "format_table", "PAPER_FINDING_PREFIXES"]

#: id prefixes of checks whose failure is a finding about the paper (downgraded to warn)
PAPER_FINDING_PREFIXES = ("claim.", "proof.")


# --------------------------------------------------------------------------
# findings about the paper
# --------------------------------------------------------------------------
def _as_paper_finding(check: Check) -> Check:
    about_paper = check.id.startswith(PAPER_FINDING_PREFIXES) or check.id.endswith(".assumption.as_printed")
    if check.status != "fail" or not about_paper:
        return check
    return Check(check.id, check.title, "warn", "paper: " + check.detail, {**check.data, "claim_status": "fail"})


# --------------------------------------------------------------------------
# verify
# --------------------------------------------------------------------------
def verify(gains: GainSet | str | Path | None = None, *, include_claims: bool = True,
           progress: Callable[[str], None] | None = None, scenarios: tuple[Any, ...] = ()) -> dict[str, Any]:
    """Compute every check of a gain set.

    Parameters
    ----------
    gains : GainSet, str or Path, optional
        A gain set, a named set (``"paper-printed"``, ``"default"``) or a
        TOML file (:func:`heli_sym.params.load_gains`); ``None`` means
        ``"default"``.
    include_claims : bool, default True
        Also check the paper's printed equations against the derivation
        (``claim.*``; the derivation takes ~5 s once per process and
        helicopter parameter set, then it is cached).
    progress : callable, optional
        Called with a stage name before the derivation claims and before the remaining checks.
    scenarios : tuple of str or Scenario, default ()
        User scenarios (files or Scenario objects) checked besides the built-in hover and
        maneuver: their reference's smoothness and finiteness over the flight
        (``reference.<name>.*``) and their first closed-loop steps (``flight.first_steps.<name>``).

    Returns
    -------
    dict
        ``{"gains": {"name": ..., <sections>}, "checks": [Check.to_dict(), ...],
        "summary": {"pass": n, "fail": n, "warn": n}, "corrections": [...]}``.
        ``corrections`` lists the documented corrections in effect
        (``section``, ``field``, ``printed``, ``corrected``, ``reason``).
        A failing ``claim.*`` or ``proof.*`` check is a finding about the
        paper, not about the gains: it is reported as ``"warn"`` with the
        detail prefixed ``"paper: "`` and ``data["claim_status"] = "fail"``.

    Raises
    ------
    heli_sym.errors.ParameterError
        Unknown set name, unreadable or malformed TOML, unknown key, invalid value.
    """

    gs = load_gains(gains)
    checks: list[Check] = list(condition_checks(gs))
    say = progress or (lambda stage: None)
    if include_claims:
        say("deriving eq. (2), (5)-(9) and checking the printed claims")
        checks += derive(gs.helicopter).claims
    say("corrections, observer assumptions, reference, disturbance and NMPC checks")
    checks += correction_checks(gs)

    checks += assumption_checks(gs.ftdo.to_dict())
    from heli_sym.sim.scenario import load_scenario

    flights = [load_scenario(s) for s in ("hover", "maneuver")]
    for sc in (load_scenario(x) if not hasattr(x, "reference") else x for x in scenarios):
        same = next((f for f in flights if f.name == sc.name), None)
        if same is None:
            flights.append(sc)
        elif same != sc:  # the checks' ids carry the name: two flights under one name would share them
            raise ConfigError(f"two different scenarios are named {sc.name!r}; give each its own name = \"...\"")
    checks += reference_checks()
    for sc in flights[2:]:
        checks += reference_checks(sc.reference, sc.name)
    checks += reference_finite_checks(tuple(flights))
    checks += disturbance_checks(gs)
    checks += first_steps_checks(gs, tuple(flights))

    checks += mpc_checks(MPCOptions.from_gains(gs.mpc), params=gs.helicopter)
    checks = [_as_paper_finding(c) for c in checks]
    summary = {s: sum(c.status == s for c in checks) for s in STATUSES}
    corrections = [
        {"section": s, "field": f, "printed": plain_value(p), "corrected": plain_value(v), "reason": r}
        for s, f, p, v, r in corrections_in_effect(gs)
    ]
    return {
        "gains": {"name": gs.name, **gs.to_dict()},
        "checks": [c.to_dict() for c in checks],
        "summary": summary,
        "corrections": corrections,
    }


def verify_exit_code(result: dict[str, Any]) -> int:
    """0 if no check of ``result`` (from :func:`verify`) failed, else 1."""
    return 1 if any(c["status"] == "fail" for c in result["checks"]) else 0


def _shown(text: Any) -> str:
    """``text`` as the table shows it: control characters escaped (:func:`heli_sym.errors.one_line`), spaces single.

    Escaped first: the wrap took a tab or newline in a quoted path for a space, while an ESC came out escaped.
    """
    return " ".join(one_line(str(text), None).split())


def _wrap(text: str, width: int, whole_words: bool = False) -> list[str]:
    """``text`` as :func:`_shown`, wrapped to ``width`` columns, at least one line.

    Long words are broken to fit a table's column; with ``whole_words`` they are kept whole
    (a path in the summary line stays one piece that can be copied).
    """
    return textwrap.wrap(_shown(text), width=max(width, 1), break_long_words=not whole_words,
                         break_on_hyphens=False) or [""]


def format_table(result: dict[str, Any], *, width: int | None = None) -> str:
    """Table of a :func:`verify` result (columns id, title, status, reason), wrapped, never cut.

    Parameters
    ----------
    result : dict
        From :func:`verify`.
    width : int, optional
        Total line width; default the terminal's (``shutil.get_terminal_size``, which honours
        ``COLUMNS``; 100 when unknown). Ids, titles and reasons longer than their column
        continue on the following lines; nothing is cut.

    Returns
    -------
    str
        Header, one row (of one or more lines) per check, and a summary line.
    """
    if width is None:
        width = shutil.get_terminal_size((100, 24)).columns
    width = max(int(width), 60)
    checks = result["checks"]
    st_w = len("status")
    id_w = min(max([len("id"), *(len(_shown(c["id"])) for c in checks)]), max(16, width // 4))
    rest = width - id_w - st_w - 3
    longest_title = max([len("title"), *(len(_shown(c["title"])) for c in checks)])
    title_w = min(longest_title, max(14, rest // 3))
    reason_w = max(rest - title_w, 10)

    def row(i: str, t: str, s: str, r: str) -> list[str]:
        cols = [_wrap(i, id_w), _wrap(t, title_w), [s], _wrap(r, reason_w)]
        n = max(len(c) for c in cols)
        cols = [c + [""] * (n - len(c)) for c in cols]
        return [f"{a:<{id_w}} {b:<{title_w}} {c:<{st_w}} {d}".rstrip() for a, b, c, d in zip(*cols)]

    lines = row("id", "title", "status", "reason") + ["-" * min(width, id_w + title_w + st_w + reason_w + 3)]
    for c in checks:
        lines += row(c["id"], c["title"], c["status"], c["detail"])
    s = result["summary"]
    counts = ", ".join(f"{s.get(k, 0)} {k}" for k in ("pass", "fail", "warn"))
    lines.append("")
    lines += _wrap(f"gains {result['gains']['name']}: {len(checks)} checks: {counts}", width, whole_words=True)
    return "\n".join(lines)
