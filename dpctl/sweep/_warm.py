"""Imported once per worker (or by the forkserver): loads the kernel so that no chunk pays for
it. In the main thread Ctrl-C is ignored first: it reaches the whole process group and the
parent stops the pool itself (the forkserver's workers keep its handler)."""

from __future__ import annotations

import signal
import threading

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.SIG_IGN)

from dpctl.prepare import load_kernel  # noqa: E402  (after the handler: this import takes ~1 s)

load_kernel(batch=True)
