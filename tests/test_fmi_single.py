"""cosim.fmi.single: ``cosim run X.fmu`` runs one FMU with its default experiment and an input
file, as ``fmpy.simulate_fmu`` does with the same FMU and inputs, and writes what any run writes."""

import json

import numpy as np
import pytest

from cosim.cli import main
from cosim.master.result import Result

VERSIONS = [("1.0", "cs"), ("2.0", "both"), ("3.0", "both")]
INPUT = "time,u[0],u[1]\n0,1,-1\n0.5,2,0.5\n1,-1,1.5\n2,0,3\n"


def cosim_run(tmp_path, fmu, *args):
    out = tmp_path / "out"
    assert main(["run", str(fmu), "--out", str(out), "--no-progress", *args]) == 0
    return out, Result.load(out / "result.npz")


@pytest.mark.parametrize("version, kind", VERSIONS)
def test_run_an_fmu_as_fmpy_simulates_it(c_fmu, tmp_path, version, kind):
    """The names FMU, the same input file and k[0] = 4: the same time grid (the FMU's default
    experiment: 0 to 2 s; step 0.01 s, or fmpy's 4 ms where FMI 1.0 has no step size) and the same
    outputs to 1e-12 under the FMU's names. fmpy records the outputs after doStep, before it sets
    the next inputs; so does FmuBlock for outputs without declared feedthrough (FMI 1.0, z[3],
    body.v) and sets the inputs first for the others: those are fmpy's one sample later."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    fmu = c_fmu("names", version, kind)
    (tmp_path / "in.csv").write_text(INPUT)
    out, result = cosim_run(tmp_path, fmu, "--input", str(tmp_path / "in.csv"), "--set", "k[0]=4")
    reference = simulate_fmu(str(fmu), input=read_csv(tmp_path / "in.csv"), start_values={"k[0]": 4.0})
    assert np.allclose(result.t, reference["time"], rtol=0, atol=1e-12)
    assert result.t[1] == pytest.approx(4e-3 if version == "1.0" else 0.01)
    for name in ("y[1]", "y[2]", "z[1]", "z[3]", "body.v"):
        ours, theirs = result[f"names.{name}"][:, 0], reference[name]
        if version != "1.0" and name in ("y[1]", "y[2]", "z[1]"):
            ours, theirs = ours[:-1], theirs[1:]
        assert np.allclose(ours, theirs, rtol=0, atol=1e-12), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["t_end"] == 2.0
    assert {"result.npz", "result.csv", "summary.json", "signals.png"} <= set(summary["files"])
    header = (out / "result.csv").read_text().splitlines()[0].split(",")
    assert {"names.y[1]", "names.z[3]", "names.body.v", "input.u[0]"} <= set(header)


def test_discrete_inputs_hold_and_flags_override_the_experiment(c_fmu, tmp_path):
    """types (FMI 2.0): u.real interpolated, u.integer held from the row at or before t, as fmpy
    does; --t-end and --step override the default experiment."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    fmu = c_fmu("types", "2.0")
    (tmp_path / "in.csv").write_text("time,u.real,u.integer\n0,0,1\n0.25,1,5\n0.5,0,-2\n")
    _, result = cosim_run(tmp_path, fmu, "--input", str(tmp_path / "in.csv"), "--t-end", "0.6", "--step", "0.05")
    reference = simulate_fmu(
        str(fmu), input=read_csv(tmp_path / "in.csv"), stop_time=0.6, step_size=0.05, output_interval=0.05
    )
    assert np.allclose(result.t, reference["time"], rtol=0, atol=1e-12) and result.t[-1] == pytest.approx(0.6)
    assert np.array_equal(result["input.u_integer"][:, 0], [1, 1, 1, 1, 1, 5, 5, 5, 5, 5, -2, -2, -2])
    for name in ("y.real", "y.integer"):  # direct feedthrough: fmpy's one sample later
        assert np.allclose(result[f"types.{name}"][:-1, 0], reference[name][1:], rtol=0, atol=1e-12), name


def test_bad_input_files_and_settings_are_named(c_fmu, tmp_path, capsys):
    fmu = c_fmu("names", "2.0")
    cases = {
        "time,u[0],v\n0,1,2\n": "column 'v' names no input (the inputs it can feed: names.u[0], names.u[1])",
        "t,u[0]\n0,1\n": "the first column must be 'time' [s], not 't'",
        "time,u[0]\n0,1\n1,x\n": "row 3, column 'u[0]': 'x' is not a number",
        "time,u[0]\n1,1\n0,2\n": "row 3: time 0.0 s is before the row above's (times must not decrease)",
    }
    for i, (text, message) in enumerate(cases.items()):
        (tmp_path / f"in{i}.csv").write_text(text)
        assert main(["run", str(fmu), "--input", str(tmp_path / f"in{i}.csv"), "--out", str(tmp_path / "o")]) == 1
        assert message in capsys.readouterr().err
    assert main(["run", str(fmu), "--set", "q=1", "--out", str(tmp_path / "o")]) == 1
    assert "no variable 'q' (settable: parameters, inputs and variables with initial exact or approx: k[0], k[1]," in (
        capsys.readouterr().err
    )
    assert main(["run", str(fmu), "--set", "u[1]=1", "--out", str(tmp_path / "o")]) == 1
    assert "'u[1]' is an input; give its start value with --start u[1]=VALUE, or its values" in capsys.readouterr().err
