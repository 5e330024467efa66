"""What the commands print with: result lines on stdout, problems on stderr (or, under GitHub
Actions, as workflow commands), colour on a terminal only, a closed pipe ended quietly."""

from __future__ import annotations

import os
import re
import signal
import sys
from collections.abc import Iterable, Mapping
from typing import IO, Any

import typer

from dpctl import github
from dpctl.errors import EXIT_INTERRUPTED, Problem

#: the process-wide options of `dpctl` (set by its group callback, read by the commands)
STATE: dict[str, Any] = {"debug": False}

#: signals that end a command like SIGTERM does: temporaries removed, exit 128 + signal number
TERMINATING = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP", "SIGQUIT")
                    if hasattr(signal, n))
#: the exit codes of a terminating signal, and Ctrl-C's (130)
SIGNAL_EXIT_CODES = {EXIT_INTERRUPTED, *(128 + sig for sig in TERMINATING)}

_VERDICT = re.compile(r"^(\s*)(PASS|FAIL|ERROR)\b")
_COLOURS = {"PASS": "green", "FAIL": "red", "ERROR": "red"}


def use_colour(stream: IO[str], env: Mapping[str, str] | None = None) -> bool:
    """Colour on a terminal, off when `stream` is not a TTY or NO_COLOR is set (no-color.org)."""
    env = os.environ if env is None else env
    if env.get("NO_COLOR"):
        return False
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def paint(line: str, stream: IO[str]) -> str:
    """`line` with a leading PASS / FAIL / ERROR in colour when `stream` takes colour."""
    if not use_colour(stream):
        return line
    return _VERDICT.sub(lambda m: m[1] + typer.style(m[2], fg=_COLOURS[m[2]], bold=True), line)


def quiet_stream(stream: Any) -> None:
    """After EPIPE: point the stream's descriptor at /dev/null, so that later writes and the
    final flush are silent (what Unix tools do: stop printing, finish the job)."""
    try:
        fd = stream.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except (OSError, ValueError):
        pass


def flush(*streams: Any) -> None:
    """Flush each stream; a closed pipe (or stream) is ended quietly."""
    for stream in streams:
        try:
            stream.flush()
        except (BrokenPipeError, ValueError):
            quiet_stream(stream)


def echo(*lines: str, to_err: bool = False) -> None:
    """Print lines to stdout or stderr (verdict words coloured on a terminal); a closed pipe
    (`dpctl run ... | head -1`) ends the printing quietly, the command goes on."""
    stream = sys.stderr if to_err else sys.stdout
    try:
        for line in lines:
            typer.echo(paint(line, stream), err=to_err)
    except BrokenPipeError:
        quiet_stream(stream)


def err(msg: str) -> None:
    """Print a line to stderr (a closed pipe is ignored)."""
    echo(msg, to_err=True)


def report_problems(problems: Iterable[Problem], hint: str | None = None) -> None:
    """Each problem once: an ``error: ...`` line on stderr, or under GitHub Actions its
    ``::error`` workflow command on stdout (shown as the same line, and annotated at the
    file's line). `hint` (e.g. ``try 'dpctl run --help'``) goes to stderr."""
    problems = list(problems)
    if github.on_github():
        echo(*github.problem_annotations(problems))
    else:
        label = typer.style("error:", fg="red", bold=True) if use_colour(sys.stderr) else "error:"
        for p in problems:
            err(f"{label} {p}")
    if hint:
        err(hint)
