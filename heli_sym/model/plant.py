"""The 6-DOF helicopter model, eq. (1)-(3), built symbolically.

The rotation matrix R(Theta) is taken as printed in eq. (2).  The attitude
kinematic matrix Pi(Theta) is *derived* here from the identity
``R_dot = R S(Omega)`` (body rates), not typed in; the printed Pi of eq. (2)
is a claim checked later by :mod:`heli_sym.model.derivation`.

Expressions are written once against a small backend (:data:`CASADI` or
:data:`SYMPY`) so that the same formulas give CasADi SX for numerics and code
generation and sympy for closed forms and LaTeX.

State layout (shared conventions): ``x = [P(3), V(3), Theta(3), Omega(3)]``,
``Theta = (phi, theta, psi)``, ``Omega = (p, q, r)``, NED (z down).
Input ``u = [d_col, d_lon, d_lat, d_ped]`` (rad, deviations from hover trim).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np
import sympy as sp

from heli_sym.params import HelicopterParams

__all__ = [
    "NX",
    "NU",
    "Backend",
    "CASADI",
    "SYMPY",
    "entries",
    "rotation_matrix",
    "skew",
    "vee",
    "angular_velocity_map",
    "derived_Pi_sympy",
    "attitude_kinematics",
    "sympy_to_casadi",
    "thrust",
    "collective_for_thrust",
    "rotor_moments_inverse",
    "angular_acceleration",
    "plant_rhs",
    "plant_function",
    "nominal_rhs",
    "nominal_function",
    "hover_trim_residual",
]

NX = 12
NU = 4


# --------------------------------------------------------------------------
# backends
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Backend:
    """The handful of operations the model formulas need.

    Attributes
    ----------
    name : str
        ``"casadi"`` or ``"sympy"``.
    sin, cos, tan : callable
        Elementwise trigonometric functions of the backend.
    matrix : callable
        Matrix from a list of rows.
    vector : callable
        Column vector from a list of entries.
    jacobian : callable
        ``jacobian(e, x)``: Jacobian of expression(s) ``e`` with respect to ``x``.
    transpose : callable
        Matrix transpose.
    """

    name: str
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    tan: Callable[[Any], Any]
    matrix: Callable[[list[list[Any]]], Any]
    vector: Callable[[list[Any]], Any]
    jacobian: Callable[[Any, Any], Any]
    transpose: Callable[[Any], Any]


CASADI = Backend(
    name="casadi",
    sin=ca.sin,
    cos=ca.cos,
    tan=ca.tan,
    matrix=lambda rows: ca.vertcat(*[ca.horzcat(*r) for r in rows]),
    vector=lambda items: ca.vertcat(*items),
    jacobian=ca.jacobian,
    transpose=lambda M: M.T,
)

SYMPY = Backend(
    name="sympy",
    sin=sp.sin,
    cos=sp.cos,
    tan=sp.tan,
    matrix=lambda rows: sp.Matrix(rows),
    vector=lambda items: sp.Matrix(items),
    jacobian=lambda e, x: sp.Matrix(e).jacobian(x if isinstance(x, sp.MatrixBase) else [x]),
    transpose=lambda M: M.T,
)


def entries(v: Any) -> list[Any]:
    """The entries of a vector as a Python list (CasADi or any iterable).

    Parameters
    ----------
    v : casadi.SX, casadi.MX, casadi.DM or iterable
        A vector; a CasADi matrix is read in CasADi's (column-major) order, anything else with ``list(v)``.

    Returns
    -------
    list
        The entries, as scalar CasADi expressions or the iterable's own items.
    """
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        return [v[i] for i in range(v.numel())]
    return list(v)


# --------------------------------------------------------------------------
# kinematics, eq. (2)
# --------------------------------------------------------------------------
def rotation_matrix(Theta: Any, be: Backend = CASADI) -> Any:
    """R(Theta) exactly as printed in eq. (2) (Z-Y-X Euler angles, body to inertial).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad], in the type of ``be`` (or numbers).
    be : Backend, optional
        Backend the expression is built in: :data:`CASADI` (default) or :data:`SYMPY`.

    Returns
    -------
    3x3 matrix of ``be`` (casadi.SX/DM or sympy.Matrix)
        The rotation matrix R.
    """
    phi, theta, psi = entries(Theta)
    S, C = be.sin, be.cos
    return be.matrix(
        [
            [C(theta) * C(psi), S(phi) * S(theta) * C(psi) - C(phi) * S(psi), C(phi) * S(theta) * C(psi) + S(phi) * S(psi)],
            [C(theta) * S(psi), S(phi) * S(theta) * S(psi) + C(phi) * C(psi), C(phi) * S(theta) * S(psi) - S(phi) * C(psi)],
            [-S(theta), S(phi) * C(theta), C(phi) * C(theta)],
        ]
    )


def skew(w: Any, be: Backend = CASADI) -> Any:
    """S(w) with S(w) v = w x v; for w = Omega this is the S of eq. (6).

    Parameters
    ----------
    w : 3-vector
        The vector ``(p, q, r)`` (for Omega: body rates [rad/s]).
    be : Backend, optional
        Backend the expression is built in: :data:`CASADI` (default) or :data:`SYMPY`.

    Returns
    -------
    3x3 matrix of ``be``
        The skew-symmetric matrix S(w).
    """
    p, q, r = entries(w)
    return be.matrix([[0, -r, q], [r, 0, -p], [-q, p, 0]])


def vee(M: Any, be: Backend = CASADI) -> Any:
    """Inverse of :func:`skew` (reads the three independent entries).

    Parameters
    ----------
    M : 3x3 matrix
        A (skew-symmetric) matrix; only the entries (2, 1), (0, 2), (1, 0) are read.
    be : Backend, optional
        Backend the expression is built in: :data:`CASADI` (default) or :data:`SYMPY`.

    Returns
    -------
    3-vector of ``be``
        ``[M[2, 1], M[0, 2], M[1, 0]]``.
    """
    return be.vector([M[2, 1], M[0, 2], M[1, 0]])


def angular_velocity_map(be: Backend = SYMPY) -> tuple[Any, Any, Any]:
    """Derive W(Theta) with Omega = W(Theta) Theta_dot from R_dot = R S(Omega).

    Parameters
    ----------
    be : Backend, optional
        Backend to derive in: :data:`SYMPY` (default; the result is simplified) or :data:`CASADI`.

    Returns
    -------
    (Theta, Theta_dot, W) : symbols and the 3x3 matrix.

    Notes
    -----
    ``R_dot = sum_i dR/dTheta_i Theta_dot_i`` and ``S(Omega) = R^T R_dot``,
    so ``Omega = vee(R^T R_dot)``, linear in Theta_dot: W is its Jacobian.
    """
    if be is SYMPY:
        Theta = sp.Matrix(sp.symbols("phi theta psi", real=True))
        Theta_dot = sp.Matrix(sp.symbols("phidot thetadot psidot", real=True))
    else:
        Theta, Theta_dot = ca.SX.sym("Theta", 3), ca.SX.sym("Theta_dot", 3)
    R = rotation_matrix(Theta, be)
    R_dot = 0 * R  # sum_i dR/dTheta_i * Theta_dot_i
    for i in range(3):
        dR = _uncol(be.jacobian(_col(R, be), _sym(Theta, i, be)), be)
        R_dot = R_dot + dR * _sym(Theta_dot, i, be)
    omega = vee(be.transpose(R) @ R_dot, be)
    W = be.jacobian(omega, Theta_dot)
    if be is SYMPY:
        W = sp.simplify(W)
    return Theta, Theta_dot, W


def _sym(v: Any, i: int, be: Backend) -> Any:
    return v[i, 0] if be is SYMPY else v[i]


def _col(M: Any, be: Backend) -> Any:
    return be.vector([M[i, j] for j in range(3) for i in range(3)])


def _uncol(v: Any, be: Backend) -> Any:
    return be.matrix([[v[j * 3 + i] for j in range(3)] for i in range(3)])


@functools.lru_cache(maxsize=1)
def derived_Pi_sympy() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """(Theta symbols, W, Pi = W^-1) in sympy, simplified: the derived eq. (2).

    Returns
    -------
    (sympy.Matrix, sympy.Matrix, sympy.Matrix)
        ``(phi, theta, psi)`` as a 3x1 matrix, W and Pi (3x3); computed once per process.
    """
    Theta, _, W = angular_velocity_map(SYMPY)
    Pi = sp.simplify(W.inv())
    return Theta, W, Pi


def attitude_kinematics(Theta: Any, be: Backend = CASADI) -> Any:
    """The derived Pi(Theta) (Theta_dot = Pi Omega), evaluated in backend ``be``.

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    be : Backend, optional
        Backend the expression is built in: :data:`CASADI` (default) or :data:`SYMPY`.

    Returns
    -------
    3x3 matrix of ``be``
        Pi(Theta) of :func:`derived_Pi_sympy` with ``Theta`` substituted.
    """
    syms, _, Pi = derived_Pi_sympy()
    if be is SYMPY:
        return Pi.subs(dict(zip(list(syms), entries(Theta))))
    return sympy_to_casadi(Pi, list(syms), entries(Theta))


def sympy_to_casadi(expr: sp.Matrix, symbols: list[sp.Symbol], values: list[Any]) -> ca.SX:
    """Evaluate a sympy matrix with CasADi values substituted for ``symbols``.

    Parameters
    ----------
    expr : sympy.Matrix
        Expression in ``symbols`` (``sin``, ``cos`` and ``sqrt`` are mapped to CasADi's, ``tan a`` to
        ``sin a / cos a``: the same value to round-off, and the sine and cosine are shared with the
        rotation matrix of the same angle (one ``sincos`` call in generated C instead of a further
        ``tan`` call: 6 % of a closed-loop step, whose RK4 stages each evaluate Pi(Theta)).
    symbols : list of sympy.Symbol
        The free symbols of ``expr``, in the order of ``values``.
    values : list
        CasADi expressions (or numbers) substituted for ``symbols``, one each.

    Returns
    -------
    casadi.SX
        ``expr`` built in CasADi, the same shape.
    """
    fn = sp.lambdify(
        symbols,
        expr,
        modules=[{"sin": ca.sin, "cos": ca.cos, "tan": _tan, "sqrt": ca.sqrt, "ImmutableDenseMatrix": _ca_matrix}],
    )
    return fn(*values)


def _tan(a: Any) -> Any:
    return ca.sin(a) / ca.cos(a)


def _ca_matrix(rows: list[list[Any]]) -> ca.SX:
    return ca.vertcat(*[ca.horzcat(*[ca.SX(v) if isinstance(v, (int, float)) else v for v in r]) for r in rows])


# --------------------------------------------------------------------------
# dynamics, eq. (1), (3), (4)
# --------------------------------------------------------------------------
def thrust(params: HelicopterParams, w: Any, d_col: Any) -> Any:
    """T_m = -m(-g + Z_w w + Z_col d_col) (section 2.2 and the shared conventions).

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50); ``m``, ``g``, ``Z_w`` and ``Z_col`` are read.
    w : float or CasADi scalar
        Third entry of V, the vertical velocity [m/s] (NED, positive down).
    d_col : float or CasADi scalar
        Collective input [rad], deviation from the hover trim.

    Returns
    -------
    float or CasADi scalar
        Main-rotor thrust T_m [N] (``m g`` at trim).
    """
    return -params.m * (-params.g + params.Z_w * w + params.Z_col * d_col)


def collective_for_thrust(params: HelicopterParams, T_m: Any, w: Any) -> Any:
    """Invert :func:`thrust` for d_col (control allocation, first step).

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50).
    T_m : float or CasADi scalar
        Commanded main-rotor thrust [N].
    w : float or CasADi scalar
        Measured vertical velocity, the third entry of V [m/s].

    Returns
    -------
    float or CasADi scalar
        The collective d_col [rad] with ``thrust(params, w, d_col) == T_m``.
    """
    return (-T_m / params.m + params.g - params.Z_w * w) / params.Z_col


def rotor_moments_inverse(params: HelicopterParams, Omega: Any, tau_tilde: Any, d_col: Any) -> Any:
    """[d_lon, d_lat, d_ped] solving eq. (4) for the given tau~ and d_col.

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50); ``B[:, 1:4]`` must be invertible.
    Omega : CasADi 3-vector
        Body rates ``(p, q, r)`` [rad/s].
    tau_tilde : CasADi 3-vector
        Commanded virtual input tau~ of eq. (4), an angular acceleration [rad/s^2].
    d_col : float or CasADi scalar
        Collective input [rad] (from :func:`collective_for_thrust`).

    Returns
    -------
    CasADi 3-vector
        ``[d_lon, d_lat, d_ped]`` [rad].
    """
    J = ca.DM(params.J_mat)
    A = ca.DM(params.A_mat)
    B = ca.DM(params.B_mat)
    gyro = ca.solve(J, ca.cross(Omega, J @ Omega))
    rhs = tau_tilde + gyro - A @ Omega - B[:, 0] * d_col
    return ca.solve(B[:, 1:4], rhs)


def angular_acceleration(params: HelicopterParams, Omega: Any, u: Any) -> Any:
    """tau~ of eq. (4): -J^-1 (Omega x J Omega) + A Omega + B u.

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50); ``J``, ``A`` and ``B`` are read.
    Omega : CasADi 3-vector
        Body rates ``(p, q, r)`` [rad/s].
    u : CasADi 4-vector
        Input ``[d_col, d_lon, d_lat, d_ped]`` [rad].

    Returns
    -------
    CasADi 3-vector
        Omega_dot without disturbance [rad/s^2].
    """
    J = ca.DM(params.J_mat)
    return -ca.solve(J, ca.cross(Omega, J @ Omega)) + ca.DM(params.A_mat) @ Omega + ca.DM(params.B_mat) @ u


def plant_rhs(params: HelicopterParams, x: Any, u: Any, f_d: Any, tau_d: Any) -> Any:
    """x_dot of the full plant, eq. (1): f_d on V_dot, tau_d on Omega_dot.

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50).
    x : CasADi 12-vector
        State ``[P(3) m, V(3) m/s, Theta(3) rad, Omega(3) rad/s]`` (NED).
    u : CasADi 4-vector
        Input ``[d_col, d_lon, d_lat, d_ped]`` [rad], deviations from hover trim.
    f_d : CasADi 3-vector
        Force disturbance as an acceleration added to V_dot [m/s^2] (inertial).
    tau_d : CasADi 3-vector
        Moment disturbance as an angular acceleration added to Omega_dot [rad/s^2] (body).

    Returns
    -------
    CasADi 12-vector
        The state derivative x_dot.
    """
    V, Theta, Omega = x[3:6], x[6:9], x[9:12]
    e3 = ca.DM([0, 0, 1])
    R = rotation_matrix(Theta)
    V_dot = params.g * e3 + R @ e3 * (-params.g + params.Z_w * V[2] + params.Z_col * u[0]) + f_d
    Theta_dot = attitude_kinematics(Theta) @ Omega
    Omega_dot = angular_acceleration(params, Omega, u) + tau_d
    return ca.vertcat(V, V_dot, Theta_dot, Omega_dot)


def plant_function(params: HelicopterParams) -> ca.Function:
    """CasADi Function ``f(x[12], u[4], f_d[3], tau_d[3]) -> x_dot[12]`` of eq. (1).

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50).

    Returns
    -------
    casadi.Function
        ``"plant"``, inputs ``x, u, f_d, tau_d``, output ``x_dot`` (:func:`plant_rhs` in SX).
    """
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    f_d, tau_d = ca.SX.sym("f_d", 3), ca.SX.sym("tau_d", 3)
    return ca.Function(
        "plant", [x, u, f_d, tau_d], [plant_rhs(params, x, u, f_d, tau_d)],
        ["x", "u", "f_d", "tau_d"], ["x_dot"],
    )


def nominal_rhs(params: HelicopterParams, x: Any, T_m: Any, tau_tilde: Any) -> Any:
    """The simplified nominal model (3) with inputs T_m and tau~ (eq. 4).

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50); ``m`` and ``g`` are read.
    x : CasADi 12-vector
        State ``[P(3) m, V(3) m/s, Theta(3) rad, Omega(3) rad/s]`` (NED).
    T_m : CasADi scalar
        Main-rotor thrust [N].
    tau_tilde : CasADi 3-vector
        Virtual input tau~ = Omega_dot [rad/s^2].

    Returns
    -------
    CasADi 12-vector
        The state derivative x_dot of model (3).
    """
    V, Theta, Omega = x[3:6], x[6:9], x[9:12]
    e3 = ca.DM([0, 0, 1])
    R = rotation_matrix(Theta)
    V_dot = params.g * e3 - R @ e3 * T_m / params.m
    return ca.vertcat(V, V_dot, attitude_kinematics(Theta) @ Omega, tau_tilde)


def nominal_function(params: HelicopterParams) -> ca.Function:
    """CasADi Function ``f(x[12], T_m, tau_tilde[3]) -> x_dot[12]`` of eq. (3).

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50).

    Returns
    -------
    casadi.Function
        ``"nominal"``, inputs ``x, T_m, tau_tilde``, output ``x_dot`` (:func:`nominal_rhs` in SX).
    """
    x, T_m, tt = ca.SX.sym("x", NX), ca.SX.sym("T_m"), ca.SX.sym("tau_tilde", 3)
    return ca.Function("nominal", [x, T_m, tt], [nominal_rhs(params, x, T_m, tt)],
                       ["x", "T_m", "tau_tilde"], ["x_dot"])


def hover_trim_residual(params: HelicopterParams) -> float:
    """|x_dot| at x = 0, u = 0 without disturbances (0 when the trim convention holds).

    Parameters
    ----------
    params : HelicopterParams
        Physical parameters, eq. (50).

    Returns
    -------
    float
        The largest absolute entry of x_dot there (mixed units: m/s^2 and rad/s^2).
    """
    f = plant_function(params)
    return float(np.max(np.abs(np.array(f(np.zeros(NX), np.zeros(NU), np.zeros(3), np.zeros(3))))))
