"""The thesis-8.1 scenarios (shapes, tail thrusters, the ref-[39]-like robot) against what
docs/results.md reports for them: the metrics of its tables "8.1 Shapes, ..." as printed (3 significant
digits), and the findings stated beside it. 200 s runs, like the table; one run per scenario."""

from __future__ import annotations

import functools
import re
from pathlib import Path

import pytest

from cosim.runs.runner import run_file
from components.path_following import metrics

ROOT = Path(__file__).resolve().parents[1]
DIAGRAM = ROOT / "diagrams" / "path_following.py"
RESULTS = ROOT / "docs" / "results.md"
SECTION = "## 8.1 Shapes, tail thrusters and your own robot"
COLUMNS = ("y_final", "z_final", "y_peak_to_peak_last_50s", "z_mean_last_50s", "thrust_effort", "joint_effort")
TOPICS = ("linear-slope-", "front-straight", "vector-", "tail-thrusters-", "robot-", "ref39-")
OUR_SCENARIOS = tuple(f"variant-8.1-{topic}" for topic in TOPICS)
"""The scenarios of shapes, tail thrusters and robot files (other 8.1 items have their own sections)."""
INERTIA_SCALES = (1.0, 2.0)
"""The section's first table is at the default inertia, its second at rigid_inertia_scale = 2."""
CHECKED = tuple(
    (p.stem, 1.0)
    for p in sorted((ROOT / "diagrams" / "scenarios").glob("variant-8.1-*.toml"))
    if p.stem.startswith(OUR_SCENARIOS)
) + (("variant-8.1-front-straight", 2.0),)
"""The rows run here (about 15 s each on a quiet machine, 30 s for the 13-link robot): every scenario
of the section at the thesis's inertia, and front-straight at doubled inertia (the finding)."""

pytestmark = pytest.mark.slow


def reported_tables() -> dict[float, dict[str, dict[str, float]]]:
    """The tables under ``SECTION`` in docs/results.md, by inertia scale, each by scenario name."""
    text = RESULTS.read_text()
    assert SECTION in text, f"docs/results.md has no section {SECTION!r}"
    tables: list[dict[str, dict[str, float]]] = []
    in_rows = False
    for line in text[text.index(SECTION) :].splitlines():
        match = re.match(r"\| (variant-8\.1-\S+|6\.2-\S+) \|(.*)\|$", line)
        if match and not in_rows:
            tables.append({})
        if match:
            tables[-1][match[1]] = dict(zip(COLUMNS, (float(v) for v in match[2].split("|"))))
        in_rows = bool(match)
    assert len(tables) >= len(INERTIA_SCALES), "docs/results.md: expected a table per inertia scale"
    return dict(zip(INERTIA_SCALES, tables))


@functools.lru_cache(maxsize=None)
def summary(scenario: str, rigid_inertia_scale: float) -> dict:
    overrides = {} if rigid_inertia_scale == 1.0 else {"rigid_inertia_scale": rigid_inertia_scale}
    result, _ = run_file(DIAGRAM, scenario=scenario, overrides=overrides, t_end=200.0)
    return metrics(result)


@pytest.mark.parametrize("scenario, rigid_inertia_scale", CHECKED)
def test_metrics_are_those_docs_results_reports(scenario, rigid_inertia_scale):
    reported = reported_tables()[rigid_inertia_scale][scenario]
    measured = summary(scenario, rigid_inertia_scale)
    for key, value in reported.items():
        assert measured[key] == pytest.approx(value, rel=6e-3, abs=5e-4), key


def test_with_doubled_inertia_front_straight_removes_most_of_the_horizontal_oscillation():
    """docs/results.md: at rigid_inertia_scale = 2 the linear shape swings (p-p y over the last 50 s
    about 0.55 m), front-straight stays within a fifth of that."""
    linear = reported_tables()[2.0]["6.2-linear"]["y_peak_to_peak_last_50s"]
    assert summary("variant-8.1-front-straight", 2.0)["y_peak_to_peak_last_50s"] < 0.2 * linear


def test_every_8_1_scenario_has_a_row_in_the_first_table():
    from cosim.runs.diagram_file import load_diagram_file

    names = {n for n in load_diagram_file(DIAGRAM).list_scenarios() if n.startswith(OUR_SCENARIOS)}
    assert len(names) == 10
    tables = reported_tables()
    assert names <= set(tables[1.0])
    assert {"6.2-linear", "6.2-uniform"} <= set(tables[1.0]) & set(tables[2.0])  # the chapter 6 baseline
