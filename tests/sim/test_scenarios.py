"""Tests of heli_sym.sim.scenario: built-in scenarios, user TOML files, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import tomli_w

from heli_sym.errors import ConfigError
from heli_sym.sim.reference import hover_reference, maneuver_reference
from heli_sym.sim.scenario import Scenario, available_scenarios, load_scenario, scenario_from_dict


def test_builtin_scenarios_match_the_paper():
    assert available_scenarios() == ("hover", "maneuver")
    hover = load_scenario("hover")
    assert hover.duration == 20.0 and hover.name == "hover"
    assert hover.x0 == (1.0, 1.0, -0.5, 0, 0, 0, 0, 0, math.pi / 30, 0, 0, 0)
    assert hover.reference == hover_reference() and hover.disturbance == {"kind": "paper"}
    man = load_scenario("maneuver")
    assert man.duration == 60.0 and man.x0 == (0.0,) * 12
    assert man.reference == maneuver_reference()
    assert all(isinstance(v, float) for v in man.x0)


def test_with_duration_copies_and_validates():
    hover = load_scenario("hover")
    short = hover.with_duration(2)
    assert short.duration == 2.0 and hover.duration == 20.0 and short.x0 == hover.x0
    with pytest.raises(ConfigError, match="duration"):
        hover.with_duration(0.0)
    with pytest.raises(ConfigError, match="duration"):
        hover.with_duration(4000.0)


@pytest.mark.parametrize("duration, steps, flown", [
    (0.0015, 2, 0.002),  # between samples: rounded to the nearest (round half to even)
    (0.0025, 2, 0.002),
    (0.0006, 1, 0.001),
    (0.009, 9, 0.009),  # 9 * 0.001 is 0.009000000000000001 in floats: the flown seconds are printed as 0.009
    (20.0, 20000, 20.0),
    (3600.0, 3600000, 3600.0),
])
def test_the_flown_duration_is_whole_samples(duration, steps, flown):
    sc = load_scenario("hover").with_duration(duration)
    assert (sc.duration, sc.n_steps, sc.flown_duration) == (duration, steps, flown)


def test_user_scenario_with_table_reference_and_expression(tmp_path):
    path = tmp_path / "climb.toml"
    path.write_text(
        'duration = "3*pi"\n'
        'reference = {z = [{until = 2.0, expr = "-t**2/4"}, {expr = "-t + 1"}], psi = "pi/6"}\n'
        "[initial]\nattitude = [0, 0, \"pi/30\"]\nrates = [0.1, 0, 0]\n"
        "[disturbance]\nkind = \"none\"\ndelta_scale = 0.5\n",
        encoding="utf-8",
    )
    sc = load_scenario(path)
    assert sc.name == "climb" and sc.description == ""
    np.testing.assert_allclose(sc.duration, 3 * math.pi)
    np.testing.assert_allclose(sc.x0, [0] * 8 + [math.pi / 30, 0.1, 0, 0])
    assert sc.disturbance == {"kind": "none", "delta_scale": 0.5}
    P, psi = sc.reference.evaluate(3.0)
    np.testing.assert_allclose(P[:2, 2], [-2.0, -1.0])
    np.testing.assert_allclose(psi, [math.pi / 6, 0, 0])
    assert load_scenario(str(path)).x0 == sc.x0


def test_full_eq51_table_equals_builtin(tmp_path):
    table = {"x": [{"until": 4.0, "expr": "t^2"}, {"until": 8.0, "expr": "8*t - 16"},
                   {"until": 12.0, "expr": "-t**2 + 24*t - 80"}, {"until": 20.0, "expr": 64},
                   {"until": 40.0, "expr": "74 + 10*cos(pi/10*(t - 20) - pi)"}, {"expr": 64}],
             "y": [{"until": 2.0, "expr": 0}, {"until": 10.0, "expr": "10*sin(pi/4*(t - 2))"},
                   {"until": 20.0, "expr": 0}, {"until": 40.0, "expr": "10*sin(pi/10*(t - 20) - pi)"}, {"expr": 0}],
             "z": -5, "psi": [{"until": 20.0, "expr": 0}, {"until": 40.0, "expr": "0.1*pi*(t - 20)"}, {"expr": "2*pi"}]}
    path = tmp_path / "m.toml"
    path.write_text(tomli_w.dumps({"duration": 60.0, "reference": table}), encoding="utf-8")
    ref = load_scenario(path).reference
    ts = np.linspace(-1, 61, 500)
    for a, b in zip(ref.evaluate(ts), maneuver_reference().evaluate(ts)):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-12)


def test_scenario_round_trip(tmp_path):
    for name in available_scenarios():
        sc = load_scenario(name)
        path = tmp_path / f"{name}.toml"
        path.write_text(tomli_w.dumps(sc.to_dict()), encoding="utf-8")
        back = load_scenario(path)
        assert back == sc


def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return path


OK = 'duration = 10.0\nreference = "hover"\n'
BAD_FILES = [
    ('duration = 10.0\nreference = "hover"\n[initial\n', "malformed TOML|not valid TOML"),
    (OK + "speed = 3\n", "unknown key 'speed'"),
    ('reference = "hover"\n', "missing required key 'duration'"),
    ("duration = 10.0\n", "missing required key 'reference'"),
    ('duration = 0.0\nreference = "hover"\n', "duration"),
    ('duration = -3\nreference = "hover"\n', "duration"),
    ('duration = 1e6\nreference = "hover"\n', "duration"),
    ('duration = nan\nreference = "hover"\n', "duration.*finite"),
    ('duration = "ten"\nreference = "hover"\n', "duration.*unknown name 'ten'"),
    # a duration may not hold t: not 'is not a finite real expression in t' (fault sweep 12)
    ('duration = "1e400"\nreference = "hover"\n', "duration: '1e400' is not a finite real number$"),
    (OK + '[initial]\nattitude = [0, "-1e400", 0]\n', r"initial\.attitude\[1\]: '-1e400' is not a finite real number$"),
    ('duration = true\nreference = "hover"\n', "duration.*expected a number"),
    ('duration = 10.0\nreference = "circle"\n', "unknown reference 'circle'"),
    ('duration = 10.0\nreference = 42\n', "reference: expected a builtin name"),
    ('duration = 10.0\nreference = {x = [{expr = "t", until = 1.0}]}\n', r"reference\.x\[0\]"),
    (OK + "[initial]\nposition = [1.0, 2.0]\n", r"initial\.position: expected a list of 3"),
    (OK + '[initial]\nvelocity = [1.0, "abc", 0]\n', r"initial\.velocity\[1\]"),
    (OK + "[initial]\nrates = [1.0, inf, 0]\n", r"initial\.rates\[1\].*finite"),
    (OK + "[initial]\nrates = 1.0\n", r"initial\.rates"),
    # a state the flight stops on at t = 0 is bad input (exit 2), not a run stopped (exit 1; fault sweep 12)
    (OK + "[initial]\nposition = [1e300, 0, 0]\n", r"initial\.position\[0\]: 1e\+300 m is beyond the 10000 m "),
    (OK + "[initial]\nvelocity = [0, 0, -300.5]\n", r"initial\.velocity\[2\]: -300\.5 m/s is beyond the 300 m/s"),
    (OK + "[initial]\nrates = [0, 51, 0]\n", r"initial\.rates\[1\]: 51 rad/s is beyond the 50 rad/s"),
    (OK + "[initial]\nrates = [0, 0, -50.0000001]\n", r"initial\.rates\[2\]: -50\.0000001 rad/s is beyond the 50 rad/s"),
    (OK + '[initial]\nattitude = [0, "pi/2", 0]\n', r"initial\.attitude\[1\]: theta = 1\.5708 rad puts \|cos\(theta\)\| "
                                                    r"below the 0\.001"),
    (OK + '[initial]\nattitude = ["-pi/2", 0, 0]\n', r"initial\.attitude\[0\]: phi = -1\.5708 rad"),
    (OK + "[initial]\nomega = [0, 0, 0]\n", "initial: unknown key 'omega'"),
    (OK + 'initial = "zero"\n', "initial: expected a table"),
    (OK + 'disturbance = "paper"\n', "disturbance: expected a table"),
    (OK + "name = 3\n", "name"),
    (OK + "description = 3\n", "description"),
]


@pytest.mark.parametrize("text,match", BAD_FILES, ids=[str(i) for i in range(len(BAD_FILES))])
def test_bad_scenario_files_raise_config_error(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg


def test_good_minimal_file_loads(tmp_path):  # the BAD_FILES base really is valid
    sc = load_scenario(_write(tmp_path, OK))
    assert sc.x0 == (0.0,) * 12 and sc.name == "bad" and sc.disturbance == {"kind": "paper"}
    edge = load_scenario(_write(tmp_path, OK + '[initial]\nposition = [1e4, -1e4, 0]\nvelocity = [300, 0, 0]\n'
                                              'rates = [0, 0, -50]\nattitude = [0, 1.569, "pi/2"]\n'))
    assert edge.x0[0:4] == (1e4, -1e4, 0.0, 300.0) and edge.x0[11] == -50.0  # the bounds themselves; any yaw


def test_an_initial_state_beyond_a_flights_bounds_is_refused_everywhere(tmp_path, capsys):
    """From the command line (exit 2, one line), from Python (x0) and in a reproduction option's initial state."""
    from heli_sym import cli
    from heli_sym.analysis.reproduce_space import space_from_dict

    path = _write(tmp_path, OK + "[initial]\nposition = [1e300, 0, 0]\n")
    assert cli.main(["simulate", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "initial.position[0]: 1e+300 m is beyond the 10000 m" in err
    with pytest.raises(ConfigError, match=r"^initial\.rates\[0\]: 60 rad/s is beyond"):
        Scenario("s", "", 1.0, (0.0,) * 9 + (60.0, 0.0, 0.0), hover_reference())
    option = {"initial": {"velocity": [0, 400, 0]}}
    space = {"settings": {"scenario": "hover"}, "assumption": [
        {"name": "a", "justification": "j", "default": "x", "options": {"x": {}, "y": option}}]}
    with pytest.raises(ConfigError, match=r"options\.y\.initial\.velocity\[1\]: 400 m/s is beyond the 300 m/s"):
        space_from_dict(space)


@pytest.mark.parametrize("stem, expected", [
    ("climb", "climb"),
    ("Flug über 5 m", "Flug über 5 m"),  # printable: kept as it is
    ("bad\tname", "bad_name"),
    ("line\nbreak\x1b[31m", "line_break_[31m"),
    ("\u202eevil", "_evil"),
    ("x" * 100, "x" * 100),  # the longest name the rule accepts
    ("x" * 150, "x" * 91),
])
def test_the_default_name_is_the_file_stem_made_a_name(tmp_path, stem, expected):
    # a long or control-character file name was refused as `name`, which the user never wrote
    import re

    path = tmp_path / f"{stem}.toml"
    path.write_text('duration = 1.0\nreference = "hover"\n', encoding="utf-8")
    name = load_scenario(path).name
    assert name == expected if stem == expected else re.fullmatch(re.escape(expected) + r"-[0-9a-f]{8}", name), name
    assert len(name) <= 100 and name.isprintable()


def test_default_names_of_long_stems_stay_apart_and_a_written_name_is_still_checked(tmp_path):
    a, b = tmp_path / f"{'y' * 120}a.toml", tmp_path / f"{'y' * 120}b.toml"
    for path in (a, b, tmp_path / "   .toml"):
        path.write_text('duration = 1.0\nreference = "hover"\n')
    assert load_scenario(a).name != load_scenario(b).name  # they share their first 100 characters
    assert load_scenario(tmp_path / "   .toml").name == "custom"
    a.write_text('name = "a\\tb"\nduration = 1.0\nreference = "hover"\n')
    with pytest.raises(ConfigError, match=r"a\.toml: name: control character '\\t' not allowed"):
        load_scenario(a)


def test_missing_file_and_bad_names(tmp_path):
    with pytest.raises(ConfigError, match="not found.*hover, maneuver"):
        load_scenario("hovering")
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="expected a name or a path"):
        load_scenario(3)


def test_scenario_constructor_validation():
    ref = hover_reference()
    with pytest.raises(ConfigError, match="x0"):
        Scenario("s", "", 1.0, (0.0,) * 11, ref)
    with pytest.raises(ConfigError, match=r"x0\[3\]"):
        Scenario("s", "", 1.0, (0.0, 0.0, 0.0, math.nan) + (0.0,) * 8, ref)
    with pytest.raises(ConfigError, match="reference"):
        Scenario("s", "", 1.0, (0.0,) * 12, "hover")
    with pytest.raises(ConfigError, match="scenario: expected a table"):
        scenario_from_dict([1, 2])
    sc = Scenario("s", "", 1, np.zeros(12), ref)
    assert sc.x0 == (0.0,) * 12 and isinstance(sc.x0, tuple)
