"""Metrics of a closed-loop run (Tables 1-2, chattering, FTDO convergence).

Definitions (documented in docs/CONVENTIONS.md as well):

* RMS over every controller sample k = 0..N-1 of the whole run:
  tracking error ``P - P_r`` per axis and ``psi - psi_r``; each input of u.
* Chattering index of an input: RMS (rad) of its content above
  ``CHATTER_CUTOFF_HZ`` = 25 Hz, computed by FFT after removing the
  straight line through the first and last sample.  A smooth input has an
  index orders of magnitude below a switching one; 25 Hz is far above the
  closed-loop bandwidth (a few rad/s) and far below the 500 Hz Nyquist
  frequency of the 1 ms loop.
* FTDO convergence time of a channel: the first time after which the
  estimation error stays below ``tol = max(rel * max|d|, abs_tol, floor)`` for
  the rest of the run (None if it never does); ``floor`` is the resolution of
  the discrete estimate given by the controller (2 lambda_1 L h for the
  explicit-Euler first-order FTDOs).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

__all__ = [
    "CHATTER_CUTOFF_HZ",
    "INPUTS",
    "AXES",
    "rms",
    "chattering_index",
    "chattering_indices",
    "total_variation_rate",
    "convergence_time",
    "ftdo_convergence",
    "compute_metrics",
]

CHATTER_CUTOFF_HZ = 25.0
INPUTS = ("col", "lon", "lat", "ped")
AXES = ("x", "y", "z")


def rms(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square along ``axis``.

    Parameters
    ----------
    a : array_like
        Samples (converted to float).
    axis : int, default 0
        Axis the mean is taken over.

    Returns
    -------
    numpy.ndarray
        ``sqrt(mean(a**2, axis))``, in the units of ``a`` (a 0-d array for 1-D ``a``).
    """
    a = np.asarray(a, float)
    return np.sqrt(np.mean(a * a, axis=axis))


def _row_rms(a: np.ndarray) -> np.ndarray:
    """:func:`rms` of every row of the 2-D ``a``, without the squared copy (NaN and inf propagate)."""
    return np.sqrt(np.einsum("ij,ij->i", a, a) / max(a.shape[1], 1)) if a.shape[1] else np.full(a.shape[0], np.nan)


def _row_max_abs(a: np.ndarray) -> np.ndarray:
    """Largest magnitude of every row of the 2-D ``a``, without the ``|a|`` copy: ``max(max a, -min a)``."""
    return np.maximum(a.max(axis=1), -a.min(axis=1))


@functools.lru_cache(maxsize=8)  # every run of a campaign has the same length; thread-safe
def _ramp_spectrum(n: int, k0: int) -> np.ndarray:
    """rfft bins ``k0 .. n // 2`` (``k0 >= 1``) of the ramp ``0, 1, ..., n - 1``: ``n / (exp(-2 pi i m / n) - 1)``.

    Written as ``n / (-2i sin(pi m / n) exp(-i pi m / n))``, which keeps its precision for the low
    bins of a long run (``exp(-2 pi i m / n) - 1`` cancels there).  Read-only: it is shared.
    """
    m = np.arange(k0, n // 2 + 1)
    a = np.pi * m / n
    out = n / (-2j * np.sin(a) * np.exp(-1j * a))
    out.flags.writeable = False
    return out


def chattering_indices(u: np.ndarray, h: float, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> np.ndarray:
    """:func:`chattering_index` of every column of ``u`` (N, m) with one FFT.

    The RMS of the high-passed signal is taken from its spectrum (Parseval: for a real
    signal of n samples, ``sum x^2 = (|X_0|^2 + 2 sum |X_k|^2 [+ |X_{n/2}|^2]) / n``), so
    no inverse transform is needed.  The straight line through the end points
    ``a + b k`` is removed in the frequency domain: above bin 0 it is ``b`` times the
    ramp's spectrum ``n / (exp(-2 pi i m / n) - 1)``, so the input is transformed as it
    is, without a detrended copy.  Equal to the time-domain form up to round-off.

    Parameters
    ----------
    u : numpy.ndarray, shape (N,) or (N, m)
        Input histories sampled at ``h``.
    h : float
        Sample time [s].
    cutoff_hz : float, default CHATTER_CUTOFF_HZ
        Content above this frequency counts as chattering (>= 0).

    Returns
    -------
    numpy.ndarray, shape (m,)

    Raises
    ------
    ValueError
        ``cutoff_hz`` negative or not a number.
    """
    if not cutoff_hz >= 0:
        raise ValueError(f"chattering cut-off: expected a frequency >= 0 Hz, got {cutoff_hz!r}")
    u = np.asarray(u, float)
    u = u.reshape(u.shape[0], -1)
    n = u.shape[0]
    if n < 4:
        return np.zeros(u.shape[1])
    uT = u.T  # (m, n): rows contiguous when u came from compute_metrics
    step = (uT[:, -1] - uT[:, 0]) / (n - 1)  # slope of the line through the end points
    spec = np.fft.rfft(uT, axis=-1)
    freqs = np.fft.rfftfreq(n, h)
    k0 = max(1, int(np.searchsorted(freqs, cutoff_hz, side="right")))  # first bin above the cut-off
    hi = spec[:, k0:] - step[:, None] * _ramp_spectrum(n, k0)[None, :]  # the line's offset is in bin 0 only
    power = 2.0 * (np.einsum("ij,ij->i", hi.real, hi.real) + np.einsum("ij,ij->i", hi.imag, hi.imag))
    if n % 2 == 0 and freqs[-1] > cutoff_hz:
        power -= np.abs(hi[:, -1]) ** 2  # the Nyquist bin appears once
    return np.sqrt(power) / n


def chattering_index(u: np.ndarray, h: float, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> float:
    """RMS of the part of ``u`` above ``cutoff_hz`` (see module docstring).

    Parameters
    ----------
    u : array_like
        One input history sampled at ``h`` (flattened), e.g. [rad].
    h : float
        Sample time [s].
    cutoff_hz : float, default CHATTER_CUTOFF_HZ
        Content above this frequency [Hz] counts as chattering (>= 0).

    Returns
    -------
    float
        The chattering index, in the units of ``u`` (0 for fewer than 4 samples).

    Raises
    ------
    ValueError
        ``cutoff_hz`` negative or not a number.
    """
    return float(chattering_indices(np.asarray(u, float).ravel(), h, cutoff_hz)[0])


def total_variation_rate(u: np.ndarray, h: float) -> float:
    """sum |u_{k+1} - u_k| per second (rad/s).

    Parameters
    ----------
    u : array_like
        One input history [rad] (flattened).
    h : float
        Sample time [s].

    Returns
    -------
    float
        Total variation divided by the run length ``h (N - 1)`` [rad/s].
    """
    u = np.asarray(u, float)
    return float(np.sum(np.abs(np.diff(u))) / (h * max(u.size - 1, 1)))


def convergence_time(t: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    """First time after which ``|err| <= tol`` for the rest of the run.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    err : array_like, shape (N,)
        Error history, same length as ``t``.
    tol : float
        Tolerance on ``|err|``, in the units of ``err``.

    Returns
    -------
    float or None
        ``t[0]`` if the error is always within ``tol``; None if the last sample is still outside.
    """
    bad = np.nonzero(np.abs(np.asarray(err)) > tol)[0]
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == len(t) - 1:
        return None
    return float(t[bad[-1] + 1])


def ftdo_convergence(t: np.ndarray, d_true: np.ndarray, d_hat: np.ndarray,
                     rel: float = 0.05, abs_tol: float = 1e-3, floor: np.ndarray | None = None) -> dict[str, Any]:
    """Convergence time of each estimated channel (d1_x.. d3) and the tolerance used.

    ``floor`` (per channel) is the resolution of the discrete estimate: an
    explicit-Euler super-twisting estimate moves by ``lambda_1 L h`` every
    step, so it cannot be judged to a tighter tolerance than about twice that.
    The channels are judged together (:func:`convergence_time` column-wise).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    d_true : array_like, shape (N, >= 7)
        True disturbances, columns ``d1_x, d1_y, d1_z, d2_x, d2_y, d2_z, d3`` (only the first 7 are read).
    d_hat : array_like, shape (N, >= 7)
        The FTDO estimates, same columns.
    rel : float, default 0.05
        Tolerance relative to ``max|d|`` of each channel.
    abs_tol : float, default 1e-3
        Absolute lower bound of the tolerance, in the channel's units.
    floor : array_like, shape (7,), optional
        Per-channel resolution of the discrete estimate (default zeros).

    Returns
    -------
    dict
        ``{channel: {"time": float or None, "tol": float}}`` with ``tol = max(rel max|d|, abs_tol, floor)``.
    """
    names = ["d1_x", "d1_y", "d1_z", "d2_x", "d2_y", "d2_z", "d3"]
    floor = np.zeros(len(names)) if floor is None else np.asarray(floor, float)
    m = len(names)
    dt_T = np.ascontiguousarray(np.asarray(d_true, float)[:, :m].T)  # (m, n): no copy when the rows are contiguous
    err = np.subtract(np.ascontiguousarray(np.asarray(d_hat, float)[:, :m].T), dt_T)  # a new array
    n = dt_T.shape[1]
    # max |d| without a |d| array: max(max d, -min d) is the same number (NaN propagates through both)
    big = np.maximum(dt_T.max(axis=1), -dt_T.min(axis=1)) if n else np.zeros(m)
    tol = np.maximum(np.maximum(rel * big, abs_tol), floor)
    np.abs(err, out=err)
    bad = err > tol[:, None]  # NaN never counts as bad, as before
    any_bad = bad.any(axis=1)
    last_bad = n - 1 - np.argmax(bad[:, ::-1], axis=1)
    out: dict[str, Any] = {}
    for i, name in enumerate(names):
        if not any_bad[i]:
            time_i: float | None = float(t[0])
        elif last_bad[i] == n - 1:
            time_i = None
        else:
            time_i = float(t[last_bad[i] + 1])
        out[name] = {"time": time_i, "tol": float(tol[i])}
    return out


def compute_metrics(t: np.ndarray, x: np.ndarray, u: np.ndarray, P_r: np.ndarray, psi_r: np.ndarray,
                    h: float, d_true: np.ndarray | None = None, d_hat: np.ndarray | None = None,
                    d_floor: np.ndarray | None = None) -> dict[str, Any]:
    """The metrics dict of a run (samples k = 0..N-1, arrays with N rows).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    x : numpy.ndarray, shape (N, 12)
        States ``[P, V, Theta, Omega]`` at the samples (SI, rad).
    u : array_like, shape (N, 4)
        Inputs ``[d_col, d_lon, d_lat, d_ped]`` [rad].
    P_r : array_like, shape (N, 3)
        Position reference [m].
    psi_r : array_like, shape (N,) or (N, 1)
        Yaw reference [rad].
    h : float
        Sample time [s].
    d_true : array_like, shape (N, >= 7), optional
        True disturbances (columns as in :func:`ftdo_convergence`).
    d_hat : array_like, shape (N, >= 7), optional
        FTDO estimates; with ``d_true`` and not all zero, adds ``"ftdo_convergence"``.
    d_floor : array_like, shape (7,), optional
        ``floor`` of :func:`ftdo_convergence`.

    Returns
    -------
    dict
        ``rms_error``, ``final_error``, ``max_error`` (per axis x, y, z [m] and psi [rad]), ``rms_input``,
        ``max_input`` (largest magnitude), ``chattering`` [rad] and ``total_variation_rate`` [rad/s] (per input),
        and possibly ``ftdo_convergence``.
    """
    # every statistic on contiguous (channel, sample) rows: one strided read of each input column, and no
    # temporary arrays but the error rows and one difference (a 60 s run's metrics are part of simulate()'s time)
    n = x.shape[0]
    eT = np.empty((4, n))  # [P - P_r, psi - psi_r]
    np.subtract(x[:, 0:3].T, np.asarray(P_r).T, out=eT[0:3])
    np.subtract(x[:, 8], np.asarray(psi_r).ravel(), out=eT[3])
    uT = np.ascontiguousarray(np.asarray(u, float).T)  # (4, n): no copy for a simulation's channel-major log
    names = (*AXES, "psi")
    steps = np.diff(uT, axis=1)
    tv = np.abs(steps, out=steps).sum(axis=1) / (h * max(n - 1, 1))
    out: dict[str, Any] = {
        "rms_error": dict(zip(names, _row_rms(eT).tolist())),
        "rms_input": dict(zip(INPUTS, _row_rms(uT).tolist())),
        "chattering": dict(zip(INPUTS, chattering_indices(uT.T, h).tolist())),
        "total_variation_rate": dict(zip(INPUTS, tv.tolist())),
        "final_error": dict(zip(names, eT[:, -1].tolist())),
        "max_error": dict(zip(names, _row_max_abs(eT).tolist())),
        "max_input": dict(zip(INPUTS, _row_max_abs(uT).tolist())),
    }
    if d_true is not None and d_hat is not None and np.any(d_hat):
        out["ftdo_convergence"] = ftdo_convergence(t, d_true, d_hat, floor=d_floor)
    return out
