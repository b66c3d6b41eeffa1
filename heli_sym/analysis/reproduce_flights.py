"""The flights of the reproduction study: one flight, its cache and where it is flown.

:func:`fly` flies one spec and keeps its squared tracking errors and inputs summed in
:data:`~heli_sym.analysis.reproduce_space.BIN_S` bins (a worker's task; :func:`fly_batch`
a few of them); :class:`Flights` builds the specs of a hypothesis with their cache keys,
reads and writes the checksummed disk cache under :func:`flight_cache_dir`, and flies the
missing ones in this process or on dask.distributed (see :mod:`heli_sym.analysis.reproduce`,
"Flights", for the executor and the cache rules).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import uuid
from contextlib import ExitStack
from importlib import resources
from typing import Any, Mapping

import numpy as np

from heli_sym import __version__, disk_cache, jit
from heli_sym.analysis.reproduce_space import Space, bin_index
from heli_sym.conventions import PAPER_CONTROLLERS
from heli_sym.errors import ClusterLostError, SimulationError
from heli_sym.progress import DELAY_S, count_bar, note, say
from heli_sym.wording import counted

__all__ = ["CACHE_VERSION", "fly", "fly_batch", "flight_cache_dir", "Flights"]

#: Bumped when the cached flight record changes.
CACHE_VERSION = 1
_SCENARIOS: dict[str, Any] = {}
_CODE_HASH: list[str] = []


def fly(spec: Mapping[str, Any]) -> dict[str, Any]:
    """Fly one spec and return its binned squared signals (the task of a worker).

    Parameters
    ----------
    spec : mapping
        ``controller``, ``scenario`` (a scenario table), ``gains`` (a full gain table),
        ``disturbance`` (a table), ``seed``, ``backend``.

    Returns
    -------
    dict
        ``{"status": "ok", "sums": [[8 floats] per bin], "counts": [per bin]}`` with the
        signals e_x, e_y, e_z, e_psi, u_col, u_lon, u_lat, u_ped; or
        ``{"status": "diverged", "message": ...}``.
    """
    from heli_sym.params import gains_from_dict
    from heli_sym.sim.loop import simulate
    from heli_sym.sim.scenario import scenario_from_dict

    key = json.dumps(spec["scenario"], sort_keys=True)
    if key not in _SCENARIOS:
        _SCENARIOS[key] = scenario_from_dict(spec["scenario"], source="reproduce scenario")
    gs = gains_from_dict({"base": "paper-printed", **spec["gains"]}, name="hypothesis")
    try:
        r = simulate(_SCENARIOS[key], spec["controller"], gains=gs, disturbance=spec["disturbance"],
                     seed=spec["seed"], backend=spec["backend"], progress=False)
    except SimulationError as exc:
        return {"status": "diverged", "message": str(exc)}
    sig = np.column_stack([r.x[:, 0:3] - r.P_r, r.x[:, 8] - r.psi_r, r.u])
    idx = bin_index(r.t)
    nb = int(idx[-1]) + 1
    sums = np.stack([np.bincount(idx, weights=sig[:, j] ** 2, minlength=nb) for j in range(sig.shape[1])], axis=1)
    return {"status": "ok", "sums": sums.tolist(), "counts": np.bincount(idx, minlength=nb).tolist()}


def flight_cache_dir() -> Any:
    """Folder of the cached flights: ``heli_sym.jit.cache_dir() / "reproduce"``.

    Returns
    -------
    pathlib.Path
    """
    return jit.cache_dir() / "reproduce"


def _code_hash() -> str:
    """SHA-256 of the sources a flight depends on (model, control, sim, params, paper data)."""
    if not _CODE_HASH:
        root = resources.files("heli_sym")
        h = hashlib.sha256()
        files = [root / "params.py", root / "conventions.py", root / "data" / "paper.toml"]
        for sub in ("model", "control", "sim"):
            files += sorted((p for p in (root / sub).iterdir() if p.name.endswith(".py")), key=lambda p: p.name)
        for f in files:
            h.update(f.name.encode() + b"\0" + f.read_bytes())
        _CODE_HASH.append(h.hexdigest())
    return _CODE_HASH[0]


def fly_batch(specs: list[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """:func:`fly` each spec in turn: one Dask task for a few flights (:func:`heli_sym.campaign.runner.batches`).

    Parameters
    ----------
    specs : list of mapping
        Specs of :func:`fly`.

    Returns
    -------
    list of dict
        Their records, in order.
    """
    return [fly(s) for s in specs]


class Flights:
    """Specs, their cache keys and the executor of the missing ones.

    Parameters
    ----------
    space : Space
        The hypothesis space (its scenario).
    backend : str
        Simulation backend of the flights.
    workers : int
        Local worker processes (1: in this process).
    scheduler : str or None
        Address of an existing Dask scheduler.
    progress : bool
        A tqdm bar on a terminal.
    cache : bool
        Read and write the disk cache of flights.
    """

    def __init__(self, space: Space, backend: str, workers: int, scheduler: str | None, progress: bool,
                 cache: bool) -> None:
        from heli_sym.control.registry import get_controller
        from heli_sym.params import default_gains

        self.space, self.workers, self.scheduler, self.progress, self.use_cache = space, workers, scheduler, progress, cache
        self.tick = False  # plain count lines off a terminal (:class:`heli_sym.progress.Ticker`)
        self.backend = jit.resolve_backend(backend)
        heli = default_gains().helicopter
        self.ctrl = {n: get_controller(n, heli) for n in PAPER_CONTROLLERS}
        self.dir = flight_cache_dir()
        self.memo: dict[str, dict[str, Any]] = {}
        self.flown = self.cached = 0
        self.stack = ExitStack()
        self.client: Any = None
        self.startup_s: float | None = None
        self.executor = f"dask.distributed scheduler {scheduler}" if scheduler else "dask LocalCluster"
        self.in_process = 0

    def _open(self, n_missing: int) -> Any:
        """The client of the study's cluster, started on the first batch with flights to fly (None: in-process)."""
        if self.client is None and (self.scheduler is not None or self.workers > 1):
            from heli_sym.campaign.arguments import cap_workers
            from heli_sym.campaign.runner import cluster_client, cluster_stage

            t0 = time.perf_counter()
            n = cap_workers({"workers": self.workers, "scheduler": self.scheduler}, n_missing)["workers"]
            if self.scheduler is None and n <= 1:  # one worker process would only add its start-up
                return None
            # seconds (a minute on a busy machine) before the first flight: its stage said within DELAY_S
            bar = count_bar("heli-sym reproduce", n_missing, "flights", self._shown(), min_total=0,
                            bar_unit="flight", stage=cluster_stage(n, self.scheduler), delay=DELAY_S)
            try:
                self.client = self.stack.enter_context(cluster_client(n, self.scheduler))
            finally:
                if bar is not None:
                    bar.close()
            if self.scheduler is None:
                self.executor = f"dask LocalCluster ({n} workers)"
            self.startup_s = time.perf_counter() - t0
            say(f"reproduce: {self.executor} ready in {self.startup_s:.1f} s")
        return self.client

    def _shown(self) -> bool | None:
        """:func:`~heli_sym.progress.count_bar`'s ``progress``: a tqdm bar, a Ticker's lines, or nothing."""
        return True if self.progress else (None if self.tick else False)

    def used(self) -> str:
        """Where the flights of the study were flown."""
        where = [self.executor] if self.client is not None or self.startup_s is not None else []
        if self.in_process:
            where.append("in-process")
        return " and ".join(where) or "none: every flight was cached"

    def close(self) -> None:
        """Close the client and the LocalCluster, when one was started."""
        self.stack.close()
        self.client = None

    def spec(self, plan: Mapping[str, Any], controller: str, seed: int) -> tuple[str, dict[str, Any]]:
        from heli_sym.params import gains_from_dict

        sc = self.space.scenario.to_dict()
        x0 = plan["x0"]
        sc["initial"] = {k: x0[3 * i: 3 * i + 3] for i, k in enumerate(("position", "velocity", "attitude", "rates"))}
        sc["duration"] = plan["duration"]
        gs = gains_from_dict({"base": "paper-printed", **plan["gains"]})
        used = self.ctrl[controller].used_gains(gs)
        ident = {"v": CACHE_VERSION, "heli_sym": __version__, "code": _code_hash(), "controller": controller,
                 "gains": used, "helicopter": plan["gains"]["helicopter"], "scenario": sc,
                 "disturbance": plan["disturbance"], "seed": int(seed), "backend": self.backend}
        # the observers' discretisation is a structural option, not in the gain vector: part of the key when
        # it is not the default (so the flights cached before the option existed stay valid)
        if "L1" in used and gs.ftdo.discretization != "explicit-euler":
            ident["ftdo_discretization"] = gs.ftdo.discretization
        key = hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()
        return key, {"controller": controller, "scenario": sc, "gains": plan["gains"],
                     "disturbance": plan["disturbance"], "seed": int(seed), "backend": self.backend}

    def _load(self, key: str) -> dict[str, Any] | None:
        if key in self.memo:
            return self.memo[key]
        if not self.use_cache:
            return None
        path = self.dir / f"{key}.json"
        rec = disk_cache.read_cached_json(path, "cached flight", _is_record, "a flight record", "flying it again")
        if rec is None:  # missing, or damaged: flown again
            return None
        if rec.pop("key", None) != key:  # a checksum says the bytes are whole, not whose flight they are
            note(f"cached flight {path} holds another flight's record: flying it again")
            return None
        self.memo[key] = rec
        self.cached += 1
        return rec

    def _store(self, key: str, rec: dict[str, Any]) -> None:
        self.memo[key] = rec
        self.flown += 1
        if self.use_cache:
            # the record with its own key, then its checksum; a cache that cannot take it only costs speed
            if not disk_cache.write_cached(self.dir / f"{key}.json", (json.dumps({**rec, "key": key}) + "\n").encode()):
                note(f"the flight cache {self.dir} cannot be written: these flights are flown again next time")

    def run(self, specs: dict[str, dict[str, Any]], label: str) -> None:
        """Fly every spec not in the memo or the disk cache."""
        missing = {k: s for k, s in specs.items() if self._load(k) is None}
        client = self._open(len(missing)) if missing else None
        say(f"reproduce: {label}: {counted(len(specs), 'flight')}, {len(specs) - len(missing)} cached, "
            f"{len(missing)} to fly" + (f" ({self.executor if client is not None else 'in-process'})" if missing else ""))
        if not missing:
            return
        # a bar on a terminal, off one the count every few seconds, nothing when progress was turned off
        bar = count_bar("heli-sym reproduce", len(missing), "flights", self._shown(), min_total=0,
                        bar_unit="flight") or _NoBar()
        try:
            if client is None:
                self.in_process += len(missing)
                for k, s in missing.items():
                    self._store(k, fly(s))
                    bar.update(1)
            else:
                from heli_sym.campaign.dispatch import batch_results
                from heli_sym.campaign.runner import batches

                keys, todo = list(missing), list(missing.values())
                n = max(1, len(client.scheduler_info()["workers"]))
                try:
                    for group, outcome in batch_results(client, fly_batch, todo, groups=batches(todo, n),
                                                        key=f"reproduce-{uuid.uuid4().hex[:8]}", workers=n):
                        if isinstance(outcome, Exception):  # a worker that keeps dying
                            s = todo[group[0]]
                            raise SimulationError(
                                f"the {s['controller']} flight of seed {s['seed']} was lost ({type(outcome).__name__}: "
                                f"{str(outcome).splitlines()[0] if str(outcome) else 'no message'}); the flights that "
                                "finished are cached: run the command again to go on") from None
                        for i, rec in zip(group, outcome, strict=True):
                            self._store(keys[i], rec)
                        bar.update(len(group))
                except ClusterLostError as exc:
                    raise ClusterLostError(f"{exc}; the flights that finished are cached: run the command again "
                                           "to go on") from None
        finally:
            bar.close()

    def record(self, key: str) -> dict[str, Any]:
        rec = self._load(key)
        assert rec is not None, "flight not run"  # run() precedes every record()
        return rec


def _is_record(rec: Any) -> bool:
    """Whether ``rec`` has the shape :func:`fly` gives (a cached record can be damaged with its checksum)."""
    if not isinstance(rec, dict) or rec.get("status") not in ("ok", "diverged"):
        return False
    if rec["status"] == "diverged":
        return isinstance(rec.get("message"), str)
    sums, counts = rec.get("sums"), rec.get("counts")
    if not (isinstance(sums, list) and isinstance(counts, list) and sums and len(sums) == len(counts)):
        return False
    number = (int, float)
    return (all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in counts)  # every bin has samples
            and all(isinstance(row, list) and len(row) == 8
                    and all(isinstance(v, number) and not isinstance(v, bool) and 0 <= v < math.inf for v in row)
                    for row in sums))


class _NoBar:
    """No progress: the bar's interface, doing nothing."""

    def update(self, n: int = 1) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""
