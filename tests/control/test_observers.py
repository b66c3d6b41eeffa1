"""Direct, fast tests of the FTDO expressions (eq. 10-25) against independent numpy computations.

Every function of :mod:`heli_sym.control.observers` is evaluated at known inputs and compared with
the paper's equations written out by hand (exponents and gains spelled explicitly, not through the
module's loops), so that each gain, exponent, index and branch changes a checked number.  These are
the tests the mutation run of ``observers.py`` uses (docs/MUTATION.md); each takes milliseconds.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from heli_sym.control import observers as obs
from heli_sym.control.observers import (NEWTON_ITERATIONS, euler_step, ftdo_function, ftdo_outputs, ftdo_rhs,
                                        implicit_first_order_residual, implicit_first_order_step, implicit_outputs,
                                        implicit_residual,
                                        implicit_step, livne_levant_step, nonrecursive_gains, sig)

RNG = np.random.default_rng(19)


def nsig(e, a):
    return np.abs(e) ** a * np.sign(e)


def ev(exprs, syms, vals):
    """Evaluate a list of SX expressions at numeric values of the symbols."""
    fn = ca.Function("ev", list(syms), [ca.SX(x) if not isinstance(x, ca.SX) else x for x in exprs])
    return [np.array(o).ravel() for o in fn.call(list(vals))]


def syms(names, n=1):
    return [ca.SX.sym(nm, n) for nm in names]


# -- sig ---------------------------------------------------------------------------------------------------------------
def test_sig_values():
    e = ca.SX.sym("e", 5)
    (got,) = ev([sig(e, 0.75)], [e], [np.array([-16.0, -1.0, 0.0, 0.0625, 81.0])])
    assert np.allclose(got, [-8.0, -1.0, 0.0, 0.125, 27.0], rtol=1e-14, atol=0)


# -- ftdo_outputs / ftdo_rhs (eq. 10-25) ------------------------------------------------------------------------------
def _paper_third_order(z, f, lam, L):
    """eq. (11), (13), (15), (17) with the exponents written out."""
    v0 = -lam[0] * L ** 0.25 * np.abs(z[0] - f) ** 0.75 * np.sign(z[0] - f) + z[1]
    v1 = -lam[1] * L ** (1 / 3) * np.abs(z[1] - v0) ** (2 / 3) * np.sign(z[1] - v0) + z[2]
    v2 = -lam[2] * L ** 0.5 * np.abs(z[2] - v1) ** 0.5 * np.sign(z[2] - v1) + z[3]
    v3 = -lam[3] * L * np.sign(z[3] - v2)
    return [v0, v1, v2, v3]


def _paper_first_order(z, f, lam, L):
    """eq. (19), (21) (and (23), (25))."""
    v0 = -lam[0] * L ** 0.5 * np.abs(z[0] - f) ** 0.5 * np.sign(z[0] - f) + z[1]
    v1 = -lam[1] * L * np.sign(z[1] - v0)
    return [v0, v1]


@pytest.mark.parametrize("order", [1, 3])
def test_ftdo_outputs_and_rhs_are_the_papers_equations(order):
    nax = 5
    zs = syms([f"z{i}" for i in range(order + 1)], nax)
    f, drift = syms(["f", "d"], nax)
    lam = [2.5, 1.7, 3.1, 0.9][:order + 1]
    L = 6.0
    v = ftdo_outputs(zs, f, lam, L)
    zd, v2 = ftdo_rhs(zs, f, drift, lam, L)
    assert len(v) == len(zd) == len(v2) == order + 1
    paper = _paper_third_order if order == 3 else _paper_first_order
    for scale in (0.01, 1.0, 30.0):
        zv = [RNG.normal(size=nax) * scale for _ in zs]
        fv, dv = RNG.normal(size=nax) * scale, RNG.normal(size=nax)
        want = paper(zv, fv, lam, L)
        got = ev(v + zd + v2, [*zs, f, drift], [*zv, fv, dv])
        for i in range(order + 1):
            assert np.allclose(got[i], want[i], rtol=1e-12, atol=1e-12)
            assert np.allclose(got[2 * (order + 1) + i], want[i], rtol=1e-12, atol=1e-12)
        # eq. (10) / (18) / (22): z_0' = v_0 + drift, z_i' = v_i
        assert np.allclose(got[order + 1], want[0] + dv, rtol=1e-12, atol=1e-12)
        for i in range(1, order + 1):
            assert np.allclose(got[order + 1 + i], want[i], rtol=1e-12, atol=1e-12)


def test_ftdo_outputs_second_order_and_zeroth_order():
    z0, z1, z2, f = syms(["z0", "z1", "z2", "f"])
    lam, L = [1.3, 2.2, 0.7], 5.0
    zv, fv = [0.4, -1.1, 2.0], -0.3
    v0 = -lam[0] * L ** (1 / 3) * nsig(zv[0] - fv, 2 / 3) + zv[1]
    v1 = -lam[1] * L ** 0.5 * nsig(zv[1] - v0, 0.5) + zv[2]
    v2 = -lam[2] * L * np.sign(zv[2] - v1)
    got = ev(ftdo_outputs([z0, z1, z2], f, lam, L), [z0, z1, z2, f], [*zv, fv])
    assert np.allclose(np.concatenate(got), [v0, v1, v2], rtol=1e-13)
    (g0,) = ev(ftdo_outputs([z0], f, [1.5], L), [z0, f], [0.2, 1.0])  # order 0: the sign term alone
    assert g0[0] == pytest.approx(1.5 * L)


def test_ftdo_outputs_rejects_a_wrong_number_of_gains():
    z = syms(["a", "b", "c", "d"])
    with pytest.raises(ValueError, match=r"^order-3 FTDO needs 4 lambdas, got 3$"):
        ftdo_outputs(z, 0.0, [1.0, 1.0, 1.0], 1.0)
    with pytest.raises(ValueError, match=r"^order-1 FTDO needs 2 lambdas, got 4$"):
        ftdo_outputs(z[:2], 0.0, [1.0] * 4, 1.0)


def test_ftdo_function_signature_and_values():
    fn = ftdo_function(3, 2)
    assert fn.name() == "ftdo" and ftdo_function(1, 3, "obs2").name() == "obs2"
    assert fn.name_in() == ["z", "f", "drift", "lambda", "L"] and fn.name_out() == ["z_dot", "v"]
    assert [fn.size1_in(i) for i in range(5)] == [8, 2, 2, 4, 1] and fn.size1_out(0) == fn.size1_out(1) == 8
    lam, L = [2.0, 1.5, 1.1, 3.0], 4.0
    zv = RNG.normal(size=8)
    fv, dv = RNG.normal(size=2), RNG.normal(size=2)
    zd, v = (np.array(o).ravel() for o in fn(zv, fv, dv, lam, L))
    want = _paper_third_order([zv[2 * i:2 * i + 2] for i in range(4)], fv, lam, L)
    assert np.allclose(v, np.concatenate(want), rtol=1e-12)
    assert np.allclose(zd, np.concatenate([want[0] + dv, *want[1:]]), rtol=1e-12)
    f1 = ftdo_function(1, 3)
    assert [f1.size1_in(i) for i in range(5)] == [6, 3, 3, 2, 1]


# -- explicit steps -----------------------------------------------------------------------------------------------------
def test_euler_step():
    z, d = syms(["z0", "z1", "z2"]), syms(["d0", "d1", "d2"])
    got = ev(euler_step(z, d, 0.25), [*z, *d], [1.0, 2.0, 3.0, 4.0, -8.0, 0.5])
    assert np.concatenate(got).tolist() == [2.0, 0.0, 3.125]


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_livne_levant_step_is_euler_plus_taylor_terms(n):
    h = 0.5  # large, so that each h^s / s! term is visible
    z, d = syms([f"z{i}" for i in range(n + 1)]), syms([f"d{i}" for i in range(n + 1)])
    zv = np.array([1.0, -2.0, 3.0, 5.0, 7.0][:n + 1])
    dv = np.array([0.5, 1.5, -1.0, 2.0, -3.0][:n + 1])
    got = np.concatenate(ev(livne_levant_step(z, d, h), [*z, *d], [*zv, *dv]))
    want = zv + h * dv
    for i in range(n + 1):
        for s_ in range(2, n - i + 1):
            want[i] += h ** s_ / math.factorial(s_) * zv[i + s_]
    assert np.allclose(got, want, rtol=1e-15, atol=1e-15)
    if n == 4:  # written out: z_0 gets h^2/2 z_2 + h^3/6 z_3 + h^4/24 z_4
        assert got[0] == pytest.approx(1.0 + 0.25 + 0.125 * 3 + 0.125 / 6 * 5 + 0.0625 / 24 * 7, rel=1e-15)


# -- implicit first-order step ------------------------------------------------------------------------------------------
def _np_first_order(z0, z1, f, drift, l0, l1, L, h):
    """Independent solution of e + a sig(e,1/2) + b s = w, s in Sign(e) (textbook quadratic root)."""
    w = z0 - f + h * (z1 + drift)
    a, b = h * l0 * np.sqrt(L), h * h * l1 * L
    inside = np.abs(w) <= b
    r = (-a + np.sqrt(a * a + 4 * np.maximum(np.abs(w) - b, 0))) / 2
    e = np.where(inside, 0.0, np.sign(w) * r * r)
    s = np.where(inside, w / b, np.sign(w))
    return f + e, z1 - h * l1 * L * s, s, (w, a, b, e)


def test_implicit_first_order_step_both_branches():
    h, l0, l1, L = 0.01, 4.0, 3.0, 15.0
    b = h * h * l1 * L  # 4.5e-3
    n = 8
    z0, z1, f, d = syms(["z0", "z1", "f", "d"], n)
    out = implicit_first_order_step(z0, z1, f, d, l0, l1, L, h)
    # w = z0 - f + h (z1 + drift): inside the band (|w| <= b), on its edge, and outside with both signs
    wv = np.array([0.0, 0.3 * b, -0.9 * b, b, -2.5 * b, 7 * b, 0.8, -3.0])
    z1v, dv = RNG.normal(size=n), RNG.normal(size=n)
    fv = RNG.normal(size=n)
    z0v = wv + fv - h * (z1v + dv)
    got = ev(list(out), [z0, z1, f, d], [z0v, z1v, fv, dv])
    want = _np_first_order(z0v, z1v, fv, dv, l0, l1, L, h)
    for g, w_ in zip(got, want[:3]):
        assert np.allclose(g, w_, rtol=1e-10, atol=1e-13)
    assert np.allclose(got[2][:4], [0.0, 0.3, -0.9, 1.0], rtol=1e-9)  # s = w / b inside the band
    assert got[2][4:].tolist() == [-1.0, 1.0, 1.0, -1.0]
    assert np.all(got[0][:4] == fv[:4])  # e = 0 inside the band
    e = got[0] - fv
    assert np.all(np.sign(e[4:]) == np.sign(wv[4:])) and np.all(e[4:] != 0)
    # the implicit equation holds (numpy, independent of the module's residual)
    w, a, bb = want[3][:3]
    assert np.allclose(e + a * nsig(e, 0.5) + bb * got[2], w, rtol=0, atol=1e-14)


def test_implicit_first_order_step_tiny_gains_and_zero_band():
    # a, b below 1 and |w| below 1 everywhere: only the exact closed form passes
    h = 1e-3
    z0, z1, f = syms(["z0", "z1", "f"])
    out = implicit_first_order_step(z0, z1, f, 0.0, 2.0, 1.5, 3.0, h)
    for w in (2e-6, -7e-6, 1e-4, -0.2):
        got = ev(list(out), [z0, z1, f], [w, 0.0, 0.0])
        want = _np_first_order(w, 0.0, 0.0, 0.0, 2.0, 1.5, 3.0, h)
        for g, w_ in zip(got, want[:3]):
            assert np.allclose(g, w_, rtol=1e-12, atol=1e-18)


def test_implicit_first_order_residual_values():
    h, l0, l1, L = 0.02, 2.0, 5.0, 9.0
    z0, z1, f, d, zn, s = syms(["z0", "z1", "f", "d", "zn", "s"], 4)
    res, viol = implicit_first_order_residual(z0, z1, f, d, l0, l1, L, h, zn, s)
    z0v, z1v, fv, dv = (RNG.normal(size=4) for _ in range(4))
    znv = fv + np.array([0.3, -0.2, 0.0, 0.0])
    sv = np.array([0.5, -1.0, 0.4, -1.7])
    r, v = ev([res, viol], [z0, z1, f, d, zn, s], [z0v, z1v, fv, dv, znv, sv])
    e, w = znv - fv, z0v - fv + h * (z1v + dv)
    a, b = h * l0 * 3.0, h * h * l1 * L
    assert np.allclose(r, e + a * nsig(e, 0.5) + b * sv - w, rtol=1e-13, atol=1e-15)
    assert np.allclose(v, [0.5, 0.0, 0.0, 0.7], rtol=1e-13)  # |s - sign e| where e != 0, max(|s| - 1, 0) at e = 0


# -- non-recursive gains and the implicit d_1 step ----------------------------------------------------------------------
def test_nonrecursive_gains_written_out():
    l0, l1, l2, l3, L = 4.0, 3.0, 2.5, 1.5, 10.0
    lt1 = l1 * l0 ** (2 / 3)
    lt2 = l2 * lt1 ** 0.5
    want = [l0 * L ** 0.25, lt1 * L ** 0.5, lt2 * L ** 0.75, l3 * L]
    assert np.allclose(nonrecursive_gains([l0, l1, l2, l3], L), want, rtol=1e-14)
    assert np.allclose(nonrecursive_gains([l0, l1], L), [l0 * L ** 0.5, l1 * L], rtol=1e-14)
    lt1 = l1 * l0 ** 0.5
    assert np.allclose(nonrecursive_gains([l0, l1, l2], L), [l0 * L ** (1 / 3), lt1 * L ** (2 / 3), l2 * L], rtol=1e-14)


LAM3, L3 = (4.0, 3.0, 2.0, 5.0), 10.0


def _np_implicit(z, f, drift, lam, L, h):
    """Backward Euler of the non-recursive observer, solved by bisection on rho = |e|^(1/(n+1)) (numpy)."""
    n = len(z) - 1
    c = nonrecursive_gains(lam, L)
    w = sum(h ** j * z[j] for j in range(n + 1)) + h * drift - f
    b = h ** (n + 1) * c[n]
    if abs(w) <= b:
        e, s = 0.0, w / b
    else:
        m = abs(w) - b
        lo, hi = 0.0, max(m, 1.0)
        for _ in range(3000):
            mid = 0.5 * (lo + hi)
            p = mid ** (n + 1) + sum(h ** (i + 1) * c[i] * mid ** (n - i) for i in range(n))
            lo, hi = (mid, hi) if p < m else (lo, mid)
            if hi - lo <= 4e-16 * hi:
                break
        e, s = math.copysign((0.5 * (lo + hi)) ** (n + 1), w), math.copysign(1.0, w)
    zn = [0.0] * (n + 1)
    zn[n] = z[n] - h * c[n] * s
    for i in range(n - 1, -1, -1):
        zn[i] = z[i] + h * (zn[i + 1] - c[i] * nsig(e, (n - i) / (n + 1)) + (drift if i == 0 else 0.0))
    v = [zn[i + 1] - c[i] * nsig(e, (n - i) / (n + 1)) for i in range(n)] + [-c[n] * s]
    return zn, v, s, e


def _implicit_fn(n, h, iterations=NEWTON_ITERATIONS, lam=LAM3, L=L3):
    z, f, d = ca.SX.sym("z", n + 1), ca.SX.sym("f"), ca.SX.sym("d")
    zn, v, s = implicit_step([z[i] for i in range(n + 1)], f, d, list(lam[:n + 1]), L, h, iterations)
    return ca.Function("imp", [z, f, d], [ca.vertcat(*zn), ca.vertcat(*v), s])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_implicit_step_equals_an_independent_solution(n):
    h = 0.01
    fn = _implicit_fn(n, h)
    c = nonrecursive_gains(LAM3[:n + 1], L3)
    b = h ** (n + 1) * c[n]
    for target in (0.0, 0.4 * b, -0.95 * b, -3 * b, 1e-6, -1e-3, 0.05, 2.0, -40.0):
        zz = RNG.normal(size=n + 1) * np.array([1.0, 3.0, 10.0, 30.0][:n + 1])
        dv = float(RNG.normal())
        fv = sum(h ** j * zz[j] for j in range(n + 1)) + h * dv - target  # w = target
        zn, v, s = (np.array(o).ravel() for o in fn(zz, fv, dv))
        wzn, wv, ws, we = _np_implicit(list(zz), fv, dv, LAM3[:n + 1], L3, h)
        assert s[0] == pytest.approx(ws, rel=1e-9, abs=1e-12)
        assert zn[0] - fv == pytest.approx(we, rel=1e-8, abs=1e-15)
        assert np.allclose(zn, wzn, rtol=1e-9, atol=1e-10), (target, zn, wzn)
        assert np.allclose(v, wv, rtol=1e-9, atol=1e-8), (target, v, wv)


def test_implicit_step_newton_start_and_first_iterate():
    # iterations=0 returns the starting bound, the smallest of the one-term solutions; iterations=1 one Newton step
    n, h = 3, 0.01
    c = nonrecursive_gains(LAM3, L3)
    a = [h ** (i + 1) * c[i] for i in range(n)]
    b = h ** 4 * c[3]
    # targets where each of the four one-term bounds is the smallest (|w| = 0.3 ... 1e-5: the m^(1/4) and a_0 terms,
    # 1e-6: the a_1 term, 6e-7: the a_2 term); the small ones with z = 0 so that w is exact
    cases = [(np.array([0.5, -1.0, 2.0, 1.0]), t) for t in (0.3, -0.02, 5.0, 1e-5)] + [(np.zeros(4), t)
                                                                                      for t in (1e-6, -6e-7)]
    for zz, target in cases:
        fv = sum(h ** j * zz[j] for j in range(4)) - target
        m = abs(target) - b
        rho0 = min([m ** 0.25] + [(m / a[i]) ** (1 / (n - i)) for i in range(n)])
        p = rho0 ** 4 + sum(a[i] * rho0 ** (n - i) for i in range(n)) - m
        dp = 4 * rho0 ** 3 + sum((n - i) * a[i] * rho0 ** (n - i - 1) for i in range(n))
        rho1 = max(rho0 - p / dp, 0.0)
        for it, rho in ((0, rho0), (1, rho1)):
            zn = np.array(_implicit_fn(n, h, it)(zz, fv, 0.0)[0]).ravel()
            assert zn[0] - fv == pytest.approx(math.copysign(rho ** 4, target), rel=1e-12)
        assert rho1 < rho0  # monotone from above
        # two iterations are not yet converged, the default count is (to rounding)
        e2 = float(np.array(_implicit_fn(n, h, 2)(zz, fv, 0.0)[0])[0, 0]) - fv
        e8 = float(np.array(_implicit_fn(n, h)(zz, fv, 0.0)[0])[0, 0]) - fv
        g = lambda e: e + sum(a[i] * nsig(e, (n - i) / 4) for i in range(n)) + b * np.sign(target) - target
        assert abs(g(e8)) <= 1e-13 * max(abs(target), 1.0) < abs(g(e2))


def test_implicit_step_tiny_band_values():
    # |w|, b, a all far below 1: the division guards (1e-300) are not what sets the result
    n, h = 3, 1e-3
    fn = _implicit_fn(n, h)
    for target in (1e-13, -3e-12, 5e-9):
        zn, v, s = (np.array(o).ravel() for o in fn(np.zeros(4), -target, 0.0))
        wzn, wv, ws, _ = _np_implicit([0.0] * 4, -target, 0.0, LAM3, L3, h)
        assert s[0] == pytest.approx(ws, rel=1e-12) and np.allclose(zn, wzn, rtol=1e-9, atol=1e-30)


def test_implicit_residual_values():
    h = 0.05
    z, zn, f, d, s = ca.SX.sym("z", 4), ca.SX.sym("zn", 4), ca.SX.sym("f"), ca.SX.sym("d"), ca.SX.sym("s")
    res, viol = implicit_residual([z[i] for i in range(4)], f, d, list(LAM3), L3, h, [zn[i] for i in range(4)], s)
    fn = ca.Function("r", [z, f, d, zn, s], [ca.vertcat(*res), viol])
    c = nonrecursive_gains(LAM3, L3)
    zv, znv = np.array([1.0, -0.5, 2.0, 0.3]), np.array([1.2, 0.1, -0.7, 0.9])
    for fv, sv, want_v in ((0.9, 0.4, 0.6), (1.5, -1.0, 0.0), (1.2, 0.5, 0.0), (1.2, -1.25, 0.25)):
        r, v = (np.array(o).ravel() for o in fn(zv, fv, 0.7, znv, sv))
        e = znv[0] - fv
        want = [znv[i] - zv[i] - h * (znv[i + 1] - c[i] * nsig(e, (3 - i) / 4) + (0.7 if i == 0 else 0.0))
                for i in range(3)] + [znv[3] - zv[3] + h * c[3] * sv]
        assert np.allclose(r, want, rtol=1e-13, atol=1e-15)
        assert v[0] == pytest.approx(want_v, abs=1e-15)


def test_implicit_step_solves_its_residual():
    h = 0.01
    z, f, d = ca.SX.sym("z", 4), ca.SX.sym("f"), ca.SX.sym("d")
    zs = [z[i] for i in range(4)]
    zn, _, s = implicit_step(zs, f, d, list(LAM3), L3, h)
    res, viol = implicit_residual(zs, f, d, list(LAM3), L3, h, zn, s)
    fn = ca.Function("c", [z, f, d], [ca.vertcat(*res), viol])
    for scale in (1e-9, 1e-3, 1.0, 100.0):
        r, v = (np.array(o).ravel() for o in fn(RNG.normal(size=4), RNG.normal() * scale, RNG.normal()))
        assert np.max(np.abs(r)) < 1e-11 * max(1.0, scale) and v[0] < 1e-12


def test_newton_iteration_count_and_public_names():
    # NEWTON_ITERATIONS (the default) reach rounding on 22 decades of |w|; 3 steps do not
    n, h = 3, 0.25e-3
    worst = {}
    for it in (3, NEWTON_ITERATIONS):
        fn = _implicit_fn(n, h, it, lam=(4.0, 3.0, 3.0, 4.0), L=10.0)
        c = nonrecursive_gains((4.0, 3.0, 3.0, 4.0), 10.0)
        a, b = [h ** (i + 1) * c[i] for i in range(3)], h ** 4 * c[3]
        g_worst = 0.0
        for target in np.logspace(-18, 4, 120):
            e = float(np.array(fn(np.zeros(4), -target, 0.0)[0])[0, 0]) + target
            g = e + sum(a[i] * nsig(e, (3 - i) / 4) for i in range(3)) + b * min(target / b, 1.0) - target
            g_worst = max(g_worst, abs(g) / target)
        worst[it] = g_worst
    assert worst[NEWTON_ITERATIONS] < 1e-13 < 1e-6 < worst[3], worst
    assert all(callable(getattr(obs, name)) or name == "NEWTON_ITERATIONS" for name in obs.__all__)
    assert {"sig", "ftdo_outputs", "ftdo_rhs", "euler_step", "livne_levant_step", "implicit_first_order_step",
            "implicit_first_order_residual", "nonrecursive_gains", "implicit_step", "implicit_outputs", "implicit_residual",
            "ftdo_function", "NEWTON_ITERATIONS"} == set(obs.__all__)


def test_implicit_output_coefficients_are_newtons_backward_formula():
    """y_i = sum_j b_ij h^(j-i) z_j with b from (-ln(1 - x))^i, written out independently for n = 3 and n = 1."""
    h = 0.01
    z = [ca.SX.sym(f"z{i}") for i in range(4)]
    y = ca.Function("y", z, implicit_outputs(z, h))
    vals = [1.3, -0.7, 2.1, 0.4]
    got = [float(v) for v in y(*vals)]
    want = [vals[0], vals[1] + h / 2 * vals[2] + h ** 2 / 3 * vals[3], vals[2] + h * vals[3], vals[3]]
    assert np.allclose(got, want, rtol=1e-15, atol=0)
    y1 = ca.Function("y1", z[:2], implicit_outputs(z[:2], h))
    assert [float(v) for v in y1(*vals[:2])] == vals[:2]  # first order: the outputs are the states
    y2 = ca.Function("y2", z[:3], implicit_outputs(z[:3], h))  # second order: y_1 = z_1 + h/2 z_2
    assert np.allclose([float(v) for v in y2(*vals[:3])], [vals[0], vals[1] + h / 2 * vals[2], vals[2]],
                       rtol=1e-15, atol=0)
    # the exact coefficients themselves, up to n = 4: [x^j] (-ln(1 - x))^i
    F = obs.Fraction
    assert obs._log_series_powers(4) == [
        [1, 0, 0, 0, 0],
        [0, 1, F(1, 2), F(1, 3), F(1, 4)],
        [0, 0, 1, 1, F(11, 12)],
        [0, 0, 0, 1, F(3, 2)],
        [0, 0, 0, 0, 1],
    ]


def test_constant_root_exponents_are_square_roots():
    """|e|^(1/2), ^(1/4), ^(3/4) are built from sqrt (issue 16: pow was 22 % of the compiled step), other
    exponents and symbolic ones stay pow; the values are the powers'."""
    x = ca.SX.sym("x")
    for a in (0.5, 0.25, 0.75, 2 / 3, 0.3):
        f = ca.Function("p", [x], [obs._root_power(x, a, ca.sqrt)])
        ops = {f.instruction_id(k) for k in range(f.n_instructions())}
        by_sqrt = a in (0.5, 0.25, 0.75)
        assert (ca.OP_SQRT in ops) == by_sqrt and (bool(ops & {ca.OP_POW, ca.OP_CONSTPOW}) != by_sqrt), a
        assert abs(float(f(0.37)) - 0.37 ** a) < 1e-15, a
    assert float(obs._root_power(np.float64(0.37), 0.75, np.sqrt)) == pytest.approx(0.37 ** 0.75, rel=1e-15)


