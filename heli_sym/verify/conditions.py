"""Design conditions of a gain set, computed (sliding surfaces, controller gains, FTDO).

:func:`condition_checks` aggregates

* :func:`heli_sym.verify.surface.surface_checks` -- Hurwitz conditions of
  the sliding dynamics derived from the error system (eq. 30, 33, 45);
* :func:`heli_sym.verify.gains.gain_checks` -- CSMC / SMC / ENDO gain
  conditions and the computed checks of the proof's eq. (38) and (47);
* :func:`heli_sym.verify.ftdo.ftdo_checks` -- the observers.
"""

from __future__ import annotations

from heli_sym.checks import Check
from heli_sym.conventions import MPC_CONTROLLERS
from heli_sym.params import GainSet
from heli_sym.verify.ftdo import ftdo_checks, ftdo_static_checks, observer_gains_text
from heli_sym.verify.gains import csmc_checks, endo_checks, gain_checks, smc_checks
from heli_sym.verify.surface import surface_checks

__all__ = ["condition_checks", "preflight_checks", "preflight_failures"]


def condition_checks(gains: GainSet) -> list[Check]:
    """Every design condition of ``gains``, each computed.

    Parameters
    ----------
    gains : GainSet

    Returns
    -------
    list of Check
        Surface checks, then gain/proof checks, then FTDO checks
        (``ftdo_checks(gains.ftdo.to_dict())``).
    """
    if not isinstance(gains, GainSet):
        raise TypeError(f"expected GainSet, got {type(gains).__name__}")
    return [*surface_checks(gains.surface), *gain_checks(gains), *ftdo_checks(gains.ftdo.to_dict())]


def preflight_checks(gains: GainSet, controller: str | None) -> list[Check]:
    """The fast conditions that concern one controller (no observer simulation).

    Used before a flight to warn about gains that fail a condition; the
    full set is :func:`condition_checks` (``heli-sym verify``).

    Parameters
    ----------
    gains : GainSet
    controller : str or None
        A controller name (case-insensitive); None: only the surface checks every sliding-mode law shares.

    Returns
    -------
    list of Check
        The surface checks, then the controller's gain checks; for the CSMC also its
        observers' checks that need no simulation (:func:`~heli_sym.verify.ftdo.ftdo_static_checks`);
        none for the NMPC baselines (no sliding surface; :func:`heli_sym.control.mpc.checks.require_checks`
        refuses their bad options when the solver is built).
    """
    key = "" if controller is None else str(controller).lower()
    if key in MPC_CONTROLLERS:  # no sliding surface: the NMPC's own checks run when its solver is built
        return []
    out = list(surface_checks(gains.surface))
    if key == "csmc":
        out += csmc_checks(gains.csmc, gains.surface)
        out += ftdo_static_checks(gains.ftdo)
    elif key == "smc":
        out += smc_checks(gains.smc)
    elif key == "endo-smc":
        out += endo_checks(gains.endo)
    return out


def preflight_failures(gains: GainSet, controller: str | None) -> list[str]:
    """What a flight's gains fail: one phrase per failing :func:`preflight_checks` check or observer.

    Parameters
    ----------
    gains, controller
        As for :func:`preflight_checks`.

    Returns
    -------
    list of str
        ``"<check id> (<its detail>)"``; an observer's failing checks are one phrase that names
        its gains as a gain file does, checks of the same detail sharing it (``"the d2 observer's
        conditions with ftdo.lambda2 = [4, 0], ftdo.L2 = 15: ftdo.d2.positive, ftdo.d2.family (not
        finite and > 0: lambda_1=0.0), ftdo.d2.supertwisting (l1 = 0 <= 1: ...)"``).
    """
    groups: dict[str, dict[str, list[str]]] = {}  # observer's gains ("" for none) -> detail -> check ids
    for c in preflight_checks(gains, controller):
        if c.status == "fail":
            judged = observer_gains_text(c.id, gains.ftdo)
            key = f"the {c.id.split('.')[1]} observer's conditions with {judged}" if judged else ""
            groups.setdefault(key, {}).setdefault(c.detail, []).append(c.id)
    out: list[str] = []
    for key, by_detail in groups.items():
        parts = [f"{', '.join(ids)} ({detail})" for detail, ids in by_detail.items()]
        out += [f"{key}: {', '.join(parts)}"] if key else parts
    return out
