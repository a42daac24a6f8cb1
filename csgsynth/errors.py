"""The one exception hierarchy of csgsynth.

Every error the library raises on purpose derives from :class:`CsgsynthError`, so a
caller (and the CLI) can tell a user's bad input from a bug.
"""

from __future__ import annotations


class CsgsynthError(Exception):
    """Root of every error csgsynth raises on purpose."""


class InputError(CsgsynthError, ValueError):
    """The user's input (a file, a tree, an argument) is invalid; the message says why."""


class ScadError(InputError):
    """An OpenSCAD program could not be read; carries the source position.

    Parameters
    ----------
    message : str
        What is wrong.
    line, column : int
        1-based position in the source, 0 when unknown.
    path : str, optional
        The file the source came from.
    """

    def __init__(self, message: str, line: int = 0, column: int = 0, path: str | None = None):
        self.line = line
        self.column = column
        self.path = path
        self.reason = message
        where = f"{path}:" if path else ""
        if line:
            where += f"{line}:{column}: "
        elif where:
            where += " "
        super().__init__(f"{where}{message}")


class UnsupportedError(InputError):
    """The input uses a construct csgsynth does not represent (e.g. ``hull``)."""


class SolverError(CsgsynthError):
    """A solver failed in a way that is not the user's fault."""


class SolverTimeout(CsgsynthError):
    """A solver ran out of time; ``best`` holds the best valid result found so far."""

    def __init__(self, message: str, best: object | None = None):
        super().__init__(message)
        self.best = best
