"""The build context of the report: its inputs and the computations several sections share.

Every section function receives one :class:`Context`.  Its computations
(derivation, ``verify`` of a gain set, the comparison of a scenario, a
disturbance-free run) are memoised, errors too, so a failing stage fails each
section that needs it with the same message; :func:`error_message` gives that
message.
"""

from __future__ import annotations

import collections
import threading
import time
from pathlib import Path
from typing import Any, Callable

from heli_sym.report.constants import DURATIONS, QUICK_DURATIONS

__all__ = ["Context", "FIG_DIR", "error_message"]

#: Folder of the figures, in the build folder and in the report folder.
FIG_DIR = "figures"


def error_message(exc: BaseException) -> str:
    """One line naming the error (missing modules read 'not available: <module> missing').

    Parameters
    ----------
    exc : BaseException

    Returns
    -------
    str
    """
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        return f"not available: {exc.name} missing"
    if isinstance(exc, ImportError):
        return f"not available: {exc}"
    text = " ".join(str(exc).split()) or "(no message)"
    return f"{type(exc).__name__}: {text}"


class _JobQueue:
    """Jobs run one after the other, in the order put, in one daemon thread that ends when none is left.

    The thread holds the queue only (not the :class:`Context`), so a finished build's
    context, and its memoised runs, can be freed; a job's error, of any kind, is kept in
    the job for :meth:`Context.memo` and its ``done`` event is always set.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._jobs: collections.deque[dict[str, Any]] = collections.deque()
        self._running = False

    def put(self, job: dict[str, Any]) -> None:
        """Queue ``job`` (``{"fn", "done"}``); start the thread when none runs."""
        with self._lock:
            self._jobs.append(job)
            if self._running:
                return
            self._running = True
        threading.Thread(target=self._work, name="heli-sym prefetch", daemon=True).start()

    def _work(self) -> None:
        while True:
            with self._lock:
                if not self._jobs:
                    self._running = False
                    return
                job = self._jobs.popleft()
            t0 = time.perf_counter()
            try:
                job["value"] = job["fn"]()
            except BaseException as exc:  # noqa: BLE001 - any kind: re-raised by memo in the main thread
                job["error"] = exc
            finally:
                job["wall_s"] = time.perf_counter() - t0
                job["done"].set()


class Context:
    """Inputs of the build and the computations several sections share (memoised, errors too).

    Parameters
    ----------
    seed : int
        Seed of the disturbance realisation of every run.
    quick : bool
        Short runs (:data:`~heli_sym.report.constants.QUICK_DURATIONS`).
    build_dir : Path
        The temporary folder the report is built in.
    progress : bool
        Whether the runs show progress bars.
    use_cache : bool, default True
        Whether :meth:`persist` reads and writes the on-disk section cache.
    """

    def __init__(self, seed: int, quick: bool, build_dir: Path, progress: bool, use_cache: bool = True) -> None:
        self.use_cache = bool(use_cache)
        self.seed = int(seed)
        self.quick = bool(quick)
        self.build_dir = build_dir
        self.progress = progress
        self.durations = dict(QUICK_DURATIONS if quick else DURATIONS)
        self.sections: dict[str, dict[str, Any]] = {}
        self.timings: dict[str, Any] = {}
        self._memo: dict[Any, Any] = {}
        self._started: dict[Any, dict[str, Any]] = {}
        self._background = _JobQueue()
        self.provenance: dict[str, Any] = {}
        self.reporter: Callable[[str], None] | None = None

    def report(self, message: str) -> None:
        """Pass a progress message (a stage and its count) to the build's progress lines, if any.

        Parameters
        ----------
        message : str
        """
        if self.reporter is not None:
            self.reporter(message)

    @property
    def fig_dir(self) -> Path:
        """The folder the figures are written to (inside the build folder)."""
        return self.build_dir / FIG_DIR

    def is_cached(self, name: str) -> bool:
        """Whether :meth:`persist` ``(name, ...)`` will be a hit (its entry is there and whole).

        Parameters
        ----------
        name : str
            The section id (or the name of the cached part of a section).

        Returns
        -------
        bool
        """
        from heli_sym import jit
        from heli_sym.report.cache import entry_path

        return self.use_cache and jit.entry_state(entry_path(name, self.seed, self.quick)) == "ok"

    def prefetch(self, key: Any, fn: Callable[[], Any]) -> None:
        """Queue ``fn()`` for the build's background thread; :meth:`memo` of the same ``key`` waits for it.

        For work that waits on other processes (the C compiler, ``make``), so it overlaps
        the sections run before the one that needs it.  The queued jobs run one after
        the other, in the order queued, in one thread: with the main thread that keeps
        a 2-core machine busy without a third job slowing both.  ``fn`` must not report
        progress or touch the build folder.  The thread is a daemon: an interrupted build
        does not wait for it.

        Parameters
        ----------
        key : hashable
            The :meth:`memo` key of the value.
        fn : callable
            Computes it.
        """
        if key in self._memo or key in self._started:
            return
        job = {"fn": fn, "done": threading.Event()}
        self._started[key] = job
        self._background.put(job)

    def memo(self, key: Any, fn: Callable[[], Any]) -> Any:
        """``fn()`` computed once per ``key``; its wall time goes to ``timings``, an error is re-raised each time.

        Parameters
        ----------
        key : hashable
            A string or a tuple of strings.
        fn : callable
            Computes the value.

        Returns
        -------
        object
        """
        if key not in self._memo:
            label = " ".join(key) if isinstance(key, tuple) else str(key)
            name = f"compute.{key if isinstance(key, str) else '.'.join(map(str, key))}"
            t0 = time.perf_counter()
            if key in self._started:  # queued in the background by prefetch: wait for it
                box = self._started.pop(key)
                self.report(f"{label} (waiting for the background job)")
                box["done"].wait()
                self._memo[key] = ("error", box["error"]) if "error" in box else ("ok", box["value"])
                self.timings[f"{name}.background_wall_s"] = box["wall_s"]
            else:
                self.report(label)
                try:
                    self._memo[key] = ("ok", fn())
                except Exception as exc:  # noqa: BLE001 - remembered, re-raised to every user
                    self._memo[key] = ("error", exc)
            self.timings[name] = time.perf_counter() - t0
        kind, value = self._memo[key]
        if kind == "error":
            raise value
        return value

    def persist(self, name: str, fn: Callable[[], dict[str, Any]]) -> tuple[dict[str, Any], bool]:
        """A section result ``fn()`` cached on disk by the content hash of its inputs (:mod:`heli_sym.report.cache`).

        Parameters
        ----------
        name : str
            The section id (or the name of the cached part of a section).
        fn : callable
            Computes ``{"html", "data", "errors"}``; the files it writes into the build folder are cached too.

        Returns
        -------
        tuple
            (result, whether it came from the cache).
        """
        from heli_sym.report.cache import cached_section

        return cached_section(name, self.seed, self.quick, self.build_dir, fn, self.use_cache)

    def derivation(self) -> Any:
        """The derivation (:func:`heli_sym.verify.claims.derive`)."""
        def run() -> Any:
            from heli_sym.verify.claims import derive

            return derive()
        return self.memo("derivation", run)

    def verify(self, gains: str) -> dict[str, Any]:
        """Every check of a gain set (:func:`heli_sym.verify.run.verify`)."""
        def run() -> Any:
            from heli_sym.verify.run import verify

            return verify(gains)
        return self.memo(("verify", gains), run)

    def comparison(self, scenario: str) -> tuple[dict[str, Any], dict[str, Any]]:
        """(compare result, {controller: SimulationResult}) of a scenario at the report's duration."""
        def run() -> Any:
            from heli_sym.analysis.compare import compare

            return compare(scenario=scenario, controllers=None, gains="default", seed=self.seed,
                           duration=self.durations[scenario], backend="auto", return_results=True,
                           progress=self.progress)
        return self.memo(("compare", scenario), run)

    def disturbance_free(self, scenario: str) -> Any:
        """The CSMC run of a scenario without disturbance, at the report's duration."""
        def run() -> Any:
            from heli_sym.sim.loop import simulate

            return simulate(scenario, "csmc", gains="default", disturbance="none", seed=self.seed,
                            duration=self.durations[scenario], backend="auto", progress=self.progress)
        return self.memo(("nodist", scenario), run)
