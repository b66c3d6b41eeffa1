"""The files of a campaign: CSV, Parquet, JSON and PNG, rendered in memory then written as one set.

:func:`finish` writes the output set of a
:class:`~heli_sym.campaign.result.CampaignResult` into ``out_dir`` (when given)
and makes its summary JSON-ready.  The set is ``<kind>_runs.csv``,
``<kind>_table.csv``, ``<kind>_runs.parquet`` (with pyarrow, or fastparquet
and pandas), the figures of :mod:`heli_sym.plots.campaign` as PNG and
``<kind>_summary.json``; everything is rendered in memory, then staged in a
temporary folder beside ``out_dir`` and moved in (:func:`swap_in`), so a
campaign that fails or is interrupted leaves the previous set intact and a
folder never mixes the files of two campaigns.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from heli_sym.campaign.result import ROW_METRICS, CampaignResult
from heli_sym.campaign.summary import jsonable
from heli_sym.errors import HeliSymError, write_error
from heli_sym.fileio import atomic_write_bytes
from heli_sym.plots.campaign import figure_files, montecarlo_figures, sweep_figures

__all__ = ["csv_bytes", "parquet_bytes", "write_outputs", "swap_in", "finish"]


def csv_bytes(rows: list[dict[str, Any]]) -> bytes:
    """CSV of ``rows`` (the first row's keys as header; floats by ``repr``, None empty).

    Parameters
    ----------
    rows : list of dict

    Returns
    -------
    bytes
        UTF-8, ``\\n`` line ends; empty without rows.
    """
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue().encode("utf-8")


def parquet_bytes(rows: list[dict[str, Any]]) -> bytes | None:
    """Parquet of ``rows`` with pyarrow (or fastparquet + pandas); None when neither is installed.

    Parameters
    ----------
    rows : list of dict

    Returns
    -------
    bytes or None
    """
    buf = io.BytesIO()
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        try:
            import pandas as pd
            import fastparquet  # noqa: F401
        except ImportError:
            return None
        pd.DataFrame(rows).to_parquet(buf, engine="fastparquet")
        return buf.getvalue()
    pq.write_table(pa.Table.from_pylist(rows), buf)
    return buf.getvalue()


def write_outputs(result: CampaignResult, out: Path) -> list[Path]:
    """Render everything in memory first, then write the files as one set (:func:`swap_in`).

    Sets ``result.summary["files"]`` (the names, the summary JSON last) and
    ``result.summary["parquet"]`` before the summary JSON is rendered.

    Parameters
    ----------
    result : CampaignResult
    out : Path
        Existing, writable folder.

    Returns
    -------
    list of Path
        The files written, in order.

    Raises
    ------
    HeliSymError
        A file cannot be written.
    """
    kind = result.kind
    blobs: dict[str, bytes] = {
        f"{kind}_runs.csv": csv_bytes(result.rows),
        f"{kind}_table.csv": csv_bytes(result.table),
    }
    pq = parquet_bytes(result.rows)
    if pq is not None:
        blobs[f"{kind}_runs.parquet"] = pq
    if kind == "montecarlo":
        figs = montecarlo_figures(result.summary, result.rows, ROW_METRICS)
    else:
        figs = sweep_figures(result.summary, result.table, ROW_METRICS["rms_error"])
    for name, fig in figs.items():  # every figure as PNG and SVG (plots.campaign.FIGURE_FORMATS)
        for fmt, data in figure_files(fig).items():
            blobs[f"{name}.{fmt}"] = data
    names = [*blobs, f"{kind}_summary.json"]
    result.summary["files"] = names
    result.summary["parquet"] = pq is not None
    blobs[f"{kind}_summary.json"] = (json.dumps(jsonable(result.summary), indent=2, sort_keys=True) + "\n").encode()
    return swap_in(out, blobs, names)


def _previous_set(out: Path) -> set[str]:
    """Names of the campaign files in ``out`` (listed by its ``*_summary.json``, the summaries included)."""
    names: set[str] = set()
    for kind in ("montecarlo", "sweep"):
        summary = out / f"{kind}_summary.json"
        if not summary.is_file():
            continue
        names.add(summary.name)
        try:
            listed = json.loads(summary.read_text(encoding="utf-8")).get("files", [])
        except (OSError, ValueError, AttributeError):
            continue
        names |= {n for n in listed if isinstance(n, str) and n == Path(n).name and n.startswith(f"{kind}_")}
    return names


def swap_in(out: Path, blobs: dict[str, bytes], names: list[str]) -> list[Path]:
    """Write ``blobs`` as one set: all staged in a temporary folder beside ``out``, then moved in.

    Nothing in ``out`` changes until every file is written in full, so a campaign that
    fails while writing (a full disk, an interrupt) leaves the previous set as it was.
    The files of a previous campaign set in ``out`` that the new set does not have are
    removed after the move, so the folder holds one campaign only; other files stay.

    Parameters
    ----------
    out : Path
        Existing, writable folder.
    blobs : dict of str to bytes
        File name: content.
    names : list of str
        The names in the order they are moved in (the summary last).

    Returns
    -------
    list of Path
        The files in ``out``, in ``names`` order.

    Raises
    ------
    HeliSymError
        A file cannot be staged (naming ``out``'s file) or moved in.
    """
    old = _previous_set(out) - set(names)
    try:
        stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
    except OSError:  # the parent does not take files: stage inside ``out`` (same file system)
        try:
            stage = Path(tempfile.mkdtemp(dir=out, prefix=".staging-"))
        except OSError as exc:
            raise write_error(out, exc) from None
    try:
        for name in names:
            try:
                atomic_write_bytes(stage / name, blobs[name])
            except OSError as exc:
                raise write_error(out / name, exc) from None
        written = []
        for name in names:
            try:
                os.replace(stage / name, out / name)
            except OSError as exc:
                raise write_error(out / name, exc) from None
            written.append(out / name)
        for name in sorted(old):
            try:
                (out / name).unlink()
            except OSError:
                pass
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return written


def finish(result: CampaignResult, out: Path | None) -> CampaignResult:
    """Write ``result``'s files into ``out`` (when given) and make its summary JSON-ready.

    Parameters
    ----------
    result : CampaignResult
        As :func:`heli_sym.campaign.summary.collect` returns it.
    out : Path or None
        Output folder (checked by :func:`heli_sym.campaign.arguments.check_out_dir`).

    Returns
    -------
    CampaignResult
        ``result``, with ``files`` and the JSON-ready ``summary``.
    """
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)  # checked before the campaign, created only now
        except OSError as exc:
            raise write_error(out, exc) from None
        result.files = write_outputs(result, out)
        result.summary["files"] = [p.name for p in result.files]
    result.summary = jsonable(result.summary)
    return result
