"""The hypothesis space of the reproduction study: :func:`load_space`, :class:`Space`, :func:`flight_plan`.

A space is a TOML file (the default one is ``heli_sym/data/reproduce.toml``) with a
``[settings]`` table, an optional ``[quick]`` table and one ``[[assumption]]`` per
unstated detail of the paper.  An assumption has a ``name``, a one-line
``justification`` from the paper's text, ``options`` (a table of option name to
*effects*), the ``default`` option and optionally the ``quick`` options.  The
effects of an option (all optional):

* ``gains = {section = {field = value}}`` -- merged over the ``default`` gain set;
* ``initial = {position | velocity | attitude | rates = [3 numbers or constant expressions]}`` -- over the
  scenario's initial state;
* ``disturbance = {...}`` -- merged over the scenario's disturbance table
  (``gust`` merged key by key);
* ``settle_s`` -- the RMS is taken over ``t >= settle_s`` only (a multiple of
  :data:`BIN_S` whose window holds samples of the run: :func:`window_bin` below
  :func:`flight_bins`).

A hypothesis is one option per assumption; :func:`flight_plan` merges their
effects into what a flight needs.  Every value is validated when the space is
loaded (gains by :func:`heli_sym.params.gains_from_dict`, the disturbance by
:class:`heli_sym.sim.disturbance_config.DisturbanceConfig`, numbers by
:mod:`heli_sym._validate`), so a bad file fails before any flight with one
:class:`~heli_sym.errors.ConfigError` line naming the file and key.
"""

from __future__ import annotations

import copy
import itertools
import math
import sys
from dataclasses import dataclass, replace
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from heli_sym._validate import check_keys, integer, label, number
from heli_sym.campaign.arguments import MAX_FLIGHT_S
from heli_sym.conventions import H, PAPER_CONTROLLERS
from heli_sym.fileio import load_user_toml, user_path
from heli_sym.errors import ConfigError, HeliSymError
from heli_sym.params import gains_from_dict
from heli_sym.sim.disturbance_config import DisturbanceConfig
from heli_sym.sim.scenario import INITIAL_KEYS, Scenario, initial_vector, load_scenario, scenario_file

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["BIN_S", "bin_index", "flight_bins", "window_bin", "EFFECT_KEYS", "MAX_SEEDS", "MAX_FACTORIAL", "MAX_ASSUMPTIONS", "MAX_OPTIONS", "Assumption", "Space", "load_space", "space_from_dict", "flight_plan",
           "merge_effects"]

#: Width (s) of the bins in which a flight's squared signals are summed; settle times are multiples of it.
BIN_S = 0.5


def bin_index(t: Any) -> Any:
    """The :data:`BIN_S` bin of each sample time ``t`` [s] (what a flight's squared signals are summed in).

    Parameters
    ----------
    t : float or array
        Sample times ``k h``.

    Returns
    -------
    int or array of int
        ``floor(t / BIN_S)``, a sample on a bin's edge in the later bin despite its rounding.
    """
    return np.floor(np.asarray(t) / BIN_S + 1e-9).astype(int)


def flight_bins(scenario: Scenario) -> int:
    """How many :data:`BIN_S` bins a flight of ``scenario`` fills: its samples ``t = k h``, ``k < n_steps``.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    int
        One more than the bin (:func:`bin_index`) of the last sample; a 2 s flight fills 4, and so does one of
        2.0004 s (its 2000 samples end at 1.999 s).
    """
    return int(bin_index((scenario.n_steps - 1) * H)) + 1


def window_bin(settle_s: float) -> int:
    """The first bin of the evaluation window ``t >= settle_s`` (a multiple of :data:`BIN_S`).

    The study's cells sum the bins from it on; a space's ``settle_s`` is valid only when it is below
    :func:`flight_bins` (the window holds samples), so validation and evaluation use this one rule.

    Parameters
    ----------
    settle_s : float
        Start of the window [s].

    Returns
    -------
    int
        ``round(settle_s / BIN_S)``.
    """
    return int(round(settle_s / BIN_S))


#: Keys an option's effects may have.
EFFECT_KEYS = ("gains", "initial", "disturbance", "settle_s")
#: Sizes a space may have at most (a study flies every hypothesis it tries for every seed and controller):
#: seeds, hypotheses of a full factorial, assumptions, options of one assumption.
MAX_SEEDS = 64
MAX_FACTORIAL = 1024
MAX_ASSUMPTIONS = 16
MAX_OPTIONS = 32
#: Longest justification of an assumption (one line of the paper's text).
MAX_JUSTIFICATION = 2000
_SETTINGS = ("scenario", "duration", "seeds", "max_factorial", "max_passes")
_QUICK = ("seeds", "duration")
_ASSUMPTION = ("name", "justification", "default", "quick", "options")


@dataclass(frozen=True)
class Assumption:
    """One unstated detail: its options (name -> effects), the default and the quick options.

    Parameters
    ----------
    name : str
    justification : str
        One line from the paper's text saying why the detail is open.
    options : dict
        Option name -> effects table (see the module docstring).
    default : str
        The option heli-sym's conventions use.
    quick : tuple of str
        Options of the ``--quick`` study (empty: held at the default there).
    """

    name: str
    justification: str
    options: dict[str, dict[str, Any]]
    default: str
    quick: tuple[str, ...] = ()


@dataclass(frozen=True)
class Space:
    """A validated hypothesis space.

    Parameters
    ----------
    source : str
        Where it came from (file name), for messages.
    scenario : Scenario
        The flight (duration already applied).
    seeds : tuple of int
        Disturbance realisations averaged per cell.
    assumptions : tuple of Assumption
    max_factorial : int
        Full factorial search up to this many hypotheses, else coordinate descent.
    max_passes : int
        Passes of the coordinate descent.
    scenario_file : str or None
        The resolved path of the scenario file ``settings.scenario`` named (None: a built-in scenario), an
        input of the study that its outputs must not replace (:func:`heli_sym.cli_inputs.input_files`).
    """

    source: str
    scenario: Scenario
    seeds: tuple[int, ...]
    assumptions: tuple[Assumption, ...]
    max_factorial: int = 64
    max_passes: int = 3
    scenario_file: str | None = None

    @property
    def default(self) -> dict[str, str]:
        """The default hypothesis (every assumption at its default option)."""
        return {a.name: a.default for a in self.assumptions}

    def size(self) -> int:
        """Number of hypotheses of the full factorial."""
        return math.prod(len(a.options) for a in self.assumptions)

    def max_hypotheses(self) -> int:
        """Most distinct hypotheses a study of this space can fly (each is flown once, then reused).

        The search (the full factorial, or the default and ``max_passes`` passes over every
        option), the neighbourhoods of the best and of the default (every option each) and
        the attribution (two per assumption), never more than the full factorial.
        """
        options = sum(len(a.options) for a in self.assumptions)
        search = self.size() if self.size() <= self.max_factorial else 1 + self.max_passes * options
        return min(self.size(), search + 2 * options + 2 * len(self.assumptions))

    def factorial(self) -> list[dict[str, str]]:
        """Every hypothesis, in the order of the options in the file."""
        names = [a.name for a in self.assumptions]
        return [dict(zip(names, combo)) for combo in itertools.product(*(list(a.options) for a in self.assumptions))]

    def quick(self) -> "Space":
        """The ``--quick`` space: each assumption reduced to its quick options (or its default)."""
        out = []
        for a in self.assumptions:
            keep = a.quick or (a.default,)
            out.append(Assumption(a.name, a.justification, {k: a.options[k] for k in keep}, a.default, a.quick))
        return replace(self, assumptions=tuple(out))


def _default_path() -> Any:
    return resources.files("heli_sym").joinpath("data", "reproduce.toml")


def load_space(path: str | PathLike[str] | None = None, quick: bool = False) -> Space:
    """Read and validate a hypothesis space.

    Parameters
    ----------
    path : str or path-like, optional
        A space TOML file; default the shipped ``heli_sym/data/reproduce.toml``.  A relative
        ``settings.scenario`` file (``*.toml``) is read from the space file's folder.
    quick : bool, default False
        Apply the ``[quick]`` settings and reduce each assumption to its ``quick`` options.

    Returns
    -------
    Space

    Raises
    ------
    ConfigError
        Missing or unreadable file, malformed TOML, or a bad key or value (named).
    """
    if path is None:
        source = "heli_sym/data/reproduce.toml"
        data = tomllib.loads(_default_path().read_text(encoding="utf-8"))
    else:
        source = str(path)
        data = load_user_toml(user_path(path, "hypothesis space"), "hypothesis space")
        settings = data.get("settings")
        sc = settings.get("scenario") if isinstance(settings, dict) else None
        if isinstance(sc, str) and sc.endswith(".toml") and not Path(sc).is_absolute():
            # a scenario file named in a space file is found beside it, as any path in a config file
            settings["scenario"] = str(Path(path).parent / sc)
    return space_from_dict(data, source=source, quick=quick)


def space_from_dict(data: Any, source: str = "space", quick: bool = False) -> Space:
    """Validate a parsed space table (see :func:`load_space`).

    Parameters
    ----------
    data : dict
        Tables ``settings``, ``quick`` and the list ``assumption``.
    source : str, default "space"
        Prefix of error messages.
    quick : bool, default False
        As for :func:`load_space`.

    Returns
    -------
    Space

    Raises
    ------
    ConfigError
        ``"<source>: <key>: <what is wrong>"``.
    """
    try:
        return _space(data, source, quick)
    except HeliSymError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _space(data: Any, source: str, quick: bool) -> Space:
    check_keys(data, ("settings", "quick", "assumption"), "space")
    check_keys(data.get("settings", {}), _SETTINGS, "settings")  # a table (not "x" or 5) before it is copied
    settings = dict(data.get("settings", {}))
    q = data.get("quick", {})
    check_keys(q, _QUICK, "quick")
    if quick:
        settings.update(q)
    named = str(settings.get("scenario", "maneuver"))
    try:
        scenario = load_scenario(named)
    except HeliSymError as exc:  # "<space>: settings.scenario: <scenario file>: ...": the key that named it
        raise ConfigError(f"settings.scenario: {exc}") from None
    if "duration" in settings:
        scenario = scenario.with_duration(number(settings["duration"], "settings.duration", minimum=0.0, strict=True))
    seeds = settings.get("seeds", [0, 1, 2])
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"settings.seeds: expected a non-empty list of integers, got {seeds!r}")
    if len(seeds) > MAX_SEEDS:
        raise ConfigError(f"settings.seeds: {len(seeds)} seeds, at most {MAX_SEEDS} (every hypothesis is flown "
                          "for each); use fewer")
    seeds_t = tuple(integer(s, f"settings.seeds[{i}]", minimum=0) for i, s in enumerate(seeds))
    if len(set(seeds_t)) != len(seeds_t):
        raise ConfigError(f"settings.seeds: repeated seed in {list(seeds_t)}")
    max_fact = integer(settings.get("max_factorial", 64), "settings.max_factorial", minimum=1, maximum=MAX_FACTORIAL)
    max_passes = integer(settings.get("max_passes", 3), "settings.max_passes", minimum=1, maximum=20)
    raw = data.get("assumption")
    if not isinstance(raw, list) or not raw:
        raise ConfigError("assumption: expected at least one [[assumption]] table")
    if len(raw) > MAX_ASSUMPTIONS:
        raise ConfigError(f"assumption: {len(raw)} assumptions, at most {MAX_ASSUMPTIONS}")
    assumptions = []
    for i, a in enumerate(raw):
        assumptions.append(_assumption(a, f"assumption[{i}]", scenario))
    names = [a.name for a in assumptions]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(f"assumption: name {dup!r} appears twice")
    read = scenario_file(named)  # the file load_scenario read (None: a built-in)
    space = Space(source, scenario, seeds_t, tuple(assumptions), max_fact, max_passes,
                  None if read is None else str(read.resolve()))
    space = space.quick() if quick else space
    flights = space.max_hypotheses() * len(seeds_t) * len(PAPER_CONTROLLERS)
    if flights * scenario.duration > MAX_FLIGHT_S:
        raise ConfigError(f"the study could fly {flights} flights of {scenario.duration:g} s, more than "
                          f"{MAX_FLIGHT_S:g} s of flight; use fewer seeds, options or passes, or a shorter duration")
    return space


def _assumption(a: Any, where: str, scenario: Scenario) -> Assumption:
    check_keys(a, _ASSUMPTION, where)
    for key in ("name", "justification", "default", "options"):
        if key not in a:
            raise ConfigError(f"{where}: missing key {key!r}")
    name = label(a["name"], f"{where}.name")  # shown in tables and figures: printable, bounded
    where = f"assumption {name!r}"
    just = a["justification"]
    if not isinstance(just, str) or not just.strip() or "\n" in just.strip():
        raise ConfigError(f"{where}.justification: expected one line of text from the paper")
    bad = next((c for c in just.strip() if not c.isprintable()), None)  # shown in the report and its tables
    if bad is not None or len(just) > MAX_JUSTIFICATION:
        raise ConfigError(f"{where}.justification: " + (f"control character {bad!r} not allowed; use printable "
                          "characters" if bad is not None else f"at most {MAX_JUSTIFICATION} characters, got {len(just)}"))
    opts = a["options"]
    if not isinstance(opts, Mapping) or not opts:
        raise ConfigError(f"{where}.options: expected a table of at least one option")
    if len(opts) > MAX_OPTIONS:
        raise ConfigError(f"{where}.options: {len(opts)} options, at most {MAX_OPTIONS}")
    options = {label(k, f"{where}.options"): _effects(v, f"{where}.options.{k}", scenario) for k, v in opts.items()}
    default = a["default"]
    if not isinstance(default, str) or default not in options:
        raise ConfigError(f"{where}.default: {default!r} is not one of its options ({', '.join(options)})")
    qk = a.get("quick", [])
    if not isinstance(qk, list) or any(not isinstance(k, str) or k not in options for k in qk):
        raise ConfigError(f"{where}.quick: expected a list of its options ({', '.join(options)}), got {qk!r}")
    if qk and default not in qk:
        raise ConfigError(f"{where}.quick: must include the default option {default!r}")
    return Assumption(name, just.strip(), options, default, tuple(qk))


def _effects(v: Any, where: str, scenario: Scenario) -> dict[str, Any]:
    check_keys(v, EFFECT_KEYS, where)
    v = copy.deepcopy(dict(v))
    if "gains" in v:
        if not isinstance(v["gains"], Mapping) or "base" in v["gains"]:
            raise ConfigError(f"{where}.gains: expected tables of gain sections (no 'base')")
        try:
            gains_from_dict(dict(v["gains"]), name="check")
        except HeliSymError as exc:  # named where it is, as the other effects' errors are
            raise ConfigError(f"{where}.gains: {exc}") from None
    if "initial" in v:
        check_keys(v["initial"], INITIAL_KEYS, f"{where}.initial")
        for k, vec in v["initial"].items():
            v["initial"][k] = initial_vector(vec, f"{where}.initial.{k}", k)  # a scenario's rule: "pi/2" too
    if "disturbance" in v:
        try:
            DisturbanceConfig.from_dict(_merge(_base_disturbance(scenario), v["disturbance"]))
        except HeliSymError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    if "settle_s" in v:
        s = number(v["settle_s"], f"{where}.settle_s", minimum=0.0)
        last = (flight_bins(scenario) - 1) * BIN_S  # the latest window that still holds samples starts here
        if abs(s / BIN_S - round(s / BIN_S)) > 1e-9 or window_bin(s) >= flight_bins(scenario):
            raise ConfigError(f"{where}.settle_s: must be a multiple of {BIN_S:g} s whose window holds samples of "
                              f"the run's {scenario.flown_duration:g} s (at most {last:g} s), got {s:.12g}")
        v["settle_s"] = s
    return v


def _base_disturbance(scenario: Scenario) -> dict[str, Any]:
    d = copy.deepcopy(scenario.disturbance)
    return d if d.get("kind", "paper") == "paper" else {"kind": "paper"}


def _merge(base: Mapping[str, Any], over: Any) -> dict[str, Any]:
    if not isinstance(over, Mapping):
        raise ConfigError(f"expected a table, got {type(over).__name__}")
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else copy.deepcopy(v)
    return out


def merge_effects(space: Space, hypothesis: Mapping[str, str]) -> dict[str, Any]:
    """The merged effects of one option per assumption.

    Parameters
    ----------
    space : Space
    hypothesis : mapping
        Assumption name -> option name (missing assumptions take their default).

    Returns
    -------
    dict
        ``{"gains", "initial", "disturbance", "settle_s"}`` (empty tables and 0 when untouched).

    Raises
    ------
    ConfigError
        Unknown assumption or option, or two options setting the same key differently.
    """
    known = {a.name: a for a in space.assumptions}
    bad = [k for k in hypothesis if k not in known]
    if bad:
        raise ConfigError(f"unknown assumption {bad[0]!r}; the space has {', '.join(known)}")
    out: dict[str, Any] = {"gains": {}, "initial": {}, "disturbance": {}, "settle_s": 0.0}
    for a in space.assumptions:
        opt = hypothesis.get(a.name, a.default)
        if opt not in a.options:
            raise ConfigError(f"assumption {a.name!r} has no option {opt!r} ({', '.join(a.options)})")
        eff = a.options[opt]
        for key in ("gains", "initial", "disturbance"):
            if key in eff:
                out[key] = _merge(out[key], eff[key])
        if "settle_s" in eff:
            out["settle_s"] = eff["settle_s"]
    return out


def flight_plan(space: Space, hypothesis: Mapping[str, str]) -> dict[str, Any]:
    """What the flights of a hypothesis need: full gains table, initial state, disturbance, window.

    Parameters
    ----------
    space : Space
    hypothesis : mapping
        Assumption name -> option name.

    Returns
    -------
    dict
        ``{"gains": GainSet.to_dict(), "x0": [12], "disturbance": table, "duration", "settle_s"}``.
    """
    eff = merge_effects(space, hypothesis)
    gs = gains_from_dict({"base": "default", **eff["gains"]}, name="hypothesis")
    x0 = list(space.scenario.x0)
    for i, key in enumerate(INITIAL_KEYS):
        if key in eff["initial"]:
            x0[3 * i: 3 * i + 3] = eff["initial"][key]
    dist = DisturbanceConfig.from_dict(_merge(_base_disturbance(space.scenario), eff["disturbance"])).to_dict()
    return {"gains": gs.to_dict(), "x0": [float(v) for v in x0], "disturbance": dist,
            "duration": space.scenario.duration, "settle_s": float(eff["settle_s"])}
