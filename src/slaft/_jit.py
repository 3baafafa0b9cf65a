"""How slaft compiles: numba's options and dispatchers cached under the stamp of their sources
(docs/architecture.md, "The loop and the compiled core"; docs/performance.md).

- IEEE semantics: no ``fastmath`` (numba's default; no reassociation, inf/nan honoured);
- ``error_model="numpy"``: a float division by zero gives inf/nan (the engine reports a
  diverged run) instead of raising ZeroDivisionError inside the compiled loop;
- ``no_cfunc_wrapper``: a kernel is never used as a first-class function.

Decorators: :func:`jit` (a compiled function Python may call), :func:`kernel` (called only
by compiled code: no CPython wrapper; Python calls go to an uncached twin), :func:`inline`
(small glue inlined into its callers at numba-IR level).

**The cache is right.**  numba's own cache checks only the time stamp of the file that
defines a function, so a function whose callee in another file was edited would load stale
code.  slaft's dispatchers are cached in ``cache_dir()/kernels/<module>-<stamp>`` instead,
where the stamp hashes numba's and llvmlite's versions and the sources of the module *and of
every module it imports from its own package, transitively* (:func:`module_closure`); numba
also checks that stamp.  Editing a kernel, or anything it imports, makes the next run
compile afresh; editing a module that no kernel imports does not.  The compiled loop of a
combination of components uses the union of its components' closures
(:mod:`slaft.sim.compile`).
"""

from __future__ import annotations

import ast
import hashlib
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from functools import cache
from pathlib import Path
from typing import Any

import llvmlite
import numba
from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator
from numba.core.registry import CPUDispatcher

__all__ = [
    "JIT",
    "NUMBA_TESTED",
    "Compiled",
    "Kernel",
    "cache_dir",
    "check_numba",
    "inline",
    "inlined",
    "jit",
    "kernel",
    "module_closure",
    "sources_stamp",
]

#: The numba releases CI runs (pyproject.toml pins the same range): ``[low, high)``.
NUMBA_TESTED = ((0, 68), (0, 69))

#: numba options of every compiled function (the cache is slaft's own: :class:`Compiled`).
JIT: dict[str, Any] = {"error_model": "numpy", "no_cfunc_wrapper": True}


def _version(text: str) -> tuple[int, ...]:
    out = []
    for part in text.split(".")[:2]:
        digits = "".join(ch for ch in part if ch.isdigit())
        out.append(int(digits or 0))
    return tuple(out)


def check_numba(version: str | None = None) -> None:
    """Refuse a numba outside :data:`NUMBA_TESTED` in one line (``RuntimeError``): slaft's
    compiled core is tested on that range only."""
    v = numba.__version__ if version is None else version
    low, high = NUMBA_TESTED
    if not low <= _version(v) < high:
        raise RuntimeError(
            f"slaft needs numba >={'.'.join(map(str, low))},<{'.'.join(map(str, high))} "
            f"(found {v}): pip install 'numba>={'.'.join(map(str, low))},"
            f"<{'.'.join(map(str, high))}'"
        )


def cache_dir() -> Path:
    """slaft's compile cache: ``$SLAFT_CACHE_DIR``, else ``$NUMBA_CACHE_DIR/slaft``, else
    ``$XDG_CACHE_HOME/slaft`` (``~/.cache/slaft``)."""
    if os.environ.get("SLAFT_CACHE_DIR"):
        return Path(os.environ["SLAFT_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "slaft"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "slaft"


def _module_level(body: list[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements that run when a module is imported (into ``if``/``try``/``with``
    blocks, not into functions or classes): only they bind the globals compiled code
    reads."""
    for node in body:
        yield node
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        for field in ("body", "orelse", "finalbody", "handlers"):
            sub = getattr(node, field, None)
            if isinstance(sub, list):
                yield from _module_level([n for n in sub if isinstance(n, ast.stmt)]
                                         + [b for h in sub if isinstance(h, ast.excepthandler)
                                            for b in h.body])  # fmt: skip


def _imports(name: str, path: str, is_pkg: bool) -> set[str]:
    """Absolute names of the modules ``name`` imports at module level, and of the
    submodules named in its ``from X import a, b``."""
    tree = ast.parse(Path(path).read_bytes(), path)
    package = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    for node in _module_level(tree.body):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            out.add(base)
            out.update(f"{base}.{alias.name}" for alias in node.names)
    return out


@cache
def _source_of(name: str) -> tuple[str, bool] | None:
    """(file, is_package) of a module with Python source, found without importing it: an
    imported module's ``__file__``, else the file under its (imported) top-level package."""
    mod = sys.modules.get(name)
    if mod is not None:
        f = getattr(mod, "__file__", None)
        if not f or not f.endswith(".py"):
            return None
        return f, hasattr(mod, "__path__")
    top, _, rest = name.partition(".")
    pkg = sys.modules.get(top)
    if not rest or pkg is None or not getattr(pkg, "__path__", None):
        return None
    base = Path(next(iter(pkg.__path__))).joinpath(*rest.split("."))
    if base.with_suffix(".py").is_file():
        return str(base.with_suffix(".py")), False
    if (base / "__init__.py").is_file():
        return str(base / "__init__.py"), True
    return None


@cache
def module_closure(name: str) -> tuple[str, ...]:
    """The module ``name`` and every module it imports from its own top-level package or
    from slaft (a component outside slaft may use slaft's kernels), transitively: the
    sources a compiled function of ``name`` can depend on (sorted names).  ``from .a import
    b`` counts ``a`` (and ``a.b`` if it is a module); a parent package is counted only where
    it is imported from (its ``__init__`` defines no kernel)."""
    tops = {name.partition(".")[0], __name__.partition(".")[0]}  # its package, and slaft
    seen: set[str] = set()
    todo = [name]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        src = _source_of(mod)
        if src is None:
            continue
        seen.add(mod)
        for dep in _imports(mod, *src):
            if dep.partition(".")[0] in tops and dep not in seen:
                todo.append(dep)
    return tuple(sorted(seen))


def sources_stamp(modules: Iterable[str]) -> str:
    """A hash of numba's and llvmlite's versions, Python's, and the sources of the closures
    (:func:`module_closure`) of ``modules``: the stamp a cached function is valid for."""
    return _stamp(tuple(sorted({m for name in modules for m in module_closure(name)})))


@cache
def _stamp(names: tuple[str, ...]) -> str:
    h = hashlib.sha256(f"{numba.__version__} {llvmlite.__version__} {sys.version}".encode())
    for name in names:
        src = _source_of(name)
        assert src is not None
        h.update(name.encode())
        h.update(Path(src[0]).read_bytes())
    return h.hexdigest()[:16]


class _StampedLocator(_CacheLocator):
    """numba's cache locator for a folder and a source stamp chosen by slaft (set on the
    subclass :func:`_cache_class` makes)."""

    _path = ""
    _stamp = ""

    def __init__(self, py_func: Callable[..., Any]) -> None:
        self._lineno = py_func.__code__.co_firstlineno

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> str:
        return self._stamp

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> _StampedLocator | None:
        self = cls(py_func)
        try:
            self.ensure_cache_path()
        except OSError:  # not writable: no cache (numba then compiles in every process)
            return None
        return self


def _cache_class(path: Path, stamp: str) -> type[FunctionCache]:
    loc = type("SlaftLocator", (_StampedLocator,), {"_path": str(path), "_stamp": stamp})
    impl = type("SlaftCacheImpl", (CompileResultCacheImpl,), {"_locator_classes": [loc]})
    return type("SlaftFunctionCache", (FunctionCache,), {"_impl_class": impl})


class Compiled(CPUDispatcher):
    """A numba dispatcher cached in ``cache_dir()/<group>/<name>-<stamp>``, the stamp of
    the sources of ``modules`` (see the module docstring)."""

    def cache_in(self, group: str, name: str, modules: Iterable[str]) -> Compiled:
        """Cache this function's compiled versions there (no cache if it is not writable)."""
        stamp = sources_stamp(modules)
        path = cache_dir() / group / f"{name}-{stamp}"
        try:
            cache_cls = _cache_class(path, stamp)
            self.__dict__["_slaft_cache"] = cache_cls(self.py_func)
        except (RuntimeError, OSError):
            return self
        self.enable_caching()
        return self

    def enable_caching(self) -> None:
        found = self.__dict__.get("_slaft_cache")
        if found is not None:
            self._cache = found

    @property
    def cache_file(self) -> Path | None:
        """The index file of this function's cache (None: not cached)."""
        c = self.__dict__.get("_slaft_cache")
        if c is None:
            return None
        return Path(c.cache_path) / f"{c._impl.filename_base}.nbi"


class Kernel(Compiled):
    """A cached kernel compiled without numba's CPython wrapper (:func:`kernel`).

    Compiled code calls it directly.  A call from Python (a test of the kernel) goes to a
    twin compiled with the wrapper, cached beside the kernels (``twins/``) under the same
    stamp when the kernel is.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        twin = self.__dict__.get("_python_twin")
        if twin is None:
            opts = {k: v for k, v in self.targetoptions.items() if k != "no_cpython_wrapper"}
            twin = Compiled(py_func=self.py_func, locals={}, targetoptions=opts)
            if self.__dict__.get("_slaft_cache") is not None:
                mod = self.py_func.__module__
                twin = twin.cache_in("twins", mod, (mod,))
            self.__dict__["_python_twin"] = twin
        return twin(*args, **kwargs)


def _make(cls: type[Compiled], fn: Callable[..., Any], options: dict[str, Any],
          cache: bool) -> Compiled:  # fmt: skip
    opts = {**JIT, **options, "nopython": True}
    disp = cls(py_func=fn, locals={}, targetoptions=opts)
    return disp.cache_in("kernels", fn.__module__, (fn.__module__,)) if cache else disp


def _decorator(cls: type[Compiled], fn: Callable[..., Any] | None, options: dict[str, Any],
               cache: bool) -> Any:  # fmt: skip
    if fn is None:
        return lambda f: _make(cls, f, options, cache)
    return _make(cls, fn, options, cache)


def jit(fn: Callable[..., Any] | None = None, *, cache: bool = True, **options: Any) -> Any:
    """Compile ``fn`` with :data:`JIT` (plus numba ``options``), cached under its sources'
    stamp.  ``cache=False`` for code whose callees are chosen by type
    (:mod:`slaft.sim.contract`): their sources are not the module's imports."""
    return _decorator(Compiled, fn, options, cache)


def kernel(fn: Callable[..., Any] | None = None, *, cache: bool = True) -> Any:
    """Compile ``fn`` as a :class:`Kernel`: the options of :data:`JIT`, and no CPython
    wrapper.  The wrapper unboxes every argument from Python objects; for a kernel taking
    the loop's tuples of arrays it was a sizeable part of the unit's compile, for code that
    only compiled code calls (docs/performance.md)."""
    return _decorator(Kernel, fn, {"no_cpython_wrapper": True}, cache)


def inline(fn: Callable[..., Any] | None = None, *, cache: bool = True) -> Any:
    """Glue inlined into its callers at numba-IR level (``inline="always"``): fewer compiled
    levels compile faster, and a loop over runs that calls it can vectorise."""
    return _decorator(Compiled, fn, {"inline": "always"}, cache)


@cache
def inlined(fn: Compiled) -> Compiled:
    """A twin of the compiled ``fn`` that numba inlines into its callers at IR level.

    The loop calls a few small kernels this way (the plant's kinematics and projection, its
    targets, stage states and events).  Introduced because a call to a compiled kernel is
    opaque to numba's reference-count pruning; since the loop works on borrowed views
    (slaft.sim.borrow) it keeps them for speed alone: calling them instead made paper-3d's
    loop 3–15 % slower (docs/performance.md, "Borrowed views").  Only for kernels without
    branches on ``None`` arguments (inlined code is typed before such branches are pruned).
    """
    return _make(Compiled, fn.py_func, {"inline": "always"}, False)
