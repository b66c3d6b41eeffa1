"""Figures of a comparison, the counterparts of the paper's Figures 3-12.

:func:`make_figures` overlays several controllers' runs of one scenario:

==============  =====================  ==========================================
hover (5.1)     maneuver (5.2)         content
==============  =====================  ==========================================
fig3            fig7                   d_1, d_2, d_3: truth and CSMC's FTDO estimates
                                       (ENDO-SMC's NDO estimates dashed when present)
fig4            fig8                   x, y, z, psi against the reference
--              fig9                   tracking errors P - P_r, psi - psi_r
--              fig10                  x-y plane
fig5            fig11                  control inputs: continuous laws, switching laws
                                       (their own column), a 1 s window at full 1 ms
                                       resolution (chattering visible)
fig6            fig12                  sliding surfaces sigma_P, sigma_psi, laid out
                                       likewise (no NMPC: it has no sliding surface)
==============  =====================  ==========================================

A scenario of another name gets all six kinds, keyed by their slug
(``"disturbance"``, ``"positions"``, ``"errors"``, ``"xy"``, ``"inputs"``, ``"surfaces"``).

Long series are reduced to at most ``MAX_POINTS`` points by a min/max
envelope (each bin keeps its smallest and largest sample, in time order), so
a switching input still fills its band instead of being aliased away.

Figures are built on the Agg canvas directly (no pyplot, no display).
:func:`save_figures` writes them atomically; SVG output is byte-reproducible
(fixed ``svg.hashsalt``, no date in the metadata).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from heli_sym.errors import ConfigError
from heli_sym.fileio import atomic_write_set, safe_filename
from heli_sym.plots.style import (REFERENCE_STYLE, SVG_HASHSALT, TRUTH_STYLE, controller_style, figure_file_bytes,
                                  quiet_glyphs,
                                  has_sliding_surface, is_switching)

__all__ = ["ESTIMATORS", "MAX_POINTS", "ZOOM_SECONDS", "FIGURE_NUMBERS", "DISTURBANCE_UNITS", "SIGMA_UNITS",
           "drawn_controllers", "figure_keys", "make_figures", "figure_bytes", "figure_set", "save_figures", "envelope"]

MAX_POINTS = 4000
ZOOM_SECONDS = 1.0
FORMATS = ("png", "svg", "pdf")

#: Figure numbers of the paper per scenario and figure kind.
FIGURE_NUMBERS: dict[str, dict[str, int]] = {
    "hover": {"disturbance": 3, "positions": 4, "inputs": 5, "surfaces": 6},
    "maneuver": {"disturbance": 7, "positions": 8, "errors": 9, "xy": 10, "inputs": 11, "surfaces": 12},
}
_KINDS = ("disturbance", "positions", "errors", "xy", "inputs", "surfaces")
_RC = {"svg.hashsalt": SVG_HASHSALT, "svg.fonttype": "path", "font.size": 8.0, "axes.grid": True,
       "grid.alpha": 0.3, "legend.fontsize": 7.5, "path.simplify": False}
#: Units of the lumped disturbances of eq. (8)-(9): d_1 enters xi_2' (acceleration), d_2 enters xi_4'
#: (the fourth derivative of position), d_3 enters xi_6' (yaw acceleration).
DISTURBANCE_UNITS = {"d1": "m/s$^2$", "d2": "m/s$^4$", "d3": "rad/s$^2$"}
#: Units of the sliding variables: sigma_P (eq. 30) is a jerk error, sigma_psi (eq. 33) a yaw-rate error.
SIGMA_UNITS = {"P": "m/s$^3$", "psi": "rad/s"}


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Reduce ``(t, y)`` to at most ``max_points`` points keeping each bin's min and max.

    Parameters
    ----------
    t, y : ndarray, shape (N,)
        Sample times [s] and values of one curve.
    max_points : int, default MAX_POINTS
        Largest number of points kept (two per bin: its min and max).

    Returns
    -------
    (t, y) : ndarrays
        The input itself when ``N <= max_points``.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    n = t.size
    if n <= max_points:
        return t, y
    nb = max(max_points // 2, 1)
    edges = np.linspace(0, n, nb + 1).astype(int)
    ts, ys = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        seg = y[a:b]
        i, j = a + int(np.argmin(seg)), a + int(np.argmax(seg))
        for k in sorted({i, j}):
            ts.append(t[k])
            ys.append(y[k])
    return np.asarray(ts), np.asarray(ys)


def _style(name: str, i: int) -> dict[str, Any]:
    return controller_style(name, i).kwargs()


def _new(nrows: int, ncols: int, title: str, size: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    fig.suptitle(title)
    return fig, axes


def _legend(fig: Figure) -> None:
    """One legend for the whole figure, above the axes (never over data)."""
    seen: dict[str, Any] = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if not lab.startswith("_"):
                seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncols=min(len(seen), 4),
                   frameon=False)


def _zoom_window(t: np.ndarray) -> tuple[float, float]:
    """A 1 s window in the middle of the run (the whole run if shorter).

    The run's length is its last sample plus one step (a 20 s run's samples end at 19.999 s), so the
    window of a 20 s run is 9.5-10.5 s.
    """
    T = float(t[-1]) + (float(t[1] - t[0]) if t.size > 1 else 0.0) if t.size else 0.0
    if T <= ZOOM_SECONDS:
        return 0.0, T
    a = round(0.5 * T - 0.5 * ZOOM_SECONDS, 3)
    return a, a + ZOOM_SECONDS


def _plot(ax: Any, t: np.ndarray, y: np.ndarray, **kw: Any) -> None:
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, **kw)


def _fig_disturbance(results: dict[str, Any], title: str) -> Figure | None:
    ref = results.get("csmc") or next((r for r in results.values() if np.any(r.d_hat)), None)
    if ref is None:
        return None
    names = ["d1_x", "d1_y", "d1_z", "d2_x", "d2_y", "d2_z", "d3"]
    fig, axes = _new(4, 2, title, (9.0, 8.5), sharex=True)
    flat = [axes[0, 0], axes[1, 0], axes[2, 0], axes[0, 1], axes[1, 1], axes[2, 1], axes[3, 0]]
    axes[3, 1].set_visible(False)
    estimators = [(n, lab) for n, lab in ESTIMATORS if n in results]
    for i, (ax, n) in enumerate(zip(flat, names)):
        _plot(ax, ref.t, ref.d_true[:, i], **TRUTH_STYLE, label="true disturbance")
        for k, (c, lab) in enumerate(estimators):
            _plot(ax, results[c].t, results[c].d_hat[:, i], **{**_style(c, k), "label": lab})
        sym, _, axis = n.partition("_")
        ax.set_ylabel(f"${sym[0]}_{{{sym[1]}{',' + axis if axis else ''}}}$ [{DISTURBANCE_UNITS[sym]}]")
    for ax in (axes[2, 1], axes[3, 0]):
        ax.set_xlabel("t [s]")
        ax.xaxis.set_tick_params(labelbottom=True)
    _legend(fig)
    return fig


def _fig_positions(results: dict[str, Any], title: str) -> Figure:
    fig, axes = _new(4, 1, title, (8.0, 8.5), sharex=True)
    first = next(iter(results.values()))
    labels = ["x [m]", "y [m]", "z [m] (NED, down)", r"$\psi$ [rad]"]
    for j, ax in enumerate(axes[:, 0]):
        ref = first.P_r[:, j] if j < 3 else first.psi_r
        _plot(ax, first.t, ref, **REFERENCE_STYLE, label="reference")
        for i, (n, r) in enumerate(results.items()):
            _plot(ax, r.t, r.x[:, j] if j < 3 else r.x[:, 8], **_style(n, i))
        ax.set_ylabel(labels[j])
    axes[-1, 0].set_xlabel("t [s]")
    _legend(fig)
    return fig


def _fig_errors(results: dict[str, Any], title: str) -> Figure:
    fig, axes = _new(4, 1, title, (8.0, 8.5), sharex=True)
    labels = ["$x - x_r$ [m]", "$y - y_r$ [m]", "$z - z_r$ [m]", r"$\psi - \psi_r$ [rad]"]
    for j, ax in enumerate(axes[:, 0]):
        for i, (n, r) in enumerate(results.items()):
            e = r.x[:, j] - r.P_r[:, j] if j < 3 else r.x[:, 8] - r.psi_r
            _plot(ax, r.t, e, **_style(n, i))
        ax.set_ylabel(labels[j])
    axes[-1, 0].set_xlabel("t [s]")
    _legend(fig)
    return fig


def _fig_xy(results: dict[str, Any], title: str) -> Figure:
    fig, axes = _new(1, 1, title, (6.5, 5.5))
    ax = axes[0, 0]
    first = next(iter(results.values()))
    step = max(1, first.t.size // MAX_POINTS)
    ax.plot(first.P_r[::step, 0], first.P_r[::step, 1], **REFERENCE_STYLE, label="reference")
    for i, (n, r) in enumerate(results.items()):
        s = max(1, r.t.size // MAX_POINTS)
        ax.plot(r.x[::s, 0], r.x[::s, 1], **_style(n, i))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    _legend(fig)
    return fig


def _fig_with_zoom(results: dict[str, Any], title: str, series: str, labels: list[str]) -> Figure | None:
    """Full run (continuous controllers; switching ones in their own column) and a 1 s zoom of all."""
    if not results:
        return None
    names = list(results)
    smooth = [n for n in names if not is_switching(n)]
    switching = [n for n in names if is_switching(n)]
    groups = [g for g in (smooth, switching) if g]
    ratios = [3] * len(groups) + [1.4]
    fig, axes = _new(4, len(groups) + 1, title, (4.0 + 3.2 * len(groups), 8.5), width_ratios=ratios)
    first = results[names[0]]
    a, b = _zoom_window(first.t)
    for j in range(4):
        for col, group in enumerate(groups):
            ax = axes[j, col]
            for n in group:
                r = results[n]
                _plot(ax, r.t, getattr(r, series)[:, j], **_style(n, names.index(n)))
            ax.axvspan(a, b, color="0.9", zorder=0)
            ax.set_ylabel(labels[j])
        zoom = axes[j, -1]
        for i, n in enumerate(names):
            r = results[n]
            m = (r.t >= a) & (r.t <= b)
            zoom.plot(r.t[m], getattr(r, series)[m, j], **{**_style(n, i), "label": "_zoom"})
        zoom.set_ylabel(labels[j])
    if len(groups) == 2:
        axes[0, 0].set_title("continuous laws")
        axes[0, 1].set_title("switching laws (sign): chattering band")
    axes[0, -1].set_title(f"zoom {a:g}-{b:g} s\n(every 1 ms sample)")
    for ax in axes[-1, :]:
        ax.set_xlabel("t [s]")
    _legend(fig)
    return fig


def _freeze_layout(fig: Figure) -> None:
    """Run the constrained layout once, then fix the axes where it put them.

    Constrained layout iterates from the current positions, so every later draw
    would move the axes by round-off and change the SVG clip-path ids; freezing
    makes repeated saves of the same figure byte-identical.
    """
    quiet_glyphs()
    fig.draw_without_rendering()
    for ax in fig.axes:
        ax.apply_aspect()
        ax.set_position(ax.get_position(original=False), which="both")
    fig.set_layout_engine("none")


#: The controllers whose disturbance estimates the disturbance figure draws, and their legend labels.
ESTIMATORS = (("csmc", "FTDO estimate (CSMC)"), ("endo-smc", "NDO estimate (ENDO-SMC)"))


def drawn_controllers(results: dict[str, Any], kind: str) -> list[str]:
    """The controllers of ``results`` a figure of ``kind`` draws (the disturbance and surface figures leave some out).

    Parameters
    ----------
    results : dict
        ``{controller name: SimulationResult}``.
    kind : str
        A kind of :func:`figure_keys` (``"disturbance"``, ``"surfaces"``, ...).

    Returns
    -------
    list of str
    """
    if kind == "disturbance":
        return [n for n, _ in ESTIMATORS if n in results]
    if kind == "surfaces":
        return [n for n in results if has_sliding_surface(n)]
    return list(results)


def figure_keys(results: dict[str, Any], scenario_name: str) -> dict[str, str]:
    """The figures :func:`make_figures` draws for ``results``, in order: ``{key: kind}``.

    Parameters
    ----------
    results : dict
        ``{controller name: SimulationResult}``.
    scenario_name : str
        As for :func:`make_figures`.

    Returns
    -------
    dict of str to str
        E.g. ``{"fig7_disturbance": "disturbance", ...}``; no disturbance figure without an
        observer's estimates, no surface figure without a controller that has a sliding surface.
    """
    numbers = FIGURE_NUMBERS.get(scenario_name)
    out: dict[str, str] = {}
    for kind in _KINDS:
        if numbers is not None and kind not in numbers:
            continue
        if kind == "disturbance" and "csmc" not in results and not any(np.any(r.d_hat) for r in results.values()):
            continue
        if kind == "surfaces" and not any(has_sliding_surface(n) for n in results):
            continue
        out[f"fig{numbers[kind]}_{kind}" if numbers else kind] = kind
    return out


def make_figures(results: dict[str, Any], scenario_name: str) -> dict[str, Figure]:
    """Figures overlaying the runs of one scenario (see module docstring).

    Every controller is drawn in its style of :mod:`heli_sym.plots.style` (Okabe-Ito colour and
    its own line style); one legend per figure sits below the axes; switching controllers get their
    own column in the input and surface figures; controllers without a sliding surface (the NMPC
    baselines) are left out of the surface figure. :func:`heli_sym.plots.captions.figure_captions`
    gives the caption of each figure.

    Parameters
    ----------
    results : dict
        ``{controller name: SimulationResult}``, all of the same scenario (e.g. the second value
        of ``compare(..., return_results=True)``).
    scenario_name : str
        ``"hover"`` gives fig3-fig6, ``"maneuver"`` fig7-fig12 (the paper's numbering); any other
        name gives all kinds keyed by slug.

    Returns
    -------
    dict
        ``{key: matplotlib.figure.Figure}``, keys as :func:`figure_keys`.

    Raises
    ------
    ConfigError
        No results.
    """
    if not results:
        raise ConfigError("make_figures: no simulation results to plot")
    numbers = FIGURE_NUMBERS.get(scenario_name)
    out: dict[str, Figure] = {}
    with matplotlib.rc_context(_RC):
        for key, kind in figure_keys(results, scenario_name).items():
            num = numbers[kind] if numbers else None
            head = f"Fig. {num} ({scenario_name}): " if num else f"{scenario_name}: "
            if kind == "disturbance":
                fig = _fig_disturbance(results, head + "disturbances and their estimates")
            elif kind == "positions":
                fig = _fig_positions(results, head + "position and yaw angle")
            elif kind == "errors":
                fig = _fig_errors(results, head + "tracking errors")
            elif kind == "xy":
                fig = _fig_xy(results, head + "x-y plane")
            elif kind == "inputs":
                fig = _fig_with_zoom(results, head + "control inputs", "u",
                                     [rf"$\delta_{{\mathrm{{{n}}}}}$ [rad]" for n in ("col", "lon", "lat", "ped")])
            else:
                with_sigma = {n: r for n, r in results.items() if has_sliding_surface(n)}
                fig = _fig_with_zoom(with_sigma, head + "sliding surfaces (the NMPC baselines have none)"
                                     if len(with_sigma) < len(results) else head + "sliding surfaces", "sigma",
                                     [rf"$\sigma_{{P,{a}}}$ [{SIGMA_UNITS['P']}]" for a in "xyz"]
                                     + [rf"$\sigma_\psi$ [{SIGMA_UNITS['psi']}]"])
            if fig is not None:
                _freeze_layout(fig)
                out[key] = fig
    return out


def figure_bytes(fig: Figure, fmt: str) -> bytes:
    """Bytes of ``fig`` in ``fmt`` ("png", "svg" or "pdf"), reproducible for the same figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, saved at 110 dpi with the flight plots' rc settings.
    fmt : {"png", "svg", "pdf"}
        File format.

    Returns
    -------
    bytes
        The file's content.

    Raises
    ------
    ConfigError
        Unsupported format.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"unsupported figure format {fmt!r}; choose one of {', '.join(FORMATS)}")
    return figure_file_bytes(fig, fmt, 110, _RC)


def figure_set(figs: dict[str, Figure], out_dir: str | Path,
               formats: Iterable[str] = ("png", "svg"), prefix: str = "") -> dict[Path, bytes]:
    """The files of every figure in every format, rendered, not yet written: ``{path: bytes}``.

    Parameters
    ----------
    figs : dict
        What :func:`make_figures` returned.
    out_dir : str or Path
        The folder the paths are in.
    formats : iterable of str, default ("png", "svg")
        File formats, each of "png", "svg" and "pdf".
    prefix : str, default ""
        Put before every figure's key in its file name (``<prefix><key>.<format>``, made a plain
        name by :func:`heli_sym.fileio.safe_filename`): ``simulate`` and ``compare`` pass the run's
        scenario (and controller), so two runs into one folder do not overwrite each other's figures.

    Returns
    -------
    dict of Path to bytes
        In ``figs`` order then ``formats`` order (for :func:`heli_sym.fileio.atomic_write_set`).

    Raises
    ------
    ConfigError
        Unsupported format.
    """
    formats = tuple(formats)
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ConfigError(f"unsupported figure format {bad[0]!r}; choose one of {', '.join(FORMATS)}")
    out = Path(out_dir)
    return {out / f"{safe_filename(prefix + key)}.{fmt}": figure_bytes(fig, fmt)
            for key, fig in figs.items() for fmt in formats}


def save_figures(figs: dict[str, Figure], out_dir: str | Path, formats: Iterable[str] = ("png", "svg")) -> list[Path]:
    """Write every figure in every format to ``out_dir`` as one set (all written, or none changed).

    Parameters
    ----------
    figs : dict
        What :func:`make_figures` returned.
    out_dir : str or Path
        Created when missing.
    formats : iterable of str, default ("png", "svg")
        File formats, each of "png", "svg" and "pdf".

    Returns
    -------
    list of Path
        Written files, in ``figs`` order then ``formats`` order.

    Raises
    ------
    ConfigError
        Unsupported format.
    OSError
        A file could not be written (the folder is as it was: :func:`heli_sym.fileio.atomic_write_set`).
    """
    files = figure_set(figs, out_dir, formats)
    atomic_write_set(files)
    return list(files)
