"""Write-then-rename, so that no reader ever sees a half-written file under its final name."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

_live: set[Path] = set()


@contextlib.contextmanager
def atomic_path(final: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `final`; rename it to `final` only if the block succeeds."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    os.close(fd)
    tmp = Path(name)
    _live.add(tmp)
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        _live.discard(tmp)
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text_atomic(final: str | Path, text: str) -> Path:
    """Write text to `final` atomically."""
    with atomic_path(final) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(final)


def remove_live_temporaries() -> None:
    """Delete temporaries still open (called from signal handlers before exiting)."""
    for tmp in list(_live):
        with contextlib.suppress(OSError):
            tmp.unlink()
