"""`dpctl cache`: where the compiled kernel is cached, how big it is; --clear empties it."""

from __future__ import annotations

from typing import Annotated

import typer

from dpctl import native
from dpctl.cache import KERNEL_SUBDIR, cache_size, clear, format_bytes, location


def cache(
    clear_: Annotated[bool, typer.Option(
        "--clear", help="delete the compiled kernel (the next run compiles it again)")
    ] = False,
) -> None:
    """Show where the compiled kernel is cached and how big it is; --clear empties it.

    The folder is the user's cache folder (e.g. ~/.cache/dpctl/kernel on Linux) or
    $DPCTL_CACHE_DIR/kernel. --clear deletes only the kernel's files there: numba's cache
    (*.nbi, *.nbc) and the native modules (native/dpctl_kernel_*).
    """
    loc = location()
    folder = loc.root / KERNEL_SUBDIR
    origin = "from $DPCTL_CACHE_DIR" if loc.source != "default" else (
        "the default; set DPCTL_CACHE_DIR to move it")
    typer.echo(f"kernel cache: {folder}  ({origin})")
    if loc.problem is not None:
        typer.echo(f"  not usable: {loc.problem}; runs compile into a temporary folder")
    if clear_:
        n, size = clear(folder)
        typer.echo(f"cleared: {n} file(s), {format_bytes(size)}")
    else:
        n, size = cache_size(folder)
        typer.echo(f"size: {format_bytes(size)} in {n} file(s)" if n else "empty")
        typer.echo(f"kernel: {native.status()}")
