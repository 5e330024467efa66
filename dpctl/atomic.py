"""Write-then-rename, so that no reader ever sees a half-written file under its final name; the
OS file lock that keeps a second writer out of a folder; what a full disk looks like."""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(final: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `final`; rename it to `final` only if the block succeeds."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.{secrets.token_hex(6)}.tmp"
    try:  # created inside the try, so a signal at any point leaves nothing behind
        os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        yield tmp
        os.replace(tmp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text_atomic(final: str | Path, text: str | bytes) -> Path:
    """Write text (or bytes) to `final` atomically."""
    with atomic_path(final) as tmp:
        if isinstance(text, bytes):
            tmp.write_bytes(text)
        else:
            tmp.write_text(text, encoding="utf-8")
    return Path(final)


#: errno values meaning "the disk (or this process's share of it) is full"
NO_SPACE_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG")
                             if hasattr(errno, n))


def is_no_space(exc: BaseException) -> bool:
    """True for an OSError saying the disk, a quota or the file-size limit is full."""
    return isinstance(exc, OSError) and exc.errno in NO_SPACE_ERRNOS


class LockedError(Exception):
    """Another process holds the lock (`exclusive_lock`)."""


@contextlib.contextmanager
def exclusive_lock(path: str | Path) -> Iterator[None]:
    """Hold an exclusive ``fcntl.flock`` on `path` for the block, or raise `LockedError` at once.

    The lock file is never removed (two processes could then both hold "the" lock); a killed
    holder releases it. Without ``fcntl`` (Windows) the block runs unlocked.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockedError(str(path)) from None
        yield
    finally:
        os.close(fd)  # releases the lock
