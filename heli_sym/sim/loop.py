"""Closed-loop simulation of a controller on a scenario: :func:`simulate` (shared conventions).

One closed-loop *step* (:mod:`heli_sym.sim.step`) is a single CasADi Function
of the loop state ``S = [x (12), controller memory, k]``, the gains, Delta and
the step's wind input; the wind of the whole run is computed vectorised before
the loop (:meth:`heli_sym.sim.disturbance.Disturbance.wind_table`, exact samples
at the RK4 stage times).

The step is advanced ``chunk`` times by ``mapaccum``; chunks run until the
duration is reached, and after each chunk the run is checked for a singular
configuration (T_m ~ 0, cos(theta) or cos(phi) ~ 0) or divergence, which stop
it with a clear message naming the time and the quantity.  The compiled step
flags every failing sample (its ``ok``, which also covers the reference and its
derivatives), so a run that does not fail pays for no check outside the chunks;
a failing chunk is scanned, and the reference of the whole flight is checked
first (a NaN reference is reported as the scenario's fault).  The chunk
function runs in CasADi's virtual machine or compiled to C
(:mod:`heli_sym.jit`), with identical results up to round-off.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from heli_sym import interrupts, jit
from heli_sym.control.registry import controller_for
from heli_sym.conventions import H, MPC_CONTROLLERS
from heli_sym.errors import ConfigError, HeliSymError, SimulationError
from heli_sym.model.plant import NX
from heli_sym.params import GainSet, load_gains
from heli_sym.progress import Ticker, count_bar
from heli_sym.sim.disturbance import resolve_disturbance
from heli_sym.sim.metrics import compute_metrics
from heli_sym.sim.result import SimulationResult
from heli_sym.sim.scenario import Scenario, load_scenario, state_faults
from heli_sym.sim.step import BOUNDS, CHUNK, GUARD_MIN, LOG_SLICES, N_LOG, chunk_function

__all__ = ["simulate", "check_chunk", "BOUNDS", "GUARD_MIN"]



def check_chunk(S: np.ndarray, log: np.ndarray, t: np.ndarray) -> None:
    """Raise SimulationError at the first singular or diverging sample of a chunk.

    Parameters
    ----------
    S : numpy.ndarray, shape (n, n_S)
        Loop states of the chunk (x first).
    log : numpy.ndarray, shape (n, N_LOG)
        Logs of the chunk.
    t : numpy.ndarray, shape (n,)
        Start time of each step [s].

    Raises
    ------
    SimulationError
        Naming the time and the quantity of the first failing sample.
    """
    guard = log[:, LOG_SLICES["guard"]]
    ref = np.concatenate([log[:, LOG_SLICES["P_r"]], log[:, LOG_SLICES["psi_r"]]], axis=1)
    checks = [
        (~np.all(np.isfinite(ref), axis=1), "the reference became non-finite"),
        (np.abs(guard[:, 0]) < GUARD_MIN["T_m"], "the thrust T_m reached 0: K(T_m) of eq. (6) is singular"),
        (np.abs(guard[:, 1]) < GUARD_MIN["cos_theta"], "cos(theta) reached 0: Pi(Theta) and f_psi are singular"),
        (np.abs(guard[:, 2]) < GUARD_MIN["cos_phi"], "cos(phi) reached 0: the yaw law (35) divides by cos(phi)"),
        (~np.all(np.isfinite(log), axis=1), "a state became non-finite"),
        *state_faults(S),
    ]
    first = None
    for mask, what in checks:
        idx = np.nonzero(mask)[0]
        if idx.size and (first is None or idx[0] < first[0]):
            first = (idx[0], what)
    if first is not None:
        hint = ("check the scenario's reference expressions" if first[1].startswith("the reference")
                else "check the gains with 'heli-sym verify' or shorten the run")
        raise SimulationError(f"run stopped at t = {t[first[0]]:.3f} s: {first[1]}; {hint}")


def simulate(scenario: str | Scenario = "hover", controller: str = "csmc", gains: Any = None,
             disturbance: str | dict | None = None, seed: int = 0, duration: float | None = None,
             backend: str = "auto", progress: bool | None = None) -> SimulationResult:
    """Fly ``controller`` on ``scenario`` in closed loop.

    Parameters
    ----------
    scenario : str or Scenario, default "hover"
        Built-in name ("hover", "maneuver"), a path to a scenario TOML, or a Scenario.
    controller : str, default "csmc"
        Controller name (see :data:`heli_sym.control.registry.CONTROLLERS`), or ``"mpc"`` /
        ``"mpc-of"`` for the NMPC baselines of :mod:`heli_sym.sim.mpc_loop`.
    gains : GainSet, str or path, optional
        Gain set; ``"default"`` when omitted.
    disturbance : {"paper", "none"}, dict or None
        Disturbance kind or a full configuration table; None uses the scenario's.
    seed : int, default 0
        Seed of the disturbance realisation (Delta and gust).
    duration : float, optional
        Override the scenario's duration [s].
    backend : {"auto", "c", "casadi"}
        ``"auto"`` compiles to C when a compiler is found (and flies in the virtual machine, with one line,
        when no library can be built anywhere); ``"c"`` is then an error instead.
    progress : bool, optional
        Show a progress bar; default: only on a terminal.

    Returns
    -------
    SimulationResult
        Its ``metrics["backend"]`` names the backend whose code actually ran
        (:func:`heli_sym.jit.backend_of` of the Function used), not the one requested;
        ``metrics["duration"]`` the seconds flown (:attr:`Scenario.flown_duration`: whole samples),
        ``metrics["duration_requested"]`` the scenario's or ``duration``.

    Raises
    ------
    ConfigError, ParameterError
        Bad scenario, controller, gains or disturbance.
    SimulationError
        Singular configuration or divergence (message names time and quantity).
    """
    if str(controller).lower() in MPC_CONTROLLERS:  # solver-based: its own loop (heli_sym.sim.mpc_loop)
        from heli_sym.sim.mpc_loop import simulate_mpc

        return simulate_mpc(scenario, gains=gains, disturbance=disturbance, seed=seed, duration=duration,
                            backend=backend, offset_free=str(controller).lower() == "mpc-of", progress=progress)
    t0 = time.perf_counter()  # wall_s: the whole call (loading, set-up, the flight, the result and its metrics)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(duration)
    gs: GainSet = load_gains(gains)
    ctrl = controller_for(controller, gs)
    asked, backend = backend, jit.resolve_backend(backend)
    dist = resolve_disturbance(sc, disturbance, seed, gs.helicopter.Z_w)
    n_steps = sc.n_steps
    chunk = min(CHUNK, n_steps)
    n_chunks = -(-n_steps // chunk)
    # a bar on a terminal; off one (progress None) the flown seconds every few seconds, so a long flight is not silent
    bar = count_bar(f"heli-sym simulate {sc.name}/{ctrl.name}", n_chunks, f"chunks of {chunk * H:g} s flown",
                    progress, bar_unit="s", stage="building the closed loop")
    try:
        return _fly(sc, ctrl, gs, dist, backend, n_steps, chunk, n_chunks, bar, seed, t0, strict=asked == "c")
    finally:
        if bar is not None:
            bar.close()


def _fly(sc: Scenario, ctrl: Any, gs: GainSet, dist: Any, backend: str, n_steps: int, chunk: int, n_chunks: int,
         bar: Any, seed: int, t0: float, strict: bool = False) -> SimulationResult:
    """The flight of :func:`simulate` once its inputs are resolved (``bar``: :func:`~heli_sym.progress.count_bar`'s).

    ``strict`` (``backend="c"`` asked for by name): no library could be built or loaded anywhere is an error,
    not a flight in the virtual machine (whose last bits differ from C's).
    """
    fn = chunk_function(ctrl, sc, dist.terms, chunk, backend)
    if strict and jit.backend_of(fn) != "c":
        raise HeliSymError("backend 'c' was asked for, but no compiled library could be built or loaded here (the "
                           "line above says why); free space or set HELI_SYM_CACHE, or use backend 'auto' or 'casadi'")
    x0 = np.asarray(sc.x0, float)
    S = np.concatenate([x0, ctrl.memory0(x0), [0.0]])
    p_gain = ctrl.gain_vector(gs)
    # gains and Delta: one column for every step; outputs written in place (FunctionBuffer: no DM copies)
    n_S = S.size
    p_gain = np.ascontiguousarray(p_gain, dtype=float)
    delta = np.ascontiguousarray(dist.delta_vector(), dtype=float)
    wind = dist.wind_table(n_chunks * chunk, H)  # row k: the wind at the RK4 stage times of step k
    S_hist = np.empty((n_chunks * chunk + 1, n_S))  # row k: S_k (row 0 the initial state)
    S_hist[0] = S
    S_next = S_hist[1:]  # row k: S_{k+1}, written in place by the compiled chunks
    log_blocks = np.empty((n_chunks, N_LOG, chunk))  # block c: the chunk's log, channel-major
    S_in = S.copy()
    n_bad = np.zeros(1)  # failing samples of the chunk, counted by the compiled step (its "ok" output)
    buf, evaluate = fn.buffer()
    buf.set_arg(0, memoryview(S_in))
    buf.set_arg(1, memoryview(p_gain))
    buf.set_arg(2, memoryview(delta))
    if isinstance(bar, Ticker):
        bar.stage = None
    for c in range(n_chunks):
        rows = slice(c * chunk, (c + 1) * chunk)
        buf.set_arg(3, memoryview(wind[rows]))
        buf.set_res(0, memoryview(S_next[rows]))
        buf.set_res(1, memoryview(log_blocks[c]))
        buf.set_res(2, memoryview(n_bad))
        evaluate()
        if n_bad[0] != 0:  # scan the chunk for the first failing sample (the last chunk may run past the end)
            # a NaN reference is the scenario's fault, not the gains': blamed first wherever in the flight it
            # is (as a check before flying would), and only looked for when a sample failed, since the
            # step's "ok" covers the reference and every derivative the law reads
            fault = sc.reference_fault(H)
            if fault:
                raise ConfigError(fault)
            keep = slice(rows.start, min(rows.stop, n_steps))
            check_chunk(S_next[keep], log_blocks[c].T[: keep.stop - keep.start], (S_next[keep, -1] - 1) * H)
        S_in[:] = S_next[rows.stop - 1]
        interrupts.check()  # a Ctrl-C or SIGTERM that a CasADi call swallowed stops the flight here
        if bar is not None:
            bar.update(1)
    if isinstance(bar, Ticker):
        bar.stage = "metrics"
    states = S_hist[:n_steps]  # state at the start of each step
    # every channel one contiguous row of the whole run (a copy of chunk-long runs): the result's fields are
    # (n, k) views whose transposes the metrics read without copies
    log = log_blocks.transpose(1, 0, 2).copy().reshape(N_LOG, n_chunks * chunk)[:, :n_steps].T  # a copy, always
    x_final = S_hist[n_steps, 0:NX].copy()
    t = states[:, -1] * H
    res = SimulationResult(
        scenario=sc.name, controller=ctrl.name, t=t, x=states[:, 0:NX], u=log[:, LOG_SLICES["u"]],
        sigma=log[:, LOG_SLICES["sigma"]], T_m=log[:, LOG_SLICES["T_m"].start],
        d_true=log[:, LOG_SLICES["d_true"]], d_hat=log[:, LOG_SLICES["d_hat"]],
        P_r=log[:, LOG_SLICES["P_r"]], psi_r=log[:, LOG_SLICES["psi_r"].start],
        memory=states[:, NX:-1], x_final=x_final,
    )
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below, in one line
        metrics = compute_metrics(t, res.x, res.u, res.P_r, res.psi_r, H, res.d_true, res.d_hat,
                                  ctrl.estimate_floor(gs, H))
    if not all(np.isfinite(v) for v in metrics["rms_error"].values()):  # a flight within bounds, a reference not
        raise ConfigError(sc.reference_fault(H) or f"scenario {sc.name!r}: the run's RMS errors are not finite "
                          f"({metrics['rms_error']}); check the reference's magnitude")
    res.metrics = {
        "scenario": sc.name, "controller": ctrl.name, "gains": {"name": gs.name, **ctrl.used_gains(gs)},
        "disturbance": dist.to_dict(), "seed": int(seed),
        "duration": sc.flown_duration, "duration_requested": sc.duration,
        "backend": jit.backend_of(fn),  # the code that ran, not the request (a compile that fell back shows)
        **metrics, "wall_s": time.perf_counter() - t0,
    }
    return res
