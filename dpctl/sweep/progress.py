"""Progress of a sweep on stderr."""

from __future__ import annotations

import sys
import time
from typing import Any


class Progress:
    """done/total, pass rate, rate and ETA on stderr: one rewritten line on a terminal, a line
    every few seconds otherwise."""

    def __init__(self, name: str, total: int, done: int = 0, passed: int = 0,
                 enabled: bool = True, stream: Any = None):
        self.name, self.total, self.done, self.passed = name, total, done, passed
        self.start_done = done
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.shown = -1
        if enabled:
            self._emit(force=True)

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 and new else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        pr = f"{100 * self.passed / self.done:.1f}%" if self.done else "-"
        pct = 100 * self.done / self.total if self.total else 100.0
        return (f"sweep {self.name}: {self.done}/{self.total} ({pct:.0f}%) | pass {pr} | "
                f"{rate:.1f} scenarios/s | ETA {eta if left else '0 s'}")

    def _emit(self, force: bool = False) -> None:
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + self.line().ljust(79))
        elif force or now - self.last >= 5.0:
            self.stream.write(self.line() + "\n")
        else:
            return
        self.last = now
        self.shown = self.done
        self.stream.flush()

    def update(self, rows: int, passed: int) -> None:
        self.done += rows
        self.passed += passed
        if self.enabled:
            self._emit()

    def close(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line().ljust(79) + "\n")
        elif self.shown != self.done:
            self.stream.write(self.line() + "\n")
        self.stream.flush()
