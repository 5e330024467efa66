"""`dpctl tune`: the options; the logic is in `dpctl.tune.command`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dpctl.commands.options import Address, Backend, Force, Quiet, SchedulerFile, Workers
from dpctl.commands.output import echo
from dpctl.tune.command import tune_command


def tune(
    file: Annotated[Path, typer.Argument(
        help="tuning file (a YAML mapping with a tune: key)", metavar="FILE")],
    out: Annotated[Path, typer.Option("--out", help="folder for the results", metavar="DIR")],
    rounds: Annotated[int | None, typer.Option(
        "--rounds", help="tune-then-falsify rounds at most, 1 to 100 (default: the file's "
        "rounds)", metavar="N")] = None,
    budget: Annotated[int | None, typer.Option(
        "--budget", help="simulations per falsifier search (default: the file's "
        "falsifier.budget)", metavar="N")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="seed of the tuning and of the falsifier (default: the file's)",
        metavar="SEED")] = None,
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="also write the results document (tune.json) to this file",
        metavar="FILE")] = None,
    workers: Workers = None, backend: Backend = "local", address: Address = None,
    scheduler_file: SchedulerFile = None, force: Force = False, quiet: Quiet = False,
) -> None:
    """Tune controller parameters against the falsifier's worst cases; exit 1 if none hold.

    Exit codes: 0 the tuned parameters survived the final search and pass
    every case of the hard set, 1 no such parameters were found, 2 invalid
    input or usage.
    """
    raise typer.Exit(tune_command(
        file, out, rounds=rounds, budget=budget, seed=seed, workers=workers, backend=backend,
        address=address, scheduler_file=scheduler_file, json_file=json_file, force=force,
        quiet=quiet, echo=echo))
