"""What a command reads, checked before its work: option values, input files, the gains it is about to fly.

:func:`path_value` and :func:`number_list` are argparse types (an empty path, ``5,,10``, a
``start:stop:num`` beyond the sweep limit are usage errors), :func:`joined_number_lists` keeps
``--values -5,-10`` a value; :func:`input_files` lists the files a command reads (its outputs must
not replace them, :func:`heli_sym.output_targets.inputs_apart`); :func:`warn_failing_gains` and
:func:`warn_space_gains` print the one pre-flight warning line when the gains to be flown fail their
design conditions (the flights go ahead: a failing set is something a user may mean to fly).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from typing import Any, Iterable

from heli_sym.errors import HeliSymError, one_line

__all__ = ["NUMBER_LIST_OPTIONS", "joined_number_lists", "path_value", "number_list", "input_files",
           "failing_conditions", "gains_failures", "warn_failing_gains", "warn_space_gains", "bench_stages"]

#: Options whose value is a list of numbers, which may start with a minus sign (``--values -5,-10``).
NUMBER_LIST_OPTIONS = ("--values", "--values2")
_NUMBER_LIST = re.compile(r"^-[0-9.]")


def joined_number_lists(argv: list[str]) -> list[str]:
    """``--values -5,-10`` as ``--values=-5,-10`` (argparse would take ``-5,-10`` for an option).

    Parameters
    ----------
    argv : list of str
        The command line's arguments.

    Returns
    -------
    list of str
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in NUMBER_LIST_OPTIONS and i + 1 < len(argv) and _NUMBER_LIST.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def path_value(text: str) -> str:
    """An ``--out`` or ``--json`` argument: any path but an empty one (which would mean the current folder).

    Parameters
    ----------
    text : str

    Returns
    -------
    str
        ``text``.

    Raises
    ------
    argparse.ArgumentTypeError
        ``text`` is empty or blank.
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; name a file or folder")
    return text


def number_list(text: str) -> list[float]:
    """``"1,2,4"`` or ``"start:stop:num"`` (inclusive, linear) as a list of floats.

    Parameters
    ----------
    text : str

    Returns
    -------
    list of float

    Raises
    ------
    argparse.ArgumentTypeError
        Not numbers, an empty item, ``num`` beyond the sweep limit, a bound not finite, or values
        :func:`heli_sym.campaign.parameters.sweep_values` refuses (not finite, too large, repeated).
    """
    import numpy as np

    from heli_sym.campaign.parameters import MAX_SWEEP_VALUES, sweep_values

    try:
        if ":" in text:
            a, b, n = text.split(":")
            if not 1 <= int(n) <= MAX_SWEEP_VALUES:  # bound before allocating (300000000 was a MemoryError)
                raise argparse.ArgumentTypeError(f"start:stop:num needs num in [1, {MAX_SWEEP_VALUES}], got {n}")
            start, stop = float(a), float(b)
            if not (np.isfinite(start) and np.isfinite(stop) and np.isfinite(stop - start)):
                raise argparse.ArgumentTypeError(f"start:stop:num needs finite start, stop and stop - start, got "
                                                 f"{a.strip()!r} and {b.strip()!r}")
            values = [float(v) for v in np.linspace(start, stop, int(n))]
        else:
            items = text.split(",")
            if any(not v.strip() for v in items):  # '5,,10' silently swept 5 and 10
                raise argparse.ArgumentTypeError(f"an empty value in {text!r}; write numbers like 1,2,4 or "
                                                 "start:stop:num")
            values = [float(v) for v in items]
            bad = next((v for v, x in zip(items, values) if not math.isfinite(x)), None)
            if bad is not None:  # nan, inf, 1e400 (as the text says it, not as the float it became)
                raise argparse.ArgumentTypeError(f"{bad.strip()!r} is not a finite number; write numbers like 1,2,4 "
                                                 "or start:stop:num")
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers like 1,2,4 or start:stop:num, got {text!r}") from None
    try:  # the sweep's own rule (nan, 1e400, 1e200, a repeat) as a usage error of this option, as the ones above
        return sweep_values(values, "")
    except HeliSymError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def bench_stages(text: str) -> tuple[str, ...]:
    """``"closed-loop,nmpc"`` as the benchmark stages it names (``bench --only``).

    Parameters
    ----------
    text : str

    Returns
    -------
    tuple of str
        In :data:`heli_sym.analysis.bench.STAGE_NAMES` order.

    Raises
    ------
    argparse.ArgumentTypeError
        An empty list or an unknown stage.
    """
    from heli_sym.analysis.bench import stage_names

    try:
        return stage_names(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def input_files(args: argparse.Namespace, space: Any = None) -> list[tuple[str, str]]:
    """What the command reads: each ``--gains``, ``--scenario`` and ``--space`` that names a file.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line; options it does not have are skipped.
    space : Space, optional
        The loaded ``--space``: the scenario file its ``settings.scenario`` names is read too.

    Returns
    -------
    list of (str, str)
        ``("the --gains file", path)`` and so on; a named gain set or built-in scenario is no file.
    """
    from heli_sym.params import NAMED_SETS
    from heli_sym.sim.scenario import available_scenarios

    out = []
    for option, builtin in (("gains", NAMED_SETS), ("scenario", available_scenarios()), ("space", ())):
        given = getattr(args, option, None)
        out += [(f"the --{option} file", v) for v in (given if isinstance(given, list) else [given])
                if v is not None and v not in builtin]
    if space is not None and space.scenario_file is not None:
        out.append(("the scenario file of the --space file (settings.scenario)", space.scenario_file))
    return out


def failing_conditions(gains: Any, controller: str | None) -> list[str]:
    """The fast design conditions the flown gains fail, each with what fails.

    Parameters
    ----------
    gains : GainSet or str
        The gains, or the ``--gains`` argument.
    controller : str or None
        The controller's own conditions too; None: those every sliding-mode law shares.

    Returns
    -------
    list of str
        As :func:`heli_sym.verify.conditions.preflight_failures`.
    """
    from heli_sym.verify.conditions import preflight_failures
    from heli_sym.params import load_gains

    return preflight_failures(load_gains(gains), controller)


def gains_failures(gains: Any, names: Iterable[str]) -> list[str]:
    """What the gains fail for the controllers ``names``: the shared checks once, each controller's own after them.

    Parameters
    ----------
    gains : GainSet or str
        As for :func:`failing_conditions`.
    names : iterable of str
        The controllers flown.

    Returns
    -------
    list of str
    """
    from heli_sym.params import load_gains

    gs = load_gains(gains)  # once (a file: read and validated once, not once per controller)
    shared = failing_conditions(gs, None)  # the surface checks every sliding-mode law shares
    own = {n: [f for f in failing_conditions(gs, n) if f not in shared] for n in names}
    return shared + [f"for {n}: {'; '.join(f)}" for n, f in own.items() if f]


def warn_failing_gains(gains_arg: str, names: list[str]) -> None:
    """One warning line on stderr for what the gains fail (:func:`gains_failures`), nothing when they pass.

    Parameters
    ----------
    gains_arg : str
        The ``--gains`` argument.
    names : list of str
        The controllers flown.
    """
    failing = gains_failures(gains_arg, names)
    if failing:  # one line, as simulate's
        print(one_line(f"heli-sym: warning: the gains fail {'; '.join(failing)}; see 'heli-sym verify'", None),
              file=sys.stderr)


def warn_space_gains(space: Any) -> None:
    """One warning line naming the default hypothesis and each option whose gains fail: the study flies them.

    A space explores options on purpose, so a failing one is flown, but not without a word, as
    ``simulate`` and ``compare`` give one.  Each option is judged in the hypothesis that differs
    from the default in it alone (its gains over the default set's); a hypothesis with the gains
    of one named before it is not named again.

    Parameters
    ----------
    space : Space
        The loaded hypothesis space (:func:`heli_sym.analysis.reproduce_space.load_space`).
    """
    from heli_sym.analysis.reproduce_space import merge_effects
    from heli_sym.conventions import PAPER_CONTROLLERS
    from heli_sym.params import gains_from_dict

    tried = [("the default hypothesis", space.default)] + [
        (f"{a.name} = {o}", {**space.default, a.name: o}) for a in space.assumptions for o in a.options if o != a.default]
    seen: list[Any] = []
    failing = []
    for what, hypothesis in tried:
        try:
            table = merge_effects(space, hypothesis)["gains"]
        except HeliSymError:  # two options at odds: the study says so when it gets there
            continue
        if table in seen:  # the same gains as the default's (or another's): named once
            continue
        seen.append(table)
        fails = gains_failures(gains_from_dict({"base": "default", **table}, name=what), PAPER_CONTROLLERS)
        failing += [f"{what} ({'; '.join(fails)})"] if fails else []
    if failing:
        print(one_line(f"heli-sym: warning: the gains of {', '.join(failing)} fail; the study flies them; see "
                       "'heli-sym verify'", None), file=sys.stderr)
