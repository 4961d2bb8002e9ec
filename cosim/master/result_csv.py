"""The rows of a result CSV file: numbers as the shortest decimal that reads back to the same bits.

``csv_rows(blocks)`` formats 2-D arrays side by side (the time column, then each signal's columns)
into the lines ``csv.writer`` would write for them (comma-separated, CRLF-terminated, nothing to
quote), but with orjson's number formatting instead of ``repr``: each float the shortest decimal
string that parses back to it (``0.1``, ``-0.0``, ``2.5e+17``, ``1e-7`` where repr writes
``1e-07``, ``0.00001`` where repr writes ``1e-05``), integers as integers, NaN and infinities as
``nan``, ``inf`` and ``-inf`` (repr's, which every CSV reader of Python, numpy, pandas and MATLAB
takes; orjson would write JSON's ``null``). About 10x cheaper than ``repr`` cell by cell: 0.03 s
instead of 0.3 s for a 200 s path-following run (4001 rows of 78 columns), most of what a sweep's
run spends besides stepping.
"""

from __future__ import annotations

from itertools import groupby
from typing import Sequence

import numpy as np
import orjson

ROW_END = b"\r\n"
"""The line terminator ``csv.writer`` writes (its default dialect's)."""


def csv_rows(blocks: Sequence[np.ndarray]) -> bytes:
    """The CSV lines of the 2-D arrays ``blocks`` (each (rows, columns), as many rows each, of
    floats or integers) side by side: see the module docstring."""
    blocks = [block for block in blocks if block.shape[1] > 0]
    if not blocks or blocks[0].shape[0] == 0:
        return b""
    # columns of one kind (float, signed, unsigned: hstack would make floats of int64 beside uint64)
    # next to each other are formatted in one call
    runs = [np.hstack(list(run)) for _, run in groupby(blocks, key=lambda block: block.dtype.kind)]
    texts = [_rows(run) for run in runs]
    lines = texts[0] if len(texts) == 1 else [b",".join(cells) for cells in zip(*texts)]
    for row in _not_finite_rows(runs):  # written null by orjson: repr's nan, inf, -inf instead
        lines[row] = ",".join(repr(value) for run in runs for value in run[row].tolist()).encode()
    return ROW_END.join(lines) + ROW_END


def _rows(block: np.ndarray) -> list[bytes]:
    """Each row of ``block`` as its comma-separated numbers."""
    text = orjson.dumps(np.ascontiguousarray(block), option=orjson.OPT_SERIALIZE_NUMPY)
    return text[2:-2].split(b"],[")  # [[a,b],[c,d]]


def _not_finite_rows(runs: list[np.ndarray]) -> np.ndarray:
    """The indices of the rows with a NaN or an infinity in any of the float ``runs``."""
    bad = np.zeros(runs[0].shape[0], dtype=bool)
    for run in runs:
        if run.dtype.kind == "f":
            bad |= ~np.isfinite(run).all(axis=1)
    return np.flatnonzero(bad)
