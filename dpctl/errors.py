"""The error types every layer shares: a positioned problem of an input, and the exception that
carries a list of them (the CLI prints them and exits 2)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["InputError", "OutputError", "Problem"]


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input file."""

    file: str
    line: int
    col: int
    field: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}:{self.col}"
        if self.field:
            return f"{where}: {self.field}: {self.message}"
        return f"{where}: {self.message}"


class InputError(Exception):
    """Invalid input: one or more problems, each with file:line:col."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


class OutputError(InputError):
    """An output could not be written (exit 2, naming the path). `result` is what was computed
    before (e.g. the run whose log could not be written), if anything."""

    def __init__(self, problems: list[Problem], result: object = None):
        super().__init__(problems)
        self.result = result
