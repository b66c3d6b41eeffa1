"""The benchmark's printed text stays within its width (the report shows it in a fixed-width block)."""

from __future__ import annotations

from heli_sym.analysis import bench_text as bench


def test_long_lines_fold_between_words_with_a_deeper_indent():
    line = "  (simulate() spends 41% of its time outside the compiled code: " + "loading the gains, " * 12 + "end)"
    out = bench._wrapped(line).split("\n")
    assert len(out) > 1 and all(len(x) <= bench.WIDTH for x in out)
    assert out[0].startswith("  (simulate()") and all(x.startswith("      ") for x in out[1:])
    assert " ".join(x.strip() for x in out).split() == line.split()  # nothing lost, words whole


def test_short_lines_and_table_rows_are_left_as_they_are():
    row = f"  {'NMPC RTI step, C / CasADi VM (median)':<42} {'0.416':>9}   target <= 0.45   PASS"
    assert bench._wrapped(row) == row
    assert bench._wrapped("") == ""


def test_a_value_that_rounds_to_its_target_shows_more_digits():
    assert bench._target_value(1.7991542989501803, 1.8, "x") == "1.79915x"  # a miss, not "1.8x"
    assert bench._target_value(1.8, 1.8, "x") == "1.8x" and bench._target_value(2.5, 1.8, "x") == "2.5x"
    assert bench._target_value(None, 1.8) == "n/a"  # not measured


def test_the_json_document_takes_numpy_arrays_booleans_and_non_finite_numbers():
    import json

    import numpy as np

    from heli_sym.jsontext import jsonable

    doc = jsonable({"a": np.array([1.0, np.nan]), "hit": np.bool_(True), "n": np.int64(3), "x": float("inf")})
    assert json.loads(json.dumps(doc, allow_nan=False)) == {"a": [1.0, None], "hit": True, "n": 3, "x": None}
