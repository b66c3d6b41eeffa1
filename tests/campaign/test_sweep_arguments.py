"""Sweep arguments refused before any cluster starts: values argparse misread, values no axis holds, gains not read."""

from __future__ import annotations

import pytest

from heli_sym import cli
from heli_sym.campaign import sweep
from heli_sym.errors import ConfigError


def _fails(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 2
    return capsys.readouterr().err


def test_negative_values_after_a_space_are_values_not_options(monkeypatch, capsys):
    seen = {}
    monkeypatch.setattr("heli_sym.campaign.sweep", lambda **k: seen.update(k) or (_ for _ in ()).throw(SystemExit(0)))
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--param", "endo.pole_d1", "--values", "-5,-10", "--controller", "endo-smc",
                  "--param2", "endo.pole_d2", "--values2", "-1:-3:3"])
    assert seen["values"] == [-5.0, -10.0] and seen["values2"] == [-1.0, -2.0, -3.0]  # was "expected one argument"


@pytest.mark.parametrize("values", ["1e400:2:3", "2:-1e400:3", "-1e308:1e308:3"])
def test_a_range_with_no_finite_span_is_named(capsys, values):
    err = _fails(capsys, ["sweep", "--param", "csmc.K_psi", "--values", values])
    assert "needs finite start, stop and stop - start" in err and "nan" not in err


@pytest.mark.parametrize("values", ["5,,10", "5,10,", ",5", " , "])
def test_an_empty_value_in_a_list_is_named(capsys, values):
    """'--values 5,,10' silently swept 5 and 10 (fault sweep 5)."""
    err = _fails(capsys, ["sweep", "--param", "csmc.K_psi", "--values", values])
    assert "an empty value in" in err and err.count("\n") == 1


@pytest.mark.parametrize("option,values,needle", [("--values", "nan", "'nan' is not a finite number"),
                                                  ("--values", "1,inf", "'inf' is not a finite number"),
                                                  ("--values2", "1e400", "'1e400' is not a finite number"),
                                                  ("--values", "1,2e200", "2e+200 is beyond the 1e+100"),
                                                  ("--values2", "5,5", "value 5 is repeated"),
                                                  ("--values", "1:1:3", "value 1 is repeated")])
def test_values_the_sweep_refuses_are_a_usage_error_of_their_option(capsys, option, values, needle):
    """'--values nan' said 'values[0]: expected a finite number, got nan', without the option and the --help hint
    of every other --values error (fault sweep 12)."""
    err = _fails(capsys, ["sweep", "--param", "csmc.K_psi", "--param2", "csmc.K_P[0]", "--values", "1",
                          "--values2", "2", option, values])
    assert err.startswith(f"heli-sym: error: argument {option}: {needle}") and "--help" in err, err
    assert err.count("\n") == 1


@pytest.mark.parametrize("values", [[1e308, -1e308], [1e308], [-1e308], [1e307, 1.7e308], [1.0, 2e100]])
def test_values_beyond_a_designs_size_are_refused_before_the_runs(tmp_path, values):
    """A span that overflows, and 1e308 alone (a matplotlib traceback after the flights, fault sweep 7a)."""
    with pytest.raises(ConfigError, match=r"is beyond the 1e\+100 a swept value may be"):
        sweep("csmc", param="csmc.K_psi", values=values, duration=0.1, out_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_a_value_near_zero_and_one_draw_without_warnings(tmp_path):
    """1e-320 and 1: the log-axis test's ratio overflowed with a RuntimeWarning through to the user."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = sweep("csmc", param="csmc.K_psi", values=[1e-320, 1.0], duration=0.02, workers=1,
                    out_dir=tmp_path / "o", progress=False)
    assert any(str(f).endswith(".png") for f in res.summary["files"])


def test_a_gain_no_flown_controller_reads_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"no controller flown \(smc\) reads csmc.K_psi"):
        sweep("smc", param="csmc.K_psi", values=[1.0, 1e6], duration=0.1, out_dir=tmp_path / "o")
    with pytest.raises(ConfigError, match="reads csmc.K_psi"):
        sweep("mpc", param="csmc.K_psi", values=[1.0, 2.0], duration=0.1, out_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_a_single_value_of_a_gain_that_is_read_is_a_sweep():
    from heli_sym.campaign import gain_sweep, parameters
    from heli_sym.params import default_gains

    gains = default_gains()
    assert gain_sweep._reads("csmc", parameters.parse_parameter("csmc.K_P[2]"), [20.0], gains)  # was refused
    assert not gain_sweep._reads("smc", parameters.parse_parameter("csmc.K_psi"), [5.0], gains)


def test_a_duration_below_one_step_is_refused_before_the_cluster(tmp_path, monkeypatch):
    from heli_sym.campaign import montecarlo

    monkeypatch.setattr("heli_sym.campaign.runner.execute", lambda *a, **k: pytest.fail("a cluster was started"))
    with pytest.raises(ConfigError, match="shorter than one step"):
        montecarlo("csmc", runs=2, duration=1e-9, out_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_close_swept_values_print_as_two_rows():
    """0.30000000000000004 and 0.3 both printed as 0.3: two rows that looked the same (fault sweep 7a)."""
    from heli_sym.campaign import summary

    assert summary._value(0.3) == "0.3" and summary._value(0.1 + 0.2) == "0.30000000000000004"
    assert summary._value(5.0) == "5" and summary._value(1e-7) == "1e-07" and summary._value(None) == "-"
