"""Compiled kernels of the estimator and the SLAFT control laws.

Every kernel computes, for each follower i, a sum over the edges at i of quantities that
agent i has: its bearing measurements g_ij, its own velocity ṗ_i, and the messages of its
neighbours (their estimates p̂_j — leaders send their true positions — and velocities).
They are loops over edges, so that a follower's value is visibly a sum over its own edges
(a distributed law), compiled with numba.

Array layout: agent-major rows, three coordinates (a 2-D problem carries z ≡ 0, which
every law preserves exactly: π_g of an in-plane bearing maps in-plane vectors into the
plane), and a trailing **run axis** of length B (independent runs of a batch side by side;
B = 1 for a single run), so that the innermost loops run over runs and vectorise:
``phat[a, c, b]`` is coordinate c of agent a's estimate in run b.  The coordinates are
written out, not looped over, so that a single run compiles to straight-line code too.
Rows of leaders are ignored on output.

Equations
---------
- eq. pos_esti (estimator of eq. SLAF_ori and eq. 2D_LAF)
- eq. SLAF_ori: f_i, eq. 3D_AffineCtrl1_1 (τ_i), eq. 3D_AffineCtrl1_2 (ω_i)
- eq. 2D_LAF (Remark rema:2D)
- eq. LAF_per (perturbation-based scheme): extra estimator term, ð_i, ς_i, κ_i
"""

from __future__ import annotations

import numpy as np

from .._jit import inline, kernel

__all__ = [
    "FF_FULL",
    "FF_NONE",
    "FF_PAPER",
    "HFF_DESIRED",
    "HFF_PAPER",
    "acceleration_command",
    "add_relative_velocity_term",
    "bearing_mismatch",
    "estimate_rates",
    "estimator_rate",
    "fixedwing_command",
    "kappa",
    "perturbation",
    "slaft2d_inputs",
    "slaft3d_inputs",
    "stress_feedback",
    "unicycle_command",
]

FF_FULL, FF_PAPER, FF_NONE = 0, 1, 2


@kernel
def estimator_rate(phat, vel, nphat, nrow, g, present, sens_i, sens_j, is_leader, k_delta,
                   g_reciprocal, out):  # fmt: skip
    """eq. pos_esti: p̂̇_i = -k_δ Σ_{j∈N_i} π_{g_ij} (p̂_i - p̂_j) + ṗ_i  (p̂_j = p_j for leaders).

    ``phat``, ``vel`` (n, 3, B): own estimates (leaders' rows = true positions) and velocities.
    Directed sensing edges: 2k = i->j and 2k+1 = j->i of edge k = (sens_i[k], sens_j[k]);
    ``present`` (2 m_s, B) and ``g`` are the measurements: ``g_reciprocal`` (a reciprocal
    sensor, docs/architecture.md) g is (m_s, 3, B), row k = g_ij and g_ji = -g_ij; else
    (2 m_s, 3, B), one row per directed edge.  What receiver i knows of neighbour j is row
    ``nrow[e]`` of ``nphat``.  ``nrow`` None: the sensor is reciprocal (all present) and
    ``nphat`` are the true estimates (ideal communication), so one projection serves both
    directions (numba compiles only that path).  Writes the followers' rows of ``out``
    (every consumer reads only those: :func:`estimate_rates`); for a single run that path
    skips the leader tests of each edge, and the leaders' rows hold partial sums
    (docs/performance.md).
    """
    n, _, B = phat.shape
    if nrow is None and B == 1:  # one run: no loop over runs to set up (docs/performance.md)
        for a in range(n):
            for c in range(3):
                out[a, c, 0] = vel[a, c, 0]
        _project_single(phat, g, sens_i, sens_j, k_delta, out)
        return
    for a in range(n):
        for c in range(3):
            for b in range(B):
                out[a, c, b] = vel[a, c, b]
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        li = is_leader[i]
        lj = is_leader[j]
        if nrow is None:  # the true estimates: the neighbour's row is j
            # one loop over runs per end: each writes one row (docs/performance.md)
            if not li:
                for b in range(B):
                    _project_run(phat, g, k, i, j, b, k_delta, -1.0, i, out)
            if not lj:
                for b in range(B):
                    _project_run(phat, g, k, i, j, b, k_delta, 1.0, j, out)
        else:
            e = 2 * k
            ri = nrow[e]
            rj = nrow[e + 1]
            gi = k if g_reciprocal else e  # the rows of g_ij and g_ji, and the sign of g_ji
            gj = k if g_reciprocal else e + 1
            sj = -1.0 if g_reciprocal else 1.0
            # the leader tests outside the loops over runs
            if not li:
                if B == 1:
                    _project_into(phat, nphat, i, ri, g[gi, 0, 0], g[gi, 1, 0], g[gi, 2, 0],
                                  0, k_delta, present[e, 0], out)  # fmt: skip
                else:
                    for b in range(B):
                        _project_into(phat, nphat, i, ri, g[gi, 0, b], g[gi, 1, b],
                                      g[gi, 2, b], b, k_delta, present[e, b], out)  # fmt: skip
            if not lj:
                if B == 1:
                    _project_into(phat, nphat, j, rj, sj * g[gj, 0, 0], sj * g[gj, 1, 0],
                                  sj * g[gj, 2, 0], 0, k_delta, present[e + 1, 0], out)  # fmt: skip
                else:
                    for b in range(B):
                        _project_into(phat, nphat, j, rj, sj * g[gj, 0, b], sj * g[gj, 1, b],
                                      sj * g[gj, 2, b], b, k_delta, present[e + 1, b],
                                      out)  # fmt: skip


@inline
def _project_single(phat, g, sens_i, sens_j, k_delta, out):
    """Both ends' k_δ π_g (p̂_i - p̂_j) of every sensing edge (i, j) of a single run, the
    leaders' rows too (no consumer reads them).

    Along a run of edges with the same i (a formation's edges are sorted by i) row i of
    ``out`` and of ``phat`` stay in registers: the same operations in the same order as
    updating ``out[i]`` in memory edge by edge (j ≠ i: no edge writes row i otherwise), bit
    for bit, without a store and reload of ``out[i]`` per edge (docs/performance.md)."""
    m = sens_i.shape[0]
    if m == 0:
        return
    # unsigned indices: no negative-index wraparound
    i = np.uint64(sens_i[0])
    ox, oy, oz = out[i, 0, 0], out[i, 1, 0], out[i, 2, 0]
    qx, qy, qz = phat[i, 0, 0], phat[i, 1, 0], phat[i, 2, 0]
    for k in range(m):
        ik = np.uint64(sens_i[k])
        j = np.uint64(sens_j[k])
        if ik != i:
            out[i, 0, 0], out[i, 1, 0], out[i, 2, 0] = ox, oy, oz
            i = ik
            ox, oy, oz = out[i, 0, 0], out[i, 1, 0], out[i, 2, 0]
            qx, qy, qz = phat[i, 0, 0], phat[i, 1, 0], phat[i, 2, 0]
        dx = qx - phat[j, 0, 0]
        dy = qy - phat[j, 1, 0]
        dz = qz - phat[j, 2, 0]
        gx = g[k, 0, 0]
        gy = g[k, 1, 0]
        gz = g[k, 2, 0]
        gd = gx * dx + gy * dy + gz * dz
        px = k_delta * (dx - gx * gd)  # k_δ π_g (p̂_i - p̂_j)
        py = k_delta * (dy - gy * gd)
        pz = k_delta * (dz - gz * gd)
        ox -= px
        oy -= py
        oz -= pz
        out[j, 0, 0] += px
        out[j, 1, 0] += py
        out[j, 2, 0] += pz
    out[i, 0, 0], out[i, 1, 0], out[i, 2, 0] = ox, oy, oz


@inline
def _project_run(phat, g, k, i, j, b, k_delta, sign, a, out):
    """out_a += sign k_δ π_g (p̂_i - p̂_j) of sensing edge k = (i, j) in run b (sign ±1.0:
    an exact product, so ``out_a -= x`` and ``out_a += -1.0 * x`` are the same number)."""
    dx = phat[i, 0, b] - phat[j, 0, b]
    dy = phat[i, 1, b] - phat[j, 1, b]
    dz = phat[i, 2, b] - phat[j, 2, b]
    gx = g[k, 0, b]
    gy = g[k, 1, b]
    gz = g[k, 2, b]
    gd = gx * dx + gy * dy + gz * dz
    out[a, 0, b] += sign * (k_delta * (dx - gx * gd))  # k_δ π_g (p̂_i - p̂_j)
    out[a, 1, b] += sign * (k_delta * (dy - gy * gd))
    out[a, 2, b] += sign * (k_delta * (dz - gz * gd))


@inline
def _project_into(phat, nphat, i, r, gx, gy, gz, b, k_delta, present, out):
    """out_i -= k_δ π_g (p̂_i - nphat_r) for one directed edge with bearing g in run b, if
    its measurement is ``present``.

    An absent edge subtracts 0.0, which leaves every value as it is (signed zeros and NaN
    included): the same numbers as skipping it, with loads and stores that do not depend
    on the flag, so that the loop over runs vectorises without masked memory operations
    (slow on some x86 processors; docs/performance.md, "Run time")."""
    dx = phat[i, 0, b] - nphat[r, 0, b]
    dy = phat[i, 1, b] - nphat[r, 1, b]
    dz = phat[i, 2, b] - nphat[r, 2, b]
    gd = gx * dx + gy * dy + gz * dz
    out[i, 0, b] -= k_delta * (dx - gx * gd) if present else 0.0
    out[i, 1, b] -= k_delta * (dy - gy * gd) if present else 0.0
    out[i, 2, b] -= k_delta * (dz - gz * gd) if present else 0.0


@kernel
def stress_feedback(phat, vel, nphat, nvel, nrow, str_i, str_j, str_w, is_leader, k_p, k_v,
                    out):  # fmt: skip
    """f_i of eq. SLAF_ori: k_p Σ ϖ_ij (p̂_i - p̂_j) + k_v Σ ϖ_ij (h_i v_i - h_j v_j).

    With ``k_v = 0`` this is k_p [Ω̄ p̂]_i, the position part of eq. 2D_LAF.  Neighbour
    values come from the messages ``nphat``/``nvel`` row ``nrow[e]`` of directed stress edge
    e (2k = i->j, 2k+1 = j->i); ``nrow`` None: they are the true values (ideal
    communication), one difference serves both ends.  Writes the followers' rows of
    ``out`` (n, 3, B) (every consumer reads only those); for a single run that path skips
    the leader tests of each edge, and the leaders' rows hold partial sums
    (docs/performance.md).
    """
    n, _, B = phat.shape
    if nrow is None and B == 1:  # one run: no loop over runs to set up (docs/performance.md)
        for a in range(n):
            for c in range(3):
                out[a, c, 0] = 0.0
        _stress_single(phat, vel, str_i, str_j, str_w, k_p, k_v, out)
        return
    for a in range(n):
        for c in range(3):
            for b in range(B):
                out[a, c, b] = 0.0
    for k in range(str_i.shape[0]):
        i = str_i[k]
        j = str_j[k]
        li = is_leader[i]
        lj = is_leader[j]
        wp = str_w[k] * k_p
        wv = str_w[k] * k_v
        if nrow is None:  # the true values: the neighbour's row is j
            # one loop over runs per end: each writes one row (docs/performance.md)
            if not li:
                for b in range(B):
                    _stress_run(phat, vel, i, j, b, wp, wv, 1.0, i, out)
            if not lj:
                for b in range(B):
                    _stress_run(phat, vel, i, j, b, wp, wv, -1.0, j, out)
        else:
            # each end from its own message row; the leader test outside the loop over runs
            for a, r, la in ((i, nrow[2 * k], li), (j, nrow[2 * k + 1], lj)):
                if la:
                    continue
                for c in range(3):
                    if B == 1:
                        out[a, c, 0] += wp * (phat[a, c, 0] - nphat[r, c, 0]) + wv * (
                            vel[a, c, 0] - nvel[r, c, 0]
                        )
                        continue
                    for b in range(B):
                        out[a, c, b] += wp * (phat[a, c, b] - nphat[r, c, b]) + wv * (
                            vel[a, c, b] - nvel[r, c, b]
                        )


@inline
def _stress_run(phat, vel, i, j, b, wp, wv, sign, a, out):
    """out_a += sign (wp (p̂_i - p̂_j) + wv (v_i - v_j)) of stress edge (i, j) in run b (sign
    ±1.0: an exact product, so ``out_a -= x`` and ``out_a += -1.0 * x`` are the same number)."""
    out[a, 0, b] += sign * (
        wp * (phat[i, 0, b] - phat[j, 0, b]) + wv * (vel[i, 0, b] - vel[j, 0, b])
    )
    out[a, 1, b] += sign * (
        wp * (phat[i, 1, b] - phat[j, 1, b]) + wv * (vel[i, 1, b] - vel[j, 1, b])
    )
    out[a, 2, b] += sign * (
        wp * (phat[i, 2, b] - phat[j, 2, b]) + wv * (vel[i, 2, b] - vel[j, 2, b])
    )


@inline
def _stress_single(phat, vel, str_i, str_j, str_w, k_p, k_v, out):
    """Both ends' stress terms ϖ_ij (k_p (p̂_i - p̂_j) + k_v (v_i - v_j)) of every stress
    edge (i, j) of a single run, the leaders' rows too (no consumer reads them).

    Rows i of ``out``, ``phat`` and ``vel`` stay in registers along a run of edges with the
    same i, as in :func:`_project_single`: bit for bit the edge-by-edge updates."""
    m = str_i.shape[0]
    if m == 0:
        return
    # unsigned indices: no negative-index wraparound
    i = np.uint64(str_i[0])
    ox, oy, oz = out[i, 0, 0], out[i, 1, 0], out[i, 2, 0]
    qx, qy, qz = phat[i, 0, 0], phat[i, 1, 0], phat[i, 2, 0]
    ux, uy, uz = vel[i, 0, 0], vel[i, 1, 0], vel[i, 2, 0]
    for k in range(m):
        ik = np.uint64(str_i[k])
        j = np.uint64(str_j[k])
        if ik != i:
            out[i, 0, 0], out[i, 1, 0], out[i, 2, 0] = ox, oy, oz
            i = ik
            ox, oy, oz = out[i, 0, 0], out[i, 1, 0], out[i, 2, 0]
            qx, qy, qz = phat[i, 0, 0], phat[i, 1, 0], phat[i, 2, 0]
            ux, uy, uz = vel[i, 0, 0], vel[i, 1, 0], vel[i, 2, 0]
        wp = str_w[k] * k_p
        wv = str_w[k] * k_v
        fx = wp * (qx - phat[j, 0, 0]) + wv * (ux - vel[j, 0, 0])
        fy = wp * (qy - phat[j, 1, 0]) + wv * (uy - vel[j, 1, 0])
        fz = wp * (qz - phat[j, 2, 0]) + wv * (uz - vel[j, 2, 0])
        ox += fx
        oy += fy
        oz += fz
        out[j, 0, 0] -= fx
        out[j, 1, 0] -= fy
        out[j, 2, 0] -= fz
    out[i, 0, 0], out[i, 1, 0], out[i, 2, 0] = ox, oy, oz


@kernel
def add_relative_velocity_term(vel, nvel, nrow, str_i, str_j, str_w, is_leader, k_p, out):
    """eq. LAF_per estimator's extra term: out_i += Σ_{j∈N_i} k_p ϖ_ij (ṗ_i - ṗ_j).

    ṗ_j is the message ``nvel[nrow[e]]`` of directed stress edge e (2k = i->j, 2k+1 = j->i);
    ``nrow`` None: the neighbour's own row (ideal communication).
    """
    B = vel.shape[2]
    for k in range(str_i.shape[0]):
        i = str_i[k]
        j = str_j[k]
        li = is_leader[i]
        lj = is_leader[j]
        w = k_p * str_w[k]
        if nrow is None:
            ri = j
            rj = i
        else:
            ri = nrow[2 * k]
            rj = nrow[2 * k + 1]
        for b in range(B):
            if not li:
                out[i, 0, b] += w * (vel[i, 0, b] - nvel[ri, 0, b])
                out[i, 1, b] += w * (vel[i, 1, b] - nvel[ri, 1, b])
                out[i, 2, b] += w * (vel[i, 2, b] - nvel[ri, 2, b])
            if not lj:
                out[j, 0, b] -= w * (nvel[rj, 0, b] - vel[j, 0, b])
                out[j, 1, b] -= w * (nvel[rj, 1, b] - vel[j, 1, b])
                out[j, 2, b] -= w * (nvel[rj, 2, b] - vel[j, 2, b])


@kernel
def bearing_mismatch(phat, nphat, nrow, g, present, sens_i, sens_j, g_reciprocal, out):
    """ς_i of eq. LAF_per: Σ_{j∈N_i} ‖ĝ_ij - g_ij‖, ĝ_ij the bearing of the estimates.

    ĝ_ij = (p̂_j - p̂_i)/‖p̂_j - p̂_i‖ with p̂_j the message ``nphat[nrow[e]]`` (leaders: true
    positions; ``nrow`` None: the neighbour's own row) over the present directed sensing
    edges e; an edge whose two estimates coincide contributes 0 (ĝ undefined).  ``g`` as in
    :func:`estimator_rate` (row k and g_ji = -g_ij if ``g_reciprocal``).  Writes ``out``
    (n, B).
    """
    n, _, B = phat.shape
    for a in range(n):
        for b in range(B):
            out[a, b] = 0.0
    for e in range(2 * sens_i.shape[0]):
        k = e // 2
        i = sens_i[k] if e % 2 == 0 else sens_j[k]
        if nrow is None:
            r = sens_j[k] if e % 2 == 0 else sens_i[k]
        else:
            r = nrow[e]
        row = k if g_reciprocal else e
        sg = -1.0 if g_reciprocal and e % 2 == 1 else 1.0
        for b in range(B):
            if not present[e, b]:
                continue
            ex = nphat[r, 0, b] - phat[i, 0, b]
            ey = nphat[r, 1, b] - phat[i, 1, b]
            ez = nphat[r, 2, b] - phat[i, 2, b]
            nrm = np.sqrt(ex * ex + ey * ey + ez * ez)
            if nrm < 1e-12:
                continue
            inv = 1.0 / nrm
            qx = ex * inv - sg * g[row, 0, b]
            qy = ey * inv - sg * g[row, 1, b]
            qz = ez * inv - sg * g[row, 2, b]
            out[i, b] += np.sqrt(qx * qx + qy * qy + qz * qz)  # not ** 2: a power routine


@kernel
def kappa(t, d, scale, decay, out):
    """κ_i(t) of eq. LAF_per's remark, scaled to norm ``scale`` < 1 at t = 0.

    docs/clarifications.md §6.

    3-D: c e^{-γt}[√2/2 cos t, √2/2 cos t, sin t]; 2-D: c e^{-γt}[cos t, sin t].
    """
    amp = scale * np.exp(-decay * t)
    if d == 3:
        out[0] = amp * np.sqrt(0.5) * np.cos(t)
        out[1] = amp * np.sqrt(0.5) * np.cos(t)
        out[2] = amp * np.sin(t)
    else:
        out[0] = amp * np.cos(t)
        out[1] = amp * np.sin(t)


@inline
def perturbation(vel_err, sigma, kap, eps):
    """One component of ð_i = ς_i (sgn(ṗ_i - ṗ_i*) - κ_i(t)) of eq. LAF_per.

    ``eps <= 0`` uses sgn() (sgn(0) = 0); ``eps > 0`` the smooth tanh(x/ε)
    (docs/clarifications.md §6).
    """
    if eps > 0.0:
        s = np.tanh(vel_err / eps)
    else:
        s = 1.0 if vel_err > 0.0 else (-1.0 if vel_err < 0.0 else 0.0)
    return sigma * (s - kap)


@inline
def slaft3d_inputs(hx, hy, hz, v, ux, uy, uz, ax, ay, az, ff_mode):
    """Virtual inputs (τ_i, ω_i) of eq. SLAF_ori for one follower in one run.

    ``u`` is the commanded correction -(f_i + ð_i) (ð = 0 for eq. SLAF_ori); ``a`` = p̈_i*.

    - ``FF_FULL``: w = p̈_i* + u; τ = h·w; ω = h × w / v  ⇒  p̈_i = w exactly
      (docs/clarifications.md §2).
    - ``FF_PAPER``: τ = h·u (eq. 3D_AffineCtrl1_1); ω = h × u / v + ℵ_i with
      ℵ_i = h × p̈_i* / v, so ℵ_i × h is the part of p̈_i*/v perpendicular to h_i
      (eq. 3D_AffineCtrl1_2).
    - ``FF_NONE``: as ``FF_PAPER`` with ℵ_i = 0.

    Returns (τ, ω_x, ω_y, ω_z).
    """
    wx_ = ux
    wy_ = uy
    wz_ = uz
    if ff_mode == FF_FULL:
        wx_ += ax
        wy_ += ay
        wz_ += az
    tau = hx * wx_ + hy * wy_ + hz * wz_
    if ff_mode == FF_PAPER:
        wx_ = ux + ax
        wy_ = uy + ay
        wz_ = uz + az
    inv = 1.0 / v
    return (
        tau,
        (hy * wz_ - hz * wy_) * inv,
        (hz * wx_ - hx * wz_) * inv,
        (hx * wy_ - hy * wx_) * inv,
    )


@inline
def slaft2d_inputs(hx, hy, qx, qy, omega_ff):
    """eq. 2D_LAF for one follower: v = h·q, ω = h^⊥·q + ω_ff.

    q = -k_p [Ω̄ p̂]_i + ṗ_i* (- ð_i for the perturbed variant), h = [cos θ, sin θ] = (hx, hy),
    h^⊥ = [-sin θ, cos θ].  Returns (v, ω).
    """
    return hx * qx + hy * qy, -hy * qx + hx * qy + omega_ff


HFF_DESIRED, HFF_PAPER = 0, 1


@kernel
def unicycle_command(TV, TA, H, F, followers, hff, omega_r, perturbed, sig, kap, eps, CMD):
    """eq. 2D_LAF for every follower: CMD[k] = (v, ω) from q = -F_i + ṗ_i* (- ð_i).

    ``F`` = k_p [Ω̄ p̂]_i (:func:`stress_feedback` with k_v = 0); ``hff``: ``HFF_DESIRED``
    (ω feedforward = heading rate of p_i*) or ``HFF_PAPER`` (the constant ``omega_r``);
    ``perturbed``: the 2-D analogue of eq. LAF_per's ð_i with ς ``sig`` and κ ``kap``.
    """
    B = F.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        vx = TV[a, 0]
        vy = TV[a, 1]
        if hff == HFF_DESIRED:
            sp2 = vx * vx + vy * vy
            wff = (vx * TA[a, 1] - vy * TA[a, 0]) / sp2 if sp2 > 1e-12 else 0.0
        else:
            wff = omega_r
        if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
            _unicycle_of(H, F, k, a, 0, vx, vy, wff, perturbed, sig, kap, eps, CMD)
            continue
        for b in range(B):
            _unicycle_of(H, F, k, a, b, vx, vy, wff, perturbed, sig, kap, eps, CMD)


@inline
def _unicycle_of(H, F, k, a, b, vx, vy, wff, perturbed, sig, kap, eps, CMD):
    """:func:`unicycle_command` of follower k (agent a) in run b, ṗ_i* = (vx, vy)."""
    hx = H[a, 0, b]
    hy = H[a, 1, b]
    qx = -F[a, 0, b] + vx
    qy = -F[a, 1, b] + vy
    if perturbed:
        # 2-D analogue of ð_i: velocity error of the unperturbed command h hᵀ q
        hq = hx * qx + hy * qy
        qx -= perturbation(hq * hx - vx, sig[a, b], kap[0], eps)
        qy -= perturbation(hq * hy - vy, sig[a, b], kap[1], eps)
    v, om = slaft2d_inputs(hx, hy, qx, qy, wff)
    CMD[k, 0, b] = v
    CMD[k, 1, b] = om


@kernel
def fixedwing_command(TV, TA, VEL, H, SPD, F, followers, ff, perturbed, sig, kap, eps, CMD):
    """eq. SLAF_ori (eqs. 3D_AffineCtrl1_1-2) for every follower: CMD[k] = (τ, ω).

    u = -f_i (- ð_i of eq. LAF_per if ``perturbed``) with the own velocity ``VEL``, heading
    ``H`` and speed ``SPD[a, 0]``; ``ff`` the feedforward mode of :func:`slaft3d_inputs`.
    """
    B = F.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
            _fixedwing_of(TV, TA, VEL, H, SPD, F, k, a, 0, ff, perturbed, sig, kap, eps, CMD)
            continue
        for b in range(B):
            _fixedwing_of(TV, TA, VEL, H, SPD, F, k, a, b, ff, perturbed, sig, kap, eps, CMD)


@inline
def _fixedwing_of(TV, TA, VEL, H, SPD, F, k, a, b, ff, perturbed, sig, kap, eps, CMD):
    """:func:`fixedwing_command` of follower k (agent a) in run b."""
    ux = -F[a, 0, b]
    uy = -F[a, 1, b]
    uz = -F[a, 2, b]
    if perturbed:
        ux -= perturbation(VEL[a, 0, b] - TV[a, 0], sig[a, b], kap[0], eps)
        uy -= perturbation(VEL[a, 1, b] - TV[a, 1], sig[a, b], kap[1], eps)
        uz -= perturbation(VEL[a, 2, b] - TV[a, 2], sig[a, b], kap[2], eps)
    tau, wx, wy, wz = slaft3d_inputs(
        H[a, 0, b], H[a, 1, b], H[a, 2, b], SPD[a, 0, b], ux, uy, uz, TA[a, 0], TA[a, 1],
        TA[a, 2], ff,
    )  # fmt: skip
    CMD[k, 0, b] = tau
    CMD[k, 1, b] = wx
    CMD[k, 2, b] = wy
    CMD[k, 3, b] = wz


@kernel
def acceleration_command(TA, F, followers, ff, CMD):
    """The acceleration form of eq. SLAF_ori for every follower: CMD[k] = (u, 0) with
    u_i = p̈_i* - f_i (``ff`` = FF_NONE: u_i = -f_i), the feedback before the (τ, ω)
    conversion (docs/clarifications.md, "The acceleration form")."""
    B = F.shape[2]
    w = 0.0 if ff == FF_NONE else 1.0
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(3):
            for b in range(B):
                CMD[k, c, b] = w * TA[a, c] - F[a, c, b]
        for b in range(B):
            CMD[k, 3, b] = 0.0


@inline
def estimate_rates(EST, followers, c0, d, dX):
    """Copy the estimator rates of the followers into their state columns c0 .. c0+d-1."""
    B = dX.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(d):
            if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
                dX[k, c0 + c, 0] = EST[a, c, 0]
                continue
            for b in range(B):
                dX[k, c0 + c, b] = EST[a, c, b]
