"""Metrics of a system file's signals, declared in its sidecar ``STEM.cosim.toml``
(cosim/runs/system_study.py, cosim/runs/signal_metrics.py), and a sweep's override keys checked
once before any run. On the C test model ``lag`` (x' = (u - x)/T, y = x, u = 1 from its start,
x(0) = 0: y = 1 - exp(-t/T) exactly at every step, the CS step being exact) in an
OspSystemStructure.xml and an .ssp, so every metric has its analytic value."""

from __future__ import annotations

import csv
import json
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import CosimError
from cosim.master.result import Result
from cosim.runs.runner import run_file
from cosim.runs.schema import SchemaError
from cosim.runs.sweep import sweep_file

STEP, T_END = 2.0**-6, 2.0
METRICS = """
[metrics.y_end]
signal = "lag.y"
kind = "final"
[metrics.y_max]
signal = "lag.y"
kind = "max"
[metrics.y_min]
signal = "lag.y"
kind = "min"
[metrics.y_mean]
signal = "lag.y"
kind = "mean"
[metrics.y_rms]
signal = "lag.y"
kind = "rms"
[metrics.y_settled]
signal = "lag.y"
kind = "settling_time"
band = 0.05
"""


def osp_file(folder: Path, fmu: Path, simulators: str = '<Simulator name="lag" source="lag.fmu"/>') -> Path:
    shutil.copy(fmu, folder / "lag.fmu")
    path = folder / "OspSystemStructure.xml"
    path.write_text(
        '<?xml version="1.0" encoding="utf-8"?>'
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">'
        f"<StartTime>0.0</StartTime><BaseStepSize>{STEP!r}</BaseStepSize><Simulators>{simulators}</Simulators>"
        "<Connections/></OspSystemStructure>"
    )
    return path


@pytest.fixture()
def lag_osp(tmp_path, c_fmu) -> Path:
    path = osp_file(tmp_path, c_fmu("lag", "2.0"))
    (tmp_path / "OspSystemStructure.cosim.toml").write_text(METRICS)
    return path


def expected(T: float) -> dict[str, float]:
    """The metrics of y = 1 - exp(-t/T) on the run's time grid: final, max and min exact; the mean
    and RMS as the trapezoidal rule gives them (their analytic integrals are checked apart); the
    settling time the first grid time after which y stays within 5 % of its change of y_end."""
    t = np.arange(round(T_END / STEP) + 1) * STEP
    y = 1.0 - np.exp(-t / T)
    outside = np.flatnonzero(np.abs(y - y[-1]) > 0.05 * (y[-1] - y[0]))
    return {
        "y_end": y[-1],
        "y_max": y[-1],
        "y_min": 0.0,
        "y_mean": np.trapezoid(y, t) / T_END,
        "y_rms": math.sqrt(np.trapezoid(y * y, t) / T_END),
        "y_settled": t[outside[-1] + 1],
    }


def lag_ssd(annotations: str = "") -> str:
    """An SSD of the lag FMU at resources/lag.fmu, with ``annotations`` (XML) on its root."""
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription version="1.0" name="sys" '
        'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"><ssd:System name="sys"><ssd:Elements>'
        '<ssd:Component name="lag" type="application/x-fmu-sharedlibrary" source="resources/lag.fmu">'
        '<ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>'
        "</ssd:Component></ssd:Elements>"
        f'<ssd:SimulationInformation><ssd:FixedStepMaster description="" stepSize="{STEP!r}"/>'
        '</ssd:SimulationInformation></ssd:System><ssd:DefaultExperiment startTime="0" '
        f'stopTime="{T_END!r}"/>{annotations}</ssd:SystemStructureDescription>\n'
    )


def test_cosim_run_writes_the_sidecars_metrics_into_summary_json(lag_osp, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(lag_osp), "--t-end", str(T_END), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    want = expected(0.5)
    for name, value in want.items():
        assert summary[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
    # against the integrals of the analytic curve: the trapezoidal rule's error, O(h^2)
    T = 0.5
    mean = 1 - T * (1 - math.exp(-T_END / T)) / T_END
    square = T_END - 2 * T * (1 - math.exp(-T_END / T)) + T / 2 * (1 - math.exp(-2 * T_END / T))
    assert abs(summary["y_mean"] - mean) < 1e-4 and abs(summary["y_rms"] - math.sqrt(square / T_END)) < 1e-4
    # the 5 % settling time of a first-order lag: T ln(20) (here on the grid, within one step)
    assert abs(summary["y_settled"] - T * math.log(1 / (0.05 + (1 - 0.05) * math.exp(-T_END / T)))) <= STEP
    assert Result.load(out / "result.npz")["lag.y"][-1, 0] == summary["y_end"]


def test_a_sweep_of_an_ssp_tabulates_the_metrics_of_every_run(lag_osp, tmp_path):
    """The same system as an .ssp archive with its sidecar beside it: metrics.csv has a column per
    metric and a row per run, each the analytic value for its T."""
    archive = tmp_path / "lag.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", lag_ssd())
        z.write(tmp_path / "lag.fmu", "resources/lag.fmu")
    shutil.copy(tmp_path / "OspSystemStructure.cosim.toml", tmp_path / "lag.cosim.toml")
    out = tmp_path / "sweep"
    done = sweep_file(archive, out=out, grid={"lag.T": [0.25, 0.5]}, jobs=2)
    assert sorted(done) == ["lag.T=0.25", "lag.T=0.5"]
    with (out / "metrics.csv").open(newline="") as f:
        rows = {row["scenario"]: row for row in csv.DictReader(f)}
    for name, T in (("lag.T=0.25", 0.25), ("lag.T=0.5", 0.5)):
        for metric, value in expected(T).items():
            assert float(rows[name][metric]) == pytest.approx(value, rel=1e-12, abs=1e-15), (name, metric)
    assert "y_settled" in (out / "metrics.md").read_text()


def test_every_problem_of_a_sidecar_at_once_naming_the_file_and_the_metric(lag_osp, tmp_path):
    sidecar = tmp_path / "OspSystemStructure.cosim.toml"
    sidecar.write_text(
        '[metrics.a]\nsignal = "lag.y"\nkind = "median"\n'
        '[metrics.b]\nkind = "max"\n'
        '[metrics.c]\nsignal = "lag.y"\nkind = "final"\nband = 0.1\n'
        '[metrics.d]\nsignal = "lag.y"\nkind = "max"\nwindow = 2\n'
        '[metrics.e]\nsignal = "lag.y"\nkind = "settling_time"\nband = 1.5\n'
    )
    with pytest.raises(SchemaError) as raised:
        run_file(lag_osp, t_end=T_END, out=tmp_path / "out")
    problems = raised.value.problems
    assert str(sidecar) in str(raised.value) and len(problems) == 5
    assert problems[0].startswith("metrics.a: kind = 'median' is not one of 'final', 'max'")
    assert problems[1] == "metrics.b: missing required key 'signal'"
    assert problems[2] == "metrics.c: band is for kind 'settling_time', not 'final'"
    assert problems[3].startswith("metrics.d: unknown key 'window'")
    assert problems[4] == "metrics.e: band = 1.5 is above the maximum 1.0"


def test_a_misspelt_signal_fails_the_run_before_it_steps_with_close_matches(lag_osp, tmp_path):
    (tmp_path / "OspSystemStructure.cosim.toml").write_text('[metrics.y_end]\nsignal = "lag.yy"\nkind = "final"\n')
    out = tmp_path / "out"
    with pytest.raises(CosimError, match=r"metrics.y_end: no signal 'lag.yy'; did you mean 'lag.y'\?"):
        run_file(lag_osp, t_end=T_END, out=out)
    assert not (out / "result.npz").exists()


def test_a_sweeps_misspelt_keys_are_all_found_before_any_run_with_close_matches(lag_osp, tmp_path):
    out = tmp_path / "sweep"
    with pytest.raises(CosimError) as raised:
        sweep_file(lag_osp, out=out, t_end=T_END, overrides={"lag.TT": 0.3, "lagg.u": 2.0}, grid={"lag.uu": [1, 2]})
    message = str(raised.value)
    assert f"'{lag_osp}' has 3 problem(s)" in message
    assert "--set 'lag.TT': component 'lag' has no parameter or variable 'TT'; did you mean 'lag.T'" in message
    assert "--set 'lagg.u': no component 'lagg' (components: lag); did you mean 'lag.u'" in message
    assert "--grid 'lag.uu': component 'lag' has no parameter or variable 'uu'; did you mean 'lag.u'" in message
    assert not out.exists() or not any(p.is_dir() for p in out.iterdir())  # no run started
    with pytest.raises(CosimError, match=r"--set: 'lag.TT': component 'lag' has no parameter or variable 'TT'; did"):
        run_file(lag_osp, t_end=T_END, out=tmp_path / "run", overrides={"lag.TT": 0.3})  # cosim run: the same


def test_a_dotted_fmu_variable_is_set_on_its_component(tmp_path, c_fmu):
    """``--set body.F_ext.x=1``: the component is the longest name the key starts with ("body"),
    not what precedes the last dot ("body.F_ext"). 1 N on 2 kg for 1 s: p.x = 0.25 m."""
    shutil.copy(c_fmu("body", "2.0"), tmp_path / "body.fmu")
    path = osp_file(tmp_path, c_fmu("lag", "2.0"), '<Simulator name="body" source="body.fmu"/>')
    result, _ = run_file(path, t_end=1.0, out=tmp_path / "out", overrides={"body.F_ext.x": 1.0})
    assert result["body.p.x"][-1, 0] == pytest.approx(0.25, rel=1e-12)


def test_a_metric_of_a_signal_the_run_did_not_record_names_both():
    from cosim.runs.signal_metrics import SignalMetric, compute

    result = Result(np.array([0.0, 1.0]), {"a.y": [1.0, 2.0]})
    assert compute([SignalMetric("m", "a.y", "mean")], result) == {"m": 1.5}
    with pytest.raises(CosimError, match=r"metric m: signal 'b.y' was not recorded \(recorded: a.y\)"):
        compute([SignalMetric("m", "b.y", "final")], result)


def test_an_ssp_file_declares_metrics_in_its_own_annotation(tmp_path, c_fmu):
    """The SSD's annotation of type org.usm-cosim.metrics (a Metric element per metric, in any
    namespace): the same metrics as a sidecar; a name in both, or a band that is no number, is an
    error naming where."""
    (tmp_path / "resources").mkdir()
    shutil.copy(c_fmu("lag", "2.0"), tmp_path / "resources" / "lag.fmu")
    path = tmp_path / "SystemStructure.ssd"
    metrics = (
        '<m:Metric xmlns:m="urn:example" name="y_end" signal="lag.y" kind="final"/>'
        '<Metric name="y_settled" signal="lag.y" kind="settling_time" band="{band}"/>'
    )
    annotation = '<ssd:Annotations><ssc:Annotation type="org.usm-cosim.metrics">{}</ssc:Annotation></ssd:Annotations>'
    path.write_text(lag_ssd(annotation.format(metrics.format(band="0.05"))))
    _, summary = run_file(path, out=tmp_path / "out")
    want = expected(0.5)
    assert summary["y_end"] == pytest.approx(want["y_end"], rel=1e-12) and summary["y_settled"] == want["y_settled"]
    (tmp_path / "SystemStructure.cosim.toml").write_text('[metrics.y_end]\nsignal = "lag.y"\nkind = "max"\n')
    with pytest.raises(SchemaError, match=r"metrics.y_end: declared in '.*SystemStructure.ssd' too; keep one"):
        run_file(path, out=tmp_path / "out")
    (tmp_path / "SystemStructure.cosim.toml").unlink()
    path.write_text(lag_ssd(annotation.format(metrics.format(band="wide"))))
    with pytest.raises(
        SchemaError, match=r"annotation org.usm-cosim.metrics.*metrics.y_settled: band must be a number"
    ):
        run_file(path, out=tmp_path / "out")


def test_a_changed_sidecar_makes_resume_run_the_sweep_again(lag_osp, tmp_path):
    out = tmp_path / "sweep"
    sweep_file(lag_osp, out=out, t_end=T_END, grid={"lag.T": [0.5]})
    stamp = (out / "lag.T=0.5" / "result.npz").stat().st_mtime_ns
    sweep_file(lag_osp, out=out, t_end=T_END, grid={"lag.T": [0.5]}, resume=True)
    assert (out / "lag.T=0.5" / "result.npz").stat().st_mtime_ns == stamp  # the same configuration: skipped
    (tmp_path / "OspSystemStructure.cosim.toml").write_text('[metrics.y_peak]\nsignal = "lag.y"\nkind = "max"\n')
    sweep_file(lag_osp, out=out, t_end=T_END, grid={"lag.T": [0.5]}, resume=True)
    summary = json.loads((out / "lag.T=0.5" / "summary.json").read_text())
    assert summary["y_peak"] == pytest.approx(expected(0.5)["y_max"], rel=1e-12) and "y_end" not in summary
    assert "y_peak" in (out / "metrics.csv").read_text().splitlines()[0]
