"""Relative degrees and decoupling rank of the helicopter models, numerically at sample points.

:func:`relative_degree` finds, for each output of ``X' = f + G u``, the first Lie
derivative order at which an input appears (``L_G L_f^(k-1) h != 0`` at some sample
point) and the rank of the decoupling matrix over the samples;
:func:`nominal_relative_degree` applies it to model (3) with inputs (T_m, tau~), and
:func:`heli_sym.verify.claims` to the dynamic extension of :mod:`heli_sym.model.derivation`
(the claim "total relative degree 8 of 12, a 4-D zero dynamics").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from heli_sym.errors import ParameterError
from heli_sym.model.derivation import INPUT_NAMES, STATE_NAMES
from heli_sym.model.plant import attitude_kinematics, rotation_matrix
from heli_sym.params import HelicopterParams

__all__ = ["RelativeDegree", "relative_degree", "nominal_relative_degree"]


@dataclass
class RelativeDegree:
    """Relative-degree analysis of one model (numerical at random points)."""

    model: str
    n: int
    outputs: list[str]
    degrees: list[int]
    decoupling_rank_min: int
    decoupling_rank_max: int
    n_points: int
    decoupling_det: str = ""
    singular_set: list[str] = field(default_factory=list)

    @property
    def total(self) -> int:
        return sum(self.degrees)

    @property
    def well_defined(self) -> bool:
        """Vector relative degree exists: decoupling matrix nonsingular at every sample."""
        return self.decoupling_rank_min == len(self.outputs)

    @property
    def zero_dynamics_dim(self) -> int:
        """Dimension of the zero dynamics, ``n - total``."""
        return self.n - self.total

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the analysis (with the derived properties)."""
        return {
            "model": self.model, "n": self.n, "outputs": self.outputs, "degrees": self.degrees,
            "total": self.total, "zero_dynamics_dim": self.zero_dynamics_dim,
            "decoupling_rank": [self.decoupling_rank_min, self.decoupling_rank_max],
            "well_defined": self.well_defined, "decoupling_det": self.decoupling_det,
            "singular_set": self.singular_set,
        }


def relative_degree(name: str, X: Any, f: Any, G: Any, hs: list[Any], out_names: list[str],
                     points: np.ndarray, max_order: int = 6, tol: float = 1e-9) -> tuple[RelativeDegree, Any]:
    """Per-output relative degree (first k with L_G L_f^(k-1) h != 0 at some sample) and decoupling rank.

    Parameters
    ----------
    name : str
        Name of the model in the result.
    X, f, G : casadi.SX
        State vector (n), drift f (n) and input matrix G (n x m) of ``X' = f + G u``.
    hs, out_names : list of casadi.SX, list of str
        The scalar outputs and their names, same order.
    points : numpy.ndarray, shape (n, N)
        Sample states, one column per point.
    max_order, tol : int, float, default 6, 1e-9
        Highest order tried (beyond: ParameterError); an input gain counts as non-zero above ``tol`` at a sample.

    Returns
    -------
    (RelativeDegree, casadi.SX)
        The analysis and the decoupling matrix (one row per output).
    """
    degrees, rows = [], []
    for h, out in zip(hs, out_names):
        L = h
        for k in range(1, max_order + 1):
            gain = ca.jacobian(L, X) @ G
            vals = np.array(ca.Function("g", [X], [ca.densify(gain)]).map(points.shape[1])(points))
            if np.max(np.abs(vals)) > tol:
                degrees.append(k)
                rows.append(gain)
                break
            L = ca.jacobian(L, X) @ f
        else:  # parameters within HELICOPTER_RANGES never get here; a combination at their ends might
            raise ParameterError(f"the {name} model's output {out} shows no input effect within {max_order} derivatives "
                                 f"(tolerance {tol:g}): check the [helicopter] parameters' units and magnitudes")
    D = ca.vertcat(*rows)
    Dfun = ca.Function("D", [X], [ca.densify(D)])
    ranks = [np.linalg.matrix_rank(np.array(Dfun(points[:, i])), tol=1e-9) for i in range(points.shape[1])]
    info = RelativeDegree(name, int(X.numel()), out_names, degrees, int(min(ranks)), int(max(ranks)), points.shape[1])
    return info, D


def nominal_relative_degree(params: HelicopterParams, points: np.ndarray) -> RelativeDegree:
    """Model (3) with inputs (T_m, tau~): per-output degrees and decoupling rank.

    Parameters
    ----------
    params : HelicopterParams
        Helicopter parameters.
    points : numpy.ndarray, shape (>= 12, N)
        Sample states (the first 12 rows are read, e.g. ``sample_points()["X"]``).

    Returns
    -------
    RelativeDegree
    """
    x = ca.vertcat(*[ca.SX.sym(n) for n in STATE_NAMES])
    v = ca.vertcat(ca.SX.sym("T_m"), *[ca.SX.sym(n) for n in INPUT_NAMES[:3]])
    Theta, Omega = x[6:9], x[9:12]
    e3 = ca.DM([0, 0, 1])
    F = ca.vertcat(x[3:6], params.g * e3 - rotation_matrix(Theta) @ e3 * v[0] / params.m,
                   attitude_kinematics(Theta) @ Omega, v[1:4])
    f = ca.substitute(F, v, ca.DM.zeros(4))
    G = ca.jacobian(F, v)
    info, _ = relative_degree("nominal (3)", x, f, G, [x[0], x[1], x[2], x[8]], ["x", "y", "z", "psi"], points[:12])
    return info
