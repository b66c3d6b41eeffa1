"""Handing a campaign's tasks to a Dask scheduler and collecting them as they end.

:func:`batch_results` keeps a bounded number of tasks in flight (:data:`IN_FLIGHT_PER_WORKER`
per worker) and submits the next as each ends, so the client holds a few futures whatever
the campaign's size (all of a 100,000-run campaign's tasks submitted up front, each
completion then waited over all of them, grew the client by 25 MB/s and showed no progress
for 25 s).  A task that fails whole is flown again one run to a task; a scheduler that is
lost, freezes or keeps no worker ends the campaign with one :class:`~heli_sym.errors.ClusterLostError`
(its runs are not failures of theirs).  :func:`worker_events` says on stderr, one line each,
when a worker stopped answering or was lost, and counts them for the runtime record.
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections import deque
from concurrent.futures import CancelledError
from contextlib import contextmanager
from typing import Any, Callable, Iterator

from heli_sym.campaign.contact import CONTACT_TIMEOUT_S
from heli_sym.errors import ClusterLostError, one_line
from heli_sym.identity import package_hash, run_checked

__all__ = ["SCHEDULER_TIMEOUT_S", "WATCH_S", "IN_FLIGHT_PER_WORKER", "batch_results", "scheduler_workers",
           "worker_events"]

#: Seconds to wait for a given scheduler and its first worker (and, mid-campaign, for a worker again).
SCHEDULER_TIMEOUT_S = 20.0
#: Seconds without a finished task after which the scheduler is asked whether it is still there
#: (:func:`batch_results`: a frozen scheduler, or one without workers, would be waited on forever).
WATCH_S = 10.0
#: Tasks in flight per worker (:func:`batch_results`): enough that no worker waits for the
#: client, few enough that the client's memory does not grow with the campaign.
IN_FLIGHT_PER_WORKER = 4


def _lost(why: str) -> ClusterLostError:
    return ClusterLostError(f"the Dask scheduler was lost mid-campaign ({' '.join(why.split())})")


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc) or 'no message'}"


def batch_results(client: Any, func: Callable[[list[Any]], list[Any]], specs: list[Any], groups: list[list[int]],
                  key: str, counts: dict[str, int] | None = None,
                  workers: int | None = None) -> Iterator[tuple[list[int], Any]]:
    """Run each group of ``specs`` as one task ``func(its specs)``; yield each group's outcome as it ends.

    At most :data:`IN_FLIGHT_PER_WORKER` tasks per worker are submitted at a time; the next
    are submitted as tasks end, in the order of ``groups``.  A task that fails whole (its
    worker died more often than Dask's ``distributed.scheduler.allowed-failures`` lets it
    retry) has its specs submitted again one to a task, first in the queue, so a run that
    keeps killing its worker fails alone, not with its batch-mates.  When no task ends for
    :data:`WATCH_S` s the scheduler is asked how many workers it has (:func:`scheduler_workers`).

    Parameters
    ----------
    client : distributed.Client
    func : callable
        Takes a list of specs, returns their results in order (runs on a worker).
    specs : list
        Every spec.
    groups : list of list of int
        Indices of ``specs`` per task (:func:`heli_sym.campaign.runner.batches`).
    key : str
        Prefix of the task keys (unique to the caller's campaign: a shared scheduler keeps
        results by key); a task's key ends with ``-<first>-<last>`` index.
    counts : dict, optional
        ``counts["tasks_alone"]`` is increased by the specs flown again one to a task.
    workers : int, optional
        Workers the tasks go to (sets the tasks in flight); default: the scheduler's count.

    Yields
    ------
    group : list of int
        The indices of the task's specs.
    outcome : list or Exception
        Their results in order, or what the task raised (a group of one spec).

    Raises
    ------
    ClusterLostError
        The scheduler was lost (the client's connection to it closed, its futures
        cancelled), does not answer in :data:`~heli_sym.campaign.contact.CONTACT_TIMEOUT_S` s
        (frozen), or has had no worker for :data:`SCHEDULER_TIMEOUT_S` s.
    """
    from distributed import wait

    code = package_hash()  # every task checks it runs this code (a worker that joins later too)
    n = workers if workers is not None else scheduler_workers(client, CONTACT_TIMEOUT_S)
    limit = max(2, IN_FLIGHT_PER_WORKER * max(1, n or 1))
    todo: deque[tuple[list[int], str]] = deque((g, f"{key}-{g[0]}-{g[-1]}") for g in groups)
    index: dict[str, list[int]] = {}  # key of a task in flight: its group
    pending: set[Any] = set()
    no_worker_since: float | None = None
    fetches: dict[str, int] = {}  # tries at fetching a finished task's result, by key

    def top_up() -> None:
        nonlocal limit
        if todo and len(pending) >= limit:  # workers that joined since (a given scheduler's): the client's cached view
            try:
                limit = max(limit, IN_FLIGHT_PER_WORKER * len(client.scheduler_info().get("workers", {})))
            except Exception:  # noqa: BLE001 - no view yet: the limit stays
                pass
        while todo and len(pending) < limit:
            group, k = todo.popleft()
            try:
                fut = client.submit(run_checked, code, func, [specs[i] for i in group], pure=False, key=k)
            except Exception as exc:  # noqa: BLE001 - the client closed: the scheduler is gone
                if client.status == "running":  # a bug of ours (a spec that cannot be pickled), not a lost cluster
                    raise
                raise _lost(_describe(exc)) from None
            index[fut.key] = group
            pending.add(fut)

    def gone() -> str | None:
        """Why the wait ends (the scheduler frozen, or without workers too long), or None: wait on."""
        nonlocal no_worker_since, limit
        count = scheduler_workers(client, CONTACT_TIMEOUT_S)
        now = time.monotonic()
        no_worker_since = (no_worker_since or now) if count == 0 else None
        if count is None:
            return f"it stopped answering: nothing in {CONTACT_TIMEOUT_S:g} s"
        if no_worker_since is not None and now - no_worker_since > SCHEDULER_TIMEOUT_S:
            return f"it has had no worker for {SCHEDULER_TIMEOUT_S:g} s"
        limit = max(limit, IN_FLIGHT_PER_WORKER * count)  # workers that joined since
        return None

    top_up()
    while pending:
        try:
            with client.as_current():  # (wait() otherwise runs on whatever client is the current one)
                finished, pending = wait(pending, timeout=WATCH_S, return_when="FIRST_COMPLETED")
        except (TimeoutError, asyncio.TimeoutError):  # nothing ended for a while (asyncio's: Python 3.10)
            why = gone()
            if why is not None:
                raise _lost(why) from None
            continue
        except Exception as exc:  # noqa: BLE001 - a cancelled future (the scheduler lost): read one by one below
            finished = {f for f in pending if f.done()}
            pending = pending - finished
            if not finished:
                raise _lost(_describe(exc)) from None
        pending = set(pending)
        if finished:
            no_worker_since = None
        for fut in sorted(finished, key=lambda f: index[f.key][0]):
            group = index[fut.key]
            try:
                outcome: Any = fut.result(timeout=CONTACT_TIMEOUT_S)  # fetched from a worker via the scheduler
            except (TimeoutError, asyncio.TimeoutError):
                why = gone()
                if why is not None:
                    raise _lost(why) from None
                fetches[fut.key] = fetches.get(fut.key, 0) + 1
                if fetches[fut.key] < 3:  # slow, not gone: asked again on the next round
                    pending.add(fut)
                    continue
                # the scheduler answers, the result never comes: this task alone fails
                outcome = TimeoutError(f"its result did not arrive in 3 tries of {CONTACT_TIMEOUT_S:g} s")
            except Exception as exc:  # noqa: BLE001 - e.g. a worker died, the scheduler was lost
                if isinstance(exc, CancelledError) or client.status != "running":
                    raise _lost(_describe(exc)) from None  # (no task of ours is cancelled otherwise)
                if len(group) > 1:  # one run may keep killing its workers: fly them one to a task, so only it fails
                    del index[fut.key]
                    todo.extendleft(reversed([([i], f"{key}-alone-{i}-{i}") for i in group]))
                    if counts is not None:
                        counts["tasks_alone"] = counts.get("tasks_alone", 0) + len(group)
                    continue
                outcome = exc
            del index[fut.key]
            yield group, outcome
        top_up()


def scheduler_workers(client: Any, timeout: float) -> int | None:
    """How many workers the client's scheduler has, or None when it does not answer in ``timeout`` s.

    Parameters
    ----------
    client : distributed.Client
    timeout : float

    Returns
    -------
    int or None
    """
    try:
        info = client.sync(client.scheduler.identity, callback_timeout=timeout)
    except Exception:  # noqa: BLE001 - a timeout, a closed connection: it does not answer
        return None
    return len(info.get("workers", {})) if isinstance(info, dict) else None


@contextmanager
def worker_events(client: Any, counts: dict[str, int], restarted: bool) -> Iterator[None]:
    """One stderr line for each worker that stops answering or is lost while the block runs; counted in ``counts``.

    The scheduler's events say it: ``worker-ttl-timed-out`` (no heartbeat for
    ``distributed.scheduler.worker-ttl``: the scheduler restarts the worker through its
    nanny, or removes it) and ``remove-worker`` not expected (the process died).  Either
    way the scheduler hands the worker's tasks to the others.  ``counts["workers_lost"]``
    counts the workers lost, ``counts["workers_unresponsive"]`` those among them that
    stopped answering.

    Parameters
    ----------
    client : distributed.Client
    counts : dict
        Updated in place (the campaign's timing record).
    restarted : bool
        The worker's nanny starts it again (a LocalCluster): the line says so.
    """
    told: set[str] = set()
    again = "; its nanny starts it again" if restarted else ""
    counts.setdefault("workers_lost", 0)
    counts.setdefault("workers_unresponsive", 0)

    def say(line: str) -> None:
        print(one_line(f"heli-sym: {line}", None), file=sys.stderr, flush=True)  # a worker's address is the user's

    def on_scheduler(event: Any) -> None:
        msg = event[1] if isinstance(event, tuple) and len(event) == 2 else event
        if not isinstance(msg, dict) or msg.get("action") != "worker-ttl-timed-out":
            return
        for addr in msg.get("workers", []):
            if addr in told:
                continue
            told.add(addr)
            counts["workers_lost"] += 1
            counts["workers_unresponsive"] += 1
            say(f"worker {addr} stopped answering (no heartbeat for {float(msg.get('ttl', 0)):.0f} s); "
                f"its runs are being flown again elsewhere{again}")

    def on_all(event: Any) -> None:
        msg = event[1] if isinstance(event, tuple) and len(event) == 2 else event
        if not isinstance(msg, dict) or msg.get("action") != "remove-worker" or msg.get("expected"):
            return
        addr = msg.get("worker")
        if addr in told:  # the end of one that stopped answering, already told
            return
        told.add(addr)
        counts["workers_lost"] += 1
        say(f"worker {addr} was lost (its process ended); its runs are being flown again elsewhere{again}")

    subscribed = []
    for topic, handler in (("scheduler", on_scheduler), ("all", on_all)):
        try:
            client.subscribe_topic(topic, handler)
            subscribed.append(topic)
        except Exception:  # noqa: BLE001 - a scheduler that refuses: no lines, the campaign goes on
            pass
    try:
        yield
    finally:
        for topic in subscribed:
            try:
                client.unsubscribe_topic(topic)
            except Exception:  # noqa: BLE001 - the client closed meanwhile
                pass
