"""numba options of slaft's compiled kernels: one definition for every module that compiles
(docs/architecture.md, "Compile time").

- ``cache``: compiled once per machine, loaded from disk afterwards;
- IEEE semantics: no ``fastmath`` (numba's default; no reassociation, inf/nan honoured);
- ``error_model="numpy"``: a float division by zero gives inf/nan (the engine reports a
  diverged run) instead of raising ZeroDivisionError inside the compiled loop;
- ``no_cfunc_wrapper``: a kernel is never used as a first-class function, and numba would
  otherwise compile a C wrapper per unit (a slower cold compile).

:func:`kernel` compiles a kernel that the loop calls (a component's kernels) without the
CPython wrapper too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import njit
from numba.core.registry import CPUDispatcher

__all__ = ["INLINE", "JIT", "Kernel", "kernel"]

#: Options of a compiled kernel (a unit of its own, cached).
JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "no_cfunc_wrapper": True}

#: Glue and small helpers: inlined into their callers at numba-IR level (fewer compiled
#: levels compile faster, and a loop over runs that calls them can vectorise).
INLINE: dict[str, Any] = {**JIT, "inline": "always"}


class Kernel(CPUDispatcher):
    """A cached kernel compiled without numba's CPython wrapper (:func:`kernel`).

    Compiled code calls it directly.  A call from Python (a test of the kernel) goes to a
    twin compiled with the wrapper, in this process only (not cached).
    """

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        twin = self.__dict__.get("_python_twin")
        if twin is None:
            twin = njit(**{**JIT, "cache": False})(self.py_func)
            self.__dict__["_python_twin"] = twin
        return twin(*args, **kwargs)


def kernel(fn: Callable[..., Any]) -> Kernel:
    """Compile ``fn`` as a :class:`Kernel`: the options of :data:`JIT`, and no CPython
    wrapper.  The wrapper unboxes every argument from Python objects; for a kernel taking
    the loop's tuples of arrays it was a sizeable part of the unit's compile, for code that
    only compiled code calls (docs/architecture.md, "Compile time")."""
    options = {k: v for k, v in JIT.items() if k != "cache"}
    options.update(nopython=True, no_cpython_wrapper=True)
    disp = Kernel(py_func=fn, locals={}, targetoptions=options)
    disp.enable_caching()
    return disp
