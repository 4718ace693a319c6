"""The project's exceptions: one root, a few meaningful kinds.

The CLI turns any ``AmbleError`` into one line on stderr and exit code 2; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations


class AmbleError(Exception):
    """Root of every error amble raises on purpose (a user mistake or a refused request)."""


class ConfigError(AmbleError):
    """A configuration file is missing, malformed, or holds a value that is not allowed.

    The message names the file, the key path, what was expected and what was found.
    """

    def __init__(self, file: str, key: str, expected: str, found: object) -> None:
        self.file, self.key, self.expected, self.found = file, key, expected, found
        where = f"{file}: {key}" if key else file
        super().__init__(f"{where}: expected {expected}, got {found!r}")


class InputError(AmbleError):
    """A command-line argument or input file (trace, annotations) cannot be used."""


class BusError(AmbleError):
    """A servo bus cannot be used: the port will not open, no servo answers, or a model is unknown."""


class AmbleWarning(UserWarning):
    """Something a user may not expect that does not stop the run (a preset without an agent, an action
    that can never fire). Raised with ``warnings.warn``; the CLI prints it as one ``amble: warning:`` line."""
