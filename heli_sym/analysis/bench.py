"""Measured speed of the generated C against CasADi's VM and a numpy loop (``heli-sym bench``).

:func:`run_benchmarks` measures, side by side in one run:

* **closed loop**: the 60 s maneuver with CSMC + FTDO and the paper
  disturbance, through :func:`heli_sym.sim.loop.simulate` with
  ``backend="c"`` and ``backend="casadi"`` (after a warm-up, so neither
  includes compiling or building), and the plain numpy for-loop of
  ``heli_sym.analysis.numpy_loop`` (the best of as many short runs as the C backend's, scaled to 60 s,
  after checking that it agrees with the CasADi simulation); also the
  compiled chunk alone ("C kernel": no per-chunk Python work);
* **one controller step**: the compiled ``csmc_step`` against the VM, as a
  mapped call over many inputs divided by their number, and as one call
  from Python;
* **loading**: cold compile + load of the closed-loop chunk and of the step
  (empty temporary ``HELI_SYM_CACHE``) and warm load (cached library, in a
  fresh process);
* **NMPC solve per step**: the baseline's solver (the one-QP RTI step with ``qrqp``,
  default :class:`heli_sym.control.mpc.options.MPCOptions`) compiled to C against the
  CasADi VM, median and p95 per MPC step, through
  :func:`heli_sym.analysis.mpc_bench.mpc_benchmark` (warm-started RTI steps of the
  maneuver, and cold starts from random hover states), and every ``rti_solver``
  (qrqp, hpipm, sqpmethod) side by side on the same samples with its compiler CPU
  (full run); the first run on a machine compiles the solvers (about 5 s for the
  qrqp step, 40 s for sqpmethod at N = 30, then cached).

:func:`heli_sym.analysis.bench_text.format_report` prints the numbers, the ratios and
where each stands against its target (PASS/MISS).  Timings are measurements, never
asserted by the test suite.  ``only`` (``heli-sym bench --only``) runs some of the
stages (:data:`STAGE_NAMES`); the others are reported as not measured.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable

import casadi as ca
import numpy as np

from heli_sym import jit
from heli_sym.progress import note

__all__ = ["TARGETS", "MPC_TARGETS", "MPC_SAMPLES", "run_benchmarks", "CAMPAIGN_TARGETS", "STAGES", "STAGE_NAMES",
           "stage_names", "wind_table_figures", "ratio"]

#: (key, description, comparison, target)
TARGETS = (
    ("loop_vs_numpy", "C closed loop vs numpy loop (speed-up)", ">=", 400.0),
    ("loop_vs_vm", "C closed loop vs CasADi VM (speed-up)", ">=", 3.0),
    ("warm_load_s", "warm (cached) load [s]", "<", 0.5),
    ("cold_load_s", "cold compile + load [s]", "<", 15.0),
    ("step_us", "controller step, C [us]", "<", 2.0),
    ("run_overhead_ms", "checks + metrics per 60 s run, CPU [ms]", "<=", 5.0),
)
#: Target of the NMPC baseline (same form; :func:`run_benchmarks` reports
#: ``TARGETS + MPC_TARGETS``): the C solver's median time per warm-started
#: RTI step of the maneuver.
MPC_TARGETS = (
    ("mpc_step_ms", "NMPC solve per step, C, median [ms]", "<=", 1.0),
    ("mpc_c_vs_vm", "NMPC RTI step, C / CasADi VM (median)", "<=", 0.45),
)
#: MPC steps measured by :func:`_mpc` (quick, full).
MPC_SAMPLES = (10, 50)

_WARM_SCRIPT = r"""
import sys, time
from heli_sym import jit
from heli_sym.analysis.bench import _loop_chunk_source
name, src = _loop_chunk_source()
hit = jit.entry_state(jit.source_library_path(name, src)) == "ok"
t = time.perf_counter()
jit.compile_source(name, src)
print(hit, time.perf_counter() - t)
"""


def _best(fn: Callable[[], Any], repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls of ``fn`` (after one warm-up call)."""
    fn()
    best = float("inf")
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _loop_setup() -> tuple[Any, Any, Any, Any]:
    """Default gains, CSMC, the maneuver and its paper disturbance (seed 0)."""
    from heli_sym.control.registry import get_controller
    from heli_sym.sim.disturbance import make_disturbance
    from heli_sym.params import load_gains
    from heli_sym.sim.scenario import load_scenario

    gs = load_gains("default")
    ctrl = get_controller("csmc", gs.helicopter)
    sc = load_scenario("maneuver")
    dist = make_disturbance(sc.disturbance, 0, z_w=gs.helicopter.Z_w)
    return gs, ctrl, sc, dist


def _loop_step() -> ca.Function:
    """The closed-loop step ``simulate`` flies for the maneuver."""
    from heli_sym.sim.step import closed_loop_step

    _, ctrl, sc, dist = _loop_setup()
    return closed_loop_step(ctrl, sc, dist.terms)


def _loop_chunk_source(chunk: int = 1000) -> tuple[str, str]:
    """Name and C source of the closed-loop chunk ``simulate`` compiles for the maneuver."""
    from heli_sym.sim.step import chunk_source

    return chunk_source(_loop_step(), chunk)


def _metrics_cpu_ms(res: Any, repeat: int) -> float:
    """Smallest CPU milliseconds of computing a run's metrics again from its arrays (part of simulate())."""
    from heli_sym.control.registry import controller_for
    from heli_sym.conventions import H
    from heli_sym.params import load_gains
    from heli_sym.sim.metrics import compute_metrics

    gs = load_gains("default")
    floor = controller_for(res.controller, gs).estimate_floor(gs, H)
    best = float("inf")
    for _ in range(max(1, repeat)):
        c0 = time.process_time()
        compute_metrics(res.t, res.x, res.u, res.P_r, res.psi_r, H, res.d_true, res.d_hat, floor)
        best = min(best, time.process_time() - c0)
    return best * 1e3


def _closed_loop(quick: bool, have_cc: bool) -> dict[str, Any]:
    from heli_sym.conventions import H
    from heli_sym.sim.loop import simulate

    duration = 60.0
    out: dict[str, Any] = {"scenario": "maneuver", "controller": "csmc", "disturbance": "paper",
                           "duration_s": duration}
    backends = ["casadi"] + (["c"] if have_cc else [])
    repeats = 2 if quick else 3
    for b in backends:
        simulate("maneuver", "csmc", backend=b, duration=1.0, progress=False)  # warm-up: build / compile / load
        # best of a few full runs: the first full-length run also pays first-touch page faults of its
        # ~40 MB of result arrays, which is the allocator, not the closed loop
        runs, cpu, wall = [], [], []
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            runs.append(simulate("maneuver", "csmc", backend=b, progress=False))
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        # wall and CPU seconds of the whole simulate() call, timed around it (loading, set-up, checks, the
        # result and its metrics included): on a machine shared with other jobs the wall time measures the
        # scheduler, the CPU time the closed loop
        out[f"{b}_s"] = min(wall)
        out[f"{b}_cpu_s"] = min(cpu)
        out[f"{b}_runs_s"] = wall
        out[f"{b}_x_final"] = runs[-1].x_final
        if b == "c":
            out["c_metrics_cpu_ms"] = _metrics_cpu_ms(runs[-1], 3 if quick else 10)
    if have_cc:
        out["c_vs_casadi_max_abs"] = float(np.max(np.abs(out["c_x_final"] - out["casadi_x_final"])))
        # the compiled chunk alone, inputs pre-tiled (what simulate() could reach)
        gs, ctrl, sc, dist = _loop_setup()
        fn, _ = jit.compile_source(*_loop_chunk_source())
        n = fn.size2_in(3)
        S = ca.DM(np.concatenate([np.asarray(sc.x0), ctrl.memory0(np.asarray(sc.x0)), [0.0]]))
        G = ca.DM(ctrl.gain_vector(gs))
        P = ca.DM(dist.delta_vector())
        W = ca.DM(dist.wind_table(n, H).T)
        per_chunk = _best(lambda: fn(S, G, P, W), 3 if quick else 10)
        out["c_kernel_s"] = per_chunk * duration / (n * H)
        out["c_kernel_step_us"] = per_chunk / n * 1e6
    for key in ("c_x_final", "casadi_x_final"):
        out.pop(key, None)
    from heli_sym.analysis import numpy_loop as nl

    agree_T = 0.2 if quick else 0.5
    out["numpy_agreement"] = {"duration_s": agree_T, **nl.agreement(duration=agree_T)}
    T = 1.0 if quick else 2.0
    walls, cpus = [], []
    for _ in range(repeats):  # best of as many runs as the C backend had: a noisy machine favours neither side
        c0 = time.process_time()
        walls.append(nl.closed_loop("maneuver", duration=T)["wall_s"])
        cpus.append(time.process_time() - c0)
    out["numpy_measured_duration_s"] = T
    out["numpy_measured_s"] = min(walls)
    out["numpy_runs_s"] = walls
    out["numpy_s"] = min(walls) * duration / T
    out["numpy_cpu_s"] = min(cpus) * duration / T
    return out


def _step(quick: bool, have_cc: bool) -> dict[str, Any]:
    from heli_sym.control.registry import get_controller
    from heli_sym.model.plant import NX
    from heli_sym.params import load_gains
    from heli_sym.conventions import H

    gs = load_gains("default")
    ctrl = get_controller("csmc", gs.helicopter)
    f = ctrl.step_function(H)
    n = 20_000 if quick else 100_000
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (NX, n)) * np.array([5, 5, 5, 2, 2, 2, 0.3, 0.3, 3, 1, 1, 1])[:, None]
    mem = np.tile(ctrl.memory0(np.zeros(NX))[:, None], (1, n)) * (1 + 0.01 * rng.uniform(-1, 1, (ctrl.n_memory, n)))
    args = [ca.DM(x), ca.DM(rng.uniform(-1, 1, (15, n))), ca.DM(rng.uniform(-1, 1, (3, n))), ca.DM(mem),
            ca.DM(np.tile(ctrl.gain_vector(gs)[:, None], (1, n)))]
    one = [np.array(a[:, 0]).ravel() for a in args]
    repeat = 2 if quick else 5
    out: dict[str, Any] = {"function": f.name(), "n_mapped": n}
    fns = {"casadi": (f.map(n), f)}
    if have_cc:
        fns["c"] = (jit.compile_function(f.map(n)), jit.compile_function(f))
    for b, (fm, f1) in fns.items():
        out[f"{b}_mapped_us"] = _best(lambda: fm(*args), repeat) / n * 1e6
        reps = 2000 if quick else 10000
        t_single = _best(lambda: [f1(*one) for _ in range(reps)], 1) / reps
        out[f"{b}_single_call_us"] = t_single * 1e6
    return out


def _loading(have_cc: bool) -> dict[str, Any]:
    if not have_cc:
        return {"note": "no C compiler"}
    from heli_sym.conventions import H

    out: dict[str, Any] = {}
    old = os.environ.get("HELI_SYM_CACHE")
    with tempfile.TemporaryDirectory(prefix="heli-sym-bench-") as tmp:
        os.environ["HELI_SYM_CACHE"] = tmp
        try:
            from heli_sym.sim.step import chunk_source

            loop_step = _loop_step()
            t = time.perf_counter()  # C generation included, as it was when the chunk went through compile_function
            loop_src = chunk_source(loop_step, 1000)
            jit.compile_source(*loop_src)
            out["cold_loop_s"] = time.perf_counter() - t
            _, ctrl, _, _ = _loop_setup()
            step = ctrl.step_function(H)
            t = time.perf_counter()
            jit.compile_function(step)
            out["cold_step_s"] = time.perf_counter() - t
            t = time.perf_counter()
            jit.compile_source(*loop_src)
            out["warm_loop_in_process_s"] = time.perf_counter() - t
            env = dict(os.environ, HELI_SYM_CACHE=tmp)
            proc = subprocess.run([sys.executable, "-c", _WARM_SCRIPT], capture_output=True, text=True, env=env)
            if proc.returncode == 0 and proc.stdout.split():
                hit, secs = proc.stdout.split()[-2:]
                out["warm_loop_s"] = float(secs)
                out["warm_cache_hit"] = hit == "True"
            else:
                out["warm_loop_error"] = (proc.stderr.strip().splitlines() or ["?"])[-1]
        finally:
            if old is None:
                os.environ.pop("HELI_SYM_CACHE", None)
            else:
                os.environ["HELI_SYM_CACHE"] = old
    return out


def _mpc(quick: bool, have_cc: bool) -> dict[str, Any]:
    """NMPC solve time per step, compiled C vs CasADi VM (:func:`heli_sym.analysis.mpc_bench.mpc_benchmark`).

    Parameters
    ----------
    quick : bool
        Measure ``MPC_SAMPLES[0]`` steps instead of ``MPC_SAMPLES[1]``, and only the configured
        RTI solver in C (the other solvers on the VM: none of them is compiled).
    have_cc : bool
        Whether a C compiler was found (without one only the VM is measured).

    Returns
    -------
    dict
        ``mpc_benchmark``'s result (``mode``, ``N``, ``n``, ``vm``, ``c``,
        ``speedup_median``, ``max_abs_diff``).
    """
    from heli_sym.analysis.mpc_bench import mpc_benchmark
    from heli_sym.control.mpc.options import MPCOptions

    # quick: only the configured solver in C (the others on the VM), so no other solver is compiled
    out = mpc_benchmark(n=MPC_SAMPLES[0] if quick else MPC_SAMPLES[1], compile_cpu=not quick and have_cc,
                        c_solvers=(MPCOptions().rti_solver,) if quick else None)
    if not have_cc:
        out["note"] = "no C compiler: VM only"
    return out


def ratio(a: Any, b: Any) -> float | None:
    """``a / b`` when both are positive numbers, else None."""
    ok = all(isinstance(v, (int, float)) and np.isfinite(v) and v > 0 for v in (a, b))
    return float(a) / float(b) if ok else None


def wind_table_figures(quick: bool = False) -> dict[str, Any]:
    """Cost of the gust of a 60 s run before the loop: the per-step table against direct sines.

    The closed loop takes the wind at the RK4 stage times as a per-step input
    (:meth:`heli_sym.sim.disturbance.Disturbance.wind_table`, angle addition on the
    half-step grid); ``direct_ms`` is the same table from ``numpy.sin`` of every
    component at every stage time (what the numpy baseline does).

    Parameters
    ----------
    quick : bool, default False
        Fewer repetitions.

    Returns
    -------
    dict
        ``steps``, ``table_ms``, ``direct_ms``, ``max_abs_diff`` (table against direct).
    """
    from heli_sym.conventions import H

    _, _, _, dist = _loop_setup()
    n = int(round(60.0 / H))
    t = np.arange(n) * H
    repeat = 2 if quick else 5
    table = dist.wind_table(n, H)
    direct = dist.stage_wind(t, H)
    return {"steps": n, "table_ms": _best(lambda: dist.wind_table(n, H), repeat) * 1e3,
            "direct_ms": _best(lambda: dist.stage_wind(t, H), repeat) * 1e3,
            "max_abs_diff": float(np.max(np.abs(table - direct)))}


def _verdict(value: Any, op: str, target: float) -> str:
    if not isinstance(value, (int, float)) or not np.isfinite(value):
        return "n/a"
    ok = {">=": value >= target, "<=": value <= target, "<": value < target}[op]
    return "PASS" if ok else "MISS"


#: The measurement stages of :func:`run_benchmarks`, in order (the progress callback gets these).
STAGES = ("loading", "closed loop", "controller step", "NMPC", "campaign")
#: Their names for ``only`` (``heli-sym bench --only``), in the same order.
STAGE_NAMES = ("loading", "closed-loop", "step", "nmpc", "campaign")


def stage_names(text: str) -> tuple[str, ...]:
    """The stages a comma-separated list names, in :data:`STAGE_NAMES` order (``bench --only``).

    Parameters
    ----------
    text : str
        For example ``"closed-loop,nmpc"``.

    Returns
    -------
    tuple of str

    Raises
    ------
    ValueError
        An empty list or a name not in :data:`STAGE_NAMES`.
    """
    asked = [part.strip() for part in str(text).split(",")]
    unknown = [a for a in asked if a and a not in STAGE_NAMES]
    if unknown or "" in asked:  # an empty item too ('nmpc,,step'), as --values refuses '5,,10'
        what = ", ".join(map(repr, unknown)) if unknown else f"an empty stage name in {text!r}"
        raise ValueError(f"{what}: expected a comma-separated list of {', '.join(STAGE_NAMES)}")
    return tuple(n for n in STAGE_NAMES if n in asked)


def run_benchmarks(quick: bool = False, progress: Callable[[str], None] | None = None,
                   only: str | tuple[str, ...] | None = None) -> dict[str, Any]:
    """Run every measurement (see module docstring); nothing is asserted.

    Parameters
    ----------
    quick : bool, default False
        Fewer repetitions and shorter numpy runs (for a first look and tests).
    progress : callable, optional
        Called with the name of each stage (``STAGES``) as it starts.
    only : str or tuple of str, optional
        The stages to run (names of :data:`STAGE_NAMES`, or one comma-separated string; default all). A stage not run
        has an empty result and its targets the verdict ``n/a``.

    Returns
    -------
    dict
        ``environment``, ``closed_loop``, ``step``, ``loading`` (seconds or
        microseconds as named), ``mpc`` (milliseconds per MPC step, see
        :func:`_mpc`), ``campaign``, ``disturbance`` (the wind table's cost, with the
        closed loop), ``targets`` (value, target, PASS/MISS) and ``stages`` (those run).

    Raises
    ------
    ValueError
        A stage name not in :data:`STAGE_NAMES`.
    """
    run = STAGE_NAMES if only is None else stage_names(only if isinstance(only, str) else ",".join(only))
    compiler = jit.find_compiler()
    have_cc = compiler is not None
    if not have_cc:
        note("no C compiler found (cc/gcc/clang or $CC): the C rows of the benchmark are n/a")
    res: dict[str, Any] = {
        "quick": bool(quick),
        "environment": {"python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
                        "machine": platform.machine(), "compiler": compiler or "none",
                        "cflags": " ".join(jit.CFLAGS)},
        "stages": list(run),
    }
    say = progress or (lambda stage: None)
    measures = (("loading", lambda: _loading(have_cc)),  # first: compiles into a temporary cache (STAGE_NAMES order)
                ("closed_loop", lambda: _closed_loop(quick, have_cc)), ("step", lambda: _step(quick, have_cc)),
                ("mpc", lambda: _mpc(quick, have_cc)), ("campaign", lambda: _campaign(quick, have_cc)))
    for name, label, (key, measure) in zip(STAGE_NAMES, STAGES, measures, strict=True):
        res[key] = {}
        if name in run:
            say(label)
            res[key] = measure()
    res["disturbance"] = wind_table_figures(quick) if "closed-loop" in run else {}
    cl, st, ld, mp = res["closed_loop"], res["step"], res["loading"], res["mpc"]
    side = (mp.get("rti_solvers") or {}).get(mp.get("rti_solver")) or {}
    values = {
        "loop_vs_numpy": cl["numpy_s"] / cl["c_s"] if "numpy_s" in cl and "c_s" in cl else None,
        "loop_vs_vm": cl["casadi_s"] / cl["c_s"] if "c_s" in cl else None,
        "warm_load_s": ld.get("warm_loop_s"),
        "cold_load_s": ld.get("cold_loop_s"),
        "step_us": st.get("c_mapped_us"),
        # the checks are in the compiled step (its "ok", one number per chunk): what is left outside is the metrics
        "run_overhead_ms": cl.get("c_metrics_cpu_ms"),
        # the configured RTI solver's interleaved C and VM steps (same samples, same load) when measured
        "mpc_step_ms": (side.get("c") or {}).get("median_ms") if side.get("c") else
        (mp.get("c") or {}).get("closed_loop", {}).get("median_ms"),
        "mpc_c_vs_vm": side.get("c_over_vm") if side.get("c") else
        ratio((mp.get("c") or {}).get("closed_loop", {}).get("median_ms"),
              (mp.get("vm") or {}).get("closed_loop", {}).get("median_ms")),
        "campaign_speedup": res["campaign"].get("speedup"),
    }
    res["targets"] = [{"key": k, "what": what, "op": op, "target": tgt, "value": values[k],
                       "verdict": _verdict(values[k], op, tgt)}
                      for k, what, op, tgt in TARGETS + MPC_TARGETS + CAMPAIGN_TARGETS]
    return res


CAMPAIGN_TARGETS = (("campaign_speedup", "Monte-Carlo runs/s, 2 workers vs 1 (speed-up)", ">=", 1.8),)


def _campaign(quick: bool, have_cc: bool) -> dict[str, Any]:
    """Campaign throughput with 1 and 2 dask workers (:mod:`heli_sym.analysis.bench_campaign`).

    The paper's 60 s maneuver in both modes: a run is then about 65 ms of compiled loop, so
    the per-task cost of Dask is a small part of it (10 s runs were overhead-bound).  The
    full benchmark flies 32 runs per campaign, three pairs: the timed window is then a
    second or two, not the 0.3 s of 8 runs (8-run measurements minutes apart on this
    2-core machine read 1.3 and 2.0).
    """
    from heli_sym.analysis.bench_campaign import campaign_throughput, format_throughput

    res = campaign_throughput(runs=8 if quick else 32, duration=60.0, serial=not quick, repeats=2 if quick else 3,
                              backend="c" if have_cc else "casadi", verbose=False)
    return {**res, "formatted": format_throughput(res)}
