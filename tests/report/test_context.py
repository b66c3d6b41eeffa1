"""The report's build context: memoised computations and the background prefetch."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from heli_sym.report.context import Context
from heli_sym.report.sections import codegen as codegen_section


def test_prefetched_value_is_computed_once_in_another_thread_and_taken_by_memo(tmp_path):
    ctx = Context(0, True, tmp_path, False)
    calls, release = [], threading.Event()

    def slow():
        calls.append(threading.current_thread().name)
        release.wait(5)
        return 42

    ctx.prefetch("k", slow)
    ctx.prefetch("k", slow)  # already started: not a second time
    release.set()
    assert ctx.memo("k", lambda: pytest.fail("memo recomputed a prefetched value")) == 42
    assert ctx.memo("k", lambda: 0) == 42
    assert calls == ["heli-sym prefetch"]  # once, in the background thread
    assert "compute.k.background_wall_s" in ctx.timings and "compute.k" in ctx.timings


def test_prefetched_jobs_run_one_at_a_time_in_the_order_queued(tmp_path):
    ctx = Context(0, True, tmp_path, False)
    log, lock = [], threading.Lock()
    running = []

    def job(name):
        def run():
            with lock:
                running.append(name)
                overlap = len(running) > 1
            log.append((name, overlap))
            threading.Event().wait(0.05)
            with lock:
                running.remove(name)
            return name
        return run

    for name in ("a", "b", "c"):
        ctx.prefetch(name, job(name))
    assert ctx.memo("c", lambda: None) == "c"  # waiting for the last waits for all before it
    assert log == [("a", False), ("b", False), ("c", False)]
    assert ctx.memo("a", lambda: None) == "a"


def test_a_prefetched_error_is_re_raised_by_every_memo(tmp_path):
    ctx = Context(0, True, tmp_path, False)
    ctx.prefetch("bad", lambda: 1 / 0)
    for _ in range(2):
        with pytest.raises(ZeroDivisionError):
            ctx.memo("bad", lambda: 1)


def test_codegen_prefetch_only_when_the_section_is_not_cached(tmp_path, monkeypatch):
    started, folders = [], []
    monkeypatch.setattr(Context, "prefetch", lambda self, key, fn: started.append((key, fn)))

    def export_for_check(folder, include_mpc=True):  # the files are written in the calling thread
        folders.append((folder, include_mpc, threading.current_thread() is threading.main_thread()))
        return {"csmc": {"files": {}, "folder": folder}}

    monkeypatch.setattr(codegen_section, "export_for_check", export_for_check)
    monkeypatch.setattr(codegen_section, "check_exports", lambda exported: {"checked": list(exported)})
    monkeypatch.setattr(codegen_section, "mcu_build", lambda: "mcu")
    ctx = Context(0, True, tmp_path, False)
    monkeypatch.setattr(Context, "is_cached", lambda self, name: name == "codegen")
    assert codegen_section.prefetch_codegen(ctx) is False and started == [] and folders == []
    monkeypatch.setattr(Context, "is_cached", lambda self, name: False)
    assert codegen_section.prefetch_codegen(ctx) is True
    assert [k for k, _ in started] == ["codegen-export", "mcu-build"]
    (folder, include_mpc, in_main), = folders
    assert include_mpc is False and in_main  # quick: no NMPC export
    assert Path(folder).is_dir()  # kept for the background make check ...
    assert started[0][1]() == {"checked": ["csmc"]} and started[1][1]() == "mcu"
    assert not Path(folder).exists()  # ... which removes it


def test_a_failing_export_queues_nothing_and_leaves_no_scratch_folder(tmp_path, monkeypatch):
    started, folders = [], []
    monkeypatch.setattr(Context, "prefetch", lambda self, key, fn: started.append(key))
    monkeypatch.setattr(Context, "is_cached", lambda self, name: False)

    def broken(folder, include_mpc=True):
        folders.append(folder)
        raise RuntimeError("export failed")

    monkeypatch.setattr(codegen_section, "export_for_check", broken)
    assert codegen_section.prefetch_codegen(Context(0, True, tmp_path, False)) is False
    assert started == [] and not Path(folders[0]).exists()


def test_is_cached_is_false_without_the_cache(tmp_path):
    assert Context(0, True, tmp_path, False, use_cache=False).is_cached("codegen") is False


def test_a_finished_context_is_freed_and_its_thread_ends(tmp_path):
    import gc
    import weakref

    ctx = Context(0, True, tmp_path, False)
    ctx.prefetch("big", lambda: bytearray(10**6))
    assert len(ctx.memo("big", lambda: None)) == 10**6
    ref = weakref.ref(ctx)
    del ctx
    for _ in range(100):  # the thread ends once the queue is empty
        gc.collect()
        if ref() is None and not [t for t in threading.enumerate() if t.name == "heli-sym prefetch"]:
            break
        threading.Event().wait(0.02)
    assert ref() is None, "the background thread kept the context (and its memoised runs) alive"
    assert not [t for t in threading.enumerate() if t.name == "heli-sym prefetch"]


def test_a_job_raising_a_base_exception_neither_hangs_memo_nor_the_next_job(tmp_path):
    ctx = Context(0, True, tmp_path, False)

    def leave():
        raise SystemExit(3)

    ctx.prefetch("exits", leave)
    ctx.prefetch("after", lambda: "ran")
    done = {}
    t = threading.Thread(target=lambda: done.setdefault("v", ctx.memo("after", lambda: None)), daemon=True)
    t.start()
    t.join(5)
    assert done == {"v": "ran"}  # the queue went on
    with pytest.raises(SystemExit):
        ctx.memo("exits", lambda: None)
