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
import os
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.core.clock import rows_reached, time_reached
from cosim.errors import CosimError, Interrupted
from cosim.library import TableInput
from cosim.master.result import Result
from cosim.master.simulation import Simulation
from cosim.runs.runner import resume_run, run_file

STEP = 2.0**-6
TIMES = [0.0, 0.25, 0.5, 0.75, 1.0]
RATE = [0.0, 1.0, 2.0, -1.0, 0.5]  # plant.u: linear
MODE = [0.0, 3.0, 1.0, 1.0, 2.0]  # mode.u (real) held: column mode.u:hold
COUNT = [0, 3, -2, 7, 7]  # count.u (integer): held

DIAGRAM = f"""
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
    d.add(Identity("vec", 2))
    d.connect("plant.y", "g.u")
    if not python_sources:  # an integer input, for files only (a TimeSeries is real)
        d.add(Identity("count", 1, type="integer"))
    else:
        d.add(TimeSeries("pair", TIMES, [list(row) for row in zip({RATE!r}, {MODE!r})]))
        d.connect("pair.y", "vec.u")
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
"""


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


def test_rows_reached_counts_the_times_that_time_reached_counts():
    """The two binary searches against ``time_reached`` of each time, on random tables and on
    times within the grid's rounding of a row's (above, below, beyond it)."""
    rng = np.random.default_rng(1)
    for _ in range(300):
        times = np.sort(np.concatenate([rng.uniform(-5.0, 1e4, 20), rng.choice([0.0, 1.0, 3.0, 1e4], 5)]))
        t = float(rng.choice(times)) * (1 + rng.choice([0.0, 1e-10, -1e-10, 1e-8, -1e-8]))
        t += float(rng.choice([0.0, 1e-10, -1e-10]))
        assert rows_reached(times, t) == sum(time_reached(t, ti) for ti in times), (times, t)
    assert rows_reached(np.array([]), 1.0) == 0


# ----- CSV inputs on a diagram ----------------------------------------------------------------------
def test_a_csv_file_drives_a_diagram_as_python_blocks_do_bit_for_bit(diagram, tmp_path):
    """Linear for the real input, hold for the :hold column and the integer one, the end values
    held after the file's last time (1 s of 1.5 s)."""
    csv = write_csv(
        tmp_path / "in.csv",
        ["time", "plant.u", "mode.u:hold", "count.u", "vec.u[0]", "vec.u[1]"],
        [TIMES, RATE, MODE, COUNT, RATE, MODE],
    )
    ours, _ = run_file(diagram, inputs=csv, out=tmp_path / "csv")
    python, _ = run_file(diagram, overrides={"python_sources": True}, out=tmp_path / "python")
    assert_same(ours, python, ["plant.y", "g.y", "mode.y", "vec.y"])  # vec.u element by element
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
        "time,plant.v\n0,1\n": "column 'plant.v' names no input (the inputs it can feed: plant.u, mode.u, vec.u[0],",
        "time,vec.u\n0,1\n": "'vec.u' is the input 'vec.u' of 2 elements: name one ('vec.u[0]' .. '[1]'",
        "time,vec.u[2]\n0,1\n": "'vec.u[2]': element 2 is out of range (input 'vec.u' has 2 element(s), numbered",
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


# ----- start values and events of a TOML scenario ------------------------------------------------
SCENARIO = """
description = "the gain steps to 3 at 0.5 s and to 5 at 1 s; mode.u is set to 4 at 0.25 s"
gain = 2.0
start = {"plant.u" = 1.0, "mode.u" = -1.0, "count.u" = 5, "vec.u[1]" = 2.0}

[[events]]
time = 0.25
set = {"mode.u" = 4.0}

[[events]]
time = 0.5
set = {"g.gain" = 3.0}

[[events]]
time = 1.0
set = {"g.gain" = 5.0}
"""


def by_hand(diagram_file: Path, t_end: float) -> Result:
    """The scenario of ``SCENARIO`` done by hand: start values as input defaults, mode.u from a
    TimeSeries, the gain changed between two ``Simulation.run`` calls."""
    from cosim.library import TimeSeries
    from cosim.runs.diagram_file import load_study

    d = load_study(diagram_file).build_diagram({"gain": 2.0})
    for block, value in (("plant", 1.0), ("count", 5), ("vec", [0.0, 2.0])):
        d.blocks[block].set_input_default("u", value)
    d.add(TimeSeries("mode_u", [0.0, 0.25], [-1.0, 4.0], interpolation="hold"))
    d.connect("mode_u.y", "mode.u")
    simulation = Simulation(d, STEP)
    try:
        simulation.run(0.5)
        d.blocks["g"].set_parameter("gain", 3.0)
        simulation.run(1.0)
        d.blocks["g"].set_parameter("gain", 5.0)
        return simulation.run(t_end)
    finally:
        simulation.terminate()


def test_toml_start_values_and_events_run_as_set_parameter_between_runs_bit_for_bit(diagram, tmp_path):
    (tmp_path / "scenarios" / "steps.toml").write_text(SCENARIO)
    ours, _ = run_file(diagram, scenario="steps", out=tmp_path / "toml")
    assert_same(ours, by_hand(diagram, 1.5), ["plant.y", "g.y", "mode.y", "count.y", "vec.y"])
    assert ours["g.y"][np.searchsorted(ours.t, 0.5), 0] == 2.0 * ours["plant.y"][np.searchsorted(ours.t, 0.5), 0]
    config = json.loads((tmp_path / "toml" / "summary.json").read_text())["config"]
    assert config["starts"] == {"plant.u": 1.0, "mode.u": -1.0, "count.u": 5, "vec.u[1]": 2.0}
    assert len(config["events"]) == 3
    # --start over the scenario's start value: the same run with plant.u = 2
    other, _ = run_file(diagram, scenario="steps", starts={"plant.u": 2.0})
    assert np.array_equal(other["plant.y"][:, 0], 2.0 * ours["plant.y"][:, 0])


def test_a_run_interrupted_between_two_events_resumes_bit_for_bit(diagram, tmp_path):
    """The SIGINT comes at 0.75 s, after the event at 0.5 s and before the one at 1 s: the
    resumed run applies the first again once it has restored the checkpoint, and then the second."""
    (tmp_path / "scenarios" / "steps.toml").write_text(SCENARIO)
    whole, _ = run_file(diagram, scenario="steps", out=tmp_path / "whole")

    def interrupt(t, t_end):
        if t >= 0.75:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted) as info:
        run_file(diagram, scenario="steps", out=tmp_path / "cut", progress=interrupt, handle_signals=True)
    assert 0.75 <= info.value.summary["t_reached"] < 1.0
    resumed, summary = resume_run(tmp_path / "cut")
    assert summary["status"] == "completed" and summary["resumed_from"] == info.value.summary["t_reached"]
    assert_same(resumed, whole, whole.signals)


ALL_STARTS = {"plant.u": 0.0, "mode.u": 0.0, "count.u": 0, "vec.u[0]": 0.0, "vec.u[1]": 0.0}


def test_bad_events_and_start_values_are_errors_naming_them(diagram, tmp_path):
    cases = {
        'time = 0.3\nset = {"g.gain" = 3.0}': "[[events]] 1, 'g.gain': time 0.3 s is not a communication point "
        "(t0 = 0.0 s, step 0.015625 s); the nearest are 0.296875 s and 0.3125 s",
        'time = -1.0\nset = {"g.gain" = 3.0}': "time -1.0 s is before the run's start t0 = 0.0 s",
        'time = 0.5\nset = {"g.nothing" = 3.0}': "'g.nothing': block 'g' has no input or parameter 'nothing'",
        'time = 0.5\nset = {"g.u" = 3.0}': "input g.u is connected (to plant.y); events set unconnected inputs only",
        'time = 0.5\nset = {"mode.u" = "fast"}': "input mode.u takes a number, got 'fast'",
        'time = 0.5\nset = {"count.u" = 2.5}': "'count.u': input count.u is integer, got 2.5",
        'time = 0.5\nset = {"mode.size" = 2}': "parameter 'size' of block 'mode' fixes the block's ports",
        "time = 0.5\nvalue = 1": "unknown key(s) value (an event has time and set)",
        "time = 0.5\nset = {}": 'set must be a table of "block.name" = value',
        'time = 0.5\nset = {"g.gain" = "x"}': "'g.gain', at t = 0.5 s: ",
    }
    for i, (event, message) in enumerate(cases.items()):
        (tmp_path / "scenarios" / f"bad{i}.toml").write_text(f'description = "bad"\n[[events]]\n{event}\n')
        with pytest.raises(CosimError) as info:
            run_file(diagram, scenario=f"bad{i}", out=tmp_path / "o", starts=ALL_STARTS)
        assert "[[events]] 1" in str(info.value) and message in str(info.value), (event, str(info.value))
    for starts, message in (
        ({"g.u": 1.0}, "start value 'g.u': input g.u is connected (to plant.y)"),
        ({"g.gain": 1.0}, "start value 'g.gain' names no input (a start value is an input's; parameters are set"),
        ({"count.u": 1.5}, "start value 'count.u': block 'count' input 'u': 1.5 is not integer exactly"),
    ):
        with pytest.raises(CosimError, match=re_escape(message)):
            run_file(diagram, starts=starts)


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


# ----- OSP systems of the C test FMUs --------------------------------------------------------------
OSP = """<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>{step}</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="a" source="gainlag.fmu"/>
    <Simulator name="b" source="gainlag.fmu"/>
  </Simulators>
  <Connections>
    <VariableConnection><Variable simulator="a" name="y"/><Variable simulator="b" name="u"/></VariableConnection>
  </Connections>
</OspSystemStructure>
"""
N_STEPS = 96


@pytest.fixture
def system(tmp_path, c_fmu) -> Path:
    """Two gainlag FMUs (FMI 2.0), a.y -> b.u; a.u unconnected."""
    shutil.copy(c_fmu("gainlag", "2.0"), tmp_path / "gainlag.fmu")
    path = tmp_path / "OspSystemStructure.xml"
    path.write_text(OSP.format(step=STEP))
    return path


def test_a_csv_file_drives_an_osp_system_as_a_python_block_does_bit_for_bit(system, tmp_path):
    from cosim.library import TimeSeries
    from cosim.ssp.read import read_system

    csv = write_csv(tmp_path / "in.csv", ["time", "a.u"], [TIMES, RATE])
    ours, _ = run_file(system, inputs=csv, t_end=N_STEPS * STEP, out=tmp_path / "csv")
    built = read_system(system)
    built.diagram.add(TimeSeries("rate", TIMES, RATE))
    built.diagram.connect("rate.y", "a.u")
    simulation = Simulation(built.diagram, **built.simulation)
    try:
        python = simulation.run(N_STEPS * STEP)
    finally:
        simulation.terminate()
    assert_same(ours, python, ["a.y", "b.y"])
    started, _ = run_file(system, starts={"a.u": 2.0}, t_end=N_STEPS * STEP)  # as a system file's start value
    by_set, _ = run_file(system, overrides={"a.u": 2.0}, t_end=N_STEPS * STEP)
    assert_same(started, by_set, ["a.y", "b.y"])
    assert started["a.y"][-1, 0] > 1.5  # towards K u = 2
    bad = write_csv(tmp_path / "bad.csv", ["time", "b.u"], [TIMES, RATE])
    with pytest.raises(CosimError, match=re_escape("column 'b.u': input b.u is connected (to a.y)")):
        run_file(system, inputs=bad, t_end=1.0)


SCENARIO_EVENTS = {
    "description": "a.u up and back, a.K overridden, b.K biased; reset at the scenario's end",
    "defaults": {"action": "override"},
    "events": [
        {"time": 0.25, "model": "a", "variable": "u", "value": 2.0},
        {"time": 0.5, "model": "a", "variable": "u", "action": "reset"},
        {"time": 0.75, "model": "a", "variable": "K", "value": 3.0},
        {"time": 0.8125, "model": "b", "variable": "K", "action": "bias", "value": 0.5},
    ],
    "end": 1.25,
}


def libcosim_run(system: Path, scenario: Path) -> dict[str, np.ndarray]:
    """a.y and b.y after each of N_STEPS steps, from libcosim running ``scenario``
    (``CosimExecution.load_scenario`` with a scenario manager)."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_osp_config_file(str(system))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    manager = CosimManipulator.create_scenario_manager()
    execution.add_manipulator(manager)
    assert execution.load_scenario(manager, str(scenario))
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    rows: dict[str, list[float]] = {"a.y": [], "b.y": []}
    for _ in range(N_STEPS):
        assert execution.step(1)
        for name in rows:
            simulator = index[name[0]]
            reference = {v.name.decode(): v.reference for v in execution.slave_variables(simulator)}["y"]
            rows[name] += observer.last_real_values(simulator, [reference])
    return {name: np.array(values) for name, values in rows.items()}


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_a_libcosim_scenario_runs_as_libcosim_runs_it_bit_for_bit(system, tmp_path, suffix):
    """Override, reset and bias of an input and of tunable parameters, and the reset of all at the
    scenario's end, 1.25 s (within the 1.5 s run); libcosim reads the YAML file as well."""
    import yaml

    scenario = tmp_path / f"scenario{suffix}"
    scenario.write_text(json.dumps(SCENARIO_EVENTS) if suffix == ".json" else yaml.safe_dump(SCENARIO_EVENTS))
    ours, _ = run_file(system, scenario_events=scenario, t_end=N_STEPS * STEP, out=tmp_path / "ours")
    theirs = libcosim_run(system, scenario)
    for name in ("a.y", "b.y"):
        assert np.array_equal(ours[name][1:, 0], theirs[name]), name
    k_changed = np.searchsorted(ours.t, 0.75)  # the gain's event changes the slope after its step
    assert not np.allclose(np.diff(ours["a.y"][k_changed - 2 : k_changed + 2, 0], 2), 0)


def test_bad_scenario_event_files_are_errors_naming_file_event_and_key(system, tmp_path):
    def event(**entry):
        return {"events": [{"time": 0.5, "model": "a", "variable": "K", "action": "override", "value": 2.0, **entry}]}

    cases = {
        "{": "not valid JSON",
        json.dumps([1]): "needs a list 'events' at the top",
        json.dumps(event(when=1)): "event 1: unknown key(s) when (known: time, model, variable, action, value)",
        json.dumps(event(action="scale")): "event 1: action 'scale' is none of override, bias, reset",
        json.dumps({"events": [{"time": 0.5, "model": "a", "value": 1}]}): "event 1: no variable, action, neither",
        json.dumps(event(time="soon")): "event 1: time must be a finite number of seconds, got 'soon'",
        json.dumps(event(model="c")): "event 1 (c.K): 'c.K' names no block of the diagram",
        json.dumps(event(variable="T")): "event 1 (a.T): parameter 'T' of block 'a' is fixed: only tunable",
        json.dumps(event(variable="y")): "event 1 (a.y): 'a.y' is an output of block 'a': only inputs and",
        json.dumps(event(variable="q")): "event 1 (a.q): 'a.q': block 'a' has no input or parameter 'q' (its inputs",
        json.dumps(event(variable="u", value=[1, 2])): "input a.u takes a number, got [1, 2]",
        json.dumps(event(time=0.3)): "event 1 (a.K): time 0.3 s is not a communication point",
    }
    for i, (text, message) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.json"
        path.write_text(text)
        with pytest.raises(CosimError) as info:
            run_file(system, scenario_events=path, t_end=1.0, out=tmp_path / "o")
        assert f"'{path}'" in str(info.value) and message in str(info.value), (text, str(info.value))
    (tmp_path / "events.csv").write_text("time,a.u\n0,1\n")
    with pytest.raises(CosimError, match="must be JSON \\(.json\\) or YAML"):
        run_file(system, scenario_events=tmp_path / "events.csv", t_end=1.0)


# ----- the command line ----------------------------------------------------------------------------
def test_the_command_line_takes_the_files_and_start_values_and_resume_refuses_them(diagram, tmp_path, c_fmu, capsys):
    header = ["time", "plant.u", "mode.u", "count.u", "vec.u[0]", "vec.u[1]"]
    csv = write_csv(tmp_path / "in.csv", header, [TIMES, RATE, MODE, COUNT, RATE, MODE])
    out = tmp_path / "cli"
    assert main(["run", str(diagram), "--input", str(csv), "--out", str(out), "--no-progress"]) == 0
    by_api, _ = run_file(diagram, inputs=csv)
    assert_same(Result.load(out / "result.npz"), by_api, ["plant.y", "mode.y", "count.y"])
    assert main(["run", "--resume", str(out), "--start", "plant.u=1", "--scenario-events", "x.json"]) == 1
    assert "drop --scenario-events, --start" in capsys.readouterr().err
    assert main(["run", str(diagram), "--start", "plant.u", "--out", str(tmp_path / "o")]) == 1
    assert "--start expects name=value, got 'plant.u'" in capsys.readouterr().err
    # one FMU: the bare FMI name, as fmpy's; names: y[1] = k[0]*u[0] with k[0] = 2
    fmu_out = tmp_path / "fmu"
    args = ["run", str(c_fmu("names", "2.0")), "--start", "u[0]=3", "--t-end", "0.1", "--out", str(fmu_out)]
    assert main([*args, "--no-progress"]) == 0
    assert np.all(Result.load(fmu_out / "result.npz")["names.y[1]"][:, 0] == 6.0)


def test_a_sweep_gives_every_run_the_input_file_start_values_and_events(diagram, tmp_path, capsys):
    """``cosim sweep`` takes --input, --start and --scenario-events as ``cosim run`` does: each run of
    the grid equals the run of the same point by hand, bit for bit; a missing file stops the sweep
    before any run starts."""
    csv = write_csv(
        tmp_path / "in.csv",
        ["time", "mode.u:hold", "count.u", "vec.u[0]", "vec.u[1]"],
        [TIMES, MODE, COUNT, RATE, MODE],
    )
    events = tmp_path / "events.json"
    events.write_text(
        json.dumps({"events": [{"time": 0.5, "model": "g", "variable": "gain", "action": "override", "value": 5.0}]})
    )
    out = tmp_path / "sweep"
    flags = ["--input", str(csv), "--start", "plant.u=0.5", "--scenario-events", str(events)]
    args = ["sweep", str(diagram), "--grid", "gain=1,3", *flags, "--out", str(out), "--no-progress"]
    assert main(args) == 0, capsys.readouterr().err
    runs = sorted(path for path in out.iterdir() if (path / "result.npz").is_file())
    assert len(runs) == 2
    for path, gain in zip(runs, (1.0, 3.0)):
        swept = Result.load(path / "result.npz")
        alone, _ = run_file(
            diagram,
            overrides={"gain": gain},
            inputs=csv,
            starts={"plant.u": 0.5},
            scenario_events=events,
            out=tmp_path / f"alone-{gain}",
        )
        assert_same(swept, alone, ["plant.y", "g.y", "mode.y", "count.y", "vec.y"])
    assert np.all(swept["plant.y"][1:, 0] > 0)  # the start value fed the integrator
    missing = ["sweep", str(diagram), "--grid", "gain=1,3", "--input", str(tmp_path / "nope.csv")]
    assert main([*missing, "--out", str(tmp_path / "missing"), "--no-progress"]) == 1
    assert f"input file '{tmp_path / 'nope.csv'}' (--input) does not exist" in capsys.readouterr().err
    assert not any((tmp_path / "missing").glob("*/result.npz"))


def test_an_fmu_system_interrupted_between_its_events_resumes_bit_for_bit(system, tmp_path):
    """The SIGINT comes after a.K's override (0.75 s, pushed into the FMU while it runs) and before
    the scenario's end (1.25 s): the resumed run restores the FMUs' states, sets a.K again (to the
    value the state holds) and applies the resets at the end."""
    scenario = tmp_path / "scenario.json"
    scenario.write_text(json.dumps(SCENARIO_EVENTS))
    whole, _ = run_file(system, scenario_events=scenario, t_end=N_STEPS * STEP, out=tmp_path / "whole")

    def interrupt(t, t_end):
        if t >= 1.0:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted) as info:
        run_file(
            system,
            scenario_events=scenario,
            t_end=N_STEPS * STEP,
            out=tmp_path / "cut",
            progress=interrupt,
            handle_signals=True,
        )
    assert 1.0 <= info.value.summary["t_reached"] < 1.25
    resumed, _ = resume_run(tmp_path / "cut")
    assert_same(resumed, whole, whole.signals)


ME_DIAGRAM = """
from pathlib import Path

from cosim import Diagram
from cosim.fmi.block import FmuBlock
from cosim.runs.scenarios import TomlScenarios
from cosim.runs.study import Study

HERE = Path(__file__).parent


def build():
    d = Diagram("me")
    d.add(FmuBlock("lag", HERE / "gainlag.fmu", kind="me"))
    return d


STUDY = Study(
    build=build,
    simulation={"t_end": 1.5, "step": 2.0**-6},
    scenarios=TomlScenarios(HERE / "scenarios", {}),
    source=__file__,
)
"""


def test_a_model_exchange_fmu_resumes_across_a_parameter_event_as_a_run_checkpointed_there(tmp_path, c_fmu):
    """CVODE restarts where a checkpoint is saved (docs/fmu.md), so the reference is a run that
    saves one at the same time: K set at 0.5 s (pushed at the next step's event), SIGINT at 0.75 s."""
    shutil.copy(c_fmu("gainlag", "2.0"), tmp_path / "gainlag.fmu")
    (tmp_path / "me.py").write_text(ME_DIAGRAM)
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "k.toml").write_text('description = "K"\n[[events]]\ntime = 0.5\nset = {"lag.K" = 3.0}\n')
    from cosim.runs.diagram_file import load_study

    d = load_study(tmp_path / "me.py").build_diagram({})
    simulation = Simulation(d, STEP)
    try:
        simulation.run(0.5)
        d.blocks["lag"].set_parameter("K", 3.0)
        simulation.run(0.75)
        simulation.save_checkpoint()
        reference = simulation.run(1.5)
    finally:
        simulation.terminate()

    def interrupt(t, t_end):
        if t >= 0.75:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted) as info:
        run_file(tmp_path / "me.py", scenario="k", out=tmp_path / "cut", progress=interrupt, handle_signals=True)
    assert info.value.summary["t_reached"] == 0.75
    resumed, _ = resume_run(tmp_path / "cut")
    assert_same(resumed, reference, ["lag.y"])
