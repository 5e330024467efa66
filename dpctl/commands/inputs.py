"""The PATH arguments of `run` and `validate`: which files they name, and of which kind."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dpctl.errors import InputError
from dpctl.paths import expand_paths
from dpctl.scenario.loader import parse_yaml_lenient, read_text

#: files that are not scenarios, by their top-level key (each run by `dpctl <key>`)
FILE_KINDS = ("sweep", "falsify", "envelope", "tune")


def data_kind(data: Any) -> str | None:
    """'sweep', 'falsify', 'envelope' or 'tune' for a file's parsed YAML mapping with that top-level
    key, else None (a scenario)."""
    return next((k for k in FILE_KINDS if k in data), None) if isinstance(data, dict) else None


def file_kind(path: Path) -> str | None:
    """`data_kind` of a YAML file (None also when it cannot be parsed)."""
    try:  # lenient: a sweep file with a duplicate key is still a sweep file
        data, _, _ = parse_yaml_lenient(read_text(path), str(path))
    except InputError:
        return None
    return data_kind(data)


def scenario_files(paths: list[str]) -> list[Path]:
    """Scenario and sweep files: as given, folders searched for *.yaml / *.yml, globs."""
    return expand_paths(paths, ("*.yaml", "*.yml"), "*.yaml or *.yml file")
