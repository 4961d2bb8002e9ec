"""What ``cosim view`` shows of a run or sweep folder, as JSON-ready values (``cosim.runs.view``
serves them, or inlines them into one HTML file).

A folder is a *run* (it holds ``result.npz`` or ``result.csv``: one run, named ``"."``) or a
*sweep* (its sub-folders are runs, named by their folder; its ``metrics.csv`` is the metrics table).
Each answer is keyed by what the page asks: ``index()`` (the runs and the metrics table),
``signals(run)`` (recorded signals and their columns), ``signal(run, name)`` (time [s] and columns,
in the signal's own unit; non-finite samples as None, JSON's null) and ``scene(run)`` (the study's
3D motion, ``Study.scene``, at no more than ``SCENE_FRAMES`` samples). A name that is no run or
no signal is a ``CosimError`` naming it and what there is.
"""

from __future__ import annotations

import csv
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError, brief, cut
from cosim.master.result import Result, column_labels
from cosim.runs.metrics_table import CSV as METRICS_CSV
from cosim.runs.out_folder import RESULT_FILES, read_summary

SCENE_FRAMES = 200
"""Samples of the 3D motion at most, spread evenly over the run."""


def result_file(folder: Path) -> Path | None:
    """The folder's result file, NPZ before CSV, or None."""
    return next((folder / name for name in RESULT_FILES if (folder / name).is_file()), None)


def finite_or_none(values: np.ndarray) -> list:
    """``values`` as a list of numbers, with None (JSON null) for NaN and infinities."""
    values = np.asarray(values, dtype=float)
    listed = values.tolist()
    if np.isfinite(values).all():
        return listed
    return [v if np.isfinite(v) else None for v in listed] if values.ndim == 1 else [finite_or_none(v) for v in values]


class ViewData:
    """The runs of ``folder`` (a run or a sweep folder, see the module docstring) and what the page
    asks of them."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise CosimError(f"cosim view: '{self.folder}' is not a folder")
        if result_file(self.folder) is not None:
            self.kind, self.runs = "run", {".": self.folder}
        else:
            found = sorted(
                p
                for p in self.folder.iterdir()
                if p.is_dir() and not p.name.startswith(".") and result_file(p) is not None
            )
            self.kind, self.runs = "sweep", {p.name: p for p in found}
        if not self.runs:
            raise CosimError(
                f"cosim view: '{self.folder}' holds no run (result.npz or result.csv) and no sweep "
                "(sub-folders with one)"
            )
        self._results: dict[str, Result] = {}

    def run_folder(self, run: str) -> Path:
        if run not in self.runs:
            raise CosimError(
                f"cosim view: no run {brief(run)} in '{self.folder}'; runs: {cut(', '.join(self.runs), 300)}"
            )
        return self.runs[run]

    def result(self, run: str) -> Result:
        if run not in self._results:
            self._results[run] = Result.load(result_file(self.run_folder(run)))
        return self._results[run]

    def index(self) -> dict[str, Any]:
        """The folder's kind and name, its runs (with each one's status and scenario from its
        summary.json) and the sweep's metrics table (None without metrics.csv)."""
        runs = []
        for name, folder in self.runs.items():
            summary = read_summary(folder) or {}
            runs.append({"name": name, "status": summary.get("status"), "scenario": summary.get("scenario")})
        return {"kind": self.kind, "folder": self.folder.resolve().name, "runs": runs, "metrics": self.metrics()}

    def metrics(self) -> dict[str, Any] | None:
        """metrics.csv as ``{"header": [...], "rows": [[...], ...]}``: numbers where a cell reads
        as one, else its text ("" empty)."""
        path = self.folder / METRICS_CSV
        if self.kind != "sweep" or not path.is_file():
            return None
        with path.open(newline="", encoding="utf-8") as f:
            table = list(csv.reader(f))
        if not table:
            return None
        return {"header": table[0], "rows": [[_number_or_text(cell) for cell in row] for row in table[1:]]}

    def signals(self, run: str) -> list[dict[str, Any]]:
        """Every recorded signal of ``run`` in recording order: its name and column labels."""
        result = self.result(run)
        signals = []
        for name in result.signals:
            signals.append({"name": name, "labels": column_labels(name, result[name].shape[1])})
        return signals

    def signal(self, run: str, name: str) -> dict[str, Any]:
        """Signal ``name`` of ``run``: ``t`` [s], ``labels`` and ``columns`` (one list per label)."""
        result = self.result(run)
        if name not in result:
            raise CosimError(
                f"cosim view: run {brief(run)} recorded no signal {brief(name)}; recorded: "
                f"{cut(', '.join(result.signals), 300)}"
            )
        values = result[name]
        return {
            "run": run,
            "name": name,
            "t": finite_or_none(result.t),
            "labels": column_labels(name, values.shape[1]),
            "columns": [finite_or_none(column) for column in values.T],
        }

    def scene(self, run: str) -> dict[str, Any]:
        """The study's 3D motion of ``run`` (``Study.scene``): ``t`` [s] of each frame, ``segments``
        (frames x n x 2 x 3 [m]), ``trail`` (its points up to each frame's sample) and ``path``; or
        ``{"missing": why}`` when the run's diagram file has no scene or cannot be loaded; a scene()
        that fails or gives segments of another shape is a ``CosimError`` naming the diagram file."""
        scene, why = self._scene_function(run)
        if scene is None:
            return {"missing": why}
        result = self.result(run)
        samples = np.unique(np.linspace(0, len(result.t) - 1, min(SCENE_FRAMES, len(result.t))).round().astype(int))
        summary = read_summary(self.run_folder(run)) or {}
        diagram = summary["config"]["diagram"]  # _scene_function found it there
        try:
            drawn = scene(result, dict(summary.get("params") or {}), samples)
            segments = np.asarray(drawn["segments"], dtype=float)
        except Exception as exc:
            raise CosimError(
                f"cosim view: scene() of '{diagram}' failed on run {brief(run)}: {type(exc).__name__}: {cut(exc, 300)}"
            ) from exc
        if segments.ndim != 4 or segments.shape[0] != len(samples) or segments.shape[2:] != (2, 3):
            raise CosimError(
                f"cosim view: scene() of '{diagram}' gave segments of shape {segments.shape}, "
                f"not ({len(samples)}, n, 2, 3)"
            )
        trail = drawn.get("trail")
        return {
            "t": finite_or_none(result.t[samples]),
            "samples": samples.tolist(),
            "segments": finite_or_none(segments.reshape(len(samples), -1)),
            "links": segments.shape[1],
            "trail": None if trail is None else finite_or_none(np.asarray(trail, dtype=float)),
            "path": None if drawn.get("path") is None else finite_or_none(np.asarray(drawn["path"], dtype=float)),
        }

    def _scene_function(self, run: str):
        """``(Study.scene, None)`` of the run's diagram file, or ``(None, why not)``."""
        config = (read_summary(self.run_folder(run)) or {}).get("config") or {}
        diagram = config.get("diagram")
        if not isinstance(diagram, str):
            return None, "its summary.json names no diagram file"
        try:
            study = _study(diagram)
        except Exception as exc:  # shown on the page: the plots still work
            return None, f"its diagram file '{diagram}' cannot be loaded: {cut(exc, 300)}"
        if study.scene is None:
            return None, f"the study of '{diagram}' defines no scene (Study(scene=...))"
        return study.scene, None


@lru_cache(maxsize=8)
def _study(diagram: str):
    from cosim.runs.diagram_file import load_study

    return load_study(diagram)


def _number_or_text(cell: str):
    """A number where the cell reads as a finite one, None for nan or inf, else the text."""
    try:
        value = float(cell)
    except ValueError:
        return cell
    return value if np.isfinite(value) else None
