"""The derivation with its claims: the paper's printed equations checked against it (:func:`derive`).

Every claim is computed twice where possible: numerically at random points
with CasADi (always), and symbolically with sympy (the residual between the
printed and the derived form must reduce to zero modulo sin^2 + cos^2 = 1).
A claim *fails* when the printed form differs from the derived one; the
failing entries and the size of the difference are part of the result.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np
import sympy as sp

from heli_sym.checks import Check
from heli_sym.model import printed
from heli_sym.model.derivation import derive_terms, eval_many, sample_points, symbolic_zero, sympy_forms
from heli_sym.model.relative_degree import RelativeDegree, nominal_relative_degree, relative_degree
from heli_sym.model.plant import SYMPY, attitude_kinematics, rotation_matrix
from heli_sym.params import HelicopterParams

__all__ = ["TOL", "STAGES", "Derivation", "derive", "build_claims"]

TOL = 1e-9  # relative tolerance of the numerical comparison


def _compare(derived: Any, claimed: Any, ext: Any, pts: dict[str, np.ndarray]) -> dict[str, Any]:
    """Max relative difference per entry over the samples and the entries that differ."""
    a, b = eval_many([derived, claimed], ext, pts)
    err = np.abs(a - b) / (1.0 + np.abs(b))
    err = np.where(np.isfinite(err), err, np.inf)  # a NaN/inf anywhere is a difference, never a match
    per_entry = err.max(axis=2)
    bad = [(int(i) + 1, int(j) + 1) for i, j in zip(*np.nonzero(~(per_entry <= TOL)))]
    return {"max_rel_err": float(per_entry.max()), "differing_entries": bad, "n_points": int(a.shape[2])}


def _symbolic(derived: Any, claimed: Any, angles: list[sp.Symbol]) -> list[tuple[int, int]] | None:
    if derived is None:
        return None
    return [(i + 1, j + 1) for i, j in symbolic_zero(sp.Matrix(derived) - sp.Matrix(claimed), angles)]


def _make(cid: str, title: str, num: dict[str, Any], sym: list[tuple[int, int]] | None,
          what: str, extra: str = "") -> Check:
    ok_num = not num["differing_entries"]
    ok_sym = sym is None or not sym
    status = "pass" if ok_num and ok_sym else "fail"
    if ok_num and ok_sym:
        how = f"matches the derivation at {num['n_points']} random points (max rel. diff {_bucket(num['max_rel_err'])})"
        how += ", symbolic residual 0" if sym is not None else " (numeric check only: no symbolic form)"
    else:
        entries = num["differing_entries"] or sym
        how = (f"differs from the derivation at entries {_fmt_entries(entries)} "
               f"(max rel. diff {num['max_rel_err']:.3g})")
        if sym is not None:
            how += f"; symbolic residual non-zero at {_fmt_entries(sym)}" if sym else "; symbolic residual 0 (!)"
    data = {"equation": what, **num, "symbolic_differing_entries": sym, "symbolic": sym is not None}
    return Check(cid, title, status, how + (f"; {extra}" if extra else ""), data)


def _bucket(x: float) -> str:
    """Platform-stable rendering of a round-off sized number."""
    for lim in (1e-14, 1e-12, 1e-10):
        if x <= lim:
            return f"<= {lim:.0e}"
    return f"{x:.1e}"


def _fmt_entries(entries: list[tuple[int, int]] | None) -> str:
    return ", ".join(f"({i},{j})" for i, j in (entries or [])) or "-"


def build_claims(params: Any, pieces: dict[str, Any], pts: dict[str, np.ndarray],
                 sym: dict[str, Any], rd: dict[str, Any]) -> list[Check]:
    """All claim checks; see module docstring."""
    ext = pieces["ext"]
    X, w = ext.X, ext.w
    Theta, Omega, T_m, T_m_dot = X[6:9], X[9:12], X[12], X[13]
    f_d, tau_d = w[0:3], w[3:6]
    Ls, Lpsi = pieces["Ls"], pieces["Lpsi"]
    m, J = params.m, params.J
    have_sym = bool(sym)
    ang = sym.get("angles", [])
    sTheta = sym.get("Theta")
    sX = sym["ext"].X if have_sym else None
    checks: list[Check] = []

    # -- eq. (2): R is a rotation; Pi derived from R_dot = R S(Omega) ------
    R = rotation_matrix(Theta)
    num = _compare(ca.vertcat(ca.vec(R.T @ R), ca.det(R)), ca.vertcat(ca.vec(ca.DM.eye(3)), 1), ext, pts)
    sR = sym.get("R")
    s_rot = sp.Matrix([*(sR.T @ sR), sR.det()]) if have_sym else None
    checks.append(_make("claim.eq2.R", "eq. (2): R(Theta) is a rotation (R^T R = I, det R = 1)", num,
                        _symbolic(s_rot, sp.Matrix([*sp.eye(3), 1]), ang), "R^T R = I, det R = 1"))
    num = _compare(attitude_kinematics(Theta), printed.Pi_eq2(Theta), ext, pts)
    checks.append(_make("claim.eq2.Pi", "eq. (2): printed Pi(Theta) equals the Pi derived from R_dot = R S(Omega)",
                        num, _symbolic(attitude_kinematics(sTheta, SYMPY) if have_sym else None,
                                       printed.Pi_eq2(sTheta, SYMPY) if have_sym else None, ang),
                        "Theta_dot = Pi(Theta) Omega"))

    # -- thrust definitions: does eq. (3) reproduce eq. (1)? ---------------
    w_z, d_col = X[5], X[0]  # any two free scalars serve as w and d_col
    e3 = ca.DM([0, 0, 1])
    V_dot_eq1 = params.g * e3 + R @ e3 * (-params.g + params.Z_w * w_z + params.Z_col * d_col)
    for cid, fn, where in (("claim.eq1.thrust_text", printed.thrust_after_eq1, "the text after eq. (1)"),
                           ("claim.eq3.thrust", printed.thrust_section_2_2, "section 2.2")):
        T = fn(params.m, params.g, params.Z_w, params.Z_col, w_z, d_col)
        V_dot_eq3 = params.g * e3 - R @ e3 * T / params.m
        checks.append(_make(cid, f"T_m as defined in {where} turns eq. (1) into eq. (3)",
                            _compare(V_dot_eq3, V_dot_eq1, ext, pts), None, "V_dot of (3) = V_dot of (1)"))

    # -- xi_3, xi_4: definitions before eq. (8) -----------------------------
    nominal_acc = printed.xi3_definition(params.g, params.m, Theta, T_m)
    num = _compare(Ls[2], nominal_acc, ext, pts)
    dist_in_xi3 = ext.disturbance_gain(Ls[2]) @ w  # 0 means xi3_dot = xi4 exactly in (8)
    true_minus_xi3 = ext.disturbance_gain(Ls[1]) @ w  # true P_ddot - xi_3 under disturbances
    dnum = _compare(ca.vertcat(dist_in_xi3, true_minus_xi3), ca.DM.zeros(6, 1), ext, pts)
    exact = not any(i <= 3 for i, _ in dnum["differing_entries"])
    status = "pass" if not num["differing_entries"] and exact else "fail"
    deviates = any(i > 3 for i, _ in dnum["differing_entries"])
    detail = (f"xi_3 = g e3 - R e3 T_m/m equals P_ddot of the nominal model (3) ({_bucket(num['max_rel_err'])}); "
              f"xi_3_dot = xi_4 holds exactly with disturbances ({'yes' if exact else 'no'}); ")
    if status == "pass" and deviates:
        status = "warn"
        detail += ("but with f_d != 0 the true P_ddot differs from xi_3 by d_1, so 'xi_3 = P_ddot, xi_4 = P^(3)' "
                   "holds only for the nominal model: in (8) xi_3, xi_4 are the nominal expressions")
    checks.append(Check("claim.eq8.xi", "xi_3 = P_ddot, xi_4 = P^(3) (definitions before eq. 8)", status, detail,
                        {"nominal": num, "disturbed": dnum}))

    # -- eq. (5)-(6) --------------------------------------------------------
    early = ca.vertcat(*[ca.vec(ca.densify(ext.input_gain(Ls[k]))) for k in range(3)], pieces["D_P"][:, 2])
    num = _compare(early, ca.DM.zeros(early.shape), ext, pts)
    checks.append(_make("claim.eq5.structure",
                        "eq. (5): u~ first appears in P^(4), and tau~_psi does not appear there", num, None,
                        "L_G L_f^k P = 0 for k < 3; column tau~_psi of L_G L_f^3 P = 0"))
    sLs = sym.get("Ls")
    s_m = sym.get("m")
    num = _compare(Ls[4], printed.f_p_eq6(Theta, Omega, T_m, T_m_dot, m), ext, pts)
    checks.append(_make("claim.eq6.f_p", "eq. (6): f_p = -(1/m) R S^2 e3 T_m - (2/m) R S e3 T_m_dot", num,
                        _symbolic(sLs[4] if have_sym else None,
                                  printed.f_p_eq6(sTheta, sX[9:12, 0], sX[12], sX[13], s_m, SYMPY) if have_sym else None,
                                  ang), "drift of P^(4)"))
    num = _compare(pieces["D_P"][:, [0, 1, 3]], printed.input_matrix_eq5(Theta, T_m, m), ext, pts)
    checks.append(_make("claim.eq6.K", "eq. (5)-(6): the input part of P^(4) is -(1/m) R K(T_m)", num,
                        _symbolic(sym["D_P"][:, [0, 1, 3]] if have_sym else None,
                                  printed.input_matrix_eq5(sTheta, sX[12], s_m, SYMPY) if have_sym else None, ang),
                        "L_G L_f^3 P, columns (tau~_phi, tau~_theta, T~_m)"))

    # -- eq. (7) --------------------------------------------------------------
    Theta_dot = attitude_kinematics(Theta) @ Omega
    num = _compare(Lpsi[2], printed.f_psi_eq7(Theta, Omega, Theta_dot), ext, pts)
    sTd = attitude_kinematics(sTheta, SYMPY) @ sX[9:12, 0] if have_sym else None
    checks.append(_make("claim.eq7.f_psi", "eq. (7): printed f_psi (with phi_dot, theta_dot from Pi Omega)", num,
                        _symbolic(sym["Lpsi"][2] if have_sym else None,
                                  sp.Matrix([printed.f_psi_eq7(sTheta, sX[9:12, 0], sTd, SYMPY)]) if have_sym else None,
                                  ang), "drift of psi_ddot",
                        extra="the printed expression has an unbalanced parenthesis; read as two bracketed terms"))
    num = _compare(pieces["g_psi"], printed.psi_input_row_eq7(Theta), ext, pts)
    checks.append(_make("claim.eq7.inputs", "eq. (7): psi_ddot input coefficients [0, S_phi/C_theta, C_phi/C_theta, 0]",
                        num, _symbolic(sym["g_psi"] if have_sym else None,
                                       printed.psi_input_row_eq7(sTheta, SYMPY) if have_sym else None, ang),
                        "L_G L_f psi"))

    # -- eq. (8)-(9): disturbance channels -----------------------------------
    Jinv_tau = ca.vertcat(tau_d[0] / J[0], tau_d[1] / J[1], tau_d[2] / J[2])
    d_args = lambda fn, td: fn(Theta, Omega, T_m, f_d, td)  # noqa: E731
    chan = {
        "d1": (pieces["d1"], printed.d1_eq9(Theta, f_d, m), "(1/m) R f_d"),
        "d2": (pieces["d2"], printed.d2_eq9(Theta, T_m, tau_d, m, J), "(1/m) R T_m [J_2^-1 tau_d2, -J_1^-1 tau_d1, 0]"),
        "d3": (pieces["d3"], printed.d3_eq9(Theta, tau_d, J), "(S_phi/C_theta) J_2^-1 tau_d2 + (C_phi/C_theta) J_3^-1 tau_d3"),
    }
    for name, (fn, claim, formula) in chan.items():
        derived = d_args(fn, tau_d)
        num = _compare(derived, claim, ext, pts)
        # alternative readings, computed: tau_d a torque (Omega_dot += J^-1 tau_d), f_d a body force
        alt_torque = _compare(d_args(fn, Jinv_tau), claim, ext, pts)
        alt_neg = _compare(-d_args(fn, Jinv_tau), claim, ext, pts)
        alt_force = _compare(fn(Theta, Omega, T_m, R @ f_d / m, tau_d), claim, ext, pts)
        notes = []
        if num["differing_entries"]:
            if not alt_force["differing_entries"] and name == "d1":
                notes.append("it matches if f_d were a body-frame force (V_dot += R f_d / m), not the acceleration of eq. (1)")
            elif not alt_torque["differing_entries"]:
                notes.append("it matches if tau_d were a torque (Omega_dot += J^-1 tau_d), not the term of eq. (1)")
            elif not alt_neg["differing_entries"]:
                notes.append("with tau_d read as a torque (J^-1 tau_d) it matches up to its overall sign")
            else:
                notes.append("no tested reading (torque, body force, sign) reproduces it")
            notes.append("heli-sym uses the derived channel")
        checks.append(_make(f"claim.eq9.{name}", f"eq. (9): {name} = {formula}", num, None,
                            f"disturbance entering {name}", extra="; ".join(notes)))

    # -- relative degree (section 2.2) ---------------------------------------
    nom, ext_rd = rd["nominal"], rd["extended"]
    ok = nom.total == 8 and nom.zero_dynamics_dim == 4
    status = "pass" if ok and nom.well_defined else ("warn" if ok else "fail")
    detail = (f"per-output relative degrees (x, y, z, psi) = {tuple(nom.degrees)}, total {nom.total}, "
              f"n - r = {nom.zero_dynamics_dim}; decoupling matrix rank {nom.decoupling_rank_max} of 4 "
              f"at {nom.n_points} points")
    if ok and not nom.well_defined:
        detail += (" -- the count r = 8 holds, but the vector relative degree is not defined (T_m alone enters P_ddot), "
                   "which is why the dynamic extension is needed")
    checks.append(Check("claim.sec2.relative_degree_nominal", "model (3): n = 12, total relative degree r = 8, 4-D zero dynamics",
                        status, detail, nom.to_dict()))
    ok = ext_rd.total == 14 and ext_rd.zero_dynamics_dim == 0 and ext_rd.well_defined
    detail = (f"per-output relative degrees {tuple(ext_rd.degrees)}, total {ext_rd.total} = n_e, decoupling matrix "
              f"nonsingular at all {ext_rd.n_points} points (rank {ext_rd.decoupling_rank_min})")
    if ext_rd.singular_set:
        detail += f"; det = {ext_rd.decoupling_det}, singular where " + ", ".join(ext_rd.singular_set)
    checks.append(Check("claim.sec2.relative_degree_extended", "extended model: n_e = 14, r_e = 14, no zero dynamics",
                        "pass" if ok else "fail", detail, ext_rd.to_dict()))
    return checks


@dataclass
class Derivation:
    """Everything derived from the model; see :func:`derive`.

    Attributes
    ----------
    f_p : casadi.Function
        ``f_p(Theta, Omega, T_m, T_m_dot) -> 3x1`` (eq. 6).
    K : casadi.Function
        ``K(T_m) -> 3x3`` (eq. 6).
    f_psi : casadi.Function
        ``f_psi(Theta, Omega) -> 1x1`` (eq. 7).
    g_psi : casadi.Function
        ``g_psi(Theta) -> 1x4``, coefficients of u~ in psi_ddot (eq. 7).
    xi3, xi4, psi_dot : casadi.Function
        ``xi3(Theta, T_m)``, ``xi4(Theta, Omega, T_m, T_m_dot)``, ``psi_dot(Theta, Omega)``.
    d1, d2, d3 : casadi.Function
        Disturbance channels of eq. (8)-(9) as functions of
        ``(Theta, Omega, T_m, f_d, tau_d)``.
    relative_degree : dict
        ``{"nominal": RelativeDegree, "extended": RelativeDegree}``.
    claims : list of Check
        Each printed equation checked against the derivation.
    sympy_forms : dict
        Closed forms for rendering.
    """

    params: HelicopterParams
    f_p: ca.Function
    K: ca.Function
    f_psi: ca.Function
    g_psi: ca.Function
    xi3: ca.Function
    xi4: ca.Function
    psi_dot: ca.Function
    d1: ca.Function
    d2: ca.Function
    d3: ca.Function
    relative_degree: dict[str, RelativeDegree]
    claims: list[Check]
    sympy_forms: dict[str, Any]

    @property
    def all_claims_hold(self) -> bool:
        return all(c.status == "pass" for c in self.claims)


#: Stages of a derivation, as :func:`derive` reports them to its ``progress``.
STAGES = ("deriving the model terms (dynamic extension, f_p, K(T_m), f_psi)", "relative degrees",
          "sympy closed forms", "checking the printed claims")


def _derive_uncached(params: HelicopterParams, n_points: int, symbolic: bool,
                     stage: Callable[[str], Any] | None = None) -> Derivation:
    stage = stage or (lambda _: None)
    stage(STAGES[0])
    t = derive_terms(params)
    pieces = t.pieces
    ext = pieces["ext"]
    X = ext.X

    pts = sample_points(n_points)
    stage(STAGES[1])
    ext_rd, D_ext = relative_degree("extended", X, ext.f, ext.G, [X[0], X[1], X[2], X[8]],
                                     ["x", "y", "z", "psi"], pts["X"])
    rd = {"nominal": nominal_relative_degree(params, pts["X"]), "extended": ext_rd}
    if symbolic:
        stage(STAGES[2])
    sym = sympy_forms(params) if symbolic else {}
    if sym:
        rd["extended"].decoupling_det = sp.sstr(sym["decoupling_det"])
        rd["extended"].singular_set = sym["singular_set"]
    stage(STAGES[3])
    claims = build_claims(params, pieces, pts, sym, rd)
    return Derivation(params, t.f_p, t.K, t.f_psi, t.g_psi, t.xi3, t.xi4, t.psi_dot, t.d1, t.d2, t.d3,
                      rd, claims, sym)


_DERIVED: dict[tuple[Any, ...], Derivation] = {}  # least recently used first
_DERIVED_MAX = 4
_DERIVED_LOCK = threading.Lock()  # the report's sections derive from threads


def derive(params: HelicopterParams | None = None, *, n_points: int = 1000, symbolic: bool = True,
           progress: Callable[[str], Any] | None = None) -> Derivation:
    """Derive f_p, K(T_m), f_psi, the disturbance channels and the relative degrees.

    Parameters
    ----------
    params : HelicopterParams, optional
        Helicopter parameters; the paper's eq. (50) by default.
    n_points : int, default 1000
        Random points for the numerical claim checks (>= 1).
    symbolic : bool, default True
        Also run the sympy checks and build the closed forms.
    progress : callable, optional
        Called with the name of each stage (:data:`STAGES`) as it starts, e.g. a
        :class:`heli_sym.progress.Progress`; a derivation already made in this process
        (the last four are kept) calls nothing.

    Returns
    -------
    Derivation
    """
    if params is None:
        params = HelicopterParams()
    if not isinstance(params, HelicopterParams):
        raise TypeError(f"params must be HelicopterParams, got {type(params).__name__}")
    if int(n_points) < 1:
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    key = (params, int(n_points), bool(symbolic))
    with _DERIVED_LOCK:
        if key in _DERIVED:
            _DERIVED[key] = _DERIVED.pop(key)  # the most recently used last
            return _DERIVED[key]
    der = _derive_uncached(params, int(n_points), bool(symbolic), progress)  # one that raises evicts nothing
    with _DERIVED_LOCK:
        _DERIVED[key] = der
        while len(_DERIVED) > _DERIVED_MAX:
            del _DERIVED[next(iter(_DERIVED))]
    return der
