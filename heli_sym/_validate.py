"""The one validator of user-given numbers, vectors, integers and tables.

Every loader (gain files, MPC options, scenarios, disturbance tables,
campaign arguments) checks its values with these functions, so a bad value
gets the same one-line message everywhere: ``<where>: <what is wrong>``,
where ``<where>`` names the file, table and key the value came from. The
error class is the caller's (``ParameterError`` for gains, ``ConfigError``
elsewhere).
"""

from __future__ import annotations

import hashlib
import math
from typing import Any, Mapping

import numpy as np

from heli_sym.errors import ConfigError, HeliSymError

__all__ = ["is_number", "number", "vector", "integer", "seed", "workers", "check_keys", "label", "int_digits",
           "label_from", "hash_tag",
           "MAX_NAME_LENGTH", "MAX_WORKERS"]

#: Most local worker processes a campaign or the reproduction study starts.
MAX_WORKERS = 256


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (int or float, numpy's included; bool is not).

    Parameters
    ----------
    value : object

    Returns
    -------
    bool
    """
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def number(value: Any, where: str, *, minimum: float | None = None, maximum: float | None = None,
           strict: bool = False, error: type[HeliSymError] = ConfigError) -> float:
    """``value`` as a finite float, within bounds.

    Parameters
    ----------
    value : object
        The value as given (TOML, JSON or Python).
    where : str
        Where it came from, e.g. ``"gains.toml: mpc.horizon_s"``; starts the message.
    minimum, maximum : float, optional
        Bounds (inclusive unless ``strict``).
    strict : bool, default False
        Exclusive bounds.
    error : type, default ConfigError
        The error class to raise.

    Returns
    -------
    float

    Raises
    ------
    HeliSymError
        Of class ``error``: not a number, not finite, or out of bounds.
    """
    if not is_number(value):
        raise error(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    try:
        out = float(value)
    except OverflowError:  # an integer beyond the largest float (TOML integers have no size limit)
        raise error(f"{where}: must be finite, got an integer of {int_digits(int(value))} digits "
                    f"(the largest number is about 1.8e308)") from None
    if not math.isfinite(out):
        raise error(f"{where}: must be finite, got {out}")
    rel_lo, rel_hi = (">", "<") if strict else (">=", "<=")
    if minimum is not None and (out <= minimum if strict else out < minimum):
        raise error(f"{where}: must be {rel_lo} {minimum:g}, got {out:g}")
    if maximum is not None and (out >= maximum if strict else out > maximum):
        raise error(f"{where}: must be {rel_hi} {maximum:g}, got {out:g}")
    return out


def vector(value: Any, n: int, where: str, *, error: type[HeliSymError] = ConfigError,
           what: str = "entries") -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats.

    Parameters
    ----------
    value : sequence
        A list, tuple or 1-D array.
    n : int
        Required length.
    where : str
        Where it came from; entry ``i`` is named ``where[i]``.
    error : type, default ConfigError
        The error class to raise.
    what : str, default "entries"
        Word for the entries in the message (``"numbers"``).

    Returns
    -------
    tuple of float

    Raises
    ------
    HeliSymError
        Not a sequence, wrong length, or an entry that is not a finite number.
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise error(f"{where}: expected a list of {n} {what}, got {value!r}")
    if len(value) != n:
        raise error(f"{where}: expected {n} {what}, got {len(value)}")
    return tuple(number(v, f"{where}[{i}]", error=error) for i, v in enumerate(value))


def integer(value: Any, where: str, *, minimum: int | None = None, maximum: int | None = None,
            error: type[HeliSymError] = ConfigError) -> int:
    """``value`` as an int within bounds (a float with an integer value is not accepted).

    Parameters
    ----------
    value : object
    where : str
        Where it came from; starts the message.
    minimum, maximum : int, optional
        Inclusive bounds.
    error : type, default ConfigError
        The error class to raise.

    Returns
    -------
    int

    Raises
    ------
    HeliSymError
        Not an integer or out of bounds.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise error(f"{where}: expected an integer, got {type(value).__name__} {value!r}")
    out = int(value)
    if minimum is not None and out < minimum:
        raise error(f"{where}: must be >= {minimum}, got {out}")
    if maximum is not None and out > maximum:
        raise error(f"{where}: must be <= {maximum}, got {out}")
    return out


def seed(value: Any, where: str = "seed", *, error: type[HeliSymError] = ConfigError) -> int:
    """A seed of the disturbance realisations: an integer >= 0 (the one rule of every command and API).

    Parameters
    ----------
    value : object
    where : str, default "seed"
        Where it came from; starts the message.
    error : type, default ConfigError
        The error class to raise.

    Returns
    -------
    int
    """
    return integer(value, where, minimum=0, error=error)


def workers(value: Any, where: str = "workers", *, error: type[HeliSymError] = ConfigError) -> int:
    """A number of local worker processes: an integer in [1, :data:`MAX_WORKERS`] (the one rule).

    Parameters
    ----------
    value : object
    where : str, default "workers"
        Where it came from; starts the message.
    error : type, default ConfigError
        The error class to raise.

    Returns
    -------
    int
    """
    return integer(value, where, minimum=1, maximum=MAX_WORKERS, error=error)


def check_keys(data: Any, allowed: tuple[str, ...] | list[str], where: str, *,
               error: type[HeliSymError] = ConfigError) -> None:
    """Raise unless ``data`` is a table whose keys are all in ``allowed``.

    Parameters
    ----------
    data : object
        The table (a dict from TOML).
    allowed : sequence of str
        The keys it may have.
    where : str
        Its name, e.g. ``"[mpc]"`` or ``"disturbance.gust"``.
    error : type, default ConfigError
        The error class to raise.

    Raises
    ------
    HeliSymError
        Not a table, or an unknown key (named ``<where>.<key>``, with the allowed ones).
    """
    if not isinstance(data, Mapping):
        raise error(f"{where}: expected a table, got {type(data).__name__}")
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise error(f"{where}.{unknown[0]}: unknown key {unknown[0]!r}; allowed keys: {', '.join(sorted(allowed))}")


#: Longest name (a scenario's, a reference's) accepted [characters].
MAX_NAME_LENGTH = 100


def label(value: Any, where: str, *, error: type[HeliSymError] = ConfigError) -> str:
    """``value`` as a name: a non-empty string of printable characters, at most :data:`MAX_NAME_LENGTH` long.

    A name is a label shown in tables and figures; file names made from it go
    through :func:`heli_sym.fileio.safe_filename`.

    Parameters
    ----------
    value : object
    where : str
        Start of the message, e.g. ``"name"``.
    error : type
        Exception class raised.

    Returns
    -------
    str

    Raises
    ------
    HeliSymError
        Not a string, empty, too long, or holding a control character.
    """
    if not isinstance(value, str) or not value.strip():
        raise error(f"{where}: expected a non-empty string, got {value!r}")
    if len(value) > MAX_NAME_LENGTH:
        raise error(f"{where}: at most {MAX_NAME_LENGTH} characters, got {len(value)}")
    bad = next((c for c in value if not c.isprintable()), None)
    if bad is not None:
        raise error(f"{where}: control character {bad!r} not allowed; use printable characters")
    return value


def label_from(text: str, fallback: str = "custom") -> str:
    """The name :func:`label` accepts nearest to ``text`` (a default name made from a file name).

    Every character that is not printable becomes ``_``; a result that had to change or is
    longer than :data:`MAX_NAME_LENGTH` is cut to fit and ends in ``-`` and 8 hex digits of
    ``text``'s SHA-256 (:func:`hash_tag`), so two long file names that share their first 100
    characters still name two scenarios.

    Parameters
    ----------
    text : str
        E.g. a file's stem (a non-UTF-8 byte of it as a surrogate escape).
    fallback : str, default "custom"
        The name when ``text`` holds nothing but blanks.

    Returns
    -------
    str
        ``text`` itself when :func:`label` accepts it.
    """
    shown = "".join(c if c.isprintable() else "_" for c in text)
    if not text.strip():
        return fallback
    if shown == text and len(text) <= MAX_NAME_LENGTH:
        return text
    tag = hash_tag(text)
    return shown[:MAX_NAME_LENGTH - len(tag)] + tag


def hash_tag(text: str) -> str:
    """``"-"`` and 8 hex digits of the SHA-256 of ``text``: what tells apart names that had to be changed.

    Parameters
    ----------
    text : str
        The name as given (surrogate escapes allowed).

    Returns
    -------
    str
    """
    return "-" + hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]


def int_digits(n: int) -> str:
    """The decimal digits of ``n`` as a number for a message (``"about N"`` past Python's 4300-digit str limit)."""
    n = abs(int(n))
    if n.bit_length() < 14000:
        return str(len(str(n)))
    return f"about {int(n.bit_length() * math.log10(2)) + 1}"
