"""Compiled closed loops shipped to campaign workers by content hash (in-process, no cluster)."""

from __future__ import annotations

import pytest

from heli_sym import jit, progress
from heli_sym.campaign import tasks
from heli_sym.params import load_gains
from heli_sym.sim import step
from heli_sym.sim.scenario import load_scenario

pytestmark = pytest.mark.skipif(jit.find_compiler() is None, reason="needs a C compiler")


def _spec(**extra):
    sc = load_scenario("hover").with_duration(1.0)
    return {"controller": "csmc", "scenario": sc.to_dict(), "gains": load_gains("default"), "disturbance": None,
            "seed": 0, "backend": "c", "build_key": "csmc", "row": {"controller": "csmc", "run": 0, "seed": 0},
            **extra}


def test_a_shipped_chunk_loads_without_rebuilding_into_an_empty_cache(tmp_path, monkeypatch):
    first = tasks.warm_task(_spec(return_artefact=True))
    art = first["artefact"]
    assert first["error"] is None and len(art["sha256"]) == 64 and art["file"].endswith(".so")
    assert isinstance(art["data"], bytes) and art["data"]

    # a fresh worker: nothing in the memo, an empty disk cache, and building would fail
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    monkeypatch.setattr(step, "ARTEFACTS", {})
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))

    def no_build(*args, **kwargs):
        raise AssertionError("the closed-loop graph was rebuilt")

    monkeypatch.setattr(step, "closed_loop_step", no_build)
    rec = tasks.warm_task(_spec(artefact=art))
    assert rec["error"] is None and rec["built"] == 1 and rec["shipped"] is True
    assert (tmp_path / art["file"]).read_bytes() == art["data"]
    meta = {k: v for k, v in art.items() if k != "data"}
    row = tasks.run_task(_spec(artefact=meta))
    assert row["status"] == "ok" and row["rms_error_x"] > 0


def test_a_library_that_does_not_match_its_hash_is_not_loaded(tmp_path, monkeypatch):
    art = tasks.warm_task(_spec(return_artefact=True))["artefact"]
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    sc = load_scenario("hover").with_duration(1.0)
    ctrl, terms, chunk = tasks.chunk_args(_spec(), sc)
    bad = {**art, "sha256": "0" * 64}
    assert step.load_chunk_artefact(ctrl, sc, terms, chunk, bad) is False
    assert not (tmp_path / art["file"]).exists()  # nothing written for bytes that do not match
    assert step.load_chunk_artefact(ctrl, sc, terms, chunk, {**art, "file": "../evil.so"}) is False
    assert step.load_chunk_artefact(ctrl, sc, terms, chunk, art) is True


def test_an_artefact_of_other_disturbance_parts_is_not_loaded(monkeypatch):
    art = tasks.warm_task(_spec(return_artefact=True))["artefact"]  # built for ("delta", "wind")
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    sc = load_scenario("hover").with_duration(1.0)
    ctrl, terms, chunk = tasks.chunk_args(_spec(), sc)
    assert terms == ("delta", "wind")
    assert step.load_chunk_artefact(ctrl, sc, ("delta",), chunk, art) is False  # a gust-free run of the same key
    assert step.load_chunk_artefact(ctrl, sc, terms, chunk, art) is True


def test_a_fresh_worker_neither_derives_the_model_nor_builds_a_graph(tmp_path, monkeypatch):
    from heli_sym.model import derivation

    first = tasks.warm_task(_spec(return_artefact=True))
    art = first["artefact"]
    assert art["terms"]["file"] == derivation.terms_cache_path(load_gains("default").helicopter).name

    # a fresh process on a host without this disk cache: empty memos, empty cache, deriving or building fails
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    monkeypatch.setattr(step, "ARTEFACTS", {})
    monkeypatch.setattr(tasks, "_SCENARIOS", {})
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    derivation.derive_terms.cache_clear()
    monkeypatch.setattr(derivation, "_derive", lambda params: pytest.fail("the model was derived on the worker"))
    monkeypatch.setattr(step, "closed_loop_step", lambda *a, **k: pytest.fail("the graph was rebuilt"))
    try:
        rec = tasks.warm_task(_spec(artefact=art))
        assert rec["error"] is None and rec["shipped"] is True and rec["derived"] is False
        row = tasks.run_task(_spec(artefact={k: v for k, v in art.items() if k not in ("data", "terms")}))
        assert row["status"] == "ok" and row["cache_hit"] is True and row["rms_error_x"] > 0
    finally:
        derivation.derive_terms.cache_clear()  # no terms of the private cache left in the memo


def test_a_chunk_built_outside_an_unusable_cache_is_shipped_from_where_it_was_built(tmp_path, monkeypatch):
    """Built in the process's temporary folder (the cache a file): the warm-up still ships its bytes."""
    blocker = tmp_path / "cache"
    blocker.write_text("not a folder")
    monkeypatch.setenv("HELI_SYM_CACHE", str(blocker))
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    monkeypatch.setattr(step, "ARTEFACTS", {})
    monkeypatch.setattr(progress, "_NOTED", set())
    rec = tasks.warm_task(_spec(return_artefact=True))
    assert rec["error"] is None, rec["error"]
    art = rec["artefact"]
    assert isinstance(art["data"], bytes) and art["data"][:4] == b"\x7fELF" and "path" not in art
