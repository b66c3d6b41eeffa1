"""NMPC baseline: hover stabilisation, failure handling, codegen agreement, checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from heli_sym import jit
from heli_sym.errors import ConfigError, SimulationError
from heli_sym.analysis.mpc_bench import codegen_agreement, hover_problems
from heli_sym.control.mpc.checks import mpc_checks
from heli_sym.control.mpc.options import MPCOptions
from heli_sym.control.mpc import rti
from heli_sym.control.mpc.rti import rti_step_function
from heli_sym.control.mpc.solver import NMPC
from heli_sym.params import HelicopterParams
from heli_sym.sim.mpc_loop import simulate_mpc


def _pos_err(res):
    return np.linalg.norm(res.x[:, 0:3] - res.P_r, axis=1)


def test_hover_without_disturbance_is_stabilised():
    res = simulate_mpc("hover", disturbance="none", duration=5.0)
    e = _pos_err(res)
    assert res.x.shape == (5000, 12) and res.u.shape == (5000, 4)
    assert e[0] > 1.0
    # error shrinks second by second and ends well below 0.2 m
    per_second = e[::1000]
    assert np.all(np.diff(per_second) < 0)
    assert e[-1] < 0.2
    m = res.metrics["mpc"]
    assert m["failures"] == 0 and m["n_solves"] == 100
    assert m["solve_ms"]["median"] > 0 and m["sqp_iterations"]["max"] >= 1
    assert np.all(np.abs(res.u) <= np.array(MPCOptions().u_upper) + 1e-12)
    # u is held (ZOH) over each 50 ms sample
    assert np.all(res.u[1:50] == res.u[0])


def test_offset_free_hover_with_paper_disturbance_estimates():
    res = simulate_mpc("hover", duration=3.0, offset_free=True)
    assert res.controller == "mpc-of"
    assert np.any(res.d_hat != 0)
    assert _pos_err(res)[-1] < _pos_err(res)[0]


def test_solver_failure_keeps_last_input_and_is_counted(monkeypatch):
    calls = {"n": 0}
    original = NMPC.call

    def flaky(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 6 and calls["n"] % 3 == 0:
            raise RuntimeError("forced solver failure")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(NMPC, "call", flaky)
    res = simulate_mpc("hover", disturbance="none", duration=1.0)
    m = res.metrics["mpc"]
    assert m["failures"] > 0
    assert any("forced solver failure" in s for s in m["failure_statuses"])
    # calls 1-6 are the RTI warm-up of sample 0; call 9 (sample 3) fails and repeats sample 2's input
    assert np.array_equal(res.u[150], res.u[100])
    assert not np.array_equal(res.u[100], res.u[50])
    assert np.all(np.isfinite(res.x))


def test_non_finite_solution_is_a_failure(monkeypatch):
    original = NMPC.call

    def nan_solution(self, *args, **kwargs):
        sol = original(self, *args, **kwargs)
        sol["x"] = sol["x"] * np.nan
        return sol

    monkeypatch.setattr(NMPC, "call", nan_solution)
    res = simulate_mpc("hover", disturbance="none", duration=0.2)
    assert res.metrics["mpc"]["failures"] == res.metrics["mpc"]["n_solves"] == 4
    assert np.all(res.u == 0.0)  # never a valid input: the trim is kept


@pytest.mark.needs_cc
def test_generated_solver_matches_vm(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    out = codegen_agreement(MPCOptions(horizon_s=0.25), n=3)
    assert out["backends"] == {"vm": "casadi", "compiled": "c"}  # the generated solver really ran
    assert out["max_abs_diff"] < 1e-9
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".sha256", ".so"]  # built into the private cache


def test_default_checks_pass():
    checks = mpc_checks()
    assert checks and all(c.status == "pass" for c in checks), [c.to_dict() for c in checks if c.status != "pass"]


@pytest.mark.parametrize("change, failing", [
    ({"R": (0.0, 1.0, 1.0, 1.0)}, "mpc.weights.R"),
    ({"Q_position": (-1.0, 1.0, 1.0)}, "mpc.weights.Q"),
    ({"terminal_factor": 0.0}, "mpc.weights.terminal"),
    ({"horizon_s": 1.52}, "mpc.horizon.samples"),
    ({"horizon_s": 0.5}, "mpc.horizon.time_constant"),
    ({"dt": 0.0505, "horizon_s": 1.515}, "mpc.dt.multiple_of_h"),
    ({"dt": 0.06, "horizon_s": 1.8}, "mpc.dt.rk4_stability"),
    ({"u_lower": (0.05, -0.2, -0.2, -0.4)}, "mpc.bounds.trim"),
])
def test_checks_can_fail(change, failing):
    o = dataclasses.replace(MPCOptions(), **change)
    status = {c.id: c.status for c in mpc_checks(o)}
    assert status[failing] == "fail"
    others = [k for k, v in status.items() if v == "fail" and k != failing]
    assert not others, others


def test_blocking_check_failure_stops_simulation():
    with pytest.raises(ConfigError, match="input weight R"):
        simulate_mpc("hover", duration=0.1, options=MPCOptions(R=(0.0, 1.0, 1.0, 1.0)))


@pytest.mark.parametrize("kwargs, field", [
    ({"mode": "fast"}, "mode"),
    ({"R": (1.0, 1.0)}, "R"),
    ({"dt": -0.05}, "dt"),
    ({"max_iter": 1.5}, "max_iter"),
    ({"observer_gain": 2.0}, "observer_gain"),
    ({"u_lower": (0.3, -0.2, -0.2, -0.4), "u_upper": (0.3, 0.2, 0.2, 0.4)}, "u_lower"),
    ({"Q_rate": (1.0, float("nan"), 1.0)}, "Q_rate"),
    ({"rti_solver": "osqp"}, "rti_solver"),
])
def test_options_validation_names_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        MPCOptions(**kwargs)


SHORT = MPCOptions(horizon_s=0.25)  # N = 5: small solvers, quick to build and compile


def _nmpc(kind, backend="casadi"):
    return NMPC(dataclasses.replace(SHORT, rti_solver=kind), HelicopterParams(), backend)


def test_one_qp_rti_step_is_the_sqpmethod_step():
    new, old, hp = _nmpc("qrqp"), _nmpc("sqpmethod"), _nmpc("hpipm")
    assert (new.kind, old.kind, hp.kind) == ("qrqp", "sqpmethod", "hpipm")
    assert new.solver_vm.name().startswith("mpc_rtiqrqp_N5_") and old.solver_vm.is_a("Nlpsol", True)
    assert "lbx" not in new.solver_vm.name_in()  # bounds are constants of the step
    rng = np.random.default_rng(3)
    for w0, p in hover_problems(old, 4, seed=1):
        lx, lg = rng.normal(size=old.nw) * 1e-2, rng.normal(size=old.ng) * 1e-2  # warm-start duals
        a, b, c = old.call(w0, p, lx, lg), new.call(w0, p, lx, lg), hp.call(w0, p, lx, lg)
        assert np.max(np.abs(a["x"] - w0)) > 1e-3  # the step moved the guess
        np.testing.assert_allclose(b["x"], a["x"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(b["lam_g"], a["lam_g"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(new.input_of(c["x"]), new.input_of(a["x"]), rtol=0, atol=1e-7)


def test_one_qp_rti_step_flies_the_sqpmethod_closed_loop():
    runs = {k: simulate_mpc("hover", duration=1.0, options=dataclasses.replace(SHORT, rti_solver=k))
            for k in ("qrqp", "sqpmethod")}
    np.testing.assert_allclose(runs["qrqp"].u, runs["sqpmethod"].u, rtol=0, atol=1e-12)
    assert runs["qrqp"].metrics["mpc"]["failures"] == 0
    assert runs["qrqp"].metrics["mpc"]["sqp_iterations"]["max"] == SHORT.rti_warmup + 1


@pytest.mark.needs_cc
def test_one_qp_rti_step_runs_compiled(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    cc, old = _nmpc("qrqp", "c"), _nmpc("sqpmethod")
    assert jit.backend_of(cc.solver) == "c"  # the generated step really runs
    for w0, p in hover_problems(old, 3):
        z = np.zeros
        a, b = old.call(w0, p, z(old.nw), z(old.ng)), cc.call(w0, p, z(cc.nw), z(cc.ng))
        np.testing.assert_allclose(cc.input_of(b["x"]), old.input_of(a["x"]), rtol=0, atol=1e-10)
    assert [p.name for p in tmp_path.glob("*.so")][0].startswith("mpc_rtiqrqp_N5_")


def test_bad_rti_solver_choices_are_refused():
    with pytest.raises(ConfigError, match="hpipm.*VM only.*qrqp"):
        _nmpc("hpipm", "c")
    old = _nmpc("sqpmethod")
    with pytest.raises(ValueError, match="choose one of qrqp, qrqp-condensed, hpipm"):
        rti_step_function(old.nlp, old.F, old.hess_diag, old.lbx, old.ubx, old.N, "x", qp="osqp")
    with pytest.raises(ConfigError, match="rti_solver: choose one of qrqp, qrqp-condensed, hpipm, sqpmethod"):
        MPCOptions(rti_solver="condensed")


def _saturating_problems(mpc, n, seed):
    """Hover problems far enough from the reference that input bounds are active (and some not)."""
    out = []
    for i, (w0, p) in enumerate(hover_problems(mpc, n, seed)):
        p = p.copy()
        # the offset from the reference position scaled: near it (no bound active), as drawn, 10x (several active)
        p[0:12] = p[12:24] + (p[0:12] - p[12:24]) * (0.01, 1.0, 10.0)[i % 3]
        w0 = w0.copy()
        w0[0:3] = p[0:3]
        out.append((w0, p))
    return out


@pytest.mark.parametrize("pdas_iterations", [rti.PDAS_ITERATIONS, 0])  # 0: every QP goes to the qrqp fallback
def test_condensed_rti_step_is_the_sparse_step(monkeypatch, pdas_iterations):
    monkeypatch.setattr(rti, "PDAS_ITERATIONS", pdas_iterations)
    sparse, cond = _nmpc("qrqp"), _nmpc("qrqp-condensed")
    assert cond.solver_vm.name().startswith("mpc_rtiqrqpcondensed_N5_")
    rng = np.random.default_rng(7)
    n_active = []
    for w0, p in _saturating_problems(sparse, 6, seed=2):
        # random warm starts: perturbed primal guess and duals (state bounds are infinite: no state lam_x)
        w0 = w0 + rng.normal(size=sparse.nw) * 1e-2
        lx, lg = rng.normal(size=sparse.nw) * 1e-2, rng.normal(size=sparse.ng) * 1e-2
        for k in range(sparse.N + 1):
            lx[k * 16:k * 16 + 12] = 0.0
        # the QP's solution is unique: the sparse reference solved from zero duals (with these random duals
        # qrqp on the sparse KKT system can stop early on an infeasible iterate; the condensed step does not)
        a, b = sparse.call(w0, p, 0 * lx, 0 * lg), cond.call(w0, p, lx, lg)
        assert np.all(a["x"] >= sparse.lbx - 1e-12) and np.all(a["x"] <= sparse.ubx + 1e-12)
        n_active.append(int(np.sum(np.abs(a["lam_x"]) > 1e-8)))
        np.testing.assert_allclose(cond.input_of(b["x"]), sparse.input_of(a["x"]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(b["x"], a["x"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(b["lam_x"], a["lam_x"], rtol=0, atol=1e-8)
        np.testing.assert_allclose(b["lam_g"], a["lam_g"], rtol=0, atol=1e-8)
    assert min(n_active) == 0 and max(n_active) >= 3  # the active-set logic was exercised, not only the unconstrained solve


# maneuver: 0.25 s, because at its sample 5 (with N = 5) qrqp on the sparse KKT system returns an iterate 0.05 rad
# outside the input box (silently: error_on_fail is off); the condensed step's solution there satisfies the bounds
@pytest.mark.parametrize("scenario, duration", [("hover", 1.0), ("maneuver", 0.25)])
def test_condensed_rti_step_flies_the_sparse_closed_loop(scenario, duration):
    runs = {k: simulate_mpc(scenario, duration=duration, options=dataclasses.replace(SHORT, rti_solver=k))
            for k in ("qrqp", "qrqp-condensed")}
    np.testing.assert_allclose(runs["qrqp-condensed"].u, runs["qrqp"].u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs["qrqp-condensed"].x, runs["qrqp"].x, rtol=0, atol=1e-9)
    assert runs["qrqp-condensed"].metrics["mpc"]["failures"] == 0
    assert np.max(np.abs(runs["qrqp"].u)) > 1e-3  # the controller did something


def test_condensed_rti_step_keeps_the_input_box_on_the_maneuver():
    res = simulate_mpc("maneuver", duration=1.0, options=dataclasses.replace(SHORT, rti_solver="qrqp-condensed"))
    assert np.any(np.abs(res.u) == np.array(SHORT.u_upper))  # a bound is active ...
    assert np.all(res.u <= np.array(SHORT.u_upper) + 1e-12) and np.all(res.u >= np.array(SHORT.u_lower) - 1e-12)


@pytest.mark.needs_cc
def test_condensed_rti_step_runs_compiled(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    cc, sparse = _nmpc("qrqp-condensed", "c"), _nmpc("qrqp")
    assert jit.backend_of(cc.solver) == "c"  # the generated condensed step really runs
    for w0, p in _saturating_problems(sparse, 4, seed=3):
        z = np.zeros
        a, b = sparse.call(w0, p, z(sparse.nw), z(sparse.ng)), cc.call(w0, p, z(cc.nw), z(cc.ng))
        np.testing.assert_allclose(cc.input_of(b["x"]), sparse.input_of(a["x"]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(b["lam_g"], a["lam_g"], rtol=0, atol=1e-8)
    assert [p.name for p in tmp_path.glob("*.so")][0].startswith("mpc_rtiqrqpcondensed_N5_")


@pytest.mark.needs_cc
def test_rti_solver_comparison_measures_in_c_only_the_solvers_asked_for():
    from heli_sym.analysis.mpc_bench import rti_solver_comparison

    o = MPCOptions(horizon_s=0.2)  # N = 4
    res = rti_solver_comparison(n=3, options=o, c_solvers=("qrqp-condensed",))
    assert res["sqpmethod"]["c"] is None and res["qrqp"]["c"] is None  # VM only: not compiled
    assert res["sqpmethod"]["vm"]["median_ms"] > 0
    cond = res["qrqp-condensed"]
    assert cond["c"]["ran"] == "c" and cond["c_over_vm"] > 0
    # the C step is compared with the sqpmethod step on the VM, as the VM step is
    du = cond["max_abs_du_vs_sqpmethod"]
    assert du["c"] == pytest.approx(du["vm"], abs=1e-6)
    for bad in (("osqp",), "osqp"):  # a bare name is one solver, not its letters
        with pytest.raises(ValueError, match="unknown RTI solver 'osqp'"):
            rti_solver_comparison(n=2, options=o, c_solvers=bad)


@pytest.mark.needs_cc
def test_the_solver_source_is_the_library_a_compiled_nmpc_loads(tmp_path, monkeypatch):
    """What the report compiles ahead (mpc_solver_source) is exactly what simulate_mpc's solver loads."""
    from heli_sym.control.mpc import solver as mpc_solver
    from heli_sym.params import load_gains
    from heli_sym.sim.mpc_loop import mpc_solver_source

    cache = tmp_path / "cache"
    monkeypatch.setenv("HELI_SYM_CACHE", str(cache))
    monkeypatch.setattr(mpc_solver, "SOLVER_MEMO", {})
    gains = tmp_path / "short.toml"
    gains.write_text('base = "default"\n[mpc]\nhorizon_s = 0.2\n')  # N = 4: a small solver to compile
    name, src = mpc_solver_source(str(gains))
    so = jit.build_source(name, src)
    built = so.stat().st_mtime_ns
    gs = load_gains(str(gains))
    nm = mpc_solver.get_nmpc(MPCOptions.from_gains(gs.mpc), gs.helicopter, "c")
    assert jit.backend_of(nm.solver) == "c" and nm.solver.name() == name
    assert "_N4_" in name and sorted(p.name for p in cache.glob("*.so")) == [so.name]  # loaded, not compiled again
    assert so.stat().st_mtime_ns == built


def test_an_mpc_flight_stops_on_the_closed_loop_s_bounds_naming_the_one_exceeded():
    """The NMPC's loop stopped only on |P| > 1e4 or a non-finite state, under its own wording (review)."""
    from heli_sym.sim.scenario import load_scenario

    hover = load_scenario("hover")
    x0 = list(hover.x0)
    x0[0], x0[3] = 9999.0, 299.0  # within the bounds, flying out of them at once
    sc = dataclasses.replace(hover, x0=tuple(x0))
    with pytest.raises(SimulationError, match=r"run stopped at t = 0\.\d+ s: the MPC flight diverged "
                                              r"\(\|P\| exceeded 10000 m\)"):
        simulate_mpc(sc, disturbance="none", duration=5.0)


def test_the_state_bounds_name_the_first_rule_a_state_breaks():
    from heli_sym.sim.scenario import BOUNDS, state_faults

    x = np.zeros((4, 12))
    x[1, 4] = BOUNDS["velocity"] * 1.01
    x[2, 10] = -BOUNDS["rate"] * 1.01
    x[3, 7] = np.nan
    hit = {what.split(" ")[0] if "non-finite" not in what else "nan": list(np.nonzero(mask)[0])
           for mask, what in state_faults(x)}
    assert hit == {"nan": [3], "|P|": [], "|V|": [1], "|Omega|": [2]}


def test_within_bounds_agrees_with_the_rules_it_stands_in_for():
    from heli_sym.sim.scenario import BOUNDS, state_faults, within_bounds

    rng = np.random.default_rng(1)
    for _ in range(200):
        x = rng.normal(size=(3, 12)) * rng.choice([1.0, 100.0, 1e4, 1e5], size=12)
        if rng.random() < 0.1:
            x[rng.integers(3), rng.integers(12)] = rng.choice([np.nan, np.inf])
        assert within_bounds(x) == (not any(m.any() for m, _ in state_faults(x)))
    x = np.zeros((1, 12))
    x[0, 6:9] = 1e6  # attitude angles are not bounded
    x[0, 3] = BOUNDS["velocity"]  # at the bound is within it
    assert within_bounds(x)
