"""The compiled closed-loop chunk (the generated step inside a C loop) against its VM form."""

from __future__ import annotations

import re

import numpy as np
import pytest

from heli_sym import jit
from heli_sym.control.registry import get_controller
from heli_sym.conventions import H
from heli_sym.params import load_gains
from heli_sym.sim.disturbance import make_disturbance
from heli_sym.sim.scenario import load_scenario
from heli_sym.sim.loop import simulate
from heli_sym.sim.step import BOUNDS, chunk_of, chunk_source, clone_for_avx2, closed_loop_step

N = 40


@pytest.fixture(scope="module")
def chunks():
    gs = load_gains("default")
    ctrl = get_controller("csmc", gs.helicopter)
    sc = load_scenario("maneuver")
    dist = make_disturbance(sc.disturbance, 2, z_w=gs.helicopter.Z_w)
    step = closed_loop_step(ctrl, sc, dist.terms)
    vm = chunk_of(step, N)
    c, so = jit.compile_source(*chunk_source(step, N), fallback=vm)
    x0 = np.asarray(sc.x0, float)
    S = np.concatenate([x0, ctrl.memory0(x0), [0.0]])
    args = [S, ctrl.gain_vector(gs), dist.delta_vector(), dist.wind_table(N, H).T]
    return vm, c, so, step, args


@pytest.mark.needs_cc
def test_the_c_loop_is_compiled_code_with_the_vm_signature(chunks):
    vm, c, so, _, _ = chunks
    assert jit.backend_of(c) == "c" and so is not None and so.exists()
    assert jit.backend_of(vm) == "casadi"
    assert c.name() == vm.name() and c.name_in() == vm.name_in() and c.name_out() == vm.name_out()
    for i in range(vm.n_in()):
        assert c.sparsity_in(i) == vm.sparsity_in(i)
    for i in range(vm.n_out()):
        assert c.sparsity_out(i) == vm.sparsity_out(i)


@pytest.mark.needs_cc
def test_the_c_loop_gives_the_vm_numbers_and_chains_the_state(chunks):
    vm, c, _, step, args = chunks
    got, want = c(*args), vm(*args)
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.array(g), np.array(w), rtol=1e-12, atol=1e-12)
    assert float(got[2]) == 0.0
    # column k is step k applied to column k - 1 (the loop reads each state from its output)
    S_all = np.array(got[0])
    k = 17
    one = step(S_all[:, k - 1], args[1], args[2], args[3][:, k])
    np.testing.assert_allclose(np.array(one[0]).ravel(), S_all[:, k], rtol=1e-13, atol=1e-13)
    assert S_all[-1, -1] == N  # the step counter advanced once per step


@pytest.mark.needs_cc
def test_the_c_loop_counts_failing_samples_like_the_vm(chunks):
    vm, c, _, _, args = chunks
    bad = list(args)
    bad[0] = args[0].copy()
    bad[0][3] = 2 * BOUNDS["velocity"]  # diverged from the first sample on
    n_c, n_vm = float(c(*bad)[2]), float(vm(*bad)[2])
    assert n_c == n_vm and n_c >= 1


@pytest.mark.needs_cc
def test_the_c_loop_runs_without_the_outputs_it_was_not_asked_for(chunks):
    _, c, _, _, args = chunks
    buf, evaluate = c.buffer()
    ins = [np.ascontiguousarray(a, dtype=float) for a in (args[0], args[1], args[2], args[3].T)]
    for i, a in enumerate(ins):
        buf.set_arg(i, memoryview(a))
    n_bad = np.full(1, -1.0)
    buf.set_res(2, memoryview(n_bad))  # S_all and log left unset: the loop keeps them in its work space
    evaluate()
    assert n_bad[0] == float(c(*args)[2])


def test_only_the_steps_body_is_cloned_for_avx2(chunks):
    """The per-step body carries the clones attribute, defined just before it; the once-per-chunk part does not."""
    _, _, _, step, _ = chunks
    _, src = chunk_source(step, N)
    core = re.search(r"int \w+_core\([^)]*\)\s*\{\s*return (casadi_f\d+)\(", src).group(1)
    pre = re.search(r"int \w+_pre\([^)]*\)\s*\{\s*return (casadi_f\d+)\(", src).group(1)
    assert f"HELI_SYM_STEP_CLONES static int {core}(" in src
    assert f"HELI_SYM_STEP_CLONES static int {pre}(" not in src
    assert src.count("HELI_SYM_STEP_CLONES static int") == 1
    assert src.index("#define HELI_SYM_STEP_CLONES") > src.index("#include <math.h>")  # after the C library's header
    assert clone_for_avx2("int f(void) { return 0; }", "f", "/* x */") == "int f(void) { return 0; }"  # no body: as is


@pytest.mark.needs_cc
def test_the_compiled_flight_is_the_vms_bit_for_bit():
    """Whichever clone the processor runs (AVX2 or plain), every state and input equals the VM's exactly."""
    c = simulate("maneuver", "csmc", duration=2.5, backend="c", progress=False)
    vm = simulate("maneuver", "csmc", duration=2.5, backend="casadi", progress=False)
    assert c.metrics["backend"] == "c" and vm.metrics["backend"] == "casadi"
    assert np.array_equal(c.x, vm.x) and np.array_equal(c.u, vm.u) and np.array_equal(c.d_hat, vm.d_hat)
