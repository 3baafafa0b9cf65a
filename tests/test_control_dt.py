"""A sampled-data controller (``sim.control_dt``, docs/clarifications.md "A sampled-data
controller"): the command is held over each control period, the estimator's correction of
eq. pos_esti too; the run converges to the continuous one as control_dt → dt, does not depend
on the chunk or batch size, and the compiled and Python-stepped plants of the same dynamics
compute the same discrete scheme."""

from __future__ import annotations

import numpy as np
import pytest

from slaft.errors import ScenarioError, SimulationError
from slaft.formation import paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import paper_2d_maneuver, paper_3d_maneuver
from slaft.scenario import bundled_scenarios, load_scenario
from slaft.sim import InitialConditions, SimConfig, simulate


def _paper_2d(batch: int | None = None) -> tuple:
    f, m = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(f, m, position_std=1.0, estimate_std=4.0, seed=2,
                                       batch=batch)  # fmt: skip
    return f, m, ic


def _difference(a, b) -> float:
    return max(float(np.abs(a[v].values - b[v].values).max()) for v in ("position", "estimate"))


@pytest.mark.parametrize(
    ("value", "what"),
    [(0.015, "not a multiple"), (0.0, "sim.control_dt"), (-0.1, "sim.control_dt"), ("x", "number")],
)
def test_bad_control_dt_is_one_keyed_line(value, what) -> None:
    with pytest.raises(SimulationError, match=what) as exc:
        SimConfig(dt=0.01, control_dt=value)
    assert exc.value.key_str == "sim.control_dt" and "\n" not in str(exc.value)
    assert SimConfig(dt=0.01, control_dt=0.03).control_every == 3
    assert SimConfig(dt=0.005, control_dt=0.1).control_every == 20  # within round-off
    assert SimConfig().control_every == 0


def test_bad_control_dt_in_a_scenario_file(tmp_path) -> None:
    """The file's line is named; solve_ivp with a control period is refused too."""
    text = bundled_scenarios()["paper-2d"][0].read_text(encoding="utf-8")
    path = tmp_path / "my.toml"
    path.write_text(text.replace("[sim]\n", "[sim]\ncontrol_dt = 0.015\n"), encoding="utf-8")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(path))
    msg = str(exc.value)
    assert "\n" not in msg and "sim.control_dt" in msg and "multiple of sim.dt" in msg
    assert "my.toml, line" in msg
    with pytest.raises(ScenarioError, match="sim.control_dt") as exc:
        load_scenario("paper-2d", ["sim.control_dt=0.05", "sim.method=solve_ivp"]).simulate()
    assert "\n" not in str(exc.value)


def test_the_command_is_held_over_each_period() -> None:
    """The unicycle's recorded inputs (v, ω) — its command — are constant inside each period
    of 5 steps and change at every period start; recorded estimates move inside a period
    (dead reckoning with the own velocity)."""
    f, m, ic = _paper_2d()
    sim = SimConfig(t_end=3.0, dt=0.01, record_interval=0.01, control_dt=0.05)
    ds = simulate(f, m, ic, sim=sim)
    fol = f.followers
    for var in ("speed_command", "turn_rate"):
        u = ds[var].values[:-1, fol].reshape(-1, 5, fol.size)  # periods × steps × followers
        assert np.all(u == u[:, :1]), var
        assert np.all(np.abs(np.diff(u[:, 0], axis=0)) > 0), var
    est = ds.estimate.values[:-1, fol].reshape(-1, 5, fol.size, 2)
    assert np.all(np.abs(np.diff(est, axis=1)).max(axis=(1, 2, 3)) > 0)


def test_converges_to_the_continuous_controller() -> None:
    """The largest position/estimate difference from the continuous run (dt = 0.005 s, 10 s)
    halves with the period: first order in control_dt."""
    f, m, ic = _paper_2d()
    sim = SimConfig(t_end=10.0, dt=0.005, record_interval=0.05)
    ref = simulate(f, m, ic, sim=sim)
    errs = []
    for Tc in (0.04, 0.02, 0.01):
        ds = simulate(f, m, ic, sim=SimConfig(**{**sim.as_dict(), "control_dt": Tc}))
        assert ds.attrs["status"] == "ok"
        errs.append(_difference(ds, ref))
    ratios = [errs[1] / errs[0], errs[2] / errs[1]]
    assert all(0.35 < r < 0.65 for r in ratios), (errs, ratios)


def test_independent_of_the_chunk_and_batch_size() -> None:
    """A period straddling chunks keeps its command and correction: chunks of 7 steps (a
    period of 3) give the run of one chunk to round-off (the chunks' start times t0 + s dt
    round as in the continuous loop), and run 0 of a batch is the single run bit for bit."""
    f, m, ic = _paper_2d(batch=2)
    sim = SimConfig(t_end=2.0, dt=0.01, record_interval=0.01, control_dt=0.03)
    ds = simulate(f, m, ic, sim=sim)
    one = InitialConditions(ic.positions[0], ic.estimates[0], ic.headings[0])
    single = simulate(f, m, one, sim=sim)
    chunked = simulate(f, m, one, sim=SimConfig(**{**sim.as_dict(), "chunk_steps": 7}))
    for v in ("position", "estimate", "speed_command"):
        np.testing.assert_array_equal(ds[v].values[0], single[v].values)
        np.testing.assert_allclose(chunked[v].values, single[v].values, rtol=0, atol=1e-12)


def test_python_and_compiled_plants_compute_the_same_scheme() -> None:
    """With the command held over the period, RK4 is exact for the compiled double
    integrator (and for the estimator's dead reckoning, linear in t), as the numpy plant's
    steps are: the two agree to round-off, and the numpy plant's inputs are held too."""
    f, m = paper_3d_formation(), paper_3d_maneuver()
    ic = InitialConditions.from_target(f, m, position_std=2.0, estimate_std=4.0, seed=3)
    sim = SimConfig(t_end=3.0, dt=0.01, record_interval=0.01, control_dt=0.04)
    ref = simulate(f, m, ic, plant="double-integrator", sim=sim)
    ds = simulate(f, m, ic, plant="double-integrator-numpy", sim=sim)
    assert _difference(ds, ref) < 1e-9
    fol = f.followers
    u = ds["acceleration"].values[:-1, fol].reshape(-1, 4, fol.size)
    assert np.all(u == u[:, :1]) and np.all(np.abs(np.diff(u[:, 0], axis=0)) > 0)
