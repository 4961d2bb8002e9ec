"""Schema validation of parameter files: every problem at once, each naming its key."""

import pytest

from cosim.runs.schema import Field, SchemaError, load_toml, validate

SCHEMA = {
    "description": Field(str),
    "shape": Field(str, choices=("uniform", "linear", "exponential")),
    "alpha": Field(float, low=0.0),
    "links": Field(int, low=3),
    "compensate": Field(bool),
    "p0": Field(list, length=3),
}


def test_valid_values_are_converted():
    out = validate({"alpha": 1, "p0": [0, 10, -5], "shape": "linear"}, SCHEMA, "s.toml")
    assert out == {"alpha": 1.0, "p0": [0.0, 10.0, -5.0], "shape": "linear"}


def test_every_problem_is_reported_with_file_and_key():
    bad = {"alpha": -1.0, "shape": "wavy", "links": 2.5, "compensate": "yes", "p0": [1, 2], "speed": 3}
    with pytest.raises(SchemaError) as err:
        validate(bad, SCHEMA, "bad.toml", required=["description"])
    text = str(err.value)
    assert "'bad.toml' has 7 problem(s)" in text
    for fragment in (
        "alpha = -1.0 is below",
        "shape = 'wavy' is not one of",
        "links must be an integer",
        "compensate must be a boolean",
        "p0 must have 3 elements",
        "unknown key 'speed'",
        "missing required key 'description'",
    ):
        assert fragment in text


def test_booleans_are_not_numbers():
    with pytest.raises(SchemaError, match="alpha must be a number"):
        validate({"alpha": True}, SCHEMA, "s.toml")


def test_toml_syntax_error_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("alpha = = 1\n")
    with pytest.raises(SchemaError, match="broken.toml"):
        load_toml(path)


def test_a_table_field_passes_its_check_problems_and_none():
    """Field(dict, check=...): a table's own problems are listed with the others; None (a default's
    "not given") passes; anything else is named as not a table."""

    def check(table):
        return [] if table.get("n", 0) >= 0 else [f"t.n = {table['n']} must not be negative"]

    schema = {"t": Field(dict, "a table", check=check), "k": Field(int, "k", low=0)}
    assert validate({"t": {"n": 2}}, schema, "f.toml") == {"t": {"n": 2}}
    assert validate({"t": None}, schema, "f.toml") == {"t": None}
    with pytest.raises(SchemaError) as info:
        validate({"t": {"n": -1}, "k": -1}, schema, "f.toml")
    assert len(info.value.problems) == 2 and "t.n = -1 must not be negative" in info.value.problems
    with pytest.raises(SchemaError, match="t must be a table, got list"):
        validate({"t": [1]}, schema, "f.toml")
