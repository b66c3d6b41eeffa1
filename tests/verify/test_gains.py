"""The controller gain conditions (heli_sym.verify.gains): exact titles, details and data.

A check's title and one-line detail are what a user reads (``heli-sym verify``, the report), so
they are pinned here word for word for a passing and a failing gain set of each controller, as
are the boundaries of every condition (the value exactly on the boundary decides the direction
of ``<`` against ``<=``).  Fast (no CasADi, no sympy): the mutation run of ``gains.py`` uses it.
"""

from __future__ import annotations

import numpy as np
import pytest

from heli_sym.params import CSMCGains, ENDOGains, SMCGains, SurfaceGains
from heli_sym.verify.gains import csmc_checks, endo_checks, eq38_check, eq47_check, gain_checks, smc_checks


def _rows(checks):
    return [(c.id, c.title, c.status, c.detail, c.data) for c in checks]


def test_csmc_checks_text_when_every_condition_holds():
    assert _rows(csmc_checks(CSMCGains(), SurfaceGains())) == [
        ("csmc.K_P.positive_definite", "CSMC K_P positive definite (eq. 32)", "pass",
         "K_P = diag(5, 15, 20): smallest eigenvalue 5 > 0",
         {"diag": [5.0, 15.0, 20.0], "eigenvalues": [5.0, 15.0, 20.0]}),
        ("csmc.alpha1", "CSMC 0 < alpha_1 < 1 (eq. 32)", "pass", "alpha_1 = 0.8 in (0, 1)", {"value": 0.8}),
        ("csmc.alpha2", "CSMC 0 < alpha_2 < 1 (eq. 35)", "pass", "alpha_2 = 0.8 in (0, 1)", {"value": 0.8}),
        ("csmc.K_psi", "CSMC K_psi > 0 (eq. 35)", "pass", "K_psi = 2 > 0", {"value": 2.0}),
        ("csmc.lambda4", "yaw surface lambda_4 > 0 (eq. 33)", "pass", "lambda_4 = 1 > 0", {"value": 1.0}),
    ]


def test_csmc_checks_text_on_and_beyond_each_boundary():
    bad = CSMCGains(K_P=(-1.0, 0.5, 3.0), alpha1=0.0, alpha2=1.0, K_psi=0.0)
    assert [(c.status, c.detail) for c in csmc_checks(bad, SurfaceGains(lambda4=-1.0))] == [
        ("fail", "K_P = diag(-1, 0.5, 3): smallest eigenvalue -1 <= 0 (not positive definite)"),
        ("fail", "alpha_1 = 0 <= 0"),
        ("fail", "alpha_2 = 1 >= 1"),
        ("fail", "K_psi = 0 <= 0"),
        ("fail", "lambda_4 = -1 <= 0"),
    ]
    # below 1 but positive passes (the threshold is 0, not 1); a negative exponent reads "<= 0"
    small = CSMCGains(K_P=(0.5, 2.0, 3.0), alpha1=-0.5, alpha2=1.5, K_psi=0.25)
    rows = [(c.status, c.detail) for c in csmc_checks(small, SurfaceGains(lambda4=0.5))]
    assert rows == [
        ("pass", "K_P = diag(0.5, 2, 3): smallest eigenvalue 0.5 > 0"),
        ("fail", "alpha_1 = -0.5 <= 0"),
        ("fail", "alpha_2 = 1.5 >= 1"),
        ("pass", "K_psi = 0.25 > 0"),
        ("pass", "lambda_4 = 0.5 > 0"),
    ]
    # exactly 0 on the diagonal is not positive definite
    zero = csmc_checks(CSMCGains(K_P=(0.0, 2.0, 3.0)), SurfaceGains())[0]
    assert (zero.status, zero.data["eigenvalues"]) == ("fail", [0.0, 2.0, 3.0])


def test_smc_checks_text_and_reaching_boundary():
    assert _rows(smc_checks(SMCGains())) == [
        ("smc.K_P.positive_definite", "SMC K_P positive definite", "pass",
         "K_P = diag(60, 100, 300): smallest eigenvalue 60 > 0",
         {"diag": [60.0, 100.0, 300.0], "eigenvalues": [60.0, 100.0, 300.0]}),
        ("smc.K_psi", "SMC K_psi > 0", "pass", "K_psi = 10 > 0", {"value": 10.0}),
    ]
    # a bound of exactly 0 is allowed; k equal to its bound violates k > bound
    eq = smc_checks(SMCGains(), disturbance_bound=(0.0, 100.0, 0.0, 10.0))[-1]
    assert (eq.id, eq.title, eq.status) == ("smc.reaching", "SMC reaching condition k_i > sup|Delta_i|", "fail")
    assert eq.detail == "violated: k_p2 (y) = 100 <= 100; K_psi = 10 <= 10"
    assert eq.data == {"gains": [60.0, 100.0, 300.0, 10.0], "bound": [0.0, 100.0, 0.0, 10.0],
                       "margin": [60.0, 0.0, 300.0, 0.0]}
    many = smc_checks(SMCGains(), disturbance_bound=(61.0, 0.0, 301.0, 0.0))[-1]
    assert many.detail == "violated: k_p1 (x) = 60 <= 61; k_p3 (z) = 300 <= 301"
    ok = smc_checks(SMCGains(), disturbance_bound=(0.5, 0.5, 0.5, 0.5))[-1]
    assert (ok.status, ok.detail) == ("pass", "all k_i > bound: margins (59.5, 99.5, 299.5, 9.5)")


@pytest.mark.parametrize("bound", [(1.0, 2.0, 3.0), (1.0, 2.0, 3.0, -0.1), (1.0, float("nan"), 3.0, 4.0),
                                   (1.0, float("inf"), 3.0, 4.0)])
def test_smc_reaching_rejects_a_malformed_bound(bound):
    with pytest.raises(ValueError) as err:
        smc_checks(SMCGains(), disturbance_bound=bound)
    assert str(err.value) == f"disturbance_bound needs 4 finite values >= 0 (x, y, z, yaw), got {bound!r}"


def test_endo_checks_text():
    assert _rows(endo_checks(ENDOGains())) == [
        ("endo.K_P.positive_definite", "ENDO-SMC K_P positive definite", "pass",
         "K_P = diag(5, 25, 40): smallest eigenvalue 5 > 0",
         {"diag": [5.0, 25.0, 40.0], "eigenvalues": [5.0, 25.0, 40.0]}),
        ("endo.K_psi", "ENDO-SMC K_psi > 0", "pass", "K_psi = 2 > 0", {"value": 2.0}),
        ("endo.observer_poles", "ENDO observer poles < 0 (Hurwitz)", "pass", "poles (-10, -20, -20) all < 0",
         {"pole_d1": -10.0, "pole_d2": -20.0, "pole_d3": -20.0}),
    ]
    poles = endo_checks(ENDOGains(pole_d1=0.0, pole_d3=2.0))[-1]
    assert (poles.status, poles.detail) == ("fail", "not Hurwitz: pole_d1 = 0 >= 0; pole_d3 = 2 >= 0")
    assert poles.data == {"pole_d1": 0.0, "pole_d2": -20.0, "pole_d3": 2.0}



def test_eq38_text_and_data_away_from_the_unit_sphere():
    # at |sigma| = 2 every power of |sigma| shows: quad = 5*4/2^0.5, bounds lambda * 2^1.5
    c = eq38_check((5.0, 15.0, 20.0), 0.5, radius=2.0)
    assert (c.id, c.status) == ("proof.eq38.lambda", "fail")
    assert c.title == "eq. (38): sigma'K_P sigma/|sigma|^(1-a) >= lambda_max(K_P)|sigma|^(1+a)"
    assert c.detail == ("violated at sigma = (2, 0, 0): sigma'K_P sigma/|sigma|^(1-a) = 14.14 < "
                        "lambda_max |sigma|^(1+a) = 56.57; valid bound uses lambda_min = 5")
    assert set(c.data) == {"sigma", "quadratic", "bound_lambda_max", "bound_lambda_min", "lambda_min",
                           "lambda_max", "alpha1", "valid_bound_holds"}
    assert np.allclose(np.abs(c.data["sigma"]), [2.0, 0.0, 0.0])
    assert c.data["quadratic"] == pytest.approx(20.0 / 2.0**0.5, rel=1e-14)
    assert c.data["bound_lambda_max"] == pytest.approx(20.0 * 2.0**1.5, rel=1e-14)
    assert c.data["bound_lambda_min"] == pytest.approx(5.0 * 2.0**1.5, rel=1e-14)
    assert (c.data["lambda_min"], c.data["lambda_max"], c.data["alpha1"]) == (5.0, 20.0, 0.5)
    assert c.data["valid_bound_holds"] is True
    ok = eq38_check((7.0, 7.0, 7.0), 0.5, radius=2.0)
    assert (ok.id, ok.status) == ("proof.eq38.lambda", "pass")
    assert ok.title == c.title
    assert ok.detail == ("holds: K_P = diag(7, 7, 7) has lambda_min = lambda_max = 7, "
                         "so the printed lambda_max bound is valid")


def test_eq38_tolerance_is_relative_to_the_bound():
    # eigenvalues 7 and 7(1 + 1e-10): the gap 7e-10 is within 1e-9 * 7 (a multiple of the identity up to
    # round-off) but would not be within an absolute 1e-9 / 7
    assert eq38_check((7.0, 7.0 * (1 + 1e-10), 7.0), 0.8).status == "pass"
    assert eq38_check((7.0, 7.0 * (1 + 1e-8), 7.0), 0.8).status == "fail"


def test_eq47_text_and_the_top_eigenvector_of_the_symmetric_part():
    c = eq47_check(SurfaceGains())
    assert (c.id, c.status) == ("proof.eq47.lambda", "fail")
    assert c.title == "eq. (47): e'Ae <= lambda_max(A) e'e for A of eq. (45)"
    A = np.array(c.data["A"])
    w = np.linalg.eigvalsh(0.5 * (A + A.T))
    assert c.data["lambda_max_sym"] == pytest.approx(w.max(), rel=1e-12)
    assert c.data["eTAe"] == pytest.approx(w.max(), rel=1e-9)
    assert np.linalg.norm(c.data["e"]) == pytest.approx(1.0)
    assert c.data["lambda_max_A"] == pytest.approx(np.linalg.eigvals(A).real.max(), rel=1e-12)
    assert c.detail == (f"violated: unit e = top eigenvector of (A+A')/2 gives e'Ae = {w.max():.4g} > "
                        f"max Re lambda(A) = {c.data['lambda_max_A']:.4g}; valid bound lambda_max((A+A')/2) = "
                        f"{w.max():.4g}")
    normal = eq47_check(SurfaceGains(Lambda1=(1.0,) * 3, Lambda2=(0.0,) * 3, Lambda3=(0.0,) * 3))
    assert (normal.id, normal.status, normal.title) == ("proof.eq47.lambda", "pass", c.title)
    assert normal.detail == "holds: lambda_max((A+A')/2) = 0.5 <= max Re lambda(A) = 0.5"


def test_gain_checks_type_error_names_the_type():
    with pytest.raises(TypeError, match=r"^expected GainSet, got CSMCGains$"):
        gain_checks(CSMCGains())


def test_eq47_takes_the_largest_eigenvalue_when_the_axes_differ():
    # axes with triple roots -3, -2, -1: the symmetric part's top eigenvalue is simple, so taking the
    # second largest (or its eigenvector) changes the numbers
    surf = SurfaceGains(Lambda1=(27.0, 8.0, 1.0), Lambda2=(27.0, 12.0, 3.0), Lambda3=(9.0, 6.0, 3.0))
    c = eq47_check(surf)
    A = np.array(c.data["A"])
    w = np.linalg.eigvalsh(0.5 * (A + A.T))
    assert w[-1] - w[-2] > 1.0
    assert c.data["lambda_max_sym"] == pytest.approx(w[-1], rel=1e-12)
    e = np.array(c.data["e"])
    assert c.data["eTAe"] == pytest.approx(e @ A @ e) == pytest.approx(w[-1], rel=1e-9)
    assert c.data["lambda_max_A"] == pytest.approx(-1.0, abs=1e-4)
