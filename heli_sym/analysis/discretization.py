"""The discretisation study of the FTDOs (issue 15): accuracy orders, chattering, closed-loop targets.

Two parts:

* *observer alone* against a known signal ``f(t) = sin(t)`` (so ``|f^(n+1)| <= 1 <= L``):
  for every sample time h in :data:`SAMPLE_TIMES` and every method, each observer
  (the first-order one with the d_2 gains, the third-order one with the d_1 gains)
  runs from ``z = (f(0), 0, ...)`` for :data:`DURATION` s; the steady-state error of
  each state ``max |z_i - f^(i)|`` over the second half, the chattering of the top
  estimate (RMS of its step-to-step change minus the true one) and the log-log slope
  of the error against h are reported beside Levant's asymptotic orders
  ``|z_i - f^(i)| ~ h^(n+1-i)`` (Levant 2003, "Higher-order sliding modes,
  differentiation and output-feedback control", Int. J. Control 76(9-10), Theorem 7:
  with sampling step tau the accuracy is ``mu_i tau^(n-i+1)``). Both observers have
  every method (the third-order implicit step: Newton on its scalar equation; the
  Livne-Levant step of the first-order observer is explicit Euler, it has no Taylor term).
* *closed loop* at the project's h: the targets of the issue on the disturbed hover
  (seed 0: step-to-step RMS of the d_2 estimates over t >= 10 s, position RMS error)
  and CSMC's input chattering index on the maneuver, each method against explicit Euler,
  both over the whole run (the issue's metric) and over the *smooth segments* of the
  reference: the maneuver's reference (51) has derivative jumps at its breakpoints
  (a 7.9 m/s velocity jump of y_r at t = 2 s and 10 s, ...), and the response to those
  is broadband and the same for every observer discretisation; the smooth-segment
  index leaves out :data:`BREAKPOINT_GUARD` s either side of each breakpoint (and of
  the run's ends, where the index's detrending leaks). (The closed loop's sample time
  is :data:`heli_sym.conventions.H`; it is not varied.)
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import casadi as ca
import numpy as np

from heli_sym.control.observers import (ftdo_rhs, implicit_first_order_step, implicit_outputs, implicit_step,
                                        livne_levant_step)
from heli_sym.conventions import H, QUICK_DURATIONS
from heli_sym.params import FTDO_DISCRETIZATIONS, default_gains

__all__ = ["SAMPLE_TIMES", "DURATION", "BREAKPOINT_GUARD", "smooth_segments", "smooth_chattering",
           "observer_study", "closed_loop_targets", "discretization_study", "format_study"]

#: Sample times of the study [s].
SAMPLE_TIMES: tuple[float, ...] = (0.25e-3, 0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3)
#: Length of each observer-alone run [s] (steady state judged over the second half).
DURATION = 20.0
#: Time left out either side of a reference breakpoint by :func:`smooth_chattering` [s].
BREAKPOINT_GUARD = 1.0
_SIGNAL = (np.sin, np.cos, lambda t: -np.sin(t), lambda t: -np.cos(t))


def _observer_chunk(order: int, method: str, lam: list[float], L: float, h: float, n: int) -> ca.Function:
    """z (order+1) advanced over n samples f_1..f_n (mapaccum), for one scalar channel: ``(z_all, estimates)``.

    The estimates of f, f', ... are the states, except for the implicit step, whose
    estimates are :func:`~heli_sym.control.observers.implicit_outputs` of its states (what
    the law reads).
    """
    z, f = ca.SX.sym("z", order + 1), ca.SX.sym("f")
    zs = [z[i] for i in range(order + 1)]
    if method == "implicit" and order == 1:
        z0n, z1n, _ = implicit_first_order_step(zs[0], zs[1], f, 0.0, lam[0], lam[1], L, h)
        nxt = ca.vertcat(z0n, z1n)
    elif method == "implicit":
        zn = implicit_step(zs, f, 0.0, lam, L, h)[0]
        nxt = ca.vertcat(*zn)
        return ca.Function("obs", [z, f], [nxt, ca.vertcat(*implicit_outputs(zn, h))]).mapaccum("obs_acc", n)
    elif method == "livne-levant":  # explicit Euler plus the Taylor terms of the higher states
        zd, _ = ftdo_rhs(zs, f, 0.0, lam, L)
        nxt = ca.vertcat(*livne_levant_step(zs, zd, h))
    else:  # explicit Euler: z(t_k + h) from z(t_k) and the sample f(t_k)
        zd, _ = ftdo_rhs(zs, f, 0.0, lam, L)
        nxt = ca.vertcat(*[zi + h * d for zi, d in zip(zs, zd)])
    return ca.Function("obs", [z, f], [nxt, nxt]).mapaccum("obs_acc", n)


def _slope(h: np.ndarray, err: np.ndarray) -> float:
    ok = err > 0
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(h[ok]), np.log(err[ok]), 1)[0])


def observer_study(sample_times: tuple[float, ...] = SAMPLE_TIMES, duration: float = DURATION) -> dict[str, Any]:
    """Steady-state errors, chattering and accuracy orders of the observers alone.

    Parameters
    ----------
    sample_times : tuple of float, default SAMPLE_TIMES
        The h to test [s].
    duration : float, default DURATION
        Length of each run [s].

    Returns
    -------
    dict
        ``{"observers": {name: {"order", "gains", "methods": {method: {"h_ms", "error" (per state),
        "chattering", "estimates" (the name of each estimate: ``z_i``, or ``y_i`` for the implicit step's
        outputs), "slope" (per state), "expected_order" (per state)}}}}}``.
    """
    fg = default_gains().ftdo
    observers = {"first-order (d_2 gains)": (1, list(fg.lambda2), fg.L2),
                 "third-order (d_1 gains)": (3, list(fg.lambda1), fg.L1)}
    out: dict[str, Any] = {"signal": "f(t) = sin(t)", "duration_s": duration, "observers": {}}
    for name, (order, lam, L) in observers.items():
        methods = FTDO_DISCRETIZATIONS
        entry: dict[str, Any] = {"order": order, "lambda": lam, "L": L, "methods": {}}
        for method in methods:
            errs, chat = [], []
            for h in sample_times:
                n = int(round(duration / h))
                t = np.arange(1, n + 1) * h
                z0 = np.array([_SIGNAL[0](0.0)] + [0.0] * order)
                # the implicit step at t_k takes f(t_k); explicit Euler reaches t_k from the sample at t_k - h
                ts = t if method == "implicit" else t - h
                zk = np.array(_observer_chunk(order, method, lam, L, h, n)(z0, np.sin(ts)[None, :])[1])
                tail = t >= duration / 2
                errs.append([float(np.max(np.abs(zk[i, tail] - _SIGNAL[i](t[tail])))) for i in range(order + 1)])
                top = zk[order, tail]
                chat.append(float(np.sqrt(np.mean((np.diff(top) - np.diff(_SIGNAL[order](t[tail]))) ** 2))))
            e = np.array(errs)
            hs = np.array(sample_times)
            entry["methods"][method] = {
                "h_ms": [h * 1e3 for h in sample_times], "error": e.T.tolist(), "chattering": chat,
                # what estimates f^(i): the state z_i, or for the implicit step its output y_i (z_0 and z_n are both)
                "estimates": [f"y_{i}" if method == "implicit" and 0 < i < order else f"z_{i}"
                              for i in range(order + 1)],
                "slope": [_slope(hs, e[:, i]) for i in range(order + 1)],
                "expected_order": [order + 1 - i for i in range(order + 1)]}
        out["observers"][name] = entry
    return out


def smooth_segments(t: np.ndarray, breakpoints: list[float], guard: float = BREAKPOINT_GUARD) -> list[np.ndarray]:
    """Index arrays of the stretches of ``t`` at least ``guard`` from every breakpoint and from both ends.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times.
    breakpoints : list of float
        Times where the reference has a derivative jump.
    guard : float, default BREAKPOINT_GUARD
        Margin [s].

    Returns
    -------
    list of numpy.ndarray
        One array of sample indices per segment (segments shorter than 1 s are dropped).
    """
    edges = sorted({float(t[0]), float(t[-1]), *[b for b in breakpoints if t[0] < b < t[-1]]})
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        k = np.nonzero((t >= a + guard) & (t <= b - guard))[0]
        if k.size * (t[1] - t[0]) >= 1.0:
            out.append(k)
    return out


def smooth_chattering(result: Any, guard: float = BREAKPOINT_GUARD) -> dict[str, float]:
    """Chattering index of each input over the reference's smooth segments (RMS over the segments).

    Parameters
    ----------
    result : SimulationResult
        A closed-loop run of a built-in scenario.
    guard : float, default BREAKPOINT_GUARD
        Margin around each breakpoint [s].

    Returns
    -------
    dict
        ``{input: index}``; each segment's index (:func:`heli_sym.sim.metrics.chattering_index`) is
        weighted by its length.
    """
    from heli_sym.sim.metrics import INPUTS, chattering_index
    from heli_sym.sim.reference import builtin_reference, smoothness

    bps = sorted({j["t"] for j in smoothness(builtin_reference(result.scenario))})
    segs = smooth_segments(result.t, bps, guard)
    if not segs:  # e.g. the quick maneuver: no stretch of 1 s clear of the breakpoints
        return {name: float("nan") for name in INPUTS}
    out = {}
    for i, name in enumerate(INPUTS):
        num = sum(chattering_index(result.u[k, i], H) ** 2 * k.size for k in segs)
        out[name] = float(np.sqrt(num / max(sum(k.size for k in segs), 1)))
    return out


def _ratios(e: dict[str, Any], m: dict[str, Any]) -> dict[str, Any]:
    """Explicit Euler's numbers over method ``m``'s (the hover position the other way round)."""
    def per_input(key: str) -> dict[str, float]:
        return {n: e[key][n] / m[key][n] for n in e[key]}
    return {"d2_step_rms_explicit_over_method": e["d2_step_rms"] / m["d2_step_rms"],
            "hover_position_rms_method_over_explicit": m["hover_position_rms_m"] / e["hover_position_rms_m"],
            "maneuver_chattering_explicit_over_method": per_input("maneuver_chattering"),
            "maneuver_chattering_smooth_segments_explicit_over_method": per_input("maneuver_chattering_smooth_segments"),
            "maneuver_chattering_smooth_no_disturbance_explicit_over_method":
                per_input("maneuver_chattering_smooth_no_disturbance")}


def closed_loop_targets(quick: bool = False, backend: str = "auto") -> dict[str, Any]:
    """The issue's targets at the project's h, every method against explicit Euler (seed 0).

    Besides the issue's metrics, the maneuver's smooth-segment chattering index is also
    measured without the disturbance (``disturbance = "none"``): with the paper's gusts
    and Delta on, part of the input's content above 25 Hz is the continuous law's
    response to them, which no discretisation of the observers removes.

    Parameters
    ----------
    quick : bool, default False
        Short runs (the report's quick durations; the d_2 statistic then uses the second half;
        the undisturbed maneuver is skipped, its quick form has no smooth segment).
    backend : {"auto", "c", "casadi"}
        Simulation backend.

    Returns
    -------
    dict
        Per method the d_2 step RMS, the hover position RMS error and the maneuver chattering
        indices; ``ratios_by_method`` (each method other than explicit Euler: explicit / method,
        keys ``*_explicit_over_method``) and ``ratios`` (the implicit method's, keys
        ``*_explicit_over_implicit``).
    """
    from heli_sym.sim.loop import simulate
    from heli_sym.sim.metrics import INPUTS

    t_from = QUICK_DURATIONS["hover"] / 2 if quick else 10.0
    out: dict[str, Any] = {"seed": 0, "d2_from_s": t_from, "methods": {}}
    for method in FTDO_DISCRETIZATIONS:
        base = default_gains()
        gs = base.replace(ftdo=dataclasses.replace(base.ftdo, discretization=method))
        hov = simulate("hover", "csmc", gains=gs, seed=0, backend=backend, progress=False,
                       duration=QUICK_DURATIONS["hover"] if quick else None)
        man = simulate("maneuver", "csmc", gains=gs, seed=0, backend=backend, progress=False,
                       duration=QUICK_DURATIONS["maneuver"] if quick else None)
        calm = ({n: float("nan") for n in INPUTS} if quick else smooth_chattering(
            simulate("maneuver", "csmc", gains=gs, disturbance="none", seed=0, backend=backend, progress=False)))
        k = hov.t >= t_from
        step = np.diff(hov.d_hat[k][:, 3:6], axis=0)
        out["methods"][method] = {
            "d2_step_rms": float(np.sqrt(np.mean(step ** 2))),
            "hover_position_rms_m": float(np.sqrt(np.mean(np.sum((hov.x[:, 0:3] - hov.P_r) ** 2, axis=1)))),
            "maneuver_chattering": man.metrics["chattering"],
            "maneuver_chattering_smooth_segments": smooth_chattering(man),
            "maneuver_chattering_smooth_no_disturbance": calm,
            "maneuver_rms_error": man.metrics["rms_error"]}
    e = out["methods"]["explicit-euler"]
    out["ratios_by_method"] = {m: _ratios(e, out["methods"][m]) for m in FTDO_DISCRETIZATIONS if m != "explicit-euler"}
    out["ratios"] = {k.replace("method", "implicit"): v for k, v in out["ratios_by_method"]["implicit"].items()}
    return out


def discretization_study(quick: bool = False, backend: str = "auto",
                         stage: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The whole study: :func:`observer_study` and :func:`closed_loop_targets`.

    Parameters
    ----------
    quick : bool, default False
        Shorter observer runs (4 s) and the quick closed-loop durations.
    backend : {"auto", "c", "casadi"}
        Simulation backend of the closed-loop part.
    stage : callable, optional
        Called with each part's name as it starts (a :class:`heli_sym.progress.Progress`).

    Returns
    -------
    dict
        ``{"observer": ..., "closed_loop": ...}``.
    """
    say = stage or (lambda name: None)
    say("observers: every sample time and method")
    observer = observer_study(duration=4.0 if quick else DURATION)
    say("closed loop: hover and maneuver flights per method")
    return {"observer": observer, "closed_loop": closed_loop_targets(quick, backend)}


def _slope_text(slope: Any, errors: Any) -> str:
    if slope is not None and np.isfinite(slope):
        return f"{slope:.2f}"
    return "exact (error 0 at every h)" if errors is not None and not np.any(np.asarray(errors, float)) else "n/a"


def _ratio_text(v: Any) -> str:
    return f"{v:.2f}" if v is not None and np.isfinite(v) else "n/a"


def format_study(result: dict[str, Any]) -> str:
    """Text summary of :func:`discretization_study`: the log-log slopes and the closed-loop ratios.

    A slope is ``exact`` where the state's error is 0 at every sample time (no slope to fit);
    a ratio is ``n/a`` where it is undefined (a run too short for a smooth segment, an input that does not chatter).

    Parameters
    ----------
    result : dict
        :func:`discretization_study`'s result.

    Returns
    -------
    str
    """
    lines = []
    for name, entry in result["observer"]["observers"].items():
        for method, d in entry["methods"].items():
            errs = d.get("error") or [None] * len(d["slope"])
            slopes = ", ".join(f"z_{i}: {_slope_text(s, e)} (Levant {o})" for i, (s, o, e) in
                               enumerate(zip(d["slope"], d["expected_order"], errs)))
            lines.append(f"{name:26} {method:15} log-log slopes {slopes}")
    for method, r in result["closed_loop"]["ratios_by_method"].items():
        lines.append(f"{method}: d_2 step RMS explicit/{method}: {r['d2_step_rms_explicit_over_method']:.1f}x; "
                     f"hover position RMS {method}/explicit: {r['hover_position_rms_method_over_explicit']:.3f}; "
                     f"maneuver chattering explicit/{method}: "
                     + ", ".join(f"{k} {_ratio_text(v)}" for k, v in r["maneuver_chattering_explicit_over_method"].items())
                     + "; smooth segments: "
                     + ", ".join(f"{k} {_ratio_text(v)}" for k, v in
                                 r["maneuver_chattering_smooth_segments_explicit_over_method"].items()))
    return "\n".join(lines)

