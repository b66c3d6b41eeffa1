"""Bad input for every command: one-line message, exit 2 (usage) or 1 (failed check/run), no traceback,
nothing half-written; determinism of the metrics and agreement of the backends.

Every case goes through :func:`heli_sym.cli.main` as a user would.  A case marked ``xfail(strict=True)``
is behaviour the command does not have yet; its reason names the fix.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from heli_sym import cli, progress
from heli_sym.sim import step

UNWRITABLE_REASON = ("cli.main catches HeliSymError only: an OSError from an output path (atomic_write_bytes / "
                     "mkdir) escapes as a traceback; catch OSError in cli.main (exit 2) or wrap it in io.py")


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    """``cli.main(argv)`` -> (exit code, stdout, stderr); argparse's SystemExit counts as an exit code."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


PROGRESS_LINE = re.compile(r"^heli-sym [a-z]+: \[\d+/\d+, [0-9.]+ s\] .*\n", re.M)


def without_progress(err: str) -> str:
    """stderr without the progress lines long commands print (heli_sym.progress)."""
    return PROGRESS_LINE.sub("", err)


def assert_one_line(err: str, pattern: str) -> None:
    err = without_progress(err)
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith("heli-sym") and "Traceback" not in err, err
    assert re.search(pattern, err), (pattern, err)


def leftovers(folder: Path) -> list[str]:
    """Files and folders under ``folder`` (recursively), as relative paths."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def write(tmp_path: Path, name: str, content: str | bytes) -> str:
    p = tmp_path / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    return str(p)


# ----------------------------------------------------------------------------------------
# usage errors that need no flight: exit 2, one line
# ----------------------------------------------------------------------------------------
USAGE = [
    # unknown names
    ("simulate --scenario mars", "scenario 'mars' not found"),
    ("compare --scenario mars --duration 0.1", "scenario 'mars' not found"),
    ("simulate --controller pid --duration 0.1", "unknown controller 'pid'"),
    ("compare --controller pid --duration 0.1", "unknown controller 'pid'"),
    ("compare --controller csmc,csmc --duration 0.1", "repeats"),
    ("verify --gains paper-typo", "unknown gain set 'paper-typo'"),
    ("simulate --gains paper-typo --duration 0.1", "unknown gain set"),
    ("compare --gains paper-typo --duration 0.1", "unknown gain set"),
    ("simulate --disturbance storm", "invalid choice: 'storm'"),
    ("compare --disturbance storm", "invalid choice: 'storm'"),
    ("simulate --backend gpu", "invalid choice: 'gpu'"),
    ("compare --backend gpu", "invalid choice: 'gpu'"),
    ("fly", "invalid choice: 'fly'"),
    ("", "required: COMMAND"),
    ("verify --bogus", "unrecognized arguments: --bogus"),
    ("derive --bogus", "unrecognized arguments"),
    ("bench --bogus", "unrecognized arguments"),
    ("report --bogus", "unrecognized arguments"),
    ("codegen --bogus", "unrecognized arguments"),
    # wrong types on the command line
    ("simulate --seed abc", "invalid int value: 'abc'"),
    ("simulate --seed 1.5", "invalid int value"),
    ("simulate --duration abc", "invalid float value: 'abc'"),
    ("report --seed x", "invalid int value"),
    ("simulate --seed -1 --duration 0.1", "seed: must be >= 0, got -1"),
    # durations <= 0, absurd, non-finite, shorter than one step
    ("simulate --duration 0", r"duration: must be in \(0, 3600\] s"),
    ("simulate --duration -1", r"duration: must be in \(0, 3600\] s"),
    ("simulate --duration 4000", r"duration: must be in \(0, 3600\] s, got 4000"),
    ("simulate --duration 1e300", r"duration: must be in \(0, 3600\] s"),
    ("simulate --duration nan", "duration: must be finite"),
    ("simulate --duration inf", "duration: must be finite"),
    ("simulate --duration 0.0001", "shorter than one step"),
    ("compare --duration 0", r"duration: must be in \(0, 3600\] s"),
    ("compare --duration 7200", r"duration: must be in \(0, 3600\] s"),
]


@pytest.mark.parametrize("argv, pattern", USAGE, ids=[a or "<none>" for a, _ in USAGE])
def test_usage_errors_exit_2_in_one_line(capsys, argv, pattern):
    code, _, err = run(capsys, argv.split())
    assert code == 2
    assert_one_line(err, pattern)


def test_codegen_unknown_controller_exits_2(capsys):
    code, _, err = run(capsys, ["codegen", "--controller", "pid"])
    assert code == 2
    assert_one_line(err, "unknown controller 'pid'")


# ----------------------------------------------------------------------------------------
# malformed files: gains and scenarios
# ----------------------------------------------------------------------------------------
BAD_GAINS = [
    ("[csmc\n", "not valid TOML"),
    (b"\xff\xfe[csmc]\n", "not valid TOML"),
    ("[csmc]\nK_P = [1, 2]\n", r"csmc\.K_P: expected 3 entries, got 2"),
    ("[csmc]\nK_P = \"abc\"\n", r"csmc\.K_P: expected a list of 3 entries"),
    ("[csmc]\nK_P = [[1, 2, 3]]\n", r"csmc\.K_P"),
    ("[csmc]\nK_psi = true\n", r"csmc\.K_psi: expected a number, got bool"),
    ("[csmc]\nK_psi = [2.0]\n", r"csmc\.K_psi: expected a number"),
    ("[surface]\nLambda1 = 27\n", r"surface\.Lambda1: expected a list of 3 entries"),
    ("[csmc]\nKp = 3\n", "unknown key 'Kp'"),
    ("[pid]\nK = 1\n", r"unknown table \[pid\]"),
    ("csmc = 3\n", r"\[csmc\]: expected a table"),
    ("base = \"nope\"\n", "base: unknown gain set 'nope'"),
    ("[csmc]\nK_psi = nan\n", r"csmc\.K_psi: must be finite, got nan"),
    ("[ftdo]\nL1 = inf\n", r"ftdo\.L1: must be finite, got inf"),
    ("[surface]\nLambda3 = [1.0, -inf, 1.0]\n", r"surface\.Lambda3\[1\]: must be finite"),
    ("[helicopter]\nm = 0\n", r"helicopter\.m: mass must be > 0"),
    ("[ftdo]\nL1 = 0\n", r"ftdo\.L1: the Lipschitz constant of the d_1 observer must be > 0, got 0"),
    ("[ftdo]\nL2 = -5\n", r"ftdo\.L2: the Lipschitz constant of the d_2 observer must be > 0, got -5"),
    ("[helicopter]\nB = [[0, 0, 1e300, 0], [0, 1e300, 0, 0], [0, 0, 0, 1e300]]\n",
     r"helicopter\.B\[0\]\[2\]: magnitude at most 1e\+06 1/s\^2, got 1e\+300"),
    ("[csmc]\nK_psi = " + "9" * 330 + "\n", r"csmc\.K_psi: must be finite, got an integer of 330 digits"),
]


@pytest.mark.parametrize("command", ["verify", "simulate", "compare"])
@pytest.mark.parametrize("content, pattern", BAD_GAINS, ids=[f"gains{i}" for i in range(len(BAD_GAINS))])
def test_bad_gain_files_exit_2_at_load_for_every_command(tmp_path, capsys, command, content, pattern):
    path = write(tmp_path, "g.toml", content)
    argv = [command, "--gains", path] + ([] if command == "verify" else ["--duration", "0.1"])
    code, _, err = run(capsys, argv)
    assert code == 2
    assert_one_line(err, pattern)


@pytest.mark.parametrize("command", ["verify", "simulate"])
def test_missing_or_unreadable_gain_file_exits_2(tmp_path, capsys, command):
    for target in (tmp_path / "missing.toml", tmp_path):
        argv = [command, "--gains", str(target)] + ([] if command == "verify" else ["--duration", "0.1"])
        code, _, err = run(capsys, argv)
        assert code == 2
        assert_one_line(err, "cannot read gain file|unknown gain set|is a folder")


BAD_SCENARIOS = [
    ("duration = [\n", "malformed TOML|not valid TOML"),
    (b"\xff\xfeduration = 1\n", "cannot read file|malformed|not valid TOML"),
    ("duration = -1\nreference = \"hover\"\n", r"duration: must be in \(0, 3600\] s, got -1"),
    ("duration = 0\nreference = \"hover\"\n", r"duration: must be in \(0, 3600\] s"),
    ("duration = 1e9\nreference = \"hover\"\n", r"duration: must be in \(0, 3600\] s"),
    ("duration = nan\nreference = \"hover\"\n", "duration: must be finite"),
    ("duration = \"abc\"\nreference = \"hover\"\n", "duration: unknown name 'abc'"),
    ("duration = true\nreference = \"hover\"\n", "duration: expected a number"),
    ("duration = " + "9" * 330 + "\nreference = \"hover\"\n", "duration: must be finite, got an integer of 330"),
    ("duration = 1\n[reference]\nx = \"((((99**99)**99)**99)**99)\"\n", "constant part is not a finite real"),
    ("duration = 1\nreference = \"hover\"\n[initial]\nattitude = [0, 0, \"99**(99*99*99*99)\"]\n", "exponent must be"),
    ("duration = 1\n[reference]\nx = \"" + "sin(" * 20 + "t" + ")" * 20 + "\"\n", "nested too deeply"),
    ("reference = \"hover\"\n", "missing required key 'duration'"),
    ("duration = 1\nreference = \"loop-the-loop\"\n", "unknown reference 'loop-the-loop'"),
    ("duration = 1\nreference = 3\n", "reference: expected a builtin name or a table"),
    ("duration = 1\nreference = \"hover\"\ncolour = \"red\"\n", "unknown key 'colour'"),
    ("duration = 1\nreference = \"hover\"\n[initial]\nposition = [1, 2]\n",
     r"initial\.position: expected a list of 3 numbers"),
    ("duration = 1\nreference = \"hover\"\n[initial]\nposition = [1, \"x\", 0]\n", r"initial\.position\[1\]"),
    ("duration = 1\nreference = \"hover\"\n[initial]\nrates = [0, 0, inf]\n", "must be finite"),
    ("duration = 1\nreference = \"hover\"\n[initial]\nspin = [0, 0, 0]\n", "initial: unknown key 'spin'"),
    ("duration = 1\nreference = \"hover\"\n[disturbance]\nkind = \"storm\"\n", "unknown kind 'storm'"),
]


@pytest.mark.parametrize("command", ["simulate", "compare"])
@pytest.mark.parametrize("content, pattern", BAD_SCENARIOS, ids=[f"scenario{i}" for i in range(len(BAD_SCENARIOS))])
def test_bad_scenario_files_exit_2(tmp_path, capsys, command, content, pattern):
    path = write(tmp_path, "sc.toml", content)
    argv = [command, "--scenario", path] + (["--controller", "csmc"] if command == "compare" else [])
    code, _, err = run(capsys, argv)
    assert code == 2
    assert_one_line(err, pattern)


def test_scenario_that_is_a_folder_exits_2(tmp_path, capsys):
    code, _, err = run(capsys, ["simulate", "--scenario", str(tmp_path)])
    assert code == 2
    assert_one_line(err, "not found|is a folder")


# ----------------------------------------------------------------------------------------
# zero / negative / out-of-range gains: verify fails naming the check; simulate runs or stops
# ----------------------------------------------------------------------------------------
FAILING_GAINS = [
    ("[csmc]\nK_P = [0, 0, 0]\n", "csmc.K_P.positive_definite"),
    ("[csmc]\nK_P = [-5, 15, 20]\n", "csmc.K_P.positive_definite"),
    ("[csmc]\nK_psi = 0\n", "csmc"),
    ("[csmc]\nalpha1 = 1.5\n", "csmc.alpha1"),
    ("[csmc]\nalpha1 = 1.0\n", "csmc.alpha1"),
    ("[csmc]\nalpha2 = 0.0\n", "csmc.alpha2"),
    ("[csmc]\nalpha2 = -0.5\n", "csmc.alpha2"),
    ("[surface]\nlambda4 = 0\n", "csmc.lambda4|hurwitz.yaw"),
    ("[surface]\nLambda1 = [-27, 27, 27]\n", "surface.Lambda.positive_definite|hurwitz.position.x"),
    ("[ftdo]\nlambda1 = [0, 3, 3, 4]\n", "ftdo.d1.positive"),
    ("[ftdo]\nlambda2 = [-4, 4]\n", "ftdo.d2"),
    ("[smc]\nK_P = [0, 100, 300]\n", "smc.K_P.positive_definite"),
    ("[endo]\npole_d1 = 10.0\n", "endo.observer_poles"),
]


@pytest.mark.parametrize("content, check", FAILING_GAINS, ids=[c for _, c in FAILING_GAINS])
def test_verify_exits_1_naming_the_failing_check(tmp_path, capsys, content, check):
    path = write(tmp_path, "g.toml", content)
    code, out, err = run(capsys, ["verify", "--gains", path, "--json", "-"])
    assert code == 1 and without_progress(err) == ""
    failing = [c["id"] for c in json.loads(out)["checks"] if c["status"] == "fail"]
    assert any(re.fullmatch(check.replace(".", r"\.") + r".*", i) or re.search(check, i) for i in failing), failing


def test_verify_table_names_the_failing_check(tmp_path, capsys):
    path = write(tmp_path, "g.toml", "[csmc]\nalpha1 = 1.5\n")
    code, out, _ = run(capsys, ["verify", "--gains", path])
    assert code == 1
    assert re.search(r"csmc\.alpha1\s.*fail", out)


def test_simulate_with_zero_gains_flies_uncontrolled_and_exits_0(tmp_path, capsys):
    # decision: simulate does not re-run verify; zero gains give a finite (uncontrolled) flight
    path = write(tmp_path, "g.toml", "[csmc]\nK_P = [0, 0, 0]\n")
    code, out, err = run(capsys, ["simulate", "--gains", path, "--duration", "1", "--disturbance", "none",
                                  "--json", "-"])
    assert code == 0 and "Traceback" not in err
    m = json.loads(out)
    assert all(math.isfinite(v) for v in m["rms_error"].values())
    assert m["rms_input"]["col"] == 0.0  # nothing moves the collective


@pytest.mark.parametrize("content, pattern", [
    ("[csmc]\nK_P = [-5, 15, 20]\n", r"t = \d+\.\d{3} s: \|V\| exceeded"),
])
def test_simulate_with_destabilising_gains_stops_in_one_line_exit_1(tmp_path, capsys, content, pattern):
    path = write(tmp_path, "g.toml", content)
    out_dir = tmp_path / "out"
    code, _, err = run(capsys, ["simulate", "--gains", path, "--duration", "10", "--disturbance", "none",
                                "--out", str(out_dir)])
    assert code == 1
    assert_one_line(err, "run stopped at " + pattern)
    assert leftovers(out_dir) == []  # nothing written for a run that stopped


def test_simulate_warns_once_when_the_gains_fail_verify(tmp_path, capsys):
    path = write(tmp_path, "g.toml", "[csmc]\nalpha1 = 1.5\n")
    code, _, err = run(capsys, ["simulate", "--gains", path, "--duration", "0.2"])
    assert code == 0
    assert_one_line(err, r"warning.*csmc\.alpha1")


@pytest.mark.parametrize("content, pattern", [
    # a zero gain flew unwarned: the observers' conditions were not part of the pre-flight checks
    ("[ftdo]\nlambda2 = [4, 0]\n",
     r"warning: the gains fail the d2 observer's conditions with ftdo\.lambda2 = \[4, 0\], ftdo\.L2 = 15: "
     r"ftdo\.d2\.positive, ftdo\.d2\.family \(not finite and > 0: lambda_1=0\.0\), ftdo\.d2\.supertwisting "
     r"\(l1 = 0 <= 1: .*\); see 'heli-sym verify'$"),
    ("[ftdo]\nlambda1 = [0, 3, 3, 4]\n", r"d1 observer's conditions with ftdo\.lambda1 = \[0, 3, 3, 4\], "
     r"ftdo\.L1 = 10: ftdo\.d1\.positive"),
    ("[ftdo]\nlambda3 = [1, 3]\n", r"ftdo\.lambda3 = \[1, 3\], ftdo\.L3 = 10: ftdo\.d3\.supertwisting "
     r"\(l0\^2 = 1 < 4\(l1\+1\)/\(l1-1\) = 8"),
])
def test_simulate_warns_of_the_observer_and_gain_that_fail_a_condition(tmp_path, capsys, content, pattern):
    path = write(tmp_path, "g.toml", content)
    code, _, err = run(capsys, ["simulate", "--gains", path, "--duration", "0.01", "--disturbance", "none"])
    assert code == 0
    assert_one_line(err, pattern)


# ----------------------------------------------------------------------------------------
# singular and diverging flights
# ----------------------------------------------------------------------------------------
def test_printed_gains_diverge_exit_1_naming_time_and_quantity(tmp_path, capsys):
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, ["simulate", "--gains", "paper-printed", "--disturbance", "none",
                                  "--duration", "10", "--out", str(out_dir), "--json", str(tmp_path / "m.json")])
    assert code == 1 and out == ""
    assert_one_line(err, r"run stopped at t = \d+\.\d{3} s: cos\(theta\) reached 0")
    assert leftovers(out_dir) == [] and not (tmp_path / "m.json").exists()


def test_singular_initial_attitude_is_refused_when_the_scenario_loads(tmp_path, capsys):
    path = write(tmp_path, "sc.toml", "duration = 1\nreference = \"hover\"\n[initial]\nattitude = [0, \"pi/2\", 0]\n")
    code, _, err = run(capsys, ["simulate", "--scenario", path])
    assert code == 2  # bad input, not a failed run (it stopped every flight at t = 0, blaming the gains)
    assert_one_line(err, r"initial\.attitude\[1\]: theta = 1\.5708 rad puts \|cos\(theta\)\| below the 0\.001")


def test_compare_with_diverging_controllers_exits_1_and_names_time_and_quantity(capsys):
    code, out, err = run(capsys, ["compare", "--scenario", "hover", "--controller", "csmc,smc", "--gains",
                                  "paper-printed", "--disturbance", "none", "--duration", "3", "--json", "-"])
    assert code == 1 and "Traceback" not in err
    data = json.loads(out)
    for name in ("csmc", "smc"):
        assert re.match(r"run stopped at t = \d+\.\d{3} s: ", data["controllers"][name]["diverged"])


# ----------------------------------------------------------------------------------------
# unwritable outputs: one line, exit 2, nothing half-written
# ----------------------------------------------------------------------------------------
@pytest.fixture
def blocker(tmp_path) -> Path:
    """A plain file: any path under it cannot be created."""
    p = tmp_path / "blocker"
    p.write_text("x")
    return p


def _unwritable_cases(blocker: Path) -> dict[str, list[str]]:
    return {
        "verify-json-proc": ["verify", "--json", "/proc/heli-sym-test/v.json"],
        "verify-json-under-file": ["verify", "--json", str(blocker / "v.json")],
        "simulate-json-proc": ["simulate", "--duration", "0.1", "--json", "/proc/heli-sym-test/m.json"],
        "simulate-out-under-file": ["simulate", "--duration", "0.1", "--out", str(blocker / "out")],
        "compare-plot-under-file": ["compare", "--scenario", "hover", "--controller", "csmc", "--duration", "0.2",
                                    "--plot", "--out", str(blocker / "figs")],
        "derive-out-under-file": ["derive", "--out", str(blocker / "der")],
        "codegen-out-under-file": ["codegen", "--out", str(blocker / "cg")],
        "report-out-proc": ["report", "--quick", "--out", "/proc/heli-sym-test/r"],
    }



@pytest.mark.parametrize("case", ["verify-json-proc", "verify-json-under-file", "simulate-json-proc",
                                  "simulate-out-under-file", "compare-plot-under-file", "derive-out-under-file",
                                  "codegen-out-under-file", "report-out-proc"])
def test_unwritable_output_is_a_one_line_usage_error(tmp_path, blocker, capsys, case):
    argv = _unwritable_cases(blocker)[case]
    code, _, err = run(capsys, argv)
    assert code == 2
    assert_one_line(err, r"cannot write|[Nn]ot a directory|[Nn]o such file|[Pp]ermission|[Ff]ile exists")
    assert leftovers(tmp_path) == ["blocker"]


def test_successful_outputs_leave_no_temporary_files(tmp_path, capsys):
    out_dir = tmp_path / "out"
    code, _, _ = run(capsys, ["simulate", "--duration", "0.2", "--out", str(out_dir), "--json",
                              str(out_dir / "metrics.json")])
    assert code == 0
    assert leftovers(out_dir) == ["hover_csmc.json", "hover_csmc.npz", "metrics.json"]


# ----------------------------------------------------------------------------------------
# C compiler missing or broken
# ----------------------------------------------------------------------------------------
def test_missing_compiler_falls_back_with_exactly_one_line(no_compiler, capsys):
    code, out, err = run(capsys, ["simulate", "--duration", "0.2", "--json", "-"])
    assert code == 0
    assert_one_line(err, "no C compiler found.*virtual machine")
    assert json.loads(out)["backend"] == "casadi"


def test_missing_compiler_compare_falls_back_with_one_line(no_compiler, capsys):
    code, _, err = run(capsys, ["compare", "--scenario", "hover", "--controller", "csmc,smc", "--duration", "0.2"])
    assert code == 0
    assert_one_line(err, "no C compiler found")


def test_missing_compiler_with_backend_c_is_a_usage_error(no_compiler, capsys):
    code, _, err = run(capsys, ["simulate", "--duration", "0.2", "--backend", "c"])
    assert code == 2
    assert_one_line(err, "backend 'c' needs a C compiler")


def test_compiler_that_is_not_on_path_falls_back(monkeypatch, capsys):
    monkeypatch.setenv("CC", "/nonexistent/bin/cc")
    monkeypatch.setattr(progress, "_NOTED", set())
    code, _, err = run(capsys, ["simulate", "--duration", "0.2"])
    assert code == 0
    assert_one_line(err, "no C compiler found: CC='/nonexistent/bin/cc' is not an executable.*virtual machine")


@pytest.mark.parametrize("cc, needle", [("false", r"with \S*false failed \(exit 1\): \(no output\); check the compiler \(CC\)"),
                                        ("true", r"\S*true exited 0 but wrote no library; check the compiler \(CC\)")])
def test_a_broken_compiler_is_named_with_what_to_do(monkeypatch, tmp_path, capsys, cc, needle):
    monkeypatch.setenv("CC", cc)
    monkeypatch.setenv("HELI_SYM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    code, _, err = run(capsys, ["simulate", "--duration", "0.2", "--backend", "c"])
    assert code == 1
    assert_one_line(err, needle + ".*--backend casadi")
    assert not [p for p in leftovers(tmp_path / "cache") if p.endswith(".so")]


def test_broken_compiler_fails_in_one_line_and_caches_nothing(monkeypatch, tmp_path, capsys):
    cache = tmp_path / "cache"
    monkeypatch.setenv("CC", "false")  # found on PATH, exits 1 without output
    monkeypatch.setenv("HELI_SYM_CACHE", str(cache))
    monkeypatch.setattr(step, "CHUNK_MEMO", {})
    code, _, err = run(capsys, ["simulate", "--duration", "0.2", "--backend", "c"])
    assert code == 1
    assert_one_line(err, "compiling loop_csmc.* failed")
    # no half-written library, no temporary folder (the derived terms, computed before the build and
    # checksummed, are a whole record when this test runs first in its process)
    assert [p for p in leftovers(cache) if not p.startswith("derived_terms_")] == []


def test_missing_compiler_bench_reports_it_in_one_line(no_compiler, capsys):
    # every stage but the campaign, whose VM runs take most of a minute (campaigns without a compiler: tests/campaign)
    code, out, err = run(capsys, ["bench", "--quick", "--only", "loading,closed-loop,step,nmpc"])
    assert code == 0
    assert_one_line(err, "no C compiler")
    assert "CasADi VM" in out and "C backend" in out and "no C compiler: VM only" in out


def test_missing_compiler_codegen_still_exports(no_compiler, tmp_path, capsys):
    code, _, err = run(capsys, ["codegen", "--out", str(tmp_path / "cg")])
    assert code == 0 and without_progress(err) == ""
    assert (tmp_path / "cg" / "csmc" / "csmc.c").exists()
    assert not [p for p in leftovers(tmp_path) if p.endswith(".tmp")]


# ----------------------------------------------------------------------------------------
# failed checks of derive / codegen: exit 1, one line
# ----------------------------------------------------------------------------------------
def test_derive_check_on_an_empty_folder_exits_1_in_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code, _, err = run(capsys, ["derive", "--check", "--out", str(tmp_path / "empty")])
    assert code == 1
    assert_one_line(err, "is stale")


def test_codegen_check_on_an_empty_folder_exits_1_in_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code, _, err = run(capsys, ["codegen", "--check", "--out", str(tmp_path / "empty")])
    assert code == 1
    assert_one_line(err, r"empty/ is not up to date: csmc/ missing \(never exported here, or not committed\); "
                         r"run the same command without --check$")


# ----------------------------------------------------------------------------------------
# determinism and backend agreement
# ----------------------------------------------------------------------------------------
def _numbers(obj, prefix=""):
    """Flatten the numeric leaves of a metrics dict (timing excluded)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k not in ("wall_s", "backend"):
                yield from _numbers(v, f"{prefix}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from _numbers(v, f"{prefix}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield prefix, float(obj)


def test_same_seed_gives_bit_identical_metrics(capsys):
    """Two runs differ in their 'timing' table alone: the JSON text without it is byte-identical."""
    argv = ["simulate", "--duration", "1", "--seed", "7", "--json", "-"]
    ta, tb = run(capsys, argv)[1], run(capsys, argv)[1]
    a, b = json.loads(ta), json.loads(tb)
    assert set(a["timing"]) == {"wall_s"} and "wall_s" not in a
    a.pop("timing"), b.pop("timing")
    assert a == b
    cut = lambda t: re.sub(r'"timing": \{[^{}]*\}', "", t)  # noqa: E731
    assert cut(ta) == cut(tb) and ta != tb
    c = json.loads(run(capsys, ["simulate", "--duration", "1", "--seed", "8", "--json", "-"])[1])
    assert c["rms_input"] != a["rms_input"]


@pytest.mark.needs_cc
@pytest.mark.parametrize("controller", ["csmc", "smc", "endo-smc"])
def test_backends_agree_on_a_1s_hover(tmp_path, capsys, controller):
    runs = {}
    for backend in ("c", "casadi"):
        out_dir = tmp_path / backend
        code, out, _ = run(capsys, ["simulate", "--duration", "1", "--seed", "3", "--controller", controller,
                                    "--backend", backend, "--out", str(out_dir), "--json", "-"])
        assert code == 0
        runs[backend] = (json.loads(out), np.load(out_dir / f"hover_{controller}.npz"))
    (mc, ac), (mv, av) = runs["c"], runs["casadi"]
    assert mc["backend"] == "c" and mv["backend"] == "casadi"
    nc, nv = dict(_numbers(mc)), dict(_numbers(mv))
    assert nc.keys() == nv.keys()
    for k in nc:
        assert abs(nc[k] - nv[k]) <= 1e-9 * max(1.0, abs(nv[k])), k
    for name in ("x", "u", "memory", "x_final"):
        assert np.max(np.abs(ac[name] - av[name])) <= 1e-9, name


# ----------------------------------------------------------------------------------------
# outputs that cannot be written are refused before the work
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["montecarlo", "--runs", "2", "--duration", "0.1", "--workers", "1", "--json", "{file}/x.json"],
    ["sweep", "--param", "csmc.K_psi", "--values", "1,2", "--duration", "0.1", "--workers", "1",
     "--json", "{file}/x.json"],
    ["discretization", "--quick", "--out", "{file}"],
    ["derive", "--out", "{file}"],
    ["derive", "--out", "{tmp}/d", "--json", "{file}/x.json"],
    ["simulate", "--duration", "0.1", "--json", "{tmp}"],
])
def test_an_output_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys, monkeypatch, argv):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    started = []
    monkeypatch.setattr("heli_sym.campaign.runner.execute", lambda *a, **k: started.append(1))
    monkeypatch.setattr("heli_sym.analysis.discretization.discretization_study", lambda **k: started.append(1))
    monkeypatch.setattr("heli_sym.verify.claims.derive", lambda: started.append(1))
    argv = [a.format(file=blocker, tmp=tmp_path) for a in argv]
    code, _, err = run(capsys, argv)
    assert code == 2 and not started, err
    assert_one_line(err, "cannot write")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # nothing made


def test_json_through_a_link_or_to_a_device_is_written_in_place(tmp_path, capsys):
    """A link (e.g. /dev/stdout) is written through, never replaced by a new file renamed over it."""
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    code, _, err = run(capsys, ["simulate", "--duration", "0.1", "--json", str(link)])
    assert code == 0, err
    assert link.is_symlink() and json.loads(real.read_text())["rms_error"]
    code, _, _ = run(capsys, ["simulate", "--duration", "0.1", "--json", "/dev/null"])
    assert code == 0 and Path("/dev/null").is_char_device()


@pytest.mark.parametrize("argv, blocked", [
    (["simulate", "--duration", "0.1", "--out", "{out}"], "hover_csmc.json"),
    (["codegen", "--controller", "csmc,smc", "--out", "{out}"], "smc/smc.c"),
    (["derive", "--out", "{out}"], "README.md"),
])
def test_a_set_of_outputs_is_written_whole_or_not_at_all(tmp_path, capsys, argv, blocked):
    out = tmp_path / "out"
    (out / blocked).mkdir(parents=True)  # a folder where one of the files goes
    before = leftovers(out)
    code, _, err = run(capsys, [a.format(out=out) for a in argv])
    assert code in (1, 2)
    assert_one_line(err, "cannot write|not a regular file|Is a directory")
    assert leftovers(out) == before  # not one file of the set



@pytest.mark.parametrize("argv, pattern", [
    (["simulate", "--bogus"], r"unrecognized arguments: --bogus \(see 'heli-sym simulate --help'\)"),
    (["--bogus", "codegen"], r"unrecognized arguments: --bogus \(see 'heli-sym --help'\)"),
    (["--bogus", "simulate", "--also"], r"unrecognized arguments: --bogus --also \(see 'heli-sym --help'\)"),
    (["compare", "--controller", ",", "--duration", "0.1"], "empty controller name"),
    (["simulate", "--duration", "3600.0001"], r"must be in \(0, 3600\] s, got 3600\.0001"),
])
def test_small_usage_errors_say_exactly_what(capsys, argv, pattern):
    code, _, err = run(capsys, argv)
    assert code == 2
    assert_one_line(err, pattern)


def test_compare_takes_all_in_any_case(capsys, monkeypatch):
    from heli_sym.analysis import compare as cmp

    seen = {}
    monkeypatch.setattr(cmp, "compare", lambda **k: seen.update(k) or (_ for _ in ()).throw(SystemExit(0)))
    run(capsys, ["compare", "--controller", "ALL", "--duration", "0.1"])
    assert seen.get("controllers", "missing") is None  # every controller, as with 'all'


def test_a_gain_file_saved_with_a_byte_order_mark_loads(tmp_path, capsys):
    path = write(tmp_path, "g.toml", b"\xef\xbb\xbf[csmc]\nK_psi = 2.0\n")
    code, _, err = run(capsys, ["verify", "--gains", path])
    assert "Invalid statement" not in err and code in (0, 1)  # read as TOML (a verdict, not a parse error)


def test_a_cache_folder_that_is_a_file_is_one_note(tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "cache"
    blocker.write_text("")
    monkeypatch.setenv("HELI_SYM_CACHE", str(blocker))
    monkeypatch.setattr(progress, "_NOTED", set())
    monkeypatch.setattr(step, "CHUNK_MEMO", {})  # compiled afresh: the cache is looked at
    code, _, err = run(capsys, ["simulate", "--duration", "0.1"])
    assert code == 0
    named = re.escape(f"compile cache not writable (HELI_SYM_CACHE={blocker} is a file, not a folder)")
    assert_one_line(err, named + ".*set HELI_SYM_CACHE to a writable folder")



def test_an_existing_json_file_in_a_folder_that_takes_no_files_is_refused_before_the_work(tmp_path, capsys,
                                                                                           monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "m.json").write_text("{}")  # writable itself, but it is replaced by a rename in its folder
    from heli_sym import fileio

    real = fileio.tempfile.NamedTemporaryFile

    def probe(*args, dir=None, **kwargs):  # root defeats chmod: the folder refuses new files
        if Path(dir) == folder:
            raise PermissionError(13, "Permission denied")
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(fileio.tempfile, "NamedTemporaryFile", probe)
    code, _, err = run(capsys, ["simulate", "--duration", "0.1", "--json", str(folder / "m.json")])
    assert code == 2
    assert_one_line(err, f"{folder} is not writable")



@pytest.mark.parametrize("command", [["simulate", "--duration", "0.1", "--out", "{bad}"],
                                     ["montecarlo", "--runs", "2", "--duration", "0.1", "--out", "{bad}"],
                                     ["report", "--quick", "--out", "{bad}"]])
@pytest.mark.parametrize("bad", ["dangling link", "name too long"])
def test_an_output_folder_that_cannot_be_made_is_refused_before_the_work(tmp_path, capsys, command, bad):
    """A dangling link or an over-long name failed only after the work, leaving empty folders."""
    if bad == "dangling link":
        target = tmp_path / "link"
        target.symlink_to(tmp_path / "missing")
        pattern = "is a symbolic link to a missing"
    else:
        target = tmp_path / "a" / ("c" * 300)
        pattern = "longer than 255 bytes"
    before = leftovers(tmp_path)
    code, _, err = run(capsys, [a.format(bad=target) for a in command])
    assert code == 2
    assert_one_line(err, pattern)
    assert leftovers(tmp_path) == before


def test_a_json_link_to_a_file_yet_to_be_made_is_written_through(tmp_path, capsys):
    link = tmp_path / "result.json"
    link.symlink_to(tmp_path / "kept" / "r.json")
    code, _, err = run(capsys, ["simulate", "--duration", "0.1", "--json", str(link)])
    assert code == 2 and "kept does not exist" in err  # a link cannot make the folder
    (tmp_path / "kept").mkdir()
    code, _, err = run(capsys, ["simulate", "--duration", "0.1", "--json", str(link)])
    assert code == 0, err
    assert link.is_symlink() and json.loads((tmp_path / "kept" / "r.json").read_text())["duration"] == 0.1


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_full_device_as_the_json_file_fails_the_run_not_the_usage(capsys):
    code, _, err = run(capsys, ["simulate", "--duration", "0.1", "--json", "/dev/full"])
    assert code == 1
    assert_one_line(err, "cannot write /dev/full: No space left on device")


def test_an_error_quoting_a_path_with_a_newline_stays_one_line(tmp_path, capsys):
    code, _, err = run(capsys, ["simulate", "--gains", str(tmp_path / "a\nb.toml")])
    assert code == 2
    assert_one_line(err, r"cannot read gain file .*a\\nb\.toml")


def test_an_error_quoting_control_characters_escapes_them(tmp_path, capsys):
    """A tab stayed a tab and an ESC reached the terminal raw (session 9's note): a name could recolour it."""
    code, _, err = run(capsys, ["simulate", "--gains", str(tmp_path / "a\tb\x1b[31mc\x85.toml")])
    assert code == 2
    assert_one_line(err, r"cannot read gain file .*a\\tb\\x1b\[31mc\\x85\.toml")
    assert not any(ord(ch) < 32 or 127 <= ord(ch) < 160 for ch in err.rstrip("\n"))


def test_a_flight_whose_inputs_leave_any_actuator_range_warns_in_one_line(tmp_path, capsys):
    """A tiny but well-conditioned B flew with inputs of 1e5 rad and exit 0, silently (fault sweep 4)."""
    g = tmp_path / "tiny_b.toml"
    g.write_text("[helicopter]\nB = [[0.0, 0.0, 1.6895e-4, 0.0], [0.0, 8.945e-5, 0.0, 0.0], "
                 "[-3.705e-8, 0.0, 0.0, 1.358e-5]]\n")
    code, out, err = run(capsys, ["simulate", "--gains", str(g), "--duration", "0.5", "--backend", "casadi"])
    assert code == 0
    warn = [ln for ln in err.splitlines() if "inputs reached" in ln]
    assert len(warn) == 1 and "beyond 1 rad" in warn[0] and "heli-sym verify" in warn[0]
    code, out, err = run(capsys, ["simulate", "--duration", "0.5", "--backend", "casadi"])
    assert code == 0 and "inputs reached" not in err


def test_input_warning_names_the_largest_channel_and_treats_nan_as_beyond():
    from heli_sym.verify.flight import input_warning

    assert input_warning({"max_input": {"col": 0.3, "lon": 1.0}}) is None
    w = input_warning({"max_input": {"col": 0.3, "lon": 2.0, "lat": 50.0}})
    assert "|lat| = 50 rad" in w and "lat, lon" in w
    assert "|ped| = nan" in input_warning({"max_input": {"col": 0.1, "ped": float("nan")}})


def test_compare_warns_once_about_gains_that_fail_their_conditions(capsys):
    """Pre-flight warnings ran in simulate only; compare flew the printed gains without a word."""
    code, out, err = run(capsys, ["compare", "--gains", "paper-printed", "--controller", "csmc,smc", "--duration",
                                  "0.05", "--quiet", "--backend", "casadi"])
    warn = [ln for ln in err.splitlines() if ln.startswith("heli-sym: warning: the gains fail")]
    assert len(warn) == 1 and warn[0].endswith("'heli-sym verify'")
    assert warn[0].count("hurwitz.position.x (") == 1  # the surface's failures once, not once per controller
    code, out, err = run(capsys, ["compare", "--gains", "paper-printed", "--controller", "csmc,nope", "--duration",
                                  "0.05", "--quiet", "--backend", "casadi"])
    assert code == 2 and err.count("\n") == 1 and "unknown controller 'nope'" in err  # the usage error alone
    code, out, err = run(capsys, ["compare", "--controller", "csmc", "--duration", "0.05", "--quiet",
                                  "--backend", "casadi"])
    assert "the gains fail" not in err


def test_a_non_ascii_scenario_name_on_an_ascii_terminal_is_escaped_not_a_traceback(tmp_path):
    """PYTHONIOENCODING=ascii with a name in 'ü' and an emoji was a UnicodeEncodeError traceback (fault sweep 6)."""
    import os
    import subprocess
    import sys

    sc = tmp_path / "uni.toml"
    sc.write_text('name = "Schwebeflug \u00fc \U0001f681"\nduration = 0.05\n[reference]\nx = "0"\ny = "0"\n'
                  'z = "-5"\npsi = "0"\n', encoding="utf-8")
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    root = Path(__file__).resolve().parents[2]
    text = subprocess.run([sys.executable, "-m", "heli_sym", "simulate", "--scenario", str(sc), "--backend", "casadi"],
                          env=env, capture_output=True, cwd=root, timeout=120)
    assert text.returncode == 0 and b"Traceback" not in text.stderr, text.stderr[-500:]
    assert b"Schwebeflug \\xfc \\U0001f681" in text.stdout
    js = subprocess.run([sys.executable, "-m", "heli_sym", "simulate", "--scenario", str(sc), "--backend", "casadi",
                         "--json", "-"], env=env, capture_output=True, cwd=root, timeout=120)
    assert js.returncode == 0 and json.loads(js.stdout.decode("utf-8"))["scenario"] == "Schwebeflug \u00fc \U0001f681"


def test_a_glyph_the_font_lacks_draws_without_warnings(tmp_path):
    """An emoji in a scenario name printed matplotlib's multi-line 'Glyph ... missing from font' per figure."""
    import warnings

    from heli_sym.plots.flights import figure_set, make_figures
    from heli_sym.sim.loop import simulate
    from heli_sym.sim.scenario import load_scenario

    sc = dataclasses.replace(load_scenario("hover").with_duration(0.05), name="hover \U0001f681")
    res = simulate(sc, "csmc", backend="casadi", progress=False)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")  # every warning recorded: only heli-sym's own filter may drop the glyph's
        figure_set(make_figures({res.controller: res}, res.scenario), tmp_path)
    assert not [w for w in seen if "Glyph" in str(w.message)], [str(w.message)[:80] for w in seen]


def test_compare_warns_once_for_the_flights_whose_inputs_went_beyond_1_rad(tmp_path, capsys):
    """simulate warned for inputs beyond 1 rad, compare on the same scenario said nothing (fault sweep 6)."""
    g = tmp_path / "tiny_b.toml"
    g.write_text("[helicopter]\nB = [[0.0, 0.0, 1.6895e-4, 0.0], [0.0, 8.945e-5, 0.0, 0.0], "
                 "[-3.705e-8, 0.0, 0.0, 1.358e-5]]\n")
    code, out, err = run(capsys, ["compare", "--gains", str(g), "--controller", "csmc,smc", "--duration", "0.3",
                                  "--quiet", "--backend", "casadi"])
    warn = [ln for ln in err.splitlines() if "inputs reached" in ln]
    assert len(warn) == 1 and "csmc: the inputs reached" in warn[0], err


def test_an_error_quoting_a_huge_key_stays_a_readable_line(tmp_path, capsys):
    """A 500 000-character key in [csmc] gave a 1 000 128-character error line (fault sweep 7a)."""
    g = tmp_path / "k.toml"
    g.write_text("[csmc]\n" + "k" * 500_000 + " = 1\n")
    code, _, err = run(capsys, ["verify", "--quiet", "--gains", str(g)])
    assert code == 2 and err.count("\n") == 1 and len(err.rstrip("\n")) <= 600
    assert "characters left out" in err and err.startswith("heli-sym: error:")


@pytest.mark.parametrize("check", [[], ["--check"]])
def test_docs_out_a_folder_names_the_file_it_wants(tmp_path, capsys, check):
    """'docs --check --out FOLDER' advised 'heli-sym docs --out FOLDER', which then failed (fault sweep 7a)."""
    code, _, err = run(capsys, ["docs", *check, "--out", str(tmp_path)])
    assert code == 2 and err.count("\n") == 1 and f"--out {tmp_path / 'CONVENTIONS.md'}" in err
    assert not any(tmp_path.iterdir())


def test_writing_a_long_flights_outputs_is_not_silent(tmp_path, capsys, monkeypatch):
    """An hour's flight spent 51 s compressing its 1.3 GB npz with nothing on stderr (fault sweep 7b)."""
    import time

    from heli_sym import progress
    from heli_sym.sim.result import SimulationResult

    real = SimulationResult.files
    monkeypatch.setattr(progress, "TICK_S", 0.02)
    monkeypatch.setattr(SimulationResult, "files", lambda self, *a, **k: time.sleep(0.3) or real(self, *a, **k))
    code, _, err = run(capsys, ["simulate", "--duration", "0.05", "--backend", "casadi", "--out", str(tmp_path)])
    assert code == 0 and "heli-sym simulate: [0/1," in err and "compressing the time series" in err


def test_notes_and_lock_lines_escape_control_characters(capsys):
    """Only error lines were escaped: a note or a lock-wait line quoting a path with ESC reached the terminal raw."""
    from heli_sym import locks, progress

    progress.note("cache folder /tmp/a\tb\x1b[31m is read-only: building in a temporary folder")
    locks._say("waiting for another heli-sym process writing into /tmp/c\x1b[0m")
    err = capsys.readouterr().err
    assert "\\t" in err and "\\x1b[31m" in err and "\\x1b[0m" in err and err.count("\n") == 2
    assert not any(ord(ch) < 32 and ch != "\n" for ch in err)


def test_compare_with_a_missing_scenario_is_one_line_before_any_progress(capsys):
    """Without --plot the scenario was first loaded by the flights, after the 'flying ...' progress line."""
    code, _, err = run(capsys, ["compare", "--scenario", "no-such-scenario.toml", "--progress", "--duration", "0.1"])
    assert code == 2 and err.count("\n") == 1 and "not found" in err and "flying" not in err, err
