"""The `dpctl` console script's entry point, which loads the command line only when it runs.

Why: the command line's modules (typer, pydantic, numpy) take a few tenths of a second to load,
and a console script that imports its entry point from `dpctl.cli` would show a Python
traceback for a Ctrl-C in that time. Here a Ctrl-C while they load ends the way one during a
command does: ``interrupted`` on stderr, exit status 130.
"""

from __future__ import annotations

import sys

from dpctl.errors import EXIT_INTERRUPTED


def entry() -> None:
    """Load the command line and run it (`dpctl.cli.entry`)."""
    try:
        from dpctl.cli import entry as run
    except KeyboardInterrupt:
        try:
            sys.stderr.write("interrupted\n")
            sys.stderr.flush()
        except (BrokenPipeError, ValueError):
            pass
        raise SystemExit(EXIT_INTERRUPTED) from None
    run()
