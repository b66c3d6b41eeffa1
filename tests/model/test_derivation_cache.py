"""The disk cache of heli_sym.model.derivation.derive_terms (serialised CasADi Functions, checksummed)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from heli_sym import disk_cache, jit, progress
from heli_sym.model import derivation
from heli_sym.model.derivation import TERM_FUNCTIONS, derive_terms, terms_cache_path
from heli_sym.params import HelicopterParams

P = HelicopterParams()
fresh_terms = derive_terms.__wrapped__  # past the per-process memo: what a new process does


@pytest.fixture(scope="module")
def derived(private_cache):
    """One derivation into an empty cache (the entry it writes), and the same terms loaded back."""
    first = fresh_terms(P)
    return first, fresh_terms(P)


def _inputs(fn, rng):
    return [rng.uniform(-1.2, 1.2, fn.size_in(i)) + (5.0 if fn.name_in(i) == "T_m" else 0.0)
            for i in range(fn.n_in())]


def test_a_cache_hit_is_numerically_identical_to_a_fresh_derivation(derived):
    first, again = derived
    assert first.source == "derived" and again.source == "cache"
    rng = np.random.default_rng(7)
    for name in TERM_FUNCTIONS:
        a, b = getattr(first, name), getattr(again, name)
        assert b.is_a("SXFunction") and a.name_in() == b.name_in() and a.name_out() == b.name_out()
        for _ in range(20):
            args = _inputs(a, rng)
            assert np.array_equal(np.array(a(*args)), np.array(b(*args))), name
        assert jit.generate_source(a) == jit.generate_source(b), name  # the same C: compiled caches still hit


def test_cached_terms_derive_their_symbolic_pieces_on_first_use(derived):
    _, again = derived
    assert again._pieces is None
    assert {"ext", "Ls", "Lpsi", "K_full"} <= set(again.pieces)


@pytest.mark.parametrize("damage", ["bytes", "checksum", "not_a_derivation"])
def test_a_corrupt_entry_is_rebuilt_with_one_line(derived, damage, monkeypatch, capsys):
    path = terms_cache_path(P)
    good = path.read_bytes()
    if damage == "bytes":
        path.write_bytes(good[: len(good) // 2])
    elif damage == "checksum":
        disk_cache.checksum_path(path).write_text("0" * 64 + "\n")
    else:  # a trusted file that is not a derivation of this format
        assert disk_cache.write_cached(path, b'{"format": "something else"}')
    monkeypatch.setattr(progress, "_NOTED", set())
    terms = fresh_terms(P)
    err = capsys.readouterr().err.strip().splitlines()
    assert terms.source == "derived"
    assert len(err) == 1 and str(path) in err[0] and "rebuilding" in err[0]
    assert path.read_bytes() == good and jit.entry_state(path) == "ok"  # the entry is whole again
    assert fresh_terms(P).source == "cache"


def test_a_changed_input_misses(derived, tmp_path, monkeypatch):
    path = terms_cache_path(P)
    assert terms_cache_path(HelicopterParams(m=9.0)) != path
    # the source of a module that builds the terms changed: another entry
    for name in ("derivation.py", "plant.py"):
        shutil.copy(derivation.__file__.replace("derivation.py", name), tmp_path / name)
    monkeypatch.setattr(derivation, "__file__", str(tmp_path / "derivation.py"))
    assert terms_cache_path(P) == path  # same source, same entry
    with open(tmp_path / "plant.py", "a") as fh:
        fh.write("\n# changed\n")
    changed = terms_cache_path(P)
    assert changed != path
    with monkeypatch.context() as m:  # another CasADi: another entry
        m.setattr(derivation.ca, "__version__", "0.0.0")
        assert terms_cache_path(P) not in (path, changed)
    monkeypatch.setattr(derivation, "__file__", str(tmp_path / "none" / "derivation.py"))
    assert derivation.derive_terms.__wrapped__(P).source == "derived"  # unreadable source: no cache, still derives


def test_shipped_terms_are_installed_only_under_this_process_key(derived, tmp_path, monkeypatch):
    shipped = derivation.export_terms(P)
    assert shipped["file"] == terms_cache_path(P).name and isinstance(shipped["data"], bytes)
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path))
    assert derivation.import_terms(P, {**shipped, "file": "derived_terms_other.json"}) is False
    assert derivation.import_terms(P, {**shipped, "data": b"junk"}) is False
    assert not terms_cache_path(P).exists()
    assert derivation.import_terms(P, shipped) is True
    monkeypatch.setattr(derivation, "_derive", lambda params: pytest.fail("derived although shipped"))
    assert fresh_terms(P).source == "cache"


# --------------------------------------------------------------------------- the sympy closed forms
fresh_forms = derivation.sympy_forms.__wrapped__


def test_sympy_forms_hit_equals_miss_and_rebuilds_a_corrupt_entry(private_cache, monkeypatch, capsys):
    import sympy as sp

    first = fresh_forms(P)  # derived into the empty private cache
    path = derivation.forms_cache_path()
    assert jit.entry_state(path) == "ok"
    again = fresh_forms(P)
    assert set(again) == set(first)
    for k in first:
        if k != "ext":
            assert sp.srepr(again[k]) == sp.srepr(first[k]), k
    # the rebuilt extended system is a working one: the same Lie derivative of psi
    assert sp.simplify(again["ext"].lie(sp.Matrix([again["ext"].X[8]]))[0] - first["Lpsi"][1][0]) == 0
    good = path.read_bytes()
    for damage in ("bytes", "not_forms"):
        if damage == "bytes":
            path.write_bytes(good[:100])
        else:  # trusted bytes that do not unpickle to forms
            assert disk_cache.write_cached(path, b"not a pickle")
        monkeypatch.setattr(progress, "_NOTED", set())
        capsys.readouterr()
        rebuilt = fresh_forms(P)
        err = [ln for ln in capsys.readouterr().err.splitlines() if "rebuilding" in ln]
        assert len(err) == 1 and str(path) in err[0], damage
        assert sp.srepr(rebuilt["decoupling_det"]) == sp.srepr(first["decoupling_det"])
        assert jit.entry_state(path) == "ok"  # whole again (pickle bytes vary with hash seeds; the forms do not)
        assert sp.srepr(fresh_forms(P)["K"]) == sp.srepr(first["K"])


def test_sympy_forms_key_follows_the_sympy_version_and_the_builders(monkeypatch, tmp_path):
    import sympy as sp

    path = derivation.forms_cache_path()
    monkeypatch.setattr(sp, "__version__", sp.__version__ + ".post1")
    assert derivation.forms_cache_path() != path
    monkeypatch.undo()
    for name in ("derivation.py", "plant.py"):
        shutil.copy(derivation.__file__.replace("derivation.py", name), tmp_path / name)
    monkeypatch.setattr(derivation, "__file__", str(tmp_path / "derivation.py"))
    assert derivation.forms_cache_path() == path
    (tmp_path / "plant.py").write_text((tmp_path / "plant.py").read_text() + "\n# changed\n")
    assert derivation.forms_cache_path() != path
