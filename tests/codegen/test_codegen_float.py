"""The single-precision export (``heli-sym codegen --real float``) against the double CasADi VM.

The float library (``csmc.c`` with its ``csmc_gen.c``) is built as a shared
object and called through ctypes: (1) on 10^4 random inputs the error of every
output stays within :data:`heli_sym.codegen.controller.FLOAT_TOL` (the
measured maxima are printed; FLOAT_TOL is about 4x them); (2) in a short
closed loop of the maneuver (double plant, float controller) the tracking
error differs from the double controller's by at most 1 % of its RMS.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from heli_sym import jit
from heli_sym.codegen import common, controller as cg
from heli_sym.codegen.export import export
from heli_sym.control.base import N_REF_P, N_REF_PSI
from heli_sym.conventions import H
from heli_sym.model.plant import NX
from heli_sym.sim.scenario import load_scenario

CC = jit.find_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
N_RANDOM = 10_000
STRICT = common.C_WARN.split() + common.C_WARN_FLOAT.split()


def test_single_precision_pass():
    src = '/* CasADi 3.8.2: sin(x) 2. */ a=2.;b=sin(a)*casadi_fabs(1e-8);c=pow(a,0.5);d=3;s="cos(1.5)";e=.5e3;f=fabs (a);'
    assert common.single_precision(src) == (
        '/* CasADi 3.8.2: sin(x) 2. */ a=2.f;b=sinf(a)*casadi_fabs(1e-8f);c=powf(a,0.5f);d=3;s="cos(1.5)";'
        'e=.5e3f;f=fabsf (a);')


def test_float_export_has_no_double_text():
    files = cg.render_controller("csmc", real="float")
    gen = files["csmc_gen.c"].decode()
    assert "#define casadi_real float" in gen
    body = common.single_precision(gen)
    assert body == gen  # idempotent: nothing left to rewrite
    assert "float mem[CSMC_NMEM]" in files["csmc.h"].decode()
    assert "-Wdouble-promotion" in files["Makefile"].decode()
    # the double export is unchanged by the option's existence
    assert cg.render_controller("csmc", real="double") == cg.render_controller("csmc")


def test_unknown_real_is_one_line_error():
    with pytest.raises(common.CodegenError, match="choose one of double, float"):
        cg.render_controller("csmc", real="half")


@pytest.fixture(scope="module")
def float_lib(tmp_path_factory: pytest.TempPathFactory):
    if CC is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("float")
    export("csmc", out, real="float")
    folder = out / "csmc_float"
    so = folder / "libcsmc_float.so"
    proc = subprocess.run([CC, *STRICT, "-O2", "-fPIC", "-shared", "csmc.c", "-o", so.name, "-lm"], cwd=folder,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr.lower(), proc.stderr
    if shutil.which("nm"):
        undefined = subprocess.run(["nm", "-u", so.name], cwd=folder, capture_output=True, text=True).stdout
        for fn in ("sin", "cos", "tan", "pow", "sqrt", "fabs"):
            assert f" {fn}\n" not in undefined and f" {fn}@" not in undefined, f"double {fn} is called"
    return ctypes.CDLL(str(so))


class FloatStep:
    """ctypes caller of ``csmc_step_eval_full`` / ``csmc_init_eval`` (float)."""

    def __init__(self, lib: ctypes.CDLL, ctrl) -> None:
        self.lib, self.nm, self.ng = lib, ctrl.n_memory, ctrl.n_gains
        self.work = ctypes.create_string_buffer(1 << 16)
        f32 = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")
        lib.csmc_step_eval_full.argtypes = [f32] * 9 + [ctypes.c_void_p]
        lib.csmc_init_eval.argtypes = [f32, f32, ctypes.c_void_p]
        self.u, self.sig, self.dh = (np.zeros(n, np.float32) for n in (4, 4, 7))
        self.mem_out = np.zeros(self.nm, np.float32)

    def init(self, x):
        mem = np.zeros(self.nm, np.float32)
        assert self.lib.csmc_init_eval(np.asarray(x, np.float32), mem, self.work) == 0
        return mem

    def __call__(self, x, rP, rpsi, mem, gains):
        args = [np.ascontiguousarray(a, np.float32) for a in (x, rP, rpsi, mem, gains)]
        rc = self.lib.csmc_step_eval_full(*args, self.u, self.mem_out, self.sig, self.dh, self.work)
        assert rc == 0
        return self.u.copy(), self.mem_out.copy(), self.sig.copy(), self.dh.copy()


def _random_inputs(f, rng):
    """10^4 states, references and memories around the flight envelope (float32-representable)."""
    scale = np.array([5, 5, 5, 2, 2, 2, 0.4, 0.4, 3.0, 1.0, 1.0, 1.0])
    x = scale * rng.uniform(-1, 1, (N_RANDOM, NX))
    rP = np.repeat([3.0, 1.0, 0.5, 0.3, 0.2], 3) * rng.uniform(-1, 1, (N_RANDOM, N_REF_P))
    rpsi = np.array([1.0, 0.3, 0.1]) * rng.uniform(-1, 1, (N_RANDOM, N_REF_PSI))
    mem0 = np.array(f.init.map(N_RANDOM)(x.T)).T
    mem = mem0 + 0.05 * np.maximum(1.0, np.abs(mem0)) * rng.uniform(-1, 1, mem0.shape)
    g = np.tile(f.controller.gain_vector(f.gains), (N_RANDOM, 1))
    return [np.asarray(a, np.float32).astype(float) for a in (x, rP, rpsi, mem, g)]


@needs_cc
def test_float_step_within_tolerances_on_random_inputs(float_lib):
    f = cg.exported_functions("csmc")
    rng = np.random.default_rng(18)
    x, rP, rpsi, mem, g = _random_inputs(f, rng)
    want = [np.array(o).T for o in f.step.map(N_RANDOM)(x.T, rP.T, rpsi.T, mem.T, g.T)]
    step = FloatStep(float_lib, f.controller)
    got = [np.zeros_like(w) for w in want]
    for k in range(N_RANDOM):
        for out, val in zip(got, step(x[k], rP[k], rpsi[k], mem[k], g[k])):
            out[k] = val
    errs = {}
    for key, w, o in zip(("U", "MEM", "SIGMA", "DHAT"), want, got):
        ok = np.all(np.isfinite(w), axis=1)
        errs[key] = float(np.max(np.abs(o[ok] - w[ok]) / np.maximum(1.0, np.abs(w[ok]))))
    mem_init = np.array([step.init(xk) for xk in x[:1000]], float)
    want_init = np.array(f.init.map(1000)(x[:1000].T)).T
    errs["INIT"] = float(np.max(np.abs(mem_init - want_init) / np.maximum(1.0, np.abs(want_init))))
    print("float vs double VM, max rel. error over 1e4 random inputs:", {k: f"{v:.2e}" for k, v in errs.items()})
    for key, err in errs.items():
        assert err <= cg.FLOAT_TOL[key], f"{key}: {err:.3e} > {cg.FLOAT_TOL[key]:.1e}"
    # the tolerances are not vacuous: float arithmetic is visible
    assert errs["U"] > 1e-9


@needs_cc
def test_float_closed_loop_tracks_like_double(float_lib):
    """5 s of the maneuver (eq. 51), no disturbance, double RK4 plant: float vs double controller."""
    f = cg.exported_functions("csmc")
    scen = load_scenario("maneuver")
    step = FloatStep(float_lib, f.controller)
    gains = f.controller.gain_vector(f.gains)
    n = int(round(5.0 / H))
    refs = [scen.reference.evaluate(k * H) for k in range(n)]
    zero3 = np.zeros(3)
    errs = {}
    for which in ("double", "float"):
        x = np.asarray(scen.x0, float)
        mem = np.array(f.init(x)).ravel() if which == "double" else step.init(x).astype(float)
        e = np.zeros((n, 3))
        for k, (P, psi) in enumerate(refs):
            rP, rpsi = np.asarray(P, float).ravel(), np.asarray(psi, float).ravel()
            if which == "double":
                u, mem = (np.array(v).ravel() for v in f.step(x, rP, rpsi, mem, gains)[:2])
            else:
                u, mem = (v.astype(float) for v in step(x, rP, rpsi, mem, gains)[:2])
            x = np.array(f.rk4(x, u, zero3, zero3, H)).ravel()
            e[k] = x[:3] - rP[:3]
        errs[which] = e
    rms_d = np.sqrt(np.mean(np.sum(errs["double"] ** 2, axis=1)))
    rms_f = np.sqrt(np.mean(np.sum(errs["float"] ** 2, axis=1)))
    rms_diff = np.sqrt(np.mean(np.sum((errs["float"] - errs["double"]) ** 2, axis=1)))
    print(f"maneuver 5 s: RMS error double {rms_d:.4e} m, float {rms_f:.4e} m, RMS difference {rms_diff:.2e} m "
          f"({100 * rms_diff / rms_d:.3f} %)")
    assert rms_d > 0
    assert rms_diff <= 0.01 * rms_d


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None or shutil.which("make") is None,
                    reason="no arm-none-eabi-gcc (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
def test_make_mcu_reports_targets(tmp_path):
    """``make mcu`` of the float export: flash <= 64 KiB, largest frame and frame sum <= 4 KiB, a step estimate."""
    export("csmc", tmp_path, real="float")
    proc = subprocess.run(["make", "-s", "mcu"], cwd=tmp_path / "csmc_float", capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import re

    print(proc.stdout)
    flash = int(re.search(r"flash \(text\+data\): (\d+) bytes", proc.stdout).group(1))
    frame, total = map(int, re.search(r"largest frame (\d+) bytes, sum of all library frames (\d+)",
                                      proc.stdout).groups())
    cycles = int(re.search(r"= (\d+) cycles", proc.stdout).group(1))
    assert 1000 < flash <= 64 * 1024
    assert 0 < frame <= total <= 4096
    assert cycles > 1000
    assert "__aeabi_d" not in proc.stdout  # no soft-double helper is called by the float step


def test_make_mcu_without_cross_compiler_says_how(tmp_path):
    if shutil.which("make") is None:
        pytest.skip("no make")
    export("csmc", tmp_path)
    proc = subprocess.run(["make", "-s", "mcu", "MCU_CC=no-such-arm-gcc"], cwd=tmp_path / "csmc",
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi" in proc.stdout
