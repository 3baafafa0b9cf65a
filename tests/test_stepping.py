"""The Python-level loop (slaft.sim.stepping): a plant written in plain Python, stepped with
the command held, driven by the same compiled sensing/estimation/control kernels, follows
the compiled run to first order in dt."""

from __future__ import annotations

import numpy as np
import pytest

from slaft.formation import paper_2d_formation
from slaft.maneuver.plan import paper_2d_maneuver
from slaft.models.plants import unicycle
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim.stepping import simulate_stepping


class PyUnicycle:
    """The unicycle of Remark rema:2D in plain Python: RK4 over a step with (v, ω) held,
    heading vector renormalised (the compiled plant's state layout and record)."""

    KIND = "python-unicycle"
    DIM = 2
    INPUT = "unicycle"
    STATE = unicycle.STATE
    INPUTS = unicycle.INPUTS
    V_MIN = 0.0
    record_velocity = staticmethod(unicycle.record_velocity)
    result_variables = staticmethod(unicycle.result_variables)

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


@pytest.mark.slow
def test_python_plant_reproduces_the_compiled_run() -> None:
    """Held inputs (zero-order hold over a step) change the trajectory by O(dt): against the
    compiled run (inputs re-evaluated at every RK4 stage), the largest position and estimate
    differences stay below 10 cm with dt = 0.01 s over 20 s with initial errors of about
    8 m (1 % of them), and halve when dt halves (first order: the hold, not the estimator's
    RK4, sets the difference); the estimates converge as in the compiled run."""
    f, m = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(
        f, m, position_offset=np.full((3, 2), 2.0), estimate_offset=[[6, -5], [-4, 6], [5, 5]]
    )
    errs = []
    for dt in (0.01, 0.005):
        sim = SimConfig(t_end=20.0, dt=dt, record_interval=0.5)
        ref = simulate(f, m, ic, sim=sim)
        ds = simulate_stepping(f, m, ic, PyUnicycle(), sim=sim)
        assert ds.attrs["status"] == "ok" and ds.attrs["plant"] == "python-unicycle"
        assert ds.position.shape == ref.position.shape
        e = max(float(np.abs(ds[v].values - ref[v].values).max()) for v in ("position", "estimate"))
        errs.append(e)
        loc = ds.loc_error.values[:, f.followers].max(axis=1)
        assert loc[-1] < 0.05 * loc[0]
    assert errs[0] < 0.1
    assert 0.35 < errs[1] / errs[0] < 0.65, errs
