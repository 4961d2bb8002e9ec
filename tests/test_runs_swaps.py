"""The plant swap: ``cosim run FILE --plant PATH.fmu`` / ``--swap BLOCK=PATH.fmu`` runs the built
diagram with FMUs in place of its blocks. The path-following loop (scenario 6.2-linear, 2 s) with the
exported SnakeModel FMU equals the native run bit for bit; the heavy-variant FMU keeps its own model
and equals the native heavy plant; bad swaps name block, port and file.

The runs use ``diagrams/path_following.py`` and its ``SWAP_PARAMETERS`` (the scenario's initial
state); tests of bad ``SWAP_PARAMETERS`` re-export it from a small diagram file of their own.
"""

from __future__ import annotations

import json
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.runs.diagram_file import build_diagram, load_diagram_file, scenario_parameters
from cosim.errors import CosimError
from cosim.fmi import FmuFileError, FmuVariableError
from cosim.fmi.export import export_fmu
from cosim.master.result import Result
from cosim.runs.runner import run_file
from cosim.runs.swaps import swap_blocks
from cosim.runs.sweep import sweep_file
from cosim.testing import assert_results_equal

PATH_FOLLOWING = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"
SCENARIO = "6.2-linear"
T_END = 2.0
PLANT_START = ["p0", "q0", "theta0", "nu0", "theta_dot0"]


def diagram_source(swap_parameters: str) -> str:
    """A diagram file that is ``diagrams/path_following.py`` with ``SWAP_PARAMETERS = <expression>``."""
    return textwrap.dedent(f"""
        from cosim.runs.diagram_file import load_diagram_file

        _base = load_diagram_file({str(PATH_FOLLOWING)!r})
        build, SIMULATION = _base.build, _base.SIMULATION
        list_scenarios, load_scenario = _base.list_scenarios, _base.load_scenario
        SWAP_PARAMETERS = {swap_parameters}
    """)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("swap_fmus")
    return {
        "standard": export_fmu("components.snake_model:SnakeModel", out / "SnakeModel.fmu"),
        "heavy": export_fmu("components.snake_model:SnakeModel", out / "SnakeModelHeavy.fmu", {"variant": "heavy"}),
        "integrator": export_fmu("cosim.library:Integrator", out / "Integrator.fmu"),
        "effort3": export_fmu("components.effort:EffortMeter", out / "Effort3.fmu", {"n_thrusters": 3}),
    }


@pytest.fixture(scope="module")
def diagram_file() -> Path:
    return PATH_FOLLOWING


def run(diagram_file: Path, swaps=None, **overrides) -> Result:
    result, _ = run_file(diagram_file, scenario=SCENARIO, overrides=overrides, t_end=T_END, swaps=swaps)
    return result


@pytest.fixture(scope="module")
def native(diagram_file) -> Result:
    return run(diagram_file)


@pytest.fixture(scope="module")
def native_heavy(diagram_file) -> Result:
    return run(diagram_file, variant="heavy")


def test_the_fmu_plant_gives_the_native_closed_loop_bit_for_bit(diagram_file, fmus, native):
    assert_results_equal(run(diagram_file, {"plant": fmus["standard"]}), native)
    p_e_I = native["plant.p_e"]
    assert np.linalg.norm(p_e_I[-1] - p_e_I[0]) > 0.5  # the robot swam (0.45 m/s and more for 2 s)
    assert abs(native["joints.tau"]).max() > 0.1 and abs(native["thrusters.u"]).max() > 0.1


def test_cosim_run_with_plant_writes_the_native_results(diagram_file, fmus, native, tmp_path):
    status = main(
        [
            "run",
            str(diagram_file),
            "--scenario",
            SCENARIO,
            "--t-end",
            str(T_END),
            "--no-progress",
            "--plant",
            str(fmus["standard"]),
            "--out",
            str(tmp_path),
        ]
    )
    assert status == 0
    assert_results_equal(Result.load(tmp_path / "result.npz"), native)
    assert json.loads((tmp_path / "summary.json").read_text())["swaps"] == {"plant": str(fmus["standard"])}


def test_the_heavy_fmu_equals_the_native_heavy_plant_and_differs_from_the_standard(
    diagram_file, fmus, native, native_heavy
):
    assert_results_equal(run(diagram_file, {"plant": fmus["heavy"]}, variant="heavy"), native_heavy)
    deviation = abs(native_heavy["plant.p"] - native["plant.p"]).max()
    assert deviation > 1e-3, f"heavy and standard plants moved alike (max |dp| = {deviation} m)"


def test_the_fmu_keeps_its_own_model_under_any_scenario(diagram_file, fmus, native, native_heavy):
    module = load_diagram_file(diagram_file)
    diagram = build_diagram(module, scenario_parameters(module, SCENARIO))
    plant = swap_blocks(diagram, module, {"plant": fmus["heavy"]})["plant"]
    try:
        assert diagram.blocks["plant"] is plant and plant.parameter("variant") == "heavy"
        native_plant = build_diagram(module, scenario_parameters(module, SCENARIO)).blocks["plant"]
        for name in PLANT_START:
            assert np.array_equal(plant.parameter(name), native_plant.parameter(name)), name
    finally:
        plant.terminate()
    # heavy plant under standard controllers: neither the standard nor the all-heavy loop
    mixed = run(diagram_file, {"plant": fmus["heavy"]})
    for other in (native, native_heavy):
        assert abs(mixed["plant.p"] - other["plant.p"]).max() > 1e-6


def test_sweep_passes_the_swap_to_every_scenario(diagram_file, fmus, native, tmp_path):
    summaries = sweep_file(diagram_file, [SCENARIO], out=tmp_path, t_end=T_END, swaps={"plant": fmus["standard"]})
    assert summaries[SCENARIO]["swaps"] == {"plant": str(fmus["standard"])}
    assert_results_equal(Result.load(tmp_path / SCENARIO / "result.npz"), native)


# ----- bad swaps ---------------------------------------------------------------------------------
def test_unknown_block_names_it_and_lists_the_blocks(diagram_file, fmus):
    with pytest.raises(CosimError, match=r"has no block\(s\) thruster; its blocks: plant, guidance, direction"):
        run(diagram_file, {"thruster": fmus["standard"]})


def test_fmu_without_the_ports_names_block_ports_and_file(diagram_file, fmus):
    with pytest.raises(FmuVariableError) as error:
        run(diagram_file, {"plant": fmus["integrator"]})
    message = str(error.value)
    assert f"FMU '{fmus['integrator']}' (instance 'plant')" in message
    assert "no input variable(s) tau[1], tau[2], tau[3], ..." in message and "no output variable(s) p_e[1]" in message


def test_port_of_another_size_names_block_port_and_sizes(diagram_file, fmus):
    with pytest.raises(
        FmuVariableError,
        match=r"Effort3.fmu' \(instance 'effort'\): input 'u' has 3 element\(s\), "
        r"7 needed",
    ):
        run(diagram_file, {"effort": fmus["effort3"]})


def test_swap_parameters_the_native_block_lacks_are_named(tmp_path, fmus):
    path = tmp_path / "loop.py"
    path.write_text(diagram_source("{'plant': ['p0', 'p_zero']}"))
    with pytest.raises(
        CosimError,
        match=r"SWAP_PARAMETERS of '.*loop.py' names parameters the native blocks do "
        r"not have: 'plant.p_zero'",
    ):
        run(path, {"plant": fmus["standard"]})


def test_swap_parameter_the_fmu_lacks_is_named(tmp_path, fmus):
    # the first-order loop's gain block 'k' has the ports of the Integrator FMU (u, y) but not its parameters
    path = tmp_path / "first_order_swap.py"
    path.write_text(
        f"from cosim.runs.diagram_file import load_diagram_file\n"
        f"_base = load_diagram_file({str(PATH_FOLLOWING.with_name('first_order.py'))!r})\n"
        f"SIMULATION, build = _base.SIMULATION, _base.build\nSWAP_PARAMETERS = {{'k': ['gain']}}\n"
    )
    with pytest.raises(FmuVariableError, match=r"Integrator.fmu' \(instance 'k'\): no parameter 'gain'"):
        run_file(path, t_end=0.01, swaps={"k": fmus["integrator"]})


def test_missing_fmu_file_is_named(diagram_file, tmp_path):
    with pytest.raises(FmuFileError, match=r"FMU '.*absent.fmu' \(instance 'plant'\): no such file"):
        run(diagram_file, {"plant": tmp_path / "absent.fmu"})


def test_failed_swap_closes_the_fmus_opened_before_it(diagram_file, fmus, tmp_path, monkeypatch):
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    module = load_diagram_file(diagram_file)
    diagram = build_diagram(module, {})
    with pytest.raises(FmuVariableError, match="instance 'effort'"):
        swap_blocks(diagram, module, {"plant": fmus["standard"], "effort": fmus["effort3"]})
    assert list(private.iterdir()) == [], "an extracted FMU folder was left behind"
    assert isinstance(diagram.blocks["effort"], type(build_diagram(module, {}).blocks["effort"]))


def test_run_removes_the_extracted_fmu(diagram_file, fmus, tmp_path, monkeypatch):
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    run_file(diagram_file, scenario=SCENARIO, t_end=0.01, swaps={"plant": fmus["standard"]})
    assert list(private.iterdir()) == []


@pytest.mark.parametrize(
    "arguments, words",
    [
        (["--swap", "plant"], "--swap expects BLOCK=PATH.fmu, got 'plant'"),
        (["--swap", "=x.fmu"], "--swap expects BLOCK=PATH.fmu, got '=x.fmu'"),
        (["--swap", "plant=a.fmu", "--plant", "b.fmu"], "block 'plant' is swapped twice"),
    ],
)
def test_cli_refuses_malformed_swaps(diagram_file, arguments, words, capsys, tmp_path):
    status = main(["run", str(diagram_file), "--t-end", "0.01", "--no-progress", "--out", str(tmp_path)] + arguments)
    assert status == 1
    assert words in capsys.readouterr().err
    assert not (tmp_path / "result.npz").exists()
