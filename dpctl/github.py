"""GitHub Actions' workflow commands (``::error file=...,line=...::message``) and the paths
they name; light enough for the command line's error path, which imports it first."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from pathlib import Path

from dpctl.errors import Problem


def relpath(file: str) -> str:
    """A path relative to the workspace (what GitHub and GitLab link), when it is inside it."""
    p = Path(file)
    root = Path(os.environ.get("GITHUB_WORKSPACE") or os.environ.get("CI_PROJECT_DIR")
                or os.getcwd())
    try:
        return p.resolve().relative_to(root.resolve()).as_posix()
    except (ValueError, RuntimeError, OSError):  # outside the workspace, or a link loop
        return p.as_posix()


def _esc_data(s: str) -> str:
    return s.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _esc_prop(s: str) -> str:
    return _esc_data(s).replace(":", "%3A").replace(",", "%2C")


def workflow_command(kind: str, message: str, file: str | None = None, line: int | None = None,
                     col: int | None = None, title: str | None = None) -> str:
    """`::error file=...,line=...,col=...,title=...::message` (values escaped)."""
    props = [f"{k}={v}" for k, v in (
        ("file", None if file is None else _esc_prop(relpath(file))), ("line", line),
        ("col", col), ("title", None if title is None else _esc_prop(title))) if v is not None]
    return f"::{kind}{' ' + ','.join(props) if props else ''}::{_esc_data(message)}"


def problem_annotations(problems: Iterable[Problem]) -> list[str]:
    """::error lines for input problems, printed instead of their ``error:`` lines (the same
    text): one names a file (and a line, if it has one) only when the problem is in a file."""
    out = []
    for p in problems:
        line, col = (p.line, p.col) if p.positioned else (None, None)
        title = "dpctl: invalid usage" if p.file is None else "dpctl: invalid input"
        out.append(workflow_command("error", str(p), p.file, line, col, title=title))
    return out


def on_github() -> bool:
    return os.environ.get("GITHUB_ACTIONS", "").lower() == "true"


def md_cell(s: object) -> str:
    """Text for a cell of a Markdown table (no ``|``, no line break)."""
    return str(s).replace("|", "\\|").replace("\n", " ")


def append_step_summary(markdown: str) -> None:
    """Append to the file GITHUB_STEP_SUMMARY names, if any (GitHub's runner owns it: append
    only); a failure is a warning on stderr, since a verdict must not depend on it."""
    target = os.environ.get("GITHUB_STEP_SUMMARY")
    try:
        if target:
            with open(target, "a", encoding="utf-8") as fh:
                fh.write(markdown)
    except OSError as exc:
        print(f"warning: cannot append to GITHUB_STEP_SUMMARY: {exc}", file=sys.stderr)
