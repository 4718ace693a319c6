"""``amble serve``'s servers in a process of their own: the API and the panel never share the loop's GIL.

Measured (bench/bench_serve.py): with the servers in the loop's interpreter, 10 busy API clients and one
panel page took so much of its one GIL that a 30 Hz sim loop kept 15 ticks/s. Here the servers'
process holds the ``Control`` (validation) and talks to the loop's ``Executor`` through a pipe:

    servers' process                               loop's process
      ("cmd", number, deadline, command)   --->      Executor.drain (between ticks)
      ("stop",) / ("watch", agents)         --->
                                            <---      ("reply", number, True, result) | ("reply", number, error)
                                            <---      ("lines", [trace lines]), ("frame", {...}), ("bye",)

The servers' process ignores Ctrl-C (the loop's process ends the run and then it) and ends when the pipe
closes, so it never outlives the run.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from runtime.base.errors import AmbleError, InputError
from .control import Command, Control, Description, Stopped

_START_S = 120.0  # for the servers' process to import its libraries and bind (a busy machine is slow)
_NICE = 10        # the servers' process's lower CPU priority than the loop's
_GRACE_S = 1.0    # a reply may come this long after a command's deadline (the loop refuses it past the deadline)


@dataclass(frozen=True)
class Options:
    host: str
    http_port: int
    panel_port: int | None  # None: no panel
    token: str | None
    styles_dir: Path


class PipeLink:
    """The servers' end of the pipe: commands out, replies matched to their callers by number."""

    def __init__(self, conn: Connection) -> None:
        self._conn, self._numbers = conn, itertools.count()
        self._waiting: dict[int, Future[Any]] = {}
        self._lock = threading.Lock()

    def call(self, command: Command, timeout_s: float) -> Any:
        number, future = next(self._numbers), Future()
        with self._lock:
            self._waiting[number] = future
            self._send(("cmd", number, time.monotonic() + timeout_s, command))
        try:
            return future.result(timeout_s + _GRACE_S)
        except FutureTimeout:
            raise Stopped(f"the runtime did not answer within {timeout_s:g} s; the command was not applied") \
                from None
        finally:
            with self._lock:
                self._waiting.pop(number, None)

    def send(self, command: Command) -> None:
        with self._lock:
            self._send(command)

    def _send(self, message: tuple[Any, ...]) -> None:
        try:
            self._conn.send(message)
        except (OSError, ValueError):
            raise Stopped("the runtime has stopped") from None

    def answer(self, number: int, *outcome: Any) -> None:
        with self._lock:
            future = self._waiting.get(number)
        if future is not None and not future.done():
            if outcome[0] is True:
                future.set_result(outcome[1])
            else:
                future.set_exception(outcome[0])

    def refuse_all(self) -> None:
        with self._lock:
            for future in self._waiting.values():
                if not future.done():
                    future.set_exception(Stopped("the runtime has stopped"))


def _servers(conn: Connection, description: Description, options: Options) -> None:
    """The servers' process: bind, say so, then carry the loop's messages until it says bye."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the loop's to handle; this process ends after it
    os.nice(_NICE)  # the loop comes first when both want the CPU
    from .api import ApiServer, app

    link = PipeLink(conn)
    control = Control(description, link, options.styles_dir)
    started: list[Any] = []
    try:
        try:
            api = ApiServer(app(control, options.token), options.host, options.http_port)
            started.append(api)
            ports = [api.start(), None]
            if options.panel_port is not None:
                from .panel import Panel
                panel = Panel(control, description, options.host, options.panel_port, options.token)
                started.append(panel)
                ports[1] = panel.start()
        except AmbleError as exc:
            with contextlib.suppress(OSError):  # the loop's process may be gone already
                conn.send(("failed", str(exc)))
            return
        try:
            conn.send(("ready", *ports))
        except OSError:  # the loop's process ended while the servers started (Ctrl-C, SIGTERM): end quietly
            return
        panel = started[1] if len(started) > 1 else None
        while True:
            try:
                kind, *message = conn.recv()
            except (EOFError, OSError):
                break
            if kind == "reply":
                link.answer(*message)
            elif kind == "lines":
                control.publish(message[0])
            elif kind == "frame" and panel is not None:
                panel.receive(message[0])
            elif kind == "bye":
                break
    finally:
        control.stopping.set()
        link.refuse_all()
        for server in reversed(started):
            server.stop()


class ServerProcess:
    """The loop's handle on the servers' process."""

    def __init__(self, description: Description, options: Options) -> None:
        context = multiprocessing.get_context("spawn")  # a fresh interpreter: nothing of the loop's (pybullet)
        self.conn, child = context.Pipe()
        self._process = context.Process(target=_servers, args=(child, description, options), name="amble-servers",
                                        daemon=True)
        self._child = child

    def start(self) -> tuple[int, int | None]:
        """Start it; the API's and the panel's ports. InputError (the servers' words) when they cannot bind."""
        self._process.start()
        self._child.close()
        if not self.conn.poll(_START_S):
            self.stop()
            raise InputError(f"the servers did not start within {_START_S:g} s")
        try:
            kind, *message = self.conn.recv()
        except EOFError:
            self.stop()
            raise InputError("the servers' process ended while starting (see the messages above)") from None
        if kind == "failed":
            self.stop()
            raise InputError(message[0])
        return message[0], message[1]

    def stop(self, timeout_s: float = 10.0) -> None:
        self._process.join(timeout_s)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout_s)
        self.conn.close()
