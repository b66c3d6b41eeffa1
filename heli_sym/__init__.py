"""heli-sym: symbolic derivation, verification, simulation and C export of the
CSMC + FTDO helicopter controller (see README.md).

The public entry points (``heli_sym.derive``, ``verify``, ``simulate``, ``compare``, ``export``,
``build_report``, ``montecarlo``, ``sweep``, ``reproduce``, ``load_gains``, ``load_scenario``,
``HeliSymError``) are imported lazily, on first use, from the module of their pipeline stage, so
that ``import heli_sym`` stays fast; ``_LAZY`` below is the one list of where each lives (``derive``
is :mod:`heli_sym.verify.claims`: the derivation with every printed equation checked; the terms
alone are :func:`heli_sym.model.derivation.derive_terms`).  This facade is the only import that
names later stages from the core.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "derive": "heli_sym.verify.claims",
    "verify": "heli_sym.verify",
    "simulate": "heli_sym.sim.loop",
    "compare": "heli_sym.analysis.compare",
    "export": "heli_sym.codegen.export",
    "build_report": "heli_sym.report.build",
    "montecarlo": "heli_sym.campaign.monte_carlo",
    "sweep": "heli_sym.campaign.gain_sweep",
    "reproduce": "heli_sym.analysis.reproduce",
    "load_gains": "heli_sym.params",
    "load_scenario": "heli_sym.sim.scenario",
    "HeliSymError": "heli_sym.errors",
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        mod = importlib.import_module(_LAZY[name])
        return mod if name == "verify" else getattr(mod, name)
    raise AttributeError(f"module 'heli_sym' has no attribute {name!r}")
