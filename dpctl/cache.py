"""Where numba keeps the compiled kernel, why dpctl trusts it, and what a command says meanwhile.

The kernel (`dpctl.core.kernel`) is compiled by numba's JIT, ``@njit(cache=True)``, on its
first call; numba saves the machine code in its cache and later processes load it. dpctl keeps
that cache in the user's cache folder, never inside the installed package (which may be
read-only, and whose leftovers would outlive an uninstall):

- Linux and other Unixes: ``$XDG_CACHE_HOME/dpctl`` (default ``~/.cache/dpctl``),
- macOS: ``~/Library/Caches/dpctl``,
- Windows: ``%LOCALAPPDATA%\\dpctl\\Cache``,

or the folder named by ``DPCTL_CACHE_DIR``; the compiled files go into its ``kernel``
subfolder.

How numba is told: through its documented ``NUMBA_CACHE_DIR`` environment variable, which
numba reads when it is imported, and when a function is decorated picks that function's cache
folder from. `configure` (run by ``import dpctl``) sets it **only if the user has not**; a
``NUMBA_CACHE_DIR`` of the user's own is used as it is (dpctl neither checks nor clears it,
and ``dpctl cache`` says so). Setting it is process-wide: any other ``cache=True`` function
decorated later in the same process, or in a child process (which inherits the variable),
is cached in dpctl's kernel folder too (``dpctl cache --clear`` then removes it as well; it
is recompiled when next needed). If numba was imported before dpctl and no compile has run
since, numba does not see the variable and caches the kernel where its own defaults say.

Trust: numba's cache files are pickles, and loading one runs code. dpctl therefore loads
nothing from a kernel folder that another user could have written into: the folder and every
entry in it must belong to the current user and must not be writable by group or others, no
symbolic links (`unsafe`; checked when dpctl is imported and again just before the kernel
is). dpctl creates the folder with mode 0700 and, while numba writes into it (the kernel's
import and first calls), narrows the process's umask so that nothing numba writes is group-
or world-writable (`private_umask`). Where the folder fails the check, or cannot be created
or written, dpctl compiles into a private temporary folder (mode 0700) that is removed when
the process ends, says so once, and its worker processes share that folder
(``DPCTL_KERNEL_TEMP_DIR``) instead of compiling again.

Damage: a cache file that numba cannot read (truncated, overwritten) makes numba raise from
``pickle`` at the kernel's first call; dpctl then removes numba's files (``*.nbi``, ``*.nbc``)
from its own kernel folder, says so, and calls again, so numba recompiles (`first_call`). A
cache that cannot be written (a full disk, a quota) makes numba raise after it has compiled
and registered the function; calling again finds it, so the run goes on and dpctl says once
that it cannot keep the compiled kernel.
"""

from __future__ import annotations

import atexit
import contextlib
import itertools
import os
import shutil
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType
from typing import Any, TextIO

from dpctl.errors import InputError, Problem

#: environment variable that moves dpctl's cache folder
ENV_VAR = "DPCTL_CACHE_DIR"
#: numba's documented variable naming its cache folder
NUMBA_ENV_VAR = "NUMBA_CACHE_DIR"
#: the value dpctl gave NUMBA_CACHE_DIR, so that a child process tells it from the user's
OWN_NUMBA_VAR = "DPCTL_NUMBA_CACHE_DIR"
#: a fallback kernel folder made by a parent dpctl process (which removes it): workers reuse it
TEMP_ENV_VAR = "DPCTL_KERNEL_TEMP_DIR"
#: the message about an unused kernel folder a parent dpctl process gave (not repeated)
SAID_VAR = "DPCTL_KERNEL_FOLDER_SAID"
#: subfolder of the cache folder that holds numba's files (the only one `clear` touches)
KERNEL_SUBDIR = "kernel"
#: numba's cache files: an index per function and the compiled code per signature (numba's
#: "Notes on caching"); deleting them is how numba's documentation clears its cache
CACHE_SUFFIXES = (".nbi", ".nbc")
#: what earlier dpctl versions left in the kernel folder: native modules (and the ``.failed``
#: notes beside them) named with this prefix, in this subfolder, and ``.build-*`` folders of a
#: build that was killed
OLD_NATIVE_SUBDIR = "native"
OLD_NATIVE_PREFIX = "dpctl_kernel_"
OLD_BUILD_PREFIX = ".build-"
#: the kernel's entry points, whose first call in a process goes through `first_call`
ENTRY_POINTS = ("simulate_one", "simulate_batch")
#: at most this many calls while numba cannot save (each adds at least one compiled function)
MAX_ATTEMPTS = 64
#: say that the kernel compiles if its first call has not returned after this long: when no
#: cache index exists (a compile is certain), when it cannot be told (a NUMBA_CACHE_DIR of the
#: user's), and when an index exists (a load; a stale one means a compile)
NOTICE_AFTER_S = {"cold": 0.2, "unknown": 2.0, "warm": 10.0}


@dataclass(frozen=True)
class CacheLocation:
    """The kernel cache dpctl uses in this process.

    Attributes
    ----------
    root : Path
        dpctl's cache folder (``DPCTL_CACHE_DIR`` or the platform's default).
    kernel_dir : Path
        Where numba writes: ``root / "kernel"``, a private temporary folder (see `problem`),
        or the user's ``NUMBA_CACHE_DIR``.
    source : str
        ``"DPCTL_CACHE_DIR"``, ``"default"`` or ``"NUMBA_CACHE_DIR"`` (the user's own).
    problem : str or None
        Why ``root / "kernel"`` is not used (then `kernel_dir` is a temporary folder).
    usable : bool
        False when not even a temporary folder could be made (`kernel_module` then refuses).
    """

    root: Path
    kernel_dir: Path
    source: str
    problem: str | None = None
    usable: bool = True

    @property
    def own(self) -> bool:
        """Whether `kernel_dir` is dpctl's (its kernel folder or its temporary one)."""
        return self.source != NUMBA_ENV_VAR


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


def _foreign(path: Path, st: os.stat_result, uid: int) -> str | None:
    if stat.S_ISLNK(st.st_mode):
        return f"{path} is a symbolic link"
    if st.st_uid != uid:
        return f"{path} belongs to another user (uid {st.st_uid})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"{path} can be written by other users (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def unsafe(folder: Path) -> str | None:
    """Why numba must not load from `folder`, or None (also when it does not exist).

    Unsafe: the folder, or any entry below it, is not the current user's, is writable by
    group or others, or is a symbolic link (numba's cache files are pickles: loading one runs
    code). On Windows (no POSIX owners) nothing is checked.
    """
    getuid = getattr(os, "getuid", None)
    if getuid is None:  # pragma: no cover - Windows
        return None
    uid = getuid()
    try:
        top = folder.stat()
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"{folder} cannot be inspected ({exc.strerror})"
    problem = _foreign(folder, top, uid)
    failures: list[OSError] = []
    for here, dirs, files in os.walk(folder, onerror=failures.append):
        if problem is not None:
            break
        for name in (*dirs, *files):
            path = Path(here, name)
            try:
                problem = _foreign(path, path.lstat(), uid)
            except OSError as exc:
                problem = f"{path} cannot be inspected ({exc.strerror})"
            if problem is not None:
                break
    if problem is None and failures:
        problem = f"{failures[0].filename} cannot be listed ({failures[0].strerror})"
    return problem


@contextlib.contextmanager
def private_umask() -> Iterator[None]:
    """While numba writes its cache: nothing it creates is writable by group or others.

    The umask is the process's: a file another thread creates meanwhile gets the same
    narrowing (group and others' write bits only).
    """
    old = os.umask(0o022)
    os.umask(old | 0o022)
    try:
        yield
    finally:
        os.umask(old)


_location: CacheLocation | None = None
_temporary: list[Path] = []


def remove_temporary() -> None:
    """Delete the temporary kernel folder this process made, if any (see `configure`).

    Registered with `atexit`; the console script, which leaves with `os._exit`, calls it.
    """
    for p in _temporary:
        shutil.rmtree(p, ignore_errors=True)
    _temporary.clear()


def _temporary_folder(loc: CacheLocation) -> CacheLocation:
    """`loc` moved to the private temporary kernel folder: a parent dpctl process's
    (inherited), else a new one (removed at exit, named in ``DPCTL_KERNEL_TEMP_DIR`` for
    worker processes); not `usable` if none can be made."""
    inherited = os.environ.get(TEMP_ENV_VAR, "")
    if inherited and Path(inherited).is_dir() and unsafe(Path(inherited)) is None \
            and _unwritable(Path(inherited)) is None:
        folder = Path(inherited)
    else:
        try:
            folder = Path(tempfile.mkdtemp(prefix="dpctl-kernel-"))  # mode 0700
        except OSError as exc:
            return replace(loc, problem=f"{loc.problem}; no temporary folder either "
                           f"({exc.strerror})", usable=False)
        _temporary.append(folder)
        atexit.register(remove_temporary)
        os.environ[TEMP_ENV_VAR] = str(folder)
    os.environ[NUMBA_ENV_VAR] = os.environ[OWN_NUMBA_VAR] = str(folder)
    return replace(loc, kernel_dir=folder)


def configure() -> CacheLocation:
    """Choose the kernel's cache folder for this process (idempotent) and point numba at it.

    Reads nothing but the folder's metadata and writes nothing, unless the folder is unusable
    (see the module's docstring): then a private temporary folder is made.
    """
    global _location
    if _location is not None:
        return _location
    root, source = cache_dir()
    users = os.environ.get(NUMBA_ENV_VAR, "")
    if users.strip() and users != os.environ.get(OWN_NUMBA_VAR):
        _location = CacheLocation(root, Path(users), NUMBA_ENV_VAR)
        return _location
    kernel_dir = root / KERNEL_SUBDIR
    problem = _unwritable(kernel_dir) or unsafe(kernel_dir)
    _location = CacheLocation(root, kernel_dir, source, problem)
    if problem is None:
        os.environ[NUMBA_ENV_VAR] = os.environ[OWN_NUMBA_VAR] = str(kernel_dir)
    else:
        _location = _temporary_folder(_location)
    return _location


def location() -> CacheLocation:
    """The location `configure` chose for this process."""
    return configure()


def _make_kernel_folder(loc: CacheLocation) -> CacheLocation:
    """Create dpctl's kernel folder (mode 0700) and check it once more, just before numba
    reads it: it may have appeared since `configure` (e.g. made by someone else)."""
    if not loc.own or loc.problem is not None:
        return loc
    try:
        with private_umask():
            loc.kernel_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        problem = unsafe(loc.kernel_dir)
    except OSError as exc:
        problem = f"{loc.kernel_dir} cannot be created ({exc.strerror})"
    return loc if problem is None else _temporary_folder(replace(loc, problem=problem))


_said: set[str] = set()


def say_once(message: str) -> None:
    """Print `message` on stderr, once per process."""
    if message not in _said:
        _said.add(message)
        sys.stderr.write(message + "\n")
        sys.stderr.flush()


def problem_message(loc: CacheLocation) -> str | None:
    """What to say when the kernel folder is not used (None when it is)."""
    if loc.problem is None:
        return None
    return (f"dpctl: cannot keep the compiled kernel in {loc.root / KERNEL_SUBDIR} "
            f"({loc.problem}); compiling into a private temporary folder for this process "
            f"only, so every run compiles again. Set {ENV_VAR} to a folder of your own to "
            "keep it.")


class EntryPoints:
    """The kernel's entry points; each one's first call in the process goes through
    `first_call`, later calls straight to numba's dispatcher."""

    def __init__(self, module: ModuleType) -> None:
        self._module = module

    def __getattr__(self, name: str) -> Any:
        entry = getattr(self._module, name)
        if name not in ENTRY_POINTS:
            return entry

        def first(*args: Any) -> Any:
            result = first_call(entry, args)
            self.__dict__[name] = entry
            return result

        return first


_kernel: EntryPoints | None = None
_kernel_lock = threading.Lock()


def kernel_module() -> EntryPoints:
    """The kernel's entry points (``simulate_one``, ``simulate_batch``) for this process.

    The first call makes sure of the cache folder (see the module's docstring), says once if
    it is not used, and imports `dpctl.core.kernel`, whose decoration is when numba picks the
    folder.
    """
    global _kernel, _location
    if _kernel is not None:
        return _kernel
    with _kernel_lock:
        if _kernel is None:
            _location = _make_kernel_folder(configure())
            if not _location.usable:
                raise InputError([Problem.usage(ENV_VAR, f"is needed: there is no private "
                                                f"folder to compile the kernel in "
                                                f"({_location.problem})")])
            message = problem_message(_location)
            if message is not None and os.environ.get(SAID_VAR) != message:
                os.environ[SAID_VAR] = message  # worker processes do not repeat it
                say_once(message)
            with private_umask():
                from dpctl.core import kernel
            _kernel = EntryPoints(kernel)
    return _kernel


def _os_error(exc: BaseException | None) -> OSError | None:
    """The OSError in `exc`'s chain of causes, if any."""
    seen = 0
    while exc is not None and seen < 20:
        if isinstance(exc, OSError):
            return exc
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return None


def _clear_unreadable(exc: BaseException) -> None:
    """numba could not read the kernel's cache: remove dpctl's cache files, say so."""
    loc = location()
    what = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
    if not loc.own:
        raise InputError([Problem.usage(
            NUMBA_ENV_VAR, f"({loc.kernel_dir}, set in the environment): numba's cache there "
            f"cannot be read ({what}); delete its *.nbi and *.nbc files, or unset "
            f"{NUMBA_ENV_VAR} to use dpctl's own cache")]) from exc
    files = [p for p in loc.kernel_dir.rglob("*") if p.suffix in CACHE_SUFFIXES]
    for p in files:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    say_once(f"dpctl: the kernel cache in {loc.kernel_dir} could not be read ({what}); "
             f"removed its {len(files)} file(s) and compiling the kernel again")


def first_call(entry: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    """Call a kernel entry point for the first time in this process, surviving its cache.

    numba compiles or loads the entry point now. A cache file numba cannot read (it raises
    from ``pickle``, or the same OSError twice) is removed with the rest of dpctl's kernel
    cache and the call made again, once. A cache numba cannot write (it raises OSError after
    it has compiled and registered the function) is said once, and the call made again.
    Anything else, or the same failure after the cache was removed, is raised.
    """
    cleared = False
    previous: tuple[Any, ...] | None = None
    for _ in range(MAX_ATTEMPTS):
        try:
            with private_umask():
                return entry(*args)
        except InputError:
            raise
        except Exception as exc:
            error = _os_error(exc)
            key = None if error is None else (error.errno, error.filename)
            if error is not None and key != previous:
                previous = key
                say_once(f"dpctl: cannot keep the compiled kernel ({error.strerror or error}"
                         f"{': ' + str(error.filename) if error.filename else ''}); it is used "
                         "in this process, and the next one compiles it again")
                continue
            if cleared:
                raise
            _clear_unreadable(exc)
            cleared, previous = True, None
    raise RuntimeError(f"the kernel could not be compiled in {MAX_ATTEMPTS} attempts")


# -- dpctl cache ---------------------------------------------------------------------------------

def _old_layout(folder: Path) -> tuple[list[Path], list[Path]]:
    """(files, .build-* folders) earlier dpctl versions left in the kernel `folder`."""
    native = folder / OLD_NATIVE_SUBDIR
    if not native.is_dir():
        return [], []
    files = [p for p in native.iterdir() if p.name.startswith(OLD_NATIVE_PREFIX) and p.is_file()]
    builds = [p for p in native.iterdir() if p.name.startswith(OLD_BUILD_PREFIX) and p.is_dir()
              and not p.is_symlink()]
    return files, builds


def cache_files(folder: Path) -> list[Path]:
    """The kernel's cache files under `folder`: numba's (``*.nbi``, ``*.nbc``), and what
    earlier versions left (``native/dpctl_kernel_*`` modules and notes, every file in a
    ``native/.build-*`` folder); nothing else."""
    if not folder.is_dir():
        return []
    numba = [p for p in folder.rglob("*") if p.suffix in CACHE_SUFFIXES and p.is_file()]
    old, builds = _old_layout(folder)
    built = [p for b in builds for p in b.rglob("*") if p.is_file() and not p.is_symlink()]
    return sorted({*numba, *old, *built})


def clear(folder: Path) -> tuple[int, int]:
    """Delete the kernel's cache files under `folder` and the folders they leave empty.

    Only `cache_files` are removed (with the ``.build-*`` folders holding them), so a
    mistaken ``DPCTL_CACHE_DIR`` cannot cost anything else. Returns (files removed, bytes
    freed).
    """
    files = cache_files(folder)
    freed = 0
    for p in files:
        freed += p.lstat().st_size
        p.unlink()
    for build in _old_layout(folder)[1]:
        shutil.rmtree(build, ignore_errors=True)
    for d in sorted((d for d in folder.rglob("*") if d.is_dir()), key=lambda d: -len(d.parts)):
        if not any(d.iterdir()):
            d.rmdir()
    return len(files), freed


def clear_cache() -> tuple[int, int]:
    """``dpctl cache --clear``: empty dpctl's kernel folder (never a NUMBA_CACHE_DIR of the
    user's); (files removed, bytes freed)."""
    return clear(location().root / KERNEL_SUBDIR)


def describe(sizes: bool = True) -> list[str]:
    """What ``dpctl cache`` prints: where the kernel is cached and why; with `sizes`, how
    much it holds and whether the kernel is compiled."""
    loc = location()
    folder = loc.root / KERNEL_SUBDIR
    origin = ("from $DPCTL_CACHE_DIR" if loc.source == ENV_VAR
              else "the default; set DPCTL_CACHE_DIR to move it")
    lines = [f"kernel cache: {folder}  ({origin})"]
    if not loc.own:
        lines.append(f"  not used: numba caches in {loc.kernel_dir}, the NUMBA_CACHE_DIR you "
                     "set (used as it is: dpctl neither checks nor clears it)")
    elif loc.problem is not None:
        lines.append(f"  not usable: {loc.problem}; runs compile into a temporary folder")
    if sizes:
        files = cache_files(folder)
        size = sum(p.lstat().st_size for p in files)
        lines.append(f"size: {format_bytes(size)} in {len(files)} file(s)" if files else "empty")
        if not loc.own:
            lines.append(f"kernel: numba's JIT, cached in {loc.kernel_dir}")
        elif loc.problem is None and any(p.suffix == ".nbi" for p in files):
            lines.append("kernel: compiled (numba's JIT cache, loaded by every run)")
        else:
            lines.append("kernel: not compiled yet (the next run compiles it)")
    return lines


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
    `done` (formatted with the seconds taken) replaces when `work` returns; otherwise `done`
    is a second plain line. When `work` returns in time nothing is printed. Exceptions of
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
    t0 = time.perf_counter()
    job = Background("dpctl-kernel-load", work)
    shown = not job.wait(after_s)
    if shown:
        stream.write(notice + "\n")
        stream.flush()
        if tty:
            for frame in itertools.cycle("|/-\\"):
                stream.write(f"\r{frame} {time.perf_counter() - t0:.0f} s\x1b[K")
                stream.flush()
                if job.wait(0.1):
                    break
            stream.write("\r" + done.format(time.perf_counter() - t0) + "\x1b[K\n")
        else:
            job.wait()
            stream.write(done.format(time.perf_counter() - t0) + "\n")
        stream.flush()
    job.result()
    return time.perf_counter() - t0 if shown else None


class Background:
    """``fn(*args)`` running in a daemon thread: `wait` for it, then `result` gives its value
    or raises its exception in the caller's thread."""

    def __init__(self, name: str, fn: Callable[..., Any], *args: Any) -> None:
        self._box: dict[str, Any] = {}
        self._thread = threading.Thread(target=self._run, args=(fn, args), name=name,
                                        daemon=True)
        self._thread.start()

    def _run(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        try:
            self._box["value"] = fn(*args)
        except BaseException as exc:  # re-raised by `result`, in the caller's thread
            self._box["error"] = exc

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait at most `timeout_s` (None: until it returns); True when it has returned."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def result(self) -> Any:
        """What ``fn`` returned (it must have returned: `wait`); its exception, raised."""
        if "error" in self._box:
            raise self._box["error"]
        return self._box["value"]
