"""The block contract: one block maps one to one onto an FMI 2.0 co-simulation slave.

=====================  ===========================================
FMI 2.0                 ``cosim.Block``
=====================  ===========================================
variable, causality     ``add_input`` / ``add_output`` / ``add_parameter``
input ``start``         ``add_input(..., default=...)``
ModelStructure/Outputs  ``add_output(..., depends_on=...)`` (``None``: all inputs, as in FMI)
fmi2Instantiate         the constructor (parameters as keyword arguments)
fmi2Set (parameter)     ``set_parameter``
fmi2ExitInitialization  ``initialize(t0)``
fmi2Set/GetReal         ``compute_outputs(t, u)`` (outputs from state, time and inputs)
fmi2SetRealInputDer*    ``set_input_derivatives(t, derivatives)`` (``input_derivative_order`` > 0)
fmi2DoStep              ``do_step(t, h, u)``
fmi2Terminate           ``terminate()``
fmi2Get/SetFMUstate     ``get_state()`` / ``set_state(state)``
=====================  ===========================================

Every port value is a 1-D numpy array of its declared size (a scalar port has size 1) and of its
port's type: ``"real"`` (float64, the default), ``"integer"`` (int64) or ``"boolean"`` (bool). A
port of shape (2, 3) (an FMI 3.0 array variable) carries its 6 values flat, in row-major order. A
connection may widen a value implicitly, boolean -> integer -> real (the master converts); every
other change of type is a ``DiagramError``. A block
that samples has a ``period`` (a whole multiple of the master step); ``period=None`` means the block
is stepped at every communication point of the master (continuous blocks, algebraic blocks).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import inspect
import keyword
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from cosim.errors import BlockError

Signals = Mapping[str, np.ndarray]

PORT_TYPES: dict[str, type] = {"real": np.float64, "integer": np.int64, "boolean": np.bool_}
"""Port type -> the numpy dtype of its values."""

IMPLICIT_CONVERSIONS = frozenset({("integer", "real"), ("boolean", "real"), ("boolean", "integer")})
"""(source type, destination type) pairs a connection converts without being asked: each is exact
(an integer beyond 2**53 in magnitude excepted, which a real cannot hold)."""


@dataclass(frozen=True)
class Port:
    """A named, sized input or output of a block.

    ``default`` is the start value of an input (used when it is left unconnected); ``depends_on``
    lists, for an output, the inputs it depends on directly (``None``: all of them). ``type`` is a
    key of ``PORT_TYPES``; ``shape`` the array shape whose row-major flattening the ``size`` values
    are (``(size,)`` for a vector). ``element_names``: what the model behind the block calls each
    value (an FMU's variable names, ``("q[1]", "q[2]")``; None: ``port[i]``, 0-based), which
    results and connections use (``element_labels``).
    """

    name: str
    size: int
    causality: str  # "input" or "output"
    unit: str = "1"
    description: str = ""
    default: np.ndarray | None = None
    depends_on: tuple[str, ...] | None = None
    type: str = "real"
    shape: tuple[int, ...] = ()
    element_names: tuple[str, ...] | None = None

    @property
    def dtype(self) -> type:
        """The numpy dtype of the port's values."""
        return PORT_TYPES[self.type]

    def element_labels(self) -> list[str]:
        """The name of each value after "block.": ``element_names``, else ``port`` (one value) or
        ``port[0]`` .. ``port[n-1]``."""
        if self.element_names is not None:
            return list(self.element_names)
        return [self.name] if self.size == 1 else [f"{self.name}[{i}]" for i in range(self.size)]


@dataclass
class Parameter:
    """A named value fixed before ``initialize`` (FMI causality "parameter")."""

    name: str
    value: Any
    unit: str = "1"
    description: str = ""
    structural: bool = False  # fixes ports or sizes: cannot change after construction


def check_name(kind: str, name: str) -> str:
    """Return ``name`` if it is a valid identifier for a block, port or parameter; raise otherwise."""
    if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
        raise BlockError(f"{kind} name {name!r} is not a valid identifier (letters, digits, '_')")
    return name


def as_signal(value: Any, size: int, what: str, type: str = "real") -> np.ndarray:
    """``value`` as an array of shape (size,) of the port type ``type``; a scalar is broadcast.
    ``what`` names it in errors. An integer or boolean value must be one exactly (2.0 is the
    integer 2, 2.5 is refused; a boolean is True/False or 1/0)."""
    dtype = PORT_TYPES[type]
    try:
        given = np.asarray(value)
        arr = given.astype(dtype)
    except (TypeError, ValueError, OverflowError) as exc:
        raise BlockError(f"{what}: {value!r} is not {type}: {exc}") from None
    if dtype is not np.float64 and given.dtype != arr.dtype and not np.array_equal(given, arr):
        raise BlockError(f"{what}: {value!r} is not {type} exactly")
    if arr.ndim == 0:
        return np.full(size, arr[()], dtype=dtype)
    arr = arr.reshape(-1)
    if arr.shape != (size,):
        raise BlockError(f"{what}: expected {size} value(s), got {arr.size}")
    return arr.copy()


CONSTRUCTOR_ARGUMENTS = "_constructor_arguments"
"""The instance attribute that holds a block's recorded constructor arguments
(``Block.constructor_arguments``): how the block was made, not part of what it is."""


def _recording(init):
    """``init`` that first records its bound arguments on the block, unless an ``__init__`` that ran
    before it for the same block (a subclass's) has."""
    signature = inspect.signature(init)

    @functools.wraps(init)
    def recording_init(self, *args: Any, **kwargs: Any) -> None:
        if CONSTRUCTOR_ARGUMENTS not in self.__dict__:
            try:
                bound = signature.bind(self, *args, **kwargs)
            except TypeError:
                pass  # init itself raises the error, with its own message
            else:
                bound.apply_defaults()
                self.__dict__[CONSTRUCTOR_ARGUMENTS] = dict(list(bound.arguments.items())[1:])
        init(self, *args, **kwargs)

    recording_init.records_arguments = True
    return recording_init


class Block:
    """Base class of every block. Subclasses declare ports and parameters in ``__init__`` and
    override ``compute_outputs`` and, when they have state, ``do_step`` and ``initialize``. The state
    is declared once, in ``__init__``: ``declare_state("x", ...)`` names the attributes that hold it,
    and the default ``get_state`` / ``set_state`` snapshot and restore exactly those (a block whose
    state is not a few attributes overrides both instead, and sets ``has_state = True``).

    ``compute_outputs`` must not change the block's state: the master may call it more than once
    per communication point. The arrays it returns must not be mutated by the block afterwards
    (return fresh arrays): the master passes them on to other blocks without copying.
    """

    has_state: bool | None = None
    """Whether the block has a state that ``do_step`` advances: the master steps exactly the blocks
    with state. A class declares it (``has_state = True`` or ``False``); None, the default for
    blocks written before it was declared, infers it: True when the block declares state
    (``declare_state``) or its class overrides ``do_step``. Ask ``cosim.core.block.has_state(block)``,
    which resolves the default."""

    input_derivative_order: int = 0
    """The highest time derivative of its real inputs the block can use over a step (FMI 2.0
    ``canInterpolateInputs``): 0 holds the inputs over each step whatever the run's extrapolation
    (see ``set_input_derivatives``)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Every block class records the arguments it is made with (``constructor_arguments``): its
        own ``__init__`` is wrapped once, here, when the class is defined."""
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is not None and not getattr(init, "records_arguments", False):
            cls.__init__ = _recording(init)

    @property
    def constructor_arguments(self) -> dict[str, Any] | None:
        """The arguments of the first ``__init__`` that ran for this block, i.e. its class's own,
        defaults included, by name (``self`` left out; ``*args`` a tuple, ``**kwargs`` a dict under
        their names); None for a block made without its constructor (``__new__``). What SSP export
        rebuilds the block's FMU from (``cosim.ssp.write``). The values are those passed, not copies."""
        return self.__dict__.get(CONSTRUCTOR_ARGUMENTS)

    def __init__(self, name: str, *, period: float | None = None):
        self.name = check_name("block", name)
        if period is not None and not (np.isfinite(period) and period > 0):
            raise BlockError(f"block '{name}': period must be a positive number of seconds or None, got {period!r}")
        self.period = None if period is None else float(period)
        self.input_ports: dict[str, Port] = {}
        self.output_ports: dict[str, Port] = {}
        self.parameters: dict[str, Parameter] = {}
        self.state_names: tuple[str, ...] = ()
        """The attributes that hold the block's state (``declare_state``)."""
        self.parameter_changes = 0
        """How many times ``set_parameter`` has changed a parameter (the master binds a block's
        compiled member again when this moves: ``cosim.master.group_call``)."""

    # ----- declaration -------------------------------------------------------------------
    def add_input(
        self,
        name: str,
        size: int | tuple[int, ...] = 1,
        *,
        type: str = "real",
        unit: str = "1",
        description: str = "",
        default: Any = None,
        element_names: Iterable[str] | None = None,
    ) -> Port:
        """Declare an input port of ``size`` values (or of an array ``shape``, a tuple) of ``type``.
        ``default`` (scalar or array) is used when it is not connected; ``element_names`` see ``Port``."""
        size, shape = self._check_new_port(name, size, type)
        start = None if default is None else as_signal(default, size, f"{self.name}.{name} default", type)
        names = self._element_names(name, size, element_names)
        port = Port(name, size, "input", unit, description, start, None, type, shape, names)
        self.input_ports[name] = port
        return port

    def add_output(
        self,
        name: str,
        size: int | tuple[int, ...] = 1,
        *,
        type: str = "real",
        unit: str = "1",
        description: str = "",
        depends_on: Iterable[str] | None = None,
        element_names: Iterable[str] | None = None,
    ) -> Port:
        """Declare an output port (sizes, types and element names as for inputs) and the inputs it
        depends on directly (``None``: all, ``()``: none)."""
        size, shape = self._check_new_port(name, size, type)
        deps = None if depends_on is None else tuple(depends_on)
        names = self._element_names(name, size, element_names)
        port = Port(name, size, "output", unit, description, None, deps, type, shape, names)
        self.output_ports[name] = port
        return port

    def _element_names(self, port: str, size: int, names: Iterable[str] | None) -> tuple[str, ...] | None:
        if names is None:
            return None
        names = tuple(names)
        if len(names) != size or len(set(names)) != size or not all(isinstance(n, str) and n for n in names):
            raise BlockError(f"block '{self.name}': port '{port}' needs {size} distinct element names, got {names!r}")
        return names

    def add_parameter(
        self, name: str, value: Any, *, unit: str = "1", description: str = "", structural: bool = False
    ) -> Any:
        """Declare a parameter and return its value. A ``structural`` parameter fixes the block's
        ports or their sizes, so ``set_parameter`` refuses to change it."""
        check_name(f"parameter of block '{self.name}'", name)
        if name in self.parameters:
            raise BlockError(f"block '{self.name}': parameter '{name}' declared twice")
        self.parameters[name] = Parameter(name, value, unit, description, structural)
        return value

    def declare_state(self, *names: str) -> None:
        """Declare attributes of the block (numbers or numpy arrays, set by then) that hold its state:
        ``get_state`` snapshots them, ``set_state`` restores them (arrays keep their type and shape)."""
        for name in names:
            check_name(f"state of block '{self.name}'", name)
            if name in self.state_names:
                raise BlockError(f"block '{self.name}': state '{name}' declared twice")
            if not hasattr(self, name):
                raise BlockError(f"block '{self.name}': state '{name}' is not an attribute of the block")
        self.state_names = self.state_names + tuple(names)

    def _check_new_port(self, name: str, size: int | tuple[int, ...], type: str) -> tuple[int, tuple[int, ...]]:
        """The size and shape of a new port ``name``; raises ``BlockError`` on a bad name, size or type."""
        check_name(f"port of block '{self.name}'", name)
        if name in self.input_ports or name in self.output_ports:
            raise BlockError(f"block '{self.name}': port '{name}' declared twice")
        if type not in PORT_TYPES:
            raise BlockError(f"block '{self.name}': port '{name}' type {type!r} is not one of {', '.join(PORT_TYPES)}")
        shape = tuple(size) if isinstance(size, (tuple, list)) else (size,)
        if not shape or not all(_positive_integer(n) for n in shape):
            raise BlockError(
                f"block '{self.name}': port '{name}' size must be a positive integer (or a shape of them), got {size!r}"
            )
        shape = tuple(int(n) for n in shape)
        return int(np.prod(shape)), shape

    undeclared_outputs: list[str] | tuple[str, ...] = ()
    """Outputs whose dependencies the block does not know and takes as none (an FMU that declares
    none); the master warns when a loop closes through them (``cosim.UndeclaredLoopWarning``)."""

    # ----- queries -----------------------------------------------------------------------
    def direct_dependencies(self, output: str) -> tuple[str, ...]:
        """The inputs that ``output`` depends on directly (all inputs when none were declared)."""
        port = self.output_ports[output]
        if port.depends_on is None:
            return tuple(self.input_ports)
        unknown = [u for u in port.depends_on if u not in self.input_ports]
        if unknown:
            raise BlockError(f"block '{self.name}': output '{output}' depends on unknown input(s) {unknown}")
        return port.depends_on

    def parameter(self, name: str) -> Any:
        """The current value of parameter ``name``."""
        try:
            return self.parameters[name].value
        except KeyError:
            raise BlockError(
                f"block '{self.name}' has no parameter '{name}' (it has: {', '.join(self.parameters) or 'none'})"
            ) from None

    def set_parameter(self, name: str, value: Any) -> None:
        """Change a parameter before ``initialize`` (FMI: set a parameter in instantiated mode)."""
        old = self.parameter(name)
        if self.parameters[name].structural and not _same_value(old, value):
            raise BlockError(
                f"block '{self.name}': parameter '{name}' fixes the block's ports "
                f"and cannot change from {old!r} to {value!r}; create a new block"
            )
        self.parameters[name].value = value
        try:
            self.parameters_changed()
        except Exception:
            self.parameters[name].value = old  # a rejected value is not kept
            raise
        self.parameter_changes += 1

    def parameters_changed(self) -> None:
        """Hook: re-derive anything computed from parameters. Called by ``set_parameter``."""

    def set_input_default(self, port: str, value: Any, element: int | None = None) -> None:
        """Set the start value of input ``port`` (its ``default``, what it holds while unconnected),
        before a run: the whole port, or one ``element`` (from 0; the others keep theirs, 0 where
        the port had none)."""
        if port not in self.input_ports:
            raise BlockError(
                f"block '{self.name}' has no input '{port}' (its inputs: {', '.join(self.input_ports) or 'none'})"
            )
        given = self.input_ports[port]
        what = f"block '{self.name}' input '{port}'" + (f"[{element}]" if element is not None else "")
        if element is None:
            default = as_signal(value, given.size, what, given.type)
        else:
            default = (np.zeros(given.size, given.dtype) if given.default is None else given.default).copy()
            default[element] = as_signal(value, 1, what, given.type)[0]
        self.input_ports[port] = dataclasses.replace(given, default=default)

    # ----- lifecycle ---------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        """Reset the state from the parameters at start time ``t0`` [s]."""

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        """Outputs at time ``t`` [s] from the state and the inputs ``u`` (name -> array)."""
        raise NotImplementedError(f"block '{self.name}' ({type(self).__name__}) does not implement compute_outputs")

    def do_step(self, t: float, h: float, u: Signals) -> None:
        """Advance the state from ``t`` to ``t + h`` [s] with the inputs ``u`` held constant (or
        along the polynomials of the last ``set_input_derivatives``)."""

    def set_input_derivatives(self, t: float, derivatives: Mapping[str, tuple[np.ndarray, ...]]) -> None:
        """Called by a run with input extrapolation just before ``do_step(t, ...)``, every step, for
        a block with ``input_derivative_order`` > 0: per extrapolated input port, its derivatives at
        ``t`` [s], ``(du/dt [unit/s], d2u/dt2 [unit/s^2])`` up to the order asked (at most
        ``input_derivative_order``), so that over the step u(t + s) = u + s du/dt + s^2/2 d2u/dt2
        (``cosim.core.extrapolation.taylor_inputs``). Ports not listed are held."""
        raise NotImplementedError(
            f"block '{self.name}' ({type(self).__name__}) declares input_derivative_order = "
            f"{self.input_derivative_order} but does not implement set_input_derivatives"
        )

    def terminate(self) -> None:
        """Release resources at the end of a run."""

    def step_group(self) -> Callable[..., Any] | None:
        """None (the default), or the factory of a group that steps this block and its like in one
        compiled call per phase: the master (Jacobi) hands over each run of consecutive output calls
        in its order whose blocks return the same factory, have the same sample period, take no
        extrapolated inputs and are evaluated once per point (no direct feedthrough), as
        ``factory(members, connections, values, step_failed)``: ``members`` the (block, its
        ``OutputCall``) pairs in order, ``connections`` and ``values`` the master's
        (``cosim.master.algorithms.Master``), ``step_failed(exc, do_step, t, h)`` what the master does
        with a block's failed step. The group (``name``, ``signal_names``, ``do_step(t, h, inputs)``,
        ``run(t, k)``) then stands for the members' steps and output calls, making the same block
        calls in the same order (``cosim.fmi.step_group`` for FMUs)."""
        return None

    def get_state(self) -> dict[str, Any]:
        """A plain, deep-copied snapshot of the state: a dict of floats, ints, strings and arrays
        (by default, of the declared state attributes)."""
        return snapshot({name: getattr(self, name) for name in self.state_names})

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a snapshot taken by ``get_state`` (by default, into the declared state attributes)."""
        if not self.state_names:
            if state:
                raise BlockError(f"block '{self.name}' is stateless but got a state with keys {sorted(state)}")
            return
        if set(state) != set(self.state_names):
            raise BlockError(
                f"block '{self.name}': state has keys {sorted(state)}, the block declares {sorted(self.state_names)}"
            )
        for name in self.state_names:
            current, value = getattr(self, name), state[name]
            if isinstance(current, np.ndarray):
                value = np.array(value, dtype=current.dtype)
                if value.shape != current.shape:
                    raise BlockError(
                        f"block '{self.name}': state '{name}' must have shape {current.shape}, got {value.shape}"
                    )
            setattr(self, name, copy.deepcopy(value))

    def __repr__(self) -> str:
        ins = ", ".join(f"{p.name}[{p.size}]" for p in self.input_ports.values())
        outs = ", ".join(f"{p.name}[{p.size}]" for p in self.output_ports.values())
        return f"{type(self).__name__}('{self.name}': {ins or '-'} -> {outs or '-'})"


def has_state(block: Block) -> bool:
    """Whether the master steps ``block``: its declared ``has_state``, or when that is None, whether
    it declares state attributes or its class overrides ``Block.do_step``."""
    declared = block.has_state
    if declared is not None:
        return bool(declared)
    return bool(getattr(block, "state_names", ())) or type(block).do_step is not Block.do_step


def _positive_integer(n: Any) -> bool:
    try:
        return not isinstance(n, bool) and int(n) == n and n >= 1
    except (TypeError, ValueError):
        return False


def _same_value(a: Any, b: Any) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    except (TypeError, ValueError):
        return a == b


def snapshot(state: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of a state dict, so that a snapshot never aliases live arrays."""
    return copy.deepcopy(dict(state))
