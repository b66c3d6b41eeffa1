"""Conditions on the flights themselves: reference smoothness and the disturbance premise.

* The CSMC law (32) uses ``P_r`` up to its 4th derivative and ``psi_r`` up to
  its 2nd.  :func:`reference_checks` computes, from the reference functions,
  where the paper's trajectory (51) or its derivatives jump.
* The FTDOs converge in finite time only if the disturbances respect their
  Lipschitz constants (Assumption 1, in the corrected form: ``|d_1'''| <= L_1``,
  ``|d_3'| <= L_3``).  :func:`disturbance_checks` compares the analytic
  derivative bounds of the gust part with the gains.  The ``Delta x`` part
  depends on the closed-loop state and has no a-priori bound; it is judged by
  the simulated FTDO convergence instead.
"""

from __future__ import annotations

from typing import Any

from heli_sym.checks import Check
from heli_sym.params import GainSet
from heli_sym.sim.reference import PiecewiseReference, builtin_reference, continuity_class, smoothness

__all__ = ["NEEDED_ORDER", "FIRST_STEPS", "INPUT_LIMIT", "input_warning", "reference_finite_checks", "reference_checks", "disturbance_checks", "first_steps_checks"]

NEEDED_ORDER = {"x": 4, "y": 4, "z": 4, "psi": 2}

#: Closed-loop steps flown by :func:`first_steps_checks` per scenario.
FIRST_STEPS = 20
#: |input| [rad] beyond which a first step fails :func:`first_steps_checks` (no swash plate deflects 1 rad).
INPUT_LIMIT = 1.0


def input_warning(metrics: dict[str, Any]) -> str | None:
    """The one-line warning a flight whose inputs went beyond :data:`INPUT_LIMIT` deserves, or None.

    The simulation flies the linear input model of eq. (1)-(4) whatever the inputs; an input of
    more than 1 rad (no swash plate or tail rotor deflects that far) means the flight says nothing
    about a helicopter (e.g. a tiny ``[helicopter] B`` that the law compensates with 1e5 rad).

    Parameters
    ----------
    metrics : dict
        A flight's metrics (:func:`heli_sym.sim.metrics.compute_metrics`: ``max_input``).

    Returns
    -------
    str or None
    """
    big = {k: v for k, v in (metrics.get("max_input") or {}).items() if not v <= INPUT_LIMIT}
    if not big:
        return None
    worst = max(big, key=lambda k: big[k] if big[k] == big[k] else float("inf"))
    return (f"the inputs reached |{worst}| = {big[worst]:.3g} rad (beyond {INPUT_LIMIT:g} rad in "
            f"{', '.join(sorted(big))}): no swash plate or tail rotor deflects that far, so this flight of the linear "
            "input model says nothing about a helicopter; check the gains and the [helicopter] parameters (B, Z_col, m) "
            "with 'heli-sym verify'")


def reference_checks(reference: PiecewiseReference | None = None, name: str = "maneuver") -> list[Check]:
    """One check per axis: is the reference smooth up to the order the law (32)/(35) uses?

    A reference whose needed derivatives jump is still flyable (the impulses
    are ignored by convention), so a jump is a ``warn``: a finding about the
    trajectory, with the breakpoints and jump sizes computed.
    """
    ref = reference or builtin_reference(name)
    jumps = smoothness(ref)
    out = []
    for axis, need in NEEDED_ORDER.items():
        ck = continuity_class(ref, axis)
        mine = [j for j in jumps if j["axis"] == axis and j["first_discontinuous_order"] <= need]
        ok = ck >= need
        if ok:
            detail = f"{axis}_r is C^{ck}: derivatives 0..{need} used by the law are continuous"
        else:
            where = ", ".join(f"t={j['t']:g} s (order {j['first_discontinuous_order']}, "
                              f"jump {j['jumps'][j['first_discontinuous_order']]:+.4g})" for j in mine)
            detail = (f"{axis}_r is only C^{ck} but the law uses {need} derivatives; jumps at {where}; "
                      "the impulses at these breakpoints are ignored (conventions)")
        out.append(Check(f"reference.{name}.{axis}", f"reference ({name}) smooth enough for the law: {axis}",
                         "pass" if ok else "warn", detail,
                         {"continuity_class": ck, "needed": need, "jumps": [_plain_jump(j) for j in mine]}))
    return out


def reference_finite_checks(scenarios: tuple[Any, ...] = ("hover", "maneuver")) -> list[Check]:
    """One check per scenario: is its reference finite over the whole flight?

    The reference and the derivatives the law uses are sampled at the
    controller rate over the scenario's duration
    (:meth:`heli_sym.sim.scenario.Scenario.reference_fault`); a NaN or inf
    (e.g. ``x = "log(t - 5)"`` before t = 5 s, ``1/(t - 3)`` at t = 3 s) fails,
    naming the axis, the derivative order and the time -- the scenario's
    fault, not the gains'.

    Parameters
    ----------
    scenarios : tuple of str or Scenario, default ("hover", "maneuver")
        Built-in names, scenario files or Scenario objects.

    Returns
    -------
    list of Check
        ``reference.<scenario>.finite``: pass or fail.
    """
    from heli_sym.conventions import H
    from heli_sym.sim.scenario import Scenario, load_scenario

    out = []
    for item in scenarios:
        sc = item if isinstance(item, Scenario) else load_scenario(item)
        fault = sc.reference_fault(H)
        detail = fault or (f"the reference and the derivatives the law uses are finite at every "
                           f"{H:g} s sample of 0..{sc.duration:g} s")
        out.append(Check(f"reference.{sc.name}.finite", f"reference ({sc.name}) finite over the flight",
                         "fail" if fault else "pass", detail, {"duration": sc.duration, "h": H}))
    return out


def _plain_jump(j: dict[str, Any]) -> dict[str, Any]:
    return {"t": float(j["t"]), "first_discontinuous_order": int(j["first_discontinuous_order"]),
            "jumps": {str(k): float(v) for k, v in j["jumps"].items()}}


def disturbance_checks(gains: GainSet, config: dict[str, Any] | None = None, seed: int = 0) -> list[Check]:
    """Gust derivative bounds of the default (or given) disturbance vs L_1 and L_3."""
    from heli_sym.sim.disturbance import make_disturbance

    dist = make_disturbance(config or {"kind": "paper"}, seed, z_w=gains.helicopter.Z_w)
    f = gains.ftdo
    rows = [
        ("d1", "f_dw", 3, f.L1, "|f_dw'''| <= L_1 (d_1 = f_d, third-order FTDO)"),
        ("d3", "tau_dw", 1, f.L3, "|tau_dw'| <= L_3 (d_3 ~ tau_d3 near level flight, first-order FTDO)"),
    ]
    out = []
    for ch, key, order, L, what in rows:
        bound = float(dist.derivative_bounds(order)[key])
        ok = bound <= L
        out.append(Check(f"disturbance.{ch}.lipschitz", f"gust inside the FTDO premise: {what}",
                         "pass" if ok else "fail",
                         f"analytic bound of the gust's derivative of order {order}: {bound:.3g} "
                         f"{'<=' if ok else '>'} L = {L:g} (band up to {dist.config.gust.omega_max:g} rad/s)",
                         {"bound": bound, "L": L, "order": order, "omega_max": dist.config.gust.omega_max}))
    return out


def first_steps_checks(gains: GainSet, scenarios: tuple[Any, ...] = ("hover", "maneuver"),
                       steps: int = FIRST_STEPS) -> list[Check]:
    """Fly the first ``steps`` closed-loop steps of each scenario (CasADi VM) with ``gains``.

    Gains such as ``K_psi = 1e308`` pass every design condition yet make the
    first control step non-finite; this check fails them with the reason the
    simulation gives, before any flight.  It also judges the inputs of those
    steps: beyond :data:`INPUT_LIMIT` (1 rad) in any channel is ``fail`` (no
    swash plate or tail rotor deflects that far; the linear input model of
    eq. (1)-(4) is meaningless there), outside the actuator box of the gain
    set's ``[mpc] u_lower / u_upper`` (the bounds the NMPC respects) is
    ``warn`` (the CSMC has no saturation; a real servo would clip).

    Parameters
    ----------
    gains : GainSet
    scenarios : tuple of str or Scenario, default ("hover", "maneuver")
        Scenarios to start (built-in names, scenario files or Scenario objects).
    steps : int, default FIRST_STEPS
        Steps of the fixed step size flown in each.

    Returns
    -------
    list of Check
        ``flight.first_steps.<scenario>``: pass, warn (inputs outside the actuator
        box) or fail (non-finite, a stopped run, or an input beyond 1 rad), with the reason.
    """
    import numpy as np

    from heli_sym.conventions import H, INPUT_NAMES
    from heli_sym.errors import HeliSymError
    from heli_sym.sim.loop import simulate
    from heli_sym.sim.scenario import Scenario, load_scenario

    lo, up = np.asarray(gains.mpc.u_lower, float), np.asarray(gains.mpc.u_upper, float)
    out = []
    for item in scenarios:
        sc = item if isinstance(item, Scenario) else load_scenario(item)
        name = sc.name
        data: dict[str, Any] = {"steps": steps, "scenario": name}
        try:
            res = simulate(sc, "csmc", gains=gains, duration=steps * H, backend="casadi", progress=False)
        except HeliSymError as exc:
            status, detail = "fail", f"the first {steps} steps of {name} fail: {exc}"
        else:
            u = np.asarray(res.u, float)
            peak = np.max(np.abs(u), axis=0)
            data["max_abs_u"] = {f"d_{n}": float(v) for n, v in zip(INPUT_NAMES, peak)}
            j = int(np.argmax(peak))
            beyond_box = (u < lo) | (u > up)
            if peak[j] > INPUT_LIMIT:
                k = int(np.argmax(np.abs(u[:, j]) > INPUT_LIMIT))
                status = "fail"
                detail = (f"the first {steps} steps of {name} command d_{INPUT_NAMES[j]} = {u[k, j]:.3g} rad at "
                          f"t = {res.t[k]:.3f} s, beyond the {INPUT_LIMIT:g} rad any swash plate or tail rotor "
                          "allows (conventions: 'First closed-loop steps'); lower the gains")
            elif beyond_box.any():
                k, j = (int(v[0]) for v in np.nonzero(beyond_box))
                status = "warn"
                detail = (f"the first {steps} steps of {name} saturate: d_{INPUT_NAMES[j]} = {u[k, j]:.3g} rad at "
                          f"t = {res.t[k]:.3f} s is outside [{lo[j]:g}, {up[j]:g}] rad ([mpc] u_lower/u_upper, "
                          "the actuator box); the CSMC does not clip, a real servo would")
            else:
                status = "pass"
                detail = (f"the first {steps} steps ({steps * H:g} s) of {name} stay finite, inputs inside "
                          "[mpc] u_lower/u_upper (max " + ", ".join(f"|d_{n}| = {v:.3g}" for n, v in
                                                                   zip(INPUT_NAMES, peak)) + " rad)")
        out.append(Check(f"flight.first_steps.{name}", f"first closed-loop steps of {name} are finite and unsaturated",
                         status, detail, data))
    return out
