"""The NMPC's compiled solver against the VM: agreement of the solutions and solve time per step."""

from __future__ import annotations

import dataclasses
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from heli_sym import jit
from heli_sym.compiler import compile_timeout, run_compiler
from heli_sym.control.mpc.options import RTI_SOLVERS, MPCOptions
from heli_sym.control.mpc.solver import NMPC, get_nmpc, reference_states
from heli_sym.conventions import H
from heli_sym.model.plant import NU, NX
from heli_sym.params import HelicopterParams, load_gains
from heli_sym.sim.mpc_loop import simulate_mpc
from heli_sym.sim.scenario import load_scenario

__all__ = ['hover_problems', 'codegen_agreement', 'mpc_benchmark', 'rti_solver_comparison', 'compile_cpu_seconds']

def hover_problems(mpc: NMPC, n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` random problems around the hover, as ``(w0, p)`` pairs (cold guess, parameters).

    Parameters
    ----------
    mpc : NMPC
        The solver whose layout the problems follow.
    n : int
        Number of problems.
    seed : int, default 0
        Seed of the random states.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
    """
    rng = np.random.default_rng(seed)
    sc = load_scenario("hover")
    out = []
    for _ in range(n):
        x = np.zeros(NX)
        x[0:3] = rng.uniform(-1.5, 1.5, 3) + [0, 0, -5]
        x[3:6] = rng.uniform(-0.5, 0.5, 3)
        x[6:9] = rng.uniform(-0.1, 0.1, 3)
        x[9:12] = rng.uniform(-0.2, 0.2, 3)
        x_ref = reference_states(sc, mpc.options.dt * np.arange(mpc.N + 1))
        w0 = np.concatenate([np.tile(np.concatenate([x, np.zeros(NU)]), mpc.N), x])
        out.append((w0, mpc.parameters(x, x_ref, np.zeros(6))))
    return out


def codegen_agreement(options: MPCOptions | None = None, params: HelicopterParams | None = None,
                      n: int = 3, seed: int = 0) -> dict[str, Any]:
    """Solve ``n`` problems with the VM and the compiled solver; max |difference| of the solutions.

    Parameters
    ----------
    options : MPCOptions, optional
        The configuration to generate (keep the horizon short: compile time grows with N).
    params : HelicopterParams, optional
        Model parameters.
    n : int, default 3
        Number of random hover problems (cold start, zero multipliers).
    seed : int, default 0
        Seed of the problems.

    Returns
    -------
    dict
        ``{"n", "max_abs_diff", "diffs", "backends"}`` (primal solutions, inf-norm; ``backends``
        says what each side really ran on, :func:`heli_sym.jit.backend_of`).
    """
    o = options or MPCOptions()
    params = params or HelicopterParams()
    vm, cc = NMPC(o, params, "casadi"), NMPC(o, params, "c")
    diffs = []
    for w0, p in hover_problems(vm, n, seed):
        z = np.zeros
        a = vm.call(w0, p, z(vm.nw), z(vm.ng))
        b = cc.call(w0, p, z(cc.nw), z(cc.ng))
        diffs.append(float(np.max(np.abs(a["x"] - b["x"]))))
    return {"n": n, "max_abs_diff": max(diffs), "diffs": diffs,
            "backends": {"vm": jit.backend_of(vm.solver), "compiled": jit.backend_of(cc.solver)}}


def compile_cpu_seconds(fn: Any, compiler: str | None = None) -> dict[str, Any]:
    """CPU time of compiling ``fn``'s generated C with the project flags, in a scratch folder (no cache).

    Parameters
    ----------
    fn : casadi.Function
        The Function to generate and compile.
    compiler : str, optional
        Compiler executable; default :func:`heli_sym.jit.find_compiler`.

    Returns
    -------
    dict
        ``{"cpu_s", "source_bytes", "flags"}``: user + system CPU of the compiler process.

    Raises
    ------
    heli_sym.jit.CompileError
        The compiler failed.
    """
    compiler = compiler or jit.find_compiler()
    src = jit.generate_source(fn)
    with tempfile.TemporaryDirectory(prefix="heli-sym-compile-") as tmp:
        c_file = Path(tmp) / f"{fn.name()}.c"
        c_file.write_text(src)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        # the compiler runs as every build does: bounded in time, its output to files, a progress line if long
        proc = run_compiler([compiler, *jit.CFLAGS, str(c_file), "-o", str(Path(tmp) / "f.so"), "-lm"],
                            f"compiling {fn.name()} ({len(src) / 1e6:.1f} MB of C) to time it",
                            compile_timeout(len(src)), tmp)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise jit.CompileError(f"compiling {fn.name()} failed: {(proc.stderr.strip().splitlines() or [''])[0]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": float(cpu), "source_bytes": len(src.encode()), "flags": " ".join(jit.CFLAGS)}


def rti_solver_comparison(n: int = 50, options: MPCOptions | None = None, params: HelicopterParams | None = None,
                          compile_cpu: bool = False, c_solvers: tuple[str, ...] | None = None) -> dict[str, Any]:
    """The RTI step of every ``rti_solver`` side by side, interleaved on the same warm-started samples.

    The measured states of the first ``n`` samples of the maneuver (paper disturbance,
    :func:`heli_sym.sim.mpc_loop.simulate_mpc` with ``"sqpmethod"`` on the VM) are fed,
    sample by sample, to every solver and backend in turn (hpipm: VM only), each
    warm-started from its own previous solution as in the closed loop; so every solver
    sees the same problems under the same machine load.  The first sample (cold start,
    RTI warm-up) is left out of the times.

    Parameters
    ----------
    n : int, default 50
        MPC samples.
    options : MPCOptions, optional
        Default options when omitted (``rti_solver`` is replaced by each solver in turn).
    params : HelicopterParams, optional
        Plant and model parameters (paper values when omitted).
    compile_cpu : bool, default False
        Also compile each solver's generated C once from scratch and record the compiler's CPU
        seconds (:func:`compile_cpu_seconds`; seconds for qrqp, tens of seconds for sqpmethod at N = 30).
    c_solvers : tuple of str, optional
        The solvers also measured in compiled C (default: every one but hpipm, which has no C
        code).  The others run on the VM only, so compiling their solvers is not paid: the
        sqpmethod step alone is 2.4 MB of C, 38 s of compiler at N = 30.  A C step is compared
        with the sqpmethod step of the same backend when that runs, else with its VM step.

    Returns
    -------
    dict
        ``{solver: {"vm": {"median_ms", "p95_ms", "failures", "ran"}, "c": {...} or None, "c_over_vm",
        "max_abs_du_vs_sqpmethod": {"vm", "c"}, "compile": {...} (with ``compile_cpu``)}}``.

    Raises
    ------
    ValueError
        ``c_solvers`` names a solver not in :data:`~heli_sym.control.mpc.options.RTI_SOLVERS`.
    """
    if isinstance(c_solvers, str):  # one name, not its letters
        c_solvers = (c_solvers,)
    in_c = tuple(k for k in RTI_SOLVERS if k != "hpipm") if c_solvers is None else tuple(c_solvers)
    unknown = [k for k in in_c if k not in RTI_SOLVERS]
    if unknown:
        raise ValueError(f"unknown RTI solver {unknown[0]!r}; choose from {', '.join(RTI_SOLVERS)}")
    o = options or MPCOptions()
    params = params or HelicopterParams()
    gains = dataclasses.replace(load_gains("default"), helicopter=params)
    backends = ["casadi"] + (["c"] if jit.find_compiler() is not None else [])
    sc = load_scenario("maneuver")
    ref = simulate_mpc(sc, gains=gains, duration=n * o.dt, options=dataclasses.replace(o, rti_solver="sqpmethod"))
    m = o.steps_per_sample
    node_dt = o.dt * np.arange(o.n_intervals + 1)
    solvers = {(kind, be): get_nmpc(dataclasses.replace(o, rti_solver=kind), params, be)
               for kind in RTI_SOLVERS for be in backends if be == "casadi" or (kind in in_c and kind != "hpipm")}
    times: dict[tuple[str, str], list[float]] = {key: [] for key in solvers}
    inputs: dict[tuple[str, str], list[np.ndarray]] = {key: [] for key in solvers}
    fails = dict.fromkeys(solvers, 0)
    for k in range(n):
        x_meas = ref.x[k * m]
        x_ref = reference_states(sc, k * m * H + node_dt, params.g)
        for key, s in solvers.items():
            u, info = s.step(x_meas, x_ref, np.zeros(6))
            fails[key] += int(u is None)
            inputs[key].append(np.full(NU, np.nan) if u is None else u)
            if k:
                times[key].append(info["time_s"] * 1e3)
    out: dict[str, Any] = {}
    for kind in RTI_SOLVERS:
        entry: dict[str, Any] = {"vm": None, "c": None}
        for be in backends:
            key, name = (kind, be), ("vm" if be == "casadi" else "c")
            if key in solvers:
                st = np.asarray(times[key])
                entry[name] = {"median_ms": float(np.median(st)), "p95_ms": float(np.percentile(st, 95)),
                               "failures": fails[key], "ran": jit.backend_of(solvers[key].solver)}
        entry["c_over_vm"] = (entry["c"]["median_ms"] / entry["vm"]["median_ms"]) if entry["c"] else None
        entry["max_abs_du_vs_sqpmethod"] = {
            ("vm" if be == "casadi" else "c"): (float(np.max(np.abs(np.array(inputs[kind, be]) - np.array(
                inputs["sqpmethod", be] if ("sqpmethod", be) in inputs else inputs["sqpmethod", "casadi"]))))
                                                if (kind, be) in solvers else None) for be in ("casadi", "c")}
        if compile_cpu and (kind, "c") in solvers:
            entry["compile"] = compile_cpu_seconds(solvers[kind, "casadi"].solver_vm)
        out[kind] = entry
    return out


def mpc_benchmark(n: int = 50, options: MPCOptions | None = None, params: HelicopterParams | None = None,
                  seed: int = 0, compile_cpu: bool = False, c_solvers: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Solve time per MPC step, compiled C vs CasADi VM.

    Two measurements per backend:

    * ``closed_loop``: the first ``n`` samples of the maneuver scenario (paper
      disturbance), warm-started as in :func:`simulate_mpc`; the first sample
      (cold start, RTI warm-up) is left out;
    * ``cold_start``: ``n`` random problems around the hover, each from the same
      cold guess (state held, u = 0), with zero multipliers.

    Parameters
    ----------
    n : int, default 50
        Samples / problems per measurement.
    options : MPCOptions, optional
        Default options when omitted.
    params : HelicopterParams, optional
        Plant and model parameters (paper values when omitted).
    seed : int, default 0
        Seed of the random cold-start problems.
    compile_cpu : bool, default False
        Passed to :func:`rti_solver_comparison` (compiler CPU seconds of each solver).
    c_solvers : tuple of str, optional
        Passed to :func:`rti_solver_comparison` (the solvers also measured in C; default all).

    Returns
    -------
    dict
        ``{"mode", "N", "n", "rti_solver", "vm": {...}, "c": {...} or None, "speedup_median",
        "max_abs_diff", "rti_solvers"}`` (``rti_solvers``: :func:`rti_solver_comparison`, in ``"rti"`` mode); each backend entry holds ``closed_loop`` and
        ``cold_start`` with ``median_ms`` and ``p95_ms``.  ``max_abs_diff`` is the
        largest difference of the cold-start solutions of the two backends.
    """
    o = options or MPCOptions()
    params = params or HelicopterParams()
    gains = dataclasses.replace(load_gains("default"), helicopter=params)
    out: dict[str, Any] = {"mode": o.mode, "N": o.n_intervals, "n": int(n), "rti_solver": o.rti_solver}
    backends = ["casadi"] + (["c"] if jit.find_compiler() is not None else [])
    sols: dict[str, list[np.ndarray]] = {}
    for be in backends:
        name = "vm" if be == "casadi" else "c"
        res = simulate_mpc("maneuver", gains=gains, duration=(n + 1) * o.dt, options=o, backend=be)
        st = np.asarray(res.solve_times_ms)[1:]
        s = get_nmpc(o, params, be)
        times, xs = [], []
        for i, (w0, p) in enumerate(hover_problems(s, n + 1, seed)):
            t0 = time.perf_counter()
            sol = s.call(w0, p, np.zeros(s.nw), np.zeros(s.ng))
            if i:
                times.append((time.perf_counter() - t0) * 1e3)
                xs.append(sol["x"])
        sols[name] = xs
        out[name] = {"closed_loop": {"median_ms": float(np.median(st)), "p95_ms": float(np.percentile(st, 95))},
                     "cold_start": {"median_ms": float(np.median(times)), "p95_ms": float(np.percentile(times, 95))}}
    if "c" in sols:
        out["speedup_median"] = {k: out["vm"][k]["median_ms"] / out["c"][k]["median_ms"]
                                 for k in ("closed_loop", "cold_start")}
        out["max_abs_diff"] = float(max(np.max(np.abs(a - b)) for a, b in zip(sols["vm"], sols["c"])))
    else:
        out["c"] = None
    if o.mode == "rti":
        out["rti_solvers"] = rti_solver_comparison(n, o, params, compile_cpu, c_solvers)
    return out
