"""Closed-loop simulation: convergence, FTDO estimates, metrics, determinism, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from heli_sym import cli
from heli_sym.errors import HeliSymError, SimulationError
from heli_sym.sim.metrics import chattering_index, convergence_time, rms
from heli_sym.sim.loop import check_chunk, simulate
from heli_sym.sim.step import LOG_SLICES, N_LOG


@pytest.fixture(scope="module")
def hover_clean():
    return simulate("hover", "csmc", disturbance="none", duration=8, backend="c", progress=False)


@pytest.fixture(scope="module")
def hover_paper():
    return simulate("hover", "csmc", disturbance="paper", seed=3, duration=10, backend="c", progress=False)


@pytest.mark.needs_cc
def test_disturbance_free_hover_converges(hover_clean):
    assert hover_clean.metrics["backend"] == "c"  # the compiled chunk ran, not the VM
    e0 = np.abs(hover_clean.x[0, :3])
    eN = np.abs(hover_clean.x_final[:3])
    assert np.all(e0 > 0.4)  # it really started away from the origin
    assert np.all(eN < 1e-3)
    assert abs(hover_clean.x_final[8]) < 1e-3


@pytest.mark.needs_cc
def test_disturbance_free_maneuver_tracks_reference():
    r = simulate("maneuver", "csmc", disturbance="none", duration=16, backend="c", progress=False)
    e = r.x[:, :3] - r.P_r
    assert np.max(np.abs(e[0])) == pytest.approx(5.0)  # the 5 m altitude error at t = 0
    assert np.all(np.abs(e[-1]) < 5e-3)  # converged on the constant 12-20 s segment
    assert abs(r.x[-1, 8] - r.psi_r[-1]) < 1e-3


@pytest.mark.needs_cc
def test_ftdo_estimates_meet_truth_with_paper_disturbance(hover_paper):
    conv = hover_paper.metrics["ftdo_convergence"]
    for ch in ("d1_x", "d1_y", "d1_z", "d3"):
        assert conv[ch]["time"] is not None and conv[ch]["time"] < 5.0, (ch, conv[ch])
    # d_2's explicit-Euler estimate steps by lambda_1 L_2 h each sample: judge it at that resolution
    err = hover_paper.d_hat[:, 3:6] - hover_paper.d_true[:, 3:6]
    late = hover_paper.t > 5
    assert np.all(rms(err[late]) < 0.12)
    assert np.any(np.abs(hover_paper.d_true[:, 2]) > 0.05)  # there really was a disturbance to estimate
    assert np.all(np.abs(hover_paper.x_final[:3]) < 0.05)  # and tracking stays close


@pytest.mark.needs_cc
def test_paper_disturbance_moves_the_flight(hover_clean, hover_paper):
    n = len(hover_clean.t)
    assert not np.allclose(hover_clean.u[:n], hover_paper.u[:n])


def test_metrics_definitions_on_known_signals():
    h = 1e-3
    t = np.arange(0, 10, h)
    assert rms(3 * np.sin(2 * np.pi * t)) == pytest.approx(3 / np.sqrt(2), rel=1e-6)
    smooth = 0.1 * np.sin(2 * np.pi * 0.5 * t)
    square = 0.01 * np.sign(np.sin(2 * np.pi * 100 * t + 0.1))
    assert chattering_index(smooth, h) < 1e-4  # leakage of a non-periodic window only
    assert chattering_index(smooth + square, h) > 5e-3
    err = np.where(t < 2.5, 1.0, 1e-4)
    assert convergence_time(t, err, 1e-3) == pytest.approx(2.5, abs=h)
    assert convergence_time(t, np.ones_like(t), 1e-3) is None


@pytest.mark.needs_cc
def test_same_seed_same_result_different_seed_differs():
    a = simulate("hover", "csmc", seed=5, duration=1, backend="c", progress=False)
    b = simulate("hover", "csmc", seed=5, duration=1, backend="c", progress=False)
    c = simulate("hover", "csmc", seed=6, duration=1, backend="c", progress=False)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    strip = lambda m: {k: v for k, v in m.items() if k != "wall_s"}  # noqa: E731
    assert strip(a.metrics) == strip(b.metrics)
    assert not np.array_equal(a.u, c.u)
    assert a.metrics["backend"] == "c"


def test_backend_in_the_metrics_is_the_one_that_ran(monkeypatch):
    """``metrics["backend"]`` is read off the Function that ran, not copied from the request."""
    from heli_sym.sim import loop, step

    assert simulate("hover", "csmc", duration=0.1, backend="casadi", progress=False).metrics["backend"] == "casadi"
    # a "c" request whose chunk comes back as the VM Function must not be reported as compiled code
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    monkeypatch.setattr(loop.jit, "compile_source", lambda name, src, compiler=None, fallback=None: (fallback, None))
    monkeypatch.setattr(loop.jit, "find_compiler", lambda: "cc")
    assert simulate("hover", "csmc", duration=0.1, backend="auto", progress=False).metrics["backend"] == "casadi"
    # asked for by name, "c" that comes back as the VM is an error, not a flight of other code
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    with pytest.raises(HeliSymError, match="backend 'c' was asked for"):
        simulate("hover", "csmc", duration=0.1, backend="c", progress=False)


@pytest.mark.needs_cc
def test_printed_gains_stop_with_a_clear_message():
    with pytest.raises(SimulationError, match=r"run stopped at t = \d+\.\d+ s: .*(singular|exceeded|non-finite)"):
        simulate("hover", "csmc", gains="paper-printed", disturbance="none", duration=10, backend="c", progress=False)


def test_singular_thrust_is_named():
    S = np.zeros((5, 20))
    log = np.zeros((5, N_LOG))
    log[:, LOG_SLICES["guard"]] = [10.0, 1.0, 1.0]
    log[3, LOG_SLICES["guard"].start] = 0.0  # T_m hits 0 at the 4th sample
    with pytest.raises(SimulationError, match=r"t = 0\.003 s: the thrust T_m reached 0"):
        check_chunk(S, log, np.arange(5) * 1e-3)


@pytest.mark.parametrize("kwargs, match", [
    ({"controller": "pid"}, "unknown controller"),
    ({"disturbance": "storm"}, "unknown disturbance"),
    ({"duration": -1.0}, "duration"),
    ({"scenario": "mars"}, "not found"),
    ({"backend": "gpu"}, "unknown backend"),
])
def test_bad_arguments_raise_user_errors(kwargs, match):
    from heli_sym.errors import HeliSymError

    with pytest.raises(HeliSymError, match=match):
        simulate(**{"scenario": "hover", "duration": 0.1, **kwargs})


@pytest.mark.needs_cc
def test_duration_not_a_whole_number_of_chunks_is_judged_only_up_to_its_end():
    """The last chunk runs past the duration; what happens after the end must not stop the run."""
    # the printed (non-Hurwitz) surface first stops near t = 2.12 s on the disturbance-free hover
    r = simulate("hover", "csmc", gains="paper-printed", disturbance="none", duration=2.05, backend="c",
                 progress=False)
    assert r.t[-1] == pytest.approx(2.049) and r.x.shape[0] == 2050
    with pytest.raises(SimulationError):
        simulate("hover", "csmc", gains="paper-printed", disturbance="none", duration=2.5, backend="c",
                 progress=False)


def test_cli_simulate_json_and_outputs(tmp_path, capsys):
    rc = cli.main(["simulate", "--scenario", "hover", "--duration", "0.5", "--json", "-", "--out", str(tmp_path)])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("scenario", "controller", "gains", "disturbance", "seed", "duration", "rms_error", "rms_input",
                "chattering", "timing"):
        assert key in data
    assert "wall_s" not in data and data["timing"]["wall_s"] > 0  # the seconds apart from the results
    assert set(data["rms_error"]) == {"x", "y", "z", "psi"}
    assert data["scenario"] == "hover" and data["controller"] == "csmc" and data["duration"] == 0.5
    assert data["duration_requested"] == 0.5
    # the metrics file is the printed metrics; the arrays are the run those metrics describe
    assert json.loads((tmp_path / "hover_csmc.json").read_text()) == data
    arrays = np.load(tmp_path / "hover_csmc.npz")
    assert sorted(arrays.files) == sorted(["t", "x", "u", "sigma", "T_m", "d_true", "d_hat", "P_r", "psi_r",
                                           "memory", "x_final"])
    assert arrays["x"].shape == (500, 12) and arrays["u"].shape == (500, 4) and arrays["x_final"].shape == (12,)
    np.testing.assert_allclose(arrays["t"], np.arange(500) * 1e-3, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(arrays["x"])) and np.all(np.isfinite(arrays["u"]))
    for i, axis in enumerate("xyz"):  # the saved states reproduce the saved metric
        assert rms(arrays["x"][:, i] - arrays["P_r"][:, i]) == pytest.approx(data["rms_error"][axis], rel=1e-9)


@pytest.mark.parametrize("controller", ["csmc", "mpc"])
def test_the_metrics_record_the_duration_flown_and_the_one_asked(tmp_path, capsys, controller):
    # 0.0015 s flies 2 samples of 1 ms; the metrics said 0.0015 s
    rc = cli.main(["simulate", "--controller", controller, "--duration", "0.0015", "--backend", "casadi",
                   "--out", str(tmp_path)])
    assert rc == 0
    assert f"hover / {controller}  (0.002 s flown of 0.0015 s asked, " in capsys.readouterr().out
    data = json.loads((tmp_path / f"hover_{controller}.json").read_text())
    t = np.load(tmp_path / f"hover_{controller}.npz")["t"]
    assert (data["duration"], data["duration_requested"], t.size) == (0.002, 0.0015, 2)
    assert data["duration"] == pytest.approx(t[-1] + 1e-3, abs=1e-15)  # the last sample is held for one h


def test_cli_errors_are_one_line(capsys):
    assert cli.main(["simulate", "--scenario", "mars", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert cli.main(["simulate", "--gains", "paper-printed", "--disturbance", "none", "--duration", "10"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run stopped" in err


@pytest.mark.parametrize("progress", [None, False])
def test_a_flight_off_a_terminal_counts_its_seconds_every_few_seconds(progress, monkeypatch, capsys):
    """Off a terminal a long flight was silent to the end (the tqdm bar shows on a terminal only)."""
    from heli_sym import progress as prog

    monkeypatch.setattr(prog, "TICK_S", 0.01)
    simulate("hover", "csmc", duration=8.0, backend="casadi", progress=progress)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("heli-sym simulate hover/csmc: [")]
    if progress is None:
        assert lines and all("/8, " in ln for ln in lines), lines
        assert any(ln.endswith("chunks of 1 s flown done") for ln in lines), lines
    else:
        assert lines == []


@pytest.mark.parametrize("progress", [None, False])
def test_an_mpc_flight_off_a_terminal_counts_its_samples(progress, monkeypatch, capsys):
    """`simulate --controller mpc` of an hour was silent for 85 s: it now counts its MPC samples."""
    from heli_sym import progress as prog

    monkeypatch.setattr(prog, "TICK_S", 0.01)
    simulate("hover", "mpc", duration=1.0, disturbance="none", backend="casadi", progress=progress)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("heli-sym simulate hover/mpc: [")]
    if progress is None:
        assert lines and all("/20, " in ln for ln in lines), lines
        assert any(ln.endswith("MPC samples of 0.05 s done") for ln in lines), lines
    else:
        assert lines == []
