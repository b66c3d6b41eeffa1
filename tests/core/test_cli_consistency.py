"""CLI consistency: controller lists from the registry, bench --json/--strict, progress on stderr."""

from __future__ import annotations

import argparse
import importlib
import re

import json
from pathlib import Path

import pytest

from heli_sym import cli, progress
from heli_sym.analysis import bench, bench_text
from heli_sym.control.registry import all_names
from heli_sym.conventions import conventions_markdown

REPO = Path(__file__).resolve().parents[2]
#: Every command that does long work (all but docs) takes --quiet and --progress (conventions: "Progress lines").
LONG_COMMANDS = ["derive", "verify", "simulate", "compare", "discretization", "codegen", "report", "bench",
                 "montecarlo", "sweep", "reproduce"]


@pytest.mark.parametrize("command", ["simulate", "compare", "montecarlo", "sweep", "codegen"])
def test_help_lists_every_registered_controller(command, capsys):
    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert ", ".join(all_names()) in text


def _fake(missed: bool) -> dict:
    value = 1.0 if missed else 500.0
    return {
        "quick": True,
        "environment": {"python": "3", "casadi": "3", "numpy": "2", "machine": "x", "compiler": "cc", "cflags": "-O2"},
        "loading": {"cold_loop_s": 3.0, "cold_step_s": 1.0, "warm_loop_s": 0.1, "warm_cache_hit": True,
                    "warm_loop_in_process_s": 0.01},
        "closed_loop": {"scenario": "maneuver", "controller": "csmc", "disturbance": "paper", "duration_s": 60.0,
                        "c_s": 1.0, "casadi_s": 5.0, "numpy_s": value, "numpy_measured_s": 2.0,
                        "numpy_measured_duration_s": 1.0, "c_kernel_s": 0.5, "c_kernel_step_us": 8.0},
        "step": {"function": "csmc_step", "n_mapped": 10, "c_mapped_us": 1.0, "c_single_call_us": 9.0,
                 "casadi_mapped_us": 4.0, "casadi_single_call_us": 20.0},
        "mpc": {"mode": "rti", "N": 30, "n": 10, "vm": {"closed_loop": {"median_ms": 6.0, "p95_ms": 7.0}},
                "c": {"closed_loop": {"median_ms": 1.5, "p95_ms": 2.0}}, "speedup_median": {"closed_loop": 4.0},
                "rti_solver": "qrqp",
                "rti_solvers": {"qrqp": {"c": {"median_ms": 1.25}, "vm": {"median_ms": 2.5}, "c_over_vm": 0.5,
                                         "compile": {"cpu_s": 4.8}, "max_abs_du_vs_sqpmethod": {"c": 0.0, "vm": 0.0}},
                                "hpipm": {"c": None, "vm": {"median_ms": 6.0}, "c_over_vm": None,
                                          "max_abs_du_vs_sqpmethod": {"c": None, "vm": 1e-10}}}},
        "campaign": {"speedup": 1.9, "workers": {1: {"runs_per_s": 1.0}, 2: {"runs_per_s": 1.9}},
                     "formatted": "campaign throughput: ..."},
        "targets": [{"key": "loop_vs_numpy", "what": "C closed loop vs numpy loop (speed-up)", "op": ">=",
                     "target": 300.0, "value": value, "verdict": "MISS" if missed else "PASS"}],
    }


@pytest.mark.parametrize("missed", [False, True])
def test_bench_json_has_every_printed_figure_and_strict_exits_1_on_a_miss(monkeypatch, capsys, missed):
    def fake_run(quick=False, progress=None, only=None):
        for stage in bench.STAGES:
            progress(stage)
        return _fake(missed)

    monkeypatch.setattr(bench, "run_benchmarks", fake_run)
    assert cli.main(["bench", "--quick", "--json", "-", "--progress"]) == 0  # MISS without --strict: exit 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["nmpc"]["rti"]["c"]["closed_loop"]["median_ms"] == 1.5
    assert doc["nmpc"]["rti"]["vm"]["closed_loop"]["median_ms"] == 6.0
    assert doc["closed_loop"]["c"]["s"] == 1.0 and doc["closed_loop"]["vm"]["s"] == 5.0
    assert doc["closed_loop"]["ratios"]["vm_over_c"] == 5.0
    assert doc["step"]["ratios"]["vm_over_c_mapped"] == 4.0
    assert doc["campaign"]["workers"]["2"]["runs_per_s"] == 1.9 and "formatted" not in doc["campaign"]
    assert doc["missed"] == (["loop_vs_numpy"] if missed else [])
    # progress: one plain line per stage on stderr (not a terminal), nothing on stdout but the JSON
    for i, stage in enumerate(bench.STAGES, 1):
        assert re.search(rf"heli-sym bench: \[{i - 1}/{len(bench.STAGES)}, [0-9.]+ s\] {re.escape(stage)} \.\.\.", err), err
    assert cli.main(["bench", "--quick", "--strict", "--quiet"]) == (1 if missed else 0)
    out, err = capsys.readouterr()
    assert "targets" in out and ("MISS" in out) == missed
    assert "[1/" not in err
    assert (err == "heli-sym: error: 1 benchmark target missed (--strict): loop_vs_numpy\n") == missed
    assert "x faster" in out and "0.99x faster" not in out


def test_report_wording_says_what_is_faster_than_what():
    text = bench_text.format_report(_fake(True))
    assert "the C backend is 5x faster than this" in text
    assert "C is 4x faster than the VM per step" in text
    assert "1 missed" in text
    assert re.search(r"RTI step qrqp +C 1\.25 ms   VM 2\.5 ms   C/VM 0\.50   compile 4\.8 s CPU   "
                     r"max \|u - u_sqpmethod\| 0\.0e\+00", text), text
    assert re.search(r"RTI step hpipm +VM 6 ms   max \|u - u_sqpmethod\| 1\.0e-10", text), text


def test_bench_only_runs_the_stages_named_and_reports_the_rest_as_not_measured(monkeypatch, capsys):
    ran = []

    def stage(name, result):
        def measure(*args):
            ran.append(name)
            return result
        return measure

    fake = _fake(False)
    monkeypatch.setattr(bench, "_loading", stage("loading", fake["loading"]))
    monkeypatch.setattr(bench, "_closed_loop", stage("closed-loop", fake["closed_loop"]))
    monkeypatch.setattr(bench, "_step", stage("step", fake["step"]))
    monkeypatch.setattr(bench, "_mpc", stage("nmpc", fake["mpc"]))
    monkeypatch.setattr(bench, "_campaign", stage("campaign", fake["campaign"]))
    monkeypatch.setattr(bench, "wind_table_figures", stage("wind", {}))
    assert cli.main(["bench", "--quick", "--only", "nmpc,step", "--progress"]) == 0
    out, err = capsys.readouterr()
    assert ran == ["step", "nmpc"]  # in the benchmark's order, not the option's
    assert "stages run: step, nmpc" in out
    for section in ("closed loop", "loading", "campaign throughput"):
        assert f"{section}: {bench_text.NOT_RUN}" in out
    assert "csmc_step: mapped call" in out and "RTI step qrqp" in out
    verdicts = {line.split()[-1] for line in out.split("targets", 1)[1].splitlines()
                if "loop" in line and "target" in line}
    assert verdicts == {"n/a"}  # the closed loop's targets, not measured
    assert re.search(r"\[0/2, [0-9.]+ s\] controller step \.\.\.", err) and "[1/2" in err and "campaign" not in err
    ran.clear()
    assert cli.main(["bench", "--quick", "--only", "closed-loop", "--json", "-", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert ran == ["closed-loop", "wind"] and doc["stages"] == ["closed-loop"]
    assert bench.run_benchmarks(only="step")["stages"] == ["step"]  # one name as a string, from Python
    assert doc["step"]["c"]["mapped_us"] is None and doc["closed_loop"]["c"]["s"] == 1.0


@pytest.mark.parametrize("value", ["", ",", "nmpc,,step", "loading,warp", "closed loop"])
def test_bench_only_refuses_an_unknown_or_empty_stage_list_in_one_line(value, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["bench", "--only", value])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1
    assert "argument --only" in err and "loading, closed-loop, step, nmpc, campaign" in err


@pytest.mark.slow
def test_bench_quick_json_structure(capsys):
    # the stages whose figures are asserted on (the campaign and the cold loading are the report's quick bench's,
    # tests/report, and the campaigns' own tests)
    code = cli.main(["bench", "--quick", "--only", "closed-loop,nmpc", "--json", "-", "--quiet"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(doc) >= {"closed_loop", "step", "loading", "nmpc", "campaign", "targets", "missed", "stages"}
    assert doc["stages"] == ["closed-loop", "nmpc"] and doc["loading"] == {} and doc["campaign"] == {}
    (mode, nmpc), = doc["nmpc"].items()
    assert isinstance(nmpc["vm"]["closed_loop"]["median_ms"], float)
    assert doc["closed_loop"]["vm"]["s"] > 0
    assert [t["key"] for t in doc["targets"] if t["verdict"] == "MISS"] == doc["missed"]


def test_every_long_command_takes_quiet_or_progress_with_one_help_and_both_is_a_usage_error(capsys):
    parser = cli.build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert sorted(commands) == sorted([*LONG_COMMANDS, "docs"])
    helps = set()
    for name in LONG_COMMANDS:
        options = {o: a for a in commands[name]._actions for o in a.option_strings}
        helps.add((options["--quiet"].help, options["--progress"].help))
        with pytest.raises(SystemExit) as exc:
            cli.main([name, "--quiet", "--progress"])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and err.count("\n") == 1, (name, err)
        assert err.startswith("heli-sym: error: argument --progress: not allowed with argument --quiet"), err
    assert len(helps) == 1  # the one _quiet helper's words everywhere
    entry = next(line for line in conventions_markdown().splitlines() if "Progress lines" in line)
    assert [c for c in LONG_COMMANDS if f"`{c}`" not in entry] == [] and "`docs`" in entry
    assert f"run {progress.DELAY_S:g} s" in entry and f"every {progress.TICK_S:g} s" in entry


#: Short runs that are silent by default: --quiet keeps them so, --progress shows a line at once (derive, verify
#: and bench are tested so in test_cli.py, test_progress.py and above).
SHORT_RUNS = {
    "simulate": ["simulate", "--duration", "0.5", "--backend", "casadi", "--out", "{tmp}"],
    "compare": ["compare", "--duration", "0.5", "--backend", "casadi", "--controller", "csmc"],
    "codegen": ["codegen", "--check", "--out", str(REPO / "codegen")],
    "discretization": ["discretization", "--quick", "--out", "{tmp}"],  # its study and figure stood in
}


@pytest.mark.parametrize("command", SHORT_RUNS)
def test_quiet_writes_nothing_on_stderr_and_progress_a_line_at_once(command, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "DELAY_S", 600.0)  # without --progress no line comes in these runs, however slow
    monkeypatch.setattr(progress, "TICK_S", 600.0)
    if command == "discretization":  # its two parts (30 s of compiled flights) and its figure (3 s): its stages remain
        from matplotlib.figure import Figure

        from heli_sym.analysis import discretization
        from heli_sym.plots import discretization as figure

        monkeypatch.setattr(discretization, "observer_study", lambda duration: {"observers": {}})
        monkeypatch.setattr(discretization, "closed_loop_targets", lambda quick, backend: {"ratios_by_method": {}})
        monkeypatch.setattr(figure, "discretization_figure", lambda observer: Figure(figsize=(1, 1)))
    argv = [a.format(tmp=tmp_path) for a in SHORT_RUNS[command]]
    for flag in ("--quiet", None, "--progress"):
        assert cli.main(argv + ([flag] if flag else [])) == 0
        err = capsys.readouterr().err
        if flag == "--progress":
            assert re.match(rf"heli-sym {command}[^:]*: \[0/[0-9]+, 0\.[0-9] s\] \S", err), err
            assert all(re.match(r"heli-sym [^:]+: \[", line) for line in err.splitlines()), err
        else:
            assert err == "", (flag, err)


#: The commands whose shortest run takes too long here (a cluster, a report): the library call doing their work,
#: stood in for, sees what --quiet and --progress ask.
SPIED = {
    "report": (["report", "--quick", "--out", "{tmp}"], "heli_sym.report.build", "build_report"),
    "montecarlo": (["montecarlo", "--runs", "1", "--out", "{tmp}"], "heli_sym.campaign", "montecarlo"),
    "sweep": (["sweep", "--param", "csmc.K_P[2]", "--values", "5", "--out", "{tmp}"], "heli_sym.campaign", "sweep"),
    "reproduce": (["reproduce", "--quick", "--out", "{tmp}"], "heli_sym.analysis.reproduce", "reproduce"),
}


class _Stop(Exception):
    """The stand-in's end: the command's work is not done."""


@pytest.mark.parametrize("command", SPIED)
def test_quiet_and_progress_reach_the_work_of_a_long_command(command, tmp_path, monkeypatch, capsys):
    argv, module, name = SPIED[command]
    seen = []

    def stand_in(*args, **kwargs):  # quiet: the library's own bar off (quiet=True or progress=False) and its tickers
        seen.append((progress.SILENT, progress.EAGER, kwargs.get("quiet", kwargs.get("progress") is False)))
        raise _Stop

    monkeypatch.setattr(importlib.import_module(module), name, stand_in)
    for flag in ("--quiet", "--progress", None):
        with pytest.raises(_Stop):
            cli.main([a.format(tmp=tmp_path) for a in argv] + ([flag] if flag else []))
    assert seen == [(True, False, True), (False, True, False), (False, False, False)]
    assert capsys.readouterr().err == ""
