"""The step's gain-only operations hoisted out of the step (heli_sym.sim.hoist): same numbers, bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from heli_sym.control.registry import get_controller
from heli_sym.conventions import H
from heli_sym.params import load_gains
from heli_sym.sim.disturbance import make_disturbance
from heli_sym.sim.hoist import split_constant
from heli_sym.sim.scenario import load_scenario
from heli_sym.sim.step import closed_loop_step


@pytest.mark.parametrize("name", ["csmc", "smc"])
def test_core_of_pre_is_the_step_bit_for_bit(name):
    gs = load_gains("default")
    ctrl = get_controller(name, gs.helicopter)
    sc = load_scenario("maneuver")
    dist = make_disturbance(sc.disturbance, 1, z_w=gs.helicopter.Z_w)
    step = closed_loop_step(ctrl, sc, dist.terms)
    pre, core = split_constant(step, (1, 2))
    assert core.name_in() == [*step.name_in(), "q"] and core.name_out() == step.name_out()
    x0 = np.asarray(sc.x0, float)
    S = np.concatenate([x0, ctrl.memory0(x0), [0.0]])
    G, P, W = ctrl.gain_vector(gs), dist.delta_vector(), dist.wind_table(300, H)
    q = pre(G, P)
    for k in range(300):
        a, b = step(S, G, P, W[k]), core(S, G, P, W[k], q)
        for x, y in zip(a, b):
            assert np.array_equal(np.array(x), np.array(y))
        S = np.array(a[0]).ravel()
    assert S[-1] == 300  # it flew


def test_only_operations_on_the_constant_inputs_are_hoisted():
    x, g, d = ca.SX.sym("x"), ca.SX.sym("g"), ca.SX.sym("d")
    fn = ca.Function("f", [x, g, d], [x * g ** (1 / 3) + ca.sin(x) * (g * d), g, x * x])
    pre, core = split_constant(fn, (1, 2))
    assert pre.size1_out(0) == 2  # g**(1/3) and g*d; g itself and x*x stay
    assert sorted(np.array(pre(8.0, 0.5)).ravel()) == [8.0 ** (1 / 3), 4.0]
    for args in ([0.3, 8.0, 0.5], [-2.0, 3.0, 7.0]):
        want, got = fn(*args), core(*args, pre(args[1], args[2]))
        assert all(float(a) == float(b) for a, b in zip(want, got))
    nothing, same = split_constant(ca.Function("h", [x, g], [x * g]), (1,))
    assert nothing.size1_out(0) == 0 and float(same(2.0, 3.0, ca.DM(0, 1))) == 6.0
