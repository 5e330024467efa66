"""Process start-up of the command line and of sweep workers: import numba without its BLAS probe.

When numba first needs its CPU target (the first call of the cached kernel) it imports
`numba.np.arraymath`, which probes for a BLAS by importing `scipy.linalg.cython_blas`; that
import pulls in all of `scipy.linalg` and scipy's array-API layer, about a third of a second, for
nothing: the kernel calls no BLAS routine (no `np.dot`, no `np.linalg`). The probe decides only
one thing, which `np.dot` of two vectors numba compiles (BLAS or a plain loop), so processes that
run nothing but dpctl's kernel import numba with the probe answered "no BLAS". `scipy.linalg`
itself stays importable afterwards, and numba's linear-algebra functions still find it (they
import it again when compiled). Library users who `import dpctl` get numba untouched.
"""

from __future__ import annotations

import sys

_PROBE = "scipy.linalg.cython_blas"


def import_numba_without_blas_probe() -> None:
    """Import numba's array implementations with its BLAS probe answered "no BLAS" (see above).

    A no-op when they are already imported, or when scipy.linalg already is (nothing to save).
    """
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    sys.modules[_PROBE] = None  # type: ignore[assignment]  # `import` of it raises ImportError
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        if _PROBE in sys.modules and sys.modules[_PROBE] is None:
            del sys.modules[_PROBE]
