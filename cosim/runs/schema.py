"""Validate parameter files (TOML scenarios) against a schema, reporting every problem at once.

A schema maps each allowed key to a ``Field``: its type, an optional range or set of choices, and a
description. ``validate(data, schema, source)`` returns the checked values, or raises
``SchemaError`` listing each unknown key, wrong type, value out of range, non-finite number (NaN
and Inf are never in range) and unknown choice with the file and key it concerns. Values are quoted
cut to ``cosim.errors.VALUE_LIMIT`` characters.
"""

from __future__ import annotations

import inspect
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from cosim.errors import KEY_LIST_LIMIT, CosimError, ProblemsError, brief, cut


class SchemaError(ProblemsError):
    """Problems found in a parameter file; ``problems`` lists them all."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        super().__init__(f"'{source}'", problems)


@dataclass(frozen=True)
class Field:
    """One allowed key. ``kind`` is bool, int, float, str, list (a list of numbers, ``length`` long
    when given) or dict (a table; None, a default's "not given", passes); ``low``/``high`` bound
    numbers (and list elements), inclusive, and ``above`` excludes ``low`` itself (``low=0,
    above=True``: positive); ``choices`` restricts strings; ``check`` returns the problems of a
    table, each naming its key. Numbers must be finite."""

    kind: type
    description: str = ""
    low: float | None = None
    high: float | None = None
    choices: Sequence[str] | None = None
    length: int | None = None
    above: bool = False
    check: Callable[[Mapping[str, Any]], list[str]] | None = None


def _type_name(kind: type) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list", dict: "a table"}[
        kind
    ]


def _check_number(key: str, value: Any, field: Field, problems: list[str]) -> None:
    if isinstance(value, float) and not math.isfinite(value):  # NaN compares false with every bound
        problems.append(f"{key} = {value!r} is not a finite number")
        return
    if field.low is not None and field.above and value <= field.low:
        problems.append(f"{key} = {brief(value)} must be above {field.low!r}")
    elif field.low is not None and value < field.low:
        problems.append(f"{key} = {brief(value)} is below the minimum {field.low!r}")
    if field.high is not None and value > field.high:
        problems.append(f"{key} = {brief(value)} is above the maximum {field.high!r}")


def _check(key: str, value: Any, field: Field, problems: list[str]) -> Any:
    kind = field.kind
    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is float and is_number:
        _check_number(key, value, field, problems)
        return float(value)
    if kind is int and isinstance(value, int) and not isinstance(value, bool):
        _check_number(key, value, field, problems)
        return value
    if kind is bool and isinstance(value, bool):
        return value
    if kind is str and isinstance(value, str):
        if field.choices is not None and value not in field.choices:
            problems.append(f"{key} = {brief(value)} is not one of {', '.join(map(repr, field.choices))}")
        return value
    if kind is list and isinstance(value, list):
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            problems.append(f"{key} must be a list of numbers, got {brief(value)}")
            return value
        if field.length is not None and len(value) != field.length:
            problems.append(f"{key} must have {field.length} elements, got {len(value)}")
            return value  # one problem per key
        for v in value:
            before = len(problems)
            _check_number(key, v, field, problems)
            if len(problems) > before:  # one problem per list, not one per element
                break
        return [float(v) for v in value]
    if kind is dict and (value is None or isinstance(value, dict)):
        if value is not None and field.check is not None:
            problems += field.check(value)
        return value
    problems.append(f"{key} must be {_type_name(kind)}, got {type(value).__name__} {brief(value)}")
    return value


def validate(
    data: Mapping[str, Any], schema: Mapping[str, Field], source: str, required: Sequence[str] = ()
) -> dict[str, Any]:
    """The values of ``data`` checked against ``schema``; raises ``SchemaError`` naming every problem."""
    problems: list[str] = []
    checked: dict[str, Any] = {}
    for key, value in data.items():
        field = schema.get(key)
        if field is None:
            problems.append(f"unknown key {brief(key)} (allowed: {cut(', '.join(sorted(schema)), KEY_LIST_LIMIT)})")
            continue
        checked[key] = _check(cut(key), value, field, problems)
    problems += [f"missing required key '{key}'" for key in required if key not in data]
    if problems:
        raise SchemaError(source, problems)
    return checked


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning a syntax error, a file that is not UTF-8 text or one that cannot be
    read into a ``SchemaError`` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise CosimError(f"parameter file '{path}' does not exist")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SchemaError(str(path), [f"cannot be read: {exc.strerror or exc}"]) from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SchemaError(
            str(path), [f"is not UTF-8 text (byte {brief(data[exc.start : exc.start + 1])} at position {exc.start})"]
        ) from exc
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: e.g. an integer of 5000 digits
        raise SchemaError(
            str(path), [f"not valid TOML: {cut(str(exc).splitlines()[0] if str(exc) else exc, 200)}"]
        ) from exc


def signature_schema(function: Callable, fields: Mapping[str, Field], *, source: str = "") -> dict[str, Field]:
    """One ``Field`` per keyword parameter of ``function``: the one ``fields`` gives, else one whose
    kind is that of the default (a tuple or list default: list), a number >= 0 for numbers. A name
    in ``fields`` that ``function`` does not have is a ``CosimError`` (the two cannot drift apart)."""
    schema: dict[str, Field] = {}
    for name, parameter in inspect.signature(function).parameters.items():
        if parameter.kind not in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY):
            continue
        default = parameter.default
        kind = list if isinstance(default, (list, tuple)) else type(default)
        schema[name] = fields.get(name) or Field(kind, name, low=0.0 if kind in (int, float) else None)
    stray = set(fields) - set(schema)
    if stray:
        raise CosimError(
            f"{source or function.__name__}: fields name parameters "
            f"{function.__name__}() does not have: {sorted(stray)}"
        )
    return schema


def check_arguments(arguments: Mapping[str, Any], schema: Mapping[str, Field], source: str) -> None:
    """Check a function's ``arguments`` (``locals()`` at its start) against ``schema``, tuples and
    arrays as lists; ``SchemaError`` (naming ``source``) lists every bad one."""
    values = {
        k: v.tolist()
        if hasattr(v, "tolist") and not isinstance(v, (int, float))
        else list(v)
        if isinstance(v, tuple)
        else v
        for k, v in arguments.items()
    }
    validate(values, schema, source)
