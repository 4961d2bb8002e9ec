"""Inputs and events from files (``cosim.runs.input_file``, ``events``, ``event_schedule``,
``run_inputs``): ``--input FILE.csv``, ``--start``, ``--scenario-events`` and a TOML scenario's
``start`` and ``[[events]]``, on diagram files and on OSP systems of the C test FMUs.

Runs driven by files are compared bit for bit with the same diagram driven by Python blocks
(``TimeSeries``) or by ``Simulation.run`` calls with ``set_parameter`` between them: the step and
the table times are binary fractions, so that both see the very same times. The libcosim scenario
is compared with libcosimpy 0.0.6 running the same file (``CosimExecution.load_scenario``), bit for
bit: ``gainlag`` has no direct feedthrough (tests/test_ssp_osp.py says why that matters).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.library import TableInput
from cosim.master.result import Result
from cosim.runs.runner import run_file

STEP = 2.0**-6
TIMES = [0.0, 0.25, 0.5, 0.75, 1.0]
RATE = [0.0, 1.0, 2.0, -1.0, 0.5]  # plant.u: linear
MODE = [0.0, 3.0, 1.0, 1.0, 2.0]  # mode.u (real) held: column mode.u:hold
COUNT = [0, 3, -2, 7, 7]  # count.u (integer): held

DIAGRAM = f'''
from pathlib import Path

from cosim import Diagram
from cosim.library import Gain, Identity, Integrator, TimeSeries
from cosim.runs.scenarios import TomlScenarios
from cosim.runs.schema import Field
from cosim.runs.study import Study

TIMES = {TIMES!r}


def build(python_sources: bool = False, gain: float = 2.0):
    d = Diagram("plant")
    d.add(Integrator("plant", 0.0))
    d.add(Gain("g", gain))
    d.add(Identity("mode", 1))
    d.connect("plant.y", "g.u")
    if not python_sources:  # an integer input, for files only (a TimeSeries is real)
        d.add(Identity("count", 1, type="integer"))
    else:
        d.add(TimeSeries("rate", TIMES, {RATE!r}))
        d.add(TimeSeries("held", TIMES, {MODE!r}, interpolation="hold"))
        d.connect("rate.y", "plant.u")
        d.connect("held.y", "mode.u")
    return d


STUDY = Study(
    build=build,
    simulation={{"t_end": 1.5, "step": {STEP!r}}},
    scenarios=TomlScenarios(
        Path(__file__).parent / "scenarios",
        {{"python_sources": Field(bool), "gain": Field(float)}},
    ),
    source=__file__,
)
'''


@pytest.fixture
def diagram(tmp_path) -> Path:
    path = tmp_path / "plant.py"
    path.write_text(DIAGRAM)
    (tmp_path / "scenarios").mkdir()
    return path


def write_csv(path: Path, header: list[str], columns: list[list[float]]) -> Path:
    rows = [",".join(header)] + [",".join(repr(c[i]) for c in columns) for i in range(len(columns[0]))]
    path.write_text("\n".join(rows) + "\n")
    return path


def assert_same(a: Result, b: Result, names) -> None:
    for name in names:
        assert np.array_equal(a[name], b[name]), name
    assert np.array_equal(a.t, b.t)


# ----- the source block ---------------------------------------------------------------------------
def test_table_input_interpolates_holds_jumps_and_holds_its_end_values():
    block = TableInput(
        "table", [0.0, 1.0, 1.0, 2.0], [[0, 0], [1, 3], [5, 4], [5, 7]], ["a", "b"], types={"b": "integer"}
    )
    at = {t: block.compute_outputs(t, {}) for t in (-1.0, 0.5, 1.0 - 1e-12, 1.0, 1.5, 2.0, 3.0)}
    assert [at[t]["a"][0] for t in at] == [0.0, 0.5, 5.0, 5.0, 5.0, 5.0, 5.0]  # a jump at 1: the later row
    assert [at[t]["b"][0] for t in at] == [0, 0, 4, 4, 4, 7, 7] and at[2.0]["b"].dtype == np.int64
    with pytest.raises(CosimError, match="output 'b' is integer and needs whole numbers"):
        TableInput("t", [0.0], [[0.0, 0.5]], ["a", "b"], types={"b": "integer"})
    with pytest.raises(CosimError, match="non-decreasing"):
        TableInput("t", [1.0, 0.0], [[0.0], [1.0]], ["a"])


# ----- CSV inputs on a diagram ----------------------------------------------------------------------
def test_a_csv_file_drives_a_diagram_as_python_blocks_do_bit_for_bit(diagram, tmp_path):
    """Linear for the real input, hold for the :hold column and the integer one, the end values
    held after the file's last time (1 s of 1.5 s)."""
    csv = write_csv(tmp_path / "in.csv", ["time", "plant.u", "mode.u:hold", "count.u"], [TIMES, RATE, MODE, COUNT])
    ours, _ = run_file(diagram, inputs=csv, out=tmp_path / "csv")
    python, _ = run_file(diagram, overrides={"python_sources": True}, out=tmp_path / "python")
    assert_same(ours, python, ["plant.y", "g.y", "mode.y"])
    rows = np.searchsorted(TIMES, ours.t, side="right") - 1  # hold: the last row at or before t
    assert np.array_equal(ours["count.y"][:, 0], np.array(COUNT)[rows])
    config = json.loads((tmp_path / "csv" / "summary.json").read_text())["config"]
    assert config["input"]["path"] == str(csv.resolve()) and len(config["input"]["sha256"]) == 64
    header = (tmp_path / "csv" / "result.csv").read_text().splitlines()[0].split(",")
    assert {"input.plant.u", "input.mode.u", "input.count.u"} <= set(header)


def test_bad_input_files_are_errors_naming_file_row_and_column(diagram, tmp_path):
    cases = {
        "time,plant.u\n0,1\n0.5,x\n": "row 3, column 'plant.u': 'x' is not a number",
        "time,plant.u\n0,1\n0.5,1,2\n": "row 3: 3 values for 2 columns",
        "time,plant.u\n0.5,1\n0,1\n": "row 3: time 0.0 s is before the row above's",
        "t,plant.u\n0,1\n": "the first column must be 'time' [s], not 't'",
        "time,plant.u,plant.u\n0,1,1\n": "column 'plant.u' is given twice (columns 2 and 3)",
        "time,g.u\n0,1\n": "column 'g.u': input g.u is connected (to plant.y); a file feeds unconnected inputs only",
        "time,plant.v\n0,1\n": "column 'plant.v' names no input (the inputs it can feed: plant.u, mode.u, count.u)",
        "time,nothing.u\n0,1\n": "column 'nothing.u': 'nothing.u' names no block of the diagram",
        "time,count.u\n0,1.5\n": "row 2, column 'count.u': 1.5 does not fit: input count.u is integer",
        "time,plant.u\n0,inf\n": "row 2, column 'plant.u': 'inf' is not a finite number",
        "time\n": "needs a header row and at least one row of values",
    }
    for i, (text, message) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.csv"
        path.write_text(text)
        with pytest.raises(CosimError) as info:
            run_file(diagram, inputs=path, out=tmp_path / "o")
        assert f"input file '{path}'" in str(info.value) and message in str(info.value), (text, str(info.value))
    with pytest.raises(CosimError, match="input file 'missing.csv' \\(--input\\) does not exist"):
        run_file(diagram, inputs="missing.csv")
    with pytest.raises(CosimError, match="is a scenario of events: give it with --scenario-events"):
        run_file(diagram, inputs="events.json")
