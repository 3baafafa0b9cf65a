"""The compiled closed loop, generic over the components: sensor → communication →
controller (with its on-board estimator) → plant, and the RK4 stepper.

This module is the *template* of the loop: :mod:`slaft.sim.compile` generates one module per
combination of components by replacing the four imports between the ``components`` markers
(the defaults below make this file importable and checkable on its own) and compiles it with
numba, cached on disk.  The loop knows the components only by the contracts of
:mod:`slaft.models.plants.template`, :mod:`slaft.control.template`,
:mod:`slaft.sim.sensors.template` and :mod:`slaft.sim.communication.template`.

One code path serves one run and a batch: runs are the innermost array axis (length B;
B = 1 for one run), so the inner loops vectorise across runs; in the parallel variant blocks
of runs are spread over threads.  The follower state ``X[k, :, b]`` is the plant's columns
(``plant.STATE``) followed by the controller's (``controller.STATE[:d]``); recorded inputs
``U[k, :, b]`` are ``plant.INPUTS``.  Leaders follow p_i*(t) exactly (Section 2.4).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from slaft._jit import INLINE as _INLINE
from slaft._jit import JIT as _JIT
from slaft._jit import kernel
from slaft.sim.signals import Bus, Measurements, Memory, Neighbours, Parameters
from slaft.sim.status import ST_COLLISION, ST_DIVERGED, ST_OK

# <components>
from ..control import slaft as controller
from ..models.plants import unicycle as plant
from .communication import ideal as comm
from .sensors import ideal as sensor

PARALLEL = False
# </components>

D = plant.DIM
S_PLANT = len(plant.STATE)
N_U = len(plant.INPUTS)
command = getattr(controller, "command_" + plant.INPUT)
RECIPROCAL_SENSOR = sensor.RECIPROCAL
SENSOR_STEP_START = sensor.STEP_START
COMM_STEP_START = comm.STEP_START
# plain constants, so that numba prunes the branches they guard before compiling them
STEP_START = SENSOR_STEP_START or COMM_STEP_START
# a unicycle's velocity is its command: with sampled communication the one it gives now,
# from what it knows before this step's arrivals, goes into its messages (an extra
# evaluation, stage -1, before the step-start hooks)
FIRST_STAGE = -1 if COMM_STEP_START and plant.INPUT == "unicycle" else 0

# the signal bus W (N_BUS, n, 3, B): true positions, velocities, unit headings, speeds
# (coordinate 0), estimates (leaders: true positions); 2-D problems keep z = 0
B_P, B_VEL, B_H, B_SPD, B_PHAT = range(5)
N_BUS = 5
# targets T (3, n, 3): p_i*, ṗ_i*, p̈_i*
T_P, T_V, T_A = range(3)


@njit(**_JIT)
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


@njit(**_INLINE)
def leaders_and_estimates(T, G, X, c0, W):
    """Bus rows of the leaders (from the target) and the followers' estimates (from the
    controller's columns c0 .. of ``X``)."""
    n = T.shape[1]
    B = X.shape[2]
    for a in range(n):
        if G.is_leader[a]:
            for c in range(D):
                for b in range(B):
                    W[B_P, a, c, b] = T[T_P, a, c]
                    W[B_PHAT, a, c, b] = T[T_P, a, c]
                    W[B_VEL, a, c, b] = T[T_V, a, c]
    controller.estimates(X, c0, G.followers, D, W[B_PHAT])


@njit(**_INLINE)
def gather(X, T, G, W):
    """The bus: leaders from the target, followers from the plant and the estimator."""
    leaders_and_estimates(T, G, X, S_PLANT, W)
    plant.kinematics(X, G.followers, W[B_P], W[B_VEL], W[B_H], W[B_SPD])


@njit(**_INLINE)
def bus_of(W):
    """The named views of the bus array."""
    return Bus(W[B_P], W[B_VEL], W[B_H], W[B_SPD], W[B_PHAT])


@njit(**_INLINE)
def _estimator_bus(blk, bus, par, mem):
    """The bus the estimator reads: its own velocity from the sensor (true, or noisy)."""
    vel = sensor.own_velocity(blk, bus, par.sensor, mem.sensor)
    return Bus(bus.P, vel, bus.H, bus.SPD, bus.PHAT)


@njit(**_INLINE)
def rhs(t, X, T, G, par, mem, W, g, present, rows, ws, CMD, dX, U, want_u, blk):
    """Closed-loop right-hand side dX = F(t, X) of B runs; ``T`` holds the targets at t.

    ``par``: :class:`~slaft.sim.signals.Parameters`, ``mem``: :class:`~slaft.sim.signals.Memory`,
    ``rows`` = (rows_s, rows_e) of the communication.  ``U`` (the
    recorded inputs) is written by the plant (some only if ``want_u``).
    """
    gather(X, T, G, W)
    bus = bus_of(W)
    sensor.measure(t, blk, bus, G, par.sensor, mem.sensor, g, present)
    nphat, nvel = comm.neighbours(t, blk, bus, par.comm, mem.comm)
    nb = Neighbours(nphat, nvel, rows[0], rows[1])
    meas = Measurements(g, present, RECIPROCAL_SENSOR)
    command(t, T, G, par.controller, bus, meas, nb, ws, CMD)
    plant.rates(X, CMD, G.followers, par.plant, W[B_VEL], dX, U, want_u)
    controller.estimator(t, G, par.controller, _estimator_bus(blk, bus, par, mem), meas, nb, ws,
                         S_PLANT, D, dX)  # fmt: skip


@njit(**_JIT)
def sense_and_command(t, T, G, par, mem, W, g, present, rows, ws, CMD, blk):
    """The controller's command from a filled bus (the Python-level loop's first stage)."""
    bus = bus_of(W)
    sensor.measure(t, blk, bus, G, par.sensor, mem.sensor, g, present)
    nphat, nvel = comm.neighbours(t, blk, bus, par.comm, mem.comm)
    nb = Neighbours(nphat, nvel, rows[0], rows[1])
    command(t, T, G, par.controller, bus, Measurements(g, present, RECIPROCAL_SENSOR), nb, ws,
            CMD)  # fmt: skip


@njit(**_JIT)
def sense_and_estimate(t, G, par, mem, W, g, present, rows, ws, dX, c0, blk):
    """The estimator's rates from a filled bus (``VEL``: own velocities under the command)
    into the columns c0 .. of ``dX`` (the Python-level loop's stages)."""
    bus = bus_of(W)
    sensor.measure(t, blk, bus, G, par.sensor, mem.sensor, g, present)
    nphat, nvel = comm.neighbours(t, blk, bus, par.comm, mem.comm)
    nb = Neighbours(nphat, nvel, rows[0], rows[1])
    meas = Measurements(g, present, RECIPROCAL_SENSOR)
    controller.estimator(t, G, par.controller, _estimator_bus(blk, bus, par, mem), meas, nb, ws,
                         c0, D, dX)  # fmt: skip


@njit(**_JIT)
def step_start(t, gs, s, blk, G, par, mem, draws, W, g, present):
    """The sensor's and the communication's step-start hooks on a filled bus."""
    if STEP_START:
        bus = bus_of(W)
        sensor.step_start(t, gs, s, blk, bus, G, par.sensor, mem.sensor, draws[0], g, present)
        comm.step_start(t, gs, s, blk, bus, G, par.comm, mem.comm, draws[1])


@kernel
def _axpy(out, x, h, k):
    """out = x + h k (an RK4 stage state)."""
    nf, S, B = x.shape
    for i in range(nf):
        for c in range(S):
            for b in range(B):
                out[i, c, b] = x[i, c, b] + h * k[i, c, b]


@kernel
def events(X, Tn, G, all_i, all_j, U, lim, P, active, out):
    """Per run: 0 or a status code, with the agents involved, into ``out`` (B, 3).

    ``lim`` = (safety distance, v_min, sin α_max).  Non-finite states first, then the
    plant's own events (``plant.end_event``), then collisions of neighbours.
    """
    is_leader, followers = G.is_leader, G.followers
    nf, S, B = X.shape
    n = is_leader.shape[0]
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
            code = plant.end_event(X, U, k, b, lim[1], lim[2])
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


@njit(**_JIT, parallel=PARALLEL, nogil=True)
def run_chunk(X, t0, dt, nsteps, rec_first, rec_every, final, grid, r, G, all_i, all_j,
              par_plant, par_controller, par_sensor, par_comm, mem_sensor, mem_comm,
              draws_sensor, draws_comm, rows_s, rows_e, lim, recX, recU, status, ev_t, ev_i,
              ev_j):  # fmt: skip
    """Advance every running run by ``nsteps`` RK4 steps of size ``dt``.

    ``X`` (n_blocks, n_f, S, Bb): blocks of runs (processed in parallel in the parallel
    variant).  ``grid`` = (A, Ȧ, Ä, b, ḃ, b̈) of the maneuver at the half-step times
    t0 + k dt/2, k = 0..2·nsteps.  ``par_*``: the components' parameters; ``mem_*``: their
    memories; ``draws_*``: their random numbers of this chunk, blocked; ``rows_*``: the
    communication's rows (separate arguments: numba's parallel loop cannot pass empty tuples
    nested in a tuple).  The state is recorded before step s when (rec_first + s) is a multiple
    of ``rec_every``, into slot (rec_first + s) // rec_every of ``recX`` (n_blocks, R, n_f, S,
    Bb), and after the last step if ``final`` (into the next slot when the last step is not a
    multiple of ``rec_every``).  A run whose status becomes nonzero stops; its state stays
    at the event.
    """
    A, dA, ddA, b, db, ddb = grid
    nblk, nf, S, Bb = X.shape
    n = r.shape[0]
    ms = G.sens_i.shape[0]
    n_g = ms if RECIPROCAL_SENSOR else 2 * ms  # rows of g: per undirected / directed edge
    for blk in prange(nblk):
        par = Parameters(par_plant, par_controller, par_sensor, par_comm)
        mem = Memory(mem_sensor, mem_comm)
        rows = (rows_s, rows_e)
        # 1-D allocations reshaped: every shape type of np.zeros is one more compiled
        # overload, so the loop allocates only 1-D arrays (docs/architecture.md, cold start)
        W = np.zeros(N_BUS * n * 3 * Bb).reshape((N_BUS, n, 3, Bb))  # 3 coordinates (2-D: z = 0)
        g = np.zeros(n_g * 3 * Bb).reshape((n_g, 3, Bb))
        present = np.ones(2 * ms * Bb, dtype=np.bool_).reshape((2 * ms, Bb))
        ws = controller.workspace(n, Bb)
        CMD = np.zeros(nf * 4 * Bb).reshape((nf, 4, Bb))
        Xb = X[blk]
        K = np.zeros(4 * nf * S * Bb).reshape((4, nf, S, Bb))  # the RK4 stage rates k1 .. k4
        tmp = np.zeros(nf * S * Bb).reshape((nf, S, Bb))
        U = np.zeros(nf * N_U * Bb).reshape((nf, N_U, Bb))
        ev = np.zeros(Bb * 3, dtype=np.int64).reshape((Bb, 3))
        active = np.ones(Bb, dtype=np.bool_)
        T = np.zeros(3 * n * 3).reshape((3, n, 3))  # the targets of the current stage
        for bb in range(Bb):
            active[bb] = status[blk, bb] == ST_OK
        last = nsteps + 1 if final else nsteps
        done = False
        for s in range(last):
            n_active = 0
            for bb in range(Bb):
                n_active += active[bb]
            if n_active == 0:
                break
            t = t0 + s * dt
            i0 = 2 * s
            gs = rec_first + s
            record = gs % rec_every == 0 or (final and s == nsteps)
            # the stages in a loop: one call site of rhs (inlined), so its code is compiled once
            for st in range(FIRST_STAGE, 4):
                if st == FIRST_STAGE:
                    targets(A[i0], dA[i0], ddA[i0], b[i0], db[i0], ddb[i0], r, T)
                if STEP_START:
                    if st == 0:
                        gather(Xb, T, G, W)
                        bus = bus_of(W)
                        sensor.step_start(t, gs, s, blk, bus, G, par_sensor, mem_sensor,
                                          draws_sensor, g, present)  # fmt: skip
                        comm.step_start(t, gs, s, blk, bus, G, par_comm, mem_comm,
                                        draws_comm)  # fmt: skip
                if st > 0:
                    _axpy(tmp, Xb, (0.5 if st < 3 else 1.0) * dt, K[st - 1])
                if st == 1 or st == 3:
                    i = i0 + (st + 1) // 2
                    targets(A[i], dA[i], ddA[i], b[i], db[i], ddb[i], r, T)
                ts = t if st <= 0 else (t + 0.5 * dt if st < 3 else t + dt)
                rhs(ts, Xb if st <= 0 else tmp, T, G, par, mem, W, g, present, rows, ws, CMD,
                    K[max(st, 0)], U, st == 0 and record, blk)  # fmt: skip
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
                            code = plant.start_event(U, k, bb, lim[1], lim[2])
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
                    for bb in range(Bb):
                        # a select, not a branch: stopped runs keep their state, and the
                        # loop vectorises without masked memory operations
                        x = Xb[k, c, bb]
                        dx = h6 * (
                            K[0, k, c, bb]
                            + 2.0 * K[1, k, c, bb]
                            + 2.0 * K[2, k, c, bb]
                            + K[3, k, c, bb]
                        )
                        Xb[k, c, bb] = x + dx if active[bb] else x
            plant.project(Xb)
            events(Xb, T, G, all_i, all_j, U, lim, W[B_P], active, ev)
            for bb in range(Bb):
                code = ev[bb, 0]
                if code != ST_OK:
                    status[blk, bb] = code
                    ev_t[blk, bb] = t + dt
                    ev_i[blk, bb] = ev[bb, 1]
                    ev_j[blk, bb] = ev[bb, 2]
                    active[bb] = False


@njit(**_JIT)
def rhs_single(t, X, grid, r, G, par, mem, rows):
    """Allocating wrapper of :func:`rhs` for one run (``X`` (n_f, S)): (dX, U), for solve_ivp
    and the Python-level loop."""
    A, dA, ddA, b, db, ddb = grid
    n = r.shape[0]
    nf, S = X.shape
    Xb = np.empty((nf, S, 1))
    Xb[:, :, 0] = X
    T = np.zeros((3, n, 3))
    targets(A, dA, ddA, b, db, ddb, r, T)
    W = np.zeros((N_BUS, n, 3, 1))
    ms = G.sens_i.shape[0]
    g = np.zeros((ms if RECIPROCAL_SENSOR else 2 * ms, 3, 1))
    present = np.ones((2 * ms, 1), dtype=np.bool_)
    dX = np.zeros((nf, S, 1))
    U = np.zeros((nf, N_U, 1))
    CMD = np.zeros((nf, 4, 1))
    ws = controller.workspace(n, 1)
    rhs(t, Xb, T, G, par, mem, W, g, present, rows, ws, CMD, dX, U, True, 0)
    return dX[:, :, 0].copy(), U[:, :, 0].copy()


@njit(**_JIT)
def events_single(X, A, b, r, G, all_i, all_j, U, lim):
    """Status (code, agent, other) of one run's state ``X`` (n_f, S) with inputs ``U``."""
    n, d = r.shape
    nf, S = X.shape
    Xb = np.empty((nf, S, 1))
    Xb[:, :, 0] = X
    Ub = np.empty((nf, N_U, 1))
    Ub[:, :, 0] = U
    T = np.zeros((3, n, 3))
    z = np.zeros((d, d))
    targets(A, z, z, b, np.zeros(d), np.zeros(d), r, T)
    out = np.zeros((1, 3), dtype=np.int64)
    active = np.ones(1, dtype=np.bool_)
    for k in range(nf):
        code = plant.start_event(Ub, k, 0, lim[1], lim[2])
        if code != ST_OK:
            return code, G.followers[k], -1
    events(Xb, T, G, all_i, all_j, Ub, lim, np.zeros((n, 3, 1)), active, out)
    return out[0, 0], out[0, 1], out[0, 2]
