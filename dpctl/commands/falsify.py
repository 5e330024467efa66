"""`dpctl falsify` and `dpctl envelope`: the options; the logic is in
`dpctl.falsify.command`."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from dpctl.commands.options import Address, Backend, Force, Quiet, SchedulerFile, Workers
from dpctl.commands.output import echo
from dpctl.falsify.command import envelope_command, falsify_command
from dpctl.falsify.models import METHODS, OBJECTIVES

if TYPE_CHECKING:
    Method = str
    Objective = str
else:
    Method = Literal[METHODS]
    Objective = Literal[OBJECTIVES]

Out = Annotated[Path, typer.Option("--out", help="folder for the results", metavar="DIR")]


def falsify(
    file: Annotated[Path, typer.Argument(
        help="falsification file (a YAML mapping with a falsify: key)", metavar="FILE")],
    out: Out,
    budget: Annotated[int | None, typer.Option(
        "--budget", help="simulations at most, 1 to 1,000,000 (default: the file's "
        "search.budget)", metavar="N")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="seed of the search, 0 to 2**63 - 1 (default: the file's search.seed)",
        metavar="SEED")] = None,
    method: Annotated[Method | None, typer.Option(
        "--method", help="search method (default: the file's search.method)")] = None,
    objective: Annotated[Objective | None, typer.Option(
        "--objective", help="what the optimiser ranks candidates by: averaged (the eps "
        "criterion by the margin of its RMS error after entry) or margin; verdicts and "
        "reported margins are the criteria's own (default: the file's search.objective)")
    ] = None,
    until_first: Annotated[bool, typer.Option(
        "--until-first", help="stop after the generation holding the first counterexample "
        "(default: use the whole budget to push the margin down)")] = False,
    baseline: Annotated[Method | None, typer.Option(
        "--baseline", help="also run this method on the same budget and seed, to compare")
    ] = None,
    workers: Workers = None, backend: Backend = "local", address: Address = None,
    scheduler_file: SchedulerFile = None, force: Force = False, quiet: Quiet = False,
) -> None:
    """Search the adversary's choices for a counterexample; exit 1 if one is found.

    Exit codes: 0 no counterexample within the budget, 1 a counterexample
    was found (the worst is in --out), 2 invalid input or usage.
    """
    raise typer.Exit(falsify_command(
        file, out, budget=budget, seed=seed, method=method, objective=objective,
        workers=workers, backend=backend,
        address=address, scheduler_file=scheduler_file, until_first=until_first,
        baseline=baseline, force=force, quiet=quiet, echo=echo))


def envelope(
    file: Annotated[Path, typer.Argument(
        help="envelope file (a YAML mapping with an envelope: key)", metavar="FILE")],
    out: Out,
    workers: Workers = None, backend: Backend = "local", address: Address = None,
    scheduler_file: SchedulerFile = None, force: Force = False, quiet: Quiet = False,
) -> None:
    """Per axis value, the largest limit value that passes, by bracketing and bisection.

    Exit codes: 0 done (non-monotone brackets are reported, not hidden),
    2 invalid input or usage.
    """
    raise typer.Exit(envelope_command(
        file, out, workers=workers, backend=backend, address=address,
        scheduler_file=scheduler_file, force=force, quiet=quiet, echo=echo))
