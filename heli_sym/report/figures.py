"""Figures of the report: written beside it as PNG and SVG, embedded as PNG with a caption.

One place turns a matplotlib figure into the report's files and markup:
:func:`embed_figure` writes ``<name>.png`` and ``<name>.svg`` into the build's
figure folder (:func:`heli_sym.plots.campaign.figure_files`, the same bytes on
every run) and embeds the PNG through :func:`figure_html` (the page stays one
self-contained file) with its caption and the names of both files.
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any, Sequence

from heli_sym.report.context import FIG_DIR
from heli_sym.report.markup import esc, slug

__all__ = ["figure_html", "embed_figure"]


def figure_html(name: str, png: bytes, caption: str, files: Sequence[str]) -> str:
    """A ``<figure>`` embedding ``png``, captioned, naming the figure's files.

    Parameters
    ----------
    name : str
        Figure name (its id is ``fig-<slug(name)>``).
    png : bytes
        The PNG to embed.
    caption : str
        Plain text (escaped here).
    files : sequence of str
        The figure's files beside the report.

    Returns
    -------
    str
    """
    b64 = base64.b64encode(png).decode("ascii")
    names = ", ".join(esc(f) for f in files if f)
    return (f'<figure id="fig-{esc(slug(name))}"><img alt="{esc(name)}" src="data:image/png;base64,{b64}">'
            f'<figcaption>{esc(caption)} <span class="muted">(files {names})</span></figcaption></figure>')


def embed_figure(fig_dir: Path, name: str, fig: Any, caption: str) -> tuple[str, dict[str, Any]]:
    """Write ``fig`` as ``<name>.png`` and ``<name>.svg`` into ``fig_dir``; the markup and the figure's record.

    Parameters
    ----------
    fig_dir : Path
        The build's figure folder (created when missing).
    name : str
        File stem, also the figure's id in the page.
    fig : matplotlib.figure.Figure
    caption : str

    Returns
    -------
    tuple
        (HTML of :func:`figure_html`, ``{"name", "png", "svg", "caption"}`` with the paths relative
        to the report).
    """
    from heli_sym.fileio import atomic_write_bytes
    from heli_sym.plots.campaign import figure_files

    fig_dir.mkdir(parents=True, exist_ok=True)
    files = figure_files(fig)
    for fmt, data in files.items():
        atomic_write_bytes(fig_dir / f"{name}.{fmt}", data)
    rec = {"name": name, **{fmt: f"{FIG_DIR}/{name}.{fmt}" for fmt in files}, "caption": caption}
    return figure_html(name, files["png"], caption, [rec[fmt] for fmt in files]), rec
