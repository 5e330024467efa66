"""Imported once per worker process (or by the forkserver, before it forks workers): loads the
kernel (the native module the parent built, or numba's JIT from its cache), so that no chunk
pays for it.
"""

from __future__ import annotations

from dpctl.prepare import load_kernel

load_kernel(batch=True)
