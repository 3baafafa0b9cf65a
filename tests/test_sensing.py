"""Sampled sensing and communication kernels (docs/sensing.md): noise, gating, dropout,
latency and hold, messages, randomness."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from pydantic import ValidationError

from slaft.errors import SimulationError
from slaft.sensing import CommunicationConfig, SensingConfig
from slaft.sensing.config import instants
from slaft.sensing.kernels import (
    BearingDraws,
    BearingState,
    MessageState,
    bearing_params,
    bearing_step,
    message_params,
    message_step,
    message_values,
    message_velocities,
    sample_bearings,
)
from slaft.sim.randomness import purpose_index, run_streams


class RunStreams:
    """The runs' streams (slaft.sim.randomness), draws with runs on the last axis."""

    def __init__(self, seeds, indices):
        self.gens = run_streams(list(seeds), list(indices))
        self.runs = len(self.gens)

    def normal(self, purpose, instants, shape):
        q = purpose_index(purpose)
        return np.stack([g[q].standard_normal((instants, *shape)) for g in self.gens], -1)

    def uniform(self, purpose, instants, shape):
        q = purpose_index(purpose)
        return np.stack([g[q].random((instants, *shape)) for g in self.gens], -1)


def directed_edges(edges):
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return (np.ascontiguousarray(np.stack([e[:, 0], e[:, 1]], 1).ravel()),
            np.ascontiguousarray(np.stack([e[:, 1], e[:, 0]], 1).ravel()))  # fmt: skip


class SampledBearings:
    """The sampled bearing sensor of B runs: kernel parameters, timing, state, draws.

    Parameters
    ----------
    cfg : SensingConfig
        With ``rate_hz`` set.
    d : int
        Dimension (2 or 3).
    dt : float
        Step [s]; periods and latency must be multiples of it.
    dir_i, dir_j : ndarray of int, shape (m,)
        Directed sensing edges: ``dir_i`` measures the bearing to ``dir_j``.
    is_leader : ndarray of bool, shape (n,)
        Leaders measure nothing.
    streams : RunStreams
        The B runs' random streams.
    """

    def __init__(
        self,
        cfg: SensingConfig,
        *,
        d: int,
        dt: float,
        dir_i: NDArray[np.int64],
        dir_j: NDArray[np.int64],
        is_leader: NDArray[np.bool_],
        streams: RunStreams,
    ) -> None:
        self.cfg = cfg
        self.par = bearing_params(cfg, d)
        self.tim = cfg.timing(dt)
        self.dir_i = np.ascontiguousarray(dir_i, dtype=np.int64)
        self.dir_j = np.ascontiguousarray(dir_j, dtype=np.int64)
        self.measures = ~np.asarray(is_leader, dtype=np.bool_)[self.dir_i]
        self.followers = np.flatnonzero(~np.asarray(is_leader, dtype=np.bool_)).astype(np.int64)
        self.n = len(is_leader)
        self.streams = streams

    @property
    def m(self) -> int:
        """Number of directed edges."""
        return int(self.dir_i.size)

    def new_state(self) -> BearingState:
        """State before the first sample: every edge absent, no noise on the velocity."""
        B, m, D = self.streams.runs, self.m, self.tim.depth
        return BearingState(
            bad=np.zeros((m, B), dtype=np.bool_),
            buf_g=np.zeros((D, m, 3, B)),
            buf_ok=np.zeros((D, m, B), dtype=np.bool_),
            g=np.zeros((m, 3, B)),
            present=np.zeros((m, B), dtype=np.bool_),
            n_taken=np.zeros((m, B), dtype=np.int64),
            vel_noise=np.zeros((self.n, 3, B)),
        )

    def draws(self, s_first: int, s_last: int) -> tuple[int, BearingDraws]:
        """(k0, draws) of the sample instants at steps s_first..s_last (inclusive)."""
        k0, K = instants(s_first, s_last, self.tim.period_steps)
        p, st, m = self.par, self.streams, self.m
        nf = self.followers.size
        return k0, BearingDraws(
            noise=st.normal("bearing_noise", K, (m if p.sigma > 0 else 0,)),
            direction=st.uniform(
                "noise_direction", K, (m if p.sigma > 0 or p.p_outlier > 0 else 0,)
            ),
            outliers=st.uniform("outliers", K, (m if p.p_outlier > 0 else 0, 2)),
            dropout=st.uniform("dropout", K, (m if p.p_drop > 0 else 0,)),
            velocity=st.normal("velocity_noise", K, (nf if p.velocity_sigma > 0 else 0, p.d)),
        )

    def availability(self, state: BearingState, samples: int) -> NDArray[np.float64]:
        """Fraction of the ``samples`` instants at which each measured edge's sample was
        taken, shape (m_measured, B) (edges measured by followers, in directed order)."""
        return state.n_taken[self.measures] / max(samples, 1)


class SampledMessages:
    """Sampled communication of B runs on directed links (receiver ``recv``, sender ``send``).

    Parameters
    ----------
    cfg : CommunicationConfig
        With ``rate_hz`` set.
    dt : float
        Step [s].
    recv, send : ndarray of int, shape (m,)
        Directed links: ``recv`` uses what ``send`` sends.
    streams : RunStreams
        The B runs' random streams.
    """

    def __init__(
        self,
        cfg: CommunicationConfig,
        *,
        dt: float,
        recv: NDArray[np.int64],
        send: NDArray[np.int64],
        streams: RunStreams,
    ) -> None:
        self.cfg = cfg
        self.par = message_params(cfg)
        self.tim = cfg.timing(dt)
        self.recv = np.ascontiguousarray(recv, dtype=np.int64)
        self.send = np.ascontiguousarray(send, dtype=np.int64)
        self.streams = streams

    @property
    def m(self) -> int:
        """Number of directed links."""
        return int(self.send.size)

    def new_state(self) -> MessageState:
        """State before the first message: no link has a message."""
        B, m, D = self.streams.runs, self.m, self.tim.depth
        return MessageState(
            buf=np.zeros((D, m, 7, B)),
            buf_ok=np.zeros((D, m, B), dtype=np.bool_),
            held=np.zeros((m, 7, B)),
            present=np.zeros((m, B), dtype=np.bool_),
        )

    def draws(self, s_first: int, s_last: int) -> tuple[int, NDArray[np.float64]]:
        """(k0, loss draws (K, m | 0, B)) of the message instants at steps s_first..s_last."""
        k0, K = instants(s_first, s_last, self.tim.period_steps)
        return k0, self.streams.uniform("messages", K, (self.m if self.par.p_drop > 0 else 0,))


def _one_instant(par, P, H, dir_i, dir_j, zn, zu, zo=None, zd=None, bad=None, first=True):
    m, B = dir_i.size, P.shape[2]
    g = np.zeros((m, 3, B))
    ok = np.zeros((m, B), dtype=np.bool_)
    zo = np.zeros((0, 2, B)) if zo is None else zo
    zd = np.zeros((0, B)) if zd is None else zd
    bad = np.zeros((m, B), dtype=np.bool_) if bad is None else bad
    measures = np.ones(m, dtype=np.bool_)
    sample_bearings(P, H, dir_i, dir_j, measures, par, first, zn, zu, zo, zd, bad, g, ok)
    return g, ok


def _random_geometry(d, n, m, rng):
    P = np.zeros((n, 3, 1))
    P[:, :d, 0] = rng.uniform(-100, 100, (n, d))
    i = rng.integers(0, n, m)
    j = (i + rng.integers(1, n, m)) % n
    H = np.zeros((n, 3, 1))
    H[:, 0, 0] = 1.0
    return P, H, i.astype(np.int64), j.astype(np.int64)


def _true_bearings(P, i, j):
    e = P[j, :, 0] - P[i, :, 0]
    return e / np.linalg.norm(e, axis=1, keepdims=True)


@pytest.mark.parametrize("d", [2, 3])
def test_noise_keeps_unit_norm_and_sigma(d):
    """‖g̃‖ = 1 to 1e-12; over 10^6 draws the angle to g has RMS σ within 2 %; u ⊥ g."""
    sigma_deg = 1.0
    m = 1_000_000
    rng = np.random.default_rng(1)
    P, H, i, j = _random_geometry(d, 500, m, rng)
    par = bearing_params(SensingConfig(rate_hz=10.0, noise_deg=sigma_deg), d)
    st = RunStreams([123], [0])
    zn = st.normal("bearing_noise", 1, (m,))[0]
    zu = st.uniform("noise_direction", 1, (m,))[0]
    g, ok = _one_instant(par, P, H, i, j, zn, zu)
    gt = g[:, :, 0]
    assert ok.all()
    assert np.abs(np.linalg.norm(gt, axis=1) - 1.0).max() < 1e-12
    g0 = _true_bearings(P, i, j)
    if d == 2:
        assert (gt[:, 2] == 0.0).all()  # 2-D keeps z = 0 exactly
    ang = np.arctan2(np.linalg.norm(np.cross(g0, gt), axis=1), (g0 * gt).sum(1))
    rms = np.sqrt(np.mean(ang**2))
    assert abs(rms / np.deg2rad(sigma_deg) - 1.0) < 0.02
    # the angle is exactly |ε| of the draw
    np.testing.assert_allclose(ang, np.abs(np.deg2rad(sigma_deg) * zn[:, 0]), atol=1e-9)
    # the deviation direction is uniform around g (zero mean in every coordinate)
    dev = gt - (g0 * gt).sum(1, keepdims=True) * g0
    dev /= np.linalg.norm(dev, axis=1, keepdims=True)
    assert np.abs(dev.mean(0)).max() < 0.01 * (1 if d == 3 else 2)


def test_no_noise_is_the_exact_bearing():
    rng = np.random.default_rng(2)
    P, H, i, j = _random_geometry(3, 20, 50, rng)
    par = bearing_params(SensingConfig(rate_hz=10.0), 3)
    g, _ = _one_instant(par, P, H, i, j, np.zeros((0, 1)), np.zeros((0, 1)))
    e = P[j] - P[i]
    np.testing.assert_array_equal(g, e * (1.0 / np.sqrt((e**2).sum(1, keepdims=True))))


def test_outliers_replace_the_noise_angle():
    m = 200_000
    rng = np.random.default_rng(3)
    P, H, i, j = _random_geometry(3, 100, m, rng)
    par = bearing_params(
        SensingConfig(rate_hz=10.0, noise_deg=0.5, outlier_probability=0.1, outlier_deg=30.0), 3
    )
    st = RunStreams([5], [0])
    zo = st.uniform("outliers", 1, (m, 2))[0]
    g, _ = _one_instant(
        par, P, H, i, j, st.normal("bearing_noise", 1, (m,))[0],
        st.uniform("noise_direction", 1, (m,))[0], zo=zo,
    )  # fmt: skip
    g0 = _true_bearings(P, i, j)
    ang = np.degrees(np.arccos(np.clip((g0 * g[:, :, 0]).sum(1), -1, 1)))
    out = np.abs(ang - 30.0) < 1e-6
    assert abs(out.mean() - 0.1) < 0.005
    np.testing.assert_array_equal(out, zo[:, 0, 0] < 0.1)
    assert np.sqrt(np.mean(ang[~out] ** 2)) == pytest.approx(0.5, rel=0.02)


def test_field_of_view_and_range_gating():
    """A neighbour is measured iff angle(g_ij, h_i) ≤ fov/2 and ‖p_j - p_i‖ ≤ max_range."""
    angles = np.array([0.0, 100.0, 109.0, 111.0, 180.0, -109.0, 60.0])
    dist = np.array([10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 60.0])
    n = angles.size + 1
    P = np.zeros((n, 3, 1))
    P[1:, 0, 0] = dist * np.cos(np.radians(angles))
    P[1:, 1, 0] = dist * np.sin(np.radians(angles))
    H = np.zeros((n, 3, 1))
    H[0, 0, 0] = 1.0  # agent 0 heads along +x
    i = np.zeros(n - 1, dtype=np.int64)
    j = np.arange(1, n, dtype=np.int64)
    empty = np.zeros((0, 1))
    par = bearing_params(SensingConfig(rate_hz=10.0, fov_deg=220.0, max_range=50.0), 2)
    _, ok = _one_instant(par, P, H, i, j, empty, empty)
    assert ok[:, 0].tolist() == [True, True, True, False, False, True, False]
    par = bearing_params(SensingConfig(rate_hz=10.0), 2)
    _, ok = _one_instant(par, P, H, i, j, empty, empty)
    assert ok.all()  # 360°, no range limit
    # 3-D: a neighbour straight above is 90° off the heading
    P3 = np.zeros((2, 3, 1))
    P3[1, 2, 0] = 5.0
    H3 = np.zeros((2, 3, 1))
    H3[0, 0, 0] = 1.0
    for fov, seen in ((179.0, False), (181.0, True)):
        par = bearing_params(SensingConfig(rate_hz=10.0, fov_deg=fov), 3)
        _, ok = _one_instant(par, P3, H3, np.array([0]), np.array([1]), empty, empty)
        assert bool(ok[0, 0]) is seen


def _loss_sequence(p, L, m, K, seed):
    par = bearing_params(SensingConfig(rate_hz=10.0, dropout=p, burst_length=L), 3)
    rng = np.random.default_rng(0)
    P, H, i, j = _random_geometry(3, 10, m, rng)
    st = RunStreams([seed], [0])
    zd = st.uniform("dropout", K, (m,))
    bad = np.zeros((m, 1), dtype=np.bool_)
    lost = np.zeros((K, m), dtype=bool)
    empty = np.zeros((0, 1))
    for k in range(K):
        _, ok = _one_instant(par, P, H, i, j, empty, empty, zd=zd[k], bad=bad, first=k == 0)
        lost[k] = ~ok[:, 0]
    return lost


def _mean_burst(lost):
    x = np.vstack([np.zeros((1, lost.shape[1]), bool), lost, np.zeros((1, lost.shape[1]), bool)])
    starts = (~x[:-1] & x[1:]).sum()
    return lost.sum() / starts


@pytest.mark.parametrize(("p", "L"), [(0.3, 3.0), (0.1, 3.0), (0.5, 1.0)])
def test_dropout_stationary_loss_and_burst_length(p, L):
    """Gilbert–Elliott: stationary loss p from the first instant on, mean burst L;
    L = 1: independent losses (mean run length 1/(1-p))."""
    lost = _loss_sequence(p, L, m=1000, K=2000, seed=11)
    assert lost.mean() == pytest.approx(p, rel=0.02)
    assert lost[0].mean() == pytest.approx(p, abs=0.05)  # starts in the stationary law
    assert lost[:20].mean() == pytest.approx(p, rel=0.05)
    expected = L if L > 1 else 1.0 / (1.0 - p)
    assert _mean_burst(lost) == pytest.approx(expected, rel=0.02)


def _run_bearings(cfg, P_steps, H_steps, edges, is_leader, chunk, streams, d=2):
    """Drive bearing_step over the steps of ``P_steps`` (S, n, 3, B) in chunks of ``chunk``."""
    dir_i, dir_j = directed_edges(edges)
    sb = SampledBearings(cfg, d=d, dt=0.01, dir_i=dir_i, dir_j=dir_j, is_leader=is_leader,
                         streams=streams)  # fmt: skip
    st = sb.new_state()
    S = P_steps.shape[0]
    gs, pres, vn = [], [], []
    for s0 in range(0, S, chunk):
        s1 = min(S, s0 + chunk) - 1
        k0, dr = sb.draws(s0, s1)
        for s in range(s0, s1 + 1):
            bearing_step(s, P_steps[s], H_steps[s], sb.dir_i, sb.dir_j, sb.measures,
                         sb.followers, sb.par, sb.tim, k0, dr, st)  # fmt: skip
            gs.append(st.g.copy())
            pres.append(st.present.copy())
            vn.append(st.vel_noise.copy())
    return np.array(gs), np.array(pres), np.array(vn), st


def _moving_pair(S, B=1):
    P = np.zeros((S, 2, 3, B))
    t = np.arange(S)
    P[:, 1, 0, :] = 10.0
    P[:, 1, 1, :] = (1.0 + t)[:, None]  # the bearing changes at every step
    H = np.zeros((S, 2, 3, B))
    H[..., 0, :] = 1.0
    return P, H


def test_latency_hold_and_absence_timing():
    """Samples every 2 steps, 3 steps of latency; sample k = 2 lost: the edge is absent
    before step 3, holds g(t_0) on steps 3-4, g(t_2) on 5-6, is absent on 7-8 (lost sample)
    and holds g(t_6) on steps 9-10, g(t_8) from step 11; the leader's direction is never present."""
    S = 12
    P, H = _moving_pair(S)
    cfg = SensingConfig(rate_hz=50.0, latency_s=0.03, dropout=0.5)  # period 2, latency 3

    streams = RunStreams([0], [0])
    dir_i, dir_j = directed_edges(np.array([[1, 0]]))  # 1 (follower) -> 0 (leader)
    is_leader = np.array([True, False])
    sb = SampledBearings(cfg, d=2, dt=0.01, dir_i=dir_i, dir_j=dir_j, is_leader=is_leader,
                         streams=streams)  # fmt: skip
    st = sb.new_state()
    k0, dr = sb.draws(0, S - 1)
    dr.dropout[:] = 0.9
    dr.dropout[2] = 0.1  # instant k = 2 (step 4) is lost
    g_hist, p_hist = [], []
    for s in range(S):
        bearing_step(s, P[s], H[s], sb.dir_i, sb.dir_j, sb.measures, sb.followers, sb.par,
                     sb.tim, k0, dr, st)  # fmt: skip
        g_hist.append(st.g[0, :, 0].copy())
        p_hist.append(bool(st.present[0, 0]))
    assert sb.tim.depth == 2
    assert p_hist == [False] * 3 + [True] * 4 + [False] * 2 + [True] * 3
    bearing = lambda s: -np.array([10.0, 1.0 + s, 0.0]) / np.hypot(10.0, 1.0 + s)  # noqa: E731
    for s, src in ((3, 0), (4, 0), (5, 2), (6, 2), (9, 6), (10, 6), (11, 8)):
        np.testing.assert_allclose(g_hist[s], bearing(src), rtol=0, atol=1e-15)
    assert st.n_taken[:, 0].tolist() == [5, 0]  # 6 instants, one lost; the leader measures nothing
    assert sb.availability(st, 6)[:, 0].tolist() == [5 / 6]


def test_zero_latency_sample_is_used_in_its_own_step():
    P, H = _moving_pair(5)
    g, pres, _, _ = _run_bearings(
        SensingConfig(rate_hz=50.0), P, H, np.array([[1, 0]]), np.array([True, False]), 5,
        RunStreams([0], [0]),
    )  # fmt: skip
    assert pres[:, 0, 0].tolist() == [True] * 5
    np.testing.assert_array_equal(g[1, 0], g[0, 0])  # held between samples (period 2)
    assert not np.array_equal(g[2, 0], g[1, 0])


def test_determinism_chunks_and_batches():
    """Same seed → identical; chunk size does not matter; run b of a batch equals the
    single run with key (seed, b)."""
    S, B = 60, 3
    P, H = _moving_pair(S, B)
    cfg = SensingConfig(
        rate_hz=20.0, noise_deg=2.0, outlier_probability=0.2, outlier_deg=10.0, latency_s=0.07,
        dropout=0.3, burst_length=2.0, velocity_noise=0.5,
    )  # fmt: skip
    edges, lead = np.array([[1, 0]]), np.array([True, False])
    ref = _run_bearings(cfg, P, H, edges, lead, 60, RunStreams([9] * B, range(B)))
    for chunk in (1, 7, 25):
        out = _run_bearings(cfg, P, H, edges, lead, chunk, RunStreams([9] * B, range(B)))
        for a, b in zip(ref[:3], out[:3], strict=True):
            np.testing.assert_array_equal(a, b)
    single = _run_bearings(cfg, P[..., 1:2], H[..., 1:2], edges, lead, 13, RunStreams([9], [1]))
    for a, b in zip(ref[:3], single[:3], strict=True):
        np.testing.assert_array_equal(a[..., 1:2], b)
    other = _run_bearings(cfg, P, H, edges, lead, 60, RunStreams([10] * B, range(B)))
    assert not np.array_equal(ref[0], other[0])
    assert not np.array_equal(ref[0][..., 0], ref[0][..., 1])  # runs differ from each other
    # velocity noise: followers only, held between instants (period 5 steps), 2-D keeps z = 0
    vn = ref[2]
    assert (vn[:, 0] == 0).all() and (vn[:, 1, 2] == 0).all()
    np.testing.assert_array_equal(vn[5:10, 1], np.broadcast_to(vn[5, 1], vn[5:10, 1].shape))
    assert not np.array_equal(vn[10, 1], vn[9, 1])


def test_messages_latency_loss_keep_and_extrapolation():
    """Messages every 2 steps with 1 step of latency; message k = 1 lost: the receiver keeps
    message 0; before the first arrival the link is absent; extrapolation adds (t - t_msg) v."""
    dt, S = 0.01, 8
    recv, send = np.array([1]), np.array([0])
    cfg = CommunicationConfig(rate_hz=50.0, latency_s=0.01, dropout=0.5,
                              compensation="extrapolate")  # fmt: skip
    sm = SampledMessages(cfg, dt=dt, recv=recv, send=send, streams=RunStreams([0], [0]))
    st = sm.new_state()
    k0, zd = sm.draws(0, S - 1)
    zd[:] = 0.9
    zd[1] = 0.1
    vel = np.zeros((2, 3, 1))
    vel[0, 0, 0] = 2.0
    held, pres, arrived = [], [], []
    for s in range(S):
        t = s * dt
        value = np.zeros((2, 3, 1))
        value[0, 0, 0] = 100.0 + s  # the sender's value changes every step
        arrived.append(message_step(s, t, value, vel, sm.send, sm.par, sm.tim, k0, zd, st))
        held.append(st.held[0, 0, 0])
        pres.append(bool(st.present[0, 0]))
    assert pres == [False] + [True] * 7
    assert held == [0.0, 100.0, 100.0, 100.0, 100.0, 104.0, 104.0, 106.0]
    # a message becomes available at the odd steps (sent at 2k, 1 step of latency), lost or not
    assert arrived == [False, True, False, True, False, True, False, True]
    val = np.zeros((1, 3, 1))
    v = np.zeros((1, 3, 1))
    message_values(0.075, st.held, st.present, True, val)  # message of t = 0.06
    assert val[0, 0, 0] == pytest.approx(106.0 + 0.015 * 2.0, abs=1e-12)
    message_velocities(st.held, st.present, v, np.array([True]))
    assert v[0, 0, 0] == 2.0
    message_values(0.075, st.held, st.present, False, val)
    assert val[0, 0, 0] == 106.0
    # message_velocities writes the velocities of the present links of the receivers asked for
    v[:] = -1.0
    message_values(0.08, st.held, st.present, True, val)
    assert val[0, 0, 0] == pytest.approx(106.0 + 0.02 * 2.0, abs=1e-12)
    assert (v == -1.0).all()
    message_velocities(st.held, st.present, v, np.array([False]))
    assert (v == -1.0).all()
    message_velocities(st.held, st.present, v, np.array([True]))
    assert v[0, :, 0].tolist() == [2.0, 0.0, 0.0]
    absent = np.zeros_like(st.present)
    v[:] = -1.0
    message_velocities(st.held, absent, v, np.array([True]))
    assert (v == -1.0).all()


def test_instants_of_chunks_partition_the_steps():
    covered = []
    for s0 in range(0, 50, 7):
        k0, K = instants(s0, min(49, s0 + 6), 4)
        covered += list(range(k0, k0 + K))
    assert covered == list(range(13))


@pytest.mark.parametrize(
    ("table", "kw", "key"),
    [
        (SensingConfig, {"rate_hz": 10.0, "noise_deg": -1.0}, "noise_deg"),
        (SensingConfig, {"noise_deg": 1.0}, "noise_deg"),
        (SensingConfig, {"latency_s": 0.1}, "latency_s"),
        (SensingConfig, {"rate_hz": 10.0, "fov_deg": 0.0}, "fov_deg"),
        (SensingConfig, {"rate_hz": 10.0, "fov_deg": 360.5}, "fov_deg"),
        (SensingConfig, {"rate_hz": 10.0, "dropout": 1.0}, "dropout"),
        (SensingConfig, {"rate_hz": 10.0, "dropout": -0.1}, "dropout"),
        (SensingConfig, {"rate_hz": 10.0, "dropout": 0.7, "burst_length": 2.0}, "dropout"),
        (SensingConfig, {"rate_hz": 10.0, "burst_length": 0.5}, "burst_length"),
        (SensingConfig, {"rate_hz": -1.0}, "rate_hz"),
        (SensingConfig, {"rate_hz": 10.0, "velocity_noise": -1.0}, "velocity_noise"),
        (SensingConfig, {"rate_hz": 10.0, "colour": 1}, "colour"),
        (CommunicationConfig, {"rate_hz": 10.0, "compensation": "predict"}, "compensation"),
        (CommunicationConfig, {"compensation": "extrapolate"}, "compensation"),
        (CommunicationConfig, {"rate_hz": 10.0, "dropout": 1.0}, "dropout"),
        (CommunicationConfig, {"latency_s": 0.05}, "latency_s"),
    ],
)
def test_bad_settings_name_their_key(table, kw, key):
    with pytest.raises(ValidationError) as exc:
        table(**kw)
    assert exc.value.errors()[0]["loc"] == (key,)
    assert "\n" not in exc.value.errors()[0]["msg"]


@pytest.mark.parametrize(
    ("cfg", "dt", "key"),
    [
        (SensingConfig(rate_hz=3.0), 0.01, "sensing.rate_hz"),
        (SensingConfig(rate_hz=1000.0), 0.01, "sensing.rate_hz"),
        (SensingConfig(rate_hz=10.0, latency_s=0.0125), 0.005, "sensing.latency_s"),
        (CommunicationConfig(rate_hz=7.0), 0.01, "communication.rate_hz"),
        (CommunicationConfig(rate_hz=10.0, latency_s=0.033), 0.01, "communication.latency_s"),
    ],
)
def test_timing_needs_multiples_of_dt(cfg, dt, key):
    with pytest.raises(SimulationError, match=f"^{key}: "):
        cfg.timing(dt)


def test_timing_in_steps():
    assert SensingConfig(rate_hz=10.0, latency_s=0.1).timing(0.005) == (20, 20, 2)
    assert SensingConfig(rate_hz=10.0, latency_s=0.25).timing(0.01) == (10, 25, 3)
    assert CommunicationConfig(rate_hz=10.0, latency_s=0.05).timing(0.005) == (20, 10, 1)
