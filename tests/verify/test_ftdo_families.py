"""Direct, fast tests of :mod:`heli_sym.verify.ftdo_families` (pure numpy; the mutation-run file).

Exact outputs for known inputs: Levant's families as published / stored, the recursive <->
non-recursive conversions against hand-computed numbers, and the texts, statuses and data of
the positivity, family and super-twisting checks word for word, at and around their boundaries.
"""

from __future__ import annotations

import math

import pytest

from heli_sym.verify import ftdo_families as M
from heli_sym.errors import ParameterError

ST_SOURCE = "Levant 1998, Automatica 34(3):379-384: alpha > C, lambda^2 >= 4C(alpha+C)/(alpha-C)"
FAM_TITLE = "FTDO gains vs known Levant families"
ST_TITLE = "Super-twisting sufficient condition (Levant 1998)"


# --------------------------------------------------------------------------- families and tables


def test_family_constants_word_for_word():
    assert M.LEVANT_2003.name == "levant2003"
    assert M.LEVANT_2003.levant == (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)
    assert M.LEVANT_2003.source == (
        "A. Levant, Higher-order sliding modes, differentiation and output-feedback control, "
        "Int. J. Control 76(9-10):924-941, 2003 (recursive form, n <= 5)"
    )
    assert M.LEVANT_2003.confirmation == (
        "1.1, 1.5, 2, 3 stored as defaults of a public recursive-differentiator implementation; "
        "1.1..5 reproduced by converting the stored non-recursive table; lambda_5 = 8 not "
        "confirmed from a stored source"
    )
    assert M.LEVANT_2005.name == "levant2005"
    assert M.LEVANT_2005.levant == (1.1, 1.5, 3.0, 5.0, 8.0, 12.0)
    assert M.LEVANT_2005.source == (
        "A. Levant, Homogeneity approach to high-order sliding mode design, Automatica "
        "41(5):823-830, 2005 (attribution from the literature); numbers as stored in a public "
        "recursive-differentiator implementation, lambdas = [12, 8, 5, 3, 1.5, 1.1]"
    )
    assert M.LEVANT_2005.confirmation == (
        "numbers from a stored implementation; attribution to the 2005 paper not confirmed"
    )
    assert M.LEVANT_2018.name == "levant2018"
    assert M.LEVANT_2018.levant == (1.1, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0, 14.0, 17.0, 20.0, 26.0, 32.0)
    assert M.LEVANT_2018.source == (
        "Levant 2018 / Levant & Livne (non-recursive table, e.g. Robust exact filtering "
        "differentiators, Eur. J. Control 2020); recursive image of the stored table "
        "(Mojallizadeh/DifferentiationToolbox E_AO_STD.m and a stored filtering-differentiator "
        "implementation)"
    )
    assert M.LEVANT_2018.confirmation == (
        "top gains of the stored non-recursive rows; recursive_to_nonrecursive reproduces each "
        "stored row within 0.01"
    )
    assert M.levant_families() == (M.LEVANT_2003, M.LEVANT_2005, M.LEVANT_2018)


def test_printed_gains_tables_and_orders():
    assert M.PRINTED_GAINS == {
        "lambda1": (4.0, 3.0, 3.0, 4.0), "L1": 10.0,
        "lambda2": (4.0, 4.0), "L2": 15.0,
        "lambda3": (3.0, 3.0), "L3": 10.0,
    }
    assert M.OBSERVER_ORDERS == {"d1": 3, "d2": 1, "d3": 1}
    assert M.NONRECURSIVE_TABLE == {
        1: (1.5, 1.1),
        2: (2.0, 2.12, 1.1),
        3: (3.0, 4.16, 3.06, 1.1),
        4: (5.0, 10.03, 9.30, 4.57, 1.1),
        5: (7.0, 23.72, 32.24, 20.26, 6.75, 1.1),
        6: (10.0, 47.69, 110.08, 101.96, 43.65, 9.91, 1.1),
        7: (12.0, 84.14, 281.37, 455.40, 295.74, 88.78, 14.13, 1.1),
    }


def test_gain_family_orders_and_paper_order():
    fam = M.LEVANT_2003
    assert fam.max_order == 5
    assert M.LEVANT_2018.max_order == 12
    assert fam.gains(1) == (1.5, 1.1)
    assert fam.gains(3) == (3.0, 2.0, 1.5, 1.1)
    assert fam.gains(5) == (8.0, 5.0, 3.0, 2.0, 1.5, 1.1)
    for bad in (0, 6):
        with pytest.raises(ParameterError) as ei:
            fam.gains(bad)
        assert str(ei.value) == f"family levant2003 is given for orders 1..5, not {bad}"


def test_known_families_per_order():
    fams = M.known_families(1)
    assert [f.name for f in fams] == ["levant2003", "levant2005", "levant2018"]
    assert fams[0].to_dict() == {
        "name": "levant2003",
        "source": M.LEVANT_2003.source,
        "order": 1,
        "gains_paper_order": [1.5, 1.1],
        "gains_levant_order": [1.1, 1.5],
        "confirmation": M.LEVANT_2003.confirmation,
    }
    f5 = M.known_families(5)
    assert [f.name for f in f5] == ["levant2003", "levant2005", "levant2018"]
    assert f5[1].gains == (12.0, 8.0, 5.0, 3.0, 1.5, 1.1)
    assert f5[1].levant_gains == (1.1, 1.5, 3.0, 5.0, 8.0, 12.0)
    assert f5[1].order == 5 and f5[1].source == M.LEVANT_2005.source
    assert f5[1].confirmation == M.LEVANT_2005.confirmation
    f6 = M.known_families(6)
    assert [f.name for f in f6] == ["levant2018"]
    assert f6[0].gains == (10.0, 7.0, 5.0, 3.0, 2.0, 1.5, 1.1)
    assert [f.name for f in M.known_families(12)] == ["levant2018"]
    assert M.known_families(13) == []
    with pytest.raises(ParameterError):
        M.known_families(0)


# --------------------------------------------------------------------------- conversions


def test_recursive_to_nonrecursive_hand_computed():
    # n = 1: k = (lambda_0, lambda_1 * k_0^0) = lambdas
    assert M.recursive_to_nonrecursive((1.5, 1.1)) == (1.5, 1.1)
    # n = 2: k1 = 1.5 * 2^(1/2), k2 = 1.1 * k1^0
    k = M.recursive_to_nonrecursive((2.0, 1.5, 1.1))
    assert k[0] == 2.0 and k[2] == 1.1
    assert k[1] == pytest.approx(1.5 * math.sqrt(2.0), rel=1e-15)
    # n = 3: k1 = 2 * 3^(2/3), k2 = 1.5 * k1^(1/2), k3 = 1.1
    k = M.recursive_to_nonrecursive((3.0, 2.0, 1.5, 1.1))
    k1 = 2.0 * 3.0 ** (2.0 / 3.0)
    assert k == pytest.approx((3.0, k1, 1.5 * math.sqrt(k1), 1.1), rel=1e-14)
    assert k == pytest.approx((3.0, 4.160167646103808, 3.0594733539832584, 1.1), rel=1e-14)
    # n = 4: exponents 3/4, 2/3, 1/2, 0
    lam = (5.0, 3.0, 2.0, 1.5, 1.1)
    k1 = 3.0 * 5.0 ** 0.75
    k2 = 2.0 * k1 ** (2.0 / 3.0)
    k3 = 1.5 * k2 ** 0.5
    assert M.recursive_to_nonrecursive(lam) == pytest.approx((5.0, k1, k2, k3, 1.1), rel=1e-14)


def test_levant2018_images_are_the_stored_table():
    for n, row in M.NONRECURSIVE_TABLE.items():
        k = M.recursive_to_nonrecursive(M.LEVANT_2018.gains(n))
        assert len(k) == len(row)
        assert max(abs(a - b) for a, b in zip(k, row)) < 0.01, n


def test_nonrecursive_to_recursive_hand_computed_and_inverse():
    lam = M.nonrecursive_to_recursive((2.0, 2.12, 1.1))
    assert lam == pytest.approx((2.0, 2.12 / math.sqrt(2.0), 1.1), rel=1e-15)
    lam = M.nonrecursive_to_recursive((3.0, 4.16, 3.06, 1.1))
    assert lam == pytest.approx((3.0, 4.16 / 3.0 ** (2 / 3), 3.06 / math.sqrt(4.16), 1.1), rel=1e-14)
    for lam0 in [(4.0, 3.0, 3.0, 4.0), (10.0, 7.0, 5.0, 3.0, 2.0, 1.5, 1.1), (3.0, 3.0)]:
        back = M.nonrecursive_to_recursive(M.recursive_to_nonrecursive(lam0))
        assert back == pytest.approx(lam0, rel=1e-13)
    with pytest.raises(ParameterError):
        M.nonrecursive_to_recursive((1.0, -1.0))
    with pytest.raises(ParameterError):
        M.recursive_to_nonrecursive((1.0,))


# --------------------------------------------------------------------------- positivity


def test_positivity_pass_texts_and_data():
    c = M.positivity_check([1, 2], 3)
    assert (c.id, c.title, c.status) == ("ftdo.positive", "FTDO gains positive", "pass")
    assert c.detail == "all gains [1.0, 2.0] and L=3 are finite and > 0"
    assert c.data == {"lambdas": [1.0, 2.0], "L": 3.0, "bad_indices": [], "bad_L": False}
    assert type(c.data["bad_L"]) is bool
    c = M.positivity_check([1, 2], check_id="x.y")
    assert (c.id, c.status) == ("x.y", "pass")
    assert c.detail == "all gains [1.0, 2.0] and L=None are finite and > 0"
    assert c.data == {"lambdas": [1.0, 2.0], "L": None, "bad_indices": [], "bad_L": False}


def test_positivity_fail_texts_and_data():
    c = M.positivity_check([1, 0, float("nan")], -1)
    assert c.status == "fail"
    assert c.detail == "not finite and > 0: lambda_1=0.0, lambda_2=nan, L=-1"
    assert c.data["lambdas"][:2] == [1.0, 0.0] and math.isnan(c.data["lambdas"][2])
    assert c.data["L"] == -1.0 and c.data["bad_indices"] == [1, 2] and c.data["bad_L"] is True
    c = M.positivity_check([float("inf"), -0.5], 2.0)
    assert c.status == "fail"
    assert c.detail == "not finite and > 0: lambda_0=inf, lambda_1=-0.5"
    assert c.data["bad_indices"] == [0, 1] and c.data["bad_L"] is False
    # L alone bad: 0, inf, nan
    for L, txt in [(0.0, "L=0.0"), (math.inf, "L=inf"), (math.nan, "L=nan")]:
        c = M.positivity_check([1.0, 2.0], L)
        assert c.status == "fail"
        assert c.detail == "not finite and > 0: " + txt
        assert c.data["bad_indices"] == [] and c.data["bad_L"] is True
    # the smallest positive number passes
    assert M.positivity_check([5e-324, 1.0], 5e-324).status == "pass"


# --------------------------------------------------------------------------- family check


def test_family_check_exact_match_word_for_word():
    c = M.family_check([2.0, 1.5, 1.1], 2, 4.0)
    assert (c.id, c.title, c.status) == ("ftdo.family", FAM_TITLE, "pass")
    assert c.detail == "equals family levant2003 exactly, L_eff = mu*L = 4 (declared L = 4)"
    d = c.data
    assert d["lambdas_paper_order"] == [2.0, 1.5, 1.1]
    assert d["lambdas_levant_order"] == [1.1, 1.5, 2.0]
    assert d["order"] == 2 and d["L"] == 4.0
    assert d["match"] == "levant2003" and d["mu"] == 1.0 and d["L_eff"] == 4.0
    fams = d["families"]
    assert [f["family"] for f in fams] == ["levant2003", "levant2005", "levant2018"]
    assert fams[0] == {
        "family": "levant2003",
        "family_gains_paper_order": [2.0, 1.5, 1.1],
        "mu_per_entry": [1.0, 1.0, 1.0],
        "equivalent": True,
        "exact": True,
        "mu": 1.0,
    }
    assert fams[1]["family_gains_paper_order"] == [3.0, 1.5, 1.1]
    assert fams[1]["mu_per_entry"] == pytest.approx([(2.0 / 3.0) ** 3, 1.0, 1.0], rel=1e-14)
    assert fams[1]["equivalent"] is False and fams[1]["exact"] is False and fams[1]["mu"] is None
    assert fams[2]["equivalent"] is True and fams[2]["exact"] is True
    c = M.family_check([2.0, 1.5, 1.1], 2, check_id="my.id")
    assert c.id == "my.id" and c.detail == "equals family levant2003 exactly"
    assert c.data["L"] is None and c.data["L_eff"] is None


def test_family_check_exact_tolerance_is_1e_12_absolute():
    c = M.family_check([2.0 + 9e-13, 1.5, 1.1 - 9e-13], 2)
    assert c.detail == "equals family levant2003 exactly"
    assert c.data["families"][0]["exact"] is True and c.data["mu"] == 1.0
    c = M.family_check([2.0, 1.5, 1.1 + 2e-12], 2)
    assert c.data["families"][0]["exact"] is False
    assert c.detail == "equivalent to family levant2003 with mu = 1"


def test_family_check_rescaled_family_word_for_word():
    lam = [2.0 * 4 ** (1 / 3), 1.5 * 4 ** 0.5, 1.1 * 4]
    c = M.family_check(lam, 2, 3.0)
    assert c.status == "pass"
    assert c.detail == "equivalent to family levant2003 with mu = 4, L_eff = mu*L = 12 (declared L = 3)"
    assert c.data["match"] == "levant2003"  # ties with levant2018 keep the first family
    assert c.data["mu"] == pytest.approx(4.0, rel=1e-14)
    assert c.data["L_eff"] == pytest.approx(12.0, rel=1e-14)
    f0 = c.data["families"][0]
    assert f0["mu_per_entry"] == pytest.approx([4.0, 4.0, 4.0], rel=1e-14)
    assert f0["equivalent"] is True and f0["exact"] is False
    assert f0["mu"] == pytest.approx(4.0, rel=1e-14)
    assert c.data["families"][1]["mu"] is None
    # the levant order 2005 family rescaled, order 3 (exponents n-i+1 = 4, 3, 2, 1)
    F = M.LEVANT_2005.gains(3)
    lam = [F[i] * 2.0 ** (1 / (4 - i)) for i in range(4)]
    c = M.family_check(lam, 3, 1.5)
    assert c.status == "pass" and c.data["match"] == "levant2005"
    assert c.detail == "equivalent to family levant2005 with mu = 2, L_eff = mu*L = 3 (declared L = 1.5)"
    assert c.data["families"][1]["mu_per_entry"] == pytest.approx([2.0] * 4, rel=1e-14)



@pytest.mark.parametrize("lam", [(1e80, 1.0, 1.0, 1.0), (1e300, 3.0, 3.0, 4.0), (5e-324, 3.0, 3.0, 4.0),
                                 (4.0, 1e-300, 3.0, 4.0), (4.0, 3.0, 3.0, 1e308)])
def test_family_check_of_gains_far_from_every_family_is_computed_in_logs(lam):
    """(lambda_0 / F_0)^4 overflowed at 1e80 (OverflowError), and underflowed to 0 at 1e-300 (ZeroDivisionError)."""
    c = M.family_check(lam, 3, 10.0)
    assert c.status == "warn" and c.detail.startswith("outside known families (per-entry mu disagree: levant2003: ")
    F = M.LEVANT_2003.gains(3)
    for i, got in enumerate(c.data["families"][0]["mu_per_entry"]):
        try:
            want = (lam[i] / F[i]) ** (4 - i)
        except OverflowError:
            want = math.inf
        assert got == pytest.approx(want, rel=1e-12)
    # a family rescaled by a mu whose powers leave the floats still matches it
    F = M.LEVANT_2003.gains(1)
    c = M.family_check((F[0] * 1e150, F[1] * 1e300), 1, 1.0)
    assert c.status == "pass" and c.detail.startswith("equivalent to family levant2003 with mu = 1e+300")
    assert c.data["mu"] == pytest.approx(1e300, rel=1e-12)


def test_family_check_rescaled_below_one_warns_word_for_word():
    lam = [2.0 * 0.5 ** (1 / 3), 1.5 * 0.5 ** 0.5, 1.1 * 0.5]
    c = M.family_check(lam, 2, 3.0)
    assert c.status == "warn"
    assert c.detail == (
        "equivalent to family levant2003 only with mu = 0.5 < 1, i.e. tuned for a smaller "
        "Lipschitz constant than declared, L_eff = mu*L = 1.5 (declared L = 3)"
    )
    assert c.data["mu"] == pytest.approx(0.5) and c.data["L_eff"] == pytest.approx(1.5)
    c = M.family_check(lam, 2)
    assert c.detail == (
        "equivalent to family levant2003 only with mu = 0.5 < 1, i.e. tuned for a smaller "
        "Lipschitz constant than declared"
    )


def test_family_check_mu_tolerance_1e_12_below_one():
    F = M.LEVANT_2003.gains(2)
    lam = [F[i] * (1 - 9.5e-13) ** (1 / (3 - i)) for i in range(3)]
    c = M.family_check(lam, 2)
    assert c.data["families"][0]["exact"] is False
    assert (c.status, c.detail) == ("pass", "equivalent to family levant2003 with mu = 1")
    lam = [F[i] * (1 - 1.5e-12) ** (1 / (3 - i)) for i in range(3)]
    c = M.family_check(lam, 2)
    assert c.status == "warn"
    assert c.detail.startswith("equivalent to family levant2003 only with mu = 1 < 1")


def test_family_check_rel_tol():
    lam = [2.0, 1.5, 1.1 + 1e-6]
    c = M.family_check(lam, 2)
    assert c.status == "warn"
    assert c.detail == (
        "outside known families (per-entry mu disagree: levant2003: mu_i = 1, 1, 1; "
        "levant2005: mu_i = 0.2963, 1, 1; levant2018: mu_i = 1, 1, 1)"
    )
    assert "match" not in c.data and "mu" not in c.data and "L_eff" not in c.data
    c = M.family_check(lam, 2, rel_tol=1e-5)
    assert c.status == "pass" and c.detail == "equivalent to family levant2003 with mu = 1"
    assert c.data["families"][0]["equivalent"] is True
    # spread of these per-entry mu is about 6.06e-7 relative to their geometric mean
    assert M.family_check(lam, 2, rel_tol=7e-7).status == "pass"
    assert M.family_check(lam, 2, rel_tol=5e-7).status == "warn"


def test_family_check_spread_is_relative_to_the_geometric_mean():
    # per-entry mu (4, 4, 1): geometric mean 16^(1/3) = 2.52, spread |1/2.52 - 1| = 0.603
    lam = [2.0 * 4 ** (1 / 3), 1.5 * 2.0, 1.1]
    f0 = M.family_check(lam, 2).data["families"][0]
    assert f0["mu_per_entry"] == pytest.approx([4.0, 4.0, 1.0], rel=1e-14)
    assert M.family_check(lam, 2, rel_tol=0.61).data["mu"] == pytest.approx(16 ** (1 / 3), rel=1e-14)
    assert M.family_check(lam, 2, rel_tol=0.6).status == "warn"
    assert M.family_check(lam, 2, rel_tol=0.61).status == "pass"


def test_family_check_printed_gains_outside_word_for_word():
    c = M.family_check([4, 3, 3, 4], 3, 10.0)
    assert (c.status, c.title) == ("warn", FAM_TITLE)
    assert c.detail == (
        "outside known families (per-entry mu disagree: levant2003: mu_i = 3.16, 3.375, 4, 3.636; "
        "levant2005: mu_i = 0.4096, 1, 4, 3.636; levant2018: mu_i = 3.16, 3.375, 4, 3.636)"
    )
    assert c.data["lambdas_levant_order"] == [4.0, 3.0, 3.0, 4.0]
    assert c.data["families"][0]["mu_per_entry"] == pytest.approx([(4 / 3) ** 4, 1.5 ** 3, 4.0, 4 / 1.1])
    assert c.data["L"] == 10.0 and c.data["order"] == 3
    assert all(f["mu"] is None and f["equivalent"] is False for f in c.data["families"])


def test_family_check_order_beyond_the_families():
    c = M.family_check([1.0] * 14, 13)
    assert c.status == "warn" and c.data["families"] == []
    assert c.detail == "outside known families (per-entry mu disagree: )"
    c = M.family_check(list(reversed(M.LEVANT_2018.levant)), 12, 1.0)
    assert c.detail == "equals family levant2018 exactly, L_eff = mu*L = 1 (declared L = 1)"


def test_family_check_fail_and_errors():
    c = M.family_check([2.0, 0.0, 1.1], 2, 1.0, check_id="q")
    assert (c.id, c.title, c.status) == ("q", FAM_TITLE, "fail")
    assert c.detail == "not finite and > 0: lambda_1=0.0"
    assert c.data == {"lambdas": [2.0, 0.0, 1.1], "L": 1.0, "bad_indices": [1], "bad_L": False}
    c = M.family_check([2.0, 1.5, 1.1], 2, -2.0)
    assert c.status == "fail" and c.detail == "not finite and > 0: L=-2.0"
    with pytest.raises(ParameterError) as ei:
        M.family_check([2.0, 1.5], 2)
    assert str(ei.value) == "order 2 needs 3 gains, got 2"
    with pytest.raises(ParameterError) as ei:
        M.family_check([2.0, 1.5, 1.1, 1.0], 2)
    assert str(ei.value) == "order 2 needs 3 gains, got 4"


# --------------------------------------------------------------------------- super-twisting


def test_supertwisting_condition_numbers():
    assert M.supertwisting_condition(4, 2) == {
        "l0": 4.0, "l1": 2.0, "l1_gt_1": True, "l0_squared": 16.0,
        "required_l0_squared": 12.0, "required_l0_min": math.sqrt(12.0), "satisfied": True,
    }
    # exactly on the boundary l0^2 = 4 (l1 + 1) / (l1 - 1): 9 = 4 * 3.6 / 1.6
    c = M.supertwisting_condition(3.0, 2.6)
    assert c["required_l0_squared"] == 9.0 and c["satisfied"] is True
    assert M.supertwisting_condition(2.999, 2.6)["satisfied"] is False
    # l1 = 1: no division, no requirement
    c = M.supertwisting_condition(3.0, 1.0)
    assert c == {
        "l0": 3.0, "l1": 1.0, "l1_gt_1": False, "l0_squared": 9.0,
        "required_l0_squared": None, "required_l0_min": None, "satisfied": False,
    }
    assert M.supertwisting_condition(3.0, 1.0 + 1e-9)["l1_gt_1"] is True
    # negative l0 with a large square does not satisfy it
    c = M.supertwisting_condition(-4.0, 2.0)
    assert c["l0_squared"] == 16.0 and c["satisfied"] is False
    assert M.supertwisting_condition(0.0, 2.0)["satisfied"] is False
    # non-finite
    c = M.supertwisting_condition(float("nan"), 2.0)
    assert c["l1_gt_1"] is False and c["l0_squared"] is None and c["satisfied"] is False
    assert c["required_l0_squared"] is None and c["required_l0_min"] is None
    c = M.supertwisting_condition(3.0, math.inf)
    assert c["l1_gt_1"] is False and c["l0_squared"] is None
    for v in M.supertwisting_condition(4, 2).values():
        assert not isinstance(v, bool) or type(v) is bool


def test_supertwisting_check_texts_word_for_word():
    c = M.supertwisting_check([4, 2], 4.0)
    assert (c.id, c.title, c.status) == ("ftdo.supertwisting", ST_TITLE, "pass")
    assert c.detail == "l1 = 2 > 1 and l0^2 = 16 >= 4(l1+1)/(l1-1) = 12 (l0 >= 3.464)"
    assert c.data["k1"] == 8.0 and c.data["k2"] == 8.0 and c.data["L"] == 4.0
    assert c.data["source"] == ST_SOURCE
    c = M.supertwisting_check([3, 2], 9.0, check_id="st")
    assert (c.id, c.status) == ("st", "fail")
    assert c.detail == "l0^2 = 9 < 4(l1+1)/(l1-1) = 12 (needs l0 >= 3.464); sufficient condition not met"
    assert c.data["k1"] == 9.0 and c.data["k2"] == 18.0 and c.data["L"] == 9.0
    c = M.supertwisting_check([3, 1], 4.0)
    assert c.status == "fail"
    assert c.detail == "l1 = 1 <= 1: the sign term cannot dominate |d'| <= L"
    assert c.data["required_l0_squared"] is None


def test_supertwisting_check_L_only_when_finite_and_positive():
    c = M.supertwisting_check([4, 2])
    assert "k1" not in c.data and "k2" not in c.data and "L" not in c.data
    assert c.data["source"] == ST_SOURCE
    for L in (0.0, -1.0, math.inf, math.nan):
        c = M.supertwisting_check([4, 2], L)
        assert "k1" not in c.data and "L" not in c.data, L
    c = M.supertwisting_check([4, 2], 1e-300)
    assert c.data["L"] == 1e-300
    with pytest.raises(ParameterError) as ei:
        M.supertwisting_check([4, 2, 1])
    assert str(ei.value) == "the super-twisting condition needs (l0, l1), got 3 gains"


def test_printed_d2_d3_gains():
    assert M.supertwisting_check(M.PRINTED_GAINS["lambda2"], M.PRINTED_GAINS["L2"]).status == "pass"
    c = M.supertwisting_check(M.PRINTED_GAINS["lambda3"], M.PRINTED_GAINS["L3"])
    assert c.status == "pass" and c.detail == "l1 = 3 > 1 and l0^2 = 9 >= 4(l1+1)/(l1-1) = 8 (l0 >= 2.828)"


# --------------------------------------------------------------------------- helpers


def test_check_order():
    assert M.check_order(1) == 1 and M.check_order(7) == 7
    assert M.check_order(3.0) == 3
    for bad, shown in [(0, "0"), (-2, "-2"), (1.5, "1.5"), ("2", "'2'"), (None, "None"), ("x", "'x'")]:
        with pytest.raises(ParameterError) as ei:
            M.check_order(bad)
        assert str(ei.value) == f"order must be an integer >= 1, got {shown}"


def test_as_gains():
    assert M.as_gains([1, 2.5]) == (1.0, 2.5)
    assert type(M.as_gains([1, 2])[0]) is float
    assert M.as_gains([0.0, -1.0], allow_nonpositive=True) == (0.0, -1.0)
    assert M.as_gains([0.0, -1.0], True) == (0.0, -1.0)
    with pytest.raises(ParameterError) as ei:
        M.as_gains([1.0, "a"])
    assert str(ei.value) == "gains must be a sequence of numbers, got [1.0, 'a']"
    with pytest.raises(ParameterError) as ei:
        M.as_gains(3.0)
    assert str(ei.value) == "gains must be a sequence of numbers, got 3.0"
    with pytest.raises(ParameterError) as ei:
        M.as_gains([1.0])
    assert str(ei.value) == "need at least 2 gains, got 1"
    for bad in ([1.0, 0.0], [1.0, math.inf], [math.nan, 1.0]):
        with pytest.raises(ParameterError) as ei:
            M.as_gains(bad)
        assert str(ei.value) == f"gains must be finite and > 0, got {tuple(bad)}"
    assert M.as_gains([5e-324, 1.0]) == (5e-324, 1.0)


# --------------------------------------------------------------------------- added after the mutation run


def test_family_records_are_frozen():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        M.LEVANT_2003.levant = (1.0, 1.0)  # type: ignore[misc]
    fg = M.known_families(1)[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        fg.gains = (1.0, 1.0)  # type: ignore[misc]


def test_family_check_titles_of_every_branch():
    F = M.LEVANT_2003.gains(2)
    cases = [
        [2.0, 1.5, 1.1],  # exact
        [F[i] * 4.0 ** (1 / (3 - i)) for i in range(3)],  # mu = 4
        [F[i] * 0.5 ** (1 / (3 - i)) for i in range(3)],  # mu < 1
        [4.0, 3.0, 3.0],  # outside
        [0.0, 3.0, 3.0],  # fail
    ]
    assert [M.family_check(lam, 2).status for lam in cases] == ["pass", "pass", "warn", "warn", "fail"]
    assert {M.family_check(lam, 2).title for lam in cases} == {FAM_TITLE}


def test_family_check_default_rel_tol_is_1e_9():
    # per-entry mu (1, 1, 1 + 2.25e-9): spread about 1.5e-9 around the geometric mean
    lam = [2.0, 1.5, 1.1 * (1 + 2.25e-9)]
    assert M.family_check(lam, 2).status == "warn"
    assert M.family_check(lam, 2, rel_tol=2e-9).status == "pass"
    lam = [2.0, 1.5, 1.1 * (1 + 1.2e-9)]  # spread about 0.8e-9
    assert M.family_check(lam, 2).status == "pass"


def test_family_check_spread_exactly_rel_tol_is_equivalent():
    import numpy as np

    lam = [2.0, 1.5, 1.1 + 1e-6]
    mus = M.family_check(lam, 2).data["families"][0]["mu_per_entry"]
    mu = float(np.exp(np.mean(np.log(mus))))
    spread = max(abs(m / mu - 1.0) for m in mus)
    assert M.family_check(lam, 2, rel_tol=spread).status == "pass"
    assert M.family_check(lam, 2, rel_tol=float(np.nextafter(spread, 0))).status == "warn"


def test_family_check_mu_exactly_one_minus_1e_12_passes():
    # found by ulp search: these gains give mu == 1 - 1e-12 exactly, and are not an exact match
    c = M.family_check([1.4999999999992442, 1.0999999999989087], 1)
    assert c.data["mu"] == 1.0 - 1e-12 and c.data["families"][0]["exact"] is False
    assert (c.status, c.detail) == ("pass", "equivalent to family levant2003 with mu = 1")
