"""Direct, fast tests of the traditional SMC step (section 5's first comparator) against numpy.

As ``test_csmc.py`` does for the CSMC, the derived model terms (f_p, K(T_m), f_psi, the psi input row,
xi_3, xi_4, psi_dot) are replaced by small known CasADi functions, so that no derivation runs and the
numpy reference below can evaluate the same terms.  What is tested is how
:class:`heli_sym.control.smc.SMC` composes them: the tracking errors (27), the plain surface
``sigma = e_4 + Lambda_3 e_3 + Lambda_2 e_2 + Lambda_1 e_1`` (no estimates), the switching law
``K_P sign(sigma)`` (every sign, sign(0) = 0), the yaw surface and law with ``K_psi sign(sigma_psi)``,
the thrust extension memory and the allocation.  These are the tests of the mutation run of ``smc.py``
(docs/MUTATION.md).
"""

from __future__ import annotations


import numpy as np
import pytest

import heli_sym.control.base as base
from stand_ins import FAKE, allocate, num, rot
from heli_sym.control.smc import SMC
from heli_sym.errors import ParameterError
from heli_sym.params import HelicopterParams, gains_from_dict

H = 0.01
GAINS = gains_from_dict({
    "surface": {"Lambda1": [27.0, 25.0, 23.0], "Lambda2": [9.0, 8.5, 8.0], "Lambda3": [1.1, 1.3, 0.9],
                "lambda4": 1.2},
    "smc": {"K_P": [60.0, 100.0, 300.0], "K_psi": 10.0},
})




@pytest.fixture
def smc(monkeypatch):
    monkeypatch.setattr(base, "derive_terms", lambda params: FAKE)
    return SMC(HelicopterParams())


def reference(x, rP, rpsi, mem, g=GAINS, p=HelicopterParams(), h=H):
    """The traditional SMC step in numpy: (u, mem_next, sigma, d_hat)."""
    sg, kg = g.surface, g.smc
    L1_, L2_, L3_ = np.array(sg.Lambda1), np.array(sg.Lambda2), np.array(sg.Lambda3)
    T, Td = mem
    P, V, Th, Om = x[0:3], x[3:6], x[6:9], x[9:12]
    xi3, xi4, xi6 = num(FAKE.xi3, Th, T), num(FAKE.xi4, Th, Om, T, Td), float(num(FAKE.psi_dot, Th, Om))
    f_p, K = num(FAKE.f_p, Th, Om, T, Td), num(FAKE.K, T)
    f_psi, g_psi = float(num(FAKE.f_psi, Th, Om)), num(FAKE.g_psi, Th)
    e1, e2, e3, e4 = P - rP[0:3], V - rP[3:6], xi3 - rP[6:9], xi4 - rP[9:12]
    ep1, ep2 = x[8] - rpsi[0], xi6 - rpsi[1]
    sigma = e4 + L3_ * e3 + L2_ * e2 + L1_ * e1
    rhs = f_p - rP[12:15] + L3_ * e4 + L2_ * e3 + L1_ * e2 + np.array(kg.K_P) * np.sign(sigma)
    tau = p.m * np.linalg.solve(K, rot(Th).T @ rhs)  # [tau_phi, tau_theta, T~_m]
    sp_ = ep2 + sg.lambda4 * ep1
    yaw = -rpsi[2] + sg.lambda4 * ep2 + kg.K_psi * np.sign(sp_)
    tpsi = -(f_psi + g_psi[0] * tau[0] + g_psi[1] * tau[1] + g_psi[3] * tau[2] + yaw) / g_psi[2]
    ut = np.array([tau[0], tau[1], tpsi, tau[2]])
    mem_next = np.array([T + h * Td, Td + h * ut[3]])
    return allocate(p, T, V, Om, ut), mem_next, np.concatenate([sigma, [sp_]]), np.zeros(7)


def _inputs(rng):
    x = np.concatenate([rng.normal(size=3), rng.normal(size=3), rng.normal(scale=0.2, size=3), rng.normal(size=3)])
    return x, rng.normal(size=15), rng.normal(size=3), np.array([80.0 + rng.normal(), rng.normal()])


def _on_surface(x, rP, rpsi, mem, axes, yaw):
    """Reference values that put sigma_P[axes] (and sigma_psi if ``yaw``) exactly at 0: all errors 0 there."""
    T, Td = mem
    Th, Om = x[6:9], x[9:12]
    xi3, xi4 = num(FAKE.xi3, Th, T), num(FAKE.xi4, Th, Om, T, Td)
    for a in axes:
        rP[a], rP[3 + a], rP[6 + a], rP[9 + a] = x[a], x[3 + a], xi3[a], xi4[a]
    if yaw:
        rpsi[0], rpsi[1] = x[8], float(num(FAKE.psi_dot, Th, Om))
    return rP, rpsi


def run(ctrl, x, rP, rpsi, mem, gains=GAINS):
    return [np.array(o).ravel() for o in ctrl.step_function(H)(x, rP, rpsi, mem, ctrl.gain_vector(gains))]


def test_step_equals_the_reference_law(smc):
    rng = np.random.default_rng(19)
    signs = set()
    for _ in range(6):
        x, rP, rpsi, mem = _inputs(rng)
        got, want = run(smc, x, rP, rpsi, mem), reference(x, rP, rpsi, mem)
        signs |= {tuple(np.sign(want[2]))}
        for name, g_, w_ in zip(("u", "mem_next", "sigma", "d_hat"), got, want):
            assert np.allclose(g_, w_, rtol=1e-10, atol=1e-10), (name, g_ - w_)
    assert {s for t in signs for s in t} == {-1.0, 1.0}  # both signs of every switching term occurred


@pytest.mark.parametrize("axes, yaw", [((0,), False), ((1, 2), True), ((0, 1, 2), True), ((), True)])
def test_sign_of_zero_is_zero_on_the_surface(smc, axes, yaw):
    """sigma = 0 on an axis: its switching term vanishes (sign(0) = 0), the others stay."""
    rng = np.random.default_rng(5)
    x, rP, rpsi, mem = _inputs(rng)
    rP, rpsi = _on_surface(x, rP, rpsi, mem, axes, yaw)
    got, want = run(smc, x, rP, rpsi, mem), reference(x, rP, rpsi, mem)
    assert all(got[2][a] == 0.0 for a in axes) and (got[2][3] == 0.0) == yaw
    for g_, w_ in zip(got, want):
        assert np.allclose(g_, w_, rtol=1e-10, atol=1e-10)
    # the same step with K_P, K_psi scaled: only the off-surface terms can change the inputs
    big = gains_from_dict({"surface": {"Lambda1": [27.0, 25.0, 23.0], "Lambda2": [9.0, 8.5, 8.0],
                                       "Lambda3": [1.1, 1.3, 0.9], "lambda4": 1.2},
                           "smc": {"K_P": [600.0, 1000.0, 3000.0], "K_psi": 100.0}})
    if len(axes) == 3 and yaw:
        assert np.allclose(run(smc, x, rP, rpsi, mem, big)[0], got[0], rtol=1e-12, atol=1e-12)
    else:
        assert not np.allclose(run(smc, x, rP, rpsi, mem, big)[0], got[0])


def test_every_gain_changes_the_step(smc):
    """Each entry of the gain vector moves the inputs (or sigma) by what the reference says."""
    rng = np.random.default_rng(3)
    x, rP, rpsi, mem = _inputs(rng)
    pv = smc.gain_vector(GAINS)
    fn = smc.step_function(H)
    base_out = [np.array(o).ravel() for o in fn(x, rP, rpsi, mem, pv)]
    for i in range(pv.size):
        q = pv.copy()
        q[i] *= 1.5
        out = [np.array(o).ravel() for o in fn(x, rP, rpsi, mem, q)]
        assert not np.allclose(out[0], base_out[0], rtol=1e-9, atol=1e-12), smc.gain_names(GAINS)[i]


def test_memory_is_the_thrust_extension(smc):
    rng = np.random.default_rng(11)
    x, rP, rpsi, mem = _inputs(rng)
    mem = np.array([77.0, -3.0])
    got = run(smc, x, rP, rpsi, mem)
    want = reference(x, rP, rpsi, mem)
    assert got[1][0] == pytest.approx(77.0 - 3.0 * H, rel=1e-14)
    assert np.allclose(got[1], want[1], rtol=1e-12)
    assert got[3].tolist() == [0.0] * 7  # no estimates


def test_layouts_names_and_initial_memory(smc):
    assert SMC.name == "smc" and SMC.title == "traditional SMC"
    assert smc.memory_names == ("T_m", "T_m_dot") and smc.n_memory == 2
    names = smc.gain_names(GAINS)
    assert names == ([f"Lambda{j}[{i}]" for j in (1, 2, 3) for i in range(3)] + ["lambda4"]
                     + [f"K_P[{i}]" for i in range(3)] + ["K_psi"])
    assert smc.gain_vector(GAINS).tolist() == [27.0, 25.0, 23.0, 9.0, 8.5, 8.0, 1.1, 1.3, 0.9, 1.2,
                                               60.0, 100.0, 300.0, 10.0]
    assert sum(n for _, n in SMC._LAYOUT) == smc.n_gains == 14
    assert [n for n, _ in SMC._LAYOUT] == [n for n, _ in smc.gain_layout(GAINS)]
    assert smc.used_gains(GAINS)["K_P"] == [60.0, 100.0, 300.0] and smc.used_gains(GAINS)["K_psi"] == 10.0
    p = HelicopterParams()
    for x0 in (np.zeros(12), np.arange(12) * 0.1 + 0.05):
        assert smc.memory0(x0).tolist() == [p.m * p.g, 0.0]  # a constant, not the state
    fn = smc.step_function(H)
    assert fn.name() == "smc_step" and fn.size1_out(3) == 7 and fn.size1_out(2) == 4


def test_discretization_does_not_change_the_smc(monkeypatch):
    """The SMC has no observer: the FTDO discretisation leaves its step unchanged; an unknown one is refused."""
    monkeypatch.setattr(base, "derive_terms", lambda params: FAKE)
    rng = np.random.default_rng(2)
    x, rP, rpsi, mem = _inputs(rng)
    a, b = SMC(HelicopterParams(), "explicit-euler"), SMC(HelicopterParams(), "implicit")
    assert all(np.array_equal(u, v) for u, v in zip(run(a, x, rP, rpsi, mem), run(b, x, rP, rpsi, mem)))
    with pytest.raises(ParameterError, match="ftdo.discretization: unknown method 'rk4'"):
        SMC(HelicopterParams(), "rk4")
