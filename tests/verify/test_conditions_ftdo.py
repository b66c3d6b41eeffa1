"""Tests of heli_sym.verify.ftdo (FTDO gain families, super-twisting condition, simulation)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from heli_sym.checks import Check
from heli_sym.verify import ftdo as F
from heli_sym.errors import ParameterError

PRINTED = F.PRINTED_GAINS


def _by_id(checks):
    return {c.id: c for c in checks}


# --------------------------------------------------------------------------- families


def test_families_paper_order_is_reversed_levant_order():
    fams = {f.name: f for f in F.known_families(3)}
    assert set(fams) == {"levant2003", "levant2005", "levant2018"}
    f03 = fams["levant2003"]
    # paper's lambda_0 multiplies the top equation = Levant's lambda_n
    assert f03.gains == (3.0, 2.0, 1.5, 1.1)
    assert f03.levant_gains == (1.1, 1.5, 2.0, 3.0)
    assert fams["levant2005"].gains == (5.0, 3.0, 1.5, 1.1)
    assert F.known_families(1)[0].gains == (1.5, 1.1)
    for fg in F.known_families(5):
        assert len(fg.gains) == 6 and fg.source and fg.confirmation
        json.dumps(fg.to_dict())
    assert [f.name for f in F.known_families(5)] == ["levant2003", "levant2005", "levant2018"]
    assert F.LEVANT_2003.gains(5)[0] == 8.0 and F.LEVANT_2018.gains(5)[0] == 7.0
    with pytest.raises(ParameterError):
        F.known_families(0)


def test_levant2018_reproduces_the_stored_nonrecursive_table():
    for n, row in F.NONRECURSIVE_TABLE.items():
        k = F.recursive_to_nonrecursive(F.LEVANT_2018.gains(n))
        assert max(abs(a - b) for a, b in zip(k, row)) <= 0.01, (n, k, row)
        back = F.nonrecursive_to_recursive(row)
        assert max(abs(a - b) for a, b in zip(back, F.LEVANT_2018.gains(n))) <= 0.01
    # Levant 2003 and 2018 coincide up to order 4
    for n in range(1, 5):
        assert F.LEVANT_2003.gains(n) == F.LEVANT_2018.gains(n)


def test_recursive_nonrecursive_identity_of_the_v_terms():
    """z_j - v_(j-1) = k_(j-1) L^(j/(n+1)) |e0|^((n+1-j)/(n+1)) sign(e0) at arbitrary states."""
    rng = np.random.default_rng(0)
    n, L = 3, 10.0
    lam = (4.0, 3.0, 3.0, 4.0)
    k = F.recursive_to_nonrecursive(lam)
    for _ in range(20):
        z = rng.normal(size=n + 1)
        f = rng.normal()
        prev = f
        v = []
        for j in range(n):
            s = z[j] - prev
            v.append(-lam[j] * L ** (1 / (n + 1 - j)) * abs(s) ** ((n - j) / (n + 1 - j)) * np.sign(s) + z[j + 1])
            prev = v[-1]
        e0 = z[0] - f
        for j in range(1, n + 1):
            lhs = z[j] - v[j - 1]
            rhs = k[j - 1] * L ** (j / (n + 1)) * abs(e0) ** ((n + 1 - j) / (n + 1)) * np.sign(e0)
            assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-12)


# --------------------------------------------------------------------------- family check


def test_family_check_exact_match_passes():
    c = F.family_check((3.0, 2.0, 1.5, 1.1), 3, 10.0)
    assert isinstance(c, Check) and c.status == "pass"
    assert c.data["match"] in ("levant2003", "levant2018") and c.data["mu"] == 1.0
    assert "exactly" in c.detail


def test_family_check_detects_L_rescaled_family():
    fam = F.LEVANT_2003.gains(3)
    n = 3
    mu = 2.5
    lam = [fam[i] * mu ** (1.0 / (n - i + 1)) for i in range(n + 1)]
    c = F.family_check(lam, n, 10.0)
    assert c.status == "pass"
    assert c.data["mu"] == pytest.approx(mu, rel=1e-9)
    assert c.data["L_eff"] == pytest.approx(25.0, rel=1e-9)
    # the same gains are NOT a plain scaling of the lambdas
    ratios = [a / b for a, b in zip(lam, fam)]
    assert max(ratios) / min(ratios) > 1.2
    # a plain scaling of the lambdas is not an L rescaling -> outside the families
    c2 = F.family_check([2.0 * x for x in fam], n, 10.0)
    assert c2.status == "warn" and "outside known families" in c2.detail


def test_family_check_rescaled_below_declared_L_warns():
    fam = F.LEVANT_2018.gains(1)
    lam = [fam[0] * 0.5 ** 0.5, fam[1] * 0.5]
    c = F.family_check(lam, 1, 15.0)
    assert c.status == "warn"
    assert c.data["mu"] == pytest.approx(0.5, rel=1e-9)
    assert c.data["L_eff"] == pytest.approx(7.5, rel=1e-9)


def test_family_check_printed_gains_are_outside_the_families():
    for key, Lk, n in (("lambda1", "L1", 3), ("lambda2", "L2", 1), ("lambda3", "L3", 1)):
        c = F.family_check(PRINTED[key], n, PRINTED[Lk])
        assert c.status == "warn", (key, c.detail)
        assert "match" not in c.data
    c = F.family_check(PRINTED["lambda1"], 3, 10.0)
    mus = {r["family"]: r["mu_per_entry"] for r in c.data["families"]}
    assert mus["levant2003"] == pytest.approx([(4 / 3) ** 4, (3 / 2) ** 3, (3 / 1.5) ** 2, 4 / 1.1])


@pytest.mark.parametrize("lam, L", [((4.0, -3.0, 3.0, 4.0), 10.0), ((4.0, 3.0, 0.0, 4.0), 10.0),
                                    ((4.0, 3.0, math.nan, 4.0), 10.0), ((4.0, 3.0, 3.0, 4.0), -1.0),
                                    ((4.0, 3.0, 3.0, math.inf), 10.0)])
def test_family_and_positivity_fail_on_bad_gains(lam, L):
    assert F.family_check(lam, 3, L).status == "fail"
    assert F.positivity_check(lam, L).status == "fail"


def test_family_check_wrong_length_raises():
    with pytest.raises(ParameterError):
        F.family_check((1.0, 2.0, 3.0), 3)


# --------------------------------------------------------------------------- super-twisting


def test_supertwisting_condition_pass_and_fail():
    ok = F.supertwisting_check((4.0, 4.0), 15.0)
    assert ok.status == "pass"
    assert ok.data["required_l0_squared"] == pytest.approx(4 * 5 / 3)
    assert ok.data["k1"] == pytest.approx(4 * math.sqrt(15)) and ok.data["k2"] == pytest.approx(60.0)
    assert F.supertwisting_check((3.0, 3.0), 10.0).status == "pass"  # 9 >= 8
    low_l1 = F.supertwisting_check((4.0, 0.9), 15.0)
    assert low_l1.status == "fail" and not low_l1.data["l1_gt_1"]
    low_l0 = F.supertwisting_check((2.0, 3.0), 10.0)  # 4 < 8
    assert low_l0.status == "fail" and low_l0.data["l1_gt_1"]
    # the condition is conservative: Levant's (1.5, 1.1) does not meet it ...
    lev = F.supertwisting_check((1.5, 1.1), 10.0)
    assert lev.status == "fail"
    assert lev.data["required_l0_min"] == pytest.approx(2 * math.sqrt(2.1 / 0.1))
    # ... but converges in simulation
    assert F.simulate_error(1, (1.5, 1.1), 10.0).converged


# --------------------------------------------------------------------------- simulation


def test_tolerance_formula():
    tol = F.default_tolerances(3, 10.0, 1e-3)
    assert tol == pytest.approx([10 * 1e-3 ** (k / 4) for k in (4, 3, 2, 1)])


def test_simulation_runs_20s_and_serialises():  # timings belong in the benchmark, not here
    r = F.simulate_error(3, PRINTED["lambda1"], PRINTED["L1"])
    assert r.T >= 20.0 and r.h == 1e-3
    assert r.converged and not r.diverged and r.t_conv is not None and r.t_conv <= r.T - r.hold
    assert len(r.tail_max_errors) == len(r.tolerances) == 4
    assert all(e <= tol for e, tol in zip(r.tail_max_errors, r.tolerances))
    d = json.loads(json.dumps(r.to_dict()))
    assert d["converged"] is True and d["tolerances"] == pytest.approx(list(r.tolerances))


@pytest.mark.parametrize("mode", ["worst", "adversarial"])
def test_printed_gains_converge(mode):
    for key, Lk, n in (("lambda1", "L1", 3), ("lambda2", "L2", 1), ("lambda3", "L3", 1)):
        r = F.simulate_error(n, PRINTED[key], PRINTED[Lk], disturbance=mode)
        assert r.converged, (key, mode, r.tail_max_errors, r.tolerances)
        assert r.t_conv is not None and 0.0 < r.t_conv < 5.0
        assert all(e <= t for e, t in zip(r.tail_max_errors, r.tolerances))
        assert all(e <= t for e, t in zip(r.final_errors, r.tolerances))
        # the transient is real: the errors started outside the band
        assert any(m > t for m, t in zip(r.max_errors, r.tolerances))
        # the declared bound was actually used
        assert r.signal_max_abs[-1] == pytest.approx(PRINTED[Lk])


@pytest.mark.parametrize("lam, d_init, diverged", [((1.0, 1e308), [0.0], True), ((1.5, 1.1), [math.nan], False)])
def test_a_nan_error_is_outside_the_band(lam, d_init, diverged):
    """A NaN error compared as inside the band: a run whose last sample was NaN 'converged' at t = 0.

    An overflowing top gain (inf * 0) makes z_1 NaN, which reached z_0 (the divergence test) a step later;
    a NaN disturbance leaves the observer finite and every error NaN.
    """
    r = F.simulate_error(1, lam, 10.0, T=1e-3, hold=0.0, d_init=d_init, keep_traces=True)
    assert not np.isfinite(r.errors[-1]).all()  # the run ends on a NaN or inf error
    assert not r.converged and r.t_conv is None and r.diverged is diverged


def test_worst_disturbance_has_bang_bang_top_derivative():
    r = F.simulate_error(3, PRINTED["lambda1"], 10.0, keep_traces=True)
    # d'' is a zero-mean triangle of amplitude L*Tsw/2
    assert r.signal_max_abs[2] == pytest.approx(5.0, rel=1e-6)
    assert r.t is not None and r.errors.shape == (len(r.t), 4)
    assert r.errors[0, 0] == 0.0  # z0(0) = f(0)
    assert r.errors[0, 1] == -1.0 and r.errors[0, 2] == -0.5  # d(0)=1, d'(0)=0.5, z=0


@pytest.mark.parametrize("n, lam, L", [(3, (4.0, 3.0, 3.0, 0.5), 10.0), (3, (4.0, 3.0, 3.0, 0.9), 10.0),
                                       (1, (4.0, 0.5), 15.0), (1, (4.0, 0.9), 15.0)])
def test_last_gain_below_one_cannot_dominate(n, lam, L):
    r = F.simulate_error(n, lam, L, disturbance="adversarial")
    assert not r.converged and r.t_conv is None
    assert r.tail_max_errors[-1] > 2 * r.tolerances[-1]


def test_small_top_gain_fails_on_periodic_class():
    r = F.simulate_error(1, (0.1, 1.5), 15.0, disturbance="worst")
    assert not r.converged


def test_beyond_design_lipschitz_factor():
    lam, L = PRINTED["lambda1"], PRINTED["L1"]
    assert F.simulate_error(3, lam, L, disturbance="adversarial", lipschitz_factor=2.0).converged
    bad = F.simulate_error(3, lam, L, disturbance="adversarial", lipschitz_factor=5.0)  # > lambda_3 = 4
    assert not bad.converged
    assert bad.signal_max_abs[-1] == pytest.approx(50.0)
    m = F.lipschitz_margin(1, PRINTED["lambda2"], PRINTED["L2"], factors=(1.0, 2.0, 5.0))
    assert m["largest_converging_factor"] == 2.0


def test_simulation_rejects_bad_arguments():
    with pytest.raises(ParameterError):
        F.simulate_error(3, (1.0, 2.0), 10.0)
    with pytest.raises(ParameterError):
        F.simulate_error(1, (1.0, 2.0), 0.0)
    with pytest.raises(ParameterError):
        F.simulate_error(1, (1.0, 2.0), 1.0, disturbance="nope")



def test_a_run_beyond_the_step_limit_is_refused_before_anything_is_allocated():
    """lambda_3 = 1e6 made the as-printed sine 8 pi 1e6 s long: np.empty of 749 GiB (a traceback)."""
    limit_T = F.MAX_SIM_STEPS * 1e-3
    assert F.simulation_fault(3, 1e-3, T=limit_T) is None
    assert F.simulation_fault(3, 1e-3) is None and F.simulation_fault(1, 1e-3, "sine", sine_omega=1 / 8) is None
    msg = F.simulation_fault(3, 1e-3, "sine", sine_omega=5e-7)
    assert msg == ("T = 2.51e+07 s at h = 0.001 s is 2.51e+10 steps and 8.04e+05 MB of error history, more than the "
                   "1e+06 steps a simulation may take")
    with pytest.raises(ParameterError, match=r"^not simulated: T = 2\.51e\+07 s at h = 0\.001 s is 2\.51e\+10 steps"):
        F.simulate_error(3, (1.0, 1.0, 1.0, 1e6), 10.0, disturbance="sine", sine_omega=5e-7, lipschitz_factor=2e6)
    with pytest.raises(ParameterError, match=r"more than the 1e\+06 steps"):
        F.simulate_error(1, (4.0, 4.0), 10.0, T=limit_T + 1.0)
    assert F.simulation_fault(1, 1e-3, T=math.inf) is not None and F.simulation_fault(1, 1e-3, T=math.nan) is not None
    # a sine the step cannot sample, or no frequency at all
    assert F.simulation_fault(1, 1e-3, "sine", sine_omega=math.pi / 1e-3).startswith(
        "w = 3.14e+03 rad/s is not below the Nyquist frequency pi/h = 3142 rad/s of the step h = 0.001 s")
    assert F.simulation_fault(1, 1e-3, "sine", sine_omega=0.0) == "w = 0 rad/s is not finite and > 0"
    with pytest.raises(ParameterError, match=r"^not simulated: w = 5e\+299 rad/s is not below the Nyquist"):
        F.simulate_error(3, (1.0, 1.0, 1.0, 1e-300), 10.0, disturbance="sine", sine_omega=5e299)


def test_the_conventions_state_the_simulation_limit():
    from heli_sym.conventions import CONVENTIONS

    text = next(t for _, topic, t in CONVENTIONS if topic == "Observer simulations")
    assert f"at most {F.MAX_SIM_STEPS:g} explicit-Euler steps" in text
    assert f"lambda_n above {F.MAX_SIM_STEPS * 1e-3 / (8 * math.pi):.1f}" in text  # two periods of w = 1/(2 lambda_n)
    assert "`MAX_SIM_STEPS`" in text and "pi/h" in text


def test_extreme_gains_are_verdicts_not_tracebacks():
    """lambda = 1e80 / 1e300 overflowed, L = 5e-324 divided by a zero tolerance, lambda_n = 1e6 needed 749 GiB."""
    from heli_sym.params import FTDOGains

    g = FTDOGains(lambda1=(1e80, 1.0, 1.0, 1e6), lambda2=(1e300, 1.0), lambda3=(5e-324, 1.0), L3=5e-324).to_dict()
    static = F.ftdo_static_checks(g)  # what simulate checks before a flight
    assert [c.status for c in static if c.id.endswith(".family")] == ["warn", "warn", "warn"]
    checks = _by_id(F.ftdo_checks(g) + F.assumption_checks(g))
    assert checks["ftdo.d1.assumption.as_printed"].status == "warn"
    assert checks["ftdo.d1.assumption.as_printed"].detail.startswith("not simulated: T = 2.51e+07 s")
    assert {c.status for c in checks.values()} <= {"pass", "warn", "fail"}


# --------------------------------------------------------------------------- bundles


def test_ftdo_checks_printed_gains():
    checks = F.ftdo_checks()
    ids = [c.id for c in checks]
    expected = {f"ftdo.{o}.{k}" for o in ("d1", "d2", "d3") for k in ("positive", "family", "convergence")}
    expected |= {"ftdo.d2.supertwisting", "ftdo.d3.supertwisting"}
    assert set(ids) == expected and len(ids) == len(expected)
    c = _by_id(checks)
    for o in ("d1", "d2", "d3"):
        assert c[f"ftdo.{o}.positive"].status == "pass"
        assert c[f"ftdo.{o}.family"].status == "warn"  # outside known families, but converging
        conv = c[f"ftdo.{o}.convergence"]
        assert conv.status == "pass", conv.detail
        for mode in ("worst", "adversarial"):
            t = conv.data["runs"][mode]["t_conv"]
            assert t is not None and f"{t:.3f} s" in conv.detail
        assert "paper_states" in conv.data["assumption"]
    assert c["ftdo.d2.supertwisting"].status == "pass"
    assert c["ftdo.d3.supertwisting"].status == "pass"
    for ch in checks:
        json.dumps(ch.to_dict())


def test_ftdo_checks_accept_objects():
    class G:
        lambda1 = (4.0, 3.0, 3.0, 4.0)
        L1 = 10.0
        lambda2 = (4.0, 4.0)
        L2 = 15.0
        lambda3 = (3.0, 3.0)
        L3 = 10.0

    assert [c.status for c in F.ftdo_checks(G())] == [c.status for c in F.ftdo_checks(PRINTED)]


def test_ftdo_checks_can_fail():
    bad = dict(PRINTED)
    bad["lambda1"] = (4.0, -3.0, 3.0, 4.0)  # negative gain
    bad["lambda2"] = (4.0, 0.5)  # last gain < 1
    bad["lambda3"] = (0.3, 3.0)  # top gain too small for the ST condition
    c = _by_id(F.ftdo_checks(bad))
    assert c["ftdo.d1.positive"].status == "fail"
    assert c["ftdo.d1.family"].status == "fail"
    assert c["ftdo.d1.convergence"].status == "fail"
    assert "not simulated" in c["ftdo.d1.convergence"].detail
    assert c["ftdo.d2.supertwisting"].status == "fail"
    assert c["ftdo.d2.convergence"].status == "fail"
    assert "not converged" in c["ftdo.d2.convergence"].detail
    assert c["ftdo.d3.supertwisting"].status == "fail"
    assert c["ftdo.d3.convergence"].status == "fail"
    tiny = dict(PRINTED, lambda1=(4.0, 3.0, 3.0, 0.5))
    c = _by_id(F.ftdo_checks(tiny))
    assert c["ftdo.d1.positive"].status == "pass"
    assert c["ftdo.d1.convergence"].status == "fail"


def test_ftdo_checks_family_pass_for_rescaled_family():
    fam3 = F.LEVANT_2003.gains(3)
    mu = 3.0
    g = dict(PRINTED, lambda1=tuple(fam3[i] * mu ** (1 / (4 - i)) for i in range(4)),
             lambda2=F.LEVANT_2018.gains(1))
    c = _by_id(F.ftdo_checks(g))
    assert c["ftdo.d1.family"].status == "pass"
    assert c["ftdo.d1.family"].data["L_eff"] == pytest.approx(30.0)
    assert c["ftdo.d1.convergence"].status == "pass"
    assert c["ftdo.d2.family"].status == "pass"
    assert c["ftdo.d2.convergence"].status == "pass"


def test_ftdo_checks_missing_key():
    with pytest.raises(ParameterError):
        F.ftdo_checks({"lambda1": (1, 2, 3, 4)})


def test_assumption_as_printed_is_one_derivative_short():
    c = _by_id(F.assumption_checks())
    for o, n in (("d1", 3), ("d2", 1), ("d3", 1)):
        printed, needed = c[f"ftdo.{o}.assumption.as_printed"], c[f"ftdo.{o}.assumption.as_needed"]
        L = PRINTED[f"L{o[1]}"]
        lam_last = PRINTED[f"lambda{o[1]}"][-1]
        bp, bn = printed.data["signal_bounds"], needed.data["signal_bounds"]
        # the printed assumption holds for the first signal ...
        assert bp[f"max|d^({n + 1})|"] <= L * (1 + 1e-12)
        assert bp[f"max|d^({n})|"] > lam_last * L
        # ... the numerically fed signal agrees with the analytic bound ...
        assert printed.data["run"]["signal_max_abs"][-1] == pytest.approx(bp[f"max|d^({n})|"], rel=1e-3)
        # ... and the observer does not converge (computed, not asserted by construction)
        assert printed.status == "fail" and not printed.data["run"]["converged"]
        # the corrected bound converges
        assert bn[f"max|d^({n})|"] <= L * (1 + 1e-12)
        assert needed.status == "pass" and needed.data["run"]["converged"]


def test_ftdo_and_assumption_checks_word_for_word():
    """The printed gains' FTDO verdicts as ``verify`` and the report print them (deterministic simulations)."""
    from heli_sym.verify.ftdo import assumption_checks, ftdo_checks

    got = [(c.id, c.title, c.status, c.detail, sorted(c.data)) for c in ftdo_checks() + assumption_checks()]
    assert got == [
        ('ftdo.d1.positive', 'FTDO gains positive', 'pass',
         'all gains [4.0, 3.0, 3.0, 4.0] and L=10.0 are finite and > 0',
         ['L', 'bad_L', 'bad_indices', 'lambdas']),
        ('ftdo.d1.family', 'FTDO d1 gains vs known Levant families', 'warn',
         'outside known families (per-entry mu disagree: levant2003: mu_i = 3.16, 3.375, 4, 3.636; levant2005: mu_i = 0.4096, 1, 4, 3.636; levant2018: mu_i = 3.16, 3.375, 4, 3.636)',
         ['L', 'families', 'lambdas_levant_order', 'lambdas_paper_order', 'order']),
        ('ftdo.d1.convergence', 'FTDO d1 converges in simulation (explicit Euler, h = 0.001 s)', 'pass',
         'periodic bang-bang |d^(3)| = L: 1.344 s; adversarial: 1.034 s (tol = 0.01, 0.0562, 0.316, 1.78)',
         ['assumption', 'runs']),
        ('ftdo.d2.positive', 'FTDO gains positive', 'pass',
         'all gains [4.0, 4.0] and L=15.0 are finite and > 0',
         ['L', 'bad_L', 'bad_indices', 'lambdas']),
        ('ftdo.d2.family', 'FTDO d2 gains vs known Levant families', 'warn',
         'outside known families (per-entry mu disagree: levant2003: mu_i = 7.111, 3.636; levant2005: mu_i = 7.111, 3.636; levant2018: mu_i = 7.111, 3.636)',
         ['L', 'families', 'lambdas_levant_order', 'lambdas_paper_order', 'order']),
        ('ftdo.d2.supertwisting', 'Super-twisting sufficient condition (Levant 1998)', 'pass',
         'l1 = 4 > 1 and l0^2 = 16 >= 4(l1+1)/(l1-1) = 6.667 (l0 >= 2.582)',
         ['L', 'k1', 'k2', 'l0', 'l0_squared', 'l1', 'l1_gt_1', 'required_l0_min', 'required_l0_squared', 'satisfied', 'source']),
        ('ftdo.d2.convergence', 'FTDO d2 converges in simulation (explicit Euler, h = 0.001 s)', 'pass',
         'periodic bang-bang |d^(1)| = L: 0.014 s; adversarial: 0.013 s (tol = 0.015, 0.474)',
         ['assumption', 'runs']),
        ('ftdo.d3.positive', 'FTDO gains positive', 'pass',
         'all gains [3.0, 3.0] and L=10.0 are finite and > 0',
         ['L', 'bad_L', 'bad_indices', 'lambdas']),
        ('ftdo.d3.family', 'FTDO d3 gains vs known Levant families', 'warn',
         'outside known families (per-entry mu disagree: levant2003: mu_i = 4, 2.727; levant2005: mu_i = 4, 2.727; levant2018: mu_i = 4, 2.727)',
         ['L', 'families', 'lambdas_levant_order', 'lambdas_paper_order', 'order']),
        ('ftdo.d3.supertwisting', 'Super-twisting sufficient condition (Levant 1998)', 'pass',
         'l1 = 3 > 1 and l0^2 = 9 >= 4(l1+1)/(l1-1) = 8 (l0 >= 2.828)',
         ['L', 'k1', 'k2', 'l0', 'l0_squared', 'l1', 'l1_gt_1', 'required_l0_min', 'required_l0_squared', 'satisfied', 'source']),
        ('ftdo.d3.convergence', 'FTDO d3 converges in simulation (explicit Euler, h = 0.001 s)', 'pass',
         'periodic bang-bang |d^(1)| = L: 0.036 s; adversarial: 0.036 s (tol = 0.01, 0.316)',
         ['assumption', 'runs']),
        ('ftdo.d1.assumption.as_printed', 'FTDO d1 under Assumption 1 as printed', 'fail',
         'max|d^(4)| = 10 <= L = 10 satisfies the printed assumption, but max|d^(3)| = 80 > lambda_3 L = 40: not converged within T = 101 s (estimate of d^(2): tail error 1.04e+03 = 586 x its tolerance)',
         ['assumption', 'run', 'signal_bounds', 'sine_omega']),
        ('ftdo.d1.assumption.as_needed', 'FTDO d1 under the corrected assumption', 'pass',
         'max|d^(3)| = 10 <= L = 10 (needed form): converged in 1.672 s',
         ['assumption', 'run', 'signal_bounds', 'sine_omega']),
        ('ftdo.d2.assumption.as_printed', 'FTDO d2 under Assumption 1 as printed', 'fail',
         'max|d^(2)| = 15 <= L = 15 satisfies the printed assumption, but max|d^(1)| = 120 > lambda_1 L = 60: not converged within T = 101 s (estimate of d^(0): tail error 833 = 1.76e+03 x its tolerance)',
         ['assumption', 'run', 'signal_bounds', 'sine_omega']),
        ('ftdo.d2.assumption.as_needed', 'FTDO d2 under the corrected assumption', 'pass',
         'max|d^(1)| = 15 <= L = 15 (needed form): converged in 0.014 s',
         ['assumption', 'run', 'signal_bounds', 'sine_omega']),
        ('ftdo.d3.assumption.as_printed', 'FTDO d3 under Assumption 1 as printed', 'fail',
         'max|d^(2)| = 10 <= L = 10 satisfies the printed assumption, but max|d^(1)| = 60 > lambda_1 L = 30: not converged within T = 75.4 s (estimate of d^(0): tail error 347 = 1.1e+03 x its tolerance)',
         ['assumption', 'run', 'signal_bounds', 'sine_omega']),
        ('ftdo.d3.assumption.as_needed', 'FTDO d3 under the corrected assumption', 'pass',
         'max|d^(1)| = 10 <= L = 10 (needed form): converged in 0.036 s',
         ['assumption', 'run', 'signal_bounds', 'sine_omega']),
    ]


def test_ftdo_checks_messages_and_unsimulated_gains():
    from heli_sym.verify.ftdo import assumption_checks, ftdo_checks

    good = {"lambda1": (4.0, 3.0, 3.0, 4.0), "L1": 10.0, "lambda2": (4.0, 4.0), "L2": 15.0,
            "lambda3": (3.0, 3.0), "L3": 10.0}
    with pytest.raises(ParameterError, match=r"^lambda2 needs 2 gains, got 3$"):
        ftdo_checks({**good, "lambda2": (4.0, 4.0, 1.0)})
    with pytest.raises(ParameterError, match=r"^FTDO gains miss 'L3'$"):
        ftdo_checks({k: v for k, v in good.items() if k != "L3"})
    bad = {**good, "L2": 0.0}
    conv = {c.id: c for c in ftdo_checks(bad)}["ftdo.d2.convergence"]
    assert (conv.status, conv.detail) == ("fail", "not simulated: gains or L not finite and > 0")
    assert conv.title == "FTDO d2 converges in simulation (explicit Euler, h = 0.001 s)" and "assumption" in conv.data
    ass = {c.id: c for c in assumption_checks(bad)}
    for kind in ("as_printed", "as_needed"):
        c = ass[f"ftdo.d2.assumption.{kind}"]
        assert (c.title, c.status, c.detail) == (f"FTDO d2 assumption ({kind})", "fail",
                                                 "not simulated: gains or L not finite and > 0")
    assert ass["ftdo.d1.assumption.as_needed"].status == "pass"  # the other observers still run
    assert {c.id: c for c in ftdo_checks(good, h=2e-3)}["ftdo.d3.convergence"].title.endswith("(explicit Euler, h = 0.002 s)")
