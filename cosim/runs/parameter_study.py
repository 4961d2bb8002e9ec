"""Parameter studies: the runs of a sweep over build parameters, each named by its parameters.

A study combines base scenarios (none: ``build``'s defaults) with points in parameter space:

* a full-factorial grid, ``--grid k_e=0.02,0.033,0.05 --grid shape=linear,uniform``: every
  combination, the keys in the order given, the values of each in the order given;
* a space-filling sample, ``--samples N --seed S --range alpha=0.1:1.5 [--method lhs|sobol]``: N
  points of a Latin hypercube or a scrambled Sobol sequence (``scipy.stats.qmc``, seeded, so the same
  seed gives the same points) scaled to the ranges. Each sampled number is rounded to
  ``SAMPLE_DIGITS`` significant digits, so the value in the run's name is the value it ran with; an
  integer parameter takes the whole numbers ``low..high`` in equal shares of the unit interval.

Both together give every grid point with every sample point. The values are checked against the
study's parameter fields (``parameter_fields``: the schema of its TOML scenarios, else the types of
``build``'s defaults), a ``CosimError`` naming the flag and the key.

Names (``run_name``): ``k_e=0.02__shape=linear``, prefixed by ``SCENARIO__`` when the sweep goes
over several base scenarios (``--scenarios``); numbers as Python writes them (``repr``), lists
comma-separated. A name with a character outside ``SAFE`` (a space, a slash) or longer than
``NAME_LIMIT`` becomes its safe start, ``~`` and the first ``HASH_DIGITS`` hex digits of the SHA-256
of the scenario and parameters (sorted JSON): deterministic, short and distinct.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from cosim.runs.diagram_file import parse_value
from cosim.errors import CosimError, brief, cut
from cosim.runs.schema import Field, SchemaError, validate
from cosim.runs.study import Study

SAMPLE_DIGITS = 6
NAME_LIMIT = 120
HASH_DIGITS = 10
SAFE = re.compile(r"[A-Za-z0-9._,=+-]+")
METHODS = ("lhs", "sobol")


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its folder ``name``, base ``scenario`` (None: build's defaults) and the
    ``parameters`` of its study point (empty for a plain scenario sweep)."""

    name: str
    scenario: str | None
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Range:
    """A ``--range KEY=LOW:HIGH`` of a sampled parameter (``kind`` int or float)."""

    low: float
    high: float
    kind: type = float


def parameter_fields(study: Study) -> dict[str, Field | None]:
    """The parameters of ``study``'s build by name: the field its TOML scenarios check them with,
    else one of the type of its default (None: any value)."""
    schema = dict(getattr(study.scenarios, "schema", None) or {})
    schema.pop("description", None)
    fields: dict[str, Field | None] = {}
    for name, default in study.parameters().items():
        if name in schema:
            fields[name] = schema[name]
        elif isinstance(default, (bool, int, float, str)):
            fields[name] = Field(type(default))
        elif isinstance(default, (list, tuple)):
            fields[name] = Field(list)
        else:
            fields[name] = None
    return fields


def _field(flag: str, key: str, study: Study, fields: Mapping[str, Field | None]) -> Field | None:
    if key in fields:
        return fields[key]
    if study.accepts_any_keyword():
        return None
    raise CosimError(
        f"{flag} {brief(key) if not key.isidentifier() else key}: build() of '{study.source}' has no such "
        f"parameter; it accepts: {', '.join(fields) or 'none'}"
    )


def _checked(flag: str, key: str, value: Any, spec: Field | None) -> Any:
    if spec is None:
        return value
    try:
        return validate({key: value}, {key: spec}, flag)[key]
    except SchemaError as exc:
        raise CosimError(f"{flag} {key}: {exc.problems[0]}") from exc


def _split_pair(flag: str, text: str, form: str) -> tuple[str, str]:
    key, sep, values = str(text).partition("=")
    if not sep or not key.strip() or not values.strip():
        raise CosimError(f"{flag} expects {form}, got {brief(text)}")
    return key.strip(), values.strip()


def split_values(text: str) -> list[str]:
    """``text`` split at the commas outside brackets and quotes: ``"[1, 2],[3, 4]"`` -> two lists."""
    parts, depth, quote, start = [], 0, None, 0
    for i, char in enumerate(text):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[(":
            depth += 1
        elif char in "])":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def grid_from_specs(specs: Iterable[str]) -> dict[str, list[Any]]:
    """``["k=1,2", "shape=linear,uniform"]`` (``--grid``) -> ``{"k": [1, 2], "shape": ["linear", "uniform"]}``."""
    grid: dict[str, list[Any]] = {}
    for spec in specs:
        key, text = _split_pair("--grid", spec, "KEY=VALUE,VALUE,...")
        if key in grid:
            raise CosimError(f"--grid {key} is given twice; list all its values in one --grid {key}=A,B,...")
        parts = split_values(text)
        if not all(parts):
            raise CosimError(f"--grid {key}: an empty value in {brief(text)}")
        grid[key] = [parse_value(part) for part in parts]
    return grid


def ranges_from_specs(specs: Iterable[str]) -> dict[str, tuple[Any, Any]]:
    """``["alpha=0.1:1.5"]`` (``--range``) -> ``{"alpha": (0.1, 1.5)}``."""
    ranges: dict[str, tuple[Any, Any]] = {}
    for spec in specs:
        key, text = _split_pair("--range", spec, "KEY=LOW:HIGH")
        if key in ranges:
            raise CosimError(f"--range {key} is given twice")
        low, sep, high = text.partition(":")
        if not sep:
            raise CosimError(f"--range {key} expects LOW:HIGH, got {brief(text)}")
        ranges[key] = (parse_value(low.strip()), parse_value(high.strip()))
    return ranges


def check_grid(grid: Mapping[str, Sequence[Any]], study: Study) -> dict[str, list[Any]]:
    """``grid`` (parameter -> values) with each value checked against the parameter's field and no
    value listed twice."""
    fields = parameter_fields(study)
    checked: dict[str, list[Any]] = {}
    for key, values in grid.items():
        spec_field = _field("--grid", key, study, fields)
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise CosimError(f"--grid {key} needs a non-empty list of values, got {brief(values)}")
        checked[key] = [_checked("--grid", key, value, spec_field) for value in values]
        seen = [json.dumps(v, sort_keys=True, default=str) for v in checked[key]]
        twice = sorted({v for v in seen if seen.count(v) > 1})
        if twice:
            raise CosimError(f"--grid {key} lists {cut(', '.join(twice))} more than once")
    return checked


def check_ranges(ranges: Mapping[str, Sequence[Any]], study: Study) -> dict[str, Range]:
    """``ranges`` (parameter -> (low, high)) checked: numbers only, ``low < high``, both ends
    within the parameter's field."""
    fields = parameter_fields(study)
    checked: dict[str, Range] = {}
    for key, ends in ranges.items():
        spec_field = _field("--range", key, study, fields)
        kind = spec_field.kind if spec_field is not None else float
        if kind not in (int, float):
            raise CosimError(
                f"--range {key}: the parameter is {kind.__name__}-valued; sample numbers only "
                f"(give other values with --grid {key}=A,B)"
            )
        if (
            isinstance(ends, (str, bytes))
            or len(ends) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in ends)
        ):
            raise CosimError(f"--range {key} expects LOW:HIGH with two finite numbers, got {brief(ends)}")
        low, high = (_checked("--range", key, v, spec_field) for v in ends)
        if not low < high:
            raise CosimError(f"--range {key}: LOW must be below HIGH, got {brief(low)}:{brief(high)}")
        checked[key] = Range(low, high, kind)
    return checked


def grid_points(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values (one empty point for an empty grid)."""
    keys = list(grid)
    return [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]


def sample_points(ranges: Mapping[str, Range], samples: int, seed: int, method: str = "lhs") -> list[dict[str, Any]]:
    """``samples`` points of a Latin hypercube (``lhs``) or scrambled Sobol sequence (``sobol``,
    ``samples`` a power of 2) in ``ranges``, seeded by ``seed`` (see the module docstring)."""
    import numpy as np
    from scipy.stats import qmc

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise CosimError(f"--samples must be a whole number of at least 1, got {brief(samples)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CosimError(f"--seed must be a whole number of at least 0, got {brief(seed)}")
    if method not in METHODS:
        raise CosimError(f"--method must be one of {', '.join(METHODS)}, got {brief(method)}")
    if not ranges:
        raise CosimError("--samples needs at least one --range KEY=LOW:HIGH")
    if method == "sobol" and samples & (samples - 1):
        lower = 1 << (samples.bit_length() - 1)
        raise CosimError(
            f"--samples {samples} with --method sobol: a Sobol sequence keeps its balance only for a "
            f"power of 2; use {lower} or {2 * lower}"
        )
    generator = np.random.default_rng(seed)  # a Generator: the same stream for every scipy since 1.7
    engine = (qmc.LatinHypercube if method == "lhs" else qmc.Sobol)(d=len(ranges), seed=generator)
    unit = engine.random(samples)
    points = []
    for row in unit:
        point: dict[str, Any] = {}
        for (key, r), u in zip(ranges.items(), row):
            if r.kind is int:
                point[key] = min(int(r.low + math.floor(u * (r.high - r.low + 1))), int(r.high))
            else:
                point[key] = float(f"{r.low + u * (r.high - r.low):.{SAMPLE_DIGITS}g}")
        points.append(point)
    return points


def format_value(value: Any) -> str:
    """A parameter value as it appears in a run's name."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return ",".join(format_value(v) for v in value)
    return str(value)


def run_name(parameters: Mapping[str, Any], scenario: str | None = None) -> str:
    """The folder name of a run (see the module docstring)."""
    parts = ([scenario] if scenario is not None else []) + [f"{k}={format_value(v)}" for k, v in parameters.items()]
    name = "__".join(parts) or (scenario or "defaults")
    if SAFE.fullmatch(name) and len(name) <= NAME_LIMIT and not name.startswith("."):
        return name
    digest = hashlib.sha256(
        json.dumps({"scenario": scenario, "parameters": parameters}, sort_keys=True, default=str).encode()
    ).hexdigest()[:HASH_DIGITS]
    safe = re.sub(r"[^A-Za-z0-9._,=+-]", "_", name).lstrip(".")
    return f"{safe[: NAME_LIMIT - HASH_DIGITS - 1]}~{digest}"


def plan_runs(scenarios: Sequence[str | None], points: Sequence[Mapping[str, Any]], prefix: bool) -> list[Run]:
    """One run per base scenario and point; named by the point (``prefix``: with the scenario first).
    A plain scenario sweep (one empty point) names each run by its scenario."""
    runs = []
    for scenario in scenarios:
        for point in points:
            if not point:
                runs.append(Run(scenario or "defaults", scenario))
            else:
                runs.append(Run(run_name(point, scenario if prefix else None), scenario, dict(point)))
    names = [r.name for r in runs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CosimError(f"two runs of the sweep would share the folder name(s) {cut(', '.join(twice), 300)}")
    return runs


def study_points(
    study: Study,
    *,
    grid: Mapping[str, Sequence[Any]] | None = None,
    ranges: Mapping[str, Sequence[Any]] | None = None,
    samples: int | None = None,
    seed: int = 0,
    method: str = "lhs",
) -> list[dict[str, Any]]:
    """The points of a study: every grid point with every sample point (``[{}]`` for neither)."""
    both = sorted(set(grid or {}) & set(ranges or {}))
    if both:
        raise CosimError(f"{', '.join(both)}: given both in --grid and in --range; choose one")
    if samples is None and ranges:
        raise CosimError(f"--range {', '.join(ranges)} needs --samples N (how many points to draw)")
    sampled = [{}] if samples is None else sample_points(check_ranges(ranges or {}, study), samples, seed, method)
    return [{**point, **drawn} for point in grid_points(check_grid(grid or {}, study)) for drawn in sampled]
