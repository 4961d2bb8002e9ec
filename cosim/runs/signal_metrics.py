"""Metrics declared by name rather than written as a function: one number of one recorded signal.

A system file's metrics (``cosim.runs.system_study``) are a TOML table, one sub-table per metric::

    [metrics.x_end]
    signal = "body.p.x"        # a recorded column: "block.port" (one element) or an element's name
    kind = "final"             # one of KINDS
    [metrics.x_settled]
    signal = "body.p.x"
    kind = "settling_time"
    band = 0.02                # settling band, a fraction of the change (default 0.02)

``read_metrics(table, source)`` checks every entry (unknown keys and kinds, a missing signal, a
band outside (0, 1)) and reports all problems at once naming the file and the metric;
``check_signals(metrics, columns, source)`` checks the signals against the columns a run records,
before it runs, suggesting close matches; ``compute(metrics, result)`` gives ``{name: number}``
for summary.json, where the metrics table of a sweep finds them (``cosim.runs.metrics_table``).

The kinds, of a signal y [its unit] sampled at the recorded times t [s] (t0 the first):

* ``final``: y at the last recorded time; ``max``, ``min``: over the recorded samples;
* ``mean``: the time average, the trapezoidal integral of y over [t0, t_end] divided by the span;
* ``rms``: the square root of the time average of y^2, integrated the same way;
* ``settling_time`` [s]: from t0 to the first recorded time after which every sample stays within
  ``band`` times |y_final - y(t0)| of y_final (0 when y never leaves that band).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from cosim.errors import KEY_LIST_LIMIT, CosimError, brief, cut, did_you_mean
from cosim.runs.schema import Field, SchemaError, validate

KINDS = ("final", "max", "min", "mean", "rms", "settling_time")
BAND = 0.02
"""The default settling band: 2 % of the signal's change."""

_FIELDS = {
    "signal": Field(str, "the recorded column: 'block.port' or an element's name"),
    "kind": Field(str, "what of the signal", choices=KINDS),
    "band": Field(float, "settling band, a fraction of the change", low=0.0, high=1.0, above=True),
}


@dataclass(frozen=True)
class SignalMetric:
    """One declared metric: ``name`` (its key in summary.json), ``signal``, ``kind``, ``band`` and
    the ``source`` that declared it (a file, for messages)."""

    name: str
    signal: str
    kind: str
    band: float = BAND
    source: str = ""


def read_metrics(table: Any, source: str) -> list[SignalMetric]:
    """The metrics of the TOML table ``table`` (metric name -> its entry), every problem at once
    as a ``SchemaError`` naming ``source`` and each metric."""
    if not isinstance(table, Mapping):
        raise SchemaError(source, [f"metrics must be a table of metrics, got {brief(table)}"])
    problems: list[str] = []
    found: list[SignalMetric] = []
    for name, entry in table.items():
        if not isinstance(entry, Mapping):
            problems.append(f"metrics.{name} must be a table (signal, kind), got {brief(entry)}")
            continue
        try:
            checked = validate(entry, _FIELDS, source, required=("signal", "kind"))
        except SchemaError as exc:
            problems += [f"metrics.{name}: {problem}" for problem in exc.problems]
            continue
        if "band" in checked and checked["kind"] != "settling_time":
            problems.append(f"metrics.{name}: band is for kind 'settling_time', not {checked['kind']!r}")
            continue
        found.append(SignalMetric(name, checked["signal"], checked["kind"], checked.get("band", BAND), source))
    if problems:
        raise SchemaError(source, problems)
    return found


def check_signals(metrics: Iterable[SignalMetric], columns: Iterable[str], source: str) -> None:
    """Every metric's signal is one of ``columns`` (the single columns a run records); a
    ``SchemaError`` naming ``source``, each metric, its signal and where it was declared, with
    close matches."""
    known = list(columns)
    problems = []
    for metric in metrics:
        if metric.signal not in known:
            hint = did_you_mean(metric.signal, known) or f"; the system has: {cut(', '.join(known), KEY_LIST_LIMIT)}"
            declared = f" (declared in '{metric.source}')" if metric.source and metric.source != source else ""
            problems.append(f"metrics.{metric.name}: no signal '{metric.signal}'{hint}{declared}")
    if problems:
        raise SchemaError(source, problems)


def compute(metrics: Iterable[SignalMetric], result) -> dict[str, float]:
    """``{name: value}`` of each metric on ``result`` (``cosim.master.result.Result``)."""
    values = {}
    for metric in metrics:
        if metric.signal not in result:
            recorded = cut(", ".join(result.signals), KEY_LIST_LIMIT)
            raise CosimError(f"metric {metric.name}: signal '{metric.signal}' was not recorded (recorded: {recorded})")
        y = np.asarray(result[metric.signal], dtype=float)
        if y.ndim != 2 or y.shape[1] != 1:
            raise CosimError(f"metric {metric.name}: signal '{metric.signal}' has {y.shape[1]} columns; name one")
        values[metric.name] = _value(metric, result.t, y[:, 0])
    return values


def _value(metric: SignalMetric, t: np.ndarray, y: np.ndarray) -> float:
    kind = metric.kind
    if kind == "final":
        return float(y[-1])
    if kind == "max":
        return float(np.max(y))
    if kind == "min":
        return float(np.min(y))
    span = t[-1] - t[0]
    if kind in ("mean", "rms"):
        if span <= 0:
            return float(y[-1] if kind == "mean" else abs(y[-1]))
        integrand = y if kind == "mean" else y * y
        average = float(np.trapezoid(integrand, t) / span)
        return average if kind == "mean" else float(np.sqrt(average))
    outside = np.abs(y - y[-1]) > metric.band * abs(y[-1] - y[0])
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])  # the last sample outside the band; settled from the next
    return float(t[min(last + 1, t.size - 1)] - t[0])
