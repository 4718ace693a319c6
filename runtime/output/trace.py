"""The run trace: JSON Lines, one header line, then one line per event (docs/architecture.md).

Line 1 is the header (amble version, seed, tick rate, backend, the effective
distribution and the agent presets); then events
``{"t", "agent", "event", "action", "queue", "resources", "priority", "par"}``, and
``fault`` lines from bodies that can lose joints (``kind``, ``joint``, ``servo``, ``message``);
the last line of a run that ended normally is a ``summary`` with the expected
event counts (the integrated firing probability of every agent and action),
which ``amble report`` tests the observed counts against. The writer flushes
when asked (the loop asks at least once a second), so a killed run keeps its events.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any

from runtime.base.errors import InputError
from runtime.behaviour.par import Event, EventKind
from runtime.behaviour.resources import labels

FORMAT = "amble-trace/1"


class TraceWriter:
    def __init__(self, path: str | Path, header: dict[str, Any], action_names: tuple[str, ...]) -> None:
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[str] = path.open("w", encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write the trace to {path}: {exc.strerror or exc}") from None
        self._names = action_names
        self._write({"format": FORMAT, **header})
        self.flush()

    def _write(self, obj: dict[str, Any]) -> None:
        self._file.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def events(self, events: Iterable[Event]) -> None:
        for e in events:
            par = e.par
            held = par.granted if e.kind in (EventKind.STARTED, EventKind.FINISHED) else par.alternatives[0]
            line = {"t": round(e.t_s, 6), "agent": par.agent, "event": e.kind.value,
                    "action": self._names[par.action], "queue": par.queue.value, "resources": labels(held),
                    "priority": round(par.effective_priority(e.t_s), 4), "par": par.id}
            if e.kind is EventKind.QUEUED:
                line["duration_s"] = round(par.duration_s, 4)
                if par.objects:
                    line["objects"] = list(par.objects)
            self._write(line)

    def faults(self, t_s: float, faults: Iterable[Any]) -> None:
        """Body faults (objects with joint, servo_id, kind, resources, message), one line each."""
        for f in faults:
            self._write({"t": round(t_s, 6), "agent": 0, "event": "fault", "kind": f.kind, "joint": f.joint,
                         "servo": f.servo_id, "resources": labels(f.resources), "message": f.message})

    def summary(self, t_s: float, expected: dict[str, float], extra: dict[str, Any]) -> None:
        self._write({"t": round(t_s, 6), "event": "summary", "expected": expected, **extra})

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_trace(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any] | None]:
    """(header, events, summary or None) from a trace file; InputError if it is not one."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read trace {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not an amble trace (not UTF-8 text)") from None
    records = []
    for number, text in enumerate(lines, 1):
        if not text.strip():
            continue
        try:
            records.append(json.loads(text))
        except json.JSONDecodeError:
            if number == len(lines):  # a run killed mid-write leaves a partial last line
                break
            raise InputError(f"{path}: line {number} is not JSON; is this an amble trace?") from None
        if not isinstance(records[-1], dict):
            raise InputError(f"{path}: line {number} is not a JSON object; is this an amble trace?")
    if not records or records[0].get("format") != FORMAT:
        raise InputError(f"{path}: not an amble trace (line 1 must be a header with format {FORMAT!r})")
    header, body = records[0], records[1:]
    summary = body.pop() if body and body[-1].get("event") == "summary" else None
    return header, body, summary
