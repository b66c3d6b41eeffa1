"""Settings of the NMPC baseline (:class:`MPCOptions`): weights, horizon, bounds, solver mode."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from heli_sym._validate import number, vector
from heli_sym.conventions import H
from heli_sym.errors import ConfigError
from heli_sym.params import MPCGains, mpc_rules

__all__ = ['MODES', 'RTI_SOLVERS', 'MPCOptions']

MODES = ("rti", "converged")

#: How an RTI step is solved: one linearisation and one QP (qrqp or hpipm), or ``sqpmethod`` with one iteration.
RTI_SOLVERS = ("qrqp", "qrqp-condensed", "hpipm", "sqpmethod")


@dataclass(frozen=True)
class MPCOptions:
    """Settings of the NMPC baseline.

    Parameters
    ----------
    horizon_s : float, default 1.5
        Prediction horizon [s]; must be a whole number of samples.  The
        default is 1.5 s rather than 1.0 s because the slowest open-loop mode
        of the hover linearisation is the heave mode, time constant
        ``1 / |Z_w| = 1.31 s`` (yaw: ``1 / |A_33| = 1.02 s``); see
        :func:`mpc_checks`.
    dt : float, default 0.05
        Sample time and shooting interval [s]; a multiple of h = 1 ms.  One
        RK4 step of 0.05 s is stable on the fastest mode (roll-rate damping
        -48.2 1/s: ``|lambda dt| = 2.41 < 2.785``).
    Q_position, Q_velocity, Q_attitude, Q_rate : 3 floats
        Diagonal state weights (x, y, z), (u, v, w), (phi, theta, psi), (p, q, r)
        in 1/m^2, s^2/m^2, 1/rad^2, s^2/rad^2.
    R : 4 floats
        Diagonal input weights (col, lon, lat, ped) in 1/rad^2.
    terminal_factor : float, default 10
        Terminal weight = ``terminal_factor * Q``.
    u_lower, u_upper : 4 floats
        Input bounds [rad] on the deviations from trim.  Defaults
        ``|d_col| <= 0.3``, ``|d_lon|, |d_lat| <= 0.2``, ``|d_ped| <= 0.4``:
        roughly 15-30 times the RMS inputs of the paper's Table 2 (0.015-0.019,
        0.004-0.016, 0.010-0.022, 0.023-0.079 rad), i.e. never active in normal
        tracking yet of the order of the +-10..20 deg travel of small-helicopter
        swash-plate / tail-pitch servos; 0.3 rad of collective is already
        ``|Z_col| 0.3 = 39 m/s^2`` (4 g) of vertical acceleration.
    mode : {"rti", "converged"}
        One full SQP step per sample, or SQP to convergence.
    max_iter : int, default 20
        SQP iteration limit in ``"converged"`` mode (0 is allowed: forces the
        solver to return its initial guess, used to test failure handling).
    rti_warmup : int, default 5
        SQP iterations at the first sample of an RTI run.
    rti_solver : {"qrqp", "qrqp-condensed", "hpipm", "sqpmethod"}, default "qrqp-condensed"
        How one RTI step is solved (``"rti"`` mode): ``"qrqp"``, ``"qrqp-condensed"`` and ``"hpipm"``
        linearise once and solve one QP (:mod:`heli_sym.control.mpc.rti`; qrqp on the sparse
        KKT system; the condensed input-only QP by a primal-dual active set with qrqp as
        fallback, the default, fastest in C; hpipm on the OCP stage structure, CasADi
        VM only); ``"sqpmethod"`` is CasADi's SQP method with one iteration and
        qrqp (the same step, with a second constraint Jacobian per call).  The C export
        (``heli-sym codegen --controller mpc``) generates the configured step (hpipm is
        refused there).  ``"converged"`` mode always uses ``sqpmethod``.
    tol_pr, tol_du : float
        Primal / dual tolerances of ``"converged"`` mode.
    offset_free : bool, default False
        Feed the prediction-error disturbance estimate to the model.
    observer_gain : float, default 0.3
        L of the disturbance observer, in (0, 1].
    """

    # weights, horizon and bounds: defaults from heli_sym.params.MPCGains (the gain file's [mpc])
    horizon_s: float = MPCGains.horizon_s
    dt: float = MPCGains.dt
    Q_position: tuple[float, float, float] = MPCGains.Q_position
    Q_velocity: tuple[float, float, float] = MPCGains.Q_velocity
    Q_attitude: tuple[float, float, float] = MPCGains.Q_attitude
    Q_rate: tuple[float, float, float] = MPCGains.Q_rate
    R: tuple[float, float, float, float] = MPCGains.R
    terminal_factor: float = MPCGains.terminal_factor
    u_lower: tuple[float, float, float, float] = MPCGains.u_lower
    u_upper: tuple[float, float, float, float] = MPCGains.u_upper
    mode: str = "rti"
    max_iter: int = 20
    rti_warmup: int = 5
    rti_solver: str = "qrqp-condensed"
    tol_pr: float = 1e-6
    tol_du: float = 1e-4
    offset_free: bool = False
    observer_gain: float = 0.3

    @classmethod
    def from_gains(cls, gains: MPCGains, **solver: Any) -> "MPCOptions":
        """Options with the weights, horizon and bounds of a gain set's ``[mpc]`` section."""
        return cls(**gains.to_dict(), **solver)

    def __post_init__(self) -> None:
        for name in ("Q_position", "Q_velocity", "Q_attitude", "Q_rate"):
            object.__setattr__(self, name, vector(getattr(self, name), 3, f"MPCOptions.{name}", what="numbers"))
        for name in ("R", "u_lower", "u_upper"):
            object.__setattr__(self, name, vector(getattr(self, name), 4, f"MPCOptions.{name}", what="numbers"))
        for name in ("horizon_s", "dt", "terminal_factor", "tol_pr", "tol_du", "observer_gain"):
            object.__setattr__(self, name, number(getattr(self, name), f"MPCOptions.{name}"))
        mpc_rules(self, "MPCOptions.", ConfigError)
        if self.mode not in MODES:
            raise ConfigError(f"MPCOptions.mode: choose one of {', '.join(MODES)}, got {self.mode!r}")
        if self.rti_solver not in RTI_SOLVERS:
            raise ConfigError(f"MPCOptions.rti_solver: choose one of {', '.join(RTI_SOLVERS)}, "
                              f"got {self.rti_solver!r}")
        for name in ("max_iter", "rti_warmup"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ConfigError(f"MPCOptions.{name}: expected an integer >= 0, got {v!r}")
        if self.tol_pr <= 0 or self.tol_du <= 0:
            raise ConfigError("MPCOptions.tol_pr / tol_du: tolerances must be > 0")
        if not isinstance(self.offset_free, bool):
            raise ConfigError(f"MPCOptions.offset_free: expected true/false, got {self.offset_free!r}")
        if not 0.0 < self.observer_gain <= 1.0:
            raise ConfigError(f"MPCOptions.observer_gain: must be in (0, 1], got {self.observer_gain}")

    @property
    def n_intervals(self) -> int:
        """N, the number of shooting intervals (rounded)."""
        return max(1, int(round(self.horizon_s / self.dt)))

    @property
    def steps_per_sample(self) -> int:
        """Plant steps of h = 1 ms per MPC sample (rounded)."""
        return max(1, int(round(self.dt / H)))

    @property
    def q(self) -> np.ndarray:
        """The 12 diagonal entries of Q."""
        return np.array(self.Q_position + self.Q_velocity + self.Q_attitude + self.Q_rate)

    @property
    def r(self) -> np.ndarray:
        """The 4 diagonal entries of R."""
        return np.array(self.R)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}
