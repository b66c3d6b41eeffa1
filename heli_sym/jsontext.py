"""Strict JSON text of heli-sym's results: one converter (:func:`jsonable`) and one format (:func:`json_text`).

NaN and inf become ``null`` (strict JSON), numpy scalars Python numbers, tuples lists and
paths text; the text is indented with sorted keys and one final newline, so the same
result is the same bytes.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["jsonable", "json_text"]


def jsonable(v: Any) -> Any:
    """``v`` with NaN and inf as None, tuples and arrays as lists, numpy scalars as Python values, paths as text.

    Parameters
    ----------
    v : Any

    Returns
    -------
    Any
        What :func:`json.dumps` writes as strict JSON.
    """
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, np.generic):  # numpy numbers and booleans
        return jsonable(v.item())
    if isinstance(v, Path):
        return str(v)
    return v


def json_text(data: Any) -> str:
    """Strict JSON of ``data`` (:func:`jsonable`: NaN and inf as ``null``), indented, keys sorted, one final newline.

    Parameters
    ----------
    data : Any
        A result (dicts, lists, numbers, numpy scalars, paths; anything else as its ``str``).

    Returns
    -------
    str
    """
    return json.dumps(jsonable(data), indent=2, sort_keys=True, default=str, allow_nan=False) + "\n"
