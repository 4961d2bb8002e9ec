"""The thesis 8.1 variants (allocation about the centre of mass, vertical transverse thrusters) in
closed loop: the metrics that docs/results.md's "8.1" table reports, re-measured at 200 s and
compared with the printed numbers to half a unit of their last printed digit."""

from __future__ import annotations

import functools
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from cosim.runs.runner import run_file
from components.path_following import metrics

ROOT = Path(__file__).resolve().parents[1]
DIAGRAM = ROOT / "diagrams" / "path_following.py"
RESULTS = ROOT / "docs" / "results.md"
SECTION = "## 8.1 Allocation about the centre of mass, vertical transverse thrusters"
COLUMNS = (
    "y_final",
    "z_final",
    "y_peak_to_peak_last_50s",
    "z_mean_last_50s",
    "thrust_effort",
    "joint_effort",
    "peak_thrust",
)
"""The metric of each number column of that table, in order (after the scenario and the runs it
is compared with); ``peak_thrust`` is max |u_i| [N] over the run."""
CHECKED = tuple(
    sorted(
        p.stem
        for pattern in ("variant-8.1-cm-*", "variant-8.1-vertical-*")
        for p in (ROOT / "diagrams" / "scenarios").glob(pattern + ".toml")
    )
)
"""The rows re-run here (about 15-20 s each on an idle machine): every scenario of the section (the CM
allocation with all and with the longitudinal thrusters, the vertical transverse thrusters)."""

pytestmark = pytest.mark.slow


def documented_rows() -> dict[str, dict[str, str]]:
    """scenario -> {metric: the number as printed} from the table of SECTION."""
    text = RESULTS.read_text()
    assert SECTION in text, f"docs/results.md has no section {SECTION!r}"
    rows = {}
    for line in text.split(SECTION, 1)[1].splitlines():
        if line.startswith("## "):
            break
        cells = [c.strip().strip("*") for c in line.strip().strip("|").split("|")]
        if cells[0].startswith("variant-8.1-"):
            rows[cells[0]] = dict(zip(COLUMNS, cells[2 : 2 + len(COLUMNS)]))
    return rows


def half_unit_of_last_digit(printed: str) -> float:
    """0.5 in the last printed digit: '0.0572' -> 5e-5, '1.4e+03' -> 50."""
    return 0.5 * 10.0 ** Decimal(printed).as_tuple().exponent


@functools.lru_cache(maxsize=None)
def measured(scenario: str) -> dict[str, float]:
    result, _ = run_file(DIAGRAM, scenario=scenario, overrides={}, t_end=200.0)
    return {**metrics(result), "peak_thrust": float(np.abs(result["thrusters.u"]).max())}


def test_every_8_1_scenario_has_a_row_with_all_its_numbers():
    rows = documented_rows()
    folder = ROOT / "diagrams" / "scenarios"  # this section's: allocation about the CM, the vertical set
    scenarios = {
        p.stem for pattern in ("variant-8.1-cm-*", "variant-8.1-vertical-*") for p in folder.glob(pattern + ".toml")
    }
    assert scenarios == set(rows)
    for name, row in rows.items():
        assert all(half_unit_of_last_digit(row[c]) > 0 for c in COLUMNS), name


@pytest.mark.parametrize("scenario", CHECKED)
def test_the_documented_metrics_are_what_the_scenario_measures(scenario):
    row, values = documented_rows()[scenario], measured(scenario)
    for column in COLUMNS:
        printed = float(row[column])
        tolerance = half_unit_of_last_digit(row[column]) * 1.001
        assert abs(values[column] - printed) <= tolerance, (scenario, column, values[column], row[column])
