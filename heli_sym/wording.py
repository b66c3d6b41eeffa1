"""Counted nouns in what heli-sym prints: ``1 file``, ``2 files``, ``1 hypothesis``."""

from __future__ import annotations

__all__ = ["counted", "IRREGULAR"]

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
