"""The ``Study`` of a system file (``.ssp``, ``.ssd``, ``OspSystemStructure.xml``: ``cosim.ssp.read``).

``build(**overrides)`` reads the system with "component.parameter" overrides (a block parameter
or an FMI variable name); the run defaults are the file's. Its **sidecar** ``STEM.cosim.toml``
beside the file (``DP-Ship.ssp`` -> ``DP-Ship.cosim.toml``, ``OspSystemStructure.xml`` ->
``OspSystemStructure.cosim.toml``) declares metrics of its signals, which ``cosim run`` writes
into summary.json and a sweep's metrics table tabulates (``cosim.runs.signal_metrics``)::

    [metrics.x_end]
    signal = "body.p.x"
    kind = "final"          # final, max, min, mean, rms, settling_time (band = 0.02)

An SSP file (``.ssp``, ``.ssd``) may declare them itself, in an annotation of its own type on the
``SystemStructureDescription`` or its ``System`` (SSP lets any tool add one; tools that do not
know the type skip it), one element ``Metric`` per metric with the same keys as attributes::

    <ssd:Annotations>
      <ssc:Annotation type="org.usm-cosim.metrics">
        <Metric name="x_end" signal="body.p.x" kind="final"/>
      </ssc:Annotation>
    </ssd:Annotations>

An OspSystemStructure.xml has no such place (libcosim checks it against its schema): its metrics
are the sidecar's. A metric named by both the file and the sidecar is an error naming both.

The metrics are checked when the file is loaded (every problem at once, naming the sidecar or
the file and the metric), their signals when the diagram is built (before the run starts, close
matches suggested). ``preflight(keys)`` checks the override keys of a sweep (``--set``, ``--grid``,
``--range``) against the system's components and their parameters and variables once, before
any run starts: every bad key at once, naming the flag, the key and the file, with close matches.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from cosim.master.result_columns import column_labels
from cosim.runs.schema import Field, SchemaError, load_toml, validate
from cosim.runs.signal_metrics import SignalMetric, check_signals, compute, read_metrics
from cosim.runs.study import LEGACY_PLANT, Study

SIDECAR = ".cosim.toml"
"""What follows the system file's stem in the name of its sidecar."""
ANNOTATION = "org.usm-cosim.metrics"
"""The type of an SSP annotation declaring metrics."""


def sidecar_path(path: str | Path) -> Path:
    """The sidecar of the system file ``path`` (see the module docstring), there or not."""
    path = Path(path)
    return path.with_name(path.stem + SIDECAR)


def read_sidecar(path: str | Path) -> list[SignalMetric]:
    """The metrics the sidecar of the system file ``path`` declares (none without a sidecar)."""
    file = sidecar_path(path)
    if not file.is_file():
        return []
    data = validate(load_toml(file), {"metrics": Field(dict, "the metrics, by name")}, str(file))
    return read_metrics(data.get("metrics") or {}, str(file))


def declared_metrics(path: str | Path) -> list[SignalMetric]:
    """The metrics the SSP file ``path`` declares in its ``ANNOTATION`` annotations (none for an
    OSP file), checked as the sidecar's; the source named is the file and the annotation."""
    from cosim.ssp.read import SSC, SSD, system_root

    root = system_root(path)
    if root.tag.endswith("OspSystemStructure"):
        return []
    entries: dict[str, dict[str, Any]] = {}
    for where in (f"{SSD}Annotations/{SSC}Annotation", f"{SSD}System/{SSD}Annotations/{SSC}Annotation"):
        for annotation in root.findall(where):
            if annotation.get("type") == ANNOTATION:
                for element in annotation.iter():
                    if element.tag.rpartition("}")[2] == "Metric":
                        attributes = dict(element.attrib)
                        entries[attributes.pop("name", f"<Metric without a name, #{len(entries) + 1}>")] = attributes
    for entry in entries.values():
        if "band" in entry:
            try:
                entry["band"] = float(entry["band"])
            except ValueError:
                pass  # read_metrics names it: band must be a number
    return read_metrics(entries, f"{path} (annotation {ANNOTATION})")


def system_metrics(path: Path) -> list[SignalMetric]:
    """The file's declared metrics and its sidecar's; a name in both is a ``SchemaError``."""
    declared, sidecar = declared_metrics(path), read_sidecar(path)
    twice = sorted({m.name for m in declared} & {m.name for m in sidecar})
    if twice:
        raise SchemaError(
            str(sidecar_path(path)), [f"metrics.{name}: declared in '{path}' too; keep one" for name in twice]
        )
    return declared + sidecar


def recorded_columns(diagram) -> list[str]:
    """The single columns a run of ``diagram`` can record: "block.port" of a one-element port, each
    element's label (``block.port[i]``), and the FMU's variable names of its ports' elements."""
    columns: list[str] = []
    for block in diagram.blocks.values():
        for port_name, port in block.output_ports.items():
            name = f"{block.name}.{port_name}"
            columns += column_labels(name, port.size)
            if port.element_names is not None:
                columns += [f"{block.name}.{label}" for label in port.element_labels()]
    return list(dict.fromkeys(columns))  # an FMU's scalar output is labelled by both


def system_study(path: str | Path) -> Study:
    """The ``Study`` of the system file ``path`` (see the module docstring)."""
    from cosim.ssp.read import read_system, system_defaults

    path = Path(path).resolve()
    metrics = system_metrics(path)

    def build(**overrides: Any):
        diagram = read_system(path, overrides).diagram
        check_signals(metrics, recorded_columns(diagram), str(path))
        return diagram

    return Study(
        build=build,
        simulation=system_defaults(path),
        metrics=(lambda result: compute(metrics, result)) if metrics else None,
        plant=LEGACY_PLANT,  # --plant as before
        worker_preload=("cosim.ssp.read",),  # what a worker's build imports: the reader, FMI, fmpy
        preflight=lambda keys: check_keys(path, keys),
        source=str(path),
    )


def check_keys(path: Path, keys: Mapping[str, str]) -> None:
    """The override ``keys`` (key -> the flag that gave it) of the system file ``path`` checked
    against its components (``cosim.ssp.read.override_problem``), all at once as a
    ``SystemFileError`` naming the file."""
    if not keys:
        return
    from cosim.ssp.read import SystemFileError, override_problem, read_system

    components = read_system(path).components
    problems = [f"{flag} {p}" for key, flag in keys.items() if (p := override_problem(key, components)) is not None]
    if problems:
        raise SystemFileError(path, problems)
