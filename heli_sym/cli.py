"""``heli-sym`` command line: a thin layer over the library.

Exit codes: 0 success, 1 a check or run failed, 2 usage error (bad option,
unreadable or invalid input), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM:
the command unwinds as for a Ctrl-C, so its temporary files are removed).  User
errors print one line, no traceback.
"""

from __future__ import annotations

import argparse
import io
import os
import shlex
import sys
from pathlib import Path
from typing import Any, Callable, Iterable

from heli_sym import heap, interrupts, progress
from heli_sym._validate import workers as check_workers
from heli_sym.analysis.bench import STAGE_NAMES as BENCH_STAGES
from heli_sym.cli_inputs import (bench_stages, failing_conditions, input_files, joined_number_lists, number_list,
                                 path_value, warn_failing_gains, warn_space_gains)
from heli_sym.control.registry import all_names
from heli_sym.errors import RUN_FAILURE_ERRNOS, HeliSymError, SimulationError, one_line
from heli_sym.fileio import atomic_write_set, holds_bytes, write_user_target
from heli_sym.jsontext import json_text
from heli_sym.streams import is_own_stdout, open_standard_streams, readers_may_leave, write_stream
from heli_sym.output_targets import Owned, check_writable, inputs_apart, json_apart, json_with_outputs, refuse_foreign
from heli_sym.progress import DELAY_S, Progress, Ticker
from heli_sym.timing import result_document
from heli_sym.wording import counted

__all__ = ["main"]

SCENARIO_HELP = "hover, maneuver or a scenario .toml file"
CONTROLLERS_HELP = ", ".join(all_names())
GAINS_HELP = "named gain set (default, paper-printed) or a gains .toml file"
#: The study's JSON in ``reproduce --out`` (beside the figures of :func:`heli_sym.plots.reproduce.reproduce_figures`).
REPRODUCE_JSON = "reproduce.json"


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, one_line(f"heli-sym: error: {message} (see '{self.prog} --help')") + "\n")  # '--bogus<ESC>'


def _say(line: str) -> None:
    """Print one line on stdout that quotes the user's path or name: its control characters escaped, not cut."""
    print(one_line(line, None))


def _say_lines(text: str, end: str = "\n") -> None:
    """Print the library's text (a table) on stdout, each of its lines as :func:`_say` prints one."""
    print("\n".join(one_line(line, None) for line in text.split("\n")), end=end)


def _apart(args: argparse.Namespace, outputs: Iterable[Path] = (), owned: Owned | None = None,
           space: Any = None) -> None:
    """Before the work: ``--json`` is none of the ``outputs`` (or ``owned`` files), and no output an input file."""
    outputs = list(outputs)
    json_apart(args.json, outputs, owned)
    inputs_apart(input_files(args, space), [("--json", args.json), *(("--out", p) for p in outputs)], owned)


def _bar(args: argparse.Namespace, label: str, total: int) -> Progress:
    """The command's :class:`Progress` of ``total`` stages, as its ``--quiet`` / ``--progress`` ask (:func:`_quiet`)."""
    return Progress(label, total, quiet=args.quiet, delay=0 if args.progress else DELAY_S)


def _each(args: argparse.Namespace, verb: str, names: list[str], work: Callable[[str], Any]) -> list[Any]:
    """``work(name)`` for each of ``names``, a stage each of codegen's :func:`_bar` (``<verb> <name>``)."""
    with _bar(args, "heli-sym codegen", len(names)) as bar:
        out = []
        for name in names:  # a stage each: the NMPC's export takes seconds
            bar(f"{verb} {name}")
            out.append(work(name))
    return out


def _emit_json(data: Any, target: str | None) -> None:
    if target is None:
        return
    text = json_text(data)  # strict JSON: NaN and inf are null (json.dumps wrote NaN / Infinity tokens)
    if target == "-":  # JSON is UTF-8 whatever the terminal's encoding (RFC 8259)
        write_stream(sys.stdout, text.encode("utf-8"))
    else:  # /dev/stdout, a device, a link the user made: written through; a file: replaced whole
        write_user_target(target, text.encode("utf-8"))


# -- derive ---------------------------------------------------------------
def cmd_derive(args: argparse.Namespace) -> int:
    from heli_sym.report import derivations as derivation_docs
    from heli_sym.report.verdicts import claim_verdict
    from heli_sym.verify.claims import STAGES, derive

    check_writable(None if args.check else args.out, args.json)
    targets = [Path(args.out) / name for name in derivation_docs.file_names()]
    if args.check:  # writes none of the files it compares ('--check --json derivations/01_model.md')
        inputs_apart([("a file --check compares", p) for p in {*targets, *Path(args.out).glob("*.md")}],
                     [("--json", args.json)])
    else:
        json_apart(args.json, targets)
        refuse_foreign(targets, derivation_docs.HEADER, "heli-sym derive")  # 'derive --out .' and the README
    with _bar(args, "heli-sym derive", len(STAGES)) as bar:
        der = derive(progress=bar)
    verdicts = [claim_verdict(c.to_dict()) for c in der.claims]
    if args.json is not None:
        claims = [{"id": v["id"], "status": v["status"], "kind": v["kind"], "title": v["title"],
                   "detail": v["detail"], "check_status": c.status} for v, c in zip(verdicts, der.claims)]
        counts = {s: sum(v["status"] == s for v in verdicts) for s in ("holds", "deviates", "fails", "not-checkable")}
        _emit_json({"claims": claims, "summary": {"paper": counts}}, args.json)
    if args.json != "-":
        for v in verdicts:
            print(f"{v['status']:8} {v['id']:40} {v['detail']}")
    out = Path(args.out)
    if args.check:
        if not out.is_dir():
            print(one_line(f"heli-sym: {out}/ is not a folder: nothing to check; run 'heli-sym derive --out "
                           f"{shlex.quote(str(args.out))}' to write it"), file=sys.stderr)
            return 1
        stale = derivation_docs.stale(der, out)
        if stale:
            again = "heli-sym derive" + ("" if args.out == "derivations" else f" --out {shlex.quote(str(args.out))}")
            extra = not set(stale) & set(derivation_docs.file_names())  # derive removes no file it does not write
            reasons = derivation_docs.stale_reasons(der, out, stale)
            print(one_line(f"heli-sym: {out}/ is stale against the derivation: {', '.join(reasons)}"
                           + ("" if extra else f"; run '{again}'")), file=sys.stderr)
            return 1
        if args.json != "-":
            _say(f"{out}/ is up to date")
        return 0
    written = derivation_docs.write(der, out)
    if args.json != "-":
        _say(f"wrote {counted(len(written), 'file')} to {out}/")
    return 0


# -- docs -----------------------------------------------------------------
def cmd_docs(args: argparse.Namespace) -> int:
    from heli_sym.conventions import DOCS_MARKER, conventions_markdown

    path = Path(args.out)
    text = conventions_markdown()
    if path.is_dir():  # '--out docs': the file is docs/CONVENTIONS.md, not the folder
        raise HeliSymError(f"{path} is a folder; --out names the file, e.g. --out {path / 'CONVENTIONS.md'}")
    if args.check:
        if not holds_bytes(path, text.encode("utf-8")):
            again = "heli-sym docs" + ("" if args.out == "docs/CONVENTIONS.md"
                                       else f" --out {shlex.quote(str(args.out))}")
            print(one_line(f"heli-sym: {path} is stale or missing: it differs from heli_sym/data/conventions.toml; "
                            f"run '{again}'"), file=sys.stderr)
            return 1
        _say(f"{path} is up to date")
        return 0
    check_writable(json_file=str(path))  # a file where a folder of the path goes: named ('... is a file')
    refuse_foreign([path], DOCS_MARKER, "heli-sym docs")  # 'docs --out README.md' keeps the README
    write_user_target(path, text.encode("utf-8"))  # a link stays a link (its target is rewritten)
    if not is_own_stdout(path):  # the document itself went to stdout: no 'wrote' line after it
        _say(f"wrote {path}")
    return 0


# -- verify ---------------------------------------------------------------
def cmd_verify(args: argparse.Namespace) -> int:
    from heli_sym.verify.run import format_table, verify, verify_exit_code

    from heli_sym.params import load_gains

    check_writable(json_file=args.json)
    _apart(args)  # '--gains g.toml --json g.toml' replaced the gain file
    from heli_sym.sim.scenario import load_scenario

    gains = load_gains(args.gains)  # a bad gain file is one line, before any progress line
    scenarios = tuple(load_scenario(s) for s in args.scenario or ())
    with _bar(args, "heli-sym verify", 3) as bar:
        bar("checking the design conditions")
        result = verify(gains, progress=bar, scenarios=scenarios)
    if args.json != "-":
        _say_lines(format_table(result))  # 'gains <the file's path>: 69 checks'
    _emit_json(result, args.json)
    return verify_exit_code(result)


# -- simulate -------------------------------------------------------------
def _figures(folder: str | Path, prefix: str) -> Owned:
    """The figures ``<prefix><key>.<format>`` in ``folder`` by their pattern (which ones: the results decide)."""
    from heli_sym.plots.flights import FORMATS

    return folder, lambda name: name.startswith(prefix) and name.rsplit(".", 1)[-1] in FORMATS


def _shown_command() -> str:
    """This command line as text a document can hold: shell-quoted, bytes that are not UTF-8 as ``\\xNN``."""
    return shlex.join(["heli-sym", *(os.fsencode(a).decode("utf-8", "backslashreplace") for a in sys.argv[1:])])


def cmd_simulate(args: argparse.Namespace) -> int:
    from heli_sym.sim.loop import simulate

    check_writable(args.out or ("reports" if args.plot else None), args.json)  # --plot alone writes reports/
    from heli_sym.sim.result import file_stem
    from heli_sym.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)  # once: its name decides the outputs' names, and it is flown
    stem = file_stem(scenario.name, args.controller.lower())  # as res.files names them
    _apart(args, [Path(args.out) / f"{stem}.{ext}" for ext in ("npz", "json")] if args.out else [],
           _figures(args.out or "reports", f"{stem}_") if args.plot else None)
    failing = failing_conditions(args.gains, args.controller)
    try:
        res = simulate(scenario=scenario, controller=args.controller, gains=args.gains,
                       disturbance=args.disturbance, seed=args.seed, duration=args.duration, backend=args.backend,
                       progress=False if args.quiet else None)
    except SimulationError as exc:
        if failing:
            raise SimulationError(f"{exc} (the gains fail {'; '.join(failing)})") from None
        raise
    if failing:  # one line, the run went ahead
        print(one_line(f"heli-sym: warning: the gains fail {'; '.join(failing)}; see 'heli-sym verify'", None),
              file=sys.stderr)
    from heli_sym.verify.flight import input_warning

    if (beyond := input_warning(res.metrics)) is not None:
        print(one_line(f"heli-sym: warning: {beyond}", None), file=sys.stderr)
    m = res.metrics
    if args.json != "-":
        asked = "" if m["duration"] == m["duration_requested"] else f" flown of {m['duration_requested']:g} s asked"
        print(f"{m['scenario']} / {m['controller']}  ({m['duration']:g} s{asked}, disturbance "
              f"{m['disturbance'].get('config', {}).get('kind', '?')}, seed {m['seed']}, backend {m['backend']})")
        print("RMS error  " + "  ".join(f"{k}={v:.4g}" for k, v in m["rms_error"].items()))
        print("RMS input  " + "  ".join(f"{k}={v:.4g}" for k, v in m["rms_input"].items()))
        print("chattering " + "  ".join(f"{k}={v:.3g}" for k, v in m["chattering"].items()))
    figs: dict[str, Any] = {}
    first = "compressing the time series" if args.out else "drawing the figures"  # an hour's: 1.3 GB, a minute
    with Ticker("heli-sym simulate", 1, "output sets", stage=first, quiet=not (args.out or args.plot)) as ticker:
        files = res.files(args.out) if args.out else {}
        if args.plot:
            from heli_sym.plots.flights import figure_set, make_figures

            ticker.stage = "drawing the figures"
            figs = make_figures({res.controller: res}, res.scenario)
            figures = figure_set(figs, args.out or "reports", prefix=f"{res.scenario}_{res.controller}_")  # as the npz
            files.update(figures)
        written = list(files)
        ticker.stage = f"writing {counted(len(files), 'file')}"
        json_done = json_with_outputs(result_document(m), args.json, files)  # the seconds it took under "timing"
        atomic_write_set(files)  # the run's data, figures and JSON as one set: all written, or none changed
    if args.json != "-":
        if args.out:
            npz, js = written[:2]
            _say(f"wrote {npz} and {js}")
        if args.plot:
            _say(f"wrote {counted(len(figs), 'figure')} as PNG and SVG ({counted(len(figures), 'file')}) to "
                 f"{args.out or 'reports'}/")
    if not json_done:
        _emit_json(result_document(m), args.json)
    return 0


# -- compare --------------------------------------------------------------
def cmd_compare(args: argparse.Namespace) -> int:
    from heli_sym.analysis.compare import compare, format_tables

    from heli_sym.analysis.compare import default_controllers

    controllers = None if args.controller is None or args.controller.strip().lower() == "all" \
        else [c.strip() for c in args.controller.split(",")]
    names = default_controllers() if controllers is None else controllers
    check_writable(args.out if args.plot else None, args.json)
    from heli_sym.params import load_gains
    from heli_sym.sim.scenario import load_scenario

    load_gains(args.gains)  # bad input is one line, before any progress line
    scenario = load_scenario(args.scenario)  # (also without --plot, as before); loaded once, flown as loaded
    _apart(args, owned=_figures(args.out, f"{scenario.name}_") if args.plot else None)
    with _bar(args, "heli-sym compare", 2 if args.plot else 1) as bar:
        bar(f"flying {', '.join(names)} on {args.scenario}")
        result, runs = compare(scenario=scenario, controllers=controllers, gains=args.gains,
                               disturbance=args.disturbance, seed=args.seed, duration=args.duration,
                               backend=args.backend, return_results=True, progress=False if args.quiet else None)
        figs: dict[str, Any] = {}
        paths: list[Path] = []
        json_done = False
        if args.plot:
            from heli_sym.plots.flights import figure_set, make_figures

            bar("drawing the figures")
            ok = {k: v for k, v in runs.items() if v is not None}
            figs = make_figures(ok, result["scenario"])
            files = figure_set(figs, args.out, prefix=f"{result['scenario']}_")
            paths = list(files)
            json_done = json_with_outputs(result_document(result), args.json, files)  # with the figures: one set
            atomic_write_set(files)
    warn_failing_gains(args.gains, names)  # the names were checked by compare: the flights went ahead
    from heli_sym.verify.flight import input_warning

    beyond = {n: w for n, r in runs.items() if r is not None and (w := input_warning(r.metrics)) is not None}
    if beyond:  # one line for all the flights, as simulate's for one
        print(one_line("heli-sym: warning: " + "; ".join(f"{n}: {w}" for n, w in beyond.items()), None),
              file=sys.stderr)
    if args.json != "-":
        _say_lines(format_tables(result))
        if args.plot:
            _say(f"wrote {counted(len(figs), 'figure')} as PNG and SVG ({counted(len(paths), 'file')}) to {args.out}/")
    if not json_done:
        _emit_json(result_document(result), args.json)
    return 1 if any("diverged" in m for m in result["controllers"].values()) else 0


# -- discretization -------------------------------------------------------
def cmd_discretization(args: argparse.Namespace) -> int:
    from heli_sym.analysis.discretization import discretization_study, format_study
    from heli_sym.plots.discretization import discretization_figure

    check_writable(args.out, args.json)
    fig_path = Path(args.out) / "discretization.png"
    json_apart(args.json, [fig_path])  # before the study, not after it
    with _bar(args, "heli-sym discretization", 2) as steps:
        result = discretization_study(quick=args.quick, backend=args.backend, stage=steps)
    png = io.BytesIO()
    discretization_figure(result["observer"]).savefig(png, format="png", dpi=120)
    result["figure"] = str(fig_path)
    files = {fig_path: png.getvalue()}
    json_done = json_with_outputs(result, args.json, files)
    atomic_write_set(files)  # the figure and the JSON whole or not at all (a full disk leaves no half PNG)
    if args.json != "-":
        _say_lines(format_study(result))
        _say(f"wrote {fig_path}")
    if not json_done:
        _emit_json(result, args.json)
    return 0


# -- codegen --------------------------------------------------------------
def cmd_codegen(args: argparse.Namespace) -> int:
    from heli_sym.codegen import export as codegen

    names, skipped = codegen.export_selection(args.controller, args.real)
    for name, why in skipped.items():  # one line each; the others go ahead
        print(one_line(f"heli-sym: note: {name} skipped: {why}", None), file=sys.stderr)
    if args.check:
        if not Path(args.out).is_dir():
            again = " ".join(["heli-sym codegen"] + [f"--{k} {v}" for k, v in (("controller", args.controller),
                             ("real", args.real)) if v != {"controller": "csmc", "real": "double"}[k]]
                             + [f"--out {shlex.quote(str(args.out))}"])
            print(one_line(f"heli-sym: {args.out}/ is not a folder: nothing to check; run '{again}' to write it"),
                  file=sys.stderr)
            return 1
        found = _each(args, "checking", names, lambda n: codegen.check_problems([n], args.out, real=args.real))
        problems = [p for ps in found for p in ps]
        if problems:
            print(one_line(f"heli-sym: the export in {args.out}/ is not up to date: {'; '.join(problems)}; run the "
                           "same command without --check"), file=sys.stderr)
            return 1
        _say(f"{args.out}/ is up to date ({', '.join(names)})")
        return 0
    folders = {n: Path(args.out) / codegen.export_folder(n, args.real) for n in names}
    for folder in folders.values():  # a file or a dangling link where a controller's folder goes: named, not '.gitignore'
        check_writable(folder)
    rendered = _each(args, "generating", names, lambda n: codegen.render(n, real=args.real))
    files = {folders[n] / f: data for n, r in zip(names, rendered) for f, data in r.items()}
    codegen.write_files(files)  # every controller's folder as one set: all written or none changed
    for n in names:
        _say(f"wrote {counted(sum(p.parent == folders[n] for p in files), 'file')} to {folders[n]}/")
    return 0


# -- report ---------------------------------------------------------------
def cmd_report(args: argparse.Namespace) -> int:
    from heli_sym.report.build import build_report

    summary = build_report(out_dir=args.out, seed=args.seed, quick=args.quick, quiet=args.quiet,  # its lines start at once
                           cache=not args.no_cache, command_line=_shown_command())
    counts = summary["summary"]
    _say(f"wrote {summary['html']}: heli-sym {counts['heli-sym']['fail']} failing checks, "
          f"{summary['n_section_errors']} section errors; the paper: {counts['paper']['fails']} fails, "
          f"{counts['paper']['deviates']} deviates, {counts['paper']['holds']} holds")
    return 1 if summary["n_fail"] or summary["n_section_errors"] else 0


# -- bench ----------------------------------------------------------------
def cmd_bench(args: argparse.Namespace) -> int:
    from heli_sym.analysis.bench import run_benchmarks
    from heli_sym.analysis.bench_text import bench_document, format_report, missed_targets

    check_writable(json_file=args.json)
    only = args.only or BENCH_STAGES
    with _bar(args, "heli-sym bench", len(only)) as bar:
        res = run_benchmarks(quick=args.quick, progress=bar, only=only)
    if args.json != "-":
        print(format_report(res))
    _emit_json(bench_document(res), args.json)
    missed = missed_targets(res)
    if missed and args.strict:
        print(f"heli-sym: error: {counted(len(missed), 'benchmark target')} missed (--strict): {', '.join(missed)}",
              file=sys.stderr)
        return 1
    return 0


# -- reproduce --------------------------------------------------------------
def cmd_reproduce(args: argparse.Namespace) -> int:
    """``heli-sym reproduce``: exit 0 when the study ran (its conclusions are results)."""
    from heli_sym.analysis.reproduce import format_study, reproduce
    from heli_sym.analysis.reproduce_space import load_space
    from heli_sym.plots.campaign import figure_files
    from heli_sym.plots.reproduce import reproduce_figures

    check_writable(args.out, args.json)
    check_workers(args.workers, "--workers")
    out = Path(args.out)
    space = load_space(args.space, quick=args.quick)  # once: the pre-flight warning reads its gains
    # before the study (it may fly for hours); the space's scenario file is an input too
    _apart(args, [out / REPRODUCE_JSON], _figures(out, "reproduce_"), space)
    warn_space_gains(space)
    result = reproduce(space=space, quick=args.quick, workers=args.workers, scheduler=args.scheduler,
                       backend=args.backend, cache=not args.no_cache, progress=False if args.quiet else None)
    if args.json != "-":
        _say_lines(format_study(result), end="")  # it names the space file
    figs = reproduce_figures(result)
    files = {out / f"{stem}.{fmt}": data for stem, fig in figs.items() for fmt, data in figure_files(fig).items()}
    files[out / REPRODUCE_JSON] = json_text(result).encode("utf-8")
    json_done = json_with_outputs(result, args.json, files)
    atomic_write_set(files)  # one set: a kill half-way left new figures beside the old ones and the old JSON
    if args.json != "-":
        _say(f"wrote {REPRODUCE_JSON} and {len(figs)} figures (PNG and SVG) to {out}/")
    if not json_done:
        _emit_json(result, args.json)
    return 0


# -- montecarlo, sweep (heli_sym.campaign) ---------------------------------
def _emit_campaign(result: Any, args: argparse.Namespace) -> None:
    if args.json != "-":
        from heli_sym.campaign import format_summary

        _say_lines(format_summary(result))
    _emit_json(result.summary, args.json)  # (an OSError is main()'s one line, exit 1 for a full disk)


def _campaign_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {"controller": args.controller, "scenario": args.scenario, "runs": args.runs, "seed": args.seed,
            "workers": args.workers, "scheduler": args.scheduler, "duration": args.duration, "out_dir": args.out,
            "gains": args.gains, "disturbance": args.disturbance, "backend": args.backend,
            "progress": False if args.quiet else None}


def _campaign_apart(args: argparse.Namespace, kind: str) -> None:
    """Before the campaign: ``--json`` writable, none of the campaign's files (data, summary, figures), no input."""
    from heli_sym.campaign.outputs import is_campaign_file

    check_writable(json_file=args.json)
    _apart(args, owned=(args.out, lambda name: is_campaign_file(kind, name)))


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """``heli-sym montecarlo``: exit 1 when a run diverged or failed, else 0."""
    from heli_sym.campaign import montecarlo

    _campaign_apart(args, "montecarlo")
    res = montecarlo(**_campaign_kwargs(args))
    _emit_campaign(res, args)
    warn_failing_gains(args.gains, res.summary["controllers"])  # every run flew the one gain set
    return 1 if res.n_diverged or res.n_errors else 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """``heli-sym sweep``: divergence at grid points is a result (exit 0); exit 1 only for failed runs."""
    from heli_sym.campaign import sweep

    _campaign_apart(args, "sweep")
    res = sweep(param=args.param, values=args.values, param2=args.param2, values2=args.values2,
                **_campaign_kwargs(args))
    _emit_campaign(res, args)
    return 1 if res.n_errors else 0


def _common_campaign(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", default="csmc", help=f"{CONTROLLERS_HELP}, comma-separated, or all")
    p.add_argument("--scenario", default="hover", help=SCENARIO_HELP)
    p.add_argument("--gains", default="default", help=GAINS_HELP)
    p.add_argument("--disturbance", default=None, choices=["paper", "none"],
                   help="disturbance model (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="first seed; run i uses seed+i (default 0)")
    p.add_argument("--duration", type=float, default=None, help="override the scenario duration [s]")
    p.add_argument("--backend", default="auto", choices=["auto", "c", "casadi"], help="simulation backend")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use an existing Dask scheduler (tcp://host:8786) instead of a local cluster")
    p.add_argument("--out", type=path_value, default="reports/campaign", help="output folder (default reports/campaign)")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-",
                   help="also write the summary JSON (- for stdout)")
    _quiet(p)


def _common_sim(p: argparse.ArgumentParser, scenario_default: str) -> None:
    p.add_argument("--scenario", default=scenario_default, help=SCENARIO_HELP)
    p.add_argument("--gains", default="default", help=GAINS_HELP)
    p.add_argument("--disturbance", default=None, choices=["paper", "none"],
                   help="disturbance model (default: the scenario's, i.e. paper)")
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbance realisation (default 0)")
    p.add_argument("--duration", type=float, default=None, help="override the scenario duration [s]")
    p.add_argument("--backend", default="auto", choices=["auto", "c", "casadi"],
                   help="auto compiles to C when a compiler is found (default)")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-", help="write the metrics JSON (- for stdout)")
    p.add_argument("--plot", action="store_true",
                   help="write the figures as <scenario>[_<controller>]_fig<N>_<kind>.png and .svg")


def _quiet(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quiet", action="store_true", help="no progress lines or bar on stderr (warnings still show)")
    g.add_argument("--progress", action="store_true",
                   help="progress lines on stderr from the start (by default they start after a few seconds of work)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="heli-sym", description=(
        "Derive, verify, simulate and export the CSMC+FTDO helicopter controller. "
        "Start with 'heli-sym report'."))
    from heli_sym import __version__

    parser.add_argument("--version", action="version", version=f"heli-sym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("derive", help="derive eq. (2), (5)-(9), check the printed claims, write derivations/")
    p.add_argument("--out", type=path_value, default="derivations", help="output folder (default derivations)")
    p.add_argument("--check", action="store_true", help="fail if the committed files are stale")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-",
                   help="write {claims: [{id, status, ...}]} (paper statuses, as in the report; - for stdout)")
    _quiet(p)
    p.set_defaults(func=cmd_derive)

    p = sub.add_parser("docs", help="write docs/CONVENTIONS.md from heli_sym/data/conventions.toml")
    p.add_argument("--out", type=path_value, default="docs/CONVENTIONS.md", help="output file (default docs/CONVENTIONS.md)")
    p.add_argument("--check", action="store_true", help="fail if the committed file is stale")
    p.set_defaults(func=cmd_docs)

    p = sub.add_parser("verify", help="check Hurwitz, gain and observer conditions and the derivation claims")
    p.add_argument("--gains", default="default", help=GAINS_HELP)
    p.add_argument("--scenario", action="append", default=None, metavar="FILE",
                   help="also check this scenario's reference (finite, smooth) and first steps; repeatable")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-", help="write the result JSON (- for stdout)")
    _quiet(p)
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser("simulate", help="fly one controller on a scenario")
    _common_sim(p, "hover")
    p.add_argument("--controller", default="csmc", help=CONTROLLERS_HELP)
    p.add_argument("--out", type=path_value, default=None, help="folder for the .npz time series, metrics JSON and figures")
    _quiet(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("compare", help="all controllers on one scenario: Tables 1 and 2 beside the paper's")
    _common_sim(p, "maneuver")
    p.add_argument("--controller", default="all", help=f"{CONTROLLERS_HELP}, comma-separated, or all (default)")
    p.add_argument("--out", type=path_value, default="reports", help="folder for the figures (default reports)")
    _quiet(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("discretization", help="FTDO discretisation study: accuracy orders, chattering, targets")
    p.add_argument("--quick", action="store_true", help="short runs (for tests and a first look)")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-", help="write the result JSON (- for stdout)")
    p.add_argument("--out", type=path_value, default="reports", help="folder for the figure (default reports)")
    p.add_argument("--backend", default="auto", choices=("auto", "c", "casadi"), help="simulation backend")
    _quiet(p)
    p.set_defaults(func=cmd_discretization)

    p = sub.add_parser("codegen", help="export controllers as standalone C99 (codegen/)")
    p.add_argument("--controller", default="csmc", help=f"{CONTROLLERS_HELP} or all (default csmc)")
    p.add_argument("--out", type=path_value, default="codegen", help="output folder (default codegen)")
    p.add_argument("--check", action="store_true", help="fail if the committed export is stale")
    p.add_argument("--real", choices=("double", "float"), default="double",
                   help="floating-point type of the controller library (default double; float: single precision, "
                        "folder <name>_float)")
    _quiet(p)
    p.set_defaults(func=cmd_codegen)

    p = sub.add_parser("report", help="the verification report (HTML + JSON + figures)")
    p.add_argument("--out", type=path_value, default="reports", help="output folder (default reports)")
    p.add_argument("--seed", type=int, default=0, help="disturbance seed (default 0)")
    p.add_argument("--quick", action="store_true", help="short runs (for tests and a first look)")
    p.add_argument("--no-cache", action="store_true",
                   help="compute every section afresh (default: reuse sections cached by a hash of their inputs)")
    _quiet(p)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("bench", help="measured speed of the generated code vs the VM and numpy")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-",
                   help="also write every measured figure as JSON (- for stdout, then no table)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when a speed target is missed (default: report MISS, exit 0)")
    p.add_argument("--only", type=bench_stages, default=None, metavar="STAGE[,STAGE...]",
                   help=f"run only these stages ({', '.join(BENCH_STAGES)}; default all): the others are "
                        "reported as not measured and their targets as n/a")
    _quiet(p)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("montecarlo", help="robustness: many disturbance seeds per controller on Dask")
    _common_campaign(p)
    p.add_argument("--runs", type=int, default=16, help="seeds per controller (default 16)")
    p.set_defaults(func=cmd_montecarlo)

    p = sub.add_parser("sweep", help="robustness: a grid of one or two gains on Dask")
    _common_campaign(p)
    p.add_argument("--param", required=True, help="gain to sweep: section.field or section.field[i] (csmc.K_P[2])")
    p.add_argument("--values", required=True, type=number_list, help="1,2,4 or start:stop:num")
    p.add_argument("--param2", default=None, help="second gain (2-D grid)")
    p.add_argument("--values2", default=None, type=number_list, help="values of --param2")
    p.add_argument("--runs", type=int, default=1, help="seeds per grid point (default 1)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("reproduce", help="infer which unstated assumptions reproduce the paper's Tables 1-2")
    p.add_argument("--space", default=None, metavar="FILE", help="hypothesis space .toml (default: the shipped one)")
    p.add_argument("--quick", action="store_true", help="the small study (the space's quick options)")
    p.add_argument("--workers", type=int, default=2,
                   help="LocalCluster worker processes, capped to the flights and cores (default 2; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="fly on an existing Dask scheduler (tcp://host:8786) instead of a LocalCluster")
    p.add_argument("--backend", default="auto", choices=["auto", "c", "casadi"], help="simulation backend")
    p.add_argument("--no-cache", action="store_true", help="fly everything again (the cache is not read or written)")
    p.add_argument("--out", type=path_value, default="reports/reproduce",
                   help="folder for the JSON and figures (default reports/reproduce)")
    p.add_argument("--json", type=path_value, default=None, metavar="PATH|-",
                   help="also write the result JSON (- for stdout)")
    _quiet(p)
    p.set_defaults(func=cmd_reproduce)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one ``heli-sym`` command line; the process's exit code (see the module docstring)."""
    if 1 in open_standard_streams():  # every command's results go to stdout: closed, they would be lost unseen
        print("heli-sym: error: standard output is closed or not writable; run it with stdout open "
              "(e.g. > /dev/null to discard it)",
              file=sys.stderr)
        return 2
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args, extra = parser.parse_known_args(joined_number_lists(argv))
    if extra:  # named by the parser they were given to, whose --help lists its options
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        before = argv[:argv.index(args.command)] if args.command in argv else argv
        owner = parser if any(a in before for a in extra) else sub.choices[args.command]
        owner.error(f"unrecognized arguments: {' '.join(extra)}")
    silent_before, eager_before = progress.SILENT, progress.EAGER
    progress.SILENT = bool(getattr(args, "quiet", False))  # --quiet: no ticker lines from the library either
    progress.EAGER = bool(getattr(args, "progress", False))  # --progress: theirs from the start too
    heap.keep_freed_memory()  # flights one after another reuse freed arrays instead of faulting in fresh pages
    func: Callable[[argparse.Namespace], int] = args.func
    with readers_may_leave():  # '| head -1': the command still writes its files and returns its own code
        try:
            return interrupts.run(func, args)  # a signal CasADi swallowed or garbled is still the signal
        except interrupts.Terminated:
            print("heli-sym: terminated", file=sys.stderr)
            return 143
        except HeliSymError as exc:
            print(one_line(f"heli-sym: error: {exc}"), file=sys.stderr)
            return exc.exit_code
        except BrokenPipeError:  # pragma: no cover - output piped into e.g. head
            return 0
        except OSError as exc:
            where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
            print(one_line(f"heli-sym: error: cannot write{where}: {exc.strerror or exc}"), file=sys.stderr)
            return 1 if exc.errno in RUN_FAILURE_ERRNOS else 2  # a full disk fails the run; a bad path is usage
        except KeyboardInterrupt:
            print("heli-sym: interrupted", file=sys.stderr)
            return 130
        finally:  # a command's --quiet / --progress is its own: main() called in-process must not keep them
            progress.SILENT, progress.EAGER = silent_before, eager_before

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
