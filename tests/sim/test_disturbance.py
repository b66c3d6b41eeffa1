"""Tests of heli_sym.sim.disturbance (lumped disturbance: Delta x + Dryden gust)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from heli_sym.sim.disturbance import (
    KNOT,
    PAPER_Z_W,
    Disturbance,
    DisturbanceConfig,
    GustConfig,
    dryden_low_altitude,
    dryden_transverse_cdf,
    dryden_transverse_psd,
    make_disturbance,
)
from heli_sym.errors import ConfigError

FT = 0.3048


@pytest.fixture(scope="module")
def dist():
    return make_disturbance(DisturbanceConfig(), seed=7)


def _states(n, seed=3):
    rng = np.random.default_rng(seed)
    scale = np.array([80, 10, 5, 8, 8, 1, 0.3, 0.3, 6.3, 1, 1, 0.3])
    return rng.uniform(-1, 1, (n, 12)) * scale


def _psd_independent(omega, sigma, length, v0):
    # MIL-F-8785C transverse Dryden spectrum, spatial form sigma^2 L/pi (1+3 L^2 W^2)/(1+L^2 W^2)^2
    # with W = omega / V, divided by V for the temporal density.
    big_w = omega / v0
    return sigma**2 * length / math.pi * (1 + 3 * (length * big_w) ** 2) / (1 + (length * big_w) ** 2) ** 2 / v0


def _trapz(y, x):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


# ----------------------------------------------------------------------------- CasADi vs numpy
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_matches_numpy(dist, sym):
    x = sym.sym("x", 12)
    t = sym.sym("t")
    f_d, tau_d = dist.lumped_casadi(x, t)
    assert f_d.shape == (3, 1) and tau_d.shape == (3, 1)
    fun = ca.Function("d", [x, t], [f_d, tau_d, dist.wind_casadi(t)])
    xs = _states(20)
    ts = np.linspace(0.0, 60.0, 20)
    for xi, ti in zip(xs, ts):
        f_c, tau_c, w_c = fun(xi, ti)
        f_n, tau_n = dist.lumped(xi, ti)
        np.testing.assert_allclose(np.array(f_c).ravel(), f_n, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(tau_c).ravel(), tau_n, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(w_c).ravel(), dist.wind(ti), rtol=0, atol=1e-12)


def test_numpy_lumped_is_delta_x_plus_wind(dist):
    xs = _states(5)
    ts = np.array([0.0, 1.0, 7.5, 30.0, 59.9])
    f_d, tau_d = dist.lumped(xs, ts)
    assert f_d.shape == (5, 3) and tau_d.shape == (5, 3)
    d = xs @ dist.Delta.T
    f_dw, tau_dw = dist.wind(ts)
    np.testing.assert_allclose(f_d[:, :2], d[:, :2], atol=1e-15)
    np.testing.assert_allclose(f_d[:, 2], d[:, 2] + f_dw, atol=1e-15)
    np.testing.assert_allclose(tau_d[:, :2], d[:, 3:5], atol=1e-15)
    np.testing.assert_allclose(tau_d[:, 2], d[:, 5] + tau_dw, atol=1e-15)
    # scalar call gives the batch rows
    f0, t0 = dist.lumped(xs[2], ts[2])
    np.testing.assert_allclose(f0, f_d[2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(t0, tau_d[2], rtol=0, atol=1e-15)


def test_wind_derivative_matches_casadi_jacobian(dist):
    t = ca.SX.sym("t")
    expr = dist.wind_casadi(t)
    derivs = [expr]
    for _ in range(4):
        derivs.append(ca.jacobian(derivs[-1], t))
    fun = ca.Function("dd", [t], derivs)
    for tv in (0.3, 12.0, 44.4):
        out = fun(tv)
        for n in range(5):
            ref = np.array(out[n]).ravel()
            np.testing.assert_allclose(np.array(dist.wind_derivative(tv, n)), ref, rtol=1e-10, atol=1e-9)


# ----------------------------------------------------------------------------- parameter vector
def test_parameter_vector_matches_direct(dist):
    p = dist.parameters()
    assert p.shape == (dist.n_parameters,) == (Disturbance.n_parameters_for(40),) == (314,)
    x = ca.MX.sym("x", 12)
    t = ca.MX.sym("t")
    ps = ca.MX.sym("p", dist.n_parameters)
    f_p, tau_p = Disturbance.lumped_casadi_param(x, t, ps)
    fun_p = ca.Function("dp", [x, t, ps], [f_p, tau_p, Disturbance.wind_casadi_param(t, ps)])
    f_d, tau_d = dist.lumped_casadi(x, t)
    fun_d = ca.Function("dd", [x, t], [f_d, tau_d, dist.wind_casadi(t)])
    for xi, ti in zip(_states(10, seed=5), np.linspace(0, 60, 10)):
        a = fun_p(xi, ti, p)
        b = fun_d(xi, ti)
        for u, v in zip(a, b):
            np.testing.assert_allclose(np.array(u), np.array(v), rtol=0, atol=1e-13)
    # numeric p (numpy) works too
    f_n, _ = Disturbance.lumped_casadi_param(ca.DM(_states(1)[0]), 2.0, p)
    np.testing.assert_allclose(np.array(f_n).ravel(), dist.lumped(_states(1)[0], 2.0)[0], atol=1e-13)


def test_parameter_vector_switches_realisation_without_rebuild():
    d1 = make_disturbance(DisturbanceConfig(), seed=1)
    d2 = make_disturbance(DisturbanceConfig(delta_scale=0.05, gust={"w20_knots": 30.0}), seed=2)
    x = ca.SX.sym("x", 12)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", d1.n_parameters)
    fun = ca.Function("dp", [x, t, p], list(Disturbance.lumped_casadi_param(x, t, p)))
    xi, ti = _states(1)[0], 13.0
    for d in (d1, d2):
        f, tau = fun(xi, ti, d.parameters())
        f_n, tau_n = d.lumped(xi, ti)
        np.testing.assert_allclose(np.array(f).ravel(), f_n, atol=1e-12)
        np.testing.assert_allclose(np.array(tau).ravel(), tau_n, atol=1e-12)
    assert not np.allclose(d1.lumped(xi, ti)[0], d2.lumped(xi, ti)[0])


def test_parameter_vector_bad_length_raises():
    with pytest.raises(ConfigError, match="74 \\+ 6 K"):
        Disturbance.lumped_casadi_param(ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("p", 100))


def test_parameter_layout_delta_row_major(dist):
    p = dist.parameters()
    np.testing.assert_array_equal(p[:72].reshape(6, 12), dist.Delta)
    k = dist.n_components
    np.testing.assert_array_equal(p[72 : 72 + k], dist.omega_w)
    np.testing.assert_array_equal(p[72 + 4 * k : 72 + 5 * k], dist.amp_v)
    assert p[-2] == -PAPER_Z_W and p[-1] == -dist.config.gust.n_v


# ----------------------------------------------------------------------------- determinism
def test_same_seed_bit_identical():
    a = make_disturbance(DisturbanceConfig(), seed=123)
    b = make_disturbance(DisturbanceConfig(), seed=123)
    assert a.parameters().tobytes() == b.parameters().tobytes()
    for name in ("Delta", "omega_w", "amp_w", "phase_w", "omega_v", "amp_v", "phase_v"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    assert a.to_dict() == b.to_dict()


def test_different_seeds_differ():
    a = make_disturbance(DisturbanceConfig(), seed=0)
    b = make_disturbance(DisturbanceConfig(), seed=1)
    assert not np.array_equal(a.Delta, b.Delta)
    assert not np.array_equal(a.phase_w, b.phase_w)
    assert not np.array_equal(a.phase_v, b.phase_v)
    assert a.to_dict()["parameters_sha256"] != b.to_dict()["parameters_sha256"]


def test_documented_draw_order():
    seed = 42
    d = make_disturbance(DisturbanceConfig(delta_scale=0.3), seed=seed)
    rng = np.random.default_rng(seed)
    raw = rng.uniform(-1, 1, (6, 12))
    ph_w = rng.uniform(0, 2 * np.pi, 40)
    ph_v = rng.uniform(0, 2 * np.pi, 40)
    np.testing.assert_array_equal(d.Delta, 0.3 * raw)
    np.testing.assert_array_equal(d.phase_w, ph_w)
    np.testing.assert_array_equal(d.phase_v, ph_v)
    # Delta does not depend on the gust settings
    e = make_disturbance(DisturbanceConfig(delta_scale=0.3, gust={"n_components": 7, "w20_knots": 45.0}), seed=seed)
    np.testing.assert_array_equal(e.Delta, d.Delta)


def test_arrays_read_only(dist):
    with pytest.raises(ValueError):
        dist.Delta[0, 0] = 1.0


# ----------------------------------------------------------------------------- Delta
def test_delta_scale_and_blocks():
    cfg = DisturbanceConfig(delta_scale=0.02, delta_block_scale={"velocity": 0.5, "rate": 0.0})
    d = make_disturbance(cfg, seed=9)
    assert cfg.delta_block_scale == (1.0, 0.5, 1.0, 0.0)
    ref = 0.02 * np.random.default_rng(9).uniform(-1, 1, (6, 12))
    np.testing.assert_array_equal(d.Delta[:, 0:3], ref[:, 0:3])
    np.testing.assert_allclose(d.Delta[:, 3:6], 0.5 * ref[:, 3:6], rtol=0, atol=0)
    np.testing.assert_array_equal(d.Delta[:, 6:9], ref[:, 6:9])
    assert np.all(d.Delta[:, 9:12] == 0.0)
    big = make_disturbance(DisturbanceConfig(delta_scale=1.0), seed=9)
    assert np.all(np.abs(big.Delta) < 1.0) and np.abs(big.Delta).max() > 0.9


def test_default_delta_gives_plausible_force_on_maneuver():
    # |P| up to ~85 m on the maneuver: with the default scale |f_d| from Delta stays < ~1 m/s^2
    worst = np.array([84, 10, 5, 8, 8, 1, 0.3, 0.3, 2 * np.pi, 0.5, 0.5, 0.32])
    for seed in range(20):
        d = make_disturbance(DisturbanceConfig(), seed=seed)
        assert np.max(np.abs(d.Delta @ worst)) < 1.25


# ----------------------------------------------------------------------------- kind none
def test_kind_none_is_zero():
    d = make_disturbance(DisturbanceConfig(kind="none"), seed=5)
    assert np.all(d.Delta == 0) and np.all(d.amp_w == 0) and np.all(d.amp_v == 0)
    xs = _states(4)
    f, tau = d.lumped(xs, np.arange(4.0))
    assert np.all(f == 0) and np.all(tau == 0)
    x = ca.SX.sym("x", 12)
    t = ca.SX.sym("t")
    fun = ca.Function("z", [x, t], list(d.lumped_casadi(x, t)))
    out = fun(xs[1], 3.0)
    assert float(ca.norm_inf(out[0])) == 0.0 and float(ca.norm_inf(out[1])) == 0.0
    assert d.derivative_bounds(3)["f_dw"] == 0.0
    assert d.n_parameters == make_disturbance(DisturbanceConfig(), seed=5).n_parameters


def test_zero_w20_and_zero_scale_are_zero():
    d = make_disturbance(DisturbanceConfig(delta_scale=0.0, gust={"w20_knots": 0.0}), seed=5)
    f, tau = d.lumped(_states(3), np.arange(3.0))
    assert np.all(f == 0) and np.all(tau == 0)


# ----------------------------------------------------------------------------- spectrum
def test_mil_spec_scales():
    h_ft = 5.0 / FT
    k = 0.177 + 0.000823 * h_ft
    dr = dryden_low_altitude(5.0, 15 * KNOT)
    assert dr["sigma_w"] == pytest.approx(0.1 * 15 * 1852 / 3600, rel=1e-12)  # 0.7717 m/s
    assert dr["L_w"] == pytest.approx(5.0)
    assert dr["L_v"] == pytest.approx(h_ft / k**1.2 * FT, rel=1e-12)
    assert dr["sigma_v"] == pytest.approx(dr["sigma_w"] / k**0.4, rel=1e-12)
    # hand values: L_v ~ 36.57 m, sigma_v ~ 1.498 m/s
    assert dr["L_v"] == pytest.approx(36.57, abs=0.01)
    assert dr["sigma_v"] == pytest.approx(1.498, abs=0.001)


def test_psd_normalisation_and_cdf():
    sigma, length, v0 = 1.3, 7.0, 4.0
    om = np.concatenate([[0.0], np.geomspace(1e-6, 1e5, 400001)])
    psd = dryden_transverse_psd(om, sigma, length, v0)
    np.testing.assert_allclose(psd, _psd_independent(om, sigma, length, v0), rtol=1e-13)
    # integral over [0, 1e5] rad/s; the tail above is 3 sigma^2 V / (pi L 1e5) ~ 1e-5 sigma^2
    assert _trapz(psd, om) == pytest.approx(sigma**2, rel=1e-4)
    assert dryden_transverse_cdf(1e12, length, v0) == pytest.approx(1.0, abs=1e-10)
    a, b = 0.2, 3.0
    grid = np.geomspace(a, b, 20001)
    num = _trapz(dryden_transverse_psd(grid, sigma, length, v0), grid)
    cdf = dryden_transverse_cdf(b, length, v0) - dryden_transverse_cdf(a, length, v0)
    assert num == pytest.approx(sigma**2 * cdf, rel=1e-6)


@pytest.mark.parametrize("w20", [15.0, 30.0])
def test_realised_variance_matches_psd_band_integral(w20):
    cfg = DisturbanceConfig(gust={"w20_knots": w20, "omega_max": 20.0})  # the full rotor-disc band
    d = make_disturbance(cfg, seed=11)
    g = cfg.gust
    v0 = g.mean_wind_mps
    sigma_w_spec = 0.1 * w20 * 1852 / 3600
    h_ft = g.altitude_m / FT
    k = 0.177 + 0.000823 * h_ft
    sigma_v_spec = sigma_w_spec / k**0.4
    l_w, l_v = h_ft * FT, h_ft / k**1.2 * FT
    grid = np.geomspace(g.omega_min, g.omega_max, 200001)
    band_w = _trapz(_psd_independent(grid, sigma_w_spec, l_w, v0), grid)
    band_v = _trapz(_psd_independent(grid, sigma_v_spec, l_v, v0), grid)
    var_w = float(np.sum(d.amp_w**2) / 2)
    var_v = float(np.sum(d.amp_v**2) / 2)
    # amplitudes carry exactly the PSD mass of the covered band
    assert var_w == pytest.approx(band_w, rel=1e-6)
    assert var_v == pytest.approx(band_v, rel=1e-6)
    # sigma_w of the realisation is the MIL value times sqrt(band-coverage fraction)
    cov_w = band_w / sigma_w_spec**2
    cov_v = band_v / sigma_v_spec**2
    assert d.coverage_w == pytest.approx(cov_w, rel=1e-6) and d.coverage_v == pytest.approx(cov_v, rel=1e-6)
    assert 0.9 < cov_w < 1.0 and 0.8 < cov_v < 1.0
    assert math.sqrt(var_w) == pytest.approx(sigma_w_spec * math.sqrt(cov_w), rel=1e-6)
    # the time series has that variance (long-run sample estimate)
    t = np.arange(0.0, 20000.0, 0.1)
    w_g, v_g = d.gust(t)
    assert np.var(w_g) == pytest.approx(var_w, rel=0.03)
    assert np.var(v_g) == pytest.approx(var_v, rel=0.03)
    f_dw, tau_dw = d.wind(t)
    np.testing.assert_allclose(f_dw, -PAPER_Z_W * w_g, rtol=1e-15)
    np.testing.assert_allclose(tau_dw, -g.n_v * v_g, rtol=1e-15)


def test_frequencies_span_band(dist):
    g = dist.config.gust
    assert dist.omega_w.size == g.n_components
    assert g.omega_min < dist.omega_w.min() < dist.omega_w.max() < g.omega_max
    ratios = dist.omega_w[1:] / dist.omega_w[:-1]
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-12)  # log-spaced
    assert ratios[0] ** g.n_components == pytest.approx(g.omega_max / g.omega_min, rel=1e-9)


def test_gust_sign_downdraft_pushes_down(dist):
    t = np.linspace(0, 60, 6001)
    w_g, _ = dist.gust(t)
    f_dw, _ = dist.wind(t)
    # Z_w < 0: a downdraft (w_g > 0, NED) gives a downward (+z) acceleration
    assert np.all(np.sign(f_dw[w_g != 0]) == np.sign(w_g[w_g != 0]))


# ----------------------------------------------------------------------------- derivative bounds
@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_derivative_bound_bounds_finite_differences(dist, order):
    dt = 2e-3
    t = np.arange(0.0, 200.0, dt)
    w_g, v_g = dist.gust(t)
    b = dist.derivative_bounds(order)
    for sig, key in ((w_g, "w_g"), (v_g, "v_g")):
        fd = np.diff(sig, n=order) / dt**order if order else sig
        # an n-th forward difference equals the n-th derivative at an intermediate point
        assert np.max(np.abs(fd)) <= b[key]
        # the bound is an upper bound, but not absurdly loose for the low orders
        if order <= 1:
            assert np.max(np.abs(fd)) > 0.15 * b[key]
    f_dw, tau_dw = dist.wind(t)
    fd_f = np.diff(f_dw, n=order) / dt**order if order else f_dw
    assert np.max(np.abs(fd_f)) <= b["f_dw"] == pytest.approx(abs(PAPER_Z_W) * b["w_g"])
    fd_t = np.diff(tau_dw, n=order) / dt**order if order else tau_dw
    assert np.max(np.abs(fd_t)) <= b["tau_dw"]


def test_derivative_bound_tight_for_one_component():
    d = make_disturbance(DisturbanceConfig(gust={"n_components": 1, "omega_min": 2.0, "omega_max": 3.0}), seed=0)
    a, om = d.amp_w[0], d.omega_w[0]
    dt = 1e-3
    t = np.arange(0.0, 2 * np.pi / om + 0.1, dt)
    w_g, _ = d.gust(t)
    for n in range(5):
        assert d.derivative_bounds(n)["w_g"] == pytest.approx(a * om**n, rel=1e-14)
        fd = np.diff(w_g, n=n) / dt**n if n else w_g
        assert np.max(np.abs(fd)) == pytest.approx(a * om**n, rel=1e-2)
    assert d.derivative_rms(2)["w_g"] == pytest.approx(a * om**2 / math.sqrt(2), rel=1e-14)


def test_derivative_order_validated(dist):
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ConfigError):
            dist.derivative_bounds(bad)


# ----------------------------------------------------------------------------- config & report
def test_config_round_trip():
    cfg = DisturbanceConfig(
        kind="paper", delta_scale=0.02, delta_block_scale=(1, 0.5, 2, 0), gust=GustConfig(w20_knots=30, n_v=0.2)
    )
    back = DisturbanceConfig.from_dict(cfg.to_dict())
    assert back == cfg
    assert DisturbanceConfig.from_dict({}) == DisturbanceConfig()
    assert DisturbanceConfig.from_dict({"delta_block_scale": [1, 2, 3, 4]}).delta_block_scale == (1.0, 2.0, 3.0, 4.0)
    assert make_disturbance({"kind": "none"}, 0).config.kind == "none"


def test_to_dict_summary(dist):
    rep = dist.to_dict()
    assert rep["seed"] == 7 and rep["config"] == DisturbanceConfig().to_dict()
    assert rep["z_w"] == PAPER_Z_W
    assert rep["rms"]["f_dw"] == pytest.approx(abs(PAPER_Z_W) * math.sqrt(np.sum(dist.amp_w**2) / 2))
    assert set(rep["derivative_bounds"]) == {"0", "1", "2", "3", "4"}
    # no full arrays in the report
    def walk(v):
        if isinstance(v, dict):
            for u in v.values():
                walk(u)
        else:
            assert isinstance(v, (str, int, float)), v
    walk(rep)


@pytest.mark.parametrize(
    "cfg, key",
    [
        ({"kindd": "paper"}, "disturbance.kindd"),
        ({"kind": "wind"}, "disturbance.kind"),
        ({"kind": 3}, "disturbance.kind"),
        ({"delta_scale": "0.01"}, "disturbance.delta_scale"),
        ({"delta_scale": True}, "disturbance.delta_scale"),
        ({"delta_scale": float("nan")}, "disturbance.delta_scale"),
        ({"delta_scale": float("inf")}, "disturbance.delta_scale"),
        ({"delta_scale": -0.01}, "disturbance.delta_scale"),
        ({"delta_block_scale": [1, 1, 1]}, "disturbance.delta_block_scale"),
        ({"delta_block_scale": {"pos": 1.0}}, "disturbance.delta_block_scale.pos"),
        ({"delta_block_scale": {"rate": -1.0}}, "disturbance.delta_block_scale.rate"),
        ({"gust": 5}, "disturbance.gust"),
        ({"gust": {"w20": 15}}, "disturbance.gust.w20"),
        ({"gust": {"w20_knots": -1}}, "disturbance.gust.w20_knots"),
        ({"gust": {"altitude_m": 0.0}}, "disturbance.gust.altitude_m"),
        ({"gust": {"altitude_m": 400.0}}, "disturbance.gust.altitude_m"),
        ({"gust": {"mean_wind_mps": 0}}, "disturbance.gust.mean_wind_mps"),
        ({"gust": {"n_components": 0}}, "disturbance.gust.n_components"),
        ({"gust": {"n_components": 4.0}}, "disturbance.gust.n_components"),
        ({"gust": {"omega_min": 5.0, "omega_max": 1.0}}, "disturbance.gust.omega_max"),
        ({"gust": {"omega_min": float("nan")}}, "disturbance.gust.omega_min"),
        ({"gust": {"n_v": -0.5}}, "disturbance.gust.n_v"),
        # beyond what the model means: variances overflowed (1e300 knots), warnings, a diverging "disturbance"
        ({"gust": {"w20_knots": 1e300}}, "disturbance.gust.w20_knots"),
        ({"gust": {"mean_wind_mps": 1e-300}}, "disturbance.gust.mean_wind_mps"),
        ({"gust": {"omega_max": 1e300}}, "disturbance.gust.omega_max"),
        ({"gust": {"n_v": 1e300}}, "disturbance.gust.n_v"),
        ({"delta_scale": 1e300}, "disturbance.delta_scale"),
        ({"delta_block_scale": {"rate": 1e300}}, "disturbance.delta_block_scale.rate"),
    ],
)
def test_bad_config_raises(cfg, key):
    with pytest.raises(ConfigError) as exc:
        DisturbanceConfig.from_dict(cfg)
    msg = str(exc.value)
    assert key in msg and "\n" not in msg


def test_bad_top_level_type():
    with pytest.raises(ConfigError):
        DisturbanceConfig.from_dict([("kind", "paper")])


@pytest.mark.parametrize("seed", [-1, 1.0, "3", True, None])
def test_bad_seed_raises(seed):
    with pytest.raises(ConfigError, match="seed"):
        make_disturbance(DisturbanceConfig(), seed)


def test_numpy_integer_seed_ok():
    a = make_disturbance(DisturbanceConfig(), np.int64(4))
    b = make_disturbance(DisturbanceConfig(), 4)
    assert a.parameters().tobytes() == b.parameters().tobytes()


def test_bad_state_shape_raises(dist):
    with pytest.raises(ConfigError):
        dist.lumped(np.zeros(11), 0.0)
    with pytest.raises(ConfigError):
        dist.lumped_casadi(ca.SX.sym("x", 11), ca.SX.sym("t"))
