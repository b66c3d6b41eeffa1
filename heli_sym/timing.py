"""Wall-clock measurements apart from results: the one rule every JSON document of heli-sym follows.

A run's results are the same for the same inputs and seed; the seconds it took are not.
:data:`TIMING_KEYS` names the keys that hold wall-clock measurements wherever they
appear in a result (a flight's ``wall_s``, the NMPC's ``solve_ms``, its
``real_time_factor``); :func:`split_timings` moves them out, and :func:`result_document`
gives the document a command writes: the results and one top-level ``timing`` table
with every measurement by its dotted path.  Two runs of the same inputs differ in
that table alone (the report keeps it as ``provenance.timings``).
"""

from __future__ import annotations

from typing import Any

__all__ = ["TIMING_KEYS", "split_timings", "result_document"]

#: Keys of wall-clock measurements (moved out of the results: they differ between runs).
TIMING_KEYS = frozenset({"wall_s", "solve_ms", "real_time_factor"})


def split_timings(obj: Any, path: str, timings: dict[str, Any]) -> Any:
    """Copy of ``obj`` without wall-clock keys (:data:`TIMING_KEYS`); they go to ``timings[path]``.

    Parameters
    ----------
    obj : object
        Result data (dicts and lists are walked).
    path : str
        Dotted path of ``obj`` in its document (prefix of the keys in ``timings``).
    timings : dict
        Receives ``{path.key: value}`` of every removed key.

    Returns
    -------
    object
    """
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            sub = f"{path}.{k}" if path else str(k)
            if k in TIMING_KEYS:
                timings[sub] = v
            else:
                out[k] = split_timings(v, sub, timings)
        return out
    if isinstance(obj, (list, tuple)):
        return [split_timings(v, f"{path}[{i}]", timings) for i, v in enumerate(obj)]
    return obj


def result_document(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` with its wall-clock measurements moved to one top-level ``timing`` table.

    Parameters
    ----------
    metrics : dict
        A result (e.g. :attr:`heli_sym.sim.result.SimulationResult.metrics`).

    Returns
    -------
    dict
        The results and ``"timing": {dotted path: value}``.
    """
    timings: dict[str, Any] = {}
    out = split_timings(metrics, "", timings)
    out["timing"] = timings
    return out
