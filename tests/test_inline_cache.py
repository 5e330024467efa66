"""The build process's inline cache (`dpctl.inline_cache`): numba runs an inlined helper's front
end once instead of once per call site, and compiles to the same results.

The kernel itself is covered by `tests/test_native.py`: the native module is built with the
cache (in the build's child process) and compared bit for bit with the JIT, which this test
process compiles without it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from dpctl import inline_cache

#: a child that compiles helpers inlined at several sites, nested, and prints the results and
#: how often numba's own front end ran for them
CHILD = r"""
import json, math, sys
from dpctl.startup import import_numba_without_blas_probe
import_numba_without_blas_probe()
from dpctl import inline_cache
installed = inline_cache.install() if sys.argv[1] == "on" else False
from numba import njit
from numba.core import inline_closurecall as icc

front_ends = []
orig = icc.InlineWorker.run_untyped_passes
def counting(self, func, enable_ssa=False):
    front_ends.append(func.__name__)
    return orig(self, func, enable_ssa)
# under the cache's wrapper when installed: only the misses reach numba's own front end
if installed:
    import dpctl.inline_cache as c
    icc.InlineWorker.run_untyped_passes = c._kept_front_end(counting)
else:
    icc.InlineWorker.run_untyped_passes = counting

@njit(inline="always")
def inner(a, b):
    c = a * b - math.sin(a)
    if c > 0.0:
        return c / (1.0 + b * b)
    return -c * 0.5

@njit(inline="always")
def middle(a, b):
    total = 0.0
    for k in range(3):
        total += inner(a + k, b) - inner(b, a - k)
    return total + inner(a, a)

@njit
def outer(x, n):
    acc = 0.0
    for i in range(n):
        acc += middle(x + 0.1 * i, x - 0.2 * i) * middle(x, 0.3 * i) + inner(x, 1.0 * i)
    return acc

values = [outer(x, 50) for x in (0.3, -1.7, 2.9, 11.0)]
print(json.dumps({"installed": installed, "values": [v.hex() for v in values],
                  "front_ends": front_ends}))
"""


def _child(mode: str, env: dict[str, str] | None = None) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True,
                         timeout=300, env={**os.environ, **(env or {})}, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_each_helper_front_end_runs_once_and_results_are_bit_identical() -> None:
    off, on = _child("off"), _child("on")
    assert on["installed"] is True, "numba's inliner is not the one dpctl.inline_cache knows"
    assert off["values"] == on["values"]
    # numba: once per call site (inner inside middle, at every site of middle as well)
    assert off["front_ends"].count("middle") == 2
    assert off["front_ends"].count("inner") > 3
    # with the cache: once per helper
    assert sorted(on["front_ends"]) == ["inner", "middle"]


def test_turned_off_by_the_environment() -> None:
    assert _child("on", {inline_cache.ENV_VAR: "0"})["installed"] is False


def test_unknown_numba_source_leaves_numba_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("numba")
    from numba.core import inline_closurecall

    before = (inline_closurecall.InlineWorker.inline_ir,
              inline_closurecall.InlineWorker.run_untyped_passes)
    monkeypatch.setattr(inline_cache, "_EDITS", (
        *inline_cache._EDITS, ("        def copy_ir(other):\n", "")))
    monkeypatch.setattr(inline_cache, "_installed", False)
    assert inline_cache.install() is False
    assert (inline_closurecall.InlineWorker.inline_ir,
            inline_closurecall.InlineWorker.run_untyped_passes) == before
