"""Dynamic extension and input-output linearization, eq. (5)-(9), derived.

The nominal model (3) is extended with two integrators of the main-rotor thrust (states ``T_m``, ``T_m_dot``; new
input ``T~_m = T_m_ddot``), and the outputs ``P`` and ``psi`` are differentiated along the extended vector field by
Lie derivatives.  The terms the controller needs are *identified* from the result, never typed in:

* ``f_p``   -- the drift part of ``P^(4)``            (eq. 5-6)
* ``K(T_m)`` -- ``-m R^T`` times the input part of ``P^(4)`` (eq. 5-6)
* ``f_psi`` -- the drift part of ``psi_ddot``          (eq. 7)
* the disturbance channels ``d_1, d_2, d_3``          (eq. 8-9)

The same chain is computed in CasADi SX (numerics, code generation) and, for the pieces shown as closed forms, in
sympy.  The paper's printed equations (:mod:`heli_sym.model.printed`) are then checked as claims.

:func:`derive_terms` keeps its CasADi Functions in the disk cache (:mod:`heli_sym.disk_cache`; serialised; named by the
hash of this module's and the plant module's source, the helicopter parameters and the CasADi version), so a process
that only flies or ships compiled code (a campaign worker) loads them in milliseconds instead of building the SX
graphs again (seconds).
"""

from __future__ import annotations

import functools
import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from heli_sym import disk_cache, jit, progress
from heli_sym.model.plant import (
    CASADI,
    SYMPY,
    Backend,
    entries,
    attitude_kinematics,
    rotation_matrix,
)
from heli_sym.params import HelicopterParams

__all__ = ["N_EXT", "STATE_NAMES", "EXT_NAMES", "INPUT_NAMES", "DIST_NAMES", "ExtendedSystem", "extended_system",
           "sample_points", "eval_many", "simplify_trig", "symbolic_zero", "DerivedTerms", "TERM_FUNCTIONS", "derive_terms", "terms_cache_path", "export_terms", "import_terms", "sympy_forms",
           "forms_cache_path"]

N_EXT = 14  # extended state dimension n_e
STATE_NAMES = ["x", "y", "z", "V_x", "V_y", "V_z", "phi", "theta", "psi", "p", "q", "r"]
EXT_NAMES = STATE_NAMES + ["T_m", "T_m_dot"]
INPUT_NAMES = ["tau_phi", "tau_theta", "tau_psi", "T_m_ddot"]  # u~ of section 2.2
DIST_NAMES = ["f_d1", "f_d2", "f_d3", "tau_d1", "tau_d2", "tau_d3"]


# --------------------------------------------------------------------------
# the extended system
# --------------------------------------------------------------------------
@dataclass
class ExtendedSystem:
    """X_dot = f(X) + G(X) u~ + E(X) w, with w = [f_d; tau_d]."""

    be: Backend
    X: Any
    u: Any
    w: Any
    f: Any
    G: Any
    E: Any

    def lie(self, h: Any) -> Any:
        """L_f h."""
        return self.be.jacobian(h, self.X) @ self.f

    def input_gain(self, h: Any) -> Any:
        """L_G h (row per entry of h, column per input)."""
        return self.be.jacobian(h, self.X) @ self.G

    def disturbance_gain(self, h: Any) -> Any:
        """L_E h."""
        return self.be.jacobian(h, self.X) @ self.E


def _symbols(be: Backend, names: list[str], label: str) -> Any:
    if be is SYMPY:
        return sp.Matrix(sp.symbols(" ".join(names), real=True))
    return ca.vertcat(*[ca.SX.sym(n) for n in names]) if names else ca.SX.sym(label, 0)


def extended_system(params: HelicopterParams, be: Backend = CASADI) -> ExtendedSystem:
    """Build the 14-state dynamic extension of model (3) in backend ``be``.

    ``X = [P, V, Theta, Omega, T_m, T_m_dot]``, ``u~ = [tau~_phi, tau~_theta, tau~_psi, T~_m]``; disturbances enter
    as in eq. (1): f_d on V_dot and tau_d on Omega_dot (Omega_dot = tau~ + tau_d).

    Parameters
    ----------
    params : HelicopterParams
        Helicopter parameters; ``m`` and ``g`` are read (symbols allowed with ``SYMPY``).
    be : Backend, default CASADI
        Backend the system is built in (CasADi SX or sympy).

    Returns
    -------
    ExtendedSystem
    """
    X = _symbols(be, EXT_NAMES, "X")
    u = _symbols(be, INPUT_NAMES, "u")
    w = _symbols(be, DIST_NAMES, "w")
    Xe = entries(X)
    V, Theta, Omega = be.vector(Xe[3:6]), be.vector(Xe[6:9]), be.vector(Xe[9:12])
    T_m, T_m_dot = Xe[12], Xe[13]
    ue, we = entries(u), entries(w)
    e3 = be.vector([0, 0, 1])
    R = rotation_matrix(Theta, be)
    V_dot = params.g * e3 - (1 / params.m) * (R @ e3) * T_m + be.vector(we[0:3])
    Theta_dot = attitude_kinematics(Theta, be) @ Omega
    Omega_dot = be.vector(ue[0:3]) + be.vector(we[3:6])
    F = be.vector(entries(V) + entries(V_dot) + entries(Theta_dot) + entries(Omega_dot) + [T_m_dot, ue[3]])
    zero_u = dict(zip(ue, [0] * 4)) if be is SYMPY else None
    if be is SYMPY:
        f = F.subs({**zero_u, **dict(zip(we, [0] * 6))})
    else:
        f = ca.substitute(F, ca.vertcat(u, w), ca.DM.zeros(10))
    G = be.jacobian(F, u)
    E = be.jacobian(F, w)
    return ExtendedSystem(be, X, u, w, f, G, E)


# --------------------------------------------------------------------------
# sampling and symbolic-zero tools
# --------------------------------------------------------------------------
def sample_points(n: int = 1000, seed: int = 2026) -> dict[str, np.ndarray]:
    """Random evaluation points away from the singular set (|phi|, |theta| < 1.3 rad, T_m > 1 N).

    Parameters
    ----------
    n, seed : int, default 1000, 2026
        Number of points, and the seed of ``numpy.random.default_rng``.

    Returns
    -------
    dict of numpy.ndarray
        ``"X"`` (14, n) extended states (SI, rad, N), ``"u"`` (4, n) inputs u~, ``"w"`` (6, n) disturbances.
    """
    rng = np.random.default_rng(seed)
    X = np.empty((N_EXT, n))
    X[0:3] = rng.uniform(-50, 50, (3, n))
    X[3:6] = rng.uniform(-10, 10, (3, n))
    X[6:8] = rng.uniform(-1.3, 1.3, (2, n))
    X[8] = rng.uniform(-np.pi, np.pi, n)
    X[9:12] = rng.uniform(-3, 3, (3, n))
    X[12] = rng.uniform(1, 200, n)
    X[13] = rng.uniform(-50, 50, n)
    return {"X": X, "u": rng.uniform(-100, 100, (4, n)), "w": rng.uniform(-2, 2, (6, n))}


def eval_many(exprs: list[Any], ext: ExtendedSystem, pts: dict[str, np.ndarray]) -> list[np.ndarray]:
    """Evaluate CasADi expressions of (X, u, w) at every sample (vectorised with map).

    Parameters
    ----------
    exprs : list of casadi.SX
        Expressions in ``ext.X``, ``ext.u`` and ``ext.w``.
    ext : ExtendedSystem
        The CasADi extended system the expressions are built on.
    pts : dict of numpy.ndarray
        Samples as from :func:`sample_points` (``"X"``, ``"u"``, ``"w"``, one column per point).

    Returns
    -------
    list of numpy.ndarray
        One array of shape (rows, cols, n) per expression.
    """
    fn = ca.Function("claims", [ext.X, ext.u, ext.w], [ca.densify(e) for e in exprs])
    n = pts["X"].shape[1]
    outs = fn.map(n)(pts["X"], pts["u"], pts["w"])
    outs = outs if isinstance(outs, (list, tuple)) else [outs]
    return [np.array(o).reshape(ca.densify(e).shape[0], ca.densify(e).shape[1], n, order="F") for e, o in zip(exprs, outs)]


def _trig_symbols(angles: list[sp.Symbol]) -> tuple[dict, list[tuple[sp.Symbol, sp.Symbol, sp.Symbol]]]:
    subs, cs = {}, []
    for a in angles:
        s, c = sp.Symbol(f"s_{a.name}"), sp.Symbol(f"c_{a.name}")
        subs.update({sp.tan(a): s / c, sp.sin(a): s, sp.cos(a): c})
        cs.append((a, s, c))
    return subs, cs


def _reduce_poly(num: sp.Expr, cs: list[tuple[sp.Symbol, sp.Symbol, sp.Symbol]]) -> sp.Expr:
    """Reduce a polynomial in (s, c) to degree <= 1 in every c using c^2 = 1 - s^2."""
    num = sp.expand(num)
    for _, s, c in cs:
        if num == 0:
            break
        poly = sp.Poly(num, c)
        num = sp.expand(sum(coef * c ** (k % 2) * (1 - s**2) ** (k // 2) for (k,), coef in poly.terms()))
    return num


def _reduce_trig(expr: sp.Expr, angles: list[sp.Symbol]) -> sp.Expr:
    """Canonical numerator of a rational trigonometric expression modulo sin^2 + cos^2 = 1.

    sin/cos/tan of each angle become independent symbols s, c; the numerator of the combined fraction is reduced to
    degree <= 1 in every c.  The result is zero exactly when ``expr`` is identically zero.
    """
    subs, cs = _trig_symbols(angles)
    num, _ = sp.fraction(sp.together(sp.sympify(expr).subs(subs)))
    return _reduce_poly(num, cs)


def simplify_trig(e: sp.Expr, angles: list[sp.Symbol]) -> sp.Expr:
    """A readable closed form, fast: reduce num. and den. modulo sin^2 + cos^2 = 1, factor, map back to sin/cos.

    Parameters
    ----------
    e : sympy.Expr
        Rational expression in sin/cos/tan of ``angles``.
    angles : list of sympy.Symbol
        The angles whose sin^2 + cos^2 = 1 is used.

    Returns
    -------
    sympy.Expr
    """
    subs, cs = _trig_symbols(angles)
    num, den = sp.fraction(sp.together(sp.sympify(e).subs(subs)))
    swapped = [(a, c, s) for a, s, c in cs]  # reduce powers of sin instead of cos
    num = min((sp.factor(_reduce_poly(num, k)) for k in (cs, swapped)), key=sp.count_ops)
    den = min((sp.factor(_reduce_poly(den, k)) for k in (cs, swapped)), key=sp.count_ops)
    out = num / den
    back = {}
    for a, s, c in cs:
        back.update({s: sp.sin(a), c: sp.cos(a)})
    return out.subs(back)


def symbolic_zero(M: Any, angles: list[sp.Symbol]) -> list[tuple[int, int]]:
    """Entries (row, col) of a sympy matrix that are *not* identically zero.

    Parameters
    ----------
    M : sympy.Matrix or matrix-like
        Rational trigonometric entries in ``angles``.
    angles : list of sympy.Symbol
        The angles whose sin^2 + cos^2 = 1 decides zero.

    Returns
    -------
    list of (int, int)
    """
    M = sp.Matrix(M)
    return [(i, j) for i in range(M.rows) for j in range(M.cols) if _reduce_trig(M[i, j], angles) != 0]


# --------------------------------------------------------------------------
# relative degree
# --------------------------------------------------------------------------
# --------------------------------------------------------------------------
# the derivation result
# --------------------------------------------------------------------------
def _fn(name: str, args: list[tuple[str, Any]], out: tuple[str, Any]) -> ca.Function:
    return ca.Function(name, [a for _, a in args], [out[1]], [n for n, _ in args], [out[0]])


def _chain(ext: ExtendedSystem, h: Any, order: int) -> list[Any]:
    """[h, L_f h, ..., L_f^order h]."""
    out = [h]
    for _ in range(order):
        out.append(ext.lie(out[-1]))
    return out


#: The Functions of :class:`DerivedTerms`, in order (what the disk cache holds).
TERM_FUNCTIONS = ("f_p", "K", "f_psi", "g_psi", "xi3", "xi4", "psi_dot", "d1", "d2", "d3")
#: The modules whose code builds the terms (their source is part of the cache key).
_BUILDERS = ("derivation.py", "plant.py")
_CACHE_FORMAT = "heli-sym derived terms 1"


@dataclass
class DerivedTerms:
    """The CasADi Functions a controller needs (see :class:`heli_sym.verify.claims.Derivation`), without the checks.

    :attr:`pieces` holds the symbolic intermediate results the claim checks reuse;
    terms loaded from the disk cache derive them again on first use.
    """

    params: HelicopterParams
    f_p: ca.Function
    K: ca.Function
    f_psi: ca.Function
    g_psi: ca.Function
    xi3: ca.Function
    xi4: ca.Function
    psi_dot: ca.Function
    d1: ca.Function
    d2: ca.Function
    d3: ca.Function
    _pieces: dict[str, Any] | None = field(default=None, repr=False)
    #: Where the Functions came from: ``"derived"`` (built here) or ``"cache"`` (loaded from disk).
    source: str = "derived"

    @property
    def pieces(self) -> dict[str, Any]:
        """The symbolic intermediate results (derived on first use when the terms came from the cache)."""
        if self._pieces is None:
            self._pieces = _derive(self.params)._pieces
        return self._pieces


def terms_cache_path(params: HelicopterParams) -> Path:
    """The disk-cache entry of :func:`derive_terms` for ``params``.

    Named by :func:`heli_sym.jit.content_hash` of the source of the modules that build the terms (this one and
    :mod:`heli_sym.model.plant`), the parameters and the CasADi version: a change to any of them is a different entry.

    Parameters
    ----------
    params : HelicopterParams
        Helicopter parameters.

    Returns
    -------
    pathlib.Path
        In :func:`heli_sym.jit.cache_dir`.
    """
    here = Path(__file__).parent
    key = jit.content_hash(_CACHE_FORMAT, *((here / f).read_bytes() for f in _BUILDERS), repr(params),
                           ca.__version__)
    return jit.cache_dir() / f"derived_terms_{key[:20]}.json"


def _pack(terms: DerivedTerms) -> bytes:
    fns = {n: getattr(terms, n).serialize() for n in TERM_FUNCTIONS}
    return json.dumps({"format": _CACHE_FORMAT, "functions": fns}, sort_keys=True).encode()


def _unpack(data: bytes) -> dict[str, ca.Function] | None:
    """The Functions of a cache entry, or None when it is not a complete one of this format."""
    try:
        doc = json.loads(data)
        fns = {n: ca.Function.deserialize(doc["functions"][n]) for n in TERM_FUNCTIONS}
    except (ValueError, KeyError, TypeError, RuntimeError):
        return None
    if doc.get("format") != _CACHE_FORMAT or any(f.name() != n for n, f in fns.items()):
        return None
    return fns


@functools.lru_cache(maxsize=4)
def derive_terms(params: HelicopterParams | None = None) -> DerivedTerms:
    """Derive f_p, K(T_m), f_psi, the psi input row, xi_3, xi_4, psi_dot and d_1..d_3.

    The Lie-derivative work of :func:`derive` without the claim checks and the relative-degree analysis: what
    controllers and simulations need.  The Functions are cached on disk (:func:`terms_cache_path`, checksummed like a
    compiled library); a corrupt entry is derived again with one line on stderr, an unwritable cache is skipped.

    Parameters
    ----------
    params : HelicopterParams, optional
        Helicopter parameters; the paper's eq. (50) by default.

    Returns
    -------
    DerivedTerms
        ``source`` says whether they were derived or loaded.
    """
    if params is None:
        params = HelicopterParams()
    try:
        path: Path | None = terms_cache_path(params)
    except OSError:  # the package's source cannot be read (e.g. a zip import): no cache
        path = None
    if path is not None:
        data = disk_cache.read_cached(path)
        fns = _unpack(data) if data is not None else None
        if data is not None and fns is None:
            progress.note(f"cached {path} is not a derivation of this version: rebuilding it")
        if fns is not None:
            return DerivedTerms(params, **fns, source="cache")
    terms = _derive(params)
    if path is not None:
        disk_cache.write_cached(path, _pack(terms))
    return terms


def export_terms(params: HelicopterParams) -> dict[str, Any] | None:
    """The cache entry of :func:`derive_terms` for ``params``, to ship to a process without this disk cache.

    Parameters
    ----------
    params : HelicopterParams
        Helicopter parameters (derived, or loaded, first).

    Returns
    -------
    dict or None
        ``{"file", "data"}``: the entry's name (its content hash) and bytes; None without a trusted entry.
    """
    derive_terms(params)
    path = terms_cache_path(params)
    data = disk_cache.read_cached(path)
    return None if data is None else {"file": path.name, "data": data}


def import_terms(params: HelicopterParams, shipped: dict[str, Any]) -> bool:
    """Install shipped terms (:func:`export_terms`) in this disk cache, so :func:`derive_terms` loads them.

    Installed only when the entry is named as this process would name it (same builder source, parameters and
    CasADi version) and holds every Function.

    Parameters
    ----------
    params : HelicopterParams
        Helicopter parameters.
    shipped : dict
        :func:`export_terms`'s result.

    Returns
    -------
    bool
        Whether a trusted entry is now in the cache (False: :func:`derive_terms` derives).
    """
    path = terms_cache_path(params)
    if jit.entry_state(path) == "ok":
        return True
    data = shipped.get("data")
    if shipped.get("file") != path.name or not isinstance(data, bytes) or _unpack(data) is None:
        return False
    return disk_cache.write_cached(path, data)


def _derive(params: HelicopterParams) -> DerivedTerms:
    """The derivation itself (no cache)."""
    ext = extended_system(params, CASADI)
    X = ext.X
    P, Theta, Omega, T_m, T_m_dot = X[0:3], X[6:9], X[9:12], X[12], X[13]
    Ls = _chain(ext, P, 4)  # P, V, xi3, xi4, f_p
    Lpsi = _chain(ext, X[8], 2)  # psi, psi_dot, f_psi

    # inputs must not appear before order 4 (P) and 2 (psi) -- checked numerically below
    D_P = ext.input_gain(Ls[3])  # 3x4: coefficient of u~ in P^(4)
    g_psi_expr = ext.input_gain(Lpsi[1])  # 1x4
    K_full = -params.m * rotation_matrix(Theta).T @ D_P[:, [0, 1, 3]]
    zero_PV = ca.DM.zeros(6)
    PV = X[0:6]

    def drop_PV(e: Any) -> Any:
        return ca.substitute(e, PV, zero_PV)

    f_p = _fn("f_p", [("Theta", Theta), ("Omega", Omega), ("T_m", T_m), ("T_m_dot", T_m_dot)], ("f_p", drop_PV(Ls[4])))
    K = _fn("K", [("T_m", T_m)], ("K", ca.substitute(K_full, Theta, ca.DM.zeros(3))))
    f_psi = _fn("f_psi", [("Theta", Theta), ("Omega", Omega)], ("f_psi", drop_PV(Lpsi[2])))
    g_psi = _fn("g_psi", [("Theta", Theta)], ("g_psi", g_psi_expr))
    xi3 = _fn("xi3", [("Theta", Theta), ("T_m", T_m)], ("xi3", drop_PV(Ls[2])))
    xi4 = _fn("xi4", [("Theta", Theta), ("Omega", Omega), ("T_m", T_m), ("T_m_dot", T_m_dot)], ("xi4", drop_PV(Ls[3])))
    psi_dot = _fn("psi_dot", [("Theta", Theta), ("Omega", Omega)], ("psi_dot", drop_PV(Lpsi[1])))
    f_d, tau_d = ext.w[0:3], ext.w[3:6]
    dargs = [("Theta", Theta), ("Omega", Omega), ("T_m", T_m), ("f_d", f_d), ("tau_d", tau_d)]
    d1 = _fn("d1", dargs, ("d1", drop_PV(ext.disturbance_gain(Ls[1]) @ ext.w)))
    d2 = _fn("d2", dargs, ("d2", drop_PV(ext.disturbance_gain(Ls[3]) @ ext.w)))
    d3 = _fn("d3", dargs, ("d3", drop_PV(ext.disturbance_gain(Lpsi[1]) @ ext.w)))

    pieces = dict(ext=ext, Ls=Ls, Lpsi=Lpsi, D_P=D_P, K_full=K_full, g_psi=g_psi_expr,
                  f_p=f_p, K=K, f_psi=f_psi, d1=d1, d2=d2, d3=d3, xi3=xi3, xi4=xi4)
    return DerivedTerms(params, f_p, K, f_psi, g_psi, xi3, xi4, psi_dot, d1, d2, d3, pieces)


# --------------------------------------------------------------------------
# sympy closed forms (small pieces only)
# --------------------------------------------------------------------------
_FORMS_FORMAT = "heli-sym sympy forms 1"


def forms_cache_path() -> Path:
    """The disk-cache entry of :func:`sympy_forms`.

    Named by :func:`heli_sym.jit.content_hash` of the source of the modules that build the forms (this one and
    :mod:`heli_sym.model.plant`) and the sympy version (the forms keep ``m`` and ``g`` as symbols, so the parameters
    do not enter).

    Returns
    -------
    pathlib.Path
        In :func:`heli_sym.jit.cache_dir`.
    """
    here = Path(__file__).parent
    key = jit.content_hash(_FORMS_FORMAT, *((here / f).read_bytes() for f in _BUILDERS), sp.__version__)
    return jit.cache_dir() / f"sympy_forms_{key[:20]}.pickle"


@functools.lru_cache(maxsize=4)
def sympy_forms(params: HelicopterParams) -> dict[str, Any]:
    """Closed forms of the derivation in sympy, with m kept as a symbol.

    About 5 s of sympy; cached on disk (:func:`forms_cache_path`, a pickle checksummed like a compiled library, in the
    same folder whose libraries are loaded as code): a corrupt entry is derived again with one line on stderr, an
    unwritable cache is skipped.  The extended system ``ext`` (it holds Python functions) is rebuilt on load.

    Parameters
    ----------
    params : HelicopterParams
        Unused by the forms themselves (``m``, ``g`` are symbols); part of the signature the callers share.

    Returns
    -------
    dict
        The forms by name (see the source for the keys).
    """
    symparams = _SymParams(sp.Symbol("m", positive=True), sp.Symbol("g", positive=True))
    try:
        path: Path | None = forms_cache_path()
    except OSError:  # the package's source cannot be read: no cache
        path = None
    data = disk_cache.read_cached(path) if path is not None else None
    if data is not None:
        try:
            forms = pickle.loads(data)
            if forms.pop("format") != _FORMS_FORMAT:
                raise ValueError("format")
            return {**forms, "ext": extended_system(symparams, SYMPY)}  # type: ignore[arg-type]
        except Exception:  # noqa: BLE001 - anything unreadable is derived again
            progress.note(f"cached {path} is not a sympy derivation of this version: rebuilding it")
    forms = _sympy_forms(symparams)
    if path is not None:
        disk_cache.write_cached(path, pickle.dumps({**{k: v for k, v in forms.items() if k != "ext"},
                                             "format": _FORMS_FORMAT}, protocol=4))
    return forms


def _sympy_forms(symparams: Any) -> dict[str, Any]:
    """The closed forms themselves (no cache).

    Keeps sympy to what it does quickly: the chain up to xi_4 and psi_dot, body-frame forms, the decoupling
    determinant.  The heavy P^(4) is obtained structurally: ``f_p = L_f xi_4`` computed with sympy's Jacobian but
    never simplified as a whole; only residuals against printed forms are reduced (see :func:`_reduce_trig`).
    """
    m_sym, g_sym = symparams.m, symparams.g
    ext = extended_system(symparams, SYMPY)  # type: ignore[arg-type]
    X = ext.X
    Theta, Omega = X[6:9, 0], X[9:12, 0]
    T_m, T_m_dot = X[12], X[13]
    angles = list(Theta)
    R = rotation_matrix(Theta, SYMPY)
    Ls = [X[0:3, 0]]
    for _ in range(4):
        Ls.append(ext.lie(Ls[-1]))
    Lpsi = [sp.Matrix([X[8]])]
    for _ in range(2):
        Lpsi.append(ext.lie(Lpsi[-1]))
    D_P = ext.input_gain(Ls[3])
    g_psi = ext.input_gain(Lpsi[1])
    D = sp.Matrix.vstack(D_P, g_psi)
    det = simplify_trig(D.det(method="berkowitz"), angles)
    body_f_p = (R.T @ Ls[4]).applyfunc(lambda e: simplify_trig(e, angles))
    K = (-m_sym * R.T @ D_P[:, [0, 1, 3]]).applyfunc(lambda e: simplify_trig(e, angles))
    singular = []
    num, den = sp.fraction(sp.together(det))
    for fac in sp.factor_list(num)[1] + sp.factor_list(den)[1]:
        base = fac[0]
        if base.free_symbols and base not in (m_sym,):
            singular.append(f"{sp.sstr(base)} = 0")
    return {
        "m": m_sym, "g": g_sym, "ext": ext, "Theta": Theta, "Omega": Omega, "T_m": T_m, "T_m_dot": T_m_dot,
        "R": R, "Ls": Ls, "Lpsi": Lpsi, "D_P": D_P, "g_psi": g_psi.applyfunc(lambda e: simplify_trig(e, angles)),
        "decoupling": D, "decoupling_det": det, "singular_set": sorted(set(singular)),
        "xi3": Ls[2].applyfunc(lambda e: simplify_trig(e, angles)),
        "body_xi4": (R.T @ Ls[3]).applyfunc(lambda e: simplify_trig(e, angles)),
        "body_f_p": body_f_p, "K": K,
        "body_d2": (R.T @ ext.disturbance_gain(Ls[3]) @ ext.w).applyfunc(lambda e: simplify_trig(e, angles)),
        "psi_dot": simplify_trig(Lpsi[1][0], angles),
        "f_psi": simplify_trig(Lpsi[2][0], angles),
        "d_channels": {
            "d1": (ext.disturbance_gain(Ls[1]) @ ext.w).applyfunc(sp.simplify),
            "d2": (ext.disturbance_gain(Ls[3]) @ ext.w).applyfunc(lambda e: simplify_trig(e, angles)),
            "d3": simplify_trig((ext.disturbance_gain(Lpsi[1]) @ ext.w)[0], angles),
            "xi3_dist": ext.disturbance_gain(Ls[2]) @ ext.w,
        },
        "angles": angles,
    }


@dataclass(frozen=True)
class _SymParams:
    """Stand-in for HelicopterParams with symbolic m and g (for closed forms)."""

    m: Any
    g: Any
