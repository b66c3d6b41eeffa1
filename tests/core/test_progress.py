"""heli_sym.progress: plain lines off a terminal, and a closed stream never raises from the timer thread."""

from __future__ import annotations

import io
import sys
import threading
import time

from heli_sym.progress import Progress


def test_plain_lines_after_the_delay_and_counts():
    out = io.StringIO()
    bar = Progress("job", 2, stream=out, delay=0, intro="2 stages")
    bar.start("a")
    bar.finish("a")
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("job: [0/2, ") and lines[0].endswith("] 2 stages")
    assert lines[1].endswith("] a ...") and any(ln.startswith("job: [1/2, ") for ln in lines[2:])


def test_a_stage_quoting_a_users_name_stays_one_line_without_raw_control_characters():
    out = io.StringIO()
    bar = Progress("job", 1, stream=out, delay=0)
    bar("flying csmc on /tmp/a\nb\x1b[31m.toml")
    bar.close()
    text = out.getvalue()
    assert "\x1b" not in text and all(ln.startswith("job: [") for ln in text.splitlines())
    assert "/tmp/a\\nb\\x1b[31m.toml ..." in text


def test_a_stream_closed_before_the_delayed_first_line_is_silently_dropped():
    out = io.StringIO()
    errors: list[BaseException] = []
    old = threading.excepthook
    threading.excepthook = lambda args: errors.append(args.exc_value)
    try:
        bar = Progress("job", 3, stream=out, delay=0.05)
        bar.start("stage")
        out.close()  # e.g. the command failed and its stderr was closed before the timer fired
        time.sleep(0.3)
        bar.note("later")  # and later lines too
    finally:
        threading.excepthook = old
    assert errors == [] and bar.quiet is True


def test_a_ticker_writes_the_count_every_period_and_nothing_after_close():
    from heli_sym.progress import Ticker

    out = io.StringIO()
    with Ticker("heli-sym job", 10, "runs", every=0.05, stream=out) as t:
        t.update(3)
        time.sleep(0.3)
        t.update(2)
        time.sleep(0.2)
    n = len(out.getvalue().splitlines())
    time.sleep(0.2)
    lines = out.getvalue().splitlines()
    assert len(lines) == n >= 3  # periodic, and silent once closed
    assert lines[0].startswith("heli-sym job: [3/10, ") and lines[0].endswith(" s] runs done")
    assert lines[-1].startswith("heli-sym job: [5/10, ")


def test_a_ticker_on_a_closed_stream_stops_quietly():
    from heli_sym.progress import Ticker

    out = io.StringIO()
    t = Ticker("job", 1, every=0.02, stream=out)
    out.close()
    time.sleep(0.1)
    t.close()  # the thread ended on its own, without raising
    assert not t._thread.is_alive()


def test_silent_stops_every_ticker_line(monkeypatch):
    """--quiet reaches the tickers deep in the library (compiles, flights) through progress.SILENT."""
    import io
    import time

    from heli_sym import progress

    stream = io.StringIO()
    monkeypatch.setattr(progress, "SILENT", True)
    with progress.Ticker("x", 3, "runs", every=0.01, stream=stream):
        time.sleep(0.1)
    assert stream.getvalue() == ""
    monkeypatch.setattr(progress, "SILENT", False)
    with progress.Ticker("x", 3, "runs", every=0.01, stream=stream):
        time.sleep(0.1)
    assert "x: [0/3, " in stream.getvalue()


def test_a_quiet_command_silences_the_tickers_and_the_next_command_does_not(monkeypatch, tmp_path):
    """--quiet sets progress.SILENT and --progress progress.EAGER for the command alone."""
    from heli_sym import cli, progress

    seen = []
    parser = cli.build_parser()
    for action in parser._actions:
        if hasattr(action, "choices") and action.choices and "bench" in action.choices:
            action.choices["bench"].set_defaults(func=lambda args: seen.append((progress.SILENT, progress.EAGER)) or 0)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    assert cli.main(["bench", "--quiet"]) == 0 and cli.main(["bench", "--progress"]) == 0 and cli.main(["bench"]) == 0
    assert seen == [(True, False), (False, True), (False, False)]
    assert (progress.SILENT, progress.EAGER) == (False, False)


def test_a_quiet_command_does_not_silence_what_runs_after_it(capsys, tmp_path):
    from heli_sym import cli, progress

    assert progress.SILENT is False
    assert cli.main(["verify", "--quiet", "--json", str(tmp_path / "v.json")]) == 0
    assert progress.SILENT is False  # the flag leaked: every later Ticker in the process stayed silent


def test_eager_starts_a_tickers_lines_at_once_naming_its_stage_and_silent_or_quiet_writes_none(monkeypatch):
    """--progress reaches the counts deep in the library (a compile, a flight, a campaign) through progress.EAGER."""
    from heli_sym import progress

    monkeypatch.setattr(progress, "EAGER", True)
    stream = io.StringIO()
    with progress.Ticker("heli-sym x", 3, "runs", every=60, stream=stream, stage="warm-up"):
        pass  # closed long before its first periodic line
    assert stream.getvalue().startswith("heli-sym x: [0/3, 0.0 s] warm-up\n")
    for quiet, silent in ((True, False), (False, True)):
        monkeypatch.setattr(progress, "SILENT", silent)
        stream = io.StringIO()
        with progress.Ticker("heli-sym x", 3, "runs", every=60, stream=stream, quiet=quiet):
            pass
        assert stream.getvalue() == ""
    monkeypatch.setattr(progress, "SILENT", False)
    monkeypatch.setattr(progress, "EAGER", False)
    stream = io.StringIO()
    with progress.Ticker("heli-sym x", 3, "runs", every=60, stream=stream, stage="warm-up"):
        pass
    assert stream.getvalue() == ""  # by default the first line comes after `every` seconds


def test_eager_counts_even_a_short_flight_and_say_is_silenced_by_silent(monkeypatch, capsys):
    from heli_sym import progress

    assert progress.count_bar("heli-sym simulate", 1, "chunks", None) is None  # ends before a line would
    monkeypatch.setattr(progress, "EAGER", True)
    bar = progress.count_bar("heli-sym simulate", 1, "chunks", None, stage="building")
    bar.close()
    assert progress.count_bar("heli-sym simulate", 1, "chunks", False) is None
    assert capsys.readouterr().err == "heli-sym simulate: [0/1, 0.0 s] building\n"
    progress.say("reproduce: default: 2 flights")
    monkeypatch.setattr(progress, "SILENT", True)
    progress.say("reproduce: best: 2 flights")
    assert capsys.readouterr().err == "reproduce: default: 2 flights\n"


def test_the_reproduction_s_own_lines_are_progress_lines_that_quiet_silences(monkeypatch, capsys):
    """'reproduce: <step>: N flights, M cached' is progress: 'reproduce --quiet' left it on stderr."""
    from heli_sym import progress
    from heli_sym.analysis.reproduce_flights import Flights
    from heli_sym.analysis.reproduce_space import load_space

    flights = Flights(load_space(None, quick=True), "casadi", 1, None, False, False)
    flights.run({}, "default")
    assert capsys.readouterr().err == "reproduce: default: 0 flights, 0 cached, 0 to fly\n"
    monkeypatch.setattr(progress, "SILENT", True)
    flights.run({}, "default")
    assert capsys.readouterr().err == ""


def test_a_stage_that_writes_nothing_is_said_again_every_tick_with_what_it_waits_for(monkeypatch, said):
    """report --quick sat 43.5 s on 'compare hover' (the NMPC compile in the background) without a line."""
    from heli_sym import progress

    monkeypatch.setattr(progress, "TICK_S", 0.05)
    out = io.StringIO()
    bar = Progress("heli-sym report", 3, stream=out, delay=0)
    bar.start("simulations")
    bar.note("compare hover")
    assert said(out, "] simulations: compare hover ...\n")  # the step named with its stage
    with progress.waiting("the NMPC compile"):
        assert said(out, "] simulations: compare hover ... (waiting for the NMPC compile)\n")
    bar.finish("simulations")
    bar.close()
    n = len(out.getvalue())
    time.sleep(0.2)
    assert len(out.getvalue()) == n  # no tick once closed
    assert all(ln.startswith("heli-sym report: [") for ln in out.getvalue().splitlines())


def test_waiting_for_a_library_another_thread_compiles_is_said_on_the_ticks(monkeypatch, tmp_path, said):
    """The report's simulations waited on the background queue's NMPC compile in jit's lock, naming nothing."""
    import threading

    from heli_sym import jit, progress

    monkeypatch.setattr(progress, "TICK_S", 0.05)
    so = tmp_path / "f_0123.so"
    lock = threading.Lock()
    monkeypatch.setitem(jit._BUILDING, so, lock)
    monkeypatch.setattr(jit, "entry_state", lambda path: "ok")  # what the other thread built
    out = io.StringIO()
    bar = Progress("heli-sym report", 1, stream=out, delay=0)
    bar.start("simulations")
    seen: list[bool] = []

    def compiling() -> None:  # the background build: done once the wait has been said (or after 10 s)
        seen.append(said(out, "(waiting for another thread's compile of f_0123, 0.002 MB of C)"))
        lock.release()

    lock.acquire()
    other = threading.Thread(target=compiling)
    other.start()
    jit._ensure_built("f_0123", "cc", so, "x" * 2000)  # waits for the other thread, then finds it built
    other.join()
    bar.close()
    assert seen == [True], out.getvalue()


def test_a_block_that_raises_closes_its_progress_without_a_last_line_and_no_tick_outlives_it(monkeypatch):
    """A command that failed without closing its bar kept writing a tick every 5 s (review)."""
    from heli_sym import progress

    monkeypatch.setattr(progress, "TICK_S", 0.02)
    stream = io.StringIO()
    try:
        with Progress("heli-sym test", 2, stream=stream, delay=0) as bar:
            bar("first stage")
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    written = stream.getvalue()
    time.sleep(0.1)
    assert stream.getvalue() == written  # no tick after the block
    assert "first stage" in written and "done" not in written  # the failed stage is not counted as done
    assert bar._ticks is not None and not bar._ticks.is_alive()  # its tick thread ran, and ended with the block


def test_a_failed_close_before_the_first_line_writes_nothing_later():
    """(The timer firing while close() holds the lock is guarded in _go_live; too narrow a race to force here.)"""
    stream = io.StringIO()
    bar = Progress("heli-sym test", 1, stream=stream, delay=0.05)
    bar("a stage")
    bar.close(failed=True)
    time.sleep(0.15)
    assert stream.getvalue() == ""


def test_a_count_bar_on_a_terminal_shows_its_first_stage_beside_the_count(monkeypatch):
    """reproduce's cluster start wrote a Ticker's plain lines on a terminal where a campaign showed a tqdm bar."""
    from heli_sym import progress

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    bar = progress.count_bar("heli-sym reproduce", 3, "flights", True, min_total=0, stage="starting 2 workers")
    try:
        assert not isinstance(bar, progress.Ticker) and bar.postfix == "starting 2 workers"
    finally:
        bar.close()
    off = progress.count_bar("heli-sym reproduce", 3, "flights", None, min_total=0, stage="starting", delay=5.0)
    try:  # off a terminal: a Ticker naming the stage, its first line after the delay
        assert isinstance(off, progress.Ticker) and off.stage == "starting"
    finally:
        off.close()
