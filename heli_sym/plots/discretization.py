"""Figure of the FTDO discretisation study (:mod:`heli_sym.analysis.discretization`)."""

from __future__ import annotations

from typing import Any

from matplotlib.figure import Figure

from heli_sym.plots.style import OKABE_ITO

__all__ = ["discretization_figure"]

#: The colour of the i-th estimate (z_0, z_1, ...): the Okabe-Ito palette of plots.style.
_COLOURS = tuple(OKABE_ITO[c] for c in ("orange", "sky blue", "bluish green", "vermillion", "blue", "reddish purple"))
_LS = {"explicit-euler": "-", "implicit": "--", "livne-levant": ":"}
_MARK = ("o", "s", "^", "D")


def discretization_figure(study: dict[str, Any]) -> Figure:
    """Steady-state error of each observer state against h (log-log), one panel per observer.

    Parameters
    ----------
    study : dict
        The ``"observer"`` part of :func:`heli_sym.analysis.discretization.discretization_study`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    obs = study["observers"]
    fig = Figure(figsize=(10, 6.2), layout="constrained")
    axes = fig.subplots(1, len(obs))
    for ax, (name, entry) in zip(axes, obs.items()):
        for method, d in entry["methods"].items():
            for i, err in enumerate(d["error"]):
                pts = [(h, e) for h, e in zip(d["h_ms"], err) if e > 0]
                if not pts:
                    continue
                ax.loglog(*zip(*pts), color=_COLOURS[i], ls=_LS[method], marker=_MARK[i], ms=4,
                          label=f"{d['estimates'][i]} {method} (slope {d['slope'][i]:.2f}, "
                                f"Levant {d['expected_order'][i]})")
        ax.set_xlabel("sample time h [ms]")
        ax.set_ylabel("steady-state error max|estimate - f^(i)| [units of f^(i)]")
        ax.set_title(f"{name}, f = sin t")
        ax.grid(True, which="both", alpha=0.3)
        # below its panel: inside, the 6-12 entries covered the curves at h >= 1 ms
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    return fig
