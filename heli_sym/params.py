"""Typed, validated parameters and gains (paper section 5, eq. 50).

Every number of the paper's section 5 lives here as a documented default.
Two named gain sets exist:

``paper-printed``
    Exactly the numbers printed in section 5.
``default``
    What heli-sym simulates with: the printed set with documented
    corrections (see :data:`CORRECTIONS`).  ``heli-sym verify`` computes
    why a correction is needed; nothing here asserts it.

Parameters and gains load from and save to TOML.  Unknown keys, wrong
shapes or types and non-finite numbers raise
:class:`~heli_sym.errors.ParameterError` naming the field.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from heli_sym._validate import check_keys, number
from heli_sym.conventions import MAX_DURATION
from heli_sym.errors import ConfigError, HeliSymError, ParameterError
from heli_sym.fileio import load_user_toml, user_path
from heli_sym.wording import beside

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
__all__ = ["FTDO_DISCRETIZATIONS", "HelicopterParams", "SurfaceGains", "FTDOGains", "CSMCGains", "SMCGains", "ENDOGains", "MPCGains",
           "GainSet", "CORRECTIONS", "NAMED_SETS", "MAX_MPC_INTERVALS", "MAX_SURFACE_COEFFICIENT", "MAX_B_ENTRY", "MAX_B_CONDITION", "HELICOPTER_RANGES", "mpc_rules",
           "paper_printed", "default_gains", "gains_from_dict", "load_gains", "dump_gains", "save_gains"]

Vec2 = tuple[float, float]
#: How the FTDOs are advanced between samples (``[ftdo] discretization``; conventions).
FTDO_DISCRETIZATIONS: tuple[str, ...] = ("explicit-euler", "implicit", "livne-levant")
Mat3 = tuple[Vec3, Vec3, Vec3]
Mat34 = tuple[Vec4, Vec4, Vec4]


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------
def _coerce(value: Any, tp: Any, where: str) -> Any:
    """Coerce ``value`` to the annotated type ``tp`` (float or nested tuples)."""
    if tp is float:
        return number(value, where, error=ParameterError)
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(f"{where}: expected a string, got {value!r}")
        return value
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"{where}: expected a list of {len(args)} entries, got {value!r}")
        if len(value) != len(args):
            raise ParameterError(f"{where}: expected {len(args)} entries, got {len(value)}")
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    raise TypeError(f"unsupported field type {tp!r}")  # pragma: no cover (programming error)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """Resolved field annotations of ``cls``, once per class (``typing.get_type_hints`` evaluates the
    string annotations anew on each call: 0.2 ms per section, 2 ms of every load of a gain set)."""
    return typing.get_type_hints(cls)


class _Validated:
    """Mixin: coerce every field to its annotation on construction."""

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            where = f"{self._section}.{f.name}"
            object.__setattr__(self, f.name, _coerce(getattr(self, f.name), hints[f.name], where))
        self._check()

    _section = "?"

    def _check(self) -> None:
        """Validity (not design conditions): overridden where a value is meaningless."""

    def to_dict(self) -> dict[str, Any]:
        def plain(v: Any) -> Any:
            return [plain(x) for x in v] if isinstance(v, tuple) else v

        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: Any = None) -> Any:
        if not isinstance(data, dict):
            raise ParameterError(f"[{cls._section}]: expected a table, got {type(data).__name__}")
        check_keys(data, [f.name for f in dataclasses.fields(cls)], cls._section, error=ParameterError)
        base = base if base is not None else cls()
        return dataclasses.replace(base, **data)


# --------------------------------------------------------------------------
# helicopter (eq. 50)
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class HelicopterParams(_Validated):
    """Physical parameters of the small-scale helicopter, eq. (50).

    Parameters
    ----------
    m : float
        Mass [kg] (paper: 8.2).
    g : float
        Gravitational acceleration [m/s^2] (9.81).
    Z_w : float
        Heave stability derivative [1/s] (-0.7615).
    Z_col : float
        Collective input derivative [m/(rad s^2)] (-131.4125).
    J : (3,) floats
        Diagonal of the inertia matrix J [kg m^2] (0.18, 0.34, 0.28).
    A : 3x3 floats
        Moment stability-derivative matrix [1/s]; paper: diag(-48.1757, -25.5048, -0.9808).
    B : 3x4 floats
        Moment input-derivative matrix [1/s^2], eq. (50): entries at most :data:`MAX_B_ENTRY` in
        magnitude, columns 2-4 (lon, lat, ped) of condition number at most :data:`MAX_B_CONDITION`.
    """

    _section = "helicopter"

    m: float = 8.2
    g: float = 9.81
    Z_w: float = -0.7615
    Z_col: float = -131.4125
    J: Vec3 = (0.18, 0.34, 0.28)
    A: Mat3 = ((-48.1757, 0.0, 0.0), (0.0, -25.5048, 0.0), (0.0, 0.0, -0.9808))
    B: Mat34 = (
        (0.0, 0.0, 1689.5, 0.0),
        (0.0, 894.5, 0.0, 0.0),
        (-0.3705, 0.0, 0.0, 135.8),
    )

    def _check(self) -> None:
        if self.m <= 0:
            raise ParameterError(f"helicopter.m: mass must be > 0, got {self.m}")
        if self.g <= 0:
            raise ParameterError(f"helicopter.g: gravity must be > 0, got {self.g}")
        if self.Z_col == 0:
            raise ParameterError("helicopter.Z_col: must be non-zero (collective would have no effect)")
        if min(self.J) <= 0:
            raise ParameterError(f"helicopter.J: inertias must be > 0, got {self.J}")
        for name, (lo, hi, unit) in HELICOPTER_RANGES.items():
            values = np.abs(np.ravel(np.array(getattr(self, name), dtype=float)))
            bad = values[(values > hi) | (values < lo)]
            if bad.size:
                what = f"{lo:g} to {hi:g}" if lo > 0 else f"at most {hi:g}"
                raise ParameterError(f"helicopter.{name}: |{name}| = {bad[0]:g} {unit} is outside what heli-sym "
                                     f"derives and flies reliably ({what} {unit}; the paper's: "
                                     f"{_paper_value(name)}); check the units of [helicopter] {name}")
        _check_input_matrix(self.B)

    @property
    def J_mat(self) -> np.ndarray:
        return np.diag(self.J)

    @property
    def A_mat(self) -> np.ndarray:
        return np.array(self.A)

    @property
    def B_mat(self) -> np.ndarray:
        return np.array(self.B)


#: Magnitudes of the scalar and diagonal helicopter parameters heli-sym accepts: ``name: (lowest, highest, unit)``
#: (conventions, "Helicopter parameter ranges"). Beyond them the derivation's numerical rank tests fail (a mass of
#: 1e10 kg makes the input's effect on the position fall below their tolerance: "relative degree > 6") or the flight
#: under- or overflows; they span many decades around the paper's values (8.2 kg, 9.81 m/s^2, J of 0.18-0.34 kg m^2).
HELICOPTER_RANGES: dict[str, tuple[float, float, str]] = {
    "m": (1e-3, 1e5, "kg"),
    "g": (0.1, 100.0, "m/s^2"),
    "J": (1e-6, 1e5, "kg m^2"),
    "Z_col": (1e-3, 1e6, "m/(rad s^2)"),
    "Z_w": (0.0, 1e4, "1/s"),
    "A": (0.0, 1e6, "1/s"),
}


def _paper_value(name: str) -> str:
    v = getattr(HelicopterParams, name)
    return ", ".join(f"{x:g}" for x in np.ravel(np.array(v, dtype=float)) if x != 0 or name != "A") or "0"


#: Largest magnitude of an entry of ``[helicopter] B`` [1/s^2 per rad] (conventions, "Limits on inputs"): the
#: paper's largest is 1689.5; with entries of 1e300 the allocation's inputs underflow to 0 and the run flies unactuated.
MAX_B_ENTRY = 1e6
#: Largest condition number (largest over smallest singular value) of B's moment columns 2-4 (lon, lat, ped),
#: which the allocation of eq. (4) inverts: scale-invariant, so a well-conditioned B of any size passes (the
#: paper's is 12.4); beyond it the allocation loses more than cond * 2.2e-16 = 2e-8 of its relative accuracy.
MAX_B_CONDITION = 1e8


def _check_input_matrix(B: Mat34) -> None:
    """Raise unless ``B``'s entries are within :data:`MAX_B_ENTRY` and its columns 2-4 within :data:`MAX_B_CONDITION`.

    Parameters
    ----------
    B : 3x4 floats
        The moment input-derivative matrix (finite: coerced before).

    Raises
    ------
    ParameterError
        Naming the entry that is too large, or the condition number of columns 2-4.
    """
    M = np.array(B, dtype=float)
    big = np.argwhere(np.abs(M) > MAX_B_ENTRY)
    if big.size:
        i, j = (int(k) for k in big[0])
        raise ParameterError(f"helicopter.B[{i}][{j}]: magnitude at most {MAX_B_ENTRY:g} 1/s^2, got {M[i, j]:g} "
                             f"(the paper's largest entry is 1689.5)")
    s = np.linalg.svd(M[:, 1:4], compute_uv=False)
    with np.errstate(over="ignore"):  # a singular value of 5e-324: inf, said in the message (no RuntimeWarning line)
        cond = s[0] / s[-1] if s[-1] > 0 else np.inf
    if not cond <= MAX_B_CONDITION:
        raise ParameterError(
            f"helicopter.B: columns 2-4 (lon, lat, ped) are {'singular' if cond * np.finfo(float).eps >= 1 else 'nearly singular'} "
            f"(condition number {cond:.3g}, at most {MAX_B_CONDITION:g} allowed); the allocation of eq. (4) inverts "
            f"them: give each of lon, lat and ped an independent moment")


# --------------------------------------------------------------------------
# gains (section 5)
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class SurfaceGains(_Validated):
    """Sliding-surface coefficients, eq. (30) and (33).

    Parameters
    ----------
    Lambda1, Lambda2, Lambda3 : (3,) floats
        Diagonals of Lambda_1..3 (x, y, z); paper: 27, 9, 1 on every axis.
    lambda4 : float
        Yaw surface coefficient of eq. (33); paper: 1.

    Notes
    -----
    Each coefficient is at most :data:`MAX_SURFACE_COEFFICIENT` in magnitude; any sign, 0 included, is
    ``heli-sym verify``'s to judge (:func:`heli_sym.verify.surface.surface_checks`).
    """

    _section = "surface"

    Lambda1: Vec3 = (27.0, 27.0, 27.0)
    Lambda2: Vec3 = (9.0, 9.0, 9.0)
    Lambda3: Vec3 = (1.0, 1.0, 1.0)
    lambda4: float = 1.0

    def _check(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            for i, v in (enumerate(value) if isinstance(value, tuple) else [(None, value)]):
                if abs(v) > MAX_SURFACE_COEFFICIENT:
                    where = f"surface.{f.name}" + ("" if i is None else f"[{i}]")
                    raise ParameterError(f"{where}: magnitude at most {MAX_SURFACE_COEFFICIENT:g}, got {v:g} (the "
                                         f"paper's coefficients are 27, 9 and 1; the checks of the surface cannot "
                                         f"judge larger ones)")


#: Largest magnitude of a sliding-surface coefficient (conventions, "Sliding-surface coefficients"), as of a swept
#: gain: eq. (47)'s check of a surface with Lambda_1 = 1e300 ended in numpy's "Eigenvalues did not converge".
#: The other gains are not bounded: their checks judge any finite value (K_psi = 1e308 fails the first steps).
MAX_SURFACE_COEFFICIENT = 1e100


@dataclass(frozen=True)
class FTDOGains(_Validated):
    """Finite-time disturbance observer coefficients, eq. (10)-(25).

    Parameters
    ----------
    lambda1 : (4,) floats
        (lambda_0^1 .. lambda_3^1) of the third-order observer of d_1; paper: 4, 3, 3, 4.
    L1 : float
        Its Lipschitz constant, > 0; paper: 10.
    lambda2 : (2,) floats
        (lambda_0^2, lambda_1^2) of the observer of d_2; paper: 4, 4.
    L2 : float
        > 0; paper: 15.
    lambda3 : (2,) floats
        (lambda_0^3, lambda_1^3) of the observer of d_3; paper: 3, 3.
    L3 : float
        > 0; paper: 10.
    discretization : {"explicit-euler", "implicit", "livne-levant"}
        How the observers advance between samples: ``explicit-euler`` (the
        default, z + h z'), ``implicit`` (backward Euler of the first-order
        d_2, d_3 observers solved in closed form, of the third-order d_1
        observer by a fixed number of Newton steps on its scalar equation) or
        ``livne-levant`` (explicit Euler plus the Taylor terms of Livne and
        Levant 2014 on the third-order d_1 observer; the first-order ones are
        explicit Euler). See :mod:`heli_sym.control.observers`.

    Notes
    -----
    Only the L are validated here (a non-positive one is no observer); gains ``lambda`` that
    fail the observers' design conditions are ``heli-sym verify``'s to report
    (:func:`heli_sym.verify.ftdo.ftdo_static_checks`), and ``simulate`` warns of them.
    """

    _section = "ftdo"

    lambda1: Vec4 = (4.0, 3.0, 3.0, 4.0)
    L1: float = 10.0
    lambda2: Vec2 = (4.0, 4.0)
    L2: float = 15.0
    lambda3: Vec2 = (3.0, 3.0)
    L3: float = 10.0
    discretization: str = "explicit-euler"

    def _check(self) -> None:
        for i in (1, 2, 3):
            L = getattr(self, f"L{i}")
            if L <= 0:  # a bound on |d^(n)|; the observer's gains are lambda_i L^(1/(n-i+1)) (eq. 10-25)
                raise ParameterError(f"ftdo.L{i}: the Lipschitz constant of the d_{i} observer must be > 0, got {L:g} "
                                     f"(its gains scale with L^(1/k): 0 turns the observer off, a negative L has no "
                                     f"real root)")
        if self.discretization not in FTDO_DISCRETIZATIONS:
            raise ParameterError(f"ftdo.discretization: unknown method {self.discretization!r}; "
                                 f"choose one of {', '.join(FTDO_DISCRETIZATIONS)}")


@dataclass(frozen=True)
class CSMCGains(_Validated):
    """Continuous sliding-mode control law, eq. (32) and (35).

    Parameters
    ----------
    K_P : (3,) floats
        Diagonal of K_P; paper: 5, 15, 20.
    K_psi : float
        Paper: 2.
    alpha1, alpha2 : float
        Exponents in (0, 1); paper: 0.8, 0.8.
    """

    _section = "csmc"

    K_P: Vec3 = (5.0, 15.0, 20.0)
    K_psi: float = 2.0
    alpha1: float = 0.8
    alpha2: float = 0.8


@dataclass(frozen=True)
class SMCGains(_Validated):
    """Traditional SMC (switching law on the plain tracking-error surface).

    Parameters
    ----------
    K_P : (3,) floats
        Paper: 60, 100, 300.
    K_psi : float
        Paper: 10.
    """

    _section = "smc"

    K_P: Vec3 = (60.0, 100.0, 300.0)
    K_psi: float = 10.0


@dataclass(frozen=True)
class ENDOGains(_Validated):
    """ENDO-SMC of the paper's ref. [28] (reconstruction; see ``controllers``).

    Parameters
    ----------
    K_P : (3,) floats
        Paper: 5, 25, 40.
    K_psi : float
        Paper: 2.
    pole_d1 : float
        Pole (rad/s, negative) placed with multiplicity by the extended observer of d_1
        and its two derivatives. Not printed in the paper: heli-sym's choice.
    pole_d2 : float
        Pole of the observer of d_2 (heli-sym's choice).
    pole_d3 : float
        Pole of the observer of d_3 (heli-sym's choice).
    """

    _section = "endo"

    K_P: Vec3 = (5.0, 25.0, 40.0)
    K_psi: float = 2.0
    pole_d1: float = -10.0
    pole_d2: float = -20.0
    pole_d3: float = -20.0


@dataclass(frozen=True)
class MPCGains(_Validated):
    """Weights, horizon and input bounds of the NMPC baseline (not in the paper: heli-sym's).

    The solver settings (mode, iteration limits, tolerances) live in
    :class:`heli_sym.control.mpc.options.MPCOptions`, which takes its defaults for these
    fields from here.

    Parameters
    ----------
    horizon_s : float
        Prediction horizon [s] (1.5: longer than the slowest open-loop mode, heave 1/|Z_w| = 1.31 s), at most
        the longest flight (:data:`heli_sym.conventions.MAX_DURATION`).
    dt : float
        Sample time and shooting interval [s] (0.05).
    Q_position, Q_velocity, Q_attitude, Q_rate : (3,) floats
        Diagonal state weights.
    R : (4,) floats
        Diagonal input weights (col, lon, lat, ped).
    terminal_factor : float
        Terminal weight = terminal_factor * Q.
    u_lower, u_upper : (4,) floats
        Input bounds [rad] on the deviations from trim.
    """

    _section = "mpc"

    def _check(self) -> None:
        mpc_rules(self, "mpc.", ParameterError)

    horizon_s: float = 1.5
    dt: float = 0.05
    Q_position: Vec3 = (20.0, 20.0, 40.0)
    Q_velocity: Vec3 = (2.0, 2.0, 4.0)
    Q_attitude: Vec3 = (1.0, 1.0, 20.0)
    Q_rate: Vec3 = (0.1, 0.1, 1.0)
    R: Vec4 = (100.0, 100.0, 100.0, 100.0)
    terminal_factor: float = 10.0
    u_lower: Vec4 = (-0.3, -0.2, -0.2, -0.4)
    u_upper: Vec4 = (0.3, 0.2, 0.2, 0.4)


#: Upper bound on the NMPC horizon in shooting intervals (30 by default).  Building the solver grows
#: faster than N (7 s and 0.2 GB at 200, 40 s and 0.65 GB at 500; 2000 ran out of memory after 5 min).
MAX_MPC_INTERVALS = 200


def mpc_rules(values: Any, prefix: str, error: type[HeliSymError]) -> None:
    """The validity rules of the NMPC weights, horizon and bounds (one place for gain files and options).

    Parameters
    ----------
    values : MPCGains or MPCOptions
        Anything with the fields of :class:`MPCGains` (already coerced to floats).
    prefix : str
        Prefix of the field names in messages (``"mpc."`` for gain files).
    error : type
        The error class to raise.

    Raises
    ------
    HeliSymError
        A non-positive horizon or sample time, a horizon longer than the longest flight
        (:data:`heli_sym.conventions.MAX_DURATION`), a sample longer than the horizon,
        more than :data:`MAX_MPC_INTERVALS` intervals, or a lower bound not below
        its upper bound.
    """
    if values.horizon_s <= 0:
        raise error(f"{prefix}horizon_s: must be > 0, got {values.horizon_s}")
    if values.dt <= 0:
        raise error(f"{prefix}dt: must be > 0, got {values.dt}")
    if values.horizon_s > MAX_DURATION:  # also bounds dt, and so dt / h and the plant steps of a sample
        raise error(f"{prefix}horizon_s: at most {MAX_DURATION:g} s (the longest flight), got {beside(values.horizon_s, MAX_DURATION)} s")
    if values.dt > values.horizon_s:
        raise error(f"{prefix}dt: {values.dt} s is longer than the horizon {values.horizon_s} s")
    n = values.horizon_s / values.dt  # inf for a dt near 0 (5e-324), which round() cannot take
    if not math.isfinite(n) or round(n) > MAX_MPC_INTERVALS:  # N as MPCOptions.n_intervals rounds it
        count = f"{n:.4g}" if math.isfinite(n) else f"over {sys.float_info.max:.2g}"
        raise error(f"{prefix}horizon_s: {values.horizon_s:g} s at dt = {values.dt:g} s is "
                    f"{count} intervals, more than the {MAX_MPC_INTERVALS} allowed")
    if any(lo >= up for lo, up in zip(values.u_lower, values.u_upper)):
        raise error(f"{prefix}u_lower/u_upper: every lower bound must be below its upper bound, "
                    f"got {values.u_lower} / {values.u_upper}")


_SECTIONS: dict[str, type] = {
    "helicopter": HelicopterParams,
    "surface": SurfaceGains,
    "ftdo": FTDOGains,
    "csmc": CSMCGains,
    "smc": SMCGains,
    "endo": ENDOGains,
    "mpc": MPCGains,
}


@dataclass(frozen=True)
class GainSet:
    """Everything a simulation or check needs: helicopter parameters and all gains.

    Parameters
    ----------
    name : str
        Label ("paper-printed", "default" or the file it came from).
    helicopter, surface, ftdo, csmc, smc, endo
        The sections; each defaults to the paper's printed values.
    mpc
        The NMPC baseline's weights, horizon and bounds (heli-sym's choice).
    """

    name: str = "paper-printed"
    helicopter: HelicopterParams = field(default_factory=HelicopterParams)
    surface: SurfaceGains = field(default_factory=SurfaceGains)
    ftdo: FTDOGains = field(default_factory=FTDOGains)
    csmc: CSMCGains = field(default_factory=CSMCGains)
    smc: SMCGains = field(default_factory=SMCGains)
    endo: ENDOGains = field(default_factory=ENDOGains)
    mpc: MPCGains = field(default_factory=MPCGains)

    def to_dict(self) -> dict[str, Any]:
        return {s: getattr(self, s).to_dict() for s in _SECTIONS}

    def replace(self, **sections: Any) -> "GainSet":
        return dataclasses.replace(self, **sections)


#: Documented corrections applied by the ``default`` set: (section, field,
#: corrected value, reasoning).  Whether the printed value really fails is
#: *computed* by ``heli_sym.verify.corrections``; this table only holds the choice.
CORRECTIONS: tuple[tuple[str, str, Any, str], ...] = (
    (
        "surface",
        "Lambda2",
        (27.0, 27.0, 27.0),
        "with the printed Lambda_1=27, Lambda_2=9, Lambda_3=1 the surface polynomial "
        "s^3 + 1 s^2 + 9 s + 27 is not Hurwitz (Routh needs lambda_3*lambda_2 > lambda_1); "
        "27, 9 are the coefficients of (s+3)^3 = s^3 + 9 s^2 + 27 s + 27 shifted by one place, "
        "so the correction places the triple root at -3: Lambda_1=27, Lambda_2=27, Lambda_3=9. "
        "Lambda_3 = 9 alone restores stability; Lambda_2 = 27 is a placement choice (verify says so)",
    ),
    ("surface", "Lambda3", (9.0, 9.0, 9.0), "needed: with the printed Lambda_3 = 1 the polynomial is not Hurwitz; "
     "with Lambda_2 = 27 it gives (s+3)^3"),
)


def paper_printed() -> GainSet:
    """The numbers printed in section 5, unchanged."""
    return GainSet(name="paper-printed")


def default_gains() -> GainSet:
    """The printed set with :data:`CORRECTIONS` applied (what heli-sym simulates with)."""
    gs = GainSet(name="default")
    for section, name, value, _ in CORRECTIONS:
        gs = gs.replace(**{section: dataclasses.replace(getattr(gs, section), **{name: value})})
    return gs


NAMED_SETS = {"paper-printed": paper_printed, "default": default_gains}


def gains_from_dict(data: dict[str, Any], name: str = "user") -> GainSet:
    """Build a :class:`GainSet` from a TOML-like mapping.

    Parameters
    ----------
    data : dict
        Optional top-level ``base`` (a named set, default ``"default"``) and
        tables ``helicopter``, ``surface``, ``ftdo``, ``csmc``, ``smc``,
        ``endo``, ``mpc``; missing tables and keys are taken from ``base``.
    name : str
        Label for the result.

    Raises
    ------
    ParameterError
        Unknown table or key, wrong shape or type, non-finite number.
    """
    if not isinstance(data, dict):
        raise ParameterError("gain file: expected a table at top level")
    data = dict(data)
    base_name = data.pop("base", "default")
    if not isinstance(base_name, str) or base_name not in NAMED_SETS:
        raise ParameterError(f"base: unknown gain set {base_name!r}; choose one of {', '.join(NAMED_SETS)}")
    gs = NAMED_SETS[base_name]()
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ParameterError(
            f"unknown table [{unknown[0]}]; allowed: base, {', '.join(_SECTIONS)}"
        )
    sections = {s: _SECTIONS[s].from_dict(data[s], getattr(gs, s)) for s in data}
    return dataclasses.replace(gs, name=name, **sections)


def load_gains(name_or_path: str | Path | GainSet | None = None) -> GainSet:
    """Resolve a gain-set argument: a :class:`GainSet`, a named set or a TOML path.

    Parameters
    ----------
    name_or_path : str, Path, GainSet or None
        ``None`` means ``"default"``.

    Raises
    ------
    ParameterError
        Unknown name, unreadable or malformed file, invalid values.
    """
    if name_or_path is None:
        return default_gains()
    if isinstance(name_or_path, GainSet):
        return name_or_path
    text = str(name_or_path)
    if text in NAMED_SETS:
        return NAMED_SETS[text]()
    path = user_path(name_or_path, "gain set", tuple(NAMED_SETS))
    if path.suffix != ".toml" and not (path.exists() or path.is_symlink()):
        raise ParameterError(
            f"unknown gain set {text!r}: give one of {', '.join(NAMED_SETS)} or a path to a .toml file"
        )
    try:
        data = load_user_toml(path, "gain file")
    except ConfigError as exc:
        raise ParameterError(str(exc)) from None
    try:
        return gains_from_dict(data, name=text)
    except ParameterError as exc:
        raise ParameterError(f"gain file {text}: {exc}") from None


def dump_gains(gains: GainSet) -> str:
    """TOML text of a full gain set (``load_gains`` of it gives the same set)."""
    return tomli_w.dumps({"base": "paper-printed", **gains.to_dict()})


def save_gains(gains: GainSet, path: str | Path) -> None:
    """Write :func:`dump_gains` to ``path`` atomically."""
    from heli_sym.fileio import atomic_write_text

    atomic_write_text(Path(path), dump_gains(gains))
