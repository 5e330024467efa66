"""`dpctl compare`: two `dpctl run --json` results compared, without running anything."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from dpctl import compare as cmp
from dpctl.commands.output import echo
from dpctl.errors import EXIT_FAIL, EXIT_PASS, InputError, Problem
from dpctl.github import append_step_summary


def compare(
    baseline: Annotated[Path, typer.Argument(
        help="the earlier results (a `dpctl run --json` file)", metavar="BASELINE")],
    results: Annotated[Path, typer.Argument(
        help="the new results (a `dpctl run --json` file)", metavar="RESULTS")],
    tolerance: Annotated[str, typer.Option(
        "--tolerance", help="how far a normalised margin may fall: 0.05 (or 5%) is 5 % of "
        "the criterion's limit", metavar="RATE")] = str(cmp.DEFAULT_TOLERANCE),
) -> None:
    """Compare two `dpctl run --json` results; exit 1 if a margin regressed.

    Prints, per scenario (matched by name and file), the criteria whose
    normalised margin changed and the key metrics; scenarios in one file
    only are listed as new or missing. A regression is a margin that fell
    by more than --tolerance, or a scenario that passed and now fails.
    With GITHUB_STEP_SUMMARY set, the table is appended to that file.

    Exit codes: 0 no regression, 1 a regression, 2 invalid input or usage.
    """
    problems: list[Problem] = []

    def checked(read: Callable[[Any], Any], arg: Any) -> Any:
        try:
            return read(arg)
        except InputError as exc:  # every problem of the three inputs is reported
            problems.extend(exc.problems)

    tol, old, new = (checked(cmp.parse_tolerance, tolerance), checked(cmp.load_results, baseline),
                     checked(cmp.load_results, results))
    if problems:
        raise InputError(problems)
    c = cmp.compare(old, new, tol, str(baseline))
    echo(*cmp.lines(c))
    append_step_summary(c.markdown())
    raise typer.Exit(EXIT_FAIL if c.regressed else EXIT_PASS)
