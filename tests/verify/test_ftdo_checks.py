"""heli_sym.verify.ftdo's aggregation on a stand-in simulator: what is simulated with which arguments, and the texts.

``simulate_error`` is replaced by a recorder returning chosen outcomes, so each check's logic -- the
arguments of every run (orders, gains, the sine frequencies of Assumption 1, the Lipschitz factors),
the statuses and the detail texts of both outcomes -- is tested in milliseconds (the real simulations
are tested in test_conditions_ftdo.py).  Used by the mutation run of ``ftdo.py``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from heli_sym.errors import ParameterError
from heli_sym.verify import ftdo as F

GOOD = {"lambda1": (4.0, 3.0, 3.0, 5.0), "L1": 10.0, "lambda2": (4.0, 4.0), "L2": 15.0,
        "lambda3": (3.0, 2.5), "L3": 8.0}


@pytest.fixture
def sim(monkeypatch):
    rec = SimpleNamespace(calls=[], converge=lambda kw: True, tol=lambda order: tuple(0.5 * (i + 1) for i in range(order + 1)))

    def fake(order, lam, L, h=1e-3, disturbance="worst", sine_omega=None, lipschitz_factor=1.0):
        kw = {"order": order, "lam": tuple(lam), "L": L, "h": h, "disturbance": disturbance,
              "sine_omega": sine_omega, "lipschitz_factor": lipschitz_factor}
        rec.calls.append(kw)
        ok = rec.converge(kw)
        tol = rec.tol(order)
        return SimpleNamespace(converged=ok, t_conv=0.25 * order if ok else None, T=12.5, tolerances=tol,
                               tail_max_errors=tuple(3.0 * t for t in tol), to_dict=lambda: {"kw": kw})
    monkeypatch.setattr(F, "simulate_error", fake)
    return rec


def test_convergence_runs_and_texts(sim):
    cs = {c.id: c for c in F.ftdo_checks(GOOD, h=2e-3)}
    assert [(k["order"], k["lam"], k["L"], k["h"], k["disturbance"]) for k in sim.calls] == [
        (3, GOOD["lambda1"], 10.0, 2e-3, "worst"), (3, GOOD["lambda1"], 10.0, 2e-3, "adversarial"),
        (1, GOOD["lambda2"], 15.0, 2e-3, "worst"), (1, GOOD["lambda2"], 15.0, 2e-3, "adversarial"),
        (1, GOOD["lambda3"], 8.0, 2e-3, "worst"), (1, GOOD["lambda3"], 8.0, 2e-3, "adversarial")]
    c = cs["ftdo.d1.convergence"]
    assert (c.title, c.status) == ("FTDO d1 converges in simulation (explicit Euler, h = 0.002 s)", "pass")
    assert c.detail == "periodic bang-bang |d^(3)| = L: 0.750 s; adversarial: 0.750 s (tol = 0.5, 1, 1.5, 2)"
    assert set(c.data) == {"runs", "assumption"} and set(c.data["runs"]) == {"worst", "adversarial"}
    assert c.data["runs"]["adversarial"]["kw"]["disturbance"] == "adversarial"
    assert c.data["assumption"] == F._ASSUMPTION_NOTE["d1"]
    assert [k for k in cs] == ["ftdo.d1.positive", "ftdo.d1.family", "ftdo.d1.convergence", "ftdo.d2.positive",
                               "ftdo.d2.family", "ftdo.d2.supertwisting", "ftdo.d2.convergence", "ftdo.d3.positive",
                               "ftdo.d3.family", "ftdo.d3.supertwisting", "ftdo.d3.convergence"]
    sim.converge = lambda kw: kw["disturbance"] != "adversarial"
    c = {c.id: c for c in F.ftdo_checks(GOOD)}["ftdo.d2.convergence"]
    assert c.status == "fail"
    assert c.detail == ("periodic bang-bang |d^(1)| = L: 0.250 s; adversarial: not converged within T = 12.5 s "
                        "(tol = 0.5, 1)")
    sim.converge = lambda kw: kw["disturbance"] != "worst"
    assert {c.id: c for c in F.ftdo_checks(GOOD)}["ftdo.d3.convergence"].status == "fail"


def test_assumption_runs_bounds_and_texts(sim):
    sim.converge = lambda kw: kw["sine_omega"] == 1.0  # as printed: not converged; as needed: converged
    cs = {c.id: c for c in F.assumption_checks(GOOD, h=5e-4)}
    sines = [(k["order"], k["L"], k["h"], k["disturbance"], k["sine_omega"], k["lipschitz_factor"]) for k in sim.calls]
    # as printed: w = 1 / (2 lambda_n), factor 1/w; as needed: w = 1, factor 1
    assert sines == [(3, 10.0, 5e-4, "sine", 0.1, 10.0), (3, 10.0, 5e-4, "sine", 1.0, 1.0),
                     (1, 15.0, 5e-4, "sine", 0.125, 8.0), (1, 15.0, 5e-4, "sine", 1.0, 1.0),
                     (1, 8.0, 5e-4, "sine", 0.2, 5.0), (1, 8.0, 5e-4, "sine", 1.0, 1.0)]
    p = cs["ftdo.d1.assumption.as_printed"]
    assert (p.title, p.status) == ("FTDO d1 under Assumption 1 as printed", "fail")
    # A = (1/w) L / w^3 = 10 * 10 / 1e-3 = 1e5; max|d^3| = A w^3 = 100; max|d^4| = A w^4 = 10
    assert p.data["signal_bounds"] == pytest.approx({"amplitude": 1e5, "max|d^(3)|": 100.0, "max|d^(4)|": 10.0})
    assert p.data["sine_omega"] == 0.1 and p.data["assumption"] == F._ASSUMPTION_NOTE["d1"]
    assert p.data["run"]["kw"]["sine_omega"] == 0.1
    assert p.detail == ("max|d^(4)| = 10 <= L = 10 satisfies the printed assumption, but max|d^(3)| = 100 > "
                        "lambda_3 L = 50: not converged within T = 12.5 s (estimate of d^(2): tail error 6 = 3 x "
                        "its tolerance)")
    n = cs["ftdo.d2.assumption.as_needed"]
    assert (n.title, n.status) == ("FTDO d2 under the corrected assumption", "pass")
    assert n.data["signal_bounds"] == pytest.approx({"amplitude": 15.0, "max|d^(1)|": 15.0, "max|d^(2)|": 15.0})
    assert n.data["sine_omega"] == 1.0 and n.data["run"]["kw"]["sine_omega"] == 1.0
    assert n.detail == "max|d^(1)| = 15 <= L = 15 (needed form): converged in 0.250 s"
    sim.converge = lambda kw: kw["sine_omega"] != 1.0  # the other way round
    cs = {c.id: c for c in F.assumption_checks(GOOD)}
    p, n = cs["ftdo.d3.assumption.as_printed"], cs["ftdo.d3.assumption.as_needed"]
    assert (p.status, n.status) == ("pass", "fail")
    assert p.detail == ("finding NOT reproduced: with max|d^(2)| = 8 <= L = 8 (as printed) and max|d^(1)| = 40 "
                        "the observer still converged (t = 0.250 s)")
    assert n.detail == "max|d^(1)| = 8 <= L = 8 (needed form): not converged within T = 12.5 s"
    assert list(cs) == [f"ftdo.d{i}.assumption.{k}" for i in (1, 2, 3) for k in ("as_printed", "as_needed")]


def test_unsimulated_gains_and_gain_sources(sim):
    bad = {**GOOD, "lambda3": (3.0, -1.0)}
    cs = {c.id: c for c in F.ftdo_checks(bad)}
    c = cs["ftdo.d3.convergence"]
    assert (c.status, c.detail, c.data) == ("fail", "not simulated: gains or L not finite and > 0",
                                            {"assumption": F._ASSUMPTION_NOTE["d3"]})
    assert all(k["lam"] != bad["lambda3"] for k in sim.calls)  # never simulated
    ass = {c.id: c for c in F.assumption_checks(bad)}
    for kind in ("as_printed", "as_needed"):
        c = ass[f"ftdo.d3.assumption.{kind}"]
        assert (c.title, c.status, c.detail, c.data) == (
            f"FTDO d3 assumption ({kind})", "fail", "not simulated: gains or L not finite and > 0",
            {"assumption": F._ASSUMPTION_NOTE["d3"]})
    # an object with attributes, the printed gains by default, and the messages
    obj = SimpleNamespace(**GOOD)
    assert [c.id for c in F.ftdo_checks(obj)] == [c.id for c in F.ftdo_checks(GOOD)]
    sim.calls.clear()
    F.ftdo_checks()
    assert sim.calls[0]["lam"] == tuple(F.PRINTED_GAINS["lambda1"]) and sim.calls[0]["L"] == F.PRINTED_GAINS["L1"]
    with pytest.raises(F.ParameterError, match=r"^FTDO gains miss 'lambda2'$"):
        F.ftdo_checks(SimpleNamespace(**{k: v for k, v in GOOD.items() if k != "lambda2"}))
    with pytest.raises(F.ParameterError, match=r"^lambda1 needs 4 gains, got 2$"):
        F.ftdo_checks({**GOOD, "lambda1": (1.0, 2.0)})
    assert F._read_gains({**GOOD, "L1": 3})["L1"] == 3.0 and F._read_gains(GOOD)["lambda2"] == (4.0, 4.0)


def test_assumption_notes_name_what_is_needed():
    assert F._ASSUMPTION_NOTE == {'d1': {'needed': "|d_1'''| <= L1 (d_1'' Lipschitz with L1), from the last line of (26)", 'paper_states': 'd_1^(3) has Lipschitz constant L1 (i.e. |d_1^(4)| <= L1)'}, 'd2': {'needed': "|d_2'| <= L2 (d_2 Lipschitz with L2)", 'paper_states': "d_2' has Lipschitz constant L2 (i.e. |d_2''| <= L2)"}, 'd3': {'needed': "|d_3'| <= L3 (d_3 Lipschitz with L3)", 'paper_states': "d_3' has Lipschitz constant L3 (i.e. |d_3''| <= L3)"}}


def test_defaults_and_later_observers_after_unsimulated_ones(sim):
    F.ftdo_checks(GOOD)
    F.assumption_checks(GOOD)
    assert {k["h"] for k in sim.calls} == {1e-3}  # the controller's sample time by default
    bad = {**GOOD, "L1": float("nan")}  # the first observer cannot be simulated: the others still are
    sim.calls.clear()
    ids = [c.id for c in F.ftdo_checks(bad)]
    assert "ftdo.d2.convergence" in ids and "ftdo.d3.convergence" in ids
    ass = [c.id for c in F.assumption_checks(bad)]
    assert ass == [f"ftdo.d{i}.assumption.{k}" for i in (1, 2, 3) for k in ("as_printed", "as_needed")]
    assert {k["order"] for k in sim.calls} == {1}
    n = {c.id: c for c in F.assumption_checks(GOOD)}["ftdo.d2.assumption.as_needed"]
    assert set(n.data) == {"assumption", "sine_omega", "signal_bounds", "run"}


def test_static_checks_are_ftdo_checks_without_the_simulations(sim):
    bad = {**GOOD, "lambda2": (4.0, 0.0), "lambda3": (1.0, 3.0)}
    full = [c for c in F.ftdo_checks(bad) if not c.id.endswith(".convergence")]
    static = F.ftdo_static_checks(bad)
    assert [c.to_dict() for c in static] == [c.to_dict() for c in full]
    assert [c.id for c in static if c.status == "fail"] == [
        "ftdo.d2.positive", "ftdo.d2.family", "ftdo.d2.supertwisting", "ftdo.d3.supertwisting"]
    sim.calls.clear()
    F.ftdo_static_checks(GOOD)
    assert sim.calls == []  # nothing simulated
    with pytest.raises(ParameterError, match=r"lambda2 needs 2 gains, got 3"):
        F.ftdo_static_checks({**GOOD, "lambda2": (1.0, 2.0, 3.0)})


def test_levants_own_gains_failing_the_sufficient_condition_are_a_warning_not_a_failure(sim):
    """Levant 2003's (1.5, 1.1) fails Levant 1998's sufficient condition, yet converges by his result."""
    lev = {**GOOD, "lambda2": (1.5, 1.1), "lambda3": (3.0, 1.1), "L2": 15.0}  # d3: 9 < 84, in no family
    by_id = {c.id: c for c in F.ftdo_static_checks(lev)}
    assert by_id["ftdo.d2.family"].status == "pass"
    st = by_id["ftdo.d2.supertwisting"]
    assert st.status == "warn" and "family levant2003" in st.detail and "sufficient, not necessary" in st.detail
    assert st.data["satisfied"] is False  # the numbers still say what the condition gives
    assert by_id["ftdo.d3.family"].status != "pass" and by_id["ftdo.d3.supertwisting"].status == "fail"


def test_observer_gains_text_names_the_gain_file_fields():
    assert F.observer_gains_text("ftdo.d1.positive", GOOD) == "ftdo.lambda1 = [4, 3, 3, 5], ftdo.L1 = 10"
    assert F.observer_gains_text("ftdo.d3.supertwisting", GOOD) == "ftdo.lambda3 = [3, 2.5], ftdo.L3 = 8"
    for other in ("csmc.alpha1", "ftdo.d4.positive", "ftdo.d1", "hurwitz.position.x"):
        assert F.observer_gains_text(other, GOOD) == ""


def test_runs_beyond_the_step_limit_or_the_nyquist_frequency_are_warnings_not_flown(sim):
    """lambda_3 = 1000 flew 25 million steps (111 s, 1.9 GB) and 1e6 asked for 749 GiB; 1e-300 overflowed."""
    huge = {**GOOD, "lambda1": (1.0, 1.0, 1.0, 1e6), "lambda2": (4.0, 1000.0), "lambda3": (3.0, 1e-300)}
    cs = {c.id: c for c in F.assumption_checks(huge)}
    flown = [(k["order"], k["sine_omega"]) for k in sim.calls]
    assert flown == [(3, 1.0), (1, 1.0), (1, 1.0)]  # only the corrected assumption's w = 1 rad/s
    p = cs["ftdo.d1.assumption.as_printed"]
    assert (p.title, p.status) == ("FTDO d1 under Assumption 1 as printed", "warn")
    assert p.detail == ("not simulated: T = 2.51e+07 s at h = 0.001 s is 2.51e+10 steps and 8.04e+05 MB of error "
                        "history, more than the 1e+06 steps a simulation may take (the printed assumption's sine, "
                        "w = 1/(2 lambda_3), two periods)")
    assert p.data == {"assumption": F._ASSUMPTION_NOTE["d1"], "sine_omega": 5e-7}
    assert cs["ftdo.d2.assumption.as_printed"].status == "warn"  # 8 pi 1000 s: 2.5e7 steps
    q = cs["ftdo.d3.assumption.as_printed"]
    assert q.status == "warn" and q.detail.startswith(
        "not simulated: w = 5e+299 rad/s is not below the Nyquist frequency pi/h = 3142 rad/s of the step h = 0.001 s")
    assert all(cs[f"ftdo.d{i}.assumption.as_needed"].status == "pass" for i in (1, 2, 3))
    # the limit itself: 8 pi lambda_n s at h fit in MAX_SIM_STEPS steps
    limit = F.MAX_SIM_STEPS * 1e-3 / (8 * math.pi)
    sim.calls.clear()
    ok = {c.id: c for c in F.assumption_checks({**GOOD, "lambda1": (4.0, 3.0, 3.0, 0.999 * limit)})}
    assert ok["ftdo.d1.assumption.as_printed"].status == "pass" and len(sim.calls) == 6  # flown
    # a step too fine for the convergence runs' 20 s: the same warning, nothing flown
    sim.calls.clear()
    c = {c.id: c for c in F.ftdo_checks(GOOD, h=1e-5)}["ftdo.d2.convergence"]
    assert (c.status, c.detail) == ("warn", "not simulated: T = 20 s at h = 1e-05 s is 2e+06 steps and 32 MB of "
                                    "error history, more than the 1e+06 steps a simulation may take")
    assert sim.calls == []


def test_a_tolerance_that_underflows_to_zero_is_named_not_divided_by(sim):
    """L = 5e-324 made the band L h^(1/(n+1)) 0: a ZeroDivisionError in the as-printed detail."""
    sim.converge = lambda kw: False
    sim.tol = lambda order: (0.0,) * (order + 1)
    p = {c.id: c for c in F.assumption_checks({**GOOD, "L2": 5e-324})}["ftdo.d2.assumption.as_printed"]
    assert p.status == "fail" and p.detail.endswith(
        "(estimate of d^(0): tail error 0, its tolerance L h^(1/(n+1)) underflowing to 0)")
