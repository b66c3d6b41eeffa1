"""The report's Monte-Carlo section embeds the campaign's spread as figures, PNG and SVG."""

from __future__ import annotations

import html
import math

import pytest

from heli_sym.campaign import monte_carlo
from heli_sym.campaign.result import ROW_METRICS
from heli_sym.report.context import Context
from heli_sym.report.sections import montecarlo as mc_section

CONTROLLERS = ["csmc", "smc"]


def _summary_and_rows(status_of_last: str = "ok") -> dict:
    rows = []
    for c in CONTROLLERS:
        for seed in range(4):
            row = {"controller": c, "run": seed, "seed": seed, "status": "ok", "diverged": False, "message": ""}
            for g, keys in ROW_METRICS.items():
                for i, k in enumerate(keys):
                    row[f"{g}_{k}"] = 0.1 * (1 + i) * (1 + seed) * (2 if c == "smc" else 1)
            rows.append(row)
    rows[-1]["status"] = status_of_last
    if status_of_last != "ok":
        for g, keys in ROW_METRICS.items():
            for k in keys:
                rows[-1][f"{g}_{k}"] = math.nan
    table = [{"controller": c, "ok": sum(r["status"] == "ok" for r in rows if r["controller"] == c), "runs": 4,
              **{f"{g}_{k}_{st}": 0.1 for g, keys in ROW_METRICS.items() for k in keys for st in ("mean", "p95", "max")}}
             for c in CONTROLLERS]
    return {"runs": 4, "seeds": [0, 3], "scenario": "hover", "duration": 5.0, "controllers": CONTROLLERS,
            "n_runs": 8, "n_diverged": int(status_of_last != "ok"), "n_errors": 0, "table": table,
            "not_ok": [r for r in rows if r["status"] != "ok"], "rows": rows}


@pytest.mark.parametrize("last", ["ok", "diverged"])
def test_the_section_embeds_three_figures_written_as_png_and_svg(tmp_path, monkeypatch, last):
    calls = []

    def fake_campaign(**kw):
        calls.append(kw)
        return _summary_and_rows(last)

    monkeypatch.setattr(monte_carlo, "default_campaign", fake_campaign)
    ctx = Context(0, False, tmp_path, False)
    res = mc_section.section_montecarlo(ctx)
    assert calls and calls[0]["with_rows"] is True and res["errors"] == []
    figs = res["data"]["figures"]
    assert [f["name"] for f in figs] == ["montecarlo_rms_error_runs", "montecarlo_rms_error_box",
                                         "montecarlo_rms_input_box"]
    assert res["html"].count("data:image/png;base64,") == 3
    for f in figs:
        assert (tmp_path / f["png"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (tmp_path / f["svg"]).read_text(encoding="utf-8")
        assert f["svg"] in res["html"] and html.escape(f["caption"]) in res["html"]
        assert "4 disturbance realisations (seeds 0-3)" in f["caption"]
    assert "rows" not in res["data"]  # the runs feed the figures, not the section's data
    assert "What this measures: every run starts 1.5 m from the reference" in res["html"]  # the hover's start


def test_default_campaign_rows_leave_out_what_changes_between_calls(monkeypatch):
    from heli_sym.campaign.result import RUNTIME_COLUMNS

    class Res:
        summary = {"runs": 1, "timing": {}, "workers": {}}
        rows = [{"controller": "csmc", "seed": 0, "status": "ok", "wall_s": 0.1, "cache_hit": True, "worker": "w",
                 "pid": 7}]

    monkeypatch.setattr(monte_carlo, "montecarlo", lambda *a, **k: Res())
    monkeypatch.setattr(monte_carlo, "format_summary", lambda res, timing=False: "text")
    out = monte_carlo.default_campaign(with_rows=True)
    assert out["rows"] == [{"controller": "csmc", "seed": 0, "status": "ok"}]
    assert not set(RUNTIME_COLUMNS) & set(out["rows"][0])
    assert "rows" not in monte_carlo.default_campaign()
