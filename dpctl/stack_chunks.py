"""Keep CPython's freed frame-stack chunks for reuse, in the process that builds the kernel.

Why: since Python 3.11 an interpreter keeps its frames in 16 KiB chunks that it maps with
``mmap`` when a call goes deeper than the current chunk and unmaps as soon as the call returns.
numba's compiler recurses up and down across such a boundary all the time: a build of the
native kernel made 0.6 to 1.3 million page faults (as many ``mmap``/``munmap`` pairs), 6 to 14 s
of system time on a 2-core machine; with this cache 0.15 million and 1 s
(`benchmarks/bench_build.py` builds with and without it).

How: CPython takes that memory from its arena allocator (``PyObject_SetArenaAllocator``, a
public C API). `install` compiles a ten-line C wrapper around the current allocator that keeps
up to `KEEP` freed blocks of exactly `CHUNK_BYTES` and hands them out again; every other block
goes to the original allocator, so memory mapped before the switch is freed as before. The
allocator is called with the GIL held, so the wrapper needs no lock; builds without a GIL, other
interpreters and machines without a C compiler keep the default. It changes no result: the
kernel compiles to the same machine code.

Only the build's own child process (``python -m dpctl.native``) installs it.
``DPCTL_STACK_CHUNK_CACHE=0`` turns it off (`benchmarks/bench_build.py` compares both).
"""

from __future__ import annotations

import ctypes
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

#: the environment variable that turns the cache off ("0")
ENV_VAR = "DPCTL_STACK_CHUNK_CACHE"
#: CPython's frame-stack chunk size (DATA_STACK_CHUNK_SIZE, 3.11 to 3.13)
CHUNK_BYTES = 16 * 1024
#: freed chunks kept at most (1 MiB)
KEEP = 64

SOURCE = f"""
#include <stddef.h>
typedef struct {{
    void *ctx;
    void *(*alloc)(void *, size_t);
    void (*free)(void *, void *, size_t);
}} Arena;
static Arena orig;
static void *kept[{KEEP}];
static int n_kept;
static void *cached_alloc(void *ctx, size_t size) {{
    (void)ctx;
    if (size == {CHUNK_BYTES} && n_kept > 0) return kept[--n_kept];
    return orig.alloc(orig.ctx, size);
}}
static void cached_free(void *ctx, void *p, size_t size) {{
    (void)ctx;
    if (size == {CHUNK_BYTES} && n_kept < {KEEP}) {{ kept[n_kept++] = p; return; }}
    orig.free(orig.ctx, p, size);
}}
void dpctl_chunk_cache(const Arena *current, Arena *wrapped) {{
    orig = *current;
    wrapped->ctx = NULL;
    wrapped->alloc = cached_alloc;
    wrapped->free = cached_free;
}}
"""


class _Arena(ctypes.Structure):
    _fields_ = [("ctx", ctypes.c_void_p), ("alloc", ctypes.c_void_p), ("free", ctypes.c_void_p)]


_library: ctypes.CDLL | None = None  # kept loaded for the life of the process


def supported() -> bool:
    """CPython with a GIL, on a POSIX system, and not turned off by `ENV_VAR`."""
    return (sys.implementation.name == "cpython" and os.name == "posix"
            and not sysconfig.get_config_var("Py_GIL_DISABLED")
            and os.environ.get(ENV_VAR, "1").strip() != "0")


def _compiler() -> list[str] | None:
    """The C compiler Python was built with (as setuptools would use it), if it is here."""
    cc = shlex.split(sysconfig.get_config_var("CC") or "cc")
    return cc if cc and shutil.which(cc[0]) else None


def install(scratch: Path) -> bool:
    """Wrap this process's arena allocator with the chunk cache; whether it was installed.

    `scratch` is a folder for the wrapper's source and library (removed again). Any failure
    leaves the allocator as it was and returns False: the cache only saves time.
    """
    global _library
    if _library is not None:
        return True
    cc = _compiler() if supported() else None
    if cc is None:
        return False
    with tempfile.TemporaryDirectory(prefix=".chunks-", dir=scratch) as tmp:
        src, lib = Path(tmp) / "chunks.c", Path(tmp) / "chunks.so"
        src.write_text(SOURCE, encoding="utf-8")
        try:
            subprocess.run([*cc, "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)],
                           check=True, capture_output=True, timeout=60)
            library = ctypes.CDLL(str(lib))
            wrap = library.dpctl_chunk_cache
            get, set_ = (ctypes.pythonapi.PyObject_GetArenaAllocator,
                         ctypes.pythonapi.PyObject_SetArenaAllocator)
        except (OSError, AttributeError, subprocess.SubprocessError):
            return False  # no compiler, a failed build, or symbols this Python does not export
    current, wrapped = _Arena(), _Arena()
    get(ctypes.byref(current))
    wrap(ctypes.byref(current), ctypes.byref(wrapped))
    set_(ctypes.byref(wrapped))  # CPython copies the struct
    _library = library
    return True
