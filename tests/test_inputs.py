"""Bad inputs: every bad input is one ``cosim: error:`` line that names
the file, key and value, with long values cut."""

from __future__ import annotations

import shutil
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import BlockError
from cosim.master.result import Result

ROOT = Path(__file__).resolve().parents[1]
FIRST_ORDER = ROOT / "diagrams" / "first_order.py"
PATH_FOLLOWING = ROOT / "diagrams" / "path_following.py"


def error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("cosim: error: ") and "Traceback" not in err, err
    return err.strip()


@pytest.fixture
def scenarios(tmp_path):
    """A copy of diagrams/path_following.py whose scenarios folder is ours: ``write(name, text or bytes)``."""
    diagram = tmp_path / "path_following.py"
    shutil.copy(PATH_FOLLOWING, diagram)
    (tmp_path / "scenarios").mkdir()

    def write(name: str, content: str | bytes) -> Path:
        path = tmp_path / "scenarios" / f"{name}.toml"
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return path

    write.diagram = diagram
    return write


GOOD = 'description = "a test scenario, Figure 0"\n'


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_nan_and_inf_fail_the_range_checks(scenarios, tmp_path, capsys, value):
    path = scenarios("x", GOOD + f"alpha = {value}\n")
    assert main(["run", str(scenarios.diagram), "--scenario", "x", "--out", str(tmp_path / "o")]) == 1
    assert error_line(capsys) == f"cosim: error: '{path}': alpha = {value} is not a finite number"


def test_lam_zero_is_refused_by_the_schema_and_the_block(scenarios, tmp_path, capsys):
    path = scenarios("x", GOOD + 'thrust = "allocation"\nthrusters = "longitudinal"\nlam = 0.0\n')
    assert main(["run", str(scenarios.diagram), "--scenario", "x", "--out", str(tmp_path / "o")]) == 1
    assert error_line(capsys) == f"cosim: error: '{path}': lam = 0.0 is below the minimum 0.0001"
    from components.thruster_allocation import ThrustAllocation

    with pytest.raises(BlockError, match="lam must be finite and > 0, got 0.0"):
        ThrustAllocation.for_combination(1, "thrusters", lam=0.0)


def test_a_scenario_file_that_is_not_utf8_names_the_file_and_the_byte(scenarios, tmp_path, capsys):
    path = scenarios("x", GOOD.encode() + b'shape = "lin\xffear"\n')
    assert main(["run", str(scenarios.diagram), "--scenario", "x", "--out", str(tmp_path / "o")]) == 1
    at = len(GOOD) + len('shape = "lin')
    assert error_line(capsys) == f"cosim: error: '{path}': is not UTF-8 text (byte b'\\xff' at position {at})"


@pytest.mark.parametrize("t_end", ["nan", "inf", "0", "-1"])
def test_end_times_that_are_not_positive_finite_numbers(tmp_path, capsys, t_end):
    assert main(["run", str(FIRST_ORDER), "--t-end", t_end, "--out", str(tmp_path)]) == 1
    value = {"nan": "nan", "inf": "inf", "0": "0.0", "-1": "-1.0"}[t_end]
    assert error_line(capsys) == f"cosim: error: --t-end must be a positive, finite number of seconds, got {value}"
    assert not (tmp_path / "summary.json").exists()


def test_an_end_time_shorter_than_one_step_is_refused_not_run_in_zero_steps(tmp_path, capsys):
    assert main(["run", str(FIRST_ORDER), "--t-end", "1e-12", "--out", str(tmp_path)]) == 1
    assert error_line(capsys) == (
        "cosim: error: t_end = 1e-12 s is shorter than one step (0.001 s): nothing to simulate"
    )


def test_a_scenario_name_cannot_reach_outside_the_scenarios(scenarios, tmp_path, capsys):
    (tmp_path / "x.toml").write_text(GOOD)  # a file one folder up, which ../x would read
    scenarios("inside", GOOD)
    assert main(["run", str(scenarios.diagram), "--scenario", "../x", "--out", str(tmp_path / "o")]) == 1
    assert error_line(capsys).startswith("cosim: error: unknown scenario '../x' of ")
    assert main(["run", str(PATH_FOLLOWING), "--scenario", "../../x", "--out", str(tmp_path / "o")]) == 1
    assert "unknown scenario '../../x'" in error_line(capsys)


def test_a_long_description_is_cut_in_figure_titles():
    from components.reporting.canvas import TITLE_LIMIT, scenario_title

    started = time.perf_counter()
    title = scenario_title({"scenario": "x", "description": "word " * 200_000}, "Positions")
    assert time.perf_counter() - started < 0.5 and len(title) < TITLE_LIMIT + 40 and title.endswith("...")


def test_a_huge_bad_value_is_cut_in_the_error(scenarios, tmp_path, capsys):
    path = scenarios("x", GOOD + 'shape = "' + "w" * 5_000_000 + '"\n')
    assert main(["run", str(scenarios.diagram), "--scenario", "x", "--out", str(tmp_path / "o")]) == 1
    line = error_line(capsys)
    assert line.startswith(f"cosim: error: '{path}': shape = 'wwww") and "w...w" in line and "is not one of" in line
    assert len(line) < 400
    assert (
        main(
            [
                "run",
                str(FIRST_ORDER),
                "--set",
                "k=" + "9" * 50_000_000,
                "--set",
                "x" * 10**6,
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 1
    )
    assert len(error_line(capsys)) < 400


def test_a_diagram_file_imports_a_module_beside_it(tmp_path, capsys):
    (tmp_path / "helpers_beside.py").write_text("GAIN = 3.0\n")
    diagram = tmp_path / "uses_helper.py"
    diagram.write_text(
        FIRST_ORDER.read_text()
        .replace("from cosim import Diagram", "from cosim import Diagram\nfrom helpers_beside import GAIN")
        .replace("k: float = 2.0", "k: float = GAIN")
    )
    assert main(["run", str(diagram), "--t-end", "1", "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    assert Result.load(tmp_path / "o" / "result.npz")["plant.y"][-1, 0] == pytest.approx(1 - np.exp(-3.0), abs=1e-3)
    assert str(tmp_path) not in sys.path  # only while the file is imported
    sys.modules.pop("helpers_beside", None)


MASS = """
from cosim import Block


class Mass(Block):
    def __init__(self, name, m=1.0):
        super().__init__(name)
        self.add_parameter("m", m)
        self.add_input("f")
        self.add_output("a")

    def compute_outputs(self, t, u):
        return {"a": u["f"] / self.parameter("m")}
"""


def test_export_fmu_finds_a_module_in_the_working_directory_and_keeps_float_parameters_real(tmp_path, monkeypatch):
    (tmp_path / "my_mass.py").write_text(MASS)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    monkeypatch.delitem(sys.modules, "my_mass", raising=False)
    assert main(["export-fmu", "my_mass:Mass", "--out", str(tmp_path / "Mass.fmu"), "--set", "m=2"]) == 0
    description = zipfile.ZipFile(tmp_path / "Mass.fmu").read("modelDescription.xml").decode()
    variable = description[description.index('name="m"') :]
    variable = variable[: variable.index("</ScalarVariable>")]
    assert '<Real start="2.0"/>' in variable and "Integer" not in variable
    sys.modules.pop("my_mass", None)


def test_keep_parameter_types_follows_the_blocks_values():
    from cosim.cli import keep_parameter_types

    assert keep_parameter_types("cosim.library:Integrator", {"x0": 2}) == {"x0": 2.0}
    assert keep_parameter_types("cosim.library:Integrator", {"x0": [1, 2]}) == {"x0": [1.0, 2.0]}
    assert keep_parameter_types("cosim.library:Integrator", {"substeps": 4}) == {"substeps": 4}


LOOP = """
from cosim import Diagram
from cosim.library import Constant, Gain, Sum
SIMULATION = {"step": 0.1, "t_end": 1.0}

def build(gain=0.5):
    d = Diagram("implicit")
    d.add(Constant("ref", value=1.0)); d.add(Sum("err", signs="+-")); d.add(Gain("k", gain=gain))
    d.connect("ref.y", "err.u1"); d.connect("err.y", "k.u"); d.connect("k.y", "err.u2")
    return d
"""


def test_the_cli_enables_the_loop_solver_the_loop_error_points_to(tmp_path, capsys):
    diagram = tmp_path / "loop.py"
    diagram.write_text(LOOP)
    assert main(["run", str(diagram), "--out", str(tmp_path / "a")]) == 1
    assert "--loop-solver on the command line" in capsys.readouterr().err
    assert main(["run", str(diagram), "--loop-solver", "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    assert Result.load(tmp_path / "b" / "result.npz")["k.y"][-1, 0] == pytest.approx(1 / 3, rel=1e-9)
    assert main(["run", str(diagram), "--set", "gain=0.99", "--loop-max-iter", "3", "--out", str(tmp_path / "c")]) == 1
    assert "did not converge in 3 iterations" in capsys.readouterr().err
    assert main(["sweep", str(diagram), "--scenarios", "*", "--loop-tol", "1e-12", "--out", str(tmp_path / "d")]) == 1
    assert "defines no list_scenarios" in capsys.readouterr().err


def test_result_is_exported_from_the_package():
    import cosim
    from cosim import Result as Exported

    assert Exported is Result and "Result" in cosim.__all__
