"""The proposed controller: continuous SMC with finite-time disturbance observers (eq. 10-25, 30-35)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from heli_sym.control.base import SURFACE_LAYOUT, Controller, StepParts, surface_layout
from heli_sym.control.observers import (euler_step, ftdo_rhs, implicit_first_order_step, implicit_outputs,
                                        implicit_step, livne_levant_step, sig)
from heli_sym.params import GainSet

__all__ = ["CSMC", "sliding_norm_term"]


def sliding_norm_term(sigma: Any, K_P: Any, alpha: Any) -> Any:
    """K_P sigma / ||sigma||^(1 - alpha), 0 at sigma = 0 (Euclidean norm; conventions).

    Parameters
    ----------
    sigma : casadi.SX
        The 3-vector sliding variable sigma_P.
    K_P : casadi.SX
        Diagonal of K_P (3 entries).
    alpha : casadi.SX
        The exponent alpha_1, 0 < alpha_1 < 1.

    Returns
    -------
    casadi.SX
    """
    n = ca.norm_2(sigma)
    return ca.if_else(n > 0, K_P * sigma * ca.if_else(n > 0, n, 1) ** (alpha - 1), ca.DM.zeros(3))


class CSMC(Controller):
    """The proposed continuous SMC with FTDOs (eq. 10-25, 30, 32, 33, 35).

    Memory: ``[T_m, T_m_dot, z^1_0..z^1_3 (3 each), z^2_0, z^2_1 (3 each), z^3_0, z^3_1]``.
    With ``discretization = "implicit"`` the z^1_0, z^2_0, z^3_0 slots hold the prior
    ``z_0 + h * drift`` of the next sample and all three observers are corrected
    at the start of the step, with the new measurement (backward Euler:
    :func:`heli_sym.control.observers.implicit_first_order_step` for d_2, d_3 in
    closed form, :func:`heli_sym.control.observers.implicit_step` for the third-order
    d_1, a fixed number of Newton steps on its scalar equation); the law then takes
    d_1 and its derivatives from :func:`heli_sym.control.observers.implicit_outputs`
    (linear combinations of the corrected states, exact on cubics; where explicit Euler
    uses z^1_1, z^1_2 and v_1, v_2, the implicit law uses y_1, y_2 and y_2, y_3), and the
    first-order observers' corrected z_1 (their y_1).
    With ``discretization = "livne-levant"`` the d_1 observer is advanced by
    :func:`heli_sym.control.observers.livne_levant_step` (explicit Euler plus the Taylor
    terms ``h^2/2 z^1_2 + h^3/6 z^1_3`` on z^1_0 and ``h^2/2 z^1_3`` on z^1_1); the
    first-order d_2, d_3 observers have no Taylor term and step as in explicit Euler.
    """

    name = "csmc"
    title = "CSMC + FTDO (proposed)"
    memory_names = ("T_m", "T_m_dot", *[f"z1_{i}_{a}" for i in range(4) for a in "xyz"],
                    *[f"z2_{i}_{a}" for i in range(2) for a in "xyz"], "z3_0", "z3_1")
    _LAYOUT = SURFACE_LAYOUT + [("K_P", 3), ("K_psi", 1), ("alpha1", 1), ("alpha2", 1), ("lambda1", 4), ("L1", 1),
                          ("lambda2", 2), ("L2", 1), ("lambda3", 2), ("L3", 1)]

    def gain_layout(self, gains: GainSet) -> list[tuple[str, Any]]:
        c, f = gains.csmc, gains.ftdo
        return surface_layout(gains) + [
            ("K_P", c.K_P), ("K_psi", c.K_psi), ("alpha1", c.alpha1), ("alpha2", c.alpha2),
            ("lambda1", f.lambda1), ("L1", f.L1), ("lambda2", f.lambda2), ("L2", f.L2),
            ("lambda3", f.lambda3), ("L3", f.L3)]

    def memory0_expr(self, x0: Any) -> ca.SX:
        """T_m = m g, T_m_dot = 0; z_0's at the measured xi_2, xi_4, xi_6; estimates 0 (conventions).

        ``[T_m, T_m_dot, z^1_0 = V, z^1_1..3 = 0, z^2_0 = xi_4, z^2_1 = 0, z^3_0 = psi_dot, z^3_1 = 0]``.
        """
        return self._observer_memory0_expr(x0)

    def estimate_floor(self, gains: GainSet, h: float) -> np.ndarray:
        """2 lambda_1 L h for the first-order FTDOs (their estimate steps by at most lambda_1 L h in both modes)."""
        f = gains.ftdo
        return np.array([0, 0, 0] + [2 * f.lambda2[1] * f.L2 * h] * 3 + [2 * f.lambda3[1] * f.L3 * h])

    def parts(self, x: Any, rP: Any, rpsi: Any, mem: Any, p: Any, h: float) -> StepParts:
        g = self._take(p, self._LAYOUT)
        T, Td = mem[0], mem[1]
        z1 = [mem[2 + 3 * i:5 + 3 * i] for i in range(4)]
        z2 = [mem[14:17], mem[17:20]]
        z3 = [mem[20], mem[21]]
        s = self._signals(x, T, Td, rP, rpsi)
        implicit = self.discretization == "implicit"
        if implicit:
            # backward Euler over [t_{k-1}, t_k]: memory holds the prior z_0 + h * drift (drift = the input held
            # over that interval), the correction uses the new sample, and the law uses the updated estimate
            z2 = list(implicit_first_order_step(z2[0], z2[1], s["xi4"], 0.0, g["lambda2"][0], g["lambda2"][1],
                                                g["L2"], h)[:2])
            z3 = list(implicit_first_order_step(z3[0], z3[1], s["xi6"], 0.0, g["lambda3"][0], g["lambda3"][1],
                                                g["L3"], h)[:2])
        lam1 = [g["lambda1"][i] for i in range(4)]
        # FTDO for d_1 (10)-(17): z_0 estimates xi_2, drift xi_3
        if implicit:  # the estimates are linear combinations of the corrected states (no sig(e, 1/4) in them)
            z1, _, _ = implicit_step(z1, s["V"], 0.0, lam1, g["L1"], h)
            y = implicit_outputs(z1, h)
            d1, d1_dot, v1_1, v1_2 = y[1], y[2], y[2], y[3]
        else:
            z1_dot, v1 = ftdo_rhs(z1, s["V"], s["xi3"], lam1, g["L1"])
            d1, d1_dot, v1_1, v1_2 = z1[1], z1[2], v1[1], v1[2]
        # sliding surface (30) and position law (32)
        sigma = (s["e4"] + d1_dot) + g["Lambda3"] * (s["e3"] + d1) + g["Lambda2"] * s["e2"] + g["Lambda1"] * s["e1"]
        rhs = (s["f_p"] - s["Pr4"] + z2[1] + v1_2 + g["Lambda3"] * (s["e4"] + v1_1)
               + g["Lambda2"] * (s["e3"] + d1) + g["Lambda1"] * s["e2"]
               + sliding_norm_term(sigma, g["K_P"], g["alpha1"]))
        tau_pos = self._position_input(s, T, rhs)
        # yaw surface (33) and law (35)
        sigma_psi = s["epsi2"] + g["lambda4"] * s["epsi1"]
        yaw_rhs = -s["psir2"] + z3[1] + g["lambda4"] * s["epsi2"] + g["K_psi"] * sig(sigma_psi, g["alpha2"])
        tau_psi = self._yaw_input(s, tau_pos, yaw_rhs)
        u_t = ca.vertcat(tau_pos[0], tau_pos[1], tau_psi, tau_pos[2])  # [tau_phi, tau_theta, tau_psi, T~_m]
        P4, psidd = self._nominal_accels(s, T, u_t)
        # FTDOs for d_2 (18)-(21) and d_3 (22)-(25)
        if implicit:  # the priors of the next sample: this step's input is held over [t_k, t_k+1]
            z1_next = [z1[0] + h * s["xi3"], *z1[1:]]
            z2_next, z3_next = [z2[0] + h * P4, z2[1]], [z3[0] + h * psidd, z3[1]]
        else:
            z2_dot, _ = ftdo_rhs(z2, s["xi4"], P4, [g["lambda2"][0], g["lambda2"][1]], g["L2"])
            z3_dot, _ = ftdo_rhs(z3, s["xi6"], psidd, [g["lambda3"][0], g["lambda3"][1]], g["L3"])
            z2_next, z3_next = euler_step(z2, z2_dot, h), euler_step(z3, z3_dot, h)
            z1_next = (livne_levant_step(z1, z1_dot, h) if self.discretization == "livne-levant"
                       else euler_step(z1, z1_dot, h))
        mem_next = ca.vertcat(T + h * Td, Td + h * u_t[3], *z1_next, *z2_next, *z3_next)
        return StepParts(self._allocate(s, T, u_t), mem_next, ca.vertcat(sigma, sigma_psi),
                         ca.vertcat(d1, z2[1], z3[1]), T)
