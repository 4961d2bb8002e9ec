"""cosim.runs.options: one RunOptions per run, checked when made, and what ``resume_run`` refuses."""

from __future__ import annotations

import math

import pytest

from cosim.errors import CosimError
from cosim.runs.options import CONFIG_FIELDS, RunOptions, seconds
from cosim.runs.runner import resume_run


@pytest.mark.parametrize(
    "field, value, flag",
    [("t_end", 0.0, "--t-end"), ("step", -1e-3, "--step"), ("checkpoint_every", math.nan, "--checkpoint-every")],
)
def test_times_are_checked_when_the_options_are_made_naming_the_flag(field, value, flag):
    with pytest.raises(CosimError, match=f"{flag} must be a positive, finite number of seconds"):
        RunOptions(**{field: value})


def test_plot_patterns_and_mappings_are_normalised():
    options = RunOptions(plot="plant.*", overrides=None, swaps={"plant": "x.fmu"})
    assert options.plot == ("plant.*",) and options.overrides == {} and options.swaps == {"plant": "x.fmu"}
    with pytest.raises(CosimError, match="--plot takes signal names or glob patterns"):
        RunOptions(plot=["ok", ""])
    with pytest.raises(CosimError, match="--scenario takes a scenario name"):
        RunOptions(scenario=3)


def test_of_replaces_the_named_fields_and_refuses_unknown_ones():
    base = RunOptions(t_end=2.0, overrides={"k": 1})
    changed = RunOptions.of(base, {"t_end": 3.0})
    assert (changed.t_end, changed.overrides, base.t_end) == (3.0, {"k": 1}, 2.0)
    assert RunOptions.of(None, {}) == RunOptions()
    with pytest.raises(TypeError, match="t_stop"):
        RunOptions.of(base, {"t_stop": 1.0})


def test_given_config_lists_exactly_the_what_is_run_fields_that_differ():
    assert RunOptions(checkpoint_every=5.0, handle_signals=True, figures_when_stopped=False).given_config() == []
    assert RunOptions(t_end=1.0, plot=["y"], isolate_fmus=True).given_config() == ["t_end", "isolate_fmus", "plot"]
    assert set(CONFIG_FIELDS) <= set(RunOptions.__dataclass_fields__)


def test_resume_refuses_options_that_would_change_what_is_run(tmp_path):
    with pytest.raises(CosimError, match="from its checkpoint; drop scenario, t_end"):
        resume_run(tmp_path, scenario="6.3.2", t_end=5.0)


def test_seconds_names_what_it_checks():
    assert seconds("x", 3) == 3.0 and isinstance(seconds("x", 3), float)
    assert seconds("offset", 0.0, positive=False) == 0.0
    for bad in (True, "1", math.inf, None):
        with pytest.raises(CosimError, match="^offset must be a finite number of seconds"):
            seconds("offset", bad, positive=False)


def test_formats_are_normalised_and_checked_and_record_and_formats_say_what_is_run():
    assert RunOptions().formats == ("npz", "csv")
    assert RunOptions(formats="MAT, h5,mat").formats == ("mat", "h5")
    assert RunOptions(formats=["csv"]).formats == ("csv",)
    for bad in ("", "csv,parquet", ["npz", 5]):
        with pytest.raises(CosimError, match="--format takes a comma-separated list of npz, csv, mat, h5"):
            RunOptions(formats=bad)
    assert RunOptions(record="plant.*").record == ("plant.*",)
    with pytest.raises(CosimError, match="--record takes signal names or glob patterns"):
        RunOptions(record=[""])
    assert RunOptions(record=["a.*"], formats="mat", real_time=2).given_config() == ["record", "formats"]
    assert RunOptions(real_time=2).real_time == 2.0
