"""numba options of slaft's compiled kernels: one definition for every module that compiles
(docs/architecture.md, "Compile time").

- ``cache``: compiled once per machine, loaded from disk afterwards;
- IEEE semantics: no ``fastmath`` (numba's default; no reassociation, inf/nan honoured);
- ``error_model="numpy"``: a float division by zero gives inf/nan (the engine reports a
  diverged run) instead of raising ZeroDivisionError inside the compiled loop;
- ``no_cfunc_wrapper``: a kernel is never used as a first-class function, and numba would
  otherwise compile a C wrapper per unit (a slower cold compile).
"""

from __future__ import annotations

from typing import Any

__all__ = ["INLINE", "JIT"]

#: Options of a compiled kernel (a unit of its own, cached).
JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "no_cfunc_wrapper": True}

#: Glue and small helpers: inlined into their callers at numba-IR level (fewer compiled
#: levels compile faster, and a loop over runs that calls them can vectorise).
INLINE: dict[str, Any] = {**JIT, "inline": "always"}
