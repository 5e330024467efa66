"""Expanding the PATH arguments of the commands: files, folders and globs."""

from __future__ import annotations

import glob
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dpctl.errors import InputError, Problem


def natural_key(p: Path) -> list[Any]:
    """Sort key that puts fig9 before fig10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(p))]


def expand_paths(
    paths: list[str], patterns: tuple[str, ...], what: str,
    claim_dir: Callable[[Path], bool] | None = None,
) -> list[Path]:
    """Files as given; folders searched recursively for `patterns` (hidden files skipped);
    globs expanded; duplicates dropped, order kept. `claim_dir(folder)` may take a folder whole
    (it is returned as is). Every path that yields nothing is an InputError, all at once."""
    out: list[Path] = []
    problems: list[Problem] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            if claim_dir is not None and claim_dir(p):
                out.append(p)
                continue
            found = sorted({q for pat in patterns for q in p.rglob(pat)
                            if not q.name.startswith(".")}, key=natural_key)
            if not found:
                problems.append(Problem(raw, 1, 1, "", f"folder holds no {what}"))
            out.extend(found)
        elif p.exists():
            out.append(p)
        elif any(c in raw for c in "*?["):
            matches = sorted((Path(m) for m in glob.glob(raw, recursive=True)), key=natural_key)
            if not matches:
                problems.append(Problem(raw, 1, 1, "", "pattern matches no file"))
            out.extend(m for m in matches if m.is_file())
        else:
            problems.append(Problem(raw, 1, 1, "", "no such file or folder"))
    if problems:
        raise InputError(problems)
    seen: set[Path] = set()
    unique = []
    for p in out:
        if p.resolve() not in seen:
            seen.add(p.resolve())
            unique.append(p)
    return unique
