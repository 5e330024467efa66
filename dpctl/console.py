"""The `dpctl` console script: it loads the command line (a few tenths of a second) inside
its own function, so that a Ctrl-C meanwhile ends like one during a command (``interrupted``,
exit 130), not with a traceback."""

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
