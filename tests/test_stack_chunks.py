"""The build process's frame-stack chunk cache (`dpctl.stack_chunks`): it removes the page
faults of CPython unmapping and remapping frame chunks, changes no result, and fails soft."""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dpctl import stack_chunks

#: recursion up and down across frame-chunk boundaries, 3,000 times; prints whether the cache
#: was installed, the workload's result and the minor page faults it cost
WORKLOAD = """
import json, resource, sys
from pathlib import Path
from dpctl import stack_chunks
sys.setrecursionlimit(10_000)
def down(n):
    return 0 if n == 0 else 1 + down(n - 1)
installed = stack_chunks.install(Path(sys.argv[1]))
down(3000)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
total = sum(down(800) for _ in range(3000))
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
print(json.dumps({"installed": installed, "total": total, "faults": faults}))
"""


def _workload(tmp_path: Path, cache_on: bool) -> dict:
    env_value = "1" if cache_on else "0"
    out = subprocess.run([sys.executable, "-c", WORKLOAD, str(tmp_path)], check=True,
                         capture_output=True, text=True,
                         env={**os.environ, stack_chunks.ENV_VAR: env_value}).stdout
    return json.loads(out)


@pytest.mark.skipif(not stack_chunks.supported() or stack_chunks._compiler() is None,
                    reason="needs CPython with a GIL on POSIX, and a C compiler")
def test_the_cache_removes_the_page_faults_of_frame_chunks(tmp_path: Path) -> None:
    off = _workload(tmp_path, cache_on=False)
    on = _workload(tmp_path, cache_on=True)
    assert off["installed"] is False and on["installed"] is True
    assert on["total"] == off["total"] == 3000 * 800
    if off["faults"] < 3000:
        pytest.skip(f"this Python ({sys.version.split()[0]}) does not unmap frame chunks on "
                    f"return ({off['faults']} faults without the cache)")
    assert on["faults"] < off["faults"] / 10, (on, off)
    assert not list(tmp_path.iterdir()), "the wrapper's scratch files were left behind"


def _allocator() -> tuple[int | None, int | None]:
    """This process's arena allocator functions, as addresses."""
    current = stack_chunks._Arena()
    ctypes.pythonapi.PyObject_GetArenaAllocator(ctypes.byref(current))
    return current.alloc, current.free


def test_no_compiler_leaves_the_allocator_alone(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stack_chunks, "_library", None)
    monkeypatch.setattr(stack_chunks, "_compiler", lambda: None)
    before = _allocator()
    assert stack_chunks.install(tmp_path) is False
    assert _allocator() == before


def test_a_failing_compiler_leaves_the_allocator_alone(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stack_chunks, "_library", None)
    monkeypatch.setattr(stack_chunks, "_compiler", lambda: ["false"])
    monkeypatch.delenv(stack_chunks.ENV_VAR, raising=False)
    before = _allocator()
    assert stack_chunks.install(tmp_path) is False
    assert _allocator() == before
    assert not list(tmp_path.iterdir())


def test_turned_off_by_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(stack_chunks.ENV_VAR, "0")
    assert stack_chunks.supported() is False
