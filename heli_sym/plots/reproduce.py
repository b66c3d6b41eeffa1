"""Figures of the reproduction study, from the dict :func:`heli_sym.analysis.reproduce.reproduce` returns.

* :func:`distance_figure`: the distance of every evaluated hypothesis (sorted),
  the default and the best marked;
* :func:`ratio_heatmap`: per cell log10(reproduced / printed) for the default and
  the best hypothesis (rows: controllers, columns: the 8 columns of Tables 1-2;
  grey: diverged; a reproduced 0 at the scale's end, written 0);
* :func:`reproduce_figures`: both, by file stem.

Built on the Agg canvas (no pyplot); PNG bytes via :func:`heli_sym.plots.campaign.figure_png`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from heli_sym.plots.style import OKABE_ITO
from heli_sym.wording import counted

__all__ = ["DARK_LOG10", "distance_figure", "ratio_heatmap", "reproduce_figures"]


def _label(h: Mapping[str, str], default: Mapping[str, str]) -> str:
    diff = [f"{k}={v}" for k, v in h.items() if default.get(k) != v]
    return ", ".join(diff) or "default"


def distance_figure(result: Mapping[str, Any]) -> Any:
    """Bar chart of the distance of every hypothesis, smallest first.

    Parameters
    ----------
    result : mapping
        The study's result.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    d0 = result["default"]["assumptions"]
    hyps = sorted(result["hypotheses"], key=lambda h: h["distance"])
    n = len(hyps)
    fig = Figure(figsize=(8.0, max(2.5, 0.22 * n + 1.2)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    # colour-blind-safe (Okabe-Ito) and told apart by hatching too
    role = ["best" if h["assumptions"] == result["best"]["assumptions"] else
            "default" if h["assumptions"] == d0 else "other" for h in hyps]
    look = {"best": (OKABE_ITO["bluish green"], "//"), "default": (OKABE_ITO["vermillion"], "xx"),
            "other": (OKABE_ITO["blue"], "")}
    bars = ax.barh(np.arange(n), [h["distance"] for h in hyps], color=[look[r][0] for r in role])
    for bar, r in zip(bars, role):
        bar.set_hatch(look[r][1])
    ax.set_yticks(np.arange(n))
    ax.set_yticklabels([_label(h["assumptions"], d0) for h in hyps], fontsize=8)
    ax.invert_yaxis()
    ax.axvline(math.log10(2.0), color="k", lw=0.8, ls="--")
    ax.set_xlabel("distance: mean |log10(reproduced / printed)| over 24 cells [-]\n(dashed: a factor 2 per cell)")
    ax.set_title(f"{counted(n, 'hypothesis')} ({result['search']})\nbest: green, hatched //; default: vermillion, hatched xx",
                 fontsize=9)
    fig.tight_layout()
    return fig


#: |log10 ratio| beyond which a cell's colour is dark enough for white text (RdBu_r on [-2, 2]).
DARK_LOG10 = 1.1


def _ratio_text(r: float) -> str:
    """A cell's ratio in at most 5 characters where it can be: ``160``, ``2.5``, ``0.013``, ``1e+06``."""
    return f"{r:.0f}" if 99.5 <= r < 9999.5 else f"{r:.2g}"


def ratio_heatmap(result: Mapping[str, Any]) -> Any:
    """Per-cell log10 ratio of the default and the best hypothesis, side by side.

    Parameters
    ----------
    result : mapping
        The study's result.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    im = None
    for ax, key in zip(axes, ("default", "best")):
        cells = result[key]["cells"]
        ctrls = list(dict.fromkeys(c["controller"] for c in cells))
        cols = list(dict.fromkeys(c["column"] for c in cells))
        grid = np.full((len(ctrls), len(cols)), np.nan)
        for c in cells:
            if c["ratio"] is not None:  # a reproduced 0 is -inf: drawn at the scale's end, written 0
                grid[ctrls.index(c["controller"]), cols.index(c["column"])] = (
                    math.log10(c["ratio"]) if c["ratio"] > 0 else -math.inf)
        masked = np.ma.masked_invalid(np.clip(grid, -2, 2))  # grey: diverged (NaN)
        im = ax.imshow(masked, cmap="RdBu_r", vmin=-2, vmax=2, aspect="auto")
        ax.set_facecolor("0.7")
        for i in range(len(ctrls)):
            for j in range(len(cols)):
                txt = "div" if np.isnan(grid[i, j]) else _ratio_text(10 ** grid[i, j])
                dark = not np.isnan(grid[i, j]) and abs(grid[i, j]) > DARK_LOG10  # white on the dark ends
                ax.text(j, i, txt, ha="center", va="center", fontsize=7.5, color="white" if dark else "black")
        ax.set_xticks(range(len(cols)))
        ax.set_xticklabels(cols)
        ax.set_yticks(range(len(ctrls)))
        ax.set_yticklabels(ctrls if key == "default" else [])
        ax.set_title(f"{key}: distance {result[key]['distance']:.3f} (cells: reproduced / printed)", fontsize=9)
    fig.colorbar(im, ax=list(axes), label="log10(reproduced / printed) [-]")
    return fig


def reproduce_figures(result: Mapping[str, Any]) -> dict[str, Any]:
    """Both figures of the study by file stem (``reproduce_distance``, ``reproduce_ratios``).

    Parameters
    ----------
    result : mapping
        The study's result.

    Returns
    -------
    dict of str to Figure
    """
    return {"reproduce_distance": distance_figure(result), "reproduce_ratios": ratio_heatmap(result)}
