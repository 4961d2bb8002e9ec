"""Fuzzed scenario files and --set values of diagrams/path_following.py (hypothesis, bounded): every
input either runs or is refused with one ``CosimError`` of one short line that names the file or
key -- never another exception type, never a traceback."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")  # the test extra installs it
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from cosim.runs.diagram_file import build_diagram, load_diagram_file, parse_assignments  # noqa: E402
from cosim.errors import CosimError, SimulationError, brief, cut  # noqa: E402
from cosim.master.simulation import Simulation  # noqa: E402
from cosim.runs.configuration import run_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GOOD = 'description = "a fuzzed scenario, Figure 0"\n'
FUZZ = settings(
    max_examples=50,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.fixture(scope="module")
def copy(tmp_path_factory):
    """diagrams/path_following.py copied beside a scenarios folder of our own, and its module."""
    folder = tmp_path_factory.mktemp("fuzz")
    diagram = folder / "path_following.py"
    shutil.copy(ROOT / "diagrams" / "path_following.py", diagram)
    (folder / "scenarios").mkdir()
    return diagram, load_diagram_file(diagram)


def attempt(diagram: Path, module, **how) -> None:
    """What ``cosim run`` does up to the first steps, for two steps of 1 ms."""
    module, config, _ = run_config(diagram, t_end=0.002, study=module, **how)
    Simulation(build_diagram(module, config["params"]), **config["options"]).run(config["t_end"])


def check(action, *names: str) -> None:
    """``action()`` runs, or raises a CosimError of one line (at most 500 characters) naming one of
    ``names`` -- or, for a value that passed the checks and then made the run fail (a gain of 1e40
    does), the block and time."""
    try:
        action()
    except SimulationError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) <= 500, message
        assert exc.block and f"'{exc.block.split('.')[0]}'" in message and "t = " in message, message
    except CosimError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) <= 500, message
        assert any(cut(name) in message or brief(name) in message for name in names), (names, message)
    except Exception as exc:  # noqa: BLE001 -- the point of the test
        pytest.fail(f"{type(exc).__name__} instead of a CosimError: {cut(exc, 300)}")


# ----- values, and how TOML writes them -----------------------------------------------------------------
CHOICES = [
    "linear",
    "uniform",
    "exponential",
    "allocation",
    "surge-ee",
    "none",
    "longitudinal",
    "all",
    "heavy",
    "standard",
    "rotate",
    "zero",
    "z-step",
    "direction",
]
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-3.0, max_value=3.0),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.integers(min_value=-5, max_value=5),
    st.booleans(),
    st.sampled_from(CHOICES),
    st.text(max_size=20),
    st.integers(min_value=100, max_value=200_000).map(lambda n: "x" * n),  # long strings
)
values = st.one_of(scalars, st.lists(scalars, max_size=5))
RAW = [
    "9" * 5000,
    "1e999",
    "nan",
    "-nan",
    "+inf",
    "[1, [2, 3]]",
    "{a = 1}",
    "'''x'''",
    '"\\ud800"',
    "",
    "= 1",
    "1979-05-27",
    "0x10",
    "[",
    '"unterminated',
    "'single'",
    "true false",
]


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON's escapes are TOML's (a lone surrogate makes bad TOML: fine too)
    return "[" + ", ".join(toml_value(v) for v in value) + "]"


def toml_key(key: str) -> str:
    return key if key and all(c.isalnum() and c.isascii() or c in "_-" for c in key) else json.dumps(key)


def keys(module):
    return st.one_of(st.sampled_from(sorted(module.SCENARIO_SCHEMA)), st.text(min_size=1, max_size=12))


# ----- the tests ---------------------------------------------------------------------------------------
def test_fuzzed_scenario_files_run_or_give_one_clear_line(copy):
    diagram, module = copy
    path = diagram.parent / "scenarios" / "fuzz.toml"

    @FUZZ
    @given(
        key=keys(module),
        value=st.one_of(values.map(toml_value), st.sampled_from(RAW)),
        garbage=st.one_of(st.just(b""), st.binary(max_size=20)),
    )
    def fuzz(key, value, garbage):
        path.write_bytes(GOOD.encode() + f"{toml_key(key)} = {value}\n".encode() + garbage)
        check(lambda: attempt(diagram, module, scenario="fuzz"), str(path))

    fuzz()


def test_fuzzed_set_values_run_or_give_one_clear_line(copy):
    diagram, module = copy
    texts = st.one_of(st.text(max_size=30), values.map(repr), values.map(toml_value), st.sampled_from(RAW))

    @FUZZ
    @given(key=keys(module).filter(lambda k: k.strip() and "=" not in k), text=texts)
    def fuzz(key, text):
        check(lambda: attempt(diagram, module, overrides=parse_assignments([f"{key}={text}"])), key.strip(), "--set")

    fuzz()
