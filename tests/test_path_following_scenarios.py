"""The scenario files of diagrams/path_following.py: complete, valid, and bad files reported in full."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest

from cosim.runs.diagram_file import build_diagram, load_diagram_file
from cosim.errors import CosimError
from cosim.runs.schema import SchemaError

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"

SPEC_SECTION_6 = (
    ["6.2-uniform", "6.2-linear"]
    + [f"6.2-exp-{a}" for a in ("0.1", "0.3", "0.5", "0.7", "1", "1.5")]
    + ["6.3a-uniform", "6.3a-linear", "6.3a-exp-1.5", "6.3b-opposite"]
    + [f"6.4-mode-{m}" for m in (1, 2, 3, 4)]
    + [f"6.5-comb-{c}" for c in (1, 2, 3, 4)]
    + ["6.5-comb-1-longitudinal", "6.5-comb-3-longitudinal", "7.6.1-joint-coupling", "7.6.2-acceleration", "E-heavy"]
)


@pytest.fixture(scope="module")
def module():
    return load_diagram_file(DIAGRAM)


def test_every_case_of_spec_section_6_has_a_scenario(module):
    assert set(SPEC_SECTION_6) <= set(module.list_scenarios())


def test_every_scenario_validates_builds_and_names_its_thesis_figure(module):
    for name in module.list_scenarios():
        params = module.load_scenario(name)
        diagram = build_diagram(module, params)
        assert {"plant", "guidance", "direction", "joints", "thrusters", "effort"} <= set(diagram.blocks), name
        text = module.STUDY.scenarios.file(name).read_text()
        description = [line for line in text.splitlines() if line.startswith("description")]
        assert len(description) == 1 and "Figure" in description[0], name


def test_scenario_values_reach_the_blocks(module):
    d = build_diagram(module, module.load_scenario("6.5-comb-3-longitudinal"))
    thrusters = d.blocks["thrusters"]
    assert (thrusters.parameter("velocity_of"), thrusters.parameter("forces_wrt")) == ("end", "base")
    assert thrusters.parameter("thrusters") == "longitudinal"
    heavy = build_diagram(module, module.load_scenario("E-heavy"))
    assert heavy.blocks["plant"].parameter("variant") == "heavy"
    assert heavy.blocks["joints"].parameter("k_theta_D") == 200.0
    assert heavy.blocks["direction"].parameter("k_D") == 10.0  # Appendix E gains, not Table 6.1's
    assert heavy.blocks["thrusters"].parameter("k_u_P") == 500.0
    np.testing.assert_array_equal(heavy.blocks["guidance"].parameter("k_e"), 0.025)


def test_turned_start_puts_the_end_effector_where_the_thesis_says(module):
    """Thesis 6.3: base at (0, 10, -5) turned +90 deg about z puts the end-effector at (0, 13.3, -5)."""
    plant = build_diagram(module, module.load_scenario("6.3a-linear")).blocks["plant"]
    plant.initialize(0.0)
    p_e_I = plant.compute_outputs(0.0, {"u": np.zeros(7), "tau": np.zeros(8)})["p_e"]
    np.testing.assert_allclose(p_e_I, [0.0, 13.3, -5.0], atol=1e-9)


def test_default_scenario_is_6_2_linear(module):
    assert module.load_scenario(None) == module.load_scenario("6.2-linear") == {"shape": "linear"}


def test_schema_has_exactly_the_build_parameters(module):
    assert set(module.SCENARIO_SCHEMA) == set(inspect.signature(module.build).parameters) | {"description"}


def test_a_bad_file_reports_every_problem_with_file_and_key(module, tmp_path, monkeypatch):
    (tmp_path / "bad.toml").write_text(
        'description = "a bad file"\n'
        'shap = "linear"\n'  # unknown key
        'alpha = "big"\n'  # wrong type
        "joint_mode = 7\n"  # out of range
        'shape = "spiral"\n'  # unknown shape name
        "p0 = [0.0, 10.0]\n"
    )  # wrong length
    monkeypatch.setattr(module.STUDY.scenarios, "folder", tmp_path)
    with pytest.raises(SchemaError) as info:
        module.load_scenario("bad")
    error = info.value
    assert error.source.endswith("bad.toml") and len(error.problems) == 5
    text = str(error)
    for fragment in (
        "unknown key 'shap'",
        "alpha must be a number",
        "joint_mode = 7 is above the maximum",
        "shape = 'spiral' is not one of",
        "p0 must have 3 elements",
        "bad.toml",
    ):
        assert fragment in text


def test_missing_or_multiline_description_is_reported(module, tmp_path, monkeypatch):
    monkeypatch.setattr(module.STUDY.scenarios, "folder", tmp_path)
    (tmp_path / "none.toml").write_text('shape = "linear"\n')
    with pytest.raises(SchemaError, match="missing required key 'description'"):
        module.load_scenario("none")
    (tmp_path / "two.toml").write_text('description = """one\ntwo"""\n')
    with pytest.raises(SchemaError, match="one non-empty line"):
        module.load_scenario("two")


def test_invalid_toml_and_unknown_scenario_name_the_file_and_the_choices(module, tmp_path, monkeypatch):
    monkeypatch.setattr(module.STUDY.scenarios, "folder", tmp_path)
    (tmp_path / "broken.toml").write_text('description = "unterminated\n')
    with pytest.raises(SchemaError, match="(?s)broken.toml.*not valid TOML"):
        module.load_scenario("broken")
    with pytest.raises(CosimError, match="unknown scenario 'nope'; known: broken"):
        module.load_scenario("nope")


def test_build_checks_arguments_that_bypass_the_files_against_the_same_schema(module):
    """``cosim run --set`` values reach build() without a file: they get the same checks."""
    with pytest.raises(SchemaError) as info:
        module.build(shape="spiral", thrust="jet", joint_mode=2.0, p0=(0.0, 1.0))
    text = str(info.value)
    assert "path_following.build" in text and len(info.value.problems) == 4
    for fragment in (
        "shape = 'spiral' is not one of",
        "thrust = 'jet' is not one of",
        "joint_mode must be an integer",
        "p0 must have 3 elements",
    ):
        assert fragment in text
    module.build(p0=np.array([0.0, 0.0, -1.0]), alpha=2)  # arrays and integers where numbers go are fine


def test_forces_about_the_centre_of_mass_keep_the_combinations_velocity(module):
    """Thesis 8.1 variants: ``forces_wrt = "cm"`` replaces the combination's reference of the forces
    and keeps its velocity; the default is Table 6.5's; a bad value is refused naming the key."""
    d = build_diagram(module, module.load_scenario("variant-8.1-cm-comb-2"))
    thrusters = d.blocks["thrusters"]
    assert (thrusters.parameter("velocity_of"), thrusters.parameter("forces_wrt")) == ("base", "cm")
    vertical = build_diagram(module, module.load_scenario("variant-8.1-vertical-comb-4")).blocks["thrusters"]
    assert (vertical.parameter("forces_wrt"), vertical.parameter("thrusters")) == ("base", "longitudinal+vertical")
    with pytest.raises(SchemaError, match="forces_wrt"):
        build_diagram(module, {"thrust": "allocation", "forces_wrt": "tail"})
