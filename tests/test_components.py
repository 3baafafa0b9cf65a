"""Every registered component passes its part's contract (docs/architecture.md): plants,
controllers, sensors and communication; the directed (general) law path equals the ideal
(reciprocal) fast path; randomness keys follow the documented plumbing."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from slaft.control import CONTROLLERS, ControllerConfig
from slaft.control import laws as L
from slaft.control import template as controller_template
from slaft.errors import SimulationError
from slaft.formation import paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import paper_2d_maneuver, paper_3d_maneuver
from slaft.models.plants import PLANTS
from slaft.models.plants import template as plant_template
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim.communication import COMMUNICATION
from slaft.sim.communication import template as comm_template
from slaft.sim.randomness import PURPOSES, run_keys, run_streams
from slaft.sim.sensors import SENSORS
from slaft.sim.sensors import template as sensor_template
from slaft.sim.signals import Bus, Graph

RNG = np.random.default_rng(5)


def _graph(f) -> Graph:
    s = f.require_stresses()
    on = s != 0
    e = f.edges[on]
    se = f.sensing_edges
    return Graph(
        f.is_leader, f.followers, se[:, 0].copy(), se[:, 1].copy(), e[:, 0].copy(),
        e[:, 1].copy(), s[on].copy(),
    )  # fmt: skip


# ------------------------------------------------------------------------------------ plants
@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_plant_contract(kind: str) -> None:
    P = PLANTS[kind]
    missing = [n for n in plant_template.REQUIRED if not hasattr(P, n)]
    assert not missing, f"plant {kind} lacks {missing}"
    assert P.KIND == kind and P.DIM in (2, 3) and P.INPUT in ("unicycle", "fixedwing")
    assert len(set(P.STATE)) == len(P.STATE) and len(P.INPUTS) >= 1 and P.V_MIN >= 0
    assert issubclass(P.Config, BaseModel)
    cfg = P.Config(kind=kind)
    assert cfg.kind == kind
    with pytest.raises(ValidationError):
        P.Config(kind=kind, not_a_key=1)
    assert isinstance(P.params(cfg), tuple) and hasattr(P.params(cfg), "_fields")


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_plant_velocity_is_position_rate(kind: str) -> None:
    """Physics across plants: the first DIM state derivatives equal the velocity the plant
    reports, and the initial state reproduces the given positions, headings and speeds."""
    P = PLANTS[kind]
    nf, B, d = 4, 3, P.DIM
    pos = RNG.normal(size=(B, nf, d)) * 10
    if d == 2:
        head, spd = RNG.uniform(-3, 3, (B, nf)), None
    else:
        head = np.stack([RNG.uniform(-0.5, 0.5, (B, nf)), RNG.uniform(-3, 3, (B, nf))], -1)
        spd = RNG.uniform(10, 20, (B, nf))
    X0 = P.initial_state(pos, head, spd)
    assert X0.shape == (B, nf, len(P.STATE))
    X = np.ascontiguousarray(X0.transpose(1, 2, 0))  # (nf, S, B): runs last
    fol = np.arange(nf)
    Pa, VEL, H, SPD = (np.zeros((nf, 3, B)) for _ in range(4))
    P.kinematics(X, fol, Pa, VEL, H, SPD)
    np.testing.assert_array_equal(Pa[:, :d].transpose(2, 0, 1), pos)
    np.testing.assert_allclose(np.linalg.norm(H, axis=1), 1.0, rtol=1e-12)
    CMD = RNG.normal(size=(nf, 4, B)) * 0.3
    if P.INPUT == "unicycle":
        CMD[:, 0] = RNG.uniform(10, 20, (nf, B))
    dX = np.zeros_like(X)
    U = np.zeros((nf, len(P.INPUTS), B))
    P.rates(X, CMD, fol, P.params(P.Config(kind=kind)), VEL, dX, U, True)
    np.testing.assert_allclose(dX[:, :d], VEL[:, :d], rtol=1e-12, atol=1e-12)
    assert np.isfinite(dX).all() and np.isfinite(U).all()
    v = np.linalg.norm(VEL, axis=1)
    want = CMD[:, 0] if P.INPUT == "unicycle" else spd.T
    np.testing.assert_allclose(v, np.abs(want), rtol=1e-12)


# ------------------------------------------------------------------------------------ controllers
@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_controller_contract(kind: str) -> None:
    C = CONTROLLERS[kind]
    missing = [n for n in controller_template.REQUIRED if not hasattr(C, n)]
    assert not missing, f"controller {kind} lacks {missing}"
    assert C.KIND == kind
    for inp in C.INPUTS:
        assert hasattr(C, f"command_{inp}")
    cfg = ControllerConfig(scheme=kind)
    assert isinstance(cfg, C.Config) and cfg.kind == kind
    par = C.params(cfg)
    assert set(par._fields) >= {"k_delta", "k_p"}


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_every_controller_flies_every_plant(kind: str, plant: str) -> None:
    """Each registered pair (controller, plant) localizes and tracks on the paper study."""
    d = PLANTS[plant].DIM
    f = paper_2d_formation() if d == 2 else paper_3d_formation()
    m = paper_2d_maneuver() if d == 2 else paper_3d_maneuver()
    ic = InitialConditions.from_target(f, m, estimate_offset=np.full((f.n_f, d), 3.0))
    ds = simulate(f, m, ic, plant=plant, controller=ControllerConfig(scheme=kind),
                  sim=SimConfig(t_end=20.0, dt=0.01, record_interval=0.5))  # fmt: skip
    assert ds.attrs["status"] == "ok" and ds.attrs["plant"] == plant
    loc = ds.loc_error.values[:, f.followers].max(axis=1)
    assert loc[-1] < 0.2 * loc[0]


def test_controller_config_single_definition() -> None:
    """Defaults and checks live in the component config, and the scenario uses it."""
    from slaft.scenario.schema import ScenarioConfig

    assert ControllerConfig().k_delta == 1.0
    with pytest.raises(SimulationError, match=r"controller\.k_delta"):
        ControllerConfig(k_delta=0)
    with pytest.raises(SimulationError, match=r"kappa_scale"):
        ControllerConfig(kappa_scale=0.5)  # a key of the perturbed scheme only
    cfg = ScenarioConfig.model_validate(
        {"formation": {"nominal": [[0, 0, 0]], "leaders": [0], "edges": [[0, 0]]}}
    )
    assert type(cfg.controller) is CONTROLLERS["slaft"].Config
    assert type(cfg.plant) is PLANTS["matrix"].Config  # default kind by dimension


# ------------------------------------------------------------------------------------ laws
@pytest.mark.parametrize("dim", [2, 3])
def test_directed_law_path_equals_reciprocal_path(dim: int) -> None:
    """With ideal measurements and messages, the general per-directed-edge path of the
    estimator and the stress feedback gives the reciprocal fast path's numbers exactly."""
    f = paper_2d_formation() if dim == 2 else paper_3d_formation()
    G = _graph(f)
    n, B = f.n, 5
    P = np.zeros((n, 3, B))
    P[:, :dim] = RNG.normal(size=(n, dim, B)) * 20
    phat = P + np.pad(RNG.normal(size=(n, dim, B)), ((0, 0), (0, 3 - dim), (0, 0)))
    vel = np.zeros((n, 3, B))
    vel[:, :dim] = RNG.normal(size=(n, dim, B))
    g = np.zeros((G.sens_i.size, 3, B))  # a reciprocal sensor: one row per undirected edge
    present = np.ones((2 * G.sens_i.size, B), dtype=bool)
    SENSORS["ideal"].measure(0.0, 0, Bus(P, vel, P, P, phat), G, (), (), g, present)
    g_dir = np.zeros((2 * G.sens_i.size, 3, B))  # the same bearings, one row per directed edge
    g_dir[0::2], g_dir[1::2] = g, -g
    rows_s, rows_e = COMMUNICATION["ideal"].rows(
        f, f.sensing_edges, np.stack([G.str_i, G.str_j], -1)
    )
    outs = []
    # no rows: the reciprocal paths; the rows of ideal communication: the directed paths
    for gg, g_rec, rs, re in ((g, True, None, None), (g, True, rows_s, rows_e),
                              (g_dir, False, rows_s, rows_e)):  # fmt: skip
        est = np.zeros((n, 3, B))
        L.estimator_rate(phat, vel, phat, rs, gg, present, G.sens_i, G.sens_j,
                         G.is_leader, 0.7, g_rec, est)  # fmt: skip
        F = np.zeros((n, 3, B))
        L.stress_feedback(phat, vel, phat, vel, re, G.str_i, G.str_j, G.str_w,
                          G.is_leader, 1.3, 2.0, F)  # fmt: skip
        outs.append((est, F))
    for other in outs[1:]:
        for a, b in zip(outs[0], other, strict=True):
            np.testing.assert_array_equal(a[f.followers], b[f.followers])
    sig = [np.zeros((n, B)), np.zeros((n, B))]
    L.bearing_mismatch(phat, phat, None, g, present, G.sens_i, G.sens_j, True, sig[0])
    L.bearing_mismatch(phat, phat, rows_s, g_dir, present, G.sens_i, G.sens_j, False, sig[1])
    np.testing.assert_array_equal(sig[0], sig[1])
    assert np.all(sig[0][f.followers] > 0)
    ext = [np.zeros((n, 3, B)), np.zeros((n, 3, B))]
    L.add_relative_velocity_term(vel, vel, None, G.str_i, G.str_j, G.str_w, G.is_leader, 1.3,
                                 ext[0])  # fmt: skip
    L.add_relative_velocity_term(vel, vel, rows_e, G.str_i, G.str_j, G.str_w, G.is_leader,
                                 1.3, ext[1])  # fmt: skip
    np.testing.assert_array_equal(ext[0][f.followers], ext[1][f.followers])
    # an absent measurement drops exactly its term
    present[0] = False
    est = np.zeros((n, 3, B))
    L.estimator_rate(phat, vel, phat, rows_s, g, present, G.sens_i, G.sens_j, G.is_leader,
                     0.7, True, est)  # fmt: skip
    i = G.sens_i[0]
    if not G.is_leader[i]:
        assert not np.allclose(est[i], outs[0][0][i])


# ------------------------------------------------------------------------------------ sensing
@pytest.mark.parametrize("kind", sorted(SENSORS))
def test_sensor_contract(kind: str) -> None:
    S = SENSORS[kind]
    missing = [n for n in sensor_template.REQUIRED if not hasattr(S, n)]
    assert not missing, f"sensor {kind} lacks {missing}"
    assert S.KIND == kind and set(S.PURPOSES) <= set(PURPOSES)
    cfg = S.Config(kind=kind)
    f = paper_3d_formation()
    G = _graph(f)
    n, B = f.n, 2
    P = RNG.normal(size=(n, 3, B)) * 30
    H = np.zeros((n, 3, B))
    H[:, 0] = 1.0
    bus = Bus(P, np.zeros_like(P), H, np.zeros_like(P), P.copy())
    mem = tuple(np.zeros((1, *s, B)) for s in S.memory(cfg, f, SimConfig()))
    streams = run_streams(*run_keys(0, B))
    draws = tuple(np.ascontiguousarray(np.moveaxis(a, 0, -1))[None]
                  for a in S.draws(cfg, f, SimConfig(), streams, 0, 1))  # fmt: skip
    # a reciprocal sensor writes one row per undirected edge (g_ji = -g_ij implied)
    g = np.zeros(((1 if S.RECIPROCAL else 2) * G.sens_i.size, 3, B))
    present = np.ones((2 * G.sens_i.size, B), dtype=bool)
    par = S.params(cfg, f, SimConfig())
    S.step_start(0.0, 0, 0, 0, bus, G, par, mem, draws, g, present)
    S.measure(0.0, 0, bus, G, par, mem, g, present)
    norms = np.linalg.norm(g, axis=1)
    if S.RECIPROCAL:
        assert present.all()
        np.testing.assert_allclose(norms, 1.0, rtol=1e-12)
    else:
        np.testing.assert_allclose(norms[present], 1.0, rtol=1e-12)


@pytest.mark.parametrize("kind", sorted(COMMUNICATION))
def test_communication_contract(kind: str) -> None:
    M = COMMUNICATION[kind]
    missing = [n for n in comm_template.REQUIRED if not hasattr(M, n)]
    assert not missing, f"communication {kind} lacks {missing}"
    f = paper_2d_formation()
    rs, re = M.rows(f, f.sensing_edges, f.edges)
    assert rs.shape == (2 * len(f.sensing_edges),) and re.shape == (2 * len(f.edges),)
    if M.RECIPROCAL:
        np.testing.assert_array_equal(rs[0::2], f.sensing_edges[:, 1])
        np.testing.assert_array_equal(rs[1::2], f.sensing_edges[:, 0])


# ------------------------------------------------------------------------------------ randomness
def test_run_keys_and_streams_follow_the_contract() -> None:
    s, i = run_keys(7, 3)
    assert s.tolist() == [7, 7, 7] and i.tolist() == [0, 1, 2]
    s, i = run_keys(0, 2, seeds=[10, 11])
    assert s.tolist() == [10, 11] and i.tolist() == [0, 0]
    with pytest.raises(SimulationError, match="seeds"):
        run_keys(0, 2, seeds=[1])
    a = run_streams([7, 7], [0, 1])
    ref = np.random.SeedSequence(7).spawn(2)[1].spawn(len(PURPOSES))
    assert a[1][3].random() == np.random.default_rng(ref[3]).random()
    assert run_streams([7], [1])[0][0].random() == run_streams([7, 7], [0, 1])[1][0].random()
    for bad in (-1, 1.5, True):
        with pytest.raises(SimulationError, match=r"sim\.seed"):
            SimConfig(seed=bad)


def test_loop_is_generated_per_combination(tmp_path, monkeypatch) -> None:
    """The generated module holds the chosen components; its name carries the source hash."""
    from slaft.sim import compile as C

    monkeypatch.setenv("SLAFT_CACHE_DIR", str(tmp_path))
    src = C._source(PLANTS["matrix"], CONTROLLERS["perturbed"], SENSORS["ideal"],
                    COMMUNICATION["ideal"], True)  # fmt: skip
    assert "import slaft.models.plants.matrix as plant" in src
    assert "import slaft.control.perturbed as controller" in src
    assert "PARALLEL = True" in src and "from ..models" not in src
    assert C.cache_dir() == tmp_path


def test_compile_scope_sets_and_restores_the_optimisation_level(monkeypatch) -> None:
    """Inside `compiling` numba optimises at OPT_LEVEL; the last scope to close (any thread)
    restores numba's own level; a NUMBA_OPT set by the user is kept."""
    import threading

    from numba.core import config as numba_config

    from slaft.sim import compile as C

    before = numba_config.OPT
    monkeypatch.delenv("NUMBA_OPT", raising=False)
    entered, release = threading.Event(), threading.Event()

    def other() -> None:
        with C.compiling():
            entered.set()
            release.wait(10)

    th = threading.Thread(target=other)
    th.start()
    assert entered.wait(10)
    assert int(numba_config.OPT) == C.OPT_LEVEL != int(before)
    with C.compiling():
        assert int(numba_config.OPT) == C.OPT_LEVEL
    assert int(numba_config.OPT) == C.OPT_LEVEL  # the other thread's scope is still open
    release.set()
    th.join(10)
    assert numba_config.OPT == before and type(numba_config.OPT) is type(before)
    monkeypatch.setenv("NUMBA_OPT", "3")
    with C.compiling():
        assert numba_config.OPT == before
    assert C._DEPTH[0] == 0


def test_loop_options_hold_in_every_compile_scope_and_are_restored() -> None:
    """The LLVM options of slaft's loops are set in `loop_options` (the parallel loops) and
    inside `compiling` (the serial ones), counted over nested scopes, restored after."""
    from slaft.sim import compile as C

    assert C._LOOP_DEPTH[0] == 0
    with C.compiling():
        assert C._LOOP_DEPTH[0] == 1
        with C.loop_options():
            assert C._LOOP_DEPTH[0] == 2
        assert C._LOOP_DEPTH[0] == 1
    with C.loop_options():
        assert C._LOOP_DEPTH[0] == 1 and C._DEPTH[0] == 0  # not the serial loops' options
    assert C._LOOP_DEPTH[0] == 0
    with pytest.raises(RuntimeError), C.loop_options():
        raise RuntimeError("a failed compile")
    assert C._LOOP_DEPTH[0] == 0


def test_compile_scope_installs_and_restores_the_front_end_shortcuts() -> None:
    """numba's meminfo traversal and inliner are slaft's inside `compiling` and inside
    `loop_options` (the parallel loops), numba's after."""
    from numba.core import inline_closurecall as icc
    from numba.core.runtime import context as rtctx

    from slaft.sim import compile as C

    with C.compiling():
        assert rtctx.NRTContext.get_meminfos is C._get_meminfos
        assert icc.InlineWorker.inline_function is C._inline_function
    with C.loop_options():
        assert rtctx.NRTContext.get_meminfos is C._get_meminfos
        assert icc.InlineWorker.inline_function is C._inline_function
    assert rtctx.NRTContext.get_meminfos is C._NUMBA_GET_MEMINFOS
    assert icc.InlineWorker.inline_function is C._NUMBA_INLINE_FUNCTION


def test_the_flags_shortcut_gives_numba_s_values() -> None:
    """Inside `compiling` a TargetConfig's values (compile flags) are built from the
    defaults and the values set: the same dict, in the same order, as numba's."""
    from numba.core import targetconfig
    from numba.core.compiler import Flags

    from slaft.sim import compile as C

    flags = [Flags(), Flags(), Flags()]
    flags[1].nrt = True
    flags[1].error_model = "numpy"
    flags[2].no_cpython_wrapper = True
    flags[2].fastmath = {"nnan"}
    numba_values = [list(C._NUMBA_CONFIG_VALUES(f).items()) for f in flags]
    with C.compiling():
        assert targetconfig.TargetConfig.values is C._config_values
        assert [list(f.values().items()) for f in flags] == numba_values
        assert flags[1] == Flags(flags[1]) and flags[1] != flags[2] and flags[0] == Flags()
    assert targetconfig.TargetConfig.values is C._NUMBA_CONFIG_VALUES


def test_the_operator_shortcut_types_as_numba_does() -> None:
    """Inside `compiling` a binary operator on operands none of which is an array is refused
    by the ufunc template without searching a ufunc loop; every answer equals numba's."""
    import operator

    from numba.core import types
    from numba.core.registry import cpu_target
    from numba.core.typing import npydecl

    from slaft.sim import compile as C

    ctx = cpu_target.typing_context
    arr = types.Array(types.float64, 2, "C")
    cases = [
        (types.float64, types.float64), (types.int64, types.float64), (types.boolean,) * 2,
        (types.complex128, types.float64), (types.UniTuple(types.float64, 2), types.float64),
        (arr, types.float64), (types.float64, arr), (arr, arr),
        (types.Optional(arr), types.float64), (types.Optional(types.float64), types.int64),
    ]  # fmt: skip
    for op in (operator.mul, operator.add, operator.truediv, operator.lt):
        tmpl = type("T", (npydecl.NumpyRulesArrayOperator,), {"key": op})(ctx)
        for args in cases:
            with C.compiling():
                assert npydecl.NumpyRulesArrayOperator.generic is C._array_operator
                ours = tmpl.generic(args, {})
            assert ours == C._NUMBA_ARRAY_OPERATOR(tmpl, args, {}), (op, args)
            assert (ours is None) == (arr not in args and types.Optional(arr) not in args)
    assert npydecl.NumpyRulesArrayOperator.generic is C._NUMBA_ARRAY_OPERATOR


def _ir_sample(x, n, *rest, scale=2.0):  # type: ignore[no-untyped-def]
    """A function whose numba IR holds calls with keywords, tuples, star arguments,
    slices, attribute and item accesses, a loop and branches (for the shortcuts below)."""
    out = np.zeros((n, 3))
    acc = 0.0
    for i in range(n):
        if x[i] > 0.0 and i % 2 == 0:
            out[i, :] = np.minimum(x[i : i + 3], scale) * (i, 1.0, 2.0)[i % 3]
        else:
            acc += max(x[i], *rest) if rest else x[i] ** 2
    t = (acc, out.shape[0], {"k": acc}["k"])
    return out.sum(axis=None) + t[0] + len(t)


def _ir_of(fn):  # type: ignore[no-untyped-def]
    from numba.core.compiler import run_frontend

    return run_frontend(fn, inline_closures=True)


def test_the_use_list_shortcut_lists_numba_s_variables() -> None:
    """Inside `compiling` an instruction's variables (numba's use-def analyses) are the same
    objects in the same order as numba's `_rec_list_vars` gives, for every statement and
    every expression of a function's IR."""
    from numba.core import ir

    from slaft.sim import compile as C

    func_ir = _ir_of(_ir_sample)
    insts = []
    for block in func_ir.blocks.values():
        for stmt in block.body:
            insts.append(stmt)
            if isinstance(stmt, ir.Assign) and isinstance(stmt.value, ir.Inst):
                insts.append(stmt.value)
    numba_s = [inst.list_vars() for inst in insts]
    assert sum(map(len, numba_s)) > 50 and ir.Inst._rec_list_vars is C._NUMBA_REC_LIST_VARS
    with C.compiling():
        assert ir.Inst._rec_list_vars is C._rec_list_vars
        ours = [inst.list_vars() for inst in insts]
        mixed = C._rec_list_vars(insts[0], [func_ir.arg_names, (insts[:3], {"a": insts[3]})])
    assert [[id(v) for v in vs] for vs in ours] == [[id(v) for v in vs] for vs in numba_s]
    numba_mixed = C._NUMBA_REC_LIST_VARS(
        insts[0], [func_ir.arg_names, (insts[:3], {"a": insts[3]})]
    )
    assert [id(v) for v in mixed] == [id(v) for v in numba_mixed] and len(mixed) > 3
    assert ir.Inst._rec_list_vars is C._NUMBA_REC_LIST_VARS


def test_the_postprocessor_shortcut_leaves_numba_s_ir_and_lifetimes() -> None:
    """Inside `compiling` numba's post-processor leaves the same IR and, when asked, the same
    variable lifetimes as numba's; it computes the live variables at block entries when it
    emits dels (the run before lowering) and for generators, as numba does."""
    from numba.core import postproc

    from slaft.sim import compile as C

    def gen(n):  # type: ignore[no-untyped-def]
        for i in range(n):
            yield i * 2

    def lifetimes(vlt):  # type: ignore[no-untyped-def]
        d = vlt.deadmaps
        return (sorted(vlt.cfg.topo_order()), vlt.usedefs, vlt.livemap,
                (d.internal, d.escaping, d.combined))  # fmt: skip

    for fn, emit_dels in ((_ir_sample, False), (_ir_sample, True), (gen, False)):
        theirs, ours = _ir_of(fn), _ir_of(fn)
        for f in (theirs, ours):
            f.block_entry_vars = {}  # run_frontend ran numba's post-processor
        postproc.PostProcessor(theirs).run(emit_dels)
        with C.compiling():
            assert postproc.PostProcessor.run is C._postprocess
            postproc.PostProcessor(ours).run(emit_dels)
        assert ours.dump_to_string() == theirs.dump_to_string()
        assert lifetimes(ours.variable_lifetime) == lifetimes(theirs.variable_lifetime)
        assert (ours.generator_info is None) == (fn is _ir_sample)
        entry = [sorted(f.block_entry_vars.get(b, ())) for f in (ours, theirs)
                 for b in f.blocks.values()]  # fmt: skip
        n = len(theirs.blocks)
        if emit_dels or fn is gen:  # numba's own run
            assert entry[:n] == entry[n:] and len(ours.block_entry_vars) == n
        else:
            assert not ours.block_entry_vars and len(theirs.block_entry_vars) == n
    assert postproc.PostProcessor.run is C._NUMBA_POSTPROCESS


def _canonical_ir(text: str) -> str:
    """numba IR as text without what differs between two compiles of one function: the
    unique numbers in names (of inlined callees too), block labels (from a global counter)
    and the padding that follows them."""
    import re

    text = re.sub(r"\$\d+|_v\d+", "#", text)
    labels: dict[str, str] = {}
    for m in re.finditer(r"^label (\d+):", text, re.M):
        labels.setdefault(m.group(1), f"L{len(labels)}")

    def line(s: str) -> str:
        if s.lstrip().startswith(("label ", "jump ", "branch ")):
            s = re.sub(r"\b\d+\b", lambda m: labels.get(m.group(0), m.group(0)), s)
        return re.sub(" +", " ", s)

    return "\n".join(map(line, text.splitlines()))


def _callee(x, k):  # type: ignore[no-untyped-def]
    s = 0.0
    for i in range(x.shape[0]):
        if x[i] > k:
            s += x[i] * k
    return s


def test_inlining_without_copies_gives_numba_s_ir() -> None:
    """Inside `compiling` a callee with ``inline="always"`` is inlined without copying its
    IR: a function inlining it twice has the same IR before lowering as with numba's
    inliner, and the same result."""
    from numba import njit, types
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.typed_passes import NativeLowering
    from numba.core.untyped_passes import PreserveIR

    from slaft.sim import compile as C

    class Keep(CompilerBase):  # numba's pipeline, keeping the IR that is lowered
        def define_pipelines(self):  # type: ignore[no-untyped-def]
            pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.add_pass_after(PreserveIR, NativeLowering)
            pm.finalize()
            return [pm]

    callee = njit(inline="always")(_callee)

    def caller(x):  # type: ignore[no-untyped-def]
        return callee(x, 1.0) + callee(x, 2.0)

    sig = (types.float64[::1],)
    out = []
    for scoped in (False, True):
        d = njit(cache=False, pipeline_class=Keep)(caller)
        if scoped:
            with C.compiling():
                d.compile(sig)
        else:
            d.compile(sig)
        ir_text = d.overloads[sig].metadata["preserved_ir"].dump_to_string()
        assert ir_text.count("callee") > 40  # inlined, twice
        out.append((_canonical_ir(ir_text), d(np.arange(5.0))))
    assert out[0] == out[1] and out[0][1] == 23.0


def test_a_kernel_has_no_python_wrapper_and_a_python_call_uses_a_twin() -> None:
    """`kernel`: compiled code calls it without numba's CPython wrapper; a call from Python
    goes to a twin compiled with one, with the same result; it pickles by reference."""
    import pickle

    from numba import njit

    from slaft._jit import JIT, Kernel, kernel

    def scaled_sum(x, p):  # type: ignore[no-untyped-def]
        s = 0.0
        for i in range(x.shape[0]):
            s += x[i] * p[0]
        return s + p[1]

    k = kernel(scaled_sum)

    def caller(x):  # type: ignore[no-untyped-def]
        return k(x, (2.0, 1.0))

    c = njit(**{**JIT, "cache": False})(caller)
    x = np.arange(4.0)
    assert c(x) == 13.0
    (sig,) = k.signatures
    assert k.overloads[sig].fndesc.llvm_cpython_wrapper_name not in str(
        k.overloads[sig].library.get_llvm_str()
    )
    assert "_python_twin" not in k.__dict__
    assert k(x, (2.0, 1.0)) == 13.0 == scaled_sum(x, (2.0, 1.0))
    assert k._python_twin.signatures and k.signatures == [sig]
    assert isinstance(k, Kernel) and k.targetoptions["no_cpython_wrapper"]
    assert "cache" not in k._python_twin.targetoptions and k._cache.__class__.__name__ == (
        "FunctionCache"
    )
    from slaft.models.plants import matrix

    assert type(pickle.loads(pickle.dumps(matrix.rates))) is Kernel


def test_a_cache_written_before_a_class_moved_is_a_miss_not_a_crash(tmp_path) -> None:
    """numba unpickles a kernel's cache index before checking that it is fresh: after an
    upgrade that renamed a parameter class, its old index raised AttributeError.  Inside
    slaft's compile scopes an unreadable index or entry is a cache miss (compiled again)."""
    import os
    import subprocess
    import sys

    mod = tmp_path / "stalemod.py"
    src = (
        "from typing import NamedTuple\nimport numba\n\n\nclass {cls}(NamedTuple):\n"
        "    a: float\n\n\n@numba.njit(cache=True)\ndef f(p):\n    return p.a * 2.0\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "nb"), "PYTHONPATH":
           os.pathsep.join([str(tmp_path), *sys.path])}  # fmt: skip

    def run(code: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)  # fmt: skip

    mod.write_text(src.format(cls="Old"))
    first = run("import stalemod; print(stalemod.f(stalemod.Old(1.5)))")
    assert first.returncode == 0 and first.stdout.split() == ["3.0"], first.stderr
    assert list((tmp_path / "nb").rglob("*.nbi"))
    mod.write_text(src.format(cls="New"))  # the class of the cached signature is gone
    plain = run("import stalemod; print(stalemod.f(stalemod.New(1.5)))")
    assert plain.returncode != 0 and "AttributeError" in plain.stderr  # numba's own loader
    ours = run(
        "import stalemod\nfrom slaft.sim.compile import loop_options\n"
        "with loop_options():\n    print(stalemod.f(stalemod.New(1.5)))\n"
        "print(stalemod.f(stalemod.New(2.0)))\n"  # the new index is readable outside too
    )
    assert ours.returncode == 0 and ours.stdout.split() == ["3.0", "4.0"], ours.stderr
