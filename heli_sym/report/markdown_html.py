"""Markdown (the derivation pages of ``heli-sym derive``) and LaTeX to HTML + MathML, for the report.

Markdown goes through markdown-it-py (CommonMark + tables) with mdit-py-plugins'
``dollarmath`` (``$...$`` inline, ``$$...$$`` display); every formula is turned into
MathML by latex2mathml, so the page needs no script and shows no LaTeX source.  Raw
HTML in the Markdown is escaped, links to other derivation pages become in-page
anchors and external links are dropped (the report makes no external requests).
"""

from __future__ import annotations

import re
from typing import Any

from heli_sym.report.markup import esc

__all__ = ["markdown_to_html", "latex_to_mathml", "rst_to_html"]


def latex_to_mathml(tex: str, display: bool = False) -> str:
    """MathML of a LaTeX formula (latex2mathml); a formula it cannot read is shown as escaped text.

    Parameters
    ----------
    tex : str
        LaTeX source, without the ``$`` delimiters.
    display : bool, default False
        Block (``display="block"``) instead of inline math.

    Returns
    -------
    str
        A ``<math>`` element, or ``<code class="math-error">`` when the conversion fails.
    """
    from latex2mathml.converter import convert

    try:
        out = convert(tex.strip(), display="block" if display else "inline")
    except Exception:  # noqa: BLE001 - a formula latex2mathml cannot read stays readable as text
        return f'<code class="math-error">{esc(tex.strip())}</code>'
    # a bracketed matrix is drawn by the page's CSS (mtable.bmatrix): a stretched "[" needs a math font with
    # an OpenType MATH table, which many systems lack (the bracket then stays one line high beside the rows)
    return _BRACKET_CLOSE.sub("</mtable>", _BRACKET_OPEN.sub('<mtable class="bmatrix">', out))


_BRACKET_OPEN = re.compile(r"<mo(?: [^>]*)?>(?:\[|&#x0005B;)</mo><mtable>")
_BRACKET_CLOSE = re.compile(r"</mtable><mo(?: [^>]*)?>(?:\]|&#x0005D;)</mo>")


def _parser(link_map: dict[str, str], heading_offset: int) -> Any:
    from markdown_it import MarkdownIt
    from mdit_py_plugins.dollarmath import dollarmath_plugin

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    md.use(dollarmath_plugin, allow_labels=False, allow_space=True, allow_digits=True, double_inline=True)

    def math_inline(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        return latex_to_mathml(tokens[idx].content, display=False)

    def math_block(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        return f'<div class="math-block">{latex_to_mathml(tokens[idx].content, display=True)}</div>\n'

    def heading_open(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        level = min(int(tokens[idx].tag[1]) + heading_offset, 6)
        return f"<h{level}>"

    def heading_close(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        level = min(int(tokens[idx].tag[1]) + heading_offset, 6)
        return f"</h{level}>\n"

    def link_open(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        target = tokens[idx].attrGet("href") or ""
        if target in link_map:
            return f'<a href="#{esc(link_map[target])}">'
        env.setdefault("dropped", []).append(idx)
        return ""

    def link_close(self: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        # the matching opener: the nearest earlier link_open at the same nesting level
        depth = 0
        for j in range(idx - 1, -1, -1):
            if tokens[j].type == "link_close":
                depth += 1
            elif tokens[j].type == "link_open":
                if depth == 0:
                    target = tokens[j].attrGet("href") or ""
                    if target in link_map:
                        return "</a>"
                    return f" ({esc(target)})" if re.match(r"^[a-z]+://", target) else ""
                depth -= 1
        return ""

    for name, fn in (("math_inline", math_inline), ("math_inline_double", math_block),
                     ("math_block", math_block), ("heading_open", heading_open), ("heading_close", heading_close),
                     ("link_open", link_open), ("link_close", link_close)):
        md.add_render_rule(name, fn)
    return md


def markdown_to_html(md: str, link_map: dict[str, str] | None = None, heading_offset: int = 2) -> str:
    """Convert Markdown with ``$`` math to HTML with MathML.

    Parameters
    ----------
    md : str
        Markdown text (CommonMark, pipe tables, ``$...$`` and ``$$...$$`` math).
    link_map : dict, optional
        ``{link target: anchor id}``: links to these targets become in-page anchors; an external
        link keeps its text followed by the address in parentheses, other links keep their text.
    heading_offset : int, default 2
        Added to the heading level (``#`` becomes ``<h3>``), capped at 6.

    Returns
    -------
    str
        HTML (no raw HTML from the input, no ``<script>``).
    """
    env: dict[str, Any] = {}
    return _parser(link_map or {}, heading_offset).render(md, env).strip()


_SPHINX_ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|data|attr|exc|obj):`~?([^`]+)`")


def rst_to_html(text: str) -> str:
    """HTML of a reStructuredText docstring (docutils), for a module's documentation shown in the report.

    Raw HTML and file inclusion are off and docutils' own warnings are not printed into the page;
    headings start at ``<h4>`` (inside a report section).

    Parameters
    ----------
    text : str
        The docstring.

    Returns
    -------
    str
        The body's HTML (``<div class="rst">``), or the text escaped in a ``<pre>`` when docutils cannot read it.
    """
    from docutils.core import publish_parts

    settings = {"raw_enabled": False, "file_insertion_enabled": False, "report_level": 5, "halt_level": 5,
                "initial_header_level": 4, "doctitle_xform": False, "warning_stream": False,
                "syntax_highlight": "none"}
    text = _SPHINX_ROLE.sub(r"``\1``", text)  # Sphinx's cross-reference roles, which docutils lacks: literals
    try:
        body = publish_parts(text, writer_name="html5", settings_overrides=settings)["body"]
    except Exception:  # noqa: BLE001 - an unreadable docstring stays readable as text
        return f'<pre class="doc">{esc(text)}</pre>'
    return f'<div class="rst">{body}</div>'

