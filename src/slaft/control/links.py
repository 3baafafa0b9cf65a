"""The estimator and the SLAFT laws on directed edges, with held bearings and messages.

With sampled sensing or communication (docs/sensing.md) what follower i uses of neighbour j
is no longer j's current state: it is the held bearing g̃_ij of the directed sensing edge
i→j (present or absent) and the last message received on the directed link i←j (value p̂_j
or a leader's p_j, velocity ṗ_j; present once the first message has arrived).  These
kernels are the laws of :mod:`slaft.control.laws` written per directed edge: each term
belongs to the follower that uses it, and a term whose bearing or message is absent is left
out.  With every bearing and message present and current they equal the undirected kernels
(to round-off; the ideal path keeps using those, bit for bit).

Arrays: ``own`` (n, 3, B) the agents' own estimates, ``vel`` (n, 3, B) own velocities;
``nb``/``nbvel`` (L, 3, B) the values received on each link, ``nb_ok`` (L, B); ``g``
(m, 3, B) the bearing of each directed sensing edge, ``g_ok`` (m, B); ``dir_i`` (m,) the
measuring agent and ``dir_link`` (m,) the link that carries the measured neighbour's value.
Link l goes to agent ``recv[l]``.

Equations
---------
- eq. pos_esti: p̂̇_i = -k_δ Σ_{j∈N_i} π_{g_ij} (p̂_i - p̂_j) + ṗ_i
- eq. SLAF_ori: f_i = k_p Σ ϖ_ij (p̂_i - p̂_j) + k_v Σ ϖ_ij (ṗ_i - ṗ_j)
- eq. LAF_per: the extra estimator term Σ k_p ϖ_ij (ṗ_i - ṗ_j) and ς_i = Σ ‖ĝ_ij - g_ij‖
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "bearing_mismatch_links",
    "estimator_rate_links",
    "relative_velocity_links",
    "stress_feedback_links",
]

_JIT = {"cache": True, "error_model": "numpy"}


@njit(**_JIT)
def estimator_rate_links(own, vel, nb, nb_ok, g, g_ok, dir_i, dir_link, is_leader, k_delta, out):
    """eq. pos_esti per directed sensing edge: out_i = ṗ_i - k_δ Σ π_{g̃_ij} (p̂_i - m_{i←j}).

    Writes ``out`` (n, 3, B); an edge contributes when its bearing and its link are present.
    """
    n, _, B = own.shape
    for a in range(n):
        for c in range(3):
            for b in range(B):
                out[a, c, b] = vel[a, c, b]
    for e in range(dir_i.shape[0]):
        i = dir_i[e]
        if is_leader[i]:
            continue
        lk = dir_link[e]
        for b in range(B):
            if not (g_ok[e, b] and nb_ok[lk, b]):
                continue
            dx = own[i, 0, b] - nb[lk, 0, b]
            dy = own[i, 1, b] - nb[lk, 1, b]
            dz = own[i, 2, b] - nb[lk, 2, b]
            gx = g[e, 0, b]
            gy = g[e, 1, b]
            gz = g[e, 2, b]
            gd = gx * dx + gy * dy + gz * dz
            out[i, 0, b] -= k_delta * (dx - gx * gd)
            out[i, 1, b] -= k_delta * (dy - gy * gd)
            out[i, 2, b] -= k_delta * (dz - gz * gd)


@njit(**_JIT)
def stress_feedback_links(own, vel, nb, nbvel, nb_ok, recv, w, is_leader, k_p, k_v, out):
    """f_i of eq. SLAF_ori per link: k_p Σ ϖ_ij (p̂_i - m_{i←j}) + k_v Σ ϖ_ij (ṗ_i - ṁ_{i←j}).

    ``w`` (L,): the stress of each link's edge (0: no stress term).  Writes ``out`` (n, 3, B).
    """
    n, _, B = own.shape
    for a in range(n):
        for c in range(3):
            for b in range(B):
                out[a, c, b] = 0.0
    for lk in range(recv.shape[0]):
        i = recv[lk]
        if is_leader[i] or w[lk] == 0.0:
            continue
        wp = w[lk] * k_p
        wv = w[lk] * k_v
        for b in range(B):
            if not nb_ok[lk, b]:
                continue
            for c in range(3):
                out[i, c, b] += wp * (own[i, c, b] - nb[lk, c, b]) + wv * (
                    vel[i, c, b] - nbvel[lk, c, b]
                )


@njit(**_JIT)
def relative_velocity_links(vel, nbvel, nb_ok, recv, w, is_leader, k_p, out):
    """eq. LAF_per's extra estimator term per link: out_i += Σ k_p ϖ_ij (ṗ_i - ṁ_{i←j})."""
    B = vel.shape[2]
    for lk in range(recv.shape[0]):
        i = recv[lk]
        if is_leader[i] or w[lk] == 0.0:
            continue
        wk = k_p * w[lk]
        for b in range(B):
            if nb_ok[lk, b]:
                for c in range(3):
                    out[i, c, b] += wk * (vel[i, c, b] - nbvel[lk, c, b])


@njit(**_JIT)
def bearing_mismatch_links(own, nb, nb_ok, g, g_ok, dir_i, dir_link, out):
    """ς_i of eq. LAF_per per directed sensing edge: Σ ‖ĝ_ij - g̃_ij‖, ĝ_ij from p̂_i and m_{i←j}.

    An edge whose bearing or message is absent, or whose two estimates coincide, adds 0.
    Writes ``out`` (n, B).
    """
    n, _, B = own.shape
    for a in range(n):
        for b in range(B):
            out[a, b] = 0.0
    for e in range(dir_i.shape[0]):
        i = dir_i[e]
        lk = dir_link[e]
        for b in range(B):
            if not (g_ok[e, b] and nb_ok[lk, b]):
                continue
            ex = nb[lk, 0, b] - own[i, 0, b]
            ey = nb[lk, 1, b] - own[i, 1, b]
            ez = nb[lk, 2, b] - own[i, 2, b]
            nrm = np.sqrt(ex * ex + ey * ey + ez * ez)
            if nrm < 1e-12:
                continue
            inv = 1.0 / nrm
            out[i, b] += np.sqrt(
                (ex * inv - g[e, 0, b]) ** 2 + (ey * inv - g[e, 1, b]) ** 2
                + (ez * inv - g[e, 2, b]) ** 2
            )  # fmt: skip
