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

* ``"qrqp"``: CasADi's active-set solver on the sparse KKT system; generates
  self-contained C.
* ``"hpipm"``: HPIPM's Riccati-based interior point on the OCP stage structure
  (``N``, ``nx = 12``, ``nu = 4``, ``ng = [12, 0, ...]``: the initial-state
  equality is stage 0's general constraint, rows reordered and the dynamics rows
  negated to HPIPM's ``x_{k+1} = A x_k + B u_k`` form inside the Function; the
  multipliers are mapped back to the NLP's layout).  Its generated C includes
  the HPIPM and BLASFEO headers and links their libraries, which the project's
  compile step does not do, so it is a CasADi VM choice only.

Measured (``heli-sym bench``, N = 30, the same warm-started maneuver samples
interleaved, 2-core machine under load): qrqp step C 1.38 ms, VM 2.24 ms;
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

__all__ = ["RTI_QP", "rti_step_function"]

#: QP solvers of the one-linearisation RTI step.
RTI_QP = ("qrqp", "hpipm")


def _linearised_constraints(F: ca.Function, W: Any, P: Any, N: int) -> tuple[Any, Any]:
    """``g(w, p)`` and its Jacobian from one interval's Jacobian Function mapped over the horizon.

    The interval Jacobian ``[dF/dx, dF/du]`` is one SX Function called ``N`` times
    (``map``), so the generated C holds one copy of it, not ``N`` inlined ones (the
    inlined SX Jacobian made a 3.4 MB file and 30 s of compiler CPU).
    """
    blk = NX + NU
    x, u, d = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("d", 6)
    xn = F(x, u, d)
    lin = ca.Function("mpc_F_lin", [x, u, d], [xn, ca.jacobian(xn, ca.vertcat(x, u))], ["x", "u", "d"],
                      ["x_next", "jac_xu"])
    Xs = ca.horzcat(*[W[i * blk:i * blk + NX] for i in range(N)])
    Us = ca.horzcat(*[W[i * blk + NX:(i + 1) * blk] for i in range(N)])
    Xn = ca.horzcat(*[W[(i + 1) * blk:(i + 1) * blk + NX] for i in range(N)])
    x0, d = P[0:NX], P[P.numel() - 6:]
    x_next, AB = lin.map(N)(Xs, Us, ca.repmat(d, 1, N))
    g = ca.vertcat(W[0:NX] - x0, ca.vec(Xn - x_next))
    nw = W.numel()
    rows = [ca.horzcat(ca.MX.eye(NX), ca.MX(NX, nw - NX))]
    for i in range(N):
        rows.append(ca.horzcat(ca.MX(NX, i * blk), -AB[:, i * blk:(i + 1) * blk], ca.MX.eye(NX),
                               ca.MX(NX, nw - (i + 1) * blk - NX)))
    return g, ca.vertcat(*rows)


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
    qp : {"qrqp", "hpipm"}
        The QP solver.

    Returns
    -------
    casadi.Function
        MX Function around the mapped interval Jacobian, the cost gradient and one ``casadi.conic``.

    Raises
    ------
    ValueError
        ``qp`` is not one of :data:`RTI_QP`.
    """
    if qp not in RTI_QP:
        raise ValueError(f"RTI QP solver: choose one of {', '.join(RTI_QP)}, got {qp!r}")
    w, p, f = nlp["x"], nlp["p"], nlp["f"]
    nw, ng, blk = w.numel(), (N + 1) * NX, NX + NU
    W, P = ca.MX.sym("x0", nw), ca.MX.sym("p", p.numel())
    LX, LG = ca.MX.sym("lam_x0", nw), ca.MX.sym("lam_g0", ng)
    gv, Jv = _linearised_constraints(F, W, P, N)
    gf = ca.Function(f"{name}_grad", [w, p], [ca.gradient(f, w)], ["w", "p"], ["grad_f"])(W, P)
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
