"""The verification report: structure, self-containment, JSON/HTML agreement, robustness, atomicity.

The quick report is built once (through the CLI) and shared by the tests; the
robustness tests build small subsets of the sections.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

from heli_sym import cli
from heli_sym.conventions import REPORT_MARKER
from heli_sym.errors import ConfigError, HeliSymError
from heli_sym.report import build as report
from heli_sym.report.markup import slug, verdict_badge

pytestmark = pytest.mark.slow  # the full report / NMPC export: tens of seconds

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "param", "source", "track",
        "wbr"}


class _Structure(HTMLParser):
    """Checks that every non-void element is closed in order; collects ids, hrefs and srcs."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.ids: list[str] = []
        self.refs: list[tuple[str, str]] = []
        self.tags: dict[str, int] = {}

    def handle_starttag(self, tag: str, attrs: list) -> None:
        self.tags[tag] = self.tags.get(tag, 0) + 1
        for k, v in attrs:
            if k == "id":
                self.ids.append(v)
            if k in ("href", "src"):
                self.refs.append((k, v or ""))
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag: str, attrs: list) -> None:
        self.tags[tag] = self.tags.get(tag, 0) + 1
        for k, v in attrs:
            if k == "id":
                self.ids.append(v)

    def handle_endtag(self, tag: str) -> None:
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            if tag in self.stack:
                while self.stack and self.stack.pop() != tag:
                    pass
            return
        self.stack.pop()


def _parse(text: str) -> _Structure:
    p = _Structure()
    p.feed(text)
    p.close()
    return p


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("report") / "reports"
    # every section computed here (the section cache has its own tests): a cache entry left by an earlier
    # run of the same sources would otherwise stand in for the computation these tests check
    rc = cli.main(["report", "--quick", "--quiet", "--no-cache", "--out", str(out)])
    html_text = (out / report.HTML_NAME).read_text(encoding="utf-8")
    data = json.loads((out / report.JSON_NAME).read_text(encoding="utf-8"))
    return {"out": out, "rc": rc, "html": html_text, "json": data, "parsed": _parse(html_text)}


# --------------------------------------------------------------------------
# structure and self-containment
# --------------------------------------------------------------------------
def test_the_quick_report_succeeds_with_every_section(built: dict) -> None:
    assert built["rc"] == 0
    assert built["json"]["totals"]["n_section_errors"] == 0 and built["json"]["totals"]["n_fail"] == 0
    assert set(built["json"]["sections"]) == {sid for sid, _, _ in report.SECTIONS}
    for sid, sec in built["json"]["sections"].items():
        assert sec["status"] == "ok" and sec["errors"] == [], (sid, sec["errors"])


def test_html_parses_with_balanced_tags(built: dict) -> None:
    p = built["parsed"]
    assert not p.errors, p.errors[:5]
    assert p.stack == [], f"unclosed: {p.stack[:10]}"
    for tag in ("html", "head", "body", "main", "nav", "section", "table"):
        assert p.tags.get(tag, 0) >= 1, tag
    assert len(p.ids) == len(set(p.ids)), "duplicate ids"


def test_every_section_is_present_with_its_anchor(built: dict) -> None:
    p = built["parsed"]
    for sid, title, _ in report.SECTIONS:
        assert f"sec-{sid}" in p.ids, sid
        assert ("href", f"#sec-{sid}") in p.refs, sid
        assert built["json"]["sections"][sid]["title"] == title
    # every internal link points at an element of the page
    for kind, ref in p.refs:
        if kind == "href" and ref.startswith("#"):
            assert ref[1:] in p.ids, ref


def test_a_link_named_section_n_lands_in_section_n(built: dict) -> None:
    html_text = built["html"]
    starts = [(m.start(), m.group(1)) for m in re.finditer(r'<section class="report" id="sec-([a-z_]+)"', html_text)]
    numbers = {sid: i + 1 for i, (sid, _, _) in enumerate(report.SECTIONS)}
    links = re.findall(r'<a href="#([^"]+)">section (\d+)</a>', html_text)
    assert links  # the conditions section points at the corrections
    for target, n in links:
        at = html_text.index(f'id="{target}"')
        home = [sid for pos, sid in starts if pos <= at][-1]
        assert numbers[home] == int(n), (target, n, home)


def test_header_names_the_paper_and_tables_show_its_values_as_printed(built: dict) -> None:
    from heli_sym.conventions import PAPER_TABLE1, PAPER_TABLE2, PAPER_TITLE

    assert PAPER_TITLE in built["html"]
    tables = built["html"][built["html"].index('id="sec-tables"'):built["html"].index('id="sec-montecarlo"')]
    for paper in (PAPER_TABLE1, PAPER_TABLE2):
        for row in paper.values():
            for v in row.values():
                assert f"<td>{v!r}</td>" in tables or f">{v!r}<" in tables, v  # 1.2816, not 1.282


def test_every_figure_is_embedded_and_written(built: dict, png_size) -> None:
    assert built["json"]["sections"]["simulations"]["status"] == "ok"
    figs = built["json"]["sections"]["simulations"]["data"]["figures"]
    # the counterparts of Figures 3-12, each once
    assert sorted(int(re.match(r"fig(\d+)_", f["name"]).group(1)) for f in figs) == list(range(3, 13))
    study_figs = built["json"]["sections"]["tables"]["data"].get("reproduction_figures", [])
    n_disc = int((built["out"] / "figures" / "discretization.png").is_file())
    text = built["html"]
    # Figures 3-12, the reproduction study's two and the discretisation study's one, each embedded once
    assert text.count("data:image/png") + text.count("<svg") == len(figs) + len(study_figs) + n_disc
    assert len(study_figs) == 2 and n_disc == 1
    scales = []
    for f in figs:
        w, h = png_size(built["out"] / f["png"])  # decodes, not blank
        svg = (built["out"] / f["svg"]).read_text(encoding="utf-8")
        sw, sh = (float(v) for v in re.search(r'<svg[^>]*width="([\d.]+)pt" height="([\d.]+)pt"', svg).groups())
        # the PNG is the SVG's figure (same size in inches) rendered at least 300 px on a side
        assert min(w, h) >= 300 and abs(w / sw - h / sh) <= 2 / sh, (f["name"], (w, h), (sw, sh))
        scales.append(w / sw)
    assert max(scales) - min(scales) <= 0.01 * min(scales), scales  # one resolution for every figure


def test_every_png_of_the_report_has_its_svg_beside_it(built: dict) -> None:
    folder = built["out"] / "figures"
    pngs = sorted(p.stem for p in folder.glob("*.png"))
    assert len(pngs) >= 13 and pngs == sorted(p.stem for p in folder.glob("*.svg"))
    for stem in pngs:
        text = (folder / f"{stem}.svg").read_text(encoding="utf-8")
        assert text.lstrip().startswith("<?xml") and "<svg" in text and "<dc:date>" not in text, stem
        assert f"figures/{stem}.svg" in built["html"], stem  # the caption names the SVG


def test_no_external_references(built: dict) -> None:
    text = built["html"]
    for kind, ref in built["parsed"].refs:
        assert not re.match(r"\s*(https?:)?//", ref), (kind, ref)
    assert "<script" not in text.lower()
    assert "<link" not in text.lower()
    assert not re.search(r"@import|url\(\s*['\"]?\s*(https?:)?//", text)


# --------------------------------------------------------------------------
# JSON and HTML say the same
# --------------------------------------------------------------------------
def test_summary_counts_are_the_counts_of_the_verdict_list(built: dict) -> None:
    verdicts, summary = built["json"]["verdicts"], built["json"]["summary"]
    assert set(summary) == {"paper", "heli-sym"}
    for kind, statuses in report.STATUSES.items():
        assert set(summary[kind]) == set(statuses)
        for st in statuses:
            n = sum(v["kind"] == kind and v["status"] == st for v in verdicts)
            assert summary[kind][st] == n, (kind, st)
            # the HTML summary shows the same number
            assert re.search(rf'id="count-{kind}-{st}">.*?<strong>{n}</strong>', built["html"]), (kind, st)
    assert built["json"]["totals"]["n_fail"] == summary["heli-sym"]["fail"]
    assert built["json"]["totals"]["n_findings"] == summary["paper"]["fails"]
    assert summary["paper"]["fails"] > 0  # the paper's findings are there, and not counted as heli-sym failures


def test_every_verdict_has_the_one_shape_and_a_row(built: dict) -> None:
    verdicts = built["json"]["verdicts"]
    ids = set(built["parsed"].ids)
    assert len({v["id"] for v in verdicts}) == len(verdicts)
    assert {v["id"] for v in verdicts} >= {"claim.eq2.Pi", "proof.eq38.lambda", "gains_printed", "reference", "ftdo",
                                           "tracking", "chattering", "table1", "table2", "run:maneuver.csmc"}
    for v in verdicts:
        assert set(v) == {"id", "kind", "status", "title", "detail", "evidence"}, v
        assert v["status"] in report.STATUSES[v["kind"]], v
        assert f'id="summary-{slug(v["id"])}" data-kind="{v["kind"]}" data-status="{v["status"]}"' in built["html"]
        assert v["evidence"].startswith("#") and v["evidence"][1:] in ids, v


def test_paper_findings_and_heli_sym_failures_look_different() -> None:
    paper, mine = verdict_badge("paper", "fails"), verdict_badge("heli-sym", "fail")
    cls = re.compile(r'class="vb ([\w-]+)"')
    assert cls.search(paper).group(1) != cls.search(mine).group(1)
    icon = re.compile(r'class="icon"[^>]*>([^<]+)<')
    assert icon.search(paper).group(1) != icon.search(mine).group(1)


def test_derive_json_gives_the_report_statuses(built: dict, tmp_path: Path) -> None:
    path = tmp_path / "claims.json"
    assert cli.main(["derive", "--check", "--json", str(path)]) == 0
    claims = json.loads(path.read_text(encoding="utf-8"))["claims"]
    in_report = {v["id"]: v["status"] for v in built["json"]["verdicts"]}
    assert claims and {c["id"] for c in claims} <= set(in_report)
    for c in claims:
        assert c["status"] == in_report[c["id"]], c["id"]
    assert any(c["status"] == "fails" for c in claims)


def test_verdicts_are_computed_from_the_section_data(built: dict) -> None:
    sections = built["json"]["sections"]
    assert report.compute_verdicts(sections, quick=True) == built["json"]["verdicts"]
    edited = json.loads(json.dumps(sections))
    for c in edited["derivations"]["data"]["claims"]:
        c["status"] = "pass"
        c.get("data", {}).pop("claim_status", None)
    by_id = {v["id"]: v["status"] for v in report.compute_verdicts(edited, quick=True)}
    assert all(by_id[c["id"]] == "holds" for c in edited["derivations"]["data"]["claims"])
    failed = json.loads(json.dumps(sections))
    for c in failed["derivations"]["data"]["claims"]:
        if c["id"] == "claim.eq6.f_p":
            c["status"] = "fail"
    assert {v["id"]: v["status"] for v in report.compute_verdicts(failed, quick=True)}["claim.eq6.f_p"] == "fails"


def test_printed_gain_findings_are_not_heli_sym_failures(built: dict) -> None:
    by_id = {v["id"]: v for v in built["json"]["verdicts"]}
    assert by_id["gains_printed"]["kind"] == "paper" and by_id["gains_printed"]["status"] == "fails"
    assert not any(v["id"].startswith("paper-printed:") and v["kind"] == "heli-sym" for v in by_id.values())


def test_math_is_mathml_and_no_latex_is_visible(built: dict) -> None:
    text = built["html"]
    assert text.count("<math") > 50
    for needle in ("\\begin{", "\\frac", "\\left", "\\dot{", "$$", 'class="math-error"'):
        assert needle not in text, needle
    assert built["parsed"].tags.get("details", 0) >= 7  # the derivation pages are folded


def test_tables_have_ratios_seed_statistics_and_findings_with_causes(built: dict) -> None:
    tab = built["json"]["sections"]["tables"]["data"]
    st = tab["seeds"]["table1"]
    assert st["n_seeds"] == 3 and len(tab["seeds"]["seeds"]) == 3
    for col in ("x", "y", "z", "psi"):
        assert sum(st["first"][col].values()) == 3
        lo, hi = st["ci95"]["csmc"][col]
        assert lo <= st["mean"]["csmc"][col] <= hi
    assert 'class="far"' in built["html"] and "ratio" in built["html"]
    m = tab["measured"]
    cf = m["counterfactuals"]
    assert cf["start_on_reference"]["z"] < 0.1 * cf["base"]["z"]  # the initial step is most of CSMC's z error
    z = [f for f in m["findings"] if f["table"] == "table1" and f["column"] == "z" and f["controllers"] == ["csmc"]]
    # the main cause comes from the reproduction study: starting on the reference; the counterfactual run agrees
    assert z and z[0]["causes"][0]["assumption"] == "initial" and z[0]["causes"][0]["option"] == "on_reference"
    assert "reproduction study" in z[0]["causes"][0]["source"]
    assert any("starting on the reference" in c["text"] for c in z[0]["causes"][1:])
    assert m["shared_caveats"]
    html_f = built["html"][built["html"].index('id="findings"'):]
    for c in m["shared_caveats"]:
        assert html_f.count(html.escape(c)) == 1, c


def test_findings_are_one_item_per_column_each_verdict_once(built: dict) -> None:
    """The findings repeated the study's verdict and the error shares for every controller of a column."""
    m = built["json"]["sections"]["tables"]["data"]["measured"]
    page = built["html"]
    html_f = page[page.index('id="findings"'):page.index('id="reproduction"')]
    columns = {(f["scenario"], f["table"], f["column"]) for f in m["findings"]}
    assert len(columns) < len(m["findings"])  # some column has several findings (ordering and magnitudes)
    assert html_f.count('<li id="findings-') == len(columns)
    for f in m["findings"]:
        assert html_f.count(f'id="finding-{html.escape(f["id"])}"') == 1, f["id"]
        assert html.escape(f["message"]) in html_f
        for c in f["causes"]:
            if "column_text" in c:
                assert html_f.count(html.escape(c["column_text"])) == 1, c["column_text"]
                assert html.escape(c["text"]) not in html_f or c["text"] == c["column_text"]
        # one partition of the run: the shares add up to 1 and are the numbers the caveats quote
        w = f.get("error_windows") or {}
        for n, sh in (w.get("shares") or {}).items():
            assert abs(sh["start"] + sh["steps"] + sh["rest"] - 1.0) < 1e-9, (f["id"], n)
            for cav in f["caveats"]:
                key = "steps" if cav.startswith("reference derivative steps") else \
                    "start" if cav.startswith("initial ") else None
                if key and f" {n} " in cav:
                    assert f" {n} {sh[key]:.0%}" in cav, (cav, n, sh)


def test_reproduction_study_gives_default_best_figures_and_conclusions(built: dict) -> None:
    st = built["json"]["sections"]["tables"]["data"]["reproduction"]
    assert len(st["hypotheses"]) == 4 and st["seeds"] == [0]  # the tiny study of --quick
    assert st["best"]["distance"] <= st["default"]["distance"]
    assert st["best"]["assumptions"]["initial"] == "on_reference"
    assert len(st["default"]["cells"]) == len(st["best"]["cells"]) == 24
    assert "flights" not in st and "timing" not in st  # machine records live in provenance.timings
    assert "reproduce.flights" in built["json"]["provenance"]["timings"]
    for f in built["json"]["sections"]["tables"]["data"]["reproduction_figures"]:
        assert (built["out"] / f["png"]).read_bytes().startswith(b"\x89PNG")
        assert f'id="fig-{f["name"]}"' in built["html"]
    assert 'id="reproduction-conclusions"' in built["html"]
    v = next(v for v in built["json"]["verdicts"] if v["id"] == "reproduction")
    assert v["kind"] == "paper" and v["status"] == ("fails" if st["conclusions"]["contradictions"] else
                                                    v["status"])
    assert f'{len(st["conclusions"]["contradictions"])} contradictions' in v["detail"]


def test_discretization_section_orders_targets_and_decision(built: dict) -> None:
    d = built["json"]["sections"]["discretization"]["data"]
    assert len(d["orders"]) == 3 * (2 + 4)  # three methods x (first-order: 2 states, third-order: 4)
    first = {(r["method"], r["state"]): r for r in d["orders"] if r["observer"].startswith("first")}
    assert first[("explicit-euler", "z_0")]["agrees"] and first[("explicit-euler", "z_0")]["expected"] == 2
    assert first[("implicit", "z_0")]["exact"]
    t = {x["name"].split(" ")[0]: x for x in d["targets"]}
    assert t["d_2"]["met"] and t["d_2"]["value"] >= 10
    assert set(d["targets_by_method"]) == {"implicit", "livne-levant"} and d["targets"] == d["targets_by_method"]["implicit"]
    assert d["decision"] == next((m for m in ("implicit", "livne-levant")
                                  if all(x["met"] for x in d["targets_by_method"][m])), "explicit-euler")
    ids = {v["id"]: v for v in built["json"]["verdicts"]}
    assert ids["discretization.default"]["status"] == ("pass" if d["decision"] == d["default"] else "warn")
    assert ids["discretization.orders"]["kind"] == "heli-sym"
    assert (built["out"] / "figures" / "discretization.png").exists() and 'id="fig-discretization"' in built["html"]


def test_codegen_float_closed_loop_and_mcu(built: dict) -> None:
    cg = built["json"]["sections"]["codegen"]["data"]
    fl = cg["float_closed_loop"]
    assert fl["available"] and fl["duration"] == 6.0
    assert 0 < fl["rms_difference"] <= 0.01 * fl["rms_error"]["double"]  # float arithmetic visible, within 1 %
    assert fl["status"] == "pass"
    ids = {v["id"]: v for v in built["json"]["verdicts"]}
    assert ids["codegen-float:closed-loop"]["status"] == "pass"
    mcu = cg["mcu"]
    if mcu["available"]:
        assert 1000 < mcu["flash_bytes"] <= 64 * 1024 and 0 < mcu["largest_frame_bytes"] <= mcu["frames_sum_bytes"]
        assert mcu["step_cycles"] > 1000 and ids["codegen-mcu:csmc"]["status"] == "pass"
    else:
        assert "apt-get install gcc-arm-none-eabi" in mcu["reason"] and ids["codegen-mcu:csmc"]["status"] == "warn"
    assert 'id="float32"' in built["html"] and 'id="mcu"' in built["html"]


def test_progress_lines_and_quiet(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    report.build_report(out_dir=tmp_path / "a", quick=True, sections=["montecarlo", "provenance"])
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("heli-sym report: [0/2, ") and "2 sections to build" in err[0]
    assert any("montecarlo ok" in ln for ln in err)
    report.build_report(out_dir=tmp_path / "b", quick=True, sections=["montecarlo"], quiet=True)
    assert capsys.readouterr().err == ""


def test_same_inputs_give_the_same_numbers(built: dict, tmp_path: Path) -> None:
    report.build_report(out_dir=tmp_path / "again", seed=0, quick=True, command_line="other command line",
                        quiet=True)
    again = json.loads((tmp_path / "again" / report.JSON_NAME).read_text(encoding="utf-8"))
    assert report.reproducible_part(again) == report.reproducible_part(built["json"])
    assert "timings" in again["provenance"] and again["provenance"]["command_line"] == "other command line"


# --------------------------------------------------------------------------
# robustness and atomicity
# --------------------------------------------------------------------------
def test_a_failing_section_is_shown_and_the_others_remain(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(ctx: object) -> dict:
        raise RuntimeError("forced failure for the test")

    monkeypatch.setattr(report, "section_tables", boom)
    subset = ["summary", "tables", "montecarlo", "assumptions", "provenance"]
    summary = report.build_report(out_dir=tmp_path / "r", quick=True, sections=subset)
    text = Path(summary["html"]).read_text(encoding="utf-8")
    data = json.loads(Path(summary["json"]).read_text(encoding="utf-8"))
    assert summary["n_section_errors"] == 1
    assert data["sections"]["tables"]["status"] == "error"
    assert "forced failure for the test" in data["sections"]["tables"]["errors"][0]
    tables = text[text.index('id="sec-tables"'):text.index('id="sec-montecarlo"')]
    assert "forced failure for the test" in tables
    for sid in ("summary", "montecarlo", "assumptions", "provenance"):
        assert f'id="sec-{sid}"' in text and data["sections"][sid]["status"] == "ok"
    assert "not available in this version" in text or data["sections"]["montecarlo"]["data"]["available"]
    by_id = {v["id"]: v for v in data["verdicts"]}
    assert by_id["table1"]["status"] == "not-checkable" and "forced failure" in by_id["table1"]["detail"]
    assert _parse(text).stack == []


def test_a_missing_module_is_a_section_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "heli_sym.codegen.export", None)
    summary = report.build_report(out_dir=tmp_path / "r", quick=True, sections=["codegen"], cache=False)
    data = json.loads(Path(summary["json"]).read_text(encoding="utf-8"))
    errors = data["sections"]["codegen"]["errors"]
    assert summary["n_section_errors"] == 1
    assert any("not available: heli_sym.codegen.export missing" in e for e in errors)
    assert "not available: heli_sym.codegen.export missing" in Path(summary["html"]).read_text(encoding="utf-8")


@pytest.mark.parametrize("where", ["_install", "_render_html"])
@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_build_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, where: str,
                                             exc: type) -> None:
    out = tmp_path / "reports"

    def stop(*args: object, **kwargs: object) -> None:
        raise exc("interrupted at the end of the build")

    monkeypatch.setattr(report, where, stop)
    with pytest.raises(exc):
        report.build_report(out_dir=out, quick=True, sections=["montecarlo", "provenance"])
    assert not (out / report.HTML_NAME).exists()
    assert not (out / report.JSON_NAME).exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != "reports"] == []


def test_a_failed_rebuild_keeps_the_previous_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "reports"
    (out / "mine.txt").parent.mkdir(parents=True)
    (out / "mine.txt").write_text("not the report's")
    report.build_report(out_dir=out, quick=True, sections=["montecarlo"])
    before = (out / report.HTML_NAME).read_bytes()

    def stop(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "_install", stop)
    with pytest.raises(KeyboardInterrupt):
        report.build_report(out_dir=out, quick=True, sections=["montecarlo", "provenance"])
    assert (out / report.HTML_NAME).read_bytes() == before
    assert (out / "mine.txt").read_text() == "not the report's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]


def _own(name: str, tag: str) -> str:
    """What a report's ``name`` holds in these tests: its marker (and the JSON its list of figures), and ``tag``."""
    if name == report.JSON_NAME:
        return json.dumps({"about": REPORT_MARKER, report.FIGURE_LIST: ["f.png"], "tag": tag})
    return f"<!-- {REPORT_MARKER} --> html {tag}"


def _a_report(folder: Path, tag: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / report.JSON_NAME).write_text(_own(report.JSON_NAME, tag))
    (folder / report.HTML_NAME).write_text(_own(report.HTML_NAME, tag))
    (folder / "figures").mkdir(exist_ok=True)
    (folder / "figures" / "f.png").write_text(f"png {tag}")


def _files(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_new_report_without_figures_leaves_no_old_figures_beside_it(tmp_path: Path) -> None:
    from heli_sym.report import build

    out, new = tmp_path / "out", tmp_path / "build"
    _a_report(out, "old")
    _a_report(new, "new")
    shutil.rmtree(new / "figures")  # e.g. --sections without the figure sections
    build._install(new, out)
    assert _files(out) == {name: _own(name, "new") for name in (report.JSON_NAME, report.HTML_NAME)}


@pytest.mark.parametrize("fault", ["html is a folder", "last rename fails", "interrupt before the html",
                                   "interrupt after the old html is set aside",
                                   "interrupt before the old figures are set aside, none new"])
def test_an_install_that_fails_half_way_puts_the_previous_report_back(tmp_path: Path, monkeypatch, fault) -> None:
    """The JSON and figures of a new report were already in when the HTML could not go in: now all or nothing."""
    from heli_sym.report import build

    out, new = tmp_path / "out", tmp_path / "build"
    _a_report(out, "old")
    _a_report(new, "new")
    if fault == "html is a folder":
        (out / report.HTML_NAME).unlink()
        (out / report.HTML_NAME).mkdir()
    else:
        real = build.os.replace

        if fault.endswith("none new"):
            shutil.rmtree(new / "figures")

        def replace(src, dst):
            if fault.endswith("none new") and Path(src) == out / "figures":
                raise KeyboardInterrupt()  # the old figures still in place, nothing new to put there
            if fault == "interrupt after the old html is set aside" and Path(src) == out / report.HTML_NAME:
                real(src, dst)
                raise KeyboardInterrupt()  # between the set-aside and the move of the new one
            if Path(src) == new / report.HTML_NAME:
                raise (OSError(5, "Input/output error") if fault == "last rename fails" else KeyboardInterrupt())
            return real(src, dst)

        monkeypatch.setattr(build.os, "replace", replace)
    before = _files(out)
    with pytest.raises((OSError, KeyboardInterrupt, ConfigError)) as exc:
        build._install(new, out)
    if fault == "html is a folder":
        assert f"cannot write {out / report.HTML_NAME}: a folder is in the way" in str(exc.value)
    elif not fault.startswith("interrupt"):
        assert exc.value.filename == str(out / report.HTML_NAME)
    assert _files(out) == before  # the old report whole, nothing of the new one


def test_the_report_marks_its_files_and_lists_its_figures(built: dict) -> None:
    """How the next report tells its own files from a user's: the marker in the first bytes, the figures listed."""
    from heli_sym.output_targets import MARKER_BYTES

    for name in (report.HTML_NAME, report.JSON_NAME):
        assert REPORT_MARKER.encode() in (built["out"] / name).read_bytes()[:MARKER_BYTES], name
    assert built["json"][report.FIGURE_LIST] == sorted(p.name for p in (built["out"] / report.FIG_DIR).iterdir())


@pytest.mark.parametrize("theirs", ["figures/mine.png", "figures/sub", report.HTML_NAME, report.JSON_NAME])
def test_a_file_the_report_did_not_write_is_neither_replaced_nor_deleted(built: dict, tmp_path: Path, theirs: str,
                                                                         monkeypatch: pytest.MonkeyPatch,
                                                                         capsys: pytest.CaptureFixture) -> None:
    """'report --out d' deleted d/figures/mine.png and replaced a user's verification.html, exit 0 (fault sweep)."""
    out = tmp_path / "r"
    shutil.copytree(built["out"], out)  # a previous report: its own files are replaced, as before
    mine = out / theirs
    if theirs == "figures/sub":
        mine.mkdir()
    else:
        mine.write_text("mine\n")
    def contents() -> dict[str, bytes | None]:
        return {str(p.relative_to(out)): p.read_bytes() if p.is_file() else None for p in sorted(out.rglob("*"))}

    before = contents()
    real = report._run_section
    monkeypatch.setattr(report, "_run_section", lambda *a: pytest.fail("a section ran"))
    assert cli.main(["report", "--quick", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{mine} exists and was not written by heli-sym report" in err, err
    assert contents() == before and sorted(p.name for p in tmp_path.iterdir()) == ["r"]
    monkeypatch.setattr(report, "_run_section", real)
    if mine.is_dir():
        mine.rmdir()
    else:
        mine.unlink()
    if theirs == report.JSON_NAME:  # without the JSON that listed them, the figures are no report's
        with pytest.raises(ConfigError, match=f"{report.FIG_DIR}/.* exists and was not written by heli-sym report"):
            report.build_report(out_dir=out, quick=True, sections=["provenance"], quiet=True)
        shutil.rmtree(out / report.FIG_DIR)
    summary = report.build_report(out_dir=out, quick=True, sections=["provenance"], quiet=True)
    assert summary["sections"] == {"provenance": "ok"} and not (out / report.FIG_DIR).exists()  # none listed now


def test_unknown_section_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown report section"):
        report.build_report(out_dir=tmp_path / "r", sections=["nope"])
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------
# pieces
# --------------------------------------------------------------------------
def test_markdown_to_html() -> None:
    md = ("# Title\n\nText with **bold `code`**, *it*, a\\_b, \\$5, &lt;=, <tag>, $\\dot{x}_1$.\n\n"
          "$$\nA = \\begin{bmatrix}1 & 2\\end{bmatrix}\n$$\n\n| a | b |\n| --- | --- |\n| `x` | 1 \\| 2 |\n\n"
          "- [page](02_p.md)\n- [web](https://example.org)\n\n```sh\nheli-sym derive\n```\n")
    out = report.markdown_to_html(md, {"02_p.md": "deriv-02"})
    assert "<h3>Title</h3>" in out
    assert "<strong>bold <code>code</code></strong>" in out and "<em>it</em>" in out
    assert "a_b" in out and "$5" in out and "&lt;=" in out and "&lt;tag&gt;" in out
    assert '<math xmlns="http://www.w3.org/1998/Math/MathML" display="inline">' in out
    assert '<div class="math-block"><math xmlns="http://www.w3.org/1998/Math/MathML" display="block">' in out
    assert "\\begin" not in out and "\\dot" not in out
    # a bracketed matrix: the page's CSS draws the brackets (no one-line "[" beside the rows without a math font)
    assert '<mtable class="bmatrix">' in out and "&#x0005B;" not in out and "&#x0005D;" not in out
    assert "<td><code>x</code></td>" in out and "1 | 2" in out
    assert '<a href="#deriv-02">page</a>' in out and 'href="https' not in out
    assert "heli-sym derive" in out and "<pre><code" in out
    assert _parse(out).stack == [] and not _parse(out).errors


def test_conventions_cover_the_conventions_doc() -> None:
    topics = [t for t, _ in report.CONVENTIONS]
    assert len(topics) == len(set(topics)) and len(topics) >= 20
    for needle in ("RK4", "1 ms", "Dryden", "25 Hz", "z_r = -5", "Euclidean norm", "T_m(0) = m g"):
        assert any(needle in v for _, v in report.CONVENTIONS), needle


def test_a_killed_report_s_build_folder_is_swept_by_the_next_report(tmp_path: Path) -> None:
    """A SIGKILLed report left its build folder beside the output for good."""
    import os
    import shutil

    from heli_sym import fileio
    from heli_sym.report import build

    host = fileio.host_digest()
    dead = tmp_path / f".report-999999999-{host}-left"  # no such process
    recent = tmp_path / f".report-999999998-{host}-recent"
    for d in (dead, recent):
        (d / "figures").mkdir(parents=True)
    old = os.stat(dead).st_mtime - 2 * fileio.STALE_AFTER_S
    os.utime(dead, (old, old))
    made = build._start_build(tmp_path / "out", "out")
    try:
        assert not dead.exists() and recent.exists()  # an hour untouched at least: a live one may be slow
        assert made.parent == tmp_path and made.name.startswith(fileio.temp_prefix("report"))
    finally:
        shutil.rmtree(made)


def test_benchmark_targets_are_a_table_with_met_and_missed() -> None:
    from heli_sym.report.sections.codegen import _targets_table

    out = _targets_table([
        {"key": "a", "what": "loop speed-up", "op": ">=", "target": 400.0, "value": 276.4, "verdict": "MISS"},
        {"key": "b", "what": "step [us]", "op": "<", "target": 2.0, "value": 0.59, "verdict": "PASS"},
        {"key": "c", "what": "campaign", "op": ">=", "target": 1.8, "value": None, "verdict": "n/a"}])
    rows = re.findall(r"<tr>(.*?)</tr>", out)[1:]
    assert "276" in rows[0] and "&gt;= 400" in rows[0] and "missed" in rows[0]
    assert "met" in rows[1] and "missed" not in rows[1]
    assert "n/a" in rows[2] and "met" not in rows[2] and "missed" not in rows[2]
    assert _targets_table([]) == ""


def test_a_docstring_is_rendered_not_shown_as_raw_rest() -> None:
    from heli_sym.report.markdown_html import rst_to_html

    out = rst_to_html("A *reconstruction* of ``K_P`` (:mod:`heli_sym.control.base`)::\n\n    p_1' = -l_1 e\n\n"
                      ".. raw:: html\n\n   <script>x</script>\n")
    assert "<em>reconstruction</em>" in out and "heli_sym.control.base" in out and ":mod:" not in out
    assert "<pre" in out and "p_1' = -l_1 e" in out  # the literal block
    assert "<script>" not in out and "``" not in out  # raw HTML is off


def test_seed_intervals_of_an_rms_never_reach_below_zero() -> None:
    """The over-seeds table showed csmc psi 1.60e-04 [-3.12e-04, 6.33e-04]: an RMS cannot be negative."""
    from heli_sym.report.sections.tables import seed_statistics

    def res(v: float) -> dict:
        return {"table1": [{"controller": "csmc", "reproduction": {"psi": v, "x": 1.0 + v}},
                           {"controller": "smc", "reproduction": {"psi": 2 * v, "x": 2.0}}]}

    st = seed_statistics([res(1e-5), res(1e-5), res(4.5e-4)], "table1", ("psi", "x"))
    lo, hi = st["ci95"]["csmc"]["psi"]
    m = st["mean"]["csmc"]["psi"]
    assert lo == 0.0 and hi > m > 0 and st["clipped"] == ["csmc psi", "smc psi"]
    lo_x, hi_x = st["ci95"]["csmc"]["x"]
    assert 0 < lo_x < st["mean"]["csmc"]["x"] < hi_x  # a narrow interval is left alone
    assert abs((hi_x - st["mean"]["csmc"]["x"]) - (st["mean"]["csmc"]["x"] - lo_x)) < 1e-12


def test_a_report_written_before_the_marker_is_still_the_reports_own(tmp_path: Path) -> None:
    """An upgrade must not refuse its own earlier report: its HTML by its title, its figures where it names them."""
    from heli_sym.conventions import REPORT_LEGACY_TITLE

    out = tmp_path / "old"
    (out / report.FIG_DIR).mkdir(parents=True)
    (out / report.HTML_NAME).write_text(f"<!DOCTYPE html>\n<html>\n<head>\n{REPORT_LEGACY_TITLE}\n</head><body>"
                                        '<img src="figures/fig3_disturbance.png"> (files figures/fig3_disturbance.svg)'
                                        "</body></html>\n")
    (out / report.JSON_NAME).write_text(json.dumps({"inputs": {}, "schema": "heli-sym-report/2"}))
    for name in ("fig3_disturbance.png", "fig3_disturbance.svg"):
        (out / report.FIG_DIR / name).write_bytes(b"\x89PNG")
    report._check_targets(out)  # accepted: nothing raised
    (out / report.FIG_DIR / "mine.png").write_bytes(b"mine")
    with pytest.raises(ConfigError, match="mine.png exists and was not written by heli-sym report"):
        report._check_targets(out)
    (out / report.FIG_DIR / "mine.png").unlink()
    (out / report.JSON_NAME).write_text(json.dumps({"schema": "someone-else/1"}))  # not a report's JSON: refused
    with pytest.raises(HeliSymError, match="verification.json exists and was not written by heli-sym report"):
        report._check_targets(out)
