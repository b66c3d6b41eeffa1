"""Ctrl-C and SIGTERM that a CasADi call swallows or garbles still stop the command (fault sweep 7a)."""

from __future__ import annotations

import signal
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from heli_sym import interrupts


def _swallowing(signum: int):
    """What SWIG's overload resolution does with a handler's exception: catches it and goes on."""
    def work() -> int:
        try:
            signal.raise_signal(signum)
        except BaseException:  # noqa: BLE001 - the swallowing being modelled
            pass
        return 0
    return work


def _garbling(signum: int):
    """... or reports it as a wrong-arguments error."""
    def work() -> int:
        try:
            signal.raise_signal(signum)
        except BaseException:  # noqa: BLE001
            raise NotImplementedError("Wrong number or type of arguments for function 'new_DM'") from None
        return 0
    return work


@pytest.mark.parametrize("signum,exc", [(signal.SIGTERM, interrupts.Terminated), (signal.SIGINT, KeyboardInterrupt)])
@pytest.mark.parametrize("model", [_swallowing, _garbling])
def test_a_lost_or_garbled_signal_still_ends_the_work(signum, exc, model):
    with pytest.raises(exc):
        interrupts.run(model(signum))
    assert interrupts.pending() is None  # nothing left over for the next command of the process
    assert interrupts.run(lambda: 7) == 7


def test_without_a_signal_errors_and_results_are_untouched():
    with pytest.raises(ValueError, match="mine"):
        interrupts.run(lambda: (_ for _ in ()).throw(ValueError("mine")))
    interrupts.check()  # nothing pending outside a command: no-op


def test_the_command_line_reports_a_swallowed_sigterm_as_terminated(monkeypatch, capsys):
    from heli_sym import cli

    parser = cli.build_parser()
    real = parser.parse_known_args

    def parse(argv):
        args, extra = real(argv)
        args.func = lambda a: _garbling(signal.SIGTERM)()
        return args, extra

    monkeypatch.setattr(cli, "build_parser", lambda: type("P", (), {"parse_known_args": staticmethod(parse),
                                                                    "_actions": parser._actions})())
    assert cli.main(["verify", "--quiet"]) == 143
    err = capsys.readouterr().err
    assert err.strip() == "heli-sym: terminated" and "Traceback" not in err


def test_a_flight_stops_at_its_next_chunk_after_a_swallowed_signal():
    from heli_sym.sim.loop import simulate

    def fly() -> None:
        _swallowing(signal.SIGINT)()
        simulate("hover", duration=3.0, backend="casadi", progress=False)  # 3 chunks: stopped after the first

    with pytest.raises(KeyboardInterrupt):
        interrupts.run(fly)


def test_a_real_casadi_call_interrupted_ends_as_the_signal():
    """The handler fires inside SWIG calls (SX additions, DM from numpy); the command always ends as the signal."""
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 3)

    def work() -> None:
        signal.setitimer(signal.ITIMER_REAL, 0.002)
        try:
            for _ in range(10000):  # ~0.5 s, 250 times the timer's 2 ms: a swallowed signal runs it to the end
                _ = x + y
                ca.DM(np.eye(3))
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)

    previous = signal.signal(signal.SIGALRM, lambda s, f: signal.raise_signal(signal.SIGTERM))
    try:
        for _ in range(5):
            with pytest.raises(interrupts.Terminated):
                interrupts.run(work)
    finally:
        signal.signal(signal.SIGALRM, previous)


def test_a_ctrl_c_during_the_imports_is_one_line():
    code = ("import builtins, sys\n"
            "real = builtins.__import__\n"
            "def imp(name, *a, **k):\n"
            "    if name == 'heli_sym.cli':\n"
            "        raise KeyboardInterrupt\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = imp\n"
            "from heli_sym.entry import main\n"
            "sys.exit(main())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130 and proc.stderr == "heli-sym: interrupted\n", proc.stderr


def test_a_sigterm_during_the_imports_is_one_line_and_143():
    """Python's default action killed the process without its line (a parent saw -15) (fault sweep 13)."""
    code = ("import builtins, os, signal, sys, time\n"
            "real = builtins.__import__\n"
            "def imp(name, *a, **k):\n"
            "    if name == 'heli_sym.cli':\n"
            "        os.kill(os.getpid(), signal.SIGTERM)\n"
            "        time.sleep(5)\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = imp\n"
            "from heli_sym.entry import main\n"
            "sys.exit(main())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 143 and proc.stderr == "heli-sym: terminated\n", (proc.returncode, proc.stderr)


def test_only_the_first_signal_raises_a_second_is_recorded():
    """A second Ctrl-C raised again could land in the rollback of the first one's unwinding (review)."""
    seen = []

    def work() -> None:
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            seen.append("first")
            signal.raise_signal(signal.SIGINT)  # the cleanup goes on: recorded, not raised
            seen.append("cleanup done")
            raise

    with pytest.raises(KeyboardInterrupt):
        interrupts.run(work)
    assert seen == ["first", "cleanup done"]


def test_a_deferred_signal_noted_then_delivered_still_raises():
    """A deferral (the Dask cluster's start) notes the signal and delivers it after: it must still raise."""
    def work() -> None:
        interrupts.note(signal.SIGTERM)
        signal.raise_signal(signal.SIGTERM)

    with pytest.raises(interrupts.Terminated):
        interrupts.run(work)
