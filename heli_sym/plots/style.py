"""How each controller is drawn: the one mapping every figure uses.

Colours are the Okabe-Ito palette (distinguishable with the common colour-vision
deficiencies and in grey-scale print); every controller also has its own line
style, so a curve is identified without colour. References and true signals are
a thick light-grey line underneath everything.

Switching controllers (``sign(sigma)`` laws: traditional SMC, ENDO-SMC) chatter at
the sampling rate and fill a band; they are drawn beneath the continuous ones,
thinner and half transparent, so the band never hides another curve.

:func:`figure_file_bytes` is the one place a figure becomes file bytes (without the
dates and software names that would make the same figure differ between runs).
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from typing import Any

from heli_sym.control.registry import CONTROLLERS, MPC_CONTROLLERS

#: matplotlib's warning for a character the font lacks (an emoji in a user's scenario name, drawn as a box):
#: one multi-line UserWarning per glyph and figure; heli-sym's drawing ignores it (:func:`quiet_glyphs`).
MISSING_GLYPH = r"Glyph \d+ .* missing from font"


def quiet_glyphs() -> None:
    """Ignore :data:`MISSING_GLYPH` warnings from now on (idempotent; called where heli-sym draws).

    Called at every draw rather than once at import: a ``warnings.catch_warnings`` block
    around the import (a test, a notebook cell) would take a filter set at import away again.
    """
    if not any(f[0] == "ignore" and f[1] is not None and f[1].pattern == MISSING_GLYPH for f in warnings.filters):
        warnings.filterwarnings("ignore", message=MISSING_GLYPH, category=UserWarning)

__all__ = ["MISSING_GLYPH", "quiet_glyphs", "OKABE_ITO", "LineStyle", "CONTROLLER_STYLES", "REFERENCE_STYLE", "TRUTH_STYLE", "controller_style",
           "has_sliding_surface", "is_switching", "figure_file_bytes", "SVG_HASHSALT"]

#: The Okabe-Ito colour-blind-safe palette (Okabe & Ito 2008), black first.
OKABE_ITO: dict[str, str] = {
    "black": "#000000", "orange": "#E69F00", "sky blue": "#56B4E9", "bluish green": "#009E73",
    "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00", "reddish purple": "#CC79A7",
}


@dataclass(frozen=True)
class LineStyle:
    """How one controller's curves are drawn.

    Attributes
    ----------
    label : str
        Legend text.
    color : str
        Okabe-Ito colour.
    linestyle : str or tuple
        Matplotlib dash pattern, different for every controller.
    linewidth : float
    zorder : float
        Higher is drawn on top; switching controllers lowest.
    alpha : float
    switching : bool
        The law switches (``sign``) and chatters.
    """

    label: str
    color: str
    linestyle: Any
    linewidth: float
    zorder: float
    alpha: float = 1.0
    switching: bool = False

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for this style (label included)."""
        return dict(label=self.label, color=self.color, ls=self.linestyle, lw=self.linewidth,
                    zorder=self.zorder, alpha=self.alpha)


#: One style per registered controller (:func:`heli_sym.control.registry.all_names`).
CONTROLLER_STYLES: dict[str, LineStyle] = {
    "csmc": LineStyle("CSMC (proposed)", OKABE_ITO["blue"], "-", 1.4, 3.0),
    "endo-smc": LineStyle("ENDO-SMC (reconstr.)", OKABE_ITO["bluish green"], "--", 0.9, 2.2, 0.8, True),
    "smc": LineStyle("traditional SMC", OKABE_ITO["vermillion"], ":", 1.1, 2.0, 0.75, True),
    "mpc": LineStyle("NMPC", OKABE_ITO["orange"], "-.", 1.1, 2.8),
    "mpc-of": LineStyle("offset-free NMPC", OKABE_ITO["reddish purple"], (0, (5, 1.5, 1, 1.5, 1, 1.5)), 1.1, 2.7),
}
_SPARE = [(OKABE_ITO["sky blue"], (0, (1, 1))), (OKABE_ITO["black"], (0, (8, 2))),
          (OKABE_ITO["yellow"], (0, (3, 1, 1, 1)))]

#: Reference trajectories: thick light grey underneath the controllers.
REFERENCE_STYLE: dict[str, Any] = dict(color="0.6", lw=2.4, ls="-", zorder=1.5)
#: True disturbances: thin black on top of the estimates (which may chatter about them).
TRUTH_STYLE: dict[str, Any] = dict(color=OKABE_ITO["black"], lw=0.9, ls="-", zorder=4.0)



def controller_style(name: str, index: int = 0) -> LineStyle:
    """The style of controller ``name``; an unregistered name gets a spare one by ``index``.

    Parameters
    ----------
    name : str
        Controller name (registry spelling).
    index : int, default 0
        Position among the plotted controllers (chooses the spare style of an unknown name).

    Returns
    -------
    LineStyle
    """
    if name in CONTROLLER_STYLES:
        return CONTROLLER_STYLES[name]
    color, ls = _SPARE[index % len(_SPARE)]
    return LineStyle(name, color, ls, 1.0, 2.5)


def has_sliding_surface(name: str) -> bool:
    """Whether controller ``name`` has a sliding surface sigma (the NMPC baselines have none).

    Parameters
    ----------
    name : str
        Controller name.

    Returns
    -------
    bool
    """
    return name in CONTROLLERS and name not in MPC_CONTROLLERS


def is_switching(name: str) -> bool:
    """Whether controller ``name`` uses a switching (chattering) law.

    Parameters
    ----------
    name : str
        Controller name.

    Returns
    -------
    bool
    """
    return controller_style(name).switching


#: The metadata left out of each file format (dates, software): the same figure gives the same bytes.
_NO_STAMP = {"png": {"Software": None}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}

#: matplotlib's ``svg.hashsalt``: fixed, so an SVG's element ids (and bytes) are the same on every run.
SVG_HASHSALT = "heli-sym"


def figure_file_bytes(fig: Any, fmt: str, dpi: float, rc: dict[str, Any] | None = None) -> bytes:
    """Bytes of ``fig`` as a ``fmt`` file, reproducible for the same figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save (given an Agg canvas if it has none or another kind).
    fmt : str
        "png", "svg" or "pdf".
    dpi : float
        Resolution [dots per inch].
    rc : dict, optional
        matplotlib rc settings in force while saving.

    Returns
    -------
    bytes
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    buf = io.BytesIO()
    quiet_glyphs()
    with matplotlib.rc_context(rc or {}):
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=_NO_STAMP[fmt])
    return buf.getvalue()
