"""The error types every layer shares: a problem of an input, and the exception that carries a
list of them (the CLI prints them and exits 2).

A problem is positioned only when it has a position: a value in a file has file, line and
column (``fig7.yaml:12:5: ...``); a whole file has a file and no line (``line == 0``:
``runs/x.mcap: not an MCAP file``); a command-line value has neither (``file is None``:
``--out is required``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["EXIT_FAIL", "EXIT_INPUT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_PASS",
           "InputError", "OutputError", "Problem"]

#: the exit statuses of every dpctl command: all passed; a criterion failed; bad input (these
#: errors); an internal error; interrupted by Ctrl-C (128 + SIGINT, as a shell reports it)
EXIT_PASS, EXIT_FAIL, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input.

    Parameters
    ----------
    file : str or None
        The file the problem is in; None for a command-line option or argument.
    line, col : int
        1-based position in `file`; 0 when the problem is the file as a whole.
    field : str
        The field path in the file (``controller.gains.k1``), or the option (``--out``).
    message : str
        What is wrong and how to fix it.
    """

    file: str | None
    line: int
    col: int
    field: str
    message: str

    @classmethod
    def usage(cls, option: str, message: str) -> Problem:
        """A problem of the command line: ``--out`` + ``is required`` -> ``--out is required``."""
        return cls(None, 0, 0, option, message)

    @classmethod
    def in_file(cls, file: str, message: str, field: str = "") -> Problem:
        """A problem of a whole file (no line or column in it)."""
        return cls(file, 0, 0, field, message)

    @property
    def positioned(self) -> bool:
        """True when the problem points at a line of a file."""
        return self.file is not None and self.line > 0

    @property
    def where(self) -> str:
        """``file:line:col``, ``file``, or '' (a command-line problem)."""
        if self.file is None:
            return ""
        return f"{self.file}:{self.line}:{self.col}" if self.line > 0 else self.file

    def __str__(self) -> str:
        if self.file is None:
            return f"{self.field} {self.message}" if self.field else self.message
        if self.field:
            return f"{self.where}: {self.field}: {self.message}"
        return f"{self.where}: {self.message}"


class InputError(Exception):
    """Invalid input: one or more problems (see `Problem`).

    Parameters
    ----------
    problems : list of Problem
        Every problem found, in file order; ``str(exc)`` lists them one per line.
    """

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


class OutputError(InputError):
    """An output could not be written (exit 2, naming the path). `result` is what was computed
    before (e.g. the run whose log could not be written), if anything."""

    def __init__(self, problems: list[Problem], result: object = None):
        super().__init__(problems)
        self.result = result
