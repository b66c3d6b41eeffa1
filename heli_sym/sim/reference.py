"""Piecewise analytic references P_r(t), psi_r(t) (paper section 5, eq. 51).

Each axis (``x``, ``y``, ``z``, ``psi``) is a list of pieces, each a sympy
expression in ``t`` valid up to its ``until`` time; the last piece extends to
``+inf`` and times before the first breakpoint (including ``t < 0``) use the
first piece.  At a breakpoint ``t_k`` the LEFT piece (``t <= t_k``) holds.
Derivatives are the exact piecewise ones (sympy ``diff``); impulses at
breakpoints are ignored (CONVENTIONS.md, "Reference (51)").

Derivative orders 0..4 are kept for every axis; :meth:`PiecewiseReference.evaluate`
and :meth:`PiecewiseReference.casadi` return orders 0..4 for positions and 0..2
for yaw.  :func:`smoothness` and :func:`continuity_class` *compute* where a
reference is not smooth, from the exact one-sided limits.

TOML / dict form (what :meth:`PiecewiseReference.from_dict` reads)::

    x = [{until = 4.0, expr = "t**2"}, {expr = "8*t - 16"}]
    z = [{expr = "-5"}]          # or simply  z = -5
    # a missing axis is the constant 0

Expressions may use numbers, ``t``, ``+ - * / **`` (``^`` is read as ``**``),
``pi`` and the functions in :data:`FUNCTIONS`; anything else is rejected with
a :class:`~heli_sym.errors.ConfigError`.
"""

from __future__ import annotations

import ast
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp
from sympy.parsing.sympy_parser import convert_xor, parse_expr, standard_transformations

from heli_sym._validate import int_digits
from heli_sym.errors import ConfigError

__all__ = [
    "MAX_MAGNITUDE",
    "T",
    "AXES",
    "MAX_ORDER",
    "PSI_ORDER",
    "FUNCTIONS",
    "MAX_CALL_DEPTH",
    "MAX_TREE_DEPTH",
    "MAX_DERIVATIVE_OPS",
    "MAX_PIECES",
    "MAX_TOTAL_OPS",
    "MAX_EXACT_INT",
    "parse_expression",
    "PiecewiseReference",
    "smoothness",
    "continuity_class",
    "hover_reference",
    "maneuver_reference",
    "builtin_reference",
]

#: Largest |value| of a reference or of a derivative the laws use: its square (a run's RMS error) stays finite.
MAX_MAGNITUDE = 1e150

#: The time symbol every reference expression is written in.
T = sp.Symbol("t", real=True)
#: Axis names, in the order positions x, y, z then yaw.
AXES = ("x", "y", "z", "psi")
#: Highest derivative order kept for every axis.
MAX_ORDER = 4
#: Derivative orders returned for yaw by ``evaluate`` / ``casadi`` (0..PSI_ORDER).
PSI_ORDER = 2
#: Whitelisted (smooth) functions allowed in expressions: sympy and CasADi versions.
FUNCTIONS = {
    "sin": (sp.sin, ca.sin), "cos": (sp.cos, ca.cos), "tan": (sp.tan, ca.tan),
    "exp": (sp.exp, ca.exp), "sqrt": (sp.sqrt, ca.sqrt), "log": (sp.log, ca.log),
    "sinh": (sp.sinh, ca.sinh), "cosh": (sp.cosh, ca.cosh), "tanh": (sp.tanh, ca.tanh),
    "atan": (sp.atan, ca.atan),
}
_CASADI_MODULE = {name: f for name, (_, f) in FUNCTIONS.items()} | {"pi": math.pi}
_OPS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.BitXor, ast.USub, ast.UAdd)
_MAX_LEN = 500
#: Calls of :data:`FUNCTIONS` inside one another at most (``sin(cos(t))`` is 2).
MAX_CALL_DEPTH = 4
#: Depth of an expression's syntax tree at most: each operator or call inside another is a level, so a chain
#: ``t+t+...+t`` of n terms is n + 1 deep (grouped, ``(t+t+t)+(t+t+t)``, it is not).
MAX_TREE_DEPTH = 60
#: Operations (``sympy.count_ops``) of each derivative of a piece at most: the law reads orders up to
#: :data:`MAX_ORDER`, whose size grows with nesting (20 nested sines took 83 s and 0.7 GB before this).
MAX_DERIVATIVE_OPS = 3000
#: Pieces of one axis at most (the step evaluates every piece; the maneuver has 6).
MAX_PIECES = 50
#: Operations of every derivative of every piece of a reference together at most (building one costs
#: about a millisecond per thousand operations, and the closed-loop step evaluates them all).
MAX_TOTAL_OPS = 20000
#: Largest magnitude of an exact integer (or a fraction's numerator and denominator) in an expression:
#: beyond 2^53 it is not a float any more, and CasADi takes no Python integer beyond 64 bits.
MAX_EXACT_INT = 2**53


# --------------------------------------------------------------------------
# safe expression parsing
# --------------------------------------------------------------------------
def parse_expression(text: Any, where: str, allow_t: bool = True) -> sp.Expr:
    """Parse a whitelisted expression string (or a number) into sympy.

    Parameters
    ----------
    text : str or int or float
        E.g. ``"10*sin(pi/4*(t - 2))"``, ``"pi/30"`` or ``-5``.
    where : str
        Location used in error messages, e.g. ``"reference.x[1].expr"``.
    allow_t : bool, optional
        Whether the symbol ``t`` may appear (False for plain constants).

    Returns
    -------
    sympy.Expr
        Real, finite expression whose only free symbol is :data:`T`.

    Raises
    ------
    ConfigError
        If the text is not a number or a whitelisted expression.
    """
    names = ("t, " if allow_t else "") + "pi, " + ", ".join(FUNCTIONS)
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ConfigError(f"{where}: expected an expression string or a number, got {type(text).__name__}")
    if not isinstance(text, str):
        if isinstance(text, int) and abs(text) > MAX_EXACT_INT:
            raise ConfigError(f"{where}: the integer {_short_int(text)} is beyond 2^53; write it as a float")
        if not math.isfinite(text):
            raise ConfigError(f"{where}: number must be finite, got {text}")
        return sp.Integer(text) if isinstance(text, int) else sp.Float(text)
    if len(text) > _MAX_LEN or not text.strip():
        raise ConfigError(f"{where}: expression must be 1..{_MAX_LEN} characters long")
    text = text.strip().replace("^", "**")  # ^ is a power (as sympy's convert_xor reads it), with its precedence
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise ConfigError(f"{where}: cannot parse {text!r}; write e.g. '10*sin(pi/4*(t - 2))' (explicit *)") from None
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    for node in ast.walk(tree):
        bad = None
        if isinstance(node, ast.Call):
            known = isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS
            if not known or node.keywords or len(node.args) != 1:
                bad = f"only one-argument calls of {', '.join(FUNCTIONS)} are allowed"
        elif isinstance(node, ast.Name):
            if id(node) not in called and node.id not in (("t", "pi") if allow_t else ("pi",)):
                bad = f"unknown name {node.id!r}; allowed: {names}"
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                bad = f"constant {node.value!r} is not a real number"
        elif not isinstance(node, (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Load) + _OPS):
            bad = f"{type(node).__name__} is not allowed; use numbers, {names} and + - * / **"
        if bad:
            raise ConfigError(f"{where}: {bad} (in {text!r})")
    calls, depth = _depths(tree.body)
    tail = f" (in {text[:60]!r}{'...' if len(text) > 60 else ''})"
    if calls > MAX_CALL_DEPTH:
        raise ConfigError(f"{where}: expression nested too deeply ({calls} calls inside one another, limit "
                          f"{MAX_CALL_DEPTH}): write it out flatter{tail}")
    if depth > MAX_TREE_DEPTH:  # a chain nests its operators: ((t + t) + t) + t
        raise ConfigError(f"{where}: expression nested too deeply (its syntax tree is {depth} deep, limit "
                          f"{MAX_TREE_DEPTH}; each operator inside another is a level, so a chain t+t+...+t of n terms "
                          f"is n + 1 deep): group a long chain in parentheses, (t+t+t)+(t+t+t), or "
                          f"shorten it, 6*t{tail}")
    _constant_value(tree.body, f"{where}: ", tail)
    local = {"t": T, "pi": sp.pi} | {name: f for name, (f, _) in FUNCTIONS.items()}
    expr = sp.sympify(parse_expr(text, local_dict=local,
                                 transformations=standard_transformations + (convert_xor,)))
    kind = "finite real expression in t" if allow_t else "finite real number"  # a duration may not hold t
    if expr.has(sp.I, sp.zoo, sp.oo, -sp.oo, sp.nan) or not expr.free_symbols <= {T}:
        raise ConfigError(f"{where}: {text!r} is not a {kind}")
    for a in expr.atoms(sp.Rational):  # what sympy folded, e.g. 99**9 (Integer is a Rational)
        if abs(a.p) > MAX_EXACT_INT or a.q > MAX_EXACT_INT:
            raise ConfigError(f"{where}: {text!r} holds an exact number beyond 2^53 ({_short_int(a.p)}"
                              f"{' / ' + _short_int(a.q) if a.q != 1 else ''}); write it as a float")
    for a in expr.atoms(sp.Float):
        if not math.isfinite(float(a)):
            raise ConfigError(f"{where}: {text!r} is not a {kind}")
    return expr


_FLOAT_OPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
              ast.Div: lambda a, b: a / b}
_FLOAT_FUNCTIONS = {name: getattr(math, name) for name in FUNCTIONS}


def _constant_value(node: ast.AST, where: str, tail: str) -> float | None:
    """The value of ``node`` in floats when it holds no ``t`` (else None), refusing what sympy cannot hold.

    Every part without ``t`` is evaluated here first, in plain floats: an exponent must come to
    at most 100 in size, and every value must stay finite and within 1e300.  Sympy builds exact
    numbers (``99**(99*99*99*99)``: 190 million digits) and evaluates constants to high precision
    (``sin(exp(exp(100)))``), either of which ran for minutes.
    """
    if isinstance(node, ast.Constant):
        if isinstance(node.value, int) and abs(node.value) > MAX_EXACT_INT:
            raise ConfigError(f"{where}the integer {_short_int(node.value)} is beyond 2^53; write it as a float "
                              f"(e.g. 1e20){tail}")
        return float(node.value)
    if isinstance(node, ast.Name):
        return math.pi if node.id == "pi" else None
    if isinstance(node, ast.UnaryOp):
        v = _constant_value(node.operand, where, tail)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.Call):
        v = _constant_value(node.args[0], where, tail)
        return None if v is None else _checked(lambda: _FLOAT_FUNCTIONS[node.func.id](v), where, tail)
    if isinstance(node, ast.BinOp):
        a, b = _constant_value(node.left, where, tail), _constant_value(node.right, where, tail)
        if isinstance(node.op, ast.Pow):
            if b is not None and abs(b) > 100:
                raise ConfigError(f"{where}an exponent must be at most 100 in size, got {b:.6g}{tail}")
            return None if a is None or b is None else _checked(lambda: math.pow(a, b), where, tail)
        return None if a is None or b is None else _checked(lambda: _FLOAT_OPS[type(node.op)](a, b), where, tail)
    return None


def _checked(f: Any, where: str, tail: str) -> float:
    """``f()``, a finite float within 1e300, else a ConfigError."""
    try:
        v = float(f())
    except (OverflowError, ZeroDivisionError, ValueError) as exc:
        raise ConfigError(f"{where}a constant part is not a finite real number ({exc}){tail}") from None
    if not abs(v) <= 1e300:
        raise ConfigError(f"{where}a constant part is beyond 1e300 or not finite{tail}")
    return v


def _depths(node: ast.AST) -> tuple[int, int]:
    """(calls nested inside one another, depth of the tree) below ``node``, without recursion."""
    worst_calls, worst_depth = 0, 0
    stack = [(node, 0, 1)]
    while stack:
        n, calls, depth = stack.pop()
        calls += isinstance(n, ast.Call)
        worst_calls, worst_depth = max(worst_calls, calls), max(worst_depth, depth)
        stack.extend((c, calls, depth + 1) for c in ast.iter_child_nodes(n))
    return worst_calls, worst_depth


def _short_int(n: int) -> str:
    """An integer for a message: itself when short, else its length."""
    return str(n) if abs(n) < 10**20 else f"of {int_digits(n)} digits"


def _derivatives(e: sp.Expr, where: str, budget: list[int]) -> tuple[sp.Expr, ...]:
    """``e`` and its derivatives up to :data:`MAX_ORDER`, each at most :data:`MAX_DERIVATIVE_OPS` operations.

    ``budget`` (one number, the operations the reference may still use, :data:`MAX_TOTAL_OPS` at
    first) is reduced by this piece's operations.
    """
    out = [e]
    for k in range(1, MAX_ORDER + 1):
        d = sp.diff(out[-1], T)
        n = sp.count_ops(d)
        if n > MAX_DERIVATIVE_OPS:
            raise ConfigError(f"{where}: too complex: its derivative of order {k} has {n} operations (limit "
                              f"{MAX_DERIVATIVE_OPS}; the law reads orders up to {MAX_ORDER}); simplify the expression")
        budget[0] -= n
        if budget[0] < 0:
            raise ConfigError(f"{where}: the reference is too complex: its pieces' derivatives have more than "
                              f"{MAX_TOTAL_OPS} operations together; use fewer or simpler pieces")
        out.append(d)
    return tuple(out)


# --------------------------------------------------------------------------
# the reference
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class _Piece:
    until: float | None
    expr: sp.Expr
    source: str
    derivs: tuple[sp.Expr, ...]  # orders 0..MAX_ORDER


class PiecewiseReference:
    """Piecewise analytic position and yaw reference with exact derivatives.

    Parameters
    ----------
    pieces : Mapping[str, Sequence[tuple[float | None, str | sympy.Expr | float]]]
        Per axis (``"x"``, ``"y"``, ``"z"``, ``"psi"``) a list of
        ``(until, expr)``; ``until`` strictly increasing and > 0, ``None`` for
        the last piece only.  A missing axis is the constant 0.
    name : str, optional
        Label used in reports.

    Raises
    ------
    ConfigError
        Unknown axis, bad expression, or bad ``until`` sequence (message names
        the axis and piece index).
    """

    def __init__(self, pieces: Mapping[str, Sequence[tuple[Any, Any]]], name: str = "custom") -> None:
        unknown = sorted(set(pieces) - set(AXES))
        if unknown:
            raise ConfigError(f"reference: unknown axis {unknown[0]!r}; use {', '.join(AXES)}")
        self.name = str(name)
        budget = [MAX_TOTAL_OPS]
        self._pieces = {a: self._build_axis(a, pieces.get(a, [(None, 0)]), budget) for a in AXES}
        self._untils = {a: np.array([p.until for p in self._pieces[a][:-1]], dtype=float) for a in AXES}
        self._np = {a: [sp.lambdify(T, list(p.derivs), modules="numpy") for p in ps] for a, ps in self._pieces.items()}
        self._ca = {a: [sp.lambdify(T, list(p.derivs), modules=[_CASADI_MODULE]) for p in ps]
                    for a, ps in self._pieces.items()}

    @staticmethod
    def _build_axis(axis: str, items: Sequence[tuple[Any, Any]], budget: list[int]) -> tuple[_Piece, ...]:
        if not items:
            raise ConfigError(f"reference.{axis}: needs at least one piece")
        if len(items) > MAX_PIECES:
            raise ConfigError(f"reference.{axis}: {len(items)} pieces, at most {MAX_PIECES}; the step evaluates "
                              "every piece, so split the flight or join pieces")
        out, last = [], -math.inf
        for i, (until, expr) in enumerate(items):
            where = f"reference.{axis}[{i}]"
            if i == len(items) - 1:
                if until is not None:
                    raise ConfigError(f"{where}: the last piece must not have 'until' (it extends to +inf)")
            else:
                if until is None:
                    raise ConfigError(f"{where}: every piece but the last needs 'until' (end time in s)")
                if isinstance(until, bool) or not isinstance(until, (int, float)) or not math.isfinite(until):
                    raise ConfigError(f"{where}.until: expected a finite number of seconds, got {until!r}")
                if until <= max(last, 0.0):
                    raise ConfigError(f"{where}.until: {until} must be " + (f"> the previous 'until' ({last})"
                                      if i else "> 0 (the reference starts at t = 0)"))
                until = last = float(until)
            e = expr if isinstance(expr, sp.Basic) else parse_expression(expr, f"{where}.expr")
            if not e.free_symbols <= {T}:
                raise ConfigError(f"{where}.expr: only the symbol t is allowed, got {sorted(map(str, e.free_symbols))}")
            src = expr if isinstance(expr, str) else str(e)
            out.append(_Piece(until, e, src, _derivatives(e, f"{where}.expr", budget)))
        return tuple(out)

    # ---- introspection ---------------------------------------------------
    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Sorted union of all axes' breakpoint times (s)."""
        return tuple(sorted({float(u) for a in AXES for u in self._untils[a]}))

    def pieces(self, axis: str) -> tuple[tuple[float | None, sp.Expr], ...]:
        """``(until, sympy expression)`` of each piece of ``axis``.

        Parameters
        ----------
        axis : {"x", "y", "z", "psi"}
            The axis.

        Returns
        -------
        tuple of (float or None, sympy.Expr)
            ``until`` [s] is None for the last piece.
        """
        return tuple((p.until, p.expr) for p in self._pieces[axis])

    def derivative_exprs(self, axis: str, piece: int) -> tuple[sp.Expr, ...]:
        """Sympy derivatives (orders 0..4) of piece ``piece`` of ``axis``.

        Parameters
        ----------
        axis : {"x", "y", "z", "psi"}
            The axis.
        piece : int
            Index of the piece, in the order of :meth:`pieces`.

        Returns
        -------
        tuple of sympy.Expr
            Orders 0..:data:`MAX_ORDER` in ``t``.
        """
        return self._pieces[axis][piece].derivs

    def to_dict(self) -> dict[str, list[dict[str, Any]]]:
        """TOML-ready spec ``{axis: [{"until": float, "expr": str}, ..., {"expr": str}]}``."""
        return {a: [({"until": p.until} if p.until is not None else {}) | {"expr": p.source} for p in ps]
                for a, ps in self._pieces.items()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], name: str = "custom") -> PiecewiseReference:
        """Build from the TOML/dict spec (see module docstring).

        Parameters
        ----------
        d : Mapping
            ``{axis: [{"until": float, "expr": str}, ..., {"expr": str}]}``; an
            axis may also be a single number or expression string.
        name : str, optional
            Label used in reports.

        Returns
        -------
        PiecewiseReference

        Raises
        ------
        ConfigError
            On any malformed entry, naming the axis and piece index.
        """
        if not isinstance(d, Mapping):
            raise ConfigError(f"reference: expected a table of axes ({', '.join(AXES)}), got {type(d).__name__}")
        pieces = {}
        for axis, items in d.items():
            if axis not in AXES:
                raise ConfigError(f"reference: unknown axis {axis!r}; use {', '.join(AXES)}")
            if isinstance(items, (str, int, float)) and not isinstance(items, bool):
                items = [{"expr": items}]
            if not isinstance(items, list) or not items:
                raise ConfigError(f"reference.{axis}: expected a non-empty list of {{until, expr}} tables")
            pieces[axis] = []
            for i, item in enumerate(items):
                if not isinstance(item, Mapping):
                    raise ConfigError(f"reference.{axis}[{i}]: expected a table {{until = ..., expr = \"...\"}}")
                extra = sorted(set(item) - {"until", "expr"})
                if extra:
                    raise ConfigError(f"reference.{axis}[{i}]: unknown key {extra[0]!r}; allowed: until, expr")
                if "expr" not in item:
                    raise ConfigError(f"reference.{axis}[{i}]: missing 'expr'")
                pieces[axis].append((item.get("until"), item["expr"]))
        return cls(pieces, name=name)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PiecewiseReference):
            return NotImplemented
        return all(len(self._pieces[a]) == len(other._pieces[a]) and all(
            p.until == q.until and sp.simplify(p.expr - q.expr) == 0
            for p, q in zip(self._pieces[a], other._pieces[a])) for a in AXES)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"PiecewiseReference(name={self.name!r}, breakpoints={list(self.breakpoints)})"

    # ---- evaluation --------------------------------------------------------
    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference and derivatives at time(s) ``t`` (numpy).

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) in s.

        Returns
        -------
        P_derivs : ndarray, shape (5, 3) or (N, 5, 3)
            Row k is the k-th derivative of (x_r, y_r, z_r).
        psi_derivs : ndarray, shape (3,) or (N, 3)
            psi_r, psi_r', psi_r''.
        """
        tt = np.asarray(t, dtype=float)
        if tt.ndim > 1:
            raise ConfigError(f"reference.evaluate: t must be a scalar or 1-D array, got shape {tt.shape}")
        ts = np.atleast_1d(tt)
        # (axis, order, sample) so every piece writes contiguous rows; returned as (sample, order, axis) views
        out = np.empty((len(AXES), MAX_ORDER + 1, ts.size))
        ordered = ts.size < 2 or bool(np.all(ts[1:] >= ts[:-1]))  # False with a NaN time too
        for j, axis in enumerate(AXES):
            if ordered:  # increasing times (a simulation's k h): piece k is one slice, found by bisection
                cut = np.concatenate([[0], np.searchsorted(ts, self._untils[axis], side="right"), [ts.size]])
                parts = [slice(int(a), int(b)) for a, b in zip(cut[:-1], cut[1:])]
            else:
                idx = np.searchsorted(self._untils[axis], ts, side="left")  # t <= t_k -> piece k
                parts = [idx == k for k in range(len(self._np[axis]))]
            for f, rows in zip(self._np[axis], parts):
                sub = ts[rows]
                if sub.size:
                    for order, v in enumerate(f(sub)):
                        out[j, order, rows] = v
        P, psi = out[:3].transpose(2, 1, 0), out[3, : PSI_ORDER + 1].T
        return (P[0], psi[0]) if tt.ndim == 0 else (P, psi)

    def first_nonfinite(self, t: np.ndarray) -> dict[str, Any] | None:
        """The first sample of ``t`` where the reference or a derivative the laws use is NaN, inf or beyond 1e150.

        Parameters
        ----------
        t : array_like, shape (N,)
            Increasing sample times in s (the controller's, ``k h``).

        Returns
        -------
        dict or None
            ``{"axis": str, "order": int, "t": float, "expr": str}`` (``expr`` the source of
            the piece in force), or None when every value and derivative (orders 0..4 for
            positions, 0..2 for yaw) is finite at every sample.
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        with np.errstate(all="ignore"):
            P, psi = self.evaluate(ts)
        with np.errstate(invalid="ignore"):  # beyond MAX_MAGNITUDE a run's squared errors overflow: not finite either
            bad_P = ~(np.abs(P) <= MAX_MAGNITUDE)  # (N, 5, 3); NaN fails the comparison
            bad_psi = ~(np.abs(psi) <= MAX_MAGNITUDE)  # (N, 3)
        rows = np.nonzero(bad_P.any(axis=(1, 2)) | bad_psi.any(axis=1))[0]
        if not rows.size:
            return None
        i = int(rows[0])
        hits = [(k, AXES[j]) for j in range(3) for k in range(MAX_ORDER + 1) if bad_P[i, k, j]]
        hits += [(k, "psi") for k in range(PSI_ORDER + 1) if bad_psi[i, k]]
        order, axis = min(hits)
        piece = int(np.searchsorted(self._untils[axis], ts[i], side="left"))
        return {"axis": axis, "order": int(order), "t": float(ts[i]), "expr": self._pieces[axis][piece].source}

    def casadi(self, t: ca.SX | ca.MX) -> tuple[ca.SX | ca.MX, ca.SX | ca.MX]:
        """Reference and derivatives as CasADi expressions of a scalar ``t``.

        Parameters
        ----------
        t : casadi.SX or casadi.MX (or DM / float), scalar
            Time in s.

        Returns
        -------
        P_derivs : same type as ``t``, shape (15, 1)
            ``[P, P', P'', P''', P'''']``, each block (x, y, z).
        psi_derivs : same type as ``t``, shape (3, 1)
            ``[psi, psi', psi'']``.
        """
        if isinstance(t, (int, float)) and not isinstance(t, bool):
            t = ca.DM(float(t))
        if not isinstance(t, (ca.SX, ca.MX, ca.DM)) or t.numel() != 1:
            raise ConfigError("reference.casadi: t must be a scalar casadi SX/MX/DM or a float")
        kind = type(t)
        cast = lambda v: v if isinstance(v, (ca.SX, ca.MX, ca.DM)) else kind(float(v))  # noqa: E731
        cols = {}
        for axis in AXES:
            vals = [[cast(v) for v in f(t)] for f in self._ca[axis]]
            col = vals[-1]
            for k in range(len(vals) - 2, -1, -1):
                tk = float(self._untils[axis][k])
                col = [ca.if_else(t <= tk, left, right) for left, right in zip(vals[k], col)]
            cols[axis] = col
        P = ca.vertcat(*[cols[a][k] for k in range(MAX_ORDER + 1) for a in AXES[:3]])
        return P, ca.vertcat(*cols["psi"][: PSI_ORDER + 1])


# --------------------------------------------------------------------------
# smoothness
# --------------------------------------------------------------------------
def smoothness(reference: PiecewiseReference, max_order: int = MAX_ORDER, tol: float = 1e-9) -> list[dict[str, Any]]:
    """Derivative jumps at every breakpoint, computed from exact one-sided limits.

    Parameters
    ----------
    reference : PiecewiseReference
        The reference to examine.
    max_order : int, default MAX_ORDER
        Highest derivative order examined (0..4).
    tol : float, default 1e-9
        Absolute jump below which a derivative counts as continuous.

    Returns
    -------
    list of dict
        One entry per (axis, breakpoint) where some order 0..max_order jumps:
        ``{"axis": str, "t": float, "first_discontinuous_order": int,
        "jumps": {order: right_limit - left_value}}`` (only jumping orders),
        ordered by axis (x, y, z, psi) then time.

    Raises
    ------
    ConfigError
        ``max_order`` not an integer in 0..:data:`MAX_ORDER`.
    """
    if isinstance(max_order, bool) or not isinstance(max_order, int) or not 0 <= max_order <= MAX_ORDER:
        raise ConfigError(f"smoothness: max_order must be an integer in 0..{MAX_ORDER}, got {max_order!r}")
    found = []
    for axis in AXES:
        ps = reference._pieces[axis]
        for left, right in zip(ps[:-1], ps[1:]):
            tk = sp.Rational(repr(left.until))  # exact breakpoint
            jumps = {}
            for k in range(max_order + 1):
                jump = float(sp.N(right.derivs[k].subs(T, tk) - left.derivs[k].subs(T, tk), 30))
                if abs(jump) > tol:
                    jumps[k] = jump
            if jumps:
                found.append({"axis": axis, "t": left.until, "first_discontinuous_order": min(jumps), "jumps": jumps})
    return found


def continuity_class(reference: PiecewiseReference, axis: str, max_order: int = MAX_ORDER, tol: float = 1e-9) -> int:
    """Highest k such that derivatives 0..k of ``axis`` are continuous everywhere.

    Parameters
    ----------
    reference : PiecewiseReference
        The reference to examine.
    axis : {"x", "y", "z", "psi"}
        The axis.
    max_order, tol : int, float, default MAX_ORDER, 1e-9
        As in :func:`smoothness`.

    Returns
    -------
    int
        k for a C^k axis, ``max_order`` if no order up to ``max_order`` jumps,
        ``-1`` if the value itself jumps.

    Raises
    ------
    ConfigError
        Unknown ``axis``, or a ``max_order`` :func:`smoothness` refuses.
    """
    if axis not in AXES:
        raise ConfigError(f"continuity_class: unknown axis {axis!r}; use {', '.join(AXES)}")
    orders = [f["first_discontinuous_order"] for f in smoothness(reference, max_order, tol) if f["axis"] == axis]
    return min(orders) - 1 if orders else max_order


# --------------------------------------------------------------------------
# built-in references
# --------------------------------------------------------------------------
def hover_reference() -> PiecewiseReference:
    """Section 5.1 hover set-point: P_r = 0, psi_r = 0 for all t.

    Returns
    -------
    PiecewiseReference
    """
    return PiecewiseReference({}, name="hover")


def maneuver_reference() -> PiecewiseReference:
    """Section 5.2 maneuver trajectory, eq. (51) exactly.

    The paper prints ``z_r(t) = -5, t <= 0s``; that is a typo for ``t >= 0``
    (CONVENTIONS.md): z_r = -5 m (5 m above the origin, NED) for all t.
    The paper's ``0.1 pi (t - 20)`` for psi_r is written as ``pi/10*(t - 20)``.

    Returns
    -------
    PiecewiseReference
    """
    return PiecewiseReference({
        "x": [(4.0, "t**2"), (8.0, "8*t - 16"), (12.0, "-t**2 + 24*t - 80"), (20.0, "64"),
              (40.0, "74 + 10*cos(pi/10*(t - 20) - pi)"), (None, "64")],
        "y": [(2.0, "0"), (10.0, "10*sin(pi/4*(t - 2))"), (20.0, "0"),
              (40.0, "10*sin(pi/10*(t - 20) - pi)"), (None, "0")],
        "z": [(None, "-5")],  # paper: "t <= 0s", a typo for t >= 0
        "psi": [(20.0, "0"), (40.0, "pi/10*(t - 20)"), (None, "2*pi")],
    }, name="maneuver")


_BUILTINS = {"hover": hover_reference, "maneuver": maneuver_reference}


def builtin_reference(name: str) -> PiecewiseReference:
    """Built-in reference by name (``"hover"`` or ``"maneuver"``).

    Parameters
    ----------
    name : {"hover", "maneuver"}
        ``"hover"``: the set-point P_r = 0, psi_r = 0 (section 5.1); ``"maneuver"``: eq. (51) (section 5.2).

    Returns
    -------
    PiecewiseReference
        Built once per process and shared.

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the known ones).
    """
    if not isinstance(name, str) or name not in _BUILTINS:
        raise ConfigError(f"unknown reference {name!r}; use one of {', '.join(_BUILTINS)} or a table of pieces")
    return _cached_builtin(name)


@functools.lru_cache(maxsize=None)
def _cached_builtin(name: str) -> PiecewiseReference:
    return _BUILTINS[name]()
