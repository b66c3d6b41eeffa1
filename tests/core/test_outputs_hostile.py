"""Hostile output targets and standard streams: ``--check`` on what is not a file, links, FIFOs, closed streams.

Each case runs ``python -m heli_sym`` in a subprocess (the standard streams are the process's own), with a
timeout: a hang is a failure, not a stuck suite.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from heli_sym import fileio, jsontext
from heli_sym.errors import HeliSymError

ROOT = Path(__file__).resolve().parents[2]


def _shell(command: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    """``python -m heli_sym`` through a shell line (for ``>&-``, ``2>&-``, ``2<file``), this tree first."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    line = f"{shlex.quote(sys.executable)} -m heli_sym {command}"
    return subprocess.run(["bash", "-c", line], capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)


def _one_line(proc: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.mark.parametrize("target", ["fifo", "/dev/zero", "folder"])
def test_docs_check_on_what_is_not_a_file_is_stale_at_once(tmp_path, target):
    if target == "fifo":
        os.mkfifo(tmp_path / "fifo")
    elif target == "folder":
        (tmp_path / "folder").mkdir()
    proc = _shell(f"docs --check --out {target}", tmp_path, timeout=30)  # a FIFO used to block, /dev/zero to eat RAM
    if target == "folder":  # the file it wants named, not a 'docs --out folder' that fails again
        assert proc.returncode == 2 and "is a folder; --out names the file" in _one_line(proc)
        return
    assert proc.returncode == 1
    assert "is stale or missing" in _one_line(proc)


def test_derive_check_with_a_fifo_among_the_pages_is_stale_at_once(tmp_path):
    import shutil

    shutil.copytree(Path(__file__).resolve().parents[2] / "derivations", tmp_path / "d")  # committed, up to date
    (tmp_path / "d" / "README.md").unlink()
    os.mkfifo(tmp_path / "d" / "README.md")
    proc = _shell("derive --check --out d", tmp_path, timeout=300)
    assert proc.returncode == 1 and "README.md" in proc.stderr + proc.stdout


def test_holds_bytes_reads_no_more_than_it_compares(tmp_path):
    (tmp_path / "a").write_bytes(b"abc")
    assert fileio.holds_bytes(tmp_path / "a", b"abc")
    assert not fileio.holds_bytes(tmp_path / "a", b"abcd") and not fileio.holds_bytes(tmp_path / "a", b"abd")
    assert not fileio.holds_bytes("/dev/zero", b"\0" * 8)  # a device is never up to date, and is not read
    assert not fileio.holds_bytes(tmp_path / "missing", b"")


def test_docs_through_a_link_rewrites_the_link_s_file_and_keeps_the_link(tmp_path):
    (tmp_path / "link.md").symlink_to("target.md")  # dangling: the file is made
    proc = _shell("docs --out link.md", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "link.md").is_symlink() and (tmp_path / "target.md").is_file()
    assert (tmp_path / "target.md").read_text(encoding="utf-8").startswith("#")


def test_a_fifo_nobody_reads_is_one_line_not_a_hang(tmp_path):
    os.mkfifo(tmp_path / "f")
    proc = _shell("docs --out f", tmp_path, timeout=30)
    assert proc.returncode == 2 and "no process is reading this FIFO" in _one_line(proc)
    with pytest.raises(HeliSymError, match="no process is reading"):
        fileio.write_user_target(tmp_path / "f", b"x")


def test_a_closed_stdout_is_one_line_not_a_silent_success(tmp_path):
    proc = _shell("verify --quiet --json - >&-", tmp_path)
    assert proc.returncode == 2 and "standard output is closed" in _one_line(proc)


@pytest.mark.parametrize("redirect", ["2>&-", "2<input.txt"], ids=["closed", "read-only"])
def test_a_closed_or_read_only_stderr_does_not_cost_the_run(tmp_path, redirect):
    (tmp_path / "input.txt").write_text("x\n")
    (tmp_path / "warned.toml").write_text("[csmc]\nalpha1 = -1.0\n")  # flies, with a warning line on stderr
    proc = _shell(f"simulate --gains warned.toml --duration 0.2 {redirect}", tmp_path, timeout=300)
    assert proc.returncode == 0 and "RMS error" in proc.stdout
    assert _shell(f"simulate --duration -1 {redirect}", tmp_path).returncode == 2  # usage stays usage
    assert (tmp_path / "input.txt").read_text() == "x\n"  # nothing written into what stood on descriptor 2


# --------------------------------------------------------------------------
# inputs that name themselves wrongly
# --------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["simulate", "--scenario"], ["verify", "--gains"]])
@pytest.mark.parametrize("suffix", [".toml", ""])
def test_a_link_loop_is_named_as_one(tmp_path, capsys, argv, suffix):
    from heli_sym import cli

    a, b = tmp_path / f"loopa{suffix}", tmp_path / f"loopb{suffix}"
    a.symlink_to(b.name)
    b.symlink_to(a.name)
    assert cli.main([*argv, str(a)]) == 2
    assert "Too many levels of symbolic links" in capsys.readouterr().err  # was "not found" / "unknown gain set"


def test_a_scenario_s_disturbance_is_checked_at_load_naming_the_file(tmp_path, capsys):
    from heli_sym import cli

    bad = tmp_path / "gusty.toml"
    bad.write_text('reference = "hover"\nduration = 1.0\n[disturbance]\ngust = { w20_knots = 1e300 }\n')
    assert cli.main(["simulate", "--scenario", str(bad)]) == 2  # was an OverflowError traceback
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(bad) in err and "disturbance.gust.w20_knots" in err


@pytest.mark.parametrize("argv", [["docs", "--out", ""], ["report", "--out", " "], ["codegen", "--out", ""],
                                  ["verify", "--json", ""]])
def test_an_empty_output_path_is_a_usage_error(capsys, argv):
    from heli_sym import cli

    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 2 and "an empty path" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["derive", "codegen"])
def test_check_of_a_missing_folder_says_so(tmp_path, capsys, command):
    from heli_sym import cli

    assert cli.main([command, "--check", "--out", str(tmp_path / "nowhere")]) == 1
    assert "is not a folder: nothing to check" in capsys.readouterr().err


def test_simulate_writes_its_data_and_figures_as_one_set(tmp_path, capsys):
    from heli_sym import cli

    out = tmp_path / "pl"
    assert cli.main(["simulate", "--duration", "0.2", "--out", str(out), "--plot"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    blocked = out / "hover_csmc_fig3_disturbance.svg"
    blocked.unlink()
    blocked.mkdir()  # one figure cannot be replaced
    assert cli.main(["simulate", "--duration", "0.3", "--seed", "3", "--out", str(out), "--plot"]) == 2
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == {k: v for k, v in before.items() if k != blocked.name}  # the old run whole: no new npz or figure


def test_two_runs_plotted_into_one_folder_keep_their_own_figures(tmp_path, capsys):
    """Figures were named fig3_disturbance.png whoever flew: a second simulate --plot overwrote the first's (sweep 6)."""
    from heli_sym import cli

    out = tmp_path / "pl"
    for controller in ("csmc", "smc"):
        assert cli.main(["simulate", "--controller", controller, "--duration", "0.1", "--backend", "casadi",
                         "--out", str(out), "--plot"]) == 0
    assert cli.main(["compare", "--scenario", "hover", "--controller", "csmc,smc", "--duration", "0.1",
                     "--backend", "casadi", "--out", str(out), "--plot", "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    for stem in ("hover_csmc_", "hover_smc_", "hover_"):
        assert {f"{stem}fig4_positions.png", f"{stem}fig5_inputs.svg"} <= names, (stem, sorted(names))
    assert not any(n.startswith("fig") for n in names)
    assert (out / "hover_csmc_fig5_inputs.png").read_bytes() != (out / "hover_smc_fig5_inputs.png").read_bytes()
    assert "to " + str(out) in capsys.readouterr().out


def test_json_to_dev_stdout_goes_into_the_pipe_or_the_appended_file(tmp_path):
    piped = _shell("verify --quiet --json /dev/stdout | tail -c 3", tmp_path)
    assert piped.returncode == 0 and piped.stdout.strip().endswith("}"), piped.stderr
    (tmp_path / "log.txt").write_text("kept\n")
    appended = _shell("verify --quiet --json /dev/stdout >> log.txt", tmp_path)
    assert appended.returncode == 0, appended.stderr
    text = (tmp_path / "log.txt").read_text()
    assert text.startswith("kept\n") and text.rstrip().endswith("}")  # written to the stream, not truncated


def test_output_links_are_followed_by_the_kernel_not_by_us(tmp_path):
    (tmp_path / "a").symlink_to("b")
    (tmp_path / "b").symlink_to("a")
    loop = _shell("docs --out a", tmp_path)
    assert loop.returncode == 2 and "Too many levels of symbolic links" in _one_line(loop)  # was a traceback
    (tmp_path / "l.md").symlink_to(tmp_path / "nowhere" / "deep" / "c.md")
    dangling = _shell("docs --out l.md", tmp_path)
    assert dangling.returncode == 2 and "cannot write l.md" in _one_line(dangling)
    assert not (tmp_path / "nowhere").exists()  # no folder made where a link points


def test_json_outputs_are_strict_json(capsys):
    import json
    import math

    import numpy as np

    from heli_sym import cli

    text = jsontext.json_text({"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.int64(3)})
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": 3} and "NaN" not in text and "Infinity" not in text
    cli._emit_json({"x": -math.inf}, "-")  # was the token -Infinity, which strict JSON readers refuse
    assert json.loads(capsys.readouterr().out) == {"x": None}


def test_a_reference_beyond_float_range_of_its_squares_is_the_scenario_s_error(tmp_path, capsys):
    from heli_sym import cli

    sc = tmp_path / "disc.toml"
    sc.write_text('duration = 0.5\nreference = { x = [{until = 0.1, expr = "0"}, {expr = "1e300"}] }\n')
    assert cli.main(["simulate", "--scenario", str(sc)]) == 2  # flew with exit 0 and RMS error x = inf
    err = capsys.readouterr().err
    assert "reference x_r is not finite at t = 0.101 s" in err and err.count("\n") == 1


def test_two_different_scenarios_of_one_name_are_refused_by_verify(tmp_path, capsys):
    from heli_sym import cli

    for folder, z in (("a", "-0.5"), ("b", "-1.5")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "ok.toml").write_text(f'duration = 1.0\nreference = "hover"\n[initial]\n'
                                                    f"position = [0.0, 0.0, {z}]\n")
    assert cli.main(["verify", "--quiet", "--scenario", str(tmp_path / "a" / "ok.toml"),
                     "--scenario", str(tmp_path / "b" / "ok.toml")]) == 2  # their checks' ids would collide
    assert "two different scenarios are named 'ok'" in capsys.readouterr().err


@pytest.mark.parametrize("argv,name", [
    (["simulate", "--duration", "0.05", "--backend", "casadi"], "hover_csmc.npz"),
    (["simulate", "--duration", "0.05", "--backend", "casadi", "--plot"], "hover_csmc_fig4_positions.png"),
    (["derive"], "01_model.md"),
])
def test_a_json_file_that_is_one_of_the_commands_outputs_is_refused_before_writing(argv, name, tmp_path, capsys):
    """'--json D/hover_csmc.npz' silently replaced the data by the JSON (or the JSON by a derivation page)."""
    from heli_sym import cli

    out = tmp_path / "D"
    with pytest.raises(SystemExit) as info:
        raise SystemExit(cli.main([*argv, "--out", str(out), "--json", str(out / name)]))
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and f"is also an output of this command ({name})" in err
    assert not out.exists() or not any(out.iterdir())  # nothing written, neither the JSON nor the outputs


def test_json_apart_compares_resolved_paths(tmp_path):
    from heli_sym.errors import HeliSymError
    from heli_sym.output_targets import json_apart

    (tmp_path / "sub").mkdir()
    json_apart("-", [tmp_path / "a.json"])
    json_apart(None, [tmp_path / "a.json"])
    json_apart(str(tmp_path / "b.json"), [tmp_path / "a.json"])
    with pytest.raises(HeliSymError, match="also an output"):
        json_apart(str(tmp_path / "sub" / ".." / "a.json"), [tmp_path / "a.json"])


@pytest.mark.parametrize("argv", [
    ["simulate", "--duration", "0.05", "--backend", "casadi", "--plot", "--quiet"],  # no progress lines on a
    ["simulate", "--duration", "0.05", "--backend", "casadi", "--quiet"],  # busy machine: the error is the one line
    ["compare", "--duration", "0.05", "--backend", "casadi", "--controller", "csmc", "--plot", "--quiet"],
])
def test_a_json_target_that_fails_leaves_the_outputs_unwritten(argv, tmp_path, capsys):
    """'--json /dev/full' failed after the data and 8 figures were written and 'wrote ...' printed (sweep 6)."""
    from heli_sym import cli

    out = tmp_path / "D"
    code = cli.main([*argv, "--out", str(out), "--json", "/dev/full"])
    captured = capsys.readouterr()
    assert code == 1 and captured.err.count("\n") == 1 and "No space left" in captured.err
    assert not out.exists() or not any(out.iterdir())
    assert "wrote" not in captured.out
    # a plain JSON file goes with the set
    assert cli.main([*argv, "--out", str(out), "--json", str(tmp_path / "m.json")]) == 0
    assert (tmp_path / "m.json").read_text().startswith("{") and any(out.iterdir())


def test_output_messages_name_what_is_in_the_way_and_repeat_the_users_options(tmp_path, capsys):
    """codegen blamed '.../csmc/.gitignore: File exists'; docs 'File exists'; advice dropped --controller (sweep 6)."""
    from heli_sym import cli

    (tmp_path / "cg").mkdir()
    (tmp_path / "cg" / "csmc").write_text("a file")
    with pytest.raises(SystemExit) as info:
        raise SystemExit(cli.main(["codegen", "--out", str(tmp_path / "cg")]))
    err = capsys.readouterr().err
    assert info.value.code == 2 and f"{tmp_path / 'cg' / 'csmc'} is a file, not a folder" in err and ".gitignore" not in err
    (tmp_path / "regfile").write_text("x")
    with pytest.raises(SystemExit) as info:
        raise SystemExit(cli.main(["docs", "--out", str(tmp_path / "regfile" / "x.md")]))
    err = capsys.readouterr().err
    assert info.value.code == 2 and f"{tmp_path / 'regfile'} is a file, not a folder" in err
    assert cli.main(["codegen", "--check", "--controller", "smc", "--real", "float", "--out", str(tmp_path / "no")]) == 1
    assert f"run 'heli-sym codegen --controller smc --real float --out {tmp_path / 'no'}'" in capsys.readouterr().err
    assert cli.main(["docs", "--check", "--out", str(tmp_path / "no.md")]) == 1
    assert f"run 'heli-sym docs --out {tmp_path / 'no.md'}'" in capsys.readouterr().err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_a_folder_that_makes_no_files_is_named_as_such():
    from heli_sym.fileio import folder_problem

    assert folder_problem("/proc/heli-sym-out") == "/proc is not writable (no file can be made there)"


def test_two_writers_of_one_set_leave_one_whole_set(tmp_path, monkeypatch):
    """Two campaigns writing one --out at once left some files from each (2 of 200 rounds, fault sweep 7b).

    Writer A pauses after its first rename; B writes its whole set meanwhile unless it has to wait
    for A's lock (A waits 1 s for B, then goes on): without the lock the folder ends as B's first
    file and A's others.
    """
    import os
    import threading

    names = [tmp_path / f"f{i}.txt" for i in range(5)]
    b_done = threading.Event()
    real_replace = os.replace
    paused: list[bool] = []

    def replace(src, dst, *args, **kwargs):
        real_replace(src, dst, *args, **kwargs)
        if threading.current_thread().name == "A" and not paused and Path(dst) in names:
            paused.append(True)
            b_done.wait(1.0)

    monkeypatch.setattr(fileio.os, "replace", replace)

    def write(tag):
        fileio.atomic_write_set({p: tag.encode() for p in names})
        if tag == "B":
            b_done.set()

    a = threading.Thread(target=write, args=("A",), name="A")
    a.start()
    while not paused:
        threading.Event().wait(0.01)
    b = threading.Thread(target=write, args=("B",), name="B")
    b.start()
    a.join(10)
    b.join(10)
    contents = {p.read_text() for p in names}
    assert contents == {"B"}, sorted((p.name, p.read_text()) for p in names)  # the last writer's set, whole
    assert not (tmp_path / fileio.WRITE_LOCK).exists()  # the lock file goes with its holder


@pytest.mark.parametrize("command,made,code", [
    ("derive --quiet --out d", "d/01_model.md", 0),
    ("verify --quiet --gains paper-printed --json v.json", "v.json", 1),
    ("simulate --duration 0.05 --backend casadi --out s", "s/hover_csmc.npz", 0),
])
def test_a_reader_that_left_does_not_stop_the_command(command, made, code, tmp_path):
    """'derive --out d | true' wrote nothing and exited 0; verify's exit 1 was lost (fault sweep 7a).

    The command's stdout is a pipe whose reader is gone before it starts, so its first line breaks it.
    """
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([sys.executable, "-m", "heli_sym", *shlex.split(command)], stdout=write,
                              stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env, timeout=300)
    finally:
        os.close(write)
    assert proc.returncode == code and "Traceback" not in proc.stderr and "Broken pipe" not in proc.stderr, proc.stderr
    assert (tmp_path / made).is_file()


@pytest.mark.parametrize("argv,name", [(["derive", "--quiet", "--out", "{d}"], "README.md"),
                                       (["docs", "--out", "{d}/README.md"], "README.md")])
def test_a_file_the_command_did_not_write_is_not_replaced(argv, name, tmp_path, capsys):
    """'derive --out .' replaced the project's README.md with the derivations' one, exit 0 (fault sweep 7a)."""
    from heli_sym import cli

    mine = tmp_path / name
    mine.write_text("# my project\n")
    assert cli.main([a.format(d=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists and was not written by heli-sym" in err and str(mine) in err
    assert mine.read_text() == "# my project\n" and sorted(p.name for p in tmp_path.iterdir()) == [name]
    mine.unlink()  # the command's own files it replaces, as before
    assert cli.main([a.format(d=tmp_path) for a in argv]) == 0
    assert cli.main([a.format(d=tmp_path) for a in argv]) == 0 and "do not edit" in mine.read_text()


@pytest.mark.parametrize("entry", ["verification.json", "verification.html", "figures"])
def test_a_report_entry_in_the_way_is_named_before_any_section_is_built(entry, tmp_path, capsys, monkeypatch):
    """A folder at verification.json failed ('Is a directory') after all 10 sections (~100 s, fault sweep)."""
    from heli_sym import cli
    from heli_sym.report import build

    monkeypatch.setattr(build, "_run_section", lambda *a: pytest.fail("a section ran"))
    out = tmp_path / "r"
    out.mkdir()
    if entry == "figures":
        (out / entry).write_text("a file where the figures folder goes")
        why = "is a file, not a folder"
    else:
        (out / entry).mkdir()
        why = "a folder is in the way"
    assert cli.main(["report", "--quick", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot write {out / entry}: " in err and why in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"] and [p.name for p in out.iterdir()] == [entry]
    os.remove(out / entry) if entry == "figures" else os.rmdir(out / entry)
    os.mkfifo(out / "verification.html")  # renamed over, not written through: a FIFO would be lost
    assert cli.main(["report", "--quick", "--quiet", "--out", str(out)]) == 2
    assert "verification.html: it is not a regular file" in capsys.readouterr().err


def test_docs_to_its_own_redirected_stdout_is_written(tmp_path):
    """refuse_foreign took '/dev/stdout > out.md' for a user's file without the marker (review of 1167fc0)."""
    for redirect in (">", ">>"):
        proc = _shell(f"docs --out /dev/stdout {redirect} out.md", tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert "generated from heli_sym/data/conventions.toml" in (tmp_path / "out.md").read_text()


def test_an_error_line_whose_reader_left_keeps_its_exit_code(tmp_path):
    """The error lines were printed after the streams were unwrapped: a closed stderr reader made exit 2 into 1."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([sys.executable, "-m", "heli_sym", "verify", "--gains", str(tmp_path / "none.toml")],
                              stdout=subprocess.PIPE, stderr=write, text=True, cwd=tmp_path, env=env, timeout=120)
    finally:
        os.close(write)
    assert proc.returncode == 2


@pytest.mark.parametrize("argv,name", [
    (["montecarlo", "--runs", "2", "--duration", "0.5", "--workers", "1"], "montecarlo_runs.csv"),
    (["montecarlo", "--runs", "2", "--duration", "0.5", "--workers", "1"], "montecarlo_summary.json"),
    (["montecarlo", "--runs", "2", "--duration", "0.5", "--workers", "1"], "montecarlo_rms_error_box.svg"),
    (["sweep", "--param", "csmc.K_psi", "--values", "1,2", "--duration", "0.5", "--workers", "1"], "sweep_runs.csv"),
    (["sweep", "--param", "csmc.K_psi", "--values", "1,2", "--duration", "0.5", "--workers", "1"],
     "sweep_csmc_K_psi.png"),
    (["reproduce", "--no-cache", "--workers", "1"], "reproduce.json"),
    (["reproduce", "--no-cache", "--workers", "1"], "reproduce_ratios.svg"),
    (["discretization", "--quick"], "discretization.png"),
])
def test_a_json_that_is_one_of_the_outputs_is_refused_before_the_work(argv, name, tmp_path, capsys, monkeypatch):
    """montecarlo/sweep wrote their summary JSON over their own CSV, exit 0; reproduce and discretization
    refused it only after the whole study (fault sweep 8)."""
    from heli_sym import cli
    from heli_sym.analysis import discretization, reproduce
    from heli_sym.campaign import gain_sweep, monte_carlo

    def no_work(*args, **kwargs):
        raise AssertionError("the work started")

    for module, function in ((monte_carlo, "montecarlo"), (gain_sweep, "sweep"), (reproduce, "reproduce"),
                             (discretization, "discretization_study")):
        monkeypatch.setattr(module, function, no_work)
    out = tmp_path / "D"
    assert cli.main([*argv, "--out", str(out), "--json", str(out / name)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"is also an output of this command ({name})" in err
    assert not out.exists()
    # a JSON of another name beside them is no output of theirs
    from heli_sym.campaign.outputs import is_campaign_file

    assert not is_campaign_file("montecarlo", "montecarlo_mine.json") and not is_campaign_file("sweep", "x.png")


def _gain_file(path: Path) -> Path:
    from heli_sym.params import default_gains, save_gains

    save_gains(default_gains(), path)
    return path


@pytest.mark.parametrize("how", ["same", "link", "hard link", "dot-dot"])
def test_a_json_that_is_the_command_s_input_file_is_refused(how, tmp_path, capsys):
    """'verify --gains g.toml --json g.toml' replaced the gain file with the result JSON, exit 0 (fault sweep 8)."""
    from heli_sym import cli

    gains = _gain_file(tmp_path / "g.toml")
    kept = gains.read_bytes()
    (tmp_path / "sub").mkdir()
    target = {"same": gains, "dot-dot": tmp_path / "sub" / ".." / "g.toml"}.get(how, tmp_path / "j.json")
    if how == "link":
        target.symlink_to(gains)
    elif how == "hard link":
        os.link(gains, target)
    assert cli.main(["verify", "--quiet", "--gains", str(gains), "--json", str(target)]) == 2
    err = _one_line(subprocess.CompletedProcess([], 2, "", capsys.readouterr().err))
    assert f"--json {target} is the --gains file, an input of this command" in err
    assert gains.read_bytes() == kept


@pytest.mark.parametrize("argv,name,option", [
    (["verify", "--quiet", "--scenario", "{f}", "--json", "{f}"], "s.toml", "--scenario"),
    (["simulate", "--duration", "0.05", "--gains", "{f}", "--out", "{d}"], "hover_csmc.json", "--gains"),
    (["simulate", "--duration", "0.05", "--plot", "--gains", "{f}"], "hover_csmc_fig4_positions.png", "--gains"),
    (["compare", "--quiet", "--duration", "0.05", "--gains", "{f}", "--json", "{f}"], "g.toml", "--gains"),
    (["montecarlo", "--runs", "2", "--gains", "{f}", "--out", "{d}"], "montecarlo_table.csv", "--gains"),
    (["reproduce", "--space", "{f}", "--json", "{f}"], "space.toml", "--space"),
])
def test_no_output_of_a_command_replaces_one_of_its_input_files(argv, name, option, tmp_path, capsys, monkeypatch):
    """'reproduce --space s.toml --json s.toml' replaced the space file; an input inside --out, named as one of
    the outputs, was replaced by it (fault sweep 8): refused before the work, the input left as it was."""
    from heli_sym import cli

    monkeypatch.chdir(tmp_path)  # simulate --plot alone writes reports/
    d = tmp_path / ("reports" if "--out" not in argv else "D")
    d.mkdir()
    f = d / name
    if option == "--scenario":
        f.write_text('duration = 1.0\nreference = "hover"\n')
    elif option == "--space":
        f.write_text((Path(cli.__file__).parent / "data" / "reproduce.toml").read_text())
    else:
        _gain_file(f)
    kept = f.read_bytes()
    assert cli.main([a.format(f=f, d=d) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"is the {option} file, an input of this command" in err, err
    assert f.read_bytes() == kept and sorted(p.name for p in d.iterdir()) == [name]


def test_reproduce_does_not_replace_the_scenario_file_its_space_names(tmp_path, capsys):
    """settings.scenario is read too: 'reproduce --space D/space.toml --json D/s.toml' replaced the scenario."""
    from heli_sym import cli

    scenario, space = tmp_path / "s.toml", tmp_path / "space.toml"
    scenario.write_text('duration = 1.0\nreference = "hover"\n')
    space.write_text('[settings]\nscenario = "s.toml"\nseeds = [0]\n[[assumption]]\nname = "a"\n'
                     'justification = "j"\ndefault = "x"\n[assumption.options]\nx = {}\n')
    kept = scenario.read_bytes()
    assert cli.main(["reproduce", "--space", str(space), "--json", str(scenario), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is the scenario file of the --space file" in err, err
    assert scenario.read_bytes() == kept and not (tmp_path / "o").exists()


def test_derive_check_writes_none_of_the_files_it_compares(tmp_path, capsys):
    """'derive --check --json derivations/01_model.md' wrote the JSON over the page, then called it stale."""
    from heli_sym import cli

    d = tmp_path / "d"
    assert cli.main(["derive", "--quiet", "--out", str(d)]) == 0
    (d / "07_mine.md").write_text("# not generated\n")  # compared too ('not generated')
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    for name in ("01_model.md", "README.md", "07_mine.md"):
        assert cli.main(["derive", "--check", "--quiet", "--out", str(d), "--json", str(d / name)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "is a file --check compares" in err
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    assert cli.main(["derive", "--check", "--quiet", "--out", str(d), "--json", str(tmp_path / "j.json")]) == 1
    assert (tmp_path / "j.json").is_file()  # elsewhere it is written (07_mine.md is not generated: exit 1)
