"""Imported once per worker process (or by the forkserver, before it forks workers): loads the
compiled kernel from numba's cache by running a two-step scenario, so that no chunk pays for it.
"""

from __future__ import annotations

from dpctl.cache import load_kernel

load_kernel(batch=True)
