"""Simulation core: the closed loop obeys the paper's error equations; studies converge;
every run status is produced by a constructed case."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from slaft.analysis import summarize
from slaft.control import ControllerConfig
from slaft.errors import SimulationError
from slaft.formation import (
    bearing_laplacian_ff,
    paper_2d_formation,
    paper_3d_formation,
    stress_matrix,
)
from slaft.maneuver.plan import paper_2d_maneuver, paper_3d_maneuver
from slaft.sim import InitialConditions, SimConfig, engine, simulate

FOLLOWERS_2D = np.array([[-30.0, -20.0], [-30.0, 0.0], [-30.0, 20.0]])
EST_OFFSET_2D = np.array([[8.0, -6.0], [-5.0, 7.0], [6.0, 6.0]])
POS_OFFSET_3D = np.array([[5, -3, 2], [-4, 4, -2], [3, 3, 3], [-3, -5, 1], [2, -2, -4]], float)
EST_OFFSET_3D = np.array([[6, -3, 2], [-4, 5, -2], [3, 3, -5], [-3, -5, 4], [5, -2, -4]], float)


def ic_2d() -> InitialConditions:
    """Collinear followers behind the formation, heading +x, estimates ~10 m off."""
    return InitialConditions(FOLLOWERS_2D, FOLLOWERS_2D + EST_OFFSET_2D, np.zeros(3))


def ic_3d() -> InitialConditions:
    return InitialConditions.from_target(
        paper_3d_formation(), paper_3d_maneuver(), position_offset=POS_OFFSET_3D,
        estimate_offset=EST_OFFSET_3D,
    )  # fmt: skip


@pytest.fixture(scope="module")
def run3d() -> xr.Dataset:
    """The paper-like 3-D study (docs/clarifications.md §9), matrix model, full feedforward."""
    return simulate(
        paper_3d_formation(), paper_3d_maneuver(), ic_3d(),
        controller=ControllerConfig(k_delta=1, k_p=1, k_v=2),
        sim=SimConfig(t_end=170, dt=0.005, record_interval=0.1),
    )  # fmt: skip


@pytest.fixture(scope="module")
def run2d() -> xr.Dataset:
    return simulate(
        paper_2d_formation(), paper_2d_maneuver(), ic_2d(),
        controller=ControllerConfig(k_delta=1, k_p=1), sim=SimConfig(t_end=170, dt=0.01),
    )  # fmt: skip


def follower_delta(ds: xr.Dataset, fol: np.ndarray) -> np.ndarray:
    return (ds.estimate - ds.position).values[:, fol]


# ------------------------------------------------------------------------------ error dynamics
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("k_p", [0.5, 2.0])
def test_estimator_error_obeys_bearing_laplacian_dynamics(dim: int, k_p: float) -> None:
    """eq. Esti_error1: δ̇_f = -k_δ L_Bff(t) δ_f, whatever the controller does."""
    f = paper_2d_formation() if dim == 2 else paper_3d_formation()
    man = paper_2d_maneuver() if dim == 2 else paper_3d_maneuver()
    ic = ic_2d() if dim == 2 else ic_3d()
    dt, k_delta = 0.002, 0.7
    ds = simulate(
        f, man, ic, controller=ControllerConfig(k_delta=k_delta, k_p=k_p),
        sim=SimConfig(t_end=4.0, dt=dt, record_interval=dt),
    )  # fmt: skip
    delta = follower_delta(ds, f.followers).reshape(ds.time.size, -1)
    lff = bearing_laplacian_ff(f, ds.position.values)
    ddelta = (delta[2:] - delta[:-2]) / (2 * dt)
    pred = -k_delta * np.einsum("tij,tj->ti", lff[1:-1], delta[1:-1])
    scale = np.abs(pred).max()
    resid = np.abs(ddelta - pred).max() / scale
    assert scale > 1.0  # the error is far from converged: the check is not vacuous
    assert resid < 1e-4


def test_full_feedforward_gives_ev_dot_equal_minus_f() -> None:
    """Full feedforward: ė_vi = -f_i exactly (O(dt²) finite differences; clarifications §2)."""
    f, man = paper_3d_formation(), paper_3d_maneuver()
    dt, k_p, k_v = 0.002, 1.0, 2.0
    ds = simulate(
        f, man, ic_3d(), controller=ControllerConfig(k_p=k_p, k_v=k_v),
        sim=SimConfig(t_end=3.0, dt=dt, record_interval=dt),
    )  # fmt: skip
    t = ds.time.values
    _, dps, _ = man.targets(f.nominal, t)
    vel = ds.velocity.values
    ev = vel - dps
    dev = (ev[2:] - ev[:-2]) / (2 * dt)
    om = stress_matrix(f)
    est = ds.estimate.values
    fvec = k_p * np.einsum("ij,tjc->tic", om, est) + k_v * np.einsum("ij,tjc->tic", om, vel)
    fol = f.followers
    pred = -fvec[1:-1, fol]
    scale = np.abs(pred).max()
    assert scale > 1.0
    assert np.abs(dev[:, fol] - pred).max() / scale < 1e-4


# ------------------------------------------------------------------------------ studies
def test_paper_3d_study_converges(run3d: xr.Dataset) -> None:
    s = summarize(run3d)
    assert s["status"] == "ok"
    assert s["final_localization_error"] < 1e-6
    assert s["final_tracking_error"] < 1e-6
    assert s["max_tracking_error"] > 1.0  # it started far off
    assert s["pe_holds"] is True
    lo, hi = s["speed_range"]
    assert 5 < lo < hi < 25


def test_paper_2d_study_converges(run2d: xr.Dataset) -> None:
    s = summarize(run2d)
    assert s["status"] == "ok"
    assert s["final_localization_error"] < 1e-6
    assert s["final_tracking_error"] < 1e-3
    assert s["pe_holds"] is True
    # the tracking rate is only k_p λ_min(Ω_ff) ≈ 0.068 1/s: still visible at 100 s
    assert float(run2d.track_error.sel(time=100.0).max()) > 1e-3


def test_prism_without_extra_sensing_edges_does_not_localize() -> None:
    """The three rungs stay parallel, L_Bff(p*(t)) is singular: PE fails (clarifications §9)."""
    f = paper_2d_formation(sensing_edges=False)
    ds = simulate(f, paper_2d_maneuver(), ic_2d(), sim=SimConfig(t_end=170, dt=0.01))
    s = summarize(ds)
    assert s["status"] == "ok"
    assert s["pe_holds"] is False
    assert s["pe_alpha"] < 1e-6
    assert s["final_localization_error"] > 1e-2
    assert s["rate_bound"] == 0.0
    assert float(ds.eig_LBff.isel(time=-1, eig=0)) < 1e-6


def test_sixstate_model_reproduces_matrix_model(run3d: xr.Dataset) -> None:
    """Eq. 3d_unicycle driven by (T, L, ϱ) follows eq. 3D_unicycle_matrix (clarifications §3)."""
    ds6 = simulate(
        paper_3d_formation(), paper_3d_maneuver(), ic_3d(), plant="sixstate",
        controller=ControllerConfig(k_delta=1, k_p=1, k_v=2),
        sim=SimConfig(t_end=170, dt=0.005, record_interval=0.1),
    )  # fmt: skip
    assert ds6.attrs["status"] == "ok"
    diff = float(np.abs(ds6.position - run3d.position).max())
    assert diff <= 1e-6
    np.testing.assert_allclose(ds6.thrust, run3d.thrust, atol=1e-6)


def test_feedforward_variants_are_ordered() -> None:
    """full < paper < none in tracking error during the maneuver (docs/clarifications.md §2)."""
    f, man = paper_3d_formation(), paper_3d_maneuver()
    ic = InitialConditions.from_target(f, man)  # start on target, exact estimates
    errs = {}
    for ff in ("full", "paper", "none"):
        ds = simulate(
            f,
            man,
            ic,
            controller=ControllerConfig(feedforward=ff),
            sim=SimConfig(t_end=90, dt=0.01, record_interval=0.5),
        )
        errs[ff] = float(ds.track_error.max())
    assert errs["full"] < 1e-8
    assert errs["paper"] > 1e-3
    assert errs["none"] > errs["paper"]


def test_heading_feedforward_desired_beats_paper_constant() -> None:
    f, man = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(f, man)
    errs = {}
    for hff in ("desired", "paper"):
        ds = simulate(
            f,
            man,
            ic,
            controller=ControllerConfig(heading_feedforward=hff),
            sim=SimConfig(t_end=120, dt=0.01, record_interval=0.5),
        )
        errs[hff] = float(ds.track_error.max())
    assert errs["desired"] < 0.1 * errs["paper"]


def test_perturbed_scheme_converges_and_extra_term_breaks_error_equation() -> None:
    f, man = paper_3d_formation(), paper_3d_maneuver()
    dt = 0.002
    res = {}
    for extra in (True, False):
        ds = simulate(
            f, man, ic_3d(),
            controller=ControllerConfig(scheme="perturbed", extra_estimator_term=extra),
            sim=SimConfig(t_end=2.0, dt=dt, record_interval=dt),
        )  # fmt: skip
        delta = follower_delta(ds, f.followers).reshape(ds.time.size, -1)
        lff = bearing_laplacian_ff(f, ds.position.values)
        ddelta = (delta[2:] - delta[:-2]) / (2 * dt)
        pred = -np.einsum("tij,tj->ti", lff[1:-1], delta[1:-1])
        res[extra] = np.abs(ddelta - pred).max() / np.abs(pred).max()
    assert res[False] < 1e-4
    assert res[True] > 1e-2
    ds = simulate(
        f,
        man,
        ic_3d(),
        controller=ControllerConfig(scheme="perturbed"),
        sim=SimConfig(t_end=170, dt=0.005, record_interval=0.5),
    )
    s = summarize(ds)
    assert s["status"] == "ok"
    assert s["final_localization_error"] < 1e-6
    assert s["final_tracking_error"] < 1e-6


# ------------------------------------------------------------------------------ engine paths
@pytest.mark.parametrize("batch", [3, 19])
def test_batch_equals_single_runs(batch: int) -> None:
    """Runs are the innermost axis of the compiled loop (blocks of runs, padded): each run
    of a batch is bit-identical to the same run alone."""
    f, man = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(
        f, man, position_std=1.0, estimate_std=2.0, seed=1, batch=batch
    )
    cfg = SimConfig(t_end=20, dt=0.01, record_interval=0.5, record_eigenvalues=True)
    dsb = simulate(f, man, ic, sim=cfg)
    assert dsb.position.dims == ("run", "time", "agent", "axis")
    assert list(dsb.status.values) == ["ok"] * batch
    for k in sorted({0, batch // 2, batch - 1}):
        one = InitialConditions(ic.positions[k], ic.estimates[k], ic.headings[k])
        ds1 = simulate(f, man, one, sim=cfg)
        np.testing.assert_array_equal(dsb.position.isel(run=k).values, ds1.position.values)
        np.testing.assert_array_equal(dsb.eig_LBff.isel(run=k).values, ds1.eig_LBff.values)
    assert not np.allclose(dsb.position.isel(run=0), dsb.position.isel(run=1))


@pytest.mark.parametrize("plant", ["matrix", "sixstate"])
def test_3d_batch_equals_single_runs(plant: str) -> None:
    """The same in 3-D (a single run takes the kernels' one-run branch, a batch the loop
    over runs: docs/performance.md), for the fixed-wing plants with velocity feedback."""
    f, man = paper_3d_formation(), paper_3d_maneuver()
    ic = InitialConditions.from_target(f, man, position_std=1.0, estimate_std=2.0, seed=3,
                                       batch=3)  # fmt: skip
    cfg = SimConfig(t_end=4, dt=0.005, record_interval=0.25, record_eigenvalues=False)
    ctrl = ControllerConfig(k_delta=1, k_p=1, k_v=2)
    dsb = simulate(f, man, ic, plant=plant, controller=ctrl, sim=cfg)
    assert list(dsb.status.values) == ["ok"] * 3
    for k in (0, 2):
        one = InitialConditions(ic.positions[k], ic.estimates[k], ic.headings[k],
                                None if ic.speeds is None else ic.speeds[k])  # fmt: skip
        ds1 = simulate(f, man, one, plant=plant, controller=ctrl, sim=cfg)
        for var in ("position", "estimate", "velocity"):
            np.testing.assert_array_equal(dsb[var].isel(run=k).values, ds1[var].values)
    assert not np.allclose(dsb.position.isel(run=0), dsb.position.isel(run=2))


def test_batch_run_stops_alone() -> None:
    """A run of a batch that hits an event stops; the others go on to t_end."""
    f, man = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(f, man, seed=2, batch=2)
    pos = ic.positions.copy()
    # run 1: follower 3 starts 0.3 m from leader 0
    pos[1, 0] = man.targets(f.nominal[[0]], [0.0])[0][0, 0] + [0.3, 0.0]
    ic2 = InitialConditions(pos, ic.estimates, ic.headings)
    ds = simulate(f, man, ic2, sim=SimConfig(t_end=5, dt=0.01, safety_distance=1.0))
    assert list(ds.status.values) == ["ok", "collision"]
    assert np.isfinite(ds.position.isel(run=0).values).all()
    assert np.isnan(ds.position.isel(run=1, time=-1).values).all()


def test_batch_summary_one_row_per_run() -> None:
    """summarize() of a batch: one dict per run, each equal to the summary of that run alone
    (status sentence included); eigenvalues are recorded for single runs, not for batches."""
    f, man = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(f, man, position_std=1.0, seed=2, batch=2)
    pos = ic.positions.copy()
    pos[1, 0] = man.targets(f.nominal[[0]], [0.0])[0][0, 0] + [0.3, 0.0]  # run 1 collides
    cfg = SimConfig(t_end=12, dt=0.01, safety_distance=1.0)
    ds = simulate(f, man, InitialConditions(pos, ic.estimates, ic.headings), sim=cfg)
    assert "eig_LBff" not in ds
    assert ds.status_message.values[0] == "Success: the run reached t_end."
    rows = summarize(ds)
    assert isinstance(rows, list) and [r["status"] for r in rows] == ["ok", "collision"]
    for k in range(2):
        one = simulate(f, man, InitialConditions(pos[k], ic.estimates[k], ic.headings[k]), sim=cfg)
        assert "eig_LBff" in one
        single = summarize(one)
        assert isinstance(single, dict)
        assert rows[k]["status_message"] == single["status_message"] == one.attrs["status_message"]
        for key, v in single.items():
            if key != "wall_time_s":
                assert rows[k][key] == v, key
    assert "safety distance" in rows[1]["status_message"]
    assert ds.attrs["status"] == "mixed"  # the batch's own attributes are untouched
    # steady errors: RMS over followers and the last steady_window seconds
    trk = one.track_error.sel(agent=f.followers).where(one.time >= one.time[-1] - 5.0, drop=True)
    s5 = summarize(one, steady_window=5.0)
    assert isinstance(s5, dict)
    assert s5["steady_tracking_rms"] == pytest.approx(float(np.sqrt((trk**2).mean())), rel=1e-12)


def test_solve_ivp_agrees_with_rk4() -> None:
    f, man = paper_3d_formation(), paper_3d_maneuver()
    kw = dict(controller=ControllerConfig(), plant="matrix")
    a = simulate(f, man, ic_3d(), sim=SimConfig(t_end=10, dt=0.005, record_interval=0.5), **kw)
    b = simulate(
        f,
        man,
        ic_3d(),
        sim=SimConfig(t_end=10, dt=0.005, record_interval=0.5, method="solve_ivp"),
        **kw,
    )
    assert b.attrs["status"] == "ok"
    assert float(np.abs(a.position - b.position).max()) < 1e-5


def test_netcdf_round_trip(run3d: xr.Dataset, tmp_path) -> None:
    path = tmp_path / "r.nc"
    run3d.to_netcdf(path, engine="h5netcdf")
    back = xr.open_dataset(path, engine="h5netcdf")
    assert set(back.data_vars) == set(run3d.data_vars)
    np.testing.assert_array_equal(back.position.values, run3d.position.values)
    assert summarize(back) == {**summarize(run3d), "wall_time_s": summarize(back)["wall_time_s"]}
    assert json.loads(back.attrs["stage_names"])[0] == "cruise"


# ------------------------------------------------------------------------------ run status
def test_status_collision() -> None:
    # the closest desired neighbours are 10.5 m apart: a 12 m safety distance is violated
    ds = simulate(
        paper_2d_formation(),
        paper_2d_maneuver(),
        ic_2d(),
        sim=SimConfig(t_end=170, dt=0.01, safety_distance=12.0),
    )
    assert ds.attrs["status"] == "collision"
    assert "closer than the safety distance 12 m" in ds.attrs["status_message"]
    pair = json.loads(ds.attrs["event_agents"])
    assert len(pair) == 2
    t_ev = ds.attrs["event_time"]
    assert ds.time.values[-1] <= t_ev < 170
    pos = ds.position.values[-1]
    assert np.isfinite(ds.position.values).all()
    assert np.linalg.norm(pos[pair[0]] - pos[pair[1]]) < 13.0


def test_status_stall() -> None:
    ds = simulate(
        paper_3d_formation(),
        paper_3d_maneuver(),
        ic_3d(),
        sim=SimConfig(t_end=60, dt=0.005, v_min=14.0),
    )
    assert ds.attrs["status"] == "stall"
    assert "v_min = 14 m/s" in ds.attrs["status_message"]
    assert float(ds.speed.isel(agent=ds.is_leader.values == 0).min()) > 14.0 - 0.5


def test_status_singular() -> None:
    ds = simulate(
        paper_3d_formation(),
        paper_3d_maneuver(),
        ic_3d(),
        sim=SimConfig(t_end=60, dt=0.005, alpha_max_deg=4.0),
    )
    assert ds.attrs["status"] == "singular"
    assert "±4°" in ds.attrs["status_message"]


def test_status_diverged(monkeypatch) -> None:
    # RK4 is unstable for k_δ λ_max(L_Bff) dt ≫ 2.8, which simulate() refuses up front
    # (test_stiff_gains_are_refused); with that check and the stall test bypassed (so that
    # the negative speed commands that follow do not stop it first) the estimate blows up
    # and the kernel reports it
    monkeypatch.setattr(engine, "_check_step", lambda *a, **k: None)
    sim = SimConfig(t_end=10, dt=0.01)
    object.__setattr__(sim, "v_min", -1e300)  # below what SimConfig accepts
    ds = simulate(
        paper_2d_formation(),
        paper_2d_maneuver(),
        ic_2d(),
        controller=ControllerConfig(k_delta=1e4),
        sim=sim,
    )
    assert ds.attrs["status"] == "diverged"
    assert "non-finite" in ds.attrs["status_message"]
    assert np.isfinite(ds.position.values).all()


def test_stiff_gains_are_refused() -> None:
    f, man = paper_2d_formation(), paper_2d_maneuver()
    with pytest.raises(SimulationError, match=r"sim.dt = 0.01 s is too large for the gains"):
        simulate(f, man, ic_2d(), controller=ControllerConfig(k_delta=1e4))
    with pytest.raises(SimulationError, match=r"k_p·λ_max\(Ω_ff\)"):
        simulate(f, man, ic_2d(), controller=ControllerConfig(k_p=1e4))


def test_bad_setups_raise_simulation_error() -> None:
    f, man = paper_2d_formation(), paper_2d_maneuver()
    with pytest.raises(SimulationError, match=r"^plant\.kind: \"matrix\" is a 3-D plant; a 2-D"):
        simulate(f, man, ic_2d(), plant="matrix")
    with pytest.raises(SimulationError, match="initial.estimates must have shape"):
        simulate(f, man, InitialConditions(FOLLOWERS_2D, np.zeros((2, 2)), np.zeros(3)))
    with pytest.raises(SimulationError, match="non-finite"):
        InitialConditions(FOLLOWERS_2D * np.nan, FOLLOWERS_2D, np.zeros(3))
    with pytest.raises(SimulationError, match="sim.dt"):
        SimConfig(t_end=1, dt=0)
    with pytest.raises(SimulationError, match="k_p"):
        ControllerConfig(k_p=-1)
    with pytest.raises(SimulationError, match="initial.speeds are required"):
        InitialConditions(np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(SimulationError, match="v_min"):
        simulate(paper_3d_formation(), paper_3d_maneuver(), ic_3d(), sim=SimConfig(v_min=20.0))


def test_norm_last_is_numpys_norm_bit_for_bit() -> None:
    """The record's norms (speed, errors, neighbour distances) are np.linalg.norm's numbers."""
    from slaft._array import norm_last

    rng = np.random.default_rng(3)
    for shape in [(7, 3), (4, 11, 9, 3), (5, 2), (3, 6, 2)]:
        a = rng.normal(size=shape) * rng.lognormal(0.0, 3.0, size=shape)
        assert np.array_equal(norm_last(a), np.linalg.norm(a, axis=-1))
