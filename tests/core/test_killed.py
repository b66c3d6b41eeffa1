"""A process killed mid-work: SIGTERM unwinds the command; what a killed build leaves is swept on the next one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import casadi as ca
import pytest

from heli_sym import jit


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_sweep_removes_only_the_folders_of_dead_processes_of_this_host(tmp_path):
    host = jit._host_digest()
    dead = tmp_path / f".build-{_dead_pid()}-{host}-abc"
    dead_write = tmp_path / f".write-{_dead_pid()}-{host}-xyz"
    mine = tmp_path / f".build-{os.getpid()}-{host}-def"
    parent = tmp_path / f".build-{os.getppid()}-{host}-ghi"  # alive
    elsewhere = tmp_path / f".build-{_dead_pid()}-{'0' * 8 if host != '0' * 8 else '1' * 8}-jkl"  # another host
    other = tmp_path / ".build-notapid"
    for d in (dead, dead_write, mine, parent, elsewhere, other):
        d.mkdir()
        (d / "half.c").write_text("int x;")
    removed = jit.sweep_stale(tmp_path)
    assert sorted(removed) == sorted([dead, dead_write])
    assert not dead.exists() and not dead_write.exists()
    assert mine.exists() and parent.exists() and elsewhere.exists() and other.exists()
    assert jit.sweep_stale(tmp_path / "missing") == []  # no folder: nothing to do, no error


@pytest.mark.needs_cc
def test_a_build_sweeps_what_a_killed_build_left(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    stale = tmp_path / f".build-{_dead_pid()}-{jit._host_digest()}-left"
    stale.mkdir()
    (stale / "csmc_step.c").write_text("/* half a build */")
    x = ca.SX.sym("x")
    jit.compile_function(ca.Function("swept_sq", [x], [x * x]))
    assert not stale.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".build-", ".write-"))]  # its own is gone too


def test_sigterm_ends_a_command_with_one_line_and_143(tmp_path):
    env = dict(os.environ, HELI_SYM_CACHE=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "heli_sym", "simulate", "--scenario", "maneuver",
                             "--duration", "3000", "--backend", "casadi"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(8.0)  # imports, the model and the VM chunk built: the 3000 s flight is under way (minutes on the VM)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert err.strip().splitlines()[-1] == "heli-sym: terminated"
    assert "Traceback" not in err
