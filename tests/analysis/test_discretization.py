"""The FTDO discretisation study (observer alone) and its subcommand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from heli_sym.analysis.discretization import observer_study, smooth_segments
from heli_sym.cli import main


def test_observer_study_slopes_match_levant_where_expected():
    r = observer_study(sample_times=(0.5e-3, 1e-3, 2e-3, 5e-3), duration=4.0)
    first = r["observers"]["first-order (d_2 gains)"]["methods"]
    assert abs(first["explicit-euler"]["slope"][0] - 2) < 0.2  # Levant: h^2 for z_0
    assert abs(first["explicit-euler"]["slope"][1] - 1) < 0.15  # and h^1 for z_1
    assert abs(first["implicit"]["slope"][1] - 1) < 0.15
    assert max(first["implicit"]["error"][0]) == 0.0  # implicit z_0 lands on the sample
    # the implicit estimate chatters orders of magnitude less at every h
    assert all(i < 1e-3 * e for i, e in zip(first["implicit"]["chattering"], first["explicit-euler"]["chattering"]))
    third = r["observers"]["third-order (d_1 gains)"]["methods"]
    assert list(third) == ["explicit-euler", "implicit", "livne-levant"]
    assert abs(third["explicit-euler"]["slope"][0] - 4) < 0.3
    assert max(third["implicit"]["error"][0]) < 1e-12  # implicit z_0 lands on the sample
    assert all(i < 0.1 * e for i, e in zip(third["implicit"]["chattering"], third["explicit-euler"]["chattering"]))
    # Livne-Levant keeps every one of Levant's orders 4, 3, 2, 1 that explicit Euler loses for z_1, z_2
    ll = third["livne-levant"]
    assert all(abs(s - o) < 0.2 for s, o in zip(ll["slope"], ll["expected_order"])), ll["slope"]
    assert abs(third["explicit-euler"]["slope"][1] - 3) > 1  # (explicit Euler: about 1)
    # for the first-order observer it has no Taylor term: identical to explicit Euler
    assert first["livne-levant"]["error"] == first["explicit-euler"]["error"]


def test_smooth_segments_leave_out_the_breakpoints_and_the_ends():
    t = np.arange(0, 20, 1e-3)
    segs = smooth_segments(t, [2.0, 4.0, 12.0], guard=1.0)
    spans = [(round(t[k[0]], 3), round(t[k[-1]], 3)) for k in segs]
    assert spans == [(5.0, 11.0), (13.0, 18.999)]  # [1, 1] and [3, 3] are too short


@pytest.mark.slow  # four closed-loop runs
def test_discretization_command_quick(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["discretization", "--quick", "--progress", "--out", str(tmp_path), "--json", str(out)]) == 0
    err = capsys.readouterr().err  # off a terminal: the parts as they start, then done
    assert "heli-sym discretization: [2/2, " in err and "closed loop: hover and maneuver flights per method done" in err
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left
    data = json.loads(out.read_text())
    assert (tmp_path / "discretization.png").stat().st_size > 0
    assert data["closed_loop"]["ratios"]["d2_step_rms_explicit_over_implicit"] > 1
    assert np.isfinite(data["closed_loop"]["ratios"]["hover_position_rms_implicit_over_explicit"])
    assert set(data["closed_loop"]["ratios_by_method"]) == {"implicit", "livne-levant"}
