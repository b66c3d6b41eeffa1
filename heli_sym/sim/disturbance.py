r"""Lumped disturbances of the paper's simulations (model uncertainty + wind gust).

The paper (section 5) states only

.. math::

    [f_d^T\ \tau_d^T]^T = \Delta\,[P^T\ V^T\ \Theta^T\ \Omega^T]^T + d_{wind},
    \qquad d_{wind} = [0\ 0\ f_{dw}\ 0\ 0\ \tau_{dw}]^T,

with :math:`\Delta \in \mathbb{R}^{6\times 12}` "pseudorandom values in (-1, 1)" and
:math:`d_{wind}` "produced by wind gusts [39]" (no gust model, no seed, no magnitudes).
This module pins every missing detail.  Each choice below is a default the user can change
through :class:`DisturbanceConfig`; the justification is given with it.

Units and where the disturbances act
------------------------------------
``f_d`` is added to :math:`\dot V` (eq. 1), so it is an *acceleration* in m/s^2 in the
inertial NED frame (z down).  ``tau_d`` is added to :math:`\dot\Omega`, so it is an
*angular acceleration* in rad/s^2 in the body frame.  (The paper's later definitions
``d_1 = (1/m) R f_d`` and ``J^{-1} tau_d`` treat them as a force and a moment instead; that is
an inconsistency of the paper, reported elsewhere; this module follows eq. 1.)
The state is ``x = [P(3), V(3), Theta(3), Omega(3)]`` as in the conventions.

Model-uncertainty matrix Delta
------------------------------
``Delta = delta_scale * diag-by-column(block_scale) * U``, ``U`` with i.i.d. entries drawn by
``rng.uniform(-1, 1, (6, 12))`` (half-open ``[-1, 1)``; the endpoint has probability 2^-53).

*Why a scale at all.*  The printed magnitude (entries up to 1 multiplying positions of tens of
metres) would give tens of m/s^2 of "uncertainty" -- several g acting on an 8.2 kg hovering
helicopter, which no model error of a flying vehicle produces and which the paper's small
tracking errors (Table 1, cm level) rule out.  A single factor keeps the paper's structure
("all 72 entries i.i.d. on a symmetric interval") and only fixes the physical size.

*Default* ``delta_scale = 0.01`` (all four column blocks with multiplier 1).  Worst case per
row, ``|Delta_block x_block| <= delta_scale * ||x_block||_1``, on the paper's runs::

    column block   largest ||x_block||_1 on the maneuver (51)   worst term     hover (P0)
    P (m)          ~99  (x_r <= 84, |y_r| <= 10, z_r = -5)      <= 0.99 m/s^2  <= 0.025
    V (m/s)        ~16  (|x_r'| <= 8, |y_r'| <= 7.9)            <= 0.16        ~0
    Theta (rad)    ~6.9 (psi_r -> 2 pi, |phi|, |theta| < 0.3)   <= 0.07        <= 0.001
    Omega (rad/s)  ~1   (r_r = 0.1 pi, small p, q)              <= 0.01        ~0

so ``|f_d|`` stays below ~1 m/s^2 (0.1 g; a typical random row gives ~0.5 m/s^2) and the
uncertainty part of ``tau_d`` below ~1.2 rad/s^2, i.e. a few mrad of cyclic/pedal given the
input derivatives of (50) (1689.5, 894.5, 135.8 rad/s^2 per rad).  The position block
dominates, as the paper's structure implies; ``delta_block_scale`` (multipliers for the
P, V, Theta, Omega columns, default 1 each) lets a user re-balance the blocks without
changing the random draw.

Wind gust: Dryden turbulence, MIL-F-8785C low-altitude form
-----------------------------------------------------------
The paper cites a gust reference without a model.  We use the Dryden spectra of
MIL-F-8785C (low altitude, h < 1000 ft), with h in ft:

* scale lengths ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``;
* intensities ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``;
* one-sided temporal PSD of the transverse components (w and v), airspeed V0,
  ``x = L omega / V0``:  ``Phi(omega) = sigma^2 L/(pi V0) (1 + 3 x^2) / (1 + x^2)^2``,
  normalised so ``int_0^inf Phi = sigma^2``; its integral is
  ``F(x) = (2 atan x - x / (1 + x^2)) / pi``.

Defaults and why:

* ``altitude_m = 5`` -- the maneuver flies at z_r = -5 m (5 m above ground).  16.4 ft gives
  ``L_w = 5 m``, ``L_v = 36.6 m``.
* ``w20_knots = 15`` -- MIL-F-8785C "light" turbulence (moderate 30, severe 45):
  ``sigma_w = 0.772 m/s``, ``sigma_v = 1.498 m/s``.  A light gust suits a small UAV that is
  only flown in benign weather.
* ``mean_wind_mps = 5`` -- V0, the mean wind that advects the frozen turbulence past the
  hovering helicopter (Taylor's hypothesis, spatial frequency Omega = omega / V0).  5 m/s is a
  gentle breeze (Beaufort 3), a realistic flying condition consistent with "light"
  turbulence.  V0 is held constant although the helicopter's own speed changes during the
  maneuver, so that ``d_wind`` is a function of t only, as in the paper.
* Realisation: a **sum of sinusoids**, ``w_g(t) = sum_k a_k sin(omega_k t + phi_k)`` (likewise
  ``v_g``) with ``n_components = 40`` frequencies, log-spaced bins between
  ``omega_min = 0.05`` and ``omega_max = 2`` rad/s.  The bin edges are
  ``geomspace(omega_min, omega_max, K + 1)``; ``omega_k`` is the geometric centre of bin k and
  ``a_k = sqrt(2 int_bin Phi)`` -- the exact-bin form of the usual ``sqrt(2 Phi(omega_k)
  d omega_k)``, which makes the realised variance equal the PSD integral over the band
  exactly instead of to O(d omega^2).  A sum of sinusoids is C-infinity with
  ``|d^n w_g / dt^n| <= sum_k a_k omega_k^n`` (:meth:`Disturbance.derivative_bounds`), which is
  what Assumption 1 of the FTDO needs (a filtered white noise would have no bounded derivative
  of the order the third-order FTDO assumes).

  - ``omega_min = 0.05`` rad/s has period 126 s, twice the longest (60 s) run; slower
    components would look like constant offsets over a run.
  - ``omega_max = 2`` rad/s (default).  Content up to ~20 rad/s would still act on the rotor
    disc (wavelengths 2 pi V0 / omega longer than the ~1.8 m rotor), but it violates the
    paper's FTDO premise by orders of magnitude: at 20 rad/s the bound on the third
    derivative of f_dw is ~1.5e3 m/s^5 against the printed L_1 = 10.  At 2 rad/s the bound is
    ~4 m/s^5 < L_1 (and |tau_dw'| ~ 3 < L_3 = 10), so the default disturbance satisfies
    Assumption 1 with the printed Lipschitz constants -- the reproduction tests the paper
    under its own premise -- while the heave response (pole |Z_w| = 0.76 rad/s) already
    filters what is cut.  ``heli-sym verify`` computes these bounds for the configuration
    used; set ``gust.omega_max = 20`` to see the FTDO outside its assumption.
  - The band then holds a smaller fraction of the Dryden variance (reported by
    :meth:`Disturbance.to_dict` as the coverage fractions).
  - Phases ``phi_k`` are i.i.d. uniform on [0, 2 pi).

Mapping of the gust velocities to the paper's channels
------------------------------------------------------
Rotor and tail forces depend on the air-relative velocity, ``v_air = v - v_gust`` (gust = air
velocity, positive along the NED/body axes: w_g > 0 is a downdraft, v_g > 0 air moving to the
right).  Replacing v by v - v_gust in a stability-derivative term ``X_v v`` adds ``-X_v v_gust``:

* ``f_dw = -Z_w w_g`` with the paper's heave damping ``Z_w = -0.7615 1/s`` (``z_w`` argument of
  :func:`make_disturbance`, default the paper's value; the plant passes its own).  A
  downdraft increases the rotor inflow like a climb would, reducing thrust, so it accelerates
  the helicopter downward (+z).  rms ``|Z_w| sigma_w sqrt(coverage) = 0.57 m/s^2``.
* ``tau_dw = -N_v v_g`` with a weathercock (yaw-from-sideslip) derivative ``n_v = 0.5``
  rad/s^2 per m/s -- an **assumption** (the paper's model has no N_v).  With J_zz = 0.28 kg m^2
  and a tail arm of ~1 m it corresponds to a tail side-force derivative of 0.14 N/(m/s), ~2 % of
  the main rotor's heave derivative ``m |Z_w| = 6.2 N/(m/s)``; it gives rms
  ``tau_dw = 0.70 rad/s^2``, about 5 mrad of pedal (B_ped = 135.8), well inside the paper's
  RMS pedal of 23 mrad.  (The sign is written ``-N_v v_g`` for consistency with
  ``-Z_w w_g``; with N_v > 0 a positive sideslip gust yaws the nose to the left.  The phases
  are symmetric, so the sign does not change the statistics.)  The lateral gust is taken in the
  body frame (the vehicle heading into the mean wind), i.e. the yaw rotation of the maneuver
  does not rotate the turbulence field.

The longitudinal gust u_g does not enter: the paper's ``d_wind`` has zeros in the x, y force
and roll/pitch moment channels.

Determinism
-----------
One ``np.random.default_rng(seed)`` stream per realisation, drawn in this fixed order:

1. ``U = rng.uniform(-1, 1, (6, 12))`` (row-major, 72 draws) -> Delta;
2. ``rng.uniform(0, 2 pi, K)`` -> phases of w_g;
3. ``rng.uniform(0, 2 pi, K)`` -> phases of v_g.

Hence the same seed gives bit-identical arrays, Delta does not depend on the gust settings,
and the gust phases do not depend on ``delta_scale``.  For ``kind = "none"`` nothing is drawn:
Delta and all amplitudes are zero (the frequencies are kept, so the parameter vector has the
same layout).

Parameter vector
----------------
:meth:`Disturbance.parameters` packs, in this order, ``Delta`` (72, row-major), ``omega_w``,
``a_w``, ``phi_w``, ``omega_v``, ``a_v``, ``phi_v`` (K each) and the two gains ``-Z_w``, ``-N_v``:
``n = 74 + 6 K`` entries (314 for K = 40).  :meth:`Disturbance.lumped_casadi_param` builds the
same expression from a symbolic ``p``, so a compiled closed loop can take a new realisation
(new seed, new intensity) without recompiling.
Inside the closed loop
----------------------
The step takes the gust as a precomputed per-step table and Delta as an input
(:meth:`Disturbance.wind_table`; the rule and the code are in :mod:`heli_sym.sim.disturbance_inputs`).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from heli_sym._validate import number
from heli_sym._validate import seed as check_seed
from heli_sym.errors import ConfigError
from heli_sym.sim.disturbance_inputs import N_DELTA, N_WIND, TERMS, lumped_from_inputs, sum_of_sines_grid
from heli_sym.sim.disturbance_config import BLOCKS, KINDS, MAX_GUST_COMPONENTS, DisturbanceConfig, GustConfig
from heli_sym.sim.dryden import FT, KNOT, dryden_low_altitude, dryden_transverse_cdf, dryden_transverse_psd

__all__ = [
    "resolve_disturbance",
    "N_WIND",
    "N_DELTA",
    "TERMS",
    "lumped_from_inputs",
    "disturbance_table",
    "MAX_GUST_COMPONENTS",
    "PAPER_Z_W",
    "FT",
    "KNOT",
    "KINDS",
    "BLOCKS",
    "GustConfig",
    "DisturbanceConfig",
    "Disturbance",
    "make_disturbance",
    "dryden_low_altitude",
    "dryden_transverse_psd",
    "dryden_transverse_cdf",
]

#: Heave damping derivative of the paper (section 5), 1/s.
PAPER_Z_W = -0.7615

_N_DELTA = 72
_N_GAINS = 2


# --------------------------------------------------------------------------- expressions
def _sum_of_sines_np(t, omega, amp, phase):
    t = np.asarray(t, dtype=float)
    arg = np.multiply.outer(t, omega) + phase
    return np.sin(arg) @ amp


def _wind_expr(t, om_w, a_w, ph_w, om_v, a_v, ph_v, g_w, g_v):
    """2x1 CasADi [f_dw; tau_dw]; data arguments may be DM or symbolic columns."""
    w_g = ca.dot(a_w, ca.sin(om_w * t + ph_w))
    v_g = ca.dot(a_v, ca.sin(om_v * t + ph_v))
    return ca.vertcat(g_w * w_g, g_v * v_g)


def _lumped_expr(x, t, delta, wind):
    if isinstance(x, (np.ndarray, list, tuple)):
        x = ca.DM(np.asarray(x, dtype=float).reshape(-1))
    x = ca.vec(x)
    if x.shape != (12, 1):
        raise ConfigError(f"lumped disturbance: state must have 12 entries, got shape {x.shape}")
    d = ca.mtimes(delta, x)
    zero = 0 * t
    f_d = d[0:3] + ca.vertcat(zero, zero, wind[0])
    tau_d = d[3:6] + ca.vertcat(zero, zero, wind[1])
    return f_d, tau_d


def _check_seed(seed: Any) -> int:
    return check_seed(seed, "disturbance seed")


def _check_order(order: Any) -> int:
    if not isinstance(order, (int, np.integer)) or isinstance(order, (bool, np.bool_)) or order < 0:
        raise ConfigError(f"derivative order: expected a non-negative integer, got {order!r}")
    return int(order)


# --------------------------------------------------------------------------- realisation
class Disturbance:
    """One seeded realisation of the lumped disturbance.

    Build it with :func:`make_disturbance`.  All arrays are read-only.

    Attributes
    ----------
    config : DisturbanceConfig
        The configuration it was drawn from.
    seed : int
        Seed of the ``numpy.random.default_rng`` stream.
    z_w : float
        Heave damping derivative used in ``f_dw = -z_w w_g`` (1/s).
    Delta : numpy.ndarray, shape (6, 12)
        Model-uncertainty matrix.
    omega_w, amp_w, phase_w : numpy.ndarray, shape (K,)
        Frequencies (rad/s), amplitudes (m/s) and phases (rad) of the vertical gust w_g.
    omega_v, amp_v, phase_v : numpy.ndarray, shape (K,)
        The same for the lateral gust v_g.
    gain_w, gain_v : float
        ``f_dw = gain_w w_g`` (``-z_w``), ``tau_dw = gain_v v_g`` (``-n_v``).
    dryden : dict
        Scale lengths and intensities of the Dryden model (m, m/s).
    """

    def __init__(
        self,
        config: DisturbanceConfig,
        seed: int,
        *,
        z_w: float = PAPER_Z_W,
    ) -> None:
        if not isinstance(config, DisturbanceConfig):
            raise ConfigError(f"disturbance config: expected a DisturbanceConfig, got {type(config).__name__}")
        self.config = config
        self.seed = _check_seed(seed)
        self.z_w = number(z_w, "disturbance z_w")
        g = config.gust
        k = g.n_components
        self.dryden = dryden_low_altitude(g.altitude_m, g.w20_knots * KNOT)
        edges = np.geomspace(g.omega_min, g.omega_max, k + 1)
        self._edges = edges
        omega = np.sqrt(edges[:-1] * edges[1:])
        v0 = g.mean_wind_mps
        self.coverage_w = float(
            dryden_transverse_cdf(g.omega_max, self.dryden["L_w"], v0)
            - dryden_transverse_cdf(g.omega_min, self.dryden["L_w"], v0)
        )
        self.coverage_v = float(
            dryden_transverse_cdf(g.omega_max, self.dryden["L_v"], v0)
            - dryden_transverse_cdf(g.omega_min, self.dryden["L_v"], v0)
        )

        if config.kind == "none":
            delta = np.zeros((6, 12))
            amp_w = np.zeros(k)
            amp_v = np.zeros(k)
            ph_w = np.zeros(k)
            ph_v = np.zeros(k)
        else:
            rng = np.random.default_rng(self.seed)
            raw = rng.uniform(-1.0, 1.0, (6, 12))  # draw 1: Delta
            ph_w = rng.uniform(0.0, 2.0 * math.pi, k)  # draw 2: w_g phases
            ph_v = rng.uniform(0.0, 2.0 * math.pi, k)  # draw 3: v_g phases
            col = np.repeat(np.asarray(config.delta_block_scale, dtype=float), 3)
            delta = config.delta_scale * raw * col[None, :]
            amp_w = self._bin_amplitudes(self.dryden["sigma_w"], self.dryden["L_w"], v0, edges)
            amp_v = self._bin_amplitudes(self.dryden["sigma_v"], self.dryden["L_v"], v0, edges)

        def ro(a):
            a = np.array(a, dtype=float)
            a.setflags(write=False)
            return a

        self.Delta = ro(delta)
        self.omega_w = ro(omega)
        self.omega_v = ro(omega)
        self.amp_w = ro(amp_w)
        self.amp_v = ro(amp_v)
        self.phase_w = ro(ph_w)
        self.phase_v = ro(ph_v)
        self.gain_w = -self.z_w
        self.gain_v = -g.n_v

    @staticmethod
    def _bin_amplitudes(sigma: float, length: float, v0: float, edges: np.ndarray) -> np.ndarray:
        frac = np.diff(dryden_transverse_cdf(edges, length, v0))
        return np.sqrt(2.0 * sigma**2 * np.maximum(frac, 0.0))

    # ------------------------------------------------------------------ numpy
    @property
    def n_components(self) -> int:
        """Number of sinusoids per gust component, K."""
        return int(self.omega_w.size)

    def gust(self, t):
        """Gust velocities ``(w_g, v_g)`` in m/s at time(s) ``t`` (numpy, shape of ``t``)."""
        return (
            _sum_of_sines_np(t, self.omega_w, self.amp_w, self.phase_w),
            _sum_of_sines_np(t, self.omega_v, self.amp_v, self.phase_v),
        )

    def wind(self, t):
        """Wind channels ``(f_dw, tau_dw)`` (m/s^2, rad/s^2) at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like
            Time in s.

        Returns
        -------
        tuple of (float or numpy.ndarray)
            ``f_dw`` and ``tau_dw`` with the shape of ``t``.
        """
        w_g, v_g = self.gust(t)
        return self.gain_w * w_g, self.gain_v * v_g

    def wind_derivative(self, t, order: int):
        """Exact ``order``-th time derivative of ``(f_dw, tau_dw)`` at ``t`` (numpy).

        ``d^n/dt^n a sin(omega t + phi) = a omega^n sin(omega t + phi + n pi / 2)``.
        """
        n = _check_order(order)
        shift = n * math.pi / 2.0
        dw = _sum_of_sines_np(t, self.omega_w, self.amp_w * self.omega_w**n, self.phase_w + shift)
        dv = _sum_of_sines_np(t, self.omega_v, self.amp_v * self.omega_v**n, self.phase_v + shift)
        return self.gain_w * dw, self.gain_v * dv

    def lumped(self, x, t):
        """Lumped disturbance ``(f_d, tau_d)`` (numpy).

        Parameters
        ----------
        x : array_like, shape (12,) or (N, 12)
            State ``[P, V, Theta, Omega]``.
        t : float or array_like, shape () or (N,)
            Time in s.

        Returns
        -------
        f_d, tau_d : numpy.ndarray, shape (3,) or (N, 3)
            Acceleration (m/s^2, NED) and angular acceleration (rad/s^2, body).
        """
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (12,):
            raise ConfigError(f"lumped disturbance: state must have 12 entries in its last axis, got shape {x.shape}")
        d = x @ self.Delta.T
        f_dw, tau_dw = self.wind(t)
        d = np.array(d, dtype=float)
        d[..., 2] = d[..., 2] + f_dw
        d[..., 5] = d[..., 5] + tau_dw
        return d[..., 0:3], d[..., 3:6]

    # ------------------------------------------------------------------ per-step inputs
    @property
    def terms(self) -> tuple[str, ...]:
        """The non-zero parts of the lumped disturbance, a subset of :data:`TERMS` in that order.

        ``"delta"`` when Delta has a non-zero entry, ``"wind"`` when a gust amplitude
        and its gain are non-zero; ``()`` for ``kind = "none"``.  A closed-loop step is
        built with these parts only.
        """
        out = []
        if np.any(self.Delta):
            out.append("delta")
        if (np.any(self.amp_w) and self.gain_w) or (np.any(self.amp_v) and self.gain_v):
            out.append("wind")
        return tuple(out)

    def delta_vector(self) -> np.ndarray:
        """Delta as the step's input: 72 entries, row-major."""
        return np.ascontiguousarray(self.Delta.ravel(order="C"), dtype=float)

    def stage_wind(self, t, h: float) -> np.ndarray:
        """The step's wind input at step start time(s) ``t``: ``(N, 6)`` (direct evaluation).

        Parameters
        ----------
        t : float or array_like
            Start times of the steps [s].
        h : float
            Step length [s].

        Returns
        -------
        numpy.ndarray, shape (N, 6)
            ``[f_dw, tau_dw]`` at ``t``, ``t + h/2`` and ``t + h`` (the RK4 stage times).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        cols = [np.stack(self.wind(t + s), axis=1) for s in (0.0, h / 2, h)]
        return np.ascontiguousarray(np.hstack(cols))

    def wind_table(self, n_steps: int, h: float) -> np.ndarray:
        """The step's wind input for steps k = 0..n_steps-1 (``t_k = k h``), vectorised.

        The gust on the half-step grid ``j h / 2`` (j = 0..2 n_steps), evaluated by angle
        addition; row k is ``[W(t_k), W(t_k + h/2), W(t_k + h)]`` with ``W = [f_dw, tau_dw]``
        (the exact-sample rule of :mod:`heli_sym.sim.disturbance_inputs`).  Zeros when the gust is off.

        Parameters
        ----------
        n_steps : int
            Number of steps.
        h : float
            Step length [s].

        Returns
        -------
        numpy.ndarray, shape (n_steps, 6), C-contiguous
        """
        n = int(n_steps)
        if "wind" not in self.terms:
            return np.zeros((n, N_WIND))
        m = 2 * n + 1
        grid = np.empty((m, 2))
        grid[:, 0] = self.gain_w * sum_of_sines_grid(m, h / 2, self.omega_w, self.amp_w, self.phase_w)
        grid[:, 1] = self.gain_v * sum_of_sines_grid(m, h / 2, self.omega_v, self.amp_v, self.phase_v)
        # row k is grid rows 2k, 2k + 1, 2k + 2: six consecutive numbers of the flat grid from 4k on (one copy
        # of an overlapping view, instead of three strided ones)
        step = grid.strides[0]
        return np.ascontiguousarray(np.lib.stride_tricks.as_strided(grid, shape=(n, N_WIND), strides=(2 * step, step // 2),
                                                                    writeable=False))

    # ------------------------------------------------------------------ CasADi
    def wind_casadi(self, t):
        """``[f_dw; tau_dw]`` as a 2x1 CasADi expression of a scalar ``t`` (SX or MX)."""
        return _wind_expr(
            t,
            ca.DM(self.omega_w),
            ca.DM(self.amp_w),
            ca.DM(self.phase_w),
            ca.DM(self.omega_v),
            ca.DM(self.amp_v),
            ca.DM(self.phase_v),
            self.gain_w,
            self.gain_v,
        )

    def lumped_casadi(self, x, t):
        """``(f_d, tau_d)`` as 3x1 CasADi expressions of a 12x1 ``x`` and a scalar ``t``."""
        return _lumped_expr(x, t, ca.DM(self.Delta), self.wind_casadi(t))

    @staticmethod
    def n_parameters_for(n_components: int) -> int:
        """Length of the parameter vector for K gust components: ``74 + 6 K``."""
        return _N_DELTA + 6 * int(n_components) + _N_GAINS

    @property
    def n_parameters(self) -> int:
        """Length of :meth:`parameters`."""
        return self.n_parameters_for(self.n_components)

    def parameters(self) -> np.ndarray:
        """Flat parameter vector (layout in the module docstring)."""
        return np.concatenate(
            [
                self.Delta.ravel(order="C"),
                self.omega_w,
                self.amp_w,
                self.phase_w,
                self.omega_v,
                self.amp_v,
                self.phase_v,
                [self.gain_w, self.gain_v],
            ]
        )

    @staticmethod
    def _unpack(p):
        if isinstance(p, (np.ndarray, list, tuple)):
            p = ca.DM(np.asarray(p, dtype=float).reshape(-1))
        n = int(p.numel())
        k, rem = divmod(n - _N_DELTA - _N_GAINS, 6)
        if rem or k < 1:
            raise ConfigError(
                f"disturbance parameter vector: length {n} is not 74 + 6 K; build it with Disturbance.parameters()"
            )
        p = ca.vec(p)
        delta = ca.reshape(p[0:_N_DELTA], 12, 6).T  # column-major reshape of row-major data
        o = _N_DELTA
        parts = [p[o + i * k : o + (i + 1) * k] for i in range(6)]
        g_w = p[o + 6 * k]
        g_v = p[o + 6 * k + 1]
        return delta, parts, g_w, g_v

    @staticmethod
    def wind_casadi_param(t, p):
        """``[f_dw; tau_dw]`` from a (symbolic or numeric) parameter vector ``p``."""
        _, parts, g_w, g_v = Disturbance._unpack(p)
        return _wind_expr(t, *parts, g_w, g_v)

    @staticmethod
    def lumped_casadi_param(x, t, p):
        """``(f_d, tau_d)`` built from a parameter vector ``p`` (SX/MX/DM, length ``74 + 6 K``).

        With ``p = dist.parameters()`` this equals :meth:`lumped_casadi`; with a symbolic ``p``
        a compiled function can switch realisations without recompiling.
        """
        delta, parts, g_w, g_v = Disturbance._unpack(p)
        return _lumped_expr(x, t, delta, _wind_expr(t, *parts, g_w, g_v))

    # ------------------------------------------------------------------ bounds & report
    def derivative_bounds(self, order: int) -> dict[str, float]:
        """Analytic bounds of the ``order``-th time derivative of the gust parts.

        ``|d^n w_g / dt^n| <= sum_k a_k omega_k^n`` for all t (triangle inequality), likewise
        for v_g; ``f_dw`` and ``tau_dw`` scale by ``|z_w|`` and ``n_v``.

        Parameters
        ----------
        order : int
            Derivative order n >= 0.

        Returns
        -------
        dict
            ``w_g``, ``v_g`` (m/s^(n+1)), ``f_dw`` (m/s^(n+2)), ``tau_dw`` (rad/s^(n+2)).
        """
        n = _check_order(order)
        bw = float(np.sum(self.amp_w * self.omega_w**n))
        bv = float(np.sum(self.amp_v * self.omega_v**n))
        return {"w_g": bw, "v_g": bv, "f_dw": abs(self.gain_w) * bw, "tau_dw": abs(self.gain_v) * bv}

    def derivative_rms(self, order: int) -> dict[str, float]:
        """Long-time RMS of the ``order``-th derivative: ``sqrt(sum_k a_k^2 omega_k^(2n) / 2)``."""
        n = _check_order(order)
        rw = float(np.sqrt(np.sum((self.amp_w * self.omega_w**n) ** 2) / 2.0))
        rv = float(np.sqrt(np.sum((self.amp_v * self.omega_v**n) ** 2) / 2.0))
        return {"w_g": rw, "v_g": rv, "f_dw": abs(self.gain_w) * rw, "tau_dw": abs(self.gain_v) * rv}

    def to_dict(self) -> dict[str, Any]:
        """Summary for reports: config, seed, model constants and statistics (no full arrays)."""
        digest = hashlib.sha256(self.parameters().tobytes()).hexdigest()
        return {
            "config": self.config.to_dict(),
            "seed": self.seed,
            "z_w": self.z_w,
            "dryden": dict(self.dryden),
            "band_coverage": {"w_g": self.coverage_w, "v_g": self.coverage_v},
            "delta": {
                "max_abs": float(np.max(np.abs(self.Delta))),
                "frobenius": float(np.linalg.norm(self.Delta)),
            },
            "rms": self.derivative_rms(0),
            "derivative_bounds": {str(n): self.derivative_bounds(n) for n in range(5)},
            "derivative_rms": {str(n): self.derivative_rms(n) for n in range(1, 5)},
            "n_parameters": self.n_parameters,
            "parameters_sha256": digest,
        }

    def __repr__(self) -> str:
        return f"Disturbance(kind={self.config.kind!r}, seed={self.seed}, K={self.n_components})"


def make_disturbance(
    config: DisturbanceConfig | Mapping[str, Any] | None,
    seed: int,
    *,
    z_w: float = PAPER_Z_W,
) -> Disturbance:
    """Draw one realisation of the lumped disturbance.

    Parameters
    ----------
    config : DisturbanceConfig, Mapping or None
        Configuration (a mapping is passed through :meth:`DisturbanceConfig.from_dict`; None =
        defaults).
    seed : int
        Non-negative seed of the single ``numpy.random.default_rng`` stream.
    z_w : float, optional
        Heave damping derivative of the plant (1/s); default the paper's -0.7615.

    Returns
    -------
    Disturbance

    Raises
    ------
    ConfigError
        Bad configuration or seed.
    """
    if config is None:
        config = DisturbanceConfig()
    elif isinstance(config, Mapping):
        config = DisturbanceConfig.from_dict(config)
    return Disturbance(config, seed, z_w=z_w)


def resolve_disturbance(scenario: Any, disturbance: Any, seed: int, z_w: float) -> "Disturbance":
    """The disturbance a run flies: the scenario's table, or ``disturbance`` when given (the one rule).

    Parameters
    ----------
    scenario : Scenario
        Supplies the default disturbance table (``scenario.disturbance``).
    disturbance : {"paper", "none"}, dict or None
        None: the scenario's table. A kind name: that kind, keeping the
        scenario's settings when the scenario's table is of the same kind. A
        dict: a full disturbance table.
    seed : int
        Realisation (Delta and gust phases).
    z_w : float
        The helicopter's Z_w [1/s] (the gust's heave force).

    Returns
    -------
    Disturbance

    Raises
    ------
    ConfigError
        Unknown kind or a malformed table.
    """
    return make_disturbance(disturbance_table(scenario, disturbance), seed, z_w=z_w)


def disturbance_table(scenario: Any, disturbance: Any) -> Any:
    """The disturbance table a run resolves to (the rule of :func:`resolve_disturbance`, without building it).

    Parameters
    ----------
    scenario : Scenario
        Supplies the default table.
    disturbance : {"paper", "none"}, dict or None
        As for :func:`resolve_disturbance`.

    Returns
    -------
    dict or str
        What :func:`make_disturbance` takes.

    Raises
    ------
    ConfigError
        Unknown kind.
    """
    cfg = scenario.disturbance if disturbance is None else disturbance
    if isinstance(cfg, str):
        if cfg not in KINDS:
            raise ConfigError(f"unknown disturbance {cfg!r}; choose one of {', '.join(repr(k) for k in KINDS)}")
        cfg = {**(scenario.disturbance if scenario.disturbance.get("kind", "paper") == cfg else {}), "kind": cfg}
    return cfg

