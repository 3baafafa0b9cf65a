"""One compiled loop per combination of components, generated from :mod:`slaft.sim.loop`.

numba cannot cache a function that receives other compiled functions as arguments (their
type holds a memory address, so every process compiles again), nor a closure.  So the loop
is *generated*: the template :mod:`slaft.sim.loop` with its four component imports replaced
is written to a small module file per combination (and per serial / parallel variant) in
the cache directory, imported, and compiled by numba with ``cache=True`` — the first run of
a combination compiles it (the screen says so), later processes load it from disk.

The file name carries a hash of the sources of ``slaft.sim``, ``slaft.control``,
``slaft.models``, ``slaft.sensing`` and ``slaft._jit`` and of numba's version, so an edited
component never runs a stale loop.
The directory is ``$SLAFT_CACHE_DIR``, else ``$NUMBA_CACHE_DIR/slaft``, else
``$XDG_CACHE_HOME/slaft`` (``~/.cache/slaft``).  See ``docs/architecture.md``.

:func:`compiling` is the scope in which the serial loops (one run, small batches) are called:
while numba compiles in it, LLVM optimises at level 2 (not numba's default 3) and skips loop
strength reduction.  Neither changes floating-point arithmetic (results are bit for bit
those of the defaults); together they cut the first run of a combination by about a fifth
(docs/architecture.md, "Compile time").  The parallel loops of batches compile with
numba's defaults.  Both compile inside :func:`loop_options`: LLVM options (aliasing checks
kept in the loop over runs) and shortcuts in numba's front end (refcounting code without
dead field extractions, inlining without copying the callee's scope once per block nor any
source location, scalar operators not typed as ufuncs first, compile flags compared without
a property call per option, variable lifetimes computed only where read, an instruction's
variables listed without a list per level), with the same machine code up to stack slots
and the order of some reference-count calls.  A ``NUMBA_OPT`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import pickle
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from types import ModuleType

import llvmlite.binding as llvm
import numba
from numba.core import caching as numba_caching
from numba.core import config as numba_config
from numba.core import inline_closurecall as numba_inline
from numba.core import ir as numba_ir
from numba.core import postproc as numba_postproc
from numba.core import targetconfig as numba_targetconfig
from numba.core import transforms as numba_transforms
from numba.core import types as numba_types
from numba.core.runtime import context as numba_nrt
from numba.core.typing import npydecl as numba_npydecl

__all__ = [
    "NOTICE",
    "OPT_LEVEL",
    "cache_dir",
    "compiling",
    "is_cold",
    "loop_module",
    "loop_options",
]

#: LLVM's optimisation level for slaft's kernels (numba's default is 3; see :func:`compiling`).
OPT_LEVEL = 2

#: Where the compile notice goes: ``NOTICE[0](text)``; ``None`` silences it (the CLI says
#: it in its own words, or not at all with --quiet).
NOTICE: list = [lambda text: print(text, file=sys.stderr, flush=True)]

_PKG = Path(__file__).resolve().parent.parent  # src/slaft
_TEMPLATE = Path(__file__).with_name("loop.py")
_BEGIN, _END = "# <components>", "# </components>"


def cache_dir() -> Path:
    """Directory of the generated loop modules (see the module docstring)."""
    if os.environ.get("SLAFT_CACHE_DIR"):
        return Path(os.environ["SLAFT_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "slaft"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "slaft"


@cache
def _sources_hash() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    # the components' sources and slaft/_jit.py (every kernel's numba options)
    for p in [_PKG / "_jit.py", *(q for sub in ("sim", "control", "models", "sensing")
                                  for q in sorted((_PKG / sub).rglob("*.py")))]:  # fmt: skip
        h.update(p.relative_to(_PKG).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _source(plant: ModuleType, controller: ModuleType, sensor: ModuleType,
            comm: ModuleType, parallel: bool) -> str:  # fmt: skip
    text = _TEMPLATE.read_text(encoding="utf-8")
    head, rest = text.split(_BEGIN, 1)
    _, tail = rest.split(_END, 1)
    block = "\n".join([
        _BEGIN,
        f"import {controller.__name__} as controller",
        f"import {plant.__name__} as plant",
        f"import {comm.__name__} as comm",
        f"import {sensor.__name__} as sensor",
        "",
        f"PARALLEL = {bool(parallel)}",
        _END,
    ])  # fmt: skip
    note = (f"# Generated by slaft.sim.compile from slaft/sim/loop.py; do not edit.\n"
            f"# plant={plant.KIND} controller={controller.KIND} sensor={sensor.KIND} "
            f"communication={comm.KIND} parallel={parallel}\n")  # fmt: skip
    return note + head + block + tail


def _is_cached(mod: ModuleType) -> bool:
    try:
        return Path(mod.run_chunk._cache._cache_file._index_path).exists()
    except AttributeError:  # pragma: no cover - numba internals moved: assume cold
        return False


_SCOPE = threading.Lock()
_DEPTH = [0, None]  # scopes open (any thread), numba's level before the first

# Shortcuts in numba's front end, installed while a scope of loop_options() is open; the
# machine code is the same up to stack slots (docs/architecture.md, "Compile time").
_NUMBA_GET_MEMINFOS = numba_nrt.NRTContext.get_meminfos
_NUMBA_INLINE_IR = numba_inline.InlineWorker.inline_ir
_NUMBA_ARRAY_OPERATOR = numba_npydecl.NumpyRulesArrayOperator.generic
_NUMBA_CONFIG_VALUES = numba_targetconfig.TargetConfig.values
_NUMBA_LOC_DEEPCOPY = getattr(numba_ir.Loc, "__deepcopy__", None)  # None: copy's generic one
_NUMBA_LOAD_INDEX = numba_caching.IndexDataCacheFile._load_index
_NUMBA_LOAD_ENTRY = numba_caching.IndexDataCacheFile.load
_NUMBA_POSTPROCESS = numba_postproc.PostProcessor.run
_NUMBA_REC_LIST_VARS = numba_ir.Inst._rec_list_vars
#: What unpickling a cache file written by another version of slaft can raise (a parameter
#: class that moved or was renamed, a truncated file).
_UNREADABLE = (AttributeError, ImportError, EOFError, IndexError, TypeError, ValueError,
               pickle.UnpicklingError)  # fmt: skip
_CONFIG_DEFAULTS: dict = {}  # TargetConfig subclass -> its options' defaults
_HAS_MEMINFO: dict = {}  # numba type -> whether its data model holds an NRT meminfo


def _get_meminfos(self, builder, ty, val):  # type: ignore[no-untyped-def]
    """numba's ``NRTContext.get_meminfos`` that descends only into the members holding a
    meminfo: numba extracts every field of every array of a tuple (shapes, strides, data
    pointers) to incref/decref it, thousands of dead ``extractvalue`` instructions per
    loop that LLVM then parses and deletes."""
    dmm = self._context.data_model_manager
    model = dmm[ty]
    out = []
    if model.has_nrt_meminfo():
        out.append((ty, model.get_nrt_meminfo(builder, val)))
    for mtyp, getter in model.traverse(builder):
        has = _HAS_MEMINFO.get(mtyp)
        if has is None:
            has = _HAS_MEMINFO[mtyp] = dmm[mtyp].contains_nrt_meminfo()
        if has:
            out.extend(self.get_meminfos(builder, mtyp, getter(val)))
    return out


class _BlockCopy:
    """Stands for the ``copy`` module in numba's ``inline_ir``: its blocks are copied with
    one memo per scope, so that the scope and its variables are copied once, not once per
    block (numba copies the callee's whole scope for every block: quadratic in its size)."""

    def __init__(self) -> None:
        self.memos: dict[int, dict] = {}

    def deepcopy(self, x, memo=None):  # type: ignore[no-untyped-def]
        import copy

        if memo is None and isinstance(x, numba_ir.Block):
            memo = self.memos.setdefault(id(x.scope), {})
        return copy.deepcopy(x, memo)


def _inline_ir(self, *args, **kwargs):  # type: ignore[no-untyped-def]
    """numba's ``InlineWorker.inline_ir`` (untyped inlining, ``inline="always"``) with the
    callee's blocks copied by :class:`_BlockCopy`."""
    if getattr(self, "_permit_update_type_and_call_maps", True) or not hasattr(
        numba_inline, "copy"
    ):  # typed inlining (or numba's internals moved): numba's own
        return _NUMBA_INLINE_IR(self, *args, **kwargs)
    saved = numba_inline.copy
    numba_inline.copy = _BlockCopy()  # type: ignore[assignment]
    try:
        return _NUMBA_INLINE_IR(self, *args, **kwargs)
    finally:
        numba_inline.copy = saved


def _array_operator(self, args, kws):  # type: ignore[no-untyped-def]
    """numba's typing of a binary operator as a numpy ufunc (``a * b`` as ``np.multiply``)
    without its work on scalars: numba finds the ufunc's loop for the operands' types, then
    refuses the result when no operand is an array (the operator is typed as a scalar one
    next).  Here operands that are not arrays (nor optional arrays: numba strips
    ``Optional``) are refused first; that was one ufunc loop search per scalar ``+ - * /``
    of every kernel, about 5200 in the first run of paper-3d-realistic."""
    for a in args:
        if isinstance(a.type if isinstance(a, numba_types.Optional) else a,
                      numba_types.ArrayCompatible):  # fmt: skip
            return _NUMBA_ARRAY_OPERATOR(self, args, kws)
    return None


def _config_values(self):  # type: ignore[no-untyped-def]
    """numba's ``TargetConfig.values`` (every option's value: the ones set, else the
    defaults) as a copy of the defaults updated by the values set, instead of one property
    call per option.  numba compares and hashes its compile flags this way at every lookup of
    an overloaded function's implementation (20 000 lookups, 1.4 million property calls in
    the first run of paper-3d-realistic); the dict is the same, in the same order."""
    cls = type(self)
    out = _CONFIG_DEFAULTS.get(cls)
    if out is None:
        out = _CONFIG_DEFAULTS[cls] = {k: opt.default for k, opt in cls.options.items()}
    out = out.copy()
    out.update(self._values)
    return out


def _loc_deepcopy(self, memo):  # type: ignore[no-untyped-def]
    """A source location (file, line, column) is not copied when numba copies IR to
    inline it: nothing changes a location in place (``with_lineno`` makes a new one), and
    it was 160 000 of the 430 000 objects the inliner copied (with a location's cached
    source lines, when it has them)."""
    return self


def _load_index(self):  # type: ignore[no-untyped-def]
    """numba's on-disk cache index of a kernel, or an empty one when it cannot be read.

    numba unpickles the index (its keys hold the kernels' argument types, e.g. slaft's
    parameter classes) before it checks whether the index is fresh, so a cache written by
    an older slaft whose classes have since moved raised an ``AttributeError`` instead of
    recompiling.  Empty is a cache miss: numba compiles and writes a new index.
    """
    try:
        return _NUMBA_LOAD_INDEX(self)
    except _UNREADABLE:
        return {}


def _load_entry(self, key):  # type: ignore[no-untyped-def]
    """numba's cache entry of ``key``, or a miss (None) when its data file cannot be read
    (numba already treats a missing one so)."""
    try:
        return _NUMBA_LOAD_ENTRY(self, key)
    except _UNREADABLE:
        return None


def _postprocess(self, emit_dels=False, extend_lifetimes=False):  # type: ignore[no-untyped-def]
    """numba's ``PostProcessor.run`` without the variables live at each block's entry when
    nothing reads them.  numba runs it after most passes that change the IR and computes,
    each time, the use-def, liveness and dead-variable maps of the whole function to fill
    ``block_entry_vars``, which only object-mode lowering and generators read; the run
    with ``emit_dels`` (``IRLegalization``, the last pass before lowering, in nopython and
    object mode alike) computes them again for lowering.  Here the other runs leave the
    variable lifetimes lazy, as numba's own ``CanonicalizeLoopEntry``/``Exit`` do."""
    func_ir = self.func_ir
    if emit_dels or func_ir.is_generator:
        return _NUMBA_POSTPROCESS(self, emit_dels, extend_lifetimes)
    func_ir.blocks = numba_transforms.canonicalize_cfg(func_ir.blocks)
    func_ir.variable_lifetime = numba_postproc.VariableLifetime(func_ir.blocks)
    func_ir.generator_info = None
    return None


_VAR, _INST, _SEQ, _MAP = 1, 2, 3, 4
_LIST_KIND: dict[type, int] = {}  # class -> how numba's _rec_list_vars treats its instances


def _list_kind(cls: type) -> int:
    kind = _LIST_KIND.get(cls)
    if kind is None:
        kind = _LIST_KIND[cls] = (
            _VAR if issubclass(cls, numba_ir.Var) else _INST if issubclass(cls, numba_ir.Inst)
            else _SEQ if issubclass(cls, (list, tuple)) else _MAP if issubclass(cls, dict)
            else 0
        )  # fmt: skip
    return kind


def _collect_vars(val, out: list) -> None:  # type: ignore[no-untyped-def]
    kind = _LIST_KIND.get(type(val))
    if kind is None:
        kind = _list_kind(type(val))
    if kind == 0:
        return
    if kind == _VAR:
        out.append(val)
    elif kind == _INST:
        out.extend(val.list_vars())
    else:
        for v in val if kind == _SEQ else val.values():
            _collect_vars(v, out)


def _rec_list_vars(self, val):  # type: ignore[no-untyped-def]
    """numba's ``Inst._rec_list_vars`` (the variables an instruction uses, in order), with
    one list per call instead of one per level and a class's kind looked up once: numba's
    use-def analyses call it about a million times in the first run of a combination."""
    out: list = []
    _collect_vars(val, out)
    return out


#: What :func:`loop_options` replaces in numba while it is open: (class, attribute, slaft's,
#: numba's; None when numba's class does not define it).
_PATCHES = (
    (numba_nrt.NRTContext, "get_meminfos", _get_meminfos, _NUMBA_GET_MEMINFOS),
    (numba_inline.InlineWorker, "inline_ir", _inline_ir, _NUMBA_INLINE_IR),
    (numba_npydecl.NumpyRulesArrayOperator, "generic", _array_operator, _NUMBA_ARRAY_OPERATOR),
    (numba_targetconfig.TargetConfig, "values", _config_values, _NUMBA_CONFIG_VALUES),
    (numba_ir.Loc, "__deepcopy__", _loc_deepcopy, _NUMBA_LOC_DEEPCOPY),
    (numba_caching.IndexDataCacheFile, "_load_index", _load_index, _NUMBA_LOAD_INDEX),
    (numba_caching.IndexDataCacheFile, "load", _load_entry, _NUMBA_LOAD_ENTRY),
    (numba_postproc.PostProcessor, "run", _postprocess, _NUMBA_POSTPROCESS),
    (numba_ir.Inst, "_rec_list_vars", _rec_list_vars, _NUMBA_REC_LIST_VARS),
)


#: LLVM options of every compile of slaft's loops (serial and parallel), set while a scope of
#: :func:`loop_options` is open.  ``-hoist-runtime-checks=false``: the loop vectoriser's
#: aliasing checks of an inner loop over runs stay in that loop.  Hoisted into the loop over
#: agents (LLVM's default), they compare the rows of one array over *all* agents, which
#: interleave, so they always failed and the kernels ran their scalar copy: with it, the
#: envelope plant's rates of a batch of 64 ran 3x faster (docs/architecture.md, "Run time").
_LOOP_OPTIONS = (("-hoist-runtime-checks=false", "-hoist-runtime-checks=true"),)
_LOOP_DEPTH = [0]


@contextmanager
def loop_options() -> Iterator[None]:
    """LLVM options of slaft's compiled loops (:data:`_LOOP_OPTIONS`) and numba's methods
    replaced by :data:`_PATCHES` (the shortcuts in numba's front end :func:`_get_meminfos`,
    :func:`_inline_ir`, :func:`_loc_deepcopy`, :func:`_array_operator`, :func:`_config_values`,
    :func:`_postprocess`, :func:`_rec_list_vars`;
    unreadable cache files as cache misses, :func:`_load_index`, :func:`_load_entry`) while
    numba compiles inside this scope; restored when the last open scope (of any thread)
    closes.  They do not change
    floating-point arithmetic (vector lanes compute what the scalar loop did; the front end
    produces the same IR)."""
    with _SCOPE:
        if _LOOP_DEPTH[0] == 0:
            for on, _ in _LOOP_OPTIONS:
                llvm.set_option("slaft", on)
            for owner, name, ours, _ in _PATCHES:
                setattr(owner, name, ours)
        _LOOP_DEPTH[0] += 1
    try:
        yield
    finally:
        with _SCOPE:
            _LOOP_DEPTH[0] -= 1
            if _LOOP_DEPTH[0] == 0:
                for _, off in _LOOP_OPTIONS:
                    llvm.set_option("slaft", off)
                for owner, name, _, numba_s in _PATCHES:
                    if numba_s is None:  # numba's class does not define it
                        delattr(owner, name)
                    else:
                        setattr(owner, name, numba_s)


@contextmanager
def compiling() -> Iterator[None]:
    """Compile options of slaft's kernels while numba compiles inside this scope.

    LLVM's optimisation level :data:`OPT_LEVEL` (unless ``NUMBA_OPT`` is set) and no loop
    strength reduction (LLVM's ``-disable-lsr``): together about a fifth of the cold compile
    of a combination (on ``run_chunk``, loop strength reduction alone took 1.4 s of code
    generation), with the same floating-point code (docs/architecture.md).
    All are restored when the last open scope (of any thread) closes, so numba code compiled
    elsewhere keeps numba's defaults.  Inside, already compiled loops run as they are.  The
    options and front-end shortcuts of :func:`loop_options` hold inside too.
    """
    with _SCOPE:
        if _DEPTH[0] == 0:
            _DEPTH[1] = numba_config.OPT
            if "NUMBA_OPT" not in os.environ:
                numba_config.OPT = numba_config._OptLevel(OPT_LEVEL)
            llvm.set_option("slaft", "-disable-lsr")
        _DEPTH[0] += 1
    try:
        with loop_options():
            yield
    finally:
        with _SCOPE:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                llvm.set_option("slaft", "-disable-lsr=false")
                numba_config.OPT = _DEPTH[1]


def is_cold(plant: ModuleType, controller: ModuleType, sensor: ModuleType,
            comm: ModuleType, parallel: bool) -> bool:  # fmt: skip
    """True if the loop of this combination is neither compiled in this process nor cached
    on disk (its first run will compile)."""
    mod = _module(plant, controller, sensor, comm, parallel)
    return not (mod.run_chunk.signatures or _is_cached(mod))


def loop_module(plant: ModuleType, controller: ModuleType, sensor: ModuleType,
                comm: ModuleType, parallel: bool) -> ModuleType:  # fmt: skip
    """The compiled loop module of a combination (generated, imported, cached on disk).

    Says so (:data:`NOTICE`) when its kernels have to be compiled (the first run of the
    combination on this machine).
    """
    mod = _module(plant, controller, sensor, comm, parallel)
    if NOTICE[0] is not None and not (mod.run_chunk.signatures or _is_cached(mod)):
        NOTICE[0](
            f"slaft: compiling the simulation kernels for plant {plant.KIND!r}, controller "
            f"{controller.KIND!r}, sensor {sensor.KIND!r}, communication {comm.KIND!r}"
            f"{' (parallel)' if parallel else ''} — once per combination, cached in "
            f"{cache_dir() / 'loops'}"
        )
    return mod


@cache
def _module(plant: ModuleType, controller: ModuleType, sensor: ModuleType,
            comm: ModuleType, parallel: bool) -> ModuleType:  # fmt: skip
    stem = "_".join((
        "loop", plant.KIND, controller.KIND, sensor.KIND, comm.KIND,
        "par" if parallel else "ser", _sources_hash(),
    ))  # fmt: skip
    folder = cache_dir() / "loops"
    path = folder / f"{stem}.py"
    src = _source(plant, controller, sensor, comm, parallel)
    if not path.exists() or path.read_text(encoding="utf-8") != src:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(src, encoding="utf-8")
        os.replace(tmp, path)
    name = f"slaft_loops.{stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
