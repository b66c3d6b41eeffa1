"""Tests of heli_sym.verify.surface, heli_sym.verify.gains and the aggregation."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import sympy as sp

from heli_sym.checks import Check
from heli_sym.verify import conditions, surface as SF
from heli_sym.verify.conditions import condition_checks, preflight_failures
from heli_sym.verify.ftdo import ftdo_static_checks
from heli_sym.verify.gains import (
    csmc_checks,
    endo_checks,
    eq38_check,
    eq47_check,
    gain_checks,
    smc_checks,
)
from heli_sym.params import CSMCGains, ENDOGains, GainSet, SMCGains, SurfaceGains, load_gains

s = SF.S


def _by_id(checks):
    return {c.id: c for c in checks}


# --------------------------------------------------------------------------- Routh


def _routh_hurwitz(coeffs):
    poly = sum(sp.Rational(float(c)) * s ** (len(coeffs) - 1 - k) for k, c in enumerate(coeffs))
    return all(bool(c) for c in SF.routh_conditions(poly, s))


def test_routh_matches_eigenvalues_on_random_polynomials():
    rng = np.random.default_rng(12345)
    seen = {True: 0, False: 0}
    for _ in range(400):
        n = int(rng.integers(2, 6))
        if rng.random() < 0.5:  # from random roots (conjugate pairs), some in the right half plane
            roots = []
            while len(roots) < n:
                re = rng.normal(-1.0, 1.5)
                if n - len(roots) >= 2 and rng.random() < 0.5:
                    im = rng.uniform(0.1, 4.0)
                    roots += [complex(re, im), complex(re, -im)]
                else:
                    roots.append(complex(re, 0))
            coeffs = np.real(np.poly(roots)) * rng.uniform(0.2, 5.0)
        else:
            coeffs = np.concatenate([[rng.uniform(0.1, 3.0)], rng.uniform(-1.0, 10.0, n)])
        true_roots = np.roots(coeffs)
        max_re = float(np.max(true_roots.real))
        if abs(max_re) < 1e-6:
            continue
        expected = max_re < 0
        assert _routh_hurwitz(coeffs) == expected, (coeffs, true_roots)
        seen[expected] += 1
    assert seen[True] > 50 and seen[False] > 50


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_symbolic_routh_conditions_evaluate_like_numeric(n):
    a = sp.symbols(f"a0:{n + 1}")
    conds = SF.routh_conditions(sum(a[i] * s**i for i in range(n + 1)), s)
    assert len(conds) == n + 1
    rng = np.random.default_rng(n)
    for _ in range(40):
        vals = rng.uniform(0.05, 6.0, n + 1)
        max_re = float(np.max(np.roots(vals[::-1]).real))
        if abs(max_re) < 1e-6:
            continue
        exact = {ai: sp.Rational(float(v)) for ai, v in zip(a, vals)}
        assert all(SF._holds(c, exact) for c in conds) == (max_re < 0)


def test_routh_third_order_condition_and_special_cases():
    l1, l2, l3 = sp.symbols("l1 l2 l3")
    conds = SF.routh_conditions(s**3 + l3 * s**2 + l2 * s + l1, s)
    assert conds[0] == sp.true and str(conds[1]) == "l3 > 0" and str(conds[3]) == "l1 > 0"
    assert sp.simplify(conds[2].lhs - (l2 * l3 - l1) / l3) == 0
    assert SF._cleared(conds) == ["l3 > 0", "-l1 + l2*l3 > 0", "l1 > 0"]
    # negative numeric leading coefficient: same roots, flipped
    assert all(bool(c) for c in SF.routh_conditions(-(s**2) - 3 * s - 2, s))
    # zero in the first column / missing terms: not Hurwitz
    assert not all(bool(c) for c in SF.routh_conditions(s**4 + 1, s))
    assert not all(bool(c) for c in SF.routh_conditions(s**2, s))
    with pytest.raises(ValueError):
        SF.routh_conditions(sp.Integer(3), s)


def test_routh_array_is_padded_to_the_first_rows_width_and_flips_a_negative_lead():
    # (mutation run: the padding width and the flip were not pinned by the verdict tests)
    R = sp.Rational
    assert SF.routh_array(s**3 + 2 * s**2 + 3 * s + 1) == [[1, 3], [2, 1], [R(5, 2), 0], [1, 0]]
    assert SF.routh_array(s**4 + 2 * s**3 + 3 * s**2 + 4 * s + 5) == [[1, 3, 5], [2, 4, 0], [1, 5, 0], [-6, 0, 0],
                                                                       [5, 0, 0]]
    # -(s^2 - 3 s + 2): the leading coefficient decides the flip, not the next one
    assert SF.routh_array(-(s**2) + 3 * s - 2) == [[1, 2], [-3, 0], [2, 0]]
    with pytest.raises(ValueError, match=r"^polynomial in s must have degree >= 1, got 3$"):
        SF.routh_array(sp.Integer(3), s)


def test_symbolic_routh_conditions_are_shown_factored():
    a = sp.symbols("a0:5")
    conds = SF.routh_conditions(sum(a[i] * s**i for i in range(5)), s)
    assert [str(c) for c in conds] == ["a4 > 0", "a3 > 0", "-(a1*a4 - a2*a3)/a3 > 0",
                                       "(a0*a3**2 + a1**2*a4 - a1*a2*a3)/(a1*a4 - a2*a3) > 0", "a0 > 0"]
    # the denominator a1 a4 - a2 a3 is minus the earlier (positive) numerator: the sign flips when cleared
    assert SF._cleared(conds) == ["a4 > 0", "a3 > 0", "-a1*a4 + a2*a3 > 0", "-a0*a3**2 - a1**2*a4 + a1*a2*a3 > 0",
                                  "a0 > 0"]


def test_routh_condition_undefined_after_a_zero_entry_does_not_hold():
    # lambda_3 = 0: the Routh entry (l2 l3 - l1)/l3 is undefined there, which counts as violated
    c = SF.hurwitz_check(SF.position_error_system("x"), (1.0, 2.0, 0.0))
    assert c.status == "fail" and not c.detail.startswith("BUG")
    assert c.data["condition_holds"] == [True, False, False, True]
    assert "violates lambda_3x > 0; -lambda_1x + lambda_2x*lambda_3x > 0 (Routh column 1, 0)" in c.detail
    l3 = sp.Symbol("l3")
    with pytest.raises(ValueError, match=r"^condition l3 > 0 still depends on \['l3'\]$"):
        SF._holds(sp.Gt(l3, 0), {})


def test_routh_detail_text_of_roots_polynomials_and_constant_conditions():
    f = SF._fmt_root
    assert f(complex(-3, 0)) == "-3" and f(complex(1000, 1e-10)) == "1000"  # imaginary part relative to |z|
    assert f(complex(1e-10, 1000)) == "0+1000j" and f(complex(0.5, 0.5)) == "0.5+0.5j"
    assert f(complex(-0.6356, 3.389)) == "-0.6356+3.389j" and f(complex(0.5, -2)) == "0.5-2j"
    p = SF._fmt_poly
    assert p([1, 1, 9, 27]) == "s^3 + s^2 + 9 s + 27" and p([-1, 0, -2.5, 1]) == "-s^3 - 2.5 s + 1"
    assert p([2, -1]) == "2 s - 1" and p([1, -1, 1]) == "s^2 - s + 1" and p([-3, 1, 0]) == "-3 s^2 + s"
    assert p([1]) == "1" and p([0, 0]) == "0"
    # s^4 + 1: the array stops at the zero s^3 entry; the constant conditions show as such
    assert SF._cleared(SF.routh_conditions(s**4 + 1, s)) == ["False"]


# --------------------------------------------------------------------------- error systems


def test_position_error_system_is_derived_companion_matrix():
    for axis in SF.AXES:
        es = SF.position_error_system(axis)
        l1, l2, l3 = es.gains
        assert str(l1) == f"lambda_1{axis}"
        assert [str(e) for e in es.state] == [f"e_1{axis}", f"e_2{axis}", f"e_3{axis}"]
        assert all(v.is_real for v in es.state + es.gains)  # real symbols: sympy may simplify as such
        assert es.A == sp.Matrix([[0, 1, 0], [0, 0, 1], [-l1, -l2, -l3]])
        assert sp.expand(es.polynomial - (s**3 + l3 * s**2 + l2 * s + l1)) == 0
    yaw = SF.yaw_error_system()
    assert sp.expand(yaw.polynomial - (s + yaw.gains[0])) == 0
    (l4,), (e1,) = yaw.gains, yaw.state
    assert (str(l4), str(e1)) == ("lambda_4", "e_psi1") and l4.is_real and e1.is_real
    assert yaw.rhs == sp.Matrix([-l4 * e1])  # on sigma = e2 + lambda_4 e1 = 0, not on sigma = 1
    assert sp.expand(yaw.sigma - (sp.Symbol("e_psi2", real=True) + l4 * e1)) == 0
    with pytest.raises(ValueError, match=r"^axis must be one of \('x', 'y', 'z'\), got 'w'$"):
        SF.position_error_system("w")
    assert SF.AXES == ("x", "y", "z")
    with pytest.raises(dataclasses.FrozenInstanceError):  # shared through the lru_cache: must not be edited
        yaw.name = "pitch"


def test_companion_matrix_of_eq45_has_union_of_axis_spectra():
    surf = SurfaceGains(Lambda1=(1.0, 8.0, 27.0), Lambda2=(3.0, 12.0, 27.0), Lambda3=(3.0, 6.0, 9.0))
    A = SF.companion_matrix(surf)
    assert A.shape == (9, 9)
    assert np.allclose(A[0:3, 3:6], np.eye(3)) and np.allclose(A[3:6, 6:9], np.eye(3))
    assert np.allclose(A[6:9, 0:3], -np.diag(surf.Lambda1))
    eig = np.sort(np.linalg.eigvals(A).real)
    assert np.allclose(eig, np.repeat([-3.0, -2.0, -1.0], 3), atol=1e-3)


# --------------------------------------------------------------------------- surface checks


def test_printed_surface_fails_routh_by_computation():
    checks = _by_id(SF.surface_checks(load_gains("paper-printed")))
    for axis in SF.AXES:
        c = checks[f"hurwitz.position.{axis}"]
        assert c.status == "fail", c.detail
        assert c.data["polynomial_numeric"] == "s^3 + s^2 + 9 s + 27"
        assert c.data["polynomial"] == f"lambda_1{axis} + lambda_2{axis}*s + lambda_3{axis}*s**2 + s**3"
        assert c.data["first_column"] == [1.0, 1.0, -18.0, 27.0]
        assert c.data["condition_holds"] == [True, True, False, True]
        assert c.data["routh_hurwitz"] is False and c.data["eig_hurwitz"] is False
        assert max(r[0] for r in c.data["roots"]) > 0
        assert f"-lambda_1{axis} + lambda_2{axis}*lambda_3{axis} > 0" in c.detail
        assert not c.detail.startswith("BUG")
    assert checks["hurwitz.yaw"].status == "pass"
    assert checks["surface.Lambda.positive_definite"].status == "pass"
    json.dumps([c.to_dict() for c in checks.values()])


def test_default_surface_passes_with_triple_root():
    checks = _by_id(SF.surface_checks(load_gains("default")))
    for axis in SF.AXES:
        c = checks[f"hurwitz.position.{axis}"]
        assert c.status == "pass", c.detail
        assert np.allclose(c.data["roots"], [[-3.0, 0.0]] * 3)
        assert set(c.data) >= {"polynomial", "conditions", "values", "roots"}
    assert all(c.status == "pass" for c in checks.values())


def test_marginal_polynomial_is_not_hurwitz_and_agrees():
    # s^3 + s^2 + 27 s + 27 = (s + 1)(s^2 + 27): roots on the imaginary axis
    surf = SurfaceGains(Lambda2=(27.0, 27.0, 27.0), Lambda3=(1.0, 1.0, 1.0))
    c = _by_id(SF.surface_checks(surf))["hurwitz.position.x"]
    assert c.status == "fail" and not c.detail.startswith("BUG")
    assert c.data["first_column"][-1] == 0.0


def test_marginal_roots_just_left_of_the_axis_in_floating_point_are_still_marginal():
    # (s + 2)(s^2 + 9): numpy puts the roots +-3j at Re ~ -9e-16, on the stable side; the relative
    # marginal tolerance must call it not Hurwitz (else Routh and the eigenvalues would disagree)
    x = SF.position_error_system("x")
    c = SF.hurwitz_check(x, (18.0, 9.0, 2.0))
    A = np.array(c.data["eigenvalues"])
    assert A[:, 0].max() < 0
    assert (c.status, c.data["eig_hurwitz"], c.data["routh_hurwitz"]) == ("fail", False, False)
    assert not c.detail.startswith("BUG")


def test_single_axis_and_yaw_can_fail():
    surf = SurfaceGains(Lambda3=(9.0, -1.0, 9.0), Lambda2=(27.0,) * 3, lambda4=-0.5)
    checks = _by_id(SF.surface_checks(surf))
    assert checks["hurwitz.position.x"].status == "pass"
    assert checks["hurwitz.position.y"].status == "fail"
    assert "lambda_3y > 0" in checks["hurwitz.position.y"].detail
    assert checks["hurwitz.yaw"].status == "fail"
    assert checks["surface.Lambda.positive_definite"].status == "fail"
    assert _by_id(SF.surface_checks(SurfaceGains(lambda4=0.0)))["hurwitz.yaw"].status == "fail"


def test_routh_eigenvalue_disagreement_is_a_fail():
    good = SF.position_error_system("x")
    l1, l2, l3 = good.gains
    wrong = dataclasses.replace(good, polynomial=sp.expand(s**3 + l3 * s**2 + l2 * s + 100 * l1))
    c = SF.hurwitz_check(wrong, (27.0, 27.0, 9.0))
    assert c.status == "fail" and c.detail.startswith("BUG")
    assert c.data["routh_hurwitz"] is False and c.data["eig_hurwitz"] is True


def test_hurwitz_check_text_titles_and_data_word_for_word():
    x = SF.position_error_system("x")
    ok = SF.hurwitz_check(x, (1.0, 2.0, 2.0))
    assert (ok.id, ok.title, ok.status) == ("hurwitz.position.x", "position.x sliding dynamics are Hurwitz", "pass")
    assert ok.detail == "s^3 + 2 s^2 + 2 s + 1: Routh column 1, 2, 1.5, 1 all > 0; roots -1, -0.5+0.866j, -0.5-0.866j"
    bad = SF.hurwitz_check(x, (1.0, 0.5, 0.25), check_id="my.id", title="T")
    assert (bad.id, bad.title, bad.status) == ("my.id", "T", "fail")
    assert bad.detail == ("s^3 + 0.25 s^2 + 0.5 s + 1 not Hurwitz: violates -lambda_1x + lambda_2x*lambda_3x > 0 "
                          "(Routh column 1, 0.25, -3.5, 1); roots -0.9094, 0.3297+0.9955j, 0.3297-0.9955j")
    # eigenvalues sorted by real part, then the positive imaginary part first (like the roots)
    eig = np.array(bad.data["eigenvalues"])
    assert eig[:, 1].tolist() == pytest.approx([0.0, 0.99546, -0.99546], abs=1e-5)
    assert bad.data["conditions_cleared"] == ["lambda_3x > 0", "-lambda_1x + lambda_2x*lambda_3x > 0",
                                              "lambda_1x > 0"]
    yaw = SF.hurwitz_check(SF.yaw_error_system(), (-2.0,))
    assert (yaw.title, yaw.detail) == ("yaw sliding dynamics are Hurwitz",
                                       "s - 2 not Hurwitz: violates lambda_4 > 0 (Routh column 1, -2); roots 2")
    with pytest.raises(ValueError, match=r"^position.x: expected 3 values, got 1$"):
        SF.hurwitz_check(x, (1.0,))


def test_hurwitz_check_disagreement_text_both_ways():
    good = SF.position_error_system("x")
    l1, l2, l3 = good.gains
    hi = dataclasses.replace(good, polynomial=sp.expand(s**3 + l3 * s**2 + l2 * s + 100 * l1))
    assert SF.hurwitz_check(hi, (27.0, 27.0, 9.0)).detail == (
        "BUG: Routh says not Hurwitz but the eigenvalues of A say Hurwitz (max Re = -3) for s^3 + 9 s^2 + 27 s + 2700")
    lo = dataclasses.replace(good, polynomial=sp.expand(s**3 + l3 * s**2 + l2 * s + l1 / 100))
    c = SF.hurwitz_check(lo, (1.0, 0.5, 0.25))
    assert (c.status, c.data["routh_hurwitz"], c.data["eig_hurwitz"]) == ("fail", True, False)
    assert c.detail == ("BUG: Routh says Hurwitz but the eigenvalues of A say not Hurwitz (max Re = 0.33) "
                        "for s^3 + 0.25 s^2 + 0.5 s + 0.01")


def test_lambda_positive_check_text_and_data():
    c = SF.lambda_positive_check(SurfaceGains(Lambda1=(1.0, -2.0, 3.0), Lambda2=(0.0, 1.0, 1.0),
                                              Lambda3=(1.0, 1.0, 1.0)))
    assert (c.id, c.title, c.status) == ("surface.Lambda.positive_definite",
                                         "Lambda_1..3 positive definite diagonal", "fail")
    assert c.detail == "Lambda1 has eigenvalue(s) -2 <= 0; Lambda2 has eigenvalue(s) 0 <= 0"
    two = SF.lambda_positive_check(SurfaceGains(Lambda3=(-1.0, 2.0, -3.0)))
    assert two.detail == "Lambda3 has eigenvalue(s) -3, -1 <= 0"
    assert c.data == {"eigenvalues": {"Lambda1": [-2.0, 1.0, 3.0], "Lambda2": [0.0, 1.0, 1.0],
                                      "Lambda3": [1.0, 1.0, 1.0]}}
    ok = SF.lambda_positive_check(SurfaceGains(Lambda1=(1.0, 0.5, 3.0), Lambda2=(9.0,) * 3, Lambda3=(2.0,) * 3))
    assert (ok.status, ok.title, ok.detail) == ("pass", c.title, "all diagonal entries > 0 (smallest 0.5)")


def test_cleared_conditions_with_repeated_negated_and_unknown_denominator_factors():
    # entries whose denominators repeat an earlier numerator (cleared whatever the power), hold its
    # negative (the sign flips with an odd power only), a negative constant, or an unknown factor (kept)
    x, y, z, w, q = sp.symbols("x y z w q")
    conds = [sp.true, sp.Gt(x, 0), sp.Gt(x - y, 0), sp.Gt(w / (2 * (y - x) ** 3), 0),
             sp.Gt(q / (-3 * x**2 * z), 0), sp.Gt(q * w / (x * (x - y) ** 2 * z**2), 0)]
    assert SF._cleared(conds) == ["x > 0", "x - y > 0", "-w > 0", "-q*z > 0", "q*w*z**2 > 0"]
    assert SF._cleared([sp.false, sp.Gt(y / (y - x) ** 2, 0)]) == ["False", "x**2*y - 2*x*y**2 + y**3 > 0"]
    # a known numerator whose negative is the denominator's factor (odd power: the sign flips), beside an
    # unknown factor that stays; two unknown factors both stay
    assert SF._cleared([sp.Gt(y - x, 0), sp.Gt(q / (2 * (y - x) ** 3 * z), 0)]) == ["-x + y > 0", "q*z > 0"]
    assert SF._cleared([sp.Gt(y - x, 0), sp.Gt(z - w, 0), sp.Gt(q / ((y - x) * (w - z) * (z + 1)), 0)]) == [
        "-x + y > 0", "-w + z > 0", "-q*z - q > 0"]
    assert SF._cleared([sp.Gt(q / (z * (y + z)), 0)]) == ["q*y*z + q*z**2 > 0"]


def test_surface_checks_type_error_and_ids():
    with pytest.raises(TypeError, match=r"^expected SurfaceGains or GainSet, got dict$"):
        SF.surface_checks({"Lambda1": 1})
    assert [c.id for c in SF.surface_checks(SurfaceGains())] == [
        "surface.Lambda.positive_definite", "hurwitz.position.x", "hurwitz.position.y", "hurwitz.position.z",
        "hurwitz.yaw"]


# --------------------------------------------------------------------------- gain conditions


def test_csmc_conditions_pass_and_each_can_fail():
    surf = SurfaceGains()
    assert all(c.status == "pass" for c in csmc_checks(CSMCGains(), surf))
    cases = {
        "csmc.K_P.positive_definite": [CSMCGains(K_P=(5.0, 0.0, 20.0)), CSMCGains(K_P=(-1.0, 15.0, 20.0))],
        "csmc.alpha1": [CSMCGains(alpha1=1.0), CSMCGains(alpha1=0.0), CSMCGains(alpha1=1.5)],
        "csmc.alpha2": [CSMCGains(alpha2=1.0), CSMCGains(alpha2=-0.2)],
        "csmc.K_psi": [CSMCGains(K_psi=0.0), CSMCGains(K_psi=-2.0)],
    }
    for cid, bad_sets in cases.items():
        for g in bad_sets:
            checks = _by_id(csmc_checks(g, surf))
            assert checks[cid].status == "fail", (cid, g)
            assert all(c.status == "pass" for k, c in checks.items() if k != cid)
    assert _by_id(csmc_checks(CSMCGains(), SurfaceGains(lambda4=0.0)))["csmc.lambda4"].status == "fail"


def test_smc_conditions_and_reaching():
    checks = _by_id(smc_checks(SMCGains()))
    assert checks["smc.K_P.positive_definite"].status == "pass"
    assert checks["smc.K_psi"].status == "pass"
    assert "smc.reaching" not in checks  # no bound given: no verdict (compare computes it from a flight)
    assert _by_id(smc_checks(SMCGains(K_P=(60.0, 0.0, 300.0))))["smc.K_P.positive_definite"].status == "fail"
    assert _by_id(smc_checks(SMCGains(K_psi=-1.0)))["smc.K_psi"].status == "fail"
    ok = _by_id(smc_checks(SMCGains(), disturbance_bound=(10.0, 10.0, 10.0, 5.0)))["smc.reaching"]
    assert ok.status == "pass" and ok.data["margin"] == [50.0, 90.0, 290.0, 5.0]
    bad = _by_id(smc_checks(SMCGains(), disturbance_bound=(10.0, 150.0, 10.0, 5.0)))["smc.reaching"]
    assert bad.status == "fail" and "k_p2 (y) = 100 <= 150" in bad.detail
    with pytest.raises(ValueError):
        smc_checks(SMCGains(), disturbance_bound=(1.0, 2.0))


def test_endo_conditions():
    assert all(c.status == "pass" for c in endo_checks(ENDOGains()))
    assert _by_id(endo_checks(ENDOGains(K_P=(0.0, 25.0, 40.0))))["endo.K_P.positive_definite"].status == "fail"
    assert _by_id(endo_checks(ENDOGains(K_psi=0.0)))["endo.K_psi"].status == "fail"
    for kw in ({"pole_d1": 0.0}, {"pole_d2": 3.0}, {"pole_d3": 1e-9}):
        c = _by_id(endo_checks(ENDOGains(**kw)))["endo.observer_poles"]
        assert c.status == "fail" and next(iter(kw)) in c.detail


# --------------------------------------------------------------------------- proof checks


def test_eq38_lambda_max_fails_for_printed_kp_and_passes_for_scalar():
    c = eq38_check((5.0, 15.0, 20.0), 0.8)
    assert c.status == "fail"
    assert c.data["quadratic"] == pytest.approx(5.0) and c.data["bound_lambda_max"] == pytest.approx(20.0)
    assert c.data["valid_bound_holds"] is True
    sigma = np.array(c.data["sigma"])
    assert np.allclose(np.abs(sigma), [1.0, 0.0, 0.0])
    # larger radius: still violated, homogeneous of degree 1 + alpha
    c3 = eq38_check((20.0, 15.0, 5.0), 0.5, radius=3.0)
    assert c3.status == "fail" and np.allclose(np.abs(c3.data["sigma"]), [0.0, 0.0, 3.0])
    assert c3.data["quadratic"] == pytest.approx(5.0 * 3.0**1.5)
    assert eq38_check((7.0, 7.0, 7.0), 0.8).status == "pass"
    # the valid lambda_min bound holds at random sigma
    rng = np.random.default_rng(0)
    K = np.diag([5.0, 15.0, 20.0])
    for _ in range(100):
        sg = rng.normal(size=3) * rng.uniform(0.01, 10.0)
        n = np.linalg.norm(sg)
        assert sg @ K @ sg / n ** (1 - 0.8) >= 5.0 * n ** 1.8 * (1 - 1e-12)


def test_eq47_printed_bound_fails_and_normal_A_passes():
    for name in ("paper-printed", "default"):
        c = eq47_check(load_gains(name).surface)
        assert c.status == "fail", name
        A = np.array(c.data["A"])
        e = np.array(c.data["e"])
        assert e @ A @ e == pytest.approx(c.data["lambda_max_sym"])
        assert c.data["eTAe"] > c.data["lambda_max_A"]
    c = eq47_check(load_gains("default").surface)
    assert c.data["lambda_max_A"] == pytest.approx(-3.0, abs=1e-3)
    # Lambda1 = 1, Lambda2 = Lambda3 = 0: A is a permutation-like orthogonal matrix (normal)
    normal = SurfaceGains(Lambda1=(1.0,) * 3, Lambda2=(0.0,) * 3, Lambda3=(0.0,) * 3)
    cn = eq47_check(normal)
    assert cn.status == "pass" and cn.data["lambda_max_sym"] == pytest.approx(0.5)


def test_gain_checks_ids_and_one_line_details():
    checks = gain_checks(load_gains("default"))
    ids = [c.id for c in checks]
    assert len(ids) == len(set(ids))
    assert {"csmc.K_P.positive_definite", "csmc.alpha1", "csmc.alpha2", "csmc.K_psi", "csmc.lambda4",
            "smc.K_P.positive_definite", "smc.K_psi", "endo.K_P.positive_definite",
            "endo.K_psi", "endo.observer_poles", "proof.eq38.lambda", "proof.eq47.lambda"} == set(ids)
    assert all("\n" not in c.detail and c.detail for c in checks)
    json.dumps([c.to_dict() for c in checks])
    with pytest.raises(TypeError):
        gain_checks(CSMCGains())


# --------------------------------------------------------------------------- aggregation


def test_condition_checks_uses_ftdo_checks(monkeypatch):
    seen = []

    def ftdo_checks(gains_dict):
        seen.append(gains_dict)
        return [Check("ftdo.stub", "stub", "pass", "stub")]

    monkeypatch.setattr(conditions, "ftdo_checks", ftdo_checks)
    gs = load_gains("default")
    checks = condition_checks(gs)
    assert seen == [gs.ftdo.to_dict()]
    ids = [c.id for c in checks]
    assert ids[0] == "surface.Lambda.positive_definite" and ids[-1] == "ftdo.stub"
    assert "hurwitz.position.z" in ids and "proof.eq38.lambda" in ids


def test_condition_checks_with_real_ftdo_module():
    gs = GainSet(name="x")
    checks = condition_checks(gs)
    assert any(c.id.startswith("ftdo.d1.") for c in checks)
    with pytest.raises(TypeError):
        condition_checks("default")


def test_preflight_checks_are_the_surface_and_that_controllers_conditions():
    gs = load_gains("default")
    surface = [c.id for c in SF.surface_checks(gs.surface)]
    ids = lambda checks: [c.id for c in checks]  # noqa: E731
    assert surface  # the surface conditions always come first
    assert ids(conditions.preflight_checks(gs, "CSMC")) == (surface + ids(csmc_checks(gs.csmc, gs.surface))
                                                            + ids(ftdo_static_checks(gs.ftdo)))
    assert ids(conditions.preflight_checks(gs, "smc")) == surface + ids(smc_checks(gs.smc))
    assert ids(conditions.preflight_checks(gs, "endo-smc")) == surface + ids(endo_checks(gs.endo))
    assert ids(conditions.preflight_checks(gs, "mpc")) == [] == ids(conditions.preflight_checks(gs, "MPC-OF"))  # no surface
    assert ids(conditions.preflight_checks(gs, None)) == surface  # no law named: the surface checks they share
    assert len(set(ids(conditions.preflight_checks(gs, "csmc")))) > len(surface)


def test_preflight_failures_name_the_check_and_for_an_observer_its_gains():
    assert preflight_failures(load_gains("default"), "csmc") == []
    gs = load_gains("default")
    gs = gs.replace(csmc=dataclasses.replace(gs.csmc, alpha1=1.5),
                    ftdo=dataclasses.replace(gs.ftdo, lambda2=(4.0, 0.5), lambda3=(0.0, 3.0)))
    assert preflight_failures(gs, "csmc") == [
        "csmc.alpha1 (alpha_1 = 1.5 >= 1)",
        "the d2 observer's conditions with ftdo.lambda2 = [4, 0.5], ftdo.L2 = 15: ftdo.d2.supertwisting "
        "(l1 = 0.5 <= 1: the sign term cannot dominate |d'| <= L)",
        # the family check repeats the positivity check's detail: one phrase for both
        "the d3 observer's conditions with ftdo.lambda3 = [0, 3], ftdo.L3 = 10: ftdo.d3.positive, ftdo.d3.family "
        "(not finite and > 0: lambda_0=0.0), ftdo.d3.supertwisting (l0^2 = 0 < 4(l1+1)/(l1-1) = 8 (needs "
        "l0 >= 2.828); sufficient condition not met)",
    ]
    # the observers are the CSMC's: another controller's flight is not warned of them
    assert preflight_failures(gs, "smc") == []


def test_condition_checks_rejects_what_is_not_a_gain_set():
    with pytest.raises(TypeError, match=r"^expected GainSet, got dict$"):
        condition_checks({"csmc": {}})


def test_a_root_as_good_as_on_the_axis_is_a_marginal_surface_not_a_bug():
    """Lambda_1 = 1e-300: Hurwitz in exact arithmetic, its root ~ -4e-302; the detail said 'BUG: Routh says ...'."""
    c = SF.hurwitz_check(SF.position_error_system("x"), [1e-300, 27.0, 9.0])
    assert c.status == "fail" and not c.detail.startswith("BUG") and "marginal" in c.detail, c.detail
    assert c.data["routh_hurwitz"] is True and c.data["eig_hurwitz"] is False
    assert SF.hurwitz_check(SF.position_error_system("x"), [27.0, 27.0, 9.0]).status == "pass"
