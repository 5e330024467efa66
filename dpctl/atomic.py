"""Write-then-rename, so that no reader ever sees a half-written file under its final name."""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

_live: set[Path] = set()


@contextlib.contextmanager
def atomic_path(final: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `final`; rename it to `final` only if the block succeeds."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.{secrets.token_hex(6)}.tmp"
    _live.add(tmp)  # registered before it exists, so a signal at any point cleans it up
    try:
        os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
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
