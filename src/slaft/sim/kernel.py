"""The compiled closed loop: sensors → estimator → controller → plant, and the RK4 stepper.

This is the only place where plants, sensors, estimator and controllers meet.  The engine
(:mod:`slaft.sim.engine`) owns the true state; the controller kernels of
:mod:`slaft.control.laws` receive only what the agents have (bearings, their own velocity,
neighbours' messages).  One code path serves one run and a batch of B runs (leading axis).

State of follower k (rows of ``X[b]``, followers in ascending agent order):

==========  =====================================================  ==
mode        columns                                                 S
==========  =====================================================  ==
unicycle    x, y, θ, p̂x, p̂y                                          5
matrix      x, y, z, hx, hy, hz, v, p̂x, p̂y, p̂z  (eq. 3D_unicycle_matrix)  10
sixstate    x, y, z, v, α, β, p̂x, p̂y, p̂z  (eq. 3d_unicycle)              9
==========  =====================================================  ==

Recorded inputs ``U`` per follower: unicycle (v, ω, 0, 0); 3-D (T, L, ϱ, τ).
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
STATE_SIZE = {MODE_UNICYCLE: 5, MODE_MATRIX: 10, MODE_SIXSTATE: 9}
PHAT_COL = {MODE_UNICYCLE: 3, MODE_MATRIX: 7, MODE_SIXSTATE: 6}

# par: float parameters
P_KDELTA, P_KP, P_KV, P_KSCALE, P_KDECAY, P_EPS, P_OMEGAR, P_MASS, P_G, P_DRAG = range(10)
N_PAR = 10
# opt: integer options
O_MODE, O_SCHEME, O_FF, O_HFF, O_EXTRA = range(5)
N_OPT = 5
SCHEME_SLAFT, SCHEME_PERTURBED = 0, 1
HFF_DESIRED, HFF_PAPER = 0, 1

# run status codes (see slaft.sim.status)
ST_OK, ST_COLLISION, ST_STALL, ST_SINGULAR, ST_DIVERGED = 0, 1, 2, 3, 4

# work array slots (W has shape (N_WORK, n, d))
W_P, W_VEL, W_PHAT, W_EST, W_F, W_VST, W_AST = range(7)
N_WORK = 7


@njit(cache=True)
def _targets_and_followers(X, A, dA, ddA, b, db, ddb, r, is_leader, followers, mode, W):
    """Fill true positions, velocities, estimates and targets of all agents into W."""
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
            W[W_VST, a, c] = vs
            W[W_AST, a, c] = acs
            if is_leader[a]:
                W[W_P, a, c] = ps
                W[W_VEL, a, c] = vs
                W[W_PHAT, a, c] = ps
    pc = 3 if mode == MODE_UNICYCLE else (7 if mode == MODE_MATRIX else 6)
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(d):
            W[W_P, a, c] = X[k, c]
            W[W_PHAT, a, c] = X[k, pc + c]
        if mode == MODE_MATRIX:
            for c in range(3):
                W[W_VEL, a, c] = X[k, 6] * X[k, 3 + c]
        elif mode == MODE_SIXSTATE:
            hx, hy, hz = heading_from_angles(X[k, 4], X[k, 5])
            W[W_VEL, a, 0] = X[k, 3] * hx
            W[W_VEL, a, 1] = X[k, 3] * hy
            W[W_VEL, a, 2] = X[k, 3] * hz
        # unicycle: velocity depends on the input v, filled by the controller


@njit(cache=True)
def measure_bearings(p, sens_i, sens_j, g):
    """Sensor model: unit bearings g_ij = (p_j - p_i)/‖p_j - p_i‖ of the sensing edges."""
    d = p.shape[1]
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        nrm = 0.0
        for c in range(d):
            nrm += (p[j, c] - p[i, c]) ** 2
        nrm = np.sqrt(nrm)
        for c in range(d):
            g[k, c] = (p[j, c] - p[i, c]) / nrm


@njit(cache=True)
def rhs(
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
    W,
    g,
    sig,
    small,
    dX,
    U,
):
    """Closed-loop right-hand side dX = F(t, X) of one run (all followers)."""
    d = r.shape[1]
    mode = opt[O_MODE]
    perturbed = opt[O_SCHEME] == SCHEME_PERTURBED
    k_delta = par[P_KDELTA]
    k_p = par[P_KP]
    _targets_and_followers(X, A, dA, ddA, b, db, ddb, r, is_leader, followers, mode, W)
    measure_bearings(W[W_P], sens_i, sens_j, g)
    if perturbed:
        bearing_mismatch(W[W_PHAT], g, sens_i, sens_j, sig)
        kappa(t, d, par[P_KSCALE], par[P_KDECAY], small[0])
    kap = small[0]
    q = small[1]
    derr = small[2]
    dist = small[3]
    nf = followers.shape[0]
    if mode == MODE_UNICYCLE:
        # eq. 2D_LAF: q_i = -k_p Σ ϖ_ij (p̂_i - p̂_j) + ṗ_i*  (- ð_i)
        stress_feedback(W[W_PHAT], W[W_VEL], str_i, str_j, str_w, is_leader, k_p, 0.0, W[W_F])
        for k in range(nf):
            a = followers[k]
            th = X[k, 2]
            hx = np.cos(th)
            hy = np.sin(th)
            for c in range(2):
                q[c] = -W[W_F, a, c] + W[W_VST, a, c]
            if perturbed:
                # 2-D analogue of ð_i: velocity error of the unperturbed command h hᵀ q
                hq = hx * q[0] + hy * q[1]
                derr[0] = hq * hx - W[W_VST, a, 0]
                derr[1] = hq * hy - W[W_VST, a, 1]
                perturbation(derr, sig[a], kap, par[P_EPS], dist)
                q[0] -= dist[0]
                q[1] -= dist[1]
            if opt[O_HFF] == HFF_DESIRED:
                vx = W[W_VST, a, 0]
                vy = W[W_VST, a, 1]
                sp2 = vx * vx + vy * vy
                wff = 0.0
                if sp2 > 1e-12:
                    wff = (vx * W[W_AST, a, 1] - vy * W[W_AST, a, 0]) / sp2
            else:
                wff = par[P_OMEGAR]
            v, om = slaft2d_inputs(th, q, wff)
            W[W_VEL, a, 0] = v * hx
            W[W_VEL, a, 1] = v * hy
            dX[k, 0] = v * hx
            dX[k, 1] = v * hy
            dX[k, 2] = om
            U[k, 0] = v
            U[k, 1] = om
            U[k, 2] = 0.0
            U[k, 3] = 0.0
        estimator_rate(W[W_PHAT], W[W_VEL], g, sens_i, sens_j, is_leader, k_delta, W[W_EST])
        if perturbed and opt[O_EXTRA] == 1:
            add_relative_velocity_term(W[W_VEL], str_i, str_j, str_w, is_leader, k_p, W[W_EST])
        for k in range(nf):
            a = followers[k]
            dX[k, 3] = W[W_EST, a, 0]
            dX[k, 4] = W[W_EST, a, 1]
        return
    # 3-D: f_i of eq. SLAF_ori, estimator eq. pos_esti / eq. LAF_per
    stress_feedback(W[W_PHAT], W[W_VEL], str_i, str_j, str_w, is_leader, k_p, par[P_KV], W[W_F])
    estimator_rate(W[W_PHAT], W[W_VEL], g, sens_i, sens_j, is_leader, k_delta, W[W_EST])
    if perturbed and opt[O_EXTRA] == 1:
        add_relative_velocity_term(W[W_VEL], str_i, str_j, str_w, is_leader, k_p, W[W_EST])
    mass = par[P_MASS]
    grav = par[P_G]
    drag = par[P_DRAG]
    hv = small[4]
    for k in range(nf):
        a = followers[k]
        if mode == MODE_MATRIX:
            v = X[k, 6]
            hv[0] = X[k, 3]
            hv[1] = X[k, 4]
            hv[2] = X[k, 5]
            al, be = angles_from_heading(hv[0], hv[1], hv[2])
        else:
            v = X[k, 3]
            al = X[k, 4]
            be = X[k, 5]
            hv[0], hv[1], hv[2] = heading_from_angles(al, be)
        for c in range(3):
            q[c] = -W[W_F, a, c]
        if perturbed:
            for c in range(3):
                derr[c] = W[W_VEL, a, c] - W[W_VST, a, c]
            perturbation(derr, sig[a], kap, par[P_EPS], dist)
            for c in range(3):
                q[c] -= dist[c]
        tau, wx, wy, wz = slaft3d_inputs(hv, v, q, W[W_AST, a], opt[O_FF])
        thrust, lift, bank, _, _ = virtual_to_real(v, al, be, tau, wx, wy, wz, mass, grav, drag)
        U[k, 0] = thrust
        U[k, 1] = lift
        U[k, 2] = bank
        U[k, 3] = tau
        if mode == MODE_MATRIX:
            r0, r1, r2, r3, r4, r5, r6 = matrix_rates(hv[0], hv[1], hv[2], v, tau, wx, wy, wz)
            dX[k, 0] = r0
            dX[k, 1] = r1
            dX[k, 2] = r2
            dX[k, 3] = r3
            dX[k, 4] = r4
            dX[k, 5] = r5
            dX[k, 6] = r6
            pc = 7
        else:
            r0, r1, r2, r3, r4, r5 = fixedwing_rates(
                v, al, be, thrust, lift, bank, mass, grav, drag
            )
            dX[k, 0] = r0
            dX[k, 1] = r1
            dX[k, 2] = r2
            dX[k, 3] = r3
            dX[k, 4] = r4
            dX[k, 5] = r5
            pc = 6
        for c in range(3):
            dX[k, pc + c] = W[W_EST, a, c]


@njit(cache=True)
def _check_events(X, t, A, b, r, is_leader, followers, all_i, all_j, mode, U, lim, W):
    """Status after a step: (code, agent i, agent j). ``lim`` = (safety, v_min, sin α_max)."""
    nf, S = X.shape
    for k in range(nf):
        for c in range(S):
            if not np.isfinite(X[k, c]):
                return ST_DIVERGED, followers[k], -1
    for k in range(nf):
        if mode == MODE_UNICYCLE:
            v = U[k, 0]
        elif mode == MODE_MATRIX:
            v = X[k, 6]
        else:
            v = X[k, 3]
        if v <= lim[1]:
            return ST_STALL, followers[k], -1
        if mode == MODE_MATRIX:
            if abs(X[k, 5]) >= lim[2]:
                return ST_SINGULAR, followers[k], -1
        elif mode == MODE_SIXSTATE:
            if abs(np.sin(X[k, 4])) >= lim[2]:
                return ST_SINGULAR, followers[k], -1
    n, d = r.shape
    p = W[W_P]
    for a in range(n):
        if is_leader[a]:
            for c in range(d):
                s = b[c]
                for e in range(d):
                    s += A[c, e] * r[a, e]
                p[a, c] = s
    for k in range(nf):
        for c in range(d):
            p[followers[k], c] = X[k, c]
    safety2 = lim[0] * lim[0]
    for e in range(all_i.shape[0]):
        i = all_i[e]
        j = all_j[e]
        s = 0.0
        for c in range(d):
            s += (p[j, c] - p[i, c]) ** 2
        if s < safety2:
            return ST_COLLISION, i, j
    return ST_OK, -1, -1


@njit(cache=True, parallel=True)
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
    """Advance every running run of the batch by ``nsteps`` RK4 steps of size ``dt``.

    The maneuver arrays hold A, Ȧ, Ä, b, ḃ, b̈ at the half-step times t0 + k dt/2,
    k = 0..2·nsteps.  The state is recorded before step s when (rec_first + s) is a multiple
    of ``rec_every``, into record slot (rec_first + s) // rec_every, and after the last step
    if ``final`` (into the next slot when the last step is not a multiple of ``rec_every``).
    A run whose status becomes nonzero stops; its state stays at the event.
    """
    B, nf, S = X.shape
    n, d = r.shape
    ms = sens_i.shape[0]
    mode = opt[O_MODE]
    for bb in prange(B):
        if status[bb] != ST_OK:
            continue
        W = np.zeros((N_WORK, n, d))
        g = np.zeros((ms, d))
        sig = np.zeros(n)
        small = np.zeros((5, 3))
        Xb = X[bb]
        k1 = np.empty((nf, S))
        k2 = np.empty((nf, S))
        k3 = np.empty((nf, S))
        k4 = np.empty((nf, S))
        tmp = np.empty((nf, S))
        U = np.zeros((nf, 4))
        last = nsteps + 1 if final else nsteps
        for s in range(last):
            t = t0 + s * dt
            i0 = 2 * s
            rhs(
                t,
                Xb,
                A[i0],
                dA[i0],
                ddA[i0],
                b[i0],
                db[i0],
                ddb[i0],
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
                W,
                g,
                sig,
                small,
                k1,
                U,
            )
            gs = rec_first + s
            if gs % rec_every == 0 or (final and s == nsteps):
                slot = (gs + rec_every - 1) // rec_every  # the last step may be off the grid
                recX[bb, slot] = Xb
                recU[bb, slot] = U
            if s == nsteps:
                break
            for k in range(nf):
                for c in range(S):
                    tmp[k, c] = Xb[k, c] + 0.5 * dt * k1[k, c]
            i1 = i0 + 1
            rhs(
                t + 0.5 * dt,
                tmp,
                A[i1],
                dA[i1],
                ddA[i1],
                b[i1],
                db[i1],
                ddb[i1],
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
                W,
                g,
                sig,
                small,
                k2,
                U,
            )
            for k in range(nf):
                for c in range(S):
                    tmp[k, c] = Xb[k, c] + 0.5 * dt * k2[k, c]
            rhs(
                t + 0.5 * dt,
                tmp,
                A[i1],
                dA[i1],
                ddA[i1],
                b[i1],
                db[i1],
                ddb[i1],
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
                W,
                g,
                sig,
                small,
                k3,
                U,
            )
            for k in range(nf):
                for c in range(S):
                    tmp[k, c] = Xb[k, c] + dt * k3[k, c]
            i2 = i0 + 2
            rhs(
                t + dt,
                tmp,
                A[i2],
                dA[i2],
                ddA[i2],
                b[i2],
                db[i2],
                ddb[i2],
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
                W,
                g,
                sig,
                small,
                k4,
                U,
            )
            for k in range(nf):
                for c in range(S):
                    Xb[k, c] += dt / 6.0 * (k1[k, c] + 2.0 * k2[k, c] + 2.0 * k3[k, c] + k4[k, c])
            if mode == MODE_MATRIX:  # keep h on the unit sphere
                for k in range(nf):
                    nrm = np.sqrt(Xb[k, 3] ** 2 + Xb[k, 4] ** 2 + Xb[k, 5] ** 2)
                    if nrm > 0.0:
                        Xb[k, 3] /= nrm
                        Xb[k, 4] /= nrm
                        Xb[k, 5] /= nrm
            if mode == MODE_UNICYCLE:  # stall test uses the speed command at the new state
                rhs(
                    t + dt,
                    Xb,
                    A[i2],
                    dA[i2],
                    ddA[i2],
                    b[i2],
                    db[i2],
                    ddb[i2],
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
                    W,
                    g,
                    sig,
                    small,
                    tmp,
                    U,
                )
            code, ei, ej = _check_events(
                Xb, t + dt, A[i2], b[i2], r, is_leader, followers, all_i, all_j, mode, U, lim, W
            )
            if code != ST_OK:
                status[bb] = code
                ev_t[bb] = t + dt
                ev_i[bb] = ei
                ev_j[bb] = ej
                break


@njit(cache=True)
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
    """Allocating wrapper of :func:`rhs` for one state (used with scipy's solve_ivp)."""
    n, d = r.shape
    nf, S = X.shape
    W = np.zeros((N_WORK, n, d))
    g = np.zeros((sens_i.shape[0], d))
    sig = np.zeros(n)
    small = np.zeros((5, 3))
    dX = np.zeros((nf, S))
    U = np.zeros((nf, 4))
    rhs(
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
        W,
        g,
        sig,
        small,
        dX,
        U,
    )
    return dX, U
