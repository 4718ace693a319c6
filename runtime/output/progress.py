"""The progress display of a run or a render, and the log handler that shares its stream.

On a terminal the progress is one line, rewritten a few times a second (``\\r``) and cleared
at the end. Elsewhere (a log file, a pipe, CI) it is a plain line every few seconds, so a
long render that is logged is not silent. A log line written while the terminal line is
drawn would glue onto it: ``LogHandler`` wipes the line first and draws it again after.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import ClassVar, TextIO

_EVERY_S = 0.25       # a terminal line is rewritten this often
_PLAIN_EVERY_S = 5.0  # elsewhere, one plain line this often


class ProgressLine:
    """A progress display on ``stream``; ``due()`` says when to build the next line, ``show`` shows it."""

    drawn: ClassVar[ProgressLine | None] = None  # the terminal line on screen now, for LogHandler

    def __init__(self, stream: TextIO = sys.stderr) -> None:
        self.stream, self.terminal = stream, stream.isatty()
        self.every_s = _EVERY_S if self.terminal else _PLAIN_EVERY_S
        self.start = self.last = time.monotonic()
        self._text = ""
        self._width = 0

    def due(self) -> bool:
        now = time.monotonic()
        if now - self.last < self.every_s:
            return False
        self.last = now
        return True

    def speed(self, t_s: float) -> float:
        """Simulated seconds per wall second since the start."""
        return t_s / max(time.monotonic() - self.start, 1e-9)

    def show(self, line: str) -> None:
        """Rewrite the terminal line with ``line``, or print it as a line of its own elsewhere."""
        if not self.terminal:
            print(line.strip(), file=self.stream, flush=True)
            return
        self._text = line
        print("\r" + line.ljust(self._width), end="", file=self.stream, flush=True)
        self._width = max(self._width, len(line))
        ProgressLine.drawn = self

    def wipe(self) -> None:
        """Blank the terminal line and put the cursor at its start (``show`` or ``redraw`` brings it back)."""
        if self.terminal and self._width:
            print("\r" + " " * self._width + "\r", end="", file=self.stream, flush=True)

    def redraw(self) -> None:
        if self.terminal and self._text:
            print("\r" + self._text, end="", file=self.stream, flush=True)

    def clear(self) -> None:
        """The end: blank the terminal line for good."""
        self.wipe()
        self._text = ""
        if ProgressLine.drawn is self:
            ProgressLine.drawn = None


class LogHandler(logging.StreamHandler):
    """Writes ``source: message`` (``amble.dynamixel`` -> ``dynamixel: ...``) to ``stream``, on a
    line of its own: a progress line drawn on the same stream is wiped first and drawn again after."""

    def __init__(self, stream: TextIO = sys.stderr) -> None:
        super().__init__(stream)
        self.setFormatter(_SourceFormatter())

    def emit(self, record: logging.LogRecord) -> None:
        line = ProgressLine.drawn
        if line is not None and line.stream is not self.stream:
            line = None
        if line is not None:
            line.wipe()
        super().emit(record)
        if line is not None:
            line.redraw()


class _SourceFormatter(logging.Formatter):
    def formatMessage(self, record: logging.LogRecord) -> str:  # noqa: N802 (logging's name)
        return f"{record.name.removeprefix('amble.')}: {record.getMessage()}"
