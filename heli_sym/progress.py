"""Progress of long commands on stderr: stage name, count, elapsed time (the one implementation).

On a terminal a tqdm bar shows the current stage; otherwise each event is one
plain line ``<label>: [done/total, elapsed s] <text>``. Off a terminal the lines
start once the work has run for :data:`DELAY_S` seconds (a timer prints the
current stage then), so a command that fails at once still writes only its one
error line, and long work is never silent for more than a few seconds: once they
have started, a stage that writes nothing for :data:`TICK_S` seconds is said again
(with what it waits for, :func:`waiting`), and a :class:`Ticker` counts every
:data:`TICK_S` seconds.  ``quiet`` writes nothing.  A command's ``--quiet`` and ``--progress`` reach the counts
deep in the library (compiles, flights, campaigns) through :data:`SILENT` and :data:`EAGER`.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, TextIO

from heli_sym import interrupts
from heli_sym.errors import one_line

__all__ = ["DELAY_S", "TICK_S", "SILENT", "EAGER", "Progress", "Ticker", "count_bar", "set_stage", "waiting", "note",
           "say", "relay_notes"]

#: Seconds of work before the first plain progress line (a terminal shows its bar at once).
DELAY_S = 2.0
#: Seconds between the plain lines of a :class:`Ticker`.
TICK_S = 5.0
#: No :class:`Ticker` line at all (set by a command's ``--quiet``: the tickers of compiles and flights
#: deep in the library cannot be handed the flag).
SILENT = False
#: Every :class:`Ticker`'s first line at once, and a :func:`count_bar` for any count (set by a command's
#: ``--progress``, which starts its own :class:`Progress` lines at once with ``delay=0``).
EAGER = False


#: The notes :func:`note` has printed in this process (each is printed once).
_NOTED: set[str] = set()
#: Where this process's notes go instead of stderr (:func:`relay_notes`; empty: printed here).
_RELAY: list[Callable[[str], None]] = []
#: One note at a time: a campaign's client also notes what its workers relay, from its event-loop thread.
_NOTE_LOCK = threading.Lock()
#: What each thread waits for (:func:`waiting`), innermost last, by thread id.
_WAITS: dict[int, list[str]] = {}
_WAIT_LOCK = threading.Lock()


@contextmanager
def waiting(what: str) -> Iterator[None]:
    """The calling thread waits for ``what`` in the block: a :class:`Progress` of this thread says so on its ticks.

    A wait inside a stage (the report's simulations waiting for the NMPC solver that its
    background thread compiles) otherwise shows only as the stage's name, again and again.

    Parameters
    ----------
    what : str
        What is waited for, e.g. ``"another thread's compile of mpc_rti_N30, 0.75 MB of C"``.
    """
    me = threading.get_ident()
    with _WAIT_LOCK:
        _WAITS.setdefault(me, []).append(what)
    try:
        yield
    finally:
        with _WAIT_LOCK:
            _WAITS[me].pop()
            if not _WAITS[me]:
                del _WAITS[me]


def _waited_for(thread: int) -> str | None:
    """The innermost :func:`waiting` of ``thread`` (None: it waits for nothing said)."""
    with _WAIT_LOCK:
        waits = _WAITS.get(thread)
        return waits[-1] if waits else None


def note(message: str) -> None:
    """Print a one-line note to stderr once per process (or hand it to the relay :func:`relay_notes` set).

    Parameters
    ----------
    message : str
        The note, printed as ``heli-sym: <message>``; a message already printed is skipped.
    """
    with _NOTE_LOCK:
        if message in _NOTED:
            return
        _NOTED.add(message)
        relay = _RELAY[0] if _RELAY else None
        if relay is None:
            _stderr_line(f"heli-sym: {message}")
    if relay is not None:  # outside the lock: the relay may block briefly
        try:
            relay(message)
        except Exception:  # noqa: BLE001 - a worker shutting down: the note is printed here, not lost
            _stderr_line(f"heli-sym: {message}")


def _stderr_line(line: str) -> None:
    """``line`` on stderr, its control characters escaped (a quoted path's tab or ESC)."""
    print(one_line(line, None), file=sys.stderr)


def relay_notes(send: Callable[[str], None] | None) -> None:
    """Hand this process's notes to ``send`` instead of printing them (None: print them again).

    A campaign's worker sends its notes to the client, which prints each once for the
    whole campaign (:mod:`heli_sym.campaign.quiet`): a full compile cache was said by
    every worker that compiled.

    Parameters
    ----------
    send : callable or None
        Called with each new note's message, once per message and process.
    """
    _RELAY[:] = [send] if send is not None else []


def say(line: str) -> None:
    """Print one progress line of its own on stderr (``reproduce: default: 24 flights, ...``); none under :data:`SILENT`.

    Parameters
    ----------
    line : str
        The line, its control characters escaped (it may quote a path).
    """
    if not SILENT:
        _stderr_line(line)


def _line_text(label: str, done: int, total: int, t0: float, text: str) -> str:
    """One plain progress line: ``<label>: [done/total, elapsed s] <text>``, control characters escaped.

    A stage's text quotes the user's names (``flying csmc on <scenario path>``): a newline or ESC
    in them neither splits the line nor reaches the terminal raw (:func:`heli_sym.errors.one_line`).
    """
    return one_line(f"{label}: [{done}/{total}, {time.perf_counter() - t0:.1f} s] {text}", None) + "\n"


class Progress:
    """Progress of ``total`` stages.

    Use :meth:`start` / :meth:`note` / :meth:`finish` per stage, or call the
    object with each stage's name as it starts (the previous one then counts as
    done); :meth:`close` ends it.  Off a terminal, once its lines have started, a
    stage that writes nothing for :data:`TICK_S` seconds is said again, ``<stage>:
    <last step> ...``, with what the creating thread waits for (:func:`waiting`): a
    section of the report that flies for a minute, or waits for a compile, is not silent.

    Parameters
    ----------
    label : str
        Prefix of every line, e.g. ``"heli-sym report"``.
    total : int
        Number of stages.
    quiet : bool, default False
        Write nothing.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    delay : float, default DELAY_S
        Seconds before the first plain line (0: from the start).
    intro : str, optional
        First plain line (e.g. ``"9 sections to build"``).
    """

    def __init__(self, label: str, total: int, quiet: bool = False, stream: TextIO | None = None,
                 delay: float = DELAY_S, intro: str = "") -> None:
        self.label, self.total, self.quiet, self.intro = label, int(total), bool(quiet), intro
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self.done = 0
        self.stage = ""
        self._called = False
        self._lock = threading.Lock()
        self._live = delay <= 0
        self._timer: threading.Timer | None = None
        self._said = ""  # the last stage or step written (what a tick repeats)
        self._written = self.t0  # when the last line was written
        self._owner = threading.get_ident()  # whose waits the ticks name (:func:`waiting`)
        self._stop = threading.Event()
        self._ticks: threading.Thread | None = None
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.bar: Any = None
        if self.quiet:
            return
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, desc=label, unit="stage", file=self.stream, leave=False,
                            bar_format="{desc}: {n}/{total} [{elapsed}] {postfix}")
        elif self._live:
            if intro:
                self._write(intro)
            self._start_ticks()
        else:
            self._timer = threading.Timer(delay, self._go_live)
            self._timer.daemon = True
            self._timer.start()

    # -- output ------------------------------------------------------------
    def _go_live(self) -> None:
        with self._lock:
            if self._live or self.quiet or self._stop.is_set():  # the timer fired while close() had the lock
                return
            self._live = True
            if self.intro:
                self._write(self.intro)
            if self.stage or not self.intro:
                self._write(f"{self.stage} ..." if self.stage else "working ...", self.stage)
            self._start_ticks()

    def _start_ticks(self) -> None:
        """Start the thread of the ticks (:meth:`_tick`), once."""
        if self._ticks is None and not self._stop.is_set():
            self._ticks = threading.Thread(target=self._tick, name="heli-sym-progress", daemon=True)
            self._ticks.start()

    def _tick(self) -> None:
        """Say the current stage again whenever no line was written for :data:`TICK_S` seconds, until closed."""
        while True:
            with self._lock:
                due = self._written + TICK_S - time.perf_counter()
            if self._stop.wait(max(due, 0.0)):
                return
            with self._lock:
                if self.quiet or self._stop.is_set():
                    return
                if time.perf_counter() - self._written >= TICK_S:
                    said = self._said or "working"
                    if self._said and self.stage and not said.startswith(self.stage):
                        said = f"{self.stage}: {said}"  # a step: 'simulations: compare hover'
                    what = _waited_for(self._owner)
                    self._write(f"{said} ..." + (f" (waiting for {what})" if what else ""))

    def _write(self, text: str, said: str | None = None) -> None:
        """One line; ``said`` (when given) is what the ticks repeat from now on (empty: ``working``)."""
        try:
            self.stream.write(_line_text(self.label, self.done, self.total, self.t0, text))
            self.stream.flush()
        except (ValueError, OSError):  # the stream was closed (or its pipe) under us: progress is best-effort
            self.quiet = True
        self._written = time.perf_counter()
        if said is not None:
            self._said = said

    def _line(self, text: str, said: str) -> None:
        with self._lock:
            if self._live:
                self._write(text, said)

    # -- events ------------------------------------------------------------
    def start(self, stage: str) -> None:
        """A stage starts.

        Parameters
        ----------
        stage : str
        """
        self.stage = stage
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.set_postfix_str(stage)
        else:
            self._line(f"{stage} ...", stage)

    def note(self, message: str) -> None:
        """A step inside the current stage (e.g. ``'tables: seed 3 of 8'``).

        Parameters
        ----------
        message : str
        """
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.set_postfix_str(message)
        else:
            self._line(message, message)

    def finish(self, stage: str, status: str = "done") -> None:
        """A stage has finished with ``status``.

        Parameters
        ----------
        stage : str
        status : str, default "done"
        """
        self.done += 1
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.update(1)
        else:
            self._line(f"{stage} {status}", "")

    def __call__(self, stage: str) -> None:
        """The next stage starts (the previous one, if any, is done); a signal a CasADi call swallowed is raised."""
        interrupts.check()
        if self._called:
            self.finish(self.stage)
        self._called = True
        self.start(stage)

    def close(self, text: str = "", failed: bool = False) -> None:
        """The work ended; ``text`` (optional) is its last line.

        Parameters
        ----------
        text : str, optional
        failed : bool, default False
            The work ended in an error: no line more (the error is the command's last line), no stage
            counted as done.
        """
        if self._timer is not None:
            self._timer.cancel()
        with self._lock:
            self._stop.set()  # no tick after this (a tick being written has the lock)
        if self._ticks is not None and self._ticks is not threading.current_thread():
            self._ticks.join()
        if self._called and self.done < self.total and not failed:
            self.finish(self.stage)
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if text and not (self.quiet or failed):
            self._line(text, "")

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        """:meth:`close`, also when the work raised (then without a last line): no tick outlives the block."""
        self.close(failed=exc_type is not None)


class Ticker:
    """A count of items (runs, flights) as a plain line every :data:`TICK_S` seconds, off a terminal.

    For work that a tqdm bar shows on a terminal: off one, the count would be silent
    until the end.  Each line is ``<label>: [done/total, elapsed s] <unit> done`` (the
    format of :class:`Progress`), from a daemon thread; :meth:`close` stops it.  Use it
    as a context manager.  With :data:`EAGER` the first line is written at once (by the
    caller, so it names ``stage``), with :data:`SILENT` or ``quiet`` none.

    Parameters
    ----------
    label : str
        Prefix of every line, e.g. ``"heli-sym montecarlo"``.
    total : int
        Items to do.
    unit : str, default "items"
        What they are (``"runs"``).
    every : float, optional
        Seconds between lines; default :data:`TICK_S`.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    stage : str, optional
        The first value of :attr:`stage`.
    quiet : bool, default False
        Write nothing.
    delay : float, optional
        Seconds before the first line; default ``every``.  Work that starts with a stage
        of its own (a cluster starting, a warm-up) gives :data:`DELAY_S`, so its stage is
        said within seconds, as a :class:`Progress`'s is.
    """

    def __init__(self, label: str, total: int, unit: str = "items", every: float | None = None,
                 stream: TextIO | None = None, stage: str | None = None, quiet: bool = False,
                 delay: float | None = None) -> None:
        self.label, self.total, self.unit, self.quiet = label, int(total), unit, bool(quiet)
        self.every = float(TICK_S if every is None else every)
        self.delay = self.every if delay is None else float(delay)
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        #: What the lines say after the count; None: ``"<unit> done"`` (set it for a stage before the items).
        self.stage: str | None = stage
        self.t0 = time.perf_counter()
        self._stop = threading.Event()
        if EAGER:
            self._write()
        self._thread = threading.Thread(target=self._run, name="heli-sym-ticker", daemon=True)
        self._thread.start()

    def _write(self) -> None:
        """One line, unless silenced; a closed stream silences the rest (progress is best-effort)."""
        if SILENT or self.quiet:
            return
        try:
            self.stream.write(_line_text(self.label, self.done, self.total, self.t0,
                                         self.stage or f"{self.unit} done"))
            self.stream.flush()
        except (ValueError, OSError):  # the stream was closed under us
            self.quiet = True

    def _run(self) -> None:
        pause = self.delay
        while not self._stop.wait(pause) and not self.quiet:
            self._write()
            pause = self.every

    def update(self, n: int = 1) -> None:
        """``n`` more items are done (in the working thread: a signal a CasADi call swallowed is raised here)."""
        self.done += int(n)
        interrupts.check()

    def close(self) -> None:
        """Stop the lines (none is written after this returns)."""
        self._stop.set()
        self._thread.join()

    def __enter__(self) -> "Ticker":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def count_bar(label: str, total: int, unit: str, progress: bool | None, min_total: int = 4,
              bar_unit: str | None = None, stage: str | None = None, delay: float | None = None) -> Any:
    """A count of ``total`` items as a flight shows it: a :class:`Ticker` off a terminal, a tqdm bar on one.

    Parameters
    ----------
    label : str
        What is counted, e.g. ``"heli-sym simulate hover/mpc"``.
    total : int
        Items to do.
    unit : str
        What they are.
    progress : bool or None
        True: a tqdm bar; False: nothing; None: a bar on a terminal, plain lines every
        :data:`TICK_S` s off one.
    min_total : int, default 4
        Fewer items than this show nothing (they end before a line would), unless :data:`EAGER`.
    bar_unit : str, optional
        The tqdm bar's unit (it shows rates, ``<unit>/s``); default ``unit``.
    stage : str, optional
        The first stage (the work before the items): the :class:`Ticker`'s lines say it, a tqdm
        bar shows it beside the count (:func:`set_stage`).
    delay : float, optional
        Seconds before the :class:`Ticker`'s first line (default: a period, :data:`TICK_S`).

    Returns
    -------
    object or None
        With ``update(n)`` and ``close()``; None when nothing is shown.
    """
    if progress is False or (total < min_total and not EAGER):
        return None
    if progress is None and not sys.stderr.isatty():
        return Ticker(label, total, unit, stage=stage, delay=delay)
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, unit=bar_unit or unit, leave=False, file=sys.stderr)
    if stage:
        set_stage(bar, stage)
    return bar


def set_stage(bar: Any, stage: str | None) -> None:
    """Name the stage the count ``bar`` is in: a :class:`Ticker`'s lines say it, a tqdm bar shows it beside the count.

    Parameters
    ----------
    bar : Ticker, tqdm bar or None
        As :func:`count_bar` gives it (None: nothing is shown).
    stage : str or None
        The stage (``"starting 2 workers"``); None: the items themselves (a Ticker says ``<unit> done``).
    """
    if isinstance(bar, Ticker):
        bar.stage = stage
    elif hasattr(bar, "set_postfix_str"):  # a tqdm bar; None or a caller's True/False: nothing to show
        bar.set_postfix_str(stage or "")
