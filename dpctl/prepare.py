"""What every command does before it simulates: get the kernel ready, and say so if that is slow.

The first run after installing or upgrading compiles the kernel (numba's JIT, both entry
points), which takes a while; every later run loads it from numba's cache (`dpctl.cache`) in
under a second. Commands call `prepare_kernel` after validating their input, so a bad file is
reported at once and the notice appears only when a compile really happens.
"""

from __future__ import annotations

import sys
from typing import TextIO

from dpctl import cache

#: what the notice says a first compile takes: numba compiling the kernel is 14-18 s of CPU
#: time for one or both entry points on a 2-core Zen 3 (`dpctl run` and `dpctl sweep` from an
#: empty cache, 2026-12-22); 26 s of wall time with the machine shared, 53-66 s with it
#: overloaded (load average 15)
COMPILE_ESTIMATE = "about 20 s, up to a minute on a busy 2-core machine"


def load_kernel(batch: bool = False) -> None:
    """Get the kernel ready: call the entry point once on a two-step scenario, so that numba
    compiles or loads it.

    Parameters
    ----------
    batch : bool
        Prepare `simulate_batch` (sweeps) instead of `simulate_one` (single runs).
    """
    from dpctl.pack import pack
    from dpctl.scenario.models import Scenario
    from dpctl.simulate import simulate, simulate_packed

    s = Scenario.model_validate({
        "name": "warm", "current": {"speed_mps": 0.1, "direction_deg": 0},
        "controller": {"knows_current": True}, "initial": {"x": 1.0, "y": 1.0},
        "simulation": {"duration_s": 0.002, "dt_s": 0.001},
    })
    if batch:
        simulate_packed([pack(s)])
    else:
        simulate(s)


def cache_state() -> str:
    """``"cold"`` if the kernel folder holds no numba index at all (a compile is certain),
    ``"warm"`` if it holds one (most likely a load), ``"unknown"`` for a NUMBA_CACHE_DIR of
    the user's (shared with other code)."""
    loc = cache.location()
    if not loc.own:
        return "unknown"
    folder = loc.kernel_dir
    return "warm" if folder.is_dir() and any(folder.rglob("*.nbi")) else "cold"


def prepare_kernel(batch: bool = False, stream: TextIO | None = None) -> float | None:
    """What every command calls before it simulates: load or compile the kernel, and say so.

    Prints nothing when the kernel is cached. When it is not (the first run after installing
    or upgrading), prints on `stream` (default stderr) what is happening, why and roughly for
    how long, with a spinner and the seconds on a terminal. If the cache folder is not used,
    `dpctl.cache.kernel_module` says why (once per process).

    Parameters
    ----------
    batch : bool
        Also prepare `simulate_batch` (sweeps) after `simulate_one`.
    stream : text stream, optional
        Where the notice goes (default `sys.stderr`).

    Returns
    -------
    float or None
        The compile time in seconds if the notice was shown, else None.
    """
    stream = sys.stderr if stream is None else stream
    cache.kernel_module()
    loc = cache.location()
    if loc.problem is None:
        notice = (f"dpctl: compiling the simulation kernel, {COMPILE_ESTIMATE}: this happens "
                  f"once after installing or upgrading; it is then kept in {loc.kernel_dir}")
    else:
        notice = (f"dpctl: compiling the simulation kernel, {COMPILE_ESTIMATE} (not kept, "
                  "see above)")

    def work() -> None:
        load_kernel(False)
        if batch:
            load_kernel(True)

    return cache.run_with_notice(work, notice, stream, done="dpctl: compiled the simulation "
                                 "kernel in {:.1f} s", after_s=cache.NOTICE_AFTER_S[cache_state()])
