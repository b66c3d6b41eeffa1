"""Monte-Carlo figures: controller styles, units, a true 'finished' title."""

from __future__ import annotations

from heli_sym.plots.campaign import montecarlo_figures
from heli_sym.plots.style import controller_style

ENTRIES = {"rms_error": ("x", "y", "z", "psi"), "rms_input": ("col", "lon", "lat", "ped")}


def _rows(status_last: str = "ok") -> list[dict]:
    rows = []
    for n in ("csmc", "smc"):
        for k in range(6):
            r = {"controller": n, "status": status_last if (n == "smc" and k == 5) else "ok"}
            for g, es in ENTRIES.items():
                for e in es:
                    r[f"{g}_{e}"] = 0.1 + 0.01 * k
            rows.append(r)
    return rows


SUMMARY = {"controllers": ["csmc", "smc"], "scenario": "hover", "duration": 5.0, "runs": 6}


def test_title_says_every_run_finished_when_they_did():
    figs = montecarlo_figures(SUMMARY, _rows(), ENTRIES)
    assert all("every run finished" in f.get_suptitle() for f in figs.values())
    figs = montecarlo_figures(SUMMARY, _rows("diverged"), ENTRIES)
    title = figs["montecarlo_rms_error_box"].get_suptitle()
    assert "not finished - smc: 1" in title and "csmc" not in title.split("not finished")[1]


def test_units_and_styles():
    figs = montecarlo_figures(SUMMARY, _rows(), ENTRIES)
    hist = figs["montecarlo_rms_error_runs"]
    assert [ax.get_xlabel() for ax in hist.axes] == ["RMS error x [m]", "RMS error y [m]", "RMS error z [m]",
                                                      "RMS error psi [rad]"]
    assert all(ax.get_ylabel().endswith("[rad]") for ax in figs["montecarlo_rms_input_box"].axes)
    assert hist.legends and not any(ax.get_legend() for ax in hist.axes)
    texts = [t.get_text() for t in hist.legends[0].get_texts()]
    assert texts == [controller_style("csmc").label, controller_style("smc").label]


def test_figure_files_are_png_and_svg_and_the_same_bytes_every_time():
    from heli_sym.campaign.result import ROW_METRICS
    from heli_sym.plots.campaign import FIGURE_FORMATS, figure_files

    summary = {"controllers": ["csmc", "smc"], "scenario": "hover", "duration": 5.0, "runs": 4}
    fig = montecarlo_figures(summary, _rows(), ROW_METRICS)["montecarlo_rms_error_box"]
    a, b = figure_files(fig), figure_files(fig)
    assert tuple(a) == FIGURE_FORMATS == ("png", "svg")
    assert a == b  # byte-stable: no date, a fixed SVG id salt
    assert a["png"][:8] == b"\x89PNG\r\n\x1a\n" and b"<svg" in a["svg"] and b"<dc:date>" not in a["svg"]


def test_every_run_is_a_dot_in_its_controllers_row_with_the_mean_and_range():
    rows = _rows("diverged")  # smc's last run did not finish: 5 dots
    for r in rows:
        if r["controller"] == "smc":
            r["rms_error_x"] = 2.0  # a spread of zero: every dot at one place, still one per run
    fig = montecarlo_figures(SUMMARY, rows, ENTRIES)["montecarlo_rms_error_runs"]
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["csmc", "smc"]
    dots = [c.get_offsets() for c in ax.collections]
    assert [len(d) for d in dots] == [6, 5]
    assert sorted(dots[0][:, 0]) == [0.1 + 0.01 * k for k in range(6)] and set(dots[1][:, 0]) == {2.0}
    assert all(abs(y - 0) <= 0.25 for y in dots[0][:, 1]) and all(abs(y - 1) <= 0.25 for y in dots[1][:, 1])
    assert len(set(dots[0][:, 1])) == 6  # spread over the row, none hidden behind another
    means = [ln.get_xdata()[0] for ln in ax.lines]
    assert means == [sum(0.1 + 0.01 * k for k in range(6)) / 6, 2.0]
    assert [t.get_text() for t in ax.texts] == ["40 %", "0 %"]  # (0.15 - 0.10) / 0.125; no spread


def test_a_campaign_where_no_run_finished_draws_empty_panels_without_warnings():
    import warnings

    rows = [dict(r, status="diverged") for r in _rows()]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's singular-limits warning is an error here
        figs = montecarlo_figures(SUMMARY, rows, ENTRIES)
        for fig in figs.values():
            fig.canvas.draw()
    for fig in figs.values():
        assert all([t.get_text() for t in ax.texts] == ["no run finished"] for ax in fig.axes)
