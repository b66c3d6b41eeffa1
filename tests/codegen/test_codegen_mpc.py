"""The standalone C99 export of the NMPC baseline (``heli-sym codegen --controller mpc``).

A short horizon (N = 4) keeps the generated solver small enough to build in a
few seconds; the default export (N = 30) is the same code at a larger size.
Timings are never asserted here.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from heli_sym import jit
from heli_sym.codegen import common as codegen_common
from heli_sym.codegen import export as codegen
from heli_sym.control.mpc import options as mpc_options, solver as mpc_solver
from heli_sym.errors import ConfigError
from heli_sym.sim import mpc_loop

pytestmark = pytest.mark.slow  # the full report / NMPC export: tens of seconds

OPTIONS = {"horizon_s": 0.2}  # N = 4 intervals of 50 ms
FILES = sorted(["mpc.h", "mpc.c", "mpc_gen.c", "mpc_gen.h", "mpc_sim.h", "mpc_sim.c", "mpc_plant_gen.c",
                "mpc_plant_gen.h", "main.c", "test_mpc.c", "Makefile", "README.md", ".gitignore"])
CC = jit.find_compiler()


def needs_make(test):
    """A C compiler (``needs_cc``: fails in CI without one) and ``make``."""
    test = pytest.mark.skipif(shutil.which("make") is None, reason="no make")(test)
    return pytest.mark.needs_cc(test)


def load_params():
    """The default helicopter parameters (those of the export)."""
    from heli_sym.params import load_gains

    return load_gains("default").helicopter


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``export("mpc", options=OPTIONS)`` into a temporary folder (returns the parent folder)."""
    out = tmp_path_factory.mktemp("codegen-mpc")
    paths = codegen.export("mpc", out, options=OPTIONS)
    assert sorted(p.name for p in paths) == FILES
    return out


@pytest.fixture(scope="module")
def built(exported: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the export built with ``make all`` (warnings are errors)."""
    folder = tmp_path_factory.mktemp("build-mpc") / "mpc"
    shutil.copytree(exported / "mpc", folder)
    proc = subprocess.run(["make", "-s", f"CC={CC}", "CFLAGS=-O2", "all"], cwd=folder, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, f"make failed:\n{proc.stdout}\n{proc.stderr}"
    assert "warning" not in proc.stderr.lower(), proc.stderr
    return folder


def test_names_include_mpc_and_mpc_of_shares_it():
    assert codegen.controller_names("all")[-1] == "mpc"
    assert codegen.controller_names("mpc-of") == ["mpc"]
    assert codegen.controller_names("mpc, mpc-of, csmc") == ["mpc", "csmc"]
    assert codegen.canonical_name("mpc-of") == "mpc"
    with pytest.raises(ConfigError, match="mpc-of"):
        codegen.controller_names("nmpc")


def test_options_are_checked():
    with pytest.raises(ConfigError, match="mpc export only"):
        codegen.render("csmc", options=OPTIONS)
    with pytest.raises(ConfigError, match="bogus"):
        codegen.render("mpc", options={"bogus": 1})
    with pytest.raises(ConfigError, match="horizon_s"):
        codegen.render("mpc", options={"horizon_s": -1.0})
    with pytest.raises(ConfigError):
        codegen.render("mpc", options=3)
    with pytest.raises(ConfigError, match="hpipm.*cannot be exported"):
        codegen.render("mpc", options={**OPTIONS, "rti_solver": "hpipm"})


def test_export_writes_the_documented_interface(exported):
    folder = exported / "mpc"
    from heli_sym.conventions import CODEGEN_MARKER
    from heli_sym.output_targets import MARKER_BYTES

    assert [p.name for p in folder.iterdir() if CODEGEN_MARKER.encode() not in p.read_bytes()[:MARKER_BYTES]] == []
    header = (folder / "mpc.h").read_text()
    N = 4
    nw, ng = N * 16 + 12, (N + 1) * 12
    for macro in (f"MPC_N {N}", "MPC_NX 12", "MPC_NU 4", "MPC_ND 6", f"MPC_NW {nw}", f"MPC_NG {ng}",
                  f"MPC_NP {12 + ng + 6}", f"MPC_NREF {ng}", f"MPC_NSOL {2 * nw + ng}", "MPC_DT 0.05",
                  "MPC_HORIZON 0.2", "MPC_RTI 1", "MPC_U_LOWER { -0.3, -0.2, -0.2, -0.4 }"):
        assert f"#define {macro}" in header, macro
    assert ("int mpc_solve(const double x_meas[MPC_NX], const double ref[MPC_NREF], "
            "const double warm_start[MPC_NSOL],\n    double u[MPC_NU], double solution_out[MPC_NSOL], "
            "mpc_work_t *work);") in header
    assert "every function is reentrant" in header and "NOT reentrant" not in header
    assert "double lbx[" not in header  # the RTI step has its bounds compiled in
    name = re.search(r'#define MPC_SOLVER_NAME "(\w+)"', header).group(1)
    # the default RTI step (rti_solver qrqp-condensed), the very Function simulate_mpc calls
    nm = mpc_solver.get_nmpc(mpc_options.MPCOptions(**OPTIONS), load_params(), "casadi")
    assert nm.kind == "qrqp-condensed"
    assert name == nm.solver_vm.name() and name.startswith("mpc_rtiqrqpcondensed_N4_")
    gen = (folder / "mpc_gen.c").read_text()
    for fn in (name, "mpc_fg", "mpc_dob"):
        assert f"int {fn}(const casadi_real** arg" in gen, fn
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", gen)
    assert "sqpmethod" not in gen and "CASADI_MAX_NUM_THREADS" not in gen  # no static memory slot
    readme = (folder / "README.md").read_text()
    for text in ("mpc-of", "No dynamic allocation", "Every function is reentrant", "MPC_DT", "make check",
                 "Horizon 0.2 s", 'rti_solver = "qrqp-condensed"', "`mpc_fg`"):
        assert text in readme, text
    assert "not reentrant" not in readme
    for p in folder.iterdir():
        text = p.read_text()
        assert str(exported) not in text and "/tmp" not in text


def test_export_is_byte_stable_and_checked(exported, tmp_path):
    codegen.export("mpc-of", tmp_path / "again", options=OPTIONS)  # mpc-of writes the same mpc/ folder
    # this tree's heli_sym (not whatever is installed), in a fresh process with another hash seed
    env = dict(os.environ, PYTHONHASHSEED="12345",
               PYTHONPATH=os.pathsep.join(filter(None, [str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH")])))
    code = (f"from heli_sym.codegen import export as codegen; "
            f"codegen.export('mpc', {str(tmp_path / 'other')!r}, options={OPTIONS!r})")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=tmp_path)
    for parent in ("again", "other"):
        assert sorted(p.name for p in (tmp_path / parent / "mpc").iterdir()) == FILES
        for p in (exported / "mpc").iterdir():
            assert (tmp_path / parent / "mpc" / p.name).read_bytes() == p.read_bytes(), f"{parent}: {p.name}"
    folder = tmp_path / "again"
    assert codegen.check("mpc", folder, options=OPTIONS) == []
    assert codegen.check("mpc-of", folder, options=OPTIONS) == []
    (folder / "mpc" / "libmpc.a").write_bytes(b"build product")
    (folder / "mpc" / "mpc.h").write_text("stale")
    assert codegen.check("mpc", folder, options=OPTIONS) == ["mpc.h"]


def test_solver_memory_pool_must_be_declared():
    nm = mpc_solver.get_nmpc(mpc_options.MPCOptions(**OPTIONS, rti_solver="sqpmethod"), load_params(), "casadi")
    with pytest.raises(codegen_common.CodegenError, match="memory"):
        codegen_common.generate_c("mpc_gen", [nm.solver_vm])
    gen = codegen_common.generate_c("mpc_gen", [nm.solver_vm], memory_pool=(nm.solver_vm.name(),))
    assert gen.sizes[nm.solver_vm.name()]["W"] > 0


def test_sqpmethod_and_converged_exports_keep_the_nlp_solver():
    """``rti_solver = "sqpmethod"`` and ``mode = "converged"`` export the nlpsol Function and its wrapper."""
    for extra, prefix in (({"rti_solver": "sqpmethod"}, "mpc_rti_N4_"), ({"mode": "converged"}, "mpc_converged_N4_")):
        files = codegen.render("mpc", options={**OPTIONS, **extra})
        header, wrapper = files["mpc.h"].decode(), files["mpc.c"].decode()
        name = re.search(r'#define MPC_SOLVER_NAME "(\w+)"', header).group(1)
        nm = mpc_solver.get_nmpc(mpc_options.MPCOptions(**OPTIONS, **extra), load_params(), "casadi")
        assert nm.kind == "sqpmethod" and name == nm.solver_vm.name() and name.startswith(prefix)
        assert "NOT reentrant" in header and "double lbx[MPC_NW];" in header
        assert "work->arg[7] = work->guess + 2 * MPC_NW;" in wrapper and "mpc_fg" not in wrapper
        assert "static struct casadi_sqpmethod_data" in files["mpc_gen.c"].decode()
        assert "not reentrant" in files["README.md"].decode()


@needs_make
def test_sqpmethod_export_builds_and_passes(tmp_path):
    """The nlpsol export (``rti_solver = "sqpmethod"``) still builds strict and passes its C test."""
    codegen.export("mpc", tmp_path, options={**OPTIONS, "rti_solver": "sqpmethod"})
    folder = tmp_path / "mpc"
    proc = subprocess.run(["make", "-s", f"CC={CC}", "CFLAGS=-O1", "check"], cwd=folder, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, f"make check failed:\n{proc.stdout}\n{proc.stderr}"
    assert "warning" not in proc.stderr.lower(), proc.stderr
    assert re.search(r"test_mpc: all \d+ checks passed", proc.stdout), proc.stdout


@needs_make
def test_c_test_builds_and_passes(built):
    assert (built / "libmpc.a").is_file()
    proc = subprocess.run(["./test_mpc"], cwd=built, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"test_mpc: all \d+ checks passed", proc.stdout), proc.stdout
    assert re.search(r"trim: max \|u\| = 0 rad", proc.stdout), proc.stdout


@needs_make
def test_example_is_the_closed_loop_of_simulate_mpc(built):
    proc = subprocess.run(["./example"], cwd=built, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    vals = dict(re.findall(r"^(\w+) = (.+)$", proc.stdout, re.M))
    pos = np.array([float(v) for v in vals["final_position_m"].split()])
    assert int(vals["solver_failures"]) == 0
    res = mpc_loop.simulate_mpc("hover", disturbance="none", options=mpc_options.MPCOptions(**OPTIONS),
                               backend="casadi")
    assert res.metrics["mpc"]["failures"] == 0
    np.testing.assert_allclose(pos, res.x_final[:3], rtol=0, atol=1e-9)
    assert abs(float(vals["final_yaw_error_rad"]) - res.x_final[8]) <= 1e-9
    assert abs(float(vals["max_abs_u_rad"]) - np.max(np.abs(res.u))) <= 1e-9


@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_nmpc_export_compiles_strict(exported, tmp_path):
    """Both NMPC translation units build under -std=c99 -Wall -Wextra -Werror -pedantic (compile only).

    CasADi's generated code has unused parameters (iw, w, mem; no CodeGenerator
    option avoids them, casadi/casadi#1875); the wrappers include it between
    ``#pragma GCC diagnostic`` push/pop.  Compiling the generated file on its
    own is what fails, so this also checks that it does (the wrapper is needed).
    """
    folder = exported / "mpc"
    for unit in ("mpc_sim.c", "mpc.c"):
        proc = subprocess.run([CC, *codegen_common.C_WARN.split(), "-O0", "-c", unit, "-o", str(tmp_path / "u.o")],
                              cwd=folder, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"{unit}:\n{proc.stderr}"
        assert "warning" not in proc.stderr.lower(), proc.stderr
    proc = subprocess.run([CC, *codegen_common.C_WARN.split(), "-c", "mpc_plant_gen.c", "-o", str(tmp_path / "g.o")],
                          cwd=folder, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "unused parameter" in proc.stderr
