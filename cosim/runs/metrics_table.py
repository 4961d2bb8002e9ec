"""The metrics table of a sweep's output folder: one row per run folder, tidy.

``out/metrics.csv`` and ``out/metrics.md`` (and ``out/metrics.parquet`` where pyarrow is
installed) have one row per folder of ``out`` holding a summary.json with a status -- also those of
earlier sweeps, so rerunning a subset never shrinks the table -- and the columns:

* ``scenario``: the run's folder name (a scenario's name, or a parameter study's run name);
* ``status``: completed, failed or interrupted;
* ``base_scenario`` (only when some row is a parameter-study run with a base scenario) and one
  column per parameter of the parameter studies (``study_parameters`` of summary.json,
  ``cosim.runs.parameter_study``), empty where a run did not set it; lists as JSON text;
* one column per summary entry that is a number in some row (``t_end``, ``wall_time_s``, the
  study's metrics, ...), in first-seen order, completed runs first;
* ``error``: why a run did not complete.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from cosim.errors import cut
from cosim.files import atomic_path, write_text
from cosim.runs.out_folder import read_summary

CSV = "metrics.csv"
PARQUET = "metrics.parquet"


def collect_summaries(out: Path) -> dict[str, dict[str, Any]]:
    """The summary of every run folder in ``out`` (those with a summary.json that has a status),
    by name, sorted."""
    found = {}
    for folder in sorted(p for p in Path(out).iterdir() if p.is_dir() and not p.name.startswith(".")):
        summary = read_summary(folder)
        if summary is not None and "status" in summary:
            found[folder.name] = summary
    return found


def _point(summary: dict[str, Any]) -> dict[str, Any]:
    point = summary.get("study_parameters")
    return point if isinstance(point, dict) else {}


def parameter_columns(summaries: dict[str, dict[str, Any]]) -> list[str]:
    """``base_scenario`` (when a parameter-study row has one) and the study parameters, first-seen order."""
    columns: list[str] = []
    for summary in summaries.values():
        columns += [key for key in _point(summary) if key not in columns]
    based = any(_point(s) and s.get("scenario") is not None for s in summaries.values())
    return (["base_scenario"] if based else []) + columns


def metric_columns(summaries: dict[str, dict[str, Any]], exclude: tuple[str, ...] = ()) -> list[str]:
    """The summary keys whose values are numbers in at least one run, in first-seen order
    (completed runs first), except those in ``exclude``."""
    columns: list[str] = []
    ordered = sorted(summaries.values(), key=lambda s: s.get("status") != "completed")
    for summary in ordered:
        for key, value in summary.items():
            if _number(value) != "" and key not in columns and key != "exit_code" and key not in exclude:
                columns.append(key)
    return columns


def rows(summaries: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """The table's header and rows: text, numbers and "" for an empty cell."""
    parameters = parameter_columns(summaries)
    metrics = metric_columns(summaries, exclude=tuple(parameters))
    header = ["scenario", "status", *parameters, *metrics, "error"]
    table = []
    for name, summary in summaries.items():
        point = {**_point(summary), "base_scenario": summary.get("scenario") if _point(summary) else None}
        table.append(
            [name, summary.get("status", "")]
            + [_cell(point.get(c)) for c in parameters]
            + [_number(summary.get(c)) for c in metrics]
            + [_error(summary, 300)]
        )
    return header, table


def write_metrics(summaries: dict[str, dict[str, Any]], out: Path) -> None:
    """``out/metrics.csv``, ``out/metrics.md`` and, with pyarrow, ``out/metrics.parquet`` (see the
    module docstring); without pyarrow an earlier sweep's Parquet table is removed (it would be stale)."""
    header, table = rows(summaries)
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(header)
    writer.writerows(table)
    write_text(out / CSV, buffer.getvalue())
    error_at = len(header) - 1
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    for row in table:
        cells = [f"{c:.4g}" if _number(c) != "" else str(c) for c in row[:error_at]]
        cells.append(cut(" ".join(str(row[error_at]).split()), 80).replace("|", "\\|"))
        lines.append("| " + " | ".join(cells) + " |")
    write_text(out / "metrics.md", "\n".join(lines) + "\n")
    _write_parquet(header, table, out / PARQUET)


def _write_parquet(header: list[str], table: list[list[Any]], path: Path) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        path.unlink(missing_ok=True)
        return
    columns = {}
    for i, name in enumerate(header):
        values = [None if row[i] == "" else row[i] for row in table]
        numeric = all(v is None or isinstance(v, (int, float)) for v in values)
        kind, convert = (pa.float64(), float) if numeric else (pa.string(), str)
        columns[name] = pa.array([None if v is None else convert(v) for v in values], type=kind)
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(columns), tmp)


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return _number(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def _number(value: Any) -> Any:
    return value if isinstance(value, (int, float)) and not isinstance(value, bool) else ""


def _error(summary: dict[str, Any], limit: int) -> str:
    if summary.get("status") == "completed":
        return ""
    error = summary.get("error") or (f"interrupted by {summary['signal']}" if summary.get("signal") else "")
    return cut(" ".join(str(error).split()), limit)
