"""Compiled kernels of sampled sensing and communication (semantics: docs/sensing.md).

Everything here runs at step starts (every sample instant and every arrival is a multiple
of ``sim.dt``), never inside an RK4 step, so each held value is constant over a step.

Layout as in :mod:`slaft.control.laws`: agent rows, three written-out coordinates (2-D
carries z ≡ 0, preserved exactly) and a trailing run axis of length B.  Directed edges:
each undirected edge k = (i, j) gives the directed edges 2k = i→j and 2k+1 = j→i; for
bearings the first agent measures (``dir_i`` measures the bearing to ``dir_j``), for
messages the first agent receives what the second sends.

Random numbers are not drawn here: the caller passes, for each sample instant, the draws of
:mod:`slaft.sim.randomness` (a fixed count per instant), so results do not depend on how
the steps are cut into chunks.

Examples
--------
A sample taken at step 0 with a latency of 2 steps is available from step 2:

>>> import numpy as np
>>> tim = SampleTiming(period_steps=4, latency_steps=2, depth=1)
>>> buf = np.ones((1, 1, 3, 1)); ok = np.ones((1, 1, 1), dtype=np.bool_)
>>> held = np.zeros((1, 3, 1)); present = np.zeros((1, 1), dtype=np.bool_)
>>> [bool(advance_hold(s, tim, buf, ok, False, held, present)) for s in range(4)]
[False, False, True, False]
>>> bool(present[0, 0]), held[0, :, 0].tolist()
(True, [1.0, 1.0, 1.0])
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import inline
from .config import CommunicationConfig, SampleTiming, SensingConfig

__all__ = [
    "BearingParams",
    "MessageParams",
    "SampleTiming",
    "advance_hold",
    "bearing_params",
    "message_params",
    "message_values",
    "message_velocities",
    "noisy_bearing",
    "orthonormal_basis",
    "sample_bearings",
    "sample_messages",
    "sample_velocity_noise",
]

# every kernel here is inlined into its caller (numba IR), so that a sensor's or a
# communication's ``step_start`` compiles as one unit: a chain of compiled units is linked and
# optimised again at every level (3 s of the first run of paper-3d-realistic's combination,
# docs/performance.md, "Compile time")
_TWO_PI = 2.0 * np.pi


class BearingParams(NamedTuple):
    """Parameters of the sampled bearing sensor in the units of the kernels (rad, m²)."""

    d: int  # dimension: 2 (z ≡ 0) or 3
    cos_half_fov: float  # field of view: g_ij·h_i ≥ cos(fov/2); -2: no gating (fov = 360°)
    range2: float  # max_range² [m²]; inf: no limit
    sigma: float  # noise σ [rad]
    p_outlier: float  # outlier probability
    outlier: float  # outlier angle [rad]
    p_drop: float  # stationary loss probability p
    burst: bool  # Gilbert–Elliott (L > 1) instead of independent losses
    ge_q: float  # P(good → bad) = p / (L (1 - p))
    ge_r: float  # P(bad → good) = 1 / L
    velocity_sigma: float  # σ of the own-velocity noise per axis [m/s]


class MessageParams(NamedTuple):
    """Parameters of sampled communication."""

    p_drop: float  # loss probability of a message on one link
    extrapolate: bool  # receiver uses p̂_j + (t - t_msg) ṗ_j


def bearing_params(cfg: SensingConfig, d: int) -> BearingParams:
    """The kernels' parameters of a ``[sensing]`` table for a ``d``-D problem.

    >>> bearing_params(SensingConfig(rate_hz=10.0, dropout=0.2, burst_length=4.0), 3).ge_q
    0.0625
    """
    fov = cfg.fov_deg
    p, L = cfg.dropout, cfg.burst_length
    burst = L > 1.0 and p > 0.0
    return BearingParams(
        d=int(d),
        cos_half_fov=-2.0 if fov >= 360.0 else float(np.cos(np.deg2rad(0.5 * fov))),
        range2=np.inf if cfg.max_range is None else float(cfg.max_range) ** 2,
        sigma=float(np.deg2rad(cfg.noise_deg)),
        p_outlier=float(cfg.outlier_probability),
        outlier=float(np.deg2rad(cfg.outlier_deg)),
        p_drop=float(p),
        burst=bool(burst),
        ge_q=p / (L * (1.0 - p)) if burst else 0.0,
        ge_r=1.0 / L if burst else 1.0,
        velocity_sigma=float(cfg.velocity_noise),
    )


def message_params(cfg: CommunicationConfig) -> MessageParams:
    """The kernels' parameters of a ``[communication]`` table."""
    return MessageParams(p_drop=float(cfg.dropout), extrapolate=cfg.compensation == "extrapolate")


@inline
def orthonormal_basis(gx, gy, gz):
    """Two unit vectors e1, e2 with (e1, e2, g) orthonormal, for a unit vector g.

    The branch-free construction of Duff et al., "Building an orthonormal basis,
    revisited" (JCGT 2017); continuous except across the plane g_z = 0.
    Returns (e1x, e1y, e1z, e2x, e2y, e2z).
    """
    s = 1.0 if gz >= 0.0 else -1.0
    a = -1.0 / (s + gz)
    b = gx * gy * a
    return 1.0 + s * gx * gx * a, s * b, -s * gx, b, s + gy * gy * a, -gy


@inline
def noisy_bearing(gx, gy, gz, eps, zu, d):
    """g̃ = cos ε g + sin ε u with u ⊥ g a unit vector (tangent-plane noise).

    3-D: u = cos φ e1 + sin φ e2 with φ = 2π zu uniform on the circle ⊥ g; 2-D: u = ±g^⊥,
    the sign + when zu < 1/2.  ‖g̃‖ = 1 up to round-off and the angle between g̃ and g is
    |ε| (for |ε| ≤ π).
    """
    ce = np.cos(eps)
    se = np.sin(eps)
    if d == 2:
        sg = 1.0 if zu < 0.5 else -1.0
        return ce * gx - se * sg * gy, ce * gy + se * sg * gx, gz
    e1x, e1y, e1z, e2x, e2y, e2z = orthonormal_basis(gx, gy, gz)
    cp = np.cos(_TWO_PI * zu)
    sp = np.sin(_TWO_PI * zu)
    ux = cp * e1x + sp * e2x
    uy = cp * e1y + sp * e2y
    uz = cp * e1z + sp * e2z
    return ce * gx + se * ux, ce * gy + se * uy, ce * gz + se * uz


@inline
def sample_bearings(P, H, dir_i, dir_j, measures, par, first, zn, zu, zo, zd, bad, g, ok):
    """Take the bearing samples of one instant t_k of every directed edge, in every run.

    ``P``, ``H`` (n, 3, B): true positions and unit headings at t_k.  ``measures`` (m,):
    the measuring agent ``dir_i`` is a follower (leaders measure nothing).  Draws of this
    instant: ``zn`` (m, B) N(0, 1), ``zu`` (m, B) U[0, 1) noise direction, ``zo`` (m, 2, B)
    U[0, 1) outlier and its sign, ``zd`` (m, B) U[0, 1) loss (each may be empty when its
    setting is off).  ``bad`` (m, B): Gilbert–Elliott state, drawn from the stationary
    distribution when ``first``.  Writes ``g`` (m, 3, B) and ``ok`` (m, B): the sample was
    taken (in range, in view, not lost).
    """
    B = P.shape[2]
    noisy = par.sigma > 0.0 or par.p_outlier > 0.0
    for e in range(dir_i.shape[0]):
        i = dir_i[e]
        j = dir_j[e]
        for b in range(B):
            lost = False
            if par.p_drop > 0.0:  # the chain of every edge steps at every instant
                u = zd[e, b]
                if par.burst:
                    if first:
                        bad[e, b] = u < par.p_drop
                    elif bad[e, b] != 0:
                        bad[e, b] = u >= par.ge_r
                    else:
                        bad[e, b] = u < par.ge_q
                    lost = bad[e, b] != 0
                else:
                    lost = u < par.p_drop
            ex = P[j, 0, b] - P[i, 0, b]
            ey = P[j, 1, b] - P[i, 1, b]
            ez = P[j, 2, b] - P[i, 2, b]
            r2 = ex * ex + ey * ey + ez * ez
            inv = 1.0 / np.sqrt(r2)
            gx = ex * inv
            gy = ey * inv
            gz = ez * inv
            taken = bool(measures[e]) and not lost and r2 <= par.range2
            if taken and par.cos_half_fov > -1.5:
                taken = gx * H[i, 0, b] + gy * H[i, 1, b] + gz * H[i, 2, b] >= par.cos_half_fov
            if noisy:
                eps = par.sigma * zn[e, b] if par.sigma > 0.0 else 0.0
                if par.p_outlier > 0.0 and zo[e, 0, b] < par.p_outlier:
                    eps = par.outlier if zo[e, 1, b] < 0.5 else -par.outlier
                gx, gy, gz = noisy_bearing(gx, gy, gz, eps, zu[e, b], par.d)
            g[e, 0, b] = gx
            g[e, 1, b] = gy
            g[e, 2, b] = gz
            ok[e, b] = taken


@inline
def sample_velocity_noise(followers, d, sigma, z, out):
    """Own-velocity noise of one instant: ``out[a, c, b] = σ z[k, c, b]``, a = followers[k].

    ``z`` (n_f, d, B) N(0, 1); coordinates ≥ d stay 0 (2-D keeps z ≡ 0).
    """
    B = out.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(d):
            for b in range(B):
                out[a, c, b] = sigma * z[k, c, b]


@inline
def sample_messages(t, value, vel, link_send, p_drop, zd, buf, ok):
    """Messages of one instant t_k on every directed link, in every run.

    Link l carries what agent ``link_send[l]`` sends: its value ``value`` (n, 3, B) (p̂_j;
    a leader's true p_j), its velocity ``vel`` (n, 3, B) and the time t_k.  Writes ``buf``
    (m, 7, B) (value, velocity, t_k) and ``ok`` (m, B) (not lost; ``zd`` (m, B) U[0, 1),
    empty when ``p_drop`` = 0).
    """
    B = value.shape[2]
    for e in range(link_send.shape[0]):
        j = link_send[e]
        for b in range(B):
            for c in range(3):
                buf[e, c, b] = value[j, c, b]
                buf[e, 3 + c, b] = vel[j, c, b]
            buf[e, 6, b] = t
            ok[e, b] = not (p_drop > 0.0 and zd[e, b] < p_drop)


@inline
def advance_hold(s, tim, buf, buf_ok, keep_on_loss, held, present):
    """At step ``s``, make the sample taken ``tim.latency_steps`` steps ago available.

    Samples are taken at the steps k·``period_steps`` into slot k mod ``depth`` of ``buf``
    (depth, m, C, B) / ``buf_ok`` (depth, m, B).  When the sample k becomes available (step
    k·period + latency) and was taken, its value is copied to ``held`` (m, C, B) and
    ``present`` (m, B) is set; when it was not taken, the edge becomes absent
    (``keep_on_loss`` False: bearings) or keeps its last value (True: messages).  Before the
    first available sample every edge is absent (``present`` starts False).  Returns True
    at the steps where a sample became available.
    """
    n_per = tim.period_steps
    n_lat = tim.latency_steps
    if s < n_lat or (s - n_lat) % n_per != 0:
        return False
    slot = ((s - n_lat) // n_per) % tim.depth
    m, C, B = held.shape
    for e in range(m):
        for b in range(B):
            if buf_ok[slot, e, b] != 0:
                for c in range(C):
                    held[e, c, b] = buf[slot, e, c, b]
                present[e, b] = True
            elif not keep_on_loss:
                present[e, b] = False
    return True


@inline
def message_values(t, held, present, extrapolate, val, receivers=None):
    """What the receivers use at time t: the held message, or p̂_j + (t - t_msg) ṗ_j.

    ``held`` (m, 7, B) (value, velocity, t_msg).  Writes ``val`` (m, 3, B); links without a
    message yet (``present`` False) are left as they are (their terms are absent), and so
    are the links whose entry of ``receivers`` (m,) is False, if it is given.  The
    velocities do not depend on t: :func:`message_velocities` writes them when messages
    arrive, not at every evaluation.
    """
    m, _, B = held.shape
    for e in range(m):
        if receivers is not None and not receivers[e]:
            continue
        for b in range(B):
            if not present[e, b]:
                continue
            age = t - held[e, 6, b] if extrapolate else 0.0
            for c in range(3):
                val[e, c, b] = held[e, c, b] + age * held[e, 3 + c, b]


@inline
def message_velocities(held, present, vel, receivers):
    """ṗ_j of the held messages into ``vel`` (m, 3, B), for the present links whose entry of
    ``receivers`` is True (the others are left as they are)."""
    m, _, B = held.shape
    for e in range(m):
        if not receivers[e]:
            continue
        for b in range(B):
            if present[e, b]:
                for c in range(3):
                    vel[e, c, b] = held[e, 3 + c, b]


class BearingState(NamedTuple):
    """Per-run state of the sampled bearing sensor (m directed edges, n agents, B runs)."""

    bad: np.ndarray  # (m, B) bool: Gilbert–Elliott chain in its bad (losing) state
    buf_g: np.ndarray  # (depth, m, 3, B): pending samples
    buf_ok: np.ndarray  # (depth, m, B) bool: pending sample was taken
    g: np.ndarray  # (m, 3, B): held measurement used by the estimator
    present: np.ndarray  # (m, B) bool: the held measurement exists
    n_taken: np.ndarray  # (m, B) int64: samples taken so far (availability)
    vel_noise: np.ndarray  # (n, 3, B): held noise on the own velocity


class BearingDraws(NamedTuple):
    """Draws of a chunk, one row per sample instant k0, k0 + 1, ... (unused: width 0)."""

    noise: np.ndarray  # (K, m | 0, B) N(0, 1)
    direction: np.ndarray  # (K, m | 0, B) U[0, 1)
    outliers: np.ndarray  # (K, m | 0, 2, B) U[0, 1)
    dropout: np.ndarray  # (K, m | 0, B) U[0, 1)
    velocity: np.ndarray  # (K, n_f | 0, d, B) N(0, 1)


class MessageState(NamedTuple):
    """Per-run state of sampled communication (m directed links, B runs)."""

    buf: np.ndarray  # (depth, m, 7, B): pending messages (value, velocity, t_msg)
    buf_ok: np.ndarray  # (depth, m, B) bool: pending message was not lost
    held: np.ndarray  # (m, 7, B): last received message
    present: np.ndarray  # (m, B) bool: a message has arrived


@inline
def bearing_step(s, P, H, dir_i, dir_j, measures, followers, par, tim, k0, draws, st):
    """The sampled sensor at the start of step ``s``: sample (at t_k = k T_s), then hold.

    ``P``, ``H`` (n, 3, B): true positions and unit headings at the step start; ``draws``
    (:class:`BearingDraws`) hold the instants k0, k0 + 1, ... of the current chunk.
    Updates ``st`` (:class:`BearingState`) in place; returns True when a sample became
    available (the held measurements changed).
    """
    if s % tim.period_steps == 0:
        k = s // tim.period_steps
        row = k - k0
        slot = k % tim.depth
        sample_bearings(
            P, H, dir_i, dir_j, measures, par, k == 0, draws.noise[row], draws.direction[row],
            draws.outliers[row], draws.dropout[row], st.bad, st.buf_g[slot], st.buf_ok[slot],
        )  # fmt: skip
        m, B = st.n_taken.shape
        for e in range(m):
            for b in range(B):
                st.n_taken[e, b] += st.buf_ok[slot, e, b]
        if par.velocity_sigma > 0.0:
            sample_velocity_noise(
                followers, par.d, par.velocity_sigma, draws.velocity[row], st.vel_noise
            )
    return advance_hold(s, tim, st.buf_g, st.buf_ok, False, st.g, st.present)


@inline
def message_step(s, t, value, vel, link_send, par, tim, k0, zd, st):
    """Sampled communication at the start of step ``s`` (time ``t``): send, then deliver.

    ``value``, ``vel`` (n, 3, B): what every agent sends (p̂_j, leaders p_j; ṗ_j) at t;
    ``zd`` (K, m | 0, B): loss draws of the chunk's instants k0, k0 + 1, ...
    Updates ``st`` (:class:`MessageState`) in place; returns True at the steps where
    messages became available (:func:`advance_hold`).
    """
    if s % tim.period_steps == 0:
        k = s // tim.period_steps
        slot = k % tim.depth
        sample_messages(t, value, vel, link_send, par.p_drop, zd[k - k0], st.buf[slot],
                        st.buf_ok[slot])  # fmt: skip
    return advance_hold(s, tim, st.buf, st.buf_ok, True, st.held, st.present)
