"""Running a campaign's tasks on :mod:`dask.distributed`.

:func:`execute` starts a :func:`local_cluster` of worker processes (or
connects to a given scheduler; both through :func:`cluster_client`), runs the warm-up (:func:`warm_workers`: each
distinct compiled function built once in the campaign, then loaded on every
other worker from the disk cache of :mod:`heli_sym.jit`), then the runs, a few
to a task (:func:`batches`), and returns the rows in spec order with the runtime
records (workers and their pids, warm-up records, timing); the tasks are handed out and
collected by :mod:`heli_sym.campaign.dispatch`.  No task is pinned to
a worker address, so the scheduler recomputes the runs of a lost worker
elsewhere (each row is still counted once: one future per task, each run in one
task).  The warm-up's builds are ordinary
tasks; the loads on every worker are one ``client.run`` of a coroutine that
works in a thread (a compile or load of seconds in the worker's event-loop
thread would stall its heartbeats).  A worker that runs other heli-sym code (another
checkout or version on a given scheduler) is refused before any task
(:func:`same_code_everywhere`), and every task checks it on its worker
(:func:`heli_sym.identity.run_checked`: a worker that joins later).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
import uuid
from contextlib import ExitStack, contextmanager
from typing import Any, Callable, Iterator

from heli_sym import heap, interrupts
from heli_sym.campaign.contact import CONTACT_TIMEOUT_S, open_client
from heli_sym.campaign.dispatch import SCHEDULER_TIMEOUT_S, batch_results, worker_events
from heli_sym.campaign.quiet import hear_notes
from heli_sym.campaign.ready import startup_seconds
from heli_sym.campaign.tasks import failed_row, run_batch, warm_task
from heli_sym.control.registry import MPC_CONTROLLERS
from heli_sym.errors import ClusterLostError, WorkerCodeError
from heli_sym.identity import package_hash, run_checked
from heli_sym.progress import DELAY_S, count_bar, set_stage
from heli_sym.wording import counted

__all__ = ["MAX_BATCH", "TASKS_PER_WORKER", "WORKER_TTL_S", "WORKERS_START_S", "execute", "batches",
           "campaign_bar", "cluster_stage", "cluster_client", "same_code_everywhere", "local_cluster", "warm_workers",
           "warm_here"]

#: Runs in one task at most (:func:`batches`).
MAX_BATCH = 8
#: Tasks per worker at least, runs permitting (:func:`batches`).
TASKS_PER_WORKER = 4
#: Seconds without a heartbeat after which the LocalCluster's scheduler restarts a worker and hands
#: its tasks to the others (``distributed.scheduler.worker-ttl``, :func:`local_cluster`; dask's 5 min
#: default left a frozen worker's tasks waiting for good, dask itself never going below 10 heartbeats).
WORKER_TTL_S = 20.0
#: Seconds the workers of a new LocalCluster may take to start (:func:`cluster_client`).
WORKERS_START_S = 120.0


def batches(specs: list[dict[str, Any]], workers: int) -> list[list[int]]:
    """The campaign's tasks: indices of ``specs``, consecutive runs grouped a few to a task.

    Each Dask task costs milliseconds of CPU in the scheduler, the client and the
    worker, whatever it does, and on a 2-core machine that CPU is taken from the
    workers.  Measured here on 2 workers: 128 runs of the 60 s maneuver took 2.5 s of
    the main process's CPU one to a task and 1.7 s eight to a task (about 7 ms a
    task); 300 runs of 10 steps ran 2.4x faster four to a task.  A task therefore flies up to
    :data:`MAX_BATCH` runs in turn (:func:`heli_sym.campaign.tasks.run_batch`), as
    many as leave every worker :data:`TASKS_PER_WORKER` tasks at least, so a worker
    that falls behind (a busy machine) is balanced by the scheduler handing the
    queued tasks to the other.  An NMPC run (``controller`` in
    :data:`~heli_sym.control.registry.MPC_CONTROLLERS`) takes seconds, so it is a
    task of its own.  A task that fails whole (its worker died more often than Dask's
    ``distributed.scheduler.allowed-failures`` lets it retry) has its runs flown again
    one to a task (:func:`~heli_sym.campaign.dispatch.batch_results`), so a run that keeps killing its worker fails
    alone, as it did before batching.

    Parameters
    ----------
    specs : list of dict
        Specs of :func:`heli_sym.campaign.tasks.make_spec`.
    workers : int
        Workers the tasks are spread over (>= 1).

    Returns
    -------
    list of list of int
        Every index of ``specs`` once, in order.
    """
    size = max(1, min(MAX_BATCH, len(specs) // (max(1, workers) * TASKS_PER_WORKER)))
    out: list[list[int]] = []
    for i, spec in enumerate(specs):
        alone = str(spec["controller"]).lower() in MPC_CONTROLLERS
        last = out[-1] if out else None
        if (last is not None and not alone and len(last) < size
                and str(specs[last[-1]]["controller"]).lower() not in MPC_CONTROLLERS):
            last.append(i)
        else:
            out.append([i])
    return out


def execute(specs: list[dict[str, Any]], prep: dict[str, Any], bar: Any, warmup: bool,
            label: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run every spec, a few to a task (:func:`batches`); returns the rows (in spec order) and runtime information.

    Parameters
    ----------
    specs : list of dict
        Specs of :func:`heli_sym.campaign.tasks.make_spec`.
    prep : dict
        :func:`heli_sym.campaign.arguments.prepare`'s result (``workers``, ``scheduler``).
    bar : object or None
        The campaign's :func:`campaign_bar`: it names the stages here (the cluster starting, the
        warm-up) and counts the runs; None shows nothing.
    warmup : bool
        Run :func:`warm_workers` before the runs.
    label : str
        Names the tasks (``"montecarlo"``, ``"sweep"``).

    Returns
    -------
    rows : list of dict
        One per spec, in spec order.
    info : dict
        ``scheduler``, ``workers`` (address: ``{"pid"}``, and ``ready_s``: seconds from the
        process's creation to the end of its preload, :func:`heli_sym.campaign.ready.startup_seconds`), ``warmup`` (records of
        :func:`heli_sym.campaign.tasks.warm_task`) and ``timing`` (``startup_s``,
        ``warmup_s``, ``runs_s``, ``total_s``; ``tasks``: the Dask tasks of the runs, :func:`batches`;
        ``tasks_alone``: runs flown again one to a task after their batch's task failed;
        ``workers_lost``, ``workers_unresponsive``: :func:`~heli_sym.campaign.dispatch.worker_events`),
        ``n_workers`` (the workers in use when the runs began).

    Raises
    ------
    ConfigError
        The given scheduler cannot be reached, does not answer within
        :data:`~heli_sym.campaign.contact.CONTACT_TIMEOUT_S` or has no worker in
        :data:`~heli_sym.campaign.dispatch.SCHEDULER_TIMEOUT_S`.
    ClusterLostError
        The scheduler was lost mid-campaign (:func:`~heli_sym.campaign.dispatch.batch_results`).
    """
    info: dict[str, Any] = {"timing": {}, "warmup": []}
    t_start = time.perf_counter()
    token = uuid.uuid4().hex[:8]  # in every task key: two campaigns on one shared scheduler never share results
    with cluster_client(prep["workers"], prep["scheduler"]) as client, ExitStack() as stack:
        info["scheduler"] = "LocalCluster" if prep["scheduler"] is None else prep["scheduler"]
        pids: dict[str, int] = client.run(os.getpid)
        addrs = sorted(pids)
        info["workers"] = {a: {"pid": pids[a]} for a in addrs}
        ready = client.run(startup_seconds, on_error="return")
        for a in addrs:
            if isinstance(ready.get(a), float):  # None: not started with the preload (an external scheduler's)
                info["workers"][a]["ready_s"] = ready[a]
        info["n_workers"] = len(addrs)  # in use; a worker restarted later is in "workers" and the timing
        info["timing"]["startup_s"] = time.perf_counter() - t_start
        stack.enter_context(worker_events(client, info["timing"], restarted=prep["scheduler"] is None))

        t0 = time.perf_counter()
        if warmup:
            set_stage(bar, f"warm-up: the closed loop built once (compiled or from the cache), loaded on "
                           f"{counted(len(addrs), 'worker')}")
            info["warmup"] = warm_workers(client, specs)
        info["timing"]["warmup_s"] = time.perf_counter() - t0
        set_stage(bar, None)

        t0 = time.perf_counter()
        groups = batches(specs, len(addrs))
        info["timing"]["tasks"] = len(groups)
        info["timing"]["tasks_alone"] = 0
        rows: list[dict[str, Any] | None] = [None] * len(specs)
        for group, outcome in _lost_told(batch_results(client, run_batch, specs, groups, f"{label}-runs-{token}",
                                                       info["timing"], len(addrs)), rows, prep["scheduler"]):
            if isinstance(outcome, Exception):  # its runs are error rows
                for i in group:
                    rows[i] = failed_row(specs[i], outcome)
            else:
                for i, row in zip(group, outcome, strict=True):
                    rows[i] = row
            if bar is not None:
                bar.update(len(group))
                if hasattr(bar, "set_postfix_str") and any(rows[i]["status"] != "ok" for i in group):  # tqdm's
                    bar.set_postfix_str(f"{sum(1 for r in rows if r and r['status'] != 'ok')} not ok")
        info["timing"]["runs_s"] = time.perf_counter() - t0
    info["timing"]["total_s"] = time.perf_counter() - t_start
    return [r for r in rows if r is not None], info


@contextmanager
def campaign_bar(label: str, total: int, progress: bool | None, prep: dict[str, Any]) -> Iterator[Any]:
    """The progress of a campaign of ``total`` runs from its first stage to its files, closed at the end.

    Off a terminal (``progress`` None) a :class:`~heli_sym.progress.Ticker` whose first line
    comes after :data:`~heli_sym.progress.DELAY_S` s, naming the stage (the cluster starting,
    the warm-up, the files: :func:`~heli_sym.progress.set_stage`), then every
    :data:`~heli_sym.progress.TICK_S` s: the count only started once the workers were up and
    warm, so a short campaign was silent for 10 s and more.  A tqdm bar shows the stage beside
    the count on a terminal (or with ``progress`` True); with ``progress`` False nothing is shown.

    Parameters
    ----------
    label : str
        ``"montecarlo"`` or ``"sweep"``.
    total : int
        Runs of the campaign.
    progress : bool or None
    prep : dict
        :func:`heli_sym.campaign.arguments.prepare`'s result: the first stage is its cluster's
        (:func:`cluster_stage`; with :data:`~heli_sym.progress.EAGER` the first line, at once).

    Yields
    ------
    object or None
        With ``update(n)``, for :func:`~heli_sym.progress.set_stage`; None when nothing is shown.
    """
    bar = count_bar(f"heli-sym {label}", total, "runs", progress, min_total=0, bar_unit="run",
                    stage=cluster_stage(prep["workers"], prep["scheduler"]), delay=DELAY_S)
    try:
        yield bar
    finally:
        if bar is not None:
            bar.close()


def cluster_stage(workers: int, scheduler: str | None) -> str:
    """The stage of a campaign while :func:`cluster_client` opens: ``starting 2 workers (local cluster)``.

    Parameters
    ----------
    workers : int
        The LocalCluster's processes.
    scheduler : str or None
        The given scheduler's address.

    Returns
    -------
    str
    """
    if scheduler is not None:
        return f"connecting to the scheduler {scheduler}"
    return f"starting {counted(workers, 'worker')} (local cluster)"


def _lost_told(results: Iterator[tuple[list[int], Any]], rows: list[Any],
               scheduler: str | None) -> Iterator[tuple[list[int], Any]]:
    """``results``, a lost scheduler's :class:`~heli_sym.errors.ClusterLostError` told with what to do."""
    try:
        yield from results
    except ClusterLostError as exc:
        done = sum(1 for r in rows if r is not None)
        where = (f"check the scheduler at {scheduler} and its workers" if scheduler is not None
                 else "check the machine's memory and processes")
        raise ClusterLostError(f"{exc}, {done} of {len(rows)} runs done; nothing was written: {where}, then run "
                               "the command again") from None


@contextmanager
def cluster_client(workers: int, scheduler: str | None) -> Iterator[Any]:
    """A :class:`distributed.Client` of a new :func:`local_cluster` or of an existing scheduler, closed at the end.

    Without ``scheduler`` a LocalCluster of ``workers`` processes is started (a Ctrl-C
    meanwhile is raised once it is whole) and every worker awaited; with one, the
    contact is bounded by :func:`~heli_sym.campaign.contact.open_client`
    (:data:`~heli_sym.campaign.contact.CONTACT_TIMEOUT_S` per contact, :data:`~heli_sym.campaign.dispatch.SCHEDULER_TIMEOUT_S`
    for the first worker), and dask's loggers are muted while the client is open (a
    scheduler lost mid-campaign logged 35 lines of tracebacks; the campaign reports it in one line,
    :class:`~heli_sym.errors.ClusterLostError`).  The notes its workers send are printed here, each once
    for the campaign (:func:`~heli_sym.campaign.quiet.hear_notes`).
    The client, then the cluster, are closed in at most 10 s each.

    Parameters
    ----------
    workers : int
        LocalCluster processes (unused with ``scheduler``).
    scheduler : str or None
        Address of an existing Dask scheduler.

    Yields
    ------
    distributed.Client

    Raises
    ------
    ConfigError
        The given scheduler cannot be reached, does not answer or has no worker in time.
    """
    from distributed import Client

    with ExitStack() as stack:
        if scheduler is None:
            with _signals_deferred(signal.SIGINT, signal.SIGTERM) as hits:  # acted on once the cluster is whole
                mute = _muted_teardown(stack)
                cluster = local_cluster(workers)
                stack.callback(_close_quietly, cluster)
                client = Client(cluster)
                stack.callback(_close_quietly, client)
                stack.callback(mute)  # pushed last: runs before the closes
                _await_workers(client, workers, hits)
        else:
            mute = _muted_teardown(stack)
            client = stack.enter_context(open_client(scheduler, CONTACT_TIMEOUT_S, SCHEDULER_TIMEOUT_S))
            # a scheduler lost mid-campaign: the client logs its reconnection attempts with tracebacks, while
            # the campaign ends with one line saying so (ClusterLostError)
            mute()
        hear_notes(client, scheduler is None)  # the workers' notes said once, here
        same_code_everywhere(client)
        yield client


def _await_workers(client: Any, workers: int, hits: list[int]) -> None:
    """Wait for the LocalCluster's ``workers``, at most :data:`WORKERS_START_S` s, and not once a signal is noted.

    A SIGTERM sent to the whole process group while the workers start kills them too
    (their nanny reports "failed to start"); an unbounded ``wait_for_workers`` then waited
    for good with the signal deferred (fault sweep 7a).  A noted signal ends the wait (the
    deferral then acts on it); workers that never come are one line.
    """
    deadline = time.monotonic() + WORKERS_START_S
    while not hits:
        try:
            client.wait_for_workers(workers, timeout=0.5)
            return
        except TimeoutError:  # distributed's WorkerStartTimeoutError: not all there yet
            pass
        if time.monotonic() > deadline:
            raise ClusterLostError(f"the local cluster's {workers} worker(s) did not start in {WORKERS_START_S:g} s "
                                   "(the lines above may say why); check the memory and processes free here, or "
                                   "give --workers 1")


def same_code_everywhere(client: Any) -> None:
    """Raise :class:`~heli_sym.identity.WorkerCodeError` unless every worker of ``client`` runs this code.

    A worker started from another checkout or version would fly the campaign's runs
    with other numbers and nothing would show it; each worker's
    :func:`~heli_sym.identity.package_hash` is compared with this process's (every
    task checks it too, for a worker that joins later: :func:`~heli_sym.campaign.dispatch.batch_results`).

    Parameters
    ----------
    client : distributed.Client

    Raises
    ------
    WorkerCodeError
        Naming the first worker that differs or cannot tell.
    """
    mine = package_hash()
    theirs = client.run(package_hash, on_error="return")
    for addr in sorted(theirs):
        h = theirs[addr]
        if not isinstance(h, str):
            raise WorkerCodeError(f"worker {addr} cannot tell which heli-sym code it runs ({type(h).__name__}: "
                                  f"{h}); start the workers from the same installation as the client")
        if h != mine:
            raise WorkerCodeError(f"worker {addr} runs different heli-sym code (package hash {h[:12]}, this "
                                  f"client's {mine[:12]}); start the workers from the same installation as the client")


def local_cluster(workers: int) -> Any:
    """LocalCluster of ``workers`` processes, one thread each, without dask's malloc-trim setting.

    Each worker runs the preloads :mod:`heli_sym.campaign.quiet` (SIGINT ignored) and
    :mod:`heli_sym.campaign.ready` (the imports and sympy's first use paid while it starts).

    The nanny sets ``MALLOC_TRIM_THRESHOLD_=65536`` in the workers' environment
    by default; with it glibc returns freed memory eagerly and a run that
    allocates per chunk pays for fresh pages (measured 1.6x slower per run
    before the simulation preallocated its buffers, about 4 % since).  heli-sym
    gives the workers its own heap policy instead, the one the cli sets in its
    own process (:func:`heli_sym.heap.worker_environ`: a flight's result arrays
    come from the heap and freed ones stay there for the next run, so a series
    of runs faults in no fresh pages).  The nanny also writes its variables into
    this process's ``os.environ``; they are put back afterwards.

    The workers' statistical profiler is off (``distributed.worker.profile.enabled``):
    it samples the task thread's stack every 10 ms and reads the source line of
    every frame, about 3 % of a worker's CPU in a campaign of 60 s maneuvers (py-spy),
    for a profile only dask's dashboard shows, and the cluster has none.

    Parameters
    ----------
    workers : int
        Worker processes.

    Returns
    -------
    distributed.LocalCluster
        Started, on 127.0.0.1; close it (or use it as a context manager).
    """
    import dask
    from distributed import LocalCluster

    saved = dict(os.environ)
    try:
        environ = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in heap.worker_environ().items()}
        with dask.config.set({**environ, "distributed.worker.profile.enabled": False,
                              "distributed.scheduler.worker-ttl": f"{WORKER_TTL_S:g}s"}):
            cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=":0", silence_logs=logging.CRITICAL,
                                   preload=["heli_sym.campaign.quiet", "heli_sym.campaign.ready"])
            with _sigint_ignored_while_spawning(workers):
                cluster.scale(workers)
    except BaseException:  # e.g. a Ctrl-C while the workers start: close what was started
        if "cluster" in locals():
            _close_quietly(cluster)
        raise
    else:
        return cluster
    finally:
        for k in set(os.environ) - set(saved):
            del os.environ[k]
        os.environ.update(saved)


@contextmanager
def _signals_deferred(*signums: int) -> Iterator[list[int]]:
    """The signals ``signums`` are noted in the block and acted on when it ends, not in its middle.

    Yields the list of the signals noted so far, so a wait in the block can end early.

    Interrupting dask while it starts a cluster or a client (or closes one) leaves half-made
    objects that print warnings and tracebacks when they are collected or closed at exit.
    A SIGTERM is delivered again, to the handler in force before (the command line's, which
    unwinds the command, :mod:`heli_sym.cli`), however the block ends; a Ctrl-C is raised as
    KeyboardInterrupt once the block has ended normally.  Only in the main thread (signals go there).
    """
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    hits: list[int] = []
    def noted(signum: int, frame: Any) -> None:
        hits.append(signum)
        interrupts.note(signum)  # if the block fails instead, the command still ends as this signal

    old = {s: signal.signal(s, noted) for s in signums}
    try:
        yield hits
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if signal.SIGTERM in hits:
            signal.raise_signal(signal.SIGTERM)
    if signal.SIGINT in hits:
        raise KeyboardInterrupt


#: Loggers of the libraries that report the teardown of an interrupted campaign.
_TEARDOWN_LOGGERS = ("distributed", "tornado", "asyncio")


def _muted_teardown(stack: ExitStack) -> Callable[[], None]:
    """Restore dask's log levels when ``stack`` unwinds; returns the muting to push after the closes.

    An interrupted campaign closes the client while the in-process scheduler still
    tells it of lost results; the scheduler then logs "Closed comm ... lost-data" at
    CRITICAL with a traceback (seen under load after a Ctrl-C).  The campaign reports
    the interrupt itself, so from the first close until the cluster is closed these
    loggers are raised above CRITICAL.  Call this before pushing the closes (its
    restore runs after them) and push the returned callable after them (it runs first).
    """
    # the loggers themselves and every existing child: dask's config gives some children their own
    # level (distributed.client WARNING, tornado.application ERROR), which a parent's level does not reach
    names = set(_TEARDOWN_LOGGERS) | {n for n in list(logging.root.manager.loggerDict)
                                      if any(n.startswith(f"{p}.") for p in _TEARDOWN_LOGGERS)}
    loggers = [logging.getLogger(name) for name in sorted(names)]
    levels = [lg.level for lg in loggers]

    def restore() -> None:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)

    def mute() -> None:
        for lg in loggers:
            lg.setLevel(logging.CRITICAL + 1)

    stack.callback(restore)
    return mute


def _close_quietly(thing: Any) -> None:
    """Close a Client or cluster in at most 10 s, a Ctrl-C meanwhile ignored (a SIGTERM delivered after the
    close, :func:`_signals_deferred`), whatever it raises."""
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with _signals_deferred(signal.SIGTERM):
            try:
                thing.close(timeout=10)
            except BaseException:  # noqa: BLE001 - closing after a fault or an interrupt: nothing left to report
                pass
    finally:
        if main:
            signal.signal(signal.SIGINT, old)


@contextmanager
def _sigint_ignored_while_spawning(n: int) -> Iterator[None]:
    """SIGINT ignored in this process until ``n`` new worker processes exist (at most 10 s).

    The cluster's settings (:func:`local_cluster`'s ``dask.config`` block) reach the
    workers only if they are spawned before it ends, which this wait also ensures:
    counting another cluster's workers, started before, ended it early.

    An ignored signal stays ignored across ``exec``: the workers start with SIGINT
    ignored (and :mod:`heli_sym.campaign.quiet` keeps it so), so a Ctrl-C to the process
    group reaches this process only, which closes the cluster (each worker printed a
    KeyboardInterrupt traceback).  Only a Ctrl-C during the fork itself is lost.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    import psutil

    me = psutil.Process()
    before = {c.pid for c in me.children()}  # another cluster's workers (e.g. a test's) are not these
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            try:
                spawned = sum(1 for c in me.children()
                              if c.pid not in before and "spawn_main" in " ".join(c.cmdline()))
            except psutil.Error:
                spawned = 0
            if spawned >= n:
                break
            time.sleep(0.01)
    finally:
        signal.signal(signal.SIGINT, old)


def warm_workers(client: Any, specs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Build each distinct function once (anywhere), then load it on every worker from the disk cache.

    The C compiler thus runs once per function and campaign, and no other worker rebuilds the
    CasADi graph or its C source to find the library: each build returns the compiled closed loop
    (:func:`heli_sym.sim.step.chunk_artefact`: file name = content hash, SHA-256, bytes for a host
    without the shared disk cache), every spec of that key names it (``spec["artefact"]``, without
    the bytes) and the loads carry it, with the derived terms its controller needs (so no worker
    derives the model either). No task is pinned to a worker address (a worker lost during
    the warm-up had its pinned tasks wait forever for an address the restarted worker no longer
    has): the builds are ordinary tasks the scheduler may move, and the loads are one
    :meth:`~distributed.Client.run` per worker of :func:`warm_here`, which works in a thread beside
    the worker's event loop; a worker that dies meanwhile is left out (its later runs load what
    they need themselves). Every worker ends with each function in its memo.

    Parameters
    ----------
    client : distributed.Client
    specs : list of dict
        The campaign's specs; the first of each ``build_key`` is built.

    Returns
    -------
    list of dict
        The records of :func:`heli_sym.campaign.tasks.warm_task` (builds, then loads).
    """
    firsts: dict[str, dict[str, Any]] = {}
    for s in specs:
        firsts.setdefault(s["build_key"], s)
    token = uuid.uuid4().hex[:8]  # keys of their own on a shared scheduler
    builds = [client.submit(run_checked, package_hash(), warm_task, {**f, "return_artefact": True}, pure=False, key=f"warm-build-{token}-{i}")
              for i, f in enumerate(firsts.values())]
    records: list[dict[str, Any]] = []
    shipped: dict[str, dict[str, Any]] = {}
    for key, fut in zip(firsts, builds):
        try:
            rec = fut.result()
        except Exception:  # noqa: BLE001 - e.g. the task's workers all died: the runs build for themselves
            continue
        art = rec.pop("artefact", None)
        if art:
            shipped[key] = art
            rec["artefact_sha256"] = art["sha256"]
        records.append(rec)
    # ship each compiled chunk by its content hash: the specs name it, the loads carry its bytes
    for s in specs:
        if s["build_key"] in shipped:
            s["artefact"] = {n: v for n, v in shipped[s["build_key"]].items() if n not in ("data", "terms")}
    loads = [{**f, **({"artefact": shipped[k]} if k in shipped else {})} for k, f in firsts.items()]
    loaded = client.run(warm_here, loads, on_error="return")
    for addr in sorted(loaded):
        if isinstance(loaded[addr], list):
            records += loaded[addr]
    return records


async def warm_here(firsts: list[dict[str, Any]], dask_worker: Any = None) -> list[dict[str, Any]]:
    """:func:`~heli_sym.campaign.tasks.warm_task` of each spec in this worker, off its event loop.

    Run by :meth:`distributed.Client.run` (a coroutine function is awaited in the
    worker's event loop, which keeps serving heartbeats while a thread loads).

    Parameters
    ----------
    firsts : list of dict
        One spec per distinct function.
    dask_worker : distributed.Worker, optional
        Given by dask: names the records' worker.

    Returns
    -------
    list of dict
        One record each.
    """
    import asyncio

    def load() -> list[dict[str, Any]]:
        return [warm_task(f) for f in firsts]

    records = await asyncio.get_running_loop().run_in_executor(None, load)
    if dask_worker is not None:
        for r in records:
            r["worker"] = dask_worker.address
    return records
