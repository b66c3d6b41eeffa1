"""Direct, fast tests of :mod:`heli_sym.verify.equivalence`'s own logic (no compiler, no closed loop).

The expensive parts — building the closed-loop step, compiling it, exporting C, running make, the
ctypes library — are replaced by small stand-ins that record what they are given and return known
numbers, so that what is tested is the module's logic: which recorded states are sampled and how the
loop state is assembled, the relative-difference rule (NaN, tolerance boundary), the pass / fail
decision and its text, the C-test cache (key, file, round trip), the float closed loop's RMS
figures, and the parsing of a captured ``make mcu`` report.  These are the tests the mutation run of
``equivalence.py`` uses (docs/MUTATION.md); the real compiled paths are tested in
``test_equivalence.py`` and ``tests/codegen``.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import heli_sym.codegen.controller as cgc
import heli_sym.codegen.export as cge
import heli_sym.control.registry as registry
import heli_sym.params as params
import heli_sym.sim.disturbance as disturbance
import heli_sym.sim.scenario as scenario
import heli_sym.sim.step as simstep
from heli_sym import disk_cache, jit, progress
from heli_sym.codegen import common
from heli_sym.conventions import H
from heli_sym.verify import equivalence as eq


# --------------------------------------------------------------------------
# _bucket, compiler_missing
# --------------------------------------------------------------------------
@pytest.mark.parametrize("x, text", [
    (0.0, "0"), (1e-17, "<= 1e-15"), (1e-15, "<= 1e-15"), (1.01e-15, "<= 1e-14"), (1e-14, "<= 1e-14"),
    (5e-14, "<= 1e-13"), (1e-13, "<= 1e-13"), (1e-12, "<= 1e-12"), (3e-12, "<= 1e-11"), (1e-11, "<= 1e-11"),
    (1e-10, "<= 1e-10"), (1.5e-10, "1.50e-10"), (2.0, "2.00e+00"), (float("inf"), "inf")])
def test_bucket(x, text):
    assert eq._bucket(x) == text


def test_compiler_missing(monkeypatch):
    monkeypatch.setattr(jit, "find_compiler", lambda: None)
    assert eq.compiler_missing() == eq.NO_COMPILER == "no C compiler found (cc, gcc, clang or $CC)"
    monkeypatch.setattr(jit, "find_compiler", lambda: "/usr/bin/cc")
    assert eq.compiler_missing() is None


# --------------------------------------------------------------------------
# closed_loop_equivalence with stand-ins for the step, its compilation and the run
# --------------------------------------------------------------------------
class _Step:
    """Stand-in closed-loop step: S_next = 3 everywhere (rel. diff = offset / 4), log = [-1, NaN]."""

    def __init__(self):
        self.calls = []

    def __call__(self, S, p, delta, wind):
        self.calls.append((np.array(S), p, delta, wind))
        return np.full(4, 3.0), np.array([-1.0, np.nan])


class _Compiled:
    """The 'compiled' step: the stand-in plus offsets at chosen samples (keyed by the sample number S[-1])."""

    def __init__(self, step, off_S=None, off_log=None):
        self.step, self.off_S, self.off_log = step, off_S or {}, off_log or {}

    def __call__(self, S, p, delta, wind):
        a, b = (np.array(v, float) for v in self.step(S, p, delta, wind))
        k = int(S[-1])
        if k in self.off_S:
            a = a + self.off_S[k]
        if k in self.off_log:
            b = b + self.off_log[k]
        return a, b


def _run(n, seed=3):
    rng = np.random.default_rng(seed)
    return SimpleNamespace(t=np.arange(n) * H + 1e-7 * H, x=rng.normal(size=(n, 12)), memory=rng.normal(size=(n, 3)))


@pytest.fixture
def rig(monkeypatch):
    """Stand-ins for every expensive call of closed_loop_equivalence; returns what they recorded."""
    rec = SimpleNamespace(gains=[], scenario=[], duration=[], dist=[], ctrl=[], cls=[], compiled=[], backend_of=[],
                          step=_Step(), off_S={}, off_log={}, backend="c", wind=[])
    gs = SimpleNamespace(helicopter=SimpleNamespace(Z_w=-0.7))
    sc = SimpleNamespace(disturbance="the-disturbance-spec")

    def load_gains(name):
        rec.gains.append(name)
        return gs

    class _Sc:
        def __init__(self, name):
            rec.scenario.append(name)

        def with_duration(self, d):
            rec.duration.append(d)
            return sc

    class _Dist:
        terms = "the-terms"

        def delta_vector(self):
            return np.array([0.5, 0.25])

        def stage_wind(self, t, h):
            rec.wind.append((t, h))
            return np.array([t, 2 * t, 3 * t]), "not-the-wind"

    def make_disturbance(spec, seed, z_w):
        rec.dist.append((spec, seed, z_w))
        return _Dist()

    def controller_for(name, g):
        rec.ctrl.append((name, g))
        return SimpleNamespace(gain_vector=lambda g_: np.array([float(len(name)), 2.0]) if g_ is gs else None)

    def closed_loop_step(ctrl, sc_, terms):
        rec.cls.append((sc_, terms))
        return rec.step

    def compile_function(fn):
        rec.compiled.append(fn)
        return _Compiled(fn, rec.off_S, rec.off_log)

    def backend_of(fn):
        rec.backend_of.append(fn)
        return rec.backend

    monkeypatch.setattr(jit, "find_compiler", lambda: "/usr/bin/cc")
    monkeypatch.setattr(jit, "compile_function", compile_function)
    monkeypatch.setattr(jit, "backend_of", backend_of)
    monkeypatch.setattr(params, "load_gains", load_gains)
    monkeypatch.setattr(scenario, "load_scenario", _Sc)
    monkeypatch.setattr(disturbance, "make_disturbance", make_disturbance)
    monkeypatch.setattr(registry, "controller_for", controller_for)
    monkeypatch.setattr(simstep, "closed_loop_step", closed_loop_step)
    rec.gs, rec.sc = gs, sc
    return rec


def test_equivalence_samples_the_recorded_states_and_passes(rig):
    runs = {"csmc": _run(10)}
    out = eq.closed_loop_equivalence(runs, seed=5, duration=0.25, scenario="hover", gains="tuned", samples=4)
    assert list(out) == ["available", "samples", "tol", "controllers"]
    assert out["available"] is True and out["samples"] == 4 and out["tol"] == 1e-9 == eq.EQUIV_TOL
    assert rig.gains == ["tuned"] and rig.scenario == ["hover"] and rig.duration == [0.25]
    assert rig.dist == [("the-disturbance-spec", 5, -0.7)] and rig.cls == [(rig.sc, "the-terms")]
    assert rig.ctrl == [("csmc", rig.gs)] and rig.compiled == [rig.step]
    assert len(rig.backend_of) == 1 and isinstance(rig.backend_of[0], _Compiled)
    # evenly spread samples 0, 3, 6, 9; S = [x, memory, sample number]; both sides called with the same inputs
    r = runs["csmc"]
    calls = rig.step.calls
    assert len(calls) == 8
    for j, i in enumerate([0, 3, 6, 9]):
        for S, p, delta, wind in calls[2 * j:2 * j + 2]:
            assert np.array_equal(S, np.concatenate([r.x[i], r.memory[i], [float(i)]]))
            assert p.tolist() == [4.0, 2.0] and delta.tolist() == [0.5, 0.25]
            assert np.array_equal(wind, [r.t[i], 2 * r.t[i], 3 * r.t[i]])
        assert rig.wind[j] == (r.t[i], H)
    c = out["controllers"]["csmc"]
    assert c == {"status": "pass", "max_rel_diff": {"S_next": 0.0, "log": 0.0}, "n_samples": 4, "backend": "c",
                 "detail": "compiled C and CasADi VM closed-loop step agree at 4 recorded hover states: "
                           "max rel. diff 0 <= 1e-09"}


def test_equivalence_default_samples_and_duplicates(rig):
    out = eq.closed_loop_equivalence({"a": _run(500)}, seed=0, duration=1.0)
    assert out["samples"] == 200 and out["controllers"]["a"]["n_samples"] == 200
    assert rig.gains == ["default"] and rig.scenario == ["maneuver"]
    assert int(rig.step.calls[-1][0][-1]) == 499 and int(rig.step.calls[0][0][-1]) == 0
    rig.step.calls.clear()
    out = eq.closed_loop_equivalence({"a": _run(10)}, seed=0, duration=1.0, samples=30)  # 30 asked, 10 exist
    assert out["controllers"]["a"]["n_samples"] == 10
    assert [int(c[0][-1]) for c in rig.step.calls[::2]] == list(range(10))


def test_equivalence_relative_difference_and_tolerance(rig):
    off = 2.0 ** -33  # S_next = 3: rel = off / (1 + 3); log[0] = -1: rel = off / (1 + |-1|)
    rig.off_S.update({3: np.array([0.0, off, 0.0, -off / 2]), 6: np.array([off / 4, 0, 0, 0])})
    rig.off_log.update({9: np.array([-off / 2, 0.0])})
    out = eq.closed_loop_equivalence({"csmc": _run(10)}, seed=1, duration=0.1, samples=4)
    c = out["controllers"]["csmc"]
    assert c["max_rel_diff"] == {"S_next": off / 4, "log": off / 4}
    assert c["status"] == "pass" and c["detail"].endswith("max rel. diff <= 1e-10 <= 1e-09")
    rig.off_log.update({9: np.array([-off, 0.0])})  # log now the larger: rel = off / 2
    c = eq.closed_loop_equivalence({"csmc": _run(10)}, seed=1, duration=0.1, samples=4)["controllers"]["csmc"]
    assert c["max_rel_diff"] == {"S_next": off / 4, "log": off / 2}
    # exactly at the tolerance passes, just below it fails
    c = eq.closed_loop_equivalence({"csmc": _run(10)}, seed=1, duration=0.1, samples=4, tol=off / 2)
    assert c["tol"] == off / 2 and c["controllers"]["csmc"]["status"] == "pass"
    assert c["controllers"]["csmc"]["detail"].endswith(f"max rel. diff <= 1e-10 <= {off / 2:g}")
    c = eq.closed_loop_equivalence({"csmc": _run(10)}, seed=1, duration=0.1, samples=4, tol=off / 2.001)
    c = c["controllers"]["csmc"]
    assert c["status"] == "fail"
    assert c["detail"] == ("compiled C and CasADi VM closed-loop step agree at 4 recorded maneuver states: "
                           f"max rel. diff <= 1e-10 > {off / 2.001:g}")


def test_equivalence_nan_never_matches_a_number(rig):
    rig.off_S.update({6: np.array([0.0, 0.0, np.nan, 0.0])})  # a NaN in the compiled result only
    c = eq.closed_loop_equivalence({"csmc": _run(10)}, seed=1, duration=0.1, samples=4)["controllers"]["csmc"]
    assert c["max_rel_diff"] == {"S_next": float("inf"), "log": 0.0}  # log's NaN is in both: no difference
    assert c["status"] == "fail" and "max rel. diff inf > 1e-09" in c["detail"]


def test_equivalence_a_vm_backend_fails_whatever_the_numbers(rig):
    rig.backend = "casadi"
    c = eq.closed_loop_equivalence({"csmc": _run(10)}, seed=1, duration=0.1, samples=4)["controllers"]["csmc"]
    assert c["status"] == "fail" and c["backend"] == "casadi" and c["max_rel_diff"] == {"S_next": 0.0, "log": 0.0}
    assert c["detail"] == "the 'compiled' step is not a loaded C library (backend casadi): nothing was compared"


def test_equivalence_controllers_order_and_missing_runs(rig):
    runs = {"a": _run(4), "b": None, "c": _run(4)}
    out = eq.closed_loop_equivalence(runs, seed=1, duration=0.1, samples=2)
    assert list(out["controllers"]) == ["a", "b", "c"]
    assert out["controllers"]["b"] == {"status": "warn", "detail": "no completed run to sample states from"}
    assert [n for n, _ in rig.ctrl] == ["a", "c"]
    out = eq.closed_loop_equivalence(runs, seed=1, duration=0.1, samples=2, controllers=["c", "zz"])
    assert list(out["controllers"]) == ["c", "zz"] and out["controllers"]["zz"]["status"] == "warn"
    assert out["controllers"]["c"]["status"] == "pass"


def test_equivalence_without_a_compiler(rig, monkeypatch):
    monkeypatch.setattr(jit, "find_compiler", lambda: None)
    assert eq.closed_loop_equivalence({"a": _run(4)}, seed=1, duration=0.1) == {
        "available": False, "reason": "no C compiler found (cc, gcc, clang or $CC)"}
    assert rig.gains == [] and rig.step.calls == []


# --------------------------------------------------------------------------
# the C-test cache and the compiler version
# --------------------------------------------------------------------------
def test_c_test_cache_round_trip(monkeypatch, tmp_path):
    root = tmp_path / "deep" / "cache"  # parents do not exist yet
    monkeypatch.setenv("HELI_SYM_CACHE", str(root))
    assert eq._c_test_cache("k1") == root / "c-tests" / "k1.json"
    assert eq._cached_c_test("k1") is None
    eq._store_c_test("k1", {"status": "pass", "detail": "ok"})
    assert (root / "c-tests" / "k1.json").read_text(encoding="utf-8") == '{"detail": "ok", "status": "pass"}'
    assert eq._cached_c_test("k1") == {"status": "pass", "detail": "ok"}
    eq._store_c_test("k1", {"status": "fail", "detail": "no"})  # the folder exists now: overwritten
    assert eq._cached_c_test("k1") == {"status": "fail", "detail": "no"} and eq._cached_c_test("k2") is None
    (root / "c-tests" / "k3.json").write_text("{not json", encoding="utf-8")
    assert eq._cached_c_test("k3") is None


def test_a_damaged_c_test_record_is_not_trusted(monkeypatch, tmp_path, capsys):
    from heli_sym import jit

    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    monkeypatch.setattr(progress, "_NOTED", set())
    eq._store_c_test("k", {"status": "fail", "detail": "make check exited 2"})
    assert jit.entry_state(eq._c_test_cache("k")) == "ok"
    path = eq._c_test_cache("k")
    path.write_text('{"detail": "ok", "status": "pass"}')  # edited on disk: a failure turned into a pass
    assert eq._cached_c_test("k") is None
    assert f"cached C test result {path} fails its checksum: rebuilding it" in capsys.readouterr().err
    assert disk_cache.write_cached(path, b'{"status": 1}')  # trusted bytes, not a result
    assert eq._cached_c_test("k") is None
    assert capsys.readouterr().err.strip() == f"heli-sym: cached C test result {path} is not a test result: running the test again"
    assert disk_cache.write_cached(path, b'["pass"]') and eq._cached_c_test("k") is None


def test_store_c_test_in_an_unwritable_cache_is_silent(monkeypatch, tmp_path):
    (tmp_path / "c-tests").write_text("a file where the folder should be")
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    eq._store_c_test("k", {"status": "pass"})  # no exception
    assert eq._cached_c_test("k") is None


def test_compiler_version(tmp_path, monkeypatch):
    assert eq._compiler_version(None) == ""
    assert eq._compiler_version(str(tmp_path / "no-such-cc")) == ""
    cc = tmp_path / "cc"
    cc.write_text("#!/bin/sh\necho \"  fake cc $1 9.1\"\necho\n")
    cc.chmod(0o755)
    assert eq._compiler_version(str(cc)) == "fake cc --version 9.1"
    seen = {}

    def boom(*a, **k):
        seen.update(k)
        raise subprocess.TimeoutExpired("cc", 30)
    monkeypatch.setattr(subprocess, "run", boom)
    assert eq._compiler_version(str(cc)) == "" and seen["timeout"] == 30 and seen["capture_output"] is True


# --------------------------------------------------------------------------
# codegen_export with a stand-in export and make
# --------------------------------------------------------------------------
class _Make:
    """Stand-in subprocess.run: ``cc --version`` and ``make -s check CC=...``."""

    def __init__(self, rc=0, stdout="", stderr="", timeout=False, version="cc 1.0\n"):
        self.rc, self.stdout, self.stderr, self.timeout, self.version = rc, stdout, stderr, timeout, version
        self.checks = []

    def __call__(self, cmd, **kw):
        if cmd[1:] == ["--version"]:
            return SimpleNamespace(returncode=0, stdout=self.version, stderr="")
        self.checks.append((cmd, kw))
        assert Path(kw["cwd"]).is_dir()
        if self.timeout:
            raise subprocess.TimeoutExpired(cmd, kw["timeout"])
        return SimpleNamespace(returncode=self.rc, stdout=self.stdout, stderr=self.stderr)


@pytest.fixture
def export_rig(monkeypatch, tmp_path):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path / "cache"))
    rec = SimpleNamespace(tmp=[], make=_Make(stdout="line 1\n\nline 2\n  \nline 3\nall 12 checks passed\n\n"))

    def export(n, tmp):
        rec.tmp.append(tmp)
        d = Path(tmp) / f"{n}_out"
        d.mkdir()
        paths = [d / "z.c", d / "a.h"]
        paths[0].write_text(f"/* {n} */ int x;\n")
        paths[1].write_text(f"#define N_{n.upper().replace('-', '_')} 1\n")
        return paths

    monkeypatch.setattr(cge, "controller_names", lambda name: ["csmc", "smc", "mpc"] if name == "all" else None)
    monkeypatch.setattr(cge, "MPC_NAMES", ("mpc", "mpc-of"))
    monkeypatch.setattr(cge, "export", export)
    monkeypatch.setattr(jit, "find_compiler", lambda: "/opt/cc")
    monkeypatch.setattr(eq.shutil, "which", lambda name: "/usr/bin/make" if name == "make" else None)
    monkeypatch.setattr(subprocess, "run", lambda cmd, **kw: rec.make(cmd, **kw))
    return rec


def _files(n):
    z, a = f"/* {n} */ int x;\n".encode(), f"#define N_{n.upper()} 1\n".encode()
    return {"a.h": {"bytes": len(a), "sha256": hashlib.sha256(a).hexdigest()},
            "z.c": {"bytes": len(z), "sha256": hashlib.sha256(z).hexdigest()}}


def test_codegen_export_files_hashes_and_c_test(export_rig, tmp_path):
    out = eq.codegen_export()
    assert list(out) == ["csmc", "smc", "mpc"]
    assert list(out["csmc"]["files"]) == ["a.h", "z.c"] and out["csmc"]["files"] == _files("csmc")
    assert out["smc"]["c_test"] == {"status": "pass", "detail": "make check: line 2 / line 3 / all 12 checks passed"}
    cmd, kw = export_rig.make.checks[0]
    assert cmd == ["/usr/bin/make", "-s", "check", "CC=/opt/cc"] and kw["timeout"] == 300
    assert Path(kw["cwd"]).name == "csmc_out" and kw["capture_output"] is True and kw["text"] is True
    assert len(export_rig.make.checks) == 3 and not Path(export_rig.tmp[0]).exists()  # scratch folder removed
    # the result is cached under the hash of the files, compiler, make and compiler version
    key = hashlib.sha256(json.dumps({"files": _files("smc"), "cc": "/opt/cc", "make": "/usr/bin/make",
                                     "version": "cc 1.0"}, sort_keys=True).encode()).hexdigest()
    stored = tmp_path / "cache" / "c-tests" / f"{key}.json"
    assert json.loads(stored.read_text()) == out["smc"]["c_test"]
    assert disk_cache.write_cached(stored, json.dumps({"status": "pass", "detail": "from the cache"}).encode())
    again = eq.codegen_export(include_mpc=False, timeout=7)
    assert list(again) == ["csmc", "smc"] and again["smc"]["c_test"]["detail"] == "from the cache"
    assert len(export_rig.make.checks) == 3  # nothing rebuilt
    export_rig.make.version = "cc 2.0\n"  # another compiler version: another key, built again
    third = eq.codegen_export(include_mpc=False, timeout=7)
    assert third["smc"]["c_test"]["detail"].startswith("make check: ") and len(export_rig.make.checks) == 5
    assert export_rig.make.checks[-1][1]["timeout"] == 7


@pytest.mark.parametrize("stderr, stdout, detail", [
    ("warning: x\nerror: the check failed\n", "a\nb\n", "make check exited 2: error: the check failed"),
    ("", "a\nlast stdout line\n", "make check exited 2: last stdout line"),
    ("", "", "make check exited 2: (no output)")])
def test_codegen_export_failing_check_is_reported_and_cached(export_rig, tmp_path, stderr, stdout, detail):
    export_rig.make.rc, export_rig.make.stderr, export_rig.make.stdout = 2, stderr, stdout
    out = eq.codegen_export(include_mpc=False)
    assert out["csmc"]["c_test"] == {"status": "fail", "detail": detail}
    assert len(list((tmp_path / "cache" / "c-tests").glob("*.json"))) == 2


def test_codegen_export_timeout_is_a_failure_not_cached(export_rig, tmp_path):
    export_rig.make.timeout = True
    out = eq.codegen_export(include_mpc=False, timeout=12.5)
    assert out["csmc"]["c_test"] == {"status": "fail", "detail": "make check timed out after 12.5 s"}
    assert not (tmp_path / "cache" / "c-tests").exists()


@pytest.mark.parametrize("missing", ["make", "cc"])
def test_codegen_export_without_make_or_compiler(export_rig, monkeypatch, missing):
    if missing == "make":
        monkeypatch.setattr(eq.shutil, "which", lambda name: None)
    else:
        monkeypatch.setattr(jit, "find_compiler", lambda: None)
    out = eq.codegen_export()
    assert all(e["c_test"] == {"status": "warn", "detail": "not run: needs make and a C compiler"}
               for e in out.values()) and len(out) == 3
    assert out["mpc"]["files"] == _files("mpc") and export_rig.make.checks == []


def test_codegen_export_without_files_runs_make_in_the_named_folder(export_rig, monkeypatch):
    monkeypatch.setattr(cge, "export", lambda n, tmp: (Path(tmp) / n).mkdir() or [])
    out = eq.codegen_export(include_mpc=False)
    assert out["csmc"]["files"] == {} and Path(export_rig.make.checks[0][1]["cwd"]).name == "csmc"


# --------------------------------------------------------------------------
# _FloatStep and float_closed_loop with a stand-in library
# --------------------------------------------------------------------------
class _Lib:
    """Stand-in for the float export's ctypes library: u = [P_r + (bias, 0, 0), gains[0]] (float32), mem += 1,
    init mem = x[:n]."""

    def __init__(self, bias, rc_step=0, rc_init=0):
        self.bias, self.rc_step, self.rc_init, self.seen = bias, rc_step, rc_init, []

        def step(x, rP, rpsi, mem_in, gains, u, mem, sig, dh, work):
            self.seen.append(tuple(a.dtype for a in (x, rP, rpsi, mem_in, gains, u, mem, sig, dh)))
            assert u.size == 4 and sig.size == 4 and dh.size == 7 and mem.size == mem_in.size
            u[:] = np.concatenate([rP[:3], [gains[0]]])
            u[0] += np.float32(self.bias)
            mem[:] = mem_in + 1
            return self.rc_step

        def init(x, mem, work):
            mem[:] = x[:mem.size]
            self.mem0 = mem.copy()
            return self.rc_init
        self.csmc_step_eval_full, self.csmc_init_eval = step, init


def test_float_step_converts_and_reports_errors():
    lib = _Lib(0.25)
    fs = eq._FloatStep(lib, "csmc", 3)
    import ctypes
    st, it = lib.csmc_step_eval_full.argtypes, lib.csmc_init_eval.argtypes
    assert len(st) == 10 and len(it) == 3 and st[9] is ctypes.c_void_p and it[2] is ctypes.c_void_p
    for t in st[:9] + it[:2]:  # float32, C-contiguous arrays (ctypes checks each argument against this)
        assert t._dtype_ == np.float32 and t._flags_ == np.ctypeslib.ndpointer(flags="C_CONTIGUOUS")._flags_
    assert len(fs.work) == 1 << 16 and fs.mem.dtype == np.float32 and fs.mem.size == 3
    m0 = fs.init(np.arange(12) + 0.5)
    assert m0.dtype == np.float64 and m0.tolist() == [0.5, 1.5, 2.5]
    u, mem = fs(np.zeros(12), np.arange(15.0), np.zeros(3), m0, np.array([7.0, 1.0]))
    assert u.dtype == np.float64 and u.tolist() == [0.25, 1.0, 2.0, 7.0] and mem.tolist() == [1.5, 2.5, 3.5]
    assert set(lib.seen[0]) == {np.dtype(np.float32)}
    with pytest.raises(RuntimeError) as e:
        eq._FloatStep(_Lib(0.0, rc_step=1), "csmc", 3)(*[np.zeros(k) for k in (12, 15, 3, 3, 2)])
    assert str(e.value) == "float step returned an error"
    with pytest.raises(RuntimeError) as e:
        eq._FloatStep(_Lib(0.0, rc_init=-1), "csmc", 3).init(np.zeros(12))
    assert str(e.value) == "float init returned an error"


def _float_stand_ins(bias_double=2.0, init_offset=10.0):
    """The exported Functions as small CasADi Functions: the plant puts the position at u[:3]; the double
    controller commands u[:3] = P_r + (bias_double, 0, 0), u[3] = gains[0]; mem += 1."""
    import casadi as ca

    x, rP, rpsi, mem, g = (ca.SX.sym(n, k) for n, k in (("x", 12), ("ref_P", 15), ("ref_psi", 3), ("mem", 5),
                                                          ("gains", 2)))  # mem and ref_psi of different sizes
    u = ca.vertcat(rP[:3] + ca.DM([bias_double, 0.0, 0.0]), g[0])
    step = ca.Function("csmc_step", [x, rP, rpsi, mem, g], [u, mem + 1, ca.DM.zeros(4), ca.DM.zeros(7)])
    uu, fd, td, h = ca.SX.sym("u", 4), ca.SX.sym("f_d", 3), ca.SX.sym("tau_d", 3), ca.SX.sym("h")
    rk4 = ca.Function("csmc_plant_rk4", [x, uu, fd, td, h], [ca.vertcat(uu[:3] + 0 * (fd + td) * h, x[3:])])
    init = ca.Function("csmc_init", [x], [x[:5] + init_offset])
    return step, rk4, init


@pytest.fixture
def float_rig(monkeypatch):
    """float_closed_loop with stand-ins (CasADi Functions for the double path, a fake ctypes library for the
    float one); P_r is float32-exact.  The double init is x0[:3] + 10, the float library's x0[:3]."""
    rec = SimpleNamespace(build=[], exported=[], times=[], lib=_Lib(2.5), rc=0, stderr="", compiled=[])

    class _Ref:
        def evaluate(self, t):
            rec.times.append(np.asarray(t).copy())
            n = np.size(t)
            P = np.broadcast_to(np.r_[[2.0, -1.5, 0.5], np.full(12, 0.25)].reshape(5, 3), (n, 5, 3)).copy()
            return P, np.broadcast_to(np.array([0.5, 0.0, 0.0]), (n, 3)).copy()

    step, rk4, init = _float_stand_ins()
    f = SimpleNamespace(controller=SimpleNamespace(name="csmc", n_memory=5, gain_vector=lambda g: np.array([0.5, 1.0])),
                        gains="the-gains", init=init, step=step, rk4=rk4)
    rec.f = f

    def export(controller, tmp, gains=None, real="double"):
        rec.exported.append((controller, gains, real))
        (Path(tmp) / cge.export_folder(controller, real)).mkdir()

    def run(cmd, **kw):
        rec.build.append((cmd, kw))
        return SimpleNamespace(returncode=rec.rc, stdout="", stderr=rec.stderr)

    def compile_to_library(fn, cc):  # no library: the plant runs on the VM (its ctypes path is tested elsewhere)
        rec.compiled.append((fn.name(), cc))
        return fn, None

    monkeypatch.setattr(jit, "find_compiler", lambda: "/opt/cc")
    monkeypatch.setattr(jit, "compile_to_library", compile_to_library)
    monkeypatch.setattr(cgc, "exported_functions", lambda c, g: rec.f if (c, g) == ("csmc", "default") else None)
    monkeypatch.setattr(cge, "export", export)
    monkeypatch.setattr(scenario, "load_scenario",
                        lambda name: SimpleNamespace(reference=_Ref(), x0=np.arange(12.0) * 0.1, name=name))
    monkeypatch.setattr(subprocess, "run", run)
    import ctypes
    monkeypatch.setattr(ctypes, "CDLL", lambda path: rec.lib if path.endswith("/csmc_float/libcsmc_float.so") else None)
    return rec


def test_float_closed_loop_figures(float_rig):
    out = eq.float_closed_loop(0.05)
    n = 50
    assert len(float_rig.times) == 1 and float_rig.times[0].tolist() == [k * H for k in range(n)]
    assert float_rig.compiled == [("csmc_plant_rk4", "/opt/cc")]
    assert len(float_rig.lib.seen) == n  # one float step per sample
    assert float_rig.exported == [("csmc", "default", "float")]
    cmd, kw = float_rig.build[0]
    assert cmd == ["/opt/cc", *common.C_WARN.split(), *common.C_WARN_FLOAT.split(), "-O2", "-fPIC", "-shared",
                   "csmc.c", "-o", "libcsmc_float.so", "-lm"]
    assert Path(kw["cwd"]).name == "csmc_float" and kw["timeout"] == 300
    assert kw["capture_output"] is True and kw["text"] is True
    # double: x error 2 m every step; float: 2.5 m -> RMS 2 and 2.5, difference 0.5 = 25 % of the double error
    assert out["rms_error"] == {"double": 2.0, "float": 2.5} and out["rms_difference"] == 0.5
    assert out["relative_difference"] == 0.25 and out["max_input_difference"] == 0.5
    assert float_rig.lib.mem0.tolist() == np.float32([0.0, 0.1, 0.2, 0.3, 0.4]).tolist()  # the float run: its own init
    assert out["status"] == "fail" and out["tol"] == 0.01
    assert {k: out[k] for k in ("available", "controller", "scenario", "duration", "disturbance")} == {
        "available": True, "controller": "csmc", "scenario": "maneuver", "duration": 0.05, "disturbance": "none"}
    assert out["detail"] == ("0.05 s maneuver, no disturbance: RMS position error double 2 m, float 2.5 m; "
                             "RMS difference 0.5 m = 25 % of the double error (> 1 %)")


def test_float_closed_loop_tolerance_boundary(float_rig, monkeypatch):
    monkeypatch.setattr(eq, "FLOAT_LOOP_TOL", 0.25)  # exactly the relative difference: passes
    out = eq.float_closed_loop(0.01, scenario="hover")
    assert out["status"] == "pass" and out["tol"] == 0.25 and out["detail"].endswith("(<= 25 %)")
    assert out["scenario"] == "hover" and len(float_rig.lib.seen) == 10


def test_float_closed_loop_passes_within_one_percent(float_rig):
    float_rig.lib.bias = 2.0 + 2 ** -7  # 0.39 % of the double error
    out = eq.float_closed_loop(0.01)
    assert out["status"] == "pass" and out["relative_difference"] == 2 ** -8
    assert out["detail"].endswith("RMS difference 0.00781 m = 0.391 % of the double error (<= 1 %)")


def test_float_closed_loop_with_a_double_error_below_one_metre(float_rig):
    step, rk4, init = _float_stand_ins(bias_double=0.5)
    float_rig.f = SimpleNamespace(**{**vars(float_rig.f), "step": step, "rk4": rk4, "init": init})
    float_rig.lib.bias = 0.5 + 2 ** -9  # 0.39 % of the 0.5 m double error
    out = eq.float_closed_loop(0.01)
    assert out["rms_error"]["double"] == 0.5 and out["relative_difference"] == 2 ** -8 and out["status"] == "pass"


@pytest.mark.needs_cc
def test_cplant_calls_the_compiled_function_like_casadi(tmp_path, monkeypatch):
    """The ctypes caller of a compiled Function (the float loop's plant) gives the Function's numbers."""
    import casadi as ca

    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    x, u, a = ca.SX.sym("x", 4), ca.SX.sym("u", 2), ca.SX.sym("a")
    fn = ca.Function("cplant_probe", [x, u, a], [ca.vertcat(x[:2] * u + a, ca.sin(x[2:]) * a)])
    ext, so = jit.compile_to_library(fn, jit.find_compiler())
    assert so is not None and Path(so).exists()
    plant = eq._CPlant(so, fn)
    rng = np.random.default_rng(3)
    for _ in range(3):
        args = [rng.normal(size=4), rng.normal(size=2), rng.normal()]
        out = plant(*args)
        assert out.shape == (4,) and np.allclose(out, np.array(fn(*args)).ravel(), rtol=1e-15, atol=1e-15)
        assert out is not plant(*args)  # a copy: the next call does not change it
    # a call that returns an error code raises
    plant.fn = lambda *a: 1
    with pytest.raises(RuntimeError, match=r"^compiled plant returned an error$"):
        plant(*args)


def test_float_closed_loop_zero_double_error_fails(float_rig, monkeypatch):
    step, rk4, init = _float_stand_ins(bias_double=0.0)  # the double controller tracks exactly
    float_rig.f = SimpleNamespace(**{**vars(float_rig.f), "step": step, "rk4": rk4, "init": init})
    out = eq.float_closed_loop(0.01)
    assert out["rms_error"]["double"] == 0.0 and out["relative_difference"] == float("inf")
    assert out["status"] == "fail"


def test_float_closed_loop_build_failure_and_no_compiler(float_rig, monkeypatch):
    float_rig.rc, float_rig.stderr = 1, "csmc.c:1: warning\ncsmc.c:2: error: implicit double\n"
    assert eq.float_closed_loop(0.01) == {"available": True, "status": "fail",
                                          "detail": "float build failed: csmc.c:2: error: implicit double"}
    float_rig.stderr = ""
    assert eq.float_closed_loop(0.01)["detail"] == "float build failed: (no output)"
    monkeypatch.setattr(jit, "find_compiler", lambda: None)
    assert eq.float_closed_loop(0.01) == {"available": False, "reason": "no C compiler found (cc, gcc, clang or $CC)"}


def test_float_closed_loop_build_timeout_is_a_failure_not_an_exception(float_rig, monkeypatch):
    def slow(cmd, **kw):
        raise subprocess.TimeoutExpired(cmd, kw["timeout"])

    monkeypatch.setattr(subprocess, "run", slow)
    assert eq.float_closed_loop(0.01, timeout=3) == {"available": True, "status": "fail",
                                                     "detail": "float build timed out after 3 s"}


# --------------------------------------------------------------------------
# make mcu: the report's figures, the limits, missing tools
# --------------------------------------------------------------------------
MCU_OUT = """flash (text+data): 17936 bytes (17.5 KiB; target <= 64 KiB), linked with newlib + libm
static RAM (data+bss): 1496 bytes
library object csmc.o alone: flash 9646 bytes, static RAM 0 bytes
largest stack frames (-fstack-usage, bytes):
     432  csmc_gen_f0.constprop
      64  csmc_gen_f1.constprop.isra

stack per call: largest frame 432 bytes, sum of all library frames 572 bytes (target <= 4096; + libm frames; csmc_work_t is the caller's)
step time estimate (csmc_gen_f0, straight line): 2028 instructions, 3819 cycles + 5400 in libm calls (powf x11, sqrtf x4, cosf x3, tanf x1, sinf x3) = 9219 cycles = 54.9 us at 168 MHz (sample time 0.001 s)
"""  # captured from `make mcu` of the csmc float export (arm-none-eabi-gcc), one frame line and a blank added

FIGURES = {"flash_bytes": 17936, "static_ram_bytes": 1496, "library_flash_bytes": 9646, "largest_frame_bytes": 432,
           "frames_sum_bytes": 572, "step_cycles": 9219, "step_us": 54.9, "mhz": 168}


def test_mcu_figures_of_a_captured_report():
    fig = eq._mcu_figures(MCU_OUT)
    assert fig == FIGURES and type(fig["step_cycles"]) is int and type(fig["mhz"]) is int
    assert type(fig["flash_bytes"]) is int and type(fig["step_us"]) is float
    assert eq._mcu_figures("nothing here") == dict.fromkeys(FIGURES)
    assert eq._mcu_figures(MCU_OUT.replace("sum of all", "total of"))["largest_frame_bytes"] is None


@pytest.fixture
def mcu_rig(monkeypatch):
    rec = SimpleNamespace(rc=0, stdout=MCU_OUT, stderr="", runs=[], exported=[], timeout=False,
                          which={"make": "/usr/bin/make", "arm-none-eabi-gcc": "/usr/bin/arm-none-eabi-gcc"})

    def export(controller, tmp, real="double"):
        rec.exported.append((controller, real))
        (Path(tmp) / cge.export_folder(controller, real)).mkdir()

    def run(cmd, **kw):
        rec.runs.append((cmd, kw))
        if rec.timeout:
            raise subprocess.TimeoutExpired(cmd, kw["timeout"])
        return SimpleNamespace(returncode=rec.rc, stdout=rec.stdout, stderr=rec.stderr)

    monkeypatch.setattr(eq.shutil, "which", lambda name: rec.which.get(name))
    monkeypatch.setattr(cge, "export", export)
    monkeypatch.setattr(subprocess, "run", run)
    return rec


def test_mcu_build_passes_and_reports(mcu_rig):
    out = eq.mcu_build()
    assert mcu_rig.exported == [("csmc", "float")]
    cmd, kw = mcu_rig.runs[0]
    assert cmd == ["/usr/bin/make", "-s", "mcu"] and Path(kw["cwd"]).name == "csmc_float" and kw["timeout"] == 300
    assert kw["capture_output"] is True and kw["text"] is True
    assert out == {"available": True, "status": "pass",
                   "detail": "Cortex-M4F: flash 17936 B (limit 65536 B), library stack frames 572 B (limit 4096 B), "
                             "step estimate 9219 cycles = 54.9 us at 168 MHz",
                   "output": [ln for ln in MCU_OUT.splitlines() if ln.strip()],
                   "flash_limit": 65536, "stack_limit": 4096, **FIGURES}
    assert len(out["output"]) == 8


@pytest.mark.parametrize("flash, frames, status", [
    (65536, 4096, "pass"), (65537, 572, "fail"), (17936, 4097, "fail")])
def test_mcu_build_limits(mcu_rig, flash, frames, status):
    mcu_rig.stdout = MCU_OUT.replace("17936 bytes", f"{flash} bytes").replace("572 bytes", f"{frames} bytes")
    assert eq.mcu_build(controller="smc")["status"] == status
    assert mcu_rig.exported == [("smc", "float")]


@pytest.mark.parametrize("drop", ["flash (text+data)", "stack per call"])
def test_mcu_build_without_a_figure_fails(mcu_rig, drop):
    mcu_rig.stdout = "\n".join(ln for ln in MCU_OUT.splitlines() if not ln.startswith(drop))
    assert eq.mcu_build()["status"] == "fail"


def test_mcu_build_failures(mcu_rig):
    mcu_rig.rc, mcu_rig.stdout, mcu_rig.stderr = 2, "", "ld: region FLASH overflowed\n"
    assert eq.mcu_build() == {"available": True, "status": "fail",
                              "detail": "make mcu exited 2: ld: region FLASH overflowed"}
    mcu_rig.stdout = "arm-none-eabi-gcc ... -c csmc.c\nlinking\n"  # make's echo after the error: not the cause
    assert eq.mcu_build()["detail"] == "make mcu exited 2: ld: region FLASH overflowed"
    mcu_rig.stdout, mcu_rig.stderr = "compiling\n", ""
    assert eq.mcu_build()["detail"] == "make mcu exited 2: compiling"
    mcu_rig.stdout = ""
    assert eq.mcu_build()["detail"] == "make mcu exited 2: (no output)"
    mcu_rig.timeout = True
    assert eq.mcu_build(timeout=9) == {"available": True, "status": "fail", "detail": "make mcu timed out after 9 s"}


def test_mcu_build_missing_tools(mcu_rig):
    del mcu_rig.which["arm-none-eabi-gcc"]
    assert eq.mcu_build() == {"available": False, "reason": "arm-none-eabi-gcc not found; get it with: "
                              "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"}
    mcu_rig.which = {"arm-none-eabi-gcc": "/usr/bin/arm-none-eabi-gcc"}
    assert eq.mcu_build()["reason"].startswith("make not found; get it with: apt-get install gcc-arm-none-eabi")
    assert mcu_rig.runs == [] and mcu_rig.exported == []


def test_codegen_export_of_a_single_file_runs_make_in_its_folder(export_rig, monkeypatch):
    def export(n, tmp):
        (Path(tmp) / f"{n}_only").mkdir()
        (Path(tmp) / f"{n}_only" / "Makefile").write_text("check:\n")
        return [Path(tmp) / f"{n}_only" / "Makefile"]
    monkeypatch.setattr(cge, "export", export)
    out = eq.codegen_export(include_mpc=False)
    assert list(out["csmc"]["files"]) == ["Makefile"] and out["csmc"]["c_test"]["status"] == "pass"
    assert Path(export_rig.make.checks[0][1]["cwd"]).name == "csmc_only"
