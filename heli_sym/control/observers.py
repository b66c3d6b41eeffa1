"""Finite-time disturbance observers (FTDO), eq. (10)-(25), as CasADi expressions.

The observers are Levant's robust exact differentiators in recursive form,
applied per axis (component-wise ``|.|^a sign(.)``; the paper's ``||.||`` in
eq. (11), (13), (15), (19) is read per component, as one observer per axis).

Each observer is given by its *continuous* right-hand side
(:func:`ftdo_rhs`); the simulation advances it with explicit Euler at the
controller step (:func:`euler_step`), the project's default discretisation.

``[ftdo] discretization = "implicit"`` advances the first-order (super-twisting)
observers of d_2 and d_3 by backward Euler instead (:func:`implicit_first_order_step`):
the correction terms are evaluated at the *new* error ``e+ = z_0+ - f`` and the
discontinuous ``sign`` is the set-valued ``Sign`` (a projection onto [-1, 1]), as in
Acary and Brogliato (2010) for sliding-mode control and Seeber (2024, arXiv
2404.02770) for Levant's differentiator. For one scalar channel the implicit
equation ``e+ + a |e+|^(1/2) sign(e+) + b s = w``, ``s in Sign(e+)``, has a closed
form (a quadratic in ``|e+|^(1/2)``), so the step is a branch-free CasADi
expression that code-generates to allocation-free C of fixed cost.

The third-order d_1 observer is advanced implicitly by :func:`implicit_step`. The
recursive form (eq. 11-17) is algebraically the non-recursive one,
``z_i' = z_{i+1} - lt_i L^((i+1)/(n+1)) sig(z_0 - f, (n-i)/(n+1))`` with
``lt_0 = lambda_0``, ``lt_i = lambda_i lt_{i-1}^((n-i)/(n-i+1))``
(:func:`nonrecursive_gains`): every correction is a function of the one scalar
error ``e = z_0 - f``. Backward Euler then reduces, per axis, to the scalar
monotone inclusion ``e + sum_i h^(i+1) c_i sig(e, (n-i)/(n+1)) + h^(n+1) c_n s = w``,
``s in Sign(e)`` (the non-recursive implicit discretisation discussed by Seeber,
2024, arXiv 2404.02770, whose implicit equation is scalar). In ``rho = |e|^(1/(n+1))``
it is a polynomial with positive coefficients, solved by a fixed number
(:data:`NEWTON_ITERATIONS`) of Newton steps from an upper bound within a factor 4
of the root (monotone convergence: the polynomial is increasing and convex).
The estimates the law reads are not the outputs ``v_i`` at the implicit solution,
whose ``sig(e, 1/4)`` turns round-off in ``e`` into chattering, but
:func:`implicit_outputs`: linear combinations of the new states, exact on
polynomials of degree n (Newton's backward-difference formula).

``[ftdo] discretization = "livne-levant"`` is the explicit discretisation of Livne and
Levant (2014, "Proper discretization of homogeneous differentiators", Automatica 50(8),
2007-2014; also Levant and Livne 2019, Eur. J. Control) (:func:`livne_levant_step`): the
explicit Euler step with the sample f(t_k), plus the Taylor terms
``sum_{s=2}^{n-i} h^s / s! z_{i+s}`` on each state, so that ``z_i(t_k + h)`` is the
Taylor polynomial of order n - i of the estimated signal. It keeps Levant's
asymptotic accuracies ``|z_i - f^(i)| ~ h^(n+1-i)`` that plain explicit Euler loses for
the derivatives (z_i then carries a ``h f^(i+1) / 2`` forward-difference bias). For a
first-order observer (n = 1) there is no Taylor term: it *is* explicit Euler.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any, Sequence

import casadi as ca

__all__ = ["NEWTON_ITERATIONS", "sig", "ftdo_outputs", "ftdo_rhs", "euler_step", "livne_levant_step",
           "implicit_first_order_step",
           "implicit_first_order_residual", "nonrecursive_gains", "implicit_step", "implicit_outputs",
           "implicit_residual",
           "ftdo_function"]

#: Newton iterations of :func:`implicit_step` (fixed, so the C has a bounded cost; tests check the residual).
NEWTON_ITERATIONS = 8


def sig(e: Any, a: float) -> Any:
    """``|e|^a sign(e)`` element-wise (0 at e = 0 for a > 0).

    The observers' exponents 1/4, 1/2 and 3/4 are taken by square roots
    (``|e|^(3/4) = sqrt(|e|) sqrt(sqrt(|e|))``), the same number to rounding: in
    the compiled step a ``pow`` costs several square roots, and the three
    third-order FTDOs take one ``|e|^(3/4)`` each per sample.
    """
    return _root_power(ca.fabs(e), a, ca.sqrt) * ca.sign(e)


def _root_power(r: Any, a: Any, sqrt: Any) -> Any:
    """``r^a`` for ``r >= 0``, by square roots when ``a`` is the number 1/4, 1/2 or 3/4.

    Parameters
    ----------
    r : expression or array
        Non-negative base.
    a : float or expression
        Exponent; a symbolic one (a gain) is always ``r ** a``.
    sqrt : callable
        The square root of ``r``'s kind (``casadi.sqrt``, ``numpy.sqrt``).

    Returns
    -------
    expression or array
    """
    if isinstance(a, (int, float)):
        if a == 0.5:
            return sqrt(r)
        if a == 0.25:
            return sqrt(sqrt(r))
        if a == 0.75:
            s = sqrt(r)
            return s * sqrt(s)
    return r ** a


def ftdo_outputs(z: Sequence[Any], f: Any, lambdas: Sequence[Any], L: Any) -> list[Any]:
    """The v_i of an order-n FTDO (n = len(z) - 1), eq. (11)-(17) / (19)-(21) / (23)-(25).

    Parameters
    ----------
    z : sequence of n+1 expressions
        Observer states z_0 .. z_n (each a vector of the observed axes).
    f : expression
        Measured state that z_0 estimates (xi_2, xi_4 or xi_6).
    lambdas : sequence of n+1 gains
        lambda_0 .. lambda_n.
    L : gain
        Lipschitz constant.

    Returns
    -------
    list
        v_0 .. v_n, with ``v_i = -lambda_i L^(1/(n-i+1)) sig(z_i - v_{i-1}, (n-i)/(n-i+1)) + z_{i+1}``
        (``v_{-1} = f``) and the last without ``z_{n+1}``.
    """
    n = len(z) - 1
    if len(lambdas) != n + 1:
        raise ValueError(f"order-{n} FTDO needs {n + 1} lambdas, got {len(lambdas)}")
    v: list[Any] = []
    prev = f
    for i in range(n + 1):
        k = n - i + 1
        vi = -lambdas[i] * L ** (1.0 / k) * (sig(z[i] - prev, (k - 1) / k) if k > 1 else ca.sign(z[i] - prev))
        if i < n:
            vi = vi + z[i + 1]
        v.append(vi)
        prev = vi
    return v


def ftdo_rhs(z: Sequence[Any], f: Any, drift: Any, lambdas: Sequence[Any], L: Any) -> tuple[list[Any], list[Any]]:
    """Continuous FTDO: ``z_0' = v_0 + drift``, ``z_i' = v_i`` (i >= 1).

    Returns
    -------
    (z_dot, v) : lists of expressions
    """
    v = ftdo_outputs(z, f, lambdas, L)
    z_dot = [v[0] + drift] + v[1:]
    return z_dot, v


def euler_step(z: Sequence[Any], z_dot: Sequence[Any], h: float) -> list[Any]:
    """Explicit Euler: ``z + h z_dot`` entry by entry."""
    return [zi + h * zd for zi, zd in zip(z, z_dot)]


def livne_levant_step(z: Sequence[Any], z_dot: Sequence[Any], h: float) -> list[Any]:
    """The Livne-Levant (2014) step: explicit Euler plus the Taylor terms of the higher states.

    ``z_i+ = z_i + h z_i' + sum_{s=2}^{n-i} h^s / s! z_{i+s}`` (n = len(z) - 1), with ``z_i'``
    the continuous right-hand side at the current sample (:func:`ftdo_rhs`, which already holds
    ``h z_{i+1}``). For n = 1 this is :func:`euler_step`.

    Parameters
    ----------
    z : sequence of n+1 expressions
        The states z_0 .. z_n at the current sample.
    z_dot : sequence of n+1 expressions
        Their right-hand sides at the current sample.
    h : float
        Sample time [s].

    Returns
    -------
    list
        The states at the next sample.
    """
    n = len(z) - 1
    out = []
    for i, (zi, zd) in enumerate(zip(z, z_dot)):
        nxt = zi + h * zd
        fact = 1.0
        for s_ in range(2, n - i + 1):
            fact *= s_
            nxt = nxt + (h ** s_ / fact) * z[i + s_]
        out.append(nxt)
    return out


def implicit_first_order_step(z0: Any, z1: Any, f: Any, drift: Any, lam0: Any, lam1: Any, L: Any,
                              h: float) -> tuple[Any, Any, Any]:
    """One backward-Euler step of the first-order FTDO, solved exactly (element-wise).

    The continuous observer is ``z_0' = -lam0 L^(1/2) sig(z_0 - f, 1/2) + z_1 + drift``,
    ``z_1' = -lam1 L sign(z_0 - f)``. Backward Euler with the corrections at the new
    error ``e = z_0+ - f`` and ``sign`` replaced by its set-valued version gives::

        e + a sig(e, 1/2) + b s = w,   s in Sign(e),
        w = z_0 - f + h (z_1 + drift),   a = h lam0 L^(1/2),   b = h^2 lam1 L.

    If ``|w| <= b`` the solution is ``e = 0``, ``s = w / b`` (the projection of
    ``w / b`` onto [-1, 1]); otherwise ``s = sign(w)`` and ``r = |e|^(1/2)`` solves
    ``r^2 + a r = |w| - b``, i.e. ``r = 2 m / (a + sqrt(a^2 + 4 m))`` with
    ``m = max(|w| - b, 0)`` (the cancellation-free root). Then ``z_0+ = f + e`` and
    ``z_1+ = z_1 - h lam1 L s``: the estimate moves by at most ``h lam1 L`` and by
    less once the error is inside the band, so it does not chatter.

    Parameters
    ----------
    z0, z1 : casadi.SX
        The observer states at the current sample (one entry per axis).
    f : casadi.SX
        The measured signal z_0 estimates (xi_4 or xi_6).
    drift : casadi.SX
        The known part of f's derivative (nominal P^(4) or psi_ddot), held over the step.
    lam0, lam1 : casadi.SX or float
        lambda_0, lambda_1 (> 0).
    L : casadi.SX or float
        Lipschitz constant (> 0).
    h : float
        Sample time [s].

    Returns
    -------
    (z0_next, z1_next, s) : casadi.SX
        The new states and the selected element of ``Sign(e+)``.
    """
    w = z0 - f + h * (z1 + drift)
    a = h * lam0 * ca.sqrt(L)
    b = h * h * lam1 * L
    aw = ca.fabs(w)
    m = ca.fmax(aw - b, 0)
    r = 2 * m / ca.fmax(a + ca.sqrt(a * a + 4 * m), 1e-300)
    e = ca.sign(w) * r * r
    s = w / ca.fmax(ca.fmax(aw, b), 1e-300)
    return f + e, z1 - h * lam1 * L * s, s


def implicit_first_order_residual(z0: Any, z1: Any, f: Any, drift: Any, lam0: Any, lam1: Any, L: Any,
                                  h: float, z0_next: Any, s: Any) -> tuple[Any, Any]:
    """How far a step ``(z0_next, s)`` is from solving the implicit equation.

    Parameters
    ----------
    z0, z1, f, drift, lam0, lam1, L : casadi.SX, numpy arrays or floats
        As for :func:`implicit_first_order_step`.
    h : float
        Sample time [s].
    z0_next, s : same kind
        The step's new z_0 and selected ``Sign`` element.

    Returns
    -------
    (residual, sign_violation)
        ``e + a sig(e, 1/2) + b s - w`` and how far ``s`` is outside ``Sign(e)``
        (``|s - sign(e)|`` where e != 0, ``max(|s| - 1, 0)`` where e = 0); both 0 for an exact step.
    """
    e = z0_next - f
    w = z0 - f + h * (z1 + drift)
    a = h * lam0 * ca.sqrt(L)
    b = h * h * lam1 * L
    res = e + a * sig(e, 0.5) + b * s - w
    viol = ca.if_else(e != 0, ca.fabs(s - ca.sign(e)), ca.fmax(ca.fabs(s) - 1, 0))
    return res, viol


def nonrecursive_gains(lambdas: Sequence[Any], L: Any) -> list[Any]:
    """Coefficients ``c_i`` of the non-recursive form equivalent to the recursive FTDO (eq. 11-17).

    ``v_i = z_{i+1} - c_i sig(z_0 - f, (n-i)/(n+1))`` (``v_n = -c_n sign(z_0 - f)``) holds
    identically, with ``c_i = lt_i L^((i+1)/(n+1))``, ``lt_0 = lambda_0`` and
    ``lt_i = lambda_i lt_{i-1}^((n-i)/(n-i+1))``.

    Parameters
    ----------
    lambdas : sequence of n+1 gains
        lambda_0 .. lambda_n of the recursive form.
    L : gain
        Lipschitz constant.

    Returns
    -------
    list
        c_0 .. c_n.
    """
    n = len(lambdas) - 1
    lt = [lambdas[0]]
    for i in range(1, n + 1):
        lt.append(lambdas[i] * lt[-1] ** ((n - i) / (n - i + 1)))
    return [lt[i] * L ** ((i + 1) / (n + 1)) for i in range(n + 1)]


def implicit_step(z: Sequence[Any], f: Any, drift: Any, lambdas: Sequence[Any], L: Any, h: float,
                  iterations: int = NEWTON_ITERATIONS) -> tuple[list[Any], list[Any], Any]:
    """One backward-Euler step of an order-n FTDO (n >= 1), element-wise, fixed cost.

    With ``c_i`` from :func:`nonrecursive_gains` and the new error ``e = z_0+ - f``::

        z_i+ = z_i + h (z_{i+1}+ - c_i sig(e, (n-i)/(n+1))),   z_n+ = z_n - h c_n s,   s in Sign(e),

    (``z_0`` also gains ``h drift``). Eliminating the states gives the scalar inclusion
    ``e + sum_{i<n} a_i sig(e, (n-i)/(n+1)) + b s = w`` with ``a_i = h^(i+1) c_i``,
    ``b = h^(n+1) c_n`` and ``w = sum_j h^j z_j + h drift - f``. If ``|w| <= b``:
    ``e = 0``, ``s = w / b``. Else ``s = sign(w)``, and ``rho = |e|^(1/(n+1)) > 0`` solves
    ``p(rho) = rho^(n+1) + sum_i a_i rho^(n-i) = |w| - b``; ``p`` is increasing and convex on
    rho >= 0, so Newton from the smallest of the one-term bounds (each term alone equal
    to ``|w| - b``; within a factor 4 of the root) decreases monotonically to it.

    Parameters
    ----------
    z : sequence of n+1 casadi.SX
        The states z_0 .. z_n at the current sample (one entry per axis).
    f : casadi.SX
        The new sample of the signal z_0 estimates.
    drift : casadi.SX or float
        Known part of f's derivative, held over the step.
    lambdas : sequence of n+1 gains
        lambda_0 .. lambda_n (recursive form, > 0).
    L : gain
        Lipschitz constant (> 0).
    h : float
        Sample time [s].
    iterations : int, default NEWTON_ITERATIONS
        Newton steps (unrolled; the cost per step is fixed).

    Returns
    -------
    (z_next, v, s)
        The new states, the outputs ``v_i = z_{i+1}+ - c_i sig(e, (n-i)/(n+1))`` (``v_n = -c_n s``;
        the paper's v_i evaluated at the implicit solution, ``(z_i+ - z_i)/h`` for i >= 1; the CSMC law
        reads :func:`implicit_outputs` of ``z_next`` instead), and the selected element of ``Sign(e)``.
    """
    n = len(z) - 1
    c = nonrecursive_gains(lambdas, L)
    a = [h ** (i + 1) * c[i] for i in range(n)]
    b = h ** (n + 1) * c[n]
    w = sum(h ** j * z[j] for j in range(n + 1)) + h * drift - f
    aw = ca.fabs(w)
    m = ca.fmax(aw - b, 0)
    rho = m ** (1.0 / (n + 1))
    for i in range(n):
        rho = ca.fmin(rho, (m / a[i]) ** (1.0 / (n - i)))
    for _ in range(iterations):
        p = rho ** (n + 1) + sum(a[i] * rho ** (n - i) for i in range(n)) - m
        dp = (n + 1) * rho ** n + sum((n - i) * a[i] * rho ** (n - i - 1) for i in range(n))
        rho = ca.fmax(rho - p / dp, 0)
    sw = ca.sign(w)
    s = w / ca.fmax(ca.fmax(aw, b), 1e-300)
    corr = [c[i] * sw * rho ** (n - i) for i in range(n)]  # c_i sig(e, (n-i)/(n+1))
    zn = [None] * (n + 1)
    zn[n] = z[n] - h * c[n] * s
    for i in range(n - 1, 0, -1):
        zn[i] = z[i] + h * (zn[i + 1] - corr[i])
    zn[0] = f + sw * rho ** (n + 1)
    v = [zn[i + 1] - corr[i] for i in range(n)] + [-c[n] * s]
    return zn, v, s


def _log_series_powers(n: int) -> list[list[Fraction]]:
    """Coefficients of ``(-ln(1 - x))^i`` up to ``x^n``, i = 0..n (exact fractions)."""
    base = [Fraction(0)] + [Fraction(1, k) for k in range(1, n + 1)]  # -ln(1 - x) = x + x^2/2 + x^3/3 + ...
    powers = [[Fraction(1)] + [Fraction(0)] * n]
    for _ in range(n):
        prev = powers[-1]
        powers.append([sum((prev[a] * base[m - a] for a in range(m + 1)), Fraction(0)) for m in range(n + 1)])
    return powers


def implicit_outputs(z_next: Sequence[Any], h: float) -> list[Any]:
    """The derivative estimates of an implicit step: linear combinations of its new states, exact on degree n.

    In the implicit step's sliding mode (``e = 0``) the states are backward differences of
    the signal, ``z_j+ = nabla^j f_k / h^j`` (each state is the previous one's backward
    difference quotient, :func:`implicit_step`), so ``z_j+`` itself lags ``f^(j)(t_k)`` by
    ``O(h)``.  Newton's backward-difference formula ``h D = -ln(1 - nabla)`` turns them
    into the derivatives at ``t_k``::

        y_i = sum_{j=i}^{n} b_ij h^(j-i) z_j+,   b_ij = [x^j] (-ln(1 - x))^i,

    (``y_1 = z_1 + h/2 z_2 + h^2/3 z_3``, ``y_2 = z_2 + h z_3``, ``y_3 = z_3`` for n = 3), exact
    for a polynomial of degree n and accurate to ``O(h^(n+1-i))`` otherwise: Levant's
    asymptotic orders.  Being combinations of the states, the outputs carry no
    ``sig(e, (n-i)/(n+1))`` term, whose small exponents (1/4 for n = 3) turn the step's
    round-off in ``e`` into chattering; this is the construction Seeber (2024, arXiv
    2404.02770) names in his abstract ("the differentiator's outputs as appropriately
    designed linear combinations of its state variables"); its coefficients here are
    derived from exactness on polynomials, not copied from that paper.

    Parameters
    ----------
    z_next : sequence of n+1 casadi.SX
        The new states of :func:`implicit_step` (or of the first-order step, n = 1).
    h : float
        Sample time [s].

    Returns
    -------
    list
        y_0 .. y_n (``y_0 = z_0+``, ``y_n = z_n+``).
    """
    n = len(z_next) - 1
    b = _log_series_powers(n)
    return [sum(float(b[i][j]) * h ** (j - i) * z_next[j] for j in range(i, n + 1)) for i in range(n + 1)]


def implicit_residual(z: Sequence[Any], f: Any, drift: Any, lambdas: Sequence[Any], L: Any, h: float,
                      z_next: Sequence[Any], s: Any) -> tuple[list[Any], Any]:
    """How far a step ``(z_next, s)`` is from solving the backward-Euler equations of :func:`implicit_step`.

    Parameters
    ----------
    z, f, drift, lambdas, L : casadi.SX or floats
        As for :func:`implicit_step`.
    h : float
        Sample time [s].
    z_next : sequence of casadi.SX
        The step's new states.
    s : casadi.SX
        The selected ``Sign`` element.

    Returns
    -------
    (residuals, sign_violation)
        Per state ``z_i+ - z_i - h (z_{i+1}+ [+ drift] - c_i sig(e, .))`` (last ``z_n+ - z_n + h c_n s``),
        and how far ``s`` is outside ``Sign(e)``; all 0 for an exact step.
    """
    n = len(z) - 1
    c = nonrecursive_gains(lambdas, L)
    e = z_next[0] - f
    res = []
    for i in range(n):
        rhs = z_next[i + 1] - c[i] * sig(e, (n - i) / (n + 1)) + (drift if i == 0 else 0)
        res.append(z_next[i] - z[i] - h * rhs)
    res.append(z_next[n] - z[n] + h * c[n] * s)
    viol = ca.if_else(e != 0, ca.fabs(s - ca.sign(e)), ca.fmax(ca.fabs(s) - 1, 0))
    return res, viol


def ftdo_function(order: int, n_axes: int, name: str = "ftdo") -> ca.Function:
    """CasADi Function of one FTDO's continuous right-hand side and outputs.

    ``F(z[(order+1)*n_axes], f[n_axes], drift[n_axes], lambdas[order+1], L) -> (z_dot, v)``
    with z stacked as [z_0; z_1; ...].
    """
    zs = ca.SX.sym("z", (order + 1) * n_axes)
    f, drift = ca.SX.sym("f", n_axes), ca.SX.sym("drift", n_axes)
    lam, L = ca.SX.sym("lambda", order + 1), ca.SX.sym("L")
    z = [zs[i * n_axes:(i + 1) * n_axes] for i in range(order + 1)]
    z_dot, v = ftdo_rhs(z, f, drift, [lam[i] for i in range(order + 1)], L)
    return ca.Function(name, [zs, f, drift, lam, L], [ca.vertcat(*z_dot), ca.vertcat(*v)],
                       ["z", "f", "drift", "lambda", "L"], ["z_dot", "v"])
