"""The paper's printed equations, transcribed as *claims* (not used to compute).

Each function reproduces one printed formula exactly as it appears in the
paper, typos included, written against a :class:`~heli_sym.model.plant.Backend` so
it can be compared with the derivation both numerically (CasADi) and
symbolically (sympy).  :mod:`heli_sym.model.derivation` decides whether each holds.
"""

from __future__ import annotations

from typing import Any

from heli_sym.model.plant import CASADI, Backend, entries, rotation_matrix, skew

__all__ = [
    "Pi_eq2",
    "f_p_eq6",
    "K_eq6",
    "input_matrix_eq5",
    "f_psi_eq7",
    "psi_input_row_eq7",
    "xi3_definition",
    "thrust_after_eq1",
    "thrust_section_2_2",
    "d1_eq9",
    "d2_eq9",
    "d3_eq9",
]


def Pi_eq2(Theta: Any, be: Backend = CASADI) -> Any:
    """Pi(Theta) as printed in eq. (2) (third row printed as [0, S_phi/C_theta, S_phi/C_theta]).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3x3 matrix of ``be``
        The printed Pi(Theta).
    """
    phi, theta, _ = entries(Theta)
    S, C, T = be.sin, be.cos, be.tan
    return be.matrix(
        [
            [1, S(phi) * T(theta), C(phi) * T(theta)],
            [0, C(phi), -S(phi)],
            [0, S(phi) / C(theta), S(phi) / C(theta)],
        ]
    )


def f_p_eq6(Theta: Any, Omega: Any, T_m: Any, T_m_dot: Any, m: float, be: Backend = CASADI) -> Any:
    """f_p = -(1/m) R S^2 e3 T_m - (2/m) R S e3 T_m_dot, eq. (6).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    Omega : 3-vector
        Body rates ``(p, q, r)`` [rad/s].
    T_m : scalar
        Main-rotor thrust [N].
    T_m_dot : scalar
        Time derivative of the thrust [N/s].
    m : float
        Mass [kg].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3-vector of ``be``
        f_p [m/s^4].
    """
    R, S = rotation_matrix(Theta, be), skew(Omega, be)
    e3 = be.vector([0, 0, 1])
    return -(1 / m) * (R @ (S @ (S @ e3))) * T_m - (2 / m) * (R @ (S @ e3)) * T_m_dot


def K_eq6(T_m: Any, be: Backend = CASADI) -> Any:
    """K(T_m) = [[0, T_m, 0], [-T_m, 0, 0], [0, 0, 1]], eq. (6).

    Parameters
    ----------
    T_m : scalar
        Main-rotor thrust [N].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3x3 matrix of ``be``
        K(T_m).
    """
    return be.matrix([[0, T_m, 0], [-T_m, 0, 0], [0, 0, 1]])


def input_matrix_eq5(Theta: Any, T_m: Any, m: float, be: Backend = CASADI) -> Any:
    """-(1/m) R K(T_m): the coefficient of [tau~_phi, tau~_theta, T~_m] in P^(4), eq. (5).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    T_m : scalar
        Main-rotor thrust [N].
    m : float
        Mass [kg].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3x3 matrix of ``be``
        The printed input matrix.
    """
    return -(1 / m) * (rotation_matrix(Theta, be) @ K_eq6(T_m, be))


def f_psi_eq7(Theta: Any, Omega: Any, Theta_dot: Any, be: Backend = CASADI) -> Any:
    """f_psi of eq. (7), in terms of phi_dot, theta_dot, q, r (parentheses balanced).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    Omega : 3-vector
        Body rates ``(p, q, r)`` [rad/s]; ``p`` is not read.
    Theta_dot : 3-vector
        Euler-angle rates ``(phi_dot, theta_dot, psi_dot)`` [rad/s]; ``psi_dot`` is not read.
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    scalar of ``be``
        f_psi [rad/s^2].
    """
    phi, theta, _ = entries(Theta)
    _, q, r = entries(Omega)
    phid, thetad, _ = entries(Theta_dot)
    S, C = be.sin, be.cos
    return ((C(phi) / C(theta)) * phid + (S(phi) * S(theta) / C(theta) ** 2) * thetad) * q + (
        (-S(phi) / C(theta)) * phid + (C(phi) * S(theta) / C(theta) ** 2) * thetad
    ) * r


def psi_input_row_eq7(Theta: Any, be: Backend = CASADI) -> Any:
    """Coefficients of [tau~_phi, tau~_theta, tau~_psi, T~_m] in psi_ddot, eq. (7).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    1x4 matrix of ``be``
        ``[0, S_phi/C_theta, C_phi/C_theta, 0]``.
    """
    phi, theta, _ = entries(Theta)
    return be.matrix([[0, be.sin(phi) / be.cos(theta), be.cos(phi) / be.cos(theta), 0]])


def xi3_definition(g: float, m: float, Theta: Any, T_m: Any, be: Backend = CASADI) -> Any:
    """xi_3 = P_ddot of the nominal model (3): g e3 - (1/m) R e3 T_m.

    Parameters
    ----------
    g : float
        Gravitational acceleration [m/s^2].
    m : float
        Mass [kg].
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    T_m : scalar
        Main-rotor thrust [N].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3-vector of ``be``
        xi_3 [m/s^2] (NED).
    """
    R = rotation_matrix(Theta, be)
    e3 = be.vector([0, 0, 1])
    return g * e3 - (1 / m) * (R @ e3) * T_m


def thrust_after_eq1(m: float, g: float, Z_w: float, Z_col: float, w: Any, d_col: Any) -> Any:
    """T_m = m(-g + Z_w w + Z_col d_col), as printed in the text after eq. (1).

    Parameters
    ----------
    m : float
        Mass [kg].
    g : float
        Gravitational acceleration [m/s^2].
    Z_w : float
        Heave stability derivative [1/s].
    Z_col : float
        Collective input derivative [m/(rad s^2)].
    w : scalar
        Vertical velocity, the third entry of V [m/s].
    d_col : scalar
        Collective input [rad].

    Returns
    -------
    scalar
        T_m [N], the type of the inputs.
    """
    return m * (-g + Z_w * w + Z_col * d_col)


def thrust_section_2_2(m: float, g: float, Z_w: float, Z_col: float, w: Any, d_col: Any) -> Any:
    """T_m = -m(-g + Z_w w + Z_col d_col), as printed in section 2.2.

    Parameters
    ----------
    m : float
        Mass [kg].
    g : float
        Gravitational acceleration [m/s^2].
    Z_w : float
        Heave stability derivative [1/s].
    Z_col : float
        Collective input derivative [m/(rad s^2)].
    w : scalar
        Vertical velocity, the third entry of V [m/s].
    d_col : scalar
        Collective input [rad].

    Returns
    -------
    scalar
        T_m [N], the type of the inputs.
    """
    return -m * (-g + Z_w * w + Z_col * d_col)


def d1_eq9(Theta: Any, f_d: Any, m: float, be: Backend = CASADI) -> Any:
    """d_1 = (1/m) R f_d, as printed after eq. (9).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    f_d : 3-vector
        Force disturbance, read here as a force [N] (the printed assumption).
    m : float
        Mass [kg].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3-vector of ``be``
        The printed d_1 [m/s^2].
    """
    return (1 / m) * (rotation_matrix(Theta, be) @ f_d)


def d2_eq9(Theta: Any, T_m: Any, tau_d: Any, m: float, J: tuple[float, float, float], be: Backend = CASADI) -> Any:
    """d_2 = (1/m) R T_m [J_2^-1 tau_d2, -J_1^-1 tau_d1, 0], as printed after eq. (9).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    T_m : scalar
        Main-rotor thrust [N].
    tau_d : 3-vector
        Moment disturbance, read here as a torque [N m] (the printed assumption); ``tau_d3`` is not read.
    m : float
        Mass [kg].
    J : (3,) floats
        Diagonal of the inertia matrix [kg m^2].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    3-vector of ``be``
        The printed d_2.
    """
    t1, t2, _ = entries(tau_d)
    v = be.vector([t2 / J[1], -t1 / J[0], 0])
    return (1 / m) * (rotation_matrix(Theta, be) @ v) * T_m


def d3_eq9(Theta: Any, tau_d: Any, J: tuple[float, float, float], be: Backend = CASADI) -> Any:
    """d_3 = (S_phi/C_theta) J_2^-1 tau_d2 + (C_phi/C_theta) J_3^-1 tau_d3, as printed after eq. (9).

    Parameters
    ----------
    Theta : 3-vector
        Euler angles ``(phi, theta, psi)`` [rad].
    tau_d : 3-vector
        Moment disturbance, read here as a torque [N m]; ``tau_d1`` is not read.
    J : (3,) floats
        Diagonal of the inertia matrix [kg m^2].
    be : Backend, optional
        Backend the expression is built in: ``CASADI`` (default) or ``SYMPY``.

    Returns
    -------
    1-vector of ``be``
        The printed d_3 [rad/s^2].
    """
    phi, theta, _ = entries(Theta)
    _, t2, t3 = entries(tau_d)
    return be.vector([(be.sin(phi) / be.cos(theta)) * t2 / J[1] + (be.cos(phi) / be.cos(theta)) * t3 / J[2]])
