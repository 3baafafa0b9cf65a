"""The compiled core: one loop dispatching on the components' parameter types, a cache keyed
by the sources' stamp, ``slaft cache``, the tested numba range, numba left unpatched."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import uuid
from pathlib import Path
from typing import NamedTuple

import pytest
from typer.testing import CliRunner

import slaft
from slaft import _jit
from slaft.cli import app
from slaft.control import CONTROLLERS
from slaft.models.plants import PLANTS, get_plant
from slaft.sim import compile as C
from slaft.sim import contract
from slaft.sim.communication import COMMUNICATION
from slaft.sim.sensors import SENSORS

SRC = Path(slaft.__file__).resolve().parent


def test_each_combination_has_its_own_dispatchers_of_the_one_loop() -> None:
    """`loop_for` is one object per combination, its entry points are dispatchers of the
    same Python functions of slaft.sim.loop, cached in a folder named by the combination."""
    a = C.loop_for(PLANTS["matrix"], CONTROLLERS["slaft"], SENSORS["ideal"], COMMUNICATION["ideal"])
    b = C.loop_for(PLANTS["sixstate"], CONTROLLERS["slaft"], SENSORS["ideal"],
                   COMMUNICATION["ideal"])  # fmt: skip
    assert a is C.loop_for(PLANTS["matrix"], CONTROLLERS["slaft"], SENSORS["ideal"],
                           COMMUNICATION["ideal"])  # fmt: skip
    assert a.run_chunk is not b.run_chunk and a.run_chunk.py_func is b.run_chunk.py_func
    assert a.name == "matrix-slaft-ideal-ideal"
    assert a.run_chunk.cache_file.parent.name.startswith("matrix-slaft-ideal-ideal-")
    assert a.run_chunk_parallel.targetoptions["parallel"] is True
    assert a.run_chunk.cache_file.parent != b.run_chunk.cache_file.parent
    # a plant of several dimensions: a loop (and a cache folder) per dimension
    di2, di3 = (C.loop_for(get_plant("double-integrator", d), CONTROLLERS["slaft"],
                           SENSORS["ideal"], COMMUNICATION["ideal"]) for d in (2, 3))  # fmt: skip
    assert (di2.name, di3.name) == ("double-integrator-2d-slaft-ideal-ideal",
                                    "double-integrator-3d-slaft-ideal-ideal")  # fmt: skip
    assert di2.kinds[0] == di3.kinds[0] == "double-integrator"


def test_every_registered_component_has_a_parameter_class_of_its_own() -> None:
    """The loop dispatches on the class of a component's parameters: each registered
    component's `Params` is its own (a plant of several dimensions: one per dimension), and
    `params` returns one; a Python-stepped plant has none, the record of its dimension and
    command kind stands for it (one per pair)."""
    from slaft.models.plants import is_stepping
    from slaft.models.plants.interface import INTERFACES, interface

    for part in contract.registries():
        mods = contract.modules(part)
        classes = [m.Params for m in mods]
        assert len(set(classes)) == len(classes), part
        for m in mods:
            assert contract.component(part, _FakeType(m.Params)) is m
    for (d, kind), cls in INTERFACES.items():
        assert type(interface(d, kind)) is cls and (cls.DIM, cls.INPUT) == (d, kind)
        assert contract.component("plant", _FakeType(cls)) is cls
    compiled = [m for m in contract.registries()["plant"].values() if not is_stepping(m)]
    assert len(contract.modules("plant")) > len(compiled)  # the double integrator's two


class _FakeType:
    def __init__(self, cls: type) -> None:
        self.instance_class = cls


def test_an_unregistered_parameter_class_is_a_typing_error_naming_it() -> None:
    class Stranger(NamedTuple):
        a: float

    from numba.core.errors import TypingError

    with pytest.raises(TypingError, match="no registered plant has the parameter class"):
        contract.component("plant", _FakeType(Stranger))
    with pytest.raises(RuntimeError, match="only inside compiled code"):
        contract.plant_rates(None, None, None, None, None, None, None, None)


def _fresh() -> None:
    for f in (_jit._source_of, _jit.module_closure, _jit._stamp):
        f.cache_clear()


def test_the_stamp_covers_what_a_kernel_imports_and_nothing_else(tmp_path, monkeypatch) -> None:
    """A kernel module's stamp changes when it or a module it imports (from its package,
    at any depth) changes, and not when another module of the package does."""
    pkg = f"stamppkg_{uuid.uuid4().hex[:8]}"
    root = tmp_path / pkg
    (root / "deeper").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "kern.py").write_text("from .helper import K\nfrom . import deep\n\nX = K\n")
    (root / "helper.py").write_text("from .deeper.leaf import L\nK = 1\n")
    (root / "deep.py").write_text("")
    (root / "deeper" / "__init__.py").write_text("")
    (root / "deeper" / "leaf.py").write_text("L = 2\n")
    (root / "other.py").write_text("import numpy\nZ = 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    __import__(pkg)
    _fresh()
    closure = _jit.module_closure(f"{pkg}.kern")
    assert set(closure) == {pkg, f"{pkg}.kern", f"{pkg}.helper", f"{pkg}.deep",
                            f"{pkg}.deeper.leaf"}  # fmt: skip
    before = _jit.sources_stamp([f"{pkg}.kern"])
    (root / "other.py").write_text("import numpy\nZ = 1  # edited\n")
    _fresh()
    assert _jit.sources_stamp([f"{pkg}.kern"]) == before
    (root / "deeper" / "leaf.py").write_text("L = 3\n")
    _fresh()
    assert _jit.sources_stamp([f"{pkg}.kern"]) != before
    _fresh()


def test_slaft_s_loop_stamp_ignores_modules_no_kernel_imports() -> None:
    """The loop of a combination depends on the loop, the contract, the components and
    what they import, not on the engine, the results, the analysis or the CLI."""
    mods = ("slaft.sim.loop", "slaft.models.plants.matrix", "slaft.control.slaft",
            "slaft.sim.sensors.sampled", "slaft.sim.communication.sampled")  # fmt: skip
    names = {m for mod in mods for m in _jit.module_closure(mod)}
    assert {"slaft.sim.loop", "slaft.sim.contract", "slaft.models.fixedwing",
            "slaft.control.laws", "slaft._jit"} <= names  # fmt: skip
    for never in ("slaft.sim.results", "slaft.sim.engine", "slaft.analysis.summary",
                  "slaft.cli", "slaft.viz.figures"):  # fmt: skip
        assert never not in names


def test_cache_info_and_clear(tmp_path, monkeypatch) -> None:
    """`slaft cache info` lists the folders of the cache (loops and kernels), `clear` removes
    them and nothing else beside them."""
    monkeypatch.setenv("SLAFT_CACHE_DIR", str(tmp_path))
    loop = tmp_path / "loops" / "unicycle-slaft-ideal-ideal-0123456789abcdef"
    loop.mkdir(parents=True)
    (loop / "loop.run_chunk-1.py311.nbi").write_bytes(b"x" * 1000)
    kern = tmp_path / "kernels" / "slaft.control.laws-fedcba9876543210"
    kern.mkdir(parents=True)
    (kern / "laws.f-1.py311.nbc").write_bytes(b"y" * 500)
    (tmp_path / "keep.txt").write_text("not slaft's")
    runner = CliRunner()
    res = runner.invoke(app, ["cache", "info", "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert info["directory"] == str(tmp_path) and info["size_bytes"] == 1500
    assert {(e["group"], e["name"], e["stamp"]) for e in info["entries"]} == {
        ("loops", "unicycle-slaft-ideal-ideal", "0123456789abcdef"),
        ("kernels", "slaft.control.laws", "fedcba9876543210"),
    }
    res = runner.invoke(app, ["cache", "info"])
    assert res.exit_code == 0 and "loop unicycle-slaft-ideal-ideal" in res.stdout
    res = runner.invoke(app, ["cache", "clear"])
    assert res.exit_code == 0 and "0.0 MB" in res.stdout and "cleared" in res.stdout
    assert not (tmp_path / "loops").exists() and not (tmp_path / "kernels").exists()
    assert (tmp_path / "keep.txt").read_text() == "not slaft's"
    assert json.loads(runner.invoke(app, ["cache", "info", "--json"]).stdout)["entries"] == []


def test_a_numba_outside_the_tested_range_is_refused_in_one_line() -> None:
    _jit.check_numba("0.68.1")
    for bad in ("0.61.2", "0.59.0", "0.69.0", "1.0.0"):
        with pytest.raises(RuntimeError) as exc:
            _jit.check_numba(bad)
        msg = str(exc.value)
        assert "\n" not in msg and bad in msg and "numba >=0.68,<0.69" in msg


def test_the_installed_numba_is_in_the_range_pyproject_pins() -> None:
    import numba

    _jit.check_numba()
    text = (SRC.parent.parent / "pyproject.toml").read_text()
    low, high = _jit.NUMBA_TESTED
    pin = f'"numba>={low[0]}.{low[1]},<{high[0]}.{high[1]}"'
    assert pin in text, f"pyproject.toml must pin {pin} (numba {numba.__version__})"


_NUMBA_ROOTS = ("numba", "llvmlite")


def _assignments_to_dependencies(path: Path) -> list[str]:
    """Assignments to attributes of names bound to numba/llvmlite modules or their members,
    and setattr/delattr calls on them, in one source file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.partition(".")[0] in _NUMBA_ROOTS:
                    bound.add((a.asname or a.name).partition(".")[0])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").partition(".")[0] in (
            _NUMBA_ROOTS
        ):
            bound.update(a.asname or a.name for a in node.names)

    def root(expr: ast.expr) -> str | None:
        while isinstance(expr, ast.Attribute):
            expr = expr.value
        return expr.id if isinstance(expr, ast.Name) else None

    bad = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        for t in targets:
            if isinstance(t, ast.Attribute) and root(t) in bound:
                bad.append(f"{path.name}:{node.lineno}")
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ("setattr", "delattr") and node.args
                and root(node.args[0]) in bound):  # fmt: skip
            bad.append(f"{path.name}:{node.lineno}")
    return bad


def test_no_module_of_slaft_assigns_to_numba_or_llvmlite() -> None:
    found = [b for p in sorted(SRC.rglob("*.py")) for b in _assignments_to_dependencies(p)]
    assert found == []
    probe = SRC.parent / "probe_does_not_exist.py"
    assert not probe.exists()


def test_the_dependency_scan_finds_a_patch(tmp_path) -> None:
    """The scan above is not vacuous: it finds each form of a patch."""
    p = tmp_path / "patchy.py"
    p.write_text(
        "import numba\nfrom numba.core import config as cfg\nimport llvmlite.binding as llvm\n"
        "numba.config.OPT = 2\ncfg.OPT = 3\nsetattr(llvm, 'x', 1)\nmine = object()\n"
        "mine.x = 1\n"
    )
    assert _assignments_to_dependencies(p) == ["patchy.py:4", "patchy.py:5", "patchy.py:6"]


_SENSOR = '''
"""An external sensor: the ideal one, with the own velocity scaled by FACTOR."""
from typing import Literal, NamedTuple

from pydantic import Field

from slaft._config import ConfigModel
from slaft._jit import inline
from slaft.sim.sensors import ideal

KIND = "scaled"
RECIPROCAL = True
STEP_START = False
GIVES = ("bearings",)
PURPOSES = ()
FACTOR = {factor}


class Config(ConfigModel):
    kind: Literal["scaled"] = Field(default="scaled", description="scaled")


class ScaledParams(NamedTuple):
    """No parameters."""


Params = ScaledParams


def params(config, formation, sim):
    return ScaledParams()


memory, draws, step_start, measure = ideal.memory, ideal.draws, ideal.step_start, ideal.measure


@inline
def own_velocity(blk, bus, par, mem):
    return bus.VEL * FACTOR
'''

_RUN = """
import sys
import extsensor
from slaft.formation import paper_2d_formation
from slaft.maneuver.plan import paper_2d_maneuver
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim.sensors import SENSORS

SENSORS["scaled"] = extsensor
f, m = paper_2d_formation(), paper_2d_maneuver()
ic = InitialConditions.from_target(f, m, estimate_std=5.0, seed=1)
ds = simulate(f, m, ic, sensor=extsensor.Config(), sim=SimConfig(t_end=0.5, dt=0.01))
print(repr(float(ds["estimate"].values[-1].sum())))
"""


@pytest.mark.slow
def test_an_external_component_edited_runs_its_new_code(tmp_path) -> None:
    """A component registered from outside slaft: a second process loads its loop from the
    cache; editing a file it does not import keeps the cache; editing its kernel compiles
    again and gives the new result; `slaft cache info` shows the combination."""
    (tmp_path / "extsensor.py").write_text(_SENSOR.format(factor="1.0"))
    (tmp_path / "unrelated.py").write_text("A = 1\n")
    (tmp_path / "run.py").write_text(_RUN)
    env = {**os.environ, "SLAFT_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}  # fmt: skip

    def run() -> tuple[float, bool]:
        p = subprocess.run([sys.executable, str(tmp_path / "run.py")], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=600)  # fmt: skip
        assert p.returncode == 0, p.stderr
        return float(p.stdout.split()[-1]), "slaft: compiling" in p.stderr

    first, cold = run()
    assert cold
    again, cold = run()
    assert not cold and again == first
    (tmp_path / "unrelated.py").write_text("A = 2\n")
    again, cold = run()
    assert not cold and again == first
    (tmp_path / "extsensor.py").write_text(_SENSOR.format(factor="1.5"))
    edited, cold = run()
    assert cold and edited != first
    info = subprocess.run([sys.executable, "-m", "slaft.cli", "cache", "info", "--json"],
                          env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    names = {e["name"] for e in json.loads(info.stdout)["entries"] if e["group"] == "loops"}
    assert names == {"unicycle-slaft-scaled-ideal"}


def test_borrow_gives_views_of_the_same_memory_and_keeps_tuples() -> None:
    """slaft.sim.borrow (the loop's arrays without reference counts): a borrowed array is the
    same memory (writes reach its owner; read-only, non-contiguous, 0-d and size-1 axes
    too), its elements and views are the owner's, tuples and named tuples keep their class,
    scalars pass through."""
    import numpy as np
    from numba import njit

    from slaft.sim.borrow import borrow
    from slaft.sim.signals import Graph

    @njit
    def through(G, t, ro, nc, z, one, x):
        Gb, tb, rob, ncb, zb, oneb, xb = borrow((G, t, ro, nc, z, one, x))
        Gb.str_w[1] = 5.0
        tb[0][2, 1] = 7.0
        tb[1][0] = True
        v = oneb[2]  # a view of a borrowed array
        v[0, 1] = -1.0
        # a field by name: the named tuple kept its class (returning a borrowed array to
        # Python is not what borrow is for)
        return (Gb.sens_i.sum(), rob.sum(), ncb.sum(), ncb[1, 1], zb[()], oneb[1, 0, 1],
                oneb.sum(), xb)  # fmt: skip

    G = Graph(*(np.arange(4).astype(dt) for dt in (bool, np.int64, np.int64, np.int64,
                                                     np.int64, np.int64, float)))  # fmt: skip
    t = (np.zeros((3, 2)), np.zeros(2, dtype=bool))
    ro = np.arange(5.0)
    ro.flags.writeable = False
    nc = np.arange(12.0).reshape(3, 4)[:, ::2]
    z = np.array(3.5)
    one = np.arange(6.0).reshape(3, 1, 2)
    got = through(G, t, ro, nc, z, one, 2.5)
    assert G.str_w[1] == 5.0 and t[0][2, 1] == 7.0 and t[1][0] and one[2, 0, 1] == -1.0
    assert got == (6, 10.0, nc.sum(), nc[1, 1], 3.5, 3.0, one.sum(), 2.5)


def test_an_owner_borrowed_at_each_step_lives_through_the_loop() -> None:
    """The loop's pattern (slaft.sim.loop._block): an array allocated before a loop and used
    only through ``borrow`` at the top of each iteration stays alive until the loop ends —
    numba keeps a variable that a later iteration reads — so the memory the borrowed views
    write is never handed to the arrays allocated meanwhile."""
    import numpy as np
    from numba import njit

    from slaft.sim.borrow import borrow

    @njit
    def count(n):
        own = np.zeros(64)
        total = 0.0
        for s in range(n):
            v = borrow(own)
            junk = np.full(64, 1e6)  # would reuse the owner's memory were it freed
            v[s % 64] += 1.0
            total += v.sum() + 0.0 * junk[0]
        return total

    n = 500
    assert count(n) == n * (n + 1) / 2


def _packed(disp: object) -> int:
    """Packed double-precision arithmetic instructions in a dispatcher's machine code."""
    asm = "\n".join(disp.inspect_asm().values())  # type: ignore[attr-defined]
    return sum(asm.count(op) for op in ("vaddpd", "vmulpd", "addpd", "mulpd"))


def test_a_single_run_entry_is_lowered_without_vector_loops_and_its_callees_keep_theirs() -> None:
    """ScalarLoops lowers its function with LLVM's vector width at one (the loop over runs of
    a batch is dead weight in a single run's loop); what it calls is compiled while it is
    typed, with vector loops (a batch shares those kernels), and the option is off again
    after it (a function compiled next vectorises)."""
    import numpy as np

    def scale(x, y):  # type: ignore[no-untyped-def]
        for k in range(x.shape[0]):
            y[k] = y[k] * 1.5 + x[k]

    def axpy(x, y):  # type: ignore[no-untyped-def]
        for k in range(x.shape[0]):
            y[k] += 2.5 * x[k]

    def calls(x, y):  # type: ignore[no-untyped-def]
        inner(x, y)

    opts = {**_jit.JIT, "nopython": True}

    def dispatcher(fn, pipeline=None):  # type: ignore[no-untyped-def]
        extra = {} if pipeline is None else {"pipeline_class": pipeline}
        return _jit.Compiled(py_func=fn, locals={}, targetoptions=opts, **extra)

    x = np.arange(64.0)
    y1, y2 = np.ones(64), np.ones(64)
    scalar, plain = dispatcher(scale, C.ScalarLoops), dispatcher(scale)
    scalar(x, y1)
    assert _packed(scalar) == 0
    inner = dispatcher(axpy)
    dispatcher(calls, C.ScalarLoops)(x, y1)  # compiles `inner` while it is typed
    assert _packed(inner) > 0
    plain(x, y2)  # compiled after: the option is off again
    assert _packed(plain) > 0
    inner(x, y2)
    np.testing.assert_array_equal(y1, y2)  # the same numbers either way
    assert "run_chunk_one" in C.SCALAR and C.SCALAR <= set(C._loop.ENTRY_POINTS)
