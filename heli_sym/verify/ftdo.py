"""Conditions on the finite-time disturbance observers (FTDO), section 3.1 of the paper.

The paper's observers, eqs. (10)-(25), are Levant's *recursive* robust exact
differentiators applied to a measured state whose derivative is
``known drift + d``.  Per axis, with the paper's index order (``lambda_0``
multiplies the top equation):

.. code-block:: text

    order n = 3 (d_1):   v0 = -l0 L^(1/4) |z0 - f|^(3/4) sign(z0 - f) + z1 ;  z0' = v0 + drift
                         v1 = -l1 L^(1/3) |z1 - v0|^(2/3) sign(z1 - v0) + z2 ; z1' = v1
                         v2 = -l2 L^(1/2) |z2 - v1|^(1/2) sign(z2 - v1) + z3 ; z2' = v2
                         v3 = -l3 L sign(z3 - v2) ;                             z3' = v3
    order n = 1 (d_2, d_3, super-twisting form):
                         v0 = -l0 L^(1/2) |z0 - f|^(1/2) sign(z0 - f) + z1 ;  z0' = v0 + drift
                         v1 = -l1 L sign(z1 - v0) ;                             z1' = v1

``z1 .. zn`` estimate ``d, d', ..., d^(n-1)``.  The known drift cancels from
the error dynamics, so every function here works on the error system with
zero drift (``f' = d``).

Index convention
----------------
Levant numbers the recursive gains the other way round: in Levant (2003) the
top equation (exponent ``n/(n+1)``) carries ``λ_n`` and the sign equation
carries ``λ_0``.  So the paper's ``lambda_i`` is Levant's ``λ_(n-i)``.
:class:`FamilyGains` stores both orders; every *argument* of this module is in
the **paper's** order.

Lipschitz constant (finding, computed by :func:`assumption_checks`)
-------------------------------------------------------------------
The error inclusion (26) of the paper, last line
``e3' ∈ -l3 L1 sign(e3 - e2) + [-L1, L1]``, holds when ``|d_1'''| <= L1``, i.e.
when ``d_1''`` (not ``d_1'''``) is Lipschitz with constant ``L1``.  Likewise the
first-order observers need ``|d_2'| <= L2`` (``d_2`` Lipschitz), not
``d_2'`` Lipschitz.  Assumption 1 as printed ("d_1^(3) has Lipschitz constant
L_1", "d_2' has Lipschitz constant L_2") is one derivative too high and admits
disturbances that defeat the observers; :func:`assumption_checks` shows it by
simulation.

Parameter families (sources)
----------------------------
``LEVANT_2003`` -- recursive, Levant's order ``λ_0..λ_5 = 1.1, 1.5, 2, 3, 5, 8``,
    stated for ``n <= 5`` in A. Levant, "Higher-order sliding modes,
    differentiation and output-feedback control", Int. J. Control 76(9-10),
    924-941, 2003.  What was confirmed from stored sources: the recursive
    ``1.1, 1.5, 2, 3`` appear as the defaults of a stored public MATLAB
    implementation of the recursive differentiator (``lambda0 = 1.1,
    lambda1 = 1.5, lambda2 = 2, lambda3 = 3``), and ``1.1 .. 5`` are reproduced
    exactly by converting the stored non-recursive table below.  The last
    value ``λ_5 = 8`` could **not** be confirmed against a stored copy of the
    paper (the stored pages of it end before section 6); it is quoted as the
    paper is commonly cited.  Orders 1..4 do not use it.
``LEVANT_2005`` -- recursive, ``1.1, 1.5, 3, 5, 8, 12`` (``n <= 5``).  The numbers
    are stored as ``lambdas = [12, 8, 5, 3, 1.5, 1.1]`` (top first) in a public
    MATLAB implementation of the recursive differentiator (which itself cites
    M. Chen, P. Shi, C.-C. Lim, IEEE TAC 60(12), 2015).  The attribution to
    A. Levant, "Homogeneity approach to high-order sliding mode design",
    Automatica 41(5), 823-830, 2005 is from the literature and was not
    confirmed against a stored copy of that paper.
``LEVANT_2018`` -- recursive ``1.1, 1.5, 2, 3, 5, 7, 10, 12, 14, 17, 20, 26, 32``
    (``n <= 12``).  It is the recursive image of the *non-recursive* table
    (Levant 2018 / Levant & Livne, e.g. "Robust exact filtering
    differentiators", Eur. J. Control 2020; also the defaults of the Robust
    Exact Differentiator toolbox of Reichhartinger et al.).  The non-recursive
    rows used here are those stored in ``Mojallizadeh/DifferentiationToolbox``
    (``E_AO_STD.m``, n = 2..7, e.g. n = 3: ``3, 4.16, 3.06, 1.1``) and in a
    stored MATLAB filtering-differentiator implementation (n <= 12).  The
    recursive and non-recursive forms are algebraically identical (see
    :func:`recursive_to_nonrecursive`); the top gain is the same in both, so
    the recursive sequence is literally the stored top gains, and converting
    it back reproduces every stored row within 0.01 (the rows are printed
    with two decimals; :data:`NONRECURSIVE_TABLE`, checked by the tests).

Super-twisting condition
------------------------
For ``n = 1`` the recursive form is exactly Levant's 1998 differentiator:
``z1 - v0 = l0 L^(1/2) |z0 - f|^(1/2) sign(z0 - f)`` so ``sign(z1 - v0) =
sign(z0 - f)``; with ``α = l1 L``, ``λ = l0 L^(1/2)`` and ``C = L`` the classical
sufficient condition ``α > C``, ``λ^2 >= 4 C (α + C) / (α - C)`` of
A. Levant, "Robust exact differentiation via sliding mode technique",
Automatica 34(3), 379-384, 1998 becomes ``l1 > 1`` and
``l0^2 >= 4 (l1 + 1) / (l1 - 1)``.  The stored copies of that paper available
here end before the condition, so the formula is quoted as it is classically
reproduced, not checked against the stored text.  It is conservative: the
Levant family ``(l0, l1) = (1.5, 1.1)`` does not satisfy it (needs
``l0 >= 9.17``) yet converges.

Simulation (the default discretisation of the project)
------------------------------------------------------
:func:`simulate_error` steps the observer with explicit Euler at ``h`` (1 ms),
fed with the exact samples of ``f = ∫ d``; ``z0(0) = f(0)``, the other ``z``
start at 0 (CONVENTIONS.md).  See its docstring for the disturbance classes
and the tolerance.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

from heli_sym.checks import Check
from heli_sym.conventions import H
from heli_sym.errors import ParameterError
from heli_sym.verify.ftdo_families import (LEVANT_2003, LEVANT_2005, LEVANT_2018, NONRECURSIVE_TABLE, OBSERVER_ORDERS,
                                         PRINTED_GAINS, FamilyGains, GainFamily,
                                         family_check, known_families, levant_families, nonrecursive_to_recursive,
                                         positivity_check, recursive_to_nonrecursive, supertwisting_check,
                                         supertwisting_condition)
from heli_sym.verify.ftdo_simulation import (MAX_SIM_STEPS, SimResult, default_tolerances, lipschitz_margin,
                                            simulate_error, simulation_fault)

__all__ = ["GainFamily", "FamilyGains", "LEVANT_2003", "LEVANT_2005", "LEVANT_2018", "NONRECURSIVE_TABLE", "PRINTED_GAINS", "OBSERVER_ORDERS", "levant_families", "known_families", "recursive_to_nonrecursive", "nonrecursive_to_recursive", "family_check", "positivity_check", "supertwisting_condition", "supertwisting_check", "MAX_SIM_STEPS", "SimResult", "default_tolerances", "simulation_fault", "simulate_error", "lipschitz_margin", "ftdo_checks", "ftdo_static_checks",
           "observer_gains_text", "assumption_checks"]


# --------------------------------------------------------------------------- bundles


_ASSUMPTION_NOTE = {
    "d1": {
        "needed": "|d_1'''| <= L1 (d_1'' Lipschitz with L1), from the last line of (26)",
        "paper_states": "d_1^(3) has Lipschitz constant L1 (i.e. |d_1^(4)| <= L1)",
    },
    "d2": {
        "needed": "|d_2'| <= L2 (d_2 Lipschitz with L2)",
        "paper_states": "d_2' has Lipschitz constant L2 (i.e. |d_2''| <= L2)",
    },
    "d3": {
        "needed": "|d_3'| <= L3 (d_3 Lipschitz with L3)",
        "paper_states": "d_3' has Lipschitz constant L3 (i.e. |d_3''| <= L3)",
    },
}


def ftdo_checks(gains: Mapping[str, Any] | Any | None = None, *, h: float = H) -> list[Check]:
    """All FTDO checks for a gain set (default: the printed gains).

    ``gains``: mapping or object with ``lambda1`` (4), ``L1``, ``lambda2`` (2),
    ``L2``, ``lambda3`` (2), ``L3`` (e.g. :class:`heli_sym.params.FTDOGains`).
    Per observer ``d1``/``d2``/``d3``: ``positive``, ``family``,
    ``supertwisting`` (first-order ones) and ``convergence`` (simulated on the
    periodic bang-bang and the adversarial class with ``|d^(n)| = L``; pass
    iff both converge; the detail states both convergence times; ``warn``,
    not simulated, when the runs would take more than :data:`MAX_SIM_STEPS` steps of ``h``).

    Parameters
    ----------
    gains : mapping, object or None, optional
        Mapping or object with ``lambda1`` (4), ``L1``, ``lambda2`` (2), ``L2``, ``lambda3`` (2), ``L3``
        (e.g. :class:`heli_sym.params.FTDOGains`); None means :data:`PRINTED_GAINS`.
    h : float, default :data:`heli_sym.conventions.H`
        Euler step of the simulations [s].

    Returns
    -------
    list of Check
        ``ftdo.<obs>.positive``, ``.family``, ``.supertwisting`` (d2, d3) and ``.convergence``.

    Raises
    ------
    ParameterError
        A gain missing, or a ``lambda`` of the wrong length.
    """
    g = _read_gains(gains)
    out: list[Check] = []
    for name, order in OBSERVER_ORDERS.items():
        lam, L = _observer_gains(g, name, order)
        static = _static_checks(name, order, lam, L)
        out += static
        pos = static[0]
        cid = f"ftdo.{name}.convergence"
        title = f"FTDO {name} converges in simulation (explicit Euler, h = {h:g} s)"
        if pos.status == "fail":
            out.append(Check(cid, title, "fail", "not simulated: gains or L not finite and > 0",
                             {"assumption": _ASSUMPTION_NOTE[name]}))
            continue
        fault = simulation_fault(order, h)  # both classes fly the same length
        if fault is not None:
            out.append(Check(cid, title, "warn", f"not simulated: {fault}", {"assumption": _ASSUMPTION_NOTE[name]}))
            continue
        runs = {m: simulate_error(order, lam, L, h=h, disturbance=m) for m in ("worst", "adversarial")}
        ok = all(r.converged for r in runs.values())

        def _t(r: SimResult) -> str:
            return f"{r.t_conv:.3f} s" if r.converged else f"not converged within T = {r.T:g} s"

        detail = (f"periodic bang-bang |d^({order})| = L: {_t(runs['worst'])}; "
                  f"adversarial: {_t(runs['adversarial'])} (tol = "
                  + ", ".join(f"{x:.3g}" for x in runs["worst"].tolerances) + ")")
        out.append(Check(cid, title, "pass" if ok else "fail", detail,
                         {"runs": {m: r.to_dict() for m, r in runs.items()},
                          "assumption": _ASSUMPTION_NOTE[name]}))
    return out


def ftdo_static_checks(gains: Mapping[str, Any] | Any | None = None) -> list[Check]:
    """The FTDO checks that need no simulation (what ``simulate`` checks before a flight).

    The same checks as :func:`ftdo_checks` makes, in its order, without the ``convergence``
    simulations: per observer ``d1``/``d2``/``d3`` ``positive``, ``family`` and
    ``supertwisting`` (first-order ones).

    Parameters
    ----------
    gains : mapping, object or None, optional
        As for :func:`ftdo_checks`; None means :data:`PRINTED_GAINS`.

    Returns
    -------
    list of Check

    Raises
    ------
    ParameterError
        A gain missing, or a ``lambda`` of the wrong length.
    """
    g = _read_gains(gains)
    return [c for name, order in OBSERVER_ORDERS.items()
            for c in _static_checks(name, order, *_observer_gains(g, name, order))]


def observer_gains_text(check_id: str, gains: Mapping[str, Any] | Any) -> str:
    """The gains an observer's check judges, as a gain file names them (``"ftdo.lambda2 = [4, 0], ftdo.L2 = 15"``).

    Parameters
    ----------
    check_id : str
        A check's id; only ``ftdo.<observer>.*`` ones belong to an observer.
    gains : mapping or object
        As for :func:`ftdo_checks` (e.g. :class:`heli_sym.params.FTDOGains`).

    Returns
    -------
    str
        Empty for a check of no observer.
    """
    parts = check_id.split(".")
    if len(parts) < 3 or parts[0] != "ftdo" or parts[1] not in OBSERVER_ORDERS:
        return ""
    lam, L = _observer_gains(_read_gains(gains), parts[1], OBSERVER_ORDERS[parts[1]])
    idx = parts[1][1]
    return f"ftdo.lambda{idx} = [{', '.join(f'{x:g}' for x in lam)}], ftdo.L{idx} = {L:g}"


def _observer_gains(g: Mapping[str, Any], name: str, order: int) -> tuple[tuple[float, ...], float]:
    """``(lambda, L)`` of observer ``name`` (``"d2"``) from :func:`_read_gains`' dict, its length checked."""
    idx = name[1]
    lam, L = g[f"lambda{idx}"], g[f"L{idx}"]
    if len(lam) != order + 1:
        raise ParameterError(f"lambda{idx} needs {order + 1} gains, got {len(lam)}")
    return lam, L


def _static_checks(name: str, order: int, lam: tuple[float, ...], L: float) -> list[Check]:
    """``positive``, ``family`` and (first order) ``supertwisting`` of one observer, positivity first."""
    out = [positivity_check(lam, L, check_id=f"ftdo.{name}.positive"),
           family_check(lam, order, L, check_id=f"ftdo.{name}.family", observer=name)]
    if order == 1:
        st = supertwisting_check(lam, L, check_id=f"ftdo.{name}.supertwisting")
        if st.status == "fail" and st.data["l1_gt_1"] and out[1].status == "pass":
            # Levant 1998's condition is sufficient only: gains of one of Levant's own families (mu >= 1) are
            # convergent by his result, so failing the condition there is not a failure of the observer
            st = dataclasses.replace(st, status="warn", detail=(
                f"{st.detail}, but the gains are Levant's family {out[1].data['match']} (mu >= 1), convergent "
                "by his result: the condition is sufficient, not necessary"))
        out.append(st)
    return out


def assumption_checks(gains: Mapping[str, Any] | Any | None = None, *, h: float = H) -> list[Check]:
    """Show numerically that Assumption 1 as printed is one derivative too weak.

    For each observer (order ``n``, gains ``lambda``, ``L``) two sine
    disturbances ``d = 1 + A sin(w t)`` are fed:

    * *as printed*: ``max|d^(n+1)| = L`` (the printed assumption) with
      ``w = 1/(2 lambda_n)``, hence ``max|d^(n)| = L/w = 2 lambda_n L`` -- twice
      what the last observer equation can follow;
    * *as needed*: ``w = 1`` rad/s, ``A = L``, so ``max|d^(n)| = L`` (and
      ``max|d^(n+1)| = L``).  A slower sine at the bound would need an
      amplitude ``L/w^n`` so large (n = 3, w = 1/8: A = 5120) that the
      explicit-Euler bias ``~ h |d^(i)| / 2`` of the lower estimates alone
      leaves the band; ``w = 1`` keeps the signal moderate.

    ``ftdo.<obs>.assumption.as_printed`` is ``fail`` when the observer does
    *not* converge although the printed assumption holds (the finding), and
    ``pass`` if it converges anyway (finding not reproduced -- the detail says
    so).  ``ftdo.<obs>.assumption.as_needed`` is ``pass`` when it converges.
    The measured signal bounds are in ``data``.  A run :func:`simulation_fault`
    refuses (two periods of a slow sine, a large ``lambda_n``: more than
    :data:`MAX_SIM_STEPS` steps; a sine too fast for ``h``, a tiny ``lambda_n``) is not
    flown: its check is ``warn``, the detail saying what the run would need.

    Parameters
    ----------
    gains : mapping, object or None, optional
        Mapping or object with ``lambda1`` (4), ``L1``, ``lambda2`` (2), ``L2``, ``lambda3`` (2), ``L3``
        (e.g. :class:`heli_sym.params.FTDOGains`); None means :data:`PRINTED_GAINS`.
    h : float, default :data:`heli_sym.conventions.H`
        Euler step of the simulations [s].

    Returns
    -------
    list of Check
        Two checks per observer d1, d2, d3.

    Raises
    ------
    ParameterError
        A gain missing, or a ``lambda`` of the wrong length.
    """
    g = _read_gains(gains)
    out: list[Check] = []
    for name, order in OBSERVER_ORDERS.items():
        idx = name[1]
        lam = g[f"lambda{idx}"]
        L = float(g[f"L{idx}"])
        if positivity_check(lam, L).status != "pass":
            for kind in ("as_printed", "as_needed"):
                out.append(Check(f"ftdo.{name}.assumption.{kind}", f"FTDO {name} assumption ({kind})", "fail",
                                 "not simulated: gains or L not finite and > 0",
                                 {"assumption": _ASSUMPTION_NOTE[name]}))
            continue
        w = 1.0 / (2.0 * float(lam[-1]))
        w_needed = 1.0
        note = _ASSUMPTION_NOTE[name]
        kp = f"max|d^({order})|"
        kq = f"max|d^({order + 1})|"

        # analytic bounds of a sine: max|d^(j)| = A w^j with A = factor L / w^n
        def bounds(factor: float, om: float) -> dict[str, float]:
            A = factor * L / om ** order
            return {
                "amplitude": A,
                f"max|d^({order})|": A * om ** order,
                f"max|d^({order + 1})|": A * om ** (order + 1),
            }

        cid, title = f"ftdo.{name}.assumption.as_printed", f"FTDO {name} under Assumption 1 as printed"
        fault = simulation_fault(order, h, "sine", sine_omega=w)
        if fault is not None:
            out.append(Check(cid, title, "warn",
                             f"not simulated: {fault} (the printed assumption's sine, w = 1/(2 lambda_{order}), "
                             "two periods)", {"assumption": note, "sine_omega": w}))
        else:
            printed = simulate_error(order, lam, L, h=h, disturbance="sine", sine_omega=w, lipschitz_factor=1.0 / w)
            bp = bounds(1.0 / w, w)
            if printed.converged:
                det = (f"finding NOT reproduced: with {kq} = {bp[kq]:.3g} <= L = {L:g} (as printed) and "
                       f"{kp} = {bp[kp]:.3g} the observer still converged (t = {printed.t_conv:.3f} s)")
            else:
                tol = printed.tolerances[-1]
                ratio = (f" = {printed.tail_max_errors[-1] / tol:.3g} x its tolerance" if tol > 0 else
                         ", its tolerance L h^(1/(n+1)) underflowing to 0")
                det = (f"{kq} = {bp[kq]:.3g} <= L = {L:g} satisfies the printed assumption, but {kp} = "
                       f"{bp[kp]:.3g} > lambda_{order} L = {float(lam[-1]) * L:.3g}: not converged within "
                       f"T = {printed.T:.3g} s (estimate of d^({order - 1}): tail error "
                       f"{printed.tail_max_errors[-1]:.3g}{ratio})")
            out.append(Check(cid, title, "pass" if printed.converged else "fail", det,
                             {"assumption": note, "sine_omega": w, "signal_bounds": bp, "run": printed.to_dict()}))
        cid, title = f"ftdo.{name}.assumption.as_needed", f"FTDO {name} under the corrected assumption"
        fault = simulation_fault(order, h, "sine", sine_omega=w_needed)
        if fault is not None:
            out.append(Check(cid, title, "warn", f"not simulated: {fault} (the corrected assumption's sine, "
                             "w = 1 rad/s, two periods)", {"assumption": note, "sine_omega": w_needed}))
            continue
        needed = simulate_error(order, lam, L, h=h, disturbance="sine", sine_omega=w_needed, lipschitz_factor=1.0)
        bn = bounds(1.0, w_needed)
        if needed.converged:
            det = (f"{kp} = {bn[kp]:.3g} <= L = {L:g} (needed form): converged in {needed.t_conv:.3f} s")
        else:
            det = f"{kp} = {bn[kp]:.3g} <= L = {L:g} (needed form): not converged within T = {needed.T:.3g} s"
        out.append(Check(cid, title, "pass" if needed.converged else "fail", det,
                         {"assumption": note, "sine_omega": w_needed, "signal_bounds": bn, "run": needed.to_dict()}))
    return out


def _read_gains(gains: Mapping[str, Any] | Any | None) -> dict[str, Any]:
    src: Any = PRINTED_GAINS if gains is None else gains
    get: Callable[[str], Any]
    if isinstance(src, Mapping):
        get = src.__getitem__
    else:
        def get(k: str) -> Any:
            return getattr(src, k)
    out: dict[str, Any] = {}
    for k in ("lambda1", "L1", "lambda2", "L2", "lambda3", "L3"):
        try:
            v = get(k)
        except (KeyError, AttributeError) as exc:
            raise ParameterError(f"FTDO gains miss {k!r}") from exc
        out[k] = tuple(float(x) for x in v) if k.startswith("lambda") else float(v)
    return out
