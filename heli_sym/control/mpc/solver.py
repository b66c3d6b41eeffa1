"""Nonlinear MPC baseline on the nominal helicopter model (eq. 1 without disturbances).

Formulation
-----------
* Prediction model: the 12-state plant of eq. (1) (:func:`heli_sym.model.plant.plant_rhs`)
  with ``f_d = tau_d = 0`` (or, for the offset-free variant, the current
  disturbance estimate held constant over the horizon), discretised with one
  classical RK4 step per shooting interval of length ``dt``.
* Multiple shooting: decision variables ``w = [X_0, U_0, X_1, U_1, ..., X_N]``
  (interleaved, so the KKT matrix is banded), ``N = horizon_s / dt``;
  constraints ``X_0 = x_meas`` and ``X_{i+1} = F(X_i, U_i, d_hat)``;
  box bounds on U only.
* Cost: ``sum_i ||X_i - X_r,i||_Q^2 + ||U_i||_R^2 + terminal_factor ||X_N - X_r,N||_Q^2``
  with diagonal Q (position, velocity, attitude, rate) and R.  The state
  reference at node i is built from the scenario reference at ``t_k + i dt``:
  ``P_r``, ``P_r'``; roll/pitch feed-forward from the reference acceleration
  (small-angle hover thrust: ``theta_r = -a_x^b / g``, ``phi_r = a_y^b / g`` in the
  yaw-rotated frame); ``psi_r``; rates ``(0, 0, psi_r')``.  Inputs are
  referenced to the hover trim u = 0.
* RTI step (``options.rti_solver``, default ``"qrqp-condensed"``): one CasADi Function that
  linearises once and solves one QP (:mod:`heli_sym.control.mpc.rti`: the condensed
  input-only QP, qrqp on the sparse KKT system, or hpipm on the stage structure); ``"sqpmethod"`` keeps the solver below with one
  iteration (the same step, bit-identical with qrqp, but two constraint Jacobians
  per call).
* Solver (``"converged"`` mode and ``rti_solver="sqpmethod"``; the C export generates whichever of the two
  this NMPC uses, hpipm excepted): CasADi
  ``nlpsol("sqpmethod")`` with ``qpsol="qrqp"`` -- the
  combination CasADi documents as C-code-generatable (casadi issues #2200,
  #2307: "Codegen of QRQP+SQP").  The Hessian is the constant Gauss-Newton
  one of the least-squares cost, passed through the ``hess_lag`` option, so
  every QP is convex whatever the multipliers (the exact Lagrangian Hessian
  of the dynamics is indefinite away from hover).
* Modes: ``"rti"`` -- one SQP iteration (full step, no line search) per
  sample, real-time-iteration style; the first sample iterates
  ``rti_warmup`` times from the cold start.  ``"converged"`` -- SQP to
  ``tol_pr``/``tol_du`` or ``max_iter`` iterations with line search.
* Warm start: primal and dual solution shifted by one interval (last interval
  repeated); ``X_0`` of the guess replaced by the measurement.
* Failure: an exception from the solver, a non-finite solution or a status
  other than success / "Maximum_Iterations_Exceeded" keeps the last applied
  input, is counted (``metrics["mpc"]["failures"]``) and the run continues.
  With ``max_iter`` reached in ``"converged"`` mode the iterate is used and
  counted in ``max_iter_hits``.  Compiled solvers (backend ``"c"``) and the
  one-QP RTI step expose no statistics, so there a failure is an exception or a non-finite solution, and
  SQP iteration counts are not reported.
* Code generation: the whole solver Function (the RTI step or sqpmethod, qrqp, the
  SX model functions) goes through :func:`heli_sym.jit.compile_function`
  (CasADi ``CodeGenerator``, one self-contained C file, compiled with the
  project flags and cached by source hash in :func:`heli_sym.jit.cache_dir`);
  :func:`codegen_agreement` checks it against the VM solver.

Offset-free variant
-------------------
A one-step prediction-error disturbance observer (not the CSMC's FTDOs):
at every MPC sample the measured state is compared with the prediction of the
MPC's own discrete model from the previous measurement, input and estimate,
``e = x_k - F(x_{k-1}, u_{k-1}, d_hat)``; the estimate of the constant
accelerations ``d = [f_d (on V_dot), tau_d (on Omega_dot)]`` is updated by
``d_hat += L G^-1 e_(V, Omega)``, where ``G = dF/dd`` restricted to the V and
Omega rows (6x6, the exact sensitivity of one interval, so ``L = 1`` is a
dead-beat estimate and ``0 < L < 1`` a first-order filter with pole ``1 - L``).
The estimate is fed to the prediction model as a known constant
disturbance; it also absorbs the coarse-RK4 model error, which is what
removes the steady offset.  Logged ``d_hat`` = ``[f_hat, d_2(f_hat, tau_hat),
d_3(f_hat, tau_hat)]`` using the derived channel maps, so it is comparable to
the CSMC's FTDO estimates of d_1, d_2, d_3.

Closed loop
-----------
:func:`simulate_mpc` is a Python loop over MPC samples: solve, then advance
the plant (true disturbance, RK4 at h = 1 ms, u held) ``dt / h`` steps with one
call of a ``mapaccum`` CasADi Function, and log at the 1 ms rate so the
metrics of :func:`heli_sym.sim.metrics.compute_metrics` compare with the other
controllers'.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import casadi as ca
import numpy as np

from heli_sym import jit
from heli_sym.control.mpc.options import MPCOptions
from heli_sym.control.mpc.rti import rti_step_function
from heli_sym.errors import ConfigError
from heli_sym.model.plant import NU, NX, plant_rhs
from heli_sym.params import HelicopterParams

__all__ = ["OK_STATUSES", "discrete_model", "reference_states", "NMPC", "hash_options", "get_nmpc", "SOLVER_MEMO",
           "NOT_IN_SOLVER", "solver_kind"]

OK_STATUSES = ("Solve_Succeeded", "Maximum_Iterations_Exceeded")


def discrete_model(params: HelicopterParams, dt: float) -> ca.Function:
    """``F(x[12], u[4], d[6]) -> x_next``: one RK4 step of length dt of eq. (1), d = [f_d; tau_d] constant."""
    x, u, d = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("d", 6)

    def f(xs: Any) -> Any:
        return plant_rhs(params, xs, u, d[0:3], d[3:6])

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return ca.Function("mpc_F", [x, u, d], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)], ["x", "u", "d"], ["x_next"])


def reference_states(scenario: Any, t_nodes: np.ndarray, g: float = 9.81) -> np.ndarray:
    """State reference at the given times, shape (len(t_nodes), 12) (see module docstring)."""
    P, psi = scenario.reference.evaluate(np.asarray(t_nodes, float))
    out = np.zeros((len(t_nodes), NX))
    out[:, 0:3] = P[:, 0, :]
    out[:, 3:6] = P[:, 1, :]
    a, ps = P[:, 2, :], psi[:, 0]
    ax_b = np.cos(ps) * a[:, 0] + np.sin(ps) * a[:, 1]
    ay_b = -np.sin(ps) * a[:, 0] + np.cos(ps) * a[:, 1]
    out[:, 6] = ay_b / g
    out[:, 7] = -ax_b / g
    out[:, 8] = ps
    out[:, 11] = psi[:, 1]
    return out


class NMPC:
    """The multiple-shooting NLP, its solver (one-QP RTI step or sqpmethod/qrqp) and the warm start.

    Parameters
    ----------
    options : MPCOptions
    params : HelicopterParams
    backend : {"casadi", "c"}
        ``"c"`` compiles the whole solver Function to C (cached by source hash).

    Raises
    ------
    ConfigError
        ``rti_solver="hpipm"`` with ``backend="c"`` (its generated C needs the HPIPM libraries).
    """

    def __init__(self, options: MPCOptions, params: HelicopterParams, backend: str = "casadi") -> None:
        self.options = options
        self.params = params
        self.backend = backend
        self.N = options.n_intervals
        self.kind = solver_kind(options)
        if self.kind == "hpipm" and backend == "c":
            raise ConfigError("MPCOptions.rti_solver 'hpipm' runs in the CasADi VM only (its generated C needs "
                              "the HPIPM and BLASFEO libraries): use rti_solver 'qrqp' with the C backend")
        self.F = discrete_model(params, options.dt)
        self.nlp, self.hess, self.hess_diag = self._build()
        self.nw = self.nlp["x"].numel()
        self.ng = self.nlp["g"].numel()
        lbx, ubx = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        for i in range(self.N):
            o = i * (NX + NU) + NX
            lbx[o:o + NU], ubx[o:o + NU] = options.u_lower, options.u_upper
        self.lbx, self.ubx = lbx, ubx
        if self.kind == "sqpmethod":
            self.solver_vm = self._solver("converged" if options.mode == "converged" else "rti")
        else:
            tag = hash_options(options, params)
            self.solver_vm = rti_step_function(self.nlp, self.F, self.hess_diag, lbx, ubx, self.N,
                                               f"mpc_rti{self.kind.replace('-', '')}_N{self.N}_{tag}", self.kind)
        self.solver = jit.compile_function(self.solver_vm) if backend == "c" else self.solver_vm
        self.w = np.zeros(self.nw)
        self.lam_x = np.zeros(self.nw)
        self.lam_g = np.zeros(self.ng)
        self.started = False
        self._init_buffers()

    def _init_buffers(self) -> None:
        """Preallocated inputs and outputs of the solver, bound once to a ``FunctionBuffer``.

        A call copies the guess into the input arrays and the solution out of the
        output arrays; no CasADi DM is built per call (the argument conversion of a
        keyword call was a quarter of a compiled RTI step).
        """
        f = self.solver
        self._args = {name: np.zeros(f.nnz_in(i)) for i, name in enumerate(f.name_in())}
        if "lbx" in self._args:  # the NLP solver; the RTI step has its bounds built in
            self._args["lbx"][:], self._args["ubx"][:] = self.lbx, self.ubx  # lbg = ubg = 0: equality constraints
        self._res = {name: np.zeros(f.nnz_out(i)) for i, name in enumerate(f.name_out())}
        self._buf, self._evaluate = f.buffer()
        for i, name in enumerate(f.name_in()):
            self._buf.set_arg(i, memoryview(self._args[name]))
        for i, name in enumerate(f.name_out()):
            self._buf.set_res(i, memoryview(self._res[name]))

    # -- construction ------------------------------------------------------
    def _build(self) -> tuple[dict[str, Any], ca.Function, np.ndarray]:
        o, N = self.options, self.N
        X = [ca.SX.sym(f"X{i}", NX) for i in range(N + 1)]
        U = [ca.SX.sym(f"U{i}", NU) for i in range(N)]
        w = []
        for i in range(N):
            w += [X[i], U[i]]
        w = ca.vertcat(*w, X[N])
        p = ca.SX.sym("p", NX + (N + 1) * NX + 6)
        x0, XR, d = p[0:NX], ca.reshape(p[NX:NX + (N + 1) * NX], NX, N + 1), p[NX + (N + 1) * NX:]
        q, r = ca.DM(o.q), ca.DM(o.r)
        J = 0
        g = [X[0] - x0]
        for i in range(N):
            e = X[i] - XR[:, i]
            J += ca.dot(q * e, e) + ca.dot(r * U[i], U[i])
            g.append(X[i + 1] - self.F(X[i], U[i], d))
        e = X[N] - XR[:, N]
        J += o.terminal_factor * ca.dot(q * e, e)
        g = ca.vertcat(*g)
        # Gauss-Newton Hessian of the least-squares cost: constant, diagonal, independent of lam_g
        hdiag = np.concatenate([np.concatenate([2 * o.q, 2 * o.r])] * N + [2 * o.terminal_factor * o.q])
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
        hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.diag(lam_f * ca.DM(hdiag))],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        return {"x": w, "p": p, "f": J, "g": g}, hess, hdiag

    def _solver(self, mode: str) -> ca.Function:
        o = self.options
        qp_opts = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False}
        opts: dict[str, Any] = {"qpsol": "qrqp", "qpsol_options": qp_opts, "hess_lag": self.hess,
                                "print_header": False, "print_iteration": False, "print_status": False,
                                "print_time": False, "error_on_fail": False}
        if mode == "rti":
            opts.update({"max_iter": 1, "max_iter_ls": 0})
        else:
            opts.update({"max_iter": int(o.max_iter), "tol_pr": o.tol_pr, "tol_du": o.tol_du})
        tag = hash_options(o, self.params)
        return ca.nlpsol(f"mpc_{mode}_N{self.N}_{tag}", "sqpmethod", self.nlp, opts)

    # -- solving -----------------------------------------------------------
    def parameters(self, x_meas: np.ndarray, x_ref: np.ndarray, d_hat: np.ndarray) -> np.ndarray:
        """Parameter vector p = [x_meas, X_r (column by node), d_hat]."""
        return np.concatenate([np.asarray(x_meas, float), np.asarray(x_ref, float).ravel(), np.asarray(d_hat, float)])

    def call(self, w0: np.ndarray, p: np.ndarray, lam_x0: np.ndarray, lam_g0: np.ndarray) -> dict[str, np.ndarray]:
        """One call of the (VM or compiled) solver on the preallocated buffers.

        Parameters
        ----------
        w0 : numpy.ndarray
            Primal guess (``nw``).
        p : numpy.ndarray
            Parameters (:meth:`parameters`).
        lam_x0, lam_g0 : numpy.ndarray
            Dual guesses (``nw``, ``ng``).

        Returns
        -------
        dict
            ``x``, ``lam_x``, ``lam_g``: copies of the solution (the buffers are reused by the next call).
        """
        a = self._args
        np.copyto(a["x0"], w0)
        np.copyto(a["p"], p)
        np.copyto(a["lam_x0"], lam_x0)
        np.copyto(a["lam_g0"], lam_g0)
        self._evaluate()
        return {k: self._res[k].copy() for k in ("x", "lam_x", "lam_g")}

    def stats(self) -> dict[str, Any]:
        """Solver statistics of the last call (VM sqpmethod only; empty for compiled code and the RTI step)."""
        if self.backend == "c" or self.kind != "sqpmethod":
            return {}
        try:
            return dict(self._buf.stats())
        except RuntimeError:  # pragma: no cover (no call yet)
            return {}

    def input_of(self, w: np.ndarray) -> np.ndarray:
        """U_0 of a primal vector."""
        return w[NX:NX + NU]

    def shift(self) -> None:
        """Shift the stored primal/dual solution by one interval (last interval repeated)."""
        blk = NX + NU
        for arr in (self.w, self.lam_x):
            body = arr[:self.N * blk].copy()
            last = arr[self.N * blk:].copy()
            arr[:(self.N - 1) * blk] = body[blk:]
            arr[(self.N - 1) * blk:(self.N - 1) * blk + NX] = last
            arr[(self.N - 1) * blk + NX:self.N * blk] = body[(self.N - 1) * blk + NX:]
            arr[self.N * blk:] = last
        lg = self.lam_g.copy()  # blocks of NX: [init, dyn_0 .. dyn_{N-1}]
        self.lam_g[NX:NX * self.N] = lg[2 * NX:]
        self.lam_g[NX * self.N:] = lg[NX * self.N:]

    def step(self, x_meas: np.ndarray, x_ref: np.ndarray,
             d_hat: np.ndarray) -> tuple[np.ndarray | None, dict[str, Any]]:
        """Solve at one sample; returns (U_0 or None on failure, info)."""
        p = self.parameters(x_meas, x_ref, d_hat)
        if not self.started:
            self.w[:] = np.concatenate([np.tile(np.concatenate([x_meas, np.zeros(NU)]), self.N), x_meas])
        self.w[0:NX] = x_meas
        n_calls = self.options.rti_warmup + 1 if (self.options.mode == "rti" and not self.started) else 1
        info: dict[str, Any] = {"ok": False, "iter": 0, "status": "", "time_s": 0.0}
        w, lx, lg = self.w.copy(), self.lam_x.copy(), self.lam_g.copy()
        t0 = time.perf_counter()
        try:
            for _ in range(n_calls):
                sol = self.call(w, p, lx, lg)
                w, lx, lg = sol["x"], sol["lam_x"], sol["lam_g"]
                st = self.stats()
                info["iter"] += int(st.get("iter_count", 1 if self.options.mode == "rti" else 0))
                info["status"] = str(st.get("return_status", "compiled"))
                if st and info["status"] not in OK_STATUSES:
                    break
            info["time_s"] = time.perf_counter() - t0
            ok = bool(np.all(np.isfinite(w)) and np.all(np.isfinite(lg)))
            st = self.stats()
            if st and info["status"] not in OK_STATUSES:
                ok = False
            info["max_iter_hit"] = info["status"] == "Maximum_Iterations_Exceeded" and self.options.mode == "converged"
        except Exception as exc:  # noqa: BLE001 -- any solver error is a counted failure, never a crash
            info["time_s"] = time.perf_counter() - t0
            info["status"] = f"exception: {str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__}"
            ok = False
        info["ok"] = ok
        self.started = True
        if not ok:
            self.shift()  # keep a consistent guess for the next sample
            return None, info
        self.w, self.lam_x, self.lam_g = w, lx, lg
        u = self.input_of(w).copy()
        self.shift()
        return u, info


#: Options that do not change the solver (the offset-free observer runs outside it): left out of its hash,
#: so "mpc" and "mpc-of" share one solver and one compiled library.
#: ``rti_solver`` is left out too: the solver kind is part of the Function's name (:func:`solver_kind`).
NOT_IN_SOLVER = ("offset_free", "rti_solver")


def solver_kind(options: MPCOptions) -> str:
    """The solver an NMPC of these options builds: ``"sqpmethod"``, or the QP of the one-QP RTI step.

    Parameters
    ----------
    options : MPCOptions
        ``"converged"`` mode always gives ``"sqpmethod"``; ``"rti"`` mode gives ``options.rti_solver``.

    Returns
    -------
    str
        ``"qrqp"``, ``"hpipm"`` or ``"sqpmethod"``.
    """
    return "sqpmethod" if options.mode == "converged" else options.rti_solver


def hash_options(options: MPCOptions, params: HelicopterParams) -> str:
    """Short stable hash of the options that shape the solver and the parameters (names solver Functions and libraries)."""
    import hashlib

    o = {k: v for k, v in options.to_dict().items() if k not in NOT_IN_SOLVER}
    text = json.dumps({"o": o, "p": params.to_dict()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:10]


SOLVER_MEMO: dict[tuple[Any, ...], NMPC] = {}

#: Held while a solver is built: a thread asking for a solver another thread is building
#: (the report builds the NMPC in the background) waits for it instead of building it twice.
_BUILD_LOCK = threading.Lock()


def get_nmpc(options: MPCOptions, params: HelicopterParams, backend: str) -> NMPC:
    """A fresh-state NMPC, reusing the (expensive) solver of an identical configuration.

    Parameters
    ----------
    options : MPCOptions
    params : HelicopterParams
    backend : {"casadi", "c"}
        Already resolved (:func:`heli_sym.jit.resolve_backend`).

    Returns
    -------
    NMPC
        The memoised instance (:data:`SOLVER_MEMO`), its warm start cleared.  Safe to call
        from several threads (one builds, the others wait); the instance itself is not:
        one thread flies it at a time.
    """
    key = (hash_options(options, params), solver_kind(options), backend)
    with _BUILD_LOCK:
        if key not in SOLVER_MEMO:
            SOLVER_MEMO[key] = NMPC(options, params, backend)
        m = SOLVER_MEMO[key]
    m.w[:], m.lam_x[:], m.lam_g[:] = 0.0, 0.0, 0.0
    m.started = False
    return m
