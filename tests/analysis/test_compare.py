"""Tests of heli_sym.analysis.compare: same plant and disturbance, paper tables, computed findings."""

from __future__ import annotations

import pytest

from heli_sym.analysis import compare as cmp
from heli_sym.errors import ConfigError, SimulationError

BACKEND = "c"
pytestmark = pytest.mark.needs_cc  # flights on the compiled backend: fail in CI without a compiler
SHORT = 3.0


@pytest.fixture(scope="module")
def maneuver():
    return cmp.compare("maneuver", duration=SHORT, backend=BACKEND, return_results=True)


@pytest.fixture(scope="module")
def hover():
    return cmp.compare("hover", duration=SHORT, backend=BACKEND, return_results=True)


def test_paper_tables_transcribed():
    assert cmp.PAPER_TABLE1["csmc"] == {"x": 0.0578, "y": 0.4651, "z": 0.0114, "psi": 0.0033}
    assert cmp.PAPER_TABLE1["endo-smc"]["y"] == 0.9403 and cmp.PAPER_TABLE1["smc"]["z"] == 0.5622
    assert cmp.PAPER_TABLE2["csmc"]["col"] == 0.0148 and cmp.PAPER_TABLE2["endo-smc"]["lat"] == 0.0159
    assert cmp.PAPER_TABLE2["smc"] == {"col": 0.0187, "lon": 0.0155, "lat": 0.0215, "ped": 0.0789}


@pytest.mark.parametrize("which", ["maneuver", "hover"])
def test_end_to_end_tables_hold_reproduction_and_paper(which, maneuver, hover):
    res, runs = {"maneuver": maneuver, "hover": hover}[which]
    assert res["scenario"] == which and res["seed"] == 0 and res["duration"] == SHORT
    assert list(res["controllers"]) == ["csmc", "endo-smc", "smc", *[n for n in res["controllers"]
                                                                     if n not in cmp.PAPER_ORDER]]
    assert set(runs) == set(res["controllers"])
    for key, table, paper, metric in (("table1", cmp._T1_COLS, cmp.PAPER_TABLE1, "rms_error"),
                                      ("table2", cmp._T2_COLS, cmp.PAPER_TABLE2, "rms_input")):
        rows = {r["controller"]: r for r in res[key]}
        for n in cmp.PAPER_ORDER:
            assert rows[n]["paper"] == paper[n]
            for c in table:
                assert rows[n]["reproduction"][c] == pytest.approx(runs[n].metrics[metric][c])
    # one disturbance realisation shared by every controller
    digests = {m["disturbance"]["parameters_sha256"] for m in res["controllers"].values()}
    assert len(digests) == 1
    assert res["paper_tables_apply"] is (which == "maneuver")
    # ratios to CSMC
    base = res["controllers"]["csmc"]
    for n, r in res["ratios"].items():
        for c in cmp._T1_COLS:
            assert r["rms_error"][c] == pytest.approx(res["controllers"][n]["rms_error"][c] / base["rms_error"][c])
    assert res["ratios"]["smc"]["paper_rms_error"]["x"] == pytest.approx(0.3614 / 0.0578)
    text = cmp.format_tables(res)
    for needle in ("Table 1", "Table 2", "Chattering", "Ratios to CSMC", "0.0578", "0.0789", "Findings"):
        assert needle in text


def test_hover_makes_no_table_findings(hover):
    res, _ = hover
    assert not [f for f in res["findings"] if f["kind"] in ("ordering", "magnitude")]


def test_findings_are_computed_from_the_numbers(maneuver, monkeypatch):
    res, _ = maneuver
    before = res["findings"]
    kinds = {f["kind"] for f in before}
    assert {"ordering", "magnitude"} <= kinds  # the 3 s run is far from the paper's 60 s tables
    for f in before:
        assert f["message"] and f["likely_causes"]
    # the z magnitude finding names the initial 5 m error (computed from x0 and z_r)
    z = [f for f in before if f["kind"] == "magnitude" and f["column"] == "z"]
    assert z and any("initial 5 m z error" in c for c in z[0]["likely_causes"])
    # chattering findings exactly where CSMC's index is not lower than a switching law's
    ch = res["chattering"]
    expected = {(c, o) for o in ("smc", "endo-smc") for c in ("col", "lon", "lat", "ped")
                if ch["csmc"][c] >= ch[o][c] and max(ch["csmc"][c], ch[o][c]) >= cmp.CHATTER_FLOOR}
    got = {(f["column"], f["controllers"][1]) for f in before if f["kind"] == "chattering"}
    assert got == expected
    # a paper that agrees with the reproduction leaves no table findings
    t1 = {n: dict(res["controllers"][n]["rms_error"]) for n in cmp.PAPER_ORDER}
    t2 = {n: dict(res["controllers"][n]["rms_input"]) for n in cmp.PAPER_ORDER}
    monkeypatch.setattr(cmp, "PAPER_TABLE1", t1)
    monkeypatch.setattr(cmp, "PAPER_TABLE2", t2)
    after = cmp.compare("maneuver", duration=SHORT, backend=BACKEND)["findings"]
    assert len(after) < len(before)
    assert not [f for f in after if f["kind"] in ("ordering", "magnitude")]
    assert len(after) == len(got)


def test_diverged_run_is_recorded_and_does_not_abort(monkeypatch):
    real = cmp.simulate

    def flaky(scenario, controller, **kw):
        if controller == "smc":
            raise SimulationError("run stopped at t = 1.000 s: |V| exceeded 300 m/s")
        return real(scenario, controller, **kw)

    monkeypatch.setattr(cmp, "simulate", flaky)
    res, runs = cmp.compare("hover", controllers=["csmc", "smc"], duration=1.0, backend=BACKEND,
                            return_results=True)
    assert res["controllers"]["smc"] == {"diverged": "run stopped at t = 1.000 s: |V| exceeded 300 m/s"}
    assert set(runs) == {"csmc"} and "rms_error" in res["controllers"]["csmc"]
    assert "diverged" in cmp.format_tables(res)


def test_bad_controller_selection():
    with pytest.raises(ConfigError, match="unknown controller"):
        cmp.compare("hover", controllers=["csmc", "nope"], duration=1.0, backend=BACKEND)
    with pytest.raises(ConfigError, match="repeats"):
        cmp.compare("hover", controllers=["csmc", "csmc"], duration=1.0, backend=BACKEND)
    with pytest.raises(ConfigError, match="repeats: csmc, csmc$"):
        cmp.compare("hover", controllers="csmc,CSMC", duration=1.0, backend=BACKEND)


def test_a_string_of_controllers_is_names_not_letters():
    """compare(controllers="csmc") failed as 'controller list has repeats: c, s, m, c'."""
    res = cmp.compare("hover", controllers="csmc", duration=0.05, backend=BACKEND)
    assert list(res["controllers"]) == ["csmc"]
    res = cmp.compare("hover", controllers=" smc, csmc", duration=0.05, backend=BACKEND)
    assert list(res["controllers"]) == ["smc", "csmc"]


def test_the_comparison_records_the_duration_flown_and_the_one_asked():
    res = cmp.compare("hover", controllers=["csmc"], duration=0.0015, backend="casadi", progress=False)
    assert (res["duration"], res["duration_requested"]) == (0.002, 0.0015)  # 2 samples of 1 ms
    assert res["controllers"]["csmc"]["duration"] == 0.002
