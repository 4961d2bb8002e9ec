"""``checkpoint.pkl``: the whole simulation state of a run and its ``config``, written while the run
goes on and when it is interrupted, from which ``cosim.runs.runner.resume_run`` continues bit for
bit. A pickle: resume only folders you wrote."""

from __future__ import annotations

import contextlib
import math
import pickle
import time
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, cut
from cosim.files import write_bytes
from cosim.runs.out_folder import CHECKPOINT_FILE, read_summary

CHECKPOINT_FORMAT = 1
_MOVED_INTO = {
    "core": ("block", "clock", "continuous", "diagram", "drawing", "graph", "integrators"),
    "master": ("algorithms", "finite", "loops", "result", "schedule", "simulation", "subsystem"),
    "runs": (
        *("dask_executor", "determinism", "diagram_file", "executors", "metrics_table", "parameter_study"),
        *("progress", "runner", "scenarios", "schema", "sensitivity", "study", "sweep", "worker_preload"),
    ),
}
MOVED_MODULES = {f"cosim.{name}": f"cosim.{package}.{name}" for package, names in _MOVED_INTO.items() for name in names}
"""Where the modules of ``cosim/`` went when they became packages: old path -> new. A checkpoint is
a pickle, and a pickle names the module of every class it holds. Ours hold numpy arrays and plain
values, but a block's state may hold any object; ``read_checkpoint`` looks the old paths up here, so
a checkpoint written before the move (format 1, as now) still resumes. An alias table for
unpickling, not modules under the old names: nothing else can import those."""


class Checkpoints:
    """Writes ``out/checkpoint.pkl`` every ``every`` seconds of wall time (when given) and on demand;
    counts what it wrote (``count``, ``seconds`` spent, ``size`` of the last one in bytes)."""

    def __init__(self, out: Path, config: dict[str, Any], every: float | None):
        self.path, self.config, self.every = out / CHECKPOINT_FILE, config, every
        self.due = time.monotonic() + every if every else math.inf
        self.count, self.seconds, self.size = 0, 0.0, 0

    def tick(self, simulation) -> None:
        if time.monotonic() >= self.due:
            self.save(simulation)
            self.due = time.monotonic() + self.every

    def save(self, simulation) -> None:
        start = time.perf_counter()
        data = pickle.dumps(
            {
                "format": CHECKPOINT_FORMAT,
                "config": self.config,
                "t": simulation.t,
                "simulation": simulation.save_checkpoint(),
            },
            protocol=pickle.HIGHEST_PROTOCOL,
        )
        write_bytes(self.path, data)
        self.count += 1
        self.seconds += time.perf_counter() - start
        self.size = len(data)

    def remove(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()

    def statistics(self) -> dict[str, Any]:
        """What summary.json reports of the checkpoints written (nested: not a metric of the run)."""
        return {"written": self.count, "seconds": self.seconds, "bytes": self.size}


class _CheckpointUnpickler(pickle.Unpickler):
    """Unpickles a checkpoint, finding classes under their module paths of before the packages too."""

    def find_class(self, module: str, name: str) -> Any:
        return super().find_class(MOVED_MODULES.get(module, module), name)


def read_checkpoint(out: str | Path) -> dict[str, Any]:
    """The checkpoint in ``out``, checked: ``format``, ``config``, ``t`` and ``simulation``."""
    out = Path(out)
    path = out / CHECKPOINT_FILE
    summary = read_summary(out) or {}
    if not path.is_file():
        if summary.get("status") == "completed":
            raise CosimError(f"the run in '{out}' is completed: nothing to resume")
        raise CosimError(
            f"'{out}' holds no {CHECKPOINT_FILE}: nothing to resume (a run writes one every "
            "--checkpoint-every seconds and when it is interrupted)"
        )
    try:
        with open(path, "rb") as f:
            saved = _CheckpointUnpickler(f).load()
    except Exception as exc:
        raise CosimError(f"checkpoint '{path}' cannot be read: {type(exc).__name__}: {cut(exc)}") from exc
    if not isinstance(saved, dict) or saved.get("format") != CHECKPOINT_FORMAT:
        raise CosimError(f"'{path}' is not a checkpoint of this version of cosim")
    return saved
