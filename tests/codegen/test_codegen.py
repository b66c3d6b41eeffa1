"""Tests of the C export (heli_sym.codegen.controller), the compiled backend (heli_sym.jit) and the numpy baseline.

Timings are never asserted here (``heli-sym bench`` reports them).
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from heli_sym import jit, progress
from heli_sym.codegen import controller as codegen_controller
from heli_sym.codegen import export as codegen
from heli_sym.control.registry import get_controller
from heli_sym.errors import ConfigError, HeliSymError
from heli_sym.model.plant import NU, NX
from heli_sym.params import load_gains
from heli_sym.sim.scenario import load_scenario
from heli_sym.conventions import H
from heli_sym.sim.loop import simulate

REPO = Path(__file__).resolve().parents[2]
N_RANDOM = 10_000
REL_TOL = 1e-12


def _compilers() -> list[str]:
    found = [c for c in ("gcc", "clang") if shutil.which(c)]
    if not found and jit.find_compiler():
        found = [jit.find_compiler()]
    return found


COMPILERS = _compilers() or ["cc"]  # never empty: without a compiler the needs_cc mark skips or fails
needs_cc = pytest.mark.needs_cc


def needs_make(test):
    """A C compiler (``needs_cc``: fails in CI without one) and ``make``."""
    test = pytest.mark.skipif(shutil.which("make") is None, reason="no make")(test)
    return pytest.mark.needs_cc(test)


@pytest.fixture(scope="module")
def functions() -> codegen_controller.ExportedFunctions:
    return codegen_controller.exported_functions("csmc")


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``export("csmc")`` into a temporary folder (returns the parent folder)."""
    out = tmp_path_factory.mktemp("codegen")
    codegen.export("csmc", out)
    return out


# --------------------------------------------------------------------------
# compiled C against the CasADi VM
# --------------------------------------------------------------------------
def _random_inputs(f: codegen_controller.ExportedFunctions, name: str, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    ctrl = f.controller
    x = rng.uniform(-1, 1, (NX, n)) * np.array([10, 10, 10, 3, 3, 3, 0.5, 0.5, 3.1, 2, 2, 2])[:, None]
    if name.endswith("_init"):
        return [x]
    if name.endswith("_step"):
        mem0 = np.array(f.init.map(n)(x))
        mem = mem0 * (1 + 0.2 * rng.uniform(-1, 1, mem0.shape)) + 0.5 * rng.uniform(-1, 1, mem0.shape)
        mem[0] = mem0[0] * rng.uniform(0.7, 1.3, n)  # T_m stays away from 0 (K(T_m) is singular there)
        gains = ctrl.gain_vector(f.gains)[:, None] * rng.uniform(0.5, 1.5, (ctrl.n_gains, n))
        scale_P = np.repeat([10.0, 3.0, 1.0, 1.0, 1.0], 3)[:, None]
        return [x, scale_P * rng.uniform(-1, 1, (15, n)), rng.uniform(-1, 1, (3, n)), mem, gains]
    u, fd, td = (rng.uniform(-0.1, 0.1, (NU, n)), rng.uniform(-2, 2, (3, n)), rng.uniform(-2, 2, (3, n)))
    if name.endswith("_rk4"):
        return [x, u, fd, td, rng.uniform(1e-4, 1e-2, (1, n))]
    return [x, u, fd, td]


@needs_cc
@pytest.mark.parametrize("which", ["step", "init", "plant", "rk4"])
def test_compiled_matches_vm_on_random_inputs(functions, private_cache, which):
    fn = getattr(functions, which)
    rng = np.random.default_rng(20260 + ["step", "init", "plant", "rk4"].index(which))
    args = _random_inputs(functions, fn.name(), N_RANDOM, rng)
    vm = fn.map(N_RANDOM)
    compiled = jit.compile_function(fn.map(N_RANDOM))
    assert jit.backend_of(compiled) == "c" and jit.backend_of(vm) == "casadi"  # not the VM against itself
    out_vm, out_c = vm.call(args), compiled.call(args)
    worst = 0.0
    for name, a, b in zip(fn.name_out(), out_vm, out_c):
        a, b = np.array(a), np.array(b)
        assert np.all(np.isfinite(a)), f"{fn.name()}.{name}: VM output not finite (bad random inputs)"
        rel = np.abs(b - a) / np.maximum(np.abs(a), np.finfo(float).tiny)
        worst = max(worst, float(rel.max()))
    assert worst <= REL_TOL, f"{fn.name()}: max relative error {worst:.2e} on {N_RANDOM} inputs"


@needs_cc
def test_c_and_casadi_backends_agree_on_hover(private_cache):
    kw = dict(scenario="hover", controller="csmc", duration=2.0, disturbance="paper", progress=False)
    rc, rv = simulate(backend="c", **kw), simulate(backend="casadi", **kw)
    assert rc.metrics["backend"] == "c" and rv.metrics["backend"] == "casadi"
    for field in ("x", "u", "memory", "d_hat", "sigma", "x_final"):
        a, b = getattr(rc, field), getattr(rv, field)
        assert np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))) <= 1e-9, field


# --------------------------------------------------------------------------
# the compile cache
# --------------------------------------------------------------------------
def compiled_is_external(fn: ca.Function) -> bool:
    """Whether ``fn`` is a library loaded by ``casadi.external`` (CasADi class ``External``)."""
    return fn.is_a("External", True) and fn.class_name() == "External"


@needs_cc
def test_second_compile_is_a_cache_hit(tmp_path, monkeypatch, functions):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    fn = functions.init
    assert not jit.is_cached(fn)
    assert compiled_is_external(jit.compile_function(fn))
    assert jit.is_cached(fn)
    so = jit.library_path(fn)[0]
    mtime = so.stat().st_mtime_ns

    def no_compiler(*args, **kwargs):
        raise AssertionError("the compiler ran although the library is cached")

    monkeypatch.setattr(jit, "run_compiler", no_compiler)
    loaded = jit.compile_function(fn)
    assert compiled_is_external(loaded)  # loaded from the cached .so, not the VM Function handed in
    assert so.stat().st_mtime_ns == mtime
    x = np.linspace(-0.3, 0.3, NX)
    assert np.array_equal(np.array(loaded(x)), np.array(fn(x)))


def test_changed_model_changes_the_cache_key():
    gs = load_gains("default")
    heavier = dataclasses.replace(gs.helicopter, m=9.0)
    key = jit.library_path(get_controller("csmc", gs.helicopter).step_function(H), "cc")[0]
    same = jit.library_path(get_controller("csmc", gs.helicopter).step_function(H), "cc")[0]
    other = jit.library_path(get_controller("csmc", heavier).step_function(H), "cc")[0]
    assert key == same
    assert key != other


def test_no_compiler_falls_back_to_the_vm_with_one_line(monkeypatch, capsys):
    monkeypatch.setenv("CC", "")
    monkeypatch.setattr(progress, "_NOTED", set())
    assert jit.find_compiler() is None
    assert jit.resolve_backend("auto") == "casadi"
    assert jit.resolve_backend("auto") == "casadi"
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "casadi" in err.lower()
    with pytest.raises(HeliSymError):
        jit.resolve_backend("c")


# --------------------------------------------------------------------------
# the export
# --------------------------------------------------------------------------
def test_controller_names():
    names = codegen.controller_names("all")
    assert names[:2] == ["csmc", "smc"]
    assert codegen.controller_names("smc, csmc") == ["smc", "csmc"]
    with pytest.raises(ConfigError):
        codegen.controller_names("pid")
    assert codegen_controller.c_name("endo-smc") == "endo_smc"


@pytest.mark.parametrize("name", [n for n in codegen.controller_names("all") if n not in codegen.MPC_NAMES])
def test_init_function_is_memory0(name):
    ctrl = get_controller(name)
    fn = codegen_controller.init_function(ctrl)
    assert fn.name() == f"{codegen_controller.c_name(name)}_init"
    rng = np.random.default_rng(3)
    for _ in range(5):
        x0 = rng.uniform(-1, 1, NX) * np.array([5, 5, 5, 2, 2, 2, 0.5, 0.5, 3, 1, 1, 1])
        np.testing.assert_allclose(np.array(fn(x0)).ravel(), ctrl.memory0(x0), rtol=1e-13, atol=1e-13)


def test_export_writes_the_documented_files(exported):
    folder = exported / "csmc"
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted(["csmc.h", "csmc.c", "csmc_gen.c", "csmc_gen.h", "csmc_sim.h", "csmc_sim.c",
                            "csmc_plant_gen.c", "csmc_plant_gen.h", "main.c", "mcu_main.c", "mcu_report.sh",
                            "test_csmc.c", "Makefile",
                            "README.md", ".gitignore"])
    header = (folder / "csmc.h").read_text()
    for macro in ("CSMC_NX 12", "CSMC_NMEM 22", "CSMC_NGAINS 27", "CSMC_NU 4", "CSMC_SAMPLE_TIME 0.001"):
        assert f"#define {macro}" in header
    assert "int csmc_step_eval(const double x[CSMC_NX]" in header
    assert "/* [26] L3 */" in header and "Lambda1[0]" in header
    gen = (folder / "csmc_gen.c").read_text()
    assert "int csmc_step(const casadi_real** arg" in gen and "int csmc_init(const casadi_real** arg" in gen
    for text in [p.read_text() for p in folder.iterdir()]:
        assert str(exported) not in text and "/tmp" not in text
    readme = (folder / "README.md").read_text()
    assert "input vector" in readme and "1 ms" in readme and "make" in readme


def test_export_is_byte_stable(tmp_path, exported):
    codegen.export("csmc", tmp_path / "again")
    # this tree's heli_sym (not whatever is installed), in a fresh process with another hash seed
    env = dict(os.environ, PYTHONHASHSEED="12345",
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    code = f"from heli_sym.codegen import export as codegen; codegen.export('csmc', {str(tmp_path / 'other')!r})"
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=tmp_path)
    first = sorted((exported / "csmc").iterdir())
    for parent in ("again", "other"):
        for p in first:
            assert (tmp_path / parent / "csmc" / p.name).read_bytes() == p.read_bytes(), f"{parent}: {p.name}"


def test_check_detects_stale_and_missing_files(tmp_path):
    codegen.export("csmc", tmp_path)
    assert codegen.check("csmc", tmp_path) == []
    (tmp_path / "csmc" / "libcsmc.a").write_bytes(b"build product")  # extra files are ignored
    assert codegen.check("csmc", tmp_path) == []
    gen = tmp_path / "csmc" / "csmc_gen.c"
    gen.write_bytes(gen.read_bytes().replace(b"return 0;", b"return 1;", 1))
    assert codegen.check("csmc", tmp_path) == ["csmc_gen.c"]
    (tmp_path / "csmc" / "README.md").unlink()
    assert codegen.check("csmc", tmp_path) == ["README.md", "csmc_gen.c"]
    assert codegen.check("smc", tmp_path) == sorted(codegen.render("smc"))


def test_check_problems_tell_a_missing_export_from_a_stale_one(tmp_path):
    # every file of a never-committed export was called "stale"
    codegen.export("csmc", tmp_path)
    assert codegen.check_problems(["csmc"], tmp_path) == []
    assert codegen.check_problems(["csmc", "smc"], tmp_path) == ["smc/ missing (never exported here, or not committed)"]
    (tmp_path / "csmc" / "README.md").unlink()
    (tmp_path / "csmc" / "Makefile").unlink()
    gen = tmp_path / "csmc" / "csmc_gen.c"
    gen.write_bytes(gen.read_bytes() + b"\n")
    assert codegen.check_problems(["csmc"], tmp_path) == [
        "csmc/Makefile, csmc/README.md missing", "csmc/csmc_gen.c stale (differs from a fresh export)"]
    (tmp_path / "csmc" / "csmc.h").write_bytes(b"")
    assert codegen.check_problems(["csmc"], tmp_path)[1] == (
        "csmc/csmc.h, csmc/csmc_gen.c stale (differ from a fresh export)")
    assert codegen.check_problems(["csmc"], tmp_path, real="float") == [
        "csmc_float/ missing (never exported here, or not committed)"]


@pytest.mark.parametrize("name, real, names, skipped", [
    ("all", "double", ["csmc", "smc", "endo-smc", "mpc"], {}),
    ("all", "float", ["csmc", "smc", "endo-smc"], {"mpc": codegen.MPC_DOUBLE_ONLY}),
    ("csmc,smc", "float", ["csmc", "smc"], {}),
    ("mpc-of", "double", ["mpc"], {}),
])
def test_export_selection_leaves_out_of_all_what_cannot_be_made(name, real, names, skipped):
    assert codegen.export_selection(name, real) == (names, skipped)


@pytest.mark.parametrize("name", ["mpc", "csmc,mpc", "mpc-of"])
def test_export_selection_refuses_a_named_controller_that_cannot_be_made(name):
    with pytest.raises(ConfigError, match=r"^the mpc export is double only .*; drop --real float or choose csmc"):
        codegen.export_selection(name, "float")


def test_cli_float_all_exports_every_controller_that_has_a_float_form(tmp_path, capsys):
    from heli_sym import cli

    out = tmp_path / "cg"
    # --quiet: a note is not a progress line (on a busy machine the stages take over 2 s and are said)
    assert cli.main(["codegen", "--controller", "all", "--real", "float", "--quiet", "--out", str(out)]) == 0
    std = capsys.readouterr()
    assert std.err == "heli-sym: note: mpc skipped: " + codegen.MPC_DOUBLE_ONLY + "\n"
    assert sorted(p.name for p in out.iterdir()) == ["csmc_float", "endo-smc_float", "smc_float"]
    assert std.out.count("wrote ") == 3
    assert cli.main(["codegen", "--check", "--controller", "all", "--real", "float", "--out", str(out)]) == 0
    assert "is up to date (csmc, smc, endo-smc)" in capsys.readouterr().out
    assert cli.main(["codegen", "--check", "--controller", "all", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "csmc/ missing (never exported here, or not committed); smc/ missing" in err
    assert "stale" not in err


def test_committed_export_is_up_to_date():  # the export is committed: a missing folder is a failure, not a skip
    assert codegen.check("csmc", REPO / "codegen") == [], "run: heli-sym codegen --controller csmc"


def _marked(path: Path) -> bool:
    from heli_sym.conventions import CODEGEN_MARKER
    from heli_sym.output_targets import MARKER_BYTES

    return CODEGEN_MARKER.encode() in path.read_bytes()[:MARKER_BYTES]


def test_every_exported_file_carries_the_marker_and_the_committed_export_is_accepted(exported):
    """Without the marker in each file (CasADi's own, the Makefile, .gitignore...) a re-export would refuse it."""
    for folder in (exported / "csmc", REPO / "codegen" / "csmc"):
        unmarked = [p.name for p in sorted(folder.iterdir()) if not _marked(p)]
        assert unmarked == [], folder


def test_a_file_of_the_export_folder_heli_sym_did_not_write_is_refused(tmp_path, capsys):
    """'codegen --out d' replaced the user's d/csmc/README.md (fault sweep): one line, exit 2, nothing written."""
    from heli_sym import cli

    mine = tmp_path / "csmc" / "README.md"
    mine.parent.mkdir()
    mine.write_text("# my notes\n")
    assert cli.main(["codegen", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{mine} exists and was not written by heli-sym codegen" in err
    assert mine.read_text() == "# my notes\n" and sorted(p.name for p in mine.parent.iterdir()) == ["README.md"]
    mine.unlink()  # its own files it replaces, as before
    assert cli.main(["codegen", "--out", str(tmp_path)]) == 0
    (tmp_path / "csmc" / "main.c").write_text("/* Generated by `heli-sym codegen`; do not edit */ int x;\n")
    assert cli.main(["codegen", "--out", str(tmp_path)]) == 0 and codegen.check("csmc", tmp_path) == []


# --------------------------------------------------------------------------
# building and running the exported C
# --------------------------------------------------------------------------
def _make(folder: Path, cc: str, *targets: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(["make", "-s", f"CC={cc}", "CFLAGS=-O2", *targets], cwd=folder,
                          capture_output=True, text=True)
    assert proc.returncode == 0, f"make {' '.join(targets)} with {cc} failed:\n{proc.stdout}\n{proc.stderr}"
    assert "warning" not in proc.stderr.lower(), proc.stderr
    return proc


def _vm_hover_loop(f: codegen_controller.ExportedFunctions, n: int) -> np.ndarray:
    """The example's loop in the VM: step then RK4, each Function called as is (MX calls)."""
    ctrl = f.controller
    S = ca.MX.sym("S", NX + ctrl.n_memory)
    g = ca.MX.sym("g", ctrl.n_gains)
    x, mem = S[:NX], S[NX:]
    u, mem_next, _, _ = f.step(x, ca.DM.zeros(15), ca.DM.zeros(3), mem, g)
    x_next = f.rk4(x, u, ca.DM.zeros(3), ca.DM.zeros(3), H)
    loop = ca.Function("loop", [S, g], [ca.vertcat(x_next, mem_next)]).mapaccum(n)
    x0 = np.asarray(load_scenario("hover").x0, float)
    S0 = np.concatenate([x0, np.array(f.init(x0)).ravel()])
    return np.array(loop(S0, ctrl.gain_vector(f.gains)))[:NX, -1]


@needs_make
@pytest.mark.parametrize("cc", COMPILERS)
def test_example_builds_runs_and_matches_the_vm(exported, tmp_path, cc, functions):
    folder = tmp_path / "csmc"
    shutil.copytree(exported / "csmc", folder)
    _make(folder, cc, "example")
    proc = subprocess.run(["./example"], cwd=folder, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    vals = dict(re.findall(r"^(\w+) = (.+)$", proc.stdout, re.M))
    pos = np.array([float(v) for v in vals["final_position_m"].split()])
    pos_err, yaw_err = float(vals["final_position_error_m"]), float(vals["final_yaw_error_rad"])
    assert pos_err < 1e-4 and abs(yaw_err) < 1e-4, proc.stdout
    assert np.isclose(pos_err, np.linalg.norm(pos), rtol=1e-12, atol=0)
    # the same loop in the CasADi VM gives the same numbers (compiled code == VM to round-off)
    x_vm = _vm_hover_loop(functions, 20_000)
    np.testing.assert_allclose(pos, x_vm[:3], rtol=0, atol=1e-9)
    assert abs(yaw_err - x_vm[8]) <= 1e-9
    # and the heli-sym simulation of the same case (different rounding, amplified by the
    # observers' sign() chattering near the equilibrium: only the converged level is compared)
    sim = simulate("hover", "csmc", disturbance="none", backend="casadi", progress=False)
    assert np.max(np.abs(sim.x_final[:3] - pos)) < 1e-5 and abs(sim.x_final[8] - yaw_err) < 1e-5


@needs_make
@pytest.mark.parametrize("cc", COMPILERS)
def test_c_test_builds_and_passes(exported, tmp_path, cc):
    folder = tmp_path / "csmc"
    shutil.copytree(exported / "csmc", folder)
    _make(folder, cc, "all")
    assert (folder / "libcsmc.a").is_file()
    proc = subprocess.run(["./test_csmc"], cwd=folder, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"test_csmc: all \d+ checks passed", proc.stdout), proc.stdout


@needs_make
@pytest.mark.parametrize("name", [n for n in codegen.controller_names("all") if n != "csmc" and n not in codegen.MPC_NAMES])
def test_other_controllers_export_build_and_pass(tmp_path, name):
    codegen.export(name, tmp_path)
    c = codegen_controller.c_name(name)
    folder = tmp_path / name
    _make(folder, COMPILERS[0], "all")
    proc = subprocess.run([f"./test_{c}"], cwd=folder, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout
    proc = subprocess.run(["./example"], cwd=folder, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "final_position_error_m" in proc.stdout


# --------------------------------------------------------------------------
# benchmark baseline and report
# --------------------------------------------------------------------------
def test_numpy_loop_is_the_same_closed_loop():
    from heli_sym.analysis import numpy_loop as nl

    diff = nl.agreement(duration=0.3)
    assert max(diff.values()) <= 1e-6, diff


def test_format_report_states_pass_and_miss():
    from heli_sym.analysis.bench import TARGETS, _verdict
    from heli_sym.analysis.bench_text import format_report

    res = {
        "quick": True,
        "environment": {"python": "3", "casadi": ca.__version__, "numpy": np.__version__, "machine": "m",
                        "compiler": "cc", "cflags": "-O2"},
        "closed_loop": {"scenario": "maneuver", "controller": "csmc", "disturbance": "paper", "duration_s": 60.0,
                        "c_s": 0.5, "casadi_s": 1.0, "numpy_s": 20.0, "numpy_measured_s": 0.6,
                        "numpy_measured_duration_s": 2.0},
        "step": {"function": "csmc_step", "n_mapped": 10, "c_mapped_us": 0.5, "casadi_mapped_us": 5.0,
                 "c_single_call_us": 50.0, "casadi_single_call_us": 60.0},
        "loading": {"cold_loop_s": 1.0, "cold_step_s": 0.2, "warm_loop_s": 0.01, "warm_cache_hit": True,
                    "warm_loop_in_process_s": 0.01},
        "targets": [],
    }
    values = {"loop_vs_numpy": 40.0, "loop_vs_vm": 2.0, "warm_load_s": 0.01, "cold_load_s": 1.0, "step_us": 0.5,
              "run_overhead_ms": 6.0}
    res["targets"] = [{"key": k, "what": w, "op": op, "target": t, "value": values[k],
                       "verdict": _verdict(values[k], op, t)} for k, w, op, t in TARGETS]
    text = format_report(res)
    assert "MISS" in text and "PASS" in text and "numpy loop" in text
    assert [t["verdict"] for t in res["targets"]] == ["MISS", "MISS", "PASS", "PASS", "PASS", "MISS"]


def test_an_export_written_before_the_marker_is_still_codegens_own(tmp_path, capsys):
    """The files of an earlier version's export (heli-sym's words, CasADi's header) are replaced, not refused."""
    from heli_sym import cli

    folder = tmp_path / "csmc"
    folder.mkdir()
    (folder / "README.md").write_text("# csmc\n\nGenerated by heli-sym 0.1.0 (`heli-sym codegen`). Do not edit.\n")
    (folder / "Makefile").write_text("# Makefile of the csmc export (generated by heli-sym 0.1.0; do not edit).\n")
    (folder / "csmc_gen.c").write_text("/* This file was automatically generated by CasADi 3.8.2.\n */\n")
    assert cli.main(["codegen", "--out", str(tmp_path)]) == 0, capsys.readouterr().err
    assert codegen.check("csmc", tmp_path) == [] and _marked(folder / "README.md")
