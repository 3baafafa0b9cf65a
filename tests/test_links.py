"""The directed-edge laws (slaft.control.links) against the undirected ones (slaft.control.laws)."""

from __future__ import annotations

import numpy as np

from slaft.control.laws import (
    add_relative_velocity_term,
    bearing_mismatch,
    estimator_rate,
    stress_feedback,
)
from slaft.control.links import (
    bearing_mismatch_links,
    estimator_rate_links,
    relative_velocity_links,
    stress_feedback_links,
)
from slaft.sensing.sampled import directed_edges


def _setup(B=3, seed=0):
    rng = np.random.default_rng(seed)
    n = 7
    edges = np.array([[0, 3], [1, 3], [2, 4], [3, 4], [4, 5], [5, 6], [3, 6], [0, 6], [1, 5]])
    is_leader = np.zeros(n, dtype=np.bool_)
    is_leader[:3] = True
    P = rng.normal(size=(n, 3, B)) * 10
    phat = P + rng.normal(size=(n, 3, B))
    phat[is_leader] = P[is_leader]
    vel = rng.normal(size=(n, 3, B))
    w = rng.normal(size=len(edges))
    return edges, is_leader, P, phat, vel, w


def _bearings(P, i, j):
    e = P[j] - P[i]
    return e / np.sqrt((e**2).sum(1, keepdims=True))


def test_links_equal_the_undirected_laws_when_everything_is_present():
    edges, lead, P, phat, vel, w = _setup()
    si, sj = edges[:, 0].copy(), edges[:, 1].copy()
    recv, send = directed_edges(edges)  # link 2k: to edges[k, 0] from edges[k, 1]
    nb, nbvel = phat[send], vel[send]
    ok_l = np.ones((recv.size, P.shape[2]), dtype=np.bool_)
    g_dir = _bearings(P, recv, send)  # sensing edges are all edges here, in link order
    dir_link = np.arange(recv.size)
    n = P.shape[0]
    ref, out = np.zeros_like(P), np.zeros_like(P)
    estimator_rate(phat, vel, _bearings(P, si, sj), si, sj, lead, 1.3, ref)
    estimator_rate_links(phat, vel, nb, ok_l, g_dir, ok_l, recv, dir_link, lead, 1.3, out)
    np.testing.assert_allclose(out[~lead], ref[~lead], rtol=0, atol=1e-12)
    wl = np.repeat(w, 2)
    stress_feedback(phat, vel, si, sj, w, lead, 0.7, 2.0, ref)
    stress_feedback_links(phat, vel, nb, nbvel, ok_l, recv, wl, lead, 0.7, 2.0, out)
    np.testing.assert_allclose(out[~lead], ref[~lead], rtol=0, atol=1e-12)
    ref[:] = 0.0
    out[:] = 0.0
    add_relative_velocity_term(vel, si, sj, w, lead, 0.7, ref)
    relative_velocity_links(vel, nbvel, ok_l, recv, wl, lead, 0.7, out)
    np.testing.assert_allclose(out[~lead], ref[~lead], rtol=0, atol=1e-12)
    s_ref, s_out = np.zeros((n, P.shape[2])), np.zeros((n, P.shape[2]))
    bearing_mismatch(phat, _bearings(P, si, sj), si, sj, s_ref)
    bearing_mismatch_links(phat, nb, ok_l, g_dir, ok_l, recv, dir_link, s_out)
    np.testing.assert_allclose(s_out[~lead], s_ref[~lead], rtol=0, atol=1e-12)


def test_absent_bearings_and_messages_drop_their_terms():
    edges, lead, P, phat, vel, w = _setup(B=2, seed=1)
    recv, send = directed_edges(edges)
    nb, nbvel = phat[send], vel[send]
    g = _bearings(P, recv, send)
    dl = np.arange(recv.size)
    on = np.ones((recv.size, 2), dtype=np.bool_)
    off_g = on.copy()
    off_g[:, 1] = False  # run 1: no bearing at all
    out = np.zeros_like(P)
    estimator_rate_links(phat, vel, nb, on, g, off_g, recv, dl, lead, 1.0, out)
    np.testing.assert_array_equal(out[~lead, :, 1], vel[~lead, :, 1])  # only ṗ_i is left
    assert not np.allclose(out[~lead, :, 0], vel[~lead, :, 0])
    # one missing message removes exactly that neighbour's term
    k = 7  # link 7 = directed edge 3 -> 4's reverse: received by agent 4 from agent 3
    assert recv[k] == 4 and send[k] == 3
    off_m = on.copy()
    off_m[k] = False
    full, part = np.zeros_like(P), np.zeros_like(P)
    stress_feedback_links(phat, vel, nb, nbvel, on, recv, np.repeat(w, 2), lead, 1.0, 2.0, full)
    stress_feedback_links(phat, vel, nb, nbvel, off_m, recv, np.repeat(w, 2), lead, 1.0, 2.0, part)
    term = w[3] * ((phat[4] - phat[3]) + 2.0 * (vel[4] - vel[3]))
    np.testing.assert_allclose(full[4] - part[4], term, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.delete(full, 4, 0), np.delete(part, 4, 0))
