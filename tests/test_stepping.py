"""The Python-level loop (slaft.sim.stepping): a Python-stepped plant, registered and chosen
by ``plant.kind``, stepped with the command held and driven by the same compiled
sensing/estimation/control kernels, follows the compiled plant of the same dynamics to first
order in dt; it runs from the Python API, a scenario file and the CLI, a batch run by run."""

from __future__ import annotations

import types
from typing import Literal

import numpy as np
import pytest
from pydantic import Field

from slaft.errors import SimulationError
from slaft.formation import paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import paper_2d_maneuver, paper_3d_maneuver
from slaft.models.plants import PLANTS, unicycle
from slaft.models.plants._common import PlantConfigBase
from slaft.sim import InitialConditions, SimConfig, simulate

NUMPY = "double-integrator-numpy"


def _paper_3d(batch: int | None = None) -> tuple:
    f, m = paper_3d_formation(), paper_3d_maneuver()
    ic = InitialConditions.from_target(f, m, position_std=2.0, estimate_std=4.0, seed=3,
                                       batch=batch)  # fmt: skip
    return f, m, ic


def _difference(a, b) -> float:
    return max(float(np.abs(a[v].values - b[v].values).max()) for v in ("position", "estimate"))


def test_numpy_plant_agrees_with_the_compiled_plant_to_first_order() -> None:
    """``double-integrator-numpy`` (exact steps under the held command) against the compiled
    ``double-integrator`` (command re-evaluated at every RK4 stage) on paper-3d with initial
    errors: the largest position/estimate difference over 4 s halves when dt halves (order
    1: the hold sets it), and both localize alike."""
    f, m, ic = _paper_3d()
    errs = []
    for dt in (0.02, 0.01, 0.005):
        sim = SimConfig(t_end=4.0, dt=dt, record_interval=0.1)
        ref = simulate(f, m, ic, plant="double-integrator", sim=sim)
        ds = simulate(f, m, ic, plant=NUMPY, sim=sim)
        assert ds.attrs["status"] == "ok" and ds.attrs["plant"] == NUMPY
        assert ds.position.shape == ref.position.shape
        assert set(ds.data_vars) == set(ref.data_vars)
        errs.append(_difference(ds, ref))
        loc = ds.loc_error.values[:, f.followers].max(axis=1)
        assert loc[-1] < 0.5 * loc[0]
    ratios = [errs[1] / errs[0], errs[2] / errs[1]]
    assert all(0.4 < r < 0.6 for r in ratios), (errs, ratios)


def test_batch_runs_one_by_one() -> None:
    """A batch of a Python plant is its runs, one after the other: run b of the batch is the
    single run from the same initial state, bit for bit."""
    f, m, ic = _paper_3d(batch=2)
    sim = SimConfig(t_end=1.0, dt=0.01, record_interval=0.1)
    ds = simulate(f, m, ic, plant=NUMPY, sim=sim)
    assert ds.position.dims[0] == "run" and ds.sizes["run"] == 2
    for b in range(2):
        one = InitialConditions(ic.positions[b], ic.estimates[b], ic.headings[b], ic.speeds[b])
        single = simulate(f, m, one, plant=NUMPY, sim=sim)
        for v in ("position", "estimate", "acceleration"):
            np.testing.assert_array_equal(ds[v].values[b], single[v].values)


def test_python_plant_from_a_scenario_file(tmp_path) -> None:
    """``[plant] kind = "double-integrator-numpy"`` in a scenario file (valid in the JSON
    Schema) runs the Python loop; ``sim.method = "solve_ivp"`` is refused in one keyed line."""
    from slaft.errors import ScenarioError
    from slaft.scenario import load_scenario
    from slaft.scenario.schema import scenario_json_schema

    assert NUMPY in str(scenario_json_schema())
    ds = load_scenario("paper-3d", [f"plant.kind={NUMPY}", "plant.max_accel=3",
                                    "sim.t_end=2"]).simulate()  # fmt: skip
    assert ds.attrs["plant"] == NUMPY and ds.attrs["status"] == "ok"
    fol = paper_3d_formation().followers
    assert float(np.nanmax(ds["acceleration"].values[:, fol])) <= 3 + 1e-12
    with pytest.raises((SimulationError, ScenarioError)) as exc:
        load_scenario("paper-3d", [f"plant.kind={NUMPY}", "sim.method=solve_ivp",
                                   "sim.t_end=2"]).simulate()  # fmt: skip
    assert "\n" not in str(exc.value) and "sim.method" in str(exc.value)


class PyUnicycle:
    """The unicycle of Remark rema:2D in plain Python: RK4 over a step with (v, ω) held,
    heading vector renormalised (the compiled plant's state layout and record)."""

    def reset(self, X0: np.ndarray) -> None:
        self.x = np.array(X0, dtype=float)

    def state(self) -> np.ndarray:
        return self.x.copy()

    def signals(self, cmd: np.ndarray):
        h = np.zeros((len(self.x), 3))
        h[:, :2] = self.x[:, 2:4]
        v = cmd[:, 0]
        return self.x[:, :2], v[:, None] * h[:, :2], h, np.abs(v)

    def inputs(self, cmd: np.ndarray) -> np.ndarray:
        return np.concatenate([cmd[:, :2], np.zeros((len(cmd), 2))], axis=1)

    @staticmethod
    def _f(x: np.ndarray, v: np.ndarray, om: np.ndarray) -> np.ndarray:
        return np.stack([v * x[:, 2], v * x[:, 3], -om * x[:, 3], om * x[:, 2]], axis=1)

    def step(self, cmd: np.ndarray, dt: float) -> None:
        v, om = cmd[:, 0], cmd[:, 1]
        x = self.x
        k1 = self._f(x, v, om)
        k2 = self._f(x + 0.5 * dt * k1, v, om)
        k3 = self._f(x + 0.5 * dt * k2, v, om)
        k4 = self._f(x + dt * k3, v, om)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[:, 2:4] /= np.linalg.norm(x[:, 2:4], axis=1, keepdims=True)
        self.x = x


class PyUnicycleConfig(PlantConfigBase):
    kind: Literal["python-unicycle"] = Field(default="python-unicycle", description="test")


def _python_unicycle_module() -> types.ModuleType:
    """A Python plant registered from outside slaft: a module with the stepping contract."""
    mod = types.ModuleType("python_unicycle")
    mod.__dict__.update(
        KIND="python-unicycle", DIM=2, INPUT="unicycle", STEPPING=True, STATE=unicycle.STATE,
        INPUTS=unicycle.INPUTS, V_MIN=0.0, Config=PyUnicycleConfig,
        initial_state=unicycle.initial_state, record_velocity=unicycle.record_velocity,
        result_variables=unicycle.result_variables, stepper=lambda *a: PyUnicycle(),
    )  # fmt: skip
    return mod


@pytest.mark.slow
def test_registered_python_unicycle_reproduces_the_compiled_run(monkeypatch) -> None:
    """A 2-D Python plant registered in PLANTS from outside: against the compiled unicycle
    (inputs re-evaluated at every RK4 stage), the largest position and estimate differences
    stay below 10 cm with dt = 0.01 s over 20 s with initial errors of about 8 m (1 % of
    them), and halve when dt halves (first order: the hold, not the estimator's RK4, sets
    the difference); the estimates converge as in the compiled run."""
    monkeypatch.setitem(PLANTS, "python-unicycle", _python_unicycle_module())
    f, m = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(
        f, m, position_offset=np.full((3, 2), 2.0), estimate_offset=[[6, -5], [-4, 6], [5, 5]]
    )
    errs = []
    for dt in (0.01, 0.005):
        sim = SimConfig(t_end=20.0, dt=dt, record_interval=0.5)
        ref = simulate(f, m, ic, sim=sim)
        ds = simulate(f, m, ic, plant="python-unicycle", sim=sim)
        assert ds.attrs["status"] == "ok" and ds.attrs["plant"] == "python-unicycle"
        assert ds.position.shape == ref.position.shape
        errs.append(_difference(ds, ref))
        loc = ds.loc_error.values[:, f.followers].max(axis=1)
        assert loc[-1] < 0.05 * loc[0]
    assert errs[0] < 0.1
    assert 0.35 < errs[1] / errs[0] < 0.65, errs
