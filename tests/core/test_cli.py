"""Command line: subcommands, exit codes, JSON structure, one-line errors."""

from __future__ import annotations

import json
import re
import sys

import pytest

from heli_sym import cli

SUBCOMMANDS = ("derive", "docs", "verify", "simulate", "compare", "discretization", "codegen", "report", "bench",
               "montecarlo", "sweep", "reproduce")


def test_parser_has_every_subcommand_and_help_shows_them(capsys):
    import argparse

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == set(SUBCOMMANDS)
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert all(f"    {name}" in out for name in SUBCOMMANDS)


def test_verify_default_exits_0_and_json_has_the_documented_structure(capsys):
    assert cli.main(["verify", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) >= {"gains", "checks"}
    assert data["gains"]["name"] == "default"
    assert all(set(c) >= {"id", "title", "status", "detail"} for c in data["checks"])
    assert {c["status"] for c in data["checks"]} <= {"pass", "fail", "warn"}
    assert not [c for c in data["checks"] if c["status"] == "fail"]


def test_verify_paper_printed_exits_1_naming_the_failing_surface(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # one line per check: the reason is not wrapped
    assert cli.main(["verify", "--gains", "paper-printed"]) == 1
    rows = {line.split()[0]: " ".join(line.split()) for line in capsys.readouterr().out.splitlines() if line.strip()}
    for axis in "xyz":
        row = rows[f"hurwitz.position.{axis}"]
        # the reason names the polynomial, the violated Routh condition and the column that shows it
        assert row.endswith(f"Hurwitz (eq. 30, 45) fail s^3 + s^2 + 9 s + 27 not Hurwitz: violates "
                            f"-lambda_1{axis} + lambda_2{axis}*lambda_3{axis} > 0 (Routh column 1, 1, -18, 27); "
                            "roots -2.271, 0.6356+3.389j, 0.6356-3.389j"), row
    assert rows["hurwitz.yaw"].endswith("pass s + 1: Routh column 1, 1 all > 0; roots -1")


@pytest.mark.parametrize("content, match", [
    ("[csmc]\nK_P = [1, 2]\n", "csmc.K_P: expected 3 entries"),
    ("[csmc]\nKp = 3\n", "unknown key 'Kp'"),
    ("[csmc\n", "not valid TOML"),
    ("[ftdo]\nL1 = nan\n", "must be finite"),
    ("[pid]\nK = 1\n", "unknown table [pid]"),
])
def test_bad_gain_files_exit_2_with_one_line(tmp_path, capsys, content, match):
    f = tmp_path / "g.toml"
    f.write_text(content)
    assert cli.main(["verify", "--gains", str(f)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_user_gain_file_that_violates_a_condition_exits_1(tmp_path, capsys):
    f = tmp_path / "g.toml"
    f.write_text("[csmc]\nalpha1 = 1.5\n")
    assert cli.main(["verify", "--gains", str(f), "--json", "-"]) == 1
    data = json.loads(capsys.readouterr().out)
    failing = [c["id"] for c in data["checks"] if c["status"] == "fail"]
    assert failing and all("alpha1" in i or "csmc" in i for i in failing)


def test_unknown_gain_name_is_a_usage_error(capsys):
    assert cli.main(["verify", "--gains", "paper-typo"]) == 2
    assert "unknown gain set" in capsys.readouterr().err


def test_verify_json_to_file_is_written(tmp_path, capsys):
    out = tmp_path / "sub" / "v.json"
    assert cli.main(["verify", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["gains"]["name"] == "default"


def test_mpc_section_of_a_gain_file_is_verified(tmp_path, capsys):
    f = tmp_path / "g.toml"
    f.write_text("[mpc]\nR = [0, 1, 1, 1]\nhorizon_s = 0.5\n")
    assert cli.main(["verify", "--gains", str(f), "--json", "-"]) == 1
    data = json.loads(capsys.readouterr().out)
    status = {c["id"]: c["status"] for c in data["checks"]}
    assert status["mpc.weights.R"] == "fail" and status["mpc.horizon.time_constant"] == "fail"
    assert status["hurwitz.position.x"] == "pass"  # the rest of the default set is untouched
    assert data["gains"]["mpc"]["R"] == [0.0, 1.0, 1.0, 1.0]


def test_the_report_s_command_line_holds_any_path_as_utf_8(monkeypatch):
    """A path of non-UTF-8 bytes (surrogates in argv) made the report's HTML unwritable (UnicodeEncodeError)."""
    import os

    from heli_sym import cli

    raw = os.fsdecode(b"/tmp/r\xff\xfe y")
    monkeypatch.setattr(sys, "argv", ["heli-sym", "report", "--out", raw])
    shown = cli._shown_command()
    shown.encode("utf-8")  # no surrogate left
    assert shown == "heli-sym report --out '/tmp/r\\xff\\xfe y'"


def test_derive_shows_its_stages_and_quiet_silences_them(capsys):
    """A cold `heli-sym derive` was silent for 9 s: it names each stage of the derivation."""
    from heli_sym.verify import claims

    claims._DERIVED.clear()
    assert cli.main(["derive", "--check", "--progress"]) == 0
    err = capsys.readouterr().err
    for stage in claims.STAGES:
        assert f"] {stage} done" in err, err
    claims._DERIVED.clear()
    assert cli.main(["derive", "--check", "--quiet"]) == 0
    assert "heli-sym derive: [" not in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["verify", "--bogus\x1b[2J\tx"],
    ["verify", "x" * 2000],
    ["simulate", "--seed", "1\x1b" + "9" * 2000],
    ["simulate", "--backend", "c\x1b" * 700],
    ["sweep", "--param", "csmc.K_psi", "--values", "1,\x1b" * 400],
    ["verify", "--json"],
    ["bogus\t\x1b" * 300],
])
def test_usage_errors_are_one_escaped_line_of_bounded_length(argv, capsys):
    """An unknown argument's ESC and TAB reached the terminal raw, and 2000 characters made a 2073-character line."""
    from heli_sym.errors import LONGEST_LINE

    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and err.startswith("heli-sym: error: ")
    assert "\x1b" not in err and "\t" not in err and len(err) - 1 <= LONGEST_LINE
    assert err.rstrip("\n").endswith("--help')")  # the advice is kept whole


def test_stdout_lines_that_quote_a_path_escape_its_control_characters(tmp_path, capsys):
    """'wrote 15 files to /tmp/cg<NL>nl<ESC>/csmc/' split the line and sent the ESC to the terminal."""
    from heli_sym.params import default_gains, save_gains

    odd = tmp_path / "a\tb\x1bc\nd"
    odd.mkdir()
    save_gains(default_gains(), odd / "g.toml")
    assert cli.main(["docs", "--out", str(odd / "c.md")]) == 0
    assert cli.main(["docs", "--check", "--out", str(odd / "c.md")]) == 0
    assert cli.main(["codegen", "--out", str(odd)]) == 0
    assert cli.main(["verify", "--quiet", "--gains", str(odd / "g.toml")]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\t" not in out
    shown = str(odd).replace("\t", "\\t").replace("\x1b", "\\x1b").replace("\n", "\\n")
    for line in (f"wrote {shown}/c.md", f"{shown}/c.md is up to date", f"to {shown}/csmc/"):
        assert line in out, out
    assert re.search(rf"{re.escape(shown)}/g\.toml: \d+ checks", out.replace("\n", " "))  # escaped, kept whole


SPACE = """
[settings]
duration = 0.3
seeds = [0]
[[assumption]]
name = "lam"
justification = "the surface gains"
default = "{default}"
[assumption.options]
printed = {{}}
zero = {{ gains = {{ surface = {{ Lambda1 = [0.0, 0.0, 0.0] }} }} }}
also_zero = {{ gains = {{ surface = {{ Lambda1 = [0.0, 0.0, 0.0] }} }} }}
"""


@pytest.mark.parametrize("default", ["printed", "zero"])
def test_reproduce_names_the_hypotheses_whose_gains_fail_in_one_line_before_flying(default, tmp_path, capsys,
                                                                                   monkeypatch):
    """A space option of Lambda1 = [0, 0, 0] flew without the pre-flight warning simulate and compare give."""
    from heli_sym.analysis import reproduce

    monkeypatch.setattr(reproduce, "reproduce", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    (tmp_path / "s.toml").write_text(SPACE.format(default=default))
    assert cli.main(["reproduce", "--space", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[0].startswith("heli-sym: warning: the gains of ") and "hurwitz.position.x" in err[0]
    named = "the default hypothesis" if default == "zero" else "lam = zero"
    assert named in err[0] and "also_zero" not in err[0]  # the same gains are named once
    assert "lam = printed" not in err[0]
    (tmp_path / "s.toml").write_text(SPACE.format(default="printed").replace("0.0, 0.0, 0.0", "9.0, 9.0, 9.0"))
    assert cli.main(["reproduce", "--space", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 130
    assert "warning" not in capsys.readouterr().err
