"""``checkpoint.pkl``: the whole simulation state of a run and its ``config``, written while the run
goes on and when it is interrupted, from which ``cosim.runs.runner.resume_run`` continues bit for
bit.

Format 2, three parts::

    cosim-checkpoint 2 sha256=<64 hex digits>\\n
    <header: one line of JSON>\\n
    <payload: a pickle of the config, the time and the simulation state>

The header says what the checkpoint belongs to (the run's ``config``: diagram file and its SHA-256,
scenario, parameters ..., the scenario's own parameters as its file gave them) and the versions
of cosim, Python, numpy and numba that wrote it; the SHA-256 covers header and payload.
``open_checkpoint`` checks all of it BEFORE anything is unpickled: a changed byte, a checkpoint of
another run than the folder's ``summary.json``, one of other versions, or one whose diagram file or
swapped FMUs changed since is refused naming the reason. Format 1 (a bare pickle, no digest) is
refused as such.

The payload is a pickle, and unpickling can run code: the digest finds damage, not forgery (a
crafted file can carry a matching digest). Resume only folders you or a run you trust wrote.
"""

from __future__ import annotations

import contextlib
import io
import hashlib
import importlib.metadata
import json
import math
import pickle
import platform
import time
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, cut
from cosim.files import write_bytes
from cosim.runs.configuration import comparable, file_sha256
from cosim.runs.out_folder import CHECKPOINT_FILE, read_summary

CHECKPOINT_FORMAT = 2
MAGIC = b"cosim-checkpoint"
"""The first word of a checkpoint file (format 2 on)."""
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
values, but a block's state may hold any object; ``SealedCheckpoint.load`` looks the old paths up
here, so a checkpoint whose state names the old paths still resumes. An alias table for unpickling,
not modules under the old names: nothing else can import those."""


class Checkpoints:
    """Writes ``out/checkpoint.pkl`` every ``every`` seconds of wall time (when given) and on demand;
    counts what it wrote (``count``, ``seconds`` spent, ``size`` of the last one in bytes)."""

    def __init__(
        self, out: Path, config: dict[str, Any], every: float | None, scenario_params: dict[str, Any] | None = None
    ):
        self.path, self.config, self.every = out / CHECKPOINT_FILE, config, every
        self.header = json.dumps(
            {"config": comparable(config), "scenario_params": comparable(scenario_params), "versions": versions()},
            sort_keys=True,
        ).encode()
        self.due = time.monotonic() + every if every else math.inf
        self.count, self.seconds, self.size = 0, 0.0, 0

    def tick(self, simulation) -> None:
        if time.monotonic() >= self.due:
            self.save(simulation)
            self.due = time.monotonic() + self.every

    def save(self, simulation) -> None:
        start = time.perf_counter()
        payload = pickle.dumps(
            {"config": self.config, "t": simulation.t, "simulation": simulation.save_checkpoint()},
            protocol=pickle.HIGHEST_PROTOCOL,
        )
        data = seal(self.header, payload)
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


def versions() -> dict[str, str | None]:
    """The versions a checkpoint resumes bit for bit with: cosim's, Python's, numpy's, numba's."""

    def installed(name: str) -> str | None:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return None

    return {
        "cosim": installed("usm-cosim"),
        "python": platform.python_version(),
        "numpy": installed("numpy"),
        "numba": installed("numba"),
    }


def seal(header: bytes, payload: bytes) -> bytes:
    """A checkpoint file of ``header`` (one line of JSON) and ``payload`` (the pickle), with the
    SHA-256 of both on its first line."""
    digest = hashlib.sha256(header + b"\n" + payload).hexdigest()
    return b"%s %d sha256=%s\n%s\n%s" % (MAGIC, CHECKPOINT_FORMAT, digest.encode(), header, payload)


class SealedCheckpoint:
    """A checkpoint file whose digest, versions and run were checked (``open_checkpoint``): its
    ``config`` and ``scenario_params`` from the header, and ``load()`` to unpickle the payload."""

    def __init__(self, path: Path, header: dict[str, Any], payload: bytes):
        self.path, self.payload = path, payload
        self.config: dict[str, Any] = header["config"]
        self.scenario_params: dict[str, Any] | None = header["scenario_params"]

    def load(self) -> dict[str, Any]:
        """The payload: ``config``, ``t`` [s] and ``simulation`` (the simulation's state)."""
        try:
            saved = _CheckpointUnpickler(io.BytesIO(self.payload)).load()
        except Exception as exc:
            raise CosimError(f"checkpoint '{self.path}' cannot be read: {type(exc).__name__}: {cut(exc)}") from exc
        if not isinstance(saved, dict) or not {"config", "t", "simulation"} <= saved.keys():
            raise CosimError(f"checkpoint '{self.path}' holds no simulation state")
        return saved


def open_checkpoint(out: str | Path) -> SealedCheckpoint:
    """The checkpoint in ``out``, checked before anything is unpickled (see the module docstring)."""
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
    header, payload = _unseal(path, path.read_bytes())
    _check_versions(path, header["versions"])
    _check_run(path, header["config"], summary.get("config"))
    check_sources(out, header["config"])
    return SealedCheckpoint(path, header, payload)


def _unseal(path: Path, data: bytes) -> tuple[dict[str, Any], bytes]:
    """The header and payload of the checkpoint file ``data``, its digest checked."""
    first, _, rest = data.partition(b"\n")
    words = first.split(b" ")
    if words[0] != MAGIC:
        old = data[:1] == b"\x80" or data[:2] == b"(d"  # a pickle: protocol 2 and on, or protocol 0
        raise CosimError(
            f"'{path}' is a checkpoint of format 1 (a bare pickle, without the digest that shows it intact): "
            "it is not loaded; run the scenario again"
            if old
            else f"'{path}' is not a checkpoint (it does not begin with '{MAGIC.decode()}')"
        )
    if len(words) != 3 or words[1] != str(CHECKPOINT_FORMAT).encode() or not words[2].startswith(b"sha256="):
        raise CosimError(
            f"'{path}' is a checkpoint of another format ({cut(first.decode(errors='replace'), 60)!r}); "
            f"this version of cosim reads format {CHECKPOINT_FORMAT}"
        )
    stated, actual = words[2][len(b"sha256=") :].decode(errors="replace"), hashlib.sha256(rest).hexdigest()
    if stated != actual:
        raise CosimError(
            f"checkpoint '{path}' is damaged: its content's SHA-256 is {actual}, its first line says {stated}; "
            "it is not loaded"
        )
    line, _, payload = rest.partition(b"\n")
    return json.loads(line), payload


def _check_versions(path: Path, written: dict[str, Any]) -> None:
    now = versions()
    differ = [
        f"{name} {written.get(name)} (now {version})" for name, version in now.items() if written.get(name) != version
    ]
    if differ:
        raise CosimError(
            f"checkpoint '{path}' was written with {', '.join(differ)}: it resumes bit for bit only with "
            "the versions that wrote it"
        )


def _check_run(path: Path, config: dict[str, Any], folder: Any) -> None:
    """Refuse a checkpoint whose run is not the one its folder's summary.json describes."""
    if not isinstance(folder, dict):
        raise CosimError(
            f"checkpoint '{path}' has no summary.json with a config beside it: which run it belongs to is unknown"
        )
    folder = comparable(folder)
    if folder != config:
        keys = [key for key in sorted(set(folder) | set(config)) if folder.get(key) != config.get(key)]
        said = "; ".join(f"{key} {cut(config.get(key), 80)} (the folder's: {cut(folder.get(key), 80)})" for key in keys)
        raise CosimError(f"checkpoint '{path}' belongs to another run than its folder's summary.json: {said}")


def check_sources(out: Path, config: dict[str, Any], since: str = "the checkpoint") -> None:
    """Refuse to go on with the run of ``out`` when its diagram file, swapped FMUs or input file
    changed or disappeared ``since``."""
    sources = [
        (config["diagram"], config["diagram_sha256"]),
        *((fmu, config["swaps_sha256"][name]) for name, fmu in config["swaps"].items()),
    ]
    if config.get("input") is not None:  # read again when the run goes on
        sources.append((config["input"]["path"], config["input"]["sha256"]))
    changed = [file for file, sha256 in sources if not Path(file).is_file() or file_sha256(file) != sha256]
    if changed:
        raise CosimError(
            f"cannot resume '{out}' bit for bit: {', '.join(repr(c) for c in changed)} changed or "
            f"disappeared since {since}"
        )
