"""Direct, fast tests of the ENDO-SMC step (the reconstruction A1-A7 of ``heli_sym/control/endo_smc.py``).

As ``test_csmc.py`` does for the CSMC, the derived model terms are replaced by small known CasADi
functions (no derivation runs) and the step is compared with a numpy reference written from the module
docstring: the extended NDO of d_1, d_1', d_1'' (A2, triple pole), the first-order NDOs of d_2 and d_3
(A3), the surface (A5) and the switching law (A6, every sign and sign(0) = 0), and the memory (A7).
The reference advances the observers in the textbook p-form (``p = dh - l xi``, explicit Euler on
``p'``), not in the module's gain-free ``a`` / ``xi_prev`` variables, so it checks that rewriting too.
``tests/control/test_endo.py`` flies the compiled controller; these are the tests of the mutation run
of ``endo_smc.py`` (docs/MUTATION.md).
"""

from __future__ import annotations


import casadi as ca
import numpy as np
import pytest

import heli_sym.control.base as base
from stand_ins import FAKE, allocate, num, rot
from heli_sym.control.endo_smc import ENDOSMC, ndo_gains_d1
from heli_sym.errors import ParameterError
from heli_sym.params import HelicopterParams, gains_from_dict

H = 0.01
SURFACE = {"Lambda1": [27.0, 25.0, 23.0], "Lambda2": [9.0, 8.5, 8.0], "Lambda3": [1.1, 1.3, 0.9], "lambda4": 1.2}
GAINS = gains_from_dict({"surface": SURFACE,
                         "endo": {"K_P": [5.0, 25.0, 40.0], "K_psi": 2.0, "pole_d1": -3.0, "pole_d2": -7.0,
                                  "pole_d3": -11.0}})




@pytest.fixture
def endo(monkeypatch):
    monkeypatch.setattr(base, "derive_terms", lambda params: FAKE)
    return ENDOSMC(HelicopterParams())


def reference(x, rP, rpsi, mem, g=GAINS, p=HelicopterParams(), h=H):
    """The ENDO-SMC step in numpy, observers in the p-form: (u, mem_next, sigma, d_hat)."""
    sg, eg = g.surface, g.endo
    L1_, L2_, L3_ = np.array(sg.Lambda1), np.array(sg.Lambda2), np.array(sg.Lambda3)
    T, Td = mem[0], mem[1]
    P, V, Th, Om = x[0:3], x[3:6], x[6:9], x[9:12]
    xi3, xi4, xi6 = num(FAKE.xi3, Th, T), num(FAKE.xi4, Th, Om, T, Td), float(num(FAKE.psi_dot, Th, Om))
    f_p, K = num(FAKE.f_p, Th, Om, T, Td), num(FAKE.K, T)
    f_psi, g_psi = float(num(FAKE.f_psi, Th, Om)), num(FAKE.g_psi, Th)
    pd = eg.pole_d1
    l = [-3 * pd, 3 * pd * pd, -pd * pd * pd]  # (s - p)^3 expanded by hand
    l2, l3 = -eg.pole_d2, -eg.pole_d3
    # p-form states from the memory (A7: a = p + l xi_prev), estimates at this sample
    p1 = [mem[5 + 3 * i:8 + 3 * i] - l[i] * mem[2:5] for i in range(3)]
    dh1 = [p1[i] + l[i] * V for i in range(3)]
    p2, p3 = mem[17:20] - l2 * mem[14:17], mem[21] - l3 * mem[20]
    dh2, dh3 = p2 + l2 * xi4, p3 + l3 * xi6
    e1, e2, e3, e4 = P - rP[0:3], V - rP[3:6], xi3 - rP[6:9], xi4 - rP[9:12]
    ep1, ep2 = x[8] - rpsi[0], xi6 - rpsi[1]
    sigma = (e4 + dh1[1]) + L3_ * (e3 + dh1[0]) + L2_ * e2 + L1_ * e1
    rhs = (f_p - rP[12:15] + dh2 + dh1[2] + L3_ * (e4 + dh1[1]) + L2_ * (e3 + dh1[0]) + L1_ * e2
           + np.array(eg.K_P) * np.sign(sigma))
    R = rot(Th)
    tau = p.m * np.linalg.solve(K, R.T @ rhs)  # [tau_phi, tau_theta, T~_m]
    sp_ = ep2 + sg.lambda4 * ep1
    yaw = -rpsi[2] + dh3 + sg.lambda4 * ep2 + eg.K_psi * np.sign(sp_)
    tpsi = -(f_psi + g_psi[0] * tau[0] + g_psi[1] * tau[1] + g_psi[3] * tau[2] + yaw) / g_psi[2]
    ut = np.array([tau[0], tau[1], tpsi, tau[2]])
    P4 = f_p - (R @ K @ np.array([ut[0], ut[1], ut[3]])) / p.m
    psidd = f_psi + g_psi @ ut
    # p-form dynamics (A2, A3), explicit Euler (A7); back to a = p + l xi (xi_prev <- xi_k)
    p1_dot = [-l[0] * (dh1[0] + xi3) + dh1[1], -l[1] * (dh1[0] + xi3) + dh1[2], -l[2] * (dh1[0] + xi3)]
    a1 = [p1[i] + h * p1_dot[i] + l[i] * V for i in range(3)]
    a2 = p2 + h * (-l2 * (dh2 + P4)) + l2 * xi4
    a3 = p3 + h * (-l3 * (dh3 + psidd)) + l3 * xi6
    mem_next = np.concatenate([[T + h * Td, Td + h * ut[3]], V, *a1, xi4, a2, [xi6, a3]])
    return (allocate(p, T, V, Om, ut), mem_next, np.concatenate([sigma, [sp_]]),
            np.concatenate([dh1[0], dh2, [dh3]]))


def _inputs(rng):
    x = np.concatenate([rng.normal(size=3), rng.normal(size=3), rng.normal(scale=0.2, size=3), rng.normal(size=3)])
    mem = np.concatenate([[80.0 + rng.normal(), rng.normal()], rng.normal(size=20)])
    return x, rng.normal(size=15), rng.normal(size=3), mem


def run(ctrl, x, rP, rpsi, mem, gains=GAINS):
    return [np.array(o).ravel() for o in ctrl.step_function(H)(x, rP, rpsi, mem, ctrl.gain_vector(gains))]


def test_ndo_gains_are_the_triple_pole_polynomial():
    for pole in (-10.0, -2.5, -0.5):
        l1, l2, l3 = ndo_gains_d1(pole)
        assert np.allclose(np.poly([pole] * 3), [1.0, l1, l2, l3], rtol=1e-14, atol=0)
    assert ndo_gains_d1(-2.0) == (6.0, 12.0, 8.0)
    s = ca.SX.sym("p")
    fn = ca.Function("l", [s], [ca.vertcat(*ndo_gains_d1(s))])
    assert np.array(fn(-3.0)).ravel().tolist() == [9.0, 27.0, 27.0]


def test_step_equals_the_reconstruction(endo):
    rng = np.random.default_rng(19)
    signs = set()
    for _ in range(6):
        x, rP, rpsi, mem = _inputs(rng)
        got, want = run(endo, x, rP, rpsi, mem), reference(x, rP, rpsi, mem)
        signs |= set(np.sign(want[2]).tolist())
        for name, g_, w_ in zip(("u", "mem_next", "sigma", "d_hat"), got, want):
            assert np.allclose(g_, w_, rtol=1e-10, atol=1e-10), (name, g_ - w_)
    assert signs == {-1.0, 1.0}


@pytest.mark.parametrize("axes, yaw", [((0,), False), ((1, 2), True), ((0, 1, 2), True), ((), True)])
def test_sign_of_zero_is_zero_on_the_surface(endo, axes, yaw):
    """sigma = 0 exactly on an axis: its switching term vanishes (sign(0) = 0), the others stay.

    On those axes the memory makes dh_1 = dh_1' = 0 (xi2_prev = V, a1_1 = a1_2 = 0) and every tracking
    error is 0; d_1'' and the matched estimates stay non-zero.
    """
    rng = np.random.default_rng(5)
    x, rP, rpsi, mem = _inputs(rng)
    V, Th, Om, T, Td = x[3:6], x[6:9], x[9:12], mem[0], mem[1]
    xi3, xi4 = num(FAKE.xi3, Th, T), num(FAKE.xi4, Th, Om, T, Td)
    for a in axes:
        mem[2 + a], mem[5 + a], mem[8 + a] = V[a], 0.0, 0.0
        rP[a], rP[3 + a], rP[6 + a], rP[9 + a] = x[a], V[a], xi3[a], xi4[a]
    if yaw:
        rpsi[0], rpsi[1] = x[8], float(num(FAKE.psi_dot, Th, Om))
    got, want = run(endo, x, rP, rpsi, mem), reference(x, rP, rpsi, mem)
    assert all(got[2][a] == 0.0 for a in axes) and (got[2][3] == 0.0) == yaw
    assert np.all(got[2][[a for a in range(3) if a not in axes]] != 0.0)
    for name, g_, w_ in zip(("u", "mem_next", "sigma", "d_hat"), got, want):
        assert np.allclose(g_, w_, rtol=1e-10, atol=1e-10), name
    big = gains_from_dict({"surface": SURFACE, "endo": {"K_P": [50.0, 250.0, 400.0], "K_psi": 20.0,
                                                        "pole_d1": -3.0, "pole_d2": -7.0, "pole_d3": -11.0}})
    moved = np.abs(run(endo, x, rP, rpsi, mem, big)[0] - got[0]).max()
    assert (moved < 1e-9) == (len(axes) == 3 and yaw), moved


def test_every_gain_changes_the_step(endo):
    rng = np.random.default_rng(3)
    x, rP, rpsi, mem = _inputs(rng)
    pv = endo.gain_vector(GAINS)
    fn = endo.step_function(H)
    ref = [np.array(o).ravel() for o in fn(x, rP, rpsi, mem, pv)]
    for i in range(pv.size):
        q = pv.copy()
        q[i] *= 1.5
        out = [np.array(o).ravel() for o in fn(x, rP, rpsi, mem, q)]
        assert not np.allclose(out[0], ref[0], rtol=1e-9, atol=1e-12), endo.gain_names(GAINS)[i]
        g = dict(zip(endo.gain_names(GAINS), q))
        mod = gains_from_dict({"surface": {"Lambda1": [g[f"Lambda1[{k}]"] for k in range(3)],
                                           "Lambda2": [g[f"Lambda2[{k}]"] for k in range(3)],
                                           "Lambda3": [g[f"Lambda3[{k}]"] for k in range(3)],
                                           "lambda4": g["lambda4"]},
                               "endo": {"K_P": [g[f"K_P[{k}]"] for k in range(3)], "K_psi": g["K_psi"],
                                        "pole_d1": g["pole_d1"], "pole_d2": g["pole_d2"], "pole_d3": g["pole_d3"]}})
        want = reference(x, rP, rpsi, mem, g=mod)
        for g_, w_ in zip(out, want):
            assert np.allclose(g_, w_, rtol=1e-10, atol=1e-10)


def test_extended_observer_recovers_a_ramp_disturbance(endo):
    """Open loop, V' = xi_3 + d_1 with d_1 = c0 + c1 t: dh_1 -> d_1 and dh_1' -> c1 (linear error dynamics)."""
    rng = np.random.default_rng(8)
    x, rP, rpsi, _ = _inputs(rng)
    fn, pv = endo.step_function(H), endo.gain_vector(GAINS)
    T, Td = 79.0, 0.0
    xi3 = num(FAKE.xi3, x[6:9], T)
    c0, c1 = np.array([0.4, -0.3, 0.8]), np.array([0.2, 0.1, -0.5])
    mem = endo.memory0(x)
    V = x[3:6].copy()
    for k in range(1500):  # 15 s: the triple pole at -3 rad/s has decayed to ~1e-15 relative
        x[3:6] = V
        mem[0], mem[1] = T, Td  # hold the thrust: only the observer is under test
        out = fn(x, rP, rpsi, mem, pv)
        mem = np.array(out[1]).ravel()
        V = V + H * (xi3 + c0 + c1 * k * H)  # explicit Euler of the plant
    dhat = np.array(out[3]).ravel()
    t_last = k * H
    # once the error has decayed the estimate is d_1 of the last plant step to rounding (c1 h = 1e-3 apart)
    assert np.allclose(dhat[0:3], c0 + c1 * t_last, rtol=0, atol=1e-9), dhat[0:3] - (c0 + c1 * t_last)
    # the estimates the next sample would form (A7: dh = a + l (xi_k - xi_prev)): d_1' -> c1, d_1'' -> 0
    pd = GAINS.endo.pole_d1
    dh1_1 = mem[8:11] + 3 * pd * pd * (V - mem[2:5])
    dh1_2 = mem[11:14] - pd ** 3 * (V - mem[2:5])
    assert np.allclose(dh1_1, c1, rtol=0, atol=1e-9) and np.allclose(dh1_2, 0.0, rtol=0, atol=1e-9)


def test_layouts_names_and_initial_memory(endo):
    assert ENDOSMC.name == "endo-smc" and ENDOSMC.title == "ENDO-SMC [28] (reconstruction)"
    assert endo.memory_names == ("T_m", "T_m_dot", "xi2_prev_x", "xi2_prev_y", "xi2_prev_z",
                                 "a1_1_x", "a1_1_y", "a1_1_z", "a1_2_x", "a1_2_y", "a1_2_z",
                                 "a1_3_x", "a1_3_y", "a1_3_z", "xi4_prev_x", "xi4_prev_y", "xi4_prev_z",
                                 "a2_x", "a2_y", "a2_z", "xi6_prev", "a3")
    names = endo.gain_names(GAINS)
    assert names == ([f"Lambda{j}[{i}]" for j in (1, 2, 3) for i in range(3)] + ["lambda4"]
                     + [f"K_P[{i}]" for i in range(3)] + ["K_psi", "pole_d1", "pole_d2", "pole_d3"])
    assert endo.gain_vector(GAINS).tolist() == [27.0, 25.0, 23.0, 9.0, 8.5, 8.0, 1.1, 1.3, 0.9, 1.2,
                                                5.0, 25.0, 40.0, 2.0, -3.0, -7.0, -11.0]
    assert sum(n for _, n in ENDOSMC._LAYOUT) == endo.n_gains == 17
    assert [n for n, _ in ENDOSMC._LAYOUT] == [n for n, _ in endo.gain_layout(GAINS)]
    x0 = np.arange(12) * 0.1 + 0.05
    p = HelicopterParams()
    T0 = p.m * p.g
    want = np.concatenate([[T0, 0.0], x0[3:6], np.zeros(9), num(FAKE.xi4, x0[6:9], x0[9:12], T0, 0.0),
                           np.zeros(3), [float(num(FAKE.psi_dot, x0[6:9], x0[9:12])), 0.0]])
    assert np.allclose(endo.memory0(x0), want, rtol=1e-14, atol=0)
    fn = endo.step_function(H)
    assert fn.name() == "endo_smc_step" and fn.size1_out(1) == 22 and fn.size1_out(3) == 7


def test_discretization_does_not_change_the_endo_observers(monkeypatch):
    """A7: the NDOs always advance by explicit Euler, whatever ``[ftdo] discretization`` says."""
    monkeypatch.setattr(base, "derive_terms", lambda params: FAKE)
    rng = np.random.default_rng(2)
    x, rP, rpsi, mem = _inputs(rng)
    a, b = ENDOSMC(HelicopterParams(), "explicit-euler"), ENDOSMC(HelicopterParams(), "implicit")
    assert all(np.array_equal(u, v) for u, v in zip(run(a, x, rP, rpsi, mem), run(b, x, rP, rpsi, mem)))
    with pytest.raises(ParameterError, match="ftdo.discretization: unknown method 'rk4'"):
        ENDOSMC(HelicopterParams(), "rk4")
