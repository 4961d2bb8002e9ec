"""A ``ProcessExecutor`` worker started as a new program (``python -m cosim.runs.subprocess_worker``)
instead of a ``multiprocessing`` child: what ``ProcessExecutor(start_method="subprocess")`` starts.

``multiprocessing`` refuses to start a child in a daemonic process -- a stock ``dask worker`` is one
(its nanny starts it with ``daemon=True``) -- but any process may start a program. ``SUBPROCESS``
offers what the executor takes of a ``multiprocessing`` context: ``Pipe`` (the executor's own) and
``Process(target, name, args)`` with ``start``, ``pid``, ``sentinel``, ``exitcode`` (negative: the
signal that ended it), ``join`` and ``is_alive``. As a spawned child, the program starts clean in
the caller's folder and environment, with the caller's ``sys.path`` and interpreter flags; it
reads ``(target, args)`` pickled on its stdin (then reopened on ``os.devnull``, as a
``multiprocessing`` child's stdin is), gets the result pipe's write end as a file descriptor and
holds the write end of a second pipe, the sentinel, whose read end becomes readable when the
program has ended (how ``multiprocessing`` makes its own sentinels). Its stdout and stderr are the
caller's.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import pickle
import subprocess
import sys
import threading
from typing import Any, Callable

PROGRAM = __name__ if __name__ != "__main__" else "cosim.runs.subprocess_worker"


class Subprocess:
    """``multiprocessing.Process`` in the shape the executor uses (see the module docstring);
    ``args[0]`` is the write end of a ``Pipe(duplex=False)``, passed to the program as its descriptor."""

    def __init__(self, target: Callable, name: str, args: tuple):
        self.target, self.name, self.args = target, name, args
        self._popen: subprocess.Popen | None = None
        self.sentinel: int | None = None

    def start(self) -> None:
        writer, rest = self.args[0], self.args[1:]
        payload = pickle.dumps((list(sys.path), pickle.dumps((self.target, rest))))
        self.sentinel, held = os.pipe()
        try:
            command = [sys.executable, *subprocess._args_from_interpreter_flags(), "-m", PROGRAM]
            self._popen = subprocess.Popen(
                [*command, str(writer.fileno()), str(held)],
                stdin=subprocess.PIPE,
                pass_fds=(writer.fileno(), held),
            )
        finally:
            os.close(held)
        threading.Thread(target=_feed, args=(self._popen.stdin, payload), daemon=True).start()

    @property
    def pid(self) -> int | None:
        return None if self._popen is None else self._popen.pid

    @property
    def exitcode(self) -> int | None:
        return None if self._popen is None else self._popen.poll()

    def is_alive(self) -> bool:
        return self._popen is not None and self._popen.poll() is None

    def join(self, timeout: float | None = None) -> None:
        if self._popen is None:
            return
        try:
            self._popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return
        if self.sentinel is not None:
            os.close(self.sentinel)
            self.sentinel = None


def _feed(stdin, payload: bytes) -> None:
    """Write the payload in a thread of its own: a pipe holds 64 KiB, the program reads on start."""
    try:
        stdin.write(payload)
        stdin.close()
    except OSError:  # the program ended before reading it: its exit code tells why
        pass


class _Context:
    """What ``ProcessExecutor`` takes of a ``multiprocessing`` context."""

    Process = Subprocess

    @staticmethod
    def Pipe(duplex: bool = True):  # noqa: N802 -- multiprocessing's name
        return multiprocessing.Pipe(duplex)


SUBPROCESS = _Context()


def main(argv: list[str]) -> Any:
    """The program: ``argv`` is the result pipe's and the sentinel's descriptors."""
    result_fd, sentinel_fd = int(argv[0]), int(argv[1])
    os.set_inheritable(sentinel_fd, False)  # held by this process alone, not by the programs it starts
    os.set_inheritable(result_fd, False)
    path, payload = pickle.loads(sys.stdin.buffer.read())
    sys.stdin.close()
    sys.stdin = open(os.devnull)  # noqa: SIM115 -- the process's stdin from now on
    sys.path[:] = path
    target, rest = pickle.loads(payload)
    target(multiprocessing.connection.Connection(result_fd, readable=False), *rest)


if __name__ == "__main__":
    main(sys.argv[1:])
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # as a forked worker ends: no interpreter clean-up after the value is sent
