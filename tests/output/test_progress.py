"""The progress display (runtime/output/progress.py): a terminal line, plain lines elsewhere, and log lines
that never glue onto the terminal line."""

from __future__ import annotations

import io
import logging
from collections.abc import Iterator

import pytest

from helpers import screen

from runtime.output.progress import LogHandler, ProgressLine


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True



@pytest.fixture
def logger() -> Iterator[logging.Logger]:
    log = logging.getLogger("amble.test_progress")
    log.setLevel(logging.INFO)
    log.propagate = False
    yield log
    log.handlers.clear()


def test_a_log_line_on_a_terminal_gets_a_line_of_its_own(logger: logging.Logger) -> None:
    stream = Terminal()
    logger.addHandler(LogHandler(stream))
    line = ProgressLine(stream)
    line.show("  12.0 / 30 s  (1.0x real time)  100 ticks/s, 0 overruns, 0 comm errors, all joints ok")
    logger.warning("l_elbow (ID 9) lost: no reply for 3 ticks")
    assert screen(stream.getvalue()) == [
        "test_progress: l_elbow (ID 9) lost: no reply for 3 ticks",
        "  12.0 / 30 s  (1.0x real time)  100 ticks/s, 0 overruns, 0 comm errors, all joints ok"]  # drawn again
    line.show("  12.5 / 30 s")  # a shorter line still covers the longer one
    line.clear()
    logger.info("eased to rest, torque off on 14 of 14")
    assert screen(stream.getvalue()) == ["test_progress: l_elbow (ID 9) lost: no reply for 3 ticks",
                                         "test_progress: eased to rest, torque off on 14 of 14"]


def test_elsewhere_progress_is_plain_lines_every_few_seconds(logger: logging.Logger) -> None:
    stream = io.StringIO()  # a log file, a pipe: not a terminal
    logger.addHandler(LogHandler(stream))
    line = ProgressLine(stream)
    assert line.every_s >= 2.0 > ProgressLine(Terminal()).every_s
    assert not line.due()  # not at once
    line.last -= line.every_s  # as if that long had passed
    assert line.due() and not line.due()
    line.show("  rendering out.mp4 [#####-----]  50%")
    logger.info("a message")
    line.show("  rendering out.mp4 [##########] 100%")
    line.clear()
    assert stream.getvalue() == ("rendering out.mp4 [#####-----]  50%\ntest_progress: a message\n"
                                 "rendering out.mp4 [##########] 100%\n")
