"""``cosim run/sweep --format`` and ``--record``: which result files a run folder holds, read back bit
for bit, with the units of the ports (also of a system file's FMUs), and which signals are in them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat

from cosim.cli import main
from cosim.errors import CosimError
from cosim.master.result import Result
from cosim.runs.out_folder import stored_result
from cosim.runs.runner import resume_run, run_file
from cosim.runs.sweep import sweep_file
from processes import SLOW_LOOP
from test_master_result import same_bits
from test_ssp_read import component, write_ssd

FIRST_ORDER = Path(__file__).resolve().parents[1] / "diagrams" / "first_order.py"


def assert_same_bits(a: Result, b: Result) -> None:
    assert a.signals == b.signals and same_bits(a.t, b.t)
    for name in a.signals:
        assert same_bits(a[name], b[name]), name


def test_every_format_asked_for_is_written_listed_and_reads_back_bit_for_bit(tmp_path):
    pytest.importorskip("h5py")
    res, summary = run_file(FIRST_ORDER, t_end=0.05, out=tmp_path, formats=("mat", "h5", "csv"))
    assert summary["files"][:4] == ["result.mat", "result.h5", "result.csv", "result.units.csv"]
    stored = json.loads((tmp_path / "summary.json").read_text())
    assert not (tmp_path / "result.npz").exists() and stored["config"]["formats"] == ["mat", "h5", "csv"]
    for name in ("result.mat", "result.h5", "result.csv"):
        assert_same_bits(Result.load(tmp_path / name), res)
    assert stored_result(tmp_path, summary) == tmp_path / "result.mat"
    assert (
        Result.load(tmp_path / "result.mat").meta["units"] == res.meta["units"] == {name: "1" for name in res.signals}
    )


def test_the_cli_takes_a_comma_separated_list_and_names_a_format_it_does_not_know(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(["run", str(FIRST_ORDER), "--t-end", "0.05", "--out", str(out), "--no-progress", "--format", "mat"]) == 0
    )
    written = json.loads((out / "summary.json").read_text())
    assert [f for f in written["files"] if f.startswith("result")] == ["result.mat"]
    capsys.readouterr()
    assert main(["run", str(FIRST_ORDER), "--out", str(out), "--format", "csv,xls"]) == 1
    err = capsys.readouterr().err
    assert "--format takes a comma-separated list of npz, csv, mat, h5" in err and "'xls' unknown" in err
    assert (out / "result.mat").exists()  # a refused run touches nothing


def test_a_resumed_run_keeps_the_formats_of_its_start_and_refuses_new_ones(tmp_path):
    with pytest.raises(CosimError, match="from its checkpoint; drop record, formats"):
        resume_run(tmp_path, formats=("mat",), record=("plant.*",))
    assert main(["run", "--resume", str(tmp_path), "--format", "mat"]) == 1


def test_record_chooses_the_signals_of_a_diagram_file_and_names_a_pattern_that_matches_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(FIRST_ORDER), "--t-end", "0.05", "--out", str(out), "--record", "plant.*", "k.y"]) == 0
    res = Result.load(out / "result.npz")
    assert res.signals == ["k.y", "plant.y"] and len(res) == 51
    assert json.loads((out / "summary.json").read_text())["config"]["options"]["record"] == ["plant.*", "k.y"]
    capsys.readouterr()
    assert main(["run", str(FIRST_ORDER), "--t-end", "0.05", "--out", str(out), "--record", "nothing.*"]) == 1
    assert "record pattern 'nothing.*' matches no output" in capsys.readouterr().err


def test_record_and_units_of_a_system_file(tmp_path, c_fmu):
    """A system file has no SIMULATION['record']: --record chooses; the FMU's units reach every file."""
    (tmp_path / "resources").mkdir()
    shutil.copy(c_fmu("ball", "2.0"), tmp_path / "resources" / "ball.fmu")
    path = write_ssd(tmp_path, [component("ball", "ball.fmu")], [], step=0.01, stop=0.3)
    out = tmp_path / "out"
    assert (
        main(["run", str(path), "--out", str(out), "--no-progress", "--record", "ball.h", "--format", "csv,mat"]) == 0
    )
    res = Result.load(out / "result.csv")
    assert res.signals == ["ball.h"] and res.unit("ball.h") == "m"
    assert res.description("ball.h") == "height above the floor (state)"
    np.testing.assert_allclose(res["ball.h"][:, 0], 1.0 - 9.81 / 2 * res.t**2, rtol=1e-12)  # before the bounce
    mat = loadmat(out / "result.mat")
    assert ["".join(chars).rstrip() for chars in zip(*mat["description"])] == [
        "Time [s]",
        "height above the floor (state) [m]",
    ]
    assert_same_bits(Result.load(out / "result.mat"), res)


def test_a_sweep_writes_the_formats_into_each_run_and_resume_reruns_a_run_without_them(tmp_path):
    out = tmp_path / "sweep"
    summaries = sweep_file(SLOW_LOOP, ["ok-*"], out=out, jobs=1, t_end=0.1, formats=("mat",), record=("plant.y",))
    assert sorted(summaries) == ["ok-fast", "ok-slow"]
    for name, summary in summaries.items():
        assert [f for f in summary["files"] if f.startswith("result")] == ["result.mat"]
        assert Result.load(out / name / "result.mat").signals == ["plant.y"]
    stamps = {name: (out / name / "result.mat").stat().st_mtime_ns for name in summaries}
    sweep_file(SLOW_LOOP, ["ok-*"], out=out, jobs=1, t_end=0.1, formats=("mat",), record=("plant.y",), resume=True)
    assert {name: (out / name / "result.mat").stat().st_mtime_ns for name in summaries} == stamps  # skipped
    sweep_file(SLOW_LOOP, ["ok-*"], out=out, jobs=1, t_end=0.1, formats=("npz",), record=("plant.y",), resume=True)
    for name in summaries:  # another format is another configuration: run again, not skipped
        assert (out / name / "result.npz").exists() and not (out / name / "result.mat").exists()


def test_the_flags_are_in_the_help_and_the_cli_docstring(capsys):
    import cosim.cli

    for command, flags in (("run", ("--format", "--record", "--real-time")), ("sweep", ("--format", "--record"))):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        for flag in flags:
            assert flag in text and flag in cosim.cli.__doc__, (command, flag)


def test_fmpy_reads_our_csv_as_it_was_with_the_units_beside_it(tmp_path):
    """The units go to a sidecar so that readers of FMI cross-check CSV files (fmpy.util.read_csv)
    read result.csv as before: the same columns and the same bits."""
    from fmpy.util import read_csv

    res, _ = run_file(FIRST_ORDER, t_end=0.05, out=tmp_path, formats=("csv",))
    theirs = read_csv(tmp_path / "result.csv")
    assert list(theirs.dtype.names) == ["t", *res.signals]
    assert same_bits(theirs["t"], res.t)
    for name in res.signals:
        assert same_bits(theirs[name], res[name][:, 0]), name
