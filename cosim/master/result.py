"""Recorded signals of a run: ``res.t``, ``res["block.port"]``, save/load as NPZ, CSV, MAT or HDF5, plots.

``Recorder`` is what the master writes into at each recorded communication point; ``Result`` is
what the user reads. A signal of size n is stored as an array of shape (len(t), n) of its port's
type (float64, int64 or bool: integer and boolean signals are recorded exactly); in CSV files its
columns are named ``block.port[0]`` ... ``block.port[n-1]`` (just ``block.port`` when n = 1), or
by the element names of its port (``meta["element_names"]``: an FMU's variable names,
``ship.q[1]`` .., ``ship.body.v``). ``res["ship.q[1]"]`` is then that one column (shape (n, 1)).
A CSV file read back groups its columns by the name before ``[i]`` (``ship.q[1]``, ``ship.q[2]``
-> ``ship.q``, keeping the column names as element names): the signals of an FMU's scalar ports
``z[1]``, ``z[3]`` (``z_1_``, ``z_3_`` in the NPZ file) come back as one ``ship.z``.
NPZ files keep every type; CSV files write integers as integers and booleans as 0/1, and loading
one gives int64 columns for those (a real is always written with a '.' or an exponent).

Units and descriptions: ``meta["units"]`` ("block.port" -> unit, "1" dimensionless) and
``meta["descriptions"]``, which ``Simulation`` fills from the output ports (``res.unit(name)``).
NPZ keeps them with the rest of ``meta``; a CSV file gets them in a sidecar ``NAME.units.csv``
(``column,unit,description``, one row per column of the CSV, ``t`` first), which ``load`` reads
when it is there. MAT (the Dymola/OpenModelica result layout) and HDF5 files are written by
``cosim.master.result_mat`` and ``cosim.master.result_h5``, which say what they keep.
"""

from __future__ import annotations

import csv
import io
import fnmatch
import json
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from cosim.errors import CosimError
from cosim.files import atomic_path
from cosim.master.result_columns import column_labels, group_columns
from cosim.master.result_csv import csv_rows

SUFFIXES = (".npz", ".csv", ".mat", ".h5")
"""The result file formats ``save`` writes and ``load`` reads, by file name suffix."""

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

    @property
    def element_names(self) -> dict[str, list[str]]:
        """Signal -> the names of its columns (``block.port[i]`` where the port names none)."""
        named = self.meta.get("element_names", {})
        return {name: list(named.get(name) or column_labels(name, arr.shape[1])) for name, arr in self._data.items()}

    def _element(self, label: str) -> tuple[str, int] | None:
        """(signal, column) of a column named ``label`` by its port's element names."""
        for name, labels in self.meta.get("element_names", {}).items():
            if label in labels and name in self._data:
                return name, labels.index(label)
        return None

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._data:
            return self._data[name]
        element = self._element(name) if isinstance(name, str) else None
        if element is not None:
            return self._data[element[0]][:, element[1] : element[1] + 1]
        raise KeyError(f"no signal '{name}' in this result; recorded: {', '.join(self._data) or 'none'}")

    def __contains__(self, name: object) -> bool:
        return name in self._data or (isinstance(name, str) and self._element(name) is not None)

    def __len__(self) -> int:
        return self.t.size

    def select(self, patterns: Iterable[str]) -> list[str]:
        """The signal names that match any of the glob ``patterns`` (e.g. ``"plant.*"``) or equal
        one; then the element names (``ship.q[1]``) that do, of signals not chosen whole."""
        pats = list(patterns)

        def matches(name: str) -> bool:
            return any(name == p or fnmatch.fnmatchcase(name, p) for p in pats)

        chosen = [s for s in self._data if matches(s)]
        named = self.meta.get("element_names", {})
        return chosen + [label for s in self._data if s not in chosen for label in named.get(s, ()) if matches(label)]

    def unit(self, name: str) -> str:
        """The unit of the signal ``name`` ("" when the result does not say it)."""
        self[name]  # a KeyError naming the recorded signals
        return str((self.meta.get("units") or {}).get(name, ""))

    def description(self, name: str) -> str:
        """The description of the signal ``name`` ("" when there is none)."""
        self[name]
        return str((self.meta.get("descriptions") or {}).get(name, ""))

    def columns(self) -> list[tuple[str, str, int]]:
        """(column label, signal name, index) of every scalar column, as CSV and MAT files name them:
        the port's element names (an FMU's variable names, ``element_names``), else ``block.port``
        for a signal of size 1 and ``block.port[0]`` ... ``block.port[n-1]`` for one of size n."""
        return [(label, name, i) for name, labels in self.element_names.items() for i, label in enumerate(labels)]

    def at(self, name: str, t: float) -> np.ndarray:
        """The sample of ``name`` at the recorded time nearest to ``t`` [s]."""
        return self[name][int(np.argmin(np.abs(self.t - t)))]

    # ----- files -------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write to ``path``; the format follows its suffix (``SUFFIXES``: .npz, .csv, .mat, .h5). The
        file is written atomically (``cosim.files.atomic_path``): complete under its name, or not at
        all; so is a CSV file's units sidecar (removed when this result has no units)."""
        path = Path(path)
        if path.suffix not in SUFFIXES:
            raise CosimError(f"cannot save a result to '{path}': use a {', '.join(SUFFIXES)} file name")
        with atomic_path(path) as tmp:  # a temporary file of the same suffix, renamed onto path
            self._save_to(tmp)
        if path.suffix == ".csv":
            sidecar = units_sidecar(path)
            if self.meta.get("units") or self.meta.get("descriptions"):
                with atomic_path(sidecar) as tmp:
                    self._save_units(tmp)
            else:
                sidecar.unlink(missing_ok=True)  # not another result's units beside this one
        return path

    def _save_to(self, path: str | Path) -> Path:
        """Write to ``path`` itself (not atomically); the format follows its suffix."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".npz":
            arrays = {f"signal:{name}": arr for name, arr in self._data.items()}
            np.savez(path, t=self.t, __meta__=np.array(json.dumps(self.meta, default=str)), **arrays)
        elif path.suffix == ".csv":
            header = io.StringIO(newline="")
            csv.writer(header).writerow(["t"] + [label for label, _, _ in self.columns()])
            blocks = [self.t[:, None]] + [
                arr.astype(np.int8) if arr.dtype == bool else arr for arr in self._data.values()
            ]
            with path.open("wb") as f:
                f.write(header.getvalue().encode())
                f.write(csv_rows(blocks))
        elif path.suffix == ".mat":
            from cosim.master.result_mat import write_mat

            write_mat(self, path)
        elif path.suffix == ".h5":
            from cosim.master.result_h5 import write_h5

            write_h5(self, path)
        else:
            raise CosimError(f"cannot save a result to '{path}': use a {', '.join(SUFFIXES)} file name")
        return path

    def _save_units(self, path: Path) -> None:
        """The units sidecar of a CSV file: ``column,unit,description``, ``t`` [s] first."""
        rows = [("t", "s", "time")] + [
            (label, self.unit(name), self.description(name)) for label, name, _ in self.columns()
        ]
        with path.open("w", newline="", encoding="utf-8") as f:
            csv.writer(f).writerows([("column", "unit", "description"), *rows])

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
        if path.suffix == ".mat":
            from cosim.master.result_mat import read_mat

            return read_mat(path, cls)
        if path.suffix == ".h5":
            from cosim.master.result_h5 import read_h5

            return read_h5(path, cls)
        raise CosimError(f"cannot load a result from '{path}': use a {', '.join(SUFFIXES)} file")

    # ----- plots -------------------------------------------------------------------------
    def plot(
        self,
        names: Iterable[str] | None = None,
        *,
        ax=None,
        title: str | None = None,
        by: str = "unit",
        max_curves: int | None = None,
    ):
        """Plot the signals ``names`` (glob patterns; default all) against time; returns the figure.
        Without ``ax``: on stacked axes, the curves grouped ``by`` "unit" or "block", at most
        ``max_curves`` (6) on one axes, legends outside (``cosim.master.result_plot``); with ``ax``:
        every curve on that axes."""
        from cosim.master.result_plot import MAX_CURVES, plot_result

        chosen = self.signals if names is None else self.select(names)
        if names is not None and not chosen:
            raise KeyError(f"no signal matches {list(names)}; recorded: {', '.join(self._data)}")
        if ax is None:
            return plot_result(self, chosen, by=by, max_curves=max_curves or MAX_CURVES, title=title)
        labels = self.element_names
        for name in chosen:
            arr = self[name]
            for i in range(arr.shape[1]):
                ax.plot(self.t, arr[:, i], label=labels[name][i] if name in labels else name)
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        if title:
            ax.set_title(title)
        return ax.figure


def units_sidecar(path: Path) -> Path:
    """The units sidecar of the CSV file ``path``: ``result.csv`` -> ``result.units.csv``."""
    return path.with_name(path.stem + ".units.csv")


def _read_units(path: Path, first_labels: Mapping[str, str]) -> dict[str, Any]:
    """``meta`` entries ``units`` and ``descriptions`` from the sidecar of the CSV file ``path`` (none
    without one), for the signals of ``first_labels`` (signal -> the label of its first column); a
    sidecar that does not name the CSV's columns is an error naming both files."""
    sidecar = units_sidecar(path)
    if not sidecar.is_file():
        return {}
    with sidecar.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    by_column = {row[0]: row[1:3] for row in rows[1:] if len(row) >= 3}
    units, descriptions = {}, {}
    for name, label in first_labels.items():
        if label not in by_column:
            raise CosimError(f"units sidecar '{sidecar}' has no row for column '{label}' of '{path}'")
        units[name], description = by_column[label]
        if description:
            descriptions[name] = description
    return {"units": units, **({"descriptions": descriptions} if descriptions else {})}


def _load_csv(path: Path, cls) -> Result:
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        rows = list(reader)
    if not header or header[0] != "t":
        raise CosimError(f"'{path}' is not a result CSV: its first column must be 't'")
    text = np.array(rows, dtype=str).reshape(len(rows), len(header))
    groups = {name: [col + 1 for col in cols] for name, cols in group_columns(header[1:]).items()}
    data, named = {}, {}
    for name, cols in groups.items():
        cells = text[:, cols]
        integral = cells.size > 0 and all(_INTEGER.match(cell) for cell in cells.reshape(-1))
        data[name] = cells.astype(np.int64 if integral else float)
        labels = [header[col] for col in cols]
        if labels != column_labels(name, len(cols)):  # an FMU's element names (ship.q[1] ..)
            named[name] = labels
    first_labels = {name: header[cols[0]] for name, cols in groups.items()}
    meta = {**_read_units(path, first_labels), **({"element_names": named} if named else {})}
    return cls(text[:, 0].astype(float), data, meta)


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

    def float_columns(self) -> list[tuple[str, slice]] | None:
        """Every recorded signal with its columns of the samples ``reserve`` gives, when all of them
        are float64 (None otherwise: the compiled run loop then records nothing itself)."""
        if set(self._groups) - {np.dtype(np.float64)}:
            return None
        return list(self._groups.get(np.dtype(np.float64), []))

    def reserve(self, rows: int) -> tuple[np.ndarray, np.ndarray]:
        """Room for ``rows`` more samples: (times, float64 samples), views of the buffers from the
        next sample on, for code that writes samples itself and then calls ``commit``."""
        while self._n + rows > self._t.size:
            self._grow()
        samples = self._bufs.get(np.dtype(np.float64))
        if samples is None:
            samples = np.empty((self._t.size, 0))
        return self._t[self._n :], samples[self._n :]

    def commit(self, rows: int) -> None:
        """Count the ``rows`` samples written into the views of ``reserve`` as recorded."""
        self._n += rows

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
