"""A run's output folder: its standard file names, checked before a run, cleared of an earlier run's
files, and its summary read back."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from cosim.errors import CosimError
from cosim.files import remove_temporaries
from cosim.master.result import SUFFIXES
from cosim.runs.options import DEFAULT_FORMATS

SUMMARY_FILE = "summary.json"
CHECKPOINT_FILE = "checkpoint.pkl"
FMU_LOG = "fmu.log"
"""The messages of the run's FMUs (``cosim.fmi.logs``), when there were any."""
UNITS_FILE = "result.units.csv"
"""The units and descriptions of result.csv's columns (``cosim.master.result``)."""
RESULT_FILES = (*(f"result{suffix}" for suffix in SUFFIXES), UNITS_FILE)
"""Every result file a run may write, whatever its formats."""
STANDARD_FILES = (*RESULT_FILES, SUMMARY_FILE, CHECKPOINT_FILE, "signals.png", "plot.png", FMU_LOG)
"""Files a run writes under fixed names; removed from ``out`` before a new run."""


def result_files(formats=DEFAULT_FORMATS) -> list[str]:
    """The result files of a run with ``formats`` (``RunOptions.formats``), in that order."""
    return [f"result.{name}" for name in formats]


def stored_result(folder: Path, summary: dict[str, Any]) -> Path:
    """The result file of the run in ``folder`` to read back: result.npz when its ``summary`` lists it
    (every type exact, quickest), else the first result file it lists."""
    listed = [name for name in summary.get("files", []) if name in RESULT_FILES and name != UNITS_FILE]
    if not listed:
        raise CosimError(f"the run in '{folder}' wrote no result file (summary.json lists none)")
    return folder / ("result.npz" if "result.npz" in listed else listed[0])


def check_out(out: str | Path) -> Path:
    """``out`` as a folder that exists and can be written, else a ``CosimError`` saying why."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CosimError(f"--out '{out}' is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CosimError(f"--out '{out}' cannot be created: {exc.strerror or exc}") from exc
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CosimError(f"--out '{out}' is not writable: {exc.strerror or exc}") from exc
    return out


def read_summary(out: Path) -> dict[str, Any] | None:
    """``out/summary.json`` as a dict, or None when there is none or it cannot be read."""
    try:
        summary = json.loads((out / SUMMARY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def remove_previous_outputs(out: Path, keep: tuple[str, ...] = ()) -> None:
    """Remove what an earlier run wrote into ``out``: the files its summary lists (only inside
    ``out``), the standard names and leftover temporary files; but not those named in ``keep``."""
    previous = read_summary(out) or {}
    ours = isinstance(previous.get("config"), dict) and "diagram_sha256" in previous["config"]
    listed = previous.get("files") if ours and isinstance(previous.get("files"), list) else []
    root = out.resolve()
    for name in [*listed, *STANDARD_FILES]:
        if not isinstance(name, str) or name in keep:
            continue
        path = (out / name).resolve()
        if root in path.parents and path.is_file():
            path.unlink()
    remove_temporaries(out)
