"""The kernel as a native extension module, built once from the same source by numba's pycc.

Why: with numba's JIT cache every process still pays about a second before its first step
(importing numba, then loading and linking the cached code), several times what a single run
simulates. The same kernel compiled ahead of time into a plain CPython extension module loads
in about a millisecond and needs no numba at run time; runs, sweep workers and searches all
call it.

It is the same source (`dpctl.core.kernel`) compiled by the same numba with the kernel's own
options (numpy's error model, no fast-math, the GIL released), so its results are bit for bit
the JIT's: the tests compare the two on every golden scenario.

The module is built on first use, in a separate process (``python -m dpctl.native``), into
the ``native`` subfolder of the kernel cache (`dpctl.cache`). Its name carries a hash of the
kernel's source, the numba, numpy and Python versions and the CPU, so an upgrade or an edit
builds a new one and a stale one is never loaded. Building needs setuptools and a C compiler;
where it fails, dpctl says why once, remembers it (a ``.failed`` file beside), and uses
numba's JIT. ``DPCTL_KERNEL`` chooses: ``auto`` (default), ``jit`` (never build or load the
module) or ``native`` (fail if it cannot be built).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any, NamedTuple, TextIO

from dpctl import cache

#: environment variable choosing the kernel: "auto", "jit" or "native"
ENV_VAR = "DPCTL_KERNEL"
CHOICES = ("auto", "jit", "native")
#: subfolder of the kernel cache folder holding the built modules, and their names' prefix
SUBDIR = cache.NATIVE_SUBDIR
PREFIX = cache.NATIVE_PREFIX
#: the kernel's entry points and their exact argument types (C-contiguous float64 arrays,
#: int64 offsets); `simulate.py` passes exactly these
EXPORTS = {
    "simulate_one": "UniTuple(i8, 2)(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], "
                    "f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1])",
    "simulate_batch": "void(f8[:, ::1], f8[:, ::1], f8[:, ::1], i8[::1], f8[::1], f8[::1], "
                      "f8[::1], f8[:, ::1], i8[::1], f8[:, ::1], i8, f8[:, ::1])",
}
#: a build that takes longer than this is abandoned (it normally takes 15-40 s)
BUILD_TIMEOUT_S = 900.0
#: the files (under the dpctl package) the built module's code comes from: the kernel's source,
#: this file, which says how it is built, and what the build skips of numba's JIT work
SOURCES = ("core/kernel.py", "core/layout.py", "native.py", "lean_build.py")


class NativeBuildError(RuntimeError):
    """The native module could not be built (the message says why)."""


def choice() -> str:
    """``DPCTL_KERNEL`` (``auto`` when unset or unknown)."""
    value = os.environ.get(ENV_VAR, "auto").strip().lower()
    return value if value in CHOICES else "auto"


def _cpu_identity() -> str:
    """What tells this CPU's instruction set apart (the module is built for the host CPU)."""
    parts = [sys.platform, platform.machine()]  # (platform.processor() spawns `uname -p`)
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("model name", "flags", "Features", "CPU part")):
                    parts.append(line.strip())
                elif not line.strip() and len(parts) > 2:
                    break  # the first processor's block is enough
    except OSError:
        pass
    return "\n".join(parts)


def _versions() -> str:
    """numba's and numpy's versions, read without importing numba."""
    from importlib import metadata

    import numpy as np

    try:
        numba_version = metadata.version("numba")
    except metadata.PackageNotFoundError:  # pragma: no cover - numba is a dependency
        numba_version = "none"
    return f"numba {numba_version}; numpy {np.__version__}; {sys.version}"


def module_name() -> str:
    """The built module's name: `PREFIX` + a hash of everything its machine code depends on."""
    h = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (package / name).read_bytes() + b"\0")
    for part in (_versions(), sys.implementation.cache_tag or "", _cpu_identity()):
        h.update(part.encode() + b"\0")
    return PREFIX + h.hexdigest()[:24]


def module_path(folder: Path, name: str) -> Path:
    """Where the module `name` lives under the kernel cache `folder`."""
    return folder / SUBDIR / (name + importlib.machinery.EXTENSION_SUFFIXES[0])


def failure_path(folder: Path, name: str) -> Path:
    """The file that remembers why building `name` failed."""
    return folder / SUBDIR / (name + ".failed")


def load(path: Path, name: str) -> ModuleType:
    """Import the built module at `path`."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - an extension path always has one
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_children: list[subprocess.Popen[bytes]] = []


def stop_builds() -> None:
    """Kill a build this process started and has not finished (called at exit)."""
    for p in _children:
        if p.poll() is None:
            p.kill()
    _children.clear()


def build(folder: Path, name: str, timeout_s: float = BUILD_TIMEOUT_S) -> Path:
    """Build the module `name` into `folder/native` in a child process; return its path.

    The child writes into a temporary folder beside and renames the finished file into
    place, so a reader never sees half a module and two builds at once do no harm.

    Raises
    ------
    NativeBuildError
        With the build's own last lines of output.
    """
    target = module_path(folder, name)
    target.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(folder))
    cmd = [sys.executable, "-m", "dpctl.native", str(target.parent), name]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=env)
    _children.append(proc)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise NativeBuildError(f"the build took over {timeout_s:.0f} s") from None
    finally:
        if proc in _children:
            _children.remove(proc)
    if proc.returncode != 0 or not target.is_file():
        lines = out.decode(errors="replace").strip().splitlines()
        raise NativeBuildError(lines[-1] if lines else f"the build exited {proc.returncode}")
    return target


def _kernel_flags() -> Any:
    """pycc compiles the entry points with default flags; these are the kernel's own
    (``@njit(error_model="numpy", nogil=True)``)."""
    from numba.core.compiler import Flags

    class KernelFlags(Flags):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            flags: Any = self
            flags.error_model = "numpy"
            flags.release_gil = True

    return KernelFlags


def _entry_points() -> dict[str, Any]:
    """Thin entry points that call the kernel's jitted functions.

    pycc compiles an exported function's own body itself; through these wrappers the kernel's
    body is compiled once, by its own dispatchers (for linking only: `dpctl.lean_build`), and
    linked into the module.
    """
    from dpctl.core import kernel

    def simulate_one(P, C, S, cur_t, cur_v, cur_b, y0, noise, samples, events, hbuf,  # noqa: ANN001
                     metrics):
        return kernel.simulate_one(P, C, S, cur_t, cur_v, cur_b, y0, noise, samples, events,
                                   hbuf, metrics)

    def simulate_batch(P, C, S, cur_offsets, cur_t, cur_v, cur_b, Y0, noise_offsets,  # noqa: ANN001
                       noise, hbuf_len, metrics):
        kernel.simulate_batch(P, C, S, cur_offsets, cur_t, cur_v, cur_b, Y0, noise_offsets,
                              noise, hbuf_len, metrics)

    return {"simulate_one": simulate_one, "simulate_batch": simulate_batch}


def _compile_and_link(cc: Any, build_dir: str) -> None:
    """What ``CC.compile`` does, with the C helpers compiled by the C compiler on the other
    core while numba compiles the kernel (about a third less wall time on 2 cores)."""
    from concurrent.futures import ThreadPoolExecutor

    cc._toolchain.verbose = False
    with ThreadPoolExecutor(1) as pool:
        helpers = pool.submit(cc._compile_mixins, build_dir)
        objects, dll_exports = cc._compile_object_files(build_dir)
        objects += helpers.result()
    tools = cc._toolchain
    tools.link_shared(os.path.join(cc.output_dir, cc.output_file), objects,
                      tools.get_python_libraries(), tools.get_python_library_dirs(),
                      export_symbols=dll_exports, extra_ldflags=cc._get_extra_ldflags())


def _compile(out_dir: Path, name: str) -> None:
    """The child's work: compile the kernel's entry points into `out_dir/name*.so`."""
    from dpctl import stack_chunks

    with tempfile.TemporaryDirectory(prefix=".build-", dir=out_dir) as tmp:
        stack_chunks.install(Path(tmp))  # less system time; see its module
        # pycc's toolchain probes the compiler in temporary folders it never removes: make
        # them here, so that they go with this one (this is the build's own process)
        tempfile.tempdir = tmp
        os.environ["TMPDIR"] = tmp
        cc = _pycc(name)
        cc.output_dir = tmp
        build_dir = os.path.join(tmp, "objects")
        os.mkdir(build_dir)
        try:
            _compile_and_link(cc, build_dir)
        except AttributeError:  # pycc's internals moved: its own, serial build
            cc.compile()
        os.replace(Path(tmp) / cc.output_file,
                   out_dir / (name + importlib.machinery.EXTENSION_SUFFIXES[0]))


def _pycc(name: str) -> Any:
    """pycc's compiler object for module `name`, with the kernel's flags and entry points."""
    from dpctl import lean_build
    from dpctl.core import kernel
    from dpctl.startup import import_numba_without_blas_probe

    import_numba_without_blas_probe()
    lean_build.install(kernel)  # less compile time; see its module
    import numba.pycc.compiler as pycc_compiler
    from numba.pycc import CC

    setattr(pycc_compiler, "Flags", _kernel_flags())  # noqa: B010  (pycc reads its global)
    entry_points = _entry_points()
    cc = CC(name)
    cc.target_cpu = "host"
    for symbol, signature in EXPORTS.items():
        cc.export(symbol, signature)(entry_points[symbol])
    return cc


# -- which kernel this process calls ------------------------------------------------------------

_selected: Any = None


def selected() -> Any | None:
    """The module `kernel_module` chose in this process (None before its first call)."""
    return _selected


class NativeFiles(NamedTuple):
    """This installation's native module in this process's kernel cache."""

    folder: Path  # the kernel cache folder
    name: str  # the module's name
    module: Path  # the built module
    failure: Path  # the note of a failed build


def files() -> NativeFiles:
    """Where this installation's native module and its failure note are (or would be)."""
    folder, name = cache.location().kernel_dir, module_name()
    return NativeFiles(folder, name, module_path(folder, name), failure_path(folder, name))


def built() -> bool:
    """Whether the native module for this installation is built (and will be used)."""
    return choice() != "jit" and files().module.is_file()


def status() -> str:
    """Which kernel the next run uses, and why if not the native module (`dpctl cache`)."""
    f = files()
    if choice() == "jit":
        return f"numba's JIT ({ENV_VAR}=jit)"
    if f.module.is_file():
        return f"native module {f.module.name}"
    if f.failure.is_file() and choice() != "native":
        reason = f.failure.read_text(encoding="utf-8", errors="replace").strip()[:300]
        return f"numba's JIT; the native module could not be built: {reason} (--clear tries again)"
    return "the native module is built by the next run"


def will_build() -> bool:
    """Whether the next `kernel_module` call builds the native module (a slow first call)."""
    if choice() == "jit":
        return False
    f = files()
    remembered = f.failure.is_file() and choice() != "native"
    return not f.module.is_file() and not remembered


def kernel_module(stream: TextIO | None = None, skip_blas_probe: bool = False) -> Any:
    """The kernel's entry points (``simulate_one``, ``simulate_batch``) for this process.

    The native module if it is built or can be built now (see the module's docstring), else
    numba's JIT-compiled `dpctl.core.kernel`. Chosen once per process.

    Parameters
    ----------
    stream : text stream, optional
        Where to say that the native module could not be built (default stderr).
    skip_blas_probe : bool
        Import numba without its BLAS probe if the JIT is used (`dpctl.startup`); what the
        command line and sweep workers ask for.
    """
    global _selected
    if _selected is None:
        module: Any = None if choice() == "jit" else _native(stream or sys.stderr)
        if module is None:
            if skip_blas_probe:
                from dpctl.startup import import_numba_without_blas_probe

                import_numba_without_blas_probe()
            from dpctl.core import kernel

            module = kernel
        _selected = module
    return _selected


def _remember_failure(path: Path, reason: str) -> None:
    with contextlib.suppress(OSError):  # then the next process tries again
        path.write_text(reason + "\n", encoding="utf-8")


def _native(stream: TextIO) -> ModuleType | None:
    """Load (building first if needed) the native module; None where that fails."""
    folder, name, path, failure = files()
    strict = choice() == "native"
    if not path.is_file():
        if failure.is_file() and not strict:
            return None  # said when it failed; `dpctl cache` shows why
        try:
            build(folder, name)
        except (NativeBuildError, OSError) as exc:
            if strict:
                raise NativeBuildError(f"{ENV_VAR}=native, but the native kernel could not "
                                       f"be built: {exc}") from exc
            _remember_failure(failure, str(exc))
            stream.write(f"dpctl: could not build the native kernel ({exc}); using numba's "
                         "JIT instead: the same results at about the same speed, but each "
                         "process starts about a second later. "
                         "`dpctl cache --clear` tries again.\n")
            return None
    try:
        return load(path, name)
    except ImportError as exc:
        if strict:
            raise
        _remember_failure(failure, f"built, but cannot be imported: {exc}")
        stream.write(f"dpctl: cannot import the native kernel {path} ({exc}); using numba's "
                     "JIT instead.\n")
        return None


def main(argv: list[str]) -> int:
    """``python -m dpctl.native OUT_DIR NAME``: build one module (what `build` runs)."""
    if len(argv) != 2:
        print("usage: python -m dpctl.native OUT_DIR NAME", file=sys.stderr)
        return 2
    try:
        _compile(Path(argv[0]), argv[1])
    except Exception as exc:  # the parent shows the last line, and falls back to the JIT
        print(f"{type(exc).__name__}: {exc}".replace("\n", " ")[:400])
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
