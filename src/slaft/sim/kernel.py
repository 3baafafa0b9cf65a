"""The compiled closed loop: sensors → estimator → controller → plant, and the RK4 stepper.

This is the only place where plants, sensors, estimator and controllers meet.  The engine
(:mod:`slaft.sim.engine`) owns the true state; the controller kernels of
:mod:`slaft.control.laws` receive only what the agents have (bearings, their own velocity,
neighbours' messages).  One code path serves one run and a batch: runs are the innermost
array axis (length B; B = 1 for one run), so the inner loops vectorise across runs, and
blocks of runs are spread over threads.

State of follower k (``X[k, :, b]``, followers in ascending agent order):

==========  ========================================================  ==
mode        columns                                                    S
==========  ========================================================  ==
unicycle    x, y, hx, hy, p̂x, p̂y  (h = [cos θ, sin θ], Remark rema:2D)   6
matrix      x, y, z, hx, hy, hz, v, p̂x, p̂y, p̂z  (eq. 3D_unicycle_matrix)  10
sixstate    x, y, z, v, α, β, p̂x, p̂y, p̂z  (eq. 3d_unicycle)               9
==========  ========================================================  ==

Recorded inputs ``U[k, :, b]``: unicycle (v, ω, 0, 0); 3-D (T, L, ϱ, τ).
Leaders follow p_i*(t) exactly (Section 2.4); their rows come from the maneuver grid.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..control.laws import (
    add_relative_velocity_term,
    bearing_mismatch,
    estimator_rate,
    kappa,
    perturbation,
    slaft2d_inputs,
    slaft3d_inputs,
    stress_feedback,
)
from ..models.fixedwing import (
    angles_from_heading,
    fixedwing_rates,
    heading_from_angles,
    matrix_rates,
    virtual_to_real,
)

MODE_UNICYCLE, MODE_MATRIX, MODE_SIXSTATE = 0, 1, 2
STATE_SIZE = {MODE_UNICYCLE: 6, MODE_MATRIX: 10, MODE_SIXSTATE: 9}
PHAT_COL = {MODE_UNICYCLE: 4, MODE_MATRIX: 7, MODE_SIXSTATE: 6}

# par: float parameters
P_KDELTA, P_KP, P_KV, P_KSCALE, P_KDECAY, P_EPS, P_OMEGAR, P_MASS, P_G, P_DRAG = range(10)
N_PAR = 10
# opt: integer options
O_MODE, O_SCHEME, O_FF, O_HFF, O_EXTRA = range(5)
N_OPT = 5
SCHEME_SLAFT, SCHEME_PERTURBED = 0, 1
HFF_DESIRED, HFF_PAPER = 0, 1

# run status codes (see slaft.sim.status); ST_PAD marks padding slots of the last block
ST_OK, ST_COLLISION, ST_STALL, ST_SINGULAR, ST_DIVERGED = 0, 1, 2, 3, 4
ST_PAD = -1

# work array slots: W has shape (N_WORK, n, 3, B), T (targets) (3, n, 3); 2-D: z = 0
W_P, W_VEL, W_PHAT, W_EST, W_F = range(5)
N_WORK = 5
T_P, T_V, T_A = range(3)

_JIT = {"cache": True, "error_model": "numpy"}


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


@njit(**_JIT)
def measure_bearings(p, sens_i, sens_j, g):
    """Sensor model: unit bearings g_ij = (p_j - p_i)/‖p_j - p_i‖ of the sensing edges."""
    B = p.shape[2]
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        for b in range(B):
            ex = p[j, 0, b] - p[i, 0, b]
            ey = p[j, 1, b] - p[i, 1, b]
            ez = p[j, 2, b] - p[i, 2, b]
            inv = 1.0 / np.sqrt(ex * ex + ey * ey + ez * ez)
            g[k, 0, b] = ex * inv
            g[k, 1, b] = ey * inv
            g[k, 2, b] = ez * inv


@njit(**_JIT)
def _gather(X, T, is_leader, followers, mode, W):
    """True positions, velocities and estimates of all agents (leaders from the target).

    Only the first d coordinates are written: a 2-D problem keeps z = 0 in ``W``.
    """
    n = T.shape[1]
    d = 2 if mode == MODE_UNICYCLE else 3
    B = X.shape[2]
    for a in range(n):
        if is_leader[a]:
            for c in range(d):
                for b in range(B):
                    W[W_P, a, c, b] = T[T_P, a, c]
                    W[W_PHAT, a, c, b] = T[T_P, a, c]
                    W[W_VEL, a, c, b] = T[T_V, a, c]
    pc = 4 if mode == MODE_UNICYCLE else (7 if mode == MODE_MATRIX else 6)
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(d):
            for b in range(B):
                W[W_P, a, c, b] = X[k, c, b]
                W[W_PHAT, a, c, b] = X[k, pc + c, b]
        if mode == MODE_MATRIX:
            for c in range(3):
                for b in range(B):
                    W[W_VEL, a, c, b] = X[k, 6, b] * X[k, 3 + c, b]
        elif mode == MODE_SIXSTATE:
            for b in range(B):
                hx, hy, hz = heading_from_angles(X[k, 4, b], X[k, 5, b])
                W[W_VEL, a, 0, b] = X[k, 3, b] * hx
                W[W_VEL, a, 1, b] = X[k, 3, b] * hy
                W[W_VEL, a, 2, b] = X[k, 3, b] * hz
        # unicycle: the velocity depends on the input v, filled by the controller


@njit(**_JIT)
def rhs(t, X, T, G, par, opt, W, g, sig, kap, dX, U, want_u):
    """Closed-loop right-hand side dX = F(t, X) of B runs; ``T`` holds the targets at t.

    ``G`` = (is_leader, followers, sens_i, sens_j, str_i, str_j, str_w): the graph.

    ``U`` (the real inputs) is written for the unicycle and the 6-state model always, for
    the matrix model only if ``want_u`` (they are not needed to integrate it).
    """
    is_leader, followers, sens_i, sens_j, str_i, str_j, str_w = G
    mode = opt[O_MODE]
    d = 2 if mode == MODE_UNICYCLE else 3
    B = X.shape[2]
    perturbed = opt[O_SCHEME] == SCHEME_PERTURBED
    k_delta = par[P_KDELTA]
    k_p = par[P_KP]
    eps = par[P_EPS]
    _gather(X, T, is_leader, followers, mode, W)
    measure_bearings(W[W_P], sens_i, sens_j, g)
    if perturbed:
        bearing_mismatch(W[W_PHAT], g, sens_i, sens_j, sig)
        kappa(t, d, par[P_KSCALE], par[P_KDECAY], kap)
    F = W[W_F]
    VEL = W[W_VEL]
    EST = W[W_EST]
    nf = followers.shape[0]
    if mode == MODE_UNICYCLE:
        # eq. 2D_LAF: q_i = -k_p Σ ϖ_ij (p̂_i - p̂_j) + ṗ_i*  (- ð_i)
        stress_feedback(W[W_PHAT], VEL, str_i, str_j, str_w, is_leader, k_p, 0.0, F)
        for k in range(nf):
            a = followers[k]
            vx = T[T_V, a, 0]
            vy = T[T_V, a, 1]
            if opt[O_HFF] == HFF_DESIRED:
                sp2 = vx * vx + vy * vy
                wff = (vx * T[T_A, a, 1] - vy * T[T_A, a, 0]) / sp2 if sp2 > 1e-12 else 0.0
            else:
                wff = par[P_OMEGAR]
            for b in range(B):
                hx = X[k, 2, b]
                hy = X[k, 3, b]
                qx = -F[a, 0, b] + vx
                qy = -F[a, 1, b] + vy
                if perturbed:
                    # 2-D analogue of ð_i: velocity error of the unperturbed command h hᵀ q
                    hq = hx * qx + hy * qy
                    qx -= perturbation(hq * hx - vx, sig[a, b], kap[0], eps)
                    qy -= perturbation(hq * hy - vy, sig[a, b], kap[1], eps)
                v, om = slaft2d_inputs(hx, hy, qx, qy, wff)
                VEL[a, 0, b] = v * hx
                VEL[a, 1, b] = v * hy
                dX[k, 0, b] = v * hx  # ṗ = v h
                dX[k, 1, b] = v * hy
                dX[k, 2, b] = -om * hy  # ḣ = ω h^⊥  (θ̇ = ω with h = [cos θ, sin θ])
                dX[k, 3, b] = om * hx
                U[k, 0, b] = v
                U[k, 1, b] = om
                U[k, 2, b] = 0.0
                U[k, 3, b] = 0.0
        estimator_rate(W[W_PHAT], VEL, g, sens_i, sens_j, is_leader, k_delta, EST)
        if perturbed and opt[O_EXTRA] == 1:
            add_relative_velocity_term(VEL, str_i, str_j, str_w, is_leader, k_p, EST)
        for k in range(nf):
            a = followers[k]
            for b in range(B):
                dX[k, 4, b] = EST[a, 0, b]
                dX[k, 5, b] = EST[a, 1, b]
        return
    # 3-D: f_i of eq. SLAF_ori; estimator eq. pos_esti (+ the extra term of eq. LAF_per)
    stress_feedback(W[W_PHAT], VEL, str_i, str_j, str_w, is_leader, k_p, par[P_KV], F)
    estimator_rate(W[W_PHAT], VEL, g, sens_i, sens_j, is_leader, k_delta, EST)
    if perturbed and opt[O_EXTRA] == 1:
        add_relative_velocity_term(VEL, str_i, str_j, str_w, is_leader, k_p, EST)
    mass = par[P_MASS]
    grav = par[P_G]
    drag = par[P_DRAG]
    ff = opt[O_FF]
    for k in range(nf):
        a = followers[k]
        ax = T[T_A, a, 0]
        ay = T[T_A, a, 1]
        az = T[T_A, a, 2]
        for b in range(B):
            ux = -F[a, 0, b]
            uy = -F[a, 1, b]
            uz = -F[a, 2, b]
            if perturbed:
                ux -= perturbation(VEL[a, 0, b] - T[T_V, a, 0], sig[a, b], kap[0], eps)
                uy -= perturbation(VEL[a, 1, b] - T[T_V, a, 1], sig[a, b], kap[1], eps)
                uz -= perturbation(VEL[a, 2, b] - T[T_V, a, 2], sig[a, b], kap[2], eps)
            if mode == MODE_MATRIX:
                hx = X[k, 3, b]
                hy = X[k, 4, b]
                hz = X[k, 5, b]
                v = X[k, 6, b]
                tau, wx, wy, wz = slaft3d_inputs(hx, hy, hz, v, ux, uy, uz, ax, ay, az, ff)
                r0, r1, r2, r3, r4, r5, r6 = matrix_rates(hx, hy, hz, v, tau, wx, wy, wz)
                dX[k, 0, b] = r0
                dX[k, 1, b] = r1
                dX[k, 2, b] = r2
                dX[k, 3, b] = r3
                dX[k, 4, b] = r4
                dX[k, 5, b] = r5
                dX[k, 6, b] = r6
                if want_u:
                    al, be = angles_from_heading(hx, hy, hz)
                    thrust, lift, bank, _, _ = virtual_to_real(
                        v, al, be, tau, wx, wy, wz, mass, grav, drag
                    )
                    U[k, 0, b] = thrust
                    U[k, 1, b] = lift
                    U[k, 2, b] = bank
                    U[k, 3, b] = tau
                pc = 7
            else:
                v = X[k, 3, b]
                al = X[k, 4, b]
                be = X[k, 5, b]
                hx, hy, hz = heading_from_angles(al, be)
                tau, wx, wy, wz = slaft3d_inputs(hx, hy, hz, v, ux, uy, uz, ax, ay, az, ff)
                thrust, lift, bank, _, _ = virtual_to_real(
                    v, al, be, tau, wx, wy, wz, mass, grav, drag
                )
                r0, r1, r2, r3, r4, r5 = fixedwing_rates(
                    v, al, be, thrust, lift, bank, mass, grav, drag
                )
                dX[k, 0, b] = r0
                dX[k, 1, b] = r1
                dX[k, 2, b] = r2
                dX[k, 3, b] = r3
                dX[k, 4, b] = r4
                dX[k, 5, b] = r5
                U[k, 0, b] = thrust
                U[k, 1, b] = lift
                U[k, 2, b] = bank
                U[k, 3, b] = tau
                pc = 6
            for c in range(3):
                dX[k, pc + c, b] = EST[a, c, b]


@njit(**_JIT)
def _axpy(out, x, h, k):
    """out = x + h k (an RK4 stage state)."""
    nf, S, B = x.shape
    for i in range(nf):
        for c in range(S):
            for b in range(B):
                out[i, c, b] = x[i, c, b] + h * k[i, c, b]


@njit(**_JIT)
def _normalize(X, c0, nc):
    """Scale columns c0 .. c0+nc-1 of every follower's state (a heading vector) to norm 1."""
    nf, _, B = X.shape
    for k in range(nf):
        for b in range(B):
            nrm = 0.0
            for c in range(c0, c0 + nc):
                nrm += X[k, c, b] ** 2
            nrm = np.sqrt(nrm)
            if nrm > 0.0:
                for c in range(c0, c0 + nc):
                    X[k, c, b] /= nrm


@njit(**_JIT)
def _events(X, Tn, r, is_leader, followers, all_i, all_j, mode, U, lim, P, active, out):
    """Per run: 0 or a status code, with the agents involved, into ``out`` (B, 3).

    ``lim`` = (safety distance, v_min, sin α_max).  For the unicycle the speed is the input
    in ``U`` (of the evaluation at the start of the step); for 3-D it is the state.
    """
    nf, S, B = X.shape
    n, d = r.shape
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
            if mode == MODE_UNICYCLE:
                v = U[k, 0, b]
            elif mode == MODE_MATRIX:
                v = X[k, 6, b]
            else:
                v = X[k, 3, b]
            if v <= lim[1]:
                out[b, 0] = ST_STALL
                out[b, 1] = followers[k]
            elif mode == MODE_MATRIX and abs(X[k, 5, b]) >= lim[2]:
                out[b, 0] = ST_SINGULAR
                out[b, 1] = followers[k]
            elif mode == MODE_SIXSTATE and abs(np.sin(X[k, 4, b])) >= lim[2]:
                out[b, 0] = ST_SINGULAR
                out[b, 1] = followers[k]
    for a in range(n):
        if is_leader[a]:
            for c in range(d):
                for b in range(B):
                    P[a, c, b] = Tn[T_P, a, c]
    for k in range(nf):
        for c in range(d):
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
            for c in range(d):
                s += (P[j, c, b] - P[i, c, b]) ** 2
            if s < safety2:
                out[b, 0] = ST_COLLISION
                out[b, 1] = i
                out[b, 2] = j


@njit(cache=True, error_model="numpy", parallel=True)
def run_chunk(
    X,
    t0,
    dt,
    nsteps,
    rec_first,
    rec_every,
    final,
    A,
    dA,
    ddA,
    b,
    db,
    ddb,
    r,
    is_leader,
    followers,
    sens_i,
    sens_j,
    str_i,
    str_j,
    str_w,
    all_i,
    all_j,
    par,
    opt,
    lim,
    recX,
    recU,
    status,
    ev_t,
    ev_i,
    ev_j,
):
    """Advance every running run by ``nsteps`` RK4 steps of size ``dt``.

    ``X`` (n_blocks, n_f, S, Bb): blocks of runs, processed in parallel.  The maneuver
    arrays hold A, Ȧ, Ä, b, ḃ, b̈ at the half-step times t0 + k dt/2, k = 0..2·nsteps.
    The state is recorded before step s when (rec_first + s) is a multiple of
    ``rec_every``, into slot (rec_first + s) // rec_every of ``recX`` (n_blocks, R, n_f, S,
    Bb), and after the last step if ``final`` (into the next slot when the last step is not
    a multiple of ``rec_every``).  A run whose status becomes nonzero stops; its state stays
    at the event.
    """
    nblk, nf, S, Bb = X.shape
    n = r.shape[0]
    ms = sens_i.shape[0]
    mode = opt[O_MODE]
    G = (is_leader, followers, sens_i, sens_j, str_i, str_j, str_w)
    for blk in prange(nblk):
        W = np.zeros((N_WORK, n, 3, Bb))  # 3 coordinates (2-D: z = 0)
        g = np.zeros((ms, 3, Bb))
        sig = np.zeros((n, Bb))
        kap = np.zeros(3)
        Xb = X[blk]
        k1 = np.empty((nf, S, Bb))
        k2 = np.empty((nf, S, Bb))
        k3 = np.empty((nf, S, Bb))
        k4 = np.empty((nf, S, Bb))
        tmp = np.empty((nf, S, Bb))
        U = np.zeros((nf, 4, Bb))
        ev = np.zeros((Bb, 3), dtype=np.int64)
        active = np.empty(Bb, dtype=np.bool_)
        Ta = np.zeros((3, n, 3))
        Tb = np.zeros((3, n, 3))
        Tc = np.zeros((3, n, 3))
        for bb in range(Bb):
            active[bb] = status[blk, bb] == ST_OK
        last = nsteps + 1 if final else nsteps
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
            targets(A[i0], dA[i0], ddA[i0], b[i0], db[i0], ddb[i0], r, Ta)
            rhs(t, Xb, Ta, G, par, opt, W, g, sig, kap, k1, U, record)
            if record:
                slot = (gs + rec_every - 1) // rec_every  # the last step may be off the grid
                for k in range(nf):
                    for c in range(S):
                        for bb in range(Bb):
                            if active[bb]:
                                recX[blk, slot, k, c, bb] = Xb[k, c, bb]
                    for c in range(4):
                        for bb in range(Bb):
                            if active[bb]:
                                recU[blk, slot, k, c, bb] = U[k, c, bb]
            if s == nsteps:
                break
            if mode == MODE_UNICYCLE:  # the unicycle's speed is the input at the step start
                for k in range(nf):
                    for bb in range(Bb):
                        if active[bb] and U[k, 0, bb] <= lim[1]:
                            status[blk, bb] = ST_STALL
                            ev_t[blk, bb] = t
                            ev_i[blk, bb] = followers[k]
                            active[bb] = False
            _axpy(tmp, Xb, 0.5 * dt, k1)
            i1 = i0 + 1
            targets(A[i1], dA[i1], ddA[i1], b[i1], db[i1], ddb[i1], r, Tb)
            rhs(t + 0.5 * dt, tmp, Tb, G, par, opt, W, g, sig, kap, k2, U, False)
            _axpy(tmp, Xb, 0.5 * dt, k2)
            rhs(t + 0.5 * dt, tmp, Tb, G, par, opt, W, g, sig, kap, k3, U, False)
            _axpy(tmp, Xb, dt, k3)
            i2 = i0 + 2
            targets(A[i2], dA[i2], ddA[i2], b[i2], db[i2], ddb[i2], r, Tc)
            rhs(t + dt, tmp, Tc, G, par, opt, W, g, sig, kap, k4, U, False)
            h6 = dt / 6.0
            for k in range(nf):
                for c in range(S):
                    for bb in range(Bb):
                        if active[bb]:
                            Xb[k, c, bb] += h6 * (
                                k1[k, c, bb]
                                + 2.0 * k2[k, c, bb]
                                + 2.0 * k3[k, c, bb]
                                + k4[k, c, bb]
                            )
            if mode == MODE_MATRIX:  # keep h on the unit sphere (columns hx, hy, hz)
                _normalize(Xb, 3, 3)
            elif mode == MODE_UNICYCLE:  # keep h on the unit circle (columns hx, hy)
                _normalize(Xb, 2, 2)
            _events(Xb, Tc, r, is_leader, followers, all_i, all_j, mode, U, lim, W[W_P], active, ev)
            for bb in range(Bb):
                code = ev[bb, 0]
                if mode == MODE_UNICYCLE and code == ST_STALL:
                    code = ST_OK  # checked at the start of the step, with that step's input
                if code != ST_OK:
                    status[blk, bb] = code
                    ev_t[blk, bb] = t + dt
                    ev_i[blk, bb] = ev[bb, 1]
                    ev_j[blk, bb] = ev[bb, 2]
                    active[bb] = False


@njit(**_JIT)
def rhs_single(
    t,
    X,
    A,
    dA,
    ddA,
    b,
    db,
    ddb,
    r,
    is_leader,
    followers,
    sens_i,
    sens_j,
    str_i,
    str_j,
    str_w,
    par,
    opt,
):
    """Allocating wrapper of :func:`rhs` for one run (``X`` (n_f, S)), for solve_ivp."""
    n = r.shape[0]
    nf, S = X.shape
    Xb = np.empty((nf, S, 1))
    Xb[:, :, 0] = X
    T = np.zeros((3, n, 3))
    targets(A, dA, ddA, b, db, ddb, r, T)
    W = np.zeros((N_WORK, n, 3, 1))
    g = np.zeros((sens_i.shape[0], 3, 1))
    dX = np.zeros((nf, S, 1))
    U = np.zeros((nf, 4, 1))
    G = (is_leader, followers, sens_i, sens_j, str_i, str_j, str_w)
    rhs(t, Xb, T, G, par, opt, W, g, np.zeros((n, 1)), np.zeros(3), dX, U, True)
    return dX[:, :, 0].copy(), U[:, :, 0].copy()


@njit(**_JIT)
def events_single(X, A, b, r, is_leader, followers, all_i, all_j, mode, U, lim):
    """Status of one run's state ``X`` (n_f, S) with inputs ``U`` (n_f, 4) at targets (A, b)."""
    n, d = r.shape
    nf, S = X.shape
    Xb = np.empty((nf, S, 1))
    Xb[:, :, 0] = X
    Ub = np.empty((nf, 4, 1))
    Ub[:, :, 0] = U
    T = np.zeros((3, n, 3))
    z = np.zeros((d, d))
    targets(A, z, z, b, np.zeros(d), np.zeros(d), r, T)
    out = np.zeros((1, 3), dtype=np.int64)
    active = np.ones(1, dtype=np.bool_)
    _events(
        Xb,
        T,
        r,
        is_leader,
        followers,
        all_i,
        all_j,
        mode,
        Ub,
        lim,
        np.zeros((n, 3, 1)),
        active,
        out,
    )
    return out[0, 0], out[0, 1], out[0, 2]
