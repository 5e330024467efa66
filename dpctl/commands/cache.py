"""`dpctl cache`: where the compiled kernel is cached, how big it is; --clear empties it."""

from __future__ import annotations

from typing import Annotated

import typer

from dpctl.cache import clear_cache, describe, format_bytes


def cache(
    clear_: Annotated[bool, typer.Option(
        "--clear", help="delete the compiled kernel (the next run compiles it again)")
    ] = False,
) -> None:
    """Show where the compiled kernel is cached and how big it is; --clear empties it.

    The folder is the user's cache folder (e.g. ~/.cache/dpctl/kernel on Linux) or
    $DPCTL_CACHE_DIR/kernel. --clear deletes only the kernel's files there: numba's cache
    (*.nbi, *.nbc) and what earlier versions of dpctl left (native modules, build folders).
    """
    for line in describe(sizes=not clear_):
        typer.echo(line)
    if clear_:
        n, size = clear_cache()
        typer.echo(f"cleared: {n} file(s), {format_bytes(size)}")
