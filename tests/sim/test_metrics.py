"""heli_sym.sim.metrics against hand-computed values (fast: no simulation; the mutation run uses it)."""

from __future__ import annotations

import numpy as np
import pytest

from heli_sym.sim import metrics as M


def test_rms_on_known_values_and_axes():
    a = np.array([[3.0, 0.0], [4.0, 2.0]])
    np.testing.assert_allclose(M.rms(a), [np.sqrt(12.5), np.sqrt(2.0)])
    np.testing.assert_allclose(M.rms(a, axis=1), [np.sqrt(4.5), np.sqrt(10.0)])
    assert M.rms([-2.0, -2.0]) == 2.0


def test_chattering_index_of_a_known_high_frequency_part():
    h = 1e-3
    t = np.arange(2000) * h
    ramp = 3.0 + 0.5 * t  # removed exactly by the detrending
    tone = 0.02 * np.sin(2 * np.pi * 100 * t)  # 100 Hz, a whole number of periods
    assert M.chattering_index(ramp, h) == pytest.approx(0.0, abs=1e-12)
    assert M.chattering_index(ramp + tone, h) == pytest.approx(0.02 / np.sqrt(2), rel=1e-3)
    # the cutoff is a parameter: above the tone nothing is left
    assert M.chattering_index(ramp + tone, h, cutoff_hz=150.0) < 1e-3  # leakage only
    # a 20 Hz tone is below the default 25 Hz cutoff, a 30 Hz one above it
    low = 0.02 * np.sin(2 * np.pi * 20 * t)
    high = 0.02 * np.sin(2 * np.pi * 30 * t)
    assert M.chattering_index(low, h) < 1e-3 < M.chattering_index(high, h)
    at_cutoff = 0.02 * np.sin(2 * np.pi * 25 * t)  # exactly on a frequency bin: the cutoff counts as low
    assert M.chattering_index(at_cutoff, h) < 1e-3
    assert M.CHATTER_CUTOFF_HZ == 25.0


def test_chattering_index_of_short_signals_is_zero():
    assert M.chattering_index(np.array([0.0, 1.0, 0.0]), 1e-3) == 0.0
    assert M.chattering_index(np.array([0.0, 1.0, 0.0, 1.0]), 1e-3) > 0.0  # four samples are judged


def test_total_variation_rate():
    u = np.array([0.0, 1.0, -1.0, -1.0, 2.0])
    assert M.total_variation_rate(u, 0.5) == pytest.approx((1 + 2 + 0 + 3) / (0.5 * 4))
    assert M.total_variation_rate(np.array([5.0]), 1e-3) == 0.0  # one sample: no division by zero
    assert M.total_variation_rate(np.array([0.0, 1.0]), 0.5) == 2.0  # two samples: one interval of h


def test_convergence_time_cases():
    t = np.arange(6) * 0.1
    assert M.convergence_time(t, np.zeros(6), 0.1) == 0.0  # always inside
    assert M.convergence_time(t, np.array([1, 1, 0.1, 0.05, 0, 0]), 0.1) == pytest.approx(0.2)  # tol is inclusive
    assert M.convergence_time(t, np.array([-1, 0, 0, 0.5, 0, 0]), 0.1) == pytest.approx(0.4)  # |err|, last exit
    assert M.convergence_time(t, np.array([0, 0, 0, 0, 0, 1]), 0.1) is None  # outside at the end


def test_ftdo_convergence_tolerances_and_times():
    t = np.arange(10) * 1.0
    d_true = np.zeros((10, 7))
    d_true[:, 0] = 2.0  # rel * max|d| = 0.1 dominates abs_tol
    d_hat = d_true.copy()
    d_hat[:4, 0] += 0.5  # inside from t = 4
    d_hat[:2, 1] += 0.01  # abs_tol 1e-3 governs a zero channel: inside from t = 2
    out = M.ftdo_convergence(t, d_true, d_hat)
    assert list(out) == ["d1_x", "d1_y", "d1_z", "d2_x", "d2_y", "d2_z", "d3"]
    assert out["d1_x"] == {"time": 4.0, "tol": pytest.approx(0.1)}
    assert out["d1_y"] == {"time": 2.0, "tol": 1e-3}
    assert out["d3"] == {"time": 0.0, "tol": 1e-3}
    floor = np.full(7, 0.02)  # a floor above the error makes channel d1_y converge at once
    assert M.ftdo_convergence(t, d_true, d_hat, floor=floor)["d1_y"] == {"time": 0.0, "tol": 0.02}
    assert M.ftdo_convergence(t, d_true, d_hat, rel=0.5)["d1_x"]["tol"] == pytest.approx(1.0)
    assert M.ftdo_convergence(t, d_true, d_hat, abs_tol=0.2)["d1_y"]["tol"] == 0.2


def test_compute_metrics_on_a_known_run():
    n, h = 4, 0.01  # Nyquist 50 Hz: the alternating input is above the 25 Hz cutoff
    t = np.arange(n) * h
    x = np.zeros((n, 12))
    x[:, 0] = [1.0, -1.0, 1.0, -1.0]  # x error +-1
    x[:, 2] = [0.0, 0.0, 0.0, 2.0]
    x[:, 8] = [0.1, 0.1, 0.1, 0.3]
    P_r = np.zeros((n, 3))
    P_r[:, 1] = -3.0  # y error +3
    psi_r = np.array([0.0, 0.05, 0.08, 0.1])  # yaw error [0.1, 0.05, 0.02, 0.2]: no two samples alike
    u = np.zeros((n, 4))
    u[:, 0] = [0.0, 1.0, 0.0, 1.0]
    u[:, 3] = 2.0
    m = M.compute_metrics(t, x, u, P_r, psi_r, h)
    assert m["rms_error"] == pytest.approx({"x": 1.0, "y": 3.0, "z": 1.0, "psi": np.sqrt(0.0529 / 4)})
    assert m["rms_input"] == pytest.approx({"col": np.sqrt(0.5), "lon": 0.0, "lat": 0.0, "ped": 2.0})
    assert m["final_error"] == pytest.approx({"x": -1.0, "y": 3.0, "z": 2.0, "psi": 0.2})
    assert m["max_error"] == pytest.approx({"x": 1.0, "y": 3.0, "z": 2.0, "psi": 0.2})
    assert m["total_variation_rate"] == pytest.approx({"col": 3 / (h * 3), "lon": 0.0, "lat": 0.0, "ped": 0.0})
    assert set(m["chattering"]) == {"col", "lon", "lat", "ped"} and m["chattering"]["ped"] == 0.0
    assert m["chattering"]["col"] > 0.0
    assert "ftdo_convergence" not in m
    # estimates that are all zero (a controller without observers) give no convergence entry
    d = np.ones((n, 7))
    assert "ftdo_convergence" not in M.compute_metrics(t, x, u, P_r, psi_r, h, d, np.zeros((n, 7)))
    with_ftdo = M.compute_metrics(t, x, u, P_r, psi_r, h, d, d, d_floor=np.full(7, 0.3))
    assert with_ftdo["ftdo_convergence"]["d3"] == {"time": 0.0, "tol": 0.3}


@pytest.mark.parametrize("n", [4, 5, 64, 999, 1000])
@pytest.mark.parametrize("cutoff", [0.0, 25.0, 250.0, 499.9, 500.0])
def test_chattering_indices_equal_the_time_domain_high_pass(n, cutoff):
    """The frequency-domain line removal is the time-domain form: detrend, zero the bins <= cutoff, RMS."""
    rng = np.random.default_rng(n)
    h = 1e-3
    u = rng.normal(size=(n, 3)) + np.outer(np.arange(n), [0.3, -2.0, 0.0]) + [1.0, 5.0, -3.0]
    k = np.arange(n)
    line = u[0] + np.outer(k, (u[-1] - u[0]) / (n - 1))
    spec = np.fft.rfft(u - line, axis=0)
    spec[np.fft.rfftfreq(n, h) <= cutoff] = 0.0
    expected = np.sqrt(np.mean(np.fft.irfft(spec, n, axis=0) ** 2, axis=0))
    got = M.chattering_indices(u, h, cutoff)
    assert got == pytest.approx(expected, rel=1e-9, abs=1e-12)
    none_above = not np.any(np.fft.rfftfreq(n, h) > cutoff)
    assert none_above == bool(np.all(got == 0.0))  # zero exactly when no bin is above the cut-off


@pytest.mark.parametrize("bad", [-1.0, float("nan")])
def test_a_negative_or_nan_cutoff_is_refused(bad):
    with pytest.raises(ValueError, match="chattering cut-off: expected a frequency >= 0 Hz"):
        M.chattering_indices(np.zeros((10, 2)), 1e-3, bad)
