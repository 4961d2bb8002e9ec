"""diagrams/path_following.py without long runs: the wiring table, the signal contract, the fixed
joint reference, the summary metrics and the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim import Simulation
from cosim.runs.diagram_file import load_diagram_file
from cosim.errors import CosimError
from cosim.master.result import Result
from components.path_following import heading_quaternion

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"


@pytest.fixture(scope="module")
def module():
    return load_diagram_file(DIAGRAM)


# build parameters -> (the conditions of CONNECTIONS that hold, the number of connections)
WIRING_VARIANTS = {
    "6.2-linear": ({}, {"", "direction control", "no thruster dynamics"}, 16),
    "7.6.2 fixed reference": ({"joint_reference": "zero"}, {"", "no thruster dynamics"}, 13),
    "allocation, thruster dynamics": (
        {"thrust": "allocation", "combination": 3, "thruster_dynamics": True},
        {"", "direction control", "allocation", "thruster dynamics"},
        20,
    ),
    "integral LOS in depth": (
        {"compensation": "ilos-depth"},
        {"", "direction control", "no thruster dynamics", "compensation"},
        18,
    ),
    "7.6.1 z-step, base surge, ILOS, robot": (
        {
            "joint_reference": "z-step",
            "thrust": "surge-base",
            "compensation": "ilos",
            "robot": "robots/tail-thrusters.toml",
        },
        {"", "no thruster dynamics", "compensation"},
        15,
    ),
}


@pytest.mark.parametrize("variant", WIRING_VARIANTS)
def test_the_diagram_is_wired_from_the_connections_table_alone(module, variant):
    """The built diagram's connections are exactly CONNECTIONS's rows whose condition holds, in the
    table's order (no connection made beside the table), and the optional blocks are there exactly
    when their rows are."""
    params, holding, count = WIRING_VARIANTS[variant]
    d = module.build(**params)
    assert d.connections == [(row.source, row.destination) for row in module.CONNECTIONS if row.when in holding]
    assert len(d.connections) == count
    assert ("thruster_dynamics" in d.blocks) == ("thruster dynamics" in holding)
    assert ("compensation" in d.blocks) == ("compensation" in holding)
    assert (type(d.blocks["direction"]).__name__ == "DirectionControl") == ("direction control" in holding)
    d.validate()


def test_every_row_of_the_connections_table_has_a_known_condition_and_is_wired_somewhere(module):
    rows = [(row.source, row.destination) for row in module.CONNECTIONS]
    assert len(set(rows)) == len(rows)
    assert {row.when for row in module.CONNECTIONS} == set(module.WHEN)
    wired = set()
    for params, _, _ in WIRING_VARIANTS.values():
        wired |= set(module.build(**params).connections)
    assert wired == set(rows)


def test_every_scenario_records_the_whole_signal_contract(module):
    """Constructing the simulation checks that each SIMULATION['record'] name (or pattern) is an
    output; ``thruster*.u`` is the thrust command, and the thrust when thruster dynamics is on."""
    for name in module.list_scenarios():
        parameters = module.load_scenario(name)
        sim = Simulation(
            module.build(**parameters),
            module.SIMULATION["step"],
            record=module.SIMULATION["record"],
            record_interval=module.SIMULATION["record_interval"],
        )
        thrust = {"thrusters.u", "thruster_dynamics.u"} if parameters.get("thruster_dynamics") else {"thrusters.u"}
        assert set(sim.recorded) == set(module.SIMULATION["record"]) - {"thruster*.u"} | thrust, name


def test_fixed_reference_holds_its_angles_and_reports_the_pointing_error(module):
    block = module.FixedJointReference("direction", np.arange(8.0), period=None)
    q_e = heading_quaternion(90.0)  # end-effector pointing along +y
    out = block.compute_outputs(0.0, {"q_e": q_e, "x_ref_I": np.array([1.0, 0.0, 0.0])})
    np.testing.assert_array_equal(out["theta_ref"], np.arange(8.0))
    assert out["phi"][0] == pytest.approx(np.pi / 2, abs=1e-12)
    block.set_parameter("theta_ref", np.ones(8))
    np.testing.assert_array_equal(block.compute_outputs(0.0, {"q_e": q_e, "x_ref_I": np.ones(3)})["theta_ref"], 1.0)
    with pytest.raises(CosimError, match="theta_ref"):
        block.set_parameter("theta_ref", np.ones(3))


def test_z_step_scenario_steps_only_the_z_joints(module):
    d = module.build(**module.load_scenario("7.6.1-joint-coupling"))
    np.testing.assert_array_equal(d.blocks["direction"].theta_ref, [1, 0, 1, 0, 1, 0, 1, 0])
    np.testing.assert_array_equal(
        d.blocks["thrusters"].compute_outputs(0.0, {"x": np.r_[np.zeros(3), 1, np.zeros(25)]})["u"], 0.0
    )


def test_metrics_of_a_known_signal(module):
    t = np.arange(0.0, 200.01, 0.05)
    y = np.where(t >= 150.0, 0.3 * np.sin(2 * np.pi * t / 10.0), 5.0)
    z = -1.0 + 0.001 * t
    result = Result(
        t,
        {
            "plant.p_e": np.column_stack([0.5 * t, y, z]),
            "effort.thrust_effort": 2.0 * t,
            "effort.joint_effort": 3.0 * t,
            "effort.thrust_energy": 4.0 * t,
            "effort.joint_energy": 0.5 * t,
        },
    )
    m = module.metrics(result)
    # 900 J over the 100 m the end-effector advanced along x (0.5 m/s for 200 s)
    assert (m["thrust_energy"], m["joint_energy"], m["energy"]) == (800.0, 100.0, 900.0)
    assert m["path_progress"] == pytest.approx(100.0) and m["energy_per_metre"] == pytest.approx(9.0)
    assert m["y_final"] == pytest.approx(y[-1]) and m["z_final"] == pytest.approx(z[-1])
    assert m["y_peak_to_peak_last_50s"] == pytest.approx(0.6, abs=1e-3)
    assert m["z_mean_last_50s"] == pytest.approx(-1.0 + 0.001 * 175.0, abs=1e-9)
    assert (m["thrust_effort"], m["joint_effort"]) == (pytest.approx(400.0), pytest.approx(600.0))


def test_the_study_summarises_with_the_metrics_and_lists_what_the_report_wrote(module, tmp_path):
    res = Simulation(module.build(), 0.001, record=module.SIMULATION["record"], record_interval=0.05).run(0.5)
    summary = module.STUDY.summary_entries(res, tmp_path, {"shape": "linear"}, module.STUDY.scenario("6.2-linear"))
    assert summary["y_final"] == module.metrics(res)["y_final"] and set(module.metrics(res)) <= set(summary)
    assert summary["figures"] and all(Path(p).is_file() for p in summary["figures"])
    assert Path(summary["animation"]).is_file()
    in_sweep = tmp_path / "sweep"  # a run of a sweep: the metrics, no figure (compare draws the sweep's)
    in_sweep.mkdir()
    swept = module.STUDY.summary_entries(res, in_sweep, {"shape": "linear"}, module.STUDY.scenario("6.2-linear"), True)
    assert swept == module.metrics(res) and not list(in_sweep.iterdir())


def test_report_titles_name_the_scenario_and_the_description_it_is_given(module, tmp_path, monkeypatch):
    """The description comes with the scenario (read once, with its parameters): the report reads no
    scenario file, so a description the file does not hold is the one in the title."""
    from components import reporting
    from cosim.runs.scenarios import Scenario

    seen = {}
    monkeypatch.setattr(reporting, "write_figures", lambda result, out, params: seen.update(params) or [])
    monkeypatch.setattr(reporting, "write_animation", lambda result, out, params, usm, **options: None)
    res = Simulation(module.build(), 0.001, record=module.SIMULATION["record"], record_interval=0.05).run(0.1)
    report = module.STUDY.report
    report(res, tmp_path, {}, module.STUDY.scenario("6.4-mode-2"))
    assert seen["scenario"] == "6.4-mode-2" and seen["description"].startswith("6.4 joint control mode 2")
    seen.clear()
    report(res, tmp_path, {}, Scenario("6.4-mode-2", description="not the file's line"))
    assert seen["description"] == "not the file's line"
    seen.clear()
    report(res, tmp_path, {"shape": "uniform"}, None)
    assert "scenario" not in seen and seen["shape"] == "uniform" and seen["variant"] == "standard"
