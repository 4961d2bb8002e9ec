"""Named scenarios of a study: parameter sets for ``build``, by name.

A ``Scenarios`` object has ``names()`` (sorted, or None when it cannot list them) and
``load(name) -> Scenario`` (the name, its build parameters and a one-line description).

* ``TomlScenarios(folder, schema, default=None)``: one TOML file per scenario, ``folder/NAME.toml``,
  with a one-line ``description`` (naming the figure it reproduces, say) and any parameters of
  ``schema`` (``cosim.runs.schema.Field`` by name), every problem of a file reported at once with file
  and key. A name must be one of ``names()``, so ``--scenario ../../x`` reaches no other file.
  Besides the parameters a file may give ``start``, a table of start values of unconnected
  inputs (``"block.input" = value``), and ``[[events]]``, timed events (``cosim.runs.events``).
* ``FunctionScenarios(load, names=None)``: the old diagram-file functions ``load_scenario(name) ->
  dict`` and ``list_scenarios()``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from cosim.errors import CosimError, brief, one_line
from cosim.runs.events import Event, toml_events
from cosim.runs.schema import Field, SchemaError, load_toml, validate

DESCRIPTION = Field(str, "one line saying what the scenario reproduces")


@dataclass(frozen=True)
class Scenario:
    """One scenario: its ``name``, the ``params`` it gives ``build``, a one-line ``description``,
    start values of inputs (``starts``: "block.input" -> value) and timed ``events``."""

    name: str
    params: dict[str, Any] = field(default_factory=dict)
    description: str | None = None
    starts: dict[str, Any] = field(default_factory=dict)
    events: tuple[Event, ...] = ()


class Scenarios:
    """What a study's scenarios offer; see the module docstring."""

    def names(self) -> list[str] | None:
        raise NotImplementedError

    def load(self, name: str) -> Scenario:
        raise NotImplementedError


class TomlScenarios(Scenarios):
    """The scenarios ``folder/*.toml`` checked against ``schema`` (build parameters by name; the
    required ``description`` is added). ``default`` is the scenario ``load(None)`` gives."""

    def __init__(self, folder: str | Path, schema: Mapping[str, Field], *, default: str | None = None):
        self.folder = Path(folder)
        self.schema = {"description": DESCRIPTION, **schema}
        self.default = default

    def names(self) -> list[str]:
        """The stems of ``folder/*.toml``, sorted."""
        return sorted(path.stem for path in self.folder.glob("*.toml"))

    def file(self, name: str) -> Path:
        """The file of scenario ``name``, one of ``names()`` (so no name reaches outside ``folder``)."""
        known = self.names()
        if not isinstance(name, str) or name not in known:
            raise CosimError(f"unknown scenario {brief(name)}; known: {', '.join(known)}")
        return self.folder / f"{name}.toml"

    def load(self, name: str | None = None) -> Scenario:
        """Scenario ``name`` (None: ``default``), validated; ``SchemaError`` lists every problem."""
        name = name if name is not None else self.default
        path = self.file(name)
        data = load_toml(path)
        events = tuple(toml_events(data.pop("events"), str(path))) if "events" in data else ()
        starts = data.pop("start", {})
        if not isinstance(starts, dict):
            raise SchemaError(str(path), [f'start must be a table of "block.input" = value, got {brief(starts)}'])
        params, description = self.validate(data, str(path))
        return Scenario(name, params, description, starts, events)

    def parameters(self, name: str | None = None) -> dict[str, Any]:
        """The build parameters of scenario ``name`` (the old ``load_scenario``)."""
        return self.load(name).params

    def validate(self, data: Mapping[str, Any], source: str) -> tuple[dict[str, Any], str]:
        """``data`` checked against the schema (``description`` required): (parameters, description)."""
        checked = validate(data, self.schema, source, required=("description",))
        description = checked.pop("description")
        if "\n" in description or not description.strip():
            raise SchemaError(source, [f"description must be one non-empty line, got {brief(description)}"])
        return checked, description


class FunctionScenarios(Scenarios):
    """Scenarios given by functions: ``load(name) -> dict`` and optionally ``names() -> list``.
    ``source`` names the diagram file in errors."""

    def __init__(
        self,
        load: Callable[[str], Mapping[str, Any]] | None,
        names: Callable[[], list[str]] | None = None,
        source: str = "<study>",
    ):
        self._load, self._names, self.source = load, names, source

    def names(self) -> list[str] | None:
        return None if self._names is None else list(self._names())

    def load(self, name: str) -> Scenario:
        if self._load is None:
            raise CosimError(f"diagram file '{self.source}' defines no scenarios (no load_scenario function)")
        try:
            return Scenario(name, dict(self._load(name)))
        except CosimError:
            raise
        except Exception as exc:
            raise CosimError(
                f"load_scenario({brief(name)}) of '{self.source}' failed: {type(exc).__name__}: {one_line(exc)}"
            ) from exc
