"""Direct, fast tests of the controllers' shared base class :class:`heli_sym.control.base.Controller`.

As in ``test_csmc.py`` the derived model terms are replaced by small known CasADi functions (no
derivation runs), and a minimal subclass uses each shared piece — the gain layout helpers, the
memory and step Functions, the tracking signals (27), the inversion of eq. (32), the yaw input
(35), the nominal accelerations and the allocation — so each can be checked against numpy.  These
are the tests the mutation run of ``base.py`` uses (docs/MUTATION.md), with ``test_csmc.py``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import heli_sym.control.base as base
from stand_ins import fake_terms, num
from heli_sym.errors import ParameterError
from heli_sym.params import GainSet, HelicopterParams, gains_from_dict


# g_psi and psi_dot shaped apart from the controllers' stand-ins, so each entry of the yaw law shows
FAKE = fake_terms(g_psi=lambda Th: ca.horzcat(0.1, ca.sin(Th[0]) + 0.3, ca.cos(Th[0]) + 1.7, 0.2 - Th[2]),
                  psi_dot=lambda Th, Om: Om[2] * 1.3 + 0.1 * Om[1] - Th[0])


class Probe(base.Controller):
    """A minimal controller: each output exposes one shared piece of the base class."""

    name = "probe-ctl"
    title = "probe"
    memory_names = ("T_m", "T_m_dot", "a", "b")
    _LAYOUT = [("k", 3), ("c", 1), ("w", 2)]

    def gain_layout(self, gains):
        return [("k", (1.0, 2.0, 3.0)), ("c", 4.5), ("w", (6.0, 7.0))]

    def memory0_expr(self, x0):
        return ca.vertcat(*self._thrust0(), x0[0] * 2, x0[11])

    def parts(self, x, ref_P, ref_psi, mem, p, h):
        T, Td = mem[0], mem[1]
        s = self._signals(x, T, Td, ref_P, ref_psi)
        g = self._take(p, self._LAYOUT)
        u_t = ca.vertcat(g["k"], g["c"] * T)
        return base.StepParts(u=self._allocate(s, T, u_t), memory_next=mem * h + g["w"][1],
                              sigma=ca.vertcat(s["e1"] + s["e2"] * g["w"][0], s["epsi1"] * s["epsi2"]),
                              d_hat=ca.DM.zeros(base.N_DHAT), T_m=T)


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(base, "derive_terms", lambda params: FAKE)


def _state(rng):
    return np.concatenate([rng.normal(size=6), rng.normal(scale=0.3, size=3), rng.normal(size=3)])


def test_constants_and_layouts():
    assert (base.N_REF_P, base.N_REF_PSI, base.N_DHAT) == (15, 3, 7)
    g = gains_from_dict({"surface": {"Lambda1": [1.0, 2.0, 3.0], "Lambda2": [4.0, 5.0, 6.0],
                                     "Lambda3": [7.0, 8.0, 9.0], "lambda4": 10.0}})
    assert base.surface_layout(g) == [("Lambda1", (1.0, 2.0, 3.0)), ("Lambda2", (4.0, 5.0, 6.0)),
                                      ("Lambda3", (7.0, 8.0, 9.0)), ("lambda4", 10.0)]
    assert base.SURFACE_LAYOUT == [("Lambda1", 3), ("Lambda2", 3), ("Lambda3", 3), ("lambda4", 1)]


def test_base_defaults_and_construction(fake):
    c = base.Controller()
    assert (c.name, c.title, c.memory_names, c.n_memory) == ("", "", (), 0)
    assert c.discretization == "explicit-euler" and c.params == HelicopterParams() and c.der is FAKE
    p = HelicopterParams(m=9.5)
    c = base.Controller(p, "implicit")
    assert c.params is p and c.discretization == "implicit"
    with pytest.raises(ParameterError) as e:
        base.Controller(p, "rk4")
    assert str(e.value) == ("ftdo.discretization: unknown method 'rk4'; choose one of "
                            "explicit-euler, implicit, livne-levant")
    for meth, args in (("gain_layout", (GainSet(),)), ("memory0_expr", (None,)),
                       ("parts", (None, None, None, None, None, 0.01))):
        with pytest.raises(NotImplementedError):
            getattr(c, meth)(*args)
    assert c.estimate_floor(GainSet(), 0.01).tolist() == [0.0] * 7


def test_gain_helpers(fake):
    c = Probe()
    assert c.gain_vector(GainSet()).tolist() == [1.0, 2.0, 3.0, 4.5, 6.0, 7.0]
    assert c.gain_names() == ["k[0]", "k[1]", "k[2]", "c", "w[0]", "w[1]"] == c.gain_names(GainSet())
    assert c.used_gains(GainSet()) == {"k": [1.0, 2.0, 3.0], "c": 4.5, "w": [6.0, 7.0]}
    assert type(c.used_gains(GainSet())["k"]) is list and (c.n_gains, c.n_memory) == (6, 4)
    p = ca.SX.sym("p", 6)
    t = base.Controller._take(p, Probe._LAYOUT)
    f = ca.Function("t", [p], [t["k"], t["c"], t["w"]])
    assert [np.array(o).ravel().tolist() for o in f([1, 2, 3, 4, 5, 6])] == [[1, 2, 3], [4], [5, 6]]
    assert t["k"].shape == (3, 1) and t["c"].shape == (1, 1)


def test_memory0_function(fake):
    c = Probe()
    fn = c.memory0_function()
    assert fn is c.memory0_function()  # built once
    assert fn.name() == "probe_ctl_init" and fn.name_in() == ["x0"] and fn.name_out() == ["mem0"]
    assert fn.size_in(0) == (12, 1) and fn.size_out(0) == (4, 1)
    x0 = np.arange(12) * 0.5 + 1.0
    p = HelicopterParams()
    assert c.memory0(x0).tolist() == [p.m * p.g, 0.0, 2.0, 6.5]


def test_observer_memory0_layout(fake):
    c = Probe()
    x0 = _state(np.random.default_rng(2))
    f = ca.Function("m", [x0s := ca.SX.sym("x", 12)], [c._observer_memory0_expr(x0s)])
    got = np.array(f(x0)).ravel()
    p = HelicopterParams()
    T0 = p.m * p.g
    want = np.concatenate([[T0, 0.0], x0[3:6], np.zeros(9), num(FAKE.xi4, x0[6:9], x0[9:12], T0, 0.0),
                           np.zeros(3), [float(num(FAKE.psi_dot, x0[6:9], x0[9:12])), 0.0]])
    assert got.size == 22 and np.allclose(got, want, rtol=1e-14, atol=0)


def test_step_function_signature_and_allocation(fake):
    c = Probe()
    fn = c.step_function(0.01)
    assert fn.name() == "probe_ctl_step"
    assert fn.name_in() == ["x", "ref_P", "ref_psi", "mem", "gains"]
    assert fn.name_out() == ["u", "mem_next", "sigma", "d_hat"]
    assert [fn.size_in(i) for i in range(5)] == [(12, 1), (15, 1), (3, 1), (4, 1), (6, 1)]
    assert [fn.size_out(i) for i in range(4)] == [(4, 1), (4, 1), (4, 1), (7, 1)]
    rng = np.random.default_rng(5)
    x, rP, rpsi = _state(rng), rng.normal(size=15), rng.normal(size=3)
    mem, pv = np.array([80.0, 0.4, 1.0, -2.0]), c.gain_vector(GainSet())
    u, mem_next, sigma, _ = (np.array(o).ravel() for o in fn(x, rP, rpsi, mem, pv))
    p = HelicopterParams()
    T = mem[0]
    d_col = (-T / p.m + p.g - p.Z_w * x[5]) / p.Z_col
    J, A, B = np.array(p.J_mat), np.array(p.A_mat), np.array(p.B_mat)
    Om = x[9:12]
    ut = np.array([1.0, 2.0, 3.0])
    rest = np.linalg.solve(B[:, 1:4], ut + np.linalg.solve(J, np.cross(Om, J @ Om)) - A @ Om - B[:, 0] * d_col)
    assert np.allclose(u, np.concatenate([[d_col], rest]), rtol=1e-12, atol=1e-12)
    assert np.allclose(mem_next, mem * 0.01 + 7.0, rtol=1e-15)
    epsi1, epsi2 = x[8] - rpsi[0], float(num(FAKE.psi_dot, x[6:9], Om)) - rpsi[1]
    assert np.allclose(sigma, np.concatenate([(x[0:3] - rP[0:3]) + 6.0 * (x[3:6] - rP[3:6]), [epsi1 * epsi2]]),
                       rtol=1e-13)


def _rot(ph, th, ps):
    c, s = math.cos, math.sin
    return np.array([[c(th) * c(ps), s(ph) * s(th) * c(ps) - c(ph) * s(ps), c(ph) * s(th) * c(ps) + s(ph) * s(ps)],
                     [c(th) * s(ps), s(ph) * s(th) * s(ps) + c(ph) * c(ps), c(ph) * s(th) * s(ps) - s(ph) * c(ps)],
                     [-s(th), s(ph) * c(th), c(ph) * c(th)]])


def test_signals_inversions_and_nominal_accels(fake):
    c = Probe()
    xs, rPs, rpsis = ca.SX.sym("x", 12), ca.SX.sym("rP", 15), ca.SX.sym("rpsi", 3)
    Ts, Tds, rhs, tau, uts = (ca.SX.sym(n, k) for n, k in (("T", 1), ("Td", 1), ("rhs", 3), ("tau", 3), ("ut", 4)))
    s = c._signals(xs, Ts, Tds, rPs, rpsis)
    keys = ["P", "V", "Theta", "Omega", "xi3", "xi4", "xi6", "e1", "e2", "e3", "e4", "Pr4", "epsi1", "epsi2",
            "psir2", "f_p", "f_psi", "g_psi", "R"]
    assert list(s) == keys
    pos = c._position_input(s, Ts, rhs)
    yaw = c._yaw_input(s, tau, rhs[0])
    P4, psidd = c._nominal_accels(s, Ts, uts)
    ins = [xs, Ts, Tds, rPs, rpsis, rhs, tau, uts]
    f = ca.Function("sig", ins, [ca.vec(s[k]) for k in keys] + [pos, yaw, P4, psidd])
    rng = np.random.default_rng(11)
    x, T, Td, rP, rpsi = _state(rng), 75.0 + rng.normal(), rng.normal(), rng.normal(size=15), rng.normal(size=3)
    r, ta, ut = rng.normal(size=3), rng.normal(size=3), rng.normal(size=4)
    out = [np.array(o).ravel() for o in f(x, T, Td, rP, rpsi, r, ta, ut)]
    got = dict(zip(keys + ["pos", "yaw", "P4", "psidd"], out))
    Th, Om = x[6:9], x[9:12]
    xi3, xi4, xi6 = num(FAKE.xi3, Th, T), num(FAKE.xi4, Th, Om, T, Td), float(num(FAKE.psi_dot, Th, Om))
    f_p, K, f_psi, g_psi = num(FAKE.f_p, Th, Om, T, Td), num(FAKE.K, T), float(num(FAKE.f_psi, Th, Om)), \
        num(FAKE.g_psi, Th)
    R = _rot(*Th)
    p = HelicopterParams()
    want = {"P": x[0:3], "V": x[3:6], "Theta": Th, "Omega": Om, "xi3": xi3, "xi4": xi4, "xi6": [xi6],
            "e1": x[0:3] - rP[0:3], "e2": x[3:6] - rP[3:6], "e3": xi3 - rP[6:9], "e4": xi4 - rP[9:12],
            "Pr4": rP[12:15], "epsi1": [x[8] - rpsi[0]], "epsi2": [xi6 - rpsi[1]], "psir2": [rpsi[2]],
            "f_p": f_p, "f_psi": [f_psi], "g_psi": g_psi, "R": R.ravel(order="F"),
            "pos": p.m * np.linalg.solve(K, R.T @ r),
            "yaw": [-(f_psi + g_psi[0] * ta[0] + g_psi[1] * ta[1] + g_psi[3] * ta[2] + r[0]) / g_psi[2]],
            "P4": f_p - (R @ K @ ut[[0, 1, 3]]) / p.m, "psidd": [f_psi + g_psi @ ut]}
    for k, w in want.items():
        assert np.allclose(got[k], w, rtol=1e-12, atol=1e-13), (k, got[k], w)
