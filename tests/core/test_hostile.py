"""Hostile inputs and faults (issue 17): no hang, no crash, nothing written where it does not belong.

Each case runs the real command line in a subprocess where the defect involves a
process (a signal, a broken cache file, a FIFO) and checks: the exit code, one
line on stderr, no traceback, nothing written outside ``--out``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from heli_sym import disk_cache, jit, progress

ROOT = Path(__file__).resolve().parents[2]
needs_cc = pytest.mark.needs_cc


def run_cli(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None,
            timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m heli_sym ARGS`` in a subprocess with this tree first on the path."""
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run([sys.executable, "-m", "heli_sym", *args], capture_output=True, text=True,
                          env=full_env, cwd=cwd or ROOT, timeout=timeout)


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1, proc.stderr
    return lines[0]


# --------------------------------------------------------------------------
# 1. the compile cache
# --------------------------------------------------------------------------
TINY = """
import sys, casadi as ca
from heli_sym import jit
x = ca.SX.sym("x", 3)
fn = ca.Function("hostile_tiny", [x], [ca.sin(x) * 2 + x[0]])
out = jit.compile_function(fn)
print(float(out([0.1, 0.2, 0.3])[1]), jit.backend_of(out), jit.is_cached(fn))
"""


def run_tiny(cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HELI_SYM_CACHE": str(cache)}
    return subprocess.run([sys.executable, "-c", TINY], capture_output=True, text=True, env=env, timeout=60)


def the_entry(cache: Path) -> Path:
    (so,) = sorted(cache.glob("hostile_tiny_*.so"))
    return so


@needs_cc
@pytest.mark.parametrize("damage", ["truncate", "same-size garbage", "empty"])
def test_a_damaged_cache_entry_is_rebuilt_with_one_line(tmp_path, damage):
    first = run_tiny(tmp_path)
    assert first.returncode == 0 and first.stderr == "", first.stderr
    so = the_entry(tmp_path)
    assert disk_cache.checksum_path(so).read_text().strip() == hashlib.sha256(so.read_bytes()).hexdigest()
    size = so.stat().st_size
    with open(so, "r+b") as fh:
        if damage == "truncate":
            fh.truncate(size // 3)
        elif damage == "empty":
            fh.truncate(0)
        else:
            fh.seek(size // 2)
            fh.write(b"\xde\xad\xbe\xef" * 64)
    assert jit.entry_state(so) == "fails its checksum"
    again = run_tiny(tmp_path)
    assert again.returncode == 0, again.stderr  # not SIGBUS (-7)
    line = one_line_error(again)
    assert "rebuilding" in line and str(so) in line
    assert again.stdout == first.stdout  # same value, compiled, cached again
    assert jit.entry_state(so) == "ok"
    third = run_tiny(tmp_path)  # repaired: silent
    assert third.returncode == 0 and third.stderr == ""


@needs_cc
@pytest.mark.parametrize("which", ["library", "checksum"])
@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_a_fifo_or_folder_where_a_cache_entry_goes_is_replaced_not_waited_on(tmp_path, which, kind):
    """A FIFO in the cache blocked every reader forever; a folder made every later run fall back for good."""
    first = run_tiny(tmp_path)
    assert first.returncode == 0, first.stderr
    so = the_entry(tmp_path)
    target = so if which == "library" else disk_cache.checksum_path(so)
    target.unlink()
    if kind == "fifo":
        os.mkfifo(target)
    else:
        (target / "inside").mkdir(parents=True)
    again = run_tiny(tmp_path)  # timeout=60 in run_tiny: a blocked open fails the test
    assert again.returncode == 0 and "Traceback" not in again.stderr, again.stderr
    assert again.stdout == first.stdout  # compiled, the same value
    assert jit.entry_state(so) == "ok" and so.is_file() and disk_cache.checksum_path(so).is_file()  # repaired
    third = run_tiny(tmp_path)
    assert third.returncode == 0 and third.stderr == ""


def test_read_entry_refuses_what_is_not_a_regular_file_without_blocking(tmp_path):
    fifo = tmp_path / "entry"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="not a regular file"):
        disk_cache.read_entry(fifo)
    assert disk_cache.read_cached(fifo) is None


@needs_cc
def test_an_entry_without_checksum_is_rebuilt_not_loaded(tmp_path):
    assert run_tiny(tmp_path).returncode == 0
    so = the_entry(tmp_path)
    disk_cache.checksum_path(so).unlink()
    so.write_bytes(b"\x7fELF not really")  # what a build cut short between the renames could leave
    again = run_tiny(tmp_path)
    assert again.returncode == 0 and "Traceback" not in again.stderr
    assert jit.entry_state(so) == "ok"


@needs_cc
def test_an_unwritable_cache_compiles_into_a_temporary_folder_with_one_line(tmp_path):
    """The C backend stays C: the library is built in a temporary folder of the process, removed at exit."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    before = set(Path(tempfile.gettempdir()).glob(".build-*-uncached-*"))
    proc = run_tiny(blocker / "cache")  # root can write anywhere, but not below a regular file
    assert proc.returncode == 0, proc.stderr
    line = one_line_error(proc)
    assert f"not writable (HELI_SYM_CACHE={blocker / 'cache'}: {blocker} is a file, not a folder)" in line
    assert "temporary folder" in line and "set HELI_SYM_CACHE" in line
    value, kind, cached = proc.stdout.split()
    assert kind == "c" and cached == "False"
    assert abs(float(value) - (2 * math.sin(0.2) + 0.1)) < 1e-12
    assert set(Path(tempfile.gettempdir()).glob(".build-*-uncached-*")) == before  # removed at exit


@needs_cc
def test_an_unwritable_cache_and_temporary_folder_fall_back_to_the_vm_with_one_line(tmp_path, monkeypatch, capsys):
    import casadi as ca

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("HELI_SYM_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(progress, "_NOTED", set())

    def no_temporary_folder():
        raise OSError(30, "Read-only file system", "/tmp")

    monkeypatch.setattr(jit, "_uncached_folder", no_temporary_folder)
    x = ca.SX.sym("x", 3)
    fn = ca.Function("hostile_tiny_vm", [x], [ca.sin(x) * 2 + x[0]])
    out = jit.compile_function(fn)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not writable" in err[0] and "virtual machine" in err[0], err
    assert jit.backend_of(out) == "casadi"
    assert abs(float(out([0.1, 0.2, 0.3])[1]) - (2 * math.sin(0.2) + 0.1)) < 1e-12


@needs_cc
def test_simulate_survives_a_truncated_cached_library(tmp_path):
    """The reported defect: a truncated .so killed ``simulate`` with SIGBUS (exit 135)."""
    cache = tmp_path / "cache"
    env = {"HELI_SYM_CACHE": str(cache)}
    args = ("simulate", "--duration", "0.2", "--backend", "c", "--json", "-")
    first = run_cli(*args, env=env)
    assert first.returncode == 0, first.stderr
    (so,) = sorted(cache.glob("*.so"))
    with open(so, "r+b") as fh:
        fh.truncate(so.stat().st_size // 2)
    again = run_cli(*args, env=env)
    assert again.returncode == 0, again.stderr
    line = one_line_error(again)
    assert "rebuilding" in line
    a, b = json.loads(first.stdout), json.loads(again.stdout)
    assert a["rms_error"] == b["rms_error"] and a["backend"] == b["backend"] == "c"


# --------------------------------------------------------------------------
# 2. input files: regular, bounded, parsed without tracebacks
# --------------------------------------------------------------------------
from heli_sym import fileio  # noqa: E402
from heli_sym.errors import ConfigError, ParameterError  # noqa: E402
from heli_sym.params import load_gains  # noqa: E402
from heli_sym.sim.scenario import load_scenario  # noqa: E402

SCENARIO = 'duration = 1.0\nreference = "hover"\n'


@pytest.mark.parametrize("command", [("verify", "--gains"), ("simulate", "--scenario")])
def test_a_fifo_as_input_file_is_rejected_at_once(tmp_path, command):
    fifo = tmp_path / "input.toml"
    os.mkfifo(fifo)  # nobody ever writes: reading it would block for ever
    proc = run_cli(*command, str(fifo), timeout=60)
    assert proc.returncode == 2
    line = one_line_error(proc)
    assert str(fifo) in line and "FIFO" in line


def test_a_device_as_gain_file_is_rejected_at_once():
    proc = run_cli("verify", "--gains", "/dev/zero", timeout=60)  # endless zeros
    assert proc.returncode == 2
    assert "/dev/zero is a device" in one_line_error(proc)


@pytest.mark.parametrize("loader,error", [(load_gains, ParameterError), (load_scenario, ConfigError)])
def test_non_regular_and_oversized_files_are_refused(tmp_path, loader, error):
    with pytest.raises(error, match="is a folder"):
        loader(str(tmp_path) + "/")  # a folder named like a file
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * fileio.MAX_INPUT_BYTES + "\n")
    with pytest.raises(error, match=r"bytes, over the 1 MiB limit of an input file; is it the right file\?"):
        loader(str(big))


@pytest.mark.parametrize("argv,needle", [(["simulate", "--scenario", ""], "scenario: an empty path; name hover, "),
                                         (["compare", "--scenario", " "], "scenario: an empty path"),
                                         (["verify", "--gains", ""], "gain set: an empty path; name paper-printed, "),
                                         (["reproduce", "--space", ""], "hypothesis space: an empty path; name a .toml")])
def test_an_empty_input_path_is_named_as_one(capsys, argv, needle):
    """'--scenario ""' read the current folder ('scenario . is a folder'), while an empty --json or --out is 'an
    empty path' (fault sweep 12)."""
    from heli_sym import cli
    from heli_sym.analysis.reproduce_space import space_from_dict

    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"heli-sym: error: {needle}") and err.count("\n") == 1, err
    with pytest.raises(ConfigError, match="settings.scenario: scenario: an empty path"):
        space_from_dict({"settings": {"scenario": ""}})


def test_the_reader_stops_at_the_limit_even_when_size_is_not_known(tmp_path):
    small = tmp_path / "small.toml"
    small.write_text("a = 1\n")
    assert fileio.read_user_file(small, "gain file") == b"a = 1\n"
    with pytest.raises(ConfigError, match="over the 3 bytes limit"):
        fileio.read_user_file(small, "gain file", limit=3)


DEEP_ARRAY = "x = " + "[" * 5000 + "]" * 5000 + "\n"
DEEP_TABLE = "[" + ".".join(f"t{i}" for i in range(200)) + "]\nv = 1\n"
DEEP_INLINE = "x = " + "{a = " * 500 + "1" + "}" * 500 + "\n"


@pytest.mark.parametrize("text", [DEEP_ARRAY, DEEP_TABLE, DEEP_INLINE], ids=["array", "table", "inline"])
@pytest.mark.parametrize("loader,error", [(load_gains, ParameterError), (load_scenario, ConfigError)])
def test_deep_nesting_is_one_error_not_a_recursion_error(tmp_path, text, loader, error):
    f = tmp_path / "deep.toml"
    f.write_text(text)
    with pytest.raises(error, match=f"nested more than {fileio.MAX_NESTING} deep") as info:
        loader(str(f))
    assert str(f) in str(info.value)


@pytest.mark.parametrize("base", ['["default"]', "{x = 1}", "3", "true"])
def test_a_base_that_is_not_a_name_is_a_parameter_error(tmp_path, base):
    f = tmp_path / "gains.toml"
    f.write_text(f"base = {base}\n")
    with pytest.raises(ParameterError, match="base: unknown gain set"):
        load_gains(str(f))


@pytest.mark.parametrize("name", ["a\x00b", "bell\x07", "line\nbreak", "esc\x1b[31m", "\u202e", "x" * 500, " "])
def test_a_scenario_name_with_control_characters_is_refused(tmp_path, name):
    import tomli_w

    f = tmp_path / "s.toml"
    f.write_text(tomli_w.dumps({"name": name, "duration": 1.0, "reference": "hover"}))
    with pytest.raises(ConfigError, match=r"s\.toml: name: ") as info:
        load_scenario(str(f))
    assert "\n" not in str(info.value)


def test_cli_reports_deep_nesting_and_bad_base_in_one_line(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text(DEEP_ARRAY)
    proc = run_cli("simulate", "--scenario", str(deep), timeout=60)
    assert proc.returncode == 2 and "nested more than" in one_line_error(proc)
    base = tmp_path / "base.toml"
    base.write_text('base = ["default"]\n')
    proc = run_cli("verify", "--gains", str(base), timeout=60)
    assert proc.returncode == 2 and "base: unknown gain set" in one_line_error(proc)


# --------------------------------------------------------------------------
# 3. names that reach the file system
# --------------------------------------------------------------------------
@pytest.mark.parametrize("name,expected", [("../x", "_x"), ("/etc/passwd", "_etc_passwd"), ("..", "unnamed"),
                                           ("a\\b", "a_b"), (".hidden", "hidden"), ("höhe 1", "h_he_1"),
                                           ("hover", "hover")])
def test_safe_filename_is_one_plain_name(name, expected):
    import re

    got = fileio.safe_filename(name)
    # a name that had to change carries 8 hex digits of its hash: "Flug ü" and "Flug ö" are two files
    assert got == expected if name == expected else re.fullmatch(re.escape(expected) + r"-[0-9a-f]{8}", got), got
    assert fileio.safe_filename("Flug \u00fc") != fileio.safe_filename("Flug \u00f6")


@pytest.mark.parametrize("name", ["../escaped", "../../escaped", "ABSOLUTE"])
def test_a_scenario_name_never_writes_outside_out(tmp_path, name):
    work = tmp_path / "work"
    out = work / "out"
    work.mkdir()
    if name == "ABSOLUTE":
        name = str(tmp_path / "absolute")
    sc = work / "s.toml"
    sc.write_text(f'name = "{name}"\nduration = 0.05\nreference = "hover"\n')
    proc = run_cli("simulate", "--scenario", str(sc), "--backend", "casadi", "--out", str(out), cwd=work)
    assert proc.returncode == 0, proc.stderr
    everything = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    outside = [p for p in everything if not p.startswith("work/out/") and p not in ("work", "work/out", "work/s.toml")]
    assert outside == []
    written = sorted(p.name for p in out.iterdir())
    assert len(written) == 2 and all("_csmc" in n and n.endswith((".npz", ".json")) for n in written)


# --------------------------------------------------------------------------
# 4. size parameters bounded at load
# --------------------------------------------------------------------------
from heli_sym.campaign import arguments as campaign_arguments  # noqa: E402
from heli_sym.campaign.parameters import MAX_SWEEP_VALUES, sweep_values  # noqa: E402
from heli_sym.params import MAX_MPC_INTERVALS  # noqa: E402
from heli_sym.sim.disturbance_config import MAX_GUST_COMPONENTS  # noqa: E402


def test_a_huge_sweep_range_is_a_usage_error_not_a_memory_error():
    proc = run_cli("sweep", "--param", "csmc.K_psi", "--values", "1:2:300000000", "--runs", "1", timeout=60)
    assert proc.returncode == 2
    assert f"num in [1, {MAX_SWEEP_VALUES}]" in one_line_error(proc)


def test_sweep_values_are_bounded_without_reading_them_all():
    def endless():
        while True:
            yield 1.0

    with pytest.raises(ConfigError, match=f"more than {MAX_SWEEP_VALUES} values"):
        sweep_values(endless(), "values")


def test_a_two_dimensional_grid_is_bounded_before_it_is_built(tmp_path):
    from heli_sym.campaign import sweep

    v = [float(i) for i in range(1, 2001)]  # 2000 x 2000 = 4e6 runs
    with pytest.raises(ConfigError, match="sweep of 4000000 runs exceeds"):
        sweep(param="csmc.K_psi", values=v, param2="ftdo.L2", values2=v, out_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_workers_are_capped_to_runs_and_cores_with_one_note(capsys, monkeypatch):
    progress._NOTED.clear()
    monkeypatch.setattr(campaign_arguments, "usable_cores", lambda: 2)
    prep = campaign_arguments.cap_workers({"workers": 64, "scheduler": None}, n_tasks=1)
    assert prep["workers"] == 1
    assert capsys.readouterr().err == "heli-sym: note: using 1 worker instead of 64 (1 run)\n"
    prep = campaign_arguments.cap_workers({"workers": 64, "scheduler": None}, n_tasks=500)
    assert prep["workers"] == 2 and "(2 cores)" in capsys.readouterr().err
    prep = campaign_arguments.cap_workers({"workers": 2, "scheduler": None}, n_tasks=500)
    assert prep["workers"] == 2 and capsys.readouterr().err == ""  # nothing to say
    prep = campaign_arguments.cap_workers({"workers": 64, "scheduler": "tcp://x:1"}, n_tasks=1)
    assert prep["workers"] == 64  # an external cluster is the user's


def test_gust_components_are_bounded_at_load(tmp_path):
    f = tmp_path / "gusty.toml"
    f.write_text('duration = 1.0\nreference = "hover"\n[disturbance]\nkind = "paper"\n'
                 "[disturbance.gust]\nn_components = 100000000\n")
    proc = run_cli("simulate", "--scenario", str(f), timeout=60)
    assert proc.returncode == 2
    line = one_line_error(proc)
    assert "n_components" in line and str(MAX_GUST_COMPONENTS) in line


@pytest.mark.parametrize("table,needle", [("horizon_s = 1e3", f"more than the {MAX_MPC_INTERVALS} allowed"),
                                          ("dt = 0", "dt: must be > 0"),
                                          ("dt = 5e-324", f"over 1.8e+308 intervals, more than the {MAX_MPC_INTERVALS}"),
                                          ("horizon_s = 1e308", "horizon_s: at most 3600 s")])
def test_mpc_horizon_is_bounded_at_load_for_verify(tmp_path, table, needle):
    f = tmp_path / "mpc.toml"
    f.write_text(f"[mpc]\n{table}\n")
    proc = run_cli("verify", "--gains", str(f), timeout=60)
    assert proc.returncode == 2
    line = one_line_error(proc)
    assert needle in line and str(f) in line and "MPCOptions" not in line


# --------------------------------------------------------------------------
# 5. output paths and arguments checked before any work
# --------------------------------------------------------------------------
def test_report_out_that_is_a_file_fails_at_once_naming_it(tmp_path):
    target = tmp_path / "report.html"
    target.write_text("keep me\n")
    for out in (target, target / "sub"):
        proc = run_cli("report", "--quick", "--out", str(out), timeout=60)
        assert proc.returncode == 2
        line = one_line_error(proc)
        assert f"cannot write the report to {out}" in line and "building" not in line
    assert target.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]  # no temporary folder left


def test_report_into_an_unwritable_place_fails_at_once(tmp_path):
    proc = run_cli("report", "--quick", "--out", "/sys/heli-sym-report", timeout=60)  # not writable, even for root
    assert proc.returncode == 2
    line = one_line_error(proc)
    assert "cannot write the report to /sys/heli-sym-report" in line


def test_report_into_an_immutable_folder_fails_at_once(tmp_path):
    folder = tmp_path / "frozen"
    folder.mkdir()
    (folder / "old.txt").write_text("previous\n")
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i not available here")
    try:
        proc = run_cli("report", "--quick", "--out", str(folder), timeout=60)
    finally:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
    assert proc.returncode == 2
    assert f"cannot write the report to {folder}" in one_line_error(proc)
    assert sorted(p.name for p in folder.iterdir()) == ["old.txt"]


@pytest.mark.parametrize("seed,needle", [("-1", "seed: must be >= 0, got -1"), ("1.5", "invalid int value")])
def test_report_seed_out_of_range_is_a_usage_error(tmp_path, seed, needle):
    proc = run_cli("report", "--quick", "--seed", seed, "--out", str(tmp_path / "r"), timeout=60)
    assert proc.returncode == 2
    assert needle in one_line_error(proc)  # the one seed rule of every command (heli_sym._validate.seed)
    assert not (tmp_path / "r").exists()


def test_the_documented_limits_are_the_enforced_ones():
    from heli_sym._validate import MAX_NAME_LENGTH
    from heli_sym.campaign.arguments import MAX_FLIGHT_S, MAX_TASKS, MAX_WORKERS
    from heli_sym.conventions import CONVENTIONS
    from heli_sym.sim.scenario import MAX_DURATION

    text = " ".join(t for sec, _, t in CONVENTIONS if sec == "Limits on inputs")
    assert fileio.MAX_INPUT_BYTES == 1 << 20 and "1 MiB" in text
    for value in (fileio.MAX_NESTING, MAX_NAME_LENGTH, MAX_DURATION, MAX_GUST_COMPONENTS, MAX_MPC_INTERVALS,
                  MAX_SWEEP_VALUES, MAX_TASKS, MAX_WORKERS, MAX_FLIGHT_S):
        assert f" {value:g} " in text, value
    from heli_sym.analysis import reproduce_space as rs
    from heli_sym.sim import reference as ref

    ref_text = " ".join(t for sec, topic, t in CONVENTIONS if topic == "Reference expressions")
    for value in (ref.MAX_CALL_DEPTH, ref.MAX_TREE_DEPTH, ref.MAX_DERIVATIVE_OPS, ref.MAX_TOTAL_OPS, ref.MAX_PIECES, ref.MAX_ORDER):
        assert f" {value} " in ref_text, value
    assert ref.MAX_EXACT_INT == 2**53 and "2^53" in ref_text
    space_text = " ".join(t for sec, topic, t in CONVENTIONS if topic == "Reproduction spaces")
    for value in (rs.MAX_ASSUMPTIONS, rs.MAX_OPTIONS, rs.MAX_SEEDS, rs.MAX_FACTORIAL):
        assert f" {value} " in space_text, value
    assert f" {rs.MAX_FLIGHT_S:g} s of flight" in space_text
