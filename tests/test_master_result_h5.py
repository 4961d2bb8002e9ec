"""HDF5 result files (cosim.master.result_h5): the layout h5py users read, units and descriptions as
attributes (the round trip: tests/test_master_result.py)."""

import sys

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.master.result import Result
from test_master_result import same_bits, typed_result

h5py = pytest.importorskip("h5py")


def test_layout_with_units_and_descriptions_as_attributes(tmp_path):
    res = typed_result()
    path = res.save(tmp_path / "r.h5")
    with h5py.File(path, "r") as f:
        assert list(f["signals"]) == res.signals  # in recording order, not alphabetical
        assert f["time"].attrs["unit"] == "s" and same_bits(f["time"][()], res.t)
        q = f["signals"]["plant.q"]
        assert q.shape == (4, 2) and q.attrs["unit"] == "rad" and q.attrs["description"] == ""
        assert f["signals"]["plant.x"].attrs["description"] == "position"
        assert f["signals"]["flag.on"].dtype == bool and f["signals"]["count.n"].dtype == np.int64


def test_a_foreign_hdf5_file_is_an_error_naming_it(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = np.ones(3)
    with pytest.raises(CosimError, match="other.h5' is not a result HDF5 file"):
        Result.load(tmp_path / "other.h5")


def test_without_h5py_the_error_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "h5py", None)  # import h5py raises ImportError
    with pytest.raises(CosimError, match=r"needs h5py: pip install 'usm-cosim\[hdf5\]'"):
        typed_result().save(tmp_path / "r.h5")
    assert not (tmp_path / "r.h5").exists()
