"""Counted nouns in what heli-sym prints (``1 file``, ``2 files``, ``1 hypothesis``), and numbers beside a limit."""

from __future__ import annotations

__all__ = ["counted", "IRREGULAR", "beside"]

#: Plurals that are not the singular plus ``s``.
IRREGULAR = {"hypothesis": "hypotheses"}


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and ``noun`` in the number ``n`` asks for.

    Parameters
    ----------
    n : int
        The count.
    noun : str
        The singular (``"file"``, ``"hypothesis"``).
    plural : str, optional
        The plural; default :data:`IRREGULAR`'s, else ``noun + "s"``.

    Returns
    -------
    str
        ``"1 file"``, ``"0 files"``, ``"3 hypotheses"``.
    """
    word = noun if n == 1 else (plural or IRREGULAR.get(noun) or noun + "s")
    return f"{n} {word}"


def beside(value: float, limit: float, spec: str = "g") -> str:
    """``value`` as ``spec`` formats it, with all its digits where that would print ``limit`` itself.

    ``f"{3600.0000001:g}"`` is ``3600``: "at most 3600 s, got 3600 s" reads as a contradiction.

    Parameters
    ----------
    value, limit : float
        A number refused against a limit, and the limit as the message prints it.
    spec : str, default "g"
        The format of both.

    Returns
    -------
    str

    Examples
    --------
    >>> beside(3600.0000001, 3600), beside(3700, 3600), beside(-50.0000001, 50)
    ('3600.0000001', '3700', '-50.0000001')
    """
    shown = format(value, spec)
    return repr(float(value)) if value != limit and format(abs(value), spec) == format(abs(limit), spec) else shown
