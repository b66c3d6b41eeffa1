"""Figure style: one colour-blind-safe style per controller, units, legends outside, captions.

Synthetic runs (no simulation) keep these tests fast; ``test_plots.py`` draws real ones.
"""

from __future__ import annotations

import numpy as np
import pytest

from heli_sym.control.registry import all_names
from heli_sym.plots.captions import CAPTIONS, figure_captions
from heli_sym.plots.flights import make_figures
from heli_sym.plots.style import CONTROLLER_STYLES, OKABE_ITO, controller_style, has_sliding_surface
from heli_sym.sim.result import SimulationResult


def _run(name: str, n: int = 3000, chatter: float = 0.0) -> SimulationResult:
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(len(name))
    x = np.zeros((n, 12))
    x[:, :3] = np.sin(t)[:, None] + 0.01 * rng.standard_normal((n, 3))
    x[:, 8] = 0.1 * t
    u = 0.01 * np.cos(t)[:, None] * np.ones((1, 4)) + chatter * np.sign(np.sin(500 * t))[:, None]
    mpc = name.startswith("mpc")
    sigma = np.zeros((n, 4)) if mpc else np.tanh(t)[:, None] * np.ones((1, 4))
    d_true = np.tile(np.sin(2 * t)[:, None], (1, 7))
    d_hat = np.zeros((n, 7)) if mpc else d_true + 0.05 * (-1.0) ** np.arange(n)[:, None]  # sample-rate chatter
    return SimulationResult("maneuver", name, t, x, u, sigma, np.ones(n), d_true, d_hat,
                            np.sin(t)[:, None] * np.ones((1, 3)), 0.1 * t, np.zeros((n, 1)), x[-1])


@pytest.fixture(scope="module")
def runs():
    return {n: _run(n, chatter=0.05 if "smc" in n and n != "csmc" else 0.0) for n in all_names()}


@pytest.fixture(scope="module")
def figs(runs):
    return make_figures(runs, "maneuver")


def test_every_registered_controller_has_its_own_colour_and_line_style():
    names = all_names()
    assert set(names) <= set(CONTROLLER_STYLES)
    styles = [controller_style(n) for n in names]
    assert len({s.color for s in styles}) == len(names)
    assert len({str(s.linestyle) for s in styles}) == len(names)
    assert all(s.color in OKABE_ITO.values() for s in styles)
    # spare styles for an unknown name differ from each other
    assert controller_style("x", 0) != controller_style("y", 1)


def test_curves_use_the_controller_style(figs):
    ax = figs["fig8_positions"].axes[0]
    by_label = {line.get_label(): line for line in ax.get_lines()}
    for n in all_names():
        s = controller_style(n)
        line = by_label[s.label]
        assert line.get_color() == s.color


def test_switching_controllers_are_beneath_the_continuous_ones():
    assert controller_style("smc").zorder < controller_style("csmc").zorder
    assert controller_style("endo-smc").zorder < controller_style("mpc").zorder


def test_mpc_has_no_sliding_surface_curve(figs):
    assert not has_sliding_surface("mpc") and not has_sliding_surface("mpc-of") and has_sliding_surface("csmc")
    fig = figs["fig12_surfaces"]
    labels = {line.get_label() for ax in fig.axes for line in ax.get_lines()}
    legend_texts = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    for n in ("mpc", "mpc-of"):
        assert controller_style(n).label not in labels | legend_texts
    assert controller_style("csmc").label in legend_texts
    # and in the inputs figure the MPC curves are there
    inputs = {t.get_text() for leg in figs["fig11_inputs"].legends for t in leg.get_texts()}
    assert controller_style("mpc").label in inputs


def test_switching_laws_get_their_own_column(figs):
    fig = figs["fig11_inputs"]
    full_cols = [ax for ax in fig.axes if ax.get_title() in ("continuous laws", "switching laws (sign): chattering band")]
    assert len(full_cols) == 2
    cont, sw = fig.axes[0], fig.axes[1]
    assert controller_style("smc").label not in {line.get_label() for line in cont.get_lines()}
    assert controller_style("smc").label in {line.get_label() for line in sw.get_lines()}


def test_every_axis_has_a_unit(figs):
    for key, fig in figs.items():
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label:
                    assert "[" in label and "]" in label, (key, label)
            assert ax.get_ylabel(), key
    dist = figs["fig7_disturbance"]
    ylabels = [ax.get_ylabel() for ax in dist.axes if ax.get_visible()]
    assert any("m/s$^2$" in y for y in ylabels) and any("m/s$^4$" in y for y in ylabels)
    assert any("rad/s$^2$" in y for y in ylabels)
    sig = [ax.get_ylabel() for ax in figs["fig12_surfaces"].axes]
    assert any("m/s$^3$" in y for y in sig) and any("[rad/s]" in y for y in sig)


def test_legends_are_outside_the_axes(figs):
    for key, fig in figs.items():
        renderer = fig.canvas.get_renderer()
        assert fig.legends, key
        assert not any(ax.get_legend() for ax in fig.axes), key
        for leg in fig.legends:
            lb = leg.get_window_extent(renderer)
            for ax in fig.axes:
                if ax.get_visible():
                    assert not lb.overlaps(ax.get_window_extent(renderer)), (key, ax.get_ylabel())


def test_captions_name_the_paper_figure_and_its_claim(runs, figs):
    caps = figure_captions(runs, "maneuver")
    assert list(caps) == list(figs)
    assert set(CAPTIONS) == {"disturbance", "positions", "errors", "xy", "inputs", "surfaces"}
    assert "the paper's Fig. 7" in caps["fig7_disturbance"]
    assert "claims" in caps["fig11_inputs"] and "the paper's Fig. 11" in caps["fig11_inputs"]
    assert "+-0.05 m/s^4" in caps["fig7_disturbance"]  # the synthetic estimate is truth +- 0.05
    assert "mpc, mpc-of have no sliding surface" in caps["fig12_surfaces"]
    # a transient of the error (after a reference breakpoint, 20 ms of +4.5) is not chattering: the amplitude stays
    spiky = dict(runs)
    r = runs["csmc"]
    bumped = r.d_hat.copy()
    bumped[2200:2220, 3:6] += 4.5
    spiky["csmc"] = SimulationResult(r.scenario, r.controller, r.t, r.x, r.u, r.sigma, r.T_m, r.d_true, bumped, r.P_r,
                                     r.psi_r, r.memory, r.x_final)
    assert "+-0.05 m/s^4" in figure_captions(spiky, "maneuver")["fig7_disturbance"]
    own = figure_captions(runs, "my-flight")
    assert "no paper figure" in own["positions"]


def test_no_surface_figure_without_a_sliding_surface(runs):
    figs = make_figures({"mpc": runs["mpc"]}, "maneuver")
    assert "fig12_surfaces" not in figs and "fig11_inputs" in figs
    assert "fig12_surfaces" not in figure_captions({"mpc": runs["mpc"]}, "maneuver")
