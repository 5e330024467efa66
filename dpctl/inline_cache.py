"""Make numba's inlining of ``inline="always"`` helpers cheaper, in the process that builds the
kernel.

Why: numba inlines such a helper at the level of its own IR, and at every call site it does
two things whose cost grows faster than the kernel:

- it runs the helper's whole front end again (bytecode to IR, with the helper's own inlined
  helpers, recursively), although the result depends on the helper alone;
- it copies the helper's IR block by block, each block with a fresh ``copy.deepcopy`` memo, so
  the variable scope that all blocks share (every variable of the helper) is copied once per
  block: blocks times variables; and it does so twice, the second copy only to return an
  unchanged original, which numba's callers drop (numba issue #8989, numba-cuda #689).

Here the front end's result is kept per helper, and each inline site gets it under a fresh
function identity, which is what names the inlined variables; the copy uses one memo for all
the blocks of one IR, so the copy has one scope, as the original does; and the IR as it came
in, which is not changed, is returned as the original. The IR that reaches type inference is
the same apart from variable names, so the kernel compiles to the same arithmetic (the tests
compare every result bit for bit with the JIT's). numba's JIT compile of the kernel takes about
a sixth less time, the native build about a twentieth (`benchmarks/bench_build.py` builds with
and without this).

`install` changes numba's ``InlineWorker`` for the rest of the process, and only where numba's
source is the one this was written against; elsewhere it leaves numba alone and returns False.
Only the build's own child process (``python -m dpctl.native``) installs it;
``DPCTL_INLINE_CACHE=0`` turns it off.
"""

from __future__ import annotations

import inspect
import os
from typing import Any

#: the environment variable that turns the shortcut off ("0")
ENV_VAR = "DPCTL_INLINE_CACHE"

#: the edits to numba's ``InlineWorker.inline_ir`` (numba 0.68's text, as in its source file):
#: copy a callee's IR with one memo for all its blocks; return the callee's IR as it came in
#: (it is not changed: the first thing done is the copy) as the unchanged original, instead of
#: a second copy (both of numba's callers drop it)
_EDITS = (
    ("""\
        def copy_ir(the_ir):
            kernel_copy = the_ir.copy()
            kernel_copy.blocks = {}
            for block_label, block in the_ir.blocks.items():
                new_block = copy.deepcopy(the_ir.blocks[block_label])
                kernel_copy.blocks[block_label] = new_block
            return kernel_copy
""", """\
        def copy_ir(the_ir):
            kernel_copy = the_ir.copy()
            kernel_copy.blocks = {}
            memo = {}
            for block_label, block in the_ir.blocks.items():
                new_block = copy.deepcopy(the_ir.blocks[block_label], memo)
                kernel_copy.blocks[block_label] = new_block
            return kernel_copy
"""),
    ("""\
        callee_ir = copy_ir(callee_ir)
""", """\
        callee_ir_original = callee_ir
        callee_ir = copy_ir(callee_ir)
"""),
    ("""\
        # save an unmutated copy of the callee_ir to return
        callee_ir_original = copy_ir(callee_ir)
""", """\
        # callee_ir_original: the callee's IR as it came in, unchanged
"""),
)

_installed = False


def enabled() -> bool:
    """Whether the environment allows the shortcut."""
    return os.environ.get(ENV_VAR, "1").strip() != "0"


def _edited_inline_ir(worker_class: Any, module: Any) -> Any | None:
    """numba's ``inline_ir`` with `_EDITS`, or None if its source is not the known one."""
    try:
        lines, first_line = inspect.getsourcelines(worker_class.inline_ir)
    except (OSError, TypeError):
        return None
    source = "".join(lines)
    for old, new in _EDITS:
        if source.count(old) != 1:
            return None
        source = source.replace(old, new)
    namespace: dict[str, Any] = {}
    # the method's text as it stands in the class (indented), under an `if` at its own line
    # numbers, so that a traceback shows numba's lines
    text = "\n" * max(0, first_line - 2) + "if True:\n" + source
    exec(compile(text, module.__file__, "exec"), module.__dict__, namespace)  # noqa: S102
    return namespace["inline_ir"]


def _kept_front_end(run_untyped_passes: Any) -> Any:
    """``run_untyped_passes`` that runs once per helper and hands out shallow copies, each under
    a fresh function identity. Only for the inliner of ``inline="always"`` functions (no SSA),
    which copies the blocks before it changes them; the SSA form, which typed inlining of
    overloads asks for and changes in place, is made afresh every time."""
    kept: dict[Any, Any] = {}

    def kept_untyped_passes(self: Any, func: Any, enable_ssa: bool = False) -> Any:
        if enable_ssa:
            return run_untyped_passes(self, func, enable_ssa)
        if func not in kept:
            kept[func] = run_untyped_passes(self, func, enable_ssa)
        self.flags.enable_ssa = enable_ssa  # as numba's does, on the caller's flags
        func_ir = kept[func].copy()
        func_ir.func_id = func_ir.func_id.derive()
        return func_ir

    return kept_untyped_passes


def install() -> bool:
    """Install the shortcut into numba's inliner; False where numba's source is not the known
    one or `enabled` says no (numba is then unchanged)."""
    global _installed
    if _installed:
        return True
    if not enabled():
        return False
    from numba.core import inline_closurecall

    worker = inline_closurecall.InlineWorker
    inline_ir = _edited_inline_ir(worker, inline_closurecall)
    if inline_ir is None or not hasattr(worker, "run_untyped_passes"):
        return False
    setattr(worker, "inline_ir", inline_ir)  # noqa: B010  (a method of numba's class)
    setattr(worker, "run_untyped_passes",  # noqa: B010
            _kept_front_end(worker.run_untyped_passes))
    _installed = True
    return True
