"""Parameters and gain sets: paper values, TOML round trips, rejected input."""

from __future__ import annotations

import dataclasses
from pathlib import Path
import math

import numpy as np
import pytest

from heli_sym import conventions
from heli_sym.errors import ParameterError
from heli_sym.params import (
    CORRECTIONS,
    MAX_B_CONDITION,
    MAX_B_ENTRY,
    MAX_SURFACE_COEFFICIENT,
    GainSet,
    HelicopterParams,
    default_gains,
    dump_gains,
    gains_from_dict,
    load_gains,
    paper_printed,
    save_gains,
)


def test_paper_printed_holds_section_5_numbers():
    g = paper_printed()
    assert g.helicopter.m == 8.2 and g.helicopter.Z_col == -131.4125 and g.helicopter.J == (0.18, 0.34, 0.28)
    assert g.helicopter.B[2] == (-0.3705, 0.0, 0.0, 135.8)
    assert g.surface.Lambda1 == (27.0,) * 3 and g.surface.Lambda2 == (9.0,) * 3 and g.surface.Lambda3 == (1.0,) * 3
    assert g.ftdo.lambda1 == (4.0, 3.0, 3.0, 4.0) and g.ftdo.L2 == 15.0
    assert g.csmc.K_P == (5.0, 15.0, 20.0) and g.csmc.alpha1 == 0.8
    assert g.smc.K_P == (60.0, 100.0, 300.0) and g.endo.K_P == (5.0, 25.0, 40.0)


def test_default_applies_exactly_the_documented_corrections():
    p, d = paper_printed(), default_gains()
    changed = []
    for section in ("helicopter", "surface", "ftdo", "csmc", "smc", "endo"):
        a, b = getattr(p, section), getattr(d, section)
        changed += [(section, f.name) for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)]
    assert sorted(changed) == sorted((s, f) for s, f, _, _ in CORRECTIONS)


@pytest.mark.parametrize("gs", [paper_printed(), default_gains()])
def test_toml_round_trip(tmp_path, gs):
    path = tmp_path / "g.toml"
    save_gains(gs, path)
    back = load_gains(path)
    assert dataclasses.replace(back, name=gs.name) == gs


def test_partial_file_takes_the_rest_from_its_base():
    g = gains_from_dict({"base": "paper-printed", "csmc": {"K_psi": 3}})
    assert g.csmc.K_psi == 3.0 and g.surface == paper_printed().surface
    assert gains_from_dict({"csmc": {"K_psi": 3}}).surface == default_gains().surface


@pytest.mark.parametrize("data, match", [
    ({"csmc": {"K_P": [1, 2]}}, r"csmc\.K_P: expected 3 entries"),
    ({"csmc": {"K_P": "big"}}, r"csmc\.K_P: expected a list"),
    ({"csmc": {"K_psi": True}}, r"csmc\.K_psi: expected a number"),
    ({"csmc": {"K_psi": math.inf}}, r"csmc\.K_psi: must be finite"),
    ({"ftdo": {"lambda1": [1, 2, 3, math.nan]}}, r"ftdo\.lambda1\[3\]: must be finite"),
    ({"helicopter": {"B": [[0, 0, 0, 0]] * 3}}, r"helicopter\.B: columns 2-4"),
    ({"helicopter": {"m": 0}}, r"helicopter\.m"),
    ({"smc": {"gain": 1}}, r"smc\.gain: unknown key 'gain'"),
    ({"mpc2": {}}, r"unknown table \[mpc2\]"),
    ({"base": "nope"}, r"base: unknown gain set"),
])
def test_bad_values_are_rejected_naming_the_field(data, match):
    with pytest.raises(ParameterError, match=match):
        gains_from_dict(data)


def test_load_gains_names_and_files(tmp_path):
    assert load_gains(None).name == "default" and load_gains("paper-printed").name == "paper-printed"
    with pytest.raises(ParameterError, match="unknown gain set"):
        load_gains("papr")
    bad = tmp_path / "bad.toml"
    bad.write_text("x = [")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_gains(bad)
    with pytest.raises(ParameterError, match="cannot read"):
        load_gains(tmp_path / "missing.toml")


def test_dump_is_byte_stable():
    assert dump_gains(default_gains()) == dump_gains(default_gains())


def test_validation_coerces_ints_and_rejects_direct_bad_construction():
    assert HelicopterParams(m=8).m == 8.0
    with pytest.raises(ParameterError):
        HelicopterParams(J=(1.0, -1.0, 1.0))
    assert GainSet() == paper_printed()  # the plain constructor is the printed set



def test_an_mpc_horizon_of_exactly_the_limit_in_floats_is_accepted():
    from heli_sym.params import MAX_MPC_INTERVALS, gains_from_dict

    h = 0.9
    dt = h / MAX_MPC_INTERVALS * (1 - 1e-16)  # horizon_s / dt is 200.00000000000003 in floats
    assert h / dt > MAX_MPC_INTERVALS
    gs = gains_from_dict({"mpc": {"horizon_s": h, "dt": 0.0045}})
    assert gs.mpc.dt == 0.0045


PAPER_B = np.array(HelicopterParams().B)


@pytest.mark.parametrize("scale", [1e-3, 1e-8, 1.0, 100.0])
def test_a_well_conditioned_input_matrix_is_accepted_at_any_scale(scale):
    # the old test was |det(B[:, 1:4])| >= 1e-9: the paper's B times 1e-3 (det 2e-2) passed, times 1e-4 not
    gs = gains_from_dict({"helicopter": {"B": (PAPER_B * scale).tolist()}})
    assert np.array(gs.helicopter.B) == pytest.approx(PAPER_B * scale, rel=1e-15)
    diag = [[0.0, 0.0, scale, 0.0], [0.0, scale, 0.0, 0.0], [0.0, 0.0, 0.0, scale]]
    assert gains_from_dict({"helicopter": {"B": diag}}).helicopter.B[1][1] == scale


@pytest.mark.parametrize("moments, match", [
    # a large B with one nearly dead channel: det = 1, which the absolute threshold let through
    (np.diag([1e3, 1e3, 1e-6]), r"helicopter\.B: columns 2-4 \(lon, lat, ped\) are nearly singular \(condition "
                                r"number 1e\+09, at most 1e\+08 allowed\)"),
    (np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) * 1e3, r"columns 2-4 .* are singular \(condition"),
    (np.zeros((3, 3)), r"are singular \(condition number inf"),
])
def test_an_ill_conditioned_input_matrix_is_refused_whatever_its_scale(moments, match):
    B = np.hstack([np.zeros((3, 1)), moments])
    with pytest.raises(ParameterError, match=match):
        gains_from_dict({"helicopter": {"B": B.tolist()}})


def test_input_matrix_entries_are_bounded_naming_the_entry():
    B = PAPER_B.copy()
    B[2, 0] = -2 * MAX_B_ENTRY  # column 1 (col) is not inverted, but is bounded like the rest
    with pytest.raises(ParameterError, match=r"^helicopter\.B\[2\]\[0\]: magnitude at most 1e\+06 1/s\^2, got -2e\+06"):
        HelicopterParams(B=tuple(map(tuple, B)))
    B[2, 0] = MAX_B_ENTRY  # the bound itself is allowed
    assert HelicopterParams(B=tuple(map(tuple, B))).B[2][0] == MAX_B_ENTRY
    with pytest.raises(ParameterError, match=r"helicopter\.B\[1\]\[1\]: must be finite"):
        gains_from_dict({"helicopter": {"B": [[0, 0, 1, 0], [0, math.inf, 0, 0], [0, 0, 0, 1]]}})


def test_the_conventions_document_the_input_matrix_limits():
    text = next(t for _, topic, t in conventions.CONVENTIONS if topic == "Input matrix B")
    assert f"at most {MAX_B_ENTRY:g} 1/s^2" in text and f"at most {MAX_B_CONDITION:g}" in text
    assert f"{np.linalg.cond(PAPER_B[:, 1:4]):.1f}" in text  # the paper's condition number, as the text quotes it


@pytest.mark.parametrize("field", ["L1", "L2", "L3"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_a_non_positive_lipschitz_constant_is_refused_naming_the_field(field, value):
    # a negative L made the observer's L^(1/k) NaN: the flight stopped at t = 0 blaming "the gains"
    with pytest.raises(ParameterError, match=rf"^ftdo\.{field}: the Lipschitz constant of the d_{field[1]} "
                                             rf"observer must be > 0, got {value:g} "):
        gains_from_dict({"ftdo": {field: value}})
    assert getattr(gains_from_dict({"ftdo": {field: 1e-300}}).ftdo, field) == 1e-300


@pytest.mark.parametrize("name,value", [("m", 1e300), ("m", 1e-320), ("m", 1e10), ("g", 1e30), ("J", (1e-320, 1.0, 1.0)),
                                        ("J", (0.18, 1e30, 0.28)), ("Z_col", -1e-300), ("Z_w", 1e5),
                                        ("A", ((-1e7, 0.0, 0.0), (0.0, -25.5, 0.0), (0.0, 0.0, -0.98)))])
def test_helicopter_parameters_beyond_their_ranges_are_one_clear_error(name, value):
    """m = 1e300 or 1e10 was a traceback of the derivation ('relative degree > 6'); J = 1e-320 gave NaN warnings."""
    with pytest.raises(ParameterError) as err:
        HelicopterParams(**{name: value})
    msg = str(err.value)
    assert msg.startswith(f"helicopter.{name}:") and "outside what heli-sym" in msg and "\n" not in msg


def test_helicopter_ranges_hold_the_paper_and_are_documented():
    from heli_sym.params import HELICOPTER_RANGES

    text = (Path(__file__).resolve().parents[2] / "heli_sym" / "data" / "conventions.toml").read_text()
    paper = HelicopterParams()
    for name, (lo, hi, unit) in HELICOPTER_RANGES.items():
        v = np.abs(np.ravel(np.array(getattr(paper, name), dtype=float)))
        assert np.all((v >= lo) & (v <= hi)), name
        said = f"{name} {lo:g} to {hi:g} {unit}" if lo > 0 else f"{name} at most {hi:g} {unit}"
        assert said in text, said
    # the ends themselves are allowed, and a heavy helicopter still derives
    HelicopterParams(m=1e5, Z_col=-1e-3)
    HelicopterParams(m=1e-3, J=(1e-6, 1e-6, 1e-6), Z_col=-1e6)


def test_a_tiny_mpc_step_is_named_with_a_short_count():
    """dt = 1e-300 printed the number of intervals with all its 301 digits."""
    from heli_sym.params import GainSet, load_gains

    assert isinstance(load_gains("default"), GainSet)
    with pytest.raises(ParameterError) as err:
        dataclasses.replace(load_gains("default").mpc, dt=1e-300)
    msg = str(err.value)
    assert "1.5e+300 intervals, more than the 200 allowed" in msg and len(msg) < 160, msg


@pytest.mark.parametrize("field,value,where", [("Lambda1", [27.0, 27.0, 1e300], "Lambda1[2]"),
                                               ("Lambda3", [-1e101, 9.0, 9.0], "Lambda3[0]"), ("lambda4", 1e300, "lambda4")])
def test_surface_coefficients_beyond_their_bound_are_one_line_naming_the_entry(field, value, where):
    """Lambda_1 = 1e300 made verify's eq. (47) check end in numpy's 'Eigenvalues did not converge' (a traceback)."""
    with pytest.raises(ParameterError) as err:
        gains_from_dict({"surface": {field: value}})
    msg = str(err.value)
    assert msg.startswith(f"surface.{where}: magnitude at most 1e+100, got ") and "\n" not in msg
    # the bound itself, any sign and 0 stay verify's to judge; other gains are not bounded
    edge = gains_from_dict({"surface": {"Lambda1": [MAX_SURFACE_COEFFICIENT, 0.0, -MAX_SURFACE_COEFFICIENT]}})
    assert edge.surface.Lambda1 == (1e100, 0.0, -1e100)
    assert gains_from_dict({"csmc": {"K_psi": 1e308}, "ftdo": {"lambda1": [1e300, 3, 3, 4]}}).csmc.K_psi == 1e308
    text = next(t for _, topic, t in conventions.CONVENTIONS if topic == "Sliding-surface coefficients")
    assert f"at most {MAX_SURFACE_COEFFICIENT:g} in magnitude" in text and "`MAX_SURFACE_COEFFICIENT`" in text


@pytest.mark.parametrize("mpc,needle", [({"dt": 5e-324}, "over 1.8e+308 intervals, more than the 200 allowed"),
                                        ({"horizon_s": 1e308, "dt": 1e-10}, "horizon_s: at most 3600 s"),
                                        ({"horizon_s": 1e308, "dt": 1e308}, "horizon_s: at most 3600 s"),
                                        ({"horizon_s": 3600.0000001, "dt": 60.0}, "got 3600.0000001 s")])
def test_an_mpc_horizon_over_a_step_that_overflows_is_one_line(mpc, needle):
    """horizon_s / dt = inf was an OverflowError of round() (dt = 5e-324); dt = horizon_s = 1e308 passed and then
    verify's dt / h overflowed the same way: the horizon is at most the longest flight, which bounds dt too."""
    from heli_sym.control.mpc.options import MPCOptions
    from heli_sym.conventions import MAX_DURATION
    from heli_sym.errors import ConfigError

    with pytest.raises(ParameterError) as err:
        gains_from_dict({"mpc": mpc})
    assert needle in str(err.value) and str(err.value).startswith("mpc.") and "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=needle.replace("+", r"\+")):
        MPCOptions(**mpc)
    edge = gains_from_dict({"mpc": {"horizon_s": MAX_DURATION, "dt": MAX_DURATION / 200}}).mpc
    assert MPCOptions.from_gains(edge).steps_per_sample == 18000
    text = next(t for _, topic, t in conventions.CONVENTIONS if topic == "Size parameters")
    assert f"at most {MAX_DURATION:g} s, the longest flight (`[mpc] horizon_s`" in text


def test_a_singular_input_matrix_is_named_without_a_warning(recwarn):
    """A smallest singular value of 5e-324 made cond = s[0] / s[-1] overflow: a RuntimeWarning before the error."""
    B = [[0.0, 0.0, 1689.5, 0.0], [0.0, 894.5, 0.0, 0.0], [-0.37, 0.0, 0.0, 5e-324]]
    with pytest.raises(ParameterError, match=r"are singular \(condition number inf"):
        gains_from_dict({"helicopter": {"B": B}})
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
