"""Why each documented correction of the printed gains is needed: the condition it enters, recomputed.

For every correction in effect (:data:`heli_sym.params.CORRECTIONS`) the
condition the field enters is computed on the printed value, on the
corrected one and with only that field reverted (:func:`correction_checks`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from heli_sym.checks import Check
from heli_sym.params import CORRECTIONS, GainSet, paper_printed
from heli_sym.verify.ftdo import ftdo_checks
from heli_sym.verify.gains import gain_checks
from heli_sym.verify.surface import surface_checks

__all__ = ["correction_checks", "corrections_in_effect", "plain_value"]


def _relevant(section: str, field: str) -> tuple[str, Callable[[GainSet], list[Check]]]:
    """(description, function computing the condition checks a field of ``section`` enters)."""
    if section == "surface":
        if field == "lambda4":
            return "hurwitz.yaw", lambda g: [c for c in surface_checks(g.surface) if c.id == "hurwitz.yaw"]
        return "hurwitz.position.* and surface.Lambda.positive_definite", lambda g: [
            c for c in surface_checks(g.surface) if c.id.startswith(("hurwitz.position.", "surface.Lambda"))]
    if section in ("csmc", "smc", "endo"):
        def pick(g: GainSet) -> list[Check]:
            cs = [c for c in gain_checks(g) if c.id.startswith(f"{section}.")]
            named = [c for c in cs if f".{field}" in c.id]
            return named or cs

        return f"{section}.*", pick
    if section == "ftdo":
        obs = f"ftdo.d{field[-1]}."
        return f"{obs}*", lambda g: [c for c in ftdo_checks(g.ftdo.to_dict()) if c.id.startswith(obs)]
    return "none", lambda g: []


def _with(gains: GainSet, changes: dict[tuple[str, str], Any]) -> GainSet:
    out = gains
    for (section, field), value in changes.items():
        out = out.replace(**{section: dataclasses.replace(getattr(out, section), **{field: value})})
    return out


def plain_value(v: Any) -> Any:
    """A gain value with every tuple turned into a list (recursively), for JSON.

    Parameters
    ----------
    v : Any
        A gain value: a number, or a (nested) tuple or list of them.

    Returns
    -------
    Any
        ``v`` itself, or a list of the converted items.
    """
    return [plain_value(x) for x in v] if isinstance(v, (tuple, list)) else v


def corrections_in_effect(gains: GainSet) -> list[tuple[str, str, Any, Any, str]]:
    """(section, field, printed, corrected, reason) of the CORRECTIONS ``gains`` still carries.

    Parameters
    ----------
    gains : GainSet
        A gain set; a correction counts when its field equals the corrected value and that differs from the printed one.

    Returns
    -------
    list of tuple
        ``(section, field, printed value, corrected value, reason)``, in the order of ``CORRECTIONS``.
    """
    printed_set = paper_printed()
    out = []
    for section, field, value, reason in CORRECTIONS:
        corrected = getattr(dataclasses.replace(getattr(printed_set, section), **{field: value}), field)
        printed = getattr(getattr(printed_set, section), field)
        if getattr(getattr(gains, section), field) == corrected and corrected != printed:
            out.append((section, field, printed, corrected, reason))
    return out


def correction_checks(gains: GainSet) -> list[Check]:
    """One ``correction.<section>.<field>`` check per correction in effect in ``gains``.

    Three gain sets are evaluated with the condition the field enters
    (e.g. ``hurwitz.position.*`` for ``surface.Lambda2``):

    * *printed*: ``gains`` with every correction in effect reverted to the
      printed value (for the ``default`` set: the ``paper-printed`` set);
    * *corrected*: ``gains`` as is;
    * *only this reverted*: ``gains`` with just this field printed.

    Parameters
    ----------
    gains : GainSet
        The gain set whose corrections in effect (:func:`corrections_in_effect`) are checked.

    Returns
    -------
    list of Check
        ``pass`` if the condition fails on *printed* and on *only this
        reverted* and passes on *corrected* (the correction is justified and
        needed on its own); ``warn`` if it fails on *printed*, passes on
        *corrected* but also passes with only this field reverted (justified
        only jointly with the other corrections); ``fail`` otherwise (the
        printed value does not fail, or the corrected one does not pass).
        A correction no computed condition involves gives a ``warn``.
    """
    active = corrections_in_effect(gains)
    printed_all = _with(gains, {(s, f): p for s, f, p, _, _ in active})
    out: list[Check] = []
    for section, field, printed, corrected, reason in active:
        what, compute = _relevant(section, field)
        cid = f"correction.{section}.{field}"
        title = f"correction of {section}.{field} is justified"
        only = _with(gains, {(section, field): printed})
        runs = {"printed": compute(printed_all), "corrected": compute(gains), "only_this_reverted": compute(only)}
        if not runs["corrected"]:
            out.append(Check(cid, title, "warn", f"no computed condition involves {section}.{field}",
                             {"printed": plain_value(printed), "corrected": plain_value(corrected), "reason": reason}))
            continue
        ok = {k: all(c.status != "fail" for c in v) for k, v in runs.items()}
        failing = {k: [c.id for c in v if c.status == "fail"] for k, v in runs.items()}

        def state(k: str) -> str:
            return "pass" if ok[k] else _compact_ids(failing[k]) + " fail"

        head = (f"printed {field}={_fmt_value(printed)}: {state('printed')}; "
                f"corrected {_fmt_value(corrected)}: {state('corrected')}")
        if not ok["printed"] and ok["corrected"] and not ok["only_this_reverted"]:
            status, tail = "pass", f"; reverting only {field}: {state('only_this_reverted')} (needed)"
        elif not ok["printed"] and ok["corrected"]:
            status, tail = "warn", f"; but reverting only {field} still passes: not needed on its own"
        else:
            status, tail = "fail", ": correction not justified by the computed condition"
        data = {
            "printed": plain_value(printed),
            "corrected": plain_value(corrected),
            "reason": reason,
            "condition": what,
            "runs": {k: {c.id: {"status": c.status, "detail": c.detail} for c in v} for k, v in runs.items()},
            "holds": ok,
        }
        out.append(Check(cid, title, status, head + tail, data))
    return out


def _compact_ids(ids: list[str]) -> str:
    """``hurwitz.position.x/y/z`` for ids sharing everything but the last part."""
    if len(ids) > 1:
        stems = {i.rsplit(".", 1)[0] for i in ids}
        if len(stems) == 1 and all("." in i for i in ids):
            return stems.pop() + "." + "/".join(i.rsplit(".", 1)[1] for i in ids)
    return ", ".join(ids)


def _fmt_value(v: Any) -> str:
    if isinstance(v, (tuple, list)):
        if len(set(v)) == 1:
            return f"{float(v[0]):g} (all)"
        return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"
    return f"{float(v):g}"
