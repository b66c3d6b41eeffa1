"""The gains a sweep may vary: the ``section.field[i]`` grammar and the lists of values.

:func:`parse_parameter` reads ``"csmc.K_P[2]"`` (``section.field``, with
``[i]`` or ``[i][j]`` for an entry of a vector or matrix field) into a
:class:`GainParameter`, whose :meth:`~GainParameter.apply` sets it in a
:class:`~heli_sym.params.GainSet`; :func:`valid_parameters` lists every name
accepted; :func:`sweep_values` checks a list of values.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from heli_sym.errors import ConfigError
from heli_sym.params import MAX_SURFACE_COEFFICIENT, GainSet

__all__ = ["MAX_SWEEP_MAGNITUDE", "SWEEP_SECTIONS", "GainParameter", "valid_parameters", "parse_parameter", "sweep_values",
           "MAX_SWEEP_VALUES"]

#: Most values of one swept gain (a campaign has at most ``MAX_TASKS`` runs anyway).
MAX_SWEEP_VALUES = 100_000
#: Largest magnitude of a swept value: a gain beyond it is no design, and an axis near the float limit
#: cannot be drawn (matplotlib's ticks overflow: a traceback after the flights, fault sweep 7a).  The
#: validator's bound of a surface coefficient, so that a swept coefficient is one the validator accepts.
MAX_SWEEP_MAGNITUDE = MAX_SURFACE_COEFFICIENT

#: Sections a sweep may vary (``helicopter`` changes the compiled model: one build per value).
SWEEP_SECTIONS = ("surface", "ftdo", "csmc", "smc", "endo", "helicopter")


@dataclass(frozen=True)
class GainParameter:
    """One swept gain: ``section.field`` or ``section.field[i]`` (``[i][j]`` for a matrix).

    Parameters
    ----------
    text : str
        The name as given, e.g. ``"csmc.K_P[2]"``.
    section : str
        Gain-set section (see :data:`SWEEP_SECTIONS`).
    name : str
        Field of that section.
    index : tuple of int
        Entry of a vector (or matrix) field; empty for the whole field (a
        scalar value then sets every entry).
    """

    text: str
    section: str
    name: str
    index: tuple[int, ...] = ()

    def apply(self, gains: Any, value: float) -> Any:
        """Copy of ``gains`` with this parameter set to ``value``.

        Parameters
        ----------
        gains : GainSet
        value : float

        Returns
        -------
        GainSet

        Raises
        ------
        ParameterError
            The value is invalid for the field (e.g. a mass <= 0).
        """
        sec = getattr(gains, self.section)
        current = getattr(sec, self.name)
        if isinstance(current, tuple):
            arr = np.array(current, dtype=float)
            if self.index:
                arr[self.index] = value
            else:
                arr[...] = value
            new: Any = arr.tolist()
        else:
            new = value
        return gains.replace(**{self.section: dataclasses.replace(sec, **{self.name: new})})


def _section_types() -> dict[str, type]:
    return {f.name: f.default_factory for f in dataclasses.fields(GainSet) if f.name in SWEEP_SECTIONS}


def valid_parameters() -> list[str]:
    """Every sweepable name: ``section.field``, with ``[0-n]`` where entries can be indexed."""
    out = []
    for section, factory in _section_types().items():
        inst = factory()
        for f in dataclasses.fields(inst):
            if isinstance(getattr(inst, f.name), str):  # a method choice (ftdo.discretization), not a number
                continue
            shape = np.shape(getattr(inst, f.name))
            out.append(f"{section}.{f.name}" + "".join(f"[0-{n - 1}]" for n in shape))
    return out


_PARAM_RE = re.compile(r"^\s*([A-Za-z_]\w*)\.([A-Za-z_]\w*)((?:\[\s*\d+\s*\])*)\s*$")


def parse_parameter(text: str) -> GainParameter:
    """Parse ``"section.field"`` or ``"section.field[i]"`` into a :class:`GainParameter`.

    Parameters
    ----------
    text : str
        The name, e.g. ``"csmc.K_P[2]"`` or ``"helicopter.B[0][2]"``.

    Returns
    -------
    GainParameter

    Raises
    ------
    ConfigError
        Malformed name, unknown section or field (the message lists the valid
        names), or an index that does not fit the field's shape.
    """
    m = _PARAM_RE.match(text) if isinstance(text, str) else None
    valid = ", ".join(valid_parameters())
    if m is None:
        raise ConfigError(f"sweep parameter {text!r}: expected 'section.field' or 'section.field[i]'; valid: {valid}")
    section, name, idx = m.group(1), m.group(2), m.group(3)
    types = _section_types()
    if section not in types:
        raise ConfigError(f"unknown sweep parameter {text!r}: no section {section!r}; valid: {valid}")
    inst = types[section]()
    if name not in {f.name for f in dataclasses.fields(inst) if not isinstance(getattr(inst, f.name), str)}:
        raise ConfigError(f"unknown sweep parameter {text!r}: {section} has no field {name!r}; valid: {valid}")
    index = tuple(int(i) for i in re.findall(r"\d+", idx))
    shape = np.shape(getattr(inst, name))
    if index and (len(index) != len(shape) or any(i >= n for i, n in zip(index, shape))):
        raise ConfigError(f"sweep parameter {text!r}: index {list(index)} does not fit {section}.{name} "
                          f"of shape {list(shape) or 'scalar'}; valid: {valid}")
    return GainParameter(text=f"{section}.{name}" + "".join(f"[{i}]" for i in index), section=section,
                         name=name, index=index)


def sweep_values(values: Any, what: str) -> list[float]:
    """The values of a swept gain as floats: a non-empty list of finite numbers without repeats.

    Parameters
    ----------
    values : iterable of float
        The values given.
    what : str
        Their name in messages (``"values"``, ``"values2"``); empty: messages without a name (the
        command line's ``argument --values:`` names them, :func:`heli_sym.cli_inputs.number_list`).

    Returns
    -------
    list of float

    Raises
    ------
    ConfigError
        Not a list, a value that is not a finite number or beyond :data:`MAX_SWEEP_MAGNITUDE`,
        no value, a repeat, or more than :data:`MAX_SWEEP_VALUES` values.
    """
    def fault(message: str, at: str = "") -> ConfigError:
        return ConfigError(f"{what}{at}: {message}" if what else message)

    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise fault(f"expected a list of numbers, got {values!r}")
    out = []
    for i, v in enumerate(values):
        if i >= MAX_SWEEP_VALUES:
            raise fault(f"more than {MAX_SWEEP_VALUES} values; sweep a coarser grid")
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
            raise fault(f"expected a finite number, got {v!r}", f"[{i}]")
        out.append(float(v))
    if not out:
        raise fault("give at least one value")
    big = max(out, key=abs)
    if abs(big) > MAX_SWEEP_MAGNITUDE:  # also keeps the span finite: (1e308, -1e308) has none
        raise fault(f"{big:g} is beyond the {MAX_SWEEP_MAGNITUDE:g} a swept value may be; give values of a design's size")
    if len(set(out)) != len(out):
        seen: set[float] = set()
        repeat = next(v for v in out if v in seen or seen.add(v))
        raise fault(f"value {repeat:g} is repeated")
    return out
