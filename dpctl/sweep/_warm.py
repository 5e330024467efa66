"""Imported once per worker process (or by the forkserver, before it forks workers): loads the
compiled kernel from numba's cache, so that no chunk pays for it.
"""

from __future__ import annotations

from dpctl.startup import import_numba_without_blas_probe

import_numba_without_blas_probe()

from dpctl.cache import load_kernel  # noqa: E402  (numba must be imported the way above first)

load_kernel(batch=True)
