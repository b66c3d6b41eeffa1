"""Flight scenarios: duration, initial state, reference and disturbance table.

Built-in scenarios live as TOML files in the package data folder
``heli_sym/data/scenarios/`` (``hover``: paper section 5.1, ``maneuver``: section
5.2).  A user scenario is a ``.toml`` file of the same form::

    name = "my-flight"             # optional, default: the file stem made a name
    description = "..."            # optional
    duration = 20.0                # s, 0 < duration <= 3600
    reference = "maneuver"         # a builtin name, or a table of pieces:
    # [reference]
    # x = [{until = 4.0, expr = "t**2"}, {expr = "8*t - 16"}]

    [initial]                      # NED, z down; missing entries are 0
    position = [1.0, 1.0, -0.5]
    velocity = [0.0, 0.0, 0.0]
    attitude = [0.0, 0.0, "pi/30"] # (phi, theta, psi); numbers or expressions
    rates = [0.0, 0.0, 0.0]        # (p, q, r)

    [disturbance]                  # passed on to the disturbance model
    kind = "paper"

Every mistake raises :class:`~heli_sym.errors.ConfigError` naming the file and
the field.  Without ``name`` the file's stem is the name, made one that the name rule
accepts (:func:`heli_sym._validate.label_from`: a control character becomes ``_``, a
stem past 100 characters is cut and tagged with its hash).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from heli_sym._validate import label, label_from, number
from heli_sym.conventions import MAX_DURATION, H
from heli_sym.errors import ConfigError
from heli_sym.fileio import load_user_toml, user_path
from heli_sym.sim.reference import PiecewiseReference, builtin_reference, parse_expression
from heli_sym.sim.disturbance_config import DisturbanceConfig
from heli_sym.wording import beside

__all__ = [
    "MAX_DURATION",
    "BOUNDS",
    "GUARD_MIN",
    "state_faults",
    "within_bounds",
    "INITIAL_KEYS",
    "initial_vector",
    "check_initial",
    "Scenario",
    "scenario_from_dict",
    "available_scenarios",
    "scenario_file",
    "load_scenario",
]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Sub-tables of ``[initial]``, in state order (each 3 entries).
INITIAL_KEYS = ("position", "velocity", "attitude", "rates")
#: Divergence bounds of a flight: |P| [m], |V| [m/s] and |Omega| [rad/s] of every entry. A state beyond them is
#: no flight any more (the run stops: :func:`heli_sym.sim.loop.check_chunk`, :mod:`heli_sym.sim.step`), so an
#: initial state beyond them is refused when the scenario is loaded.
BOUNDS = {"position": 1e4, "velocity": 300.0, "rate": 50.0}
#: Smallest |T_m| [N], |cos(theta)| and |cos(phi)| of a flight (where K(T_m), Pi(Theta) and the yaw law (35) are
#: singular, the run stops); an initial attitude below them is refused when the scenario is loaded.
GUARD_MIN = {"T_m": 1e-3, "cos_theta": 1e-3, "cos_phi": 1e-3}


#: The ``[initial]`` vectors :data:`BOUNDS` limits: ``key: (bound, unit, symbol)``.
_BOUNDED = {"position": ("position", "m", "|P|"), "velocity": ("velocity", "m/s", "|V|"),
            "rates": ("rate", "rad/s", "|Omega|")}


def state_faults(x: np.ndarray) -> list[tuple[np.ndarray, str]]:
    """The run-stop rules of :data:`BOUNDS` on the states ``x`` (n, >= 12), as (mask over n, what failed).

    Every flight loop stops on the first sample a mask holds (the closed loop's
    :func:`heli_sym.sim.loop.check_chunk`, which adds the guards and the reference, and the
    NMPC's :mod:`heli_sym.sim.mpc_loop`).

    Parameters
    ----------
    x : numpy.ndarray, shape (n, k), k >= 12
        One state per row, ``[P, V, Theta, Omega, ...]``.

    Returns
    -------
    list of (numpy.ndarray, str)
        Non-finite entries (of every column), then |P|, |V| and |Omega| beyond their bounds.
    """
    faults = [(~np.all(np.isfinite(x), axis=1), "a state became non-finite")]
    with np.errstate(invalid="ignore"):
        for key, (bound, unit, symbol) in _BOUNDED.items():  # position, velocity, rates: in state order
            i = 3 * INITIAL_KEYS.index(key)
            faults.append((np.max(np.abs(x[:, i:i + 3]), axis=1) > BOUNDS[bound],
                           f"{symbol} exceeded {BOUNDS[bound]:g} {unit}"))
    return faults


#: The largest |entry| of a state within :data:`BOUNDS`, per entry of ``[P, V, Theta, Omega]`` (Theta unbounded).
_STATE_LIMITS = np.repeat([BOUNDS[_BOUNDED[k][0]] if k in _BOUNDED else np.inf for k in INITIAL_KEYS], 3)


def within_bounds(x: np.ndarray) -> bool:
    """Whether no row of ``x`` breaks a rule of :func:`state_faults` (one vectorised test; the rules say which).

    Parameters
    ----------
    x : numpy.ndarray, shape (n, k), k >= 12

    Returns
    -------
    bool
    """
    return bool(np.isfinite(x).all() and (np.abs(x[:, 0:12]) <= _STATE_LIMITS).all())


_TOP_KEYS = ("name", "description", "duration", "reference", "initial", "disturbance")


def _number(value: Any, where: str) -> float:
    """A finite float from a number or a constant expression string such as ``"pi/30"``."""
    if isinstance(value, str):
        value = float(parse_expression(value, where, allow_t=False))
    return number(value, where)


def initial_vector(vec: Any, where: str, key: str) -> list[float]:
    """One entry of a scenario's ``[initial]`` table: 3 numbers or constant expressions (``"pi/30"``).

    Parameters
    ----------
    vec : Any
        The value read from TOML.
    where : str
        Its name in error messages (``"initial.attitude"``).
    key : str
        Which entry it is, one of :data:`INITIAL_KEYS`.

    Returns
    -------
    list of float
        The 3 finite values.

    Raises
    ------
    ConfigError
        Not a list of 3, an entry that is neither a finite number nor a constant expression, or a
        state a flight cannot start from (:func:`check_initial`).
    """
    if not isinstance(vec, list) or len(vec) != 3:
        raise ConfigError(f"{where}: expected a list of 3 numbers, got {vec!r}")
    values = [_number(v, f"{where}[{i}]") for i, v in enumerate(vec)]
    check_initial(values, where, key)
    return values


def check_initial(values: Sequence[float], where: str, key: str) -> None:
    """Refuse an initial ``key`` vector a flight would stop on at t = 0 (bad input, not a failed run).

    Parameters
    ----------
    values : sequence of 3 floats
        The finite values.
    where : str
        Their name in messages (``"initial.position"``).
    key : str
        One of :data:`INITIAL_KEYS`.

    Raises
    ------
    ConfigError
        An entry beyond :data:`BOUNDS`, or an attitude whose |cos(phi)| or |cos(theta)| is below
        :data:`GUARD_MIN`; the message names the entry and the bound.
    """
    if key in _BOUNDED:
        bound, unit, symbol = _BOUNDED[key]
        for i, v in enumerate(values):
            if abs(v) > BOUNDS[bound]:
                raise ConfigError(f"{where}[{i}]: {beside(v, BOUNDS[bound])} {unit} is beyond the {BOUNDS[bound]:g} "
                                  f"{unit} at which a flight stops as diverged ({symbol} > {BOUNDS[bound]:g} {unit}); start within it")
    if key == "attitude":
        for i, angle in ((0, "phi"), (1, "theta")):
            least = GUARD_MIN[f"cos_{angle}"]
            if abs(math.cos(values[i])) < least:
                raise ConfigError(f"{where}[{i}]: {angle} = {values[i]:g} rad puts |cos({angle})| below the "
                                  f"{least:g} a flight needs (the model is singular at {angle} = +-pi/2); "
                                  f"start away from it")


@dataclass(frozen=True)
class Scenario:
    """One flight: what to fly, from where, for how long, in which disturbance.

    Parameters
    ----------
    name : str
        Label of the flight: non-empty, printable, at most 100 characters.
    description : str
        Free text shown in reports.
    duration : float
        Simulated time in s, ``0 < duration <= 3600``.
    x0 : tuple of 12 float
        Initial state ``[P(3), V(3), (phi, theta, psi), (p, q, r)]``, NED, within a flight's bounds
        (:func:`check_initial`).
    reference : PiecewiseReference
        Position and yaw reference ``P_r(t)``, ``psi_r(t)``.
    disturbance : dict, optional
        Raw table for the disturbance model; default ``{"kind": "paper"}``.

    Raises
    ------
    ConfigError
        If a field is malformed (the message names it).
    """

    name: str
    description: str
    duration: float
    x0: tuple[float, ...]
    reference: PiecewiseReference
    disturbance: dict[str, Any] = field(default_factory=lambda: {"kind": "paper"})

    def __post_init__(self) -> None:
        label(self.name, "name")
        if not isinstance(self.description, str):
            raise ConfigError(f"description: expected a string, got {type(self.description).__name__}")
        d = _number(self.duration, "duration")
        if not 0.0 < d <= MAX_DURATION:
            raise ConfigError(f"duration: must be in (0, {MAX_DURATION:g}] s, got {d!r}")
        if round(d / H) < 1:  # the one place: a campaign of such runs is refused before any task
            raise ConfigError(f"duration: {d!r} s is shorter than one step of {H:g} s")
        if isinstance(self.x0, (str, bytes)) or not hasattr(self.x0, "__len__") or len(self.x0) != 12:
            raise ConfigError(f"x0: expected 12 numbers [P, V, Theta, Omega], got {self.x0!r}")
        x0 = tuple(_number(v, f"x0[{i}]") for i, v in enumerate(self.x0))
        for i, key in enumerate(INITIAL_KEYS):
            check_initial(x0[3 * i:3 * i + 3], f"initial.{key}", key)
        if not isinstance(self.reference, PiecewiseReference):
            raise ConfigError(f"reference: expected a PiecewiseReference, got {type(self.reference).__name__}")
        if not isinstance(self.disturbance, dict):
            raise ConfigError(f"disturbance: expected a table, got {type(self.disturbance).__name__}")
        DisturbanceConfig.from_dict(self.disturbance)  # checked with the scenario (a file's errors name the file)
        object.__setattr__(self, "duration", d)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "disturbance", copy.deepcopy(self.disturbance))

    def with_duration(self, duration: float) -> Scenario:
        """Copy of this scenario with another ``duration`` (s), validated.

        Parameters
        ----------
        duration : float
            Simulated time [s], ``0 < duration <= MAX_DURATION``, at least one step (``h / 2``, rounded).

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            ``duration`` not a number in that range.
        """
        return dataclasses.replace(self, duration=duration)

    @property
    def n_steps(self) -> int:
        """Controller samples a flight of this scenario takes: ``round(duration / h)`` (at least 1, as validated)."""
        return int(round(self.duration / H))

    @property
    def flown_duration(self) -> float:
        """Seconds a flight of this scenario covers: :attr:`n_steps` samples of ``h`` (a ``duration`` between
        samples is rounded to the nearest; 0.0015 s flies 2 samples of 1 ms, 0.002 s)."""
        return float(f"{self.n_steps * H:.15g}")  # 0.002, not 0.0020000000000000005

    def reference_fault(self, h: float) -> str | None:
        """Why the reference cannot be flown at the controller rate ``h``, or None.

        The reference and the derivatives the laws use are sampled at ``t = k h``,
        ``k = 0 .. round(duration / h) - 1`` (the times the controller reads them); the
        first NaN or inf is reported as one line naming the scenario, the axis, the
        derivative order, the time and the expression.

        Parameters
        ----------
        h : float
            Controller sample time [s].

        Returns
        -------
        str or None
        """
        n = max(int(round(self.duration / h)), 1)
        bad = self.reference.first_nonfinite(np.arange(n) * h)
        if bad is None:
            return None
        axis = f"{bad['axis']}_r"
        what = axis if bad["order"] == 0 else f"derivative {bad['order']} of {axis}"
        return (f"scenario {self.name!r}: the reference {what} is not finite at t = {bad['t']:.3f} s "
                f"({bad['expr']!r}); a reference must be finite (within 1e150), with the derivatives the law uses, "
                f"over the whole flight (0..{self.duration:g} s): change the expression or shorten the run")

    def to_dict(self) -> dict[str, Any]:
        """TOML-ready table that :func:`scenario_from_dict` reads back to an equal scenario."""
        x = self.x0
        return {"name": self.name, "description": self.description, "duration": self.duration,
                "reference": self.reference.to_dict(),
                "initial": {k: list(x[3 * i: 3 * i + 3]) for i, k in enumerate(INITIAL_KEYS)},
                "disturbance": copy.deepcopy(self.disturbance)}


def scenario_from_dict(data: Any, source: str = "scenario", default_name: str = "custom") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML table.

    Parameters
    ----------
    data : dict
        Table with keys ``name, description, duration, reference, initial, disturbance``.
    source : str, optional
        Prefix of error messages (e.g. the file name).
    default_name : str, optional
        Name used when ``data`` has no ``name``.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        ``"<source>: <field>: <what is wrong>"``.
    """
    try:
        if not isinstance(data, dict):
            raise ConfigError(f"expected a table, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_TOP_KEYS))
        if unknown:
            raise ConfigError(f"unknown key {unknown[0]!r}; allowed: {', '.join(_TOP_KEYS)}")
        for key in ("duration", "reference"):
            if key not in data:
                raise ConfigError(f"missing required key {key!r}")
        name = data.get("name", default_name)
        ref = data["reference"]
        if isinstance(ref, str):
            try:
                ref = builtin_reference(ref)
            except ConfigError as exc:
                raise ConfigError(f"reference: {exc}") from None
        elif isinstance(ref, dict):
            ref = PiecewiseReference.from_dict(ref, name=name if isinstance(name, str) else "custom")
        else:
            raise ConfigError(f"reference: expected a builtin name or a table of pieces, got {type(ref).__name__}")
        init = data.get("initial", {})
        if not isinstance(init, dict):
            raise ConfigError(f"initial: expected a table with {', '.join(INITIAL_KEYS)}")
        bad = sorted(set(init) - set(INITIAL_KEYS))
        if bad:
            raise ConfigError(f"initial: unknown key {bad[0]!r}; allowed: {', '.join(INITIAL_KEYS)}")
        x0: list[float] = []
        for key in INITIAL_KEYS:
            x0 += initial_vector(init.get(key, [0.0, 0.0, 0.0]), f"initial.{key}", key)
        disturbance = data.get("disturbance", {"kind": "paper"})
        return Scenario(name=name, description=data.get("description", ""), duration=data["duration"],
                        x0=tuple(x0), reference=ref, disturbance=disturbance)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _data_dir() -> Any:
    return resources.files("heli_sym").joinpath("data", "scenarios")


def available_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenarios (sorted), e.g. ``("hover", "maneuver")``.

    Returns
    -------
    tuple of str
        The ``.toml`` files of the package's scenario folder, without the suffix.
    """
    return tuple(sorted(p.name[:-5] for p in _data_dir().iterdir() if p.name.endswith(".toml")))


def scenario_file(name_or_path: str | PathLike[str]) -> Path | None:
    """The file :func:`load_scenario` reads for ``name_or_path``; None for a built-in name.

    Parameters
    ----------
    name_or_path : str or path-like

    Returns
    -------
    Path or None

    Raises
    ------
    ConfigError
        Neither a name nor a path, or an empty path.
    """
    if isinstance(name_or_path, str) and name_or_path in available_scenarios():
        return None
    if not isinstance(name_or_path, (str, PathLike)):
        raise ConfigError(f"scenario: expected a name or a path, got {type(name_or_path).__name__}")
    return user_path(name_or_path, "scenario", available_scenarios())


def load_scenario(name_or_path: str | PathLike[str]) -> Scenario:
    """Load a built-in scenario by name or a user scenario from a ``.toml`` file.

    Parameters
    ----------
    name_or_path : str or path-like
        ``"hover"``, ``"maneuver"`` (see :func:`available_scenarios`) or a file path.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Unknown name, missing or unreadable file, malformed TOML, or a bad field.
    """
    path = scenario_file(name_or_path)
    if path is None:
        source, stem = f"builtin scenario {name_or_path!r}", str(name_or_path)
        data = tomllib.loads(_data_dir().joinpath(f"{name_or_path}.toml").read_text(encoding="utf-8"))
    else:
        if not (path.exists() or path.is_symlink()):  # a FIFO, a device or a link loop: load_user_toml says what
            raise ConfigError(f"scenario {str(name_or_path)!r} not found: not a builtin "
                              f"({', '.join(available_scenarios())}) and no such file")
        source, stem = str(path), label_from(path.stem)  # the file name is no name the user wrote: made one
        data = load_user_toml(path, "scenario")
    return scenario_from_dict(data, source=source, default_name=stem)
