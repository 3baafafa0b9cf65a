"""The simulation engine: set-up validation and the chunked RK4 loop over components.

:func:`simulate` is one function over explicit parts: a formation (with stresses), a
maneuver, the components (plant, controller with its estimator, sensor, communication; see
``docs/architecture.md``), initial conditions and run settings.  The time loop runs compiled
(:mod:`slaft.sim.loop`, generated per combination by :mod:`slaft.sim.compile`), in chunks,
so that progress can be reported between chunks; one code path serves a single run and a
batch of B runs.  The result Dataset is built by :mod:`slaft.sim.results`.
"""

from __future__ import annotations

import time as _time
import weakref
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from types import ModuleType
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray
from pydantic import ValidationError

from .._config import error_key, error_message
from .._validate import check_type
from ..control import CONTROLLERS, ControllerConfig, ControllerSettings
from ..errors import SimulationError
from ..formation.graph import Formation
from ..maneuver.plan import Maneuver
from ..models.airframe import Airframe
from ..models.plants import PLANTS, default_kind, get_plant, is_stepping
from ..models.plants.interface import interface
from ..models.plants.template import COMMANDS
from .communication import COMMUNICATION
from .compile import compiled, loop_for, loop_options, notice_if_cold
from .config import SimConfig, effective_v_min
from .cost import check_memory, estimate_cost
from .inputs import (
    InitialConditions,
    check_assumption1_holds,
    check_command_kind,
    check_controller_setup,
    check_initial_state,
    check_maneuver,
    check_sensor_kind,
    velocity_angles,
)
from .randomness import run_keys, run_streams
from .results import MAX_EIG_SIZE, Record, build_dataset
from .sensors import SENSORS
from .signals import Graph, Memory, Parameters
from .status import ST_DIVERGED, ST_OK, ST_PAD

__all__ = [
    "MAX_EIG_SIZE",
    "InitialConditions",
    "SimConfig",
    "check_assumption1_holds",
    "check_command_kind",
    "check_controller_setup",
    "check_initial_state",
    "check_maneuver",
    "check_sensor_kind",
    "simulate",
    "velocity_angles",
]


@dataclass
class _Setup:
    formation: Formation
    maneuver: Maneuver
    plant: ModuleType
    plant_config: Any
    controller: ModuleType
    controller_config: Any
    sensor: ModuleType
    sensor_config: Any
    comm: ModuleType
    comm_config: Any
    sim: SimConfig
    X0: NDArray[np.float64]  # (B, n_f, S): plant columns, then the controller's
    r: NDArray[np.float64]
    G: Graph
    all_i: NDArray[np.int64]
    all_j: NDArray[np.int64]
    # communication rows (sensing, stress); None: the true values (signals.Neighbours)
    rows: tuple[NDArray | None, NDArray | None]
    par: Parameters  # the components' parameters by name
    lim: NDArray[np.float64]  # safety distance, v_min, sin(alpha_max)
    keys: tuple[NDArray[np.int64], NDArray[np.int64]]  # per-run (seed, index)


def _plant_config(plant: Any, airframe: Airframe | None, d: int) -> Any:
    if plant is None or isinstance(plant, str):
        kind = plant or default_kind(d)
        af = asdict(airframe) if airframe is not None else {}
        try:
            return get_plant(kind).Config(kind=kind, **af)
        except ValidationError as exc:
            raise SimulationError(
                error_message(exc, "plant"), key=error_key(exc, "plant")
            ) from None
    if airframe is not None:
        raise SimulationError(
            "give the airframe in the plant config, not as airframe=", key="airframe"
        )
    return plant


def _prepare(
    formation: Formation,
    maneuver: Maneuver,
    plant: Any,
    airframe: Airframe | None,
    controller: Any,
    sensor: Any,
    communication: Any,
    initial: InitialConditions,
    sim: SimConfig,
    seeds: ArrayLike | None,
    indices: ArrayLike | None,
) -> _Setup:
    f = formation
    pc = _plant_config(plant, airframe, f.d)
    P = get_plant(pc.kind, f.d)  # refuses a plant of the other dimension (keyed plant.kind)
    if sim.control_dt is None and getattr(P, "CONTROL_DT", None) is not None:
        sim = sim.replace(control_dt=P.CONTROL_DT)  # the plant's sampled-data controller
    C = CONTROLLERS[controller.scheme]
    check_command_kind(P, C)
    check_maneuver(C, controller, maneuver)
    sc = sensor if sensor is not None else SENSORS["ideal"].Config()
    mc = communication if communication is not None else COMMUNICATION["ideal"].Config()
    Sn, M = SENSORS[sc.kind], COMMUNICATION[mc.kind]
    check_sensor_kind(Sn, C)
    if maneuver.d != f.d:
        raise SimulationError(
            f"maneuver is {maneuver.d}-D but the formation is {f.d}-D", key="maneuver"
        )
    stresses = f.require_stresses()
    check_assumption1_holds(f)
    check_controller_setup(C, controller, f, P, sim)
    B, nf, d = initial.positions.shape
    if (nf, d) != (f.n_f, f.d):
        raise SimulationError(
            f"initial conditions are for {nf} followers in {d}-D, the formation has "
            f"{f.n_f} followers in {f.d}-D",
            key="initial",
        )
    if sim.method == "solve_ivp" and is_stepping(P):
        raise SimulationError(
            f"sim.method = 'solve_ivp' needs a compiled plant; {pc.kind!r} steps itself in "
            "Python (sim.method = 'rk4')",
            key="sim.method",
        )
    if sim.method == "solve_ivp" and B != 1:
        raise SimulationError(
            "sim.method = 'solve_ivp' runs one run at a time (batch = 1)", key="sim.method"
        )
    v_min = effective_v_min(sim, pc.kind)
    check_initial_state(f, initial, sim, v_min)
    X0 = np.concatenate(
        [
            P.initial_state(initial.positions, initial.headings, initial.speeds),
            C.initial_state(initial.estimates),
        ],
        axis=-1,
    )
    _check_step(f, maneuver, initial, C, controller, sim,
                first_order=COMMANDS[P.INPUT][1] == 1)  # fmt: skip
    sens = f.sensing_edges
    on = stresses != 0
    strs = f.edges[on]
    G = Graph(
        f.is_leader.copy(),
        f.followers.copy(),
        np.ascontiguousarray(sens[:, 0]),
        np.ascontiguousarray(sens[:, 1]),
        np.ascontiguousarray(strs[:, 0]),
        np.ascontiguousarray(strs[:, 1]),
        np.ascontiguousarray(stresses[on], dtype=float),
    )
    # a Python-stepped plant: the loop knows its dimension and command kind only
    pp = interface(P.DIM, P.INPUT) if is_stepping(P) else P.params(pc)
    par = Parameters(pp, C.params(controller), Sn.params(sc, f, sim), M.params(mc, f, sim))
    lim = np.array([sim.safety_distance, v_min, np.sin(np.deg2rad(sim.alpha_max_deg))])
    return _Setup(
        f, maneuver, P, pc, C, controller, Sn, sc, M, mc, sim, X0,
        np.ascontiguousarray(f.nominal, dtype=float), G,
        np.ascontiguousarray(f.edges[:, 0]), np.ascontiguousarray(f.edges[:, 1]),
        _rows(Sn, M, f, sens, strs), par, lim, run_keys(sim.seed, B, seeds, indices),
    )  # fmt: skip


def _rows(sensor: ModuleType, comm: ModuleType, f: Formation, sens: NDArray,
          strs: NDArray) -> tuple[NDArray | None, NDArray | None]:  # fmt: skip
    """The communication's rows, None where the laws may take their reciprocal paths
    (:class:`~slaft.sim.signals.Neighbours`): ideal communication, and for the sensing rows
    a reciprocal sensor too."""
    rows_s, rows_e = comm.rows(f, sens, strs)
    if not comm.RECIPROCAL:
        return rows_s, rows_e
    return (None if sensor.RECIPROCAL else rows_s), None


#: RK4's stability region {|R(z)| ≤ 1} meets the negative real axis at -2.785 and lies in the
#: disc |z| ≤ 2.96: a real mode with λ·dt beyond the first, any mode beyond the second grows.
RK4_REAL_LIMIT = 2.785
RK4_STABILITY_RADIUS = 2.96


def _check_step(f: Formation, maneuver: Maneuver, initial: InitialConditions,
                C: ModuleType, c: Any, sim: SimConfig, first_order: bool) -> None:  # fmt: skip
    """Refuse a step for which the linearised closed loop at t = 0 is RK4-unstable.

    The controller module ``C`` says its closed loop's fastest modes (its optional
    ``step_modes(config, formation, positions, first_order)`` -> [(what, |λ|, real)];
    ``first_order``: a velocity command, the unicycle): with gains this stiff the run would
    blow up in its first steps and end with a misleading event.  A controller without
    ``step_modes`` is not checked.
    """
    modes = getattr(C, "step_modes", None)
    if modes is None or f.d * f.n_f > MAX_EIG_SIZE:
        return
    pos = maneuver.targets(f.nominal, [0.0])[0][0]  # leaders on their targets at t = 0
    pos[f.followers] = initial.positions[0]
    # (name, |λ|, limit of |λ|·dt): a real mode against the real axis, any other the disc
    rates = [(what, rate, RK4_REAL_LIMIT if real else RK4_STABILITY_RADIUS)
             for what, rate, real in modes(c, f, pos, first_order)]  # fmt: skip
    if not rates:
        return
    what, rate, limit = max(rates, key=lambda x: x[1] * sim.dt / x[2])
    if np.isfinite(rate) and rate * sim.dt > limit:
        raise SimulationError(
            f"sim.dt = {sim.dt:g} s is too large for the gains: the fastest mode of the "
            f"closed loop, {what} = {rate:.3g} 1/s, gives |λ|·dt = {rate * sim.dt:.3g} > "
            f"{limit} (RK4 is unstable there); use sim.dt < {limit / rate:.2g} s or smaller "
            "gains",
            key="sim.dt",
        )


def record_times(sim: SimConfig) -> NDArray[np.float64]:
    """Record times: every ``record_every`` steps, and the last step (t_end) always."""
    N, re = sim.n_steps, sim.record_every
    steps = np.arange(0, N + 1, re)
    if steps[-1] != N:
        steps = np.append(steps, N)
    return steps * sim.dt


def _grid(maneuver: Maneuver, t: NDArray[np.float64]) -> tuple[NDArray, ...]:
    st = maneuver.evaluate(t)
    return tuple(np.ascontiguousarray(a) for a in (st.A, st.dA, st.ddA, st.b, st.db, st.ddb))


#: Per maneuver object, the chunks asked for (None) and, from their second request on,
#: their grids: the blocks of a sweep's grid point (one scenario, docs/sweeps.md) integrate
#: the same chunks, a single run keeps nothing.
_CHUNK_GRIDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _chunk_grid(maneuver: Maneuver, step0: int, steps: int, dt: float) -> tuple:
    """(A, Ȧ, Ä, b, ḃ, b̈) at the half-step times of steps step0 .. step0 + steps (the loop
    only reads them)."""
    seen = _CHUNK_GRIDS.setdefault(maneuver, {})
    key = (step0, steps, dt)
    grid = seen.get(key)
    if grid is None:
        grid = _grid(maneuver, step0 * dt + 0.5 * dt * np.arange(2 * steps + 1))
        seen[key] = grid if key in seen else None
    return grid


def _blocks(B: int) -> tuple[int, int]:
    """Blocks of runs for the compiled loop: (number of blocks, runs per block)."""
    if B == 1:
        return 1, 1
    import numba

    nblk = max(1, min(numba.get_num_threads(), B // 8))
    return nblk, -(-B // nblk)


def _to_blocks(a: NDArray, nblk: int, Bb: int) -> NDArray:
    """(B, ...) runs first -> (n_blocks, ..., runs per block), the last run repeated as padding."""
    B = a.shape[0]
    pad = nblk * Bb - B
    if pad:
        a = np.concatenate([a, np.repeat(a[-1:], pad, axis=0)])
    a = a.reshape(nblk, Bb, *a.shape[1:])
    return np.moveaxis(a, 1, -1).copy()  # C order, never a view (the loop writes into it)


def _run_rk4(s: _Setup, progress: Callable[[int, int], None] | None) -> Record:
    sim = s.sim
    N, re = sim.n_steps, sim.record_every
    t_rec = record_times(sim)
    R = t_rec.size
    B, nf, S = s.X0.shape
    nblk, Bb = _blocks(B)
    parallel = nblk > 1
    loop = loop_for(s.plant, s.controller, s.sensor, s.comm)
    # runs innermost: (blocks, followers, state, runs of the block)
    X = _to_blocks(s.X0, nblk, Bb)
    recX = np.full((nblk, R, nf, S, Bb), np.nan)
    recU = np.full((nblk, R, nf, len(s.plant.INPUTS), Bb), np.nan)
    status = np.zeros(nblk * Bb, dtype=np.int64)
    status[B:] = ST_PAD
    status = status.reshape(nblk, Bb)
    ev_t = np.full((nblk, Bb), np.nan)
    ev_i = np.full((nblk, Bb), -1, dtype=np.int64)
    ev_j = np.full((nblk, Bb), -1, dtype=np.int64)
    # the command and the estimator's correction, held over a control period (sim.control_dt)
    CMDs, holds = np.zeros((nblk, nf, 4, Bb)), np.zeros_like(X)
    f = s.formation
    mem = tuple(
        tuple(np.zeros((nblk, *shape, Bb)) for shape in c.memory(cfg, f, sim))
        for c, cfg in ((s.sensor, s.sensor_config), (s.comm, s.comm_config))
    )
    draws_needed = bool(s.sensor.PURPOSES or s.comm.PURPOSES)
    streams = run_streams(*s.keys) if draws_needed else None
    chunks = [(k, min(sim.chunk_steps, N - k)) for k in range(0, N, sim.chunk_steps)]

    def inputs(done: int, steps: int) -> tuple[tuple[NDArray, ...], tuple[tuple, tuple]]:
        """The maneuver grid and the components' random numbers of one chunk."""
        grid = _chunk_grid(s.maneuver, done, steps, sim.dt)
        draws = tuple(
            tuple(_to_blocks(a, nblk, Bb) for a in c.draws(cfg, f, sim, streams, done, steps))
            for c, cfg in ((s.sensor, s.sensor_config), (s.comm, s.comm_config))
        )
        return grid, draws  # type: ignore[return-value]

    # the next chunk's inputs are computed (numpy, one thread, in order) while the compiled
    # loop runs the current chunk without the GIL; the loops compile with slaft's LLVM
    # options (docs/performance.md)
    rows = s.rows
    # a single run's own entry point: its loop compiled without vector loops over runs
    entry = "run_chunk_parallel" if parallel else "run_chunk_one" if B == 1 else "run_chunk"
    with ThreadPoolExecutor(max_workers=1) as pool, loop_options(serial=not parallel):
        nxt = pool.submit(inputs, *chunks[0])
        for k, (done, steps) in enumerate(chunks):
            grid, draws = nxt.result()
            if k + 1 < len(chunks):
                nxt = pool.submit(inputs, *chunks[k + 1])
            # numba's parallel loop takes no tuple nested in a tuple: its signals flat
            signals = (*s.par, *mem, *draws, *rows) if parallel else (s.par, Memory(*mem),
                                                                     draws, rows)  # fmt: skip
            args = (
                X, done * sim.dt, sim.dt, steps, done, re, done + steps == N, grid, s.r, s.G,
                s.all_i, s.all_j, *signals, s.lim, recX, recU, status, ev_t, ev_i, ev_j,
                sim.control_every, CMDs, holds,
            )  # fmt: skip
            compiled(loop, entry, args)(*args)
            if progress is not None:
                progress(done + steps, N)
            if (status != ST_OK).all():
                nxt.cancel()
                break

    def runs_first(a: NDArray) -> NDArray:  # (blk, R, nf, c, Bb) -> (B, R, nf, c)
        return a.transpose(0, 4, 1, 2, 3).reshape(nblk * Bb, *a.shape[1:4])[:B]

    def blocks_to_runs(a: NDArray) -> NDArray:  # (blk, ..., Bb) -> (B, ...)
        return np.moveaxis(a, -1, 1).reshape(nblk * Bb, *a.shape[1:-1])[:B]

    ev = np.stack([ev_i.ravel()[:B], ev_j.ravel()[:B]], -1)
    sensed = None
    if hasattr(s.sensor, "results"):
        sensed = s.sensor.results(s.sensor_config, f, sim, mem[0], blocks_to_runs)
    return Record(
        t_rec, runs_first(recX), runs_first(recU), status.ravel()[:B], ev_t.ravel()[:B], ev,
        _limits(s), 0.0, sensed,
    )  # fmt: skip


@loop_options(serial=True)  # slaft's LLVM options, should the loop compile
def _run_solve_ivp(s: _Setup, progress: Callable[[int, int], None] | None) -> Record:
    from scipy.integrate import solve_ivp

    sim = s.sim
    t_rec = record_times(sim)
    X0 = s.X0[0]
    shape = X0.shape
    loop = notice_if_cold(s.plant, s.controller, s.sensor, s.comm, False)
    if s.sensor.STEP_START or s.comm.STEP_START:
        raise SimulationError("sim.method = 'solve_ivp' needs continuous (ideal) sensing")
    mem = Memory((), ())

    def fun(t: float, y: NDArray) -> NDArray:
        grid = tuple(g[0] for g in _grid(s.maneuver, np.array([t])))
        dX, _ = loop.rhs_single(t, y.reshape(shape), grid, s.r, s.G, s.par, mem, s.rows)
        return dX.ravel()

    sol = solve_ivp(
        fun,
        (0.0, t_rec[-1]),
        X0.ravel(),
        t_eval=t_rec,
        rtol=sim.rtol,
        atol=sim.atol,
        method="DOP853",
    )
    R = t_rec.size
    recX = np.full((1, R, *shape), np.nan)
    recU = np.full((1, R, shape[0], len(s.plant.INPUTS)), np.nan)
    recX[0, : sol.y.shape[1]] = sol.y.T.reshape(-1, *shape)
    status = np.zeros(1, dtype=np.int64)
    ev_t = np.full(1, np.nan)
    ev = np.full((1, 2), -1, dtype=np.int64)
    for k in range(sol.y.shape[1]):
        grid = tuple(g[0] for g in _grid(s.maneuver, t_rec[k : k + 1]))
        _, U = loop.rhs_single(t_rec[k], recX[0, k], grid, s.r, s.G, s.par, mem, s.rows)
        recU[0, k] = U
        code, ei, ej = loop.events_single(
            recX[0, k], grid[0], grid[3], s.r, s.G, s.all_i, s.all_j, U, s.lim, s.par.plant
        )
        if code != ST_OK:
            status[0], ev_t[0], ev[0] = code, t_rec[k], (ei, ej)
            recX[0, k + 1 :] = np.nan
            recU[0, k + 1 :] = np.nan
            break
    if not sol.success and status[0] == ST_OK:
        status[0], ev_t[0] = ST_DIVERGED, float(sol.t[-1])
    if progress is not None:
        progress(sim.n_steps, sim.n_steps)
    return Record(t_rec, recX, recU, status, ev_t, ev, _limits(s), 0.0)


def _limits(s: _Setup) -> tuple[float | None, ...]:
    """The limit reached, by status code (collision, stall, singular)."""
    return (None, float(s.lim[0]), float(s.lim[1]), float(s.sim.alpha_max_deg), None)


def simulate(
    formation: Formation,
    maneuver: Maneuver,
    initial: InitialConditions,
    *,
    plant: str | Any | None = None,  # a kind of PLANTS, or its config
    airframe: Airframe | None = None,
    controller: ControllerSettings | None = None,
    sensor: Any | None = None,
    communication: Any | None = None,
    sim: SimConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    seeds: ArrayLike | None = None,
    indices: ArrayLike | None = None,
) -> xr.Dataset:
    """Simulate the closed loop (sensor, controller with its estimator, plant) of a formation.

    Parameters
    ----------
    formation : Formation
        With stresses satisfying Assumption 1.
    maneuver : Maneuver
        The target p_i*(t) = A(t) r_i + b(t); leaders follow it exactly.
    initial : InitialConditions
        Follower initial states; a leading batch axis B runs B runs at once.
    plant : str or plant config, optional
        A kind of :data:`slaft.models.plants.PLANTS` (``"unicycle"``, ``"matrix"``,
        ``"sixstate"``, ...) or its config.  Default: ``"unicycle"`` in 2-D, ``"matrix"``
        (eq. 3D_unicycle_matrix) in 3-D; ``"sixstate"`` integrates eq. 3d_unicycle driven by
        (T, L, ϱ) from eqs. 3D_Trans1-3.  A Python-stepped plant (``STEPPING``, e.g.
        ``"double-integrator-numpy"``) runs in :mod:`slaft.sim.stepping`, a batch run by run.
    airframe : Airframe, optional
        Mass and drag (3-D), with ``plant`` given by kind.
    controller : controller config, optional
        :func:`slaft.control.ControllerConfig`; default eq. SLAF_ori / eq. 2D_LAF with full
        feedforward.
    sensor, communication : component config, optional
        Default: ideal (``slaft.sim.sensors``, ``slaft.sim.communication``).
    sim : SimConfig, optional
        Step, duration, recording, limits, seed.
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` between compiled chunks.
    seeds, indices : array_like of int, optional
        Per-run keys of the random streams (default (sim.seed, b)); see
        :mod:`slaft.sim.randomness`.

    Returns
    -------
    xarray.Dataset
        Dims ``time``, ``agent``, ``axis`` (and ``run`` for a batch), see
        ``docs/results.md``; ``attrs["status"]`` says how the run ended.
    """
    err = SimulationError
    check_type(formation, "formation", Formation, error=err)
    check_type(maneuver, "maneuver", Maneuver, error=err)
    check_type(initial, "initial", InitialConditions, error=err)
    controller = ControllerConfig() if controller is None else controller
    sim = SimConfig() if sim is None else sim
    configs = tuple(m.Config for m in CONTROLLERS.values())
    check_type(controller, "controller", configs, error=err)
    check_type(sim, "sim", SimConfig, error=err)
    if airframe is not None:
        check_type(airframe, "airframe", Airframe, error=err)
    for name, value, registry, pkg in (("sensor", sensor, SENSORS, "sensors"),
                                       ("communication", communication, COMMUNICATION,
                                        "communication")):  # fmt: skip
        configs = tuple(m.Config for m in registry.values())
        if value is not None and not isinstance(value, configs):  # a config, not a kind's name
            raise SimulationError(
                f"{name} must be the Config of a kind of slaft.sim.{pkg} "
                f"({', '.join(sorted(registry))}), got {type(value).__name__} {value!r:.40}",
                key=name,
            )
    if progress is not None and not callable(progress):
        raise SimulationError(
            f"progress must be a callable, got {type(progress).__name__}", key="progress"
        )
    if plant is None:
        kind: Any = default_kind(formation.d)
    else:
        kind = plant if isinstance(plant, str) else getattr(plant, "kind", None)
        configs = tuple(m.Config for m in PLANTS.values())
        if not isinstance(plant, str) and not isinstance(plant, configs):
            kind = None
    if not isinstance(kind, str) or kind not in PLANTS:
        raise SimulationError(f"plant must be one of {sorted(PLANTS)}, got {plant!r}", key="plant")
    cost = estimate_cost(formation.n, formation.d, formation.n_f, kind, sim.t_end, sim.dt,
                         sim.record_interval, initial.batch,
                         record_eigenvalues=sim.record_eigenvalues)  # fmt: skip
    check_memory(cost)
    s = _prepare(
        formation, maneuver, plant, airframe, controller, sensor, communication, initial, sim,
        seeds, indices,
    )  # fmt: skip
    t_start = _time.perf_counter()
    if is_stepping(s.plant):  # a plant that steps itself: the Python-level loop, run by run
        from .stepping import run_stepping

        runner = run_stepping
    else:
        runner = _run_rk4 if sim.method == "rk4" else _run_solve_ivp
    rec = runner(s, progress)
    rec = replace(rec, wall=_time.perf_counter() - t_start)
    extra = {}
    if s.sensor.KIND != "ideal":
        extra["sensing_config"] = s.sensor_config.model_dump_json()
    if s.comm.KIND != "ideal":
        extra["communication_config"] = s.comm_config.model_dump_json()
    return build_dataset(
        s.formation, s.maneuver, s.plant, s.plant_config, s.controller, s.controller_config,
        s.sim, rec, batched=initial.batched, extra_attrs=extra,
    )  # fmt: skip
