"""Results: access by name, recording, NPZ/CSV round trips, plots, and the testing helpers."""

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.master.result import Recorder, Result
from cosim.testing import assert_results_equal, check_golden, dependency_versions


def sample_result():
    rec = Recorder({"a.y": 1, "b.x": 3}, capacity=2)  # small capacity: exercises growth
    for k in range(7):
        rec.record(0.1 * k, {"a.y": np.array([np.sin(k)]), "b.x": np.array([k, -k, 1 / 3]), "c.z": np.zeros(1)})
    return rec.result({"step": 0.1})


def test_recorder_shapes_and_names():
    res = sample_result()
    assert res.signals == ["a.y", "b.x"]
    assert res["b.x"].shape == (7, 3) and res["a.y"].shape == (7, 1)
    assert np.array_equal(res.t, 0.1 * np.arange(7))
    with pytest.raises(KeyError, match="no signal 'zz'.*a.y"):
        res["zz"]
    assert res.select(["b.*"]) == ["b.x"]


@pytest.mark.parametrize("suffix", ["npz", "csv"])
def test_save_load_round_trip_is_exact(tmp_path, suffix):
    res = sample_result()
    loaded = Result.load(res.save(tmp_path / f"r.{suffix}"))
    assert_results_equal(loaded, res)
    if suffix == "csv":
        header = (tmp_path / "r.csv").read_text().splitlines()[0]
        assert header == "t,a.y,b.x[0],b.x[1],b.x[2]"
    else:
        assert loaded.meta == {"step": 0.1}


def typed_result():
    t = np.linspace(0.0, 0.3, 4)
    return Result(
        t,
        {
            "plant.x": np.array([0.1, -0.0, 1 / 3, np.pi]),
            "plant.q": np.array([[1e-300, 2.0], [3.5, np.nan], [-np.inf, 5.0], [6.0, 7e300]]),
            "count.n": np.array([0, -3, 2**53, 7], dtype=np.int64),
            "flag.on": np.array([True, False, True, True]),
        },
        {
            "step": 0.1,
            "units": {"plant.x": "m", "plant.q": "rad", "count.n": "1", "flag.on": ""},
            "descriptions": {"plant.x": "position"},
        },
    )


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("suffix", ["npz", "mat", "h5"])
def test_every_value_type_its_units_and_the_meta_come_back_bit_for_bit(tmp_path, suffix):
    """NaN, -0.0, infinities, subnormal-near and huge floats, int64 up to 2**53, booleans."""
    if suffix == "h5":
        pytest.importorskip("h5py")
    res = typed_result()
    loaded = Result.load(res.save(tmp_path / f"r.{suffix}"))
    assert loaded.signals == res.signals and loaded.meta == res.meta
    assert same_bits(loaded.t, res.t)
    for name in res.signals:
        assert same_bits(loaded[name], res[name]), name
    assert loaded.unit("plant.q") == "rad" and loaded.description("plant.x") == "position"


def test_csv_cells_read_back_to_the_same_bits_for_every_kind_of_value(tmp_path):
    """Each number is the shortest decimal that reads back to its bits (orjson's formatting, not
    repr's: 1e-5 is 0.00001), integers and flags as integers, NaN and infinities as repr writes
    them; the file is one csv.reader reads, with csv.writer's header and CRLF line ends."""
    import csv

    t = np.array([0.0, 0.1, 1e-300, 2.5e17, 5e-324])
    reals = np.array(
        [[np.nan, -0.0], [np.inf, -np.inf], [1 / 3, 1e-5], [123456789.0, -2.0], [1e-7, 1.7976931348623157e308]]
    )
    counts = np.array([0, -3, 2**40, 7, -(2**62)], dtype=np.int64)
    flags = np.array([True, False, True, True, False])
    res = Result(t, {"a.x": reals, "b.n": counts, "c.on": flags})
    raw = res.save(tmp_path / "r.csv").read_bytes()
    assert raw.startswith(b"t,a.x[0],a.x[1],b.n,c.on\r\n") and raw.endswith(b"\r\n") and raw.count(b"\r\n") == 6
    with (tmp_path / "r.csv").open(newline="") as f:
        header, *rows = list(csv.reader(f))
    assert rows[0] == ["0.0", "nan", "-0.0", "0", "1"] and rows[1] == ["0.1", "inf", "-inf", "-3", "0"]
    assert rows[2][2] == "0.00001" and rows[4][1] == "1e-7" and rows[3][0] == "2.5e+17"
    cells = np.array(rows, dtype=float)
    assert same_bits(cells[:, 0], t) and same_bits(cells[:, 1:3], reals)
    assert [int(row[3]) for row in rows] == counts.tolist() and [row[4] for row in rows] == ["1", "0", "1", "1", "0"]
    loaded = Result.load(tmp_path / "r.csv")
    assert same_bits(loaded["a.x"], reals) and loaded["b.n"][:, 0].tolist() == counts.tolist()


def test_csv_of_long_runs_of_each_kind_keeps_every_column_in_place(tmp_path):
    """Float, int64 and uint64 signals interleaved, one signal of no column, rows with and without a NaN:
    every cell where csv.writer would put it, every value read back bit for bit."""
    rng = np.random.default_rng(7)
    n = 257
    data = {
        "a.x": rng.standard_normal((n, 3)) * 10.0 ** rng.integers(-30, 30, (n, 3)),
        "b.k": rng.integers(-(2**40), 2**40, (n, 2)),
        "b.big": rng.integers(2**60, 2**62, n, dtype=np.uint64),  # beside int64: not made floats
        "c.none": np.zeros((n, 0)),
        "d.y": rng.standard_normal(n),
        "e.on": rng.random(n) > 0.5,
    }
    data["d.y"][[3, 100]] = [np.nan, -np.inf]
    res = Result(np.arange(n) * 0.001, data)
    loaded = Result.load(res.save(tmp_path / "r.csv"))
    for name in ("a.x", "d.y"):
        assert same_bits(loaded[name], res[name]), name
    assert loaded["b.k"].tolist() == res["b.k"].tolist() and loaded["e.on"].tolist() == res["e.on"].astype(int).tolist()
    assert loaded["b.big"][:, 0].tolist() == res["b.big"][:, 0].tolist()
    assert same_bits(loaded.t, res.t)


def test_recorder_state_restores():
    rec = Recorder({"a.y": 2})
    rec.record(0.0, {"a.y": np.array([1.0, 2.0])})
    snap = rec.get_state()
    rec.record(0.1, {"a.y": np.array([3.0, 4.0])})
    rec.set_state(snap)
    assert len(rec) == 1 and np.array_equal(rec.result()["a.y"], [[1.0, 2.0]])


def test_assert_results_equal_names_first_difference():
    a = sample_result()
    data = {n: a[n].copy() for n in a.signals}
    data["b.x"][4, 2] += 1e-6
    b = Result(a.t, data)
    with pytest.raises(AssertionError, match=r"b\.x\[2\].*index 4 \(t = 0\.4 s\)"):
        assert_results_equal(b, a)
    assert_results_equal(b, a, atol=1e-5)


def test_golden_trace_write_compare_and_drift(tmp_path):
    res = sample_result()
    path = tmp_path / "golden.npz"
    with pytest.raises(AssertionError, match="does not exist"):
        check_golden(res, path, update=False)
    check_golden(res, path, update=True)
    check_golden(res, path, update=False)
    data = {n: res[n] * (1 + 1e-3) for n in res.signals}
    with pytest.raises(AssertionError, match="drifted from golden"):
        check_golden(Result(res.t, data), path, update=False)


def drifted(res):
    return Result(res.t, {n: res[n] * (1 + 1e-3) for n in res.signals})


def rewrite_versions(path, versions):
    """Rewrite the golden trace at ``path`` with ``meta["dependency_versions"] = versions``
    (deleted when None), as a file written with other versions, or before they were recorded, is."""
    golden = Result.load(path)
    meta = dict(golden.meta)
    if versions is None:
        del meta["dependency_versions"]
    else:
        meta["dependency_versions"] = versions
    Result(golden.t, {n: golden[n] for n in golden.signals}, meta).save(path)


def test_dependency_versions_names_the_running_ones_and_an_absent_package_as_none(monkeypatch):
    import platform
    from importlib import metadata

    import numba
    import scipy

    versions = dependency_versions()
    assert versions["numpy"] == np.__version__ and versions["numba"] == numba.__version__
    assert versions["scipy"] == scipy.__version__
    assert versions["python"] == platform.python_version() and versions["machine"] == platform.machine()
    real_version = metadata.version

    def without_fmpy(name):
        if name == "fmpy":
            raise metadata.PackageNotFoundError(name)
        return real_version(name)

    monkeypatch.setattr(metadata, "version", without_fmpy)
    assert dependency_versions()["fmpy"] is None


def test_golden_trace_records_the_versions_it_was_written_with_and_keeps_the_meta(tmp_path):
    path = tmp_path / "golden.npz"
    check_golden(sample_result(), path, update=True)
    meta = Result.load(path).meta
    assert meta["dependency_versions"] == dependency_versions()
    assert set(meta["dependency_versions"]) == {"python", "numpy", "numba", "scipy", "fmpy", "machine"}
    assert meta["step"] == 0.1


def test_golden_drift_names_the_versions_that_differ_from_the_running_ones(tmp_path):
    res = sample_result()
    path = tmp_path / "golden.npz"
    check_golden(res, path, update=True)
    running = dependency_versions()
    rewrite_versions(path, {**running, "numpy": "1.0.0", "fmpy": None})
    with pytest.raises(AssertionError) as failure:
        check_golden(drifted(res), path, update=False)
    message = str(failure.value)
    assert "signal 'a.y' differs first at index 1" in message
    assert f"written with numpy 1.0.0, running {running['numpy']}; fmpy absent, running {running['fmpy']}:" in message
    assert "numba" not in message and "scipy" not in message
    assert "COSIM_UPDATE_GOLDEN=1" in message


def test_golden_drift_with_the_same_versions_says_the_results_changed(tmp_path):
    res = sample_result()
    path = tmp_path / "golden.npz"
    check_golden(res, path, update=True)
    with pytest.raises(AssertionError, match="written with the running versions .*numpy .*change of results"):
        check_golden(drifted(res), path, update=False)


def test_golden_drift_from_a_trace_without_versions_says_it_records_none(tmp_path):
    res = sample_result()
    path = tmp_path / "golden.npz"
    check_golden(res, path, update=True)
    rewrite_versions(path, None)
    with pytest.raises(AssertionError, match="records no dependency versions.*COSIM_UPDATE_GOLDEN=1"):
        check_golden(drifted(res), path, update=False)


@pytest.mark.parametrize("versions", [{"numpy": "1.0.0", "numba": "0.1", "machine": "riscv"}, None])
def test_golden_trace_that_agrees_passes_whatever_its_versions(tmp_path, versions):
    res = sample_result()
    path = tmp_path / "golden.npz"
    check_golden(res, path, update=True)
    rewrite_versions(path, versions)
    check_golden(res, path, update=False)


def test_plot_helper(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    fig = sample_result().plot(["b.*"], title="b")
    assert len(fig.axes[0].lines) == 3
    fig.savefig(tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_drive_block_steps_like_a_master_and_traces_compare_bit_for_bit():
    from cosim.library import Integrator
    from cosim.testing import assert_traces_equal, drive_block

    def ramp(t):
        return {"u": np.array([2.0 * t])}

    trace = drive_block(Integrator("i", x0=1.0), ramp, 10, 0.1)
    assert len(trace) == 11 and trace[0]["y"][0] == 1.0
    # the held input 2 t_k over each step: y_k = 1 + 0.1 * sum_{j<k} 0.2 j
    assert trace[10]["y"][0] == pytest.approx(1.0 + 0.02 * 45)
    assert_traces_equal(trace, drive_block(Integrator("j", x0=1.0), ramp, 10, 0.1))
    with pytest.raises(AssertionError, match="y differs at step 1"):
        assert_traces_equal(trace, drive_block(Integrator("k", x0=1.0), lambda t: {"u": np.ones(1)}, 10, 0.1))


# ----- units ---------------------------------------------------------------------------------------
def test_a_simulation_records_the_units_and_descriptions_of_its_output_ports():
    from cosim import Diagram
    from cosim.library import Constant, Step
    from cosim.master.simulation import Simulation

    d = Diagram("units")
    d.add(Constant("src", value=[1.0, 2.0], unit="m"))
    d.add(Step("step", 0.1))
    sim = Simulation(d, step=0.1, record=["src.*"])
    try:
        res = sim.run(0.2)
    finally:
        sim.terminate()
    assert res.unit("src.y") == "m" and res.description("src.y") == "the constant value"
    assert res.meta["units"] == {"src.y": "m"}  # the recorded signals only
    with pytest.raises(KeyError, match="no signal 'step.y'"):
        res.unit("step.y")


def test_csv_units_go_to_a_sidecar_that_load_reads_back(tmp_path):
    res = sample_result()
    res.meta.update(units={"a.y": "m", "b.x": "N"}, descriptions={"b.x": "force, x y z"})
    path = res.save(tmp_path / "r.csv")
    assert (tmp_path / "r.csv").read_text().splitlines()[0] == "t,a.y,b.x[0],b.x[1],b.x[2]"  # as before
    rows = (tmp_path / "r.units.csv").read_text().splitlines()
    assert rows[:3] == ["column,unit,description", "t,s,time", "a.y,m,"]
    assert rows[3] == 'b.x[0],N,"force, x y z"' and len(rows) == 6
    loaded = Result.load(path)
    assert loaded.unit("a.y") == "m" and loaded.unit("b.x") == "N" and loaded.description("b.x") == "force, x y z"
    Result(res.t, {n: res[n] for n in res.signals}).save(path)  # no units: no stale sidecar beside it
    assert not (tmp_path / "r.units.csv").exists() and Result.load(path).unit("a.y") == ""


def test_a_units_sidecar_that_misses_a_column_is_an_error_naming_both_files(tmp_path):
    res = sample_result()
    res.meta["units"] = {"a.y": "m", "b.x": "N"}
    path = res.save(tmp_path / "r.csv")
    sidecar = tmp_path / "r.units.csv"
    sidecar.write_text("\n".join(sidecar.read_text().splitlines()[:3]) + "\n")
    with pytest.raises(CosimError, match=r"r.units.csv' has no row for column 'b.x\[0\]' of '.*r.csv'"):
        Result.load(path)


def test_an_unknown_suffix_is_an_error_listing_the_formats(tmp_path):
    with pytest.raises(CosimError, match=r"use a .npz, .csv, .mat, .h5 file name"):
        sample_result().save(tmp_path / "r.parquet")
