"""Tests of heli_sym.model.derivation (and its Markdown rendering, heli_sym.report.derivations).

The model and every derived term are checked against *independent* numerics:
a numpy re-implementation of eq. (1) whose Euler-angle kinematics come from
finite differences of R(Theta) (no Pi typed in), and finite differences
along RK4-integrated trajectories of the extended system.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from heli_sym.verify import claims as derivation
from heli_sym.report import derivations as derivation_docs
from heli_sym.model import printed
from heli_sym.verify.claims import derive
from heli_sym.model.plant import plant_function
from heli_sym.params import HelicopterParams

P = HelicopterParams()
N_POINTS = 200
E3 = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def d():
    return derive(P, n_points=N_POINTS)


@pytest.fixture(scope="module")
def docs(d):
    return derivation_docs.render(d)


@pytest.fixture(scope="module")
def claims(d):
    return {c.id: c for c in d.claims}


# --------------------------------------------------------------------------
# independent numpy model: R of eq. (2), kinematics from finite differences
# --------------------------------------------------------------------------
def R_np(th):
    phi, theta, psi = th
    sf, cf, st, ct, sp_, cp = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi)
    return np.array([
        [ct * cp, sf * st * cp - cf * sp_, cf * st * cp + sf * sp_],
        [ct * sp_, sf * st * sp_ + cf * cp, cf * st * sp_ - sf * cp],
        [-st, sf * ct, cf * ct],
    ])


def W_fd(th, h=1e-6):
    """Omega = W Theta_dot, column i = vee(R^T dR/dTheta_i) by central differences."""
    R = R_np(th)
    W = np.empty((3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        S = R.T @ (R_np(th + e) - R_np(th - e)) / (2 * h)
        W[:, i] = [S[2, 1], S[0, 2], S[1, 0]]
    return W


def theta_dot_fd(th, om):
    return np.linalg.solve(W_fd(th), om)


def plant_np(p, x, u, f_d, tau_d):
    """Eq. (1) in numpy: f_d an acceleration on V_dot, tau_d on Omega_dot."""
    V, th, om = x[3:6], x[6:9], x[9:12]
    R = R_np(th)
    J = np.array(p.J)
    V_dot = p.g * E3 + R @ E3 * (-p.g + p.Z_w * V[2] + p.Z_col * u[0]) + f_d
    om_dot = -np.cross(om, J * om) / J + p.A_mat @ om + p.B_mat @ u + tau_d
    return np.concatenate([V, V_dot, theta_dot_fd(th, om), om_dot])


def rk4(f, x0, t, h):
    xs = [x0]
    x = x0
    for tk in t[:-1]:
        k1 = f(tk, x)
        k2 = f(tk + h / 2, x + h / 2 * k1)
        k3 = f(tk + h / 2, x + h / 2 * k2)
        k4 = f(tk + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    return np.array(xs)


def ddt(y, h):
    """5-point central difference along axis 0 (valid on [2:-2])."""
    out = np.full_like(y, np.nan)
    out[2:-2] = (-y[4:] + 8 * y[3:-1] - 8 * y[1:-3] + y[:-4]) / (12 * h)
    return out


def smooth_signal(rng, n, amp):
    """t -> sum of three random sinusoids per channel (amplitude ~ amp)."""
    a = rng.uniform(0.3, 1.0, (n, 3)) * np.asarray(amp, dtype=float).reshape(-1, 1)
    om = rng.uniform(0.5, 4.0, (n, 3))
    ph = rng.uniform(0, 2 * np.pi, (n, 3))
    return lambda t: (a * np.sin(om * t + ph)).sum(axis=1) / 3


def close(a, b, rtol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = 1.0 + np.max(np.abs(b))
    assert np.max(np.abs(a - b)) <= rtol * scale, (np.max(np.abs(a - b)), scale)


def cols(fn, *args):
    """Evaluate a CasADi Function column-wise over trajectory samples (args: n x k)."""
    n = args[0].shape[0]
    out = fn.map(n)(*[np.asarray(a, float).T for a in args])
    return np.array(out).T.reshape(n, -1)


# --------------------------------------------------------------------------
# the model against the independent numpy model
# --------------------------------------------------------------------------
def test_plant_matches_numpy_eq1_at_random_points():
    f = plant_function(P)
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-5, 5, 3), rng.uniform(-1.2, 1.2, 2),
                            rng.uniform(-np.pi, np.pi, 1), rng.uniform(-2, 2, 3)])
        u, f_d, tau_d = rng.uniform(-0.1, 0.1, 4), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        close(np.array(f(x, u, f_d, tau_d)).ravel(), plant_np(P, x, u, f_d, tau_d), 1e-7)


def test_euler_kinematics_reproduce_R_dot_along_trajectory():
    """Integrate the implemented plant; R(Theta(t)) differentiated in time must equal R S(Omega)."""
    f = plant_function(P)
    rng = np.random.default_rng(2)
    u_of = smooth_signal(rng, 4, [0.02, 0.03, 0.03, 0.05])
    x0 = np.zeros(12)
    x0[6:9] = rng.uniform(-0.4, 0.4, 3)
    x0[9:12] = rng.uniform(-0.8, 0.8, 3)
    h = 1e-3
    t = np.arange(0, 1.0, h)
    xs = rk4(lambda tk, x: np.array(f(x, u_of(tk), np.zeros(3), np.zeros(3))).ravel(), x0, t, h)
    Rs = np.array([R_np(th) for th in xs[:, 6:9]])
    Rdot = ddt(Rs.reshape(len(t), 9), h).reshape(len(t), 3, 3)
    assert np.max(np.abs(xs[:, 9:12])) > 0.3  # the attitude really moves
    for k in range(5, len(t) - 5, 37):
        p_, q, r = xs[k, 9:12]
        S = np.array([[0, -r, q], [r, 0, -p_], [-q, p_, 0]])
        close(Rdot[k], Rs[k] @ S, 1e-7)


# --------------------------------------------------------------------------
# derived terms against finite differences of extended trajectories
# --------------------------------------------------------------------------
def _extended_trajectory(seed, disturbed):
    rng = np.random.default_rng(seed)
    u_of = smooth_signal(rng, 4, [2.0, 2.0, 2.0, 30.0])
    w_of = smooth_signal(rng, 6, [1.0] * 6) if disturbed else (lambda t: np.zeros(6))
    m, g = P.m, P.g

    def rhs(t, X):
        th, om, T, Td = X[6:9], X[9:12], X[12], X[13]
        u, w = u_of(t), w_of(t)
        V_dot = g * E3 - R_np(th) @ E3 * T / m + w[0:3]
        return np.concatenate([X[3:6], V_dot, theta_dot_fd(th, om), u[0:3] + w[3:6], [Td, u[3]]])

    X0 = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3),
                         rng.uniform(-0.6, 0.6, 3), [m * g * rng.uniform(0.8, 1.2)], rng.uniform(-5, 5, 1)])
    h = 1e-3
    t = np.arange(0, 1.2, h)
    Xs = rk4(rhs, X0, t, h)
    U = np.array([u_of(tk) for tk in t])
    Wd = np.array([w_of(tk) for tk in t])
    return t, h, Xs, U, Wd


def _samples(t):
    return np.arange(10, len(t) - 10, 53)


def test_chain_matches_finite_differences_of_nominal_trajectory(d):
    t, h, Xs, U, _ = _extended_trajectory(3, disturbed=False)
    th, om, T, Td = Xs[:, 6:9], Xs[:, 9:12], Xs[:, 12:13], Xs[:, 13:14]
    xi3 = cols(d.xi3, th, T)
    xi4 = cols(d.xi4, th, om, T, Td)
    f_p = cols(d.f_p, th, om, T, Td)
    psi_dot = cols(d.psi_dot, th, om)
    f_psi = cols(d.f_psi, th, om)
    g_psi = cols(d.g_psi, th)
    dV, dxi3, dxi4 = ddt(Xs[:, 3:6], h), ddt(xi3, h), ddt(xi4, h)
    dpsi, dpsi_dot = ddt(Xs[:, 8:9], h), ddt(psi_dot, h)
    for k in _samples(t):
        K = np.array(d.K(T[k, 0]))
        P4 = f_p[k] - R_np(th[k]) @ K @ U[k, [0, 1, 3]] / P.m
        close(dV[k], xi3[k], 1e-8)
        close(dxi3[k], xi4[k], 1e-8)
        close(dxi4[k], P4, 1e-7)
        close(dpsi[k], psi_dot[k], 1e-8)
        close(dpsi_dot[k], f_psi[k] + g_psi[k] @ U[k], 1e-7)


def test_disturbance_channels_match_finite_differences(d):
    """With smooth f_d, tau_d: P_ddot - xi_3 = d_1, xi_3_dot = xi_4, xi_4_dot - nominal = d_2, likewise d_3."""
    t, h, Xs, U, Wd = _extended_trajectory(4, disturbed=True)
    th, om, T, Td = Xs[:, 6:9], Xs[:, 9:12], Xs[:, 12:13], Xs[:, 13:14]
    xi3, xi4 = cols(d.xi3, th, T), cols(d.xi4, th, om, T, Td)
    f_p, psi_dot = cols(d.f_p, th, om, T, Td), cols(d.psi_dot, th, om)
    f_psi, g_psi = cols(d.f_psi, th, om), cols(d.g_psi, th)
    args = (th, om, T, Wd[:, 0:3], Wd[:, 3:6])
    d1, d2, d3 = cols(d.d1, *args), cols(d.d2, *args), cols(d.d3, *args)
    dV, dxi3, dxi4, dpsi_dot = ddt(Xs[:, 3:6], h), ddt(xi3, h), ddt(xi4, h), ddt(psi_dot, h)
    assert np.max(np.abs(d2)) > 1.0  # the channel is exercised
    for k in _samples(t):
        K = np.array(d.K(T[k, 0]))
        nominal = f_p[k] - R_np(th[k]) @ K @ U[k, [0, 1, 3]] / P.m
        close(dV[k] - xi3[k], d1[k], 1e-8)
        close(dxi3[k], xi4[k], 1e-8)
        close(dxi4[k] - nominal, d2[k], 1e-6)
        close(dpsi_dot[k] - f_psi[k] - g_psi[k] @ U[k], d3[k], 1e-7)


def test_K_numeric_values(d):
    for T in (0.0, 1.0, 80.442, -3.5):
        np.testing.assert_allclose(np.array(d.K(T)), [[0, T, 0], [-T, 0, 0], [0, 0, 1]], atol=1e-12)


def test_closed_forms_agree_with_casadi(d):
    """The sympy closed forms rendered in the docs evaluate to the CasADi functions."""
    import sympy as sp

    s = d.sympy_forms
    rng = np.random.default_rng(5)
    th, om = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
    T, Td = 70.0, 3.0
    sub = dict(zip(list(s["Theta"]) + list(s["Omega"]) + [s["T_m"], s["T_m_dot"], s["m"], s["g"]],
                   list(th) + list(om) + [T, Td, P.m, P.g]))
    R = R_np(th)
    close(np.array(sp.N(s["body_f_p"].subs(sub)), float).ravel(), R.T @ np.array(d.f_p(th, om, T, Td)).ravel(), 1e-12)
    close(np.array(sp.N(s["body_xi4"].subs(sub)), float).ravel(), R.T @ np.array(d.xi4(th, om, T, Td)).ravel(), 1e-12)
    close(float(s["f_psi"].subs(sub)), float(d.f_psi(th, om)), 1e-12)
    close(np.array(sp.N(s["K"].subs(sub)), float), np.array(d.K(T)), 1e-12)


# --------------------------------------------------------------------------
# claim verdicts
# --------------------------------------------------------------------------
def test_claim_verdicts(claims):
    assert claims["claim.eq2.Pi"].status == "fail"
    assert [tuple(e) for e in claims["claim.eq2.Pi"].data["differing_entries"]] == [(3, 3)]
    assert [tuple(e) for e in claims["claim.eq2.Pi"].data["symbolic_differing_entries"]] == [(3, 3)]
    for cid in ("claim.eq2.R", "claim.eq3.thrust", "claim.eq5.structure", "claim.eq6.f_p", "claim.eq6.K",
                "claim.eq7.f_psi", "claim.eq7.inputs", "claim.sec2.relative_degree_extended"):
        assert claims[cid].status == "pass", (cid, claims[cid].detail)
    for cid in ("claim.eq9.d1", "claim.eq9.d2", "claim.eq9.d3", "claim.eq1.thrust_text"):
        assert claims[cid].status == "fail", (cid, claims[cid].detail)
    assert claims["claim.eq8.xi"].status == "warn"
    assert claims["claim.sec2.relative_degree_nominal"].status == "warn"


def test_symbolic_residuals_ran(claims):
    for cid in ("claim.eq6.f_p", "claim.eq6.K", "claim.eq7.f_psi", "claim.eq7.inputs"):
        assert claims[cid].data["symbolic"] is True
        assert claims[cid].data["symbolic_differing_entries"] == []


def test_relative_degrees(d):
    nom, ext = d.relative_degree["nominal"], d.relative_degree["extended"]
    assert nom.degrees == [2, 2, 2, 2] and nom.total == 8 and nom.n == 12 and nom.zero_dynamics_dim == 4
    assert nom.decoupling_rank_max == 2 and not nom.well_defined
    assert ext.degrees == [4, 4, 4, 2] and ext.total == 14 and ext.n == 14 and ext.zero_dynamics_dim == 0
    assert ext.decoupling_rank_min == ext.decoupling_rank_max == 4 and ext.well_defined
    assert "T_m = 0" in ext.singular_set and "cos(phi) = 0" in ext.singular_set


def test_decoupling_det_matches_numeric_det(d):
    """The closed-form det of the extended decoupling matrix equals the numeric det (independent gains)."""
    s = d.sympy_forms
    rng = np.random.default_rng(6)
    for _ in range(5):
        th, T = rng.uniform(-1, 1, 3), rng.uniform(10, 100)
        R = R_np(th)
        # rows: P^(4) gain = -(1/m) R [[0,T,0,0],[-T,0,0,0],[0,0,0,1]] (column order u~); psi row from g_psi
        Kfull = np.array([[0, T, 0, 0], [-T, 0, 0, 0], [0, 0, 0, 1.0]])
        D = np.vstack([-R @ Kfull / P.m, np.array(d.g_psi(th)).ravel()])
        sub = dict(zip(list(s["Theta"]) + [s["T_m"], s["m"]], list(th) + [T, P.m]))
        close(float(s["decoupling_det"].subs(sub)), np.linalg.det(D), 1e-10)


# --------------------------------------------------------------------------
# mutation: a wrong printed form must make its claim fail
# --------------------------------------------------------------------------
def _fresh(n_points=20, symbolic=True):
    return {c.id: c for c in derivation._derive_uncached(P, n_points, symbolic).claims}


def test_mutated_f_p_claim_fails(monkeypatch):
    orig = printed.f_p_eq6

    def no_two(Theta, Omega, T_m, T_m_dot, m, be=printed.CASADI):
        # the same form with the factor 2 of the T_m_dot term dropped: f(T_m_dot/2)
        return orig(Theta, Omega, T_m, T_m_dot / 2, m, be)

    monkeypatch.setattr(printed, "f_p_eq6", no_two)
    c = _fresh()["claim.eq6.f_p"]
    assert c.status == "fail"
    assert c.data["differing_entries"] and c.data["symbolic_differing_entries"]
    assert _fresh(symbolic=False)["claim.eq6.f_p"].status == "fail"  # the numeric check alone catches it


def test_mutated_Pi_claim_passes_when_corrected(monkeypatch):
    """Conversely the check can pass: print (3,3) as C_phi/C_theta and claim.eq2.Pi holds."""
    from heli_sym.model.plant import attitude_kinematics

    monkeypatch.setattr(printed, "Pi_eq2", lambda Theta, be=printed.CASADI: attitude_kinematics(Theta, be))
    assert _fresh()["claim.eq2.Pi"].status == "pass"


def test_mutated_d3_claim_can_pass_and_fail(monkeypatch):
    """Printed without J^-1 (tau_d an angular acceleration, as in eq. (1)) d_3 passes; with a wrong sign it fails."""
    orig = printed.d3_eq9
    unit_J = (1.0, 1.0, 1.0)
    monkeypatch.setattr(printed, "d3_eq9", lambda Th, td, J, be=printed.CASADI: orig(Th, td, unit_J, be))
    assert _fresh(symbolic=False)["claim.eq9.d3"].status == "pass"
    monkeypatch.setattr(printed, "d3_eq9", lambda Th, td, J, be=printed.CASADI: -orig(Th, td, unit_J, be))
    assert _fresh(symbolic=False)["claim.eq9.d3"].status == "fail"


def test_derive_is_cached_and_validates():
    assert derive(P, n_points=N_POINTS) is derive(P, n_points=N_POINTS)
    with pytest.raises(ValueError):
        derive(P, n_points=0)
    with pytest.raises(TypeError):
        derive("params")  # type: ignore[arg-type]


# --------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------
EXPECTED = ["01_model.md", "02_kinematics.md", "03_dynamic_extension.md", "04_position_chain.md",
            "05_yaw_chain.md", "06_relative_degree.md", "07_claims.md", "README.md"]


def test_render_files_and_determinism(d, docs):
    assert sorted(docs) == EXPECTED
    assert derivation_docs.render(d) == docs
    for name, text in docs.items():
        assert text.splitlines()[0] == derivation_docs.HEADER, name
        assert text.endswith("\n") and "\r" not in text


def test_render_contains_every_claim(d, docs):
    table = docs["07_claims.md"]
    for c in d.claims:
        row = next(line for line in table.splitlines() if line.startswith(f"| `{c.id}` |"))
        assert c.status.upper() in row.upper()
    assert "heli-sym derive" in docs["README.md"]
    for name in EXPECTED[:-1]:
        assert f"({name})" in docs["README.md"]


def test_render_math_is_github_safe(docs):
    for name, text in docs.items():
        assert "aligned" not in text, name
        lines = text.splitlines()
        for i, line in enumerate(lines):
            if "$$" in line:
                assert line == "$$", (name, i, line)
        opened = [i for i, line in enumerate(lines) if line == "$$"]
        assert len(opened) % 2 == 0, name
        for a, b in zip(opened[::2], opened[1::2]):
            assert b == a + 2 and lines[a - 1] == "" and lines[b + 1 if b + 1 < len(lines) else b] in ("", "$$"), name
        prose = "\n".join(line for i, line in enumerate(lines) if not any(a < i < b for a, b in
                                                                         zip(opened[::2], opened[1::2])))
        for m in re.finditer(r"(?<![\\$])\$([^$]+)\$", prose):
            assert "\\\\" not in m.group(1), (name, m.group(1))  # no line breaks in inline math
            assert m.group(1) == m.group(1).strip(), (name, m.group(1))


def test_render_content(docs, claims):
    k = docs["02_kinematics.md"]
    assert k.count(r"\boxed") == 3  # (3,3) in derived Pi, printed Pi and their difference
    assert "(3,3)" in k
    assert r"\dot{T}_{m}" in docs["04_position_chain.md"]
    assert r"\cos{\left(\phi \right)} = 0" in docs["06_relative_degree.md"]
    assert "80.442" in docs["01_model.md"]
    assert not re.search(r"\d\.\d{11,}", "".join(docs.values()))  # no float noise


def test_render_needs_symbolic():
    with pytest.raises(ValueError):
        derivation_docs.render(derive(P, n_points=N_POINTS, symbolic=False))


def test_write_and_stale(d, docs, tmp_path):
    out = tmp_path / "derivations"
    assert derivation_docs.stale(d, out) == EXPECTED
    (out).mkdir()
    keep = out / "notes.md"
    keep.write_text("mine\n")
    old = out / "99_old.md"
    old.write_text("old\n")
    paths = derivation_docs.write(d, out)
    assert [p.name for p in paths] == EXPECTED
    assert all(p.read_text(encoding="utf-8") == docs[p.name] for p in paths)
    assert keep.read_text() == "mine\n" and old.exists()  # write removes nothing
    assert derivation_docs.stale(d, out) == ["99_old.md"]
    old.unlink()
    assert derivation_docs.stale(d, out) == []
    (out / "04_position_chain.md").write_text(docs["04_position_chain.md"] + " ", encoding="utf-8")
    (out / "07_claims.md").unlink()
    assert derivation_docs.stale(d, out) == ["04_position_chain.md", "07_claims.md"]
    assert derivation_docs.stale_reasons(d, out) == ["04_position_chain.md differs", "07_claims.md missing"]
    old.write_text("old\n")
    assert derivation_docs.stale_reasons(d, out)[-1] == "99_old.md not generated (remove it)"
    old.unlink()
    derivation_docs.write(d, out)
    assert derivation_docs.stale(d, out) == []
    assert not list(out.glob(".*.tmp"))


def test_committed_derivations_are_current():
    """`heli-sym derive --check` on the committed derivations/ (fails when they are stale)."""
    from pathlib import Path

    from heli_sym import cli

    repo = Path(__file__).resolve().parents[2]
    assert cli.main(["derive", "--check", "--out", str(repo / "derivations")]) == 0


def test_a_nan_is_never_a_match():
    """A claim whose evaluation gives NaN differs from the derivation (NaN > tol is False)."""
    import casadi as ca

    from heli_sym.verify.claims import _compare
    from heli_sym.model.derivation import extended_system, sample_points
    from heli_sym.params import HelicopterParams

    ext = extended_system(HelicopterParams())
    nan_expr = ca.sqrt(-1 - ext.X[0] ** 2)  # NaN at every point
    res = _compare(nan_expr, ca.DM(0), ext, sample_points(5))
    assert res["differing_entries"] == [(1, 1)] and not np.isfinite(res["max_rel_err"])
    assert _compare(ext.X[0], ext.X[0], ext, sample_points(5))["differing_entries"] == []


def test_controllers_use_the_same_derived_functions_as_derive():
    """derive_terms (no checks) and derive share one derivation: the very same Functions."""
    from heli_sym.control.registry import get_controller
    from heli_sym.model.derivation import derive_terms
    from heli_sym.verify.claims import derive
    from heli_sym.params import HelicopterParams

    p = HelicopterParams()
    d, t = derive(p, n_points=200, symbolic=False), derive_terms(p)
    assert d.f_p is t.f_p and d.K is t.K and d.f_psi is t.f_psi and d.d2 is t.d2
    assert get_controller("csmc", p).der is t
    assert not hasattr(t, "claims")  # no half-filled check results to mistake for passing ones


def test_claim_titles_and_details_word_for_word(claims):
    """What ``heli-sym derive`` and the report print for each claim, pinned: the verdict's wording is
    the product (which entries differ, by how much, which alternative reading matches)."""
    expected = {
        'claim.eq2.R': ('eq. (2): R(Theta) is a rotation (R^T R = I, det R = 1)',
            'matches the derivation at 200 random points (max rel. diff <= 1e-14), symbolic residual 0'),
        'claim.eq2.Pi': ('eq. (2): printed Pi(Theta) equals the Pi derived from R_dot = R S(Omega)',
            'differs from the derivation at entries (3,3) (max rel. diff 2.97); symbolic residual non-zero at (3,3)'),
        'claim.eq1.thrust_text': ('T_m as defined in the text after eq. (1) turns eq. (1) into eq. (3)',
            'differs from the derivation at entries (1,1), (2,1), (3,1) (max rel. diff 7.27)'),
        'claim.eq3.thrust': ('T_m as defined in section 2.2 turns eq. (1) into eq. (3)',
            'matches the derivation at 200 random points (max rel. diff <= 1e-14) (numeric check only: no symbolic form)'),
        'claim.eq8.xi': ('xi_3 = P_ddot, xi_4 = P^(3) (definitions before eq. 8)',
            "xi_3 = g e3 - R e3 T_m/m equals P_ddot of the nominal model (3) (<= 1e-14); xi_3_dot = xi_4 holds exactly with disturbances (yes); but with f_d != 0 the true P_ddot differs from xi_3 by d_1, so 'xi_3 = P_ddot, xi_4 = P^(3)' holds only for the nominal model: in (8) xi_3, xi_4 are the nominal expressions"),
        'claim.eq5.structure': ('eq. (5): u~ first appears in P^(4), and tau~_psi does not appear there',
            'matches the derivation at 200 random points (max rel. diff <= 1e-12) (numeric check only: no symbolic form)'),
        'claim.eq6.f_p': ('eq. (6): f_p = -(1/m) R S^2 e3 T_m - (2/m) R S e3 T_m_dot',
            'matches the derivation at 200 random points (max rel. diff <= 1e-12), symbolic residual 0'),
        'claim.eq6.K': ('eq. (5)-(6): the input part of P^(4) is -(1/m) R K(T_m)',
            'matches the derivation at 200 random points (max rel. diff <= 1e-14), symbolic residual 0'),
        'claim.eq7.f_psi': ('eq. (7): printed f_psi (with phi_dot, theta_dot from Pi Omega)',
            'matches the derivation at 200 random points (max rel. diff <= 1e-14), symbolic residual 0; the printed expression has an unbalanced parenthesis; read as two bracketed terms'),
        'claim.eq7.inputs': ('eq. (7): psi_ddot input coefficients [0, S_phi/C_theta, C_phi/C_theta, 0]',
            'matches the derivation at 200 random points (max rel. diff <= 1e-14), symbolic residual 0'),
        'claim.eq9.d1': ('eq. (9): d1 = (1/m) R f_d',
            'differs from the derivation at entries (1,1), (2,1), (3,1) (max rel. diff 1.93); it matches if f_d were a body-frame force (V_dot += R f_d / m), not the acceleration of eq. (1); heli-sym uses the derived channel'),
        'claim.eq9.d2': ('eq. (9): d2 = (1/m) R T_m [J_2^-1 tau_d2, -J_1^-1 tau_d1, 0]',
            'differs from the derivation at entries (1,1), (2,1), (3,1) (max rel. diff 9.72); with tau_d read as a torque (J^-1 tau_d) it matches up to its overall sign; heli-sym uses the derived channel'),
        'claim.eq9.d3': ('eq. (9): d3 = (S_phi/C_theta) J_2^-1 tau_d2 + (C_phi/C_theta) J_3^-1 tau_d3',
            'differs from the derivation at entries (1,1) (max rel. diff 0.682); it matches if tau_d were a torque (Omega_dot += J^-1 tau_d), not the term of eq. (1); heli-sym uses the derived channel'),
        'claim.sec2.relative_degree_nominal': ('model (3): n = 12, total relative degree r = 8, 4-D zero dynamics',
            'per-output relative degrees (x, y, z, psi) = (2, 2, 2, 2), total 8, n - r = 4; decoupling matrix rank 2 of 4 at 200 points -- the count r = 8 holds, but the vector relative degree is not defined (T_m alone enters P_ddot), which is why the dynamic extension is needed'),
        'claim.sec2.relative_degree_extended': ('extended model: n_e = 14, r_e = 14, no zero dynamics',
            'per-output relative degrees (4, 4, 4, 2), total 14 = n_e, decoupling matrix nonsingular at all 200 points (rank 4); det = T_m**2*cos(phi)/(m**3*cos(theta)), singular where T_m = 0, cos(phi) = 0, cos(theta) = 0'),
    }
    assert {cid: (c.title, c.detail) for cid, c in claims.items()} == expected
    keys = {"differing_entries", "equation", "max_rel_err", "n_points", "symbolic", "symbolic_differing_entries"}
    for cid, c in claims.items():
        if cid == "claim.eq8.xi":
            assert set(c.data) == {"disturbed", "nominal"} and set(c.data["nominal"]) == keys - {
                "equation", "symbolic", "symbolic_differing_entries"}
        elif cid.startswith("claim.sec2"):
            assert {"degrees", "total", "zero_dynamics_dim", "well_defined", "decoupling_rank"} <= set(c.data)
        else:
            assert set(c.data) == keys and c.data["n_points"] == N_POINTS
    assert claims["claim.eq2.Pi"].data["max_rel_err"] == pytest.approx(2.97, rel=5e-3)
    assert {cid: c.data["equation"] for cid, c in claims.items() if "equation" in c.data} == {
        "claim.eq2.R": "R^T R = I, det R = 1", "claim.eq2.Pi": "Theta_dot = Pi(Theta) Omega",
        "claim.eq1.thrust_text": "V_dot of (3) = V_dot of (1)", "claim.eq3.thrust": "V_dot of (3) = V_dot of (1)",
        "claim.eq5.structure": "L_G L_f^k P = 0 for k < 3; column tau~_psi of L_G L_f^3 P = 0",
        "claim.eq6.f_p": "drift of P^(4)", "claim.eq6.K": "L_G L_f^3 P, columns (tau~_phi, tau~_theta, T~_m)",
        "claim.eq7.f_psi": "drift of psi_ddot", "claim.eq7.inputs": "L_G L_f psi",
        "claim.eq9.d1": "disturbance entering d1", "claim.eq9.d2": "disturbance entering d2",
        "claim.eq9.d3": "disturbance entering d3"}


# --------------------------------------------------------------------------
# the verdict logic of the claims, on chosen inputs
# --------------------------------------------------------------------------
def test_make_combines_the_numeric_and_the_symbolic_verdicts():
    from heli_sym.verify.claims import _make

    ok = {"max_rel_err": 1e-15, "differing_entries": [], "n_points": 7}
    bad = {"max_rel_err": 0.25, "differing_entries": [(2, 1)], "n_points": 7}
    c = _make("c.id", "T", ok, [(1, 2)], "eq")  # numerically equal, symbolically not: a failure
    assert (c.status, c.detail) == ("fail", "differs from the derivation at entries (1,2) (max rel. diff 1e-15); "
                                            "symbolic residual non-zero at (1,2)")
    c = _make("c.id", "T", bad, [], "eq", extra="note")  # the opposite: numeric difference, symbolic residual 0
    assert (c.status, c.detail) == ("fail", "differs from the derivation at entries (2,1) (max rel. diff 0.25); "
                                            "symbolic residual 0 (!); note")
    c = _make("c.id", "T", ok, None, "eq")
    assert (c.status, c.detail) == ("pass", "matches the derivation at 7 random points (max rel. diff <= 1e-14) "
                                            "(numeric check only: no symbolic form)")
    assert c.data == {"equation": "eq", **ok, "symbolic_differing_entries": None, "symbolic": False}


def test_bucket_and_entry_formats_at_their_boundaries():
    from heli_sym.verify.claims import _bucket, _fmt_entries

    assert [_bucket(x) for x in (0.0, 1e-14, 1.5e-14, 1e-12, 1e-10, 1.5e-10, 0.5)] == [
        "<= 1e-14", "<= 1e-14", "<= 1e-12", "<= 1e-12", "<= 1e-10", "1.5e-10", "5.0e-01"]
    assert _fmt_entries(None) == _fmt_entries([]) == "-"
    assert _fmt_entries([(1, 2), (3, 1)]) == "(1,2), (3,1)"


def _claims_with(monkeypatch=None, **printed_forms):
    for name, fn in printed_forms.items():
        monkeypatch.setattr(printed, name, fn)
    return _fresh(symbolic=False)


def test_a_wrong_printed_xi3_fails_its_claim(monkeypatch):
    orig = printed.xi3_definition
    c = _claims_with(monkeypatch, xi3_definition=lambda g, m, Th, T: orig(g, m, Th, 1.1 * T))["claim.eq8.xi"]
    assert c.status == "fail" and c.data["nominal"]["differing_entries"]
    assert "holds exactly with disturbances (yes)" in c.detail and "but with f_d" not in c.detail


def test_a_d3_no_reading_reproduces_is_said_so(monkeypatch):
    orig = printed.d3_eq9
    c = _claims_with(monkeypatch, d3_eq9=lambda Th, td, J, be=printed.CASADI: 2.0 * orig(Th, td, J, be))["claim.eq9.d3"]
    assert c.status == "fail"
    assert c.detail.endswith("; no tested reading (torque, body force, sign) reproduces it; heli-sym uses the "
                             "derived channel")


def test_relative_degree_verdicts_on_chosen_analyses():
    import dataclasses

    from heli_sym.model.derivation import derive_terms
    from heli_sym.verify.claims import build_claims

    d = derive(P, n_points=20, symbolic=False)
    nom, ext = d.relative_degree["nominal"], d.relative_degree["extended"]
    pts = derivation.sample_points(20)

    def verdicts(nominal, extended):
        cs = {c.id: c for c in build_claims(P, derive_terms(P).pieces, pts, {}, {"nominal": nominal,
                                                                                  "extended": extended})}
        return cs["claim.sec2.relative_degree_nominal"], cs["claim.sec2.relative_degree_extended"]

    n, e = verdicts(nom, ext)
    assert (n.status, e.status) == ("warn", "pass")
    assert n.detail.endswith("which is why the dynamic extension is needed")
    # the nominal count r = 8 with a 4-D zero dynamics needs both; a defined vector relative degree passes
    assert verdicts(dataclasses.replace(nom, degrees=[2, 2, 2, 1]), ext)[0].status == "fail"
    assert verdicts(dataclasses.replace(nom, n=11), ext)[0].status == "fail"
    well = dataclasses.replace(nom, decoupling_rank_min=4, decoupling_rank_max=4)
    n, _ = verdicts(well, ext)
    assert n.status == "pass" and "dynamic extension" not in n.detail
    n, _ = verdicts(dataclasses.replace(well, degrees=[2, 2, 2, 1]), ext)
    assert n.status == "fail" and "dynamic extension" not in n.detail
    # extended: r_e = 14 = n_e and a nonsingular decoupling matrix, all three needed
    for bad in (dataclasses.replace(ext, degrees=[4, 4, 4, 1]), dataclasses.replace(ext, n=15),
                dataclasses.replace(ext, decoupling_rank_min=3)):
        assert verdicts(nom, bad)[1].status == "fail"


def test_all_claims_hold_is_false_for_the_paper_and_true_when_every_claim_passes(d):
    import dataclasses

    from heli_sym.checks import Check

    assert d.all_claims_hold is False  # the paper has failing claims
    passing = dataclasses.replace(d, claims=[Check("a", "t", "pass", "x", {}), Check("b", "t", "pass", "y", {})])
    assert passing.all_claims_hold is True
    warned = dataclasses.replace(d, claims=[Check("a", "t", "pass", "x", {}), Check("b", "t", "warn", "y", {})])
    assert warned.all_claims_hold is False


def test_xi_claim_entries_and_a_disturbance_entering_xi3(claims):
    import casadi as ca

    from heli_sym.model.derivation import derive_terms
    from heli_sym.verify.claims import build_claims

    c = claims["claim.eq8.xi"]
    assert c.data["disturbed"]["differing_entries"] == [(4, 1), (5, 1), (6, 1)]  # d_1 in every P_ddot row
    assert c.data["nominal"]["differing_entries"] == []
    # a (hypothetical) disturbance in the z row of xi_3 itself: xi_3_dot = xi_4 no longer holds exactly
    d = derive(P, n_points=20, symbolic=False)
    pieces = dict(derive_terms(P).pieces)
    ext = pieces["ext"]
    Ls = list(pieces["Ls"])
    Ls[2] = Ls[2] + ca.vertcat(0, 0, 0.1 * ext.X[5])  # V_z, which f_d drives
    pieces["Ls"] = Ls
    bad = {k.id: k for k in build_claims(P, pieces, derivation.sample_points(20), {}, d.relative_degree)}["claim.eq8.xi"]
    assert bad.status == "fail"
    assert "xi_3_dot = xi_4 holds exactly with disturbances (no); " in bad.detail
    assert [i for i, _ in bad.data["disturbed"]["differing_entries"]][0] == 3


def test_derive_defaults_bounds_and_messages(claims):
    ext = claims["claim.sec2.relative_degree_extended"].data
    assert ext["model"] == "extended" and ext["outputs"] == ["x", "y", "z", "psi"]
    assert claims["claim.sec2.relative_degree_nominal"].data["model"] == "nominal (3)"
    d = derive()  # the paper's parameters and 1000 points by default
    assert d.params == HelicopterParams() and d.relative_degree["extended"].n_points == 1000
    assert derive(P, n_points=1, symbolic=False).relative_degree["nominal"].n_points == 1  # one point is enough
    with pytest.raises(ValueError, match=r"^n_points must be >= 1, got 0$"):
        derive(P, n_points=0)
    with pytest.raises(TypeError, match=r"^params must be HelicopterParams, got str$"):
        derive("params")  # type: ignore[arg-type]


def test_derive_memo_keeps_the_recently_used_and_a_failure_evicts_nothing(monkeypatch):
    from heli_sym.verify import claims

    made = []

    def fake(params, n, symbolic, stage=None):
        if n == 99:
            raise RuntimeError("no")
        made.append(n)
        return ("der", n)

    monkeypatch.setattr(claims, "_derive_uncached", fake)
    monkeypatch.setattr(claims, "_DERIVED", {})
    for n in (1, 2, 3, 4):
        claims.derive(n_points=n)
    claims.derive(n_points=1)  # used again: now the most recent
    with pytest.raises(RuntimeError):
        claims.derive(n_points=99)
    assert len(claims._DERIVED) == 4  # the failure dropped nothing
    claims.derive(n_points=5)  # evicts the least recently used: 2, not 1
    assert sorted(k[1] for k in claims._DERIVED) == [1, 3, 4, 5] and made == [1, 2, 3, 4, 5]


def test_the_derivation_file_names_known_before_deriving_are_the_files_written():
    """cmd_derive refuses a --json among these names before it derives (derivations.file_names)."""
    from heli_sym.report import derivations as docs
    from heli_sym.verify.claims import derive

    assert sorted(docs.file_names()) == sorted(docs.render(derive()))
