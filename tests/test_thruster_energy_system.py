"""System tests of thesis 8.1 items 2 and 5 in diagrams/path_following.py: the thruster-dynamics
scenarios and the energy metrics give what docs/results.md reports ("8.1 Thruster dynamics",
"8.1 Energy"), and the thrust the plant receives keeps the limits.

200 s runs (the numbers are those of the 200 s sweep in the docs): every thruster-dynamics
scenario, two of them with the limits and the lag checked over time, and the joints-only default
scenario.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from components.path_following.metrics import metrics
from components.thruster_dynamics import MAX_THRUST, RATE_LIMIT

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results.md"
pytestmark = pytest.mark.slow

COLUMNS = {
    "y(200) [m]": "y_final",
    "z(200) [m]": "z_final",
    "p-p y, last 50 s [m]": "y_peak_to_peak_last_50s",
    "thrust effort [N s]": "thrust_effort",
    "thrusters [J]": "thrust_energy",
    "joints [J]": "joint_energy",
    "energy [J]": "energy",
    "progress [m]": "path_progress",
    "energy per metre [J/m]": "energy_per_metre",
}
"""docs/results.md table headers -> summary.json keys."""


@pytest.fixture(scope="module")
def run(path_following_run):
    """run(scenario) -> (result, the metrics of summary.json) of ``scenario`` over its 200 s: the
    session's shared run (conftest.py; tests/test_path_following_system.py checks 6.2-linear too)."""

    def summarised(scenario: str):
        result, _ = path_following_run(scenario, 200.0)
        return result, metrics(result)

    return summarised


def documented(section: str) -> dict[str, dict[str, str]]:
    """The scenario table of the ``## {section}`` part of docs/results.md: scenario -> {header: cell}."""
    text = RESULTS.read_text()
    start = text.index(f"\n## {section}")
    end = text.find("\n## ", start + 1)
    lines = text[start : end if end > 0 else None].splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("| scenario |"))
    header = [cell.strip() for cell in lines[first].strip("|").split("|")]
    table = {}
    for line in lines[first + 2 :]:
        if not line.startswith("| "):
            break
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        table[cells[0].strip("`")] = dict(zip(header[1:], cells[1:]))
    return table


def assert_as_documented(summary: dict, row: dict[str, str], scenario: str) -> None:
    """Every numeric cell of ``row`` equals the summary's value to the digits printed (3 significant)."""
    checked = 0
    for header, cell in row.items():
        if header not in COLUMNS or not re.fullmatch(r"-?[0-9.]+(e[+-]?[0-9]+)?", cell):
            continue
        printed, value = float(cell), summary[COLUMNS[header]]
        half_digit = 0.5 * 10.0 ** (math.floor(math.log10(abs(printed))) - 2) if printed else 5e-4
        assert abs(value - printed) <= 1.01 * half_digit, f"{scenario} {header}: docs {cell}, run {value:.6g}"
        checked += 1
    assert checked >= 3, f"{scenario}: only {checked} numbers found in its row"


@pytest.mark.parametrize("scenario", ["variant-8.1-thruster-lag-comb-1", "variant-8.1-thruster-lag-comb-3"])
def test_allocation_with_thruster_dynamics_gives_the_documented_metrics_within_the_limits(run, scenario):
    result, summary = run(scenario)
    assert_as_documented(summary, documented("8.1 Thruster dynamics")[scenario], scenario)
    assert_as_documented(summary, documented("8.1 Energy")[scenario], scenario)
    produced, commanded = result["thruster_dynamics.u"], result["thrusters.u"]
    assert np.abs(produced).max() <= MAX_THRUST
    interval = result.t[1] - result.t[0]
    assert np.abs(np.diff(produced, axis=0)).max() <= RATE_LIMIT * interval * (1.0 + 1e-9)
    lag = np.abs(commanded - produced).max(axis=1)
    assert lag[result.t < 5.0].max() > 10.0  # the start's thrust spike is cut
    assert lag[result.t >= 20.0].max() < 0.1  # then the thrust follows the slow commands


LAG_SCENARIOS = sorted(p.stem for p in (ROOT / "diagrams" / "scenarios").glob("variant-8.1-thruster-lag-*.toml"))


@pytest.mark.parametrize("scenario", LAG_SCENARIOS)
def test_every_thruster_dynamics_scenario_gives_its_documented_rows(run, scenario):
    _, summary = run(scenario)
    rows = [documented(section).get(scenario) for section in ("8.1 Thruster dynamics", "8.1 Energy")]
    assert any(rows), f"{scenario}: no row in docs/results.md"
    for row in filter(None, rows):
        assert_as_documented(summary, row, scenario)


def test_joints_only_energy_is_as_documented_and_almost_all_thrust(run):
    _, summary = run("6.2-linear")
    assert_as_documented(summary, documented("8.1 Energy")["6.2-linear"], "6.2-linear")
    assert summary["energy"] == summary["thrust_energy"] + summary["joint_energy"]
    assert summary["joint_energy"] < 0.01 * summary["thrust_energy"]
    assert summary["path_progress"] > 90.0  # about u_d * 200 s = 100 m
