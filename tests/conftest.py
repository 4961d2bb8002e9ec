"""Shared fixtures, and how ``make test`` spreads the modules over pytest-xdist workers."""

import functools
import os
from collections import Counter
from pathlib import Path

import pytest

PATH_FOLLOWING = Path(__file__).resolve().parents[1] / "diagrams" / "path_following.py"


@pytest.fixture(scope="session")
def c_fmu(tmp_path_factory):
    """c_fmu(model, version, kind="both") -> Path: a test FMU of fmus.testmodels, compiled
    from C once per test session (into a session temp folder)."""
    from fmus.testmodels import build_fmu

    out_dir = tmp_path_factory.mktemp("c_fmus")

    def build(model: str, version: str, kind: str = "both"):
        return build_fmu(model, version, kind, out_dir=out_dir)

    return build


@pytest.fixture(scope="session")
def first_order():
    """first_order(k=2.0) -> Diagram: the README's loop ref -> err -> k -> plant (an integrator)
    with plant.y fed back to err, y(t) = 1 - exp(-k t); a new diagram at every call."""
    from cosim.testing import first_order_loop

    return first_order_loop


@functools.lru_cache(maxsize=None)
def _path_following_run(scenario: str, t_end: float, step: float | None, overrides: tuple):
    from cosim.runs.runner import run_file

    return run_file(PATH_FOLLOWING, scenario=scenario, overrides=dict(overrides), t_end=t_end, step=step)


@pytest.fixture(scope="session")
def path_following_run():
    """path_following_run(scenario, t_end, step=None, **overrides) -> (Result, summary): ``run_file``
    of diagrams/path_following.py (no output folder), simulated once per session (per xdist worker)
    for each set of arguments and handed to every test that asks for it. Several modules check the
    same 200 s runs against different claims; the tests only read what they get. Modules that
    share runs are put in one xdist group (``SHARED_RUNS``) so that one worker simulates them."""

    def run(scenario: str, t_end: float, step: float | None = None, **overrides):
        return _path_following_run(scenario, float(t_end), step, tuple(sorted(overrides.items())))

    return run


SHARED_RUNS = {
    "test_path_following_system.py": "path-following-6.2-linear-200s",
    "test_thruster_energy_system.py": "path-following-6.2-linear-200s",
}
"""Modules that check the same ``path_following_run`` (test file -> its xdist group)."""


def _group(item: pytest.Item) -> str:
    """The item's xdist group: its own ``xdist_group`` mark's, or its module's (``SHARED_RUNS``)."""
    mark = item.get_closest_marker("xdist_group")
    return str(mark.args[0]) if mark else SHARED_RUNS.get(item.path.name, item.path.name)


def pytest_collection_modifyitems(config, items):
    """``make test`` runs the tests on pytest-xdist workers with ``--dist loadgroup``: a group is a
    unit of work one worker runs whole. Each test is in the group of its module (as ``--dist
    loadfile``: a module's fixtures are computed once), the modules of ``SHARED_RUNS`` in a common
    one. On a worker, the groups with the most slow tests come first, because xdist hands out the
    groups in the order they are collected (with ``--no-loadscope-reorder``): the long ones then do
    not start last on one worker while the other has nothing left. A run without xdist keeps the
    file order."""
    for item in items:
        if not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(_group(item)))
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    first: dict[str, int] = {}
    slow: Counter = Counter()
    for index, item in enumerate(items):
        first.setdefault(_group(item), index)
        slow[_group(item)] += item.get_closest_marker("slow") is not None
    items.sort(key=lambda item: (-slow[_group(item)], first[_group(item)]))
