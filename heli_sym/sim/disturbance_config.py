"""The disturbance table of a scenario or gain file, validated: :class:`DisturbanceConfig`, :class:`GustConfig`.

Every key, default and bound is documented on the classes; the justification
of the defaults is in :mod:`heli_sym.sim.disturbance`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import math

from heli_sym._validate import check_keys, integer, number
from heli_sym.conventions import H
from heli_sym.errors import ConfigError
from heli_sym.sim.dryden import MAX_ALTITUDE_M

__all__ = ["KINDS", "BLOCKS", "MAX_GUST_COMPONENTS", "MAX_W20_KNOTS", "MIN_MEAN_WIND_MPS", "MAX_OMEGA",
           "MAX_N_V", "MAX_DELTA_SCALE", "MAX_BLOCK_SCALE", "GustConfig", "DisturbanceConfig"]

#: Disturbance kinds.
KINDS = ("none", "paper")
#: Names of the column blocks of Delta, in state order.
BLOCKS = ("position", "velocity", "attitude", "rate")
#: Upper bound on the sinusoids per gust component (each is a sin() per step in the closed loop).
MAX_GUST_COMPONENTS = 2000


#: Largest wind at 20 ft [knots]: over four times MIL-F-8785C's "severe" 45 knots (beyond it the model means nothing,
#: and from about 1e154 knots its variances overflow).
MAX_W20_KNOTS = 200.0
#: Smallest mean wind advecting the frozen turbulence [m/s] (the gust's time scales go as 1 / V0).
MIN_MEAN_WIND_MPS = 0.01
#: Highest gust frequency [rad/s]: the Nyquist frequency of the 1 ms step (a sinusoid above it aliases).
MAX_OMEGA = math.pi / H
#: Largest yaw-from-sideslip derivative N_v [rad/s^2 per m/s] (the default is 0.5).
MAX_N_V = 100.0
#: Largest size of Delta's entries (100x the default 0.01; beyond it the "disturbance" is a different
#: helicopter, and flights diverge for any gains).
MAX_DELTA_SCALE = 1.0
#: Largest extra multiplier of one column block of Delta (:attr:`DisturbanceConfig.delta_block_scale`).
MAX_BLOCK_SCALE = 100.0


def _num(path: str, v: Any, *, minimum: float | None = None, maximum: float | None = None,
         strict: bool = False) -> float:
    return number(v, path, minimum=minimum, maximum=maximum, strict=strict)


def _keys(path: str, d: Any, allowed: tuple[str, ...]) -> None:
    check_keys(d, allowed, path)


@dataclass(frozen=True)
class GustConfig:
    """Dryden gust parameters (see the module docstring for the justification of defaults).

    Parameters
    ----------
    w20_knots : float
        Wind speed at 20 ft, knots (15 = MIL-F-8785C light; at most :data:`MAX_W20_KNOTS`).  0 disables the gust.
    altitude_m : float
        Height above ground, m (``0 < h <= 304.8``, the low-altitude model's range).
    mean_wind_mps : float
        Mean wind V0 advecting the frozen turbulence, m/s (at least :data:`MIN_MEAN_WIND_MPS`).
    n_components : int
        Number of sinusoids per gust component (>= 1).
    omega_min, omega_max : float
        Band covered by the sinusoids, rad/s (``0 < omega_min < omega_max <= MAX_OMEGA``, the step's Nyquist).
    n_v : float
        Yaw-from-sideslip derivative N_v, rad/s^2 per m/s; ``tau_dw = -n_v v_g`` (0 to :data:`MAX_N_V`).
    """

    w20_knots: float = 15.0
    altitude_m: float = 5.0
    mean_wind_mps: float = 5.0
    n_components: int = 40
    omega_min: float = 0.05
    omega_max: float = 2.0
    n_v: float = 0.5

    def __post_init__(self) -> None:
        p = "disturbance.gust"
        object.__setattr__(self, "w20_knots", _num(f"{p}.w20_knots", self.w20_knots, minimum=0.0,
                                                   maximum=MAX_W20_KNOTS))
        alt = _num(f"{p}.altitude_m", self.altitude_m, minimum=0.0, strict=True)
        if alt > MAX_ALTITUDE_M:
            raise ConfigError(
                f"{p}.altitude_m: {alt:g} m is above the 304.8 m (1000 ft) range of the low-altitude "
                "Dryden model; give a height in (0, 304.8]"
            )
        object.__setattr__(self, "altitude_m", alt)
        object.__setattr__(
            self, "mean_wind_mps", _num(f"{p}.mean_wind_mps", self.mean_wind_mps, minimum=MIN_MEAN_WIND_MPS)
        )
        object.__setattr__(self, "n_components", integer(self.n_components, f"{p}.n_components", minimum=1,
                                                           maximum=MAX_GUST_COMPONENTS))
        lo = _num(f"{p}.omega_min", self.omega_min, minimum=0.0, strict=True)
        hi = _num(f"{p}.omega_max", self.omega_max, minimum=0.0, maximum=MAX_OMEGA, strict=True)
        if hi <= lo:
            raise ConfigError(
                f"{p}.omega_max: must be > omega_min ({lo:g} rad/s), got {hi:g}; give a larger cut-off"
            )
        object.__setattr__(self, "omega_min", lo)
        object.__setattr__(self, "omega_max", hi)
        object.__setattr__(self, "n_v", _num(f"{p}.n_v", self.n_v, minimum=0.0, maximum=MAX_N_V))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> GustConfig:
        """Build from a mapping (e.g. a TOML table); missing keys take the defaults.

        Raises
        ------
        ConfigError
            Unknown key, wrong type, non-finite or out-of-range value (the key is named).
        """
        names = tuple(f.name for f in fields(cls))
        _keys("disturbance.gust", d, names)
        return cls(**dict(d))

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (round-trips through :meth:`from_dict`)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class DisturbanceConfig:
    """How the lumped disturbance of a run is built.

    Parameters
    ----------
    kind : {"none", "paper"}
        ``"none"``: no disturbance (Delta = 0, gust = 0).  ``"paper"``: Delta x + d_wind.
    delta_scale : float
        Overall size of the entries of Delta (0 to :data:`MAX_DELTA_SCALE`; default 0.01, see module docstring).
    delta_block_scale : tuple of 4 float
        Extra multipliers for the position, velocity, attitude, rate columns (0 to
        :data:`MAX_BLOCK_SCALE`).  From a
        dict either a list of 4 numbers or a table with keys among :data:`BLOCKS`
        (missing keys = 1).
    gust : GustConfig
        Dryden gust parameters.
    """

    kind: str = "paper"
    delta_scale: float = 0.01
    delta_block_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    gust: GustConfig = field(default_factory=GustConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in KINDS:
            raise ConfigError(f"disturbance.kind: unknown kind {self.kind!r}; use one of {', '.join(KINDS)}")
        object.__setattr__(self, "delta_scale", _num("disturbance.delta_scale", self.delta_scale, minimum=0.0,
                                                     maximum=MAX_DELTA_SCALE))
        bs = self.delta_block_scale
        if isinstance(bs, Mapping):
            _keys("disturbance.delta_block_scale", bs, BLOCKS)
            bs = tuple(bs.get(name, 1.0) for name in BLOCKS)
        if isinstance(bs, (str, bytes)) or not hasattr(bs, "__len__") or len(bs) != 4:
            raise ConfigError(
                "disturbance.delta_block_scale: expected 4 numbers (position, velocity, attitude, rate) "
                f"or a table of them, got {bs!r}"
            )
        vals = tuple(
            _num(f"disturbance.delta_block_scale.{name}", v, minimum=0.0, maximum=MAX_BLOCK_SCALE)
            for name, v in zip(BLOCKS, bs)
        )
        object.__setattr__(self, "delta_block_scale", vals)
        if isinstance(self.gust, Mapping):
            object.__setattr__(self, "gust", GustConfig.from_dict(self.gust))
        elif not isinstance(self.gust, GustConfig):
            raise ConfigError(f"disturbance.gust: expected a table/dict, got {type(self.gust).__name__}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DisturbanceConfig:
        """Build from a mapping (e.g. the ``[disturbance]`` TOML table).

        Parameters
        ----------
        d : Mapping
            Keys among ``kind``, ``delta_scale``, ``delta_block_scale``, ``gust``; missing keys
            take the defaults.

        Returns
        -------
        DisturbanceConfig

        Raises
        ------
        ConfigError
            Unknown key, wrong type, non-finite or negative value (the key is named).
        """
        names = tuple(f.name for f in fields(cls))
        _keys("disturbance", d, names)
        kw = dict(d)
        if "gust" in kw:
            kw["gust"] = GustConfig.from_dict(kw["gust"])
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (round-trips through :meth:`from_dict`)."""
        return {
            "kind": self.kind,
            "delta_scale": self.delta_scale,
            "delta_block_scale": dict(zip(BLOCKS, self.delta_block_scale)),
            "gust": self.gust.to_dict(),
        }
