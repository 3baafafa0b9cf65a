"""A Python-level loop for plants that step themselves (e.g. a flight-dynamics library).

The plant is an object, not compiled kernels: it advances its own state over a step with
the command held (zero-order hold), and reports its followers' positions, velocities, unit
headings and speeds.  Sensing, communication, the controller's command and its on-board
estimator are the *same* compiled kernels as in the compiled loop (:mod:`slaft.sim.loop`,
``sense_and_command``, ``sense_and_estimate``, ``step_start``).

Per step of length dt (docs/architecture.md, "The Python-level loop"):

1. the bus at t from the plant; sensor/communication step start; the command CMD(t)
   (held over the step); the estimator rate k1;
2. the plant steps dt/2 with CMD held; k2, k3 at t + dt/2 (positions and velocities of the
   plant there, the RK4 stage estimates);
3. the plant steps dt/2 more; k4 at t + dt; p̂ += dt/6 (k1 + 2 k2 + 2 k3 + k4).

So the estimator is integrated by RK4 along the plant's own trajectory (sampled at the
step's start, middle and end), consistently with the compiled loop; the only difference from
the compiled loop is the held command, an O(dt) change of the trajectory.
"""

from __future__ import annotations

import time as _time
from typing import Any, Protocol

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from ..control import ControllerConfig
from ..errors import SimulationError
from ..formation.graph import Formation
from ..maneuver.plan import AffineManeuver
from ..models.plants import plant_modules
from .compile import loop_options, notice_if_cold
from .engine import InitialConditions, SimConfig, _grid, _prepare, record_times
from .randomness import run_streams
from .results import Record, build_dataset
from .signals import Memory
from .status import ST_COLLISION, ST_DIVERGED, ST_OK

__all__ = ["SteppingPlant", "simulate_stepping"]


class SteppingPlant(Protocol):
    """A plant that steps itself (a Python object).

    Besides the methods below it has the plant module's constants and record functions
    (``KIND``, ``DIM``, ``INPUT``, ``STATE``, ``INPUTS``, ``V_MIN``, ``initial_state``,
    ``record_velocity``, ``result_variables``; :mod:`slaft.models.plants.template`), e.g.
    by delegating them to the compiled plant of the same state layout.
    """

    KIND: str
    DIM: int
    INPUT: str
    STATE: tuple[str, ...]

    def reset(self, X0: NDArray[np.float64]) -> None:
        """Start from the follower states ``X0`` (n_f, len(STATE))."""

    def state(self) -> NDArray[np.float64]:
        """The follower states now, (n_f, len(STATE))."""

    def signals(self, cmd: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Positions, velocities (under the command ``cmd`` (n_f, 4)), unit headings
        (n_f, 3 — 2-D: z = 0) and speeds (n_f,) of the followers now."""

    def step(self, cmd: NDArray[np.float64], dt: float) -> None:
        """Advance by ``dt`` with ``cmd`` held."""

    def inputs(self, cmd: NDArray[np.float64]) -> NDArray[np.float64]:
        """The recorded inputs (``INPUTS``) under the command ``cmd``, (n_f, len(INPUTS))."""


def _interface(plant: SteppingPlant) -> Any:
    """A registered compiled plant with the same dimension and command (for the loop module:
    only its DIM and INPUT are used by the stepping kernels)."""
    for m in plant_modules().values():
        if m.DIM == plant.DIM and m.INPUT == plant.INPUT:
            return m
    raise SimulationError(f"no controller interface for a {plant.DIM}-D {plant.INPUT!r} plant")


@loop_options(serial=True)  # slaft's LLVM options, should the loop compile
def simulate_stepping(
    formation: Formation,
    maneuver: AffineManeuver,
    initial: InitialConditions,
    plant: SteppingPlant,
    *,
    controller: Any | None = None,
    sensor: Any | None = None,
    communication: Any | None = None,
    sim: SimConfig | None = None,
) -> xr.Dataset:
    """Simulate one run with a self-stepping ``plant``; the result as :func:`simulate`'s.

    Events: non-finite states (``diverged``) and neighbours closer than the safety distance
    (``collision``) are checked after each step.
    """
    controller = controller if controller is not None else ControllerConfig()
    sim = sim or SimConfig()
    if initial.batch != 1 or initial.batched:
        raise SimulationError("simulate_stepping runs one run (no batch axis)")
    iface = _interface(plant)
    s = _prepare(
        formation, maneuver, iface.KIND, None, controller, sensor, communication, initial,
        sim, None, None,
    )  # fmt: skip
    loop = notice_if_cold(iface, s.controller, s.sensor, s.comm, False)
    f = s.formation
    n, nf, d = f.n, f.n_f, f.d
    S_p = len(plant.STATE)
    X0 = s.X0[0]
    plant.reset(X0[:, :S_p].copy())
    phat = np.ascontiguousarray(X0[:, S_p:, None])  # (n_f, n_e, 1): the estimator's state
    n_e = phat.shape[1]  # d, or 0 for a controller without an estimator
    fol = f.followers
    W = np.zeros((loop.N_BUS, n, 3, 1))
    ms = f.sensing_edges.shape[0]
    g = np.zeros((ms if s.sensor.RECIPROCAL else 2 * ms, 3, 1))  # docs/architecture.md
    present = np.ones((2 * ms, 1), dtype=np.bool_)
    ws = loop.workspace(s.par, n, 1)
    CMD = np.zeros((nf, 4, 1))
    T = np.zeros((3, n, 3))
    mem = Memory(
        *(
            tuple(np.zeros((1, *shape, 1)) for shape in c.memory(cfg, f, sim))
            for c, cfg in ((s.sensor, s.sensor_config), (s.comm, s.comm_config))
        )
    )
    streams = run_streams(*s.keys) if (s.sensor.PURPOSES or s.comm.PURPOSES) else None
    N, re, dt = sim.n_steps, sim.record_every, sim.dt
    t_rec = record_times(sim)
    recX = np.full((1, t_rec.size, nf, S_p + n_e), np.nan)
    recU = np.full((1, t_rec.size, nf, len(plant.INPUTS)), np.nan)
    status, ev_t, ev = ST_OK, np.nan, (-1, -1)
    k = [np.zeros((nf, n_e, 1)) for _ in range(4)]
    cmd = np.zeros((nf, 4))
    grid = _grid(maneuver, 0.5 * dt * np.arange(2 * N + 1))
    safety2 = sim.safety_distance**2
    e = f.edges
    t_start = _time.perf_counter()

    def bus_at(i_half: int, est: NDArray) -> None:
        loop.targets(*(a[i_half] for a in grid), s.r, T)
        P, V, H, SPD = plant.signals(cmd)
        W[loop.B_P, fol, :d, 0] = P[:, :d]
        W[loop.B_VEL, fol, :d, 0] = V[:, :d]
        W[loop.B_H, fol, :, 0] = H
        W[loop.B_SPD, fol, 0, 0] = SPD
        loop.leaders_and_estimates(T, s.G, est, 0, s.par, W)  # after P: an estimator-less
        # controller's estimates are the true positions

    def rate(t: float, est: NDArray, out: NDArray) -> None:
        loop.leaders_and_estimates(T, s.G, est, 0, s.par, W)
        loop.sense_and_estimate(t, s.G, s.par, mem, W, g, present, s.rows, ws, out, 0, 0)

    for step in range(N + 1):
        t = step * dt
        chunk = step % sim.chunk_steps
        if chunk == 0 and streams is not None:
            n_ch = min(sim.chunk_steps, N - step) or 1
            draws = tuple(
                tuple(_block(a) for a in c.draws(cfg, f, sim, streams, step, n_ch))
                for c, cfg in ((s.sensor, s.sensor_config), (s.comm, s.comm_config))
            )
        elif chunk == 0:
            draws = ((), ())
        bus_at(2 * step, phat)
        loop.step_start(t, step, chunk, 0, s.G, s.par, mem, draws, W, g, present)
        loop.sense_and_command(t, T, s.G, s.par, mem, W, g, present, s.rows, ws, CMD, 0)
        cmd[:] = CMD[:, :, 0]
        bus_at(2 * step, phat)  # velocities under the command
        if step % re == 0 or step == N:
            slot = (step + re - 1) // re
            recX[0, slot, :, :S_p] = plant.state()
            recX[0, slot, :, S_p:] = phat[:, :, 0]
            recU[0, slot] = plant_inputs(plant, cmd)
        if step == N:
            break
        rate(t, phat, k[0])
        plant.step(cmd, 0.5 * dt)
        bus_at(2 * step + 1, phat)
        rate(t + 0.5 * dt, phat + 0.5 * dt * k[0], k[1])
        rate(t + 0.5 * dt, phat + 0.5 * dt * k[1], k[2])
        plant.step(cmd, 0.5 * dt)
        bus_at(2 * step + 2, phat)
        rate(t + dt, phat + dt * k[2], k[3])
        phat = phat + dt / 6.0 * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
        x = plant.state()
        if not (np.isfinite(x).all() and np.isfinite(phat).all()):
            status, ev_t, ev = ST_DIVERGED, t + dt, (int(fol[0]), -1)
            break
        pos = W[loop.B_P, :, :d, 0]
        close = np.flatnonzero(((pos[e[:, 1]] - pos[e[:, 0]]) ** 2).sum(-1) < safety2)
        if close.size:
            i, j = e[close[0]]
            status, ev_t, ev = ST_COLLISION, t + dt, (int(i), int(j))
            break
    wall = _time.perf_counter() - t_start
    rec = Record(
        t_rec, recX, recU, np.array([status]), np.array([ev_t]), np.array([ev]),
        (None, float(s.lim[0]), float(s.lim[1]), float(sim.alpha_max_deg), None), wall,
    )  # fmt: skip
    return build_dataset(
        f, maneuver, plant, s.plant_config, s.controller, s.controller_config, sim, rec,
        batched=False,
    )  # fmt: skip


def _block(a: NDArray) -> NDArray:
    """(1, ...) runs first -> (1 block, ..., 1 run)."""
    return np.ascontiguousarray(np.moveaxis(a, 0, -1)[None])


def plant_inputs(plant: SteppingPlant, cmd: NDArray) -> NDArray:
    """The recorded inputs under ``cmd``."""
    return np.asarray(plant.inputs(cmd), dtype=float)
