"""The CSMC + FTDO closed loop as a researcher would write it with numpy.

This is the baseline of ``heli-sym bench``: the same closed loop the heli-sym
simulation runs (shared conventions: h = 1 ms, controller + observers + control
allocation once per sample, u held, one RK4 step of the plant (1) with the
lumped disturbance at every RK4 stage), written as a plain Python ``for`` loop
over numpy arrays with hand-written closed forms -- no CasADi in the loop:

* R(Theta) as printed in eq. (2); Theta_dot = Pi(Theta) Omega with the
  standard Z-Y-X Pi (what heli-sym derives);
* the derived terms (``heli-sym derive``, :func:`heli_sym.model.derivation.sympy_forms`)::

      xi_3  = g e3 - R e3 T_m / m
      xi_4  = R [-T_m q, T_m p, -T_m']^T / m
      f_p   = R [-(T_m p r + 2 T_m' q), -T_m q r + 2 T_m' p, T_m (p^2 + q^2)]^T / m
      K     = [[0, T_m, 0], [-T_m, 0, 0], [0, 0, 1]],  P^(4) = f_p - R K [tau_phi, tau_theta, T~_m]^T / m
      psi'  = (q sin(phi) + r cos(phi)) / cos(theta)
      f_psi = (p q c_phi c_theta - p r s_phi c_theta + 2 q^2 s_phi s_theta c_phi
               - 4 q r s_phi^2 s_theta + 2 q r s_theta - 2 r^2 s_phi s_theta c_phi) / c_theta^2
      g_psi = [0, sin(phi)/cos(theta), cos(phi)/cos(theta), 0]

* the FTDOs (10)-(25) per axis, advanced by explicit Euler; the CSMC laws (30),
  (32), (33), (35); the allocation of eq. (4).

It is written to be fair to numpy: the reference (eq. 51) and the wind parts of
the disturbance are evaluated vectorised for all samples before the loop (and
timed), K^-1 is the closed form, and only the state-dependent work is in the
loop.  :func:`agreement` checks it against the CasADi simulation.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from heli_sym.conventions import H
from heli_sym.params import load_gains
from heli_sym.sim.disturbance import make_disturbance
from heli_sym.sim.scenario import load_scenario

__all__ = ["H", "closed_loop", "agreement"]


def _sig(e: np.ndarray, a: float) -> np.ndarray:
    return np.abs(e) ** a * np.sign(e)


def _rot(phi: float, theta: float, psi: float) -> np.ndarray:
    sf, cf, st, ct, ss, cs = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi)
    return np.array([
        [ct * cs, sf * st * cs - cf * ss, cf * st * cs + sf * ss],
        [ct * ss, sf * st * ss + cf * cs, cf * st * ss - sf * cs],
        [-st, sf * ct, cf * ct],
    ])


def _ftdo(z: list[np.ndarray], f: Any, drift: Any, lam: np.ndarray, L: float) -> tuple[list[Any], list[Any]]:
    """Levant's differentiator in recursive form: (z_dot, v)."""
    n = len(z) - 1
    v, prev = [], f
    for i in range(n + 1):
        k = n - i + 1
        vi = -lam[i] * L ** (1.0 / k) * (_sig(z[i] - prev, (k - 1) / k) if k > 1 else np.sign(z[i] - prev))
        if i < n:
            vi = vi + z[i + 1]
        v.append(vi)
        prev = vi
    return [v[0] + drift] + v[1:], v


def _disturbance(scenario: Any, disturbance: Any, seed: int, z_w: float) -> Any:
    cfg = scenario.disturbance if disturbance is None else disturbance
    if isinstance(cfg, str):
        cfg = {**(scenario.disturbance if scenario.disturbance.get("kind", "paper") == cfg else {}), "kind": cfg}
    return make_disturbance(cfg, seed, z_w=z_w)


def closed_loop(scenario: str = "maneuver", duration: float | None = None, gains: Any = "default",
                seed: int = 0, disturbance: Any = None) -> dict[str, Any]:
    """Fly CSMC + FTDO on ``scenario`` with a numpy for-loop.

    Parameters
    ----------
    scenario : str
        Built-in scenario name or TOML path.
    duration : float, optional
        Override the scenario duration [s].
    gains : GainSet or str, default "default"
    seed : int, default 0
        Disturbance seed.
    disturbance : {"paper", "none"}, dict or None
        As in :func:`heli_sym.sim.loop.simulate`.

    Returns
    -------
    dict
        ``t`` (N,), ``x`` (N, 12) state at t_k, ``u`` (N, 4), ``memory`` (N, 22),
        ``x_final`` (12,), ``wall_s`` (the whole run including the vectorised
        precomputation of reference and wind).
    """
    sc = load_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(duration)
    gs = load_gains(gains)
    hp, sg, cg, fg = gs.helicopter, gs.surface, gs.csmc, gs.ftdo
    dist = _disturbance(sc, disturbance, seed, hp.Z_w)
    m, g, Zw, Zcol = hp.m, hp.g, hp.Z_w, hp.Z_col
    J = np.array(hp.J)
    A, B = np.array(hp.A), np.array(hp.B)
    B_rest_inv = np.linalg.inv(B[:, 1:4])
    Delta = np.array(dist.Delta)
    L1a, L2a, L3a = np.array(sg.Lambda1), np.array(sg.Lambda2), np.array(sg.Lambda3)
    lam4, KP, Kpsi, a1, a2 = sg.lambda4, np.array(cg.K_P), cg.K_psi, cg.alpha1, cg.alpha2
    lam1, lam2, lam3 = np.array(fg.lambda1), np.array(fg.lambda2), np.array(fg.lambda3)
    e3 = np.array([0.0, 0.0, 1.0])
    n = sc.n_steps

    t_start = time.perf_counter()
    tk = np.arange(n) * H
    Pref, psiref = sc.reference.evaluate(tk)  # (n, 5, 3), (n, 3)
    wind = [np.stack(dist.wind(tk + s), axis=1) for s in (0.0, H / 2, H)]  # [f_dw, tau_dw] at the RK4 stage times

    def plant(x: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        d = Delta @ x
        d[2] += w[0]
        d[5] += w[1]
        phi, theta, psi = x[6], x[7], x[8]
        Om = x[9:12]
        sf, cf, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
        R = _rot(phi, theta, psi)
        V_dot = g * e3 + R[:, 2] * (-g + Zw * x[5] + Zcol * u[0]) + d[0:3]
        Pi = np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
        Om_dot = -np.cross(Om, J * Om) / J + A @ Om + B @ u + d[3:6]
        return np.concatenate([x[3:6], V_dot, Pi @ Om, Om_dot])

    x = np.array(sc.x0, float)
    # memory: T_m, T_m', z^1_0..3, z^2_0..1, z^3_0..1 (shared conventions)
    T, Td = m * g, 0.0
    p, q, r = x[9:12]
    phi, theta, psi = x[6:9]
    R = _rot(phi, theta, psi)
    z1 = [x[3:6].copy(), np.zeros(3), np.zeros(3), np.zeros(3)]
    z2 = [R @ np.array([-T * q, T * p, -Td]) / m, np.zeros(3)]
    z3 = [(q * np.sin(phi) + r * np.cos(phi)) / np.cos(theta), 0.0]
    X = np.empty((n, 12))
    U = np.empty((n, 4))
    M = np.empty((n, 22))
    for k in range(n):
        X[k] = x
        M[k] = np.concatenate([[T, Td], *z1, *z2, [z3[0], z3[1]]])
        V = x[3:6]
        phi, theta, psi = x[6], x[7], x[8]
        p, q, r = x[9], x[10], x[11]
        sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
        R = _rot(phi, theta, psi)
        rP = Pref[k]
        # derived terms
        xi3 = g * e3 - R[:, 2] * T / m
        xi4 = R @ np.array([-T * q, T * p, -Td]) / m
        f_p = R @ np.array([-(T * p * r + 2 * Td * q), -T * q * r + 2 * Td * p, T * (p * p + q * q)]) / m
        psi_dot = (q * sf + r * cf) / ct
        f_psi = (p * q * cf * ct - p * r * sf * ct + 2 * q * q * sf * st * cf - 4 * q * r * sf * sf * st
                 + 2 * q * r * st - 2 * r * r * sf * st * cf) / (ct * ct)
        g_psi = np.array([0.0, sf / ct, cf / ct, 0.0])
        e1, e2, e3_, e4 = x[0:3] - rP[0], V - rP[1], xi3 - rP[2], xi4 - rP[3]
        # FTDO for d_1, surface (30), law (32)
        z1_dot, v1 = _ftdo(z1, V, xi3, lam1, fg.L1)
        sigma = (e4 + z1[2]) + L3a * (e3_ + z1[1]) + L2a * e2 + L1a * e1
        ns = np.sqrt(sigma @ sigma)
        term = KP * sigma * ns ** (a1 - 1) if ns > 0 else np.zeros(3)
        rhs = (f_p - rP[4] + z2[1] + v1[2] + L3a * (e4 + v1[1]) + L2a * (e3_ + z1[1]) + L1a * e2 + term)
        b = R.T @ rhs  # K^-1 b = [-b_1 / T, b_0 / T, b_2]
        tau_pos = m * np.array([-b[1] / T, b[0] / T, b[2]])
        # yaw surface (33), law (35)
        epsi1, epsi2 = psi - psiref[k, 0], psi_dot - psiref[k, 1]
        sigma_psi = epsi2 + lam4 * epsi1
        yaw_rhs = -psiref[k, 2] + z3[1] + lam4 * epsi2 + Kpsi * _sig(sigma_psi, a2)
        tau_psi = -(f_psi + g_psi[0] * tau_pos[0] + g_psi[1] * tau_pos[1] + g_psi[3] * tau_pos[2] + yaw_rhs) / g_psi[2]
        u_t = np.array([tau_pos[0], tau_pos[1], tau_psi, tau_pos[2]])
        # nominal accelerations and the FTDOs for d_2, d_3
        KU = np.array([T * u_t[1], -T * u_t[0], u_t[3]])
        P4 = f_p - R @ KU / m
        psidd = f_psi + g_psi @ u_t
        z2_dot, _ = _ftdo(z2, xi4, P4, lam2, fg.L2)
        z3_dot, _ = _ftdo(z3, psi_dot, psidd, lam3, fg.L3)
        # allocation, eq. (4)
        d_col = (-T / m + g - Zw * V[2]) / Zcol
        Om = x[9:12]
        gyro = np.cross(Om, J * Om) / J
        rest = B_rest_inv @ (u_t[0:3] + gyro - A @ Om - B[:, 0] * d_col)
        u = np.array([d_col, rest[0], rest[1], rest[2]])
        U[k] = u
        # memory update (explicit Euler) and one RK4 step of the plant
        T, Td = T + H * Td, Td + H * u_t[3]
        z1 = [z + H * zd for z, zd in zip(z1, z1_dot)]
        z2 = [z + H * zd for z, zd in zip(z2, z2_dot)]
        z3 = [z + H * zd for z, zd in zip(z3, z3_dot)]
        k1 = plant(x, u, wind[0][k])
        k2 = plant(x + H / 2 * k1, u, wind[1][k])
        k3 = plant(x + H / 2 * k2, u, wind[1][k])
        k4 = plant(x + H * k3, u, wind[2][k])
        x = x + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    wall = time.perf_counter() - t_start
    return {"t": tk, "x": X, "u": U, "memory": M, "x_final": x, "wall_s": wall}


def agreement(duration: float = 0.5, scenario: str = "maneuver", seed: int = 0) -> dict[str, float]:
    """Largest differences of the numpy loop against ``simulate(..., backend="casadi")``.

    Returns
    -------
    dict
        ``x``, ``u``, ``memory``: max |numpy - casadi| / max(1, |casadi|).
    """
    from heli_sym.sim.loop import simulate

    ref = simulate(scenario, "csmc", seed=seed, duration=duration, backend="casadi", progress=False)
    res = closed_loop(scenario, duration=duration, seed=seed)

    def rel(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))

    return {"x": rel(res["x"], ref.x), "u": rel(res["u"], ref.u), "memory": rel(res["memory"], ref.memory)}


if __name__ == "__main__":  # pragma: no cover
    print(agreement())
    out = closed_loop(duration=2.0)
    print(f"numpy loop: 2 s of the maneuver in {out['wall_s']:.2f} s")
