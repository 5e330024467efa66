"""Imported once per worker process (or by the forkserver, before it forks workers): loads the
kernel (the native module the parent built, or numba's JIT from its cache), so that no chunk
pays for it.

In a process's main thread (the forkserver, a pool worker) Ctrl-C is ignored first: it reaches
the whole process group, and the sweep's parent stops the pool itself. A forkserver interrupted
while it loads the kernel would print a traceback, and the workers it forks keep its handler.
"""

from __future__ import annotations

import signal
import threading

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.SIG_IGN)

from dpctl.prepare import load_kernel  # noqa: E402  (after the handler: this import takes ~1 s)

load_kernel(batch=True)
