"""The SnakeModel plant exported as an FMU: fmpy validate, fmpy simulate, and the imported FMU
against the native block, bit for bit (standard and heavy variant)."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosim.fmi import FmuBlock
from cosim.fmi.export import export_fmu
from cosim.testing import assert_traces_equal, drive_block
from components.snake_model import SnakeModel

H = 1e-3
START = {"p0": [0.0, 10.0, -5.0], "nu0": [0.45, 0.0, 0.0, 0.0, 0.0, 0.0]}
HEAVY = {**START, "variant": "heavy"}


@pytest.fixture(scope="module")
def snake_fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("snake")
    return {
        "standard": export_fmu("components.snake_model:SnakeModel", out / "SnakeModel.fmu", START),
        "heavy": export_fmu(
            "components.snake_model:SnakeModel", out / "SnakeModelHeavy.fmu", HEAVY, model_name="SnakeModelHeavy"
        ),
    }


def actuation(t: float) -> dict[str, np.ndarray]:
    """Thrust on every thruster and a travelling wave of joint torques [N, N m]."""
    return {"u": 2.0 + np.sin(5.0 * t + np.arange(7.0)), "tau": 3.0 * np.sin(2.0 * np.pi * t - 0.7 * np.arange(8.0))}


def run(block, n_steps: int, t0: float = 0.0, initialize: bool = True) -> list[dict[str, np.ndarray]]:
    return drive_block(block, actuation, n_steps, H, t0=t0, initialize=initialize)


def test_snake_fmus_pass_fmpy_validate(snake_fmus):
    for path in snake_fmus.values():
        assert validate_fmu(str(path)) == []


def test_snake_fmu_ports_match_the_native_block(snake_fmus):
    block = FmuBlock("plant", snake_fmus["standard"])
    try:
        native = SnakeModel("native", **START)
        block.check_replaces(native)
        assert list(block.input_ports) == list(native.input_ports)
        assert list(block.output_ports) == list(native.output_ports)
        assert all(block.direct_dependencies(p) == () for p in block.output_ports)
        assert block.input_ports["tau"].unit == "N m" and block.output_ports["p"].unit == "m"
        assert block.parameter("variant") == native.parameter("variant")
        assert np.array_equal(block.parameter("p0"), START["p0"])
    finally:
        block.terminate()


@pytest.mark.parametrize("variant, arguments", [("standard", START), ("heavy", HEAVY)])
def test_snake_fmu_matches_the_native_block_bit_for_bit(snake_fmus, variant, arguments):
    block = FmuBlock("plant", snake_fmus[variant])
    try:
        fmu_trace = run(block, 300)
    finally:
        block.terminate()
    native_trace = run(SnakeModel("native", **arguments), 300)
    assert_traces_equal(fmu_trace, native_trace)
    assert not np.array_equal(native_trace[-1]["x"], native_trace[0]["x"])


def test_heavy_variant_differs_and_is_reachable_as_a_parameter(snake_fmus):
    """The heavy FMU and the standard FMU with variant='heavy' set on import agree; standard differs."""
    heavy = FmuBlock("heavy", snake_fmus["heavy"])
    switched = FmuBlock("switched", snake_fmus["standard"], parameters={"variant": "heavy"})
    standard = FmuBlock("standard", snake_fmus["standard"])
    try:
        x = [run(b, 100)[-1]["x"] for b in (heavy, switched, standard)]
    finally:
        for b in (heavy, switched, standard):
            b.terminate()
    assert np.array_equal(x[0], x[1])
    assert np.max(np.abs(x[0] - x[2])) > 1e-6


def test_snake_state_save_and_restore_reproduce_the_continuation(snake_fmus):
    block = FmuBlock("plant", snake_fmus["standard"])
    try:
        run(block, 50)
        t_save = 50 * H
        block.do_step(t_save, H, actuation(t_save))
        saved = block.get_state()
        continuation = run(block, 100, t0=t_save + H, initialize=False)
        block.set_state(saved)
        assert_traces_equal(run(block, 100, t0=t_save + H, initialize=False), continuation)
    finally:
        block.terminate()


@pytest.mark.slow
def test_snake_fmu_runs_under_fmpy_simulate(snake_fmus, tmp_path):
    """The fmpy command line in a fresh process (numba compiles the bundled sources: ~15 s)."""
    out = tmp_path / "result.csv"
    fmpy = Path(sys.executable).parent / "fmpy"
    done = subprocess.run(
        [
            str(fmpy),
            "simulate",
            str(snake_fmus["standard"]),
            "--stop-time",
            "0.02",
            "--output-interval",
            "0.001",
            "--start-values",
            "tau[1]",
            "2.0",
            "--output-file",
            str(out),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 21 and float(rows[-1]["time"]) == pytest.approx(0.02)
    assert float(rows[-1]["p[2]"]) == pytest.approx(10.0, abs=0.01)
    assert float(rows[-1]["theta_dot[1]"]) != 0.0 and float(rows[0]["theta_dot[1]"]) == 0.0


def test_the_ocean_current_is_an_fmu_parameter(snake_fmus):
    """current_I set at the FMU boundary gives the native block's run in that current."""
    current = {"current_I": [0.0, 0.2, 0.05]}
    block = FmuBlock("plant", snake_fmus["standard"], parameters=current)
    try:
        fmu_trace = run(block, 100)
    finally:
        block.terminate()
    native_trace = run(SnakeModel("native", **START, **current), 100)
    assert_traces_equal(fmu_trace, native_trace)
    still = run(SnakeModel("native", **START), 100)
    assert np.max(np.abs(still[-1]["x"] - native_trace[-1]["x"])) > 1e-6
