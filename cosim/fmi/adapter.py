"""One checked call layer over fmpy's FMU1/FMU2/FMU3 classes: every FMI version difference is here.

``open_adapter(description, folder, ...)`` returns an ``Adapter`` for the FMU's version and the
interface kind asked for ("cs" co-simulation, "me" model exchange). Above it (``FmuBlock``,
``cosim.fmi.exchange``) nothing spells an FMI function name or knows a version. Every call goes
through ``Adapter.call`` (fmpy's typed wrappers, for the calls made once) or a ``Channel`` (the
binary's own function with its argument buffers built once, for the values moved at every step);
both raise ``FmuCallError`` naming FMU, instance, call, status and what the FMU logged.

==========================  ==================  ======================  =========================
the adapter                 FMI 1.0             FMI 2.0                 FMI 3.0
==========================  ==================  ======================  =========================
``enter_initialization``    (fmiSetTime, ME)    fmi2SetupExperiment,    fmi3EnterInitialization-
                                                fmi2EnterInitialization Mode
                                                Mode
``exit_initialization``     fmiInitializeSlave  fmi2ExitInitialization  fmi3ExitInitialization-
                            / fmiInitialize     Mode                    Mode
``do_step``                 fmiDoStep           fmi2DoStep; on Discard  fmi3DoStep (its
                                                fmi2GetBooleanStatus    terminateSimulation)
                                                (fmi2Terminated)
``update_discrete_states``  fmiEventUpdate      fmi2NewDiscreteStates   fmi3UpdateDiscreteStates
``reset``                   fmiResetSlave (ME:  fmi2Reset               fmi3Reset
                            a new instance)
==========================  ==================  ======================  =========================
"""

from __future__ import annotations

import ctypes
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from cosim.fmi.errors import FmuCallError, FmuFileError, FmuUnsupportedError
from cosim.fmi import log_proxy
from cosim.fmi.logs import emit

WARNING, DISCARD, FATAL = 1, 2, 4
"""FMI status values (the same in every version): a status above WARNING is a failure; after FATAL
no function of the FMU may be called again, not even its free-instance function."""

_CTYPES_1_2 = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Enumeration": ctypes.c_int}
_CTYPES_3 = {
    "Float64": ctypes.c_double,
    "Float32": ctypes.c_float,
    "Boolean": ctypes.c_bool,
    "Int8": ctypes.c_int8,
    "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16,
    "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32,
    "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
    "Enumeration": ctypes.c_int64,
}


@dataclass(frozen=True)
class EventInfo:
    """What an event update (or the end of initialisation) tells the importer.

    ``more``: another iteration is needed; ``terminate``: the FMU asks to end the simulation;
    ``states_changed``: the continuous states jumped (the solver restarts); ``next_time``: the next
    time event [s], or None.
    """

    more: bool
    terminate: bool
    states_changed: bool
    next_time: float | None


class Channel:
    """One FMI get or set call for the values of some variables of one FMI type, with its value
    reference and value buffers built once; ``view`` is the numpy view of the value buffer."""

    __slots__ = ("call", "function", "args", "view", "adapter")

    def __init__(self, adapter: "Adapter", call: str, ctype: Any, value_references: list[int], n_values: int):
        self.adapter, self.call = adapter, call
        self.function = adapter.function(call)
        vr = (ctypes.c_uint * len(value_references))(*value_references)
        buffer = ((ctypes.c_int8 if ctype is ctypes.c_char else ctype) * n_values)()  # numpy has no c_char
        self.view = np.ctypeslib.as_array(buffer) if n_values else np.zeros(0)
        pointer = ctypes.cast(buffer, ctypes.POINTER(ctypes.c_char)) if ctype is ctypes.c_char else buffer
        self.args = adapter.value_call_args(vr, len(value_references), pointer, n_values)

    def native(self) -> tuple[int, ...]:
        """The call as addresses, for compiled code (``cosim.fmi.step_group``): (3 for FMI 3.0's
        signature else 1, function, component, value references, their number, values, their number)."""
        component, vr, nvr, values = self.args[:4]
        return (
            3 if self.adapter.version == "3.0" else 1,
            address(self.function),
            address(component),
            address(vr),
            nvr,
            address(values),
            int(self.view.size),
        )

    def __call__(self) -> None:
        """Move the values: into ``view`` (a get channel) or from it (a set channel)."""
        status = self.function(*self.args)
        if status > WARNING:
            raise self.adapter.failure(self.call, f"status {status}", status)


def address(pointer: Any) -> int:
    """The address that an int (a ``c_void_p`` result), a ``c_void_p``, a ctypes function or pointer
    stands for, or where a ctypes array or value lies."""
    if pointer is None or isinstance(pointer, int):
        return pointer or 0
    if isinstance(pointer, ctypes.c_void_p):
        return pointer.value or 0
    if isinstance(pointer, (ctypes.Array, ctypes._SimpleCData)):
        return ctypes.addressof(pointer)
    return ctypes.cast(pointer, ctypes.c_void_p).value or 0


class Adapter:
    """The FMU instance of one interface kind; subclasses hold each FMI version's spelling."""

    version = ""
    prefix = ""

    def __init__(
        self,
        md: Any,
        folder: Path,
        instance: str,
        kind: str,
        fmu: Path,
        debug_logging: bool | tuple[str, ...] | None = None,
    ):
        self.md, self.folder, self.instance, self.kind, self.fmu_path = md, folder, instance, kind, fmu
        self.debug_logging = debug_logging
        """None (``loggingOn`` true, the categories the FMU's), False (off), True (every category)
        or the log categories to switch on (FMI 2.0/3.0)."""
        self.logging_on = debug_logging is not False
        self.interface = md.coSimulation if kind == "cs" else md.modelExchange
        self.log: deque[str] = deque(maxlen=5)
        self.fatal = False
        binary = folder / "binaries" / self.platform() / f"{self.interface.modelIdentifier}{_library_suffix()}"
        if not binary.is_file():
            raise FmuFileError(
                f"no binary for this platform ({binary.relative_to(folder)}; the FMU has: "
                f"{', '.join(sorted(p.name for p in (folder / 'binaries').glob('*'))) or 'none'})",
                fmu=fmu,
                instance=instance,
            )
        self.fmu = self.call(f"{self.prefix}Instantiate", self.load)
        self.call(f"{self.prefix}Instantiate", self.instantiate)
        self.component = self.fmu.component

    # ----- checked calls ---------------------------------------------------------------------
    def call(self, call: str, function: Callable, *args: Any) -> Any:
        """Call an fmpy function; on failure raise ``FmuCallError`` with what the FMU logged."""
        try:
            return function(*args)
        except FmuCallError:
            raise
        except Exception as exc:
            raise self.failure(call, str(exc) or type(exc).__name__, getattr(exc, "status", None)) from exc
        finally:
            self.log.clear()

    def failure(self, call: str, message: str, status: int | None) -> FmuCallError:
        """The error for a failed ``call`` (marks the instance dead after a fatal status)."""
        self.fatal = self.fatal or status == FATAL
        logged = "; ".join(self.log)
        self.log.clear()
        return FmuCallError(
            f"{message}{f' (the FMU logged: {logged})' if logged else ''}",
            fmu=self.fmu_path,
            instance=self.instance,
            call=call,
            status=status,
        )

    def logger_message(self, status: int, category: bytes | None, message: bytes | None) -> None:
        """The logger callback: log the message (``cosim.fmi.logs``), and keep the last few for
        the error of a failing call. FMI 1.0/2.0 messages arrive formatted (``cosim.fmi.log_proxy``)."""
        text = " ".join((message or b"").decode("utf-8", "replace").split())
        emit(self.instance, status, (category or b"").decode("utf-8", "replace"), text)
        self.log.append(text if status <= WARNING else f"[status {status}] {text}")

    def switch_debug_logging(self) -> None:
        """After instantiation: debug logging for every category (True) or those asked for (FMI
        2.0/3.0; an empty list of categories means every one)."""
        if self.debug_logging is not None and self.debug_logging is not False:
            categories = [] if self.debug_logging is True else list(self.debug_logging)
            self.call(f"{self.prefix}SetDebugLogging", self.fmu.setDebugLogging, True, categories)

    def function(self, call: str) -> Any:
        """The binary's C function for ``call`` (e.g. "fmi2GetReal") with fmpy's argument types
        and a status result (fmpy 0.3.32 types FMI 1.0's fmiDoStep as returning a string, so its
        own calls never see a failed step)."""
        function = getattr(self.fmu.dll, self.c_name(call))
        function.restype = ctypes.c_int
        return function

    def c_name(self, call: str) -> str:
        return call

    # ----- values ----------------------------------------------------------------------------
    def ctype(self, fmi_type: str) -> Any:
        try:
            return _CTYPES_1_2[fmi_type]
        except KeyError:
            raise FmuUnsupportedError(
                f"variables of type {fmi_type} cannot be read or written as numbers",
                fmu=self.fmu_path,
                instance=self.instance,
            ) from None

    def channel(self, direction: str, fmi_type: str, value_references: list[int], n_values: int) -> Channel:
        """A ``Channel`` that gets ("get") or sets ("set") the numeric variables ``value_references``."""
        return Channel(
            self,
            f"{self.prefix}{direction.capitalize()}{self.type_name(fmi_type)}",
            self.ctype(fmi_type),
            value_references,
            n_values,
        )

    def type_name(self, fmi_type: str) -> str:
        return "Integer" if fmi_type == "Enumeration" else fmi_type

    def value_call_args(self, vr: Any, nvr: int, buffer: Any, n_values: int) -> tuple:
        return (self.component, vr, nvr, buffer)

    def set_values(self, fmi_type: str, value_references: list[int], values: list[Any]) -> None:
        """Set variables of any type (parameters, strings) through fmpy."""
        setter = getattr(self.fmu, f"set{self.type_name(fmi_type)}")
        self.call(f"{self.prefix}Set{self.type_name(fmi_type)}", setter, list(value_references), list(values))

    # ----- state -----------------------------------------------------------------------------
    def get_state(self, *handle: Any) -> Any:
        """FMU state calls: FMI 1.0 has none (FMI 2.0 and 3.0 override these)."""
        raise FmuCallError("FMI 1.0 has no FMU state", fmu=self.fmu_path, instance=self.instance, call="fmiGetFMUstate")

    set_state = free_state = serialize_state = deserialize_state = get_state

    # ----- lifecycle, per version ------------------------------------------------------------
    def platform(self) -> str:
        from fmpy import platform

        return platform

    def free(self) -> None:
        """Free the instance (not after a fatal status: no call is allowed then)."""
        if not self.fatal:
            self.call(f"{self.prefix}FreeInstance", self.fmu.freeInstance)


def _library_suffix() -> str:
    from fmpy import sharedLibraryExtension

    return sharedLibraryExtension


class Fmi1(Adapter):
    """FMI 1.0: separate co-simulation (``fmiInstantiateSlave``) and model-exchange
    (``fmiInstantiateModel``) APIs, functions prefixed by the model identifier, no FMU state."""

    version, prefix = "1.0", "fmi"

    def load(self) -> Any:
        from fmpy.fmi1 import FMU1Model, FMU1Slave

        cls = FMU1Slave if self.kind == "cs" else FMU1Model
        return cls(
            guid=self.md.guid,
            modelIdentifier=self.interface.modelIdentifier,
            unzipDirectory=str(self.folder),
            instanceName=self.instance,
        )

    def instantiate(self) -> None:
        from fmpy.fmi1 import fmi1CallbackAllocateMemoryTYPE, fmi1CallbackFreeMemoryTYPE, fmi1CallbackFunctions
        from fmpy import calloc, free

        self.callbacks = fmi1CallbackFunctions()
        log_proxy.connect(self.callbacks, self, self.instance, fmi1=True)
        self.callbacks.allocateMemory = fmi1CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi1CallbackFreeMemoryTYPE(free)
        self.callbacks.stepFinished = None
        self.fmu.instantiate(functions=self.callbacks, loggingOn=self.logging_on)
        if not self.fmu.component:
            raise RuntimeError("the FMU returned no instance")

    def c_name(self, call: str) -> str:
        return f"{self.interface.modelIdentifier}_{call}"

    def ctype(self, fmi_type: str) -> Any:
        return ctypes.c_char if fmi_type == "Boolean" else super().ctype(fmi_type)

    def enter_initialization(self, t0: float, tolerance: float | None) -> None:
        self.t0 = t0
        if self.kind == "me":
            self.call("fmiSetTime", self.fmu.setTime, t0)

    def exit_initialization(self) -> EventInfo | None:
        if self.kind == "cs":
            self.call("fmiInitializeSlave", self.fmu.initialize, self.t0, None)
            return None
        info = self.call("fmiInitialize", self.fmu.initialize)
        return _fmi1_event_info(info)

    def do_step(self, t: float, h: float) -> float | None:
        """One co-simulation step from ``t`` over ``h`` [s]; None, or the time [s] the FMU's state is
        at when it asks to end the simulation (FMI 1.0 has no such request)."""
        return self.step_outcome(self._do_step(self.component, t, h, b"\x01"))

    def step_outcome(self, status: int) -> float | None:
        """What a doStep that returned ``status`` means: None (go on), or raise ``FmuCallError``."""
        if status > WARNING:
            raise self.failure("fmiDoStep", f"status {status}", status)
        return None

    def prepare_stepping(self) -> None:
        self._do_step = self.function("fmiDoStep")

    def native_step(self) -> tuple[int, ...]:
        """doStep as addresses, for compiled code (``cosim.fmi.step_group``): (FMI version 1, 2 or
        3, the function, the component, the three flags and the last successful time (FMI 3.0; else 0))."""
        return (1, address(self._do_step), address(self.component), 0, 0)

    def reset(self) -> None:
        if self.kind == "cs":
            self.call("fmiResetSlave", self.fmu.reset)
            return
        # FMI 1.0 model exchange has no reset: a new instance of the loaded library
        self.call("fmiTerminate", self.fmu.terminate)
        self.call("fmiFreeModelInstance", lambda: self.fmu.fmi1FreeModelInstance(self.component))
        self.call("fmiInstantiateModel", self.instantiate)
        self.component = self.fmu.component

    def terminate(self) -> None:
        self.call("fmiTerminateSlave" if self.kind == "cs" else "fmiTerminate", self.fmu.terminate)

    # model exchange
    def update_discrete_states(self) -> EventInfo:
        return _fmi1_event_info(self.call("fmiEventUpdate", self.fmu.eventUpdate))

    def enter_event_mode(self) -> None:
        """FMI 1.0 has no event mode: event iteration starts at fmiEventUpdate."""

    def enter_continuous_time_mode(self) -> None:
        """FMI 1.0 has no continuous-time mode."""

    def completed_integrator_step(self) -> tuple[bool, bool]:
        return self.call("fmiCompletedIntegratorStep", self.fmu.completedIntegratorStep), False

    def me_functions(self) -> dict[str, Callable]:
        return {
            "set_time": self.fmu.setTime,
            "get_x": self.fmu.getContinuousStates,
            "set_x": self.fmu.setContinuousStates,
            "get_dx": self.fmu.getDerivatives,
            "get_z": self.fmu.getEventIndicators,
            "get_nominals": self.fmu.getNominalContinuousStates,
        }


def _fmi1_event_info(info: tuple) -> EventInfo:
    converged, _, values_changed, terminate, upcoming, next_time = info
    return EventInfo(not converged, bool(terminate), bool(values_changed), next_time if upcoming else None)


class SharedApiAdapter(Adapter):
    """What FMI 2.0 and 3.0 do alike, one method per operation; ``NAMES`` spells each operation in
    the version's API: (its C function, for messages; fmpy's method of the FMU object)."""

    NAMES: dict[str, tuple[str, str]] = {}

    def named_call(self, operation: str, *args: Any) -> Any:
        function, method = self.NAMES[operation]
        return self.call(function, getattr(self.fmu, method), *args)

    def reset(self) -> None:
        self.named_call("reset")

    def terminate(self) -> None:
        self.named_call("terminate")

    def get_state(self) -> Any:
        return self.named_call("get_state")

    def set_state(self, handle: Any) -> None:
        self.named_call("set_state", handle)

    def free_state(self, handle: Any) -> None:
        self.named_call("free_state", handle)

    def serialize_state(self, handle: Any) -> bytes:
        return self.named_call("serialize_state", handle)

    def deserialize_state(self, data: bytes) -> Any:
        return self.named_call("deserialize_state", data)

    # model exchange
    def enter_event_mode(self) -> None:
        self.named_call("enter_event_mode")

    def update_discrete_states(self) -> EventInfo:
        more, terminate, _, values_changed, time_defined, next_time = self.named_call("update_discrete_states")
        return EventInfo(bool(more), bool(terminate), bool(values_changed), next_time if time_defined else None)

    def enter_continuous_time_mode(self) -> None:
        self.named_call("enter_continuous_time_mode")

    def completed_integrator_step(self) -> tuple[bool, bool]:
        event, terminate = self.named_call("completed_integrator_step")
        return bool(event), bool(terminate)

    def me_functions(self) -> dict[str, Callable]:
        return {key: getattr(self.fmu, self.NAMES[key][1]) for key in ME_FUNCTIONS}


ME_FUNCTIONS = ("set_time", "get_x", "set_x", "get_dx", "get_z", "get_nominals")
"""The model-exchange functions the integrator calls directly (``me_functions``)."""


def _api_names(prefix: str, state: str, deserialize: str, update: str, derivatives: str) -> dict[str, tuple[str, str]]:
    """The NAMES table of one version: each C function is the prefix and fmpy's method name
    capitalised; the arguments are what the versions spell differently (the FMU state's name, the
    deserialize and discrete-update functions, the derivatives)."""
    methods = {
        "reset": "reset",
        "terminate": "terminate",
        "get_state": f"get{state}",
        "set_state": f"set{state}",
        "free_state": f"free{state}",
        "serialize_state": f"serialize{state}",
        "deserialize_state": deserialize,
        "enter_event_mode": "enterEventMode",
        "update_discrete_states": update,
        "enter_continuous_time_mode": "enterContinuousTimeMode",
        "completed_integrator_step": "completedIntegratorStep",
    }
    names = {op: (prefix + method[0].upper() + method[1:], method) for op, method in methods.items()}
    me = {
        "set_time": "setTime",
        "get_x": "getContinuousStates",
        "set_x": "setContinuousStates",
        "get_dx": derivatives,
        "get_z": "getEventIndicators",
        "get_nominals": "getNominalsOfContinuousStates",
    }
    return names | {op: (prefix + method[0].upper() + method[1:], method) for op, method in me.items()}


class Fmi2(SharedApiAdapter):
    """FMI 2.0: one API for both kinds, the kind chosen at ``fmi2Instantiate``."""

    version, prefix = "2.0", "fmi2"
    NAMES = _api_names("fmi2", "FMUstate", "deSerializeFMUstate", "newDiscreteStates", "getDerivatives")

    def load(self) -> Any:
        from fmpy.fmi2 import FMU2Model, FMU2Slave

        cls = FMU2Slave if self.kind == "cs" else FMU2Model
        return cls(
            guid=self.md.guid,
            modelIdentifier=self.interface.modelIdentifier,
            unzipDirectory=str(self.folder),
            instanceName=self.instance,
        )

    def instantiate(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions

        self.callbacks = fmi2CallbackFunctions()
        log_proxy.connect(self.callbacks, self, self.instance, fmi1=False)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu.instantiate(False, self.callbacks, self.logging_on)
        self.switch_debug_logging()

    def ctype(self, fmi_type: str) -> Any:
        return ctypes.c_int if fmi_type == "Boolean" else super().ctype(fmi_type)

    def enter_initialization(self, t0: float, tolerance: float | None) -> None:
        self.call("fmi2SetupExperiment", self.fmu.setupExperiment, tolerance, float(t0))
        self.call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def exit_initialization(self) -> EventInfo | None:
        self.call("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)
        return None

    def prepare_stepping(self) -> None:
        self._do_step = self.function("fmi2DoStep")

    def native_step(self) -> tuple[int, ...]:
        return (2, address(self._do_step), address(self.component), 0, 0)

    def do_step(self, t: float, h: float) -> float | None:
        return self.step_outcome(self._do_step(self.component, t, h, 1))

    def step_outcome(self, status: int) -> float | None:
        """What a doStep that returned ``status`` means: None (go on), the time [s] the FMU's state
        is at when it asks to end the simulation (a Discard with fmi2Terminated), or raise ``FmuCallError``."""
        if status == DISCARD:
            from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

            if self.call("fmi2GetBooleanStatus", self.fmu.getBooleanStatus, fmi2Terminated):
                return float(self.call("fmi2GetRealStatus", self.fmu.getRealStatus, fmi2LastSuccessfulTime))
        if status > WARNING:
            raise self.failure("fmi2DoStep", f"status {status}", status)
        return None

    def set_input_derivatives(self, value_references: list[int], orders: list[int], values: list[float]) -> None:
        """``fmi2SetRealInputDerivatives``: the ``orders``-th time derivatives of the real inputs
        ``value_references`` at the current communication point (an FMU with canInterpolateInputs)."""
        n = len(value_references)
        call = "fmi2SetRealInputDerivatives"
        status = self.function(call)(
            self.component,
            (ctypes.c_uint * n)(*value_references),
            ctypes.c_size_t(n),
            (ctypes.c_int * n)(*orders),
            (ctypes.c_double * n)(*values),
        )
        if status > WARNING:
            raise self.failure(call, f"status {status}", status)


class Fmi3(SharedApiAdapter):
    """FMI 3.0: one API, the kind chosen by the instantiate function; sized integer types and
    arrays (every get/set takes the number of values); platform tuples (``x86_64-linux``)."""

    version, prefix = "3.0", "fmi3"
    NAMES = _api_names(
        "fmi3", "FMUState", "deserializeFMUState", "updateDiscreteStates", "getContinuousStateDerivatives"
    )

    def platform(self) -> str:
        from fmpy import platform_tuple

        return platform_tuple

    def load(self) -> Any:
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        cls = FMU3Slave if self.kind == "cs" else FMU3Model
        return cls(
            guid=self.md.guid,
            modelIdentifier=self.interface.modelIdentifier,
            unzipDirectory=str(self.folder),
            instanceName=self.instance,
        )

    def instantiate(self) -> None:
        logger = lambda env, status, category, message: self.logger_message(status, category, message)  # noqa: E731
        on = self.logging_on
        if self.kind == "cs":
            self.fmu.instantiate(loggingOn=on, eventModeUsed=False, earlyReturnAllowed=False, logMessage=logger)
        else:
            self.fmu.instantiate(loggingOn=on, logMessage=logger)
        self.switch_debug_logging()

    def ctype(self, fmi_type: str) -> Any:
        try:
            return _CTYPES_3[fmi_type]
        except KeyError:
            return super().ctype(fmi_type)

    def type_name(self, fmi_type: str) -> str:
        return "Int64" if fmi_type == "Enumeration" else fmi_type

    def value_call_args(self, vr: Any, nvr: int, buffer: Any, n_values: int) -> tuple:
        return (self.component, vr, nvr, buffer, n_values)

    def enter_initialization(self, t0: float, tolerance: float | None) -> None:
        self.call("fmi3EnterInitializationMode", self.fmu.enterInitializationMode, tolerance, float(t0))

    def exit_initialization(self) -> EventInfo | None:
        self.call("fmi3ExitInitializationMode", self.fmu.exitInitializationMode)
        return None

    def prepare_stepping(self) -> None:
        self._do_step = self.function("fmi3DoStep")
        self._flag_block = (ctypes.c_bool * 3)()  # side by side, so compiled code passes one address
        self._flags = [ctypes.c_bool.from_buffer(self._flag_block, i) for i in range(3)]
        self._reached = ctypes.c_double()
        self._flag_refs = [ctypes.byref(flag) for flag in self._flags] + [ctypes.byref(self._reached)]

    def native_step(self) -> tuple[int, ...]:
        return (3, address(self._do_step), address(self.component), address(self._flag_block), address(self._reached))

    def do_step(self, t: float, h: float) -> float | None:
        return self.step_outcome(self._do_step(self.component, t, h, True, *self._flag_refs))

    def step_outcome(self, status: int) -> float | None:
        """What a doStep that returned ``status`` means: None (go on), the time [s] it reached when
        it asks to end the simulation (terminateSimulation), or raise ``FmuCallError``."""
        if status > WARNING:
            raise self.failure("fmi3DoStep", f"status {status}", status)
        return float(self._reached.value) if self._flags[1].value else None  # terminateSimulation


ADAPTERS = {"1.0": Fmi1, "2.0": Fmi2, "3.0": Fmi3}


def open_adapter(
    md: Any, folder: Path, instance: str, kind: str, fmu: Path, debug_logging: bool | tuple[str, ...] | None = None
) -> Adapter:
    """The adapter of the FMU's version for interface ``kind`` ("cs" or "me"), instantiated, with
    ``debug_logging`` (see ``Adapter.debug_logging``)."""
    return ADAPTERS[md.fmiVersion[:3]](md, folder, instance, kind, fmu, debug_logging)
