"""The NMPC's real-time iteration as one CasADi Function: linearise once, solve one structured QP.

One RTI step at the guess ``w`` (states and inputs, the layout of
:class:`heli_sym.control.mpc.solver.NMPC`) and the parameters ``p``:

* the linearisation, evaluated once: the multiple-shooting constraints
  ``g(w, p)`` (``X_0 - x_meas`` and ``X_{i+1} - F(X_i, U_i, d)``), their
  Jacobian ``J`` and the cost gradient ``grad f``; the Hessian is the constant
  Gauss-Newton one of the least-squares cost (diagonal ``2 Q``, ``2 R``,
  ``2 terminal_factor Q``), so the QP is convex whatever the multipliers;
* one QP in the step ``dw``::

      min  1/2 dw' H dw + grad f' dw
      s.t. J dw = -g,   lbx - w <= dw <= ubx - w     (input boxes only)

  warm-started with the multipliers of the previous sample (shifted by the caller);
* the full step ``w + dw`` and the QP multipliers are returned.

This is exactly what ``sqpmethod`` with ``max_iter = 1`` and no line search
computes, but ``sqpmethod`` evaluates the constraint Jacobian a second time at the
new point (for its convergence test) and carries the NLP machinery; here one
call is one Jacobian and one QP.  The signature is the NLP solver's where it
matters (inputs ``x0``, ``p``, ``lam_x0``, ``lam_g0``; outputs ``x``, ``lam_x``,
``lam_g``; the bounds are constants of the Function), so the call path on
preallocated buffers serves both.

QP solvers (``RTI_QP``):

* ``"qrqp-condensed"`` (the default): the states eliminated with the linearised
  dynamics (:func:`_condensed_step`), a dense QP in the ``N nu = 120`` input steps
  with box bounds only, solved by a primal-dual active set with one dense LDL'
  per iteration and qrqp as the exact fallback (:func:`_box_qp`); the state
  trajectory by forward simulation of the linear model, the dynamics multipliers
  by the adjoint recursion.  The same QP solution as ``"qrqp"`` (tests: 1e-9 on
  random warm starts with and without active bounds, identical closed loops).
* ``"qrqp"``: CasADi's active-set solver on the sparse KKT system; generates
  self-contained C.
* ``"hpipm"``: HPIPM's Riccati-based interior point on the OCP stage structure
  (``N``, ``nx = 12``, ``nu = 4``, ``ng = [12, 0, ...]``: the initial-state
  equality is stage 0's general constraint, rows reordered and the dynamics rows
  negated to HPIPM's ``x_{k+1} = A x_k + B u_k`` form inside the Function; the
  multipliers are mapped back to the NLP's layout).  Its generated C includes
  the HPIPM and BLASFEO headers and links their libraries, which the project's
  compile step does not do, so it is a CasADi VM choice only.

Measured (``rti_solver_comparison``, N = 30, 50 warm-started maneuver samples
interleaved, 2-core machine shared with other jobs, load average 5-6; before the
faster LDL' and product helpers of :mod:`heli_sym.c_runtime`, which brought the
condensed step's C/VM to 0.44-0.46 and its C step to 0.58-0.67 ms): condensed
step C 0.99 ms, VM 1.77 ms (C/VM 0.56), against qrqp C 1.49 ms, VM 2.32 ms and
sqpmethod C 2.49 ms in the same run; generated C 0.66 MB, 18.7 s of compiler CPU at
-O2 (the main MX function of ~1000 small products; qrqp's 4.6 s).  On one
maneuver sample (N = 5) the sparse qrqp step returned an iterate 0.05 rad outside
the input box without an error, where the condensed one is feasible and exact.
Earlier (``heli-sym bench``, same conditions): qrqp step C 1.38 ms, VM 2.24 ms;
sqpmethod C 2.72 ms, VM 10.8 ms; hpipm VM 6.2 ms.  Generated C: the qrqp step
0.65 MB, 4.8 s of compiler CPU at -O2; sqpmethod 4.9 MB, 43 s.  With warm starts
qrqp needs one active-set iteration on most samples, so the step is one sparse
KKT factorisation (the linearisation itself is 25 us in C).  HPIPM's C, built
by hand against CasADi's bundled libraries, took 47 ms per step and did not
reproduce the qrqp inputs.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from heli_sym.model.plant import NU, NX

__all__ = ["RTI_QP", "PDAS_ITERATIONS", "rti_step_function"]

#: QP solvers of the one-linearisation RTI step.
RTI_QP = ("qrqp", "qrqp-condensed", "hpipm")


def _interval_linearisation(F: ca.Function, W: Any, P: Any, N: int) -> tuple[Any, Any, Any]:
    """``(x_next, AB, Xn)``: ``F`` and ``[dF/dx, dF/du]`` at every interval of the guess, and ``X_1..X_N``.

    The interval Jacobian is one SX Function called ``N`` times (``map``), so the
    generated C holds one copy of it, not ``N`` inlined ones (the inlined SX
    Jacobian made a 3.4 MB file and 30 s of compiler CPU).  ``x_next`` and ``Xn`` are
    ``12 x N``, ``AB`` is ``12 x 16 N`` (``[A_0, B_0, A_1, B_1, ...]``).
    """
    blk = NX + NU
    x, u, d = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("d", 6)
    xn = F(x, u, d)
    lin = ca.Function("mpc_F_lin", [x, u, d], [xn, ca.jacobian(xn, ca.vertcat(x, u))], ["x", "u", "d"],
                      ["x_next", "jac_xu"])
    Xs = ca.horzcat(*[W[i * blk:i * blk + NX] for i in range(N)])
    Us = ca.horzcat(*[W[i * blk + NX:(i + 1) * blk] for i in range(N)])
    Xn = ca.horzcat(*[W[(i + 1) * blk:(i + 1) * blk + NX] for i in range(N)])
    d = P[P.numel() - 6:]
    x_next, AB = lin.map(N)(Xs, Us, ca.repmat(d, 1, N))
    return x_next, AB, Xn


def _linearised_constraints(F: ca.Function, W: Any, P: Any, N: int) -> tuple[Any, Any]:
    """``g(w, p)`` and its (sparse, banded) Jacobian in the NLP's layout (:func:`_interval_linearisation`)."""
    blk = NX + NU
    x_next, AB, Xn = _interval_linearisation(F, W, P, N)
    g = ca.vertcat(W[0:NX] - P[0:NX], ca.vec(Xn - x_next))
    nw = W.numel()
    rows = [ca.horzcat(ca.MX.eye(NX), ca.MX(NX, nw - NX))]
    for i in range(N):
        rows.append(ca.horzcat(ca.MX(NX, i * blk), -AB[:, i * blk:(i + 1) * blk], ca.MX.eye(NX),
                               ca.MX(NX, nw - (i + 1) * blk - NX)))
    return g, ca.vertcat(*rows)


#: Primal-dual active-set iterations of the condensed QP before qrqp takes over (:func:`_box_qp`).
PDAS_ITERATIONS = 10


def _box_qp(Hc: Any, gc: Any, lb: Any, ub: Any, lam0: Any, name: str) -> tuple[Any, Any]:
    """``(x, lam)`` of ``min 1/2 x' Hc x + gc' x``, ``lb <= x <= ub`` (``Hc`` dense, positive definite).

    Primal-dual active set (Hintermueller, Ito and Kunisch 2002), started from the
    active set the warm-start multipliers ``lam0`` name (``> 0``: upper bound, ``< 0``:
    lower bound, qrqp's sign convention ``Hc x + gc + lam = 0``).  One iteration fixes
    the active variables at their bounds, solves the free ones from the reduced
    system (one dense LDL' factorisation, ``casadi.solve(..., "ldl")``), sets the
    multipliers of the active ones from the gradient and takes the new active set
    ``{x > ub} u {at ub and lam > 0}`` (the same at the lower bounds); when it equals the
    old one the KKT conditions hold exactly and the iterate is the QP's solution.
    The iterations are chained through ``Switch`` Functions, so a converged iterate
    skips the rest (on the usual warm-started sample: one factorisation).  If
    :data:`PDAS_ITERATIONS` iterations do not settle the active set, qrqp solves the
    same QP from zero multipliers (from random warm-start multipliers qrqp was seen to
    stop on an infeasible iterate, and so was the sparse step's; from zero it did not):
    the result is exact either way.
    """
    n = Hc.shape[0]
    H, g, l, u = ca.MX.sym("H", n, n), ca.MX.sym("g", n), ca.MX.sym("lb", n), ca.MX.sym("ub", n)
    au, al, x, lam = ca.MX.sym("au", n), ca.MX.sym("al", n), ca.MX.sym("x", n), ca.MX.sym("lam", n)
    free = 1 - au - al
    xa = au * u + al * l
    M = H * ca.mtimes(free, free.T) + ca.diag(1 - free)
    xn = ca.solve(M, free * -(g + ca.mtimes(H, xa)) + xa, "ldl")
    ln = (1 - free) * -(ca.mtimes(H, xn) + g)
    nu_ = free * (xn > u) + au * (ln > 0)
    nl_ = free * (xn < l) + al * (ln < 0)
    done = ca.sum1(ca.fabs(nu_ - au) + ca.fabs(nl_ - al)) == 0
    args, names = [H, g, l, u, au, al, x, lam], ["H", "g", "lb", "ub", "au", "al", "x", "lam"]
    outs = ["au_next", "al_next", "x_next", "lam_next", "done"]
    it = ca.Function(f"{name}_pdas", args, [nu_, nl_, xn, ln, done], names, outs)
    keep = ca.Function(f"{name}_pdas_done", args, [au, al, x, lam, ca.MX(1, 1) + 1], names, outs)
    step = ca.Function.conditional(f"{name}_pdas_step", [it], keep)
    st = [lam0 > 0, lam0 < 0, ca.MX(n, 1), ca.MX(n, 1), ca.MX(1, 1)]
    for _ in range(PDAS_ITERATIONS):
        st = step(st[4], Hc, gc, lb, ub, *st[:4])
    opts = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False}
    qp = ca.conic(f"{name}_qp", "qrqp", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity(0, n)}, opts)
    hq, gq, lq, uq, l0 = (ca.MX.sym(k, s.sparsity()) for k, s in (("h", H), ("g", g), ("lb", l), ("ub", u),
                                                                    ("lam0", lam)))
    sol = qp(h=hq, g=gq, lbx=lq, ubx=uq, lam_x0=l0)
    xs, ls = ca.MX.sym("x", n), ca.MX.sym("lam", n)
    fallback = ca.Function(f"{name}_qrqp", [hq, gq, lq, uq, l0, xs, ls], [sol["x"], sol["lam_x"]])
    passed = ca.Function(f"{name}_pdas_sol", [hq, gq, lq, uq, l0, xs, ls], [xs, ls])
    finish = ca.Function.conditional(f"{name}_finish", [fallback], passed)
    return finish(st[4], Hc, gc, lb, ub, ca.MX(n, 1), st[2], st[3])


def _condensed_step(F: ca.Function, W: Any, P: Any, LX: Any, gf: Any, hess_diag: np.ndarray, lbx: np.ndarray,
                    ubx: np.ndarray, N: int, name: str) -> tuple[Any, Any, Any]:
    """``(dw, lam_x, lam_g)`` of the RTI QP solved in the inputs only (states eliminated, see module docstring).

    With the linearised dynamics ``dX_{k+1} = A_k dX_k + B_k dU_k + c_k`` (``c_k`` the
    defect ``F(X_k, U_k) - X_{k+1}``, ``dX_0 = x_meas - X_0``) the QP in ``dw`` is the
    dense box-constrained QP ``min 1/2 dU' Hc dU + gc' dU``, ``lbu - U <= dU <= ubu - U``, with

    * ``gc_j = gu_j + B_j' lam_{j+1}``: ``lam`` the costate of the free response
      (``dU = 0``), backwards ``lam_k = Hx_k dXf_k + gx_k + A_k' lam_{k+1}``;
    * ``Hc_jj = Hu_j + B_j' S_{j+1} B_j``, ``Hc_ij = B_i' S_{i+1} A_i ... A_{j+1} B_j`` (``i > j``),
      ``S_N = Hx_N``, ``S_k = Hx_k + A_k' S_{k+1} A_k``: one backward recursion for
      ``S`` and, per block row, the row vector ``B_i' S_{i+1}`` carried back through the
      ``A``'s (``O(N^2 nu nx^2)``; the state sensitivity matrix is never formed).

    The states follow by forward simulation of the linear model; the dynamics
    multipliers by the adjoint recursion of the KKT conditions of the sparse QP,
    ``mu_N = -(Hx_N dX_N + gx_N)``, ``mu_k = A_k' mu_{k+1} - Hx_k dX_k - gx_k``
    (``mu_0`` for ``X_0 = x_meas``); the state bounds are infinite, so their
    ``lam_x`` is zero.  The same unique QP solution as the sparse form.
    """
    blk = NX + NU
    x_next, AB, Xn = _interval_linearisation(F, W, P, N)
    A = [AB[:, k * blk:k * blk + NX] for k in range(N)]
    B = [AB[:, k * blk + NX:(k + 1) * blk] for k in range(N)]
    c = [x_next[:, k] - Xn[:, k] for k in range(N)]
    h = np.asarray(hess_diag, float)
    hx = [ca.DM(h[k * blk:k * blk + NX]) for k in range(N + 1)]
    hu = [ca.DM(h[k * blk + NX:(k + 1) * blk]) for k in range(N)]
    gx = [gf[k * blk:k * blk + NX] for k in range(N + 1)]
    gu = [gf[k * blk + NX:(k + 1) * blk] for k in range(N)]
    ui = [slice(k * blk + NX, (k + 1) * blk) for k in range(N)]
    e0 = P[0:NX] - W[0:NX]
    xf = [e0]  # free response of the linear model
    for k in range(N):
        xf.append(A[k] @ xf[k] + c[k])
    lam = [None] * (N + 1)
    lam[N] = hx[N] * xf[N] + gx[N]
    for k in range(N - 1, 0, -1):
        lam[k] = hx[k] * xf[k] + gx[k] + A[k].T @ lam[k + 1]
    gc = ca.vertcat(*[gu[j] + B[j].T @ lam[j + 1] for j in range(N)])
    S = [None] * (N + 1)
    S[N] = ca.diag(hx[N])
    for k in range(N - 1, 0, -1):
        S[k] = ca.diag(hx[k]) + A[k].T @ S[k + 1] @ A[k]
    Hb: list[list[Any]] = [[None] * N for _ in range(N)]
    for i in range(N):
        Y = B[i].T @ S[i + 1]
        Hb[i][i] = ca.diag(hu[i]) + Y @ B[i]
        for j in range(i - 1, -1, -1):
            Y = Y @ A[j + 1]
            Hb[i][j] = Y @ B[j]
            Hb[j][i] = Hb[i][j].T
    lbu = ca.vertcat(*[ca.DM(lbx[s]) - W[s] for s in ui])
    ubu = ca.vertcat(*[ca.DM(ubx[s]) - W[s] for s in ui])
    dU, lam_u = _box_qp(ca.densify(ca.blockcat(Hb)), gc, lbu, ubu, ca.vertcat(*[LX[s] for s in ui]), name)
    du = [dU[k * NU:(k + 1) * NU] for k in range(N)]
    dX = [e0]
    for k in range(N):
        dX.append(A[k] @ dX[k] + B[k] @ du[k] + c[k])
    mu = [None] * (N + 1)
    mu[N] = -(hx[N] * dX[N] + gx[N])
    for k in range(N - 1, -1, -1):
        mu[k] = A[k].T @ mu[k + 1] - hx[k] * dX[k] - gx[k]
    zero = ca.MX(NX, 1)
    dw, lam_x = [], []
    for k in range(N):
        dw += [dX[k], du[k]]
        lam_x += [zero, lam_u[k * NU:(k + 1) * NU]]
    return ca.vertcat(*dw, dX[N]), ca.vertcat(*lam_x, zero), ca.vertcat(*mu)


def rti_step_function(nlp: dict[str, Any], F: ca.Function, hess_diag: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, N: int,
                      name: str, qp: str = "qrqp") -> ca.Function:
    """``step(x0, p, lam_x0, lam_g0) -> (x, lam_x, lam_g)``: one RTI step (see module docstring).

    Parameters
    ----------
    nlp : dict
        ``{"x", "p", "f", "g"}`` SX expressions of the multiple-shooting NLP, constraints
        ordered ``[X_0 - x_meas, dyn_0, ..., dyn_{N-1}]`` (blocks of 12); its cost gives the gradient,
        its constraints are rebuilt from ``F`` in that order.
    F : casadi.Function
        ``F(x, u, d) -> x_next``, one shooting interval (:func:`heli_sym.control.mpc.solver.discrete_model`);
        ``p = [x_meas, X_r, d]``.
    hess_diag : numpy.ndarray
        Diagonal of the Gauss-Newton Hessian of the cost (``nw``).
    lbx, ubx : numpy.ndarray
        Bounds on the decision variables (``nw``; infinite on the states).
    N : int
        Shooting intervals.
    name : str
        Name of the Function (and of its generated C symbol).
    qp : {"qrqp", "qrqp-condensed", "hpipm"}
        The QP solver: qrqp on the sparse KKT system, qrqp on the condensed (input-only,
        dense, box-constrained) QP, or hpipm on the stage structure.

    Returns
    -------
    casadi.Function
        MX Function around the mapped interval Jacobian, the cost gradient and one ``casadi.conic``
        (``lam_g0`` is not used by the condensed form: its QP has no equality constraints).

    Raises
    ------
    ValueError
        ``qp`` is not one of :data:`RTI_QP`.
    """
    if qp not in RTI_QP:
        raise ValueError(f"RTI QP solver: choose one of {', '.join(RTI_QP)}, got {qp!r}")
    w, p, f = nlp["x"], nlp["p"], nlp["f"]
    nw, ng = w.numel(), (N + 1) * NX
    W, P = ca.MX.sym("x0", nw), ca.MX.sym("p", p.numel())
    LX, LG = ca.MX.sym("lam_x0", nw), ca.MX.sym("lam_g0", ng)
    gf = ca.Function(f"{name}_grad", [w, p], [ca.gradient(f, w)], ["w", "p"], ["grad_f"])(W, P)
    if qp == "qrqp-condensed":
        dw, lam_x, lam_g = _condensed_step(F, W, P, LX, gf, hess_diag, lbx, ubx, N, name)
        return ca.Function(name, [W, P, LX, LG], [W + dw, ca.densify(lam_x), lam_g], ["x0", "p", "lam_x0", "lam_g0"],
                           ["x", "lam_x", "lam_g"])
    gv, Jv = _linearised_constraints(F, W, P, N)
    H = ca.DM(ca.Sparsity.diag(nw), np.asarray(hess_diag, float))
    if qp == "qrqp":
        opts: dict[str, Any] = {"print_iter": False, "print_header": False, "print_info": False,
                                "error_on_fail": False}
        solver = ca.conic(f"{name}_qp", qp, {"h": H.sparsity(), "a": Jv.sparsity()}, opts)
        sol = solver(h=H, g=gf, a=Jv, lba=-gv, uba=-gv, lbx=ca.DM(lbx) - W, ubx=ca.DM(ubx) - W, lam_x0=LX,
                     lam_a0=LG)
        lam_g = sol["lam_a"]
    else:
        # HPIPM's row order: stage 0's dynamics, stage 0's general constraints (X_0 = x_meas), then stages 1..N-1;
        # dynamics rows negated (F(X_i, U_i) - X_{i+1}: the -I block HPIPM expects)
        perm = list(range(NX, 2 * NX)) + list(range(NX)) + list(range(2 * NX, ng))
        sign = -np.ones(ng)
        sign[NX:2 * NX] = 1.0
        S = ca.DM(sign)
        a_sp = (ca.diag(S) @ ca.DM(Jv.sparsity(), 1)[perm, :]).sparsity()
        opts = {"N": N, "nx": [NX] * (N + 1), "nu": [NU] * N + [0], "ng": [NX] + [0] * N, "error_on_fail": False}
        solver = ca.conic(f"{name}_qp", qp, {"h": H.sparsity(), "a": a_sp}, opts)
        b = -S * gv[perm]
        sol = solver(h=H, g=gf, a=ca.diag(S) @ Jv[perm, :], lba=b, uba=b, lbx=ca.DM(lbx) - W, ubx=ca.DM(ubx) - W,
                     lam_x0=LX, lam_a0=S * LG[perm])
        lam_g = (S * sol["lam_a"])[np.argsort(perm).tolist()]
    return ca.Function(name, [W, P, LX, LG], [W + sol["x"], sol["lam_x"], lam_g], ["x0", "p", "lam_x0", "lam_g0"],
                       ["x", "lam_x", "lam_g"])
