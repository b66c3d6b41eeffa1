"""A process killed mid-work: SIGTERM unwinds the command; what a killed build leaves is swept on the next one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import casadi as ca
import pytest

from heli_sym import disk_cache, fileio, jit


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _old(*folders):
    """Make ``folders`` look untouched for longer than the sweep waits."""
    past = time.time() - fileio.STALE_AFTER_S - 60
    for d in folders:
        os.utime(d, (past, past))


def test_sweep_removes_only_the_old_folders_of_dead_processes_of_this_host(tmp_path):
    host = fileio.host_digest()
    dead = tmp_path / f".build-{_dead_pid()}-{host}-abc"
    dead_write = tmp_path / f".write-{_dead_pid()}-{host}-xyz"
    dead_recent = tmp_path / f".build-{_dead_pid()}-{host}-new"  # may be a live build of another PID namespace
    mine = tmp_path / f".build-{os.getpid()}-{host}-def"
    parent = tmp_path / f".build-{os.getppid()}-{host}-ghi"  # alive
    elsewhere = tmp_path / f".build-{_dead_pid()}-{'0' * 8 if host != '0' * 8 else '1' * 8}-jkl"  # another host
    huge_pid = tmp_path / f".build-{'9' * 10}-{host}-big"  # no such process can exist: not ours to judge, kept
    other = tmp_path / ".build-notapid"
    folders = (dead, dead_write, dead_recent, mine, parent, elsewhere, huge_pid, other)
    for d in folders:
        d.mkdir()
        (d / "half.c").write_text("int x;")
    _old(*(d for d in folders if d is not dead_recent))
    removed = fileio.sweep_stale(tmp_path)
    assert sorted(removed) == sorted([dead, dead_write])
    assert not dead.exists() and not dead_write.exists()
    assert all(d.exists() for d in folders if d not in (dead, dead_write))
    assert fileio.sweep_stale(tmp_path / "missing") == []  # no folder: nothing to do, no error


def test_a_write_sweeps_its_own_folder(tmp_path):
    sub = tmp_path / "report"
    sub.mkdir()
    stale = sub / f".write-{_dead_pid()}-{fileio.host_digest()}-left"
    stale.mkdir()
    _old(stale)
    assert disk_cache.write_cached(sub / "entry.json", b"{}")
    assert not stale.exists() and (sub / "entry.json").read_bytes() == b"{}"


@pytest.mark.needs_cc
def test_a_build_sweeps_what_a_killed_build_left(tmp_path, monkeypatch):
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    stale = tmp_path / f".build-{_dead_pid()}-{fileio.host_digest()}-left"
    stale.mkdir()
    (stale / "csmc_step.c").write_text("/* half a build */")
    _old(stale)
    x = ca.SX.sym("x")
    jit.compile_function(ca.Function("swept_sq", [x], [x * x]))
    assert not stale.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".build-", ".write-"))]  # its own is gone too


def test_sigterm_ends_a_command_with_one_line_and_143(tmp_path):
    env = dict(os.environ, HELI_SYM_CACHE=str(tmp_path / "cache"))
    # a 1200 s flight on the VM runs for about 10 s after a start of 1-3 s; the handler is in place after ~1 s
    proc = subprocess.Popen([sys.executable, "-m", "heli_sym", "simulate", "--scenario", "maneuver",
                             "--duration", "1200", "--backend", "casadi"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        time.sleep(4.0)
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143
    assert err.strip().splitlines()[-1] == "heli-sym: terminated"
    assert "Traceback" not in err


@pytest.mark.needs_cc
def test_a_rejected_source_is_compiled_once_per_process(tmp_path, monkeypatch):
    """A build queued ahead of its use (the report's NMPC solver) that fails is not run again by the use."""
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    runs = []
    real = jit.run_compiler

    def counting(*args, **kwargs):
        runs.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(jit, "run_compiler", counting)
    src = "this is not C;\n"
    for _ in range(3):
        with pytest.raises(jit.CompileError, match=r"compiling broken with \S+ failed \(exit 1\): broken\.c:1:1: error"):
            jit.build_source("broken", src)
    assert len(runs) == 1
    with pytest.raises(jit.CompileError):  # the loading path too
        jit.compile_source("broken", src)
    assert len(runs) == 1
    jit.build_source("fine", "int fine_value = 1;\n")  # another source compiles as usual
    assert len(runs) == 2


def test_an_output_folder_is_swept_of_a_killed_write_s_temporary_file(tmp_path):
    """A SIGKILL between staging and rename left .<name>.<random>.tmp in the output folder for good."""
    host = fileio.host_digest()
    dead = tmp_path / f".hover_csmc.npz.{_dead_pid()}-{host}.k2j3h4.tmp"
    dead_old = tmp_path / f".hover_csmc.npz.{_dead_pid()}-{host}.9f8e7d6c-old.tmp"  # a set-aside copy
    live = tmp_path / f".hover_csmc.json.{os.getpid()}-{host}.a1b2c3.tmp"
    mine = tmp_path / ".notes.tmp"  # not a heli-sym name: the user's
    for f in (dead, dead_old, live, mine):
        f.write_bytes(b"half")
    _old(dead, dead_old, live, mine)
    fileio.atomic_write_set({tmp_path / "hover_csmc.npz": b"new"})
    assert not dead.exists() and not dead_old.exists() and live.exists() and mine.exists()
    assert (tmp_path / "hover_csmc.npz").read_bytes() == b"new"
    name = fileio._temp_file_prefix(tmp_path / "x.json")
    assert name.startswith(f".x.json.{os.getpid()}-{host}.")  # what a write now stages under
