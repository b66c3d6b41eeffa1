"""Simulated convergence of the FTDO error dynamics (eq. 26) under the worst admissible disturbance.

See :mod:`heli_sym.verify.ftdo` for the background and the sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from heli_sym.conventions import H
from heli_sym.errors import ParameterError

from heli_sym.verify.ftdo_families import as_gains, check_order

__all__ = ["MAX_SIM_STEPS", "SimResult", "default_tolerances", "simulation_fault", "simulate_error", "lipschitz_margin"]

#: Most explicit-Euler steps one simulation of the error dynamics takes (conventions, "Observer simulations"):
#: 1000 s at h = 1 ms, 32 MB of error history for the third-order observer, about 5 s.  The checks' default runs
#: take 20 000 to 100 500 steps; Assumption 1's sine ``w = 1/(2 lambda_n)`` flies two periods, ``8 pi lambda_n``
#: s, so a sign gain ``lambda_n = 1000`` asked for 25 million steps (111 s, 1.9 GB) and 1e6 for 749 GiB.
MAX_SIM_STEPS = 1_000_000


# --------------------------------------------------------------------------- simulation


@dataclass
class SimResult:
    """Outcome of :func:`simulate_error` (errors ``e_0 = z_0 - f``, ``e_i = z_i - d^(i-1)``)."""

    order: int
    lambdas: tuple[float, ...]
    L: float
    h: float
    T: float
    disturbance: str
    lipschitz_factor: float
    switch_period: float | None
    sine_omega: float | None
    tolerances: tuple[float, ...]
    tol_scale: float
    hold: float
    converged: bool
    t_conv: float | None
    final_errors: tuple[float, ...]
    tail_max_errors: tuple[float, ...]
    max_errors: tuple[float, ...]
    signal_max_abs: tuple[float, ...]  # max |d^(j)|, j = 0..n (the last is the n-th derivative)
    diverged: bool
    t: np.ndarray | None = field(default=None, repr=False)
    errors: np.ndarray | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the fields, without the traces ``t`` and ``errors``."""
        return {
            "order": self.order,
            "lambdas": list(self.lambdas),
            "L": self.L,
            "h": self.h,
            "T": self.T,
            "disturbance": self.disturbance,
            "lipschitz_factor": self.lipschitz_factor,
            "switch_period": self.switch_period,
            "sine_omega": self.sine_omega,
            "tolerances": list(self.tolerances),
            "tol_scale": self.tol_scale,
            "hold": self.hold,
            "converged": self.converged,
            "t_conv": self.t_conv,
            "final_errors": list(self.final_errors),
            "tail_max_errors": list(self.tail_max_errors),
            "max_errors": list(self.max_errors),
            "signal_max_abs": list(self.signal_max_abs),
            "diverged": self.diverged,
        }


def default_tolerances(order: int, L: float, h: float, tol_scale: float = 1.0) -> tuple[float, ...]:
    """Acceptance band ``|e_i| <= tol_scale * L * h^((n+1-i)/(n+1))``, ``i = 0..n`` (SI, h in s).

    Why this band.  It has the shape of Levant's accuracy under a perturbation
    of the measured channel, ``mu_i L^(i/(n+1)) eps^((n+1-i)/(n+1))``, with the
    per-step Euler residual playing the perturbation (it is not dimensionally
    homogeneous: it is a numerical acceptance band with ``h`` in seconds).
    Measured at ``h = 1e-3`` over the tail of 20 s runs (periodic bang-bang
    and adversarial ``|d^(n)| = L``): the printed third-order observer stays
    at ``[2e-10, 8.8e-4, 5.3e-3, 0.13]`` against ``[0.01, 0.056, 0.32, 1.78]``
    (>= 13x margin); the printed first-order ones at ``[8.6e-5, 0.11]`` vs
    ``[0.015, 0.47]`` (L = 15) and ``[1.6e-5, 0.03]`` vs ``[0.01, 0.32]``
    (L = 10); Levant-family gains lie lower still.  Explicit-Euler errors
    scale like ``h`` while the band scales like ``h^((n+1-i)/(n+1))``, so the
    margin grows as ``h`` shrinks.  An observer that cannot dominate
    ``d^(n)`` (``lambda_n L < |d^(n)|``) has errors that grow linearly in time
    under the adversarial disturbance (hundreds of times the band within the
    run), and an inexact one keeps an ``h``-independent bias that the band
    eventually excludes.

    Parameters
    ----------
    order : int
        Differentiator order ``n`` (>= 1).
    L : float
        Lipschitz constant (bound on ``|d^(n)|``).
    h : float
        Step [s].
    tol_scale : float, default 1.0
        Factor on the whole band.

    Returns
    -------
    tuple of float
        ``n + 1`` tolerances, for ``e_0 .. e_n``.

    Raises
    ------
    ParameterError
        ``order`` not an integer >= 1.
    """
    n = check_order(order)
    return tuple(float(tol_scale) * float(L) * float(h) ** ((n + 1 - i) / (n + 1)) for i in range(n + 1))


def _run_length(disturbance: str, T: float | None, hold: float | None, switch_period: float,
                sine_omega: float) -> tuple[float, float]:
    """``(T, hold)`` of a run of :func:`simulate_error` (its docstring gives the defaults)."""
    if disturbance == "sine":
        per = 2.0 * math.pi / sine_omega
        hold_v = per if hold is None else float(hold)
        return (max(20.0, 2.0 * per) if T is None else float(T)), hold_v
    hold_v = max(5.0, 2.0 * switch_period) if hold is None else float(hold)
    return (max(20.0, hold_v + 10.0) if T is None else float(T)), hold_v


def simulation_fault(order: int, h: float, disturbance: str = "worst", *, T: float | None = None,
                     hold: float | None = None, switch_period: float = 1.0, sine_omega: float = 1.0) -> str | None:
    """Why :func:`simulate_error` would not fly this run, or None: what it would need, in one phrase.

    A run of more than :data:`MAX_SIM_STEPS` steps of ``h`` (its error history alone
    ``8 (order + 1)`` bytes a step), or a ``"sine"`` whose ``sine_omega`` is not finite and > 0
    or not below the step's Nyquist frequency ``pi / h`` (the samples of ``h`` cannot carry it).

    Parameters
    ----------
    order : int
        Differentiator order ``n`` (>= 1).
    h : float
        Euler step [s] (finite, > 0).
    disturbance, T, hold, switch_period, sine_omega
        As for :func:`simulate_error`.

    Returns
    -------
    str or None
        E.g. ``"T = 2.51e+04 s at h = 0.001 s is 2.51e+07 steps and 804 MB of error history, more than
        the 1e+06 steps a simulation may take"``.
    """
    n = check_order(order)
    h = float(h)
    omega = float(sine_omega)
    if disturbance == "sine":
        if not (math.isfinite(omega) and omega > 0):
            return f"w = {omega:g} rad/s is not finite and > 0"
        if omega * h >= math.pi:
            return (f"w = {omega:.3g} rad/s is not below the Nyquist frequency pi/h = {math.pi / h:.4g} rad/s "
                    f"of the step h = {h:g} s: its samples cannot carry the sine")
    T_v, _ = _run_length(disturbance, T, hold, float(switch_period), omega)
    steps = T_v / h
    if not steps <= MAX_SIM_STEPS:
        mb = (steps + 1) * (n + 1) * 8 / 1e6
        return (f"T = {T_v:.3g} s at h = {h:g} s is {steps:.3g} steps and {mb:.3g} MB of error history, more than "
                f"the {MAX_SIM_STEPS:g} steps a simulation may take")
    return None


def simulate_error(
    order: int,
    lambdas: Sequence[float],
    L: float,
    h: float = H,
    T: float | None = None,
    disturbance: str = "worst",
    *,
    lipschitz_factor: float = 1.0,
    switch_period: float = 1.0,
    sine_omega: float = 1.0,
    d_init: Sequence[float] | None = None,
    tol_scale: float = 1.0,
    tolerances: Sequence[float] | None = None,
    hold: float | None = None,
    keep_traces: bool = False,
) -> SimResult:
    """Simulate the recursive observer of order ``n`` on a disturbance class and time its convergence.

    Plant side: ``f' = d`` (the known drift cancels from the errors), the
    chain ``(f, d, ..., d^(n-1))`` is advanced *exactly* over each step for the
    piecewise-constant ``d^(n)``.  Observer side: explicit Euler with step ``h``
    (the project default), ``z0(0) = f(0)``, ``z1..zn = 0``.

    ``disturbance``:

    * ``"worst"`` -- ``d^(n) = ±lipschitz_factor*L``, bang-bang, sign switching
      every ``switch_period`` s (default 1 s, i.e. period 2 s: long enough for
      the observer to settle between switches and re-excite it at every
      switch, and for the lower derivatives to build up).  Initial values
      ``d_init`` default to ``d(0) = 1``, ``d'(0) = 0.5``, higher ones 0, except
      ``d^(n-1)(0) = -lipschitz_factor*L*switch_period/2`` when ``n >= 2`` so that
      ``d^(n-1)`` is a zero-mean triangle wave (bounded signal).
    * ``"adversarial"`` -- ``d^(n) = -lipschitz_factor*L*sign(z_n - v_(n-1))``,
      which weakens the observer's last correction at every step
      (``e_n' = -(lambda_n - factor) L sign``): the feedback worst case for
      domination.  Initial values ``d(0) = 1``, ``d'(0) = 0.5``, higher ones 0
      (the chattering ``d^(n)`` then averages out and the signal stays
      moderate).
    * ``"sine"`` -- ``d = d_init[0] + A sin(sine_omega t)`` with
      ``A = lipschitz_factor*L/sine_omega^n`` (so ``max|d^(n)| = factor*L``).

    ``lipschitz_factor`` > 1 feeds a disturbance beyond the design bound.

    Explicit Euler leaves a bias of about ``h |d^(i)| / 2`` on the estimate of
    ``d^(i-1)`` (the Taylor remainder of the state channel), which the band of
    :func:`default_tolerances` does not scale with; the default signals are
    therefore kept moderate (bounded for ``"worst"``, nearly constant
    ``d^(n-1)`` for ``"adversarial"``).  Very large signals can fail the band
    through this bias alone -- inspect ``tail_max_errors`` per channel.

    Why both bang-bang classes: the periodic one alone cannot expose a last
    gain slightly below 1 (measured: ``lambda^1 = (4, 3, 3, 0.9)`` stays inside
    the band on ``"worst"`` because the lag averages out over a period, but
    leaves it by 10x on ``"adversarial"``), while ``"adversarial"`` alone misses
    a too-small top gain whose failure needs the switching excitation
    (measured: ``(0.1, 1.5)``, order 1).  :func:`ftdo_checks` requires both.

    Convergence: ``t_conv`` is the first sample time after which every
    ``|e_i| <= tol_i`` (a NaN error is not) for the rest of the run (``tol`` from
    :func:`default_tolerances` unless given); ``converged`` requires
    ``t_conv <= T - hold`` (``hold`` default ``max(5 s, 2*switch_period)``, and
    one sine period for ``"sine"``), so a run that only enters the band at
    its end does not count.  ``T`` defaults to ``max(20 s, hold + 10 s)`` for
    the bang-bang classes and to ``max(20 s, 2 sine periods)`` for ``"sine"``.

    Parameters
    ----------
    order : int
        Differentiator order ``n`` (>= 1).
    lambdas : sequence of float
        Recursive gains ``lambda_0..lambda_n``, paper order (not required positive here).
    L : float
        Lipschitz constant of the observer (finite, > 0).
    h : float, default :data:`heli_sym.conventions.H`
        Euler step [s] (finite, > 0).
    T : float, optional
        Run length [s]; default as above.
    disturbance : {"worst", "adversarial", "sine"}, default "worst"
        Disturbance class, as above.
    lipschitz_factor : float, default 1.0
        ``max|d^(n)|`` as a multiple of ``L``.
    switch_period : float, default 1.0
        Time between sign switches of ``"worst"`` [s].
    sine_omega : float, default 1.0
        Angular frequency of ``"sine"`` [rad/s].
    d_init : sequence of float, optional
        Initial ``d, d', ..., d^(n-1)`` (``n`` values; for ``"sine"`` only ``d_init[0]``, the offset, is used).
    tol_scale : float, default 1.0
        Factor on :func:`default_tolerances` (ignored when ``tolerances`` is given).
    tolerances : sequence of float, optional
        ``n + 1`` explicit tolerances on ``|e_0| .. |e_n|``.
    hold : float, optional
        Time [s] the errors must stay in the band before the end; default as above.
    keep_traces : bool, default False
        Keep the time vector and the error history in the result.

    Returns
    -------
    SimResult
        Convergence time, error statistics and, with ``keep_traces``, ``t`` (N+1,) and ``errors`` (N+1, n+1).

    Raises
    ------
    ParameterError
        Bad ``order``, wrong number of gains, tolerances or ``d_init`` values, ``L`` or ``h`` not finite
        and > 0, an unknown ``disturbance``, or a run :func:`simulation_fault` refuses (more than
        :data:`MAX_SIM_STEPS` steps, a sine the step cannot sample).
    """
    n = check_order(order)
    lam = as_gains(lambdas, allow_nonpositive=True)
    if len(lam) != n + 1:
        raise ParameterError(f"order {n} needs {n + 1} gains, got {len(lam)}")
    L = float(L)
    h = float(h)
    if not (math.isfinite(L) and L > 0):
        raise ParameterError(f"L must be finite and > 0, got {L}")
    if not (math.isfinite(h) and h > 0):
        raise ParameterError(f"h must be finite and > 0, got {h}")
    if disturbance not in ("worst", "adversarial", "sine"):
        raise ParameterError(f"disturbance must be 'worst', 'adversarial' or 'sine', got {disturbance!r}")
    factor = float(lipschitz_factor)
    Tsw = float(switch_period)
    omega = float(sine_omega)
    fault = simulation_fault(n, h, disturbance, T=T, hold=hold, switch_period=Tsw, sine_omega=omega)
    if fault is not None:
        raise ParameterError(f"not simulated: {fault}")
    T_v, hold_v = _run_length(disturbance, T, hold, Tsw, omega)
    N = int(round(T_v / h))
    tol = tuple(float(x) for x in tolerances) if tolerances is not None else default_tolerances(n, L, h, tol_scale)
    if len(tol) != n + 1:
        raise ParameterError(f"need {n + 1} tolerances, got {len(tol)}")

    # initial disturbance derivatives d, d', ..., d^(n-1)
    if d_init is None:
        d0 = [1.0, 0.5] + [0.0] * max(0, n - 2)
        d0 = d0[:n]
        if n >= 2 and disturbance == "worst":
            d0[n - 1] = -factor * L * Tsw / 2.0
    else:
        d0 = [float(x) for x in d_init]
        if len(d0) != n:
            raise ParameterError(f"d_init needs {n} values (d .. d^(n-1)), got {len(d0)}")

    gains = [lam[j] * L ** (1.0 / (n + 1 - j)) for j in range(n + 1)]
    expo = [(n - j) / (n + 1 - j) for j in range(n + 1)]
    fact = [1.0 / math.factorial(k) for k in range(n + 2)]
    hp = [h ** k for k in range(n + 2)]
    nsw = max(1, int(round(Tsw / h)))
    E = np.empty((N + 1, n + 1))
    sig_max = [0.0] * (n + 1)

    if disturbance == "sine":
        A = factor * L / omega ** n
        off = d0[0]

        def chain(t: float) -> list[float]:
            # f = off*t - (A/w)(cos(wt) - 1); d^(j) = A w^j sin(wt + j pi/2) (+ off for j = 0)
            wt = omega * t
            out = [off * t - (A / omega) * (math.cos(wt) - 1.0)]
            for j in range(n + 1):
                out.append(A * omega ** j * math.sin(wt + j * math.pi / 2.0) + (off if j == 0 else 0.0))
            return out  # f, d, ..., d^(n)

        x = chain(0.0)[: n + 1]
    else:
        x = [0.0] + d0

    z = [0.0] * (n + 1)
    z[0] = x[0]
    copysign = math.copysign
    diverged = False
    for k in range(N + 1):
        row = E[k]
        row[0] = z[0] - x[0]
        for j in range(1, n + 1):
            row[j] = z[j] - x[j]
        if k == N:
            break
        prev = x[0]
        v = [0.0] * (n + 1)
        for j in range(n):
            s = z[j] - prev
            v[j] = -gains[j] * abs(s) ** expo[j] * (copysign(1.0, s) if s != 0.0 else 0.0) + z[j + 1]
            prev = v[j]
        s = z[n] - prev
        sgn_n = copysign(1.0, s) if s != 0.0 else 0.0
        v[n] = -gains[n] * sgn_n
        for j in range(n + 1):
            z[j] += h * v[j]
        if not all(map(math.isfinite, z)) or abs(z[n]) > 1e12:  # any state: a NaN z_n reached z_0 n steps later
            diverged = True
            E[k + 1:] = np.inf
            break
        if disturbance == "sine":
            full = chain((k + 1) * h)
            x = full[: n + 1]
            u = abs(full[n + 1])
        else:
            if disturbance == "worst":
                u = factor * L * (1.0 if (k // nsw) % 2 == 0 else -1.0)
            else:
                u = -factor * L * sgn_n
            xn = []
            for i in range(n + 1):
                acc = u * hp[n + 1 - i] * fact[n + 1 - i]
                for j in range(i, n + 1):
                    acc += x[j] * hp[j - i] * fact[j - i]
                xn.append(acc)
            x = xn
        for j in range(n):
            if abs(x[j + 1]) > sig_max[j]:
                sig_max[j] = abs(x[j + 1])
        if abs(u) > sig_max[n]:
            sig_max[n] = abs(u)

    absE = np.abs(E)
    bad = np.any(~(absE <= np.asarray(tol)[None, :]), axis=1)  # a NaN error (or tolerance) is outside the band
    idx = np.flatnonzero(bad)
    if idx.size == 0:
        t_conv: float | None = 0.0
    elif idx[-1] == N:
        t_conv = None
    else:
        t_conv = round(float((idx[-1] + 1) * h), 12)
    converged = (not diverged) and t_conv is not None and t_conv <= T_v - hold_v + 1e-12
    tail_start = max(0, N - int(round(hold_v / h)))
    return SimResult(
        order=n,
        lambdas=tuple(lam),
        L=L,
        h=h,
        T=T_v,
        disturbance=disturbance,
        lipschitz_factor=factor,
        switch_period=None if disturbance == "sine" else Tsw,
        sine_omega=omega if disturbance == "sine" else None,
        tolerances=tol,
        tol_scale=float(tol_scale),
        hold=hold_v,
        converged=bool(converged),
        t_conv=t_conv if converged else None,
        final_errors=tuple(float(x) for x in absE[-1]),
        tail_max_errors=tuple(float(x) for x in absE[tail_start:].max(axis=0)),
        max_errors=tuple(float(x) for x in absE.max(axis=0)),
        signal_max_abs=tuple(float(x) for x in sig_max),
        diverged=diverged,
        t=np.arange(N + 1) * h if keep_traces else None,
        errors=E if keep_traces else None,
    )


def lipschitz_margin(
    order: int,
    lambdas: Sequence[float],
    L: float,
    *,
    disturbance: str = "adversarial",
    factors: Sequence[float] = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0),
    **kw: Any,
) -> dict[str, Any]:
    """Largest ``lipschitz_factor`` on a grid for which :func:`simulate_error` still converges.

    The grid is flown in the given order and stops at the first factor that fails.

    Parameters
    ----------
    order : int
        Differentiator order ``n`` (>= 1).
    lambdas : sequence of float
        Recursive gains ``lambda_0..lambda_n``, paper order.
    L : float
        Lipschitz constant of the observer.
    disturbance : {"adversarial", "worst", "sine"}, default "adversarial"
        Disturbance class of :func:`simulate_error`.
    factors : sequence of float, default (1.0, 1.5, ..., 8.0)
        The ``lipschitz_factor`` grid, increasing.
    **kw
        Further keywords of :func:`simulate_error` (``h``, ``T``, ...).

    Returns
    -------
    dict
        ``largest_converging_factor`` (None if the first fails), ``runs`` (factor, converged, t_conv per
        run flown) and ``disturbance``.
    """
    rows = []
    best = None
    for f in factors:
        r = simulate_error(order, lambdas, L, disturbance=disturbance, lipschitz_factor=f, **kw)
        rows.append({"factor": float(f), "converged": r.converged, "t_conv": r.t_conv})
        if r.converged:
            best = float(f)
        else:
            break
    return {"largest_converging_factor": best, "runs": rows, "disturbance": disturbance}
