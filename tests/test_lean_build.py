"""The lean build (`dpctl.lean_build`): what the native build compiles is for linking only (no
Python wrappers, no JIT machine code, nothing in numba's cache), and it can be turned off.

That the module built so gives bit for bit the JIT's results is tested in test_native.py."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli_environment

#: in a child process (the changes last for the whole process): compile one kernel helper,
#: report what its library holds and whether numba cached it
_CHILD = """
import json, sys
from dpctl import lean_build
from dpctl.startup import import_numba_without_blas_probe
import_numba_without_blas_probe()
from numba.core import codegen
from numba.core.runtime import rtsys
from dpctl.core import kernel
original = codegen.JITCodeLibrary.__dict__["_finalize_specific"]
installed = lean_build.install(kernel)
kernel.wrap.compile("float64(float64)")
library = kernel.wrap.overloads[kernel.wrap.signatures[0]].library
names = [f.name for f in library._final_module.functions if not f.is_declaration]
print(json.dumps({
    "installed": installed,
    "numba_untouched": codegen.JITCodeLibrary.__dict__["_finalize_specific"] is original,
    "python_wrapper": any(n.startswith("_ZN7cpython") for n in names),
    "c_wrapper": any(n.startswith("cfunc.") for n in names),
    "wrap_defined": any("4wrapB" in n for n in names),
    "runtime_made": rtsys.library.get_pointer_to_function("nrt_atomic_add") != 0,
}))
"""


def _child(tmp_path: Path, **env: str) -> tuple[dict[str, bool], list[str]]:
    cache_dir = tmp_path / "cache"
    out = subprocess.run([sys.executable, "-c", _CHILD], check=True, capture_output=True,
                         text=True, timeout=300,
                         env=cli_environment(DPCTL_CACHE_DIR=str(cache_dir), **env)).stdout
    cached = sorted(p.name for p in cache_dir.rglob("*") if p.suffix in (".nbi", ".nbc"))
    return json.loads(out.strip().splitlines()[-1]), cached


def test_the_lean_build_compiles_for_linking_only(tmp_path: Path) -> None:
    shown, cached = _child(tmp_path)
    assert shown["installed"] and not shown["numba_untouched"]
    assert shown["wrap_defined"], "the function itself is compiled, for linking"
    assert not shown["python_wrapper"] and not shown["c_wrapper"]
    assert shown["runtime_made"], "numba's runtime must still be machine code"
    assert cached == [], "the lean build wrote to numba's cache"


@pytest.mark.parametrize("value", ["0", " 0 "])
def test_turned_off_it_leaves_numba_alone(tmp_path: Path, value: str) -> None:
    shown, cached = _child(tmp_path, DPCTL_LEAN_BUILD=value)
    assert not shown["installed"] and shown["numba_untouched"]
    assert shown["wrap_defined"] and shown["python_wrapper"] and shown["c_wrapper"]
    assert any(name.startswith("kernel.wrap-") for name in cached), cached
