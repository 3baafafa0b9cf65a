"""Compiled kernels of the estimator and the SLAFT control laws.

Every kernel computes, for each follower i, a sum over the edges at i of quantities that
agent i has: its bearing measurements g_ij, its own velocity ṗ_i, and the messages of its
neighbours (their estimates p̂_j — leaders send their true positions — and velocities).
They are written as loops over edges so that a follower's value is visibly a sum over its
own edges (a distributed law), compiled with numba.  Arrays hold *all* agents, agent-major
rows; rows of leaders are ignored.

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
    "bearing_mismatch",
    "estimator_rate",
    "kappa",
    "perturbation",
    "slaft2d_inputs",
    "slaft3d_inputs",
    "stress_feedback",
]

FF_FULL, FF_PAPER, FF_NONE = 0, 1, 2


@njit(cache=True)
def estimator_rate(phat, vel, g, sens_i, sens_j, is_leader, k_delta, out):
    """eq. pos_esti: p̂̇_i = -k_δ Σ_{j∈N_i} π_{g_ij} (p̂_i - p̂_j) + ṗ_i  (p̂_j = p_j for leaders).

    ``phat`` (n, d): estimates (leaders' rows = true positions); ``vel`` (n, d): velocities
    ṗ_i; ``g`` (m_s, d): measured bearings of the sensing edges (sens_i[k], sens_j[k]).
    Writes ``out`` (n, d); leaders' rows are left equal to their velocity.
    """
    n, d = phat.shape
    for a in range(n):
        for c in range(d):
            out[a, c] = vel[a, c]
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        gd = 0.0
        for c in range(d):
            gd += g[k, c] * (phat[i, c] - phat[j, c])
        for c in range(d):
            pr = (phat[i, c] - phat[j, c]) - g[k, c] * gd  # π_g (p̂_i - p̂_j)
            if not is_leader[i]:
                out[i, c] -= k_delta * pr
            if not is_leader[j]:
                out[j, c] += k_delta * pr


@njit(cache=True)
def stress_feedback(phat, vel, str_i, str_j, str_w, is_leader, k_p, k_v, out):
    """f_i of eq. SLAF_ori: k_p Σ ϖ_ij (p̂_i - p̂_j) + k_v Σ ϖ_ij (h_i v_i - h_j v_j).

    With ``k_v = 0`` and sign flipped this is the position part of eq. 2D_LAF,
    -(Ω̄_ff p̂_f + Ω̄_fl p_l).  Writes ``out`` (n, d).
    """
    n, d = phat.shape
    for a in range(n):
        for c in range(d):
            out[a, c] = 0.0
    for k in range(str_i.shape[0]):
        i = str_i[k]
        j = str_j[k]
        w = str_w[k]
        for c in range(d):
            val = w * (k_p * (phat[i, c] - phat[j, c]) + k_v * (vel[i, c] - vel[j, c]))
            if not is_leader[i]:
                out[i, c] += val
            if not is_leader[j]:
                out[j, c] -= val


@njit(cache=True)
def add_relative_velocity_term(vel, str_i, str_j, str_w, is_leader, k_p, out):
    """eq. LAF_per estimator's extra term: out_i += Σ_{j∈N_i} k_p ϖ_ij (ṗ_i - ṗ_j)."""
    d = vel.shape[1]
    for k in range(str_i.shape[0]):
        i = str_i[k]
        j = str_j[k]
        w = k_p * str_w[k]
        for c in range(d):
            val = w * (vel[i, c] - vel[j, c])
            if not is_leader[i]:
                out[i, c] += val
            if not is_leader[j]:
                out[j, c] -= val


@njit(cache=True)
def bearing_mismatch(phat, g, sens_i, sens_j, out):
    """ς_i of eq. LAF_per: Σ_{j∈N_i} ‖ĝ_ij - g_ij‖, ĝ_ij the bearing of the estimates.

    ĝ_ij = (p̂_j - p̂_i)/‖p̂_j - p̂_i‖ (leaders: true positions); an edge whose two estimates
    coincide contributes 0 (ĝ undefined).  Writes ``out`` (n,).
    """
    n, d = phat.shape
    for a in range(n):
        out[a] = 0.0
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        nrm = 0.0
        for c in range(d):
            nrm += (phat[j, c] - phat[i, c]) ** 2
        nrm = np.sqrt(nrm)
        if nrm < 1e-12:
            continue
        err = 0.0
        for c in range(d):
            err += ((phat[j, c] - phat[i, c]) / nrm - g[k, c]) ** 2
        err = np.sqrt(err)
        out[i] += err
        out[j] += err  # ‖ĝ_ji - g_ji‖ = ‖ĝ_ij - g_ij‖


@njit(cache=True)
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


@njit(cache=True)
def perturbation(vel_err, sigma, kap, eps, out):
    """ð_i = ς_i (sgn(ṗ_i - ṗ_i*) - κ_i(t)) of eq. LAF_per, for one agent.

    ``eps <= 0`` uses sgn() (sgn(0) = 0); ``eps > 0`` the smooth tanh(x/ε) (DESIGN §3.6).
    """
    for c in range(vel_err.shape[0]):
        x = vel_err[c]
        if eps > 0.0:
            s = np.tanh(x / eps)
        else:
            s = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
        out[c] = sigma * (s - kap[c])


@njit(cache=True)
def slaft3d_inputs(h, v, u, acc_star, ff_mode):
    """Virtual inputs (τ_i, ω_i) of eq. SLAF_ori for one follower.

    ``u`` is the commanded correction -(f_i + ð_i) (ð = 0 for eq. SLAF_ori);
    ``acc_star`` = p̈_i*.

    - ``FF_FULL``: a = p̈_i* + u; τ = h·a; ω = h × a / v  ⇒  p̈_i = a exactly (DESIGN §3.2).
    - ``FF_PAPER``: τ = h·u (eq. 3D_AffineCtrl1_1); ω = h × u / v + ℵ_i with
      ℵ_i = h × p̈_i* / v, so ℵ_i × h is the part of p̈_i*/v perpendicular to h_i
      (eq. 3D_AffineCtrl1_2).
    - ``FF_NONE``: as ``FF_PAPER`` with ℵ_i = 0.

    Returns (τ, ω_x, ω_y, ω_z).
    """
    ax = u[0]
    ay = u[1]
    az = u[2]
    if ff_mode == FF_FULL:
        ax += acc_star[0]
        ay += acc_star[1]
        az += acc_star[2]
    tau = h[0] * ax + h[1] * ay + h[2] * az
    wx = (h[1] * az - h[2] * ay) / v
    wy = (h[2] * ax - h[0] * az) / v
    wz = (h[0] * ay - h[1] * ax) / v
    if ff_mode == FF_PAPER:
        wx += (h[1] * acc_star[2] - h[2] * acc_star[1]) / v
        wy += (h[2] * acc_star[0] - h[0] * acc_star[2]) / v
        wz += (h[0] * acc_star[1] - h[1] * acc_star[0]) / v
    return tau, wx, wy, wz


@njit(cache=True)
def slaft2d_inputs(theta, q, omega_ff):
    """eq. 2D_LAF for one follower: v = h·q, ω = h^⊥·q + ω_ff.

    q = -k_p [Ω̄ p̂]_i + ṗ_i* (- ð_i for the perturbed variant), h = [cos θ, sin θ],
    h^⊥ = [-sin θ, cos θ].  Returns (v, ω).
    """
    c = np.cos(theta)
    s = np.sin(theta)
    return c * q[0] + s * q[1], -s * q[0] + c * q[1] + omega_ff
