"""The implicit (backward-Euler) discretisation of the first-order FTDOs (issue 15)."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from heli_sym import jit
from heli_sym.control.observers import (NEWTON_ITERATIONS, ftdo_outputs, ftdo_rhs, implicit_first_order_residual,
                                        implicit_first_order_step, implicit_outputs, implicit_residual, implicit_step,
                                        livne_levant_step,
                                        nonrecursive_gains, sig)
from heli_sym.control.registry import controller_for, get_controller
from heli_sym.conventions import H
from heli_sym.errors import ParameterError
from heli_sym.model.plant import NX
from heli_sym.params import default_gains, gains_from_dict, load_gains

LAM0, LAM1, L = 4.0, 4.0, 15.0  # the d_2 observer's printed gains


def _step_fn(method: str, h: float) -> ca.Function:
    """(z0, z1, f) -> (z0+, z1+) of one scalar first-order observer, drift 0."""
    z0, z1, f = ca.SX.sym("z0"), ca.SX.sym("z1"), ca.SX.sym("f")
    if method == "implicit":
        z0n, z1n, _ = implicit_first_order_step(z0, z1, f, 0.0, LAM0, LAM1, L, h)
    else:
        zd, _ = ftdo_rhs([z0, z1], f, 0.0, [LAM0, LAM1], L)
        z0n, z1n = z0 + h * zd[0], z1 + h * zd[1]
    return ca.Function("obs", [z0, z1, f], [z0n, z1n])


def _run(method: str, signal, h: float = H, T: float = 4.0):
    """Estimate of f' (z1 after each sample k >= 1) for the sampled f(t_k), from z = (f(0), 0)."""
    fn = _step_fn(method, h)
    n = int(round(T / h))
    z0, z1 = signal(0.0), 0.0
    out = np.empty(n)
    for k in range(1, n + 1):  # the implicit step takes the new sample f(t_k)
        z0, z1 = (float(v) for v in fn(z0, z1, signal(k * h)))
        out[k - 1] = z1
    return out


def test_implicit_step_is_exact_on_a_constant_derivative_signal():
    c = 0.7
    est = _run("implicit", lambda t: 2.0 + c * t)
    tail = est[-1000:]
    assert np.max(np.abs(tail - c)) < 1e-9  # converges to the exact derivative, no chattering
    expl = _run("explicit-euler", lambda t: 2.0 + c * t)
    # explicit Euler keeps stepping by lambda_1 L h around it (what the implicit mode removes)
    assert np.max(np.abs(np.diff(expl[-1000:]))) > 0.5 * LAM1 * L * H


def test_implicit_step_variation_is_bounded_and_small_on_a_parabola():
    # f'' = 2 < L: the estimate follows the ramp f' = 2 t with a bounded step and no chattering
    est = _run("implicit", lambda t: t * t)
    steps = np.abs(np.diff(est))
    assert np.max(steps) <= LAM1 * L * H * (1 + 1e-12)
    tail = steps[-1000:]
    assert np.max(np.abs(tail - 2 * H)) < 1e-6  # every step equals the true increment f'' h
    t = np.arange(1, est.size + 1) * H
    assert np.max(np.abs(est[-1000:] - 2 * t[-1000:])) < 0.05


def test_implicit_equation_residual_on_random_inputs():
    rng = np.random.default_rng(1)
    z0, z1, f, d = (ca.SX.sym(n, 200) for n in ("z0", "z1", "f", "d"))
    z0n, z1n, s = implicit_first_order_step(z0, z1, f, d, LAM0, LAM1, L, H)
    res, viol = implicit_first_order_residual(z0, z1, f, d, LAM0, LAM1, L, H, z0n, s)
    fn = ca.Function("chk", [z0, z1, f, d], [res, viol, z1n - z1])
    for scale in (1e-8, 1e-4, 1e-1, 10.0):  # inside the band, near it and far outside
        args = [rng.normal(size=200) * scale for _ in range(4)]
        r, v, dz1 = (np.array(a).ravel() for a in fn(*args))
        assert np.max(np.abs(r)) < 1e-12 * max(1.0, scale)
        assert np.max(v) < 1e-12
        assert np.max(np.abs(dz1)) <= LAM1 * L * H * (1 + 1e-12)


def test_gain_file_key_loads_and_rejects_unknown_methods(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text('[ftdo]\ndiscretization = "implicit"\n')
    gs = load_gains(str(p))
    assert gs.ftdo.discretization == "implicit" and default_gains().ftdo.discretization == "explicit-euler"
    assert controller_for("csmc", gs).discretization == "implicit"
    with pytest.raises(ParameterError, match="ftdo.discretization.*explicit-euler, implicit, livne-levant"):
        gains_from_dict({"ftdo": {"discretization": "rk4"}})
    with pytest.raises(ParameterError, match="ftdo.discretization: expected a string"):
        gains_from_dict({"ftdo": {"discretization": 1.0}})


def test_default_step_is_the_explicit_one_and_implicit_differs():
    gs = default_gains()
    a = get_controller("csmc", gs.helicopter).step_function(H)
    b = get_controller("csmc", gs.helicopter, "explicit-euler").step_function(H)
    c = get_controller("csmc", gs.helicopter, "implicit").step_function(H)
    d = get_controller("csmc", gs.helicopter, "livne-levant").step_function(H)
    assert str(a) == str(b) and a.serialize() == b.serialize()
    assert a.serialize() != c.serialize() and a.serialize() != d.serialize() != c.serialize()


@pytest.mark.skipif(jit.find_compiler() is None, reason="no C compiler")
@pytest.mark.parametrize("method", ["implicit", "livne-levant"])
def test_implicit_controller_vm_equals_compiled_c(method):
    gs = default_gains()
    gs = gs.replace(ftdo=dataclasses.replace(gs.ftdo, discretization=method))
    ctrl = controller_for("csmc", gs)
    fn = ctrl.step_function(H)
    cfn = jit.compile_function(fn)
    rng = np.random.default_rng(0)
    x0 = np.zeros(NX)
    mem0 = ctrl.memory0(x0)
    p = ctrl.gain_vector(gs)
    for _ in range(5):
        x = x0 + rng.normal(scale=0.05, size=NX)
        mem = mem0 + rng.normal(scale=0.05, size=mem0.size)
        rP, rpsi = rng.normal(scale=0.1, size=15), rng.normal(scale=0.1, size=3)
        for a, b in zip(fn(x, rP, rpsi, mem, p), cfn(x, rP, rpsi, mem, p)):
            a, b = np.array(a), np.array(b)
            assert np.all(np.isfinite(a))
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


# -- the third-order (d_1) observer: Newton on the scalar implicit equation ------------------------------------------
LAM_D1, L_D1 = (4.0, 3.0, 3.0, 4.0), 10.0  # the d_1 observer's printed gains


def test_recursive_form_equals_its_nonrecursive_coefficients():
    rng = np.random.default_rng(2)
    z, f = ca.SX.sym("z", 4), ca.SX.sym("f")
    zs = [z[i] for i in range(4)]
    v = ftdo_outputs(zs, f, LAM_D1, L_D1)
    c = nonrecursive_gains(LAM_D1, L_D1)
    e = zs[0] - f
    alt = [zs[i + 1] - c[i] * sig(e, (3 - i) / 4) for i in range(3)] + [-c[3] * ca.sign(e)]
    fn = ca.Function("cmp", [z, f], [ca.vertcat(*v) - ca.vertcat(*alt)])
    for scale in (1e-6, 1e-2, 1.0, 100.0):
        d = np.array(fn(rng.normal(size=4) * scale, rng.normal() * scale)).ravel()
        assert np.max(np.abs(d)) < 1e-12 * max(1.0, scale)


def _scalar_and_state_residuals(h: float, iterations: int):
    z, f = ca.SX.sym("z", 4), ca.SX.sym("f")
    zs = [z[i] for i in range(4)]
    zn, _, s = implicit_step(zs, f, 0.0, LAM_D1, L_D1, h, iterations)
    res, viol = implicit_residual(zs, f, 0.0, LAM_D1, L_D1, h, zn, s)
    c = nonrecursive_gains(LAM_D1, L_D1)
    e, w = zn[0] - f, sum(h ** j * zs[j] for j in range(4)) - f
    g = e + sum(h ** (i + 1) * c[i] * sig(e, (3 - i) / 4) for i in range(3)) + h ** 4 * c[3] * s - w
    fn = ca.Function("chk", [z, f], [ca.vertcat(*res), viol, g, w])
    rng = np.random.default_rng(3)
    worst_g = worst_state = 0.0
    for target in np.concatenate([-np.logspace(-18, 4, 120), np.logspace(-18, 4, 120), [0.0]]):
        zz = rng.normal(size=4) * np.array([1.0, 1.0, 10.0, 100.0])
        fv = sum(h ** j * zz[j] for j in range(4)) - target  # so that w = target
        r, v, gg, ww = (np.array(a).ravel() for a in fn(zz, fv))
        assert v[0] < 1e-12
        worst_g = max(worst_g, abs(gg[0]) / max(abs(ww[0]), 1e-300) if ww[0] != 0 else abs(gg[0]))
        worst_state = max(worst_state, float(np.max(np.abs(r) / (1.0 + np.abs(zz)))))
    return worst_g, worst_state


@pytest.mark.parametrize("h", [0.25e-3, 1e-3, 10e-3])
def test_third_order_newton_bound_meets_the_residual_tolerance(h):
    # |w| over 22 decades, inside the Sign band and far outside: NEWTON_ITERATIONS solve the scalar
    # equation to rounding (relative 1e-13) and the state equations to 1e-11 of the state size
    g, st = _scalar_and_state_residuals(h, NEWTON_ITERATIONS)
    assert g < 1e-13 and st < 1e-11
    g_short, _ = _scalar_and_state_residuals(h, 3)  # the bound is what delivers it: 3 steps are not enough
    assert g_short > 1e-6


def test_third_order_implicit_estimates_do_not_chatter_on_a_cubic():
    # f = (t - 3)^3 / 6: f''' = 1 <= L, f'''' = 0; implicit: the top estimate settles to f''' = 1 and stops moving,
    # explicit Euler keeps it moving by about c_3 h every sample
    h, n = H, 6000
    z, fs = ca.SX.sym("z", 4), ca.SX.sym("f")
    zs = [z[i] for i in range(4)]
    zn, _, _ = implicit_step(zs, fs, 0.0, LAM_D1, L_D1, h)
    zd, _ = ftdo_rhs(zs, fs, 0.0, list(LAM_D1), L_D1)
    imp = ca.Function("imp", [z, fs], [ca.vertcat(*zn)]).mapaccum("imp_acc", n)
    exp = ca.Function("exp", [z, fs], [ca.vertcat(*[a + h * b for a, b in zip(zs, zd)])]).mapaccum("exp_acc", n)
    t = np.arange(1, n + 1) * h
    f = (t - 3) ** 3 / 6
    zi = np.array(imp(np.zeros(4), f[None, :]))
    ze = np.array(exp(np.zeros(4), (f - (t - 3) ** 2 / 2 * h)[None, :]))  # explicit: the sample at t_k - h ~ f(t_k - h)
    tail = slice(n - 1000, n)
    # (1e-4: the rounding of |f| <= 4.5 amplified by 1/h^3 in a third difference is ~1e-5)
    assert np.max(np.abs(zi[3, tail] - 1.0)) < 1e-4
    assert np.max(np.abs(np.diff(zi[3, tail]))) < 1e-4
    assert np.max(np.abs(np.diff(ze[3, tail]))) > 1e-2


def test_implicit_outputs_are_exact_on_a_cubic_where_the_states_lag():
    """On f = (t - 3)^3 / 6 the implicit step's states settle to backward differences (z_1 lags f' by about
    h f'' / 2); its outputs are f and its first three derivatives at t_k, to rounding."""
    h, n = H, 6000
    z, fs = ca.SX.sym("z", 4), ca.SX.sym("f")
    zn, _, _ = implicit_step([z[i] for i in range(4)], fs, 0.0, LAM_D1, L_D1, h)
    acc = ca.Function("imp", [z, fs], [ca.vertcat(*zn), ca.vertcat(*implicit_outputs(zn, h))]).mapaccum("acc", n)
    t = np.arange(1, n + 1) * h
    exact = [(t - 3) ** 3 / 6, (t - 3) ** 2 / 2, t - 3, np.ones_like(t)]
    zs, ys = (np.array(a) for a in acc(np.zeros(4), exact[0][None, :]))
    tail = slice(n - 1000, n)
    for i, tol in ((1, 1e-9), (2, 1e-6), (3, 1e-4)):  # rounding amplified by 1/h^i in an i-th difference
        assert np.max(np.abs(ys[i, tail] - exact[i][tail])) < tol, i
    assert np.max(np.abs(zs[1, tail] - exact[1][tail])) > 0.4 * h * 1.0  # the state itself: h f''/2 behind
    assert np.max(np.abs(np.diff(ys[2, tail]) - h)) < 1e-6  # no chattering: every step is the true increment


# -- Livne-Levant (2014): explicit Euler plus Taylor terms ----------------------------------------------------------
def _ll_run(f, n: int, h: float = H):
    """The third-order observer (d_1 gains) advanced by livne_levant_step from z = (f(0), 0, 0, 0)."""
    z, fs = ca.SX.sym("z", 4), ca.SX.sym("f")
    zs = [z[i] for i in range(4)]
    zd, _ = ftdo_rhs(zs, fs, 0.0, list(LAM_D1), L_D1)
    step = ca.Function("ll", [z, fs], [ca.vertcat(*livne_levant_step(zs, zd, h))]).mapaccum("ll_acc", n)
    t = np.arange(n) * h  # z(t_k + h) from the sample f(t_k)
    return np.arange(1, n + 1) * h, np.array(step(np.array([f(0.0), 0, 0, 0]), f(t)[None, :]))


def test_livne_levant_step_adds_exactly_the_taylor_terms():
    h = 1e-3
    z, zd = ca.SX.sym("z", 4), ca.SX.sym("zd", 4)
    nxt = ca.Function("n", [z, zd], [ca.vertcat(*livne_levant_step([z[i] for i in range(4)],
                                                                   [zd[i] for i in range(4)], h))])
    zz, dd = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5, -1.0, 2.0, -3.0])
    got = np.array(nxt(zz, dd)).ravel()
    want = zz + h * dd + np.array([h ** 2 / 2 * 3 + h ** 3 / 6 * 4, h ** 2 / 2 * 4, 0, 0])
    assert np.allclose(got, want, rtol=0, atol=1e-15)
    # first order: no Taylor term, the explicit Euler step
    z0, z1, d0, d1 = (ca.SX.sym(n) for n in ("z0", "z1", "d0", "d1"))
    one = ca.Function("o", [z0, z1, d0, d1], livne_levant_step([z0, z1], [d0, d1], h))
    assert [float(v) for v in one(1.0, 2.0, 3.0, 4.0)] == [1.0 + h * 3.0, 2.0 + h * 4.0]


def test_livne_levant_is_exact_on_a_cubic():
    # f = (t - 3)^3 / 6 (third derivative 1 <= L, fourth 0): every state converges to the exact derivative;
    # the Taylor terms advance z_0..z_2 along the cubic, so what remains is the sign term's O(c_3 h) ripple,
    # of order h^(n+1-i) on z_i (explicit Euler leaves z_1, z_2 biased by h f^(i+1) / 2 on top)
    n = 8000
    f = [lambda t: (t - 3) ** 3 / 6, lambda t: (t - 3) ** 2 / 2, lambda t: t - 3, lambda t: np.ones_like(t)]
    t, z = _ll_run(f[0], n)
    tail = slice(n - 2000, n)
    err = [float(np.max(np.abs(z[i, tail] - f[i](t[tail])))) for i in range(4)]
    c3h = nonrecursive_gains(LAM_D1, L_D1)[3] * H  # the top estimate's step
    # (measured: 3.5e-10, 3.9e-7, 2.8e-4, 2 c_3 h; explicit Euler: 1.3e-10, 2.5e-3, 1.2e-3, 2 c_3 h)
    assert err[3] <= 2 * c3h * (1 + 1e-9) and err[2] < 1e-3 and err[1] < 1e-5 and err[0] < 1e-7, err
    # bounded step-to-step variation: the top estimate moves by at most about c_3 h per sample
    assert np.max(np.abs(np.diff(z[3, tail]))) <= c3h * (1 + 1e-9)


def test_livne_levant_controller_from_a_gains_file(tmp_path):
    p = tmp_path / "g.toml"
    p.write_text('[ftdo]\ndiscretization = "livne-levant"\n')
    gs = load_gains(str(p))
    ctrl = controller_for("csmc", gs)
    assert ctrl.discretization == "livne-levant"
    assert ctrl.memory0(np.zeros(NX)).size == len(ctrl.memory_names)


@pytest.mark.skipif(jit.find_compiler() is None or shutil.which("make") is None, reason="no C compiler or make")
@pytest.mark.parametrize("method", ["implicit", "livne-levant"])
def test_exported_c_of_each_method_builds_and_matches_the_vm(tmp_path, method):
    # the standalone export compiles the gain set's discretisation in; its own test checks it against the VM
    from heli_sym.codegen import export as codegen

    base = default_gains()
    gs = base.replace(ftdo=dataclasses.replace(base.ftdo, discretization=method))
    codegen.export("csmc", tmp_path, gains=gs)
    default = codegen.render("csmc")
    mine = codegen.render("csmc", gains=gs)
    assert any(default[k] != mine[k] for k in default)  # the method changes the generated step
    proc = subprocess.run(["make", "-s", f"CC={jit.find_compiler()}", "all"], cwd=tmp_path / "csmc",
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    proc = subprocess.run(["./test_csmc"], cwd=tmp_path / "csmc", capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "all" in proc.stdout and "passed" in proc.stdout, proc.stdout
