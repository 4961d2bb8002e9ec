"""The ecco method (cosim/master/ecco.py) and its OSP form (cosim/ssp/osp.py), against libcosim's
ecco algorithm (libcosimpy 0.0.6) on our own C FMUs.

The system (fmus/testmodels/oscillator.py): the C models ``body`` and ``spring`` joined by one power
bond along x, a mass on a spring with an exact solution. Tolerance against libcosim: **bit for bit**,
step sizes and results, at every point before the end of the run (libcosim has no breakpoints and
steps past the end; our last step ends there). The same algorithm on the same nanosecond grid: the
FMUs get the same communication points and step sizes (``(N0 + n) / 1e9``, libcosim's conversion),
so the same inputs give the same outputs; the controller's powers come from ``cosim.portable``
instead of ``std::pow``, which could move a truncated nanosecond only if a product landed within an
ulp of a whole one (it does not in these runs: the tests would fail).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cosim import Simulation
from cosim.errors import CosimError
from cosim.master.ecco import EccoConfiguration, PowerBond
from cosim.ssp import SystemFileError, read_system
from cosim.testing import two_mass_error, two_mass_oscillator
from fmus.testmodels.oscillator import oscillator_error, write_oscillator_system

VARIABLES = {"body": ["p.x", "v.x"], "spring": ["F.x"]}
COLUMNS = {"body.p.x": "body.p_x", "body.v.x": "body.v_x", "spring.F.x": "spring.F_x"}
BOND = PowerBond("linear", ("body.F_x", "body.v_x"), ("spring.v_x", "spring.F_x"))
NATIVE_BOND = PowerBond("coupling", ("mass1.F", "mass1.v"), ("mass2.v_c", "mass2.F_c"))


@pytest.fixture
def system(tmp_path, c_fmu):
    """write(folder name, **write_oscillator_system options) -> the OspSystemStructure.xml path."""
    fmu_dir = c_fmu("body", "2.0").parent

    def write(name: str = "ecco", **options):
        return write_oscillator_system(tmp_path / name, fmu_dir=fmu_dir, **options)

    return write


def our_run(path, t_end: float):
    system = read_system(path)
    simulation = Simulation(system.diagram, **system.simulation)
    try:
        return simulation.run(t_end)
    finally:
        simulation.terminate()


def libcosim_run(path, t_end: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """libcosim's ecco on the same file: the times [ns] after each step up to ``t_end`` and the
    variables there (``CosimExecution.from_osp_config_file``, a last-value observer)."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_osp_config_file(str(path))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    references = {s: {v.name.decode(): v.reference for v in execution.slave_variables(index[s])} for s in VARIABLES}
    times, rows = [], {f"{s}.{v}": [] for s, names in VARIABLES.items() for v in names}
    while True:
        assert execution.step(1)
        times.append(execution.status().current_time)
        if times[-1] > round(t_end * 1e9):
            break
        for simulator, names in VARIABLES.items():
            values = observer.last_real_values(index[simulator], [references[simulator][n] for n in names])
            for name, value in zip(names, values):
                rows[f"{simulator}.{name}"].append(value)
    return np.array(times[:-1], dtype=np.int64), {k: np.array(v) for k, v in rows.items()}


def assert_as_libcosim(path, t_end: float, t0: float = 0.0) -> None:
    ours = our_run(path, t_end)
    times, theirs = libcosim_run(path, t_end)
    inner = ours.t[1:-1]  # after t0, before the end (libcosim steps past it)
    assert len(inner) > 50
    np.testing.assert_array_equal(np.rint(inner * 1e9).astype(np.int64), times[: len(inner)])
    for variable, column in COLUMNS.items():
        np.testing.assert_array_equal(ours[column][1:-1, 0], theirs[variable][: len(inner)], err_msg=variable)
    assert ours.meta["steps"]["macro_steps"] == len(inner) + 1


# ----- against libcosim --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "options",
    [
        {},  # the absolute tolerance governs: the step grows, at the change-rate limit first
        {"ecco": {"RelativeTolerance": 0.5, "AbsoluteTolerance": 1e-7}},  # the relative one: it shrinks
        {"t0": 0.5, "ecco": {"MaximumStepSize": 0.02}},  # a start time, the step at its bound
    ],
    ids=["atol", "rtol", "t0-max-step"],
)
def test_ecco_takes_libcosims_steps_with_libcosims_results_bit_for_bit(system, options):
    t0 = options.get("t0", 0.0)
    assert_as_libcosim(system(**options), t0 + 2.0, t0)


def test_the_python_bond_runs_as_the_osp_file_does_bit_for_bit(system):
    path = system()
    from_file = our_run(path, 1.0)
    built = read_system(path)
    settings = {k: v for k, v in built.simulation.items() if k not in ("power_bonds", "method", "t0")}
    assert settings == {
        "step": 1e-3,
        "safety_factor": 0.8,
        "min_step": 1e-4,
        "max_step": 0.05,
        "min_change_rate": 0.2,
        "max_change_rate": 1.5,
        "p_gain": 0.2,
        "i_gain": 0.15,
        "rtol": 1e-4,
        "atol": 1e-4,
    }
    simulation = Simulation(built.diagram, method="ecco", power_bonds=[BOND], **settings)
    try:
        by_hand = simulation.run(1.0)
    finally:
        simulation.terminate()
    np.testing.assert_array_equal(from_file.t, by_hand.t)
    for column in COLUMNS.values():
        np.testing.assert_array_equal(from_file[column], by_hand[column])
    assert from_file.meta["steps"] == by_hand.meta["steps"]


def test_the_error_follows_the_tolerance_and_is_measured_against_the_exact_solution(system):
    errors, steps = [], []
    for atol in (1e-3, 1e-4, 1e-5):
        result = our_run(system(f"atol{atol:g}", ecco={"AbsoluteTolerance": atol}), 4.0)
        errors.append(oscillator_error(result.t, result["body.p_x"][:, 0]))
        steps.append(result.meta["steps"]["macro_steps"])
    assert steps[0] < steps[1] < steps[2]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.05


# ----- the controller ----------------------------------------------------------------------------------
def controller(**settings):
    simulation = Simulation(two_mass_oscillator(), 1e-3, method="ecco", power_bonds=[NATIVE_BOND], **settings)
    return simulation, simulation.adaptive


def test_the_step_grows_when_the_residual_is_small_and_shrinks_when_it_is_large():
    _, ecco = controller(min_change_rate=0.2, max_change_rate=1.5, max_step=0.05, atol=1e-4, rtol=0.0)
    ecco.adjust(1e-3, [1e-4])  # 1e-7 J against 1e-4 J: eps = 1e-3, the gain 8.4, cut to 1.5
    assert ecco.ticks == 1_500_000
    ecco.adjust(1.5e-3, [1.0])  # eps = 15: 0.8 * 15^-0.35 * 1e-3^0.2 = 0.080, cut to 0.2
    assert ecco.ticks == 300_000
    ecco.adjust(3e-4, [0.3])  # eps = 0.9 after 15: 0.8 * 0.9^-0.35 * 15^0.2 = 1.44, within the rates
    gain = 0.8 * 0.9**-0.35 * 15**0.2
    assert ecco.ticks == int(gain * 3e-4 * 1e9)
    assert 1.4 < gain < 1.5


def test_the_step_bounds_and_a_zero_error_are_honoured():
    _, ecco = controller(min_step=5e-4, max_step=2e-3, min_change_rate=0.01, max_change_rate=10.0, rtol=0.0)
    ecco.adjust(1e-3, [1e-6])
    assert ecco.ticks == 2_000_000  # max_step
    ecco.adjust(2e-3, [100.0])
    assert ecco.ticks == 500_000  # min_step
    before = ecco.error_before
    ecco.adjust(5e-4, [0.0])  # zero error: the step is kept and the error remembered as 0
    assert ecco.ticks == 500_000 and ecco.error_before == 0.0 != before
    ecco.adjust(5e-4, [1.0])  # after a zero error: kept once more, as libcosim does
    assert ecco.ticks == 500_000 and ecco.error_before > 0


def test_the_estimate_is_the_rms_of_the_bonds_energy_residuals_scaled_by_the_largest():
    _, ecco = controller(atol=1e-3, rtol=0.5)
    dt, residuals = 2e-3, [1.0, 3.0]
    level = 3.0 * dt
    expected = math.sqrt(((1.0 * dt / (1e-3 + 0.5 * level)) ** 2 + (3.0 * dt / (1e-3 + 0.5 * level)) ** 2) / 2)
    assert ecco.error(dt, residuals) == pytest.approx(expected, rel=1e-15)


def test_the_first_step_is_kept_and_the_run_reports_steps_and_bond_energies():
    simulation, _ = controller(min_change_rate=0.2, max_change_rate=1.5, max_step=0.02)
    result = simulation.run(1.0)
    steps = np.diff(np.rint(result.t * 1e9).astype(np.int64))
    assert steps[0] == steps[1] == 1_000_000  # adjusted after the second step, as libcosim
    assert steps[2] != steps[1]
    report = result.meta["steps"]
    assert report["macro_steps"] == len(steps)
    assert report["step_min"] == steps.min() * 1e-9 and report["step_max"] == steps.max() * 1e-9
    energy = report["power_bonds"]["coupling"]
    assert energy["energy_residual"] == energy["energy_a"] - energy["energy_b"]
    assert result.meta["step_control"]["power_bonds"] == [NATIVE_BOND.plain()]
    assert two_mass_error(result) < 0.5


# ----- determinism ---------------------------------------------------------------------------------------
def test_reruns_and_a_resumed_checkpoint_give_the_same_bits():
    settings = {"min_change_rate": 0.2, "max_change_rate": 1.5, "max_step": 0.02}
    one = controller(**settings)[0].run(2.0)
    again, _ = controller(**settings)
    again.run(2.0, progress=lambda t, _: again.request_stop() if t > 0.7 else None)
    assert 0.7 < again.t < 2.0
    checkpoint = json.loads(json.dumps(again.save_checkpoint(), default=lambda a: a.tolist()))
    again.run(2.0, max_steps=30)
    resumed, _ = controller(**settings)
    resumed.restore_checkpoint(checkpoint)
    two = resumed.run(2.0)
    rerun = controller(**settings)[0].run(2.0)
    for other in (two, rerun):
        np.testing.assert_array_equal(one.t, other.t)
        for name in one.signals:
            np.testing.assert_array_equal(one[name], other[name], err_msg=name)
        assert one.meta["steps"] == other.meta["steps"]


def test_an_interrupted_cosim_run_of_the_osp_file_resumes_bit_for_bit(system, tmp_path):
    """``cosim run`` of the ecco file, stopped by a signal mid-run and resumed from its checkpoint
    (the FMUs' states and the controller's): the same points and values as the whole run."""
    import os
    import signal

    from cosim.errors import Interrupted
    from cosim.runs.runner import resume_run, run_file

    path = system()
    whole, _ = run_file(path, t_end=2.0, out=tmp_path / "whole")

    def interrupt(t, t_end):
        if t >= 0.8:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted) as info:
        run_file(path, t_end=2.0, out=tmp_path / "cut", progress=interrupt, handle_signals=True)
    assert 0.8 <= info.value.summary["t_reached"] < 2.0
    resumed, _ = resume_run(tmp_path / "cut")
    np.testing.assert_array_equal(resumed.t, whole.t)
    for signal_name in whole.signals:
        np.testing.assert_array_equal(resumed[signal_name], whole[signal_name], err_msg=signal_name)
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["macro_steps"] == whole.meta["steps"]["macro_steps"]


def test_a_sweep_in_two_processes_equals_the_serial_one_and_reports_its_steps(system, tmp_path):
    from cosim.master.result import Result
    from cosim.runs.executors import SerialExecutor
    from cosim.runs.sweep import sweep_file

    path = system()
    grid = {"spring.d.x": [0.1, 0.2]}
    parallel = sweep_file(path, out=tmp_path / "parallel", jobs=2, grid=grid, t_end=1.0)
    serial = sweep_file(path, out=tmp_path / "serial", executor=SerialExecutor(), grid=grid, t_end=1.0)
    assert sorted(parallel) == sorted(serial) and len(serial) == 2
    for name, summary in serial.items():
        a, b = (Result.load(tmp_path / kind / name / "result.npz") for kind in ("parallel", "serial"))
        np.testing.assert_array_equal(a.t, b.t)
        for signal in a.signals:
            np.testing.assert_array_equal(a[signal], b[signal], err_msg=f"{name} {signal}")
        assert summary["macro_steps"] == parallel[name]["macro_steps"] > 50
        assert 1e-4 <= summary["step_min"] < summary["step_max"] <= 0.05
        assert summary["power_bonds"]["linear"] == parallel[name]["power_bonds"]["linear"]
    steps = sorted(s["macro_steps"] for s in serial.values())
    assert steps[0] != steps[1]  # the larger stretch asks for other steps


# ----- bad input -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "settings, message",
    [
        ({"power_bonds": None}, "method='ecco' needs power_bonds"),
        ({"power_bonds": []}, "at least one power bond"),
        ({"power_bonds": [NATIVE_BOND, NATIVE_BOND]}, "'coupling' given more than once"),
        (
            {"power_bonds": [PowerBond("x", ("mass1.v", "mass1.v"), ("mass2.v_c", "mass2.F_c"))]},
            "power bond 'x': 'mass1.v' is not an input of block 'mass1' \\(it is an output",
        ),
        (
            {"power_bonds": [PowerBond("x", ("mass1.F", "mass1.v"), ("mass2.x_c", "mass2.F_c"))]},
            "power bond 'x': side b's input mass2.x_c\\[0\\] is fed by mass1.x\\[0\\], not by side a's output "
            "mass1.v\\[0\\]",
        ),
        (
            {"power_bonds": [PowerBond("x", ("mass9.F", "mass1.v"), ("mass2.v_c", "mass2.F_c"))]},
            "power bond 'x': no block 'mass9'",
        ),
        ({"power_bonds": [{"name": "x", "a": ["mass1.F"]}]}, "power bond 0 must be a cosim.PowerBond or a mapping"),
        (
            {"power_bonds": [PowerBond("x", ("mass1.F", ["mass1.v", "mass1.x"]), ("mass2.v_c", "mass2.F_c"))]},
            "power bond 'x': side a's inputs mass1.F have 1 element\\(s\\) and its outputs mass1.v, mass1.x 2",
        ),
        ({"min_step": 1e-2, "max_step": 1e-3}, "min_step = 0.01 s is above max_step = 0.001 s"),
        ({"min_step": 1e-2}, "step = 0.001 s \\(the first step of the ecco method\\) must lie within"),
        ({"min_change_rate": 2.0, "max_change_rate": 1.5}, "min_change_rate = 2.0 is above max_change_rate"),
        ({"safety_factor": 0.0}, "safety_factor of the ecco method must be positive"),
        ({"atol": float("nan")}, "atol of the ecco method must be a finite number"),
        ({"atol": 0.0, "rtol": 0.0}, "atol and rtol of the ecco method are both 0"),
        ({"rollback": False}, "rollback do not apply to method='ecco'"),
        ({"extrapolation": 1}, "method='ecco' holds the inputs"),
    ],
)
def test_bad_settings_are_named(settings, message):
    settings = {"power_bonds": [NATIVE_BOND], **settings}
    with pytest.raises(CosimError, match=message):
        Simulation(two_mass_oscillator(), 1e-3, method="ecco", **settings)


def test_power_bonds_and_ecco_settings_are_refused_for_other_methods():
    with pytest.raises(CosimError, match="power_bonds apply to method='ecco' only, not to method='jacobi'"):
        Simulation(two_mass_oscillator(), 1e-3, power_bonds=[NATIVE_BOND])
    with pytest.raises(CosimError, match="p_gain do not apply to method='adaptive'"):
        Simulation(two_mass_oscillator(), 1e-3, method="adaptive", p_gain=0.1)
    with pytest.raises(CosimError, match="safety_factor apply to method='adaptive' or 'ecco' only"):
        Simulation(two_mass_oscillator(), 1e-3, safety_factor=0.9)
    assert EccoConfiguration().max_change_rate == 0.2  # libcosimpy's EccoParams


def edit(path, old: str, new: str):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("IntegralGain>", "Integral>", "<EccoConfiguration>: unknown element <Integral>"),
        ("<SafetyFactor>0.8</SafetyFactor>", "", "missing <SafetyFactor> \\(libcosim requires all ten\\)"),
        ("<StepSize>0.001<", "<StepSize>fast<", "<StepSize> 'fast' is not a number"),
        (
            'causality="output"/>\n    </VariableConnection>\n    <V',
            'causality="input"/>\n    </VariableConnection>\n    <V',
            "power bond 'linear': spring.F_x is an output, not an input",
        ),
        (
            '<VariableConnection powerBond="linear">\n      <Variable simulator="spring"',
            '<VariableConnection powerBond="other">\n      <Variable simulator="spring"',
            "power bond 'linear': named on 1 connection",
        ),
        ("<Algorithm>ecco", "<Algorithm>eco", "unknown algorithm 'eco'"),
    ],
    ids=["unknown-element", "missing-element", "not-a-number", "causality", "one-connection", "algorithm"],
)
def test_bad_osp_files_are_errors_naming_the_element(system, old, new, message):
    path = edit(system(), old, new)
    with pytest.raises(SystemFileError, match=message) as raised:
        read_system(path)
    assert str(path) in str(raised.value)


def test_an_ecco_file_without_bonds_or_configuration_is_refused(system):
    path = edit(system(), ' powerBond="linear"', "")
    with pytest.raises(SystemFileError, match="ecco needs power bonds"):
        read_system(path)
    text = path.read_text()
    path.write_text(text[: text.index("  <EccoConfiguration>")] + "</OspSystemStructure>\n")
    with pytest.raises(SystemFileError, match="<EccoConfiguration>: missing"):
        read_system(path)


def test_a_fixed_step_file_ignores_its_bonds_and_ecco_configuration_as_libcosim_does(system):
    path = system(algorithm="fixedStep")
    built = read_system(path)
    assert built.simulation == {"t0": 0.0, "step": 1e-3}
    for block in built.components.values():
        block.terminate()


def test_a_bond_of_two_group_connections_pairs_their_variables_and_runs_as_the_variable_bond(system):
    """Our extension (libcosim cannot read a group bond): the Force groups one way, the
    LinearVelocity groups the other; y stays at rest, so x runs as the one-variable bond does."""
    from fmus.testmodels.oscillator import BOND

    groups = (
        '\n    <VariableGroupConnection powerBond="linear"><VariableGroup simulator="body" name="force"/>'
        '<VariableGroup simulator="spring" name="force"/></VariableGroupConnection>'
        '\n    <VariableGroupConnection powerBond="linear"><VariableGroup simulator="spring" name="velocity"/>'
        '<VariableGroup simulator="body" name="velocity"/></VariableGroupConnection>'
    )
    path = edit(system("groups"), BOND, groups)
    built = read_system(path)
    for block in built.components.values():
        block.terminate()
    assert built.simulation["power_bonds"] == [
        {
            "name": "linear",
            "a": [["body.F_x", "body.F_y"], ["body.v_x", "body.v_y"]],
            "b": [["spring.v_x", "spring.v_y"], ["spring.F_x", "spring.F_y"]],
        }
    ]
    by_groups, by_variables = our_run(path, 1.0), our_run(system(), 1.0)
    np.testing.assert_array_equal(by_groups.t, by_variables.t)
    np.testing.assert_array_equal(by_groups["body.p_x"], by_variables["body.p_x"])
