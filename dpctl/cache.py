"""Where the compiled kernel is cached, and what a command says while it compiles.

numba compiles the simulation kernel on its first call and caches the machine code. dpctl
keeps that cache in the user's cache folder, never inside the installed package (which may be
read-only, and whose leftovers would outlive an uninstall):

- Linux and other Unixes: ``$XDG_CACHE_HOME/dpctl`` (default ``~/.cache/dpctl``),
- macOS: ``~/Library/Caches/dpctl``,
- Windows: ``%LOCALAPPDATA%\\dpctl\\Cache``,

or the folder named by the ``DPCTL_CACHE_DIR`` environment variable. The compiled files go
into its ``kernel`` subfolder. `configure` points numba there; ``import dpctl`` calls it, so
the location is set before the kernel module is imported (numba picks a function's cache
folder when the function is decorated).

If that folder cannot be created or written, dpctl compiles into a private temporary folder
that is deleted when the process ends: the run works, but every run compiles again, and the
commands say so (`prepare_kernel`).
"""

from __future__ import annotations

import atexit
import itertools
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

#: environment variable that moves dpctl's cache folder
ENV_VAR = "DPCTL_CACHE_DIR"
#: a fallback kernel folder made by a parent dpctl process (which removes it): workers reuse it
TEMP_ENV_VAR = "DPCTL_KERNEL_TEMP_DIR"
#: subfolder of the cache folder that holds numba's files (the only one `clear` touches)
KERNEL_SUBDIR = "kernel"
#: numba's cache files: an index per function and the compiled code per signature
CACHE_SUFFIXES = (".nbi", ".nbc")
#: subfolder of the kernel folder holding the native modules (`dpctl.native`), and the prefix
#: of their file names (with their ``.failed`` notes, the only files `clear` touches there)
NATIVE_SUBDIR = "native"
NATIVE_PREFIX = "dpctl_kernel_"
#: say that the kernel compiles if its first call has not returned after this long: when its
#: cache index is missing (a compile is certain), when numba's cache cannot be inspected, and
#: when the index exists (a load; under heavy load it can take a second or two, but a stale
#: index means a compile)
NOTICE_AFTER_S = {"cold": 0.2, "unknown": 2.0, "warm": 10.0}


@dataclass(frozen=True)
class CacheLocation:
    """The kernel cache dpctl uses in this process.

    Attributes
    ----------
    root : Path
        dpctl's cache folder (``DPCTL_CACHE_DIR`` or the platform's default).
    kernel_dir : Path
        Where numba writes (``root / "kernel"``, or a temporary folder, see `problem`).
    source : str
        ``"DPCTL_CACHE_DIR"`` or ``"default"``.
    problem : str or None
        Why `root` is not usable (then `kernel_dir` is a temporary folder), else None.
    """

    root: Path
    kernel_dir: Path
    source: str
    problem: str | None = None


def default_cache_dir(
    platform: str | None = None, env: Mapping[str, str] | None = None,
    home: Path | None = None,
) -> Path:
    """The platform's user cache folder for dpctl (what platformdirs calls user_cache_dir).

    Parameters
    ----------
    platform : str, optional
        A `sys.platform` value; default the running one.
    env : mapping, optional
        The environment to read XDG_CACHE_HOME / LOCALAPPDATA from; default `os.environ`.
    home : Path, optional
        The user's home folder; default `Path.home()`.

    Returns
    -------
    Path
    """
    platform = sys.platform if platform is None else platform
    env = os.environ if env is None else env
    home = Path.home() if home is None else home
    if platform.startswith("win"):
        local = env.get("LOCALAPPDATA") or str(home / "AppData" / "Local")
        return Path(local) / "dpctl" / "Cache"
    if platform == "darwin":
        return home / "Library" / "Caches" / "dpctl"
    xdg = env.get("XDG_CACHE_HOME", "")
    # the XDG spec: a relative path is invalid and must be ignored
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else home / ".cache"
    return base / "dpctl"


def cache_dir(env: Mapping[str, str] | None = None) -> tuple[Path, str]:
    """dpctl's cache folder and where it comes from (``DPCTL_CACHE_DIR`` or ``default``)."""
    env = os.environ if env is None else env
    given = env.get(ENV_VAR, "").strip()
    if given:
        return Path(given).expanduser().absolute(), ENV_VAR
    return default_cache_dir(env=env), "default"


def _unwritable(path: Path) -> str | None:
    """Why `path` cannot be created and written (checked without writing anything), or None."""
    probe = path
    try:
        while not probe.exists():
            if probe.parent == probe:
                return f"no existing parent folder of {path}"
            probe = probe.parent
    except OSError as exc:  # e.g. a parent folder the user may not enter
        return f"{probe} cannot be inspected ({exc.strerror})"
    if not probe.is_dir():
        return f"{probe} is a file, not a folder"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"{probe} is not writable"
    return None


_location: CacheLocation | None = None
_temporary: list[Path] = []


def remove_temporary() -> None:
    """Delete the temporary kernel folder this process made, if any (see `configure`).

    Registered with `atexit`; the console script, which leaves with `os._exit`, calls it.
    """
    for p in _temporary:
        shutil.rmtree(p, ignore_errors=True)
    _temporary.clear()


def configure() -> CacheLocation:
    """Point numba's cache at dpctl's kernel cache folder (idempotent); return the location.

    Sets ``NUMBA_CACHE_DIR`` (read when numba is imported, and inherited by worker processes)
    and, if numba is already imported, ``numba.config.CACHE_DIR``. Nothing is written unless
    the folder is unusable: then a private temporary folder is made (removed at exit by
    `remove_temporary`) and named in ``DPCTL_KERNEL_TEMP_DIR``, so that worker processes
    share it instead of compiling again.
    """
    global _location
    if _location is not None:
        return _location
    root, source = cache_dir()
    kernel_dir = root / KERNEL_SUBDIR
    problem = _unwritable(kernel_dir)
    if problem is not None:
        inherited = os.environ.get(TEMP_ENV_VAR, "")
        if inherited and Path(inherited).is_dir() and _unwritable(Path(inherited)) is None:
            kernel_dir = Path(inherited)  # a worker of a dpctl process: share its kernel
        else:
            try:
                kernel_dir = Path(tempfile.mkdtemp(prefix="dpctl-kernel-"))
            except OSError as exc:  # nowhere to write: numba falls back to its own locations
                problem += f"; no temporary folder either ({exc.strerror})"
            else:
                _temporary.append(kernel_dir)
                atexit.register(remove_temporary)
                os.environ[TEMP_ENV_VAR] = str(kernel_dir)
    os.environ["NUMBA_CACHE_DIR"] = str(kernel_dir)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = str(kernel_dir)  # type: ignore[attr-defined]
    _location = CacheLocation(root, kernel_dir, source, problem)
    return _location


def location() -> CacheLocation:
    """The location `configure` chose for this process."""
    return configure()


def _is_cache_file(p: Path, folder: Path) -> bool:
    if p.suffix in CACHE_SUFFIXES:
        return p.is_file()
    return (p.parent == folder / NATIVE_SUBDIR and p.name.startswith(NATIVE_PREFIX)
            and p.is_file())


def cache_files(folder: Path) -> list[Path]:
    """The kernel's cache files under `folder`: numba's (``*.nbi``, ``*.nbc``) and the native
    modules (``native/dpctl_kernel_*``); nothing else."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.rglob("*") if _is_cache_file(p, folder))


def cache_size(folder: Path) -> tuple[int, int]:
    """(number of cache files, total bytes) under `folder`."""
    files = cache_files(folder)
    return len(files), sum(p.stat().st_size for p in files)


def clear(folder: Path) -> tuple[int, int]:
    """Delete the kernel's cache files under `folder` and the folders they leave empty.

    Only `cache_files` are removed, so a mistaken ``DPCTL_CACHE_DIR`` cannot
    cost anything else. Returns (files removed, bytes freed).
    """
    files = cache_files(folder)
    freed = 0
    for p in files:
        freed += p.stat().st_size
        p.unlink()
    for d in sorted((d for d in folder.rglob("*") if d.is_dir()), key=lambda d: -len(d.parts)):
        if not any(d.iterdir()):
            d.rmdir()
    return len(files), freed


def format_bytes(n: int) -> str:
    """1536 -> '1.5 KiB'."""
    size = float(n)
    for unit in ("B", "KiB", "MiB"):
        if size < 1024:
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{size:.1f} GiB"


# -- the first call: compile or load, and tell the user ----------------------------------------

def run_with_notice(
    work: Callable[[], object], notice: str, stream: TextIO, done: str = "done in {:.1f} s",
    after_s: float = NOTICE_AFTER_S["unknown"], tty: bool | None = None,
) -> float | None:
    """Run `work` in a worker thread; if it is still running after `after_s`, say `notice`.

    On a terminal the notice is followed by a short spinner line with the elapsed time, which
    `done` (formatted with the seconds taken) replaces when `work` returns; otherwise the
    notice is one plain line. When `work` returns in time nothing is printed. Exceptions of
    `work` are re-raised here.

    Parameters
    ----------
    work : callable
        What to run (without arguments).
    notice : str
        The message, one line.
    stream : text stream
        Where to print.
    done : str
        The closing line on a terminal; ``{}`` receives the seconds taken.
    after_s : float
        How long `work` may take before the notice is shown.
    tty : bool, optional
        Whether `stream` is a terminal (default: ask it).

    Returns
    -------
    float or None
        Seconds `work` took if the notice was shown, else None.
    """
    tty = stream.isatty() if tty is None else tty
    failure: list[BaseException] = []

    def target() -> None:
        try:
            work()
        except BaseException as exc:  # re-raised in the calling thread
            failure.append(exc)

    t0 = time.perf_counter()
    worker = threading.Thread(target=target, name="dpctl-kernel-load", daemon=True)
    worker.start()
    worker.join(after_s)
    shown = worker.is_alive()
    if shown:
        stream.write(notice + "\n")
        stream.flush()
        if tty:
            for frame in itertools.cycle("|/-\\"):
                stream.write(f"\r{frame} {time.perf_counter() - t0:.0f} s\x1b[K")
                stream.flush()
                worker.join(0.1)
                if not worker.is_alive():
                    break
            stream.write("\r" + done.format(time.perf_counter() - t0) + "\x1b[K\n")
            stream.flush()
        worker.join()
    if failure:
        raise failure[0]
    return time.perf_counter() - t0 if shown else None
