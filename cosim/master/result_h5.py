"""HDF5 files of a ``Result`` (h5py: ``pip install usm-cosim[hdf5]``), for HDFView, MATLAB's ``h5read``,
pandas and h5py users:

* ``/time``: float64, (samples,), attributes ``unit`` = "s", ``description``;
* ``/signals/BLOCK.PORT``: one dataset per signal in recording order (the group tracks creation
  order), (samples, size) of the signal's type (float64, int64, or bool as HDF5's enum), with the
  attributes ``unit`` and ``description`` (FMI's "1" for dimensionless, "" where unknown);
* the root's attribute ``meta``: the result's ``meta`` as JSON.

Every type and value reads back bit for bit (``read_h5``).
"""

from __future__ import annotations

import json
from pathlib import Path

from cosim.errors import CosimError


def _h5py():
    try:
        import h5py
    except ImportError:
        raise CosimError("the HDF5 result format (.h5) needs h5py: pip install 'usm-cosim[hdf5]' (or h5py)") from None
    return h5py


def write_h5(result, path: Path) -> None:
    """Write ``result`` (a ``cosim.master.result.Result``) to the HDF5 file ``path`` (see above)."""
    h5py = _h5py()
    with h5py.File(path, "w") as f:
        f.attrs["meta"] = json.dumps(result.meta, default=str)
        time = f.create_dataset("time", data=result.t)
        time.attrs.update(unit="s", description="time")
        signals = f.create_group("signals", track_order=True)
        for name in result.signals:
            dataset = signals.create_dataset(name, data=result[name])
            dataset.attrs.update(unit=result.unit(name), description=result.description(name))


def read_h5(path: Path, cls):
    """The ``cls`` (``Result``) in the HDF5 file ``path`` written by ``write_h5``."""
    h5py = _h5py()
    try:
        with h5py.File(path, "r") as f:
            meta = json.loads(f.attrs.get("meta", "{}"))
            t = f["time"][()]
            data = {name: dataset[()] for name, dataset in f["signals"].items()}
    except (KeyError, OSError) as exc:
        raise CosimError(f"'{path}' is not a result HDF5 file (/time and /signals/*): {exc}") from exc
    return cls(t, data, meta)
