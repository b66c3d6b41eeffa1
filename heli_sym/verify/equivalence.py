"""Generated C versus the CasADi model: the closed-loop step compiled and the standalone C99 export.

Two checks that heli-sym's generated code computes what its CasADi model does:

* :func:`closed_loop_equivalence` compiles each controller's closed-loop step
  (controller, observers, allocation, RK4 plant, disturbance) with the found
  C compiler and evaluates it beside the CasADi virtual machine at states
  recorded along a run;
* :func:`codegen_export` exports every controller as standalone C99 into a
  scratch folder and runs its C test (``make check``, reference values from
  the CasADi VM);
* :func:`float_closed_loop` flies the maneuver with the single-precision export
  (``codegen --real float``, called through ctypes) against the double plant,
  beside the double controller;
* :func:`mcu_build` runs ``make mcu`` of the float export (Cortex-M4F: flash,
  static RAM, stack frames, step-time estimate) when ``arm-none-eabi-gcc`` is there.

Both return plain dicts (the verification report shows and judges them).
"""

from __future__ import annotations

import json
import hashlib
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from heli_sym.conventions import H

__all__ = ["EQUIV_SAMPLES", "EQUIV_TOL", "NO_COMPILER", "FLOAT_LOOP_TOL", "MCU_CC", "MCU_HINT", "FLASH_LIMIT",
           "STACK_LIMIT", "compiler_missing", "closed_loop_equivalence", "codegen_export", "export_for_check",
           "check_exports", "float_closed_loop",
           "mcu_build"]

#: Code-generation equivalence: sampled loop states per controller and the relative tolerance.
EQUIV_SAMPLES = 200
EQUIV_TOL = 1e-9

#: Float vs double closed loop: largest RMS tracking difference as a share of the double RMS error (issue 18).
FLOAT_LOOP_TOL = 0.01
#: The Cortex-M cross compiler of ``make mcu`` and how to get it.
MCU_CC = "arm-none-eabi-gcc"
MCU_HINT = "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"
#: Cortex-M4F targets of the CSMC build (issue 18): flash (text + data) and the stack frames of one call [bytes].
FLASH_LIMIT = 64 * 1024
STACK_LIMIT = 4096

#: Why the compiled-vs-VM check cannot run without a compiler.
NO_COMPILER = "no C compiler found (cc, gcc, clang or $CC)"


def _bucket(x: float) -> str:
    """Platform-stable rendering of a round-off sized number."""
    if x == 0.0:
        return "0"
    for lim in (1e-15, 1e-14, 1e-13, 1e-12, 1e-11, 1e-10):
        if x <= lim:
            return f"<= {lim:.0e}"
    return f"{x:.2e}"


def compiler_missing() -> str | None:
    """Why :func:`closed_loop_equivalence` cannot run here, or None when a C compiler is found.

    Returns
    -------
    str or None
        :data:`NO_COMPILER` when :func:`heli_sym.jit.find_compiler` finds none.
    """
    from heli_sym.jit import find_compiler

    return NO_COMPILER if find_compiler() is None else None


def closed_loop_equivalence(runs: Mapping[str, Any], seed: int, duration: float,
                            controllers: Sequence[str] | None = None, scenario: str = "maneuver",
                            gains: str = "default", samples: int = EQUIV_SAMPLES,
                            tol: float = EQUIV_TOL) -> dict[str, Any]:
    """Compiled C vs CasADi VM of each controller's closed-loop step, at recorded loop states.

    Parameters
    ----------
    runs : mapping
        ``{controller: SimulationResult or None}``: the completed runs whose recorded states
        (``t``, ``x``, ``memory``) are evaluated; None for a run that did not complete.
    seed : int
        Seed of the disturbance realisation the runs used.
    duration : float
        Length (s) of the runs.
    controllers : sequence of str, optional
        Controllers to check, in this order; default every key of ``runs``.  A controller
        without a completed run is reported as ``warn``.
    scenario : str, default "maneuver"
        Scenario of the runs.
    gains : str, default "default"
        Gain set of the runs.
    samples : int, default :data:`EQUIV_SAMPLES`
        Number of recorded states per controller (evenly spread over the run).
    tol : float, default :data:`EQUIV_TOL`
        Largest accepted relative difference ``|a - b| / (1 + |a|)`` (a NaN never matches a
        number).

    Returns
    -------
    dict
        ``{"available": False, "reason"}`` without a C compiler, else ``{"available": True,
        "samples", "tol", "controllers": {name: {"status", "max_rel_diff", "n_samples",
        "backend", "detail"}}}``; ``backend`` is what the compiled side really ran on
        (:func:`heli_sym.jit.backend_of`) and anything but ``"c"`` fails.
    """
    from heli_sym.jit import backend_of, compile_function, find_compiler
    from heli_sym.control.registry import controller_for
    from heli_sym.params import load_gains
    from heli_sym.sim.disturbance import make_disturbance
    from heli_sym.sim.step import closed_loop_step
    from heli_sym.sim.scenario import load_scenario

    if find_compiler() is None:
        return {"available": False, "reason": NO_COMPILER}
    gs = load_gains(gains)
    sc = load_scenario(scenario).with_duration(duration)
    out: dict[str, Any] = {"available": True, "samples": samples, "tol": tol, "controllers": {}}
    for name in (list(runs) if controllers is None else controllers):
        res = runs.get(name)
        if res is None:
            out["controllers"][name] = {"status": "warn", "detail": "no completed run to sample states from"}
            continue
        ctrl = controller_for(name, gs)
        dist = make_disturbance(sc.disturbance, seed, z_w=gs.helicopter.Z_w)
        step = closed_loop_step(ctrl, sc, dist.terms)
        compiled = compile_function(step)
        idx = np.unique(np.linspace(0, len(res.t) - 1, samples).round().astype(int))
        p_gain, delta = ctrl.gain_vector(gs), dist.delta_vector()
        worst = {"S_next": 0.0, "log": 0.0}
        for i in idx:
            S = np.concatenate([res.x[i], res.memory[i], [float(round(res.t[i] / H))]])
            wind = dist.stage_wind(res.t[i], H)[0]
            a = step(S, p_gain, delta, wind)
            b = compiled(S, p_gain, delta, wind)
            for j, key in enumerate(("S_next", "log")):
                x, y = np.array(a[j]).ravel(), np.array(b[j]).ravel()
                rel = np.abs(x - y) / (1.0 + np.abs(x))
                same_nan = np.isnan(x) & np.isnan(y)
                rel = np.where(same_nan, 0.0, np.where(np.isfinite(rel), rel, np.inf))  # NaN never matches a number
                worst[key] = max(worst[key], float(np.max(rel)))
        err = max(worst.values())
        ran = backend_of(compiled)
        ok = err <= tol and ran == "c"
        detail = (f"compiled C and CasADi VM closed-loop step agree at {idx.size} recorded {scenario} states: "
                  f"max rel. diff {_bucket(err)} {'<=' if err <= tol else '>'} {tol:g}")
        if ran != "c":  # a VM compared with itself proves nothing about the C code
            detail = f"the 'compiled' step is not a loaded C library (backend {ran}): nothing was compared"
        out["controllers"][name] = {
            "status": "pass" if ok else "fail", "max_rel_diff": worst, "n_samples": int(idx.size),
            "backend": ran, "detail": detail}
    return out


def _compiler_version(cc: str | None) -> str:
    if cc is None:
        return ""
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _c_test_cache(key: str) -> Path:
    from heli_sym.jit import cache_dir

    return cache_dir() / "c-tests" / f"{key}.json"


def _cached_c_test(key: str) -> dict[str, Any] | None:
    """The recorded ``make check`` result of an export with exactly these files and this compiler, if any.

    Trusted only with its checksum and the shape of a result (``status`` and ``detail`` strings;
    :func:`heli_sym.disk_cache.read_cached_json`): a damaged record runs the test again.
    """
    from heli_sym.disk_cache import read_cached_json

    return read_cached_json(_c_test_cache(key), "cached C test result",
                            lambda r: isinstance(r, dict) and isinstance(r.get("status"), str)
                            and isinstance(r.get("detail"), str), "a test result", "running the test again")


def _store_c_test(key: str, result: dict[str, Any]) -> None:
    from heli_sym.disk_cache import write_cached

    # the record, then its checksum; a read-only cache only costs the next run a rebuild
    write_cached(_c_test_cache(key), json.dumps(result, sort_keys=True).encode("utf-8"))


def codegen_export(include_mpc: bool = True, timeout: float = 300) -> dict[str, Any]:
    """Export every controller as standalone C99 into a scratch folder; its files, hashes and C test.

    The exported folder carries a C test with reference values from the CasADi VM
    (``make check``); it is built with the found compiler and run.  The scratch
    folder is removed afterwards.  The result of ``make check`` is cached by the
    content hash of the exported files and the compiler (``<cache>/c-tests/``), so
    an unchanged export is not rebuilt.  The two halves are
    :func:`export_for_check` (Python: the files) and :func:`check_exports` (the
    compiler: ``make check``), for a caller that runs the second in the background.

    Parameters
    ----------
    include_mpc : bool, default True
        Whether to export the NMPC controllers too (their generated solver, the default
        condensed RTI step, takes about 20-40 s of compiler CPU; sqpmethod's took 45-65 s).
    timeout : float, default 300
        Seconds one ``make check`` may take.

    Returns
    -------
    dict
        ``{controller: {"files": {name: {"bytes", "sha256"}}, "c_test": {"status", "detail"}}}``;
        ``c_test`` is ``warn`` when make or a C compiler is missing, ``fail`` when the test
        fails or times out.
    """
    with tempfile.TemporaryDirectory(prefix="heli-sym-codegen-") as tmp:
        return check_exports(export_for_check(tmp, include_mpc), timeout)


def export_for_check(folder: str | Path, include_mpc: bool = True) -> dict[str, dict[str, Any]]:
    """Export every controller into ``folder`` (the first half of :func:`codegen_export`).

    Parameters
    ----------
    folder : str or Path
        An existing scratch folder; each export goes into its own sub-folder.
    include_mpc : bool, default True
        As in :func:`codegen_export`.

    Returns
    -------
    dict
        ``{controller: {"files": {name: {"bytes", "sha256"}}, "folder": Path}}``, for
        :func:`check_exports`.
    """
    from heli_sym.codegen.export import MPC_NAMES, controller_names, export

    names = controller_names("all")
    if not include_mpc:
        names = [n for n in names if n not in MPC_NAMES]
    out: dict[str, dict[str, Any]] = {}
    for n in names:
        paths = sorted((Path(p) for p in export(n, folder)), key=str)
        out[n] = {"files": {p.name: {"bytes": p.stat().st_size, "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
                            for p in paths},
                  "folder": paths[0].parent if paths else Path(folder) / n}
    return out


def check_exports(exported: dict[str, dict[str, Any]], timeout: float = 300) -> dict[str, Any]:
    """``make check`` in each folder of :func:`export_for_check` (the second half of :func:`codegen_export`).

    Parameters
    ----------
    exported : dict
        :func:`export_for_check`'s result; its folders must still exist.
    timeout : float, default 300
        Seconds one ``make check`` may take.

    Returns
    -------
    dict
        As :func:`codegen_export`.
    """
    from heli_sym.jit import find_compiler

    make, cc = shutil.which("make"), find_compiler()
    out: dict[str, Any] = {}
    for n, ex in exported.items():
        entry: dict[str, Any] = {"files": ex["files"]}
        key = hashlib.sha256(json.dumps({"files": entry["files"], "cc": cc, "make": make,
                                         "version": _compiler_version(cc)}, sort_keys=True).encode()).hexdigest()
        cached = _cached_c_test(key)
        if make is None or cc is None:
            entry["c_test"] = {"status": "warn", "detail": "not run: needs make and a C compiler"}
        elif cached is not None:
            entry["c_test"] = cached
        else:
            try:
                proc = subprocess.run([make, "-s", "check", f"CC={cc}"], cwd=ex["folder"], capture_output=True,
                                      text=True, timeout=timeout)
                tail = [ln for ln in proc.stdout.strip().splitlines() if ln.strip()][-3:]
                if proc.returncode == 0:
                    entry["c_test"] = {"status": "pass", "detail": "make check: " + " / ".join(tail)}
                else:
                    err = (proc.stderr.strip().splitlines() or tail or ["(no output)"])[-1]
                    entry["c_test"] = {"status": "fail", "detail": f"make check exited {proc.returncode}: {err}"}
                _store_c_test(key, entry["c_test"])
            except subprocess.TimeoutExpired:
                entry["c_test"] = {"status": "fail", "detail": f"make check timed out after {timeout:g} s"}
        out[n] = entry
    return out


# --------------------------------------------------------------------------
# single precision: the float controller in closed loop, the Cortex-M build
# --------------------------------------------------------------------------
class _FloatStep:
    """ctypes caller of the float export's ``<c>_step_eval_full`` and ``<c>_init_eval``."""

    def __init__(self, lib: Any, cn: str, n_memory: int) -> None:
        import ctypes

        self.nm = n_memory
        self.work = ctypes.create_string_buffer(1 << 16)
        f32 = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")
        self.step_fn, self.init_fn = getattr(lib, f"{cn}_step_eval_full"), getattr(lib, f"{cn}_init_eval")
        self.step_fn.argtypes = [f32] * 9 + [ctypes.c_void_p]
        self.init_fn.argtypes = [f32, f32, ctypes.c_void_p]
        self.u, self.sig, self.dh = (np.zeros(n, np.float32) for n in (4, 4, 7))
        self.mem = np.zeros(n_memory, np.float32)

    def init(self, x: np.ndarray) -> np.ndarray:
        mem = np.zeros(self.nm, np.float32)
        if self.init_fn(np.asarray(x, np.float32), mem, self.work) != 0:
            raise RuntimeError("float init returned an error")
        return mem.astype(float)

    def __call__(self, *args: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = [np.ascontiguousarray(v, np.float32) for v in args]
        if self.step_fn(*a, self.u, self.mem, self.sig, self.dh, self.work) != 0:
            raise RuntimeError("float step returned an error")
        return self.u.astype(float), self.mem.astype(float)


class _CPlant:
    """ctypes caller of a compiled CasADi Function of dense vector inputs (the RK4 plant), one output.

    About 20 times cheaper per call than ``casadi.external`` from Python, whose argument
    conversion dominates a call as small as one RK4 step; same library, same arithmetic.
    """

    def __init__(self, so: Path, fn: Any) -> None:
        import ctypes

        lib = ctypes.CDLL(str(so))
        name = fn.name()
        ci = ctypes.c_longlong if lib[f"{name}_casadi_int_size"]() == 8 else ctypes.c_int
        sizes = [ci() for _ in range(4)]
        getattr(lib, f"{name}_work")(*(ctypes.byref(v) for v in sizes))
        n_arg, n_res, n_iw, n_w = (v.value for v in sizes)
        self.ins = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.out = np.zeros(fn.nnz_out(0))
        dp = ctypes.POINTER(ctypes.c_double)
        self.arg = (dp * max(n_arg, fn.n_in()))(*(a.ctypes.data_as(dp) for a in self.ins))
        self.res = (dp * max(n_res, 1))(self.out.ctypes.data_as(dp))
        self.iw, self.w = (ci * max(n_iw, 1))(), (ctypes.c_double * max(n_w, 1))()
        self.fn = getattr(lib, name)
        self.fn.restype = ctypes.c_int
        self._lib = lib

    def __call__(self, *args: Any) -> np.ndarray:
        for buf, a in zip(self.ins, args):
            buf[:] = a
        if self.fn(self.arg, self.res, self.iw, self.w, 0) != 0:
            raise RuntimeError("compiled plant returned an error")
        return self.out.copy()


def _double_loop(f: Any, rk4: Any, x0: np.ndarray, P_r: np.ndarray, psi_r: np.ndarray,
                 gvec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The double controller (CasADi VM) in closed loop with ``rk4``: one ``mapaccum`` call, no Python per step.

    Returns the position errors after each step and the inputs, shapes (n, 3) and (n, 4).
    """
    import casadi as ca

    n = P_r.shape[0]
    x, mem = ca.MX.sym("x", f.step.size1_in(0)), ca.MX.sym("mem", f.step.size1_in(3))
    rP, rpsi, g = (ca.MX.sym(nm, f.step.size1_in(i)) for nm, i in (("rP", 1), ("rpsi", 2), ("g", 4)))
    u, mem_next = f.step(x, rP, rpsi, mem, g)[:2]
    x_next = rk4(x, u, ca.DM.zeros(3), ca.DM.zeros(3), H)
    one = ca.Function("float_ref_step", [x, mem, rP, rpsi, g], [x_next, mem_next, u])
    loop = one.mapaccum("float_ref_loop", n, 2)
    xs, _, us = loop(x0, np.array(f.init(x0)).ravel(), P_r.reshape(n, -1).T, psi_r.T, np.repeat(gvec[:, None], n, 1))
    xs, us = np.array(xs).T, np.array(us).T
    return xs[:, :3] - P_r[:, 0, :], us


def float_closed_loop(duration: float, controller: str = "csmc", scenario: str = "maneuver",
                      gains: str = "default", timeout: float = 300) -> dict[str, Any]:
    """The single-precision controller against the double plant, beside the double controller.

    The float export (``heli-sym codegen --real float``) is built as a shared library with
    ``-std=c99 -Wall -Wextra -Werror -pedantic -Wdouble-promotion -Wfloat-conversion`` and
    called through ctypes (inputs rounded to float32, outputs widened); the double
    controller is the CasADi VM of the same exported Functions.  Both fly the scenario's
    reference from its initial state through the exported double RK4 plant at the sample
    time :data:`~heli_sym.conventions.H`, without disturbance (so the difference is the
    arithmetic alone).

    Parameters
    ----------
    duration : float
        Length of the flight [s].
    controller : str, default "csmc"
        An exported controller (not an NMPC).
    scenario : str, default "maneuver"
        Built-in scenario whose reference and initial state are flown.
    gains : str, default "default"
        Gain set.
    timeout : float, default 300
        Seconds the build may take.

    Returns
    -------
    dict
        ``{"available": False, "reason"}`` without a C compiler, else ``{"available": True,
        "controller", "scenario", "duration", "disturbance": "none", "rms_error": {"double",
        "float"}, "rms_difference", "relative_difference", "max_input_difference", "tol",
        "status", "detail"}`` (RMS of the position error norm, m; ``relative_difference`` =
        ``rms_difference / rms_error.double``; status pass when it is at most :data:`FLOAT_LOOP_TOL`).
    """
    import ctypes

    from heli_sym.codegen import common
    from heli_sym.codegen.controller import c_name, exported_functions
    from heli_sym.codegen.export import export, export_folder
    from heli_sym.jit import compile_to_library, find_compiler
    from heli_sym.sim.scenario import load_scenario

    cc = find_compiler()
    if cc is None:
        return {"available": False, "reason": NO_COMPILER}
    f = exported_functions(controller, gains)
    cn = c_name(f.controller.name)
    sc = load_scenario(scenario)
    n = int(round(duration / H))
    gvec = np.asarray(f.controller.gain_vector(f.gains), float)
    P_r, psi_r = sc.reference.evaluate(np.arange(n) * H)  # the same values as one call per step
    refs = [(P_r[k].ravel(), psi_r[k]) for k in range(n)]
    # the plant compiled once (cached by its hash): it is a third of a step's time on the VM
    rk4, so = compile_to_library(f.rk4, cc)
    plant = _CPlant(so, f.rk4) if so is not None else (lambda *a: np.array(rk4(*a)).ravel())
    zero3 = np.zeros(3)
    with tempfile.TemporaryDirectory(prefix="heli-sym-float-") as tmp:
        export(controller, tmp, gains, real="float")
        folder = Path(tmp) / export_folder(controller, "float")
        try:
            proc = subprocess.run([cc, *common.C_WARN.split(), *common.C_WARN_FLOAT.split(), "-O2", "-fPIC",
                                   "-shared", f"{cn}.c", "-o", f"lib{cn}_float.so", "-lm"], cwd=folder,
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"available": True, "status": "fail", "detail": f"float build timed out after {timeout:g} s"}
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            return {"available": True, "status": "fail", "detail": f"float build failed: {last}"}
        step = _FloatStep(ctypes.CDLL(str(folder / f"lib{cn}_float.so")), cn, f.controller.n_memory)
        errs, inputs = {"double": None}, {"double": None}
        errs["double"], inputs["double"] = _double_loop(f, rk4, np.asarray(sc.x0, float), P_r, psi_r, gvec)
        x = np.asarray(sc.x0, float)
        mem = step.init(x)
        e, us = np.zeros((n, 3)), np.zeros((n, 4))
        for k, (rP, rpsi) in enumerate(refs):
            u, mem = step(x, rP, rpsi, mem, gvec)
            x = plant(x, u, zero3, zero3, H)
            e[k], us[k] = x[:3] - rP[:3], u
        errs["float"], inputs["float"] = e, us
    rms = {w: float(np.sqrt(np.mean(np.sum(e ** 2, axis=1)))) for w, e in errs.items()}
    diff = float(np.sqrt(np.mean(np.sum((errs["float"] - errs["double"]) ** 2, axis=1))))
    rel = diff / rms["double"] if rms["double"] > 0 else float("inf")
    ok = bool(np.isfinite(rel) and rel <= FLOAT_LOOP_TOL)
    return {"available": True, "controller": controller, "scenario": scenario, "duration": float(duration),
            "disturbance": "none", "rms_error": rms, "rms_difference": diff, "relative_difference": rel,
            "max_input_difference": float(np.max(np.abs(inputs["float"] - inputs["double"]))),
            "tol": FLOAT_LOOP_TOL, "status": "pass" if ok else "fail",
            "detail": (f"{duration:g} s {scenario}, no disturbance: RMS position error double {rms['double']:.4g} m, "
                       f"float {rms['float']:.4g} m; RMS difference {diff:.3g} m = {100 * rel:.3g} % of the double "
                       f"error ({'<=' if ok else '>'} {100 * FLOAT_LOOP_TOL:g} %)")}


def _mcu_figures(text: str) -> dict[str, Any]:
    """The numbers of ``make mcu``'s report (None where a line is missing)."""
    import re

    def grab(pat: str, cast: Any = int) -> Any:
        m = re.search(pat, text)
        return None if m is None else (cast(m.group(1)) if m.lastindex == 1 else tuple(cast(g) for g in m.groups()))

    frames = grab(r"largest frame (\d+) bytes, sum of all library frames (\d+)")
    step = grab(r"= (\d+) cycles = ([0-9.]+) us at (\d+) MHz", float)
    return {"flash_bytes": grab(r"flash \(text\+data\): (\d+) bytes"),
            "static_ram_bytes": grab(r"static RAM \(data\+bss\): (\d+) bytes"),
            "library_flash_bytes": grab(r"alone: flash (\d+) bytes"),
            "largest_frame_bytes": frames[0] if frames else None, "frames_sum_bytes": frames[1] if frames else None,
            "step_cycles": int(step[0]) if step else None, "step_us": step[1] if step else None,
            "mhz": int(step[2]) if step else None}


def mcu_build(controller: str = "csmc", timeout: float = 300) -> dict[str, Any]:
    """``make mcu`` of the float export: the Cortex-M4F build's flash, static RAM, stack and step-time estimate.

    Parameters
    ----------
    controller : str, default "csmc"
        An exported controller (not an NMPC).
    timeout : float, default 300
        Seconds the build may take.

    Returns
    -------
    dict
        ``{"available": False, "reason"}`` when ``arm-none-eabi-gcc`` or make is missing (the
        reason says how to get it); else ``{"available": True, "status", "detail", "output"
        (the report's lines), "flash_bytes", "static_ram_bytes", "library_flash_bytes",
        "largest_frame_bytes", "frames_sum_bytes", "step_cycles", "step_us", "mhz",
        "flash_limit", "stack_limit"}``; status pass when flash <= :data:`FLASH_LIMIT` and the sum of
        the library's frames <= :data:`STACK_LIMIT`.
    """
    from heli_sym.codegen.export import export, export_folder

    make = shutil.which("make")
    if shutil.which(MCU_CC) is None or make is None:
        missing = MCU_CC if make is not None else "make"
        return {"available": False, "reason": f"{missing} not found; get it with: {MCU_HINT}"}
    with tempfile.TemporaryDirectory(prefix="heli-sym-mcu-") as tmp:
        export(controller, tmp, real="float")
        try:
            proc = subprocess.run([make, "-s", "mcu"], cwd=Path(tmp) / export_folder(controller, "float"), capture_output=True,
                                  text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"available": True, "status": "fail", "detail": f"make mcu timed out after {timeout:g} s"}
    if proc.returncode != 0:
        # the error is on stderr; stdout's last line only when stderr is empty
        last = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or ["(no output)"])[-1]
        return {"available": True, "status": "fail", "detail": f"make mcu exited {proc.returncode}: {last}"}
    fig = _mcu_figures(proc.stdout)
    ok = (fig["flash_bytes"] is not None and fig["frames_sum_bytes"] is not None
          and fig["flash_bytes"] <= FLASH_LIMIT and fig["frames_sum_bytes"] <= STACK_LIMIT)
    detail = (f"Cortex-M4F: flash {fig['flash_bytes']} B (limit {FLASH_LIMIT} B), library stack frames "
              f"{fig['frames_sum_bytes']} B (limit {STACK_LIMIT} B), step estimate {fig['step_cycles']} cycles = "
              f"{fig['step_us']} us at {fig['mhz']} MHz")
    return {"available": True, "status": "pass" if ok else "fail", "detail": detail,
            "output": [ln for ln in proc.stdout.splitlines() if ln.strip()],
            "flash_limit": FLASH_LIMIT, "stack_limit": STACK_LIMIT, **fig}
