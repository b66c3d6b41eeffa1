"""The files of a campaign: CSV, Parquet, JSON and PNG, rendered in memory then written as one set.

:func:`finish` writes the output set of a
:class:`~heli_sym.campaign.result.CampaignResult` into ``out_dir`` (when given)
and makes its summary JSON-ready.  The set is ``<kind>_runs.csv``,
``<kind>_table.csv``, ``<kind>_runs.parquet`` (with pyarrow, or fastparquet
and pandas), the figures of :mod:`heli_sym.plots.campaign` as PNG and
``<kind>_summary.json``; everything is rendered in memory, then written as one
set (:func:`swap_in`), so a campaign that fails or is interrupted leaves the
previous set intact (and no new folder), and a folder never mixes the files of
two campaigns.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path
from typing import Any

from heli_sym.campaign.result import ROW_METRICS, CampaignResult
from heli_sym.jsontext import json_text, jsonable
from heli_sym.errors import write_error
from heli_sym.fileio import atomic_write_set
from heli_sym.progress import set_stage
from heli_sym.plots.campaign import FIGURE_FORMATS, figure_files, montecarlo_figures, sweep_figures

__all__ = ["csv_bytes", "parquet_bytes", "write_outputs", "swap_in", "finish", "DATA_FILES", "SUMMARY_FILE",
           "file_name", "is_campaign_file"]

#: The data files of a campaign, ``<kind>_<name>`` each (the Parquet file only with a Parquet writer).
DATA_FILES = ("runs.csv", "table.csv", "runs.parquet")
#: The summary JSON of a campaign, ``<kind>_<name>``, the last file of its set.
SUMMARY_FILE = "summary.json"


def file_name(kind: str, part: str) -> str:
    """The name of a campaign's file: ``<kind>_<part>`` (``montecarlo_runs.csv``).

    Parameters
    ----------
    kind : {"montecarlo", "sweep"}
    part : str
        One of :data:`DATA_FILES`, :data:`SUMMARY_FILE`, or a figure's name after the kind.

    Returns
    -------
    str
    """
    return f"{kind}_{part}"


def is_campaign_file(kind: str, name: str) -> bool:
    """Whether a campaign of ``kind`` may write a file of this name into its folder.

    Its data files and summary (known before the campaign), and its figures: every figure of
    :mod:`heli_sym.plots.campaign` is named ``<kind>_...`` and written in each of
    :data:`~heli_sym.plots.campaign.FIGURE_FORMATS` (which figures, the swept gains and the
    controllers decide).

    Parameters
    ----------
    kind : {"montecarlo", "sweep"}
    name : str
        A file name (no folder).

    Returns
    -------
    bool
    """
    if name in {file_name(kind, part) for part in (*DATA_FILES, SUMMARY_FILE)}:
        return True
    return name.startswith(file_name(kind, "")) and name.rsplit(".", 1)[-1] in FIGURE_FORMATS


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
        Output folder, created when missing.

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
    runs, table, parquet = (file_name(kind, part) for part in DATA_FILES)
    blobs: dict[str, bytes] = {runs: csv_bytes(result.rows), table: csv_bytes(result.table)}
    pq = parquet_bytes(result.rows)
    if pq is not None:
        blobs[parquet] = pq
    if kind == "montecarlo":
        figs = montecarlo_figures(result.summary, result.rows, ROW_METRICS)
    else:
        figs = sweep_figures(result.summary, result.table, ROW_METRICS["rms_error"])
    for name, fig in figs.items():  # every figure as PNG and SVG (plots.campaign.FIGURE_FORMATS)
        for fmt, data in figure_files(fig).items():
            blobs[f"{name}.{fmt}"] = data  # every name starts with '<kind>_' (is_campaign_file)
    names = [*blobs, file_name(kind, SUMMARY_FILE)]
    result.summary["files"] = names
    result.summary["parquet"] = pq is not None
    blobs[names[-1]] = json_text(result.summary).encode()
    return swap_in(out, blobs, names)


def _previous_set(out: Path) -> set[str]:
    """Names of the campaign files in ``out`` (listed by its ``*_summary.json``, the summaries included)."""
    names: set[str] = set()
    for kind in ("montecarlo", "sweep"):
        summary = out / file_name(kind, SUMMARY_FILE)
        if not summary.is_file():
            continue
        names.add(summary.name)
        try:
            listed = json.loads(summary.read_text(encoding="utf-8")).get("files", [])
        except (OSError, ValueError, AttributeError):
            continue
        names |= {n for n in listed if isinstance(n, str) and n == Path(n).name and n.startswith(file_name(kind, ""))}
    return names


def swap_in(out: Path, blobs: dict[str, bytes], names: list[str]) -> list[Path]:
    """Write ``blobs`` into ``out`` as one set (:func:`heli_sym.fileio.atomic_write_set`).

    Nothing in ``out`` changes unless every file is written in full and renamed in, so a
    campaign that fails while writing (a full disk, an interrupt) leaves the previous set
    as it was, and ``out`` is created only for a set written whole.  The files of a
    previous campaign set in ``out`` that the new set does not have are removed after
    the set is in, so the folder holds one campaign only; other files stay.

    Parameters
    ----------
    out : Path
        Output folder, created when missing.
    blobs : dict of str to bytes
        File name: content.
    names : list of str
        The names in the order they are renamed in (the summary last).

    Returns
    -------
    list of Path
        The files in ``out``, in ``names`` order.

    Raises
    ------
    HeliSymError
        A file cannot be written (naming ``out``'s file, or ``out``).
    """
    old = _previous_set(out) - set(names) if out.is_dir() else set()
    try:
        atomic_write_set({out / name: blobs[name] for name in names})
    except OSError as exc:
        raise write_error(exc.filename or out, exc) from None
    for name in sorted(old):
        with contextlib.suppress(OSError):
            (out / name).unlink()
    return [out / name for name in names]


def finish(result: CampaignResult, out: Path | None, bar: Any = None) -> CampaignResult:
    """Write ``result``'s files into ``out`` (when given) and make its summary JSON-ready.

    Parameters
    ----------
    result : CampaignResult
        As :func:`heli_sym.campaign.summary.collect` returns it.
    out : Path or None
        Output folder (checked by :func:`heli_sym.campaign.arguments.check_out_dir`).
    bar : object, optional
        The campaign's progress (:func:`heli_sym.campaign.runner.campaign_bar`): it names this
        stage (the figures take seconds).

    Returns
    -------
    CampaignResult
        ``result``, with ``files`` and the JSON-ready ``summary``.
    """
    if out is not None:  # checked before the campaign, created only with the files
        set_stage(bar, f"drawing the figures, writing the files to {out}")
        result.files = write_outputs(result, out)
        result.summary["files"] = [p.name for p in result.files]
    result.summary = jsonable(result.summary)
    return result
