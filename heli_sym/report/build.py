"""``heli-sym report``: the verification report (HTML + JSON + figures).

:func:`build_report` runs every stage of heli-sym -- derivation, condition
checks of the printed and the default gains, the simulations of sections 5.1
and 5.2 with every controller, Tables 1-2, code-generation equivalence -- and
writes, into ``out_dir``:

``verification.html``
    One self-contained page (inline CSS, figures as base64 PNG, formulas as
    MathML; no scripts, no external requests).
``verification.json``
    Every check, verdict and metric behind the page.  Apart from the
    ``provenance`` block (date, versions, command line, wall-clock timings)
    it is identical for identical inputs and seed.
``figures/*.png``, ``figures/*.svg``
    The counterparts of the paper's Figures 3-12.

Sections
--------
Each section is a function ``section_<id>(ctx)`` (one module per section in
:mod:`heli_sym.report.sections`) returning a dict with ``html``, ``data`` and
``errors`` (:data:`SECTIONS` lists them in page order); the builder adds ``title``, ``anchor``, ``status`` and ``verdicts``
(the summary verdicts resting on it).  A section that raises is shown with
its error message, the others still appear, and it is counted in
``n_section_errors``; a missing module (``ImportError``) reads "not
available: <module> missing".  A section whose parts partly fail lists each
failing part in ``errors`` and counts once.  Slow parts are shortened or skipped with
``quick`` (3 seeds instead of 8, short runs, no Monte-Carlo campaign or benchmarks).

Cache
-----
Every section but the summary and provenance is cached on disk
(:mod:`heli_sym.report.cache`) by the SHA-256 of everything it depends on: every
file of the heli_sym package, the seed, ``quick``, the Python, library and tool
(C compiler, make, arm-none-eabi-gcc) versions and this machine.  An unchanged
report is rebuilt from the cache in seconds; any change to an input misses; an
entry that fails its checksum is rebuilt with one line.  ``cache=False``
(``heli-sym report --no-cache``) computes everything afresh and stores nothing.
A hit gives the same section data, HTML and figure files as a miss; only the
provenance timings differ (``section.<id>.cached``).

Verdicts
--------
Every verdict is ``{id, kind, status, title, detail, evidence}``
(:mod:`heli_sym.report.verdicts`): ``kind`` ``paper`` (a finding about the paper;
holds / deviates / fails / not-checkable) or ``heli-sym`` (a check of heli-sym's own
gains, runs and generated code; pass / warn / fail).  They are computed from the
``data`` of the other sections (:func:`compute_verdicts`), never typed in;
``verification.json`` holds the list under ``"verdicts"`` and its counts under
``"summary"`` (``{kind: {status: count}}``), the summary section shows the same
numbers.  ``totals`` holds ``n_fail`` (heli-sym checks that fail: the exit code),
``n_findings`` (paper verdicts that fail) and ``n_section_errors``.

Atomicity
---------
Everything is built in a temporary directory next to ``out_dir`` and moved
into place at the end (``verification.html`` last); if the build is
interrupted or fails, ``out_dir`` keeps what it had and the temporary
directory is removed.  Two reports finishing into one ``out_dir`` at once
install one after the other (a lock file in it while they do), so it holds
one whole report, never files of both.

Files it did not write
----------------------
``verification.html`` and ``verification.json`` open with
:data:`heli_sym.conventions.REPORT_MARKER`, and the JSON lists the files of
``figures/`` under ``"figure_files"``.  A report replaces an HTML or JSON file
only when it carries the marker, and its figures folder (replaced whole) only
when every entry in it is one the previous report's JSON lists: anything else
(a user's ``verification.html``, a ``figures/mine.png``), a folder or a
non-regular file where one of its files goes, or a file where its figures folder
goes, is refused in one line naming it (:class:`heli_sym.errors.ConfigError`,
exit 2) before any section runs, and checked again just before the install.
"""

from __future__ import annotations

import contextlib
import html
import json
import os
import re
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Callable

from heli_sym import __version__
from heli_sym._validate import seed as check_seed
from heli_sym.conventions import PAPER_TITLE, REPORT_LEGACY_TITLE, REPORT_MARKER
from heli_sym.errors import ConfigError
from heli_sym.fileio import folder_problem, sweep_stale, temp_prefix
from heli_sym.locks import entry_lock
from heli_sym.output_targets import MARKER_BYTES, refuse_foreign
from heli_sym.report.constants import CONVENTIONS, DURATIONS, PAPER_CONTROLLERS, QUICK_DURATIONS
from heli_sym.report.context import FIG_DIR, Context, error_message
from heli_sym.report.jsonable import jsonable
from heli_sym.report.markdown_html import markdown_to_html
from heli_sym.report.outline import NUMBER, OUTLINE, TITLES
from heli_sym.progress import Progress
from heli_sym.report.provenance import provenance, reproducible_part, split_timings
from heli_sym.report.sections.assumptions import section_assumptions
from heli_sym.report.sections.codegen import prefetch_codegen, section_codegen
from heli_sym.report.sections.conditions import section_conditions
from heli_sym.report.sections.derivations import section_derivations
from heli_sym.report.sections.discretization import section_discretization
from heli_sym.report.sections.montecarlo import section_montecarlo
from heli_sym.report.sections.provenance import section_provenance
from heli_sym.report.sections.simulations import prefetch_simulations, section_simulations
from heli_sym.report.sections.summary import section_summary
from heli_sym.report.sections.tables import section_tables
from heli_sym.report.verdicts import STATUSES, compute_verdicts, summarize

__all__ = [
    "build_report", "SECTIONS", "SCHEMA", "HTML_NAME", "JSON_NAME", "FIG_DIR", "FIGURE_LIST",
    # the report's API in one place (defined in the modules beside this one)
    "compute_verdicts", "summarize", "markdown_to_html", "STATUSES", "CONVENTIONS", "DURATIONS", "QUICK_DURATIONS",
    "PAPER_CONTROLLERS", "reproducible_part",
    "section_summary", "section_derivations", "section_conditions", "section_simulations", "section_tables",
    "section_montecarlo", "section_discretization", "section_codegen", "section_assumptions", "section_provenance",
]

SCHEMA = "heli-sym-report/2"

#: The paper verdicts that sum up a section (named under it as "verdicts using this section").
_AGGREGATES = ("gains_printed", "reference", "ftdo", "tracking", "chattering", "table1", "table2", "reproduction")
HTML_NAME = "verification.html"
JSON_NAME = "verification.json"
#: The key of ``verification.json`` listing the files the report put in ``figures/`` (the next one deletes only those).
FIGURE_LIST = "figure_files"

#: (id, title, function) in page order; the summary is computed last from the others.
_FUNCTIONS: dict[str, Callable[[Context], dict[str, Any]]] = {
    "summary": section_summary, "derivations": section_derivations, "conditions": section_conditions,
    "simulations": section_simulations, "tables": section_tables, "montecarlo": section_montecarlo,
    "discretization": section_discretization,
    "codegen": section_codegen, "assumptions": section_assumptions, "provenance": section_provenance,
}
#: Sections cached on disk as a whole (:mod:`heli_sym.report.cache`); ``codegen`` caches itself, in two
#: entries (its checks, and the benchmarks with their measurement date); summary and provenance are cheap.
_CACHED = ("derivations", "conditions", "simulations", "tables", "montecarlo", "discretization", "assumptions")
SECTIONS: tuple[tuple[str, str, Callable[[Context], dict[str, Any]]], ...] = tuple(
    (sid, title, _FUNCTIONS[sid]) for sid, title in OUTLINE)


def _section_fn(sid: str) -> Callable[[Context], dict[str, Any]]:
    # looked up at call time so that tests can monkeypatch a section function
    return getattr(sys.modules[__name__], f"section_{sid}")


def _run_section(ctx: Context, sid: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    base = {"id": sid, "number": NUMBER[sid], "title": TITLES[sid], "anchor": f"sec-{sid}"}
    try:
        fn = _section_fn(sid)
        if sid in _CACHED and fn is _FUNCTIONS[sid]:  # a replaced function (a test's) is never cached
            res, hit = ctx.persist(sid, lambda: fn(ctx))
        else:
            res, hit = fn(ctx), False
        if hit:
            ctx.timings[f"section.{sid}.cached"] = True
        errors = list(res.get("errors", []))
        out = {**base, "status": "partial" if errors else "ok", "errors": errors,
               "html": res.get("html", ""), "data": res.get("data", {})}
    except Exception as exc:  # noqa: BLE001 - one section's failure must not stop the report
        msg = error_message(exc)
        out = {**base, "status": "error", "errors": [msg], "html": "", "data": {},
               "traceback": "".join(traceback.format_exception_only(type(exc), exc)).strip()}
    ctx.timings[f"section.{sid}.wall_s"] = time.perf_counter() - t0
    return out


_H3 = re.compile(r'<h3 id="([^"]+)"[^>]*>(.*?)</h3>', re.S)


def _render_html(ctx: Context, sections: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    import jinja2
    import markupsafe

    env = jinja2.Environment(loader=jinja2.PackageLoader("heli_sym.report", "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    tpl = env.get_template("report.html.j2")
    for s in sections:
        text = s["html"]
        if s["id"] == "summary":
            text = text.replace("{n_section_errors}", str(summary["n_section_errors"]))
        s["html_safe"] = markupsafe.Markup(text)
        # the contents' second level: each <h3 id=...> of the section, its text without markup
        s["subsections"] = [(anchor, html.unescape(re.sub(r"<[^>]+>", "", title)).strip())
                            for anchor, title in _H3.findall(text)]
    return tpl.render(sections=sections, summary=summary, version=__version__, seed=ctx.seed, quick=ctx.quick,
                      paper_title=PAPER_TITLE, marker=REPORT_MARKER,
                      date=ctx.provenance["date_utc"], commit=ctx.provenance["git"]["commit"])


#: The lock file in ``--out`` while a report is installed there (:func:`_install`; removed after).
_LOCK_NAME = ".heli-sym-report.lock"
#: Seconds an install waits for another one into the same folder (a few renames: a holder this slow is stuck).
_INSTALL_WAIT_S = 60.0


def _report_json(json_file: Path) -> dict[str, Any] | None:
    """A report's ``verification.json`` as read (None: missing, not JSON, or not a report's)."""
    try:
        data = json.loads(json_file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    ours = isinstance(data, dict) and (data.get("about") == REPORT_MARKER  # the marker, or an earlier report's schema
                                       or str(data.get("schema", "")).startswith(SCHEMA.split("/")[0] + "/"))
    return data if ours else None


def _listed_figures(out: Path, data: dict[str, Any] | None) -> set[str]:
    """The names of ``out``'s files in ``figures/`` that its report wrote (none when it has no report).

    ``verification.json`` lists them under :data:`FIGURE_LIST`; a report written before that
    list existed names its figures where its HTML embeds or links them (``figures/<name>``),
    the HTML recognised by its title (:data:`heli_sym.conventions.REPORT_LEGACY_TITLE`).  ``data`` is
    :func:`_report_json` of the folder's JSON.
    """
    listed = data.get(FIGURE_LIST) if data is not None else None
    if isinstance(listed, list):
        return {n for n in listed if isinstance(n, str)}
    try:
        page = (out / HTML_NAME).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return set()
    if data is None or REPORT_LEGACY_TITLE not in page[:MARKER_BYTES]:
        return set()
    return set(re.findall(rf"\b{re.escape(FIG_DIR)}/([A-Za-z0-9_.-]+\.(?:png|svg|pdf))\b", page))


def _check_targets(out: Path) -> None:
    """Refuse an entry of ``out`` that the report would replace but did not write, or that cannot take it.

    Raises
    ------
    ConfigError
        Naming the entry: a folder or a non-regular file where the HTML or the JSON goes, an HTML or
        JSON file without :data:`REPORT_MARKER`, a file where ``figures/`` goes, or an entry of
        ``figures/`` that the JSON beside it does not list (the install replaces the folder whole).
    """
    for name in (JSON_NAME, HTML_NAME):
        dest = out / name
        if dest.is_dir():
            raise ConfigError(f"cannot write {dest}: a folder is in the way of the report's file")
        if dest.exists() and not dest.is_file():  # a FIFO or a device would be renamed over, not written through
            raise ConfigError(f"cannot write {dest}: it is not a regular file (the report's file is renamed there)")
    # a report of an earlier version (no marker yet) is replaced too: its HTML by its title, its JSON by its schema
    refuse_foreign([out / HTML_NAME], (REPORT_MARKER, REPORT_LEGACY_TITLE), "heli-sym report")
    data = _report_json(out / JSON_NAME)  # read once: it says whose the JSON is and which figures are its own
    if data is None:
        refuse_foreign([out / JSON_NAME], REPORT_MARKER, "heli-sym report")
    figures = out / FIG_DIR
    if not os.path.lexists(figures):
        return
    if not figures.is_dir():
        raise ConfigError(f"cannot write {figures}: {folder_problem(figures) or 'not a folder'}")
    listed = _listed_figures(out, data)
    for entry in sorted(os.listdir(figures)):
        if entry not in listed:
            raise ConfigError(f"{figures / entry} exists and was not written by heli-sym report: it is not deleted; "
                              "give an --out where it writes only its own files, or move that file away")


def _install(build_dir: Path, out: Path) -> None:
    """Move the built report into ``out`` whole or not at all: JSON, figures, then the HTML (last: complete).

    What is in the way, or not the previous report's, fails before anything moves,
    naming it (:func:`_check_targets`, again: the user or another report may have
    changed ``out`` while this one was built).  The previous report's entries are
    moved aside into ``build_dir`` first and put back if a later move fails (or a
    Ctrl-C / SIGTERM lands between two), so ``out`` never mixes two reports.  Two
    reports installing into one ``out`` at once take turns (:func:`heli_sym.locks.entry_lock`
    on :data:`_LOCK_NAME`): the later one's report is what stays, whole.

    Raises
    ------
    ConfigError
        From :func:`_check_targets`.
    OSError
        Naming the entry of ``out`` that could not be written.
    """
    made = [q for q in (out, *out.parents) if not q.exists()]
    out.mkdir(parents=True, exist_ok=True)
    try:
        with entry_lock(out / _LOCK_NAME, f"waiting for another heli-sym report installing into {out}",
                        _INSTALL_WAIT_S):
            _check_targets(out)
            _move_in(build_dir, out)
    except BaseException:
        for folder in made:  # deepest first: only the folders this install made, and only when empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _move_in(build_dir: Path, out: Path) -> None:
    """:func:`_install`'s moves into the existing ``out``: every old entry set aside, put back on a failure."""
    names = (JSON_NAME, FIG_DIR, HTML_NAME)  # every one set aside, so a report without figures leaves no old ones
    if (build_dir / FIG_DIR).is_dir():
        mask = os.umask(0)
        os.umask(mask)
        for f in (build_dir / FIG_DIR).iterdir():  # plots writes via mkstemp (0600): give them the usual permissions
            os.chmod(f, 0o666 & ~mask)
    aside = build_dir / ".previous"
    aside.mkdir()
    new = {name for name in names if os.path.lexists(build_dir / name)}  # what went in is what left build_dir
    try:
        for name in names:
            dest = out / name
            if os.path.lexists(dest):
                os.replace(dest, aside / name)
            if name in new:
                try:
                    os.replace(build_dir / name, dest)
                except OSError as exc:
                    raise OSError(exc.errno, exc.strerror or str(exc), str(dest)) from None
    except BaseException:  # read from the folders, not from a record a signal could cut short
        for name in reversed(names):
            dest = out / name
            with contextlib.suppress(OSError):
                if name in new and not os.path.lexists(build_dir / name):  # the new entry went in: out again
                    if dest.is_dir() and not dest.is_symlink():
                        shutil.rmtree(dest)
                    else:
                        dest.unlink()
                if os.path.lexists(aside / name):
                    os.replace(aside / name, dest)
        raise


def _start_build(out: Path, shown: str) -> Path:
    """The temporary build folder beside ``out``, after checking ``out`` can take the report.

    Done before any section runs, so ``--out`` naming a file, an unwritable folder, a
    dangling link or a name too long, or an entry of it in the way or not the previous
    report's (:func:`_check_targets`), fails at once, naming the user's path (not the
    temporary folder), and nothing is created that a failure would leave behind: the
    build folder goes beside the nearest existing folder when ``out``'s parent is missing.
    """
    problem = folder_problem(out)
    if problem is not None:
        raise ConfigError(f"cannot write the report to {shown}: {problem}")
    _check_targets(out)  # a folder at verification.json failed only after every section was built
    where = next(q for q in [out.parent, *out.parents] if q.is_dir())
    try:
        if out.is_dir():  # the files are renamed into it at the end: it must take new entries
            with tempfile.TemporaryFile(dir=out):
                pass
        sweep_stale(where)  # what a killed report left beside its output (its process gone for an hour)
        return Path(tempfile.mkdtemp(prefix=temp_prefix("report"), dir=where))
    except OSError as exc:
        raise ConfigError(f"cannot write the report to {shown}: {exc.strerror or exc}") from None


def build_report(out_dir: str | Path = "reports", seed: int = 0, quick: bool = False, command_line: str = "",
                 sections: list[str] | tuple[str, ...] | None = None, quiet: bool = False,
                 cache: bool = True) -> dict[str, Any]:
    """Build the verification report.

    Parameters
    ----------
    out_dir : str or Path, default "reports"
        Folder receiving ``verification.html``, ``verification.json`` and ``figures/``; other files in it
        are left alone, and so is a file of those names, or in ``figures/``, that the previous report did
        not write (refused before any section runs).
    seed : int, default 0
        Seed of the disturbance realisation of every run.
    quick : bool, default False
        Short runs (:data:`QUICK_DURATIONS`) and no benchmarks; for tests and a first look.
    command_line : str, optional
        Recorded in the provenance block.
    sections : sequence of str, optional
        Ids of the sections to build (see :data:`SECTIONS`); default all.  Verdicts whose evidence
        section is not built read "not-checkable".
    quiet : bool, default False
        No progress lines on stderr (otherwise one per section and sub-stage, the first at the start;
        a tqdm bar on a terminal).
    cache : bool, default True
        Reuse (and store) the sections cached on disk by a content hash of their inputs
        (:mod:`heli_sym.report.cache`); False computes every section afresh and stores nothing.

    Returns
    -------
    dict
        ``{"html": path, "json": path, "figures": [paths], "n_fail": int, "n_section_errors": int,
        "n_findings": int, "verdicts": {id: status}, "summary": {kind: {status: count}},
        "sections": {id: status}}``.

    Raises
    ------
    ValueError
        Unknown section id.
    ConfigError
        ``seed`` not an integer >= 0, ``out_dir`` a file or not writable, or one of the report's
        entries in it in the way or not the previous report's (checked before any section runs).
    KeyboardInterrupt
        Propagated after removing the partial build; ``out_dir`` is unchanged.
    """
    ids = [s for s, _, _ in SECTIONS]
    wanted = ids if sections is None else list(sections)
    unknown = [s for s in wanted if s not in ids]
    if unknown:
        raise ValueError(f"unknown report section {unknown[0]!r}; choose from {', '.join(ids)}")
    seed = check_seed(seed)
    out = Path(out_dir)
    build_dir = _start_build(out, str(out_dir))
    t_start = time.perf_counter()
    try:
        ctx = Context(seed, quick, build_dir, False, use_cache=cache)
        ctx.provenance = provenance(ctx.seed, ctx.quick, command_line)
        order = [s for s in ids if s in wanted and s not in ("summary", "provenance")]
        order += [s for s in ("provenance", "summary") if s in wanted]
        # the report is always long and its inputs are checked above: progress from the first second
        bar = Progress("heli-sym report", len(order), quiet=quiet, delay=0, intro=f"{len(order)} sections to build")
        ctx.reporter = bar.note
        # the compiler-bound work, queued in the order the sections need it (one background thread)
        if "simulations" in order and _section_fn("simulations") is _FUNCTIONS["simulations"] \
                and prefetch_simulations(ctx):
            bar.note("simulations: the NMPC solver is compiled in the background")
        if "codegen" in order and _section_fn("codegen") is _FUNCTIONS["codegen"] and prefetch_codegen(ctx):
            bar.note("codegen: the C export checks and the MCU build queued in the background")
        try:
            for sid in order:
                bar.start(sid)
                ctx.sections[sid] = _run_section(ctx, sid)
                how = ", cached" if ctx.timings.get(f"section.{sid}.cached") else ""
                bar.finish(sid, f"{ctx.sections[sid]['status']} ({ctx.timings[f'section.{sid}.wall_s']:.1f} s{how})")
        finally:
            bar.close()
        built = [ctx.sections[s] for s in ids if s in ctx.sections]
        n_errors = sum(s["status"] != "ok" for s in built)
        summ_data = (ctx.sections.get("summary") or {}).get("data") or {}
        verdicts = summ_data.get("verdicts") or compute_verdicts(ctx.sections, quick)
        counts = summarize(verdicts)
        n_fail = counts["heli-sym"]["fail"]
        n_findings = counts["paper"]["fails"]
        for s in built:  # which paper verdicts rely on each section
            s["verdicts"] = ([] if s["id"] == "summary" else
                             [v["id"] for v in verdicts if v["kind"] == "paper" and v["id"] in _AGGREGATES
                              and (f'id="{v["evidence"].lstrip("#")}"' in s["html"]
                                   or v["evidence"] == f"#{s['anchor']}")])
        totals = {"n_fail": n_fail, "n_section_errors": n_errors, "n_findings": n_findings}
        summary = {**totals, **counts}
        timings: dict[str, Any] = dict(ctx.timings)
        sec_json = {}
        for s in built:
            entry = {k: s[k] for k in ("number", "title", "anchor", "status", "errors", "verdicts")}
            entry["data"] = jsonable(split_timings(s["data"], f"sections.{s['id']}", timings))
            sec_json[s["id"]] = entry
        timings["total_wall_s"] = time.perf_counter() - t_start
        fig_dir = build_dir / FIG_DIR
        report_json = {
            "about": REPORT_MARKER,  # the first key: within the first bytes, where _check_targets looks
            FIGURE_LIST: sorted(p.name for p in fig_dir.iterdir()) if fig_dir.is_dir() else [],
            "schema": SCHEMA,
            "inputs": {"seed": int(seed), "quick": bool(quick), "durations": ctx.durations,
                       "sections": [s["id"] for s in built]},
            "summary": jsonable(counts),
            "totals": totals,
            "verdicts": jsonable(verdicts),
            "sections": sec_json,
            "provenance": jsonable({**ctx.provenance, "timings": timings}),
        }
        html_text = _render_html(ctx, built, summary)
        figs = [f for f in ((sec_json.get("simulations") or {}).get("data") or {}).get("figures", [])]
        target = out / JSON_NAME
        try:  # a full disk names the user's file, never the temporary build folder
            (build_dir / JSON_NAME).write_text(json.dumps(report_json, indent=2, sort_keys=True) + "\n",
                                               encoding="utf-8")
            target = out / HTML_NAME
            (build_dir / HTML_NAME).write_text(html_text, encoding="utf-8")
            target = out
            _install(build_dir, out)
        except OSError as exc:  # the install names the entry of ``out`` it could not write
            named = exc.filename if target == out and exc.filename and Path(exc.filename).parent == out else target
            raise OSError(exc.errno, exc.strerror or str(exc), str(named)) from None
    finally:
        shutil.rmtree(build_dir, ignore_errors=True)
    fig_paths = [str(out / f[k]) for f in figs for k in ("png", "svg") if f.get(k)]
    return {"html": str(out / HTML_NAME), "json": str(out / JSON_NAME), "figures": fig_paths,
            "n_fail": n_fail, "n_section_errors": n_errors, "n_findings": n_findings,
            "verdicts": {v["id"]: v["status"] for v in verdicts}, "summary": counts,
            "sections": {s["id"]: s["status"] for s in built}}
