"""The NMPC baselines in closed loop (:func:`simulate_mpc`): solve each MPC sample, hold u over the plant's 1 ms steps."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import casadi as ca
import numpy as np

from heli_sym import jit
from heli_sym.control.base import N_DHAT
from heli_sym.control.mpc.checks import require_checks
from heli_sym.control.mpc.observer import PredictionErrorObserver
from heli_sym.control.mpc.options import MPCOptions
from heli_sym.control.mpc.solver import get_nmpc, reference_states
from heli_sym.conventions import H
from heli_sym.errors import ConfigError, SimulationError
from heli_sym.model.derivation import derive_terms
from heli_sym.model.plant import NU, NX, thrust
from heli_sym.params import GainSet, HelicopterParams, load_gains
from heli_sym.progress import count_bar
from heli_sym.sim.disturbance import resolve_disturbance
from heli_sym.sim.disturbance_inputs import N_DELTA, N_WIND, TERMS
from heli_sym.sim.metrics import compute_metrics
from heli_sym.sim.result import SimulationResult
from heli_sym.sim.scenario import Scenario, load_scenario, state_faults, within_bounds
from heli_sym.sim.step import plant_step

__all__ = ["plant_chunk", "mpc_solver_source", "simulate_mpc", "PLANT_MEMO"]

PLANT_MEMO: dict[tuple[Any, ...], ca.Function] = {}


def plant_chunk(params: HelicopterParams, terms: tuple[str, ...], n: int, backend: str = "casadi") -> ca.Function:
    """``chunk(S[13], u[4], delta[72], wind[6 x n]) -> (S_all[13 x n], log[7 x n])``.

    ``S = [x; t]``; n plant RK4 steps of h with u held and the lumped disturbance
    Delta x + d_wind at every stage, the wind from the per-step table
    (:meth:`heli_sym.sim.disturbance.Disturbance.wind_table`, exact stage samples), as
    :func:`heli_sym.sim.step.closed_loop_step`; ``log`` holds the true d_1, d_2, d_3
    at the start of each step.  Memoised; ``backend="c"`` compiles it.

    Parameters
    ----------
    params : HelicopterParams
        The plant.
    terms : tuple of str
        Disturbance parts built in (``dist.terms``; ``()``: no disturbance code).
    n : int
        Plant steps per call (one MPC sample).
    backend : {"casadi", "c"}
        CasADi VM or compiled.

    Returns
    -------
    casadi.Function
    """
    terms = tuple(terms)
    key = (params, terms, n, backend)
    if key in PLANT_MEMO:
        return PLANT_MEMO[key]
    der = derive_terms(params)
    S, u = ca.SX.sym("S", NX + 1), ca.SX.sym("u", NU)
    dl, wd = ca.SX.sym("delta", N_DELTA), ca.SX.sym("wind", N_WIND)
    x, t = S[0:NX], S[NX]

    x_next, d_true = plant_step(der, params, x, u, dl, wd, terms, H)
    step = ca.Function("mpc_plant_step", [S, u, dl, wd], [ca.vertcat(x_next, t + H), d_true])
    acc = step.mapaccum("mpc_plant_acc", n)
    Sm, um, dm = ca.MX.sym("S", NX + 1), ca.MX.sym("u", NU), ca.MX.sym("delta", N_DELTA)
    wm = ca.MX.sym("wind", N_WIND, n)
    S_all, log = acc(Sm, ca.repmat(um, 1, n), ca.repmat(dm, 1, n), wm)
    suffix = "" if terms == TERMS else "_" + ("_".join(terms) or "undisturbed")
    fn = ca.Function(f"mpc_plant_x{n}{suffix}", [Sm, um, dm, wm], [S_all, log], ["S", "u", "delta", "wind"],
                     ["S_all", "d_true"])
    fn = jit.compile_function(fn) if backend == "c" else fn
    PLANT_MEMO[key] = fn
    return fn


def _ran(*fns: Any) -> str:
    """``"c"`` when every Function is compiled code, ``"casadi"`` when none is, else ``"mixed"``."""
    ran = {jit.backend_of(f) for f in fns}
    return ran.pop() if len(ran) == 1 else "mixed"


def mpc_solver_source(gains: Any = None) -> tuple[str, str]:
    """Name and C source of the compiled NMPC solver :func:`simulate_mpc` loads for ``gains`` (backend ``"c"``).

    One solver serves ``mpc`` and ``mpc-of`` (the offset-free estimate is a parameter).
    Its compilation takes tens of seconds; a caller can start it ahead of the flights
    with :func:`heli_sym.jit.build_source` (the report does, in a background thread),
    and :func:`simulate_mpc` then loads the cached library, or waits for the build when
    it is still running in this process.  Builds the solver on the CasADi VM (memoised:
    a VM flight of the same gains reuses it).

    Parameters
    ----------
    gains : GainSet, str or path, optional
        As in :func:`simulate_mpc`.

    Returns
    -------
    tuple of str
        The Function's name and its generated C.

    Raises
    ------
    ConfigError
        Bad gains or options (a blocking :func:`mpc_checks` failure).
    """
    gs: GainSet = load_gains(gains)
    o = MPCOptions.from_gains(gs.mpc)
    require_checks(o, gs.helicopter)
    fn = get_nmpc(o, gs.helicopter, "casadi").solver_vm
    return fn.name(), jit.generate_source(fn)


def simulate_mpc(scenario: str | Scenario = "hover", gains: Any = None, disturbance: str | dict | None = None,
                 seed: int = 0, duration: float | None = None, options: MPCOptions | None = None,
                 backend: str = "casadi", offset_free: bool | None = None, progress: bool | None = False) -> Any:
    """Fly the NMPC baseline on a scenario.

    Parameters
    ----------
    scenario : str or Scenario, default "hover"
    gains : GainSet, str or path, optional
        Only its helicopter parameters are used (the prediction model and the plant).
    disturbance : {"paper", "none"}, dict or None
        As in :func:`heli_sym.sim.loop.simulate`.
    seed : int
        Disturbance realisation.
    duration : float, optional
        Override the scenario's duration [s].
    options : MPCOptions, optional
        Default: the weights, horizon and bounds of the ``[mpc]`` section of ``gains``.
    backend : {"casadi", "c", "auto"}
        Solver and plant in CasADi's VM or compiled to C.
    offset_free : bool, optional
        Overrides ``options.offset_free`` ("mpc-of" when true).
    progress : bool or None, default False
        Count the MPC samples flown (:func:`heli_sym.progress.count_bar`): None shows a bar on a
        terminal and a plain line every few seconds off one (as ``heli-sym simulate``).

    Returns
    -------
    SimulationResult
        At the 1 ms rate (u held over each MPC sample); ``sigma`` zeros,
        ``d_hat`` the offset-free estimates (zeros otherwise), ``memory`` the
        raw estimate [f_hat; tau_hat]; ``metrics["mpc"]`` holds solve times
        (median/p95/max ms), SQP iterations (mean/max), failures.

    Raises
    ------
    ConfigError
        Bad scenario, disturbance or options (a blocking :func:`mpc_checks` failure).
    SimulationError
        The flight diverged (a state non-finite or beyond :data:`~heli_sym.sim.scenario.BOUNDS`).
    """

    o = options or MPCOptions.from_gains(load_gains(gains).mpc)
    if offset_free is not None and offset_free != o.offset_free:
        o = dataclasses.replace(o, offset_free=bool(offset_free))
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(duration)
    gs: GainSet = load_gains(gains)
    params = gs.helicopter
    require_checks(o, params)
    backend = jit.resolve_backend(backend)
    dist = resolve_disturbance(sc, disturbance, seed, gs.helicopter.Z_w)
    n_steps = sc.n_steps
    fault = sc.reference_fault(H)
    if fault:
        raise ConfigError(fault)
    m = o.steps_per_sample
    n_samples = -(-n_steps // m)
    t_wall = time.perf_counter()
    mpc = get_nmpc(o, params, backend)
    chunk = plant_chunk(params, dist.terms, m, backend)
    obs = PredictionErrorObserver(mpc.F, o.observer_gain) if o.offset_free else None
    der = derive_terms(params)
    delta = dist.delta_vector()
    wind = dist.wind_table(n_samples * m, H)  # row k: the wind at the RK4 stage times of plant step k
    # the plant chunk on preallocated buffers (FunctionBuffer): no DM conversion per MPC sample
    S_in, u_in = np.zeros(NX + 1), np.zeros(NU)
    S_out, d_out = np.zeros((m, NX + 1)), np.zeros((m, chunk.size1_out(1)))  # column-major (13 x m), (7 x m)
    plant_buf, plant_eval = chunk.buffer()
    plant_buf.set_arg(0, memoryview(S_in))
    plant_buf.set_arg(1, memoryview(u_in))
    plant_buf.set_arg(2, memoryview(delta))
    plant_buf.set_res(0, memoryview(S_out))
    plant_buf.set_res(1, memoryview(d_out))
    S = np.concatenate([np.asarray(sc.x0, float), [0.0]])
    u_last = np.zeros(NU)
    xs, us, dts, dhs, raw = [], [], [], [], []
    solve_t, iters, statuses = [], [], []
    failures, max_iter_hits = 0, 0
    node_dt = o.dt * np.arange(mpc.N + 1)
    # a long flight (85 s of CPU for an hour) is never silent: a count of its samples
    bar = count_bar(f"heli-sym simulate {sc.name}/{'mpc-of' if o.offset_free else 'mpc'}", n_samples,
                    f"MPC samples of {m * H:g} s", progress, bar_unit="sample")
    try:
        for k in range(n_samples):
            t_k = k * m * H
            x_meas = S[0:NX].copy()
            d_hat = obs.update(x_meas) if obs is not None else np.zeros(6)
            x_ref = reference_states(sc, t_k + node_dt, params.g)
            u, info = mpc.step(x_meas, x_ref, d_hat)
            solve_t.append(info["time_s"])
            iters.append(info["iter"])
            if u is None:
                failures += 1
                statuses.append(info["status"])
                u = u_last
            max_iter_hits += int(bool(info.get("max_iter_hit")))
            u = np.clip(u, o.u_lower, o.u_upper)
            if obs is not None:
                obs.record(x_meas, u)
            S_in[:] = S
            u_in[:] = u
            plant_buf.set_arg(3, memoryview(wind[k * m:(k + 1) * m]))
            plant_eval()
            S_all = S_out.T  # a view of the reused output buffer: copied below where kept
            states = np.hstack([S[:, None], S_all[:, :-1]]).T
            if not within_bounds(S_all.T):  # the closed loop's rules (check_chunk): the first step that broke one
                k_bad, fault = min((int(np.argmax(m)), what) for m, what in state_faults(S_all.T) if m.any())
                raise SimulationError(f"run stopped at t = {t_k + k_bad * H:.3f} s: the MPC flight diverged ({fault})")
            xs.append(states)
            us.append(np.tile(u, (m, 1)))
            dts.append(d_out.copy())
            if obs is not None:
                T_m = float(thrust(params, x_meas[5], u[0]))
                dh = np.concatenate([d_hat[0:3], np.array(der.d2(x_meas[6:9], x_meas[9:12], T_m, d_hat[0:3],
                                                                  d_hat[3:6])).ravel(),
                                     np.array(der.d3(x_meas[6:9], x_meas[9:12], T_m, d_hat[0:3], d_hat[3:6])).ravel()])
            else:
                dh = np.zeros(N_DHAT)
            dhs.append(np.tile(dh, (m, 1)))
            raw.append(np.tile(d_hat, (m, 1)))
            S = S_out[-1].copy()
            u_last = u
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    states = np.vstack(xs)
    x_final = states[n_steps, 0:NX] if len(states) > n_steps else S[0:NX]
    states = states[:n_steps]
    t = np.arange(n_steps) * H
    u_arr = np.vstack(us)[:n_steps]
    P, psi = sc.reference.evaluate(t)
    res = SimulationResult(
        scenario=sc.name, controller="mpc-of" if o.offset_free else "mpc", t=t, x=states[:, 0:NX], u=u_arr,
        sigma=np.zeros((n_steps, 4)), T_m=np.asarray(thrust(params, states[:, 5], u_arr[:, 0]), float),
        d_true=np.vstack(dts)[:n_steps], d_hat=np.vstack(dhs)[:n_steps], P_r=P[:, 0, :], psi_r=psi[:, 0],
        memory=np.vstack(raw)[:n_steps], x_final=x_final,
    )
    metrics = compute_metrics(t, res.x, res.u, res.P_r, res.psi_r, H, res.d_true, res.d_hat)
    st = np.array(solve_t) * 1e3
    it = np.array(iters, float)
    res.metrics = {
        "scenario": sc.name, "controller": res.controller, "gains": {"name": gs.name},
        "disturbance": dist.to_dict(), "seed": int(seed),
        "duration": sc.flown_duration, "duration_requested": sc.duration,
        "backend": _ran(mpc.solver, chunk),  # the code that ran, not the request
        **metrics,
        "mpc": {
            "options": o.to_dict(), "n_intervals": mpc.N, "n_solves": int(n_samples),
            "solve_ms": {"median": float(np.median(st)), "p95": float(np.percentile(st, 95)), "max": float(st.max())},
            "sqp_iterations": ({"mean": float(it.mean()), "max": int(it.max())} if backend != "c" else
                               {"mean": None, "max": None, "note": "not reported by compiled code"}),
            "failures": int(failures), "failure_statuses": sorted(set(statuses)),
            "max_iter_hits": int(max_iter_hits),
            "real_time_factor": float(np.sum(st) / 1e3 / sc.flown_duration),
        },
        "wall_s": time.perf_counter() - t_wall,
    }
    res.solve_times_ms = st  # per-sample solve times (kept out of the metrics JSON)
    return res
