"""Figures of a robustness campaign (Monte Carlo, gain sweeps), from its rows, table and summary.

The functions take plain data (lists of row dicts and the summary dict a
campaign writes to ``<kind>_summary.json``), never the campaign runner:

* :func:`montecarlo_figures`: per metric group a 2 x 2 grid (one axis per
  entry) of every run as a dot, a row per controller (``rms_error``), and box
  plots (``rms_error``, ``rms_input``) over the runs that finished;
* :func:`sweep_figures`: for one swept gain a line plot of the mean (and 95th
  percentile) RMS error against the value, a cross on the axis where a run did
  not finish; for two gains a heat map per controller (grey: did not finish);
* :func:`figure_png`, :func:`figure_svg`: a figure as PNG or SVG bytes, the same bytes on every run.

Figures are built on the Agg canvas directly (no pyplot, no display);
matplotlib is imported when a figure is made.
"""

from __future__ import annotations

import re
from typing import Any, Mapping, Sequence

import numpy as np

from heli_sym.plots.style import SVG_HASHSALT, controller_style, figure_file_bytes
from heli_sym.wording import counted

__all__ = ["montecarlo_figures", "sweep_figures", "figure_png", "figure_svg", "figure_files", "FIGURE_FORMATS"]

#: The files of every campaign figure: a PNG to look at, an SVG to scale and print.
FIGURE_FORMATS = ("png", "svg")


def figure_png(fig: Any) -> bytes:
    """PNG bytes of ``fig`` at 100 dpi, no "Software" entry in the metadata.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.

    Returns
    -------
    bytes
        The file's content.
    """
    return figure_file_bytes(fig, "png", 100)


def figure_svg(fig: Any) -> bytes:
    """SVG bytes of ``fig``: no date in the metadata, element ids from a fixed salt, text as paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.

    Returns
    -------
    bytes
        The file's content.
    """
    return figure_file_bytes(fig, "svg", 100, {"svg.hashsalt": SVG_HASHSALT, "svg.fonttype": "path"})


def figure_files(fig: Any) -> dict[str, bytes]:
    """``fig`` in every format of :data:`FIGURE_FORMATS`: ``{"png": bytes, "svg": bytes}``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.

    Returns
    -------
    dict of str to bytes
    """
    writers = {"png": figure_png, "svg": figure_svg}
    return {fmt: writers[fmt](fig) for fmt in FIGURE_FORMATS}


def _unit(entry: str) -> str:
    """Unit of a metric entry: yaw (psi) and the inputs (col, lon, lat, ped) in rad, positions in m."""
    return "rad" if entry in ("psi", "col", "lon", "lat", "ped") else "m"


def _ok_values(rows: list[dict[str, Any]], controller: str, metric: str) -> np.ndarray:
    return np.array([r[metric] for r in rows if r["controller"] == controller and r["status"] == "ok"], float)


def _runs_panel(ax: Any, names: Sequence[str], data: list[np.ndarray], xlabel: str) -> None:
    """Every run a dot, one row per controller, its mean a black tick and its range in % at the right."""
    keep = [(i, n, d) for i, (n, d) in enumerate(zip(names, data)) if d.size]
    ax.set_xlabel(xlabel)
    if not keep:
        _nothing_finished(ax)
        return
    for row, (i, n, d) in enumerate(keep):
        st = controller_style(n, i)
        # the runs spread over the row's height in run order: every dot visible, the same picture every time
        y = row + (np.linspace(-0.22, 0.22, d.size) if d.size > 1 else np.zeros(1))
        ax.scatter(d, y, s=16, color=st.color, alpha=0.75, edgecolors="none", label=st.label, zorder=3)
        mean = float(np.mean(d))
        ax.plot([mean, mean], [row - 0.32, row + 0.32], color="black", linewidth=1.2, zorder=4)
        spread = (float(np.max(d)) - float(np.min(d))) / abs(mean) * 100 if mean else float("nan")
        ax.annotate(f"{spread:.2g} %", xy=(1.0, row), xycoords=("axes fraction", "data"), xytext=(4, 0),
                    textcoords="offset points", va="center", fontsize=8)
    ax.set_yticks(range(len(keep)), [n for _, n, _ in keep])
    ax.set_ylim(len(keep) - 0.5, -0.5)  # the first controller on top, as in the tables


def _nothing_finished(ax: Any) -> None:
    """An empty panel that says why: no run of any controller finished."""
    ax.text(0.5, 0.5, "no run finished", transform=ax.transAxes, ha="center", va="center", color="0.35")
    ax.set_xticks([])
    ax.set_yticks([])


def montecarlo_figures(summary: Mapping[str, Any], rows: list[dict[str, Any]],
                       entries: Mapping[str, Sequence[str]]) -> dict[str, Any]:
    """Every run's RMS error per axis, and box plots of the RMS errors and inputs, of a Monte Carlo campaign.

    The ``runs`` figure draws each run that finished as a dot, one row per
    controller on an axis shared by all of them, with the controller's mean as a
    black tick and its range (max - min) in percent of its mean at the right of the
    row: overlaid histograms hid each other wherever two controllers' runs fell in
    the same bins, and a realisation-to-realisation spread far narrower than the
    gaps between controllers (a short hover) showed as a single bar.

    Parameters
    ----------
    summary : dict
        The campaign summary (``controllers``, ``scenario``, ``duration``, ``runs``).
    rows : list of dict
        One per run: ``controller``, ``status`` and ``rms_error_<e>`` / ``rms_input_<e>``.
    entries : dict
        Entries (four each) of the ``"rms_error"`` and ``"rms_input"`` groups.

    Returns
    -------
    dict of str to Figure
        ``montecarlo_rms_error_runs``, ``montecarlo_rms_error_box``, ``montecarlo_rms_input_box``.
    """
    from matplotlib.figure import Figure

    s = summary
    names = s["controllers"]
    figs: dict[str, Any] = {}
    for group, kinds in (("rms_error", ("runs", "box")), ("rms_input", ("box",))):
        for kind in kinds:
            fig = Figure(figsize=(10, 6.5), layout="constrained")
            axes = fig.subplots(2, 2).ravel()
            for ax, e in zip(axes, entries[group]):
                data = [_ok_values(rows, n, f"{group}_{e}") for n in names]
                if kind == "runs":
                    _runs_panel(ax, names, data, f"RMS error {e} [{_unit(e)}]")
                else:
                    keep = [(n, d) for n, d in zip(names, data) if d.size]
                    if keep:
                        ax.boxplot([d for _, d in keep], tick_labels=[n for n, _ in keep])
                    else:
                        _nothing_finished(ax)
                    ax.set_ylabel(f"{group.replace('_', ' ')} {e} [{_unit(e)}]")
                ax.set_title(e)
                ax.grid(alpha=0.3)
            if kind == "runs":
                fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=4, frameon=False)
            unfinished = {n: sum(1 for r in rows if r["controller"] == n and r["status"] != "ok") for n in names}
            div = ", ".join(f"{n}: {k}" for n, k in unfinished.items() if k)
            fig.suptitle(f"Monte Carlo {s['scenario']} {s['duration']:g} s, {counted(s['runs'], 'seed')} "
                         + (f"(not finished - {div})" if div else "(every run finished)"))
            figs[f"montecarlo_{group}_{kind}"] = fig
    return figs


def sweep_figures(summary: Mapping[str, Any], table: list[dict[str, Any]], entries: Sequence[str]) -> dict[str, Any]:
    """Line plot (one swept gain) or heat maps (two) of a sweep's mean RMS errors.

    Parameters
    ----------
    summary : dict
        The campaign summary (``controllers``, ``params``, ``values``, ``values2``,
        ``scenario``, ``duration``, ``runs``).
    table : list of dict
        One per controller and grid point: the swept values, ``ok``, ``runs`` and
        ``rms_error_<e>_mean`` / ``rms_error_<e>_p95``.
    entries : sequence of str
        The four RMS error entries.

    Returns
    -------
    dict of str to Figure
        ``sweep_<param>`` for one gain; ``sweep_<param>_x_<param2>_<controller>`` for two.
    """
    from matplotlib.figure import Figure

    s = summary
    names, params = s["controllers"], s["params"]
    figs: dict[str, Any] = {}
    safe = "_x_".join(re.sub(r"[^A-Za-z0-9]+", "_", p).strip("_") for p in params)
    if len(params) == 1:
        p = params[0]
        fig = Figure(figsize=(10, 6.5), layout="constrained")
        axes = fig.subplots(2, 2).ravel()
        vals = np.array(s["values"], float)
        with np.errstate(over="ignore"):  # 1e-320 to 1: the ratio overflows to inf, which is > 50
            logx = bool(np.all(vals > 0) and vals.max() / vals.min() > 50)
        for ax, e in zip(axes, entries):
            for n in names:
                rs = [r for r in table if r["controller"] == n]
                x = np.array([r[p] for r in rs], float)
                y = np.array([r[f"rms_error_{e}_mean"] for r in rs], float)
                line = ax.plot(x, y, "o-", label=n)[0]
                if s["runs"] > 1:
                    ax.plot(x, [r[f"rms_error_{e}_p95"] for r in rs], "--", color=line.get_color(), alpha=0.6)
                bad = [r[p] for r in rs if r["ok"] < r["runs"]]
                if bad:
                    ax.plot(bad, np.zeros(len(bad)), "x", color=line.get_color(), markersize=9,
                            transform=ax.get_xaxis_transform(), clip_on=False)
            if logx:
                ax.set_xscale("log")
            ax.set_xlabel(p)
            ax.set_ylabel(f"RMS error {e}" + (" (mean; -- p95)" if s["runs"] > 1 else ""))
            ax.set_title(e)
            ax.grid(alpha=0.3)
        axes[0].legend()
        fig.suptitle(f"Sweep of {p}: {s['scenario']} {s['duration']:g} s (x on the axis: a run did not finish)")
        figs[f"sweep_{safe}"] = fig
        return figs
    p1, p2 = params
    v1, v2 = list(s["values"]), list(s["values2"])
    for n in names:
        fig = Figure(figsize=(11, 8), layout="constrained")
        axes = fig.subplots(2, 2).ravel()
        for ax, e in zip(axes, entries):
            z = np.full((len(v2), len(v1)), np.nan)
            for r in table:
                if r["controller"] == n:
                    z[v2.index(r[p2]), v1.index(r[p1])] = r[f"rms_error_{e}_mean"]
            im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap="viridis")
            ax.set_facecolor("0.8")
            ax.set_xticks(range(len(v1)), [f"{v:g}" for v in v1])
            ax.set_yticks(range(len(v2)), [f"{v:g}" for v in v2])
            ax.set_xlabel(p1)
            ax.set_ylabel(p2)
            ax.set_title(f"RMS error {e} (grey: did not finish)")
            fig.colorbar(im, ax=ax)
            if len(v1) * len(v2) <= 144:
                for (j, i), val in np.ndenumerate(z):
                    ax.text(i, j, "div" if not np.isfinite(val) else f"{val:.2g}", ha="center", va="center",
                            fontsize=7, color="k" if not np.isfinite(val) else "w")
        fig.suptitle(f"{n}: sweep of {p1} x {p2}, {s['scenario']} {s['duration']:g} s")
        figs[f"sweep_{safe}_{n}"] = fig
    return figs
