"""MAT result files (cosim.master.result_mat): the Dymola/OpenModelica layout as scipy.io.loadmat and
DyMat read it, and files of other tools read back (the round trip: tests/test_master_result.py)."""

import numpy as np
import pytest
from scipy.io import loadmat, savemat

from cosim.errors import CosimError
from cosim.master.result import Result
from test_master_result import same_bits, typed_result


def dymat_variables(path):
    """The variables as DyMat (the Modelica Buildings library's copy) reads a Dymola result file:
    loadmat, the character matrices joined column by column, dataInfo's row 1 the column."""
    mat = loadmat(path)
    names = ["".join(chars).rstrip() for chars in zip(*mat["name"])]
    descriptions = ["".join(chars).rstrip() for chars in zip(*mat["description"])]
    values = {}
    for i, name in enumerate(names):
        block, column = mat["dataInfo"][0][i], mat["dataInfo"][1][i]
        data = mat[f"data_{block if block else 2}"]
        values[name] = (descriptions[i], np.sign(column) * data[abs(column) - 1])
    return mat, values


def test_the_file_has_the_dymola_layout_that_modelica_readers_expect(tmp_path):
    res = typed_result()
    path = res.save(tmp_path / "r.mat")
    mat, values = dymat_variables(path)
    assert [line.rstrip() for line in mat["Aclass"]] == ["Atrajectory", "1.1", "", "binTrans"]
    assert list(values) == ["time", "plant.x", "plant.q[0]", "plant.q[1]", "count.n", "flag.on"]
    assert mat["dataInfo"].dtype == np.int32 and mat["dataInfo"].shape == (4, 6)
    assert list(mat["dataInfo"][:, 0]) == [0, 1, 0, -1]  # time: the abscissa
    assert mat["data_2"].shape == (6, 4) and mat["data_1"].tolist() == [[0.0, 0.3]]
    assert values["time"][0] == "Time [s]" and same_bits(values["time"][1], res.t)
    assert values["plant.x"][0] == "position [m]" and same_bits(values["plant.x"][1], res["plant.x"][:, 0])
    assert values["plant.q[1]"][0] == "[rad]"
    assert values["count.n"][0] == "" and values["flag.on"][1].tolist() == [1.0, 0.0, 1.0, 1.0]


def test_a_file_of_another_tool_in_the_normal_layout_with_an_alias_is_read(tmp_path):
    """binNormal (rows, not columns), no cosim_meta, and a negated alias (column -2), as Dymola
    writes for y = -x."""
    t = np.array([0.0, 0.5, 1.0])
    x = np.array([1.0, 2.0, 4.0])
    savemat(
        tmp_path / "dymola.mat",
        {
            "Aclass": np.array(["Atrajectory", "1.1        ", "           ", "binNormal  "]),
            "name": np.array(["Time", "x   ", "y   "]),
            "description": np.array(["Time in [s]", "           ", "           "]),
            "dataInfo": np.array([[0, 1, 0, -1], [2, 2, 0, -1], [2, -2, 0, -1]], dtype=np.int32),
            "data_1": np.array([[0.0], [1.0]]),
            "data_2": np.column_stack([t, x]),
        },
        format="4",
    )
    loaded = Result.load(tmp_path / "dymola.mat")
    assert loaded.signals == ["x", "y"]
    assert same_bits(loaded.t, t) and same_bits(loaded["x"][:, 0], x) and same_bits(loaded["y"][:, 0], -x)


def test_a_mat_file_without_the_layout_is_an_error_naming_it(tmp_path):
    savemat(tmp_path / "other.mat", {"a": np.ones(3)})
    with pytest.raises(CosimError, match="other.mat' is not a result MAT file"):
        Result.load(tmp_path / "other.mat")
