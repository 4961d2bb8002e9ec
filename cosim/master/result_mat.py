"""MAT files of a ``Result`` in the layout of Dymola's and OpenModelica's result files, which their
plotting, DyMat, ModelicaRes and ``scipy.io.loadmat`` read.

The file is a MATLAB v4 file (as Dymola and OpenModelica write) of these variables, "binTrans":

* ``Aclass``: the four lines ``Atrajectory``, ``1.1``, ``""``, ``binTrans``;
* ``name``, ``description``: character matrices with one variable per *column* (blank-padded):
  ``time`` first, then one column of each signal as ``Result.columns`` labels it (``block.port``,
  ``block.port[0]`` ..., indices from 0 as in the CSV file). A description ends in ``[unit]`` as
  Dymola writes it (no brackets for a dimensionless "1" or an unknown unit);
* ``dataInfo``: int32, 4 x variables: (matrix, column, 0, -1); time is column 1 of matrix 0, the
  abscissa; each signal its column (from 2) of matrix 2;
* ``data_1``: the time row at the start and end (1 x 2, transposed): there are no parameters;
* ``data_2``: float64, (1 + columns) x samples: time in the first row, then each column;
* ``cosim_meta``: one line of JSON with the result's ``meta`` and the numpy type of each integer or
  boolean signal, which other readers ignore; ``read_mat`` makes those signals int64 / bool again.

Floats come back bit for bit; integers exactly while |value| <= 2**53 (data_2 holds doubles).
``read_mat`` reads the data_2 variables of other tools' files too (binTrans or binNormal; a negative
column is a negated alias, as Dymola writes them), not their data_1 parameters.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cosim.errors import CosimError
from cosim.master.result_columns import group_columns

ACLASS = ("Atrajectory", "1.1", "", "binTrans")


def _char_columns(strings: list[str]) -> np.ndarray:
    """A character matrix holding ``strings`` as columns, blank-padded (binTrans)."""
    width = max(1, max(len(s) for s in strings))
    padded = [s.ljust(width) for s in strings]
    return np.array(["".join(chars) for chars in zip(*padded)])  # row j: the j-th character of each


def _described(description: str, unit: str) -> str:
    return f"{description} [{unit}]".strip() if unit not in ("", "1") else description


def write_mat(result, path: Path) -> None:
    """Write ``result`` (a ``cosim.master.result.Result``) to the MAT file ``path`` (see above)."""
    from scipy.io import savemat

    columns = result.columns()
    names = ["time"] + [label for label, _, _ in columns]
    descriptions = ["Time [s]"] + [_described(result.description(n), result.unit(n)) for _, n, _ in columns]
    info = np.zeros((4, len(names)), dtype=np.int32)
    info[:, 0] = (0, 1, 0, -1)
    for position in range(1, len(names)):
        info[:, position] = (2, position + 1, 0, -1)
    t = result.t
    data = np.empty((len(names), t.size))
    data[0] = t
    for position, (_, name, i) in enumerate(columns, start=1):
        data[position] = result[name][:, i]
    span = np.array([[t[0], t[-1]]]) if t.size else np.zeros((1, 2))
    types = {name: str(result[name].dtype) for name in result.signals if result[name].dtype.kind in "biu"}
    extra = json.dumps({"meta": result.meta, "types": types}, default=str)
    variables = {
        "Aclass": np.array([line.ljust(11) for line in ACLASS]),
        "name": _char_columns(names),
        "description": _char_columns(descriptions),
        "dataInfo": info,
        "data_1": span,
        "data_2": data,
        "cosim_meta": np.array([extra]),
    }
    with path.open("wb") as f:
        savemat(f, variables, format="4")


def _strings(matrix: np.ndarray, transposed: bool) -> list[str]:
    """The strings of a character matrix, one per column (``transposed``) or per row."""
    chars = np.asarray(matrix)
    rows = chars.T if transposed else chars
    return ["".join(row).rstrip() for row in rows]


def read_mat(path: Path, cls):
    """The ``cls`` (``Result``) in the MAT file ``path``: its data_2 variables as signals."""
    from scipy.io import loadmat

    try:
        mat = loadmat(path, chars_as_strings=False)
        aclass = _strings(mat["Aclass"], False)
        transposed = aclass[3] == "binTrans"
        names = _strings(mat["name"], transposed)
        info = np.asarray(mat["dataInfo"]) if transposed else np.asarray(mat["dataInfo"]).T
        data = np.asarray(mat["data_2"], dtype=float)
    except (KeyError, IndexError, ValueError, OSError) as exc:
        raise CosimError(
            f"'{path}' is not a result MAT file (Dymola layout: Aclass, name, dataInfo, data_2): {exc}"
        ) from exc
    data = data if transposed else data.T
    extra = json.loads("".join(mat["cosim_meta"].reshape(-1))) if "cosim_meta" in mat else {}
    time, labels, rows = None, [], []
    for name, (matrix, column) in zip(names, info[:2].T):
        if matrix == 0 or (matrix == 2 and abs(column) == 1):
            time = time if time is not None else data[abs(column) - 1]
        elif matrix == 2:
            labels.append(name)
            rows.append(np.sign(column) * data[abs(column) - 1])
    if time is None:
        raise CosimError(f"'{path}' has no time variable (dataInfo column 1)")
    types = extra.get("types", {})
    signals = {
        name: np.array([rows[p] for p in positions]).T.astype(types.get(name, float))
        for name, positions in group_columns(labels).items()
    }
    return cls(time, signals, extra.get("meta"))
