"""What a diagram file offers the command line: one ``Study``.

A study is the diagram (``build(**params) -> Diagram``; its keyword arguments are the parameters
``--set`` overrides) and what goes with it::

    STUDY = Study(
        build=build,                       # required
        simulation={"step": 0.001, "t_end": 200.0, "record": [...]},   # run defaults, SIMULATION_KEYS
        scenarios=TomlScenarios(HERE / "scenarios", schema),           # cosim.runs.scenarios: --scenario NAME
        metrics=metrics,                   # metrics(result) -> {name: number}, into summary.json
        report=report,                     # report(result, out_dir, params, scenario) -> summary entries
        sweep_report=sweep_report,         # the same, for each run of a sweep (default: report; False: none)
        compare=compare,                   # compare(results, out_dir, summaries): after a sweep
        scene=scene,                       # scene(result, params, samples) -> 3D lines: cosim view
        swap_parameters={"plant": ["p0"]}, # what a --swap copies from the native block to the FMU
        plant="plant",                     # the block --plant PATH.fmu swaps
        worker_preload=("components.sweep_worker",),  # imported once by a sweep's fork server
        preflight=preflight,               # preflight(keys): a sweep's parameter keys checked at once
    )

``report`` gets the run's parameters (the scenario's with the ``--set`` overrides) and its
``cosim.runs.scenarios.Scenario`` (``name`` and ``description``; None without ``--scenario``), so it
needs to read no scenario file; it draws into
``out_dir`` and returns entries for summary.json. ``metrics`` and ``report`` run after the run,
when its figures are drawn. ``sweep_report`` (same signature) is what each run of a sweep draws
instead, e.g. without the costly parts only a single run needs; ``sweep_report=False``: a sweep's
runs draw no figures (their metrics still go into summary.json), the study's ``compare`` draws the
sweep's (``cosim sweep --full-report`` draws ``report`` in every run). ``worker_preload`` names
modules that a sweep's fork server imports once, after the diagram file's own imports, before it
forks each run's worker (``cosim.runs.sweep.worker_modules``): a module whose import does what
every run would otherwise do first (load its compiled kernels), so that each worker starts with it
done.
``scene(result, params, samples)`` is what ``cosim view`` plays in 3D (``cosim.runs.view_data``): a
mapping with ``"segments"``, an array (len(samples), n, 2, 3) of the start and end [m] of n line
segments at each sample index of ``samples`` (NaN where not drawn), and optionally ``"trail"``
((len(result.t), 3) [m], a point drawn as the trace of its past) and ``"path"`` ((m, 3) [m], fixed).
``preflight(keys)`` (keys: parameter name -> the flag that set it, ``--set``, ``--grid``,
``--range``) is called once before a sweep's runs start, for a study whose ``build`` takes any
keyword (a system file's: ``cosim.runs.system_study``); it raises a ``CosimError`` naming every
unknown key, so that a misspelt one is not found by each run failing.

A diagram file defines ``STUDY``, or (the older contract, still read) the module attributes
``build``, ``SIMULATION``, ``load_scenario(name) -> dict``, ``list_scenarios()``, ``report(result,
out_dir, params, scenario_name)``, ``compare`` and ``SWAP_PARAMETERS``: ``Study.from_module``
makes the same object of either. Such an older file keeps ``--plant`` swapping its block "plant".
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Callable, Mapping, Sequence

from cosim.errors import KEY_LIST_LIMIT, CosimError, brief, cut, one_line
from cosim.runs.scenarios import FunctionScenarios, Scenario, Scenarios

SIMULATION_KEYS = (
    "step",
    "t_end",
    "t0",
    "method",
    "record",
    "record_interval",
    "extrapolation",
    *("rtol", "atol", "min_step", "max_step", "rollback", "tick"),  # method="adaptive" (cosim.master.adaptive)
    *("iterate", "coupling_tol", "max_iterations"),  # cosim.master.iteration
    *("power_bonds", "safety_factor", "min_change_rate", "max_change_rate", "p_gain", "i_gain"),  # method="ecco"
)
LEGACY_PLANT = "plant"
"""The block ``--plant`` swaps in a diagram file without ``STUDY`` (as it always did)."""


@dataclass(frozen=True)
class Study:
    """See the module docstring. ``source`` names the diagram file in messages (set by
    ``from_module``)."""

    build: Callable[..., Any]
    simulation: Mapping[str, Any] = field(default_factory=dict)
    scenarios: Scenarios | None = None
    metrics: Callable[[Any], Mapping[str, Any]] | None = None
    report: Callable[..., Mapping[str, Any] | None] | None = None
    sweep_report: Callable[..., Mapping[str, Any] | None] | bool | None = None
    compare: Callable[..., Any] | None = None
    scene: Callable[..., Mapping[str, Any]] | None = None
    swap_parameters: Mapping[str, Sequence[str]] = field(default_factory=dict)
    plant: str | None = None
    worker_preload: tuple[str, ...] = ()
    preflight: Callable[[Mapping[str, str]], None] | None = None
    source: str = "<study>"

    def __post_init__(self) -> None:
        wrong = [] if callable(self.build) else ["build"]
        wrong += [
            name
            for name in ("metrics", "report", "sweep_report", "compare", "scene", "preflight")
            if getattr(self, name) is not None
            and not callable(getattr(self, name))
            and not (name == "sweep_report" and self.sweep_report is False)
        ]
        if not isinstance(self.worker_preload, tuple) or not all(
            isinstance(name, str) and all(part.isidentifier() for part in name.split("."))
            for name in self.worker_preload
        ):
            wrong.append("worker_preload (a tuple of module names)")
        if self.scenarios is not None and not isinstance(self.scenarios, Scenarios):
            wrong.append("scenarios (a cosim.runs.scenarios.Scenarios, e.g. TomlScenarios)")
        if wrong:
            raise CosimError(f"Study of '{self.source}': {', '.join(wrong)} of the wrong kind")

    # ----- making one ----------------------------------------------------------------------------
    @classmethod
    def from_module(cls, module: ModuleType) -> "Study":
        """The ``STUDY`` of a diagram file's module, else one made of its older attributes."""
        source = str(getattr(module, "__file__", None) or module.__name__)
        study = getattr(module, "STUDY", None)
        if study is not None:
            if not isinstance(study, Study):
                raise CosimError(f"STUDY of '{source}' is a {type(study).__name__}, not a cosim.runs.study.Study")
            return study if study.source != "<study>" else dataclasses.replace(study, source=source)
        build = getattr(module, "build", None)
        if not callable(build):
            raise CosimError(f"diagram file '{source}' defines no build(**params) function")
        load, names = getattr(module, "load_scenario", None), getattr(module, "list_scenarios", None)
        old_report = getattr(module, "report", None)
        report = None
        if old_report is not None:

            def report(result, out_dir, params, scenario):  # the older report takes the scenario's name
                return old_report(result, out_dir, params, None if scenario is None else scenario.name)

        return cls(
            build=build,
            simulation=getattr(module, "SIMULATION", None) or {},
            scenarios=FunctionScenarios(load, names, source) if load or names else None,
            report=report,
            compare=getattr(module, "compare", None),
            swap_parameters=getattr(module, "SWAP_PARAMETERS", None) or {},
            plant=LEGACY_PLANT,
            source=source,
        )

    # ----- what the runner asks ------------------------------------------------------------------
    def parameters(self) -> dict[str, Any]:
        """The parameters ``build`` accepts, with their defaults (``inspect.Parameter.empty`` if none)."""
        return {
            name: p.default
            for name, p in inspect.signature(self.build).parameters.items()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        }

    def accepts_any_keyword(self) -> bool:
        return any(p.kind == p.VAR_KEYWORD for p in inspect.signature(self.build).parameters.values())

    def build_diagram(self, params: Mapping[str, Any]):
        """``build(**params)``, first checking every name against its signature."""
        known = self.parameters()
        unknown = [k for k in params if k not in known]
        if unknown and not self.accepts_any_keyword():
            raise CosimError(
                f"unknown parameter(s) {', '.join(k if k.isidentifier() else brief(k) for k in unknown)} "
                f"for build() of '{self.source}'; it accepts: {cut(', '.join(known) or 'none', KEY_LIST_LIMIT)}"
            )
        try:
            return self.build(**params)
        except CosimError:
            raise
        except Exception as exc:
            raise CosimError(
                f"build() of '{self.source}' failed with {brief(dict(params))}: {type(exc).__name__}: {one_line(exc)}"
            ) from exc

    def simulation_defaults(self) -> dict[str, Any]:
        """The run defaults, checked for unknown keys."""
        defaults = dict(self.simulation or {})
        unknown = [k for k in defaults if k not in SIMULATION_KEYS]
        if unknown:
            raise CosimError(
                f"SIMULATION of '{self.source}' has unknown key(s) {unknown}; allowed: {', '.join(SIMULATION_KEYS)}"
            )
        return defaults

    def scenario_names(self) -> list[str]:
        """The names of the scenarios; a ``CosimError`` when the study cannot list them."""
        names = self.scenarios.names() if self.scenarios is not None else None
        if names is None:
            raise CosimError(f"diagram file '{self.source}' defines no list_scenarios(); nothing to sweep")
        return list(names)

    def scenario(self, name: str | None) -> Scenario | None:
        """Scenario ``name`` (None for None); the name must be one of ``scenario_names()`` when the
        study lists them."""
        if name is None:
            return None
        if self.scenarios is None:
            raise CosimError(f"diagram file '{self.source}' defines no scenarios (no load_scenario function)")
        known = self.scenarios.names()
        if known is not None and name not in known:
            raise CosimError(f"unknown scenario {brief(name)} of '{self.source}'; known: {', '.join(known)}")
        return self.scenarios.load(name)

    def swaps(self) -> dict[str, tuple[str, ...]]:
        """``swap_parameters`` checked: block name -> parameter names."""
        return _swap_declaration(self.swap_parameters, self.source)

    def plant_swap(self, fmu) -> str:
        """``--plant FMU`` as a ``--swap`` pair, or a ``CosimError`` when the study names no plant."""
        if self.plant is None:
            raise CosimError(
                f"--plant: '{self.source}' names no plant block (Study(plant=...)); use --swap BLOCK=PATH.fmu"
            )
        return f"{self.plant}={fmu}"

    def summary_entries(
        self, result, out_dir, params: Mapping[str, Any], scenario: Scenario | None, in_sweep: bool = False
    ) -> dict[str, Any]:
        """``metrics(result)`` and what the run's report (``run_report``, drawing into ``out_dir``)
        returns, for summary.json."""
        entries: dict[str, Any] = dict(self.metrics(result)) if self.metrics is not None else {}
        report = self.run_report(in_sweep)
        if report:
            entries.update(report(result, out_dir, params, scenario) or {})
        return entries

    def run_report(self, in_sweep: bool = False) -> Callable[..., Mapping[str, Any] | None] | bool | None:
        """What a run draws: ``report``, or for a run of a sweep ``sweep_report`` when the study has
        one; None: no report (the run draws ``signals.png``), False: no figures."""
        return self.sweep_report if in_sweep and self.sweep_report is not None else self.report


def _swap_declaration(declared: Any, source: str) -> dict[str, tuple[str, ...]]:
    if not isinstance(declared, Mapping) or not all(
        isinstance(names, (list, tuple)) and all(isinstance(n, str) for n in names) for names in declared.values()
    ):
        raise CosimError(
            f"SWAP_PARAMETERS of '{source}' must map block names to lists of parameter names, got {brief(declared)}"
        )
    return {block: tuple(names) for block, names in declared.items()}


def as_study(diagram_file: Study | ModuleType) -> Study:
    """``diagram_file`` itself when it is a ``Study``, else ``Study.from_module(diagram_file)``."""
    return diagram_file if isinstance(diagram_file, Study) else Study.from_module(diagram_file)
