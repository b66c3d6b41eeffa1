"""Standalone C99 export of the NMPC baseline (``heli-sym codegen --controller mpc``).

:func:`render_mpc` renders ``<out_dir>/mpc/`` (``mpc-of`` resolves to it: the
offset-free variant runs the same solver with the disturbance estimate as an
input): CasADi's code generation of the solver Function itself (the
``NMPC.solver_vm`` that :func:`heli_sym.sim.mpc_loop.simulate_mpc` calls) and of
the observer terms in ``mpc_gen.c``, a wrapper ``mpc.h`` / ``mpc.c``
(``mpc_solve``, ``mpc_solve_of``, warm-start shift, reference nodes, observer
update), the plant, a closed-loop example and a C test with VM reference
values.  The solver is the configured one:

* real-time iteration (the default ``mode = "rti"``): the one-QP RTI step of
  :mod:`heli_sym.control.mpc.rti` (``rti_solver``, default ``"qrqp-condensed"``;
  ``"qrqp"`` too), signature ``(x0, p, lam_x0, lam_g0) -> (x, lam_x, lam_g)`` with
  the bounds compiled in, plus ``mpc_fg(w, p) -> (f, g)`` so that the wrapper
  reports the cost and the defects of the iterate as the NLP solver does.  It
  keeps no static memory (``generate_c`` without a memory pool refuses any), so
  the export is reentrant.  N = 30: 0.75 MB of C, about 38 s of compiler CPU
  (sqpmethod's 64 s in the same conditions), 1.7-2.5 ms for the warm-started
  sample of the C test against sqpmethod's 20-31 ms (figures in the export README and the commit
  that made this the default);
* ``mode = "converged"`` or ``rti_solver = "sqpmethod"``: the ``nlpsol`` Function
  (sqpmethod + qrqp) and the NLP signature (bounds as inputs).  That solver is
  **not reentrant** (CasADi's generated ``nlpsol`` keeps a static memory slot,
  allowed here through ``generate_c(memory_pool=...)``) and large (4.9 MB of C
  for N = 30);
* ``rti_solver = "hpipm"`` is refused (its C needs the HPIPM libraries).

Callers go through :mod:`heli_sym.codegen.export` (:func:`~heli_sym.codegen.export.export`,
:func:`~heli_sym.codegen.export.check`, :func:`~heli_sym.codegen.export.render` take
``options`` (MPCOptions) for it and dispatch here).  The pieces shared with the
controllers' export (code generation, C number text, plant Functions, the
plant and ``.gitignore`` templates) come from :mod:`heli_sym.codegen.common`;
the templates are ``mpc*.j2``, ``sim.*.j2`` and ``gitignore.j2`` under
``heli_sym/codegen/templates/``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from heli_sym import __version__
from heli_sym.codegen.common import (C_WARN, CodegenError, c_array, c_double, c_rows, generate_c, hover_example,
                                     max_sizes, params_lines, plant_functions, render_template, wave)
from heli_sym.control.mpc.checks import require_checks
from heli_sym.control.mpc.observer import PredictionErrorObserver
from heli_sym.control.mpc.options import MPCOptions
from heli_sym.control.mpc.solver import get_nmpc, reference_states, solver_kind
from heli_sym.errors import ConfigError
from heli_sym.model.plant import NU, NX
from heli_sym.params import load_gains
from heli_sym.sim.scenario import load_scenario
from heli_sym.conventions import H

__all__ = ["MPCFunctions", "MPC_TEST_TOL", "mpc_functions", "mpc_options", "render_mpc"]

#: Tolerance of the exported NMPC C test against the CasADi-VM solutions.
#: Looser than :data:`heli_sym.codegen.controller.C_TEST_TOL`: a QP solve (Householder QR, active set)
#: amplifies round-off by the condition number of the KKT system.
MPC_TEST_TOL = 1e-9
#: Rows (V, Omega) of the prediction error the offset-free observer uses.
_DOB_ROWS = (3, 4, 5, 9, 10, 11)
#: How each exported solver computes the RTI step (README and header).
_RTI_DOC = {
    "qrqp-condensed": ("one linearisation and one QP condensed to the N nu input steps (box bounds only), "
                       "solved by a primal-dual active set with qrqp as the exact fallback "
                       "(heli_sym.control.mpc.rti, rti_solver = \"qrqp-condensed\")"),
    "qrqp": ("one linearisation and one sparse QP solved by qrqp (heli_sym.control.mpc.rti, "
             "rti_solver = \"qrqp\")"),
    "sqpmethod": "CasADi's sqpmethod with max_iter = 1 and qrqp (rti_solver = \"sqpmethod\")",
}
#: Compile time of mpc.o (README), measured with gcc 12 -O2 for the default N = 30 on the 2-core development
#: machine shared with other jobs (load 5-6): user CPU of ``make mpc.o``; the RTI step alone at lower load: 18.7 s
#: condensed, 4.6 s qrqp (heli_sym.control.mpc.rti).
_COMPILE_DOC = {
    "qrqp-condensed": "about 20-40 s of compiler CPU (38 s measured under load, sqpmethod's 64 s in the same conditions)",
    "qrqp": "about 5-7 s of compiler CPU",
    "sqpmethod": "about 45-65 s of compiler CPU",
}
_MALLOC = re.compile(r"\b(malloc|calloc|realloc|free)\s*\(")
_PRINTF = re.compile(r"\b(v?s?n?printf)\s*\(")


def mpc_options(options: Any = None) -> Any:
    """The NMPC settings of an export.

    Parameters
    ----------
    options : MPCOptions, dict or None
        ``None`` gives the default :class:`heli_sym.control.mpc.options.MPCOptions`; a dict
        is passed to it as keywords.

    Returns
    -------
    MPCOptions

    Raises
    ------
    ConfigError
        Unknown field or invalid value.
    """
    if options is None:
        return MPCOptions()
    if isinstance(options, MPCOptions):
        return options
    if isinstance(options, dict):
        try:
            return MPCOptions(**options)
        except TypeError as exc:
            raise ConfigError(f"MPC options: {exc}") from None
    raise ConfigError(f"MPC options: expected MPCOptions or a dict, got {type(options).__name__}")


@dataclass
class MPCFunctions:
    """The CasADi Functions of the NMPC export and what they were built from."""

    nmpc: Any  # heli_sym.control.mpc.solver.NMPC, VM backend
    params: Any
    solver: ca.Function
    dob: ca.Function
    plant: ca.Function
    rk4: ca.Function
    fg: Any = None  # ca.Function mpc_fg(w, p) -> (f, g) of the one-QP RTI step; None for sqpmethod

    @property
    def nlpsol(self) -> bool:
        """Whether ``solver`` is the ``nlpsol`` (sqpmethod) Function, not the one-QP RTI step."""
        return self.fg is None


def mpc_functions(gains: Any = None, options: Any = None) -> MPCFunctions:
    """Build the exported NMPC Functions.

    Parameters
    ----------
    gains : GainSet, str or path, optional
        Only its helicopter parameters are used (prediction model and plant).
    options : MPCOptions or dict, optional
        NMPC settings (:func:`mpc_options`).

    Returns
    -------
    MPCFunctions
        ``solver``: the very Function that :func:`heli_sym.sim.mpc_loop.simulate_mpc`
        calls, ``NMPC.solver_vm`` (the one-QP RTI step of ``rti_solver``, or the ``nlpsol``
        Function, sqpmethod + qrqp, in ``"converged"`` mode or with ``rti_solver="sqpmethod"``);
        ``fg``: ``mpc_fg(w, p) -> (f, g)`` for the RTI step (``None`` with ``nlpsol``);
        ``dob``: ``mpc_dob(x[12], u[4], d[6]) -> (x_next[12], dx_next/dd[12x6] dense)``,
        one interval of the prediction model and its sensitivity to the
        disturbance (the offset-free observer's terms); the plant and its
        RK4 step as for the controllers.

    Raises
    ------
    ConfigError
        Invalid options (a blocking :func:`heli_sym.control.mpc.checks.mpc_checks` failure), or
        ``rti_solver="hpipm"`` (its generated C needs the HPIPM and BLASFEO libraries).
    """
    o = mpc_options(options)
    gs = load_gains(gains)
    params = gs.helicopter
    require_checks(o, params)
    if solver_kind(o) == "hpipm":
        raise ConfigError("MPCOptions.rti_solver 'hpipm' cannot be exported (its generated C needs the HPIPM and "
                          "BLASFEO libraries): use rti_solver 'qrqp-condensed', 'qrqp' or 'sqpmethod'")
    nm = get_nmpc(o, params, "casadi")
    x, u, d = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("d", 6)
    xn = nm.F(x, u, d)
    dob = ca.Function("mpc_dob", [x, u, d], [xn, ca.densify(ca.jacobian(xn, d))], ["x", "u", "d"],
                      ["x_next", "G"])
    plant, rk4 = plant_functions(params, "mpc")
    fg = None if nm.kind == "sqpmethod" else _fg_function(nm)
    return MPCFunctions(nm, params, nm.solver_vm, dob, plant, rk4, fg)


def _fg_function(nm: Any) -> ca.Function:
    """``mpc_fg(w, p) -> (f, g)``: the NLP's cost and constraints at ``w`` (what ``sqpmethod`` returns besides).

    The one-QP RTI step returns only the iterate and the multipliers; the C
    wrapper calls this after it so that ``work.f`` and ``work.g`` mean the same in
    both exports.  The constraints use one mapped copy of the interval ``F`` (an
    SX expansion of all ``N`` RK4 steps would be as large as the step itself);
    checked against the NLP's own ``g`` at a fixed point.
    """
    N, blk = nm.N, NX + NU
    nlp = nm.nlp
    W, P = ca.MX.sym("w", nm.nw), ca.MX.sym("p", nlp["p"].numel())
    cost = ca.Function("mpc_cost", [nlp["x"], nlp["p"]], [nlp["f"]], ["w", "p"], ["f"])
    Xs = ca.horzcat(*[W[i * blk:i * blk + NX] for i in range(N)])
    Us = ca.horzcat(*[W[i * blk + NX:(i + 1) * blk] for i in range(N)])
    Xn = ca.horzcat(*[W[(i + 1) * blk:(i + 1) * blk + NX] for i in range(N)])
    d = P[P.numel() - 6:]
    g = ca.vertcat(W[0:NX] - P[0:NX], ca.vec(Xn - nm.F.map(N)(Xs, Us, ca.repmat(d, 1, N))))
    fg = ca.Function("mpc_fg", [W, P], [cost(W, P), g], ["w", "p"], ["f", "g"])
    w0 = 0.1 * wave(nm.nw, 0.7, 0.3)
    p0 = 0.1 * wave(P.numel(), 1.1, 0.9)
    f_want, g_want = ca.Function("nlp_fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])(w0, p0)
    f_got, g_got = fg(w0, p0)
    if not (np.allclose(np.array(f_got), np.array(f_want), rtol=1e-12, atol=1e-12)
            and np.allclose(np.array(g_got), np.array(g_want), rtol=1e-12, atol=1e-12)):
        raise CodegenError("mpc_fg disagrees with the NLP's cost and constraints")
    return fg


def _mpc_layout(f: MPCFunctions) -> dict[str, int]:
    """Sizes of the NLP, checked against the generated Function's signature."""
    nm, N = f.nmpc, f.nmpc.N
    sizes = {"N": N, "nw": N * (NX + NU) + NX, "ng": (N + 1) * NX, "np": NX + (N + 1) * NX + 6,
             "nref": (N + 1) * NX}
    sizes["nsol"] = 2 * sizes["nw"] + sizes["ng"]
    if f.nlpsol:
        want_in = {"x0": "nw", "p": "np", "lbx": "nw", "ubx": "nw", "lbg": "ng", "ubg": "ng", "lam_x0": "nw",
                   "lam_g0": "ng"}
        want_out = {"x": "nw", "f": None, "g": "ng", "lam_x": "nw", "lam_g": "ng", "lam_p": "np"}
    else:  # the one-QP RTI step: bounds compiled in (heli_sym.control.mpc.rti)
        want_in = {"x0": "nw", "p": "np", "lam_x0": "nw", "lam_g0": "ng"}
        want_out = {"x": "nw", "lam_x": "nw", "lam_g": "ng"}
    s = f.solver
    got_in = {s.name_in(i): s.sparsity_in(i) for i in range(s.n_in())}
    got_out = {s.name_out(i): s.sparsity_out(i) for i in range(s.n_out())}
    if list(got_in) != list(want_in) or list(got_out) != list(want_out):
        raise CodegenError(f"{s.name()}: unexpected signature {list(got_in)} -> {list(got_out)} "
                           f"(CasADi {ca.__version__})")
    for name, sp in [*got_in.items(), *got_out.items()]:
        n = 1 if name == "f" else sizes[{**want_in, **want_out}[name]]
        if not (sp.is_dense() and sp.shape == (n, 1)):
            raise CodegenError(f"{s.name()}: {name} is {sp.shape} (dense {sp.is_dense()}), expected ({n}, 1) dense")
    if nm.nw != sizes["nw"] or nm.ng != sizes["ng"]:
        raise CodegenError("the NLP layout changed: w = [X_0, U_0, ..., X_N], g = [X_0 - x, X_i+1 - F] expected")
    lbx, ubx = np.full(sizes["nw"], -np.inf), np.full(sizes["nw"], np.inf)
    for i in range(N):
        k = i * (NX + NU) + NX
        lbx[k:k + NU], ubx[k:k + NU] = nm.options.u_lower, nm.options.u_upper
    if not (np.array_equal(lbx, nm.lbx) and np.array_equal(ubx, nm.ubx)):
        raise CodegenError("the NLP bounds changed: box bounds on U only were expected")
    return sizes


def _mpc_cold(x: np.ndarray, N: int, nsol: int) -> np.ndarray:
    """The cold guess of ``mpc_cold_start`` (state held, u = 0, zero multipliers)."""
    out = np.zeros(nsol)
    w = np.concatenate([np.tile(np.concatenate([x, np.zeros(NU)]), N), x])
    out[:len(w)] = w
    return out


def _mpc_call(nm: Any, guess: np.ndarray, p: np.ndarray) -> np.ndarray:
    """One VM solver call from a full guess [w; lam_x; lam_g]; the solution in the same layout."""
    nw = nm.nw
    sol = nm.call(guess[:nw], p, guess[nw:2 * nw], guess[2 * nw:])
    return np.concatenate([sol["x"], sol["lam_x"], sol["lam_g"]])


def _mpc_shift(nm: Any, sol: np.ndarray) -> np.ndarray:
    """``NMPC.shift`` applied to a solution (the NMPC's own state is restored)."""
    nw = nm.nw
    saved = (nm.w.copy(), nm.lam_x.copy(), nm.lam_g.copy())
    nm.w[:], nm.lam_x[:], nm.lam_g[:] = sol[:nw], sol[nw:2 * nw], sol[2 * nw:]
    nm.shift()
    out = np.concatenate([nm.w, nm.lam_x, nm.lam_g])
    nm.w[:], nm.lam_x[:], nm.lam_g[:] = saved
    return out


def _mpc_cases(f: MPCFunctions, lay: dict[str, int]) -> dict[str, Any]:
    """Fixed inputs and CasADi-VM outputs embedded in ``test_mpc.c``."""
    nm, N, o, g = f.nmpc, f.nmpc.N, f.nmpc.options, f.params.g
    sc = load_scenario("maneuver")
    t0 = 2.0
    t_nodes = t0 + o.dt * np.arange(N + 1)
    P, psi = sc.reference.evaluate(t_nodes)
    ref_P9 = P[:, 0:3, :].reshape(N + 1, 9)
    ref_psi2 = psi[:, 0:2]
    ref = reference_states(sc, t_nodes, g)
    x1 = ref[0] + np.array([0.5, 0.5, 0.5, 0.3, 0.3, 0.3, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1]) * wave(NX, 1.3, 0.7)
    p1 = nm.parameters(x1, ref, np.zeros(6))
    guess1 = _mpc_cold(x1, N, lay["nsol"])
    sol1 = _mpc_call(nm, guess1, p1)
    u1 = np.clip(sol1[NX:NX + NU], o.u_lower, o.u_upper)
    d_hat = np.array([0.3, -0.2, 0.4, 0.05, -0.04, 0.02]) * (1.0 + 0.5 * wave(6, 0.9, 0.3))
    x2 = np.array(nm.F(x1, u1, np.zeros(6))).ravel() + 0.01 * wave(NX, 0.7, 1.1)
    ref2 = reference_states(sc, t_nodes + o.dt, g)
    warm2 = _mpc_shift(nm, sol1)
    guess2 = warm2.copy()
    guess2[0:NX] = x2
    sol2 = _mpc_call(nm, guess2, nm.parameters(x2, ref2, d_hat))
    obs = PredictionErrorObserver(nm.F, o.observer_gain)
    obs.d_hat = d_hat.copy()
    obs.record(x1, u1)
    d_next = obs.update(x2)
    xd, G = f.dob(x1, u1, d_hat)
    if not np.allclose(np.array(G)[list(_DOB_ROWS), :], np.array(obs.fn(x1, u1, d_hat)[1])[list(_DOB_ROWS), :],
                       rtol=1e-14, atol=1e-14):
        raise CodegenError("mpc_dob disagrees with heli_sym.control.mpc.observer.PredictionErrorObserver")
    trim = _mpc_call(nm, np.zeros(lay["nsol"]), np.zeros(lay["np"]))
    for arr in (sol1, sol2, d_next, trim, ref):
        if not np.all(np.isfinite(arr)):
            raise CodegenError("a reference value of the NMPC C test is not finite")
    return {
        "t0": c_double(t0), "ref_P9": c_rows(ref_P9, " " * 4), "ref_psi2": c_rows(ref_psi2, " " * 4),
        "ref1": c_array(ref.ravel(), " " * 4), "ref2": c_array(ref2.ravel(), " " * 4),
        "x1": c_array(x1, " " * 4), "x2": c_array(x2, " " * 4), "d_hat": c_array(d_hat, " " * 4),
        "sol1": c_array(sol1, " " * 4), "sol2": c_array(sol2, " " * 4), "u1": c_array(u1),
        "u2": c_array(np.clip(sol2[NX:NX + NU], o.u_lower, o.u_upper)), "d_next": c_array(d_next, " " * 4),
        "trim_u_max": float(np.max(np.abs(trim[NX:NX + NU]))),
    }



def render_mpc(gains: Any = None, options: Any = None) -> dict[str, bytes]:
    """The files of the NMPC export (``codegen/mpc/``) as ``{file name: bytes}``.

    Parameters
    ----------
    gains : GainSet, str or path, optional
        Only its helicopter parameters are used.
    options : MPCOptions or dict, optional
        NMPC settings; the default :class:`heli_sym.control.mpc.options.MPCOptions` when omitted.

    Returns
    -------
    dict of str to bytes

    Raises
    ------
    ConfigError
        Invalid options.
    CodegenError
        The generated solver broke an assumption of the wrapper.
    """
    f = mpc_functions(gains, options)
    o = f.nmpc.options
    lay = _mpc_layout(f)
    solver = f.solver.name()
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", solver):
        raise CodegenError(f"solver name {solver!r} is not a C identifier")
    if f.nlpsol:
        gen = generate_c("mpc_gen", [f.solver, f.dob], memory_pool=(solver,))
        if not re.search(r"^static struct casadi_sqpmethod_data casadi_f\d+_mem\[CASADI_MAX_NUM_THREADS\];$",
                         gen.source, re.M):
            raise CodegenError(f"{solver}: the memory pool of the generated solver changed (CasADi {ca.__version__}); "
                               "review the thread-safety statement")
    else:
        # no memory pool allowed: generate_c rejects any memory object or mutable static data, which is what
        # the README's reentrancy statement rests on (qrqp's data lives in the caller's work arrays)
        gen = generate_c("mpc_gen", [f.solver, f.fg, f.dob])
    plant_gen = generate_c("mpc_plant_gen", [f.plant, f.rk4])

    sz = max_sizes(gen)
    uses_malloc = bool(_MALLOC.search(gen.source) or _MALLOC.search(plant_gen.source))
    uses_printf = bool(_PRINTF.search(gen.source))
    if uses_malloc:
        alloc_doc = ("The generated code calls malloc/calloc/realloc/free (found in the generated source at "
                     "export): it allocates dynamically.")
    else:
        alloc_doc = ("No dynamic allocation: the generated code contains no malloc, calloc, realloc or free "
                     "(checked at export)" + ("" if uses_printf else ", and prints nothing") + ".")
    hover, P0, psi0 = hover_example()
    work_doubles = sz["ARG"] + sz["RES"] + sz["IW"] + sz["W"] + lay["np"] + lay["nsol"] + 1 + lay["ng"]
    if f.nlpsol:
        work_doubles += lay["np"] + 2 * lay["nw"]  # lam_p, lbx, ubx
    work_bytes = 8 * work_doubles
    if o.mode == "rti":
        mode_doc = (f"Real-time iteration: one full SQP step per call (no line search), {_RTI_DOC[f.nmpc.kind]}; "
                    f"the first sample calls the solver {o.rti_warmup + 1} times (MPC_RTI_WARMUP = "
                    f"{o.rti_warmup} extra).")
    else:
        mode_doc = (f"SQP to convergence: up to {o.max_iter} iterations per call with line search "
                    f"(tol_pr {o.tol_pr:g}, tol_du {o.tol_du:g}).")
    gen_bytes = len(gen.source.encode())

    def vec(v: Any) -> str:
        return ", ".join(c_double(x) for x in v)

    ctx = {
        "version": __version__, "casadi_version": ca.__version__, "solver": solver, "warn": C_WARN,
        "c": "mpc", "C": "MPC", "name": "mpc", "nx": NX, "nu": NU, "sz": sz, **lay,
        "dt": c_double(o.dt), "horizon": c_double(o.horizon_s), "tf": f"{o.terminal_factor:g}",
        "rti": 1 if o.mode == "rti" else 0, "max_iter": 1 if o.mode == "rti" else int(o.max_iter),
        "warmup": int(o.rti_warmup), "obs_gain": c_double(o.observer_gain), "gravity": c_double(f.params.g),
        "u_lower": vec(o.u_lower), "u_upper": vec(o.u_upper), "q_pos": vec(o.Q_position),
        "q_vel": vec(o.Q_velocity), "q_att": vec(o.Q_attitude), "q_rate": vec(o.Q_rate), "r": vec(o.R),
        "mode_doc": mode_doc, "alloc_doc": alloc_doc, "work_kib": int(math.ceil(work_bytes / 1024)),
        "gen_kib": int(math.ceil(gen_bytes / 1024)), "gen_lines": gen.source.count("\n"),
        "fnames": [solver] + ([] if f.nlpsol else [f.fg.name()]) + [f.dob.name()],
        "nlpsol": f.nlpsol, "kind": f.nmpc.kind, "compile_doc": _COMPILE_DOC[f.nmpc.kind], "dob_rows": ", ".join(str(r) for r in _DOB_ROWS),
        "tol": c_double(MPC_TEST_TOL), "params_lines": params_lines(f.params),
        "duration": c_double(hover.duration), "h": c_double(H), "steps_per_sample": o.steps_per_sample,
        "x0": c_array(hover.x0, " " * 8), "ref_P9": c_array(P0[0:3].ravel(), " " * 8),
        "ref_psi2": c_array(psi0[0:2]),
    }
    cases = _mpc_cases(f, lay)
    ctx["cases"] = cases
    ctx["trim_u"] = f"{cases['trim_u_max']:.1e}" if cases["trim_u_max"] else "0"
    ctx["t0"] = cases["t0"]
    sim_ctx = dict(ctx, sz=max_sizes(plant_gen), fnames=[f.plant.name(), f.rk4.name()])
    files = {
        "mpc_gen.c": gen.source,
        "mpc_gen.h": gen.header,
        "mpc_plant_gen.c": plant_gen.source,
        "mpc_plant_gen.h": plant_gen.header,
        "mpc.h": render_template("mpc.h.j2", ctx),
        "mpc.c": render_template("mpc.c.j2", ctx),
        "mpc_sim.h": render_template("sim.h.j2", sim_ctx),
        "mpc_sim.c": render_template("sim.c.j2", sim_ctx),
        "main.c": render_template("mpc_main.c.j2", ctx),
        "test_mpc.c": render_template("mpc_test.c.j2", ctx),
        "Makefile": render_template("mpc_Makefile.j2", ctx),
        "README.md": render_template("mpc_README.md.j2", ctx),
        ".gitignore": render_template("gitignore.j2", ctx),
    }
    return {k: v.encode("utf-8") for k, v in sorted(files.items())}

