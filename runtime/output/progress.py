"""One progress line on an interactive terminal: rewritten a few times a second, cleared at the end."""

from __future__ import annotations

import sys
import time
from typing import TextIO

_EVERY_S = 0.25


class ProgressLine:
    """Shows nothing unless ``stream`` is a terminal. ``due()`` says when to build the next line."""

    def __init__(self, stream: TextIO = sys.stderr) -> None:
        self.stream, self.enabled = stream, stream.isatty()
        self.start = self.last = time.monotonic()
        self._width = 0

    def due(self) -> bool:
        now = time.monotonic()
        if not self.enabled or now - self.last < _EVERY_S:
            return False
        self.last = now
        return True

    def speed(self, t_s: float) -> float:
        """Simulated seconds per wall second since the start."""
        return t_s / max(time.monotonic() - self.start, 1e-9)

    def show(self, line: str) -> None:
        print("\r" + line.ljust(self._width), end="", file=self.stream, flush=True)
        self._width = max(self._width, len(line))

    def clear(self) -> None:
        if self.enabled and self._width:
            print("\r" + " " * self._width + "\r", end="", file=self.stream, flush=True)
