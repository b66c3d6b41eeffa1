"""Captions of the flight figures: what each shows against the paper's figure and claim.

:data:`CAPTIONS` holds one template per figure kind (the keys of
:data:`heli_sym.plots.flights.FIGURE_NUMBERS`); :func:`figure_captions` fills them
for a set of runs, adding what the runs show where the paper's text is silent
(the chattering of the d_2 estimates).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from heli_sym.plots.flights import FIGURE_NUMBERS, figure_keys
from heli_sym.plots.style import has_sliding_surface, is_switching

__all__ = ["CAPTIONS", "CHATTER_WINDOW_S", "CHATTER_QUANTILE", "figure_captions"]

#: Caption templates per figure kind; ``{paper}`` becomes "the paper's Fig. N" (or "no paper figure").
CAPTIONS: dict[str, str] = {
    "disturbance": (
        "Lumped disturbances of eq. (8)-(9), d_1 [m/s^2] (mismatched), d_2 [m/s^4] and d_3 [rad/s^2] "
        "(matched), thin black, with CSMC's finite-time disturbance observer estimates (and ENDO-SMC's "
        "nonlinear observer, dashed); counterpart of {paper}. The paper claims the FTDO estimates converge "
        "to the true disturbances in finite time (Section 3.1)."),
    "positions": (
        "Position x, y, z (NED: z down, z = -5 m is 5 m up) and yaw angle psi of every controller against "
        "the reference (thick grey); counterpart of {paper}. The paper claims CSMC tracks more precisely "
        "and with a gentler transient than traditional SMC and ENDO-SMC, especially in z."),
    "errors": (
        "Tracking errors P - P_r [m] and psi - psi_r [rad]; counterpart of {paper}. The paper claims CSMC's "
        "errors are the smallest, especially in z (its Table 1 gives the RMS values)."),
    "xy": (
        "Horizontal path (x against y) against the reference; counterpart of {paper}, which only "
        "illustrates the trajectory."),
    "inputs": (
        "Control inputs delta_col, delta_lon, delta_lat, delta_ped [rad]: continuous laws (CSMC, NMPC) "
        "left, switching laws (sign: traditional SMC, ENDO-SMC) in their own column, a 1 s window at "
        "full 1 ms resolution right; counterpart of {paper}. The paper claims CSMC's inputs are "
        "continuous, free of chattering, and need the least control energy (Table 2)."),
    "surfaces": (
        "Sliding variables sigma_P [m/s^3] (eq. 30) and sigma_psi [rad/s] (eq. 33), laid out like the "
        "inputs; counterpart of {paper}. The paper claims CSMC's sliding surfaces are continuous and "
        "chattering-free while SMC and ENDO-SMC chatter."),
}


#: Moving-average window taken out of CSMC's d_2 estimation error before its chattering is measured [s].
CHATTER_WINDOW_S = 0.01
#: Share of the second half's samples whose chattering lies within the quoted amplitude.
CHATTER_QUANTILE = 0.95


def _d2_chatter(results: dict[str, Any]) -> float | None:
    """Chattering amplitude of CSMC's d_2 estimates over the second half of the run.

    The error's :data:`CHATTER_WINDOW_S` moving average is taken out (what is left is the
    sample-rate chattering, not a transient after a reference breakpoint), and the
    :data:`CHATTER_QUANTILE` quantile of what remains is quoted, over the three axes.
    """
    r = results.get("csmc")
    if r is None or r.t.size < 4:
        return None
    half = r.t.size // 2
    err = np.asarray(r.d_hat[half:, 3:6], float) - np.asarray(r.d_true[half:, 3:6], float)
    if not np.all(np.isfinite(err)):
        return None
    n = int(round(CHATTER_WINDOW_S / float(r.t[1] - r.t[0])))
    n += 1 - n % 2  # odd: the average is centred on a sample
    if err.shape[0] <= 2 * n:
        return None
    kernel = np.ones(n)
    kernel[[0, -1]] = 0.5  # trapezoidal weights: the average of a sample-rate alternation is exactly 0
    kernel /= kernel.sum()
    fast = [err[n // 2: err.shape[0] - n // 2, j] - np.convolve(err[:, j], kernel, mode="valid") for j in range(3)]
    return float(max(np.quantile(np.abs(f), CHATTER_QUANTILE) for f in fast))


def figure_captions(results: dict[str, Any], scenario_name: str) -> dict[str, str]:
    """Caption of every figure :func:`heli_sym.plots.flights.make_figures` draws for ``results``.

    Parameters
    ----------
    results : dict
        ``{controller name: SimulationResult}`` (as given to ``make_figures``).
    scenario_name : str
        Scenario name (``hover`` and ``maneuver`` name the paper's figures).

    Returns
    -------
    dict of str to str
        Keyed like ``make_figures``' result (``"fig7_disturbance"``, or the kind for another scenario).
    """
    numbers = FIGURE_NUMBERS.get(scenario_name, {})
    out: dict[str, str] = {}
    for key, kind in figure_keys(results, scenario_name).items():
        paper = f"the paper's Fig. {numbers[kind]}" if kind in numbers else "no paper figure (own scenario)"
        text = CAPTIONS[kind].format(paper=paper)
        if kind == "disturbance":
            amp = _d2_chatter(results)
            if amp:  # None (too short to measure) or 0 (nothing chatters, e.g. no disturbance): no sentence
                text += (f" Here the d_2 estimates chatter about the truth by about +-{amp:.2g} m/s^4 over the "
                         f"second half of the run ({CHATTER_QUANTILE:.0%} of the samples, once a "
                         f"{CHATTER_WINDOW_S * 1e3:g} ms moving average is taken out; the first-order FTDO's "
                         "discontinuous term at the 1 ms step), which the paper does not mention.")
        if kind == "surfaces":
            missing = [n for n in results if not has_sliding_surface(n)]
            if missing:
                text += f" {', '.join(missing)} have no sliding surface and are not drawn."
        if kind in ("inputs", "surfaces") and not any(is_switching(n) for n in results):
            text = text.replace(", switching laws (sign: traditional SMC, ENDO-SMC) in their own column", "")
        out[key] = text
    return out
