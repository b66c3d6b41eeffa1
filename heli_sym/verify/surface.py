"""Hurwitz conditions of the sliding surfaces, eq. (30), (33) and (45).

Nothing here types in a characteristic polynomial.  Per position axis ``j``
the error system of the second and third step of the proof (eq. 40-43 with
exact estimates, i.e. eq. 48-49) is built in sympy::

    e1' = e2,   e2' = e3,   e3' = e4,
    sigma_j = e4 + lambda_3j e3 + lambda_2j e2 + lambda_1j e1 = 0

``sigma_j = 0`` is solved for ``e4``; the Jacobian of the right-hand side with
respect to ``(e1, e2, e3)`` is the per-axis block of the companion matrix
``A`` of eq. (45) (``A`` itself is permutation-similar to the block diagonal
of these blocks because the ``Lambda_i`` are diagonal), and
``det(s I - A)`` is taken symbolically.  For yaw, ``sigma_psi = e2 +
lambda_4 e1 = 0`` gives ``e1' = -lambda_4 e1``.

The Routh-Hurwitz conditions are produced from the polynomial by building
the Routh array (:func:`routh_array`, any degree), evaluated exactly (each
gain is converted to the rational number equal to its double) and
cross-checked with the eigenvalues of the numeric companion matrix (numpy).
A disagreement between the two is reported as a failing check: it would be a
bug of this module, not a property of the gains.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import sympy as sp

from heli_sym.checks import Check
from heli_sym.params import GainSet, SurfaceGains

__all__ = [
    "AXES",
    "ErrorSystem",
    "routh_array",
    "routh_conditions",
    "position_error_system",
    "yaw_error_system",
    "characteristic_polynomial",
    "hurwitz_check",
    "lambda_positive_check",
    "surface_checks",
    "companion_matrix",
]

AXES = ("x", "y", "z")
S = sp.Symbol("s")

#: relative tolerance below which the largest real part of the eigenvalues is
#: considered to be on the imaginary axis (marginal: not Hurwitz)
MARGINAL_RTOL = 1e-9


# --------------------------------------------------------------------------
# Routh array
# --------------------------------------------------------------------------
def _coefficients(poly: Any, s: sp.Symbol) -> list[sp.Expr]:
    p = poly if isinstance(poly, sp.Poly) else sp.Poly(sp.sympify(poly), s)
    coeffs = [sp.sympify(c) for c in p.all_coeffs()]
    if len(coeffs) < 2:
        raise ValueError(f"polynomial in {s} must have degree >= 1, got {p.as_expr()}")
    lead = coeffs[0]
    if lead.is_number and lead < 0:  # same roots; make the leading coefficient positive
        coeffs = [-c for c in coeffs]
    return coeffs


def routh_array(poly: Any, s: sp.Symbol = S) -> list[list[sp.Expr]]:
    """Routh array of a polynomial (rows ``s^n`` down to ``s^0``).

    Parameters
    ----------
    poly : sympy expression or sympy.Poly
        Polynomial in ``s`` of degree ``n >= 1``; its coefficients may be
        symbolic.  A numeric negative leading coefficient is flipped (same
        roots).
    s : sympy.Symbol, default ``s``
        The variable.

    Returns
    -------
    list of list of sympy.Expr
        ``n + 1`` rows, each padded with zeros to the width of the first
        row.  Entries are simplified with :func:`sympy.cancel`.  If a
        first-column entry is identically zero the array stops after that row
        (the polynomial is then not Hurwitz; the singular cases of the
        Routh test are not continued since only the Hurwitz verdict is
        wanted).
    """
    c = _coefficients(poly, s)
    n = len(c) - 1
    width = n // 2 + 1
    r0 = c[0::2] + [sp.S.Zero] * (width - len(c[0::2]))
    r1 = c[1::2] + [sp.S.Zero] * (width - len(c[1::2]))
    rows = [r0, r1]
    while len(rows) < n + 1:
        prev, cur = rows[-2], rows[-1]
        if sp.cancel(cur[0]) == 0:
            break
        new = [sp.cancel((cur[0] * prev[j + 1] - prev[0] * cur[j + 1]) / cur[0]) for j in range(width - 1)]
        rows.append(new + [sp.S.Zero])
    return rows


def routh_conditions(poly: Any, s: sp.Symbol = S) -> list[sp.Basic]:
    """Routh-Hurwitz conditions of ``poly``: every first-column entry ``> 0``.

    Parameters
    ----------
    poly : sympy expression or sympy.Poly
        Polynomial in ``s`` (degree >= 1, symbolic coefficients allowed).
    s : sympy.Symbol, default ``s``
        The variable.

    Returns
    -------
    list of sympy relational or sympy boolean
        ``[a_n > 0, r_1 > 0, ..., r_n > 0]`` for the first column of
        :func:`routh_array`; entries that are numbers evaluate to
        ``sympy.true``/``sympy.false``.  The polynomial is Hurwitz (all roots
        with negative real part) iff all conditions hold.  If the array
        stopped at an identically zero entry, that entry's condition is
        ``sympy.false``.

    Examples
    --------
    >>> l1, l2, l3 = sp.symbols("l1 l2 l3")
    >>> [str(c) for c in routh_conditions(S**3 + l3 * S**2 + l2 * S + l1)]
    ['True', 'l3 > 0', '(-l1 + l2*l3)/l3 > 0', 'l1 > 0']
    """
    rows = routh_array(poly, s)
    return [sp.Gt(sp.factor(r[0]) if not r[0].is_number else r[0], 0) for r in rows]


def _exact(value: float) -> sp.Rational:
    """The rational number equal to the double ``value``."""
    return sp.Rational(float(value))


def _holds(cond: sp.Basic, subs: dict[sp.Symbol, Any]) -> bool:
    """Truth value of a Routh condition at exact numeric gains.

    An entry that is undefined there (an earlier first-column entry is zero)
    counts as not holding: the array cannot be continued, so the polynomial
    is not Hurwitz.
    """
    if cond in (sp.true, sp.false):
        return bool(cond)
    try:
        val = sp.cancel(cond.lhs.subs(subs))
    except (TypeError, ValueError, ZeroDivisionError):
        return False
    if not val.is_number or val.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        if val.free_symbols:
            raise ValueError(f"condition {cond} still depends on {sorted(map(str, val.free_symbols))}")
        return False
    return bool(val > 0)


# --------------------------------------------------------------------------
# error systems (derived, not typed in)
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class ErrorSystem:
    """Linear error dynamics on ``sigma = 0``: ``e' = A e``.

    Parameters
    ----------
    name : str
        ``"position.x"`` etc. or ``"yaw"``.
    state : tuple of sympy.Symbol
        The state ``e``.
    rhs : sympy.Matrix
        ``e'`` as derived from the error system and ``sigma = 0``.
    A : sympy.Matrix
        ``d rhs / d e``.
    gains : tuple of sympy.Symbol
        The surface coefficients appearing in ``A``.
    sigma : sympy.Expr
        The sliding variable whose zero set defines the dynamics.
    polynomial : sympy.Expr
        ``det(s I - A)``, expanded.
    """

    name: str
    state: tuple[sp.Symbol, ...]
    rhs: sp.Matrix
    A: sp.Matrix
    gains: tuple[sp.Symbol, ...]
    sigma: sp.Expr
    polynomial: sp.Expr


def characteristic_polynomial(A: sp.Matrix, s: sp.Symbol = S) -> sp.Expr:
    """``det(s I - A)``, expanded (Berkowitz determinant).

    Parameters
    ----------
    A : sympy.Matrix
        Square matrix (symbolic entries allowed).
    s : sympy.Symbol, default ``s``
        The variable of the polynomial.

    Returns
    -------
    sympy.Expr
        The characteristic polynomial, monic in ``s``, expanded.
    """
    n = A.shape[0]
    return sp.expand((s * sp.eye(n) - A).det(method="berkowitz"))


@functools.lru_cache(maxsize=None)
def position_error_system(axis: str) -> ErrorSystem:
    """Sliding-mode error dynamics of one position axis (eq. 40-43 / 48-49).

    Parameters
    ----------
    axis : {"x", "y", "z"}
        The position axis.

    Returns
    -------
    ErrorSystem
        State ``(e1, e2, e3)`` (the barred errors of the proof with exact
        estimates), gains ``(lambda_1j, lambda_2j, lambda_3j)``.

    Raises
    ------
    ValueError
        ``axis`` not one of :data:`AXES`.
    """
    if axis not in AXES:
        raise ValueError(f"axis must be one of {AXES}, got {axis!r}")
    e1, e2, e3, e4 = sp.symbols(f"e_1{axis} e_2{axis} e_3{axis} e_4{axis}", real=True)
    l1, l2, l3 = sp.symbols(f"lambda_1{axis} lambda_2{axis} lambda_3{axis}", real=True)
    sigma = e4 + l3 * e3 + l2 * e2 + l1 * e1  # eq. (30) with exact estimates
    (e4_on_surface,) = sp.solve(sp.Eq(sigma, 0), e4)
    rhs = sp.Matrix([e2, e3, e4_on_surface])  # eq. (48)-(49)
    state = (e1, e2, e3)
    A = rhs.jacobian(sp.Matrix(state))
    if sp.simplify(rhs - A * sp.Matrix(state)) != sp.zeros(3, 1):  # pragma: no cover - linear by construction
        raise AssertionError("position error dynamics are not linear")
    return ErrorSystem(f"position.{axis}", state, rhs, A, (l1, l2, l3), sigma, characteristic_polynomial(A))


@functools.lru_cache(maxsize=None)
def yaw_error_system() -> ErrorSystem:
    """Sliding-mode error dynamics of yaw, eq. (33): ``e1' = e2`` with ``e2 + lambda_4 e1 = 0``.

    Returns
    -------
    ErrorSystem
        State ``(e_psi1,)``, gain ``(lambda_4,)``, ``A = [[-lambda_4]]``.
    """
    e1, e2 = sp.symbols("e_psi1 e_psi2", real=True)
    l4 = sp.Symbol("lambda_4", real=True)
    sigma = e2 + l4 * e1
    (e2_on_surface,) = sp.solve(sp.Eq(sigma, 0), e2)
    rhs = sp.Matrix([e2_on_surface])
    A = rhs.jacobian(sp.Matrix([e1]))
    return ErrorSystem("yaw", (e1,), rhs, A, (l4,), sigma, characteristic_polynomial(A))


def companion_matrix(surface: SurfaceGains) -> np.ndarray:
    """The 9x9 matrix ``A`` of eq. (45) for the given diagonal ``Lambda_i``.

    Built from the derived per-axis blocks: state order
    ``(e_xi1, e_xi2, e_xi3)`` with each a 3-vector (x, y, z), as in the paper.

    Parameters
    ----------
    surface : SurfaceGains
        Sliding-surface gains; the diagonals ``Lambda1``, ``Lambda2``, ``Lambda3`` are read.

    Returns
    -------
    numpy.ndarray, shape (9, 9)
        The companion matrix ``A`` (float).
    """
    A = np.zeros((9, 9))
    for j, axis in enumerate(AXES):
        es = position_error_system(axis)
        vals = _axis_values(surface, j)
        Aj = np.array(es.A.subs(dict(zip(es.gains, vals))), dtype=float)
        for r in range(3):
            for c in range(3):
                A[3 * r + j, 3 * c + j] = Aj[r, c]
    return A


def _axis_values(surface: SurfaceGains, j: int) -> tuple[float, float, float]:
    return (surface.Lambda1[j], surface.Lambda2[j], surface.Lambda3[j])


# --------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------
def _fmt(x: float) -> str:
    return f"{float(x):.4g}"


def _fmt_root(z: complex) -> str:
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return _fmt(z.real)
    if abs(z.real) <= 1e-12 * max(1.0, abs(z)):
        z = complex(0.0, z.imag)
    return f"{_fmt(z.real)}{'+' if z.imag >= 0 else '-'}{_fmt(abs(z.imag))}j"


def _cleared(conds: Sequence[sp.Basic]) -> list[str]:
    """Display form of Routh conditions: denominators known positive are cleared.

    Entry ``i`` of the first column has the form ``num_i / den_i``; a factor
    of ``den_i`` that is the numerator of an earlier entry is positive when
    the earlier conditions hold, so ``entry_i > 0`` is shown as ``num_i > 0``
    (times the remaining factors).  Constant conditions (``1 > 0``) are dropped.
    """
    out: list[str] = []
    known: list[sp.Expr] = []
    for c in conds:
        if c in (sp.true, sp.false):
            out_c = None if c == sp.true else "False"
            if out_c:
                out.append(out_c)
            continue
        num, den = sp.fraction(sp.cancel(c.lhs))
        coef, facs = sp.factor_list(den)
        rest = sp.sign(coef)
        for base, mult in facs:
            if any(sp.expand(base - k) == 0 for k in known):
                continue
            if any(sp.expand(base + k) == 0 for k in known):
                rest *= (-1) ** mult
                continue
            rest *= base ** mult
        expr = sp.expand(num * rest)
        if not expr.is_number:
            out.append(f"{sp.sstr(expr)} > 0")
        known.append(sp.expand(num))
    return out


def _fmt_poly(coeffs: Sequence[float], var: str = "s") -> str:
    """``s^3 + s^2 + 9 s + 27`` from the coefficients (highest first)."""
    n = len(coeffs) - 1
    parts: list[str] = []
    for k, c in enumerate(coeffs):
        p = n - k
        c = float(c)
        if c == 0:
            continue
        mag = abs(c)
        mono = "" if p == 0 else (var if p == 1 else f"{var}^{p}")
        num = _fmt(mag) if (mag != 1 or p == 0) else ""
        term = f"{num} {mono}".strip() if num and mono else (num or mono)
        sign = "-" if c < 0 else "+"
        parts.append(term if not parts and sign == "+" else (f"-{term}" if not parts else f"{sign} {term}"))
    return " ".join(parts) if parts else "0"


def _roots(poly_exact: sp.Expr) -> list[complex]:
    """Roots with multiplicity: numpy roots of each square-free factor (accurate for repeated roots)."""
    _, factors = sp.sqf_list(sp.Poly(poly_exact, S))
    out: list[complex] = []
    for fac, mult in factors:
        coeffs = [float(c) for c in fac.all_coeffs()]
        out.extend([complex(z) for z in np.roots(coeffs)] * mult)
    out.sort(key=lambda z: (z.real, -z.imag))
    return out


def hurwitz_check(system: ErrorSystem, values: Sequence[float], *, check_id: str | None = None,
                  title: str | None = None) -> Check:
    """Routh-Hurwitz verdict of one error system for numeric gains, cross-checked by eigenvalues.

    Parameters
    ----------
    system : ErrorSystem
        From :func:`position_error_system` or :func:`yaw_error_system`.
    values : sequence of float
        Values of ``system.gains`` (same order).
    check_id, title : str, optional
        Defaults ``hurwitz.<system.name>`` and a generated title.

    Returns
    -------
    Check
        ``pass`` iff the Routh conditions hold *and* every eigenvalue of the
        numeric ``A`` has negative real part; ``fail`` if not Hurwitz, and
        ``fail`` too when Routh holds but a root is marginal (within
        :data:`MARGINAL_RTOL` of the axis, relative to the largest root), and
        ``fail`` (detail starting "BUG") if Routh and the eigenvalues otherwise
        disagree.  ``data``: ``polynomial`` (symbolic), ``polynomial_numeric``,
        ``conditions`` (symbolic first-column entries > 0, str),
        ``conditions_cleared`` (same with known-positive denominators
        cleared), ``values`` (gain name -> value), ``first_column``,
        ``condition_holds``, ``roots`` ([re, im] pairs, from the exact
        polynomial), ``eigenvalues`` ([re, im] of the numeric ``A``),
        ``routh_hurwitz``, ``eig_hurwitz``.

    Raises
    ------
    ValueError
        ``values`` does not have one value per gain of ``system``.
    """
    vals = [float(v) for v in values]
    if len(vals) != len(system.gains):
        raise ValueError(f"{system.name}: expected {len(system.gains)} values, got {len(vals)}")
    cid = check_id or f"hurwitz.{system.name}"
    ttl = title or f"{system.name} sliding dynamics are Hurwitz"
    exact = dict(zip(system.gains, (_exact(v) for v in vals)))
    conds = routh_conditions(system.polynomial, S)
    holds = [_holds(c, exact) for c in conds]
    poly_exact = sp.expand(system.polynomial.subs(exact))
    rows = routh_array(poly_exact, S)
    first_col = [float(r[0]) for r in rows]
    routh_ok = all(holds)
    A = np.array(system.A.subs(exact), dtype=float)
    eig = sorted((complex(z) for z in np.linalg.eigvals(A)), key=lambda z: (z.real, -z.imag))
    max_re = max(z.real for z in eig)
    scale = max(1.0, max(abs(z) for z in eig))
    marginal = abs(max_re) <= MARGINAL_RTOL * scale
    eig_ok = max_re < 0 and not marginal
    roots = _roots(poly_exact)
    coeffs = [float(c) for c in sp.Poly(poly_exact, S).all_coeffs()]
    poly_txt = _fmt_poly(coeffs)
    data: dict[str, Any] = {
        "polynomial": sp.sstr(system.polynomial),
        "polynomial_numeric": poly_txt,
        "conditions": [sp.sstr(c) for c in conds],
        "conditions_cleared": _cleared(conds),
        "values": {str(g): v for g, v in zip(system.gains, vals)},
        "first_column": first_col,
        "condition_holds": holds,
        "roots": [[z.real, z.imag] for z in roots],
        "eigenvalues": [[z.real, z.imag] for z in eig],
        "routh_hurwitz": routh_ok,
        "eig_hurwitz": eig_ok,
    }
    root_txt = ", ".join(_fmt_root(z) for z in roots)
    col = ", ".join(_fmt(x) for x in first_col)
    if routh_ok and marginal:  # exact: Hurwitz; a root as good as on the axis converges in no useful time
        detail = (f"{poly_txt}: Routh column {col} all > 0, but a root lies within {MARGINAL_RTOL:g} x "
                  f"{scale:.3g} of the imaginary axis (max Re = {max_re:.3g}): marginal, not a usable surface; "
                  f"roots {root_txt}")
        return Check(cid, ttl, "fail", detail, data)
    if routh_ok != eig_ok:
        detail = (f"BUG: Routh says {'Hurwitz' if routh_ok else 'not Hurwitz'} but the eigenvalues of A say "
                  f"{'Hurwitz' if eig_ok else 'not Hurwitz'} (max Re = {max_re:.3g}) for {poly_txt}")
        return Check(cid, ttl, "fail", detail, data)
    if routh_ok:
        return Check(cid, ttl, "pass", f"{poly_txt}: Routh column {col} all > 0; roots {root_txt}", data)
    cleared = _cleared(conds)
    bad = [cl for cl, c, h in zip(_cleared_aligned(conds, cleared), conds, holds) if not h]
    detail = f"{poly_txt} not Hurwitz: violates {'; '.join(bad)} (Routh column {col}); roots {root_txt}"
    return Check(cid, ttl, "fail", detail, data)


def _cleared_aligned(conds: Sequence[sp.Basic], cleared: list[str]) -> list[str]:
    """``cleared`` re-aligned with ``conds`` (constant conditions shown as themselves)."""
    it = iter(cleared)
    return [sp.sstr(c) if c in (sp.true, sp.false) else next(it) for c in conds]


def lambda_positive_check(surface: SurfaceGains) -> Check:
    """``Lambda_1..3`` positive definite diagonal (section 3.2.1).

    The gains are stored as diagonals, so the matrices are diagonal by
    construction; positive definiteness is then "every entry > 0".

    Parameters
    ----------
    surface : SurfaceGains
        Sliding-surface gains; ``Lambda1``, ``Lambda2``, ``Lambda3`` are read.

    Returns
    -------
    Check
        ``surface.Lambda.positive_definite``: ``pass`` iff every entry is > 0; ``data`` has the eigenvalues.
    """
    mats = {name: np.diag(getattr(surface, name)) for name in ("Lambda1", "Lambda2", "Lambda3")}
    eig = {name: np.linalg.eigvalsh(M).tolist() for name, M in mats.items()}
    bad = {name: [x for x in ev if not x > 0] for name, ev in eig.items()}
    bad = {k: v for k, v in bad.items() if v}
    data = {"eigenvalues": eig}
    title = "Lambda_1..3 positive definite diagonal"
    if bad:
        txt = "; ".join(f"{k} has eigenvalue(s) {', '.join(_fmt(x) for x in v)} <= 0" for k, v in bad.items())
        return Check("surface.Lambda.positive_definite", title, "fail", txt, data)
    lo = min(min(v) for v in eig.values())
    return Check("surface.Lambda.positive_definite", title, "pass",
                 f"all diagonal entries > 0 (smallest {_fmt(lo)})", data)


def surface_checks(surface: SurfaceGains | GainSet) -> list[Check]:
    """All sliding-surface checks for a gain set.

    Parameters
    ----------
    surface : SurfaceGains or GainSet
        The surface gains, or a gain set whose ``surface`` section is used.

    Returns
    -------
    list of Check
        ``surface.Lambda.positive_definite``, ``hurwitz.position.x``,
        ``hurwitz.position.y``, ``hurwitz.position.z``, ``hurwitz.yaw``.

    Raises
    ------
    TypeError
        ``surface`` is neither a :class:`~heli_sym.params.SurfaceGains` nor a :class:`~heli_sym.params.GainSet`.
    """
    if isinstance(surface, GainSet):
        surface = surface.surface
    if not isinstance(surface, SurfaceGains):
        raise TypeError(f"expected SurfaceGains or GainSet, got {type(surface).__name__}")
    out = [lambda_positive_check(surface)]
    for j, axis in enumerate(AXES):
        out.append(hurwitz_check(position_error_system(axis), _axis_values(surface, j),
                                 title=f"position {axis}: P_{axis}(s) Hurwitz (eq. 30, 45)"))
    out.append(hurwitz_check(yaw_error_system(), (surface.lambda4,), title="yaw: s + lambda_4 Hurwitz (eq. 33)"))
    return out
