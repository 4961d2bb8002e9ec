"""Parameter studies: grids and space-filling samples on base scenarios, each
run named by its parameters, one tidy table with the parameters as columns, sensitivity indices,
and a clear error for every bad --grid/--range/--samples."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.runs.diagram_file import load_study
from cosim.errors import CosimError
from cosim.runs.parameter_study import (
    HASH_DIGITS,
    NAME_LIMIT,
    Range,
    Run,
    check_grid,
    grid_from_specs,
    plan_runs,
    run_name,
    sample_points,
    study_points,
)
from cosim.runs.executors import SerialExecutor
from cosim.runs.sweep import plan, sweep_file

STUDY_FILE = Path(__file__).resolve().parent / "data" / "gain_study.py"
STUDY = load_study(STUDY_FILE)


def table(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_run_names_are_the_parameters_and_safe_and_distinct_when_they_cannot_be():
    assert run_name({"k_e": 0.02, "shape": "linear"}) == "k_e=0.02__shape=linear"
    assert run_name({"k": 2.0, "stages": 3, "on": True}, "slow") == "slow__k=2.0__stages=3__on=true"
    assert run_name({"p0": [1.0, -2.5]}) == "p0=1.0,-2.5"
    unsafe = [run_name({"label": text}) for text in ("a b", "a/b", "a_b", "a:b")]
    assert unsafe[2] == "label=a_b" and len(set(unsafe)) == 4  # "a b" and "a/b" read "a_b" but differ
    for name in unsafe[:2] + unsafe[3:]:
        assert "~" in name and len(name.rsplit("~", 1)[1]) == HASH_DIGITS and "/" not in name and " " not in name
    assert run_name({"label": "a b"}) == unsafe[0]  # deterministic
    long = run_name({f"key{i}": 0.123456789 * i for i in range(12)})
    assert len(long) <= NAME_LIMIT and long.startswith("key0=0.0__key1=0.123456789") and "~" in long


def test_a_grid_is_every_combination_in_the_given_order_typed_by_the_schema():
    grid = check_grid(grid_from_specs(["k=1,2.5", "shape=constant,step", "stages=1,3"]), STUDY)
    assert grid == {"k": [1.0, 2.5], "shape": ["constant", "step"], "stages": [1, 3]}
    assert isinstance(grid["k"][0], float)  # the schema's float: 1 runs as 1.0, named k=1.0
    points = study_points(STUDY, grid=grid_from_specs(["k=1,2.5", "shape=constant,step", "stages=1,3"]))
    assert len(points) == 8 and points[0] == {"k": 1.0, "shape": "constant", "stages": 1}
    assert points[-1] == {"k": 2.5, "shape": "step", "stages": 3}
    assert grid_from_specs(["p=[1, 2],[3, 4]", "s='a,b',c"]) == {"p": [[1, 2], [3, 4]], "s": ["a,b", "c"]}


def test_samples_are_seeded_latin_hypercubes_or_sobol_points_in_their_ranges():
    ranges = {"k": (0.5, 3.0), "stages": (1, 3)}
    points = study_points(STUDY, ranges=ranges, samples=12, seed=7)
    assert points == study_points(STUDY, ranges=ranges, samples=12, seed=7)  # same seed, same points
    assert points != study_points(STUDY, ranges=ranges, samples=12, seed=8)
    k = np.array([p["k"] for p in points])
    assert np.all((0.5 <= k) & (k <= 3.0))
    # Latin hypercube: each of the 12 equal slices of the range holds exactly one point
    assert sorted(np.floor((k - 0.5) / 2.5 * 12).astype(int)) == list(range(12))
    assert all(float(f"{v:.6g}") == v for v in k)  # rounded: the name's value is the run's value
    stages = [p["stages"] for p in points]
    assert set(stages) == {1, 2, 3} and all(isinstance(s, int) for s in stages)
    assert [stages.count(s) for s in (1, 2, 3)] == [4, 4, 4]  # equal shares of the unit interval
    sobol = sample_points({"k": Range(0.0, 1.0)}, 8, seed=0, method="sobol")
    assert len({p["k"] for p in sobol}) == 8 and all(0 <= p["k"] <= 1 for p in sobol)


def test_runs_are_named_by_their_points_with_the_scenario_first_when_sweeping_scenarios():
    runs = plan(STUDY, ["slow", "fast"], grid={"k": [1, 2]})
    assert [r.name for r in runs] == ["fast__k=1.0", "fast__k=2.0", "slow__k=1.0", "slow__k=2.0"]
    assert runs[0] == Run("fast__k=1.0", "fast", {"k": 1.0})
    assert [r.name for r in plan(STUDY, scenario="slow", grid={"k": [1, 2]})] == ["k=1.0", "k=2.0"]
    assert [r.name for r in plan(STUDY, ["*"])] == ["fast", "slow"]  # a plain sweep: as before
    with pytest.raises(CosimError, match="share the folder name"):
        plan_runs([None], [{"label": "a"}, {"label": "a"}], prefix=False)


@pytest.fixture(scope="module")
def grid_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid")
    sweep_file(
        STUDY_FILE,
        ["slow", "fast"],
        out=out,
        executor=SerialExecutor(),
        grid={"x0": [0.0, 0.5], "shape": ["constant", "step"]},
        overrides={"ref": 2.0},
    )
    return out


def test_the_table_has_one_row_per_run_and_the_parameters_as_columns(grid_sweep):
    rows = table(grid_sweep / "metrics.csv")
    header = list(rows[0])
    assert header[:5] == ["scenario", "status", "base_scenario", "x0", "shape"] and header[-1] == "error"
    assert "y_end" in header and len(rows) == 8
    row = next(r for r in rows if r["scenario"] == "slow__x0=0.5__shape=constant")
    assert (row["base_scenario"], row["x0"], row["shape"], row["status"]) == ("slow", "0.5", "constant", "completed")
    # y(1) = ref + (x0 - ref) exp(-k) of the slow loop (k = 0.5, ref = 2 by --set), to the integrator's accuracy
    assert float(row["y_end"]) == pytest.approx(2.0 + (0.5 - 2.0) * math.exp(-0.5), rel=2e-3)
    summary = json.loads((grid_sweep / "slow__x0=0.5__shape=constant" / "summary.json").read_text())
    assert summary["study_parameters"] == {"x0": 0.5, "shape": "constant"}
    assert summary["params"] == {"k": 0.5, "ref": 2.0, "x0": 0.5, "shape": "constant"}
    assert summary["scenario"] == "slow"
    md = (grid_sweep / "metrics.md").read_text().splitlines()
    assert md[0].startswith("| scenario | status | base_scenario | x0 | shape |") and len(md) == 10


def test_the_table_is_also_parquet_with_pyarrow(grid_sweep):
    pq = pytest.importorskip("pyarrow.parquet")
    frame = pq.read_table(grid_sweep / "metrics.parquet").to_pydict()
    rows = table(grid_sweep / "metrics.csv")
    assert frame["scenario"] == [r["scenario"] for r in rows] and frame["shape"] == [r["shape"] for r in rows]
    assert frame["y_end"] == [float(r["y_end"]) for r in rows] and frame["x0"] == [float(r["x0"]) for r in rows]


def test_a_plain_scenario_sweep_keeps_its_table_layout(tmp_path):
    sweep_file(STUDY_FILE, ["slow"], out=tmp_path, executor=SerialExecutor())
    header = list(table(tmp_path / "metrics.csv")[0])
    assert header[:3] == ["scenario", "status", "step"] and "base_scenario" not in header
    assert "study_parameters" not in json.loads((tmp_path / "slow" / "summary.json").read_text())


def test_a_resumed_study_skips_its_completed_points_and_reruns_changed_ones(tmp_path):
    options = dict(out=tmp_path, executor=SerialExecutor(), scenario="fast", grid={"k": [1, 2]})
    sweep_file(STUDY_FILE, **options)
    stamps = {name: (tmp_path / name / "result.npz").stat().st_mtime_ns for name in ("k=1.0", "k=2.0")}
    sweep_file(STUDY_FILE, resume=True, **{**options, "grid": {"k": [1, 2, 3]}})
    assert {name: (tmp_path / name / "result.npz").stat().st_mtime_ns for name in stamps} == stamps
    assert (tmp_path / "k=3.0" / "result.npz").is_file()
    sweep_file(STUDY_FILE, resume=True, overrides={"ref": 3.0}, **options)  # another base: run again
    assert all((tmp_path / name / "result.npz").stat().st_mtime_ns != stamps[name] for name in stamps)
    assert [r["scenario"] for r in table(tmp_path / "metrics.csv")] == ["k=1.0", "k=2.0", "k=3.0"]


def test_sensitivity_indices_of_a_known_function_and_of_a_sampled_sweep(tmp_path):
    from cosim.runs.sensitivity import indices

    runs = [
        Run(f"r{i}", None, p) for i, p in enumerate(study_points(STUDY, ranges={"k": (0, 1), "x0": (0, 1)}, samples=64))
    ]
    summaries = {r.name: {"status": "completed", "y": r.parameters["k"] + 0.3 * r.parameters["x0"]} for r in runs}
    s1 = {row["parameter"]: row["S1"] for row in indices("y", runs, summaries)}
    # y = a + 0.3 b with a, b uniform: S1 = 1/1.09 and 0.09/1.09
    assert s1["k"] == pytest.approx(1 / 1.09, abs=0.05) and s1["x0"] == pytest.approx(0.09 / 1.09, abs=0.1)
    sweep_file(
        STUDY_FILE,
        out=tmp_path,
        executor=SerialExecutor(),
        scenario="slow",
        ranges={"k": (0.5, 3.0), "x0": (-0.1, 0.1)},
        samples=16,
        sensitivity="y_end",
    )
    rows = table(tmp_path / "sensitivity.csv")
    assert [r["parameter"] for r in rows] == ["k", "x0"] and all(r["runs"] == "16" for r in rows)
    assert float(rows[0]["S1"]) > float(rows[1]["S1"])  # y_end = 1 - (1 - x0) exp(-k): k matters most


@pytest.mark.parametrize(
    "args, message",
    [
        (["--grid", "kk=1,2"], r"--grid kk: build\(\) of '.*gain_study.py' has no such parameter; it accepts: k, ref"),
        (["--grid", "k"], "--grid expects KEY=VALUE,VALUE,..., got 'k'"),
        (["--grid", "k=1,,2"], "--grid k: an empty value in '1,,2'"),
        (["--grid", "k=-1,2"], r"--grid k: k = -1(\.0)? is below the minimum 0\.0"),
        (["--grid", "shape=constant,round"], "--grid shape: shape = 'round' is not one of 'constant', 'step'"),
        (["--grid", "k=1,1.0"], "--grid k lists 1.0 more than once"),
        (["--grid", "k=1", "--grid", "k=2"], "--grid k is given twice"),
        (["--grid", "k=1,2", "--set", "k=3"], "k: set both with --set and by the parameter study"),
        (["--samples", "4", "--range", "shape=0:1"], "--range shape: the parameter is str-valued"),
        (["--samples", "4", "--range", "k=2:1"], "--range k: LOW must be below HIGH"),
        (["--samples", "4", "--range", "k=a:b"], "--range k expects LOW:HIGH with two finite numbers"),
        (["--samples", "4", "--range", "k=1"], "--range k expects LOW:HIGH, got '1'"),
        (["--samples", "4", "--range", "k=0:99"], r"--range k: k = 99(\.0)? is above the maximum 50\.0"),
        (["--samples", "4", "--range", "stages=1:2.5"], "--range stages: stages must be an integer, got float 2.5"),
        (["--samples", "0", "--range", "k=1:2"], "--samples must be a whole number of at least 1, got 0"),
        (["--samples", "4"], "--samples needs at least one --range KEY=LOW:HIGH"),
        (["--range", "k=1:2"], "--range k needs --samples N"),
        (["--samples", "6", "--range", "k=1:2", "--method", "sobol"], "--samples 6 with --method sobol: .* use 4 or 8"),
        (["--samples", "4", "--range", "k=1:2", "--grid", "k=1,2"], "k: given both in --grid and in --range"),
        (["--grid", "k=1,2", "--sensitivity", "y_end"], "--sensitivity needs a sample"),
        ([], "nothing to sweep: give --scenarios GLOB"),
        (["--scenario", "medium", "--grid", "k=1"], "unknown scenario 'medium'"),
        (["--scenario", "slow", "--scenarios", "fast", "--grid", "k=1"], "either as --scenarios GLOB ... or as one"),
        (["--samples", "4", "--range", "k=1:2", "--seed", "-1"], "--seed must be a whole number of at least 0"),
    ],
)
def test_bad_study_input_is_one_error_naming_the_flag_and_key(args, message, tmp_path, capsys):
    assert main(["sweep", str(STUDY_FILE), "--out", str(tmp_path / "out"), "--no-progress", *args]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cosim: error: ") and len(err.strip().splitlines()) == 1, err
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # nothing ran
