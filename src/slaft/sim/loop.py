"""The compiled closed loop, generic over the components: sensor → communication →
controller (with its on-board estimator) → plant, and the RK4 stepper.

An ordinary module.  The loop calls the components only through the generic functions of
:mod:`slaft.sim.contract`, whose implementation numba selects by the type of each
component's parameter record (``par.plant``, ``par.controller``, ...), so one loop serves
every combination; :mod:`slaft.sim.compile` gives each combination its own cached
dispatcher of the entry points (:data:`ENTRY_POINTS`).  The functions here that dispatch
are not cached on their own (their callees are not this module's imports); the entry
points are, under the stamp of the combination's sources.

One code path serves one run and a batch: runs are the innermost array axis (length B;
B = 1 for one run), so the inner loops vectorise across runs; in the parallel entry point
blocks of runs are spread over threads.  The follower state ``X[k, :, b]`` is the plant's
columns (``plant.STATE``) followed by the controller's (``controller.STATE[:d]``); recorded
inputs ``U[k, :, b]`` are ``plant.INPUTS``.  Leaders follow p_i*(t) exactly (Section 2.4).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from slaft._jit import inline, inlined, jit, kernel
from slaft.sim.borrow import borrow
from slaft.sim.contract import (
    comm_neighbours,
    comm_step_start,
    controller_command,
    controller_estimates,
    controller_estimator,
    controller_workspace,
    dim,
    first_stage,
    input_columns,
    plant_columns,
    plant_dim,
    plant_end_event,
    plant_kinematics,
    plant_project,
    plant_rates,
    plant_start_event,
    reciprocal,
    sensor_measure,
    sensor_own_velocity,
    sensor_step_start,
    step_start_hooks,
)
from slaft.sim.signals import Bus, Measurements, Memory, Neighbours, Parameters
from slaft.sim.status import ST_COLLISION, ST_DIVERGED, ST_OK

__all__ = ["B_H", "B_P", "B_PHAT", "B_SPD", "B_VEL", "ENTRY_POINTS", "N_BUS", "targets"]

# the signal bus W (N_BUS, n, 3, B): true positions, velocities, unit headings, speeds
# (coordinate 0), estimates (leaders: true positions); 2-D problems keep z = 0
B_P, B_VEL, B_H, B_SPD, B_PHAT = range(5)
N_BUS = 5
# targets T (3, n, 3): p_i*, ṗ_i*, p̈_i*
T_P, T_V, T_A = range(3)

#: Glue that dispatches on the components' types: inlined, never cached on its own.
_glue = inline(cache=False)


@jit
def targets(A, dA, ddA, b, db, ddb, r, T):
    """p_i*, ṗ_i*, p̈_i* = (A, Ȧ, Ä) r_i + (b, ḃ, b̈) of every agent (Def. 1), into T."""
    n, d = r.shape
    for a in range(n):
        for c in range(d):
            ps = b[c]
            vs = db[c]
            acs = ddb[c]
            for e in range(d):
                ps += A[c, e] * r[a, e]
                vs += dA[c, e] * r[a, e]
                acs += ddA[c, e] * r[a, e]
            T[T_P, a, c] = ps
            T[T_V, a, c] = vs
            T[T_A, a, c] = acs


@_glue
def leaders_and_estimates(T, G, X, c0, par, W):
    """Bus rows of the leaders (from the target) and the followers' estimates (from the
    controller's columns c0 .. of ``X``, or, for a controller without an estimator, from the
    followers' true positions, which the bus already holds)."""
    D = dim(par)
    n = T.shape[1]
    B = X.shape[2]
    for a in range(n):
        if G.is_leader[a]:
            for c in range(D):
                if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
                    W[B_P, a, c, 0] = T[T_P, a, c]
                    W[B_PHAT, a, c, 0] = T[T_P, a, c]
                    W[B_VEL, a, c, 0] = T[T_V, a, c]
                    continue
                for b in range(B):
                    W[B_P, a, c, b] = T[T_P, a, c]
                    W[B_PHAT, a, c, b] = T[T_P, a, c]
                    W[B_VEL, a, c, b] = T[T_V, a, c]
    controller_estimates(par.controller, X, c0, G.followers, D, W[B_P], W[B_PHAT])


@_glue
def gather(X, T, G, par, W):
    """The bus: followers from the plant, then leaders from the target and the followers'
    estimates from the controller (the two write disjoint rows)."""
    plant_kinematics(par.plant, X, G.followers, W[B_P], W[B_VEL], W[B_H], W[B_SPD])
    leaders_and_estimates(T, G, X, plant_columns(par), par, W)


@inline
def bus_of(W):
    """The named views of the bus array."""
    return Bus(W[B_P], W[B_VEL], W[B_H], W[B_SPD], W[B_PHAT])


@_glue
def _estimator_bus(blk, bus, par, mem):
    """The bus the estimator reads: its own velocity from the sensor (true, or noisy)."""
    vel = sensor_own_velocity(par.sensor, blk, bus, mem.sensor)
    return Bus(bus.P, vel, bus.H, bus.SPD, bus.PHAT)


@_glue
def _sense(t, blk, bus, G, par, mem, g, present, rows):
    """The sensor's bearings (into ``g``, ``present``) and the neighbours' messages of one
    evaluation (returned; the measurements are ``Measurements(g, present, ...)``)."""
    sensor_measure(par.sensor, t, blk, bus, G, mem.sensor, g, present)
    nphat, nvel = comm_neighbours(par.comm, t, blk, bus, mem.comm)
    return Neighbours(nphat, nvel, rows[0], rows[1])


#: Modes of :func:`rhs`: the controller at this evaluation (continuous); the same, storing
#: the estimator's correction (a control period starts); the command and correction held.
CONTINUOUS, SAMPLE, HELD = 0, 1, 2


@kernel
def _store_correction(followers, vel, dX, c0, hold):
    """hold = the estimator's rate minus its own velocity ṗ_i: the correction of
    eq. pos_esti (columns c0 .., none without an estimator), held over a control period."""
    nf, S, B = dX.shape
    for k in range(nf):
        a = followers[k]
        for c in range(S - c0):
            for b in range(B):
                hold[k, c0 + c, b] = dX[k, c0 + c, b] - vel[a, c, b]


@kernel
def _held_estimate(followers, vel, hold, c0, dX):
    """The estimator's rate inside a control period: own velocity plus the held correction."""
    nf, S, B = dX.shape
    for k in range(nf):
        a = followers[k]
        for c in range(S - c0):
            for b in range(B):
                dX[k, c0 + c, b] = vel[a, c, b] + hold[k, c0 + c, b]


@_glue
def rhs(t, X, T, G, par, mem, W, g, present, rows, ws, CMD, dX, U, want_u, blk, mode, hold):
    """Closed-loop right-hand side dX = F(t, X) of B runs; ``T`` holds the targets at t.

    ``par``: :class:`~slaft.sim.signals.Parameters`, ``mem``: :class:`~slaft.sim.signals.Memory`,
    ``rows`` = (rows_s, rows_e) of the communication.  ``U`` (the
    recorded inputs) is written by the plant (some only if ``want_u``).  ``mode``
    :data:`HELD` (a sampled-data controller inside its period, ``sim.control_dt``): no
    sensing, ``CMD`` as it is, the estimator's rate its own velocity plus the correction in
    ``hold``, which mode :data:`SAMPLE` stores.
    """
    gather(X, T, G, par, W)
    bus = bus_of(W)
    meas = Measurements(g, present, reciprocal(par))
    nb = Neighbours(bus.PHAT, bus.VEL, rows[0], rows[1])  # replaced unless HELD (not read)
    if mode != HELD:
        nb = _sense(t, blk, bus, G, par, mem, g, present, rows)
        controller_command(par.controller, par.plant, t, T, G, bus, meas, nb, ws, CMD)
    plant_rates(par.plant, X, CMD, G.followers, W[B_VEL], dX, U, want_u)
    eb = _estimator_bus(blk, bus, par, mem)
    if mode != HELD:
        controller_estimator(par.controller, t, G, eb, meas, nb, ws, plant_columns(par),
                             dim(par), dX)  # fmt: skip
        if mode == SAMPLE:
            _store_correction(G.followers, eb.VEL, dX, plant_columns(par), hold)
    else:
        _held_estimate(G.followers, eb.VEL, hold, plant_columns(par), dX)


def sense_and_command(t, T, G, par, mem, W, g, present, rows, ws, CMD, blk):
    """The controller's command from a filled bus (the Python-level loop's first stage)."""
    bus = bus_of(W)
    nb = _sense(t, blk, bus, G, par, mem, g, present, rows)
    meas = Measurements(g, present, reciprocal(par))
    controller_command(par.controller, par.plant, t, T, G, bus, meas, nb, ws, CMD)


def sense_and_estimate(t, G, par, mem, W, g, present, rows, ws, dX, c0, blk):
    """The estimator's rates from a filled bus (``VEL``: own velocities under the command)
    into the columns c0 .. of ``dX`` (the Python-level loop's stages)."""
    bus = bus_of(W)
    nb = _sense(t, blk, bus, G, par, mem, g, present, rows)
    meas = Measurements(g, present, reciprocal(par))
    controller_estimator(par.controller, t, G, _estimator_bus(blk, bus, par, mem), meas, nb, ws,
                         c0, dim(par), dX)  # fmt: skip


def own_velocity(blk, par, mem, W):
    """The own velocities the estimator reads (the sensor's), from a filled bus, (n, 3, B)."""
    return sensor_own_velocity(par.sensor, blk, bus_of(W), mem.sensor).copy()


def step_start(t, gs, s, blk, G, par, mem, draws, W, g, present):
    """The sensor's and the communication's step-start hooks on a filled bus."""
    if step_start_hooks(par):
        bus = bus_of(W)
        sensor_step_start(par.sensor, t, gs, s, blk, bus, G, mem.sensor, draws[0], g, present)
        comm_step_start(par.comm, t, gs, s, blk, bus, G, mem.comm, draws[1])


def workspace(par, n, B):
    """The controller's scratch arrays of a block of B runs (the Python-level loop)."""
    return controller_workspace(par.controller, n, B)


@kernel
def _axpy(out, x, h, k):
    """out = x + h k (an RK4 stage state)."""
    nf, S, B = x.shape
    if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
        for i in range(nf):
            for c in range(S):
                out[i, c, 0] = x[i, c, 0] + h * k[i, c, 0]
        return
    for i in range(nf):
        for c in range(S):
            for b in range(B):
                out[i, c, b] = x[i, c, b] + h * k[i, c, b]


@kernel(cache=False)
def events(X, Tn, G, all_i, all_j, U, lim, P, active, out, pp):
    """Per run: 0 or a status code, with the agents involved, into ``out`` (B, 3).

    ``lim`` = (safety distance, v_min, sin α_max); ``pp``: the plant's parameters.
    Non-finite states first, then the plant's own events (``plant.end_event``), then
    collisions of neighbours.
    """
    is_leader, followers = G.is_leader, G.followers
    nf, S, B = X.shape
    n = is_leader.shape[0]
    D = plant_dim(pp)
    for b in range(B):
        out[b, 0] = ST_OK
        out[b, 1] = -1
        out[b, 2] = -1
    for k in range(nf):
        for b in range(B):
            if not active[b] or out[b, 0] != ST_OK:
                continue
            for c in range(S):
                if not np.isfinite(X[k, c, b]):
                    out[b, 0] = ST_DIVERGED
                    out[b, 1] = followers[k]
                    break
            if out[b, 0] != ST_OK:
                continue
            code = plant_end_event(pp, X, U, k, b, lim[1], lim[2])
            if code != ST_OK:
                out[b, 0] = code
                out[b, 1] = followers[k]
    for a in range(n):
        if is_leader[a]:
            for c in range(D):
                for b in range(B):
                    P[a, c, b] = Tn[T_P, a, c]
    for k in range(nf):
        for c in range(D):
            for b in range(B):
                P[followers[k], c, b] = X[k, c, b]
    safety2 = lim[0] * lim[0]
    for e in range(all_i.shape[0]):
        i = all_i[e]
        j = all_j[e]
        for b in range(B):
            if not active[b] or out[b, 0] != ST_OK:
                continue
            s = 0.0
            for c in range(D):
                dp = P[j, c, b] - P[i, c, b]
                s += dp * dp  # not ** 2: numba compiles a power routine for that
            if s < safety2:
                out[b, 0] = ST_COLLISION
                out[b, 1] = i
                out[b, 2] = j


#: What :func:`_block` calls inlined, not as compiled functions (:func:`slaft._jit.inlined`:
#: no reference counts around them): targets, RK stage states, events.
_targets, _stage_state, _events = inlined(targets), inlined(_axpy), inlined(events)


@inline
def _rk4_update(X, K, k, c, b, h6, active):
    """X += h/6 (k1 + 2 k2 + 2 k3 + k4) of state c of follower k in run b, if it is active
    (a select, not a branch: stopped runs keep their state, and the loop over runs
    vectorises without masked memory operations)."""
    x = X[k, c, b]
    dx = h6 * (K[0, k, c, b] + 2.0 * K[1, k, c, b] + 2.0 * K[2, k, c, b] + K[3, k, c, b])
    X[k, c, b] = x + dx if active[b] else x


@_glue
def _block(blk, X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j, par,
           mem, draws, rows, lim, recX, recU, status, ev_t, ev_i, ev_j, ctrl_every, CMDs,
           holds):  # fmt: skip
    """Advance block ``blk`` of runs by ``nsteps`` RK4 steps (:func:`run_chunk`)."""
    # every array as a borrowed view (no reference counts: slaft.sim.borrow); the caller
    # holds the arguments for the whole call
    X, grid, G, all_i, all_j, par, mem, draws, rows, lim, recX, recU, CMDs, holds = borrow(
        (X, grid, G, all_i, all_j, par, mem, draws, rows, lim, recX, recU, CMDs, holds)
    )
    N_U, STEP_START, FIRST_STAGE = input_columns(par), step_start_hooks(par), first_stage(par)
    A, dA, ddA, b, db, ddb = grid
    _, nf, S, Bb = X.shape
    n = r.shape[0]
    ms = G.sens_i.shape[0]
    n_g = ms if reciprocal(par) else 2 * ms  # rows of g: per undirected / directed edge
    # 1-D allocations reshaped: every shape type of np.zeros is one more compiled
    # overload, so the loop allocates only 1-D arrays (docs/performance.md, "Compile time").
    # The loop uses borrowed views of them, made from these owners at each step, so that
    # numba keeps the owners until the loop ends.
    W_ = np.zeros(N_BUS * n * 3 * Bb).reshape((N_BUS, n, 3, Bb))  # 3 coordinates (2-D: z = 0)
    g_ = np.zeros(n_g * 3 * Bb).reshape((n_g, 3, Bb))
    present_ = np.ones(2 * ms * Bb, dtype=np.bool_).reshape((2 * ms, Bb))
    ws_ = controller_workspace(par.controller, n, Bb)
    CMD = CMDs[blk]  # kept across chunks: a held command outlives its chunk
    hold = holds[blk]
    Xb = X[blk]
    K_ = np.zeros(4 * nf * S * Bb).reshape((4, nf, S, Bb))  # the RK4 stage rates k1 .. k4
    tmp_ = np.zeros(nf * S * Bb).reshape((nf, S, Bb))
    U_ = np.zeros(nf * N_U * Bb).reshape((nf, N_U, Bb))
    ev_ = np.zeros(Bb * 3, dtype=np.int64).reshape((Bb, 3))
    active_ = np.ones(Bb, dtype=np.bool_)
    T_ = np.zeros(3 * n * 3).reshape((3, n, 3))  # the targets of the current stage
    for bb in range(Bb):
        active_[bb] = status[blk, bb] == ST_OK
    last = nsteps + 1 if final else nsteps
    done = False
    for s in range(last):
        W, g, present, ws, K, tmp, U, ev, active, T = borrow(
            (W_, g_, present_, ws_, K_, tmp_, U_, ev_, active_, T_)
        )
        n_active = 0
        for bb in range(Bb):
            n_active += active[bb]
        if n_active == 0:
            break
        t = t0 + s * dt
        i0 = 2 * s
        gs = rec_first + s
        record = gs % rec_every == 0 or (final and s == nsteps)
        sample = ctrl_every > 0 and gs % ctrl_every == 0  # a control period starts
        # the stages in a loop: one call site of rhs (inlined), so its code is compiled once
        for st in range(FIRST_STAGE, 4):
            if st == FIRST_STAGE and s == 0:  # later steps: T holds them from the last stage
                _targets(A[i0], dA[i0], ddA[i0], b[i0], db[i0], ddb[i0], r, T)
            if STEP_START:
                if st == 0:
                    gather(Xb, T, G, par, W)
                    bus = bus_of(W)
                    sensor_step_start(par.sensor, t, gs, s, blk, bus, G, mem.sensor, draws[0],
                                      g, present)  # fmt: skip
                    comm_step_start(par.comm, t, gs, s, blk, bus, G, mem.comm, draws[1])
            if st > 0:
                _stage_state(tmp, Xb, (0.5 if st < 3 else 1.0) * dt, K[st - 1])
            if st == 1 or st == 3:
                i = i0 + (st + 1) // 2
                _targets(A[i], dA[i], ddA[i], b[i], db[i], ddb[i], r, T)
            ts = t if st <= 0 else (t + 0.5 * dt if st < 3 else t + dt)
            mode = CONTINUOUS if ctrl_every == 0 else (SAMPLE if sample and st <= 0 else HELD)
            rhs(ts, Xb if st <= 0 else tmp, T, G, par, mem, W, g, present, rows, ws, CMD,
                K[max(st, 0)], U, st == 0 and record, blk, mode, hold)  # fmt: skip
            if st != 0:
                continue
            if record:
                slot = (gs + rec_every - 1) // rec_every  # the last step may be off grid
                for k in range(nf):
                    for c in range(S):
                        for bb in range(Bb):
                            if active[bb]:
                                recX[blk, slot, k, c, bb] = Xb[k, c, bb]
                    for c in range(N_U):
                        for bb in range(Bb):
                            if active[bb]:
                                recU[blk, slot, k, c, bb] = U[k, c, bb]
            if s == nsteps:
                done = True
                break
            for k in range(nf):  # events of the step start (e.g. a commanded speed)
                for bb in range(Bb):
                    if active[bb]:
                        code = plant_start_event(par.plant, U, k, bb, lim[1], lim[2])
                        if code != ST_OK:
                            status[blk, bb] = code
                            ev_t[blk, bb] = t
                            ev_i[blk, bb] = G.followers[k]
                            active[bb] = False
        if done:
            break
        h6 = dt / 6.0
        for k in range(nf):
            for c in range(S):
                if Bb == 1:  # one run: no loop over runs to set up (docs/performance.md)
                    _rk4_update(Xb, K, k, c, 0, h6, active)
                    continue
                for bb in range(Bb):
                    _rk4_update(Xb, K, k, c, bb, h6, active)
        plant_project(par.plant, Xb)
        _events(Xb, T, G, all_i, all_j, U, lim, W[B_P], active, ev, par.plant)
        for bb in range(Bb):
            code = ev[bb, 0]
            if code != ST_OK:
                status[blk, bb] = code
                ev_t[blk, bb] = t + dt
                ev_i[blk, bb] = ev[bb, 1]
                ev_j[blk, bb] = ev[bb, 2]
                active[bb] = False


def run_chunk(X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j, par,
              mem, draws, rows, lim, recX, recU, status, ev_t, ev_i, ev_j, ctrl_every, CMDs,
              holds):  # fmt: skip
    """Advance every running run by ``nsteps`` RK4 steps of size ``dt``.

    ``X`` (n_blocks, n_f, S, Bb): blocks of runs.  ``grid`` = (A, Ȧ, Ä, b, ḃ, b̈) of the
    maneuver at the half-step times t0 + k dt/2, k = 0..2·nsteps.  ``par``: the components'
    parameters (:class:`~slaft.sim.signals.Parameters`); ``mem``: their memories
    (:class:`~slaft.sim.signals.Memory`); ``draws``: (sensor, communication) random numbers
    of this chunk, blocked; ``rows``: the communication's rows.  The state is recorded
    before step s when (rec_first + s) is a multiple of ``rec_every``, into slot
    (rec_first + s) // rec_every of ``recX`` (n_blocks, R, n_f, S, Bb), and after the last
    step if ``final`` (into the next slot when the last step is not a multiple of
    ``rec_every``).  A run whose status becomes nonzero stops; its state stays at the event.
    ``ctrl_every`` > 0: a sampled-data controller, its command and estimator correction
    computed every ``ctrl_every`` global steps and held in ``CMDs`` (n_blocks, n_f, 4, Bb)
    and ``holds`` (like ``X``) across chunks; 0: at every RK4 stage.
    """
    for blk in range(X.shape[0]):
        _block(blk, X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j,
               par, mem, draws, rows, lim, recX, recU, status, ev_t, ev_i, ev_j, ctrl_every,
               CMDs, holds)  # fmt: skip


def run_chunk_one(X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j,
                  par, mem, draws, rows, lim, recX, recU, status, ev_t, ev_i, ev_j, ctrl_every,
                  CMDs, holds):  # fmt: skip
    """:func:`run_chunk` of a single run (one block of one run), the engine's entry point for
    B = 1: compiled without loop vectorisation (:class:`slaft.sim.compile.ScalarLoops`),
    which the loops over runs of a batch need and a single run only pays for."""
    _block(0, X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j, par,
           mem, draws, rows, lim, recX, recU, status, ev_t, ev_i, ev_j, ctrl_every, CMDs,
           holds)  # fmt: skip


def run_chunk_parallel(X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i,
                       all_j, par_plant, par_controller, par_sensor, par_comm, mem_sensor,
                       mem_comm, draws_sensor, draws_comm, rows_s, rows_e, lim, recX, recU,
                       status, ev_t, ev_i, ev_j, ctrl_every, CMDs, holds):  # fmt: skip
    """:func:`run_chunk` with the blocks of runs spread over numba's threads.  numba's
    parallel loop takes no tuple nested in a tuple argument, so the components' records
    come one by one and the named tuples are rebuilt in each block."""
    for blk in prange(X.shape[0]):
        par = Parameters(par_plant, par_controller, par_sensor, par_comm)
        mem = Memory(mem_sensor, mem_comm)
        _block(blk, X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j,
               par, mem, (draws_sensor, draws_comm), (rows_s, rows_e), lim, recX, recU,
               status, ev_t, ev_i, ev_j, ctrl_every, CMDs, holds)  # fmt: skip


def rhs_single(t, X, grid, r, G, par, mem, rows):
    """Allocating wrapper of :func:`rhs` for one run (``X`` (n_f, S)): (dX, U), for solve_ivp
    and the Python-level loop."""
    N_U = input_columns(par)
    A, dA, ddA, b, db, ddb = grid
    n = r.shape[0]
    nf, S = X.shape
    Xb = np.empty((nf, S, 1))
    Xb[:, :, 0] = X
    T = np.zeros((3, n, 3))
    targets(A, dA, ddA, b, db, ddb, r, T)
    W = np.zeros((N_BUS, n, 3, 1))
    ms = G.sens_i.shape[0]
    g = np.zeros((ms if reciprocal(par) else 2 * ms, 3, 1))
    present = np.ones((2 * ms, 1), dtype=np.bool_)
    dX = np.zeros((nf, S, 1))
    U = np.zeros((nf, N_U, 1))
    CMD = np.zeros((nf, 4, 1))
    ws = controller_workspace(par.controller, n, 1)
    rhs(t, Xb, T, G, par, mem, W, g, present, rows, ws, CMD, dX, U, True, 0, CONTINUOUS, dX)
    return dX[:, :, 0].copy(), U[:, :, 0].copy()


def events_single(X, A, b, r, G, all_i, all_j, U, lim, pp):
    """Status (code, agent, other) of one run's state ``X`` (n_f, S) with inputs ``U``."""
    n, d = r.shape
    nf, S = X.shape
    Xb = np.empty((nf, S, 1))
    Xb[:, :, 0] = X
    Ub = np.empty((nf, U.shape[1], 1))
    Ub[:, :, 0] = U
    T = np.zeros((3, n, 3))
    z = np.zeros((d, d))
    targets(A, z, z, b, np.zeros(d), np.zeros(d), r, T)
    out = np.zeros((1, 3), dtype=np.int64)
    active = np.ones(1, dtype=np.bool_)
    for k in range(nf):
        code = plant_start_event(pp, Ub, k, 0, lim[1], lim[2])
        if code != ST_OK:
            return code, G.followers[k], -1
    events(Xb, T, G, all_i, all_j, Ub, lim, np.zeros((n, 3, 1)), active, out, pp)
    return out[0, 0], out[0, 1], out[0, 2]


#: The functions Python calls, compiled per combination of components
#: (:func:`slaft.sim.compile.loop_for`): name → (function, numba options).
ENTRY_POINTS = {
    "run_chunk": (run_chunk, {"nogil": True}),
    "run_chunk_one": (run_chunk_one, {"nogil": True}),
    "run_chunk_parallel": (run_chunk_parallel, {"nogil": True, "parallel": True}),
    "rhs_single": (rhs_single, {}),
    "events_single": (events_single, {}),
    "sense_and_command": (sense_and_command, {}),
    "sense_and_estimate": (sense_and_estimate, {}),
    "step_start": (step_start, {}),
    "own_velocity": (own_velocity, {}),
    "leaders_and_estimates": (leaders_and_estimates.py_func, {}),
    "workspace": (workspace, {}),
}
