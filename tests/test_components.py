"""Every registered component passes its part's contract (docs/architecture.md): plants,
controllers, sensors and communication; the directed (general) law path equals the ideal
(reciprocal) fast path; randomness keys follow the documented plumbing."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from slaft.control import CONTROLLERS, ControllerConfig
from slaft.control import laws as L
from slaft.control import template as controller_template
from slaft.errors import SimulationError
from slaft.formation import paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import AffineManeuver, paper_2d_maneuver, paper_3d_maneuver
from slaft.models.plants import PLANTS, dims, flies_leaders, get_plant, is_stepping, plant_modules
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
#: Every plant module the loop can meet: (kind, d) of each registered plant and dimension.
_PLANT_DIMS = sorted(plant_modules())
_COMPILED_DIMS = sorted(k for k, P in plant_modules().items() if not is_stepping(P))


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_plant_registry_entry(kind: str) -> None:
    """A registered plant is a plant module of one dimension, or of several (``DIMS``,
    ``variant(d)``): then each variant is a module of its own, with its own parameter
    class, and shares the plant's kind, command kind and config."""
    P = PLANTS[kind]
    if not hasattr(P, "DIMS"):
        assert dims(kind) == (P.DIM,) and get_plant(kind, P.DIM) is P
        return
    missing = [n for n in plant_template.REQUIRED_DIMS if not hasattr(P, n)]
    assert not missing, f"plant {kind} lacks {missing}"
    assert len(P.DIMS) > 1 and set(P.DIMS) <= {2, 3} and dims(kind) == tuple(P.DIMS)
    variants = [get_plant(kind, d) for d in P.DIMS]
    assert [V.DIM for V in variants] == list(P.DIMS)
    assert len({V.Params for V in variants}) == len(variants)
    for V in variants:
        assert (V.KIND, V.INPUT, V.V_MIN, V.Config) == (P.KIND, P.INPUT, P.V_MIN, P.Config)
    with pytest.raises(SimulationError, match="plant"):
        get_plant(kind, 4)


@pytest.mark.parametrize(("kind", "d"), _PLANT_DIMS)
def test_plant_contract(kind: str, d: int) -> None:
    """A compiled plant has the kernels and ``Params``; a Python-stepped one (``STEPPING``)
    a ``stepper`` whose object has the methods of ``SteppingPlant`` and keeps the state
    layout of its module's ``initial_state``."""
    P = get_plant(kind, d)
    required = plant_template.REQUIRED_STEPPING if is_stepping(P) else plant_template.REQUIRED
    missing = [n for n in required if not hasattr(P, n)]
    assert not missing, f"plant {kind} lacks {missing}"
    assert P.KIND == kind and P.DIM == d and P.INPUT in plant_template.COMMANDS
    assert P.STATE[:d] == ("x", "y", "z")[:d]
    assert len(set(P.STATE)) == len(P.STATE) and len(P.INPUTS) >= 1 and P.V_MIN >= 0
    assert issubclass(P.Config, BaseModel)
    cfg = P.Config(kind=kind)
    assert cfg.kind == kind
    with pytest.raises(ValidationError):
        P.Config(kind=kind, not_a_key=1)
    if not is_stepping(P):
        assert isinstance(P.params(cfg), tuple) and hasattr(P.params(cfg), "_fields")
        return
    assert not hasattr(P, "Params")  # the loop knows it by DIM and INPUT only
    f = paper_2d_formation() if P.DIM == 2 else paper_3d_formation()
    m = paper_2d_maneuver() if P.DIM == 2 else paper_3d_maneuver()
    if flies_leaders(P):  # the leaders are aircraft too: at a speed every one trims at
        m = AffineManeuver(P.DIM, A0=m.A0, b0=m.b0, cruise_velocity=[20.0, 0.0, 0.0],
                           stages=m.stages)  # fmt: skip
    obj = P.stepper(cfg, f, m, SimConfig())
    assert all(callable(getattr(obj, n, None)) for n in ("reset", "state", "signals", "step",
                                                          "inputs"))  # fmt: skip
    shape = (1, f.n_f) if P.DIM == 2 else (1, f.n_f, 2)
    # apart and at speeds every aircraft of a 6-DOF plant trims at
    ang = RNG.uniform(-0.1, 0.1, shape)
    if P.DIM == 3:  # flight paths within ±1.1°: an aircraft trims only where its thrust can
        ang[..., 0] *= 0.2
    X0 = P.initial_state(30.0 * RNG.normal(size=(1, f.n_f, P.DIM)), ang,
                         RNG.uniform(18, 22, (1, f.n_f)))  # fmt: skip
    obj.reset(X0[0])
    if flies_leaders(P):  # an external flight model: positions through its geodetic frame
        # (JSBSim places an aircraft to ~2 mm), speed and angles of the velocity as given
        # (to 1e-5), the attitude the trim's
        S = (*range(P.DIM), *(P.STATE.index(c) for c in ("v", "alpha", "beta")))
        np.testing.assert_allclose(obj.state()[:, S], X0[0][:, S], atol=5e-3)
        A = [P.STATE.index(c) for c in ("v", "alpha", "beta")]
        np.testing.assert_allclose(obj.state()[:, A], X0[0][:, A], atol=1e-5)
        pos, vel = obj.leader_signals()
        assert pos.shape == vel.shape == (f.n_l, P.DIM)
        assert obj.leader_state().shape == (f.n_l, len(P.STATE))
        assert obj.leader_inputs().shape == (f.n_l, len(P.INPUTS))
    else:
        np.testing.assert_array_equal(obj.state(), X0[0])
    cmd = np.zeros((f.n_f, 4))
    pos, vel, h, spd = obj.signals(cmd)
    assert pos.shape == vel.shape == (f.n_f, P.DIM) and h.shape == (f.n_f, 3)
    assert spd.shape == (f.n_f,) and obj.inputs(cmd).shape == (f.n_f, len(P.INPUTS))
    obj.step(cmd, 0.01)
    assert obj.state().shape == X0[0].shape


@pytest.mark.parametrize(("kind", "d"), _COMPILED_DIMS)
def test_plant_velocity_is_position_rate(kind: str, d: int) -> None:
    """Physics across plants: the first DIM state derivatives equal the velocity the plant
    reports, and the initial state reproduces the given positions, headings and speeds."""
    P = get_plant(kind, d)
    nf, B = 4, 3
    pos = RNG.normal(size=(B, nf, d)) * 10
    if d == 2:  # a 2-D plant gets speeds only if its speed is a state (double integrator)
        head = RNG.uniform(-3, 3, (B, nf))
        spd = None if P.INPUT == "unicycle" else RNG.uniform(10, 20, (B, nf))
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


@pytest.mark.parametrize("d", [2, 3])
def test_double_integrator_flies_the_command_clipped_to_max_accel(d: int) -> None:
    """p̈ = u: the velocity rates are the command (its first d components), scaled to
    ``max_accel`` (its direction kept) when longer; the recorded input is the acceleration
    flown."""
    P = get_plant("double-integrator", d)
    nf, B, lim = 5, 4, 2.0
    X = RNG.normal(size=(nf, len(P.STATE), B))
    CMD = RNG.normal(size=(nf, 4, B)) * 2.0
    fol = np.arange(nf)
    VEL = np.zeros((nf, 3, B))
    dX, U = np.zeros_like(X), np.zeros((nf, d, B))
    P.rates(X, CMD, fol, P.params(P.Config(max_accel=lim)), VEL, dX, U, True)
    u = CMD[:, :d]
    n = np.linalg.norm(u, axis=1, keepdims=True)
    assert (n > lim).any() and (n < lim).any()
    want = np.where(n > lim, u * lim / n, u)
    np.testing.assert_allclose(dX[:, d:], want, rtol=1e-14)
    np.testing.assert_array_equal(dX[:, :d], X[:, d:])
    np.testing.assert_array_equal(U, dX[:, d:])
    P.rates(X, CMD, fol, P.params(P.Config()), VEL, dX, U, True)  # no limit
    np.testing.assert_array_equal(dX[:, d:], u)


def test_double_integrator_from_the_bundled_paper_3d() -> None:
    """``--set plant.kind=double-integrator`` on the bundled file as it is: SLAFT's
    acceleration form tracks (docs/clarifications.md, "The acceleration form")."""
    from slaft.analysis import summarize
    from slaft.scenario import load_scenario

    ds = load_scenario("paper-3d", ["plant.kind=double-integrator", "sim.t_end=40"]).simulate()
    assert ds.attrs["status"] == "ok" and ds.attrs["plant"] == "double-integrator"
    acc = ds["acceleration"].values
    assert np.isfinite(acc).all()
    err = summarize(ds)["final_tracking_error"]
    assert err < 1e-3


def test_double_integrator_in_2d_from_the_cli(tmp_path) -> None:
    """``slaft run paper-2d --set plant.kind=double-integrator``: the 2-D plant of the same
    kind, started at its target's velocity (the file's default), localizes and tracks: the
    peak tracking error of each 10-s window falls, and the estimates converge."""
    import json

    import xarray as xr
    from typer.testing import CliRunner

    from slaft.cli import app

    out = tmp_path / "di2"
    args = ["run", "paper-2d", "--set", "plant.kind=double-integrator", "--set", "sim.t_end=40",
            "--quiet", "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "ok"
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert ds.attrs["plant"] == "double-integrator" and ds.sizes["axis"] == 2
        fol = ~ds.is_leader.values.astype(bool)
        t = ds.time.values
        trk = ds.track_error.values[:, fol].max(axis=1)
        loc = ds.loc_error.values[:, fol].max(axis=1)
        v0 = np.linalg.norm(ds.velocity.values[0, fol], axis=-1)
    np.testing.assert_allclose(v0, 15.0, rtol=1e-12)  # the target's speed at t = 0
    peaks = [trk[(t >= a) & (t < a + 10)].max() for a in (0, 10, 20, 30)]
    assert all(b < 0.6 * a for a, b in itertools.pairwise(peaks)), peaks
    assert loc[-1] < 1e-3 * loc[0]


# ------------------------------------------------------------------------------------ controllers
@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_controller_contract(kind: str) -> None:
    C = CONTROLLERS[kind]
    missing = [n for n in controller_template.REQUIRED if not hasattr(C, n)]
    assert not missing, f"controller {kind} lacks {missing}"
    assert C.KIND == kind
    assert C.INPUTS and set(C.INPUTS) <= set(plant_template.COMMANDS)
    for inp in C.INPUTS:
        assert hasattr(C, f"command_{inp}")
    cfg = ControllerConfig(scheme=kind)
    assert isinstance(cfg, C.Config) and cfg.kind == kind
    par = C.params(cfg)
    assert isinstance(par, C.Params)  # its own record, by name
    assert all(C.Params is not M.Params for k, M in CONTROLLERS.items() if k != kind)
    # the tracking gain: the stress feedback's k_p, or the bearing-only law's k_b
    assert {"k_p", "k_b"} & set(par._fields)
    # the estimator's columns: d of them (p̂_i), or none (a controller without an estimator)
    assert len(C.STATE) == 0 or len(C.STATE) >= 3
    assert C.initial_state(np.zeros((2, 4, 3))).shape == (2, 4, min(len(C.STATE), 3))
    if C.STATE:
        assert "k_delta" in par._fields


_PAIRS = [(c, p, d) for c in sorted(CONTROLLERS) for p, d in _PLANT_DIMS]
#: Pairs flown on the paper study below; a plant that flies external aircraft (the leaders
#: too: ``FLIES_LEADERS``, JSBSim) needs a formation scaled to them: tests/test_jsbsim.py flies
#: every controller on it (test_every_controller_flies_the_6dof_plant).
_VALID = [(c, p, d) for c, p, d in _PAIRS if PLANTS[p].INPUT in CONTROLLERS[c].INPUTS]
_VALID_PAPER = [(c, p, d) for c, p, d in _VALID if not flies_leaders(PLANTS[p])]
_INVALID = [(c, p, d) for c, p, d in _PAIRS if PLANTS[p].INPUT not in CONTROLLERS[c].INPUTS]


def test_pairs_cover_the_registries() -> None:
    """Every registered plant, in each of its dimensions, has a controller that drives it,
    and the refusal test below has cases (today: the perturbed controller has no
    acceleration form)."""
    assert {(p, d) for _, p, d in _VALID} == set(_PLANT_DIMS)
    assert ("double-integrator", 2) in _PLANT_DIMS
    assert _INVALID


@pytest.mark.parametrize(("kind", "plant", "d"), _INVALID)
def test_invalid_pair_is_refused(kind: str, plant: str, d: int, tmp_path) -> None:
    """A controller that does not drive the plant's command kind: refused by the engine and
    by the scenario builder (``slaft check`` and ``slaft run``), one line naming both keys."""
    from slaft.errors import ScenarioError
    from slaft.scenario import load_scenario

    f = paper_2d_formation() if d == 2 else paper_3d_formation()
    m = paper_2d_maneuver() if d == 2 else paper_3d_maneuver()
    ic = InitialConditions.from_target(f, m)
    with pytest.raises(SimulationError, match="cannot drive plant") as exc:
        simulate(f, m, ic, plant=plant, controller=ControllerConfig(scheme=kind),
                 sim=SimConfig(t_end=1.0, dt=0.01))  # fmt: skip
    assert exc.value.key_str == "controller.scheme"
    name = "paper-2d" if d == 2 else "paper-3d"
    with pytest.raises(ScenarioError) as exc:
        load_scenario(name, [f"plant.kind={plant}", f"controller.scheme={kind}"])
    text = str(exc.value)
    assert "\n" not in text and "controller.scheme" in text and "plant.kind" in text
    assert f'"{PLANTS[plant].INPUT}"' in text


@pytest.mark.parametrize(("kind", "plant", "d"), _VALID_PAPER)
def test_every_controller_flies_every_plant(kind: str, plant: str, d: int) -> None:
    """Each pair (controller, plant) whose command kinds match localizes (one without an
    estimator: tracks) on the paper study, in each dimension of the plant."""
    f = paper_2d_formation() if d == 2 else paper_3d_formation()
    m = paper_2d_maneuver() if d == 2 else paper_3d_maneuver()
    if hasattr(CONTROLLERS[kind], "check_maneuver"):  # only the stages it can follow
        m = AffineManeuver(d, A0=m.A0, b0=m.b0, cruise_velocity=m.cruise_velocity,
                           stages=[s for s in m.stages if s.bearing_change() is None])  # fmt: skip
    ic = InitialConditions.from_target(f, m, estimate_offset=np.full((f.n_f, d), 3.0))
    if d == 2 and PLANTS[plant].INPUT == "acceleration":  # at the target's speed, not at rest
        v0 = m.targets(f.nominal[f.followers], [0.0])[1][0]
        ic = InitialConditions(ic.positions[0], ic.estimates[0], ic.headings[0],
                               np.linalg.norm(v0, axis=-1))  # fmt: skip
    ds = simulate(f, m, ic, plant=plant, controller=ControllerConfig(scheme=kind),
                  sim=SimConfig(t_end=20.0, dt=0.01, record_interval=0.5))  # fmt: skip
    assert ds.attrs["status"] == "ok" and ds.attrs["plant"] == plant
    if not CONTROLLERS[kind].STATE:  # no estimator: no localization error, it tracks
        assert "loc_error" not in ds and "estimate" not in ds
        trk = ds.track_error.values[:, f.followers].max(axis=1)
        assert trk[-1] < 1e-2
        return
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


@pytest.mark.parametrize("order", ["formation", "shuffled", "reversed"])
def test_single_run_law_paths_equal_batch_paths(order: str) -> None:
    """The single-run paths of the estimator and the stress feedback (row i kept in
    registers along a run of edges with the same i) give, on the followers' rows, exactly
    the numbers of the batch paths, whatever the order of the edges."""
    from slaft.formation import circuit_formation

    f = circuit_formation(40, 3, seed=2)
    n, B = f.n, 3
    edges = np.asarray(f.stress_edges)
    assert (np.diff(edges[:, 0]) >= 0).all() and np.diff(edges[:, 0]).any()  # runs of i
    perm = {"formation": np.arange(len(edges)), "reversed": np.arange(len(edges))[::-1],
            "shuffled": RNG.permutation(len(edges))}[order]  # fmt: skip
    I, J = edges[perm, 0].copy(), edges[perm, 1].copy()
    w = RNG.normal(size=len(I))
    is_leader = np.zeros(n, dtype=bool)
    is_leader[f.leaders] = True
    phat = RNG.normal(size=(n, 3, B)) * 20
    vel = RNG.normal(size=(n, 3, B))
    g = RNG.normal(size=(len(I), 3, B))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    present = np.ones((2 * len(I), B), dtype=bool)
    outs = {}
    for runs in (1, B):
        sl = slice(0, runs)
        P, V, gg = (np.ascontiguousarray(a[:, :, sl]) for a in (phat, vel, g))
        est, F = np.zeros((n, 3, runs)), np.zeros((n, 3, runs))
        L.estimator_rate(P, V, P, None, gg, present[:, sl], I, J, is_leader, 0.7, True, est)
        L.stress_feedback(P, V, P, V, None, I, J, w, is_leader, 1.3, 2.0, F)
        outs[runs] = est[f.followers, :, 0], F[f.followers, :, 0]
    for one, batch in zip(outs[1], outs[B], strict=True):
        np.testing.assert_array_equal(one, batch)
    # and the sums they compute (to round-off)
    d = phat[I, :, 0] - phat[J, :, 0]
    proj = 0.7 * (d - g[:, :, 0] * np.sum(g[:, :, 0] * d, axis=1, keepdims=True))
    est_ref = vel[:, :, 0].copy()
    np.add.at(est_ref, I, -proj)
    np.add.at(est_ref, J, proj)
    np.testing.assert_allclose(outs[1][0], est_ref[f.followers], rtol=1e-12, atol=1e-9)
    fs = w[:, None] * (1.3 * d + 2.0 * (vel[I, :, 0] - vel[J, :, 0]))
    F_ref = np.zeros((n, 3))
    np.add.at(F_ref, I, fs)
    np.add.at(F_ref, J, -fs)
    np.testing.assert_allclose(outs[1][1], F_ref[f.followers], rtol=1e-12, atol=1e-9)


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
    assert S.GIVES and set(S.GIVES) <= {"bearings", "positions"}
    if "bearings" not in S.GIVES:  # a position sensor: no bearing present, fixes in PHAT
        assert not present.any()
        np.testing.assert_array_equal(bus.PHAT, P)  # no rate: the exact positions
    elif S.RECIPROCAL:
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

    k = kernel(scaled_sum, cache=False)  # compiled here: a cached one has no LLVM IR to show

    def caller(x):  # type: ignore[no-untyped-def]
        return k(x, (2.0, 1.0))

    c = njit(**JIT)(caller)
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
    assert "no_cpython_wrapper" not in k._python_twin.targetoptions
    assert k.cache_file is None and kernel(scaled_sum).cache_file is not None
    from slaft.models.plants import matrix

    assert type(pickle.loads(pickle.dumps(matrix.rates))) is Kernel


# ------------------------------------------------------------------------------------ from a file
@pytest.mark.parametrize(
    ("table", "registry"), [("sensing", SENSORS), ("communication", COMMUNICATION)]
)
def test_sensing_and_communication_kinds_come_from_the_registries(table: str, registry) -> None:
    """``[sensing] kind`` / ``[communication] kind`` choose any registered component; a table
    without ``kind`` is the sampled one (as before kinds); a wrong kind or a key of another
    kind is one keyed line."""
    from slaft.errors import ScenarioError
    from slaft.scenario import load_scenario
    from slaft.scenario.schema import scenario_json_schema

    base = load_scenario("paper-2d")
    assert getattr(base, table) is None  # no table: ideal
    for kind in registry:
        # a sensor of positions only goes with a controller that reads positions
        scheme = [] if "bearings" in getattr(registry[kind], "GIVES", ("bearings",)) else [
            "controller.scheme=position-affine"]  # fmt: skip
        scn = load_scenario("paper-2d", [f"{table}.kind={kind}", *scheme])
        assert type(getattr(scn, table)) is registry[kind].Config
    scn = load_scenario("paper-2d", [f"{table}.rate_hz=20"])
    assert type(getattr(scn, table)) is registry["sampled"].Config
    with pytest.raises(ScenarioError, match=rf"^{table}\.kind: must be one of .*got 'nope'"):
        load_scenario("paper-2d", [f"{table}.kind=nope"])
    with pytest.raises(ScenarioError, match=rf"^{table}\.rate_hz: unknown key 'rate_hz'"):
        load_scenario("paper-2d", [f"{table}.kind=ideal", f"{table}.rate_hz=20"])
    schema = scenario_json_schema()
    text = str(schema)
    for kind in registry:
        assert f"'{kind}'" in text


def test_ideal_sensing_from_a_file_is_the_default() -> None:
    """``--set sensing.kind=ideal --set communication.kind=ideal`` runs the same numbers as no
    table at all."""
    sets = ["sim.t_end=2"]
    a = load_scenario_sim(sets)
    b = load_scenario_sim([*sets, "sensing.kind=ideal", "communication.kind=ideal"])
    np.testing.assert_array_equal(a.position.values, b.position.values)
    np.testing.assert_array_equal(a.estimate.values, b.estimate.values)


def load_scenario_sim(sets: list[str]):
    from slaft.scenario import load_scenario

    return load_scenario("paper-2d", sets).simulate()
