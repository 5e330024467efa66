"""`dpctl validate`: check scenario, sweep, falsify, envelope and tune files without running
them."""

from __future__ import annotations

import importlib
from typing import Annotated

import typer

from dpctl.commands.inputs import file_kind, scenario_files
from dpctl.commands.output import echo
from dpctl.errors import InputError, Problem

#: how each kind of file is loaded (and so checked): module and function, imported when a
#: file of that kind is met (falsify's and sweep's models load numpy and more: a folder of
#: scenarios is checked without them)
LOADERS = {"sweep": ("dpctl.sweep.load", "load_sweep"),
           "falsify": ("dpctl.falsify.load", "load_falsify"),
           "envelope": ("dpctl.falsify.load", "load_envelope"),
           "tune": ("dpctl.tune.models", "load_tune"),
           None: ("dpctl.scenario.loader", "load_scenario")}


def validate(
    paths: Annotated[list[str], typer.Argument(
        help="scenario, sweep, falsify, envelope or tune files, folders, globs",
        metavar="PATH...")],
) -> None:
    """Check scenario, sweep, falsify, envelope and tune files; report every problem at once.

    Exit codes: 0 every file is valid, 2 a problem (each printed with its
    file, line and column).
    """
    files = scenario_files(paths)
    problems: list[Problem] = []
    n_ok = 0
    for f in files:
        try:
            module, function = LOADERS[file_kind(f)]
            getattr(importlib.import_module(module), function)(f)
            n_ok += 1
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    echo(f"{n_ok} file(s) valid")
