"""Reading input files safely: regular files only (checked without blocking), a size cap before
anything is read, broken links named; every problem an InputError naming the file."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from dpctl.errors import InputError, Problem

#: a YAML file (scenario or sweep) larger than this is refused before it is parsed (bytes)
MAX_YAML_BYTES = 2**20

__all__ = ["MAX_YAML_BYTES", "open_regular", "read_bytes", "read_text"]


def _open_problem(path: Path, exc: OSError) -> Problem:
    from dpctl.paths import LINK_LOOP, link_problem

    if exc.errno == errno.ELOOP:
        return Problem(str(path), 1, 1, "", LINK_LOOP)
    if isinstance(exc, FileNotFoundError):
        why = link_problem(path)
        return Problem(str(path), 1, 1, "", why or "no such file")
    if isinstance(exc, IsADirectoryError):
        return Problem(str(path), 1, 1, "", "is a directory, not a file")
    return Problem(str(path), 1, 1, "", f"cannot read: {exc.strerror}")


def open_regular(path: Path, max_bytes: int, what: str = "file", directory: str = "a file"
                 ) -> int:
    """A descriptor of `path`, a regular file of at most max_bytes (the caller closes it), or
    InputError naming it (`directory`: what a folder is not). FIFOs, devices and sockets are
    refused without blocking."""
    if "\x00" in str(path):  # os.open raises ValueError for it
        raise InputError([Problem(str(path).replace("\x00", "\\x00"), 1, 1, "",
                                  "not a valid path: it holds a NUL character")])
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise InputError([_open_problem(path, exc)]) from None
    try:
        st = os.fstat(fd)
    except OSError as exc:
        os.close(fd)
        raise InputError([_open_problem(path, exc)]) from None
    why = None
    if stat.S_ISDIR(st.st_mode):
        why = f"is a directory, not {directory}"
    elif not stat.S_ISREG(st.st_mode):
        kind = ("a named pipe (FIFO)" if stat.S_ISFIFO(st.st_mode) else "a device"
                if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a socket"
                if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        why = f"is {kind}; a {what} must be a regular file"
    elif st.st_size > max_bytes:
        why = f"{st.st_size} bytes, more than the {max_bytes} a {what} may hold"
    if why is not None:
        os.close(fd)
        raise InputError([Problem(str(path), 1, 1, "", why)])
    return fd


def read_bytes(path: Path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most max_bytes (`open_regular`), or InputError naming
    it; nothing beyond the cap is read."""
    fd = open_regular(path, max_bytes, what)
    try:
        chunks, total = [], 0
        while total <= max_bytes:
            block = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not block:
                break
            chunks.append(block)
            total += len(block)
        if total > max_bytes:  # it grew while read
            raise InputError([Problem(str(path), 1, 1, "", f"more than the {max_bytes} bytes a "
                                      f"{what} may hold")])
        return b"".join(chunks)
    except OSError as exc:
        raise InputError([_open_problem(path, exc)]) from None
    finally:
        os.close(fd)


def read_text(path: Path, max_bytes: int = MAX_YAML_BYTES, what: str = "YAML file") -> str:
    """Read a UTF-8 text file (a regular file of at most max_bytes) or raise InputError."""
    path = Path(path)
    data = read_bytes(path, max_bytes, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        head = data[:exc.start]
        line, col = head.count(b"\n") + 1, exc.start - (head.rfind(b"\n") + 1) + 1
        raise InputError([Problem(str(path), line, col, "", f"not UTF-8 text ({exc.reason} "
                                  f"at byte {exc.start}); save the file as UTF-8")]) from None
    return text[1:] if text.startswith("\ufeff") else text
