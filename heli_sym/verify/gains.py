"""Controller gain conditions and two computed checks of the paper's stability proof.

Design conditions (section 3.2 and the comparison controllers of section 5)
--------------------------------------------------------------------------
* CSMC, eq. (32), (35): ``K_P`` positive definite, ``0 < alpha_1 < 1``,
  ``0 < alpha_2 < 1``, ``K_psi > 0``, ``lambda_4 > 0``.
* traditional SMC: ``K_P > 0``, ``K_psi > 0`` and the reaching condition of a
  switching law ``sigma' = -K sign(sigma) + Delta``: ``k_i > sup |Delta_i|``
  where ``Delta_i`` is the lumped disturbance appearing in ``sigma_i'``
  (for the position surface it contains ``d_2`` and, through the surface,
  ``d_1`` and its derivatives).  Without a bound on ``Delta`` the condition
  cannot be decided, so it is a ``warn`` stating the requirement; with
  ``disturbance_bound`` it is computed.
* ENDO-SMC: ``K_P > 0``, ``K_psi > 0``, observer poles ``< 0``.

Proof checks
------------
``proof.eq38.lambda``
    Eq. (38) bounds ``-sigma^T K_P sigma / ||sigma||^(1-alpha_1)`` from above
    by ``-lambda_max(K_P) ||sigma||^(1+alpha_1)``.  The valid bound uses
    ``lambda_min(K_P)`` (Rayleigh quotient); ``lambda_max`` is wrong unless
    ``K_P`` is a multiple of the identity.  The check evaluates both sides at
    ``sigma`` along the eigenvector of the smallest eigenvalue of ``K_P``.
``proof.eq47.lambda``
    Eq. (47) bounds ``e^T A e`` by ``lambda_max(A) e^T e`` for the
    non-symmetric ``A`` of eq. (45).  The valid bound is
    ``lambda_max((A + A^T)/2)``.  The check evaluates ``e^T A e`` at the top
    eigenvector of the symmetric part and compares with the printed bound
    (largest real part of the eigenvalues of ``A``).

Both are statements about the paper's proof evaluated for the given gains;
with the valid bounds the proof's conclusions (finite-time boundedness)
still follow for any positive definite ``K_P`` and any ``A``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from heli_sym.checks import Check
from heli_sym.params import CSMCGains, ENDOGains, GainSet, SMCGains, SurfaceGains

__all__ = [
    "RTOL",
    "csmc_checks",
    "smc_checks",
    "endo_checks",
    "eq38_check",
    "eq47_check",
    "gain_checks",
]

#: relative tolerance of the proof-inequality comparisons
RTOL = 1e-9


def _fmt(x: float) -> str:
    return f"{float(x):.4g}"


def _vec(v: Sequence[float]) -> str:
    return "(" + ", ".join(_fmt(x) for x in v) + ")"


def _positive_diag(check_id: str, title: str, diag: Sequence[float], name: str) -> Check:
    eig = np.linalg.eigvalsh(np.diag(np.asarray(diag, dtype=float)))
    lo = float(eig.min())
    ok = lo > 0
    detail = (f"{name} = diag{_vec(diag)}: smallest eigenvalue {_fmt(lo)} "
              + ("> 0" if ok else "<= 0 (not positive definite)"))
    return Check(check_id, title, "pass" if ok else "fail", detail, {"diag": list(map(float, diag)),
                                                                     "eigenvalues": eig.tolist()})


def _positive(check_id: str, title: str, value: float, name: str) -> Check:
    ok = value > 0
    return Check(check_id, title, "pass" if ok else "fail",
                 f"{name} = {_fmt(value)} {'> 0' if ok else '<= 0'}", {"value": float(value)})


def _open_unit(check_id: str, title: str, value: float, name: str) -> Check:
    ok = 0 < value < 1
    rel = "in (0, 1)" if ok else ("<= 0" if value <= 0 else ">= 1")
    return Check(check_id, title, "pass" if ok else "fail", f"{name} = {_fmt(value)} {rel}", {"value": float(value)})


# --------------------------------------------------------------------------
# controllers
# --------------------------------------------------------------------------
def csmc_checks(csmc: CSMCGains, surface: SurfaceGains) -> list[Check]:
    """Conditions of the continuous SMC, eq. (32)-(35).

    Parameters
    ----------
    csmc : CSMCGains
        CSMC gains (``K_P`` diagonal, ``alpha1``, ``alpha2``, ``K_psi``).
    surface : SurfaceGains
        Sliding-surface gains; only ``lambda4`` (yaw surface, eq. 33) is read.

    Returns
    -------
    list of Check
        ``csmc.K_P.positive_definite``, ``csmc.alpha1``, ``csmc.alpha2``,
        ``csmc.K_psi``, ``csmc.lambda4``.
    """
    return [
        _positive_diag("csmc.K_P.positive_definite", "CSMC K_P positive definite (eq. 32)", csmc.K_P, "K_P"),
        _open_unit("csmc.alpha1", "CSMC 0 < alpha_1 < 1 (eq. 32)", csmc.alpha1, "alpha_1"),
        _open_unit("csmc.alpha2", "CSMC 0 < alpha_2 < 1 (eq. 35)", csmc.alpha2, "alpha_2"),
        _positive("csmc.K_psi", "CSMC K_psi > 0 (eq. 35)", csmc.K_psi, "K_psi"),
        _positive("csmc.lambda4", "yaw surface lambda_4 > 0 (eq. 33)", surface.lambda4, "lambda_4"),
    ]


def smc_checks(smc: SMCGains, disturbance_bound: Sequence[float] | None = None) -> list[Check]:
    """Conditions of the traditional (switching) SMC.

    Parameters
    ----------
    smc : SMCGains
        Gains of the switching SMC (``K_P`` diagonal, ``K_psi``).
    disturbance_bound : sequence of 4 floats, optional
        ``sup |Delta_i|`` of the lumped disturbance in ``sigma_dot`` for
        x, y, z and yaw.  If given, ``smc.reaching`` is computed
        (``pass`` iff ``k_i > bound_i`` for all four); otherwise the check is
        not emitted (``heli_sym.analysis.compare`` computes it from the disturbance of
        the flown SMC run).

    Returns
    -------
    list of Check
        ``smc.K_P.positive_definite``, ``smc.K_psi`` and, with a bound, ``smc.reaching``.

    Raises
    ------
    ValueError
        ``disturbance_bound`` not 4 finite values >= 0.
    """
    out = [
        _positive_diag("smc.K_P.positive_definite", "SMC K_P positive definite", smc.K_P, "K_P"),
        _positive("smc.K_psi", "SMC K_psi > 0", smc.K_psi, "K_psi"),
    ]
    gains = [*map(float, smc.K_P), float(smc.K_psi)]
    title = "SMC reaching condition k_i > sup|Delta_i|"
    names = ["k_p1 (x)", "k_p2 (y)", "k_p3 (z)", "K_psi"]
    if disturbance_bound is None:  # no bound, no verdict: heli_sym.analysis.compare computes it from a flight
        return out
    bound = [float(b) for b in disturbance_bound]
    if len(bound) != 4 or not all(math.isfinite(b) and b >= 0 for b in bound):
        raise ValueError(f"disturbance_bound needs 4 finite values >= 0 (x, y, z, yaw), got {disturbance_bound!r}")
    margin = [k - b for k, b in zip(gains, bound)]
    bad = [f"{n} = {_fmt(k)} <= {_fmt(b)}" for n, k, b in zip(names, gains, bound) if not k > b]
    detail = ("all k_i > bound: margins " + _vec(margin)) if not bad else "violated: " + "; ".join(bad)
    out.append(Check("smc.reaching", title, "fail" if bad else "pass", detail,
                     {"gains": gains, "bound": bound, "margin": margin}))
    return out


def endo_checks(endo: ENDOGains) -> list[Check]:
    """Conditions of the ENDO-SMC comparison controller.

    Parameters
    ----------
    endo : ENDOGains
        ENDO-SMC gains (``K_P`` diagonal, ``K_psi``, observer poles ``pole_d1..pole_d3`` [rad/s]).

    Returns
    -------
    list of Check
        ``endo.K_P.positive_definite``, ``endo.K_psi``, ``endo.observer_poles``
        (each observer has a real pole of multiplicity >= 1: Hurwitz iff
        it is negative).
    """
    poles = {"pole_d1": endo.pole_d1, "pole_d2": endo.pole_d2, "pole_d3": endo.pole_d3}
    bad = [f"{k} = {_fmt(v)} >= 0" for k, v in poles.items() if not v < 0]
    detail = ("poles " + _vec(poles.values()) + " all < 0") if not bad else "not Hurwitz: " + "; ".join(bad)
    return [
        _positive_diag("endo.K_P.positive_definite", "ENDO-SMC K_P positive definite", endo.K_P, "K_P"),
        _positive("endo.K_psi", "ENDO-SMC K_psi > 0", endo.K_psi, "K_psi"),
        Check("endo.observer_poles", "ENDO observer poles < 0 (Hurwitz)", "fail" if bad else "pass", detail,
              {k: float(v) for k, v in poles.items()}),
    ]


# --------------------------------------------------------------------------
# the proof
# --------------------------------------------------------------------------
def eq38_check(K_P: Sequence[float], alpha1: float, *, radius: float = 1.0) -> Check:
    """Eq. (38): is ``sigma^T K_P sigma / ||sigma||^(1-a) >= lambda_max(K_P) ||sigma||^(1+a)``?

    Parameters
    ----------
    K_P : sequence of 3 floats
        Diagonal of ``K_P``.
    alpha1 : float
        Exponent of eq. (32).
    radius : float, default 1
        ``||sigma||`` of the test point.

    Returns
    -------
    Check
        ``proof.eq38.lambda``: ``fail`` if the printed inequality (with
        ``lambda_max``) is violated at ``sigma = radius * v_min`` (the
        eigenvector of the smallest eigenvalue), ``pass`` otherwise (``K_P``
        a multiple of the identity).  ``data`` holds the quadratic term, both
        bounds and whether the valid ``lambda_min`` bound holds.
    """
    K = np.diag(np.asarray(K_P, dtype=float))
    eig, vec = np.linalg.eigh(K)
    lmin, lmax = float(eig[0]), float(eig[-1])
    sigma = radius * vec[:, 0]
    n = float(np.linalg.norm(sigma))
    quad = float(sigma @ K @ sigma) / n ** (1.0 - alpha1)
    printed = lmax * n ** (1.0 + alpha1)
    valid = lmin * n ** (1.0 + alpha1)
    tol = RTOL * max(1.0, abs(printed))
    printed_ok = quad >= printed - tol
    valid_ok = quad >= valid - tol
    data = {"sigma": sigma.tolist(), "quadratic": quad, "bound_lambda_max": printed, "bound_lambda_min": valid,
            "lambda_min": lmin, "lambda_max": lmax, "alpha1": float(alpha1), "valid_bound_holds": valid_ok}
    title = "eq. (38): sigma'K_P sigma/|sigma|^(1-a) >= lambda_max(K_P)|sigma|^(1+a)"
    if printed_ok:
        detail = (f"holds: K_P = diag{_vec(K_P)} has lambda_min = lambda_max = {_fmt(lmax)}, "
                  f"so the printed lambda_max bound is valid")
        return Check("proof.eq38.lambda", title, "pass", detail, data)
    detail = (f"violated at sigma = {_vec(sigma)}: sigma'K_P sigma/|sigma|^(1-a) = {_fmt(quad)} < "
              f"lambda_max |sigma|^(1+a) = {_fmt(printed)}; valid bound uses lambda_min = {_fmt(lmin)}")
    return Check("proof.eq38.lambda", title, "fail", detail, data)


def eq47_check(surface: SurfaceGains) -> Check:
    """Eq. (47): is ``e^T A e <= lambda_max(A) e^T e`` for the ``A`` of eq. (45)?

    ``lambda_max(A)`` is taken as the largest real part of the eigenvalues of
    ``A`` (they are complex in general).  The valid bound is
    ``mu = lambda_max((A + A^T)/2)``, attained at its unit eigenvector ``v``:
    ``v^T A v = mu``.

    Parameters
    ----------
    surface : SurfaceGains
        Sliding-surface gains; ``A`` is their companion matrix
        (:func:`heli_sym.verify.surface.companion_matrix`).

    Returns
    -------
    Check
        ``proof.eq47.lambda``: ``fail`` if ``v^T A v > lambda_max(A)``
        (beyond a relative tolerance), ``pass`` otherwise (e.g. ``A`` normal).
    """
    from heli_sym.verify.surface import companion_matrix

    A = companion_matrix(surface)
    lam_A = float(np.max(np.linalg.eigvals(A).real))
    sym = 0.5 * (A + A.T)
    w, V = np.linalg.eigh(sym)
    mu = float(w[-1])
    v = V[:, -1]
    quad = float(v @ A @ v)
    tol = RTOL * max(1.0, abs(lam_A), abs(mu))
    ok = quad <= lam_A + tol
    data = {"lambda_max_A": lam_A, "lambda_max_sym": mu, "e": v.tolist(), "eTAe": quad,
            "A": A.tolist()}
    title = "eq. (47): e'Ae <= lambda_max(A) e'e for A of eq. (45)"
    if ok:
        detail = f"holds: lambda_max((A+A')/2) = {_fmt(mu)} <= max Re lambda(A) = {_fmt(lam_A)}"
        return Check("proof.eq47.lambda", title, "pass", detail, data)
    detail = (f"violated: unit e = top eigenvector of (A+A')/2 gives e'Ae = {_fmt(quad)} > "
              f"max Re lambda(A) = {_fmt(lam_A)}; valid bound lambda_max((A+A')/2) = {_fmt(mu)}")
    return Check("proof.eq47.lambda", title, "fail", detail, data)


def gain_checks(gains: GainSet, *, disturbance_bound: Sequence[float] | None = None) -> list[Check]:
    """All controller-gain and proof checks of a gain set.

    Parameters
    ----------
    gains : GainSet
        The full gain set (its ``csmc``, ``smc``, ``endo`` and ``surface`` sections are read).
    disturbance_bound : sequence of 4 floats, optional
        Passed to :func:`smc_checks`.

    Returns
    -------
    list of Check
        :func:`csmc_checks`, :func:`smc_checks`, :func:`endo_checks`,
        :func:`eq38_check` (CSMC ``K_P``, ``alpha_1``), :func:`eq47_check`.

    Raises
    ------
    TypeError
        ``gains`` is not a :class:`~heli_sym.params.GainSet`.
    ValueError
        ``disturbance_bound`` not 4 finite values >= 0.
    """
    if not isinstance(gains, GainSet):
        raise TypeError(f"expected GainSet, got {type(gains).__name__}")
    out: list[Any] = []
    out += csmc_checks(gains.csmc, gains.surface)
    out += smc_checks(gains.smc, disturbance_bound)
    out += endo_checks(gains.endo)
    out.append(eq38_check(gains.csmc.K_P, gains.csmc.alpha1))
    out.append(eq47_check(gains.surface))
    return out
