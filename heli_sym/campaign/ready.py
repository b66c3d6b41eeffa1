"""Dask worker preload: a local worker imports what its tasks run while it starts.

A fresh Python process pays once for importing CasADi, numpy, sympy and heli-sym
and for sympy's first parse, derivative and ``lambdify`` (about a second in all);
paid in the first task, it counted as that worker's set-up after the campaign had
started.  :func:`dask_setup` pays it while the worker starts, beside the other
workers (a LocalCluster starts its workers side by side), and notes how long the
process took from its creation to ready (:func:`startup_seconds`; the campaign
benchmark reports it).
"""

from __future__ import annotations

import time
from typing import Any

__all__ = ["dask_setup", "prime_process", "startup_seconds"]

_READY: dict[str, float] = {}


def prime_process() -> None:
    """Import what the tasks run, build the built-in hover scenario (sympy's first use), set the heap policy; once.

    The imports are of the stages below the campaign (the task module itself comes
    with the first task: importing the campaign package here would import the runner).
    """
    if "ready_s" in _READY:
        return
    from heli_sym import heap, identity

    identity.package_hash()  # the hash of the code this worker loads now (a later git pull does not change it)
    heap.keep_freed_memory()  # the cli's heap policy, whatever MALLOC_* the nanny or the user's shell passed on
    from heli_sym.control import registry  # noqa: F401 - the imports are the point
    from heli_sym.control.mpc import solver  # noqa: F401
    from heli_sym.sim import loop, mpc_loop  # noqa: F401
    from heli_sym.sim.scenario import load_scenario

    load_scenario("hover").reference_fault(0.1)
    _READY["ready_s"] = time.time()


def startup_seconds() -> float | None:
    """Seconds from this process's creation to the end of :func:`prime_process`, or None before it.

    Returns
    -------
    float or None
    """
    if "ready_s" not in _READY:
        return None
    import psutil

    return _READY["ready_s"] - psutil.Process().create_time()


def dask_setup(worker: Any = None) -> None:
    """Prime this worker process (called by dask when the worker starts).

    Parameters
    ----------
    worker : distributed.Worker, optional
        The starting worker (unused).
    """
    prime_process()
