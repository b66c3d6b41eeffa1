"""Static conditions of the FTDOs: Levant's gain families, the recursive/non-recursive forms, super-twisting.

See :mod:`heli_sym.verify.ftdo` for the background and the sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from heli_sym.checks import Check
from heli_sym.errors import ParameterError

__all__ = ["GainFamily", "FamilyGains", "LEVANT_2003", "LEVANT_2005", "LEVANT_2018", "NONRECURSIVE_TABLE", "PRINTED_GAINS", "OBSERVER_ORDERS", "levant_families", "known_families", "recursive_to_nonrecursive", "nonrecursive_to_recursive", "family_check", "positivity_check", "supertwisting_condition", "supertwisting_check", "check_order", "as_gains"]


# --------------------------------------------------------------------------- families


@dataclass(frozen=True)
class GainFamily:
    """A convergent parameter sequence of the *recursive* differentiator.

    ``levant`` is in Levant's order: ``levant[0]`` multiplies the sign (last)
    equation, ``levant[n]`` the top one; the order-``n`` differentiator uses
    ``levant[0..n]`` (the recursive form contains all lower orders).

    Attributes
    ----------
    name : str
        Short name, e.g. ``"levant2003"``.
    source : str
        Citation of the sequence.
    levant : tuple of float
        The gains in Levant's order.
    confirmation : str
        What of the sequence was confirmed from stored sources.
    """

    name: str
    source: str
    levant: tuple[float, ...]
    confirmation: str

    @property
    def max_order(self) -> int:
        """Highest differentiator order the family is given for (``len(levant) - 1``)."""
        return len(self.levant) - 1

    def gains(self, order: int) -> tuple[float, ...]:
        """The order-``order`` gains in the **paper's** order (top equation first).

        Parameters
        ----------
        order : int
            Differentiator order, ``1 <= order <= max_order``.

        Returns
        -------
        tuple of float
            ``order + 1`` gains, ``levant[order]`` first.

        Raises
        ------
        ParameterError
            ``order`` outside ``1..max_order``.
        """
        if not 1 <= order <= self.max_order:
            raise ParameterError(f"family {self.name} is given for orders 1..{self.max_order}, not {order}")
        return tuple(reversed(self.levant[: order + 1]))


@dataclass(frozen=True)
class FamilyGains:
    """One family evaluated at one order (what :func:`known_families` returns).

    Attributes
    ----------
    name, source, confirmation : str
        As in :class:`GainFamily`.
    order : int
        Differentiator order.
    gains : tuple of float
        ``order + 1`` gains in the paper's order (``gains[0]`` multiplies the top equation).
    levant_gains : tuple of float
        The same in Levant's order (``levant_gains[0]`` multiplies ``sign(...)``).
    """

    name: str
    source: str
    order: int
    gains: tuple[float, ...]  # paper order: gains[0] multiplies the top equation
    levant_gains: tuple[float, ...]  # Levant order: levant_gains[0] multiplies sign(...)
    confirmation: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the fields (gains in both orders)."""
        return {
            "name": self.name,
            "source": self.source,
            "order": self.order,
            "gains_paper_order": list(self.gains),
            "gains_levant_order": list(self.levant_gains),
            "confirmation": self.confirmation,
        }


LEVANT_2003 = GainFamily(
    name="levant2003",
    source=(
        "A. Levant, Higher-order sliding modes, differentiation and output-feedback control, "
        "Int. J. Control 76(9-10):924-941, 2003 (recursive form, n <= 5)"
    ),
    levant=(1.1, 1.5, 2.0, 3.0, 5.0, 8.0),
    confirmation=(
        "1.1, 1.5, 2, 3 stored as defaults of a public recursive-differentiator implementation; "
        "1.1..5 reproduced by converting the stored non-recursive table; lambda_5 = 8 not "
        "confirmed from a stored source"
    ),
)

LEVANT_2005 = GainFamily(
    name="levant2005",
    source=(
        "A. Levant, Homogeneity approach to high-order sliding mode design, Automatica "
        "41(5):823-830, 2005 (attribution from the literature); numbers as stored in a public "
        "recursive-differentiator implementation, lambdas = [12, 8, 5, 3, 1.5, 1.1]"
    ),
    levant=(1.1, 1.5, 3.0, 5.0, 8.0, 12.0),
    confirmation="numbers from a stored implementation; attribution to the 2005 paper not confirmed",
)

LEVANT_2018 = GainFamily(
    name="levant2018",
    source=(
        "Levant 2018 / Levant & Livne (non-recursive table, e.g. Robust exact filtering "
        "differentiators, Eur. J. Control 2020); recursive image of the stored table "
        "(Mojallizadeh/DifferentiationToolbox E_AO_STD.m and a stored filtering-differentiator "
        "implementation)"
    ),
    levant=(1.1, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0, 14.0, 17.0, 20.0, 26.0, 32.0),
    confirmation=(
        "top gains of the stored non-recursive rows; recursive_to_nonrecursive reproduces each "
        "stored row within 0.01"
    ),
)

_FAMILIES: tuple[GainFamily, ...] = (LEVANT_2003, LEVANT_2005, LEVANT_2018)

#: Non-recursive rows as stored (paper order: top gain first, sign gain last).
#: Source: Mojallizadeh/DifferentiationToolbox E_AO_STD.m (n = 2..7) and a stored
#: MATLAB filtering-differentiator implementation (n = 1..12, same values).
NONRECURSIVE_TABLE: dict[int, tuple[float, ...]] = {
    1: (1.5, 1.1),
    2: (2.0, 2.12, 1.1),
    3: (3.0, 4.16, 3.06, 1.1),
    4: (5.0, 10.03, 9.30, 4.57, 1.1),
    5: (7.0, 23.72, 32.24, 20.26, 6.75, 1.1),
    6: (10.0, 47.69, 110.08, 101.96, 43.65, 9.91, 1.1),
    7: (12.0, 84.14, 281.37, 455.40, 295.74, 88.78, 14.13, 1.1),
}

#: The gains printed in section 5 of the paper.
PRINTED_GAINS: dict[str, Any] = {
    "lambda1": (4.0, 3.0, 3.0, 4.0),
    "L1": 10.0,
    "lambda2": (4.0, 4.0),
    "L2": 15.0,
    "lambda3": (3.0, 3.0),
    "L3": 10.0,
}

#: Differentiator order of each observer (number of estimated derivatives of f).
OBSERVER_ORDERS: dict[str, int] = {"d1": 3, "d2": 1, "d3": 1}


def levant_families() -> tuple[GainFamily, ...]:
    """The recursive parameter families known to this module (see the module docstring).

    Returns
    -------
    tuple of GainFamily
        ``LEVANT_2003``, ``LEVANT_2005``, ``LEVANT_2018``.
    """
    return _FAMILIES


def known_families(order: int) -> list[FamilyGains]:
    """Every known family that covers ``order``, evaluated in the paper's index order.

    Parameters
    ----------
    order : int
        Differentiator order (>= 1).

    Returns
    -------
    list of FamilyGains
        One entry per family with ``max_order >= order`` (possibly empty).

    Raises
    ------
    ParameterError
        ``order`` not an integer >= 1.
    """
    order = check_order(order)
    out = []
    for fam in _FAMILIES:
        if order <= fam.max_order:
            out.append(
                FamilyGains(
                    name=fam.name,
                    source=fam.source,
                    order=order,
                    gains=fam.gains(order),
                    levant_gains=tuple(fam.levant[: order + 1]),
                    confirmation=fam.confirmation,
                )
            )
    return out


def recursive_to_nonrecursive(lambdas: Sequence[float]) -> tuple[float, ...]:
    """Gains ``k`` of the non-recursive form equivalent to recursive ``lambdas`` (paper order).

    Non-recursive form: ``z_j' = -k_j L^((j+1)/(n+1)) |z0 - f|^((n-j)/(n+1)) sign(z0 - f) + z_(j+1)``.
    In the recursive form ``z_j - v_(j-1) = k_(j-1) L^(j/(n+1)) |z0 - f|^((n+1-j)/(n+1)) sign(z0 - f)``
    holds identically (induction on j), hence ``k_0 = lambda_0`` and
    ``k_j = lambda_j k_(j-1)^((n-j)/(n+1-j))``.  The identity is algebraic, so the
    two forms coincide under any discretisation that evaluates the v's from
    the same states (explicit Euler included).

    Parameters
    ----------
    lambdas : sequence of float
        Recursive gains ``lambda_0..lambda_n`` in the paper's order (at least 2, finite and > 0).

    Returns
    -------
    tuple of float
        Non-recursive gains ``k_0..k_n`` (paper order).

    Raises
    ------
    ParameterError
        Fewer than 2 gains, or a gain not a finite number > 0.
    """
    lam = as_gains(lambdas)
    n = len(lam) - 1
    k = [lam[0]]
    for j in range(1, n + 1):
        k.append(lam[j] * k[j - 1] ** ((n - j) / (n + 1 - j)))
    return tuple(k)


def nonrecursive_to_recursive(k: Sequence[float]) -> tuple[float, ...]:
    """Inverse of :func:`recursive_to_nonrecursive` (paper order).

    Parameters
    ----------
    k : sequence of float
        Non-recursive gains ``k_0..k_n`` in the paper's order (at least 2, finite and > 0).

    Returns
    -------
    tuple of float
        Recursive gains ``lambda_0..lambda_n`` (paper order).

    Raises
    ------
    ParameterError
        Fewer than 2 gains, or a gain not a finite number > 0.
    """
    kk = as_gains(k)
    n = len(kk) - 1
    lam = [kk[0]]
    for j in range(1, n + 1):
        lam.append(kk[j] / kk[j - 1] ** ((n - j) / (n + 1 - j)))
    return tuple(lam)


# --------------------------------------------------------------------------- static checks


def positivity_check(lambdas: Sequence[float], L: float | None = None, *, check_id: str = "ftdo.positive") -> Check:
    """``fail`` if any gain (or ``L``) is non-finite or ``<= 0``; the paper requires all ``> 0``.

    Parameters
    ----------
    lambdas : sequence of float
        Observer gains (any order).
    L : float, optional
        Lipschitz constant of the observer (units of the highest estimated derivative's rate); not checked if None.
    check_id : str, default "ftdo.positive"
        Id of the returned check.

    Returns
    -------
    Check
        ``pass`` or ``fail``; ``data`` lists the offending indices and whether ``L`` is bad.
    """
    vals = [float(x) for x in lambdas]
    bad = [i for i, x in enumerate(vals) if not (math.isfinite(x) and x > 0)]
    bad_L = L is not None and not (math.isfinite(float(L)) and float(L) > 0)
    ok = not bad and not bad_L
    if ok:
        detail = f"all gains {vals} and L={L} are finite and > 0"
    else:
        parts = [f"lambda_{i}={vals[i]}" for i in bad]
        if bad_L:
            parts.append(f"L={L}")
        detail = "not finite and > 0: " + ", ".join(parts)
    return Check(
        check_id,
        "FTDO gains positive",
        "pass" if ok else "fail",
        detail,
        {"lambdas": vals, "L": None if L is None else float(L), "bad_indices": bad, "bad_L": bool(bad_L)},
    )


def family_check(
    lambdas: Sequence[float],
    order: int,
    L: float | None = None,
    *,
    check_id: str = "ftdo.family",
    rel_tol: float = 1e-9,
    observer: str = "",
) -> Check:
    """Is the recursive gain set a known family, or one rescaled in ``L``?

    The recursive observer with gains ``lambda_i`` and constant ``L`` equals the
    family ``F`` run with ``L' = mu L`` iff ``lambda_i = mu^(1/(n-i+1)) F_i`` for a
    common ``mu > 0`` (``L`` enters equation ``i`` as ``L^(1/(n-i+1))``).  So
    ``mu_i = (lambda_i / F_i)^(n-i+1)`` is computed per entry; they agree (within
    ``rel_tol``, relative) iff the observer is ``F`` tuned for ``L_eff = mu L``.

    Verdict: ``fail`` for non-finite / non-positive gains (or ``L``); ``pass`` if
    equivalent to a family with ``mu >= 1`` (tuned for at least the declared
    ``L``; ``mu = 1`` within 1e-12 is reported as an exact match); ``warn`` if
    equivalent only with ``mu < 1`` or outside every known family (the families
    are sufficient, not necessary, so this is not a failure).

    Parameters
    ----------
    lambdas : sequence of float
        Recursive gains ``lambda_0..lambda_n`` in the paper's order (``order + 1`` of them).
    order : int
        Differentiator order ``n`` (>= 1).
    L : float, optional
        Declared Lipschitz constant; when given, ``L_eff`` is reported.
    check_id : str, default "ftdo.family"
        Id of the returned check.
    rel_tol : float, default 1e-9
        Relative spread allowed between the per-entry ``mu_i``.
    observer : str, default ""
        The observer's name in the check's title (``"d1"``): the observers' checks are told apart.

    Returns
    -------
    Check
        ``pass``, ``warn`` or ``fail``; ``data`` has the per-family ``mu_i`` and the match, if any.

    Raises
    ------
    ParameterError
        ``order`` not an integer >= 1, or ``len(lambdas) != order + 1``.
    """
    n = check_order(order)
    lam = [float(x) for x in lambdas]
    if len(lam) != n + 1:
        raise ParameterError(f"order {n} needs {n + 1} gains, got {len(lam)}")
    title = f"FTDO {observer + ' ' if observer else ''}gains vs known Levant families"
    pos = positivity_check(lam, L)
    if pos.status == "fail":
        return Check(check_id, title, "fail", pos.detail, pos.data)
    Lval = None if L is None else float(L)
    per_family = []
    best = None
    for fg in known_families(n):
        F = fg.gains
        exact = all(abs(a - b) <= 1e-12 for a, b in zip(lam, F))
        # in logarithms: the powers over- or underflow for gains far from the family's (1e80, 5e-324)
        log_mus = [(n - i + 1) * (math.log(lam[i]) - math.log(F[i])) for i in range(n + 1)]
        log_mu = float(np.mean(log_mus))
        mus = [_exp(x) for x in log_mus]
        mu = _exp(log_mu)
        spread = max(abs(_exp(x - log_mu) - 1.0) for x in log_mus)
        equiv = exact or spread <= rel_tol
        if exact:
            mu = 1.0
        rec = {
            "family": fg.name,
            "family_gains_paper_order": list(F),
            "mu_per_entry": mus,
            "equivalent": bool(equiv),
            "exact": bool(exact),
            "mu": mu if equiv else None,
        }
        per_family.append(rec)
        if equiv and (best is None or mu > best["mu"]):
            best = rec
    data: dict[str, Any] = {
        "lambdas_paper_order": lam,
        "lambdas_levant_order": list(reversed(lam)),
        "order": n,
        "L": Lval,
        "families": per_family,
    }
    if best is not None:
        mu = best["mu"]
        data["match"] = best["family"]
        data["mu"] = mu
        data["L_eff"] = None if Lval is None else mu * Lval
        Ltxt = "" if Lval is None else f", L_eff = mu*L = {mu * Lval:.6g} (declared L = {Lval:g})"
        if best["exact"]:
            return Check(check_id, title, "pass",
                         f"equals family {best['family']} exactly{Ltxt}", data)
        if mu >= 1.0 - 1e-12:
            return Check(check_id, title, "pass",
                         f"equivalent to family {best['family']} with mu = {mu:.6g}{Ltxt}", data)
        return Check(check_id, title, "warn",
                     f"equivalent to family {best['family']} only with mu = {mu:.6g} < 1, i.e. tuned "
                     f"for a smaller Lipschitz constant than declared{Ltxt}", data)
    summary = "; ".join(
        f"{r['family']}: mu_i = " + ", ".join(f"{m:.4g}" for m in r["mu_per_entry"]) for r in per_family
    )
    return Check(check_id, title, "warn",
                 f"outside known families (per-entry mu disagree: {summary})", data)


def supertwisting_condition(l0: float, l1: float) -> dict[str, Any]:
    """Numbers of the Levant (1998) sufficient condition for the first-order recursive observer.

    ``l1 > 1`` and ``l0^2 >= 4 (l1 + 1) / (l1 - 1)`` (``alpha = l1 L``,
    ``lambda = l0 L^(1/2)``, ``C = L``); ``L`` cancels.

    Parameters
    ----------
    l0 : float
        Gain of the top (square-root) equation, paper order.
    l1 : float
        Gain of the sign equation.

    Returns
    -------
    dict
        ``l0``, ``l1``, ``l1_gt_1``, ``l0_squared``, ``required_l0_squared``, ``required_l0_min`` (None
        where undefined) and ``satisfied``.
    """
    l0, l1 = float(l0), float(l1)
    finite = math.isfinite(l0) and math.isfinite(l1)
    cond1 = finite and l1 > 1.0
    rhs = 4.0 * (l1 + 1.0) / (l1 - 1.0) if cond1 else math.inf
    cond2 = cond1 and l0 > 0 and l0 * l0 >= rhs
    return {
        "l0": l0,
        "l1": l1,
        "l1_gt_1": bool(cond1),
        "l0_squared": l0 * l0 if finite else None,
        "required_l0_squared": rhs if math.isfinite(rhs) else None,
        "required_l0_min": math.sqrt(rhs) if math.isfinite(rhs) else None,
        "satisfied": bool(cond2),
    }


def supertwisting_check(
    lambdas: Sequence[float], L: float | None = None, *, check_id: str = "ftdo.supertwisting"
) -> Check:
    """``pass``/``fail`` of the Levant (1998) sufficient condition (module docstring) for ``(l0, l1)``.

    Parameters
    ----------
    lambdas : sequence of float
        The two gains ``(l0, l1)`` in the paper's order.
    L : float, optional
        Lipschitz constant; when finite and > 0 the classical gains ``k1 = l0 sqrt(L)``, ``k2 = l1 L`` are added.
    check_id : str, default "ftdo.supertwisting"
        Id of the returned check.

    Returns
    -------
    Check
        ``pass`` or ``fail``; ``data`` is :func:`supertwisting_condition`'s dict plus the source.

    Raises
    ------
    ParameterError
        ``lambdas`` does not have exactly 2 entries.
    """
    lam = [float(x) for x in lambdas]
    if len(lam) != 2:
        raise ParameterError(f"the super-twisting condition needs (l0, l1), got {len(lam)} gains")
    c = supertwisting_condition(*lam)
    if L is not None and math.isfinite(float(L)) and float(L) > 0:
        c["k1"] = lam[0] * math.sqrt(float(L))
        c["k2"] = lam[1] * float(L)
        c["L"] = float(L)
    c["source"] = "Levant 1998, Automatica 34(3):379-384: alpha > C, lambda^2 >= 4C(alpha+C)/(alpha-C)"
    if c["satisfied"]:
        detail = (f"l1 = {lam[1]:g} > 1 and l0^2 = {c['l0_squared']:.4g} >= 4(l1+1)/(l1-1) = "
                  f"{c['required_l0_squared']:.4g} (l0 >= {c['required_l0_min']:.4g})")
    elif not c["l1_gt_1"]:
        detail = f"l1 = {lam[1]:g} <= 1: the sign term cannot dominate |d'| <= L"
    else:
        detail = (f"l0^2 = {c['l0_squared']:.4g} < 4(l1+1)/(l1-1) = {c['required_l0_squared']:.4g} "
                  f"(needs l0 >= {c['required_l0_min']:.4g}); sufficient condition not met")
    return Check(check_id, "Super-twisting sufficient condition (Levant 1998)",
                 "pass" if c["satisfied"] else "fail", detail, c)


# --------------------------------------------------------------------------- helpers


def _exp(x: float) -> float:
    """``e^x``, ``inf`` beyond the float range (where :func:`math.exp` raises ``OverflowError``)."""
    return math.exp(x) if x < _LOG_MAX else math.inf


#: ``log`` of the largest float: :func:`math.exp` of more overflows.
_LOG_MAX = math.log(np.finfo(float).max)


def check_order(order: int) -> int:
    """Validate a differentiator order.

    Parameters
    ----------
    order : int
        The order; any value equal to its ``int()`` is accepted (``2.0`` but not ``2.5``).

    Returns
    -------
    int
        ``int(order)``.

    Raises
    ------
    ParameterError
        ``order`` not an integer or < 1.
    """
    try:
        n = int(order)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"order must be an integer >= 1, got {order!r}") from exc
    if n != order or n < 1:
        raise ParameterError(f"order must be an integer >= 1, got {order!r}")
    return n


def as_gains(lambdas: Sequence[float], allow_nonpositive: bool = False) -> tuple[float, ...]:
    """Validate a gain sequence and return it as floats.

    Parameters
    ----------
    lambdas : sequence of float
        At least 2 gains.
    allow_nonpositive : bool, default False
        Accept non-finite and non-positive values (otherwise each must be finite and > 0).

    Returns
    -------
    tuple of float
        The gains, in the given order.

    Raises
    ------
    ParameterError
        Not a sequence of numbers, fewer than 2 gains, or (unless allowed) a gain not finite and > 0.
    """
    try:
        vals = tuple(float(x) for x in lambdas)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"gains must be a sequence of numbers, got {lambdas!r}") from exc
    if len(vals) < 2:
        raise ParameterError(f"need at least 2 gains, got {len(vals)}")
    if not allow_nonpositive and not all(math.isfinite(x) and x > 0 for x in vals):
        raise ParameterError(f"gains must be finite and > 0, got {vals}")
    return vals
