"""The discretisation study's text summary says 'exact' or 'n/a' where a number is undefined, never 'nan'."""

from __future__ import annotations

from heli_sym.analysis.discretization import format_study


def _result(slope, errors, ratio):
    method = {"slope": slope, "expected_order": [2, 1], "error": errors}
    ratios = {"d2_step_rms_explicit_over_method": 1071.4, "hover_position_rms_method_over_explicit": 1.001,
              "maneuver_chattering_explicit_over_method": {"col": ratio, "lat": 1.0},
              "maneuver_chattering_smooth_segments_explicit_over_method": {"col": None, "lat": 5.5}}
    return {"observer": {"observers": {"first-order": {"methods": {"implicit": method}}}},
            "closed_loop": {"ratios_by_method": {"implicit": ratios}}}


def test_an_exact_state_and_an_undefined_ratio_are_named_not_nan():
    text = format_study(_result([None, 1.0003], [[0.0] * 6, [1e-4] * 6], float("nan")))
    assert "nan" not in text.lower().replace("n/a", "")
    assert "z_0: exact (error 0 at every h) (Levant 2), z_1: 1.00 (Levant 1)" in text
    assert "col n/a, lat 1.00; smooth segments: col n/a, lat 5.50" in text
    assert "z_0: n/a (Levant 2)" in format_study(_result([None, 1.0], [[1e-3] * 6, [1e-4] * 6], 2.0))
