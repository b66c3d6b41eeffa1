"""Every controller heli-sym knows, by name: the one registry behind the CLI, codegen and campaigns.

The SX controllers (:data:`CONTROLLERS`) are one discrete step each
(:class:`heli_sym.control.base.Controller`); the NMPC baselines
(:data:`MPC_CONTROLLERS`) run their own solver loop. :func:`all_names` is the list
every message and ``--help`` shows.
"""

from __future__ import annotations

from heli_sym.control.base import Controller
from heli_sym.control.csmc import CSMC
from heli_sym.control.endo_smc import ENDOSMC
from heli_sym.control.smc import SMC
from heli_sym.conventions import MPC_CONTROLLERS
from heli_sym.errors import ConfigError
from heli_sym.params import GainSet, HelicopterParams

__all__ = ["CONTROLLERS", "MPC_CONTROLLERS", "get_controller", "controller_for", "controller_names", "all_names"]

CONTROLLERS: dict[str, type[Controller]] = {"csmc": CSMC, "smc": SMC, "endo-smc": ENDOSMC}


def get_controller(name: str, params: HelicopterParams | None = None,
                   discretization: str = "explicit-euler") -> Controller:
    """Instantiate a controller by name (see :data:`CONTROLLERS`).

    Parameters
    ----------
    name : str
        ``csmc``, ``smc`` or ``endo-smc`` (case-insensitive).
    params : HelicopterParams, optional
        Helicopter parameters; the paper's eq. (50) by default.
    discretization : {"explicit-euler", "implicit", "livne-levant"}
        How the observers advance (``[ftdo] discretization``).

    Returns
    -------
    Controller

    Raises
    ------
    ConfigError
        Unknown name.
    """
    key = str(name).lower()
    if key in MPC_CONTROLLERS:
        raise ConfigError(f"controller {name!r} is an NMPC baseline without a one-step law; "
                          f"simulate it with simulate(controller={key!r}) or choose one of {', '.join(CONTROLLERS)}")
    if key not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r}; choose one of {', '.join(all_names())}")
    return CONTROLLERS[key](params, discretization)


def controller_for(name: str, gains: GainSet) -> Controller:
    """The controller ``name`` as the gain set configures it (helicopter, observer discretisation).

    Parameters
    ----------
    name : str
        A registered controller name.
    gains : GainSet
        Supplies the helicopter parameters and ``ftdo.discretization``.

    Returns
    -------
    Controller
    """
    return get_controller(name, gains.helicopter, gains.ftdo.discretization)


def controller_names() -> list[str]:
    """Every registered controller (SX-expressible ones; the MPC baselines live in :mod:`heli_sym.sim.mpc_loop`)."""
    return list(CONTROLLERS)


def all_names() -> list[str]:
    """Every controller name a user may give: the SX controllers, then the NMPC baselines."""
    return list(CONTROLLERS) + list(MPC_CONTROLLERS)
