"""The report's build context: memoised computations and the background prefetch."""

from __future__ import annotations

import threading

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
    assert calls == ["heli-sym prefetch k"]
    assert "compute.k.background_wall_s" in ctx.timings and "compute.k" in ctx.timings


def test_a_prefetched_error_is_re_raised_by_every_memo(tmp_path):
    ctx = Context(0, True, tmp_path, False)
    ctx.prefetch("bad", lambda: 1 / 0)
    for _ in range(2):
        with pytest.raises(ZeroDivisionError):
            ctx.memo("bad", lambda: 1)


def test_codegen_prefetch_only_when_the_section_is_not_cached(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(Context, "prefetch", lambda self, key, fn: started.append(key))
    ctx = Context(0, True, tmp_path, False)
    monkeypatch.setattr(Context, "is_cached", lambda self, name: name == "codegen")
    assert codegen_section.prefetch_codegen(ctx) is False and started == []
    monkeypatch.setattr(Context, "is_cached", lambda self, name: False)
    assert codegen_section.prefetch_codegen(ctx) is True
    assert started == ["codegen-export", "mcu-build"]


def test_is_cached_is_false_without_the_cache(tmp_path):
    assert Context(0, True, tmp_path, False, use_cache=False).is_cached("codegen") is False
