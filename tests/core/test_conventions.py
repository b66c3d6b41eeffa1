"""One source for conventions and paper constants (issue 12)."""

from __future__ import annotations

import re
from pathlib import Path

from heli_sym import cli, conventions
from heli_sym.analysis import compare
from heli_sym.report import constants as report_constants

REPO = Path(__file__).resolve().parents[2]


def test_committed_conventions_doc_is_generated_from_the_data():
    assert (REPO / "docs" / "CONVENTIONS.md").read_text(encoding="utf-8") == conventions.conventions_markdown()


def test_docs_check_fails_on_a_stale_file_and_write_fixes_it(tmp_path, capsys):
    path = tmp_path / "CONVENTIONS.md"
    assert cli.main(["docs", "--check", "--out", str(path)]) == 1  # missing
    assert "stale or missing" in capsys.readouterr().err
    assert cli.main(["docs", "--out", str(path)]) == 0
    assert cli.main(["docs", "--check", "--out", str(path)]) == 0
    path.write_text(path.read_text() + "edited\n")
    assert cli.main(["docs", "--check", "--out", str(path)]) == 1


def test_placeholders_are_filled_from_the_paper_facts():
    md = conventions.conventions_markdown()
    assert not re.search(r"\{[a-z_]+(:[^}]*)?\}", md), "an unfilled {placeholder} in the conventions"
    assert f"h = {conventions.H * 1e3:g} ms" in md
    assert f"maneuver {conventions.DURATIONS['maneuver']:g} s" in md


def test_report_and_compare_use_the_same_facts():
    assert report_constants.DURATIONS is conventions.DURATIONS
    assert compare.PAPER_TABLE1 is conventions.PAPER_TABLE1
    assert [t for t, _ in report_constants.CONVENTIONS] == [t for _, t, _ in conventions.CONVENTIONS]
    assert compare.PAPER_TABLE1["csmc"]["x"] == 0.0578 and compare.PAPER_TABLE2["smc"]["ped"] == 0.0789


def test_the_conventions_state_the_limits_the_code_uses():
    """Each number the conventions state about campaigns, outputs and error lines is the constant's (review)."""
    from heli_sym import fileio
    from heli_sym.campaign import dispatch, parameters, runner
    from heli_sym.errors import LONGEST_LINE
    from heli_sym.output_targets import MARKER_BYTES

    text = conventions.conventions_markdown()
    phrases = [f"at most {dispatch.IN_FLIGHT_PER_WORKER} tasks per worker",
               f"no heartbeat for {runner.WORKER_TTL_S:g} s",
               f"without a worker for {dispatch.SCHEDULER_TIMEOUT_S:g} s",
               f"{runner.WORKERS_START_S:g} s to start",
               f"each at most {parameters.MAX_SWEEP_MAGNITUDE:.0e}".replace("e+", "e"),
               f"at most {LONGEST_LINE} characters",
               f"`{fileio.WRITE_LOCK}`",
               f"first {MARKER_BYTES // 1024} KiB"]
    missing = [p for p in phrases if p not in text]
    assert not missing, missing


def test_the_conventions_state_a_flights_bounds_the_code_uses():
    """The run-stop bounds and the initial state's rule name the numbers of scenario.BOUNDS and GUARD_MIN."""
    from heli_sym.sim.scenario import BOUNDS, GUARD_MIN

    topics = {topic: text for _, topic, text in conventions.CONVENTIONS}
    stop, initial = topics["Run stop"], topics["Initial state"]
    assert f"`|T_m| < {GUARD_MIN['T_m']:g} N`" in stop and GUARD_MIN["cos_theta"] == GUARD_MIN["cos_phi"]
    assert f"`|cos(phi)| < {GUARD_MIN['cos_phi']:g}`" in stop and f"`|cos| >= {GUARD_MIN['cos_phi']:g}`" in initial
    for name, unit, symbol, key in (("position", "m", "P", "position"), ("velocity", "m/s", "V", "velocity"),
                                    ("rate", "rad/s", "Omega", "rates")):
        assert f"`|{symbol}| > {BOUNDS[name]:g} {unit}`" in stop, name
        assert f"`{key}` at most {BOUNDS[name]:g} {unit}" in initial, name
