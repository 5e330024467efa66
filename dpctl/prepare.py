"""What every command does before it simulates: get the kernel ready, and say so if that is slow.

The first run after installing or upgrading builds the kernel (`dpctl.native`; numba's JIT
where that cannot be built), which takes a while; every later run loads it in about a
millisecond. Commands call `prepare_kernel` after validating their input, so a bad file is
reported at once and the notice appears only when a build really happens.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, TextIO

from dpctl import cache, native

#: what the notice says a first build takes: numba's compile plus pycc's C helpers, compiled on
#: the other core meanwhile (13-17 s on a 2-core Zen 3, about twice that on older or busier
#: machines, `benchmarks/bench_build.py`; numba's JIT alone, about 25 s, when the build fails)
COMPILE_ESTIMATE = "15 to 60 s on a 2-core machine"


def load_kernel(batch: bool = False) -> None:
    """Get the kernel ready: load the native module (building it first if needed) or, on the
    JIT, call the entry point once on a two-step scenario so that numba compiles or loads it.

    Parameters
    ----------
    batch : bool
        Prepare `simulate_batch` (sweeps) instead of `simulate_one` (single runs).
    """
    from dpctl.pack import pack
    from dpctl.scenario.models import Scenario
    from dpctl.simulate import simulate, simulate_packed

    native.kernel_module(skip_blas_probe=True)
    s = Scenario.model_validate({
        "name": "warm", "current": {"speed_mps": 0.1, "direction_deg": 0},
        "controller": {"knows_current": True}, "initial": {"x": 1.0, "y": 1.0},
        "simulation": {"duration_s": 0.002, "dt_s": 0.001},
    })
    if batch:
        simulate_packed([pack(s)])
    else:
        simulate(s)


def cache_state(batch: bool = False) -> str:
    """``"warm"`` if the kernel is ready to load (the native module is built, or numba's cache
    index of the JIT entry point exists), ``"cold"`` if a build or compile is certain,
    ``"unknown"`` if this numba does not say where its index is (imports the JIT kernel)."""
    if native.built():
        return "warm"
    if native.will_build():
        return "cold"
    from dpctl.startup import import_numba_without_blas_probe

    import_numba_without_blas_probe()
    from dpctl.core import kernel

    entry: Any = kernel.simulate_batch if batch else kernel.simulate_one
    try:
        index = Path(entry._cache._cache_file._index_path)  # numba internals: guarded
    except AttributeError:
        return "unknown"
    return "warm" if index.is_file() else "cold"


def prepare_kernel(batch: bool = False, stream: TextIO | None = None) -> float | None:
    """What every command calls before it simulates: load or build the kernel, and say so.

    Prints nothing when the kernel is built. When it is not (the first run after installing
    or upgrading), prints on `stream` (default stderr) what is happening, why and roughly for
    how long, with a spinner on a terminal. If the cache folder is unusable, says that too
    (once per process).

    Parameters
    ----------
    batch : bool
        Also prepare `simulate_batch` (sweeps) after `simulate_one`.
    stream : text stream, optional
        Where the messages go (default `sys.stderr`).

    Returns
    -------
    float or None
        The build time in seconds if it built, else None.
    """
    stream = sys.stderr if stream is None else stream
    loc = cache.location()
    if loc.problem is not None and loc.problem not in _warned:
        _warned.add(loc.problem)
        stream.write(f"dpctl: cannot keep the compiled kernel in {loc.root / cache.KERNEL_SUBDIR}"
                     f" ({loc.problem}); compiling into a temporary folder for this process "
                     f"only, so every run compiles again. Set {cache.ENV_VAR} to a writable "
                     "folder to keep it.\n")
    if loc.problem is None:
        notice = (f"dpctl: compiling the simulation kernel, {COMPILE_ESTIMATE}: this happens "
                  f"once after installing or upgrading; it is then kept in {loc.kernel_dir}")
    else:
        notice = (f"dpctl: compiling the simulation kernel, {COMPILE_ESTIMATE} (not kept, "
                  "see above)")
    states = {cache_state(False), cache_state(True) if batch else "warm"}
    state = next(s for s in ("cold", "unknown", "warm") if s in states)

    def work() -> None:
        native.kernel_module(stream, skip_blas_probe=True)
        load_kernel(False)
        if batch:
            load_kernel(True)

    return cache.run_with_notice(work, notice, stream, done="dpctl: compiled the simulation "
                                 "kernel in {:.1f} s", after_s=cache.NOTICE_AFTER_S[state])


_warned: set[str] = set()
