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
from numba import njit

__all__ = [
    "FF_FULL",
    "FF_NONE",
    "FF_PAPER",
    "add_relative_velocity_term",
    "bearing_mismatch",
    "estimator_rate",
    "kappa",
    "perturbation",
    "slaft2d_inputs",
    "slaft3d_inputs",
    "stress_feedback",
]

FF_FULL, FF_PAPER, FF_NONE = 0, 1, 2

# IEEE semantics inside compiled loops: x/0 gives inf/nan (the engine reports it) instead
# of raising ZeroDivisionError.
_JIT = {"cache": True, "error_model": "numpy"}


@njit(**_JIT)
def estimator_rate(phat, vel, g, sens_i, sens_j, is_leader, k_delta, out):
    """eq. pos_esti: p̂̇_i = -k_δ Σ_{j∈N_i} π_{g_ij} (p̂_i - p̂_j) + ṗ_i  (p̂_j = p_j for leaders).

    ``phat``, ``vel`` (n, 3, B): estimates (leaders' rows = true positions) and velocities;
    ``g`` (m_s, 3, B): measured bearings of the sensing edges (sens_i[k], sens_j[k]).
    Writes ``out`` (n, 3, B).
    """
    n, _, B = phat.shape
    for a in range(n):
        for c in range(3):
            for b in range(B):
                out[a, c, b] = vel[a, c, b]
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        li = is_leader[i]
        lj = is_leader[j]
        for b in range(B):
            dx = phat[i, 0, b] - phat[j, 0, b]
            dy = phat[i, 1, b] - phat[j, 1, b]
            dz = phat[i, 2, b] - phat[j, 2, b]
            gx = g[k, 0, b]
            gy = g[k, 1, b]
            gz = g[k, 2, b]
            gd = gx * dx + gy * dy + gz * dz
            px = k_delta * (dx - gx * gd)  # k_δ π_g (p̂_i - p̂_j)
            py = k_delta * (dy - gy * gd)
            pz = k_delta * (dz - gz * gd)
            if not li:
                out[i, 0, b] -= px
                out[i, 1, b] -= py
                out[i, 2, b] -= pz
            if not lj:
                out[j, 0, b] += px
                out[j, 1, b] += py
                out[j, 2, b] += pz


@njit(**_JIT)
def stress_feedback(phat, vel, str_i, str_j, str_w, is_leader, k_p, k_v, out):
    """f_i of eq. SLAF_ori: k_p Σ ϖ_ij (p̂_i - p̂_j) + k_v Σ ϖ_ij (h_i v_i - h_j v_j).

    With ``k_v = 0`` this is k_p [Ω̄ p̂]_i, the position part of eq. 2D_LAF.  Writes ``out``
    (n, 3, B).
    """
    n, _, B = phat.shape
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
        for b in range(B):
            fx = wp * (phat[i, 0, b] - phat[j, 0, b]) + wv * (vel[i, 0, b] - vel[j, 0, b])
            fy = wp * (phat[i, 1, b] - phat[j, 1, b]) + wv * (vel[i, 1, b] - vel[j, 1, b])
            fz = wp * (phat[i, 2, b] - phat[j, 2, b]) + wv * (vel[i, 2, b] - vel[j, 2, b])
            if not li:
                out[i, 0, b] += fx
                out[i, 1, b] += fy
                out[i, 2, b] += fz
            if not lj:
                out[j, 0, b] -= fx
                out[j, 1, b] -= fy
                out[j, 2, b] -= fz


@njit(**_JIT)
def add_relative_velocity_term(vel, str_i, str_j, str_w, is_leader, k_p, out):
    """eq. LAF_per estimator's extra term: out_i += Σ_{j∈N_i} k_p ϖ_ij (ṗ_i - ṗ_j)."""
    B = vel.shape[2]
    for k in range(str_i.shape[0]):
        i = str_i[k]
        j = str_j[k]
        li = is_leader[i]
        lj = is_leader[j]
        w = k_p * str_w[k]
        for b in range(B):
            vx = w * (vel[i, 0, b] - vel[j, 0, b])
            vy = w * (vel[i, 1, b] - vel[j, 1, b])
            vz = w * (vel[i, 2, b] - vel[j, 2, b])
            if not li:
                out[i, 0, b] += vx
                out[i, 1, b] += vy
                out[i, 2, b] += vz
            if not lj:
                out[j, 0, b] -= vx
                out[j, 1, b] -= vy
                out[j, 2, b] -= vz


@njit(**_JIT)
def bearing_mismatch(phat, g, sens_i, sens_j, out):
    """ς_i of eq. LAF_per: Σ_{j∈N_i} ‖ĝ_ij - g_ij‖, ĝ_ij the bearing of the estimates.

    ĝ_ij = (p̂_j - p̂_i)/‖p̂_j - p̂_i‖ (leaders: true positions); an edge whose two estimates
    coincide contributes 0 (ĝ undefined).  Writes ``out`` (n, B).
    """
    n, _, B = phat.shape
    for a in range(n):
        for b in range(B):
            out[a, b] = 0.0
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        for b in range(B):
            ex = phat[j, 0, b] - phat[i, 0, b]
            ey = phat[j, 1, b] - phat[i, 1, b]
            ez = phat[j, 2, b] - phat[i, 2, b]
            nrm = np.sqrt(ex * ex + ey * ey + ez * ez)
            if nrm < 1e-12:
                continue
            inv = 1.0 / nrm
            err = np.sqrt(
                (ex * inv - g[k, 0, b]) ** 2 + (ey * inv - g[k, 1, b]) ** 2
                + (ez * inv - g[k, 2, b]) ** 2
            )  # fmt: skip
            out[i, b] += err
            out[j, b] += err  # ‖ĝ_ji - g_ji‖ = ‖ĝ_ij - g_ij‖


@njit(**_JIT)
def kappa(t, d, scale, decay, out):
    """κ_i(t) of eq. LAF_per's remark, scaled to norm ``scale`` < 1 at t = 0 (DESIGN §3.6).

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


@njit(**_JIT)
def perturbation(vel_err, sigma, kap, eps):
    """One component of ð_i = ς_i (sgn(ṗ_i - ṗ_i*) - κ_i(t)) of eq. LAF_per.

    ``eps <= 0`` uses sgn() (sgn(0) = 0); ``eps > 0`` the smooth tanh(x/ε) (DESIGN §3.6).
    """
    if eps > 0.0:
        s = np.tanh(vel_err / eps)
    else:
        s = 1.0 if vel_err > 0.0 else (-1.0 if vel_err < 0.0 else 0.0)
    return sigma * (s - kap)


@njit(**_JIT)
def slaft3d_inputs(hx, hy, hz, v, ux, uy, uz, ax, ay, az, ff_mode):
    """Virtual inputs (τ_i, ω_i) of eq. SLAF_ori for one follower in one run.

    ``u`` is the commanded correction -(f_i + ð_i) (ð = 0 for eq. SLAF_ori); ``a`` = p̈_i*.

    - ``FF_FULL``: w = p̈_i* + u; τ = h·w; ω = h × w / v  ⇒  p̈_i = w exactly (DESIGN §3.2).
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


@njit(**_JIT)
def slaft2d_inputs(hx, hy, qx, qy, omega_ff):
    """eq. 2D_LAF for one follower: v = h·q, ω = h^⊥·q + ω_ff.

    q = -k_p [Ω̄ p̂]_i + ṗ_i* (- ð_i for the perturbed variant), h = [cos θ, sin θ] = (hx, hy),
    h^⊥ = [-sin θ, cos θ].  Returns (v, ω).
    """
    return hx * qx + hy * qy, -hy * qx + hx * qy + omega_ff
