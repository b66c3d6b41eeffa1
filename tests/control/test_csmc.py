"""Direct, fast tests of the CSMC + FTDO step (eq. 10-25, 27, 30, 32, 33, 35) against numpy.

The derived model terms (f_p, K(T_m), f_psi, the psi input row, xi_3, xi_4, psi_dot) are replaced by
small, known CasADi functions, so that no derivation runs (the step is built in milliseconds) and the
numpy reference can evaluate the same terms: what is tested is how :class:`heli_sym.control.csmc.CSMC`
composes them — the tracking errors, the sliding surfaces, the laws, the three observers and their
discretisations, the memory layout.  These are the tests the mutation run of ``csmc.py`` uses
(docs/MUTATION.md).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import heli_sym.control.base as base
from stand_ins import FAKE
from heli_sym.control.csmc import CSMC, sliding_norm_term
from heli_sym.control.observers import implicit_step
from heli_sym.params import HelicopterParams, gains_from_dict

H = 0.01
GAINS = gains_from_dict({
    "surface": {"Lambda1": [27.0, 25.0, 23.0], "Lambda2": [9.0, 8.5, 8.0], "Lambda3": [1.1, 1.3, 0.9],
                "lambda4": 1.2},
    "csmc": {"K_P": [5.0, 15.0, 20.0], "K_psi": 2.5, "alpha1": 0.8, "alpha2": 0.7},
    "ftdo": {"lambda1": [4.0, 3.0, 3.5, 4.5], "L1": 10.0, "lambda2": [4.0, 4.5], "L2": 15.0,
             "lambda3": [3.0, 3.5], "L3": 12.0},
})




@pytest.fixture
def ctrl_for(monkeypatch):
    monkeypatch.setattr(base, "derive_terms", lambda params: FAKE)

    def make(method="explicit-euler"):
        return CSMC(HelicopterParams(), method)
    return make


def num(fn, *a):
    out = fn(*a)
    return np.array(out, float).squeeze() if not isinstance(out, (list, tuple)) else out


def nsig(e, a):
    return np.abs(e) ** a * np.sign(e)


def _first_order_rhs(z, f, drift, lam, L):
    """eq. (18)-(21) / (22)-(25) in numpy: (z_0', z_1')."""
    v0 = -lam[0] * L ** 0.5 * nsig(z[0] - f, 0.5) + z[1]
    v1 = -lam[1] * L * np.sign(z[1] - v0)
    return v0 + drift, v1


def _third_order_v(z, f, lam, L):
    """eq. (11), (13), (15), (17) in numpy."""
    v0 = -lam[0] * L ** 0.25 * nsig(z[0] - f, 0.75) + z[1]
    v1 = -lam[1] * L ** (1 / 3) * nsig(z[1] - v0, 2 / 3) + z[2]
    v2 = -lam[2] * L ** 0.5 * nsig(z[2] - v1, 0.5) + z[3]
    v3 = -lam[3] * L * np.sign(z[3] - v2)
    return [v0, v1, v2, v3]


def _implicit_first(z0, z1, f, l0, l1, L, h):
    """Backward Euler of the first-order observer, closed form (numpy, drift 0)."""
    w = z0 - f + h * z1
    a, b = h * l0 * math.sqrt(L), h * h * l1 * L
    if abs(w) <= b:
        e, s = 0.0, w / b
    else:
        r = (-a + math.sqrt(a * a + 4 * (abs(w) - b))) / 2
        e, s = math.copysign(r * r, w), math.copysign(1.0, w)
    return f + e, z1 - h * l1 * L * s


def reference(x, rP, rpsi, mem, method, p=HelicopterParams(), g=GAINS, h=H):
    """The CSMC + FTDO step written from the paper's equations, numpy only (u, mem_next, sigma, d_hat)."""
    sg, cg, fg = g.surface, g.csmc, g.ftdo
    L1_, L2_, L3_ = np.array(sg.Lambda1), np.array(sg.Lambda2), np.array(sg.Lambda3)
    T, Td = mem[0], mem[1]
    z1 = [mem[2 + 3 * i:5 + 3 * i].copy() for i in range(4)]
    z2 = [mem[14:17].copy(), mem[17:20].copy()]
    z3 = [mem[20], mem[21]]
    P, V, Th, Om = x[0:3], x[3:6], x[6:9], x[9:12]
    xi3, xi4 = num(FAKE.xi3, Th, T), num(FAKE.xi4, Th, Om, T, Td)
    xi6 = float(num(FAKE.psi_dot, Th, Om))
    f_p, K = num(FAKE.f_p, Th, Om, T, Td), num(FAKE.K, T)
    f_psi, g_psi = float(num(FAKE.f_psi, Th, Om)), num(FAKE.g_psi, Th)
    # (27) tracking errors
    e1, e2, e3, e4 = P - rP[0:3], V - rP[3:6], xi3 - rP[6:9], xi4 - rP[9:12]
    ep1, ep2 = x[8] - rpsi[0], xi6 - rpsi[1]
    if method == "implicit":
        z2 = [np.empty(3), np.empty(3)]
        for a in range(3):
            z2[0][a], z2[1][a] = _implicit_first(mem[14 + a], mem[17 + a], xi4[a], *fg.lambda2, fg.L2, h)
        z3 = list(_implicit_first(z3[0], z3[1], xi6, *fg.lambda3, fg.L3, h))
        zs, f = ca.SX.sym("z", 4), ca.SX.sym("f")
        zn, vv, _ = implicit_step([zs[i] for i in range(4)], f, 0.0, list(fg.lambda1), fg.L1, h)
        step = ca.Function("s", [zs, f], [ca.vertcat(*zn), ca.vertcat(*vv)])
        z1n, v1 = [np.empty(3) for _ in range(4)], [np.empty(3) for _ in range(4)]
        for a in range(3):
            zz, vz = (np.array(o).ravel() for o in step([z1[i][a] for i in range(4)], V[a]))
            for i in range(4):
                z1n[i][a], v1[i][a] = zz[i], vz[i]
        z1 = z1n
        # the law's estimates: Newton's backward-difference formula on the new states (exact on cubics)
        d1, d1_dot, v1_1, v1_2 = (z1[1] + h / 2 * z1[2] + h ** 2 / 3 * z1[3], z1[2] + h * z1[3], z1[2] + h * z1[3],
                                  z1[3])
    else:
        v1 = _third_order_v(z1, V, fg.lambda1, fg.L1)
        d1, d1_dot, v1_1, v1_2 = z1[1], z1[2], v1[1], v1[2]
    # (30) sliding surface, (32) position law
    sigma = (e4 + d1_dot) + L3_ * (e3 + d1) + L2_ * e2 + L1_ * e1
    ns = np.linalg.norm(sigma)
    rhs = (f_p - rP[12:15] + z2[1] + v1_2 + L3_ * (e4 + v1_1) + L2_ * (e3 + d1) + L1_ * e2
           + np.array(cg.K_P) * sigma / ns ** (1 - cg.alpha1))
    c, s_, = math.cos, math.sin
    ph, th, ps = Th
    R = np.array([[c(th) * c(ps), s_(ph) * s_(th) * c(ps) - c(ph) * s_(ps), c(ph) * s_(th) * c(ps) + s_(ph) * s_(ps)],
                  [c(th) * s_(ps), s_(ph) * s_(th) * s_(ps) + c(ph) * c(ps), c(ph) * s_(th) * s_(ps) - s_(ph) * c(ps)],
                  [-s_(th), s_(ph) * c(th), c(ph) * c(th)]])
    tau = p.m * np.linalg.solve(K, R.T @ rhs)  # [tau_phi, tau_theta, T~_m]
    # (33) yaw surface, (35) yaw law (with the general psi input row g_psi)
    sp_ = ep2 + sg.lambda4 * ep1
    yaw = -rpsi[2] + z3[1] + sg.lambda4 * ep2 + cg.K_psi * nsig(sp_, cg.alpha2)
    tpsi = -(f_psi + g_psi[0] * tau[0] + g_psi[1] * tau[1] + g_psi[3] * tau[2] + yaw) / g_psi[2]
    ut = np.array([tau[0], tau[1], tpsi, tau[2]])
    # nominal accelerations: drifts of (18) and (22)
    P4 = f_p - (R @ K @ np.array([ut[0], ut[1], ut[3]])) / p.m
    psidd = f_psi + g_psi @ ut
    if method == "implicit":
        z1_next = [z1[0] + h * xi3, *z1[1:]]
        z2_next, z3_next = [z2[0] + h * P4, z2[1]], [z3[0] + h * psidd, z3[1]]
    else:
        z1_dot = [v1[0] + xi3, *v1[1:]]
        z1_next = [z1[i] + h * z1_dot[i] for i in range(4)]
        if method == "livne-levant":
            z1_next[0] = z1_next[0] + h ** 2 / 2 * z1[2] + h ** 3 / 6 * z1[3]
            z1_next[1] = z1_next[1] + h ** 2 / 2 * z1[3]
        d2 = [np.array(v) for v in zip(*[_first_order_rhs([z2[0][a], z2[1][a]], xi4[a], P4[a], fg.lambda2, fg.L2)
                                          for a in range(3)])]
        d3 = _first_order_rhs(z3, xi6, psidd, fg.lambda3, fg.L3)
        z2_next = [z2[i] + h * d2[i] for i in range(2)]
        z3_next = [z3[i] + h * d3[i] for i in range(2)]
    mem_next = np.concatenate([[T + h * Td, Td + h * ut[3]], *z1_next, *z2_next, z3_next])
    # allocation: d_col from T_m and w, then eq. (4) for [d_lon, d_lat, d_ped]
    d_col = (-T / p.m + p.g - p.Z_w * V[2]) / p.Z_col
    J, A, B = np.array(p.J_mat), np.array(p.A_mat), np.array(p.B_mat)
    gyro = np.linalg.solve(J, np.cross(Om, J @ Om))
    rest = np.linalg.solve(B[:, 1:4], ut[0:3] + gyro - A @ Om - B[:, 0] * d_col)
    u = np.concatenate([[d_col], rest])
    return u, mem_next, np.concatenate([sigma, [sp_]]), np.concatenate([d1, z2[1], [z3[1]]])


def _inputs(rng):
    x = np.concatenate([rng.normal(size=3), rng.normal(size=3), rng.normal(scale=0.2, size=3), rng.normal(size=3)])
    rP, rpsi = rng.normal(size=15), rng.normal(size=3)
    mem = np.concatenate([[80.0 + rng.normal(), rng.normal()], rng.normal(size=20)])
    return x, rP, rpsi, mem


@pytest.mark.parametrize("method", ["explicit-euler", "livne-levant", "implicit"])
def test_step_equals_the_papers_equations(ctrl_for, method):
    ctrl = ctrl_for(method)
    fn = ctrl.step_function(H)
    pv = ctrl.gain_vector(GAINS)
    rng = np.random.default_rng(19)
    for k in range(4):
        x, rP, rpsi, mem = _inputs(rng)
        if k == 3:  # the implicit observers inside their Sign band: z_0 on the measurement
            mem[14:17], mem[17:20] = num(FAKE.xi4, x[6:9], x[9:12], mem[0], mem[1]), 0.0
        got = [np.array(o).ravel() for o in fn(x, rP, rpsi, mem, pv)]
        want = reference(x, rP, rpsi, mem, method)
        for name, g_, w_ in zip(("u", "mem_next", "sigma", "d_hat"), got, want):
            assert np.allclose(g_, w_, rtol=1e-9, atol=1e-9), (method, name, g_ - w_)


def test_methods_differ_where_they_should(ctrl_for):
    rng = np.random.default_rng(7)
    x, rP, rpsi, mem = _inputs(rng)
    out = {}
    for m in ("explicit-euler", "livne-levant", "implicit"):
        c = ctrl_for(m)
        out[m] = [np.array(o).ravel() for o in c.step_function(H)(x, rP, rpsi, mem, c.gain_vector(GAINS))]
    e, ll, im = out["explicit-euler"], out["livne-levant"], out["implicit"]
    # Livne-Levant changes only z^1_0, z^1_1 of the memory (the Taylor terms); the law is the explicit one
    diff = np.nonzero(np.abs(ll[1] - e[1]) > 1e-15)[0].tolist()
    assert diff == [2, 3, 4, 5, 6, 7] and np.array_equal(ll[0], e[0])
    assert not np.allclose(im[0], e[0])


def test_sliding_norm_term():
    s, k, a = ca.SX.sym("s", 3), ca.SX.sym("k", 3), ca.SX.sym("a")
    fn = ca.Function("t", [s, k, a], [sliding_norm_term(s, k, a)])
    sv, kv = np.array([3.0, 0.0, -4.0]), np.array([2.0, 5.0, 7.0])
    got = np.array(fn(sv, kv, 0.5)).ravel()
    assert np.allclose(got, kv * sv / 5.0 ** 0.5, rtol=1e-14)  # ||sigma|| = 5
    assert np.array(fn(np.zeros(3), kv, 0.5)).ravel().tolist() == [0.0, 0.0, 0.0]
    assert np.allclose(np.array(fn(sv * 1e-3, kv, 0.8)).ravel(), kv * sv * 1e-3 / (5e-3) ** 0.2, rtol=1e-13)


def test_gain_layout_names_and_vector(ctrl_for):
    ctrl = ctrl_for()
    names = ctrl.gain_names(GAINS)
    assert names == ([f"Lambda{j}[{i}]" for j in (1, 2, 3) for i in range(3)] + ["lambda4"]
                     + [f"K_P[{i}]" for i in range(3)] + ["K_psi", "alpha1", "alpha2"]
                     + [f"lambda1[{i}]" for i in range(4)] + ["L1", "lambda2[0]", "lambda2[1]", "L2",
                                                              "lambda3[0]", "lambda3[1]", "L3"])
    v = ctrl.gain_vector(GAINS)
    assert v.tolist() == [27.0, 25.0, 23.0, 9.0, 8.5, 8.0, 1.1, 1.3, 0.9, 1.2, 5.0, 15.0, 20.0, 2.5, 0.8, 0.7,
                          4.0, 3.0, 3.5, 4.5, 10.0, 4.0, 4.5, 15.0, 3.0, 3.5, 12.0]
    assert sum(n for _, n in CSMC._LAYOUT) == v.size == ctrl.n_gains
    assert [n for n, _ in CSMC._LAYOUT] == [n for n, _ in ctrl.gain_layout(GAINS)]
    assert ctrl.name == "csmc" and ctrl.title == "CSMC + FTDO (proposed)"


def test_memory_layout_initial_memory_and_estimate_floor(ctrl_for):
    ctrl = ctrl_for()
    assert ctrl.memory_names == ("T_m", "T_m_dot", "z1_0_x", "z1_0_y", "z1_0_z", "z1_1_x", "z1_1_y", "z1_1_z",
                                 "z1_2_x", "z1_2_y", "z1_2_z", "z1_3_x", "z1_3_y", "z1_3_z",
                                 "z2_0_x", "z2_0_y", "z2_0_z", "z2_1_x", "z2_1_y", "z2_1_z", "z3_0", "z3_1")
    x0 = np.arange(12) * 0.1 + 0.05
    m = ctrl.memory0(x0)
    p = HelicopterParams()
    T0 = p.m * p.g
    xi4 = num(FAKE.xi4, x0[6:9], x0[9:12], T0, 0.0)
    want = np.concatenate([[T0, 0.0], x0[3:6], np.zeros(9), xi4, np.zeros(3),
                           [float(num(FAKE.psi_dot, x0[6:9], x0[9:12])), 0.0]])
    assert np.allclose(m, want, rtol=1e-14, atol=0)
    fl = ctrl.estimate_floor(GAINS, 0.002)
    assert np.allclose(fl, [0, 0, 0] + [2 * 4.5 * 15.0 * 0.002] * 3 + [2 * 3.5 * 12.0 * 0.002], rtol=1e-14)


def test_unknown_discretization_is_refused(ctrl_for):
    from heli_sym.errors import ParameterError
    with pytest.raises(ParameterError, match="ftdo.discretization: unknown method 'rk4'; choose one of "):
        ctrl_for("rk4")
