"""heli_sym.jit: the compiled path is the library loaded from the .so, and the probe says so."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from heli_sym import disk_cache, jit


def _square() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("jit_probe_square", [x], [x * x + 1])


def test_a_casadi_function_is_the_vm():
    f = _square()
    assert jit.backend_of(f) == "casadi"
    assert jit.backend_of(f.map(4)) == "casadi"


@pytest.mark.needs_cc
def test_compile_function_returns_the_loaded_library(private_cache):
    f = _square()
    compiled = jit.compile_function(f)
    assert compiled.class_name() == "External" and jit.backend_of(compiled) == "c"
    so = jit.library_path(f)[0]
    assert so.parent == private_cache and so.is_file() and so.stat().st_size > 0
    x = np.array([1.0, -2.0, 0.5])
    assert np.array_equal(np.array(compiled(x)).ravel(), x * x + 1)
    assert compiled.name_in() == f.name_in() and compiled.size_out(0) == f.size_out(0)


@pytest.mark.needs_cc
def test_build_source_compiles_once_for_threads_asking_together(private_cache, monkeypatch):
    import threading

    x = ca.SX.sym("x", 2)
    f = ca.Function("jit_probe_threads", [x], [3 * x])
    src = jit.generate_source(f)
    builds, real_build, gate = [], jit._build, threading.Event()

    def slow_build(name, compiler, so, source):
        builds.append(name)
        gate.wait(5)  # the second thread asks while this build runs
        real_build(name, compiler, so, source)

    monkeypatch.setattr(jit, "_build", slow_build)
    out = {}
    first = threading.Thread(target=lambda: out.setdefault("so", jit.build_source(f.name(), src)))
    first.start()
    while not builds:
        threading.Event().wait(0.01)
    second = threading.Thread(target=lambda: out.setdefault("fn", jit.compile_source(f.name(), src)[0]))
    second.start()
    threading.Event().wait(0.1)
    assert "fn" not in out  # waiting for the first build, not compiling a second copy
    gate.set()
    first.join(10)
    second.join(10)
    assert builds == ["jit_probe_threads"]
    assert out["so"].parent == private_cache and jit.entry_state(out["so"]) == "ok"
    assert np.array_equal(np.array(out["fn"](np.array([1.0, 2.0]))).ravel(), [3.0, 6.0])


def test_build_source_without_a_compiler_is_one_error(monkeypatch):
    monkeypatch.setattr(jit, "find_compiler", lambda: None)
    with pytest.raises(jit.HeliSymError, match="no C compiler found"):
        jit.build_source("f", "int x;")


@pytest.mark.needs_cc
@pytest.mark.parametrize("where", ["main thread", "other thread"])
def test_a_long_build_says_so_every_few_seconds_from_the_main_thread(private_cache, monkeypatch, capsys, where,
                                                                     tmp_path):
    """A slow compiler: lines name the build while it lasts (main thread only: other threads' work shows its own)."""
    import shutil
    import threading

    from heli_sym import progress

    slow = tmp_path / "slowcc"
    slow.write_text(f"#!/bin/sh\nsleep 0.5\nexec {shutil.which(jit.find_compiler())} \"$@\"\n")
    slow.chmod(0o755)
    monkeypatch.setattr(progress, "TICK_S", 0.1)
    x = ca.SX.sym("x", 2)
    f = ca.Function(f"jit_probe_slow_{where[0]}", [x], [5 * x])
    src = jit.generate_source(f)
    if where == "main thread":
        jit.build_source(f.name(), src, compiler=str(slow))
    else:
        th = threading.Thread(target=jit.build_source, args=(f.name(), src), kwargs={"compiler": str(slow)})
        th.start()
        th.join(30)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if f.name() in ln]
    if where == "main thread":
        assert len(lines) >= 2 and all("compiling" in ln and "with slowcc" in ln for ln in lines), lines
        assert lines[0].startswith("heli-sym: [0/1, ") and "MB of C" in lines[0]
    else:
        assert lines == []
    assert jit.entry_state(jit.source_library_path(f.name(), src, str(slow))) == "ok"


@pytest.mark.needs_cc
def test_a_compiler_that_hangs_is_given_up_in_one_line(private_cache, monkeypatch, tmp_path):
    """A compiler that never returns: killed after its time, one CompileError, nothing cached."""
    import time

    hang = tmp_path / "hangcc"
    hang.write_text("#!/bin/sh\nexec sleep 60\n")
    hang.chmod(0o755)
    from heli_sym import compiler

    monkeypatch.setattr(compiler, "COMPILE_TIMEOUT_S", 0.5)
    monkeypatch.setattr(compiler, "COMPILE_TIMEOUT_S_PER_MB", 0.0)
    x = ca.SX.sym("x", 2)
    f = ca.Function("jit_probe_hang", [x], [7 * x])
    src = jit.generate_source(f)
    t0 = time.monotonic()
    with pytest.raises(jit.CompileError, match=r"compiling jit_probe_hang: the compiler did not finish in 0.5 s"):
        jit.build_source(f.name(), src, compiler=str(hang))
    assert time.monotonic() - t0 < 30  # not the compiler's 60 s
    assert [p.name for p in private_cache.iterdir() if "jit_probe_hang" in p.name or p.name.startswith(".build")] == []


def test_an_interrupted_compile_stops_the_compiler_and_its_children_and_its_files_stay_in_the_build(
        private_cache, tmp_path):
    """The compiler's whole process group gets SIGTERM (gcc's cc1 outlived a SIGKILL of the driver alone)."""
    if not Path("/proc/self/stat").exists():
        pytest.skip("reads process states from /proc")
    import os
    import signal
    import threading
    import time

    log = tmp_path / "log"
    fake = tmp_path / "fakecc"
    # a driver that starts a child (cc1's stand-in) which it does not stop itself
    fake.write_text(f"#!/bin/sh\nsleep 60 &\necho \"tmp=$TMPDIR child=$!\" >> {log}\n"
                    f"trap 'echo TERM >> {log}; exit 143' TERM\nwait\n")
    fake.chmod(0o755)
    x = ca.SX.sym("x", 2)
    f = ca.Function("jit_probe_interrupt", [x], [9 * x])
    src = jit.generate_source(f)

    def interrupt_when_started() -> None:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and "child=" not in (log.read_text() if log.exists() else ""):
            time.sleep(0.02)
        time.sleep(0.2)  # the trap is set
        os.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C to this process only

    threading.Thread(target=interrupt_when_started, daemon=True).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        jit.build_source(f.name(), src, compiler=str(fake))
    assert time.monotonic() - t0 < 20
    first, *rest = log.read_text().splitlines()
    assert rest == ["TERM"]  # asked to stop, not killed
    tmp, child = (kv.split("=", 1)[1] for kv in first.split())
    assert Path(tmp).parent == private_cache and Path(tmp).name.startswith(".build-") and not Path(tmp).exists()


    def running(pid: int) -> bool:  # a zombie (dead, not yet reaped by whoever adopted it) is not running
        try:
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except (OSError, IndexError):
            return False

    deadline = time.monotonic() + 5
    while running(int(child)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not running(int(child))  # the child was stopped with its group


def test_a_compiler_wrapper_that_leaves_a_child_behind_is_not_waited_for(tmp_path):
    """The compile is over when the compiler exits: a background child holding the output open is not the build."""
    import subprocess

    from heli_sym.compiler import run_compiler

    marker = "61.2345"  # a sleep no other process runs
    try:
        # with pipes, the wait lasted until the child's exit (61 s): past the 20 s bound, a CompileError
        res = run_compiler(["sh", "-c", f"(sleep {marker} &) ; echo compiled; echo note >&2"], "compiling x", 20.0,
                           str(tmp_path))
    finally:
        subprocess.run(["pkill", "-f", f"sleep {marker}"], capture_output=True)
    assert (res.returncode, res.stdout, res.stderr) == (0, "compiled\n", "note\n")


_PROBE = """
import casadi as ca, numpy as np
from heli_sym import jit
x = ca.SX.sym("x", 3)
f = jit.compile_function(ca.Function("jit_probe_truncated", [x], [x * x + 1]))
print(jit.backend_of(f), float(f(np.array([2.0, 0.0, 0.0]))[0]))
"""


@pytest.mark.needs_cc
@pytest.mark.parametrize("cut", [1000, 0.6, 64])
def test_a_truncated_library_with_a_matching_checksum_is_rebuilt_not_loaded(tmp_path, cut):
    """A .so cut short whose .sha256 was rewritten passed the checksum, and dlopen ended the process with SIGBUS."""
    import hashlib
    import os
    import subprocess
    import sys

    env = {**os.environ, "HELI_SYM_CACHE": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0 and first.stdout.split() == ["c", "5.0"], first.stderr
    (so,) = [p for p in tmp_path.glob("jit_probe_truncated_*.so")]
    data = so.read_bytes()
    assert jit.library_problem(data) == "ok"
    keep = data[: int(len(data) * cut) if isinstance(cut, float) else cut]
    assert jit.library_problem(keep) != "ok"
    so.write_bytes(keep)
    disk_cache.checksum_path(so).write_text(hashlib.sha256(keep).hexdigest() + "\n")
    assert jit.entry_state(so).startswith("is a truncated ELF library")
    again = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and again.stdout.split() == ["c", "5.0"], (again.returncode, again.stderr)
    assert "is a truncated ELF library" in again.stderr and "rebuilding it" in again.stderr
    assert jit.entry_state(so) == "ok"


def test_library_problem_reads_the_elf_tables_and_leaves_other_formats_to_dlopen(monkeypatch):
    assert jit.library_problem(b"\x7fELF\x02\x01" + b"\0" * 10).startswith("is a truncated ELF library")
    monkeypatch.setattr(jit.sys, "platform", "linux")
    assert jit.library_problem(b"garbage") == "is not an ELF library"
    monkeypatch.setattr(jit.sys, "platform", "darwin")
    assert jit.library_problem(b"\xcf\xfa\xed\xfe...") == "ok"


@pytest.mark.needs_cc
def test_the_benchmarks_compile_timer_runs_the_compiler_like_every_build(monkeypatch):
    """mpc_bench ran the compiler with subprocess.run: no time bound, no progress, its own error text."""
    from heli_sym import compiler
    from heli_sym.analysis import mpc_bench

    calls = []
    real = compiler.run_compiler
    monkeypatch.setattr(mpc_bench, "run_compiler", lambda *a, **k: calls.append(a) or real(*a, **k))
    x = ca.SX.sym("x", 3)
    rec = mpc_bench.compile_cpu_seconds(ca.Function("timed_probe", [x], [ca.sin(x) + 1]))
    assert len(calls) == 1 and calls[0][2] > 0 and rec["cpu_s"] >= 0 and rec["source_bytes"] > 0


@pytest.mark.needs_cc
def test_the_compile_line_says_cached_only_when_the_library_is_kept(monkeypatch, tmp_path):
    """A cache that cannot take the library: its build line said '(cached for next time)' all the same."""
    from heli_sym import compiler

    said = []
    real = compiler.run_compiler

    def record(cmd, what, timeout, tmpdir):
        said.append(what)
        return real(cmd, what, timeout, tmpdir)

    monkeypatch.setattr(jit, "run_compiler", record)
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("HELI_SYM_CACHE", str(blocked))  # unusable: built in this process's temporary folder
    x = ca.SX.sym("x", 2)
    fn, where = jit.compile_to_library(ca.Function("jit_probe_not_kept", [x], [3 * x]))
    assert jit.backend_of(fn) == "c" and where is not None and not str(where).startswith(str(blocked))
    assert len(said) == 1 and said[0].endswith("(not kept: the cache cannot take it)"), said
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path / "cache"))
    jit.compile_to_library(ca.Function("jit_probe_kept", [x], [4 * x]))
    assert len(said) == 2 and said[1].endswith("(cached for next time)"), said
