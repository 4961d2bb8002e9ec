"""Recorded signals of a run: ``res.t``, ``res["block.port"]``, save/load as NPZ or CSV, plots.

``Recorder`` is what the master writes into at each recorded communication point; ``Result`` is
what the user reads. A signal of size n is stored as an array of shape (len(t), n) of its port's
type (float64, int64 or bool: integer and boolean signals are recorded exactly); in CSV files its
columns are named ``block.port[0]`` ... ``block.port[n-1]`` (just ``block.port`` when n = 1).
NPZ files keep every type; CSV files write integers as integers and booleans as 0/1, and loading
one gives int64 columns for those (a real is always written with a '.' or an exponent).
"""

from __future__ import annotations

import csv
import fnmatch
import json
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from cosim.errors import CosimError
from cosim.files import atomic_path

_CSV_COLUMN = re.compile(r"^(?P<name>.+?)(\[(?P<index>\d+)\])?$")
_INTEGER = re.compile(r"^[-+]?\d+$")


class Result:
    """Time series of named signals sampled at the times ``t`` [s]."""

    def __init__(self, t: np.ndarray, data: Mapping[str, np.ndarray], meta: Mapping[str, Any] | None = None):
        self.t = np.asarray(t, dtype=float)
        self._data: dict[str, np.ndarray] = {}
        for name, values in data.items():
            arr = np.asarray(values)
            if arr.dtype.kind not in "biu":
                arr = arr.astype(float)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.shape[0] != self.t.size:
                raise CosimError(f"signal '{name}' has {arr.shape[0]} samples but t has {self.t.size}")
            self._data[name] = arr
        self.meta = dict(meta or {})

    @property
    def signals(self) -> list[str]:
        """The recorded signal names, "block.port", in recording order."""
        return list(self._data)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[name]
        except KeyError:
            raise KeyError(f"no signal '{name}' in this result; recorded: {', '.join(self._data) or 'none'}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._data

    def __len__(self) -> int:
        return self.t.size

    def select(self, patterns: Iterable[str]) -> list[str]:
        """The signal names that match any of the glob ``patterns`` (e.g. ``"plant.*"``)."""
        pats = list(patterns)
        return [s for s in self._data if any(fnmatch.fnmatchcase(s, p) for p in pats)]

    def at(self, name: str, t: float) -> np.ndarray:
        """The sample of ``name`` at the recorded time nearest to ``t`` [s]."""
        return self[name][int(np.argmin(np.abs(self.t - t)))]

    # ----- files -------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write to ``path``; the format follows its suffix, ``.npz`` or ``.csv``. The file is
        written atomically (``cosim.files.atomic_path``): complete under its name, or not at all."""
        path = Path(path)
        if path.suffix not in (".npz", ".csv"):
            raise CosimError(f"cannot save a result to '{path}': use a .npz or .csv file name")
        with atomic_path(path) as tmp:  # a temporary file of the same suffix, renamed onto path
            self._save_to(tmp)
        return path

    def _save_to(self, path: str | Path) -> Path:
        """Write to ``path`` itself (not atomically); the format follows its suffix."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".npz":
            arrays = {f"signal:{name}": arr for name, arr in self._data.items()}
            np.savez(path, t=self.t, __meta__=np.array(json.dumps(self.meta, default=str)), **arrays)
        elif path.suffix == ".csv":
            header = ["t"] + [col for name, arr in self._data.items() for col in column_labels(name, arr.shape[1])]
            columns = [self.t.tolist()] + [
                column.tolist()
                for arr in self._data.values()
                for column in (arr.astype(np.int8) if arr.dtype == bool else arr).T
            ]
            # the cells as csv.writer writes numbers (repr: shortest round trip), joined here: 30 % cheaper
            cells = [list(map(repr, column)) for column in columns]
            with path.open("w", newline="") as f:
                csv.writer(f).writerow(header)
                f.write("".join(",".join(row) + "\r\n" for row in zip(*cells)))
        else:
            raise CosimError(f"cannot save a result to '{path}': use a .npz or .csv file name")
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a result written by ``save``."""
        path = Path(path)
        if not path.exists():
            raise CosimError(f"result file '{path}' does not exist")
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                data = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("signal:")}
                return cls(z["t"], data, json.loads(str(z["__meta__"])))
        if path.suffix == ".csv":
            return _load_csv(path, cls)
        raise CosimError(f"cannot load a result from '{path}': use a .npz or .csv file")

    # ----- plots -------------------------------------------------------------------------
    def plot(self, names: Iterable[str] | None = None, *, ax=None, title: str | None = None):
        """Plot the signals ``names`` (glob patterns; default all) against time; returns the figure."""
        import matplotlib.pyplot as plt

        chosen = self.signals if names is None else self.select(names)
        if names is not None and not chosen:
            raise KeyError(f"no signal matches {list(names)}; recorded: {', '.join(self._data)}")
        if ax is None:
            fig, ax = plt.subplots(figsize=(8, 4.5))
        else:
            fig = ax.figure
        for name in chosen:
            arr = self._data[name]
            for i in range(arr.shape[1]):
                ax.plot(self.t, arr[:, i], label=name if arr.shape[1] == 1 else f"{name}[{i}]")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        if title:
            ax.set_title(title)
        return fig


def column_labels(name: str, size: int) -> list[str]:
    """The labels of a signal's columns, as CSV files name them: ``name``, or ``name[0]`` ... ``name[size-1]``."""
    return [name] if size == 1 else [f"{name}[{i}]" for i in range(size)]


def _load_csv(path: Path, cls) -> Result:
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        rows = list(reader)
    if not header or header[0] != "t":
        raise CosimError(f"'{path}' is not a result CSV: its first column must be 't'")
    text = np.array(rows, dtype=str).reshape(len(rows), len(header))
    groups: dict[str, list[int]] = {}
    for col, label in enumerate(header[1:], start=1):
        groups.setdefault(_CSV_COLUMN.match(label).group("name"), []).append(col)
    data = {}
    for name, cols in groups.items():
        cells = text[:, cols]
        integral = cells.size > 0 and all(_INTEGER.match(cell) for cell in cells.reshape(-1))
        data[name] = cells.astype(np.int64 if integral else float)
    return cls(text[:, 0].astype(float), data)


class Recorder:
    """Collects samples of the signals ``sizes`` ("block.port" -> size) into growing buffers, one per
    value type (``dtypes``: "block.port" -> numpy dtype, float64 where not given)."""

    def __init__(self, sizes: Mapping[str, int], capacity: int = 1024, dtypes: Mapping[str, Any] | None = None):
        self.sizes = dict(sizes)
        dtypes = dict(dtypes or {})
        self._groups: dict[np.dtype, list[tuple[str, slice]]] = {}
        widths: dict[np.dtype, int] = {}
        for name, size in self.sizes.items():
            dtype = np.dtype(dtypes.get(name, np.float64))
            offset = widths.get(dtype, 0)
            self._groups.setdefault(dtype, []).append((name, slice(offset, offset + size)))
            widths[dtype] = offset + size
        self._t = np.empty(max(capacity, 1))
        self._bufs = {dtype: np.empty((self._t.size, width), dtype) for dtype, width in widths.items()}
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def record(self, t: float, values: Mapping[str, np.ndarray]) -> None:
        """Append one sample at time ``t``; ``values`` holds at least every recorded signal."""
        if self._n == self._t.size:
            self._grow()
        n = self._n
        for buf, slices in zip(self._bufs.values(), self._groups.values()):
            if len(slices) == 1:  # one signal fills the row: a whole-row copy is cheaper
                buf[n] = values[slices[0][0]]
                continue
            row = buf[n]
            for name, cols in slices:
                row[cols] = values[name]
        self._t[n] = t
        self._n = n + 1

    def _grow(self) -> None:
        size = 2 * self._t.size
        self._t = np.resize(self._t, size)
        for dtype, old in self._bufs.items():
            buf = np.empty((size, old.shape[1]), dtype)
            buf[: self._n] = old[: self._n]
            self._bufs[dtype] = buf

    def result(self, meta: Mapping[str, Any] | None = None) -> Result:
        """A ``Result`` holding copies of everything recorded so far, in the order of ``sizes``."""
        n = self._n
        columns = {name: (dtype, cols) for dtype, slices in self._groups.items() for name, cols in slices}
        data = {name: self._bufs[columns[name][0]][:n, columns[name][1]].copy() for name in self.sizes}
        return Result(self._t[:n].copy(), data, meta)

    def get_state(self) -> dict[str, Any]:
        return {
            "t": self._t[: self._n].copy(),
            "samples": {str(dtype): buf[: self._n].copy() for dtype, buf in self._bufs.items()},
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        t = np.asarray(state["t"], dtype=float)
        capacity = max(2 * t.size, 1024)
        self._t = np.empty(capacity)
        self._t[: t.size] = t
        for dtype, old in self._bufs.items():
            samples = np.asarray(state["samples"][str(dtype)], dtype=dtype).reshape(t.size, old.shape[1])
            self._bufs[dtype] = np.empty((capacity, old.shape[1]), dtype)
            self._bufs[dtype][: t.size] = samples
        self._n = t.size
