"""`dpctl validate`: check scenario, sweep, falsify and envelope files without running them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dpctl.commands.output import echo
from dpctl.commands.run import data_kind, scenario_files
from dpctl.errors import InputError, Problem
from dpctl.falsify.load import load_envelope, load_falsify
from dpctl.scenario.loader import load_scenario, parse_yaml_lenient, read_text
from dpctl.sweep.load import load_sweep


def file_kind(path: Path) -> str | None:
    """'sweep', 'falsify' or 'envelope' for a YAML mapping with that top-level key, else None."""
    try:  # lenient: a sweep file with a duplicate key is still a sweep file
        data, _, _ = parse_yaml_lenient(read_text(path), str(path))
    except InputError:
        return None
    return data_kind(data)


#: how each kind of file is loaded (and so checked)
LOADERS = {"sweep": load_sweep, "falsify": load_falsify, "envelope": load_envelope,
           None: load_scenario}


def validate(
    paths: Annotated[list[str], typer.Argument(
        help="scenario, sweep, falsify or envelope files, folders, globs", metavar="PATH...")],
) -> None:
    """Check scenario, sweep, falsify and envelope files; report every problem at once.

    Exit codes: 0 every file is valid, 2 a problem (each printed with its
    file, line and column).
    """
    files = scenario_files(paths)
    problems: list[Problem] = []
    n_ok = 0
    for f in files:
        try:
            LOADERS[file_kind(f)](f)
            n_ok += 1
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    echo(f"{n_ok} file(s) valid")
