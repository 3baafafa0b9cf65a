"""The compiled loop of a combination of components: one cached dispatcher per entry point.

:mod:`slaft.sim.loop` is one ordinary module; numba specialises it per combination by the
types of the components' parameters (:mod:`slaft.sim.contract`).  :func:`loop_for` gives a
combination its own dispatchers of the loop's entry points, cached in
``cache_dir()/loops/<plant>-<controller>-<sensor>-<comm>-<stamp>``: the stamp hashes the
sources of the loop and of the four components, with everything they import from their
packages (:func:`slaft._jit.sources_stamp`), so an edited component — inside slaft or
registered from outside — never runs stale code, and a module no kernel imports can be
edited without a recompile.  The first run of a combination compiles (the screen says so),
later processes load it from disk.  ``slaft cache info`` / ``slaft cache clear`` show and
empty the cache (:func:`cache_info`, :func:`cache_clear`).

:func:`loop_options` sets two LLVM options, through llvmlite's public ``set_option``, while
slaft's loops compile (docs/performance.md, "LLVM options"); a single run's entry point
(:data:`SCALAR`) is lowered without loop vectorisation (:class:`ScalarLoops`, a pipeline of
numba's compiler-pipeline API).
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import llvmlite.binding as llvm
from numba import typeof
from numba.core.compiler import Compiler, CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import PassManager, register_pass
from numba.core.typed_passes import NativeLowering

from .._jit import JIT, Compiled, cache_dir, check_numba
from ..models.plants import dims
from . import loop as _loop

__all__ = [
    "NOTICE",
    "CacheEntry",
    "Loop",
    "cache_clear",
    "cache_dir",
    "cache_info",
    "compiled",
    "loop_for",
    "loop_options",
]

check_numba()

#: Where the compile notice goes: ``NOTICE[0](text)``; ``None`` silences it (the CLI says
#: it in its own words, or not at all with --quiet).
NOTICE: list = [lambda text: print(text, file=sys.stderr, flush=True)]


class Loop:
    """The entry points of :mod:`slaft.sim.loop` compiled for one combination (attributes
    named as in :data:`slaft.sim.loop.ENTRY_POINTS`), plus the loop's constants."""

    def __init__(self, kinds: tuple[str, str, str, str], modules: tuple[str, ...],
                 name: str | None = None) -> None:  # fmt: skip
        self.kinds = kinds
        self.name = "-".join(kinds) if name is None else name
        for key, (fn, options) in _loop.ENTRY_POINTS.items():
            disp = Compiled(py_func=fn, locals={}, targetoptions={**JIT, **options,
                                                                   "nopython": True},
                            pipeline_class=ScalarLoops if key in SCALAR else Compiler)  # fmt: skip
            setattr(self, key, disp.cache_in("loops", self.name, modules))
        self.targets = _loop.targets
        self.N_BUS, self.B_P, self.B_VEL = _loop.N_BUS, _loop.B_P, _loop.B_VEL
        self.B_H, self.B_SPD, self.B_PHAT = _loop.B_H, _loop.B_SPD, _loop.B_PHAT

    def is_cold(self, entry: str) -> bool:
        """True if ``entry`` is neither compiled in this process nor cached on disk."""
        disp = getattr(self, entry)
        return not (disp.signatures or (disp.cache_file is not None and disp.cache_file.exists()))


@cache
def loop_for(plant: ModuleType | type, controller: ModuleType, sensor: ModuleType,
             comm: ModuleType) -> Loop:  # fmt: skip
    """The compiled loop of a combination of component modules (cached per process); the
    plant may be the interface class of a Python plant (:mod:`slaft.models.plants.interface`),
    and a plant of several dimensions has a loop per dimension, named ``<kind>-<d>d-...``."""
    # a plant is a module, or the interface class of a Python plant (its module's name)
    pname = plant.__name__ if isinstance(plant, ModuleType) else plant.__module__
    modules = (_loop.__name__, pname, controller.__name__, sensor.__name__, comm.__name__)
    kinds = (plant.KIND, controller.KIND, sensor.KIND, comm.KIND)
    first = f"{plant.KIND}-{plant.DIM}d" if len(dims(plant.KIND)) > 1 else plant.KIND
    return Loop(kinds, modules, "-".join((first, *kinds[1:])))


def _entry(parallel: bool) -> str:
    return "run_chunk_parallel" if parallel else "run_chunk"


def _say(text: str) -> None:
    if NOTICE[0] is not None:
        NOTICE[0](text)


def _compiling_text(lp: Loop, entry: str) -> str:
    plant, controller, sensor, comm = lp.kinds
    return (
        f"slaft: compiling the simulation kernels for plant {plant!r}, controller "
        f"{controller!r}, sensor {sensor!r}, communication {comm!r}"
        f"{' (parallel)' if entry == 'run_chunk_parallel' else ''} — once per combination, "
        f"cached in {cache_dir()}"
    )


def notice_if_cold(plant: ModuleType | type, controller: ModuleType, sensor: ModuleType,
                   comm: ModuleType, parallel: bool, entry: str | None = None) -> Loop:  # fmt: skip
    """The loop of the combination; says so (:data:`NOTICE`) when its first run on this
    machine has to compile it (its entry point ``entry``, default the chunk loop)."""
    lp = loop_for(plant, controller, sensor, comm)
    entry = entry or _entry(parallel)
    if lp.is_cold(entry):
        _say(_compiling_text(lp, entry))
    return lp


def compiled(lp: Loop, entry: str, args: tuple[Any, ...]) -> Compiled:
    """The dispatcher ``entry`` of ``lp``, compiled for ``args`` first if it is cold: then
    the screen (:data:`NOTICE`) says so, and how long numba took."""
    disp = getattr(lp, entry)
    if lp.is_cold(entry):
        _say(_compiling_text(lp, entry))
        start = time.perf_counter()
        disp.compile(tuple(typeof(a) for a in args))
        _say(f"slaft: compiled in {time.perf_counter() - start:.1f} s")
    return disp


# --- LLVM options --------------------------------------------------------------------------

#: LLVM options of slaft's loops, set through llvmlite's ``set_option`` while a scope of
#: :func:`loop_options` is open, each as (on, off, serial loops only):
#: ``-hoist-runtime-checks=false`` keeps the loop vectoriser's aliasing checks of an inner
#: loop over runs in that loop (hoisted into the loop over agents they always failed, and
#: the kernels ran their scalar copy: the envelope plant's rates of a batch of 64 ran 3x
#: slower); ``-disable-lsr`` skips loop strength reduction (1.4 s of the cold compile of a
#: loop).  Neither changes floating-point arithmetic.  Both exist in the LLVM of every
#: llvmlite that numba's tested range uses (docs/performance.md).
LLVM_OPTIONS = (
    ("-hoist-runtime-checks=false", "-hoist-runtime-checks=true", False),
    ("-disable-lsr", "-disable-lsr=false", True),
)
#: The oldest LLVM whose options these are (llvmlite's ``llvm_version_info``).
LLVM_MIN = (20,)
_SCOPE = threading.Lock()
_DEPTH = {False: 0, True: 0}  # open scopes: parallel/any, serial


@contextmanager
def loop_options(serial: bool = False) -> Iterator[None]:
    """LLVM's options of :data:`LLVM_OPTIONS` while numba compiles inside this scope (the
    serial loops' too if ``serial``); restored when the last open scope (any thread)
    closes.  Without effect on an LLVM older than :data:`LLVM_MIN`."""
    usable = tuple(llvm.llvm_version_info) >= LLVM_MIN
    kinds = (False, True) if serial else (False,)
    with _SCOPE:
        for k in kinds:
            if usable and _DEPTH[k] == 0:
                for on, _, only_serial in LLVM_OPTIONS:
                    if only_serial == k:
                        llvm.set_option("slaft", on)
            _DEPTH[k] += 1
    try:
        yield
    finally:
        with _SCOPE:
            for k in kinds:
                _DEPTH[k] -= 1
                if usable and _DEPTH[k] == 0:
                    for _, off, only_serial in LLVM_OPTIONS:
                        if only_serial == k:
                            llvm.set_option("slaft", off)


#: Entry points compiled without loop vectorisation (:class:`ScalarLoops`): a single run's.
SCALAR = frozenset({"run_chunk_one"})
#: The LLVM option that turns the loop vectoriser's vector width to one, and back.
_SCALAR_OPTION = ("-force-vector-width=1", "-force-vector-width=0")


@register_pass(mutates_CFG=True, analysis_only=False)
class _ScalarLowering(NativeLowering):
    """numba's lowering (which also optimises the function's LLVM module) with the loop
    vectoriser's width at one.  The functions the entry point calls are compiled while it is
    typed, before this pass: they keep their vector loops (a batch shares them)."""

    _name = "slaft_scalar_lowering"

    def run_pass(self, state: Any) -> bool:
        on, off = _SCALAR_OPTION
        llvm.set_option("slaft", on)  # numba compiles one function at a time (its lock)
        try:
            return bool(super().run_pass(state))
        finally:
            llvm.set_option("slaft", off)


class ScalarLoops(CompilerBase):
    """numba's nopython pipeline (numba's compiler-pipeline API) with :class:`_ScalarLowering`
    for numba's lowering: a single run's loop (B = 1) without the vectorised loops over runs
    that only a batch runs, which made it 5–12 % slower (docs/performance.md, "One run")."""

    def define_pipelines(self) -> list[PassManager]:
        dpb = DefaultPassBuilder
        pm = PassManager("slaft_scalar_nopython")
        pm.passes.extend(dpb.define_untyped_pipeline(self.state).passes)
        pm.passes.extend(dpb.define_typed_pipeline(self.state).passes)
        for pss, what in dpb.define_nopython_lowering_pipeline(self.state).passes:
            pm.passes.append((_ScalarLowering if pss is NativeLowering else pss, what))
        pm.finalize()
        return [pm]


# --- the cache on disk ---------------------------------------------------------------------


@dataclass(frozen=True)
class CacheEntry:
    """One folder of the cache: a combination's loop or a module's kernels."""

    group: str  # "loops" or "kernels"
    name: str  # combination (plant-controller-sensor-comm) or module
    stamp: str
    size: int  # bytes
    files: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"group": self.group, "name": self.name, "stamp": self.stamp,
                "size_bytes": self.size, "files": self.files}  # fmt: skip


def cache_info() -> list[CacheEntry]:
    """The folders of slaft's compile cache (:func:`slaft._jit.cache_dir`)."""
    out = []
    root = cache_dir()
    for group in ("loops", "kernels"):
        folder = root / group
        if not folder.is_dir():
            continue
        for sub in sorted(folder.iterdir()):
            if not sub.is_dir() or sub.is_symlink():
                continue
            name, _, stamp = sub.name.rpartition("-")
            files = [p for p in sub.rglob("*") if p.is_file()]
            out.append(CacheEntry(group, name, stamp, sum(p.stat().st_size for p in files),
                                  len(files)))  # fmt: skip
    return out


def cache_clear() -> int:
    """Remove slaft's compile cache (the ``loops`` and ``kernels`` folders of
    :func:`slaft._jit.cache_dir`, nothing else there); the number of bytes freed."""
    freed = sum(e.size for e in cache_info())
    root = cache_dir()
    for group in ("loops", "kernels"):
        path = Path(root / group)
        if path.is_symlink():
            path.unlink()
        elif path.is_dir():
            shutil.rmtree(path)
    return freed
