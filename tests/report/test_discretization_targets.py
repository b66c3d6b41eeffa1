"""The discretisation section's maneuver target judges only the inputs that chatter with explicit Euler."""

from __future__ import annotations

from heli_sym.report.constants import CHATTER_FLOOR, DISC_CHATTER_TARGET
from heli_sym.report.sections.discretization import target_rows


def _closed(base: dict[str, float], ratios: dict[str, float]) -> dict:
    return {"d2_from_s": 10.0,
            "methods": {"explicit-euler": {"maneuver_chattering": base}},
            "ratios_by_method": {"implicit": {"maneuver_chattering_explicit_over_method": ratios,
                                              "d2_step_rms_explicit_over_method": 20.0,
                                              "hover_position_rms_method_over_explicit": 1.0}}}


def test_an_input_under_the_floor_is_not_the_smallest_ratio():
    base = {"col": CHATTER_FLOOR / 10, "lon": 1e-4, "lat": 7e-4, "ped": 4e-4}
    rows = target_rows(_closed(base, {"col": 0.5, "lon": 9.0, "lat": 6.0, "ped": 100.0}))
    chat = rows[2]
    assert chat["value"] == 6.0 and chat["met"] == (6.0 >= DISC_CHATTER_TARGET)
    assert "smallest: lat" in chat["name"] and "col under the floor" in chat["name"]


def test_every_input_under_the_floor_falls_back_to_all_of_them():
    base = dict.fromkeys(("col", "lon", "lat", "ped"), CHATTER_FLOOR / 10)
    rows = target_rows(_closed(base, {"col": 0.5, "lon": 9.0, "lat": 6.0, "ped": 100.0}))
    assert rows[2]["value"] == 0.5 and "smallest: col)" in rows[2]["name"] and not rows[2]["met"]
