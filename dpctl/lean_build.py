"""Skip the JIT's by-products that the native module never uses, in the process that builds it.

Why: pycc compiles the kernel's entry points by calling the kernel's own numba dispatchers, and
each dispatcher compiles as if for the JIT: besides its LLVM IR (which the native module links
and optimises), it makes a CPython wrapper and a C-callable wrapper so that Python could call
it, turns its whole linked module into machine code for this process, and writes all of that to
numba's cache. None of it reaches the module: its entry points are pycc's, its machine code is
emitted once, from the linked module, by pycc. About 40 % of the build's time went there
(`benchmarks/bench_build.py` builds with and without this).

`install`, for the rest of the process:

- compiles the kernel's dispatchers without the CPython and C-callable wrappers
  (numba's ``no_cpython_wrapper`` and ``no_cfunc_wrapper`` options);
- leaves a JIT library's machine code unmade (``JITCodeLibrary._finalize_specific``, which
  emits it, does nothing; asking such a library for a function's address gives 0, and a
  function's environment, which numba writes into the machine code's memory, is not written),
  while its LLVM module is optimised and linked as before. numba's runtime, which this process
  may run, is compiled first, as usual;
- neither saves to nor loads from numba's cache: what it holds is that machine code, and a
  function loaded from it runs set-up code at addresses that are not made here.

The IR that pycc links is the same, so the module's code is the same (the tests compare every
result bit for bit with the JIT's). Only the build's own child process
(``python -m dpctl.native``) installs it, and only where numba has the methods it replaces;
``DPCTL_LEAN_BUILD=0`` turns it off. Whoever uses the JIT (the fallback where the module cannot
be built, ``DPCTL_KERNEL=jit``) compiles and caches it on first use.
"""

from __future__ import annotations

import os
from typing import Any

#: the environment variable that turns the shortcut off ("0")
ENV_VAR = "DPCTL_LEAN_BUILD"


def enabled() -> bool:
    """Whether `install` should change numba (``DPCTL_LEAN_BUILD`` is not "0")."""
    return os.environ.get(ENV_VAR, "1").strip() != "0"


def install(kernel: Any, prepared: tuple[str, ...] = ("simulate_one",)) -> bool:
    """Compile `kernel`'s dispatchers for linking only, for the rest of this process.

    Parameters
    ----------
    kernel : module
        The module whose numba dispatchers to compile without wrappers.
    prepared : tuple of str
        The functions whose module is still made into machine code, as before: LLVM's code
        generation prepares the module in place (it rewrites loops and addressing for the
        target), and the native module links that prepared code. The kernel's main loop, in
        ``simulate_one``, is 4 % faster so (`benchmarks/bench_kernel_ab.py`); the rest makes
        no difference.

    Returns
    -------
    bool
        True if installed; False (numba untouched) when turned off or when this numba lacks one
        of the methods replaced.
    """
    if not enabled():
        return False
    from numba.core import caching, codegen
    from numba.core.registry import CPUDispatcher, cpu_target

    replacements = _replacements(codegen, caching, prepared)
    if not all(callable(getattr(owner, name, None)) for owner, name, _ in replacements):
        return False
    # numba's runtime (its allocator's atomic operations, compiled on first use) is machine
    # code this process may run: make it now, before machine code stops being made
    cpu_target.target_context.refresh()
    for owner, name, function in replacements:
        setattr(owner, name, function)
    for value in vars(kernel).values():
        if isinstance(value, CPUDispatcher):
            value.targetoptions["no_cpython_wrapper"] = True
            value.targetoptions["no_cfunc_wrapper"] = True
    return True


def _replacements(codegen: Any, caching: Any, prepared: tuple[str, ...]
                  ) -> list[tuple[Any, str, Any]]:
    """(class, method name, replacement) for each of numba's methods `install` replaces."""
    library = codegen.JITCodeLibrary
    get_pointer: Any = getattr(library, "get_pointer_to_function", None)
    set_env: Any = getattr(codegen.JITCPUCodegen, "set_env", None)
    # an environment's name holds its function's mangled name (length, name, then "B" + tags)
    keep = tuple(f"{len(name)}{name}B" for name in prepared)

    def no_machine_code(self: Any) -> None:
        """The module is kept for linking; no machine code for this process."""
        self._dpctl_linking_only = True

    def no_address(self: Any, name: str) -> int:
        self._ensure_finalized()  # optimised and ready to link, as before
        if getattr(self, "_dpctl_linking_only", False):
            return 0
        return int(get_pointer(self, name))  # made before (numba's runtime)

    def no_environment(self: Any, env_name: str, env: Any) -> None:
        """No address to write it to: asking for one makes the module's machine code."""
        if any(part in env_name for part in keep):
            set_env(self, env_name, env)

    def no_save(self: Any, sig: Any, data: Any) -> None:
        """Nothing to cache: the machine code was never made."""

    def no_load(self: Any, sig: Any, target_context: Any) -> None:
        """Compile afresh: a cached function needs the addresses of its machine code."""

    return [(library, "_finalize_specific", no_machine_code),
            (library, "get_pointer_to_function", no_address),
            (codegen.JITCPUCodegen, "set_env", no_environment),
            (caching.Cache, "save_overload", no_save),
            (caching.Cache, "load_overload", no_load)]
