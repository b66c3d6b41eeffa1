"""The on-disk cache of report sections: a hit equals a miss, a corrupt entry is rebuilt, a changed input misses."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from heli_sym import disk_cache
from heli_sym.report import build as report
from heli_sym.report import cache


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private section cache (the compile cache stays shared)."""
    where = tmp_path / "section-cache"
    monkeypatch.setattr(cache, "cache_folder", lambda: where)
    return where


def _sections(out: Path) -> dict:
    return json.loads((out / report.JSON_NAME).read_text(encoding="utf-8"))["sections"]


def _section_html(out: Path, sid: str) -> str:
    text = (out / report.HTML_NAME).read_text(encoding="utf-8")
    start = text.index(f'id="sec-{sid}"')
    return text[start:text.index("</section>", start)]


@pytest.mark.slow  # the checks of the default gains: about 10-25 s
def test_a_hit_gives_the_section_of_a_miss_byte_for_byte(folder: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    report.build_report(out_dir=tmp_path / "miss", quick=True, sections=["assumptions"])
    assert "assumptions ok" in capsys.readouterr().err
    entries = sorted(folder.glob("assumptions_*.pkl"))
    assert len(entries) == 1 and entries[0].with_name(entries[0].name + ".sha256").exists()
    report.build_report(out_dir=tmp_path / "hit", quick=True, sections=["assumptions"])
    err = capsys.readouterr().err
    assert "assumptions ok (" in err and ", cached)" in err
    miss, hit = _sections(tmp_path / "miss"), _sections(tmp_path / "hit")
    assert json.dumps(hit, sort_keys=True) == json.dumps(miss, sort_keys=True)
    assert _section_html(tmp_path / "hit", "assumptions") == _section_html(tmp_path / "miss", "assumptions")
    timings = json.loads((tmp_path / "hit" / report.JSON_NAME).read_text())["provenance"]["timings"]
    assert timings.get("section.assumptions.cached") is True


def test_no_cache_neither_reads_nor_writes(folder: Path, tmp_path: Path) -> None:
    report.build_report(out_dir=tmp_path / "r", quick=True, sections=["montecarlo"], quiet=True, cache=False)
    assert not folder.exists() or not any(folder.iterdir())


def test_a_corrupt_entry_is_rebuilt_with_one_line(folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    report.build_report(out_dir=tmp_path / "a", quick=True, sections=["montecarlo"], quiet=True)
    (entry,) = folder.glob("montecarlo_*.pkl")
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 2])  # truncated
    capsys.readouterr()
    report.build_report(out_dir=tmp_path / "b", quick=True, sections=["montecarlo"], quiet=True)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "rebuilding" in ln]
    assert len(lines) == 1 and "fails its checksum" in lines[0] and str(entry) in lines[0]
    assert entry.read_bytes() == good  # rebuilt, and the rebuilt entry is the same
    assert _sections(tmp_path / "b") == _sections(tmp_path / "a")
    entry.with_name(entry.name + ".sha256").unlink()  # a write cut short before its checksum
    report.build_report(out_dir=tmp_path / "c", quick=True, sections=["montecarlo"], quiet=True)
    assert "has no checksum: rebuilding it" in capsys.readouterr().err
    assert _sections(tmp_path / "c") == _sections(tmp_path / "a")


def test_a_changed_input_misses(folder: Path, tmp_path: Path) -> None:
    fp = cache.inputs_fingerprint()
    key = cache.section_key("tables", 0, False)
    assert key == cache.section_key("tables", 0, False, fp)
    assert key != cache.section_key("tables", 1, False)
    assert key != cache.section_key("tables", 0, True)
    assert key != cache.section_key("simulations", 0, False)
    for part, value in (("tree", "0" * 64), ("python", "3.0"), ("libraries", {**fp["libraries"], "numpy": "0"}),
                        ("tools", {**fp["tools"], "cc": "cc: another compiler"})):
        assert cache.section_key("tables", 0, False, {**fp, part: value}) != key, part
    # the tree hash covers every file of the package: an edited template or data file changes it
    pkg = tmp_path / "pkg"
    shutil.copytree(Path(report.__file__).resolve().parents[1], pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))
    from heli_sym import identity

    before = identity.tree_hash(pkg)
    assert before == identity.package_hash() and cache.inputs_fingerprint()["tree"] == before
    toml = pkg / "data" / "paper.toml"
    toml.write_text(toml.read_text() + "\n# edited\n")
    assert identity.tree_hash(pkg) != before


def test_files_written_by_a_section_come_back_on_a_hit(folder: Path, tmp_path: Path) -> None:
    calls = []

    def compute(build: Path) -> dict:
        calls.append(build)
        (build / "figures").mkdir(parents=True, exist_ok=True)
        (build / "figures" / "f.png").write_bytes(b"\x89PNG fake")
        return {"html": "<p>x</p>", "data": {"v": (1.5, 2)}, "errors": []}

    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    res_a, hit_a = cache.cached_section("fake", 0, True, a, lambda: compute(a))
    res_b, hit_b = cache.cached_section("fake", 0, True, b, lambda: compute(b))
    assert (hit_a, hit_b) == (False, True) and calls == [a]
    assert res_b == res_a and (b / "figures" / "f.png").read_bytes() == b"\x89PNG fake"
    # a result with errors is not stored: computed again next time
    err = lambda: {"html": "", "data": {}, "errors": ["boom"]}  # noqa: E731
    assert cache.cached_section("bad", 0, True, a, err) == (err(), False)
    assert not list(folder.glob("bad_*"))


def test_benchmarks_are_cached_with_their_timings(folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from heli_sym.report.context import Context
    from heli_sym.report.sections import codegen

    measured = []

    def fake() -> dict:
        measured.append(1)
        return {"html": "<p>Measured on this machine on 2026-01-01 00:00 UTC</p>", "data": {"ran": True},
                "errors": [], "timings": {"bench.wall_s": 1.0, "bench.result": {"x": 1}}}

    monkeypatch.setattr(codegen, "_measure", fake)
    pages = []
    for run in ("a", "b"):
        ctx = Context(0, False, tmp_path / run, False)
        data: dict = {}
        pages.append((codegen._benchmarks(ctx, data, []), data, ctx.timings))
    assert measured == [1]
    assert pages[1][0] == pages[0][0] and pages[1][1] == pages[0][1]
    assert pages[1][2]["bench.result"] == {"x": 1} and pages[1][2]["bench.cached"] is True
    assert "bench.cached" not in pages[0][2]


def test_old_entries_beyond_keep_are_removed(folder: Path, tmp_path: Path) -> None:
    ok = lambda: {"html": "<p>ok</p>", "data": {"n": 1}, "errors": []}  # noqa: E731
    for seed in range(cache.KEEP + 2):
        cache.cached_section("fake", seed, True, tmp_path, ok)
    assert len(list(folder.glob("fake_*.pkl"))) == cache.KEEP
    assert len(list(folder.glob("fake_*.pkl.sha256"))) == cache.KEEP
    assert cache.cached_section("fake", cache.KEEP + 1, True, tmp_path, ok)[1]  # the newest stays


def _fake(name: str, key: str, files: dict | None = None, **over) -> bytes:
    import pickle

    rec = {"section": name, "key": key, "result": {"html": "<p>x</p>", "data": {"n": 1}, "errors": []},
           "files": files if files is not None else {}}
    rec.update(over)
    return pickle.dumps(rec, protocol=4)


@pytest.mark.parametrize("case", ["other section", "other key", "no result", "escaping file", "absolute file",
                                  "folder name", "empty html", "no data", "empty data"])
def test_a_checksummed_entry_that_is_not_this_sections_is_rebuilt(case, folder: Path, tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture) -> None:
    """Another section's entry copied over this one's name with its checksum was shown in its place."""
    key = cache.section_key("montecarlo", 0, True)
    blob = {"other section": _fake("assumptions", key), "other key": _fake("montecarlo", "0" * 64),
            "no result": _fake("montecarlo", key, result=[1, 2]),
            "escaping file": _fake("montecarlo", key, files={"../../escaped.txt": b"x"}),
            "absolute file": _fake("montecarlo", key, files={str(tmp_path / "abs.txt"): b"x"}),
            "folder name": _fake("montecarlo", key, files={".": b"x"}),
            # a checksum rewritten over an emptied result: 42 of 92 verdicts shown, exit 0 (fault sweep 7b)
            "empty html": _fake("montecarlo", key, result={"html": " ", "data": {"n": 1}, "errors": []}),
            "no data": _fake("montecarlo", key, result={"html": "<p>x</p>", "data": None, "errors": []}),
            "empty data": _fake("montecarlo", key, result={"html": "<p>x</p>", "data": {}, "errors": []})}[case]
    path = cache.entry_path("montecarlo", 0, True)
    path.parent.mkdir(parents=True)
    assert disk_cache.write_cached(path, blob)
    calls = []
    build = tmp_path / "build"
    build.mkdir()
    result, hit = cache.cached_section("montecarlo", 0, True, build, lambda: calls.append(1) or
                                       {"html": "<p>fresh</p>", "data": {"n": 2}, "errors": []})
    assert not hit and calls == [1] and result["html"] == "<p>fresh</p>"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rebuilding it" in err
    assert not (tmp_path / "escaped.txt").exists() and not (tmp_path / "abs.txt").exists()
    # the entry written instead is this section's and is a hit next time
    result, hit = cache.cached_section("montecarlo", 0, True, build, lambda: {"html": "", "data": {}, "errors": []})
    assert hit and result["html"] == "<p>fresh</p>"
