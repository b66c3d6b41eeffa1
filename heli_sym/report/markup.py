"""HTML pieces of the report's sections: escaping, number formatting, tables, badges, key/value lists."""

from __future__ import annotations

import html
import json
import math
import re
from typing import Any

import numpy as np

from heli_sym.report.jsonable import jsonable

__all__ = ["printed", "esc", "slug", "num", "table", "status_badge", "verdict_badge", "kv", "compact",
           "render_generic"]


def esc(value: Any) -> str:
    """HTML-escaped text of ``value``.

    Parameters
    ----------
    value : object
        Converted with ``str``.

    Returns
    -------
    str
    """
    return html.escape(str(value), quote=True)


def slug(text: str) -> str:
    """An id-safe form of ``text`` (runs of other characters become ``-``).

    Parameters
    ----------
    text : str

    Returns
    -------
    str
        Never empty (``"x"`` for a text without a usable character).
    """
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", str(text)).strip("-") or "x"


def num(v: Any, digits: int = 4) -> str:
    """Compact number for tables (None and non-numbers pass through).

    Parameters
    ----------
    v : object
        A number, ``None`` (shown ``-``) or anything else (shown with ``str``).
    digits : int, default 4
        Significant digits.

    Returns
    -------
    str
    """
    if v is None:
        return "-"
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return str(v)
    v = float(v)
    if not math.isfinite(v):
        return str(v)
    if v == 0.0:
        return "0"
    if 1e-3 <= abs(v) < 1e5:
        return f"{v:.{digits}g}"
    return f"{v:.{max(digits - 1, 1)}e}"


def printed(v: Any) -> str:
    """A number as the paper prints it: the shortest digits that read back as the same float.

    Parameters
    ----------
    v : object
        A transcribed value (``None`` is ``-``; anything else not a number passes through :func:`num`).

    Returns
    -------
    str
        ``1.2816`` stays ``1.2816`` (:func:`num` would round it to ``1.282``).
    """
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(float(v)):
        return num(v)
    return repr(float(v)).removesuffix(".0")


#: A cell that is one number (with an optional unit or x): right-aligned, in tabular figures.
_NUMERIC = re.compile(r"^\s*[-+\u2212]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*(x|%|s|ms|us|m|rad)?\s*$")
_TAGS = re.compile(r"<[^>]+>")


def table(headers: list[str], rows: list[list[str]], cls: str = "", row_ids: list[str] | None = None,
          row_attrs: list[str] | None = None) -> str:
    """An HTML table; ``headers`` are text (escaped), ``rows`` cells are HTML.

    Parameters
    ----------
    headers : list of str
        Column titles (plain text).
    rows : list of list of str
        Cells (HTML).
    cls : str, optional
        ``class`` of the table.
    row_ids : list of str, optional
        ``id`` of each row (empty: none).
    row_attrs : list of str, optional
        Extra attributes of each row (HTML).

    Returns
    -------
    str
        Cells that hold one number (after their markup) are ``<td class="num">``: right-aligned.
    """
    numeric = [[bool(_NUMERIC.match(_TAGS.sub("", c))) for c in r] for r in rows]
    # a column of numbers (a dash for a missing one allowed) has its title right-aligned over them
    number_column = [bool(rows) and all(numeric[i][j] or _TAGS.sub("", r[j]).strip() in ("-", "")
                                        for i, r in enumerate(rows) if j < len(r))
                     and any(j < len(n) and n[j] for n in numeric) for j in range(len(headers))]
    head = "".join(f'<th class="num">{esc(h)}</th>' if number_column[j] else f"<th>{esc(h)}</th>"
                   for j, h in enumerate(headers))
    body = []
    for i, r in enumerate(rows):
        rid = f' id="{esc(row_ids[i])}"' if row_ids and row_ids[i] else ""
        extra = f" {row_attrs[i]}" if row_attrs and row_attrs[i] else ""
        body.append(f"<tr{rid}{extra}>" + "".join(
            f'<td class="num">{c}</td>' if numeric[i][j] or (j < len(number_column) and number_column[j])
            else f"<td>{c}</td>" for j, c in enumerate(r)) + "</tr>")
    c = f' class="{esc(cls)}"' if cls else ""
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def status_badge(status: str) -> str:
    """The badge of a check of heli-sym (``pass``, ``warn``, ``fail``); see :func:`verdict_badge`.

    Parameters
    ----------
    status : str

    Returns
    -------
    str
    """
    return verdict_badge("heli-sym", status)


#: (icon, css class) of each status of each kind: paper findings and heli-sym checks never look alike.
_BADGES = {
    "paper": {"holds": ("\u2713", "p-holds"), "deviates": ("\u2248", "p-dev"), "fails": ("\u2691", "p-fails"),
              "not-checkable": ("?", "p-nc")},
    "heli-sym": {"pass": ("\u2714", "h-pass"), "warn": ("!", "h-warn"), "fail": ("\u2716", "h-fail")},
}


def verdict_badge(kind: str, status: str) -> str:
    """The badge of a verdict: a paper finding (flag, blue/purple) or a heli-sym check (square, green/red).

    Parameters
    ----------
    kind : str
        ``"paper"`` or ``"heli-sym"``.
    status : str
        A status of that kind.

    Returns
    -------
    str
    """
    icon, cls = _BADGES.get(kind, {}).get(status, ("?", "p-nc"))
    label = f"paper {status}" if kind == "paper" else f"heli-sym {status}"
    return (f'<span class="vb {cls}" title="{esc(label)}"><span class="icon" aria-hidden="true">{icon}</span> '
            f"{esc(status)}</span>")


def compact(v: Any, limit: int = 400) -> str:
    """One-line JSON of ``v``, cut at ``limit`` characters.

    Parameters
    ----------
    v : object
    limit : int, default 400

    Returns
    -------
    str
    """
    text = json.dumps(jsonable(v), sort_keys=True, default=str)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def kv(d: dict[str, Any]) -> str:
    """A key/value table of ``d`` (nested values as compact JSON).

    Parameters
    ----------
    d : dict

    Returns
    -------
    str
    """
    return table(["key", "value"], [[esc(k), esc(num(v) if not isinstance(v, (dict, list)) else compact(v))]
                                    for k, v in d.items()], cls="kv")


def render_generic(obj: Any) -> str:
    """HTML of a result of unknown shape: list of flat dicts as a table, dict as key/value, else JSON.

    Parameters
    ----------
    obj : object

    Returns
    -------
    str
    """
    obj = jsonable(obj)
    if isinstance(obj, list) and obj and all(isinstance(r, dict) for r in obj):
        keys: list[str] = []
        for r in obj:
            keys += [k for k in r if k not in keys]
        return table(keys, [[esc(num(r.get(k)) if not isinstance(r.get(k), (dict, list)) else compact(r.get(k)))
                             for k in keys] for r in obj], cls="numbers")
    if isinstance(obj, dict):
        return kv(obj)
    return f"<pre>{esc(json.dumps(obj, indent=2, sort_keys=True))}</pre>"
