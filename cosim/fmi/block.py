"""``FmuBlock``: an FMU of FMI 1.0, 2.0 or 3.0, co-simulation or model exchange, as a block.

    plant = FmuBlock("plant", "fmus/build/SnakeModel.fmu", parameters={"p0": [0.0, 10.0, -5.0]})
    ball = FmuBlock("ball", "BouncingBall.fmu", kind="me", integrator="cvode", rtol=1e-8)

==============================  ==================================================================
FMI                             ``FmuBlock``
==============================  ==================================================================
input ``u[1]`` .. ``u[n]``       input port ``u`` of size n (an FMI 3.0 array: of its shape),
                                of the variable's type (``cosim.fmi.variables``); default = start
output ``y``                    output port ``y``; ``depends_on`` per ``feedthrough``
parameter ``k``, ``K[i,j]``      block parameter ``k`` (scalar), ``K`` (array); value = start;
                                ``set_parameter`` during a run reaches the FMU where the
                                variable is tunable and is refused where it is fixed
instantiate                     the constructor (the archive is extracted to a private folder)
initialization mode             ``initialize(t0)`` (after a reset on a second run)
set inputs / get outputs        ``compute_outputs`` (see "Call order")
doStep (CS); integration and    ``do_step`` (``cosim.fmi.exchange`` for model exchange)
events (ME)
terminate request               ``cosim.StopSimulation``: the run ends after the step
get/set FMU state               ``get_state`` / ``set_state`` (serialised to bytes when the FMU can)
terminate, free instance        ``terminate()``, which also removes the extracted folder
==============================  ==================================================================

Kind
----
``kind="auto"`` takes co-simulation where the FMU has it, else model exchange; "cs" or "me" ask
for one. A model-exchange FMU is integrated inside the block (``integrator`` "cvode" or "rk4";
CVODE's ``method`` "bdf" or "adams", ``rtol``, ``atol`` (times each state's nominal value; None:
``rtol``), ``max_step`` [s]; rk4's ``substeps``; ``event_tolerance`` [s],
``max_event_iterations``; see ``cosim.fmi.exchange``). ``solver_statistics()`` counts CVODE's
steps, right-hand side evaluations and restarts.

Dependencies and call order
---------------------------
``feedthrough="declared"`` (default) takes each output's dependencies from the FMU's
ModelStructure where it declares them; an output without dependency information (every FMI 1.0
FMU; FMI 2.0/3.0 outputs without a ``dependencies`` attribute) is taken to have no direct
feedthrough, as other masters (libcosim, fmpy) run such FMUs: its value at a communication point
is the one the last doStep left. ``"none"`` takes that for every output, ``"all"`` makes every
output depend on every input (FMI 2.0's strict reading of a missing attribute, which puts such an
FMU in an algebraic loop in any feedback). ``undeclared_outputs`` lists the outputs without
dependency information.

Per communication step the master calls, for each FMU block:

* ``compute_outputs(t_k, u)``: when some output has direct feedthrough, set the inputs that
  changed, then get the outputs; else only get the outputs (inputs are never set at this point, so
  an FMU that computes its outputs only inside doStep, as 20-sim exports do, shows exactly what its
  last doStep computed);
* ``do_step(t_k, h, u)``: set the inputs that changed, then doStep (CS) or integrate (ME; discrete
  inputs and tunable parameters that changed are set in event mode at t_k first).

With the master's Jacobi method that is "get outputs, set inputs, doStep" at every point, the
order libcosim uses; feedthrough FMUs get "set, get" where their declared dependencies need it.

Every failed FMI call raises ``FmuCallError`` naming the FMU file, the instance and the call; an
unusable file ``FmuFileError``; an unsupported feature ``FmuUnsupportedError``; a failed
integration ``FmuSolverError``.
"""

from __future__ import annotations

import importlib
import math
import shutil
import weakref
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Mapping, Sequence
from xml.etree import ElementTree

import numpy as np

from cosim.core.block import PORT_TYPES, Block, Signals
from cosim.errors import StopSimulation
from cosim.fmi.adapter import WARNING, Adapter, open_adapter
from cosim.fmi.archive import extract_fmu
from cosim.fmi.errors import FmuCallError, FmuError, FmuFileError, FmuUnsupportedError, FmuVariableError
from cosim.fmi.exchange import ModelExchange
from cosim.fmi.variables import PORT_TYPE, Group, group_variables, output_dependencies, parse_value

KINDS = ("auto", "cs", "me")
VERSIONS = ("1.0", "2.0", "3.0")
_INT64_MAX = np.iinfo(np.int64).max


def read_description(folder: Path, fmu: Path, instance: str) -> Any:
    """fmpy's model description of the extracted FMU, after checking its FMI version."""
    from fmpy import read_model_description

    try:
        version = ElementTree.parse(folder / "modelDescription.xml").getroot().get("fmiVersion")
    except ElementTree.ParseError as exc:
        raise FmuFileError(f"modelDescription.xml is not valid XML: {exc}", fmu=fmu, instance=instance) from exc
    if version is None or version[:3] not in VERSIONS:
        raise FmuFileError(
            f"FMI version {version!r} is not supported (FMI 1.0, 2.0 and 3.0 are)", fmu=fmu, instance=instance
        )
    try:
        return read_model_description(str(folder), validate=False)
    except Exception as exc:
        from cosim.fmi.inspect import description_problems

        found = description_problems(ElementTree.parse(folder / "modelDescription.xml").getroot())
        raise FmuFileError(
            f"cannot read modelDescription.xml: {exc}" + (f" ({'; '.join(found)})" if found else ""),
            fmu=fmu,
            instance=instance,
        ) from exc


class _Port:
    """Where one port's values lie in a channel's buffer, and their type."""

    __slots__ = ("name", "view", "part", "dtype", "exact", "given")

    def __init__(self, name: str, view: np.ndarray, part: slice, dtype: Any):
        self.name, self.view, self.part, self.dtype = name, view, part, dtype
        self.exact = view.dtype == dtype  # the buffer holds the port's own type (compare as bytes)
        self.given: np.ndarray | None = None
        """The array last given for an input: the master passes arrays that nobody mutates, so
        the same object again means the same values (no comparison needed)."""


class FmuBlock(Block):
    """An FMU as a block (see the module docstring).

    ``parameters`` overrides start values of FMU parameters by their grouped name (an array for
    ``K[i]``/``K[i,j]``); ``period`` is the block's sample period [s] (None: every master step).

    ``debug_logging``: None (the default) instantiates the FMU with ``loggingOn`` true and leaves
    the categories to it (an FMU that honours ``loggingOn`` for its errors too, as pythonfmu's do,
    would else fail without saying why); True also switches every category on, a list of the log
    categories its modelDescription.xml declares only those (FMI 2.0/3.0); False (fmpy's
    default) switches it off: the FMU then reports warnings and errors only, if it keeps to FMI.
    Every message goes to the logger ``cosim.fmi.logs`` with its status and category (see that
    module), messages of status OK at INFO, below the default level of a run's ``fmu.log``.

    ``isolate=True`` hosts the FMU in a child process and returns a
    ``cosim.fmi.isolated.IsolatedFmuBlock`` (a subclass: ``isinstance(block, FmuBlock)`` holds), so
    that a crash or exit inside the FMU, or a call longer than ``call_timeout`` [s] (None: no
    limit; isolated FMUs only), becomes an ``FmuCallError`` instead of ending this process.
    """

    _isolated: type[FmuBlock] | None = None
    """The subclass that hosts the FMU in a child process, ``IsolatedFmuBlock``: it names itself
    (``class IsolatedFmuBlock(FmuBlock, hosts_in_child=True)``), so that this module need not import
    ``cosim.fmi.isolated``, which imports it. The first ``FmuBlock(..., isolate=True)`` loads that
    module by name if nothing has yet (the facade ``cosim.fmi`` imports at first use only, so that
    an exported FMU's slave does not load this module and fmpy)."""

    def __init_subclass__(cls, hosts_in_child: bool = False, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if hosts_in_child:
            FmuBlock._isolated = cls

    def __new__(cls, *args: Any, isolate: bool = False, **options: Any) -> "FmuBlock":
        if isolate and cls is FmuBlock:
            if FmuBlock._isolated is None:
                importlib.import_module("cosim.fmi.isolated")  # defines and registers the subclass
            cls = FmuBlock._isolated
        return super().__new__(cls)

    def __init__(
        self,
        name: str,
        path: str | Path,
        parameters: Mapping[str, Any] | None = None,
        *,
        kind: str = "auto",
        feedthrough: str = "declared",
        period: float | None = None,
        integrator: str = "cvode",
        substeps: int = 1,
        rtol: float = 1e-6,
        atol: float | None = None,
        max_step: float = math.inf,
        method: str = "bdf",
        event_tolerance: float = 1e-10,
        max_event_iterations: int = 100,
        isolate: bool = False,
        call_timeout: float | None = None,
        debug_logging: bool | Sequence[str] | None = None,
    ):
        if call_timeout is not None:
            raise FmuError(
                f"call_timeout={call_timeout!r} needs isolate=True: only a call in a child process can be ended",
                fmu=path,
                instance=name,
            )
        super().__init__(name, period=period)
        self.path = Path(path)
        self._adapter: Adapter | None = None
        self._exchange: ModelExchange | None = None
        self.group: Any = None
        """The ``cosim.fmi.step_group.FmuStepGroup`` that steps this FMU in compiled code, if any
        (told of every initialize, set_state and terminate)."""
        self._running = False
        self._saved_states: list[Any] = []
        self._pending: dict[str, Any] = {}
        self._starts: dict[str, tuple[str, int, Any]] = {}
        """Start values set by ``set_variable`` of variables other than parameters and inputs:
        name -> (FMI type, value reference, value)."""
        self._folder = extract_fmu(self.path, name)
        self._cleanup = weakref.finalize(self, shutil.rmtree, str(self._folder), True)
        try:
            if kind not in KINDS:
                raise FmuError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}", fmu=self.path, instance=name)
            md = read_description(self._folder, self.path, name)
            self.model_description = md
            self.fmi_version = md.fmiVersion[:3]
            self.kind = self._choose_kind(md, kind)
            self._check_supported(md)
            self._declare(md, feedthrough)
            for key, value in (parameters or {}).items():
                self.set_parameter(key, value)
            self._adapter = open_adapter(
                md, self._folder, name, self.kind, self.path, self._debug_logging(md, debug_logging)
            )
            self._open_channels()
            self.input_derivative_order = self._interpolation_order(md)
            self._input_derivatives: tuple[list[int], list[int], list[float]] | None = None
            self._derivatives_sent: set[tuple[str, int]] = set()
            """(port, order) of the derivatives last set (the FMU keeps them until set again)."""
            if self.kind == "me":
                needs_completed = self.fmi_version == "1.0" or md.modelExchange.needsCompletedIntegratorStep
                try:
                    self._exchange = ModelExchange(
                        self._adapter,
                        nx=md.numberOfContinuousStates,
                        nz=md.numberOfEventIndicators,
                        integrator=integrator,
                        substeps=substeps,
                        rtol=rtol,
                        atol=atol,
                        max_step=max_step,
                        method=method,
                        event_tolerance=event_tolerance,
                        max_event_iterations=max_event_iterations,
                        completed_step_needed=needs_completed,
                    )
                except ValueError as exc:
                    raise FmuError(str(exc), fmu=self.path, instance=name) from None
        except BaseException:
            self.terminate()
            raise

    # ----- description -------------------------------------------------------------------------
    def _choose_kind(self, md: Any, kind: str) -> str:
        have = [k for k, interface in (("cs", md.coSimulation), ("me", md.modelExchange)) if interface is not None]
        if kind == "auto" and have:
            return have[0]
        if kind in have:
            return kind
        names = {"cs": "co-simulation", "me": "model exchange"}
        if not have:
            extra = "; scheduled execution is not supported" if md.scheduledExecution is not None else ""
            raise FmuUnsupportedError(
                f"the FMU has neither a co-simulation nor a model-exchange interface{extra}",
                fmu=self.path,
                instance=self.name,
            )
        raise FmuUnsupportedError(
            f"kind '{kind}' asked for, but the FMU has only {names[have[0]]} (kind='{have[0]}' or 'auto')",
            fmu=self.path,
            instance=self.name,
        )

    def _interpolation_order(self, md: Any) -> int:
        """2 for an FMI 2.0 co-simulation FMU that declares ``canInterpolateInputs`` (it gets
        ``fmi2SetRealInputDerivatives`` of orders 1 and 2), else 0: the inputs are held. FMI 3.0
        has no input derivatives (``fmi3SetInputDerivatives`` was dropped; its intermediate update
        is not used here), and FMI 1.0's are not used."""
        interpolates = self.kind == "cs" and self.fmi_version == "2.0" and md.coSimulation.canInterpolateInputs
        return 2 if interpolates else 0

    def set_input_derivatives(self, t: float, derivatives: Mapping[str, tuple[np.ndarray, ...]]) -> None:
        """Kept for the next ``do_step``, which sends them after the inputs. The FMU keeps
        derivatives until they are set again, so the ports and orders of the last call that are
        not given now are sent as zeros: a port not listed is held, as the block contract says."""
        vrs, orders, values = [], [], []
        given = set()
        for port, ders in derivatives.items():
            references = self._inputs[port].value_references
            for order, d in enumerate(ders, start=1):
                vrs += references
                orders += [order] * len(references)
                values += [float(v) for v in d]
                given.add((port, order))
        for port, order in sorted(self._derivatives_sent - given):
            references = self._inputs[port].value_references
            vrs += references
            orders += [order] * len(references)
            values += [0.0] * len(references)
        self._derivatives_sent = given
        self._input_derivatives = (vrs, orders, values)

    def _debug_logging(self, md: Any, asked: bool | Sequence[str] | None) -> bool | tuple[str, ...] | None:
        """``debug_logging`` checked: None, a bool, or log categories the FMU declares (FMI 2.0/3.0)."""
        if asked is None or isinstance(asked, (bool, np.bool_)):
            return None if asked is None else bool(asked)
        if isinstance(asked, str) or not all(isinstance(c, str) for c in asked):
            raise FmuError(
                f"debug_logging must be None, True, False or a list of log categories, got {asked!r}",
                fmu=self.path,
                instance=self.name,
            )
        declared = [c.name for c in getattr(md, "logCategories", [])]
        unknown = [c for c in asked if c not in declared]
        if self.fmi_version == "1.0" or unknown:
            raise FmuError(
                f"debug_logging: the FMU has no log categor{'y' if len(unknown) == 1 else 'ies'} "
                f"{', '.join(unknown or asked)} (it declares: {', '.join(declared) or 'none'}; "
                f"FMI 1.0 has none: use True)",
                fmu=self.path,
                instance=self.name,
            )
        return tuple(asked)

    def _check_supported(self, md: Any) -> None:
        names = Counter(v.name for v in md.modelVariables)
        twice = [f"'{name}' ({n} times)" for name, n in names.items() if n > 1]
        if twice:  # FMI: names are unique; which variable a name means would be a guess
            raise FmuFileError(
                f"variable names given more than once: {', '.join(twice)} (cosim validate lists every problem)",
                fmu=self.path,
                instance=self.name,
            )
        clocks = [v.name for v in md.modelVariables if v.type == "Clock" or v.clocks]
        if clocks:
            raise FmuUnsupportedError(
                f"FMI 3.0 clocks are not supported (clock and clocked variables: "
                f"{', '.join(clocks[:5])}{', ...' if len(clocks) > 5 else ''})",
                fmu=self.path,
                instance=self.name,
            )

    def _declare(self, md: Any, feedthrough: str) -> None:
        by_causality = defaultdict(list)
        for variable in md.modelVariables:
            by_causality[variable.causality].append(variable)
        inputs = group_variables(by_causality["input"], self.path, self.name)
        outputs = group_variables(by_causality["output"], self.path, self.name)
        self.unported = [g.name for g in (*inputs.values(), *outputs.values()) if g.port_type is None]
        """Inputs and outputs of a type that ports do not carry (String, Binary): left at their starts."""
        self._inputs = {n: g for n, g in inputs.items() if g.port_type is not None}
        self._outputs = {n: g for n, g in outputs.items() if g.port_type is not None}
        try:
            deps, undeclared = output_dependencies(md, self._inputs, self._outputs, feedthrough)
        except ValueError as exc:
            raise FmuError(str(exc), fmu=self.path, instance=self.name) from None
        self.undeclared_outputs = undeclared
        """Outputs for which the FMU gives no dependency information."""
        for name, group in self._inputs.items():
            self.add_input(
                name,
                group.shape or 1,
                type=group.port_type,
                unit=group.unit,
                description=group.description,
                default=group.starts(),
                element_names=group.element_names,
            )
        for name, group in self._outputs.items():
            self.add_output(
                name,
                group.shape or 1,
                type=group.port_type,
                unit=group.unit,
                description=group.description,
                depends_on=deps[name],
                element_names=group.element_names,
            )
        self._feedthrough = any(deps.values())
        self._parameter_groups: dict[str, Group] = {}
        self._parameter_starts: dict[str, Any] = {}
        parameters = by_causality["parameter"] + by_causality["structuralParameter"]
        for name, group in group_variables(parameters, self.path, self.name).items():
            starts = group.starts()
            value = (
                None if starts is None else (starts[0] if not group.shape else np.array(starts).reshape(group.shape))
            )
            self.add_parameter(
                name,
                value,
                unit=group.unit,
                description=group.description,
                structural=group.first.causality == "structuralParameter",
            )
            self._parameter_groups[name] = group
            self._parameter_starts[name] = value
        state = md.coSimulation if self.kind == "cs" else md.modelExchange
        self.can_get_set_state = bool(state.canGetAndSetFMUstate)
        self.can_serialize_state = bool(state.canSerializeFMUstate)

    def _open_channels(self) -> None:
        """One get channel per FMI type of the outputs, one set channel per FMI type of the inputs."""
        self._in_channels = self._channels("set", self._inputs, self.input_ports)
        self._out_channels = self._channels("get", self._outputs, self.output_ports)
        self._out_ports = [port for _, ports, _ in self._out_channels for port in ports]
        self._out_calls = [channel for channel, _, _ in self._out_channels]
        self._real_out = (
            self._out_channels[0][0].view
            if len(self._out_channels) == 1 and all(p.exact for p in self._out_ports)
            else None
        )
        self._lone_out = self._out_ports[0].name if self._real_out is not None and len(self._out_ports) == 1 else None
        """The name of the only output port when it fills the only (real) output channel."""
        self._continuous_in = [entry for entry in self._in_channels if entry[2]]
        self._discrete_in = [entry for entry in self._in_channels if not entry[2]]
        for _, ports, _ in self._in_channels:
            for port in ports:
                default = self.input_ports[port.name].default
                port.view[port.part] = 0 if default is None else default
        self._inputs_sent = False
        """True while the FMU holds the input values of the channels' buffers (the last inputs given)."""

    def _channels(self, direction: str, groups: dict[str, Group], ports: dict) -> list:
        """Channels of (channel, its ports, continuous): one per FMI type, and for inputs per
        variability too, since model exchange sets continuous inputs at any time and discrete ones
        in event mode only (Integer and Boolean inputs are discrete whatever they declare)."""
        by_type: dict[tuple[str, bool], list[Group]] = defaultdict(list)
        for group in groups.values():
            continuous = group.variability == "continuous" and group.port_type == "real"
            by_type[group.fmi_type, continuous or direction == "get"].append(group)
        channels = []
        for (fmi_type, continuous), members in by_type.items():
            vrs = [vr for g in members for vr in g.value_references]
            channel = self._adapter.channel(direction, fmi_type, vrs, sum(g.n_values for g in members))
            offset, entries = 0, []
            for g in members:
                entries.append(_Port(g.name, channel.view, slice(offset, offset + g.n_values), ports[g.name].dtype))
                offset += g.n_values
            channels.append((channel, entries, continuous))
        return channels

    # ----- parameters --------------------------------------------------------------------------
    def set_parameter(self, name: str, value: Any) -> None:
        """Set an FMU parameter: before ``initialize`` any, during a run only tunable ones (pushed
        to the FMU at once in co-simulation, at the next step's event in model exchange)."""
        if name not in self._parameter_groups:
            raise FmuVariableError(
                f"no parameter '{name}' (it has: {', '.join(self.parameters) or 'none'})",
                fmu=self.path,
                instance=self.name,
            )
        group = self._parameter_groups[name]
        value = self._coerce(group, value)
        if self._running:
            if group.variability != "tunable":
                tunable = [n for n, g in self._parameter_groups.items() if g.variability == "tunable"]
                raise FmuVariableError(
                    f"parameter '{name}' is {group.variability}: it can change only before the "
                    f"run starts (tunable parameters: {', '.join(tunable) or 'none'})",
                    fmu=self.path,
                    instance=self.name,
                )
            super().set_parameter(name, value)
            if self.kind == "cs":
                self._push(name)
            else:
                self._pending[name] = value
            return
        super().set_parameter(name, value)

    def _coerce(self, group: Group, value: Any, what: str = "parameter") -> Any:
        """``value`` as the Python value(s) of ``group`` (a ``what``: parameter, input or
        variable); ``FmuVariableError`` when it does not fit."""
        try:
            if group.shape:
                array = np.asarray(value, dtype=object)
                if array.shape != group.shape:
                    raise ValueError(f"needs shape {group.shape}, got {array.shape}")
                flat = [self._scalar(group.fmi_type, v) for v in array.reshape(-1)]
                return np.array(flat).reshape(group.shape)
            return self._scalar(group.fmi_type, value)
        except (TypeError, ValueError) as exc:
            raise FmuVariableError(
                f"{what} '{group.name}' ({group.fmi_type}): {value!r} does not fit: {exc}",
                fmu=self.path,
                instance=self.name,
            ) from None

    @staticmethod
    def _scalar(fmi_type: str, value: Any) -> Any:
        if isinstance(value, np.generic):
            value = value.item()
        port_type = PORT_TYPES.get(PORT_TYPE.get(fmi_type))
        if isinstance(value, str) and fmi_type not in ("String", "Binary"):
            value = parse_value(fmi_type, value)
        if port_type is np.float64:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError("a number is needed")
            return float(value)
        if port_type is np.int64:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
                raise ValueError("an integer is needed")
            return int(value)
        if port_type is np.bool_:
            if value not in (True, False, 0, 1):
                raise ValueError("true or false is needed")
            return bool(value)
        if fmi_type == "Binary":
            return bytes.fromhex(value) if isinstance(value, str) else bytes(value)
        if not isinstance(value, str):
            raise ValueError("a string is needed")
        return value

    def _push(self, name: str) -> None:
        group, value = self._parameter_groups[name], self.parameter(name)
        values = [value] if not group.shape else np.asarray(value).reshape(-1).tolist()
        self._adapter.set_values(group.fmi_type, list(group.value_references), values)

    def _push_changed_parameters(self) -> None:
        for name, *_ in self.changed_parameters():
            self._push(name)

    # ----- what a system file reads (cosim.ssp.write) --------------------------------------------
    def changed_parameters(self) -> list[tuple[str, str, tuple[str, ...], list[Any]]]:
        """The parameters set away from the FMU's start values, as a system file binds them:
        (parameter, FMI type, its FMI variables, its values in row-major order); as many values as
        variables, except for an FMI 3.0 array variable (one variable, every value)."""
        changed = []
        for name, group in self._parameter_groups.items():
            value = self.parameter(name)
            if value is None or np.array_equal(
                np.asarray(value, dtype=object), np.asarray(self._parameter_starts[name], dtype=object)
            ):
                continue
            values = np.asarray(value, dtype=object).reshape(-1).tolist()
            changed.append((name, group.fmi_type, tuple(v.name for v in group.variables), values))
        return changed

    def port_variables(self, port: str) -> tuple[str, ...]:
        """The FMI variables that carry input or output ``port``, in the port's element order (one
        for a scalar port, or for an FMI 3.0 array variable that carries the whole port)."""
        for groups in (self._inputs, self._outputs):
            if port in groups:
                return tuple(v.name for v in groups[port].variables)
        raise FmuVariableError(f"no input or output port '{port}'", fmu=self.path, instance=self.name)

    def _push_pending(self) -> None:
        pending, self._pending = self._pending, {}
        for name in pending:
            self._push(name)

    # ----- FMI variables by name (system files connect and set those) ---------------------------
    def parameter_variables(self) -> dict[str, tuple[str, int | None, str]]:
        """The FMI variable names of the parameters -> (the parameter, by its grouped name, the
        variable's index in it in row-major order, None for a scalar or a whole FMI 3.0 array; its
        variability: fixed, tunable, ...)."""
        return {
            member.name: (name, None if not group.shape or len(group.variables) == 1 else i, group.variability)
            for name, group in self._parameter_groups.items()
            for i, member in enumerate(group.variables)
        }

    def variable_port(self, variable: str) -> tuple[str, int | None, str]:
        """The port carrying the FMI variable ``variable``: (port, element or None, "input" or
        "output"); the element is 0-based, None when the variable is the whole port. Raises
        ``FmuVariableError`` when the FMU has no such input or output."""
        for causality, groups in (("input", self._inputs), ("output", self._outputs)):
            for name, group in groups.items():
                for index, member in enumerate(group.variables):
                    if member.name == variable:
                        whole = group.n_values == 1 or len(group.variables) == 1
                        return name, None if whole else index, causality
        known = ", ".join(v.name for g in (*self._inputs.values(), *self._outputs.values()) for v in g.variables)
        raise FmuVariableError(
            f"no input or output variable '{variable}' (it has: {known})", fmu=self.path, instance=self.name
        )

    def set_variable(self, variable: str, value: Any) -> None:
        """Set the FMI variable ``variable`` before the run, as a system file's start values do:
        a parameter (one element of an array parameter ``K[1,2]``, or a whole FMI 3.0 array); an
        input (its start: the port's ``default``, what the input holds while unconnected); or
        another variable with a settable start (``initial`` exact or approx, e.g. a state), set in
        the FMU before every initialization."""
        for name, group in self._parameter_groups.items():
            for index, member in enumerate(group.variables):
                if member.name == variable:
                    if not group.shape or len(group.variables) == 1:
                        self.set_parameter(name, value)
                    else:
                        array = np.array(self.parameter(name), dtype=object).reshape(-1)
                        array[index] = value
                        self.set_parameter(name, array.reshape(group.shape).tolist())
                    return
        for name, group in self._inputs.items():
            for index, member in enumerate(group.variables):
                if member.name == variable:
                    self._set_input_start(name, group, index, value)
                    return
        member = next((v for v in self.model_description.modelVariables if v.name == variable), None)
        if member is not None and self._start_settable(member):
            group = Group(variable, member.type, (), (member,))
            self._starts[variable] = (member.type, member.valueReference, self._coerce(group, value, "variable"))
            return
        settable = [v.name for g in (*self._parameter_groups.values(), *self._inputs.values()) for v in g.variables]
        settable += [v.name for v in self.model_description.modelVariables if self._start_settable(v)]
        reason = (
            f"no variable '{variable}'"
            if member is None
            else f"variable '{variable}' ({member.causality}, initial {member.initial}) has no start that can be set"
        )
        raise FmuVariableError(
            f"{reason} (settable: parameters, inputs and variables with initial exact or approx: "
            f"{', '.join(settable)})",
            fmu=self.path,
            instance=self.name,
        )

    def _start_settable(self, member: Any) -> bool:
        """A variable other than a parameter or an input whose start the importer may set."""
        if member.causality in ("parameter", "structuralParameter", "input", "independent"):
            return False
        if member.variability == "constant" or member.type in ("Clock", "Binary", "String"):
            return False
        if self.fmi_version == "1.0":
            return member.start is not None
        return member.initial in ("exact", "approx") or (member.initial is None and member.start is not None)

    def _set_input_start(self, port_name: str, group: Group, index: int, value: Any) -> None:
        value = self._coerce(Group(group.variables[index].name, group.fmi_type, (), ()), value, "input")
        self.set_input_default(port_name, value, index)

    # ----- ports against another block ---------------------------------------------------------
    def check_ports(
        self, inputs: Mapping[str, int], outputs: Mapping[str, int], types: Mapping[str, str] | None = None
    ) -> None:
        """Raise ``FmuVariableError`` naming every FMI variable that a diagram needs and the FMU lacks:
        ``inputs``/``outputs`` map port names to sizes (e.g. those of the native block it replaces),
        ``types`` port names to port types (real where not given)."""
        problems, types = [], dict(types or {})
        for kind, wanted, have in (("input", inputs, self.input_ports), ("output", outputs, self.output_ports)):
            for port, size in wanted.items():
                names = [port] if size == 1 else [f"{port}[{i + 1}]" for i in range(size)]
                if port not in have:
                    problems.append(f"no {kind} variable(s) {', '.join(names[:3])}{', ...' if size > 3 else ''}")
                elif have[port].size != size:
                    problems.append(f"{kind} '{port}' has {have[port].size} element(s), {size} needed")
                elif have[port].type != types.get(port, "real"):
                    problems.append(f"{kind} '{port}' is {have[port].type}, {types.get(port, 'real')} needed")
        if problems:
            raise FmuVariableError("; ".join(problems), fmu=self.path, instance=self.name)

    def check_replaces(self, block: Block) -> None:
        """Check that this FMU has every port of ``block`` (the native block it stands in for)."""
        ports = {**block.input_ports, **block.output_ports}
        self.check_ports(
            {p.name: p.size for p in block.input_ports.values()},
            {p.name: p.size for p in block.output_ports.values()},
            {name: p.type for name, p in ports.items()},
        )

    # ----- the block contract ------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        if self._adapter is None:
            raise FmuError("initialize after terminate", fmu=self.path, instance=self.name)
        if self._adapter.fatal:
            raise FmuError(
                "the FMU reported a fatal error before; it cannot be used again", fmu=self.path, instance=self.name
            )
        adapter = self._adapter
        if self._running:
            adapter.reset()
            self._running = False
        self._pending.clear()
        self._push_changed_parameters()
        for fmi_type, reference, value in self._starts.values():
            adapter.set_values(fmi_type, [reference], [value])
        adapter.enter_initialization(float(t0), None)
        info = adapter.exit_initialization()
        self._inputs_sent = False
        self._terminate_at: float | None = None
        """Model exchange: when an event at a communication point asked to terminate."""
        if self._exchange is not None and self._exchange.start(float(t0), info):
            raise FmuCallError(
                "the FMU asked to terminate during initialisation", fmu=self.path, instance=self.name, call="initialize"
            )
        if self.kind == "cs":
            adapter.prepare_stepping()
            self._cs_step = adapter.do_step
        self._time = float(t0)
        self._running = True
        if self.group is not None:
            self.group.member_initialized(self)

    def _set_inputs(self, u: Signals, channels: list) -> bool:
        """Set the inputs of ``channels`` that changed (all at the first call); True when any was set.

        The channel buffers hold the last inputs given; ports missing from ``u`` keep theirs (at
        first: the defaults). The array given last time is not looked at again; a new one of the
        buffer's own type is compared bit for bit as bytes (a tenth of the cost of an element-wise
        comparison of these short vectors).
        """
        sent, first = False, not self._inputs_sent
        for channel, ports, _ in channels:
            changed = first
            for port in ports:
                value = u.get(port.name)
                if value is None or (value is port.given and not first):
                    continue
                view, part = port.view, port.part
                if changed or (
                    view[part].tobytes() != value.tobytes() if port.exact else not np.array_equal(view[part], value)
                ):
                    view[part] = value
                    changed = True
                port.given = value
            if changed and channel.view.size:
                status = channel.function(*channel.args)  # Channel.__call__ inlined
                if status > WARNING:
                    raise self._adapter.failure(channel.call, f"status {status}", status)
                sent = True
        return sent

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        if not self._running or self._adapter.fatal:
            self._require_running("compute_outputs")
        if self._feedthrough:
            if self._exchange is None:
                self._set_inputs(u, self._in_channels)
                self._inputs_sent = True
            else:
                self._exchange_inputs(t, u)
        for channel in self._out_calls:  # Channel.__call__ inlined: this runs at every step
            status = channel.function(*channel.args)
            if status > WARNING:
                raise self._adapter.failure(channel.call, f"status {status}", status)
        return self._buffered_outputs()

    def _buffered_outputs(self) -> dict[str, np.ndarray]:
        """The outputs the last get calls left in the channels' buffers, as fresh arrays."""
        if self._real_out is not None:
            y = self._real_out.copy()
            if self._lone_out is not None:
                return {self._lone_out: y}
            return {port.name: y[port.part] for port in self._out_ports}
        return {port.name: self._read(port) for port in self._out_ports}

    def _read(self, port: _Port) -> np.ndarray:
        values = port.view[port.part]
        if values.dtype == np.uint64 and values.size and values.max() > _INT64_MAX:
            raise FmuCallError(
                f"output '{port.name}' holds the UInt64 {values.max()}, beyond an integer port's range (2**63 - 1)",
                fmu=self.path,
                instance=self.name,
                call="get outputs",
            )
        return values.astype(port.dtype)

    def do_step(self, t: float, h: float, u: Signals) -> None:
        if not self._running or self._adapter.fatal:
            self._require_running("do_step")
        if self._exchange is None:  # co-simulation
            self._set_inputs(u, self._in_channels)
            self._inputs_sent = True
            if self._input_derivatives is not None:
                self._adapter.set_input_derivatives(*self._input_derivatives)
                self._input_derivatives = None
            outcome = self._cs_step(t, h)
            if outcome is not None:
                raise self._stop_request(outcome)
            return
        stop = self._step_exchange(t, h, u)
        if stop is not None:
            raise self._stop_request(stop)

    def _stop_request(self, time: float) -> StopSimulation:
        """The request to end the run that the FMU made, its state at ``time`` [s]."""
        return StopSimulation(f"FMU '{self.path}' asked to terminate at t = {time:.12g} s", time=time)

    def _step_exchange(self, t: float, h: float, u: Signals) -> float | None:
        """Model exchange: the inputs (see ``_exchange_inputs``), then the integration; the time
        of a terminate request."""
        if self._exchange_inputs(t, u):
            return t
        stop = self._exchange.step(t, h)
        self._time = t + h if stop is None else stop
        return stop

    def step_group(self) -> Any:
        """``FmuStepGroup`` (``cosim.fmi.step_group``) for a co-simulation FMU in this process whose
        outputs have no direct feedthrough and that takes no input derivatives (no
        ``canInterpolateInputs``): the master steps runs of such FMUs in compiled code, making the
        FMI calls this block would make. Else None (the Python path, ``do_step``)."""
        if self._feedthrough or not self._steps_natively():
            return None
        from cosim.fmi.step_group import FmuStepGroup

        return FmuStepGroup

    def native(self) -> Any:
        """A ``cosim.fmi.native_fmu.NativeFmu`` of this FMU, for compiled stepping (``step_group``)."""
        from cosim.fmi.native_fmu import NativeFmu

        ins = [(channel, ports) for channel, ports, _ in self._in_channels if channel.view.size]
        outs = [(channel, ports) for channel, ports, _ in self._out_channels if channel.view.size]
        return NativeFmu(self._adapter, ins, outs, self._buffered_outputs, self._stop_request, self._mark_inputs_sent)

    def _steps_natively(self) -> bool:
        """Whether compiled code may make this FMU's calls: co-simulation, in this process, without
        input derivatives."""
        return self.kind == "cs" and self._adapter is not None and not self.input_derivative_order

    def native_member(self) -> Any:
        """A ``cosim.core.native.NativeMember`` (``cosim.fmi.native_member``) for the compiled group,
        of a co-simulation FMU in this process without input derivatives whose ports all hold float64
        values in the FMU's own buffers (FMI Real, Float64), with or without direct feedthrough; else
        None (it steps through Python, or in its step group)."""
        if not self._steps_natively():
            return None
        ports = [port for _, ports, _ in (*self._in_channels, *self._out_channels) for port in ports]
        if not all(p.exact and p.view.dtype == np.float64 for p in ports):
            return None
        from cosim.fmi.native_member import fmu_member

        return fmu_member(self.native(), lambda: self._inputs_sent, self._feedthrough)

    def _mark_inputs_sent(self) -> None:
        self._inputs_sent = True

    def solver_statistics(self) -> dict[str, int]:
        """Model exchange with CVODE: its ``steps``, ``rhs_evaluations`` and ``restarts`` so far."""
        if self._exchange is None:
            raise FmuError("solver statistics exist for model exchange only", fmu=self.path, instance=self.name)
        return self._exchange.statistics()

    def _exchange_inputs(self, t: float, u: Signals) -> bool:
        """Model exchange: continuous inputs set directly (CVODE then restarts), changed discrete
        inputs and tunable parameters in event mode at ``t`` (as FMI asks). True when that event
        asks to terminate."""
        if self._set_inputs(u, self._continuous_in):
            self._exchange.inputs_changed()
        discrete = self._discrete_in
        if self._pending or self._discrete_changed(u, discrete):

            def action() -> None:
                self._set_inputs(u, discrete)
                self._push_pending()

            self._terminate_at = t if self._exchange.event(t, action) else self._terminate_at
        self._inputs_sent = True
        return self._terminate_at is not None

    def _discrete_changed(self, u: Signals, channels: list) -> bool:
        if not self._inputs_sent:
            return bool(channels)
        return any(
            u.get(p.name) is not None and not np.array_equal(p.view[p.part], u[p.name])
            for _, ports, _ in channels
            for p in ports
        )

    def get_state(self) -> dict[str, Any]:
        self._require_running("get_state")
        if not self.can_get_set_state:
            raise FmuCallError(
                "the FMU cannot get and set its state (canGetAndSetFMUstate is false)",
                fmu=self.path,
                instance=self.name,
                call=f"{self._adapter.prefix}GetFMUstate",
            )
        state: dict[str, Any] = {
            "inputs": [channel.view.copy() for channel, _, _ in self._in_channels],
            "time": self._time,
        }
        if self._exchange is not None:
            state["exchange"] = self._exchange.get_state()
        handle = self._adapter.get_state()
        if not self.can_serialize_state:
            self._saved_states.append(handle)
            state["fmu_state_handle"] = len(self._saved_states) - 1
            return state
        try:
            data = self._adapter.serialize_state(handle)
        finally:
            self._adapter.free_state(handle)
        state["fmu_state"] = np.frombuffer(data, dtype=np.uint8).copy()
        return state

    def set_state(self, state: Mapping[str, Any]) -> None:
        self._require_running("set_state")
        adapter = self._adapter
        if "fmu_state" in state:
            handle = adapter.deserialize_state(np.asarray(state["fmu_state"], dtype=np.uint8).tobytes())
            try:
                adapter.set_state(handle)
            finally:
                adapter.free_state(handle)
        elif "fmu_state_handle" in state:
            adapter.set_state(self._saved_states[int(state["fmu_state_handle"])])
        else:
            raise FmuError(f"not a state of an FMU block: keys {sorted(state)}", fmu=self.path, instance=self.name)
        for (channel, ports, _), values in zip(self._in_channels, state["inputs"]):
            channel.view[:] = values
            for port in ports:
                port.given = None
        self._time = float(state["time"])
        if self._exchange is not None:
            self._exchange.set_state(state["exchange"])
        self._inputs_sent = True
        if self.group is not None:
            self.group.member_restored(self)

    def terminate(self) -> None:
        """Terminate, free the instance and remove the extracted folder (safe to call twice; after a
        fatal status no FMI function is called)."""
        adapter, self._adapter = self._adapter, None
        if self.group is not None:
            self.group.member_terminated(self)
        try:
            if adapter is not None and not adapter.fatal:
                try:
                    for handle in self._saved_states:
                        adapter.free_state(handle)
                    self._saved_states.clear()
                    if self._running:
                        self._running = False
                        adapter.terminate()
                finally:
                    adapter.free()
        finally:
            self._running = False
            self._cleanup()

    def _require_running(self, what: str) -> None:
        if self._adapter is not None and self._adapter.fatal:
            raise FmuError(f"{what} after the FMU reported a fatal error", fmu=self.path, instance=self.name)
        if not self._running or self._adapter is None:
            raise FmuError(f"{what} before initialize (or after terminate)", fmu=self.path, instance=self.name)


def swap_block(
    diagram: Any,
    name: str,
    path: str | Path,
    parameters: Mapping[str, Any] | None = None,
    *,
    copy_parameters: tuple[str, ...] = (),
    **options: Any,
) -> FmuBlock:
    """Put an ``FmuBlock`` of the FMU at ``path`` in place of the block ``name`` of ``diagram``.

    The FMU must have every port of the block it replaces, with the same sizes and types (else
    ``FmuVariableError`` names the missing FMI variables; the ports are checked before the
    parameters). ``copy_parameters`` names parameters of the replaced block whose values are
    passed on to the FMU (e.g. a scenario's initial state); ``parameters`` then sets further FMU
    parameters; ``options`` go to ``FmuBlock`` (``kind``, ``feedthrough``, ...). The connections
    stay as they are; the block keeps its place in ``diagram.blocks``. Returns the new block.
    """
    native = diagram.blocks[name]
    values = {key: native.parameter(key) for key in copy_parameters}
    values.update(parameters or {})
    block = FmuBlock(name, path, period=native.period, **options)
    try:
        block.check_replaces(native)
        for key, value in values.items():
            block.set_parameter(key, value)
    except FmuError:
        block.terminate()
        raise
    diagram.blocks[name] = block
    return block
