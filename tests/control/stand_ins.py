"""Stand-ins shared by the direct controller tests (test_csmc, test_smc, test_endo_smc).

Small, known CasADi Functions in place of the derived model terms (monkeypatched into
``heli_sym.control.base.derive_terms``, so no derivation runs), and numpy versions of the
rotation matrix of eq. (2) and the input allocation of eq. (4) for the references.  A plain
module beside the tests (pytest puts this folder on ``sys.path``), not a conftest, so the
mutation driver's ``--noconftest`` runs see it too.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np

__all__ = ["fake_terms", "FAKE", "num", "rot", "allocate"]


def fake_terms(g_psi=None, psi_dot=None):
    """The stand-in derived terms (f_p, K, f_psi, g_psi, xi3, xi4, psi_dot).

    ``g_psi(Theta)`` and ``psi_dot(Theta, Omega)`` may be given as expression builders (a test
    that needs those terms shaped otherwise); by default the forms of eq. (7)'s shape.
    """
    Th, Om, T, Td = ca.SX.sym("Theta", 3), ca.SX.sym("Omega", 3), ca.SX.sym("T_m"), ca.SX.sym("T_m_dot")
    g_psi = g_psi or (lambda Th: ca.horzcat(0.1, ca.sin(Th[0]) / ca.cos(Th[1]), ca.cos(Th[0]) / ca.cos(Th[1]), 0.2))
    psi_dot = psi_dot or (lambda Th, Om: Om[2] / ca.cos(Th[1]) + 0.1 * Om[1])
    F = ca.Function
    return SimpleNamespace(
        f_p=F("f_p", [Th, Om, T, Td], [ca.vertcat(ca.sin(Th[0]) * T * 0.01 + Om[1], Om[0] * Td * 0.02 - Th[2],
                                                   0.3 * Om[2] * T * 0.01 + ca.cos(Th[1]))]),
        K=F("K", [T], [ca.vertcat(ca.horzcat(T, 0.3, 0.1), ca.horzcat(0.2, -0.5 * T, 0.4),
                                  ca.horzcat(0.1, 0.5, 1.5 + 0.01 * T))]),
        f_psi=F("f_psi", [Th, Om], [Om[0] * Om[2] + 0.5 * ca.sin(Th[1])]),
        g_psi=F("g_psi", [Th], [g_psi(Th)]),
        xi3=F("xi3", [Th, T], [ca.vertcat(-T * ca.sin(Th[1]) / 8, T * ca.sin(Th[0]) / 8, 9.81 - T * ca.cos(Th[0]) / 8)]),
        xi4=F("xi4", [Th, Om, T, Td], [ca.vertcat(Om[1] * T / 8 + Td * 0.01, -Om[0] * T / 8 + Th[2], Td / 8 - Om[2])]),
        psi_dot=F("psi_dot", [Th, Om], [psi_dot(Th, Om)]),
    )


FAKE = fake_terms()


def num(fn, *a):
    return np.array(fn(*a), float).squeeze()


def rot(Th):
    c, s_ = math.cos, math.sin
    ph, th, ps = Th
    return np.array([[c(th) * c(ps), s_(ph) * s_(th) * c(ps) - c(ph) * s_(ps), c(ph) * s_(th) * c(ps) + s_(ph) * s_(ps)],
                     [c(th) * s_(ps), s_(ph) * s_(th) * s_(ps) + c(ph) * c(ps), c(ph) * s_(th) * s_(ps) - s_(ph) * c(ps)],
                     [-s_(th), s_(ph) * c(th), c(ph) * c(th)]])


def allocate(p, T, V, Om, ut):
    """d_col from T_m and w, then eq. (4) for [d_lon, d_lat, d_ped] (numpy)."""
    d_col = (-T / p.m + p.g - p.Z_w * V[2]) / p.Z_col
    J, A, B = np.array(p.J_mat), np.array(p.A_mat), np.array(p.B_mat)
    gyro = np.linalg.solve(J, np.cross(Om, J @ Om))
    rest = np.linalg.solve(B[:, 1:4], ut[0:3] + gyro - A @ Om - B[:, 0] * d_col)
    return np.concatenate([[d_col], rest])
