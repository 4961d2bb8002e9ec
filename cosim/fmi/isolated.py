"""``IsolatedFmuBlock``: an FMU hosted in a child process, so that its crashes do not end ours.

    plant = FmuBlock("plant", "Plant.fmu", isolate=True, call_timeout=10.0)   # an IsolatedFmuBlock

``FmuBlock(..., isolate=True)`` returns an ``IsolatedFmuBlock``, a subclass of ``FmuBlock``
(``isinstance(plant, FmuBlock)`` holds; ``check_ports`` / ``check_replaces`` work as there). It
has the ports, parameters, ``kind``, ``fmi_version``, ``undeclared_outputs``, ``unported``,
``can_get_set_state``, ``can_serialize_state`` and ``model_description`` of the real ``FmuBlock``,
which runs in the child, and forwards ``initialize``, ``compute_outputs``, ``do_step``,
``get_state``, ``set_state``, ``set_parameter``, ``variable_port``, ``set_variable`` and
``terminate`` to it. Results are bit for bit those of the FMU in this process: the same
``FmuBlock`` code runs on the same doubles.

What isolation buys
-------------------
* A crash of the FMU (a segfault, ``exit()`` / ``os._exit`` inside an FMI call) ends the child
  only; the call raises ``FmuHostError`` (an ``FmuCallError``) naming the FMU, the instance, the
  FMI call (e.g. ``fmi2DoStep``), the block method, the time and the signal (``SIGSEGV``) or exit
  code. In a ``Simulation`` that is a ``SimulationError`` with the partial result, as for any
  failing block.
* ``call_timeout`` [s] (default None: no limit) bounds every call after the host has started:
  a call that takes longer kills the child and raises ``FmuHostError`` "... did not return
  within N s".
* Every ``FmuError`` and ``StopSimulation`` raised in the child arrives here as the same type with
  the same message and attributes (the child's traceback is attached as a note).

After a crash or a timeout the block is dead: further calls raise ``FmuError``, ``terminate``
does nothing.

Process model and protocol
--------------------------
The child is a fresh interpreter (``subprocess``, ``sys.executable -c "...serve()"``: no
re-import of the caller's ``__main__`` as with multiprocessing's spawn), in its own session (a
Ctrl-C at the terminal reaches only the parent, which decides what happens to the run), with
SIGINT ignored, the parent's temporary folder as ``TMPDIR`` and ``cosim`` on its ``PYTHONPATH``.
Its stdout and stderr are the parent's (what the FMU prints shows as before); the messages the
FMU passes to its logger come to the parent as frames ahead of each reply and are logged there
(``cosim.fmi.logs``: a run's ``fmu.log``). Parent and child
talk over a socket pair with ``multiprocessing.connection`` framing: the parent sends one pickled
request ``(op, *args)`` and reads one reply, ``("ok", value)`` or ``("error", exception
description)``. Inputs are sent only when they are not the array object sent last time (the
master passes a new array when a value changes), so the child sees the same objects again and
``FmuBlock`` skips unchanged inputs exactly as in process. Starting the child (importing numpy,
scipy and ``cosim``) takes about a second; then one round trip per call (see
``benchmarks/bench_fmu.py`` for the cost per step).

Death of either side
--------------------
* The child dies: its end of the socket closes; the waiting parent reads EOF, reaps the child
  (its exit status gives the signal or exit code) and removes its extraction folder
  (``cosim_fmu_<child pid>_*``, which a crashed child could not remove).
* The parent dies (also by SIGKILL): a thread in the child polls ``os.getppid()`` every
  ``PARENT_POLL`` s (this works while the FMU is stuck in a call, and whichever processes the
  parent forked hold copies of the socket); when the parent is gone the child removes its folder
  and exits at once. An idle child also sees EOF on the socket, terminates the FMU and exits.
* The parent ends normally or drops the block: ``terminate`` (or the block's
  ``weakref.finalize``, also at exit) closes the socket; the child terminates the FMU and exits.

POSIX only (the child's socket is passed with ``pass_fds``).
"""

from __future__ import annotations

import importlib
import logging
import os
import pickle
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import weakref
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cosim.core.block import Block, Signals
from cosim.errors import StopSimulation
from cosim.fmi.archive import register_folder, remove_all_folders, remove_folder, remove_folders_of
from cosim.fmi.block import FmuBlock
from cosim.fmi.errors import FmuCallError, FmuError, FmuUnsupportedError
from cosim.fmi.logs import LOGGER, emit

STARTUP_TIMEOUT = 120.0
"""Longest wait [s] for a child to start (import numpy, scipy, cosim) before it is given up."""
PARENT_POLL = 0.1
"""Interval [s] at which a child checks that its parent is alive."""
EXIT_WAIT = 5.0
"""Longest wait [s] for a child to exit after its socket closed, before it is killed."""

_PREFIXES = {"1.0": "fmi", "2.0": "fmi2", "3.0": "fmi3"}
QUERIES = ("variable_port", "solver_statistics", "changed_parameters", "port_variables", "parameter_variables")
"""The read-only methods of ``FmuBlock`` an isolated block asks its child for."""


class FmuHostError(FmuCallError):
    """The child process hosting an isolated FMU ended during ``call``: it crashed or exited, or
    ``call_timeout`` ran out and it was killed. ``returncode`` is the child's exit status
    (negative: killed by that signal, as in ``subprocess``); ``timeout`` the ``call_timeout`` [s]
    that ran out, else None."""

    def __init__(
        self,
        message: str,
        *,
        fmu: str | Path,
        instance: str,
        call: str,
        returncode: int | None,
        timeout: float | None = None,
    ):
        self.returncode = returncode
        self.timeout = timeout
        super().__init__(message, fmu=fmu, instance=instance, call=call, status=None)


class _Host:
    """The child process and the parent's end of its socket (no reference to the block, so that a
    ``weakref.finalize`` can stop it)."""

    def __init__(self, process: subprocess.Popen, connection: Connection, tempdir: str):
        self.process, self.connection, self.tempdir = process, connection, tempdir
        self.folder: str | None = None

    def stop(self, wait: float = EXIT_WAIT) -> int:
        """Close the socket (the child then terminates the FMU and exits), wait up to ``wait`` [s],
        kill the child if it is still there; remove its folders; returns its exit status."""
        self.connection.close()
        try:
            self.process.wait(wait)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        return self._cleaned()

    def kill(self) -> int:
        """Kill the child at once (SIGKILL), reap it and remove its folders; its exit status."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        self.connection.close()
        return self._cleaned()

    def reap(self) -> int:
        """After EOF from the child: wait for its exit (kill it when it lingers), clean up."""
        return self.stop(EXIT_WAIT)

    def _cleaned(self) -> int:
        if self.folder is not None:
            remove_folder(self.folder)
        remove_folders_of(self.process.pid, self.tempdir)
        return self.process.returncode


def _check_timeout(value: Any, path: Any, name: str) -> float | None:
    if value is None:
        return None
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        seconds = float("nan")
    if isinstance(value, bool) or not (np.isfinite(seconds) and seconds > 0):
        raise FmuError(
            f"call_timeout must be a positive number of seconds or None, got {value!r}", fmu=path, instance=name
        )
    return seconds


def _ending(returncode: int | None) -> str:
    """How a process ended, in words: 'killed by signal SIGSEGV (Segmentation fault)', 'exit code 3'."""
    if returncode is None:
        return "an unknown status"
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        text = signal.strsignal(-returncode) or ""
        return f"killed by signal {name}{f' ({text})' if text else ''}"
    return f"exit code {returncode}"


_TERMINATED = "the block was terminated"


class IsolatedFmuBlock(FmuBlock, hosts_in_child=True):
    """An FMU hosted in a child process (see the module docstring); made by
    ``FmuBlock(name, path, ..., isolate=True, call_timeout=None)``, with the same arguments.

    ``call_timeout`` [s]: the longest any call may take (None: no limit). ``host_pid`` is the
    child's process id.
    """

    input_derivative_order = 0
    """An isolated FMU holds its inputs under extrapolation: input derivatives are not sent to the
    child (``set_input_derivatives`` refuses them)."""

    def __init__(
        self,
        name: str,
        path: str | Path,
        parameters: Mapping[str, Any] | None = None,
        *,
        isolate: bool = True,
        call_timeout: float | None = None,
        period: float | None = None,
        **options: Any,
    ):
        Block.__init__(self, name, period=period)
        self.path = Path(path)
        if not isolate:
            raise FmuError(
                "IsolatedFmuBlock always hosts the FMU in a child process; use FmuBlock(...) "
                "for an FMU in this process",
                fmu=path,
                instance=name,
            )
        self.call_timeout = _check_timeout(call_timeout, path, name)
        self.fmi_version: str | None = None
        self.kind: str | None = None
        self._ended: str | None = "the FMU host process has not started"
        self._sent: dict[str, Any] = {}
        self._pending = False
        """True while the child's outputs after the last do_step are on their way (prefetch)."""
        self._cached: bytes | dict | None = None
        """Those outputs (the reply, or decoded), valid until the FMU's state changes."""
        self._host = self._start()
        self._finalizer = weakref.finalize(self, self._host.stop, 2.0)
        self._ended = None
        self.host_pid = self._host.process.pid
        try:
            info = self._request("construct", ("new", name, str(path), parameters, dict(options, period=period)))
        except BaseException:
            self._stop_host()
            raise
        self._host.folder = info.pop("folder")
        register_folder(self._host.folder)  # this process removes it on SIGTERM too
        self.input_ports, self.output_ports = info.pop("input_ports"), info.pop("output_ports")
        self.parameters = info.pop("parameters")
        self._prefetch = not info.pop("feedthrough")
        for key, value in info.items():
            setattr(self, key, value)
        self._in_specs = {
            port.name: (struct.pack("<H", index), port.dtype, (port.size,))
            for index, port in enumerate(self.input_ports.values())
        }
        offset, self._out_specs = 0, []
        for port in self.output_ports.values():
            self._out_specs.append((port.name, port.dtype, port.size, offset))
            offset += port.size * np.dtype(port.dtype).itemsize

    # ----- the child ---------------------------------------------------------------------------
    def _start(self) -> _Host:
        tempdir = tempfile.gettempdir()
        ours, theirs = socket.socketpair()
        env = dict(os.environ, TMPDIR=tempdir)
        root = str(Path(__file__).resolve().parents[2])  # the folder holding the cosim package
        env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        command = [
            sys.executable,
            "-c",
            "from cosim.fmi.isolated import serve; serve()",
            str(theirs.fileno()),
            str(os.getpid()),
        ]
        try:
            process = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, pass_fds=(theirs.fileno(),), env=env, start_new_session=True
            )
        except OSError as exc:
            ours.close()
            raise FmuError(
                f"cannot start the FMU host process ({sys.executable}): {exc}", fmu=self.path, instance=self.name
            ) from exc
        finally:
            theirs.close()
        host = _Host(process, Connection(ours.detach()), tempdir)
        try:
            if not host.connection.poll(STARTUP_TIMEOUT):
                host.kill()
                raise FmuError(
                    f"the FMU host process (pid {process.pid}) did not start within {STARTUP_TIMEOUT:g} s",
                    fmu=self.path,
                    instance=self.name,
                )
            host.connection.recv_bytes()  # b"K": ready
        except (EOFError, OSError):
            raise FmuError(
                f"the FMU host process (pid {process.pid}) could not start: {_ending(host.reap())} "
                f"(its messages are above)",
                fmu=self.path,
                instance=self.name,
            ) from None
        except BaseException:
            host.kill()
            raise
        return host

    def _stop_host(self, kill: bool = True) -> None:
        self._ended = self._ended or _TERMINATED
        self._finalizer.detach()
        if kill:
            self._host.kill()
        else:
            self._host.stop()

    def _call_name(self, method: str) -> str:
        """The FMI function ``method`` is (mostly) made of, for the error of a crash during it."""
        version, cs = self.fmi_version, self.kind == "cs"
        if version is None:
            return "instantiate"
        p = _PREFIXES[version]
        names = {
            "initialize": ("fmiInitializeSlave" if cs else "fmiInitialize")
            if version == "1.0"
            else f"{p}ExitInitializationMode",
            "compute_outputs": "fmi3GetFloat64" if version == "3.0" else f"{p}GetReal",
            "do_step": f"{p}DoStep"
            if cs
            else ("fmi3GetContinuousStateDerivatives" if version == "3.0" else f"{p}GetDerivatives"),
            "get_state": "fmi3GetFMUState" if version == "3.0" else f"{p}GetFMUstate",
            "set_state": "fmi3SetFMUState" if version == "3.0" else f"{p}SetFMUstate",
            "set_parameter": "fmi3SetFloat64" if version == "3.0" else f"{p}SetReal",
            "terminate": "fmiTerminateSlave" if version == "1.0" and cs else f"{p}Terminate",
        }
        return names.get(method, method)

    # ----- requests ----------------------------------------------------------------------------
    def _request(
        self, method: str, message: tuple | bytes, t: float | None = None, *, keeps_outputs: bool = False
    ) -> Any:
        """Send ``message`` (a tuple to pickle, or an encoded request), return the child's reply
        value or raise what it raised; a child that ends or overruns ``call_timeout`` meanwhile
        raises ``FmuHostError``. Outputs prefetched after do_step are collected first, and kept
        only when ``keeps_outputs`` (the request does not change the FMU's state)."""
        if self._ended is not None:
            raise FmuError(
                f"{method}: {self._ended}; the block cannot be used any more", fmu=self.path, instance=self.name
            )
        if self._pending:
            self._pending = False
            self._cached = self._receive("compute_outputs", t)
        if not keeps_outputs:
            self._cached = None
        if not isinstance(message, bytes):
            try:
                message = b"P" + pickle.dumps(message, pickle.HIGHEST_PROTOCOL)
            except Exception as exc:  # nothing was sent
                self._sent = {}
                raise FmuError(
                    f"{method}: the arguments cannot be sent to the FMU host process: {exc}",
                    fmu=self.path,
                    instance=self.name,
                ) from None
        try:
            self._host.connection.send_bytes(message)
        except OSError:
            raise self._host_ended(method, t) from None
        except BaseException:
            self._interrupted(method)
            raise
        return self._decode(self._receive(method, t))

    def _receive(self, method: str, t: float | None) -> bytes:
        connection = self._host.connection
        try:
            while True:
                if self.call_timeout is not None and not connection.poll(self.call_timeout):
                    raise self._host_ended(method, t, timeout=self.call_timeout)
                reply = connection.recv_bytes()
                if reply[:1] != b"L":
                    return reply
                emit(*pickle.loads(reply[1:]))  # a message the FMU logged, before the reply
        except (EOFError, OSError):
            raise self._host_ended(method, t) from None
        except FmuError:
            raise
        except BaseException:  # e.g. KeyboardInterrupt while waiting: the reply would come out of step
            self._interrupted(method)
            raise

    def _interrupted(self, method: str) -> None:
        self._ended = f"{method} was interrupted and the FMU host process killed"
        self._stop_host()

    def _decode(self, reply: bytes) -> Any:
        kind = reply[:1]
        if kind == b"K":
            return None
        if kind == b"Y":
            data = bytearray(memoryview(reply)[1:])  # the outputs' own memory: writable, like FmuBlock's
            return {name: np.frombuffer(data, dtype, size, offset) for name, dtype, size, offset in self._out_specs}
        status, value = pickle.loads(reply[1:])
        if status == "ok":
            return value
        raise _rebuild(value, self.host_pid)

    def _host_ended(self, method: str, t: float | None, timeout: float | None = None) -> FmuHostError:
        at = "" if t is None else f" at t = {t:.12g} s"
        pid = self._host.process.pid
        if timeout is not None:
            returncode = self._host.kill()
            message = (
                f"did not return within {timeout:g} s (call_timeout) in {method}{at}; its host process "
                f"(pid {pid}) was killed"
            )
        else:
            returncode = self._host.reap()
            how = (
                "the FMU crashed: its host process (pid {pid}) was {how}"
                if returncode < 0
                else "the FMU ended its host process (pid {pid}) with {how}"
            )
            message = f"{how.format(pid=pid, how=_ending(returncode))} in {method}{at}"
        self._finalizer.detach()
        self._ended = f"the FMU host process ended ({message})"
        self._pending, self._cached = False, None
        return FmuHostError(
            message,
            fmu=self.path,
            instance=self.name,
            call=self._call_name(method),
            returncode=returncode,
            timeout=timeout,
        )

    def _inputs(self, u: Signals) -> bytes | dict[str, Any]:
        """The inputs of ``u`` that are not the objects sent last time: encoded as (port index,
        raw values) pairs where each is an array of its port's type and size, else as a dict."""
        sent, specs = self._sent, self._in_specs
        changed = {name: value for name, value in u.items() if sent.get(name) is not value}
        sent.update(changed)
        parts = []
        for name, value in changed.items():
            spec = specs.get(name)
            if spec is None or type(value) is not np.ndarray or value.dtype != spec[1] or value.shape != spec[2]:
                return changed
            parts += (spec[0], value.tobytes())
        return b"".join(parts)

    # ----- the block contract ------------------------------------------------------------------
    def set_parameter(self, name: str, value: Any) -> None:
        """As ``FmuBlock.set_parameter``, in the child; the value it keeps is mirrored here."""
        kept = self._request("set_parameter", ("param", name, value))
        self.parameters[name].value = kept

    def variable_port(self, variable: str) -> tuple[str, int | None, str]:
        """As ``FmuBlock.variable_port``, in the child."""
        return self._ask("variable_port", variable)

    def solver_statistics(self) -> dict[str, int]:
        """As ``FmuBlock.solver_statistics``, in the child."""
        return self._ask("solver_statistics")

    def changed_parameters(self) -> list[tuple[str, str, tuple[str, ...], list[Any]]]:
        """As ``FmuBlock.changed_parameters``, in the child."""
        return self._ask("changed_parameters")

    def port_variables(self, port: str) -> tuple[str, ...]:
        """As ``FmuBlock.port_variables``, in the child."""
        return self._ask("port_variables", port)

    def parameter_variables(self) -> dict[str, tuple[str, int | None, str]]:
        """As ``FmuBlock.parameter_variables``, in the child."""
        return self._ask("parameter_variables")

    def _ask(self, method: str, *args: Any) -> Any:
        """The answer of the child's block to one of its read-only methods (``QUERIES``)."""
        return self._request(method, ("ask", method, *args), keeps_outputs=True)

    def set_variable(self, variable: str, value: Any) -> None:
        """As ``FmuBlock.set_variable``, in the child; the parameter values and the input ports
        (their defaults: the inputs' starts) it keeps are mirrored here."""
        parameters, inputs = self._request("set_variable", ("set_variable", variable, value))
        for name, kept in parameters.items():
            self.parameters[name].value = kept
        self.input_ports.update(inputs)

    def set_input_derivatives(self, t: float, derivatives: Mapping[str, tuple[np.ndarray, ...]]) -> None:
        """Refused: input derivatives are not forwarded to the child (``input_derivative_order`` 0)."""
        raise FmuUnsupportedError(
            "input derivatives are not sent to an isolated FMU: it holds its inputs (input_derivative_order 0)",
            fmu=self.path,
            instance=self.name,
        )

    def step_group(self) -> None:
        """None: an isolated FMU's calls go to its child process, so it steps through Python."""
        return None

    def native_member(self) -> None:
        """None: an isolated FMU is no member of the compiled group (its calls go to its child process)."""
        return None

    def native(self) -> Any:
        """Refused: the FMU's functions live in the child process."""
        raise FmuUnsupportedError(
            "an isolated FMU is stepped in its child process, not by compiled code here",
            fmu=self.path,
            instance=self.name,
        )

    def initialize(self, t0: float) -> None:
        if self._ended == _TERMINATED:
            raise FmuError("initialize after terminate", fmu=self.path, instance=self.name)
        self._sent = {}
        self._request("initialize", ("init", float(t0)), t0)

    def compute_outputs(self, t: float, u: Signals) -> dict[str, np.ndarray]:
        if self._pending:  # the outputs after the last do_step (the FMU has no feedthrough)
            self._pending = False
            self._cached = self._receive("compute_outputs", t)
        if self._cached is not None and self._ended is None:
            if isinstance(self._cached, bytes):
                self._cached = self._decode(self._cached)
            return dict(self._cached)
        inputs = self._inputs(u)
        if isinstance(inputs, bytes):
            return self._request("compute_outputs", b"O" + struct.pack("<d", t) + inputs, t)
        return self._request("compute_outputs", ("out", t, inputs), t)

    def do_step(self, t: float, h: float, u: Signals) -> None:
        inputs = self._inputs(u)
        if isinstance(inputs, bytes):
            self._request("do_step", b"S" + struct.pack("<dd", t, h) + inputs, t)
        else:
            self._request("do_step", ("step", t, h, inputs), t)
        self._pending = self._prefetch

    def get_state(self) -> dict[str, Any]:
        return self._request("get_state", ("get_state",), keeps_outputs=True)

    def set_state(self, state: Mapping[str, Any]) -> None:
        self._sent = {}
        self._request("set_state", ("set_state", dict(state)))

    def terminate(self) -> None:
        """Terminate the FMU in the child, end the child and remove the extracted folder (safe to
        call twice; does nothing after the child has ended)."""
        if self._ended is not None:
            return
        try:
            self._request("terminate", ("terminate",))
        finally:
            if self._ended is None:
                self._stop_host(kill=False)


# ----- exceptions across the process boundary ---------------------------------------------------
def _describe(exc: BaseException) -> tuple:
    """``exc`` as plain data: class (module, qualified name), args, attributes, traceback text."""
    text = "".join(traceback.format_exception(exc))
    description = (type(exc).__module__, type(exc).__qualname__, exc.args, dict(vars(exc)), text)
    try:
        pickle.dumps(description)
        return description
    except Exception:
        return (type(exc).__module__, type(exc).__qualname__, (str(exc),), {}, text)


def _rebuild(description: tuple, pid: int) -> Exception:
    """The exception ``_describe`` described: the same class, args and attributes."""
    module, qualname, args, attrs, text = description
    try:
        cls: Any = importlib.import_module(module)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        if not (isinstance(cls, type) and issubclass(cls, Exception)):
            raise TypeError(f"{qualname} is not an Exception")
        exc = cls.__new__(cls)
        exc.args = tuple(args)
        exc.__dict__.update(attrs)
    except Exception:
        exc = RuntimeError(f"{module}.{qualname}: {', '.join(map(str, args))}")
    if not isinstance(exc, StopSimulation):
        exc.add_note(f"raised in the FMU host process (pid {pid}):\n{text.rstrip()}")
    return exc


# ----- the child ----------------------------------------------------------------------------------
def _watch_parent(parent: int) -> None:
    """End this process (removing its extraction folders) as soon as the parent is gone."""
    while True:
        time.sleep(PARENT_POLL)
        if os.getppid() != parent:
            remove_all_folders()
            os._exit(0)


def serve(argv: list[str] | None = None) -> None:
    """The child's main loop: ``argv`` = [socket fd, parent pid] (default ``sys.argv[1:]``)."""
    fd, parent = (int(a) for a in (argv if argv is not None else sys.argv[1:]))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if os.getppid() != parent:
        os._exit(0)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="cosim-fmu-parent").start()
    connection = Connection(fd)
    LOGGER.addHandler(_ForwardLog(connection))
    LOGGER.setLevel(logging.INFO)  # every message goes to the parent, whose handlers filter
    LOGGER.propagate = False
    connection.send_bytes(b"K")
    _Server(connection).run()


class _ForwardLog(logging.Handler):
    """The child's handler of FMU messages (``cosim.fmi.logs``): each goes to the parent as a
    frame ``b"L"`` + pickled (instance, status, category, text) ahead of the reply of the call
    that logged it; the parent logs it there as if the FMU ran in its own process."""

    def __init__(self, connection: Connection):
        super().__init__(logging.INFO)
        self.connection = connection

    def emit(self, record: logging.LogRecord) -> None:
        message = (record.fmu_instance, record.fmu_status_code, record.fmu_category, record.getMessage())
        try:
            self.connection.send_bytes(b"L" + pickle.dumps(message, pickle.HIGHEST_PROTOCOL))
        except OSError:  # the parent is gone: the next reply finds out
            pass


class _Server:
    """The child's side: one ``FmuBlock`` and the inputs it was given last (by port name)."""

    def __init__(self, connection: Connection):
        self.connection = connection
        self.block: FmuBlock | None = None
        self.inputs: dict[str, Any] = {}
        self.who = {"fmu": "?", "instance": "?"}

    def run(self) -> None:
        connection = self.connection
        while True:
            try:
                message = connection.recv_bytes()
            except (EOFError, OSError):
                break
            op = message[:1]
            try:
                if op == b"S":  # do_step, encoded
                    t, h = struct.unpack_from("<dd", message, 1)
                    self.block.do_step(t, h, self._decode_inputs(message, 17))
                    reply = b"K"
                elif op == b"O":  # compute_outputs, encoded
                    (t,) = struct.unpack_from("<d", message, 1)
                    reply = self._outputs(self.block.compute_outputs(t, self._decode_inputs(message, 9)))
                else:
                    request = pickle.loads(message[1:])
                    op = request[0]
                    reply = b"P" + pickle.dumps(("ok", self.handle(request)), pickle.HIGHEST_PROTOCOL)
            except Exception as exc:
                reply = b"P" + pickle.dumps(("error", _describe(exc)), pickle.HIGHEST_PROTOCOL)
                op = b"failed"
            try:
                connection.send_bytes(reply)
                if op == b"S" and self.prefetch:  # the outputs the next compute_outputs will ask for
                    try:
                        reply = self._outputs(self.block.compute_outputs(t + h, self.inputs))
                    except Exception as exc:
                        reply = b"P" + pickle.dumps(("error", _describe(exc)), pickle.HIGHEST_PROTOCOL)
                    connection.send_bytes(reply)
            except OSError:
                break
            if op == "terminate":
                break
        if self.block is not None:
            try:
                self.block.terminate()
            except Exception:
                pass

    def _decode_inputs(self, message: bytes, offset: int) -> dict[str, Any]:
        specs, inputs, n = self.in_specs, self.inputs, len(message)
        while offset < n:
            (index,) = struct.unpack_from("<H", message, offset)
            name, dtype, size, nbytes = specs[index]
            inputs[name] = np.frombuffer(message, dtype, size, offset + 2)
            offset += 2 + nbytes
        return inputs

    def _outputs(self, out: dict[str, np.ndarray]) -> bytes:
        return b"Y" + b"".join([out[name].tobytes() for name in self.out_names])

    def handle(self, request: tuple) -> Any:
        op, block = request[0], self.block
        if op == "new":
            _, name, path, parameters, options = request
            self.who = {"fmu": path, "instance": name}
            self.block = block = FmuBlock(name, path, parameters, **options)
            self.prefetch = not block._feedthrough
            self.in_specs = [
                (p.name, p.dtype, p.size, p.size * np.dtype(p.dtype).itemsize) for p in block.input_ports.values()
            ]
            self.out_names = list(block.output_ports)
            info = {
                "folder": str(block._folder),
                "input_ports": block.input_ports,
                "output_ports": block.output_ports,
                "parameters": block.parameters,
                "feedthrough": block._feedthrough,
                **{
                    key: getattr(block, key)
                    for key in (
                        "kind",
                        "fmi_version",
                        "unported",
                        "undeclared_outputs",
                        "can_get_set_state",
                        "can_serialize_state",
                    )
                },
            }
            try:
                pickle.dumps(block.model_description)
                info["model_description"] = block.model_description
            except Exception:
                info["model_description"] = None
            return info
        if block is None:
            raise FmuError(f"{op} without an FMU (its construction failed, or it was terminated)", **self.who)
        if op == "out":
            self.inputs.update(request[2])
            return block.compute_outputs(request[1], self.inputs)
        if op == "step":
            self.inputs.update(request[3])
            return block.do_step(request[1], request[2], self.inputs)
        if op == "init":
            self.inputs.clear()
            return block.initialize(request[1])
        if op == "param":
            block.set_parameter(request[1], request[2])
            return block.parameter(request[1])
        if op == "ask" and request[1] in QUERIES:
            return getattr(block, request[1])(*request[2:])
        if op == "set_variable":
            block.set_variable(request[1], request[2])
            return {name: parameter.value for name, parameter in block.parameters.items()}, block.input_ports
        if op == "get_state":
            return block.get_state()
        if op == "set_state":
            self.inputs.clear()
            return block.set_state(request[1])
        if op == "terminate":
            self.block = None
            return block.terminate()
        raise FmuError(f"unknown request {op!r}", **self.who)
