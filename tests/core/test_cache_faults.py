"""The compile cache under faults of its file system: full, in the way, shared by processes at once.

A full cache (ENOSPC, EDQUOT) is no compiler fault: the library is built outside it,
the C backend stays C, one line says so.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import casadi as ca
import pytest

from heli_sym import disk_cache, jit, progress
from heli_sym.errors import HeliSymError, OutputError

needs_cc = pytest.mark.needs_cc
ROOT = Path(__file__).resolve().parents[2]


def _tiny(name: str) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * 2 + x[0]])


def _value(fn: ca.Function) -> float:
    return float(fn([0.1, 0.2, 0.3])[1])


EXPECTED = 2 * math.sin(0.2) + 0.1


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh HELI_SYM_CACHE, notes printed again."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("HELI_SYM_CACHE", str(folder))
    monkeypatch.setattr(progress, "_NOTED", set())
    return folder


def _inside(path, folder: Path) -> bool:
    return Path(path).resolve().is_relative_to(folder.resolve())


def _fill_writes(monkeypatch, folder: Path, step: str, code: int) -> None:
    """Make ``step`` of a build fail with ``code`` for files in ``folder`` only (elsewhere it works)."""
    if step == "source":
        real = Path.write_text

        def write_text(self, *args, **kwargs):
            if _inside(self, folder):
                raise OSError(code, os.strerror(code))
            return real(self, *args, **kwargs)

        monkeypatch.setattr(Path, "write_text", write_text)
    elif step == "rename":
        real_replace = os.replace

        def replace(src, dst, *args, **kwargs):
            if _inside(dst, folder):
                raise OSError(code, os.strerror(code))
            return real_replace(src, dst, *args, **kwargs)

        monkeypatch.setattr(jit.os, "replace", replace)
    else:  # the compiler's own output: what ld prints on a full disk (translated outside the C locale), exit 1
        wrapper = folder.parent / "cc-full"
        wrapper.write_text(f"""#!/bin/sh
for a in "$@"; do case "$a" in "{folder}"/*)
  if [ "$LC_ALL" = C ]; then echo "/usr/bin/ld: final link failed: {os.strerror(code)}" >&2
  else echo "/usr/bin/ld: Fehler beim endgültigen Linken: Gerät voll" >&2; fi
  echo "collect2: error: ld returned 1 exit status" >&2; exit 1;; esac; done
exec {jit.find_compiler()} "$@"
""")
        wrapper.chmod(0o755)
        monkeypatch.setenv("CC", str(wrapper))
        monkeypatch.setenv("LC_ALL", "de_DE.UTF-8")  # the user's locale: not the compiler's


@needs_cc
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT])
@pytest.mark.parametrize("step", ["source", "compiler output", "rename"])
def test_a_full_cache_compiles_into_a_temporary_folder_with_one_line(cache, monkeypatch, capsys, step, code):
    """It was a compiler fault (exit 1, "check the compiler (CC)") when the compiler's write hit the full disk."""
    _fill_writes(monkeypatch, cache, step, code)
    name = f"full_cache_{step.replace(' ', '_')}_{code}"
    fn, so = jit.compile_source(name, jit.generate_source(_tiny(name)), fallback=_tiny(name))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "compile cache full" in err[0] and os.strerror(code) in err[0] and "temporary folder" in err[0], err
    assert "check the compiler" not in err[0] and ".build-" not in err[0]  # no compiler fault, no temporary name
    assert jit.backend_of(fn) == "c" and so is not None and not _inside(so, cache)
    assert abs(_value(fn) - EXPECTED) < 1e-12
    assert not list(cache.glob("*.so")) and not list(cache.glob(".build-*"))  # nothing half-written left
    assert not any(name in str(p) for p in jit._FAILED)  # not recorded as a source the compiler rejects


@needs_cc
def test_a_full_cache_and_temporary_folder_fail_the_run_when_there_is_no_fallback(cache, monkeypatch):
    _fill_writes(monkeypatch, cache.parent, "source", errno.ENOSPC)  # the temporary folder is full too
    monkeypatch.setattr(jit, "_uncached_folder", lambda: cache.parent / "private")
    name = "full_cache_no_fallback"
    with pytest.raises(OutputError, match="compile cache full .*No space left on device.*free space") as info:
        jit.compile_source(name, jit.generate_source(_tiny(name)))
    assert info.value.exit_code == 1  # a full disk fails the run, not the command line
    fn = jit.compile_function(_tiny(name))  # with the VM as fallback: the same values, one line
    assert jit.backend_of(fn) == "casadi" and abs(_value(fn) - EXPECTED) < 1e-12


@needs_cc
def test_simulate_on_a_full_cache_stays_on_the_c_backend(tmp_path):
    """The command line: exit 0, backend c, one line on stderr."""
    cache = tmp_path / "cache"
    wrapper = tmp_path / "cc-full"
    wrapper.write_text(f"""#!/bin/sh
for a in "$@"; do case "$a" in "{cache}"/*) echo "cc1: error writing to {cache}/x.s: No space left on device" >&2
  exit 1;; esac; done
exec {jit.find_compiler()} "$@"
""")
    wrapper.chmod(0o755)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HELI_SYM_CACHE": str(cache), "CC": str(wrapper)}
    proc = subprocess.Popen([sys.executable, "-m", "heli_sym", "simulate", "--duration", "0.1", "--backend", "c",
                             "--json", "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "compile cache full" in lines[0] and "Traceback" not in err, err
    assert json.loads(out)["backend"] == "c"
    assert not list(cache.glob("*.so"))
    assert not list(Path(tempfile.gettempdir()).glob(f".build-{proc.pid}-*-uncached-*"))  # removed at exit


@needs_cc
@pytest.mark.parametrize("where", ["the cache", "its parent", "the default cache's parent"])
def test_a_file_where_the_cache_folder_goes_is_named_in_one_line(tmp_path, monkeypatch, capsys, where):
    """``HELI_SYM_CACHE`` naming a file said only "File exists"."""
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    monkeypatch.setattr(progress, "_NOTED", set())
    if where == "the default cache's parent":
        monkeypatch.delenv("HELI_SYM_CACHE", raising=False)
        monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
        named = f"{blocker / 'heli-sym'}: {blocker} is a file, not a folder"
    else:
        cache = blocker if where == "the cache" else blocker / "cache"
        monkeypatch.setenv("HELI_SYM_CACHE", str(cache))
        named = f"HELI_SYM_CACHE={cache}" + (" is" if cache == blocker else f": {blocker} is") + " a file, not a folder"
    fn = jit.compile_function(_tiny(f"file_cache_{len(where)}"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert named in err[0] and "File exists" not in err[0] and "set HELI_SYM_CACHE to a writable folder" in err[0]
    assert jit.backend_of(fn) == "c" and abs(_value(fn) - EXPECTED) < 1e-12
    assert blocker.read_text() == "a file"


def test_a_cache_folder_that_is_a_loop_of_links_is_one_line_naming_the_loop(tmp_path, monkeypatch, capsys):
    """HELI_SYM_CACHE=A with A -> B -> A gave two lines, the second blaming a 'missing' target (fault sweep 5)."""
    a, b = tmp_path / "A", tmp_path / "B"
    a.symlink_to(b)
    b.symlink_to(a)
    monkeypatch.setattr(progress, "_NOTED", set())
    monkeypatch.setenv("HELI_SYM_CACHE", str(a))
    assert disk_cache.read_cached(a / "entry.json") is None  # no line of its own: the folder is named on writing
    fn = jit.compile_function(_tiny("loop_cache"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"HELI_SYM_CACHE={a} is a loop of symbolic links" in err[0], err
    assert jit.backend_of(fn) == "c" and abs(_value(fn) - EXPECTED) < 1e-12


SHARED = """
import sys
from heli_sym import jit, locks
locks.WAIT_NOTE_S = 0.2  # the line early: the compile here is short
import casadi as ca
x = ca.SX.sym("x", 3)
fn = jit.compile_function(ca.Function("shared_tiny", [x], [ca.sin(x) * 2 + x[0]]))
print(jit.backend_of(fn), float(fn([0.1, 0.2, 0.3])[1]))
"""


@pytest.fixture
def shared(tmp_path):
    """``(start, log)``: ``start(**env)`` runs :data:`SHARED` on a fresh cache with a compiler wrapper that logs
    its pid per call and, with ``$CC_GO`` set, compiles once that file exists; what is left running is killed."""
    cache, log, wrapper = tmp_path / "cache", tmp_path / "cc.log", tmp_path / "cc-counting"
    wrapper.write_text(f'''#!/bin/sh
echo $$ >> "{log}"
if [ -n "$CC_GO" ]; then while [ ! -e "$CC_GO" ]; do sleep 0.05; done; fi
exec {jit.find_compiler()} "$@"
''')
    wrapper.chmod(0o755)
    started: list[subprocess.Popen] = []

    def start(**env: str) -> subprocess.Popen:
        full = {**os.environ, "PYTHONPATH": str(ROOT), "HELI_SYM_CACHE": str(cache), "CC": str(wrapper)}
        full.pop("CC_GO", None)
        started.append(subprocess.Popen([sys.executable, "-c", SHARED], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, env={**full, **env}))
        return started[-1]

    yield start, log
    for proc in started:  # a failed test must not leave a process waiting for its go
        proc.kill()
        proc.communicate()
    for pid in (log.read_text().split() if log.exists() else []):  # the wrappers run in sessions of their own
        with contextlib.suppress(ProcessLookupError):
            os.kill(int(pid), signal.SIGKILL)


def _first_call(log: Path, proc: subprocess.Popen) -> str:
    """The pid of the first compiler call ``proc`` makes."""
    while not log.exists() or not log.read_text().split():
        if proc.poll() is not None:
            pytest.fail(f"exit {proc.returncode} before compiling: {proc.communicate()}")
        threading.Event().wait(0.02)
    return log.read_text().split()[0]


WAITING = "heli-sym: waiting for another heli-sym process compiling shared_tiny"


@needs_cc
def test_processes_sharing_an_empty_cache_compile_a_library_once(tmp_path, shared):
    """Each process compiled the same library; now the second waits for the first's lock and loads its build."""
    start, log = shared
    go = tmp_path / "go"
    first = start(CC_GO=str(go))
    _first_call(log, first)  # the first compiles, holding the lock (its compiler waits for the go)
    second = start()
    assert second.stderr.readline().strip() == WAITING  # the second waits, it does not compile
    go.touch()
    outs = [p.communicate(timeout=300) for p in (first, second)]
    assert [p.returncode for p in (first, second)] == [0, 0], outs
    assert len(log.read_text().split()) == 1  # one compile for two processes
    assert outs[0][0] == outs[1][0] and outs[0][0].split()[0] == "c"
    assert outs[0][1] == "" and outs[1][1] == ""  # nothing more than the waiting line
    cache = tmp_path / "cache"
    (so,) = cache.glob("*.so")
    assert sorted(p.name for p in cache.iterdir()) == [so.name, so.name + ".sha256"]  # no lock file left


@needs_cc
def test_a_compiling_process_that_is_killed_blocks_no_other(tmp_path, shared):
    """flock goes with its holder: the waiter compiles the library itself, at once."""
    start, log = shared
    first = start(CC_GO=str(tmp_path / "never"))
    _first_call(log, first)
    second = start()
    assert second.stderr.readline().strip() == WAITING
    first.kill()
    first.communicate(timeout=60)
    out, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    assert out.split()[0] == "c" and abs(float(out.split()[1]) - EXPECTED) < 1e-12
    assert len(log.read_text().split()) == 2  # compiled by the second, once the first was gone
    assert "Traceback" not in err and jit.entry_state(next((tmp_path / "cache").glob("*.so"))) == "ok"


def _wrapper(tmp_path: Path, body: str) -> Path:
    """A CC that runs ``body`` (sh, with $OUT the -o argument and $REAL the real compiler)."""
    w = tmp_path / "cc-wrapper"
    w.write_text(f"""#!/bin/sh
OUT=""; prev=""
for a in "$@"; do [ "$prev" = "-o" ] && OUT="$a"; prev="$a"; done
REAL={jit.find_compiler()}
{body}
""")
    w.chmod(0o755)
    return w


@needs_cc
def test_a_compiler_that_writes_no_library_is_one_line_and_nothing_is_cached(cache, tmp_path, monkeypatch):
    """A CC that exits 0 after writing text as the library gave ~60 lines of chained dlopen tracebacks (sweep 6)."""
    monkeypatch.setenv("CC", str(_wrapper(tmp_path, 'echo "not an elf" > "$OUT"; exit 0')))
    with pytest.raises(jit.CompileError) as err:
        jit.compile_function(_tiny("not_a_library"))
    msg = str(err.value)
    assert "\n" not in msg and "exited 0 but its output is not an ELF library" in msg and "CC" in msg
    assert not list(cache.glob("not_a_library_*"))


@needs_cc
def test_a_compile_that_fails_silently_on_a_nearly_full_disk_is_a_full_cache(cache, tmp_path, monkeypatch, capsys):
    """With its output files on the full file system, cc's 'No space left' was lost: 'check the compiler' (sweep 6)."""
    real_usage = jit.shutil.disk_usage
    monkeypatch.setattr(jit.shutil, "disk_usage", lambda p: real_usage(p)._replace(free=1000)
                        if _inside(p, cache) else real_usage(p))
    monkeypatch.setenv("CC", str(_wrapper(tmp_path, f'case "$OUT" in "{cache}"/*) exit 1;; esac; exec $REAL "$@"')))
    fn = jit.compile_function(_tiny("silent_full"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compile cache full" in err[0] and "check the compiler" not in err[0], err
    assert jit.backend_of(fn) == "c" and abs(_value(fn) - EXPECTED) < 1e-12


@needs_cc
def test_a_cache_folder_removed_during_the_build_compiles_elsewhere(cache, tmp_path, monkeypatch, capsys):
    """rm -rf of the cache while cc ran said 'check the compiler (CC)' and failed every later build (sweep 6)."""
    monkeypatch.setenv("CC", str(_wrapper(tmp_path, f'case "$OUT" in "{cache}"/*) rm -rf "{cache}"; exit 1;; esac; '
                                                    'exec $REAL "$@"')))
    fn = jit.compile_function(_tiny("vanished_cache"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "disappeared during the build" in err[0] and "check the compiler" not in err[0], err
    assert jit.backend_of(fn) == "c" and abs(_value(fn) - EXPECTED) < 1e-12


def test_a_cache_path_with_a_leading_tilde_is_the_home_folder(monkeypatch, tmp_path):
    """HELI_SYM_CACHE="~/x" (quoted, so no shell expanded it) made a folder named '~' in the working directory."""
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("HELI_SYM_CACHE", "~/heli-cache")
    assert jit.cache_dir() == tmp_path / "home" / "heli-cache"


@needs_cc
def test_backend_c_asked_for_by_name_is_an_error_when_no_library_can_be_built(tmp_path, monkeypatch, capsys):
    """With the cache and the temporary folder both unusable, --backend c flew in the VM (fault sweep 6)."""
    from heli_sym.sim import step
    from heli_sym.sim.loop import simulate

    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    monkeypatch.setenv("HELI_SYM_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(progress, "_NOTED", set())
    monkeypatch.setattr(step, "CHUNK_MEMO", {})

    def no_folder():
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(jit, "_uncached_folder", no_folder)
    res = simulate("hover", "csmc", duration=0.05, backend="auto", progress=False)
    assert res.metrics["backend"] == "casadi" and "using the CasADi virtual machine" in capsys.readouterr().err
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    with pytest.raises(HeliSymError, match="backend 'c' was asked for"):
        simulate("hover", "csmc", duration=0.05, backend="c", progress=False)
