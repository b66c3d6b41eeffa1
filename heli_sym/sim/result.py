"""The result of one flight: time series, metrics and their files."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from heli_sym.fileio import atomic_write_set, safe_filename
from heli_sym.jsontext import json_text
from heli_sym.timing import result_document

__all__ = ["SimulationResult", "file_stem"]



def file_stem(scenario: str, controller: str) -> str:
    """The stem of a flight's files, ``<scenario>_<controller>`` made a safe file name.

    Parameters
    ----------
    scenario, controller : str
        The names (a scenario's ``name``, a controller's).

    Returns
    -------
    str
        :func:`heli_sym.fileio.safe_filename` of ``<scenario>_<controller>``.
    """
    return safe_filename(f"{scenario}_{controller}")

@dataclass
class SimulationResult:
    """Time series and metrics of one run.

    Arrays have one row per controller sample k = 0..N-1 (``x`` is the state
    at t_k, ``u`` the input held on [t_k, t_k+1)); ``x_final`` is x(t_N).
    """

    scenario: str
    controller: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    sigma: np.ndarray
    T_m: np.ndarray
    d_true: np.ndarray
    d_hat: np.ndarray
    P_r: np.ndarray
    psi_r: np.ndarray
    memory: np.ndarray
    x_final: np.ndarray
    metrics: dict[str, Any] = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in ("t", "x", "u", "sigma", "T_m", "d_true", "d_hat", "P_r", "psi_r",
                                              "memory", "x_final")}

    def files(self, out_dir: str | Path, stem: str | None = None) -> dict[Path, bytes]:
        """``<stem>.npz`` and ``<stem>.json`` (metrics), rendered, not yet written: ``{path: bytes}``.

        The stem (default ``<scenario>_<controller>``) goes through
        :func:`heli_sym.fileio.safe_filename`, so a scenario named ``../x`` or
        ``/etc/x`` still writes into ``out_dir`` and nowhere else.

        Parameters
        ----------
        out_dir : str or Path
            The folder of the paths.
        stem : str, optional
            File name without suffix.

        Returns
        -------
        dict of Path to bytes
            The ``.npz`` first, then the ``.json`` (for :func:`heli_sym.fileio.atomic_write_set`).
        """
        import io

        out = Path(out_dir)
        stem = safe_filename(stem) if stem else file_stem(self.scenario, self.controller)
        buf = io.BytesIO()
        np.savez_compressed(buf, **self.arrays())
        metrics = json_text(result_document(self.metrics))  # wall-clock seconds apart, under "timing"
        return {out / f"{stem}.npz": buf.getvalue(), out / f"{stem}.json": metrics.encode("utf-8")}

    def save(self, out_dir: str | Path, stem: str | None = None) -> tuple[Path, Path]:
        """Write :meth:`files` as one set inside ``out_dir`` (created when missing).

        Parameters
        ----------
        out_dir : str or Path
            The folder written to.
        stem : str, optional
            File name without suffix.

        Returns
        -------
        tuple of Path
            The ``.npz`` and the ``.json`` written.
        """
        files = self.files(out_dir, stem)
        # one set: a full disk while writing the JSON must not leave a new .npz beside the old .json
        atomic_write_set(files)
        npz, js = files
        return npz, js
